# A swing that ends with a vertical landing (gait.vertical_landing), against the MPC's excess slip
# outside the push on the bound on debris: 83 % of it is its front feet hitting the floor or a
# block early while the plan's swing still moves them forward 0.2-0.8 m/s a few mm above the
# floor (docs/studies/closed_loop.md). The stochastic plans (mu_sigma 0.05) with and without it,
# under pd and the stochastic MPC on the inscribed pyramid:
#   robust-centroidal campaign docs/studies/vertical_landing.yaml --out vl.sqlite
#   python benchmarks/arms.py vl.sqlite \
#       --pair stochastic+smpc_robust_cone stochastic_vl+smpc_robust_cone \
#       --pair stochastic+pd stochastic_vl+smpc_robust_cone --pair stochastic+pd stochastic_vl+pd
#   python benchmarks/swing_slip.py vl.sqlite --pair stochastic+smpc_robust_cone stochastic_vl+smpc_robust_cone
# Chosen before any trial, by rule: 0.2 (the horizontal motion ends at 80 % of the swing, where the
# bump is 26 mm high, about a debris block). Looked at on seed 1212 (bound debris, 20 trials:
# the MPC's front-foot swing slip 0.047 -> 0.033 m, p 0.02; falls 6 -> 2; outside the push
# +6.8 % [-3.3, +15.2]). Seed 6007 was used for nothing else. Claims written before it ran:
# (1) on the bound on debris stochastic_vl+smpc_robust_cone slips less outside the push than
# stochastic+smpc_robust_cone (paired interval above 0); (2) there it slips no more than
# stochastic+pd outside the push (the paired interval reaches 0 or above); (3) its falls summed
# over the four cells are no more than stochastic+smpc_robust_cone's; (4) on the trot its slip
# outside the push changes by less than 10 % in each scenario (paired point estimate).
name: vertical_landing
gaits: [solo12_trot, solo12_bound]
planners:
  - {name: stochastic, mode: stochastic, overrides: {uncertainty: {mu_sigma: 0.05}}}
  - name: stochastic_vl
    mode: stochastic
    overrides:
      uncertainty: {mu_sigma: 0.05}
      gait: {vertical_landing: 0.2}
controllers:
  - {name: pd, controller: pd}
  - name: smpc_robust_cone
    controller: mpc
    options:
      mode: stochastic
      sigma0: plan
      wbc: {cone: backed_off, friction_scale: 0.7071067811865476}
scenarios: [flat, debris]
trials: 50
seed: 6007
