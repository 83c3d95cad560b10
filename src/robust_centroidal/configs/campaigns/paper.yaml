# The Monte Carlo study of Gazar et al. 2022, §4.1: trot and bound, nominal vs stochastic SCP,
# flat ground and debris, 100 trials per cell with the same pushes for every planner (common
# random numbers: trial i has the seed trial_seed(seed, i) in every cell).
name: paper
gaits: [solo12_trot, solo12_bound]
planners: [nominal, stochastic]
scenarios: [flat, debris]
trials: 100
seed: 2022
simulation: {}        # ScenarioConfig overrides (all scenarios, or per scenario by name)
batch_size: null      # trials per task; null: about 1 s of simulation per task
workers: null         # worker processes; null: os.cpu_count()
