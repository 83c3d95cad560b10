"""Where the slip outside the push happens: on the feet the plan has in swing or in stance.

For every cell of a campaign database and every pair of arms (``planner+controller``), over the
trials both arms completed, the slip outside the push window (the ``slippage_outside_push``
metric, from the trial files' ``slip_increments`` and ``push_force``) split by foot group (front:
feet whose name starts with ``F``; hind: the others) and by the plan's contact state at that
sample (swing: the foot touched something before, or after, its planned stance). Paired
improvement of the second arm over the first with the 95 % interval of the sign-flip test
(``robust_centroidal.stats.paired_test``), as `report` and `benchmarks/arms.py` give them.

    python benchmarks/swing_slip.py DB --pair stochastic+pd stochastic+smpc_robust_cone
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from arms import arm_of
from robust_centroidal.campaign.store import plans_dir
from robust_centroidal.metrics import push_window
from robust_centroidal.reporting.data import read_trials
from robust_centroidal.reporting.tables import paired_values
from robust_centroidal.stats import compare_paired

PARTS = ("front, plan's swing", "front, plan's stance", "hind, plan's swing", "hind, plan's stance")


def split_slip(path: Path, stance: np.ndarray, front: np.ndarray) -> np.ndarray:
    """Slip outside the push [4] of one trial file by :data:`PARTS` (``stance`` [N, n_f] the
    plan's contact schedule, ``front`` [n_f] bool)."""
    with np.load(path) as data:
        meta = json.loads(str(data["meta"]))
        inc = np.asarray(data["slip_increments"], dtype=float)  # [T, n_f]
        push = np.asarray(data["push_force"], dtype=float)
    sc = meta["scenario"]
    dt = float(sc["sim_dt"])
    planned = np.repeat(stance, int(round(float(meta["plan_dt"]) / dt)), axis=0)
    T = inc.shape[0]
    if planned.shape[0] < T:  # the trial's extra time after the plan: the final stance
        planned = np.vstack([planned, np.repeat(planned[-1:], T - planned.shape[0], axis=0)])
    planned = planned[:T]
    outside = inc * ~push_window(push, dt, float(sc["push_recovery_time"]))[:, None]
    out = []
    for group in (front, ~front):
        for in_stance in (False, True):
            out.append(float(outside[(planned == in_stance) & group[None, :]].sum()))
    return np.array(out)


def with_parts(rows: list[dict], db: Path) -> list[dict]:
    """Copies of the completed rows with the :data:`PARTS` of their trial files as metrics."""
    schedules: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    out = []
    for r in rows:
        if r["status"] != "ok" or not r.get("series_path"):
            continue
        key = r["config_hash"]
        if key not in schedules:
            with np.load(plans_dir(db) / f"{key}.npz") as plan:
                front = np.array([str(f).startswith("F") for f in plan["feet"]])
                schedules[key] = (np.asarray(plan["contact_active"], dtype=bool), front)
        parts = split_slip(db.parent / r["series_path"], *schedules[key])
        out.append({**r, **dict(zip(PARTS, parts.tolist(), strict=True))})
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("db", type=Path)
    parser.add_argument("--campaign", help="campaign name (default: the database's only one)")
    parser.add_argument("--pair", nargs=2, action="append", required=True, metavar=("A", "B"))
    args = parser.parse_args()
    rows = with_parts(read_trials(args.db, args.campaign), args.db)
    cells = sorted({(r["gait"], r["scenario"]) for r in rows})
    for a, b in args.pair:
        for gait, scenario in cells:
            base, comp = arm_of(a), arm_of(b)
            pairs = {part: paired_values(rows, gait, scenario, part, base, comp) for part in PARTS}
            n = len(pairs[PARTS[0]].baseline)
            if n < 2:
                continue
            print(f"{gait} {scenario}: {b} against {a}, {n} pairs, slip outside the push [m]")
            for part, p in pairs.items():
                c = compare_paired(p.baseline, p.compare)
                print(
                    f"  {part:<22} {c.baseline:.4f} -> {c.compare:.4f} "
                    f"({-c.mean_difference:+.4f} m; improvement {c.ci_low:+.1f} to "
                    f"{c.ci_high:+.1f} %, p = {c.p_value:.3g})"
                )


if __name__ == "__main__":
    main()
