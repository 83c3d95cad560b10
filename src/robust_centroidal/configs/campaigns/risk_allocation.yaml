# Optimized risk allocation (the paper's Remark 1; docs/studies/risk_allocation.md). The paper's
# open-loop Monte Carlo study (joint PD, eq. 19, flat ground and debris, the paper's pushes) of
# three planners: nominal, stochastic (the paper's split of each friction chance constraint's risk
# over its faces, equal by Boole, eq. 9-10) and stochastic_ora (the faces' risks chosen by the SCP,
# uncertainty.risk_allocation: optimized; the same guarantee per (knot, foot)). Common random
# numbers: trial i meets the same push and debris in every arm.
# Seeds: no design choice of the allocation was tuned on trials (its solver settings were chosen on
# the SCP solves of the solo12 trot, bound and pace, docs/decisions/risk_allocation.md); seed 26 is
# used by no other study.
name: risk_allocation
gaits: [solo12_trot, solo12_bound]
planners:
  - nominal
  - stochastic
  - {name: stochastic_ora, mode: stochastic, overrides: {uncertainty: {risk_allocation: optimized}}}
scenarios: [flat, debris]
trials: 100
seed: 26
simulation: {}
batch_size: null
workers: null
