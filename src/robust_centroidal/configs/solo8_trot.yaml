# solo8_trot: solo12_trot carried over from solo12 by dynamic similarity (robust_centroidal.robot.scaling):
# leg length ratio 1.0000, mass ratio 0.8711 (2.18 kg, leg 0.325 m).
# Written by `robust-centroidal derive-config solo8 --from solo12_trot`.
name: solo8_trot
robot: solo8
gait:
  type: trot
  step_length: 0.12
  step_height: 0.1
  step_knots: 15
  support_knots: 5
  n_steps: 4
  dt: 0.01
cost:
  com: 10000.0
  linear_momentum: 1318.0
  angular_momentum: 131800.0
  force_x: 131.8
  force_y: 1.318
  force_z: 13.18
constraints:
  mu: 0.5
  reach:
  - 1.0
  - 1.0
  - 1.0
scp:
  max_iterations: 30
  defect_tol: 8.711e-10
  cost_tol: 1.0e-06
  constraint_tol: 8.711e-08
  trust_radius: 0.04356
  trust_weight: 114.8
  qp:
    solver: piqp
    eps_abs: 1.0e-09
    eps_rel: 1.0e-10
uncertainty:
  sigma_w:
  - 0.0085
  - 0.004
  - 0.0001
  - 0.006534
  - 0.003485
  - 8.711e-05
  - 0.007405
  - 0.003485
  - 8.711e-05
  sigma_theta:
  - 0.04
  - 0.04
  - 0.04
  friction_risk: 0.1
  reachability_risk: 0.1
  lqr_q:
  - 1000.0
  - 1000.0
  - 1000.0
  - 13.18
  - 13.18
  - 13.18
  - 13.18
  - 13.18
  - 13.18
  lqr_r:
  - 0.1318
  lqr_terminal: stationary
  backoff_gradient: exact
wholebody:
  weights:
    swing_foot: 1000000.0
    com_tracking: 1000.0
    centroidal_tracking: 1318.0
    force_tracking: 131.8
    friction_cone: 263.5
    state_reg: 0.1
    control_reg: 1.318
    contact_impact: 20.0
    force_regularization: 0.3953
    knee_clearance: 0.0
  settings:
    contact_damping: 0.001148
