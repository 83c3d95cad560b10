"""Print the closed-loop tables of a campaign database: outcomes per arm, MPC solve times, and
the "Done when" checks of the robust closed loop (issue 22) on a ``robust_loop`` database.

    python benchmarks/arms.py fb.sqlite            # falls, slippage, tracking, violation rates
    python benchmarks/arms.py cl.sqlite --mpc      # and the MPC solve-time statistics per arm
    python benchmarks/arms.py rl.sqlite            # a robust_loop database: also the checks
    python benchmarks/arms.py db.sqlite --pair A B # arm B against arm A, paired, per cell
    python benchmarks/arms.py db.sqlite --by-push  # falls per arm against the push's size
    python benchmarks/arms.py db.sqlite --fall-causes  # which part of the fall rule, when

Outcomes per (gait, scenario, planner, controller), and per engine in a database of several:
falls with a Wilson 95 % CI (``scipy.stats.binomtest``), mean slippage (total and outside the
push window) and tracking cost of the completed trials, and the mean demand and floor violation
rates over the trials that record them with a bootstrap 95 % CI (``scipy.stats.bootstrap``).
Solve times (``--mpc``): per trial ``meta.metrics.mpc`` holds the median, p95 and max solve time
and the counts; the table gives the median over the trials of the per-trial medians and p95s,
the largest max and the summed counts.

Checks (printed when the database holds the arms of the ``robust_loop`` spec, or with
``--checks``): paired comparisons by :func:`robust_centroidal.stats.compare_paired` over the
trial pairs that both completed (same trial index: same push and debris), improvement in % of
the baseline's mean with the sign-flip test's 95 % interval; the "best robust arm" is the robust
arm of :data:`ROBUST_ARMS` in the database with the fewest falls summed over the cells (ties: the
lower summed mean slippage outside the push).
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from scipy import stats

from robust_centroidal.reporting.data import read_trials
from robust_centroidal.reporting.tables import Arm, paired_values
from robust_centroidal.robot.model import GRAVITY
from robust_centroidal.stats import compare_paired

#: The arms of the robust_loop spec (planner+controller) and its robust ones.
ROBUST_LOOP_ARMS = (
    "nominal+pd",
    "stochastic+pd",
    "nominal+wbc",
    "nominal+wbc_margin",
    "stochastic+wbc_robust",
    "nominal+mpc",
    "stochastic+smpc_robust",
)
#: ``_cone``: the same arms on the inscribed pyramid (docs/studies/robust_loop_cone.yaml).
ROBUST_ARMS = (
    "stochastic+wbc_robust",
    "stochastic+smpc_robust",
    "stochastic+wbc_robust_cone",
    "stochastic+smpc_robust_cone",
)
#: The issue's fall goals per gait (falls per 100 trials of the best robust arm, every cell).
FALL_GOALS = {"solo12_trot": 2, "solo12_bound": 5}
OUTSIDE = "slippage_outside_push"
#: Bin edges of the push over the floor's friction capacity (``--by-push``).
PUSH_BINS = (0.0, 1.0, 1.5, 2.0, 3.0, np.inf)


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


def _arm_name(r: dict) -> str:
    return f"{r['planner']}+{r['controller']}"


def _engine(r: dict) -> str:
    return r.get("engine") or "pybullet"


def _cells(rows: list[dict], by_engine: bool) -> dict[tuple, list[dict]]:
    """The rows per (gait, scenario, [engine,] planner, controller)."""
    cells: dict[tuple, list[dict]] = defaultdict(list)
    for r in rows:
        engine = (_engine(r),) if by_engine else ()
        cells[(r["gait"], r["scenario"], *engine, r["planner"], r["controller"])].append(r)
    return cells


def outcome_table(rows: list[dict]) -> list[str]:
    """One row per (gait, scenario, planner, controller), and per engine when the database
    holds trials of more than one."""
    by_engine = len({_engine(r) for r in rows}) > 1
    engine, rule = ("engine | ", "---|") if by_engine else ("", "")
    out = [
        f"| gait | scenario | {engine}planner | controller | falls | falls 95 % CI "
        "| slippage (completed) | outside push (completed) | tracking (completed) "
        "| demand violation rate [95 % CI] | floor violation rate [95 % CI] |",
        f"|---|---|{rule}---|---|---:|---|---:|---:|---:|---|---|",
    ]
    for key, mine in sorted(_cells(rows, by_engine).items()):
        done = [r for r in mine if r["status"] in ("ok", "fell")]
        fell = sum(r["status"] == "fell" for r in done)
        lo, hi = wilson(fell, len(done))
        ok = [r for r in done if r["status"] == "ok"]

        def mean(key: str, ok=ok) -> float:
            return float(np.mean([_float(r[key]) for r in ok])) if ok else float("nan")

        dvr = mean_ci([_float(r["demand_violation_rate"]) for r in done])
        fvr = mean_ci([_float(r.get("floor_violation_rate")) for r in done])
        out.append(
            f"| {' | '.join(key)} | {fell} / {len(done)} | "
            f"[{lo:.0f}, {hi:.0f}] % | {mean('slippage'):.3f} | {mean(OUTSIDE):.4f} | "
            f"{mean('tracking_cost'):.1f} | {dvr} | {fvr} |"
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


# ------------------------------------------------------------------------------------------
# the checks of issue 22
# ------------------------------------------------------------------------------------------


def arm_of(name: str) -> Arm:
    """The arm ``planner+controller``."""
    planner, controller = name.split("+", 1)
    return Arm(planner, controller, name)


def _cell_keys(rows: list[dict]) -> list[tuple[str, str]]:
    return sorted({(r["gait"], r["scenario"]) for r in rows})


def _falls(rows: list[dict], arm: str, gait: str, scenario: str) -> tuple[int, int]:
    mine = [
        r
        for r in rows
        if _arm_name(r) == arm
        and (r["gait"], r["scenario"]) == (gait, scenario)
        and r["status"] in ("ok", "fell")
    ]
    return sum(r["status"] == "fell" for r in mine), len(mine)


def _mean_ok(rows: list[dict], arm: str, gait: str, scenario: str, metric: str) -> float:
    vals = [
        _float(r[metric])
        for r in rows
        if _arm_name(r) == arm and (r["gait"], r["scenario"]) == (gait, scenario)
        and r["status"] == "ok"
    ]  # fmt: skip
    return float(np.mean(vals)) if vals else float("nan")


def _compare(rows, base: str, comp: str, gait: str, scenario: str, metric: str = OUTSIDE):
    pairs = paired_values(rows, gait, scenario, metric, arm_of(base), arm_of(comp))
    return compare_paired(pairs.baseline, pairs.compare)


def _fmt(c) -> str:
    return (
        f"{c.improvement_pct:+.1f} % [{c.ci_low:+.1f}, {c.ci_high:+.1f}], p = {c.p_value:.3g}, "
        f"{c.n} pairs"
    )


def best_robust_arm(rows: list[dict]) -> str | None:
    """The robust arm with the fewest falls over the cells (ties: lower summed mean slip
    outside the push); None if the database has none."""
    present = {_arm_name(r) for r in rows}
    cands = [a for a in ROBUST_ARMS if a in present]
    if not cands:
        return None

    def key(arm: str) -> tuple[int, float]:
        cells = _cell_keys(rows)
        falls = sum(_falls(rows, arm, g, s)[0] for g, s in cells)
        return falls, sum(_mean_ok(rows, arm, g, s, OUTSIDE) for g, s in cells)

    return min(cands, key=key)


def _check_best_vs_pd(rows: list[dict], best: str, cells) -> list[str]:
    out = [f"1. best robust arm: {best}"]
    ok_out = ok_total = True
    for g, s in cells:
        c = _compare(rows, "stochastic+pd", best, g, s)
        pd_total = _mean_ok(rows, "stochastic+pd", g, s, "slippage")
        ratio = _mean_ok(rows, best, g, s, "slippage") / pd_total
        no_more = c.compare <= c.baseline
        ok_out &= no_more
        ok_total &= ratio <= 1.5
        out.append(
            f"   {g} {s}: outside push {c.compare:.4f} vs stochastic+pd {c.baseline:.4f}"
            f" ({_fmt(c)}) {'ok' if no_more else 'MORE'}; total slip {ratio:.2f} x pd's"
        )
    out.append(
        f"   -> slips no more than stochastic+pd outside the push in all cells: "
        f"{'PASS' if ok_out else 'FAIL'}; total slip <= 1.5 x pd's in all cells: "
        f"{'PASS' if ok_total else 'FAIL'}"
    )
    return out


def _check_robust_vs(rows: list[dict], comp: str, bases: Sequence[str], cells) -> list[str]:
    out = []
    for base in bases:
        wins = 0
        lines = []
        for g, s in cells:
            c = _compare(rows, base, comp, g, s)
            win = c.ci_low > 0.0
            wins += win
            lines.append(f"   {g} {s}: {_fmt(c)}{'  (CI > 0)' if win else ''}")
        verdict = "PASS" if wins >= 3 else "FAIL"
        out.append(f"   {comp} vs {base}, outside push: CI > 0 in {wins} / 4 cells -> {verdict}")
        out += lines
    return out


def pair_table(rows: list[dict], base: str, comp: str) -> list[str]:
    """``comp`` against ``base`` per cell: falls of each, and the paired improvement of the
    slippage outside the push window and in total (% of ``base``'s mean, sign-flip 95 % CI)."""
    out = [f"{comp} against {base} (improvement in % of {base}'s mean, paired):"]
    for g, s in _cell_keys(rows):
        kb, nb = _falls(rows, base, g, s)
        kc, nc = _falls(rows, comp, g, s)
        line = f"   {g} {s}: falls {kb} / {nb} -> {kc} / {nc}"
        for label, metric in (("outside push", OUTSIDE), ("total slip", "slippage")):
            c = _compare(rows, base, comp, g, s, metric)
            line += f"; {label} {c.baseline:.4f} -> {c.compare:.4f} ({_fmt(c)})"
        out.append(line)
    return out


def _check_falls(rows: list[dict], best: str, cells) -> list[str]:
    out, ok = [], True
    for g, s in cells:
        k, n = _falls(rows, best, g, s)
        goal = FALL_GOALS.get(g, 0)
        good = k * 100 <= goal * n
        ok &= good
        lo, hi = wilson(k, n) if n else (float("nan"),) * 2
        out.append(f"   {g} {s}: {k} / {n} [{lo:.0f}, {hi:.0f}] % (goal <= {goal} / 100)")
    return [f"3. falls of {best}: {'PASS' if ok else 'FAIL'}", *out]


def _check_floor(rows: list[dict], risk: float, cells, arm: str) -> list[str]:
    out, ok = [], True
    for g, s in cells:
        vals = [
            _float(r.get("floor_violation_rate"))
            for r in rows
            if _arm_name(r) == arm and (r["gait"], r["scenario"]) == (g, s)
            and r["status"] in ("ok", "fell")
        ]  # fmt: skip
        if not vals:
            continue
        m = float(np.nanmean(vals))
        ok &= m <= risk
        out.append(f"   {g} {s}: {mean_ci(vals)}")
    return [f"4. floor_violation_rate of {arm} <= friction_risk {risk}: "
            f"{'PASS' if ok else 'FAIL'}", *out]  # fmt: skip


def checks(rows: list[dict], risk: float = 0.1) -> list[str]:
    """The issue's "Done when" checks that the database can answer (module docstring)."""
    cells = _cell_keys(rows)
    best = best_robust_arm(rows)
    if best is None:
        return [f"no robust arm ({', '.join(ROBUST_ARMS)}) in the database"]
    present = {_arm_name(r) for r in rows}
    if "stochastic+pd" in present:
        out = _check_best_vs_pd(rows, best, cells)
    else:
        out = [f"1. best robust arm: {best}; no stochastic+pd arm in the database: not checked"]
    out.append("2. robust arms against their nominal counterparts (slip outside the push):")
    pairs = (
        ("stochastic+wbc_robust", ("nominal+wbc", "nominal+wbc_margin")),
        ("stochastic+smpc_robust", ("nominal+mpc",)),
        ("stochastic+wbc_robust_cone", ("nominal+wbc", "nominal+wbc_margin")),
        ("stochastic+smpc_robust_cone", ("nominal+mpc",)),
    )
    for comp, bases in pairs:
        bases = tuple(b for b in bases if b in present)
        if comp in present and bases:
            out += _check_robust_vs(rows, comp, bases, cells)
    out += _check_falls(rows, best, cells)
    for arm in ("stochastic+wbc_robust", "stochastic+wbc_robust_cone"):
        if arm in present:
            out += _check_floor(rows, risk, cells, arm)
    return out


def _friction_risk(db: str, campaign: str | None) -> float:
    """The largest ``uncertainty.friction_risk`` of the campaign's stochastic plans (their
    gait configs with the planner's overrides)."""
    from robust_centroidal.config.field_paths import apply_planner_overrides
    from robust_centroidal.config.planner import load_config
    from robust_centroidal.reporting.data import read_campaign

    spec = read_campaign(db, campaign).spec or {}
    risks = []
    for planner in spec.get("planners") or []:
        entry = planner if isinstance(planner, dict) else {"name": planner, "mode": planner}
        if entry.get("mode", entry.get("name")) != "stochastic":
            continue
        for gait in spec.get("gaits") or []:
            config = apply_planner_overrides(load_config(gait), entry.get("overrides") or {})
            risks.append(config.uncertainty.friction_risk)
    return max(risks, default=0.1)


# ------------------------------------------------------------------------------------------
# falls against the push
# ------------------------------------------------------------------------------------------


def push_capacity_ratio(force: Sequence[float], friction: float, mass: float) -> float:
    """|f_xy| / (mu m g): the push's horizontal force over the floor's largest friction force."""
    g = float(np.linalg.norm(GRAVITY))
    return float(np.hypot(force[0], force[1]) / (friction * mass * g))


def fall_cause(series, fall_time: float, scenario: dict) -> str:
    """``leg``, ``body`` or ``base``: the part of the fall rule that a trial's ``series`` (the
    trial file's arrays) met at ``fall_time`` [s] (the rule: ``sim/rollout.py``)."""
    dt = float(scenario["sim_dt"])
    row = int(round(fall_time / dt)) - 1  # the fall's step k is logged in row k - 1
    body = np.asarray(series["body_contact"], dtype=bool)
    leg = np.asarray(series["leg_floor_contact"], dtype=bool)
    if 0 <= row < body.size and body[row]:
        return "body"
    n_leg = max(1, int(round(float(scenario["fall_contact_time"]) / dt)))
    if 0 <= row and row + n_leg <= leg.size and leg[row : row + n_leg].all():
        return "leg"
    return "base"


def attach_trial_files(rows: list[dict], base: Path) -> list[dict]:
    """Copies of the rows with ``push_ratio`` and ``push_start`` from their trial files (paths
    relative to ``base``, the database's folder), and ``fall_cause`` (:func:`fall_cause`, None
    for a completed trial); rows without a readable file are left out."""
    from robust_centroidal.robot.model import load_robot

    masses: dict[str, float] = {}
    out = []
    for r in rows:
        path = r.get("series_path")
        if r["status"] not in ("ok", "fell") or not path or not (base / path).is_file():
            continue
        with np.load(base / path) as data:
            meta = json.loads(str(data["meta"]))
            fell_at = meta["metrics"].get("fall_time") if r["status"] == "fell" else None
            cause = None if fell_at is None else fall_cause(data, fell_at, meta["scenario"])
        robot = meta.get("robot", "solo12")
        if robot not in masses:
            masses[robot] = load_robot(robot).mass
        push = meta["disturbance"]["push"]
        ratio = push_capacity_ratio(push["force"], meta["scenario"]["friction"], masses[robot])
        out.append(
            {**r, "push_ratio": ratio, "push_start": float(push["start"]), "fall_cause": cause}
        )
    return out


FALL_CAUSES = ("leg", "body", "base")


def fall_cause_table(rows: list[dict]) -> list[str]:
    """Falls per cell and arm before and after the push starts, by :func:`fall_cause`."""
    head = " | ".join(f"{when} {c}" for when in ("before:", "after:") for c in FALL_CAUSES)
    out = [
        "falls by the part of the fall rule that ended the trial, before and after the push "
        "starts:",
        f"| gait | scenario | arm | falls | {head} | trials |",
        "|---|---|---|" + "---:|" * (2 + 2 * len(FALL_CAUSES)),
    ]
    cells: dict[tuple[str, str, str], list[dict]] = defaultdict(list)
    for r in rows:
        cells[(r["gait"], r["scenario"], _arm_name(r))].append(r)
    for (gait, scenario, arm), mine in sorted(cells.items()):
        fell = [r for r in mine if r["fall_cause"] is not None]
        counts = [
            sum(r["fall_cause"] == c and (_float(r["fall_time"]) < r["push_start"]) == early
            for r in fell)
            for early in (True, False)
            for c in FALL_CAUSES
        ]  # fmt: skip
        out.append(
            f"| {gait} | {scenario} | {arm} | {len(fell)} | "
            + " | ".join(map(str, counts))
            + f" | {len(mine)} |"
        )
    return out


def push_table(rows: list[dict]) -> list[str]:
    """Falls per gait and arm (pooled over the scenarios) in the bins of :data:`PUSH_BINS` of
    ``push_ratio``, with Wilson 95 % intervals, and the falls before ``push_start``."""
    edges = PUSH_BINS
    labels = [
        f"{lo:g}-{hi:g}" if np.isfinite(hi) else f">= {lo:g}"
        for lo, hi in zip(edges[:-1], edges[1:], strict=True)
    ]
    out = [
        "falls against the push's force over the floor's friction capacity |f_xy| / (mu m g):",
        "| gait | arm | " + " | ".join(labels) + " | fell before the push | trials |",
        "|---|---|" + "---:|" * (len(labels) + 2),
    ]
    arms: dict[tuple[str, str], list[dict]] = defaultdict(list)
    for r in rows:
        arms[(r["gait"], _arm_name(r))].append(r)
    for (gait, arm), mine in sorted(arms.items()):
        bins = np.digitize([r["push_ratio"] for r in mine], edges[1:-1])
        cells = []
        for b in range(len(labels)):
            inside = [r for r, k in zip(mine, bins, strict=True) if k == b]
            fell = sum(r["status"] == "fell" for r in inside)
            if not inside:
                cells.append("—")
                continue
            lo, hi = wilson(fell, len(inside))
            cells.append(f"{fell} / {len(inside)} [{lo:.0f}, {hi:.0f}] %")
        early = sum(
            r["status"] == "fell" and _float(r.get("fall_time")) < r["push_start"] for r in mine
        )
        out.append(f"| {gait} | {arm} | " + " | ".join(cells) + f" | {early} | {len(mine)} |")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("db", help="campaign database")
    ap.add_argument("--campaign", help="campaign name (default: the database's only one)")
    ap.add_argument("--mpc", action="store_true", help="also the MPC solve-time table")
    ap.add_argument("--checks", action="store_true", help="the issue-22 checks in any case")
    ap.add_argument(
        "--pair",
        nargs=2,
        action="append",
        default=[],
        metavar=("BASE", "COMP"),
        help="arm COMP against arm BASE (planner+controller), paired per cell (repeatable)",
    )
    ap.add_argument(
        "--by-push",
        action="store_true",
        help="falls per arm against the push's force over the floor's friction capacity",
    )
    ap.add_argument(
        "--fall-causes",
        action="store_true",
        help="falls per cell and arm by the part of the fall rule, before and after the push",
    )
    args = ap.parse_args()
    rows = read_trials(args.db, args.campaign)
    present = {_arm_name(r) for r in rows}
    missing = sorted({a for pair in args.pair for a in pair} - present)
    if missing:
        have = ", ".join(sorted(present))
        ap.error(f"--pair: no arm {', '.join(missing)} in the database (it has {have})")
    print("\n".join(outcome_table(rows)))
    if args.mpc:
        print()
        print("\n".join(mpc_table(rows)))
    if args.checks or set(ROBUST_LOOP_ARMS) <= present:
        print()
        print("\n".join(checks(rows, _friction_risk(args.db, args.campaign))))
    for base, comp in args.pair:
        print()
        print("\n".join(pair_table(rows, base, comp)))
    if args.by_push or args.fall_causes:
        with_files = attach_trial_files(rows, Path(args.db).resolve().parent)
        for wanted, table in ((args.by_push, push_table), (args.fall_causes, fall_cause_table)):
            if wanted:
                print()
                print("\n".join(table(with_files)))


if __name__ == "__main__":
    main()
