# a1_trot: solo12_trot carried over from solo12 by dynamic similarity (robust_centroidal.robot.scaling):
# leg length ratio 1.2326, mass ratio 5.4964 (13.74 kg, leg 0.400 m).
# Written by `robust-centroidal derive-config a1 --from solo12_trot`.
name: a1_trot
robot: a1
gait:
  type: trot
  step_length: 0.1479
  step_height: 0.1233
  step_knots: 17
  support_knots: 6
  n_steps: 4
  dt: 0.01
cost:
  com: 6582.0
  linear_momentum: 26.86
  angular_momentum: 1768.0
  force_x: 3.31
  force_y: 0.0331
  force_z: 0.331
constraints:
  mu: 0.5
  reach:
  - 1.0
  - 1.0
  - 1.0
scp:
  max_iterations: 30
  defect_tol: 6.102e-09
  cost_tol: 1.0e-06
  constraint_tol: 5.496e-07
  trust_radius: 0.3761
  trust_weight: 13.3
  qp:
    solver: piqp
    eps_abs: 1.0e-09
    eps_rel: 1.0e-10
uncertainty:
  sigma_w:
  - 0.01048
  - 0.00493
  - 0.0001233
  - 0.04577
  - 0.02441
  - 0.0006102
  - 0.06393
  - 0.03009
  - 0.0007521
  sigma_theta:
  - 0.0493
  - 0.0493
  - 0.0493
  friction_risk: 0.1
  reachability_risk: 0.1
  lqr_q:
  - 658.2
  - 658.2
  - 658.2
  - 0.2686
  - 0.2686
  - 0.2686
  - 0.1768
  - 0.1768
  - 0.1768
  lqr_r:
  - 0.00331
  lqr_terminal: stationary
  backoff_gradient: exact
wholebody:
  weights:
    swing_foot: 658200.0
    com_tracking: 658.2
    centroidal_tracking: 26.86
    force_tracking: 3.31
    friction_cone: 6.62
    state_reg: 0.1
    control_reg: 0.02179
    contact_impact: 16.23
    force_regularization: 0.00993
    knee_clearance: 0.0
