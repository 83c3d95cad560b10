"""Time one trial per physics engine: wall time, control steps per second, real-time factor.

Usage::

    .venv/bin/python benchmarks/sim.py [plan.npz] [--scenario flat|debris] [--seed 3]
        [--repeat 5] [--engines pybullet mujoco] [--controller pd] [--json]

Without a plan file, a synthetic standing plan of 165 knots (1.65 s, the paper's horizon) is used.
Each repeat is a complete trial (a fresh world: robot load, floor, debris, rollout, metrics);
the engines' repeats alternate, so that both see the same load of a shared machine. The best
and the median of the repeats are printed, with the process CPU time (wall time on a shared
machine includes other processes' load). The real-time factor is simulated time over wall time
(``> 1``: faster than real time).
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

from robust_centroidal.config.scenario import ENGINE_NAMES
from robust_centroidal.control import make_controller
from robust_centroidal.plans.file_format import load_plan
from robust_centroidal.robot.model import load_robot
from robust_centroidal.sim import run_trial, scenario_for
from robust_centroidal.sim.synthetic import standing_plan

PAPER_KNOTS = 165


def _timed(plan, scenario, seed: int, controller: str) -> tuple[float, float, object]:
    spec = make_controller(controller, None, kp=scenario.kp, kd=scenario.kd)
    start, start_cpu = time.perf_counter(), time.process_time()
    result = run_trial(plan, scenario, seed, controller=spec)
    return time.perf_counter() - start, time.process_time() - start_cpu, result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("plan", nargs="?", help="whole-body plan .npz (default: synthetic stand)")
    parser.add_argument("--scenario", default="flat", choices=("flat", "debris"))
    parser.add_argument("--seed", type=int, default=3)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--engines", nargs="+", default=list(ENGINE_NAMES), choices=ENGINE_NAMES)
    parser.add_argument("--controller", default="pd")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()

    if args.plan:
        plan = load_plan(args.plan, whole_body=True)
        label = args.plan
    else:
        plan = standing_plan(load_robot("solo12"), n_intervals=PAPER_KNOTS)
        label = f"synthetic standing plan, {PAPER_KNOTS} knots"
    base = scenario_for(plan.gait_type or "trot", args.scenario, plan.robot)
    scenarios = {e: base.with_(engine=e) for e in args.engines}
    for scenario in scenarios.values():  # warm-up: imports, robot model and mesh caches
        _timed(plan, scenario, args.seed, args.controller)
    runs: dict[str, list[tuple[float, float, object]]] = {e: [] for e in args.engines}
    for _ in range(args.repeat):
        for engine, scenario in scenarios.items():
            runs[engine].append(_timed(plan, scenario, args.seed, args.controller))
    out = {"plan": label, "scenario": base.name, "seed": args.seed, "engines": {}}
    for engine, timings in runs.items():
        wall = [t for t, _, _ in timings]
        result = timings[-1][2]
        steps = result.metrics["n_steps"]
        sim_time = steps * base.sim_dt
        out["engines"][engine] = {
            "steps": steps,
            "simulated_s": sim_time,
            "fell": result.fell,
            "wall_best_s": min(wall),
            "wall_median_s": statistics.median(wall),
            "cpu_best_s": min(c for _, c, _ in timings),
            "real_time_factor_best": sim_time / min(wall),
            "real_time_factor_median": sim_time / statistics.median(wall),
            "slippage": result.metrics["slippage"],
            "tracking_cost": result.metrics["tracking_cost"],
        }
    if args.json:
        print(json.dumps(out, indent=2))
        return
    print(f"plan: {label}; scenario {base.name}, seed {args.seed}, controller {args.controller}")
    for engine, r in out["engines"].items():
        print(
            f"{engine}: {r['steps']} steps = {r['simulated_s']:.3f} s simulated, fell={r['fell']}; "
            f"wall best {r['wall_best_s']:.3f} s, median {r['wall_median_s']:.3f} s "
            f"({args.repeat} runs), CPU best {r['cpu_best_s']:.3f} s; real-time factor "
            f"{r['real_time_factor_best']:.2f} (best), {r['real_time_factor_median']:.2f} "
            f"(median); slippage {r['slippage']:.4f} m, tracking cost {r['tracking_cost']:.4g}"
        )


if __name__ == "__main__":
    main()
