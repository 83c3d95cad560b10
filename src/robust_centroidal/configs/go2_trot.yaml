# go2_trot: solo12_trot carried over from solo12 by dynamic similarity (robust_centroidal.robot.scaling):
# leg length ratio 1.3127, mass ratio 6.4340 (16.09 kg, leg 0.426 m).
# Written by `robust-centroidal derive-config go2 --from solo12_trot`.
name: go2_trot
robot: go2
gait:
  type: trot
  step_length: 0.1575
  step_height: 0.1313
  step_knots: 17
  support_knots: 6
  n_steps: 4
  dt: 0.01
cost:
  com: 5803.0
  linear_momentum: 18.4
  angular_momentum: 1068.0
  force_x: 2.416
  force_y: 0.02416
  force_z: 0.2416
constraints:
  mu: 0.5
  reach:
  - 1.0
  - 1.0
  - 1.0
scp:
  max_iterations: 30
  defect_tol: 7.372e-09
  cost_tol: 1.0e-06
  constraint_tol: 6.434e-07
  trust_radius: 0.4838
  trust_weight: 10.33
  qp:
    solver: piqp
    eps_abs: 1.0e-09
    eps_rel: 1.0e-10
uncertainty:
  sigma_w:
  - 0.01116
  - 0.005251
  - 0.0001313
  - 0.05529
  - 0.02949
  - 0.0007372
  - 0.08225
  - 0.03871
  - 0.0009677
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
  - 0.184
  - 0.184
  - 0.184
  - 0.1068
  - 0.1068
  - 0.1068
  lqr_r:
  - 0.002416
  lqr_terminal: stationary
  backoff_gradient: exact
wholebody:
  weights:
    swing_foot: 580300.0
    com_tracking: 580.3
    centroidal_tracking: 18.4
    force_tracking: 2.416
    friction_cone: 4.831
    state_reg: 0.1
    control_reg: 0.01402
    contact_impact: 15.24
    force_regularization: 0.007247
    knee_clearance: 0.0
