# The tuning campaign of docs/decisions/closed_loop_robustness.md with the shipped options:
#   robust-centroidal campaign docs/decisions/closed_loop_tuning.yaml --out tune.sqlite
# Seed 77, trials 0-9 of every cell: the tuning seeds (robust_loop evaluates on seed 5150).
name: closed_loop_tuning
gaits: [solo12_trot, solo12_bound]
planners:
  - nominal
  - {name: stochastic, mode: stochastic, overrides: {uncertainty: {mu_sigma: 0.05}}}
controllers:
  - pd
  - {name: wbc, controller: wbc, options: {cone: plan}, planners: [nominal]}
  - {name: wbc_margin005, controller: wbc, options: {cone: margin, cone_margin: 0.05}, planners: [nominal]}
  - {name: wbc_margin010, controller: wbc, options: {cone: margin, cone_margin: 0.10}, planners: [nominal]}
  - {name: wbc_margin015, controller: wbc, options: {cone: margin, cone_margin: 0.15}, planners: [nominal]}
  - {name: wbc_margin020, controller: wbc, options: {cone: margin, cone_margin: 0.20}, planners: [nominal]}
  - {name: wbc_robust, controller: wbc, options: {cone: backed_off}, planners: [stochastic]}
  - {name: mpc, controller: mpc, options: {mode: nominal}, planners: [nominal]}
  - name: smpc_zero
    controller: mpc
    options: {mode: stochastic, sigma0: zero, wbc: {cone: backed_off}}
    planners: [stochastic]
  - name: smpc_plan
    controller: mpc
    options: {mode: stochastic, sigma0: plan, wbc: {cone: backed_off}}
    planners: [stochastic]
  - name: smpc_stationary
    controller: mpc
    options: {mode: stochastic, sigma0: stationary, wbc: {cone: backed_off}}
    planners: [stochastic]
scenarios: [flat, debris]
trials: 10
seed: 77
