# Receding-horizon centroidal MPC in the simulation loop (controller mpc, tracked by the
# whole-body QP) against the paper's joint PD. Arms (planner, controller): nominal+pd and
# stochastic+pd (the offline plans replayed), nominal+mpc (nominal MPC on the nominal plan),
# stochastic+smpc (stochastic MPC, backed-off pyramids, on the stochastic plan) and
# stochastic+smpc_adapt (the same, moving each swing foot's next touch-down by a capture-point
# rule); nominal+mpc_bounded (nominal MPC that solves a softened reachability QP where the hard
# one is infeasible, `reachability: fallback`, and bounds each stance foot's normal force by the
# weight, `max_normal_force: 1.0`). A controller arm's `planners` pairs it with those planners
# only. Common random numbers: trial i meets the same push and debris in every arm.
name: closed_loop
gaits: [solo12_trot, solo12_bound]
planners: [nominal, stochastic]
controllers:
  - pd
  - {name: mpc, controller: mpc, options: {mode: nominal}, planners: [nominal]}
  - name: mpc_bounded
    controller: mpc
    options: {mode: nominal, reachability: fallback, max_normal_force: 1.0}
    planners: [nominal]
  - {name: smpc, controller: mpc, options: {mode: stochastic}, planners: [stochastic]}
  - name: smpc_adapt
    controller: mpc
    options: {mode: stochastic, footholds: adapt}
    planners: [stochastic]
scenarios: [flat, debris]
trials: 100
seed: 2022
simulation: {}
batch_size: null
workers: null
