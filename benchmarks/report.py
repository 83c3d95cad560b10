"""Time a campaign report with 100 trials per cell: the Markdown and the self-contained HTML.

Usage::

    .venv/bin/python benchmarks/report.py [--db results.sqlite] [--trials 100] [--simulate 2]

With ``--db`` the report of that database is timed (e.g. ``reproduce``'s). Without it, a study
of the paper's shape is made first (not timed): solo12 trot and bound, nominal and stochastic,
flat and debris, with the campaign runner's synthetic standing planner and ``--simulate`` real
PyBullet trials per cell (full-length gaits, real trial files); each cell is then filled up to
``--trials`` rows by copying those trials (trial files hard-linked under their own names, so
every row has its own file to read, and the metrics scaled by seeded log-normal noise, so the
paired statistics have work to do).

Each format is timed from the database to the written folder (``build_report(...,
format=...)``, the figures included), best of ``--repeat`` runs after one warm-up run (imports,
fonts, robot meshes). The target is an HTML report of 100 trials per cell in <= 20 s.
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from robust_centroidal.campaign import CampaignStore, run_campaign, synthetic_planner
from robust_centroidal.campaign.store import METRIC_NAMES, TrialRow
from robust_centroidal.reporting import build_report

SPEC = {
    "name": "report_bench",
    "gaits": ["solo12_trot", "solo12_bound"],
    "planners": ["nominal", "stochastic"],
    "scenarios": ["flat", "debris"],
    "seed": 3,
    "simulation": {"push_sigma": 5.0},
}


def _link(src: Path, dst: Path) -> None:
    dst.parent.mkdir(parents=True, exist_ok=True)
    try:
        os.link(src, dst)
    except OSError:
        shutil.copyfile(src, dst)


def make_study(root: Path, trials: int, simulate: int) -> Path:
    """A study database of ``trials`` rows per cell, ``simulate`` of them simulated."""
    db = root / "results.sqlite"
    spec = {**SPEC, "trials": simulate}
    start = time.perf_counter()
    run_campaign(spec, db, executor="local", planner=synthetic_planner, progress=False)
    print(f"simulated {simulate} trials per cell in {time.perf_counter() - start:.1f} s")
    rng = np.random.default_rng(0)
    with CampaignStore(db) as store:
        simulated = store.trials(SPEC["name"])
        rows = []
        for r in simulated:
            for i in range(int(r["trial"]) + simulate, trials, simulate):
                rel = None
                if r["series_path"]:  # an error row has no trial file
                    rel = Path(r["series_path"]).with_name(f"trial_{i:05d}.npz")
                    _link(root / r["series_path"], root / rel)
                scale = float(rng.lognormal(0.0, 0.2))
                metrics = {
                    m: (r[m] * scale if isinstance(r[m], float) and m != "fall_time" else r[m])
                    for m in METRIC_NAMES
                }
                rows.append(
                    TrialRow(
                        SPEC["name"], r["gait"], r["planner"], r["scenario"], i,
                        int(r["seed"]) + i, r["status"], r["config_hash"], r["version"],
                        metrics=metrics, error=r["error"], runtime_s=r["runtime_s"],
                        series_path=rel and str(rel), controller=r["controller"],
                    )
                )  # fmt: skip
        store.insert_trials(rows)
        stored = store.campaign(SPEC["name"])["spec"]
        store.save_campaign(SPEC["name"], {**stored, "trials": trials}, simulated[0]["version"])
    return db


def _time(db: Path, out: Path, fmt: str, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        shutil.rmtree(out, ignore_errors=True)
        start = time.perf_counter()
        build_report(db, out, format=fmt)
        best = min(best, time.perf_counter() - start)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--db", type=Path, help="campaign database (default: make a study)")
    parser.add_argument("--trials", type=int, default=100, help="trials per cell of the study")
    parser.add_argument("--simulate", type=int, default=2, help="simulated trials per cell")
    parser.add_argument("--repeat", type=int, default=2)
    parser.add_argument(
        "--formats",
        nargs="+",
        choices=("md", "html", "both"),
        default=["md", "html", "both"],
        help="the formats to time (the first is also the warm-up's)",
    )
    args = parser.parse_args()

    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        db = args.db or make_study(root / "study", args.trials, args.simulate)
        with CampaignStore(db, read_only=True) as store:
            n = len(store.trials())
        out = root / "report"
        build_report(db, out, format=args.formats[0])  # warm-up
        times = {fmt: _time(db, out, fmt, args.repeat) for fmt in args.formats}
        timed = ", ".join(f"{fmt} {t:.2f} s" for fmt, t in times.items())
        html = out / "index.html"
        size = f"; index.html {html.stat().st_size / 1e6:.1f} MB" if html.exists() else ""
        print(f"{db}: {n} trial rows")
        print(f"report build (best of {args.repeat}): {timed}{size}")


if __name__ == "__main__":
    main()
