"""Reports of a campaign database: the paper's figures, a summary table and an index page.

``build_report(db, out)`` reads the ``trials`` and ``plans`` tables (see
:mod:`robust_centroidal.campaign.store`) and the files they reference, and writes:

* ``fig4_force_ratio.{png,svg}``: max over feet of ||f_t|| / f_z of the nominal and stochastic
  plans of each gait (paper Fig. 4);
* ``fig_<gait>_<scenario>.{png,svg}``: normalized cumulative slippage and centroidal tracking
  cost against time, mean and one standard deviation over trials, nominal against stochastic
  (paper Figs. 5-6);
* ``outcomes.{png,svg}``: trials per status (ok / fell / error) per cell;
* ``slip_split.{png,svg}``: mean slippage per cell and planner, inside and outside the push
  window;
* ``summary.csv`` and ``summary.md``: one row per gait x scenario x metric (slippage,
  slippage_outside_push, tracking_cost) with the means, the improvement (positive: stochastic
  better), its bootstrap 95 % interval and the paired p-value (:mod:`robust_centroidal.stats`),
  over the trial pairs (same seed) in which both trials completed (no fall, no error: a fallen
  trial's metrics cover only the time before the fall);
* ``index.md``: the table, the figures and what they mean.
"""

from __future__ import annotations

import csv
import json
import sqlite3
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from .errors import PlanFileError
from .stats import compare_paired

#: The table's metrics: total slippage, the slippage outside the push window (the slip the plan
#: causes, see :func:`robust_centroidal.metrics.push_window`) and the centroidal tracking cost.
METRICS = ("slippage", "slippage_outside_push", "tracking_cost")
SUMMARY_COLUMNS = (
    "gait",
    "scenario",
    "metric",
    "n_pairs",
    "nominal",
    "stochastic",
    "improvement_pct",
    "ci_low",
    "ci_high",
    "p_value",
)


def read_trials(db_path: str | Path) -> list[dict[str, Any]]:
    """All rows of the ``trials`` table as dicts."""
    db_path = Path(db_path)
    if not db_path.is_file():
        raise PlanFileError(f"campaign database {db_path} does not exist")
    con = sqlite3.connect(f"file:{db_path}?mode=ro", uri=True)
    con.row_factory = sqlite3.Row
    try:
        rows = [dict(r) for r in con.execute("SELECT * FROM trials ORDER BY gait, scenario, trial")]
        plans = [dict(r) for r in con.execute("SELECT * FROM plans")]
    except sqlite3.DatabaseError as exc:
        raise PlanFileError(f"{db_path} is not a campaign database ({exc})") from None
    finally:
        con.close()
    for r in rows:
        r["_plans"] = plans
    return rows


def _planner_roles(planners: set[str]) -> tuple[str, str]:
    """Which planner names are the nominal and the stochastic side of the comparison."""
    nominal = sorted(p for p in planners if "nominal" in p)
    stochastic = sorted(p for p in planners if "stochastic" in p)
    if not nominal or not stochastic:
        raise PlanFileError(
            "the campaign needs a nominal and a stochastic planner to compare, has "
            f"{sorted(planners)}"
        )
    return nominal[0], stochastic[0]


def paired_values(
    rows: list[dict[str, Any]], gait: str, scenario: str, metric: str, nominal: str, stochastic: str
) -> tuple[np.ndarray, np.ndarray]:
    """Metric of the nominal and stochastic trials of one cell, paired by trial index.

    Only pairs in which BOTH trials completed (status ``ok``) count: after a fall the slippage
    and the tracking cost cover the time before the fall only, so a fall would pass for less
    slip. Falls and errors are counted separately (:func:`status_counts`).
    """
    by = defaultdict(dict)
    for r in rows:
        if r["gait"] == gait and r["scenario"] == scenario and r["status"] == "ok":
            by[r["trial"]][r["planner"]] = r[metric]
    pairs = [
        (v[nominal], v[stochastic])
        for _, v in sorted(by.items())
        if nominal in v and stochastic in v and v[nominal] is not None and v[stochastic] is not None
    ]
    if not pairs:
        return np.zeros(0), np.zeros(0)
    a, b = np.array(pairs, dtype=float).T
    return a, b


def summary_table(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per gait x scenario x metric (see the module docstring)."""
    nominal, stochastic = _planner_roles({r["planner"] for r in rows})
    cells = sorted({(r["gait"], r["scenario"]) for r in rows})
    out = []
    for gait, scenario in cells:
        for metric in METRICS:
            a, b = paired_values(rows, gait, scenario, metric, nominal, stochastic)
            c = compare_paired(a, b)
            out.append(
                {
                    "gait": gait,
                    "scenario": scenario,
                    "metric": metric,
                    "n_pairs": c.n,
                    "nominal": c.nominal,
                    "stochastic": c.stochastic,
                    "improvement_pct": c.improvement_pct,
                    "ci_low": c.ci_low,
                    "ci_high": c.ci_high,
                    "p_value": c.p_value,
                }
            )
    return out


def status_counts(rows: list[dict[str, Any]]) -> dict[tuple[str, str, str], dict[str, int]]:
    counts: dict[tuple[str, str, str], dict[str, int]] = defaultdict(
        lambda: {"ok": 0, "fell": 0, "error": 0}
    )
    for r in rows:
        counts[(r["gait"], r["scenario"], r["planner"])][r["status"]] += 1
    return dict(counts)


# ------------------------------------------------------------------------------------------
# files
# ------------------------------------------------------------------------------------------


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        if not np.isfinite(v):
            return "n/a"
        return f"{v:.3g}" if abs(v) < 1e-3 or abs(v) >= 1e4 else f"{v:.4f}".rstrip("0").rstrip(".")
    return str(v)


def write_summary(table: list[dict[str, Any]], out: Path) -> tuple[Path, Path]:
    csv_path, md_path = out / "summary.csv", out / "summary.md"
    with open(csv_path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=SUMMARY_COLUMNS)
        w.writeheader()
        for row in table:
            w.writerow({k: row[k] for k in SUMMARY_COLUMNS})
    lines = [
        "| gait | scenario | metric | pairs | nominal | stochastic | improvement % | 95 % CI | p |",
        "|---|---|---|---:|---:|---:|---:|---|---:|",
    ]
    for r in table:
        lines.append(
            f"| {r['gait']} | {r['scenario']} | {r['metric']} | {r['n_pairs']} | "
            f"{_fmt(r['nominal'])} | {_fmt(r['stochastic'])} | {r['improvement_pct']:+.1f} | "
            f"[{r['ci_low']:+.1f}, {r['ci_high']:+.1f}] | {_fmt(r['p_value'])} |"
        )
    md_path.write_text("\n".join(lines) + "\n")
    return csv_path, md_path


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, out: Path, stem: str) -> list[str]:
    names = []
    for ext in ("png", "svg"):
        fig.savefig(out / f"{stem}.{ext}", dpi=110)
        names.append(f"{stem}.{ext}")
    _pyplot().close(fig)
    return names


def _resolve(db_path: Path, path: str | None) -> Path | None:
    if not path:
        return None
    p = Path(path)
    return p if p.is_absolute() else db_path.parent / p


def _fig4(rows: list[dict[str, Any]], db_path: Path, out: Path, roles: tuple[str, str]) -> list:
    from .io import load_plan

    plans = rows[0]["_plans"] if rows else []
    gaits = sorted({p["gait"] for p in plans})
    if not gaits:
        return []
    plt = _pyplot()
    fig, axes = plt.subplots(1, len(gaits), figsize=(5.5 * len(gaits), 3.2), squeeze=False)
    for ax, gait in zip(axes[0], gaits, strict=True):
        for role, style in zip(roles, ("-", "-"), strict=True):
            rec = [p for p in plans if p["gait"] == gait and p["planner"] == role and p["path"]]
            if not rec:
                continue
            plan = load_plan(_resolve(db_path, rec[0]["path"]))
            ratio = np.nanmax(plan.tangential_ratio(), axis=1)
            ax.plot(plan.time[:-1], ratio, style, label=role, lw=1.2)
            mu = plan.mu
        ax.axhline(mu, color="k", ls="--", lw=0.8, label="μ (plan)")
        ax.set_title(gait)
        ax.set_xlabel("time [s]")
        ax.set_ylabel("max over feet ‖f_t‖ / f_z")
        ax.legend(fontsize=8)
    fig.tight_layout()
    return _save(fig, out, "fig4_force_ratio")


def _series(db_path: Path, row: dict[str, Any], key: str, tkey: str) -> tuple[np.ndarray, ...]:
    path = _resolve(db_path, row.get("series_path"))
    if path is None or not path.is_file():
        return np.zeros(0), np.zeros(0)
    with np.load(path) as d:
        y = np.asarray(d[key], dtype=float)
        t = np.asarray(d[tkey], dtype=float)[-y.shape[0] :] if tkey == "t" else d[tkey]
    return np.asarray(t, float), y


def _mean_band(curves: list[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, ...]:
    curves = [c for c in curves if c[1].size]
    if not curves:
        return (np.zeros(0),) * 3
    longest = max(curves, key=lambda c: c[1].size)[0]
    Y = np.full((len(curves), longest.size), np.nan)
    for j, (_, y) in enumerate(curves):
        Y[j, : y.size] = y
    with np.errstate(invalid="ignore"):
        return longest, np.nanmean(Y, axis=0), np.nanstd(Y, axis=0)


def _fig_cell(
    rows: list[dict[str, Any]], db_path: Path, out: Path, gait: str, scenario: str, roles
) -> list[str]:
    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.4))
    specs = [
        ("slip_ncs", "t", "normalized cumulative slippage [m]"),
        ("tracking_ncs", "knot_times", "normalized cumulative tracking cost"),
    ]
    for ax, (key, tkey, label) in zip(axes, specs, strict=True):
        for role in roles:
            cell = [
                r
                for r in rows
                if r["gait"] == gait
                and r["scenario"] == scenario
                and r["planner"] == role
                and r["status"] != "error"
            ]
            t, mean, std = _mean_band([_series(db_path, r, key, tkey) for r in cell])
            if t.size:
                ax.plot(t, mean, label=f"{role} (n={len(cell)})")
                ax.fill_between(t, mean - std, mean + std, alpha=0.2)
        ax.set_xlabel("time [s]")
        ax.set_ylabel(label)
        ax.legend(fontsize=8)
    fig.suptitle(f"{gait} — {scenario}")
    fig.tight_layout()
    return _save(fig, out, f"fig_{gait}_{scenario}")


def _fig_outcomes(rows: list[dict[str, Any]], out: Path) -> list[str]:
    plt = _pyplot()
    counts = status_counts(rows)
    keys = sorted(counts)
    fig, ax = plt.subplots(figsize=(max(6, 1.1 * len(keys)), 3.2))
    x = np.arange(len(keys))
    bottom = np.zeros(len(keys))
    for status, color in (("ok", "tab:green"), ("fell", "tab:orange"), ("error", "tab:red")):
        vals = np.array([counts[k][status] for k in keys], dtype=float)
        ax.bar(x, vals, bottom=bottom, color=color, label=status)
        bottom += vals
    ax.set_xticks(x, ["\n".join(k) for k in keys], fontsize=7)
    ax.set_ylabel("trials")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return _save(fig, out, "outcomes")


def _fig_slip_split(rows: list[dict[str, Any]], out: Path) -> list[str]:
    """Mean slippage per cell and planner over its completed trials (as in the table), split into
    the push window and the rest."""
    plt = _pyplot()
    cells: dict[tuple[str, str, str], list[tuple[float, float]]] = defaultdict(list)
    for r in rows:
        if r["status"] == "ok" and r.get("slippage_outside_push") is not None:
            key = (r["gait"], r["scenario"], r["planner"])
            cells[key].append((r["slippage_outside_push"], r["slippage"]))
    if not cells:
        return []
    keys = sorted(cells)
    outside = np.array([np.mean([v[0] for v in cells[k]]) for k in keys])
    total = np.array([np.mean([v[1] for v in cells[k]]) for k in keys])
    fig, ax = plt.subplots(figsize=(max(6, 1.1 * len(keys)), 3.4))
    x = np.arange(len(keys))
    ax.bar(x, outside, color="tab:blue", label="outside the push window")
    ax.bar(x, total - outside, bottom=outside, color="tab:gray", label="push + recovery window")
    ax.set_xticks(x, ["\n".join(k) for k in keys], fontsize=7)
    ax.set_ylabel("mean slippage per trial [m]")
    ax.set_ylim(0, 1.35 * max(float(total.max()), 1e-9))  # room for the legend above the bars
    ax.legend(fontsize=8, loc="upper center", ncol=2)
    fig.tight_layout()
    return _save(fig, out, "slip_split")


def build_report(db_path: str | Path, out: str | Path) -> Path:
    """Write the figures, tables and ``index.md`` of a campaign database; returns the index."""
    db_path, out = Path(db_path), Path(out)
    rows = read_trials(db_path)
    if not rows:
        raise PlanFileError(f"campaign database {db_path} has no trials yet")
    out.mkdir(parents=True, exist_ok=True)
    roles = _planner_roles({r["planner"] for r in rows})
    table = summary_table(rows)
    write_summary(table, out)
    figures = {"fig4": _fig4(rows, db_path, out, roles)}
    cells = sorted({(r["gait"], r["scenario"]) for r in rows})
    for gait, scenario in cells:
        figures[f"{gait}/{scenario}"] = _fig_cell(rows, db_path, out, gait, scenario, roles)
    figures["outcomes"] = _fig_outcomes(rows, out)
    figures["slip_split"] = _fig_slip_split(rows, out)
    (out / "report.json").write_text(
        json.dumps({"summary": table, "figures": figures}, indent=2, default=float)
    )
    return _write_index(out, table, figures, rows, db_path)


def _write_index(out: Path, table, figures, rows, db_path: Path) -> Path:
    counts = status_counts(rows)
    lines = [
        "# Campaign report",
        "",
        f"Database: `{db_path}` — {len(rows)} trials.",
        "",
        "## Summary",
        "",
        "Means over trial pairs (same seed: the same push and debris for both plans) in which "
        "both trials completed; falls and errors are counted under Outcomes. "
        "Improvement = (nominal - stochastic) / nominal; positive means the stochastic plan is "
        "better. 95 % CI: bootstrap over pairs; p: two-sided Wilcoxon signed-rank test.",
        "`slippage` is the length the feet slid [m]; `slippage_outside_push` the part of it "
        "outside the push and its recovery window, i.e. the slip that the motion causes and the "
        "push does not explain; `tracking_cost` the centroidal tracking cost.",
        "",
        (out / "summary.md").read_text(),
        "## Outcomes",
        "",
        "| gait | scenario | planner | ok | fell | error |",
        "|---|---|---|---:|---:|---:|",
    ]
    for (g, s, p), c in sorted(counts.items()):
        lines.append(f"| {g} | {s} | {p} | {c['ok']} | {c['fell']} | {c['error']} |")
    lines += ["", f"![outcomes]({figures['outcomes'][0]})", "", "## Planned forces (Fig. 4)", ""]
    if figures["fig4"]:
        lines.append(f"![force ratio]({figures['fig4'][0]})")
    if figures["slip_split"]:
        lines += [
            "",
            "## Where the slip happens",
            "",
            "Mean slippage per completed trial, split into the push and its recovery window and "
            "the rest "
            "of the motion. Slip inside the window is the push's; slip outside it is what the "
            "plan itself causes, the part a better plan can remove.",
            "",
            f"![slip split]({figures['slip_split'][0]})",
        ]
    lines += ["", "## Slippage and tracking (Figs. 5-6)", ""]
    for key, names in figures.items():
        if "/" in key:
            lines += [f"### {key}", "", f"![{key}]({names[0]})", ""]
    path = out / "index.md"
    path.write_text("\n".join(lines) + "\n")
    return path
