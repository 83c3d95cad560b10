# The knee clearance of the whole-body DDP (wholebody.weights.knee_clearance) on the bound, where
# every fall before the push was the plan's knee graze held on the floor past the fall rule's
# 20 ms (docs/studies/closed_loop.md). The stochastic bound (mu_sigma 0.05) with and without it,
# under pd and the stochastic MPC on the inscribed pyramid:
#   robust-centroidal campaign docs/studies/knee_clearance.yaml --out knee.sqlite
#   python benchmarks/arms.py knee.sqlite --fall-causes \
#       --pair stochastic+pd stochastic_knee+pd \
#       --pair stochastic+smpc_robust_cone stochastic_knee+smpc_robust_cone
# Chosen before any trial, by rule: the height is the knee's rounded end's radius from the
# collision mesh (Solo12 13.5 mm), the weight that of the swing-foot task (Table 1, 1e6).
# Looked at on trial seeds 0-19 of the bound on debris only (pre-push leg falls 1 -> 0 for both
# arms). Seed 4711 was used for nothing else. Claims written before it ran: (1) falls before the
# push, summed over both arms and scenarios, are fewer with the knee clearance; (2) each arm's
# falls summed over the scenarios are no more with it; (3) pd's total slip changes by less than
# 10 % in each scenario (paired).
name: knee_clearance
gaits: [solo12_bound]
planners:
  - {name: stochastic, mode: stochastic, overrides: {uncertainty: {mu_sigma: 0.05}}}
  - name: stochastic_knee
    mode: stochastic
    overrides:
      uncertainty: {mu_sigma: 0.05}
      wholebody: {weights: {knee_clearance: 1.0e6}}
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
seed: 4711
