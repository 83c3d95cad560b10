# The paper's study under two controllers: the joint PD of eq. (19) (the paper's set-up), and the
# whole-body inverse-dynamics QP that executes each plan's own feedback policy u = v + K (x - s)
# (controller wbc; nominal plans get TV-LQR gains of the same design at load). Arms: (planner,
# controller) = nominal+pd, nominal+wbc, stochastic+pd, stochastic+wbc; trial i meets the same
# push and debris under all four (common random numbers). `report --baseline nominal+wbc
# --compare stochastic+wbc` compares the planners under the closed loop.
name: feedback
gaits: [solo12_trot, solo12_bound]
planners: [nominal, stochastic]
controllers: [pd, wbc]
scenarios: [flat, debris]
trials: 100
seed: 2022
simulation: {}
batch_size: null
workers: null
