# Solo12 trot, paper values (Gazar et al. 2022: Table 2 weights, mu = 0.5, dt = 10 ms, N = 165).
name: solo12_trot
robot: solo12
gait:
  type: trot            # trot | pace | bound | stand
  step_length: 0.12     # m, forward displacement of every swing
  step_height: 0.1      # m, apex of the swing-foot curve
  step_knots: 15        # knots per swing
  support_knots: 5      # knots of four-foot support before and after each swing
  n_steps: 4            # gait cycles (each swings every foot once)
  dt: 0.01              # s
cost:                   # Table 2, quadratic weights per knot
  com: 1.0e4
  linear_momentum: 1.0e3
  angular_momentum: 1.0e5
  force_x: 1.0e2
  force_y: 1.0e0
  force_z: 1.0e1
constraints:
  mu: 0.5               # friction coefficient of the plan's pyramid
  reach: [1.0, 1.0, 1.0]  # CoM box around each stance foot, in leg lengths per axis
scp:
  max_iterations: 30
  defect_tol: 1.0e-9    # max-abs nonlinear dynamics defect of a converged plan
  cost_tol: 1.0e-6      # relative predicted merit decrease at convergence
  constraint_tol: 1.0e-7  # summed violation of friction / reachability rows (N, m)
  trust_radius: 0.05    # initial L1 trust radius on angular momentum
  trust_weight: 1.0e2   # Table 2, initial trust-region penalty weight
  qp:
    solver: piqp        # piqp | clarabel
    eps_abs: 1.0e-9
    eps_rel: 1.0e-10
uncertainty:            # stochastic mode (paper §3, §4)
  # Standard deviations of the additive noise w_k on x_{k+1} PER EULER STEP (c, l, kappa).
  # The paper's values (0.85, 0.4, 0.01, 0.75, 0.4, 0.01, 0.85, 0.4, 0.01) read as per-second
  # rates, times dt = 0.01 s; taken literally per step, or times sqrt(dt), the chance
  # constraints are infeasible and the solver reports so.
  sigma_w: [0.0085, 0.004, 0.0001, 0.0075, 0.004, 0.0001, 0.0085, 0.004, 0.0001]
  sigma_theta: [0.04, 0.04, 0.04]   # contact-position std per axis, m (paper: 0.4 m > leg length)
  friction_risk: 0.1      # allowed violation probability of one foot's pyramid per knot (paper)
  reachability_risk: 0.1  # the same for one foot's CoM reachability box
  lqr_q: [1.0e3, 1.0e3, 1.0e3, 1.0e1, 1.0e1, 1.0e1, 1.0e1, 1.0e1, 1.0e1]  # feedback LQR, state
  lqr_r: [0.1]            # feedback LQR, force components
  lqr_terminal: stationary  # LQR terminal weight: stationary (holds the final stance) | stage (Q)
  backoff_gradient: exact # exact (16e-16f, 18) | frozen
  # Not set here (the paper's model, so these plans stay the paper's):
  # mu_sigma: 0.05        # std of the floor's mu about constraints.mu; default 0. Rule, fixed
  #                       # before any trial: the paper's floor 0.4 two std below its plan's 0.5
  # risk_allocation: optimized  # split friction_risk over the faces in the SCP; default uniform
