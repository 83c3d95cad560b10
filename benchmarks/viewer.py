"""Time the viewer's HTML export of a trot plan and of a trial, and print the page sizes.

Usage::

    .venv/bin/python benchmarks/viewer.py [plan.npz [trial.npz]] [--repeat 3]

Without files, the stochastic whole-body solo12 trot plan (165 knots, 1.65 s) is planned and a
debris trial (seed 3) of it simulated first (not timed). Export time is the time from the
in-memory plan or trial to the written page: scene construction (``build_scene``) plus
rendering (``export_html``), best of the repeats, after one warm-up export (imports, robot
meshes). The trial page shows the measured robot over the planned one (two sets of meshes).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from robust_centroidal.config.planner import load_config
from robust_centroidal.pipeline import plan_motion
from robust_centroidal.plans.file_format import load_plan
from robust_centroidal.sim import run_trial, scenario_for
from robust_centroidal.viewer import build_scene, export_html, load_trial, trial_from_result


def _time_export(label: str, make_scene, out: Path, repeat: int) -> None:
    export_html(make_scene(), out)  # warm-up
    best_build = best_total = float("inf")
    cpu = float("inf")
    for _ in range(repeat):
        start, start_cpu = time.perf_counter(), time.process_time()
        scene = make_scene()
        built = time.perf_counter()
        export_html(scene, out)
        end = time.perf_counter()
        best_build = min(best_build, built - start)
        best_total = min(best_total, end - start)
        cpu = min(cpu, time.process_time() - start_cpu)
    size = out.stat().st_size / 1e6
    print(
        f"{label}: {scene.n_frames} frames, export {best_total:.2f} s (scene {best_build:.2f} s, "
        f"render {best_total - best_build:.2f} s; CPU {cpu:.2f} s), page {size:.1f} MB"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("plan", nargs="?", help="whole-body plan .npz (default: plan the trot)")
    parser.add_argument("trial", nargs="?", help="trial .npz of that plan (default: simulate)")
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()

    if args.plan:
        plan = load_plan(args.plan)
    else:
        plan = plan_motion(load_config("solo12_trot"), mode="stochastic", whole_body=True).plan
    if args.trial:
        trial = load_trial(args.trial)
    else:
        trial = trial_from_result(run_trial(plan, scenario_for(plan.gait_type, "debris"), 3))

    with tempfile.TemporaryDirectory() as tmp:
        _time_export("plan", lambda: build_scene(plan), Path(tmp) / "plan.html", args.repeat)
        _time_export(
            "trial over its plan",
            lambda: build_scene(trial, plan=plan),
            Path(tmp) / "trial.html",
            args.repeat,
        )


if __name__ == "__main__":
    main()
