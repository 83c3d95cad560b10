# The floor check of docs/studies/closed_loop.md: stochastic+wbc_robust of the robust_loop spec
# under the authors' effective pushes (the lateral N(0, 15 I) of their published code):
#   robust-centroidal campaign docs/studies/robust_loop_floor.yaml --out floor.sqlite \
#       --trials 5 --workers 1 --set simulation.push_sigma=3.87
# (the paper's 15 N is the robust_loop study itself). Seed 5150: robust_loop's evaluation seed.
name: robust_loop_floor
gaits: [solo12_trot, solo12_bound]
planners:
  - {name: stochastic, mode: stochastic, overrides: {uncertainty: {mu_sigma: 0.05}}}
controllers:
  - {name: wbc_robust, controller: wbc, options: {cone: backed_off}}
scenarios: [flat, debris]
trials: 50
seed: 5150
