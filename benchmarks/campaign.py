"""Time a Monte Carlo campaign of the paper's shape: wall time, trials/s, parallel efficiency.

Usage::

    .venv/bin/python benchmarks/campaign.py [--trials 100] [--workers 2] [--synthetic]
        [--executor local|ray|serial] [--sample 8] [--spec paper] [--keep DIR] [--quiet]

The campaign (default: the shipped ``paper`` spec, 2 gaits x 2 planners x 2 scenarios x
``--trials``) runs into a temporary folder, planning included. ``--synthetic`` plans standing
motions instead of running the planners (for a machine without the whole-body stage).

Parallel efficiency = serial time per trial / (workers x parallel time per trial). The serial
time is measured on ``--sample`` trials of the campaign's own plans and cells, run one after the
other in this process with the same work as a worker (simulate, save the series), per control
step (a trial that falls stops early) times the campaign's mean steps per trial; the parallel time
per trial is the campaign's wall time less its planning time, over the trials. On a shared
machine other processes' load lowers it: the CPU share the campaign obtained and its CPU work
efficiency (serial CPU time / the workers' CPU time) are printed too.
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import tempfile
import time
from pathlib import Path

from robust_centroidal.campaign import (
    CampaignStore,
    campaign_status,
    default_planner,
    format_status,
    load_campaign_spec,
    run_campaign,
    synthetic_planner,
    trial_seed,
    whole_body_available,
)
from robust_centroidal.campaign.executor import BatchTask, quiet_import_pybullet, run_batch


def parse_args() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--spec", default="paper", help="campaign spec name or YAML path")
    parser.add_argument("--trials", type=int, default=100, help="trials per cell")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--executor", default="local", choices=("local", "ray", "serial"))
    parser.add_argument("--synthetic", action="store_true", help="standing plans, no planners")
    parser.add_argument("--sample", type=int, default=16, help="trials timed serially")
    parser.add_argument("--keep", type=Path, help="write the results here instead of a temp dir")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    return parser.parse_args()


def serial_sample(spec, summary, n: int, scratch: Path) -> tuple[float, float]:
    """Wall and CPU time per simulated control step of ``n`` trials run one by one here.

    The trials are spread over the cells and trial indices; one warm-up trial (imports, robot
    model, plan cache) is not counted. Per step, because a trial that falls ends early.
    """
    plans = {(p.gait, p.planner): p for p in summary.plans if p.status != "error"}
    cells = [c for c in spec.cells() if (c.gait.name, c.planner.name) in plans]
    quiet_import_pybullet()

    def task(k: int) -> BatchTask:
        cell = cells[k % len(cells)]
        gait, planner, arm = cell.gait, cell.planner, cell.controller
        plan = plans[(gait.name, planner.name)]
        index = (k * 37) % spec.trials
        return BatchTask(
            campaign=spec.name,
            gait=gait.name,
            planner=planner.name,
            scenario=spec.scenario(gait, cell.scenario, cell.point),
            config_hash=plan.config_hash,
            plan_path=str(plan.path),
            trials=((index, trial_seed(spec.seed, index)),),
            series_dir=str(scratch / f"{gait.name}_{planner.name}_{arm.name}_{cell.scenario}"),
            controller=arm.name,
            controller_type=arm.controller,
            controller_options=dict(arm.options),
            point=cell.point.key,
        )

    run_batch(task(0))
    steps = 0
    start, start_cpu = time.perf_counter(), time.process_time()
    for k in range(n):
        steps += sum(t.metrics.get("n_steps", 0) for t in run_batch(task(k)).trials)
    return (time.perf_counter() - start) / steps, (time.process_time() - start_cpu) / steps


def campaign_steps(db: Path, name: str) -> int:
    """Control steps simulated by the campaign's trials."""
    with CampaignStore(db, create=False) as store:
        return sum(int(r["n_steps"] or 0) for r in store.trials(name))


def report(args, summary, serial: tuple[float, float], steps: int, cpu: dict) -> None:
    n = summary.ran
    trials_wall = summary.wall_s - summary.planning_s
    serial_s, serial_cpu = (per_step * steps / n for per_step in serial)
    parallel_s = trials_wall / n
    efficiency = serial_s / (summary.workers * parallel_s)
    print(
        f"campaign {summary.name}: {n} trials ({summary.trials_per_cell} per cell), "
        f"{summary.executor} executor, {summary.workers} workers, batches {summary.batch_sizes}"
    )
    print(f"planner: {'synthetic standing plans' if args.synthetic else 'default pipeline'}")
    print(f"outcomes: {summary.counts}")
    print(f"wall time, planning included: {summary.wall_s:.1f} s ({summary.wall_s / 60:.2f} min)")
    print(f"planning: {summary.planning_s:.1f} s; trials: {trials_wall:.1f} s")
    print(f"throughput: {n / summary.wall_s:.2f} trials/s overall, {n / trials_wall:.2f} trials/s")
    print(f"mean trial time in the workers: {summary.trial_runtime_s / n:.3f} s")
    print(
        f"serial time per trial ({args.sample} trials timed, weighted by the campaign's "
        f"{steps} steps): {serial_s:.3f} s (CPU {serial_cpu:.3f} s)"
    )
    print(f"parallel time per trial: {parallel_s:.3f} s")
    print(f"parallel efficiency: {100 * efficiency:.1f} %")
    if cpu["workers"] > 0:
        share = (cpu["workers"] + cpu["main"]) / (summary.workers * summary.wall_s)
        work = serial_cpu * n / cpu["workers"]
        print(
            f"CPU: workers {cpu['workers']:.1f} s, main process {cpu['main']:.1f} s; CPU share "
            f"obtained {100 * share:.0f} % of {summary.workers} cores (less: other load); "
            f"CPU work efficiency {100 * work:.1f} %"
        )
    print(f"load average before / after: {cpu['load_before']:.2f} / {cpu['load_after']:.2f}")


def main() -> int:
    args = parse_args()
    if not args.synthetic and not whole_body_available():
        print("whole-body planning is not available: run with --synthetic", file=sys.stderr)
        return 2
    spec = load_campaign_spec(args.spec).with_trials(args.trials)
    planner = synthetic_planner if args.synthetic else default_planner
    with tempfile.TemporaryDirectory(prefix="campaign_bench_") as tmp:
        root = args.keep or Path(tmp)
        db = root / "results.sqlite"
        load_before = os.getloadavg()[0]
        children = resource.getrusage(resource.RUSAGE_CHILDREN)
        main_cpu = time.process_time()
        summary = run_campaign(
            spec,
            db,
            workers=args.workers,
            executor=args.executor,
            planner=planner,
            progress=not args.quiet,
        )
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = {
            "workers": after.ru_utime + after.ru_stime - children.ru_utime - children.ru_stime,
            "main": time.process_time() - main_cpu,
            "load_before": load_before,
            "load_after": os.getloadavg()[0],
        }
        serial = serial_sample(spec, summary, args.sample, Path(tmp) / "serial")
        report(args, summary, serial, campaign_steps(db, spec.name), cpu)
        if args.keep:
            print(format_status(campaign_status(db)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
