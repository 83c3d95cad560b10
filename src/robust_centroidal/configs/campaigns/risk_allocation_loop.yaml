# Optimized risk allocation in the robust closed loop (docs/studies/risk_allocation.md): the arms of
# robust_loop that execute a plan's robust set in the whole-body QP, with the stochastic planner's
# faces' risks split equally (stochastic) or chosen by the SCP (stochastic_ora,
# uncertainty.risk_allocation: optimized); both model the floor's friction (mu_sigma 0.05, as
# robust_loop). Arms (planner, controller): nominal+wbc (the plan's pyramid), stochastic+wbc_robust
# and stochastic_ora+wbc_robust (each plan's backed-off pyramid at the current time).
# Seeds: robust_loop's seed 5150 (common random numbers with its trials); no setting of the
# allocation or the controller was tuned on these trials.
name: risk_allocation_loop
gaits: [solo12_trot, solo12_bound]
planners:
  - nominal
  - {name: stochastic, mode: stochastic, overrides: {uncertainty: {mu_sigma: 0.05}}}
  - name: stochastic_ora
    mode: stochastic
    overrides: {uncertainty: {mu_sigma: 0.05, risk_allocation: optimized}}
controllers:
  - {name: wbc, controller: wbc, options: {cone: plan}, planners: [nominal]}
  - name: wbc_robust
    controller: wbc
    options: {cone: backed_off}
    planners: [stochastic, stochastic_ora]
scenarios: [flat, debris]
trials: 100
seed: 5150
simulation: {}
batch_size: null
workers: null
