"""The report's figures (matplotlib, written as ``.png`` and ``.svg`` into the report folder).

Every function returns the names of the files it wrote, relative to the report folder, PNG
first (empty when there is nothing to draw).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import PlanFileError
from ..files import check_npz, npz_errors, read_npz
from .tables import Arm, ArmRow


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, out: Path, stem: str) -> tuple[str, ...]:
    names = []
    for ext in ("png", "svg"):
        fig.savefig(out / f"{stem}.{ext}", dpi=110)
        names.append(f"{stem}.{ext}")
    _pyplot().close(fig)
    return tuple(names)


def resolve(db_path: Path, path: str | None) -> Path | None:
    """A path stored in the database (relative to its folder) as a path."""
    if not path:
        return None
    p = Path(path)
    return p if p.is_absolute() else db_path.parent / p


def force_ratio(
    plans: Sequence[Mapping[str, Any]], planners: Sequence[str], db_path: Path, out: Path
) -> tuple[str, ...]:
    """Max over feet of ||f_t|| / f_z of each planner's plan, one panel per gait (Fig. 4)."""
    from ..io import load_plan

    gaits = sorted({p["gait"] for p in plans if p["path"]})
    if not gaits:
        return ()
    plt = _pyplot()
    fig, axes = plt.subplots(1, len(gaits), figsize=(5.5 * len(gaits), 3.2), squeeze=False)
    for ax, gait in zip(axes[0], gaits, strict=True):
        mu = None
        for planner in planners:
            rec = [p for p in plans if p["gait"] == gait and p["planner"] == planner and p["path"]]
            if not rec:
                continue
            path = check_npz(resolve(db_path, rec[0]["path"]), "plan file")
            with npz_errors(path, "plan file"):
                plan = load_plan(path)
            ratio = np.nanmax(plan.tangential_ratio(), axis=1)
            ax.plot(plan.time[:-1], ratio, label=planner, lw=1.2)
            mu = plan.mu
        if mu is not None:
            ax.axhline(mu, color="k", ls="--", lw=0.8, label="μ (plan)")
        ax.set_title(gait)
        ax.set_xlabel("time [s]")
        ax.set_ylabel("max over feet ‖f_t‖ / f_z")
        ax.legend(fontsize=8)
    fig.tight_layout()
    return _save(fig, out, "fig4_force_ratio")


def _series(db_path: Path, row: Mapping[str, Any], key: str, tkey: str) -> tuple[np.ndarray, ...]:
    path = resolve(db_path, row.get("series_path"))
    if path is None or not path.is_file():
        return np.zeros(0), np.zeros(0)
    data = read_npz(path, "trial file")
    if key not in data or tkey not in data:
        raise PlanFileError(f"trial file {path} lacks the series {key} or {tkey}")
    y = np.asarray(data[key], dtype=float)
    t = np.asarray(data[tkey], dtype=float)
    return (t[-y.shape[0] :] if tkey == "t" else t), y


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


def cell_curves(
    rows: Sequence[Mapping[str, Any]],
    arms: Sequence[Arm],
    db_path: Path,
    out: Path,
    gait: str,
    scenario: str,
) -> tuple[str, ...]:
    """Normalized cumulative slippage and tracking cost against time: mean and one standard
    deviation over each arm's run trials (falls included, errors not), per arm (Figs. 5-6)."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.4))
    specs = [
        ("slip_ncs", "t", "normalized cumulative slippage [m]"),
        ("tracking_ncs", "knot_times", "normalized cumulative tracking cost"),
    ]
    cell = [
        r
        for r in rows
        if r["gait"] == gait and r["scenario"] == scenario and r["status"] != "error"
    ]
    for ax, (key, tkey, label) in zip(axes, specs, strict=True):
        for arm in arms:
            mine = [r for r in cell if arm.holds(r)]
            t, mean, std = _mean_band([_series(db_path, r, key, tkey) for r in mine])
            if t.size:
                ax.plot(t, mean, label=f"{arm.name} (n={len(mine)})")
                ax.fill_between(t, mean - std, mean + std, alpha=0.2)
        ax.set_xlabel("time [s]")
        ax.set_ylabel(label)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
    fig.suptitle(f"{gait} — {scenario}")
    fig.tight_layout()
    return _save(fig, out, f"fig_{gait}_{scenario}")


def outcomes(arm_rows: Sequence[ArmRow], out: Path) -> tuple[str, ...]:
    """Trials per status (ok / fell / error), stacked, per cell and arm."""
    if not arm_rows:
        return ()
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(max(6, 1.1 * len(arm_rows)), 3.2))
    x = np.arange(len(arm_rows))
    bottom = np.zeros(len(arm_rows))
    for status, color in (("ok", "tab:green"), ("fell", "tab:orange"), ("error", "tab:red")):
        vals = np.array([getattr(r, status) for r in arm_rows], dtype=float)
        ax.bar(x, vals, bottom=bottom, color=color, label=status)
        bottom += vals
    labels = [f"{r.gait}\n{r.scenario}\n{r.arm}" for r in arm_rows]
    ax.set_xticks(x, labels, fontsize=7)
    ax.set_ylabel("trials")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return _save(fig, out, "outcomes")


def slip_split(
    rows: Sequence[Mapping[str, Any]],
    arms: Sequence[Arm],
    cells: Sequence[tuple[str, str]],
    out: Path,
) -> tuple[str, ...]:
    """Mean slippage per cell and arm over its completed trials that recorded both the total
    and the part outside the push window, split into the push window and the rest."""
    labels, outside, total = [], [], []
    for gait, scenario in cells:
        for arm in arms:
            both = [
                (r["slippage_outside_push"], r["slippage"])
                for r in rows
                if r["gait"] == gait
                and r["scenario"] == scenario
                and r["status"] == "ok"
                and arm.holds(r)
                and r.get("slippage") is not None
                and r.get("slippage_outside_push") is not None
            ]
            if both:
                labels.append(f"{gait}\n{scenario}\n{arm.name}")
                outside.append(np.mean([v[0] for v in both]))
                total.append(np.mean([v[1] for v in both]))
    if not labels:
        return ()
    plt = _pyplot()
    outside_a, total_a = np.array(outside), np.array(total)
    fig, ax = plt.subplots(figsize=(max(6, 1.1 * len(labels)), 3.4))
    x = np.arange(len(labels))
    ax.bar(x, outside_a, color="tab:blue", label="outside the push window")
    ax.bar(
        x, total_a - outside_a, bottom=outside_a, color="tab:gray", label="push + recovery window"
    )
    ax.set_xticks(x, labels, fontsize=7)
    ax.set_ylabel("mean slippage per trial [m]")
    ax.set_ylim(0, 1.35 * max(float(total_a.max()), 1e-9))  # room for the legend above the bars
    ax.legend(fontsize=8, loc="upper center", ncol=2)
    fig.tight_layout()
    return _save(fig, out, "slip_split")
