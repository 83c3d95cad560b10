# The inscribed-pyramid check of docs/studies/closed_loop.md: the robust arms of robust_loop with
# their tracking QP's backed-off pyramid at friction_scale 1/sqrt(2) (every face at mu / sqrt 2:
# the largest pyramid inside the cone of mu, so no commanded force of the robust set lies outside
# the plan's friction cone; PyBullet's friction is a cone), beside the same arms on the plan's
# (outer) pyramid, the hand-tuned margin and pd:
#   robust-centroidal campaign docs/studies/robust_loop_cone.yaml --out cone.sqlite --trials 20
#   python benchmarks/arms.py cone.sqlite --checks \
#       --pair stochastic+wbc_robust stochastic+wbc_robust_cone \
#       --pair stochastic+smpc_robust stochastic+smpc_robust_cone
# The scale is the geometry's (1/sqrt 2), chosen before any trial and tuned on no seed. Seed 8191
# was used for no design decision and for no earlier study (robust_loop evaluates on 5150, its
# choices were tuned on 77). Seed 8191 ran first; before the second held-out seed 9001 ran
# (--set seed=9001) these claims were written down to be checked on it: (1) smpc_robust_cone slips
# less in total than smpc_robust (paired interval above 0 in at least two cells) and falls no more
# often (summed over the cells); (2) wbc_robust_cone slips less in total than wbc_robust and falls
# more often; (3) smpc_robust_cone's total slip is at most 1.5x pd's in every cell.
# After 8191 and 9001, before a third held-out seed 31337 ran (--set seed=31337): (A)
# smpc_robust_cone falls no more often than smpc_robust after the push starts (summed over the
# cells); (B) smpc_robust_cone's total slip is at most 1.5x pd's in every cell; (C)
# wbc_robust_cone falls more often than wbc_robust.
name: robust_loop_cone
gaits: [solo12_trot, solo12_bound]
planners:
  - nominal
  - {name: stochastic, mode: stochastic, overrides: {uncertainty: {mu_sigma: 0.05}}}
controllers:
  - {name: pd, controller: pd, planners: [stochastic]}
  - name: wbc_margin
    controller: wbc
    options: {cone: margin, cone_margin: 0.15, cone_margin_unit: fz}
    planners: [nominal]
  - {name: wbc_robust, controller: wbc, options: {cone: backed_off}, planners: [stochastic]}
  - name: wbc_robust_cone
    controller: wbc
    options: {cone: backed_off, friction_scale: 0.7071067811865476}
    planners: [stochastic]
  - name: smpc_robust
    controller: mpc
    options: {mode: stochastic, sigma0: plan, wbc: {cone: backed_off}}
    planners: [stochastic]
  - name: smpc_robust_cone
    controller: mpc
    options:
      mode: stochastic
      sigma0: plan
      wbc: {cone: backed_off, friction_scale: 0.7071067811865476}
    planners: [stochastic]
scenarios: [flat, debris]
trials: 20
seed: 8191
