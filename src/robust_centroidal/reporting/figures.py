"""The report's figures (matplotlib, written as ``.png`` and ``.svg`` into the report folder).

Every function returns the names of the files it wrote, relative to the report folder, PNG
first (empty when there is nothing to draw).
"""

from __future__ import annotations

import itertools
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..campaign.sweep import format_value, point_values
from ..errors import PlanFileError
from ..file_checks import check_npz, npz_errors, read_npz
from ..plans.plot import pyplot
from .tables import Arm, ArmRow, SensitivityRow, SweepAxes


def _save(fig: Any, out: Path, stem: str) -> tuple[str, ...]:
    names = []
    for ext in ("png", "svg"):
        fig.savefig(out / f"{stem}.{ext}", dpi=110)
        names.append(f"{stem}.{ext}")
    pyplot().close(fig)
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
    from ..plans.file_format import load_plan

    gaits = sorted({p["gait"] for p in plans if p["path"]})
    if not gaits:
        return ()
    plt = pyplot()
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
    data = read_npz(path, "trial file", keys=(key, tkey))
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
    plt = pyplot()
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
    plt = pyplot()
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
    plt = pyplot()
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


# ------------------------------------------------------------------------------------------
# sensitivity (sweep campaigns)
# ------------------------------------------------------------------------------------------

#: Heatmaps are drawn for the pairs of axes of product groups of at most this many fields.
MAX_HEATMAP_FIELDS = 3


def sensitivity_axes(group: SweepAxes) -> list[str]:
    """The axes of a sweep group that get a line plot: each field of a product group, the first
    field of a zip group (its other fields move with it)."""
    return list(group.fields) if group.mode == "product" else list(group.fields[:1])


def sensitivity_pairs(group: SweepAxes) -> list[tuple[str, str]]:
    """The pairs of axes of a sweep group that get a heatmap (product groups of 2 or 3 fields)."""
    if group.mode != "product" or not 2 <= len(group.fields) <= MAX_HEATMAP_FIELDS:
        return []
    return list(itertools.combinations(group.fields, 2))


def _stem(group: SweepAxes, axes: Sequence[str]) -> str:
    name = "+".join(axes)
    return "sensitivity_g{}_{}".format(group.index, re.sub(r"[^A-Za-z0-9_.+-]", "_", name))


def _numeric(values: Sequence[Any]) -> bool:
    return all(isinstance(v, int | float) and not isinstance(v, bool) for v in values)


def _positions(values: Sequence[Any]) -> np.ndarray:
    return np.asarray(values, dtype=float) if _numeric(values) else np.arange(len(values))


def _combo_label(combo: Mapping[str, Any]) -> str:
    return ", ".join(f"{k.split('.')[-1]}={format_value(v)}" for k, v in combo.items())


def _other_axes_values(group: SweepAxes, others: Sequence[str]) -> list[dict[str, Any]]:
    """Every combination of the values of the axes ``others`` of a group (``[{}]`` for none)."""
    return [
        dict(zip(others, c, strict=True))
        for c in itertools.product(*(group.values(f) for f in others))
    ]


def _sensitivity_cells(rows: Sequence[SensitivityRow]) -> list[tuple[str, str]]:
    return sorted({(r.gait, r.scenario) for r in rows})


def sensitivity_lines(
    rows: Sequence[SensitivityRow],
    group: SweepAxes,
    axis: str,
    arms: tuple[str, str],
    out: Path,
) -> tuple[str, ...]:
    """Improvement of ``arms[1]`` over ``arms[0]`` with its CI (top) and every arm's fall rate
    (bottom) against ``axis``, one panel column per cell; one line per value of the group's
    other axes (a zip group: its other fields move with ``axis``, named in the ticks)."""
    cells = _sensitivity_cells(rows)
    if not cells:
        return ()
    plt = pyplot()
    values = group.values(axis)
    others = [f for f in group.fields if f != axis] if group.mode == "product" else []
    combos = _other_axes_values(group, others)
    x_all = _positions(values)
    arm_names = sorted({a for r in rows for a in r.ran}, key=lambda a: (a not in arms, a))
    styles = ["-", "--", ":", "-."]
    fig, axes = plt.subplots(
        2, len(cells), figsize=(4.6 * len(cells), 6.2), squeeze=False, sharex="col"
    )
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for col, (gait, scenario) in enumerate(cells):
        top, bottom = axes[0][col], axes[1][col]
        for k, combo in enumerate(combos or [{}]):
            color = colors[k % len(colors)]
            mine = [
                r
                for r in rows
                if (r.gait, r.scenario) == (gait, scenario)
                and all(point_values(r.point).get(f) == v for f, v in combo.items())
            ]
            at = {repr(r.values[axis]): r for r in mine}
            picked = [(x, at[repr(v)]) for x, v in zip(x_all, values, strict=True) if repr(v) in at]
            if not picked:
                continue
            x = np.array([p[0] for p in picked])
            imp = np.array([p[1].improvement_pct for p in picked])
            lo = np.array([p[1].ci_low for p in picked])
            hi = np.array([p[1].ci_high for p in picked])
            err = np.vstack(
                [np.where(np.isfinite(lo), imp - lo, 0), np.where(np.isfinite(hi), hi - imp, 0)]
            )
            label = _combo_label(combo) or None
            top.errorbar(x, imp, yerr=err, color=color, marker="o", ms=4, capsize=3, label=label)
            for j, arm in enumerate(arm_names):
                rate = [p[1].fall_rate(arm) if arm in p[1].ran else np.nan for p in picked]
                name = f"{arm}" + (f" ({label})" if label else "")
                bottom.plot(
                    x, rate, color=color, ls=styles[j % len(styles)], marker=".", label=name
                )
        top.axhline(0.0, color="k", lw=0.7)
        top.set_title(f"{gait} — {scenario}")
        top.set_ylabel(f"improvement of {arms[1]} [%]")
        bottom.set_ylabel("fall rate")
        bottom.set_ylim(-0.02, 1.02)
        bottom.set_xlabel(axis)
        if not _numeric(values) or group.mode == "zip":
            ticks = (
                [
                    " / ".join(format_value(point_values(k)[f]) for f in group.fields)
                    for k in group.points
                ]
                if group.mode == "zip"
                else [format_value(v) for v in values]
            )
            bottom.set_xticks(x_all, ticks[: len(x_all)], fontsize=7)
        for ax in (top, bottom):
            if ax.get_legend_handles_labels()[0]:
                ax.legend(fontsize=7)
    fig.tight_layout()
    return _save(fig, out, _stem(group, [axis]))


def sensitivity_heatmap(
    rows: Sequence[SensitivityRow],
    group: SweepAxes,
    pair: tuple[str, str],
    arms: tuple[str, str],
    out: Path,
) -> tuple[str, ...]:
    """Heatmaps over two axes of a product group: the improvement of ``arms[1]`` over
    ``arms[0]`` (annotated with its CI) and every arm's fall rate, one row of panels per cell
    (and per value of a third axis)."""
    a, b = pair
    combos = _other_axes_values(group, [f for f in group.fields if f not in pair])
    panels = [(cell, combo) for cell in _sensitivity_cells(rows) for combo in combos]
    if not panels:
        return ()
    va, vb = group.values(a), group.values(b)
    arm_names = sorted({n for r in rows for n in r.ran}, key=lambda n: (n not in arms, n))
    plt = pyplot()
    ncol = 1 + len(arm_names)
    fig, axes = plt.subplots(
        len(panels),
        ncol,
        figsize=(3.2 * ncol + 1.0, 2.6 * len(panels) + 0.4),
        squeeze=False,
    )
    for i, ((gait, scenario), combo) in enumerate(panels):
        grid = _heatmap_grid(rows, (gait, scenario), combo, pair, (va, vb))
        imp, text, rates = _heatmap_values(grid, va, vb, arm_names)
        where = f"{gait} — {scenario}" + (f" ({_combo_label(combo)})" if combo else "")
        span = np.nanmax(np.abs(imp)) if np.isfinite(imp).any() else 1.0
        span = max(float(span), 1e-9)
        maps = [(imp, "RdBu", -span, span, f"improvement of {arms[1]} [%]", text)]
        maps += [(rates[n], "Oranges", 0.0, 1.0, f"fall rate {n}", None) for n in arm_names]
        for j, (values, cmap, lo, hi, title, notes) in enumerate(maps):
            ax = axes[i][j]
            im = ax.imshow(values, cmap=cmap, vmin=lo, vmax=hi, origin="lower", aspect="auto")
            ax.set_xticks(range(len(vb)), [format_value(v) for v in vb], fontsize=7)
            ax.set_yticks(range(len(va)), [format_value(v) for v in va], fontsize=7)
            ax.set_xlabel(b, fontsize=8)
            ax.set_ylabel(a, fontsize=8)
            ax.set_title(f"{where}\n{title}", fontsize=8)
            _annotate_heatmap(ax, values, notes, max(abs(lo), abs(hi)))
            fig.colorbar(im, ax=ax, shrink=0.8)
    fig.tight_layout()
    return _save(fig, out, _stem(group, [a, b]))


def _heatmap_grid(
    rows: Sequence[SensitivityRow],
    cell: tuple[str, str],
    combo: Mapping[str, Any],
    pair: tuple[str, str],
    values: tuple[Sequence[Any], Sequence[Any]],
) -> dict[tuple[str, str], SensitivityRow]:
    """The rows of ``cell`` at the values ``combo`` of the other axes, by the ``repr`` of their
    values on the two axes of ``pair``."""
    a, b = pair
    grid = {}
    for r in rows:
        if (r.gait, r.scenario) != cell:
            continue
        v = point_values(r.point)
        if all(v.get(f) == x for f, x in combo.items()):
            grid[(repr(v[a]), repr(v[b]))] = r
    return grid


def _heatmap_values(
    grid: Mapping[tuple[str, str], SensitivityRow],
    va: Sequence[Any],
    vb: Sequence[Any],
    arm_names: Sequence[str],
) -> tuple[np.ndarray, list[list[str]], dict[str, np.ndarray]]:
    """Improvement [len(va), len(vb)] with its annotations (value and CI) and each arm's fall
    rate over the grid (NaN where no row)."""
    imp = np.full((len(va), len(vb)), np.nan)
    text = [["" for _ in vb] for _ in va]
    rates = {n: np.full((len(va), len(vb)), np.nan) for n in arm_names}
    for ia, xa in enumerate(va):
        for ib, xb in enumerate(vb):
            r = grid.get((repr(xa), repr(xb)))
            if r is None:
                continue
            imp[ia, ib] = r.improvement_pct
            ci = (
                f"\n[{r.ci_low:+.1f}, {r.ci_high:+.1f}]"
                if np.isfinite(r.ci_low) and np.isfinite(r.ci_high)
                else ""
            )
            text[ia][ib] = (
                f"{r.improvement_pct:+.1f}{ci}" if np.isfinite(r.improvement_pct) else "n/a"
            )
            for n in arm_names:
                rates[n][ia, ib] = r.fall_rate(n) if n in r.ran else np.nan
    return imp, text, rates


def _annotate_heatmap(
    ax: Any, values: np.ndarray, notes: list[list[str]] | None, extreme: float
) -> None:
    """Write each cell's note (or its value to two decimals) on a heatmap, in white where the
    cell's colour is dark (beyond 0.6 of ``extreme``)."""
    for ia in range(values.shape[0]):
        for ib in range(values.shape[1]):
            label = (
                notes[ia][ib]
                if notes is not None
                else (f"{values[ia, ib]:.2f}" if np.isfinite(values[ia, ib]) else "")
            )
            dark = np.isfinite(values[ia, ib]) and abs(values[ia, ib]) > 0.6 * extreme
            color = "white" if dark else "black"
            ax.text(ib, ia, label, ha="center", va="center", fontsize=6, color=color)
