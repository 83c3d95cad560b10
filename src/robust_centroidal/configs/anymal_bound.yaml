# anymal_bound: solo12_bound carried over from solo12 by dynamic similarity (robust_centroidal.robot.scaling):
# leg length ratio 1.8790, mass ratio 12.1901 (30.48 kg, leg 0.610 m).
# Written by `robust-centroidal derive-config anymal --from solo12_bound`.
name: anymal_bound
robot: anymal
gait:
  type: bound
  step_length: 0.3758
  step_height: 0.1879
  step_knots: 21
  support_knots: 7
  n_steps: 4
  dt: 0.01
cost:
  com: 2832.0
  linear_momentum: 3.581
  angular_momentum: 101.4
  force_x: 0.6729
  force_y: 0.6729
  force_z: 0.06729
constraints:
  mu: 0.5
  reach:
  - 1.0
  - 1.0
  - 1.0
scp:
  max_iterations: 30
  defect_tol: 1.671e-08
  cost_tol: 1.0e-06
  constraint_tol: 1.219e-06
  trust_radius: 1.57
  trust_weight: 3.185
  qp:
    solver: piqp
    eps_abs: 1.0e-09
    eps_rel: 1.0e-10
uncertainty:
  sigma_w:
  - 0.01409
  - 0.007516
  - 0.0001879
  - 0.142
  - 0.06684
  - 0.001671
  - 0.2355
  - 0.1256
  - 0.00314
  sigma_theta:
  - 0.07516
  - 0.07516
  - 0.07516
  friction_risk: 0.1
  reachability_risk: 0.1
  lqr_q:
  - 283.2
  - 283.2
  - 283.2
  - 0.03581
  - 0.03581
  - 0.03581
  - 0.01014
  - 0.01014
  - 0.01014
  lqr_r:
  - 0.0006729
  lqr_terminal: stationary
  backoff_gradient: exact
wholebody:
  weights:
    swing_foot: 283200.0
    com_tracking: 2.832
    centroidal_tracking: 3.581
    force_tracking: 0.5384
    friction_cone: 0.01346
    state_reg: 0.1
    control_reg: 0.001906
    contact_impact: 10.64
    force_regularization: 0.006729
    knee_clearance: 0.0
