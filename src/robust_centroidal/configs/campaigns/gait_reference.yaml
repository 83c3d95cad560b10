# The paper's study with one change to the pipeline: the SCP tracks the gait's own reference (CoM
# over the supports, zero angular momentum) instead of the whole-body warm start's centroidal
# trajectory, which it still starts from. The DDP warm start's motion is gentle; tracking it, the
# nominal plans rarely load the friction cones and the robust plans barely differ from them.
name: gait_reference
gaits: [solo12_trot, solo12_bound]
planners:
  - {name: nominal, mode: nominal, overrides: {wholebody: {scp_reference: gait}}}
  - {name: stochastic, mode: stochastic, overrides: {wholebody: {scp_reference: gait}}}
scenarios: [flat, debris]
trials: 100
seed: 2022
simulation: {}
batch_size: null
workers: null
