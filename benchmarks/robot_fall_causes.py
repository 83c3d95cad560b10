"""Why a robot's trot falls: per seed and arm, the fall time, the part of the fall rule met, the
push's start and its size over the floor's friction capacity (mu m g).

The stochastic whole-body trot of ``--robot`` (``uncertainty.mu_sigma`` ``--mu-sigma``) in its
``flat`` scenario with the push, the arms of ``benchmarks/robots.py --fall-rates``, seeds
``--first-seed .. --first-seed + --seeds - 1``, one trial at a time; then per arm the falls
before and after the push and the falls under pushes below and above twice the friction
capacity. Each trial's line also counts its failed QP steps (``wbc`` status 1).

    python benchmarks/robot_fall_causes.py --robot anymal --seeds 40 --arms pd wbc smpc_robust_cone
    python benchmarks/robot_fall_causes.py --first-seed 200 --arms pd wbc wbc_relaxed \
        smpc_robust_cone smpc_robust_cone_relaxed
"""

from __future__ import annotations

import argparse
from collections import Counter

import numpy as np

from arms import fall_cause, push_capacity_ratio
from robots import FALL_ARMS, _bullet_to_stderr
from robust_centroidal.config.field_paths import apply_planner_overrides
from robust_centroidal.config.planner import load_config
from robust_centroidal.control import make_controller
from robust_centroidal.control.wbc import QP_FAILED
from robust_centroidal.pipeline import plan_motion
from robust_centroidal.robot.model import load_robot
from robust_centroidal.sim import run_trial, scenario_for


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="anymal")
    parser.add_argument("--seeds", type=int, default=40)
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--arms", nargs="+", default=["pd", "wbc", "smpc_robust_cone"])
    parser.add_argument("--mu-sigma", type=float, default=0.05)
    args = parser.parse_args()
    overrides = {"uncertainty": {"mu_sigma": args.mu_sigma}} if args.mu_sigma else {}
    config = apply_planner_overrides(load_config(f"{args.robot}_trot"), overrides)
    plan = plan_motion(config, mode="stochastic", whole_body=True).plan
    mass = load_robot(args.robot).mass
    base = scenario_for(plan.gait_type, "flat", plan.robot)
    rule = {"sim_dt": base.sim_dt, "fall_contact_time": base.fall_contact_time}
    by = {a[0]: a for a in FALL_ARMS}
    rows = []
    for seed in range(args.first_seed, args.first_seed + args.seeds):
        for arm in args.arms:
            _, controller, options, gain = by[arm]
            sc = base.with_(kp=gain * base.kp, kd=gain * base.kd)
            spec = make_controller(controller, options, kp=sc.kp, kd=sc.kd)
            with _bullet_to_stderr():
                r = run_trial(plan, sc, seed, controller=spec)
            m = r.metrics
            cause = fall_cause(r.series, m["fall_time"], rule) if m["fell"] else None
            ratio = push_capacity_ratio(r.push.force, sc.friction, mass)
            failed = int(np.count_nonzero(np.asarray(r.series.get("qp_status", [])) == QP_FAILED))
            rows.append((arm, seed, m["fall_time"], cause, r.push.start, ratio))
            when = f"{m['fall_time']:.2f} s ({cause})" if cause else "completed"
            print(f"seed {seed:3d} {arm:<24} {when:<18} push at {r.push.start:.2f} s, "
                  f"{ratio:.2f} x mu m g, {failed} failed QP steps", flush=True)  # fmt: skip
    print(f"\n{args.robot}, {args.seeds} seeds: falls (before / after the push; by cause; "
          "under pushes below / above 2 x mu m g)")  # fmt: skip
    for arm in args.arms:
        mine = [r for r in rows if r[0] == arm]
        fell = [r for r in mine if r[3] is not None]
        early = sum(r[2] < r[4] for r in fell)
        low = [r for r in mine if r[5] < 2.0]
        low_f = sum(r[3] is not None for r in low)
        causes = dict(Counter(r[3] for r in fell))
        print(
            f"{arm:<18} {len(fell):3d} / {len(mine)}: {early} / {len(fell) - early}; {causes}; "
            f"{low_f} / {len(low)} below, {len(fell) - low_f} / {len(mine) - len(low)} above"
        )


if __name__ == "__main__":
    main()
