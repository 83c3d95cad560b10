# Trials 0-29 of nominal+pd, trot, flat on the tuning seed 77 (docs/decisions/closed_loop_robustness.md):
#   robust-centroidal campaign docs/decisions/pd_falls_seed77.yaml --out pd77.sqlite --workers 1
name: pd77
gaits: [solo12_trot]
planners: [nominal]
controllers: [pd]
scenarios: [flat]
trials: 30
seed: 77
