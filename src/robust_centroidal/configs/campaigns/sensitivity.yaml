# Where does robust planning help? The paper's study over the axes a user controls, pd arms.
#   sweep 0 (both gaits): push sigma 0 / 3.87 / 7.5 / 15 N x simulation friction 0.3 / 0.4 / 0.6
#     (3.87 N is what the authors' published code draws, N(0, 15 I) N; 15 N the paper's text);
#   sweep 1 (trot only): step length 0.12 (the shipped trot) / 0.2 / 0.28 m at the paper's
#     push (15 N) and friction (0.4) (the 0.12 m trot loads its cones to at most 0.33 of mu).
# A product of all three axes would be 36 points per gait (288 cells); this is 15 points,
# 108 cells (12 x 2 gaits x 2 planners x 2 scenarios + 3 x 2 x 2) and 8 plans (the push and
# friction points share each gait's two plans; the 0.12 m trot plans are those of sweep 0).
# Trials: 50 per cell = 5400 trials. A pd trial of the 1.65 s plans takes about 0.3 s on a
# quiet core (plus ~0.05 s to save it): 5400 x 0.33 s / 2 workers = 15 min, the 8 plans (2-10 s
# each) made in the main process while the workers simulate -- half the 30 min budget, left as
# margin for slower machines. Measured here under load (load average ~4 on 2 cores):
# `--set trials=3` ran 324 trials in 166 s wall with 2 workers (0.51 s per trial; 1.0 s of
# worker time each), which would make 46 min at 50 trials on a machine that busy.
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
