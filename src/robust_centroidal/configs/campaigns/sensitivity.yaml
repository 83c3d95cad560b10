# Where does robust planning help? The paper's study over the axes a user controls, pd arms.
#   sweep 0 (both gaits): push sigma 0 / 3.87 / 7.5 / 15 N x simulation friction 0.3 / 0.4 / 0.6
#     (3.87 N is what the authors' published code draws, N(0, 15 I) N; 15 N the paper's text);
#   sweep 1 (trot only): step length 0.12 (the shipped trot) / 0.2 / 0.28 m at the paper's
#     push (15 N) and friction (0.4): longer steps load the trot's friction cones more.
# A product of all three axes for both gaits would be 72 points (576 cells); this is 15 points,
# 108 cells (12 x 2 gaits x 2 planners x 2 scenarios + 3 x 2 x 2) and 8 plans (the push and
# friction points share each gait's two plans; the 0.12 m trot plans are those of sweep 0).
# Trials: 50 per cell = 5400 trials. Measured with pd on a 2-core machine under load, a 1.65 s
# trial takes 0.40-0.49 s plus about 0.05 s to save (0.28 s on a quiet one): 5400 x 0.5 s /
# 2 workers = 22.5 min, and each of the 8 plans 2-4 s in the main process, overlapped with the
# trials -- within 30 min even under load.
name: sensitivity
gaits: [solo12_trot, solo12_bound]
planners: [nominal, stochastic]
controllers: [pd]
scenarios: [flat, debris]
sweep:
  - simulation.push_sigma: [0.0, 3.87, 7.5, 15.0]
    simulation.friction: [0.3, 0.4, 0.6]
  - gaits: [solo12_trot]
    gait.step_length: [0.12, 0.2, 0.28]
sweep_mode: product
trials: 50
seed: 2022
simulation: {}
batch_size: null
workers: null
