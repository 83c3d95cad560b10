"""Print the README's closed-loop tables of a campaign database: outcomes per arm, MPC solve times.

    python benchmarks/arms.py fb.sqlite            # falls, slippage, tracking, demand violation
    python benchmarks/arms.py cl.sqlite --mpc      # and the MPC solve-time statistics per arm

Outcomes per (gait, scenario, planner, controller): falls with a Wilson 95 % CI
(``scipy.stats.binomtest``), mean slippage and tracking cost of the completed trials, and the
mean demand violation rate over the trials that record it with a bootstrap 95 % CI
(``scipy.stats.bootstrap``). Solve times (``--mpc``): per trial ``meta.metrics.mpc`` holds the
median, p95 and max solve time and the counts; the table gives the median over the trials of
the per-trial medians and p95s, the largest max and the summed counts.
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict

import numpy as np
from scipy import stats

from robust_centroidal.report.data import read_trials


def _float(value) -> float:
    return float("nan") if value in (None, "None", "") else float(value)


def wilson(k: int, n: int) -> tuple[float, float]:
    """Wilson 95 % interval of a proportion k / n, in %."""
    ci = stats.binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
    return 100.0 * ci.low, 100.0 * ci.high


def mean_ci(values: list[float]) -> str:
    """``mean [lo, hi]`` with a BCa bootstrap 95 % CI (— without values)."""
    x = np.asarray([v for v in values if np.isfinite(v)])
    if x.size == 0:
        return "—"
    if x.size < 3 or np.ptp(x) == 0.0:
        return f"{x.mean():.3f}"
    ci = stats.bootstrap((x,), np.mean, random_state=0).confidence_interval
    return f"{x.mean():.3f} [{ci.low:.3f}, {ci.high:.3f}]"


def outcome_table(rows: list[dict]) -> list[str]:
    cells: dict[tuple, list[dict]] = defaultdict(list)
    for r in rows:
        cells[(r["gait"], r["scenario"], r["planner"], r["controller"])].append(r)
    out = [
        "| gait | scenario | planner | controller | falls | falls 95 % CI | slippage (completed) "
        "| tracking (completed) | demand violation rate [95 % CI] |",
        "|---|---|---|---|---:|---|---:|---:|---|",
    ]
    for (gait, scenario, planner, controller), mine in sorted(cells.items()):
        done = [r for r in mine if r["status"] in ("ok", "fell")]
        fell = sum(r["status"] == "fell" for r in done)
        lo, hi = wilson(fell, len(done))
        ok = [r for r in done if r["status"] == "ok"]
        slip = np.mean([_float(r["slippage"]) for r in ok]) if ok else float("nan")
        track = np.mean([_float(r["tracking_cost"]) for r in ok]) if ok else float("nan")
        dvr = mean_ci([_float(r["demand_violation_rate"]) for r in done])
        out.append(
            f"| {gait} | {scenario} | {planner} | {controller} | {fell} / {len(done)} | "
            f"[{lo:.0f}, {hi:.0f}] % | {slip:.3f} | {track:.1f} | {dvr} |"
        )
    return out


def mpc_table(rows: list[dict]) -> list[str]:
    arms: dict[tuple, list[dict]] = defaultdict(list)
    for r in rows:
        m = json.loads(r["metrics"]) if r["metrics"] not in (None, "None") else {}
        if "mpc" in m:
            arms[(r["gait"], f"{r['planner']}+{r['controller']}")].append(m["mpc"])
    keys = ("missed_period", "not_converged", "stale", "fallback_solves")
    out = [
        "| gait | arm | trials | solves | median ms | p95 ms | max ms | missed period "
        "| not converged | stale | fallback |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for (gait, arm), st in sorted(arms.items()):
        sums = {k: sum(int(s.get(k, 0)) for s in st) for k in keys}
        out.append(
            f"| {gait} | {arm} | {len(st)} | {sum(s['solves'] for s in st)} | "
            f"{np.median([s['median_ms'] for s in st]):.1f} | "
            f"{np.median([s['p95_ms'] for s in st]):.1f} | {max(s['max_ms'] for s in st):.0f} | "
            + " | ".join(str(sums[k]) for k in keys)
            + " |"
        )
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("db", help="campaign database")
    ap.add_argument("--campaign", help="campaign name (default: the database's only one)")
    ap.add_argument("--mpc", action="store_true", help="also the MPC solve-time table")
    args = ap.parse_args()
    rows = read_trials(args.db, args.campaign)
    print("\n".join(outcome_table(rows)))
    if args.mpc:
        print()
        print("\n".join(mpc_table(rows)))


if __name__ == "__main__":
    main()
