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
import sqlite3
from pathlib import Path

import numpy as np

from robust_centroidal.campaign.store import plans_dir
from robust_centroidal.metrics import push_window
from robust_centroidal.stats import paired_test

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
    ratio = int(round(float(meta["plan_dt"]) / dt))
    planned = np.repeat(stance, ratio, axis=0)
    T = inc.shape[0]
    if planned.shape[0] < T:  # the trial's extra time after the plan: the final stance
        planned = np.vstack([planned, np.repeat(planned[-1:], T - planned.shape[0], axis=0)])
    planned = planned[:T]
    outside = inc * ~push_window(push, dt, float(sc["push_recovery_time"]))[:, None]
    out = []
    for group in (front, ~front):
        for in_stance in (False, True):
            mask = (planned == in_stance) & group[None, :]
            out.append(float(outside[mask].sum()))
    return np.array(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("db", type=Path)
    parser.add_argument("--pair", nargs=2, action="append", required=True, metavar=("A", "B"))
    args = parser.parse_args()
    con = sqlite3.connect(args.db)
    con.row_factory = sqlite3.Row
    rows = [dict(r) for r in con.execute("select * from trials where status = 'ok'")]
    stances: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for a, b in args.pair:
        cells = sorted({(r["gait"], r["scenario"]) for r in rows})
        for gait, scenario in cells:
            by: dict[int, dict[str, dict]] = {}
            for r in rows:
                if (r["gait"], r["scenario"]) == (gait, scenario):
                    by.setdefault(r["trial"], {})[f"{r['planner']}+{r['controller']}"] = r
            pairs = [v for _, v in sorted(by.items()) if a in v and b in v]
            if len(pairs) < 2:
                continue
            parts = {a: [], b: []}
            for v in pairs:
                for arm in (a, b):
                    r = v[arm]
                    key = r["config_hash"]
                    if key not in stances:
                        with np.load(plans_dir(args.db) / f"{key}.npz") as plan:
                            feet = [str(f) for f in plan["feet"]]
                            stances[key] = (
                                np.asarray(plan["contact_active"], dtype=bool),
                                np.array([f.startswith("F") for f in feet]),
                            )
                    stance, front = stances[key]
                    parts[arm].append(split_slip(args.db.parent / r["series_path"], stance, front))
            A, B = np.array(parts[a]), np.array(parts[b])
            print(
                f"{gait} {scenario}: {b} against {a}, {len(pairs)} pairs, slip outside the push [m]"
            )
            for j, name in enumerate(PARTS):
                p, lo, hi = paired_test(A[:, j], B[:, j])
                diff = B[:, j].mean() - A[:, j].mean()
                print(
                    f"  {name:<22} {A[:, j].mean():.4f} -> {B[:, j].mean():.4f} "
                    f"({diff:+.4f} m; improvement {lo:+.1f} to {hi:+.1f} %, p = {p:.3g})"
                )


if __name__ == "__main__":
    main()
