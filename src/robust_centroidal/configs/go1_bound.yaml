# go1_bound: solo12_bound carried over from solo12 by dynamic similarity (robust_centroidal.robot.scaling):
# leg length ratio 1.3127, mass ratio 5.2402 (13.10 kg, leg 0.426 m).
# Written by `robust-centroidal derive-config go1 --from solo12_bound`.
name: go1_bound
robot: go1
gait:
  type: bound
  step_length: 0.2625
  step_height: 0.1313
  step_knots: 17
  support_knots: 6
  n_steps: 4
  dt: 0.01
cost:
  com: 5803.0
  linear_momentum: 27.74
  angular_momentum: 1610.0
  force_x: 3.642
  force_y: 3.642
  force_z: 0.3642
constraints:
  mu: 0.5
  reach:
  - 1.0
  - 1.0
  - 1.0
scp:
  max_iterations: 30
  defect_tol: 6.004e-09
  cost_tol: 1.0e-06
  constraint_tol: 5.24e-07
  trust_radius: 0.3941
  trust_weight: 12.69
  qp:
    solver: piqp
    eps_abs: 1.0e-09
    eps_rel: 1.0e-10
uncertainty:
  sigma_w:
  - 0.009845
  - 0.005251
  - 0.0001313
  - 0.05103
  - 0.02402
  - 0.0006004
  - 0.05911
  - 0.03152
  - 0.0007881
  sigma_theta:
  - 0.05251
  - 0.05251
  - 0.05251
  friction_risk: 0.1
  reachability_risk: 0.1
  lqr_q:
  - 580.3
  - 580.3
  - 580.3
  - 0.2774
  - 0.2774
  - 0.2774
  - 0.161
  - 0.161
  - 0.161
  lqr_r:
  - 0.003642
  lqr_terminal: stationary
  backoff_gradient: exact
wholebody:
  weights:
    swing_foot: 580300.0
    com_tracking: 5.803
    centroidal_tracking: 27.74
    force_tracking: 2.913
    friction_cone: 0.07283
    state_reg: 0.1
    control_reg: 0.02113
    contact_impact: 15.24
    force_regularization: 0.03642
    knee_clearance: 0.0
