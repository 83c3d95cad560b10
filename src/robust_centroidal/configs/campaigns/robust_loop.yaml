# Robustness that survives the closed loop: controllers that execute the plan's robust set.
# Arms (planner, controller): nominal+pd and stochastic+pd (the plans replayed, eq. 19);
# nominal+wbc (the plan's policy u = v + K (x - s) in the whole-body QP, the plan's pyramid);
# nominal+wbc_margin (the same, every lateral face tightened by a hand-tuned 0.15 f_z);
# stochastic+wbc_robust (the stochastic plan's backed-off pyramid at the current time, on the
# commanded force); nominal+mpc (nominal receding-horizon MPC); stochastic+smpc_robust
# (stochastic MPC from the plan's state covariance, sigma0: plan, its tracking QP on the
# solution's backed-off pyramid). The stochastic planner models the floor's friction
# (uncertainty.mu_sigma 0.05, the rule of docs/decisions/friction_uncertainty.md).
# Held-out seeds: cone_margin 0.15, sigma0 plan and dropping the wbc's slip reaction were
# chosen on campaign seed 77, trials 0-9 of every cell (docs/decisions/closed_loop_robustness.md);
# this spec's seed 5150 was used for no design decision. Common random numbers: trial i meets
# the same push and debris in every arm.
name: robust_loop
gaits: [solo12_trot, solo12_bound]
planners:
  - nominal
  - {name: stochastic, mode: stochastic, overrides: {uncertainty: {mu_sigma: 0.05}}}
controllers:
  - pd
  - {name: wbc, controller: wbc, options: {cone: plan}, planners: [nominal]}
  - name: wbc_margin
    controller: wbc
    options: {cone: margin, cone_margin: 0.15, cone_margin_unit: fz}
    planners: [nominal]
  - {name: wbc_robust, controller: wbc, options: {cone: backed_off}, planners: [stochastic]}
  - {name: mpc, controller: mpc, options: {mode: nominal}, planners: [nominal]}
  - name: smpc_robust
    controller: mpc
    options: {mode: stochastic, sigma0: plan, wbc: {cone: backed_off}}
    planners: [stochastic]
scenarios: [flat, debris]
trials: 100
seed: 5150
simulation: {}
batch_size: null
workers: null
