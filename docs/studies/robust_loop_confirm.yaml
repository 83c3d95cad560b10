# The 100-trials-per-cell check of the best robust closed loop of docs/studies/closed_loop.md
# (the stochastic MPC on the inscribed backed-off pyramid, robust_loop_cone.yaml) against joint PD
# on the same stochastic plans:
#   robust-centroidal campaign docs/studies/robust_loop_confirm.yaml --out confirm.sqlite
#   python benchmarks/arms.py confirm.sqlite --checks --by-push \
#       --pair stochastic+pd stochastic+smpc_robust_cone
# Seed 7919 was used for no design decision and no earlier study (the arm was chosen on
# robust_loop_cone's seeds 8191, 9001 and 31337, 20 trials per cell each). Claims written down
# before it ran, from those three seeds: (1) smpc_robust_cone's total slip is at most 1.5x pd's
# in every cell; (2) outside the push window smpc_robust_cone slips no more than pd in any cell
# (paired 95 % interval of the improvement not below 0); (3) the two arms' falls summed over the
# cells do not differ by more than chance (falls 32 vs 31 of 240 on the three seeds), and in every
# cell both fall more often than the issue's goals (trot 2, bound 5 per 100): the falls are the
# pushes that exceed the floor's friction; (4) smpc_robust_cone's floor_violation_rate is 0 in
# every cell.
name: robust_loop_confirm
gaits: [solo12_trot, solo12_bound]
planners:
  - {name: stochastic, mode: stochastic, overrides: {uncertainty: {mu_sigma: 0.05}}}
controllers:
  - {name: pd, controller: pd}
  - name: smpc_robust_cone
    controller: mpc
    options:
      mode: stochastic
      sigma0: plan
      wbc: {cone: backed_off, friction_scale: 0.7071067811865476}
scenarios: [flat, debris]
trials: 100
seed: 7919
