"""What a report says, as data: every renderer (Markdown, HTML) draws from :class:`ReportContent`.

:func:`report_content` reads one campaign, computes the tables (:mod:`.tables`), draws the
figures into the report folder (:mod:`.figures`) and returns them together with the texts that
explain them.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from . import figures as fig
from .data import read_campaign
from .engines import (
    EngineEffectRow,
    SideBySideRow,
    engine_effect_table,
    engines_of,
    rows_in,
    side_by_side,
    tagged,
)
from .tables import (
    METRICS,
    Arm,
    ArmRow,
    Cell,
    ComparisonRow,
    SensitivityRow,
    SweepAxes,
    arm_table,
    arms_of,
    cells_of,
    comparison_table,
    points_of,
    select_arms,
    sensitivity_table,
    sweep_axes,
    swept_of,
)

#: The metric of the sensitivity figures (the tables hold every metric).
SENSITIVITY_METRIC = "slippage"

METRIC_NOTE = (
    "`slippage` is the length the feet slid [m]; `slippage_outside_push` the part of it outside "
    "the push and its recovery window, i.e. the slip that the motion causes and the push does "
    "not explain; `tracking_cost` the centroidal tracking cost."
)


@dataclass(frozen=True)
class Figure:
    """A figure of the report.

    Attributes:
        key: ``force_ratio``, ``outcomes``, ``slip_split``, ``cell/<gait>/<scenario>``, or
            ``sensitivity/<group>/<field>`` (one axis) and ``sensitivity/<group>/<field>+<field>``
            (two axes).
        title, caption: what to print above and beside it.
        files: file names relative to the report folder, PNG first, then SVG.
        cell: the (gait, scenario) of a per-cell figure, else None.
    """

    key: str
    title: str
    caption: str
    files: tuple[str, ...]
    cell: Cell | None = None

    def to_dict(self) -> dict[str, Any]:
        return {
            "key": self.key,
            "title": self.title,
            "caption": self.caption,
            "files": list(self.files),
            "cell": list(self.cell) if self.cell else None,
        }


@dataclass(frozen=True)
class ReportContent:
    """Everything a report shows, for any renderer.

    Attributes:
        db: the database file; out: the report folder (figure files are relative to it).
        campaign: the campaign's name; n_trials: its trial rows.
        arms: every arm with trials, in spec order; baseline, compare: the two compared.
        cells: the (gait, scenario) cells, sorted.
        metrics: the metrics of the tables.
        comparison: one :class:`~.tables.ComparisonRow` per cell x sweep point x metric
            (baseline vs compared, paired by trial index).
        arm_rows: one :class:`~.tables.ArmRow` per cell x sweep point x arm (outcomes, mean
            metrics).
        figures: the figures that were drawn (none with ``figures=False``).
        notes: ``statistics``, ``metrics``, ``arms`` (and ``sweep`` for a sweep campaign):
            Markdown sentences that explain the tables (plain text with backticks for names).
        points: the sweep point keys, in spec order (``('',)`` without a sweep; see
            :func:`~robust_centroidal.campaign.sweep.point_label` for a readable form).
        swept: the swept fields (the columns of the points).
        sweep: the sweep groups (:class:`~.tables.SweepAxes`).
        sensitivity: one :class:`~.tables.SensitivityRow` per sweep group x cell x point x
            metric: the comparison row there and every arm's falls (empty without a sweep).
        sensitivity_metric: the metric of the sensitivity figures.
        engines: the engines the trials ran in, in spec order; the tables are per engine (their
            rows name it), the sensitivity, the figures and the viewer's pair are the first
            engine's.
        side_by_side: with several engines, the comparison per engine, cell by cell.
        engine_effect: with several engines, every arm against itself in the first engine.
    """

    db: Path
    out: Path
    campaign: str
    n_trials: int
    arms: tuple[Arm, ...]
    baseline: Arm
    compare: Arm
    cells: tuple[Cell, ...]
    metrics: tuple[str, ...]
    comparison: tuple[ComparisonRow, ...]
    arm_rows: tuple[ArmRow, ...]
    figures: tuple[Figure, ...]
    notes: dict[str, str]
    points: tuple[str, ...] = ("",)
    swept: tuple[str, ...] = ()
    sweep: tuple[SweepAxes, ...] = ()
    sensitivity: tuple[SensitivityRow, ...] = ()
    sensitivity_metric: str = SENSITIVITY_METRIC
    engines: tuple[str, ...] = ("pybullet",)
    side_by_side: tuple[SideBySideRow, ...] = ()
    engine_effect: tuple[EngineEffectRow, ...] = ()

    @property
    def has_sweep(self) -> bool:
        return bool(self.swept)

    @property
    def has_engines(self) -> bool:
        """Whether the trials ran in several engines."""
        return len(self.engines) > 1

    def figure(self, key: str) -> Figure | None:
        """The figure ``key`` or None."""
        return next((f for f in self.figures if f.key == key), None)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (NaN as None)."""
        return _no_nan(
            {
                "db": str(self.db),
                "out": str(self.out),
                "campaign": self.campaign,
                "n_trials": self.n_trials,
                "arms": [vars(a) for a in self.arms],
                "baseline": self.baseline.name,
                "compare": self.compare.name,
                "cells": [list(c) for c in self.cells],
                "metrics": list(self.metrics),
                "comparison": [r.to_dict() for r in self.comparison],
                "arm_rows": [r.to_dict() for r in self.arm_rows],
                "figures": [f.to_dict() for f in self.figures],
                "notes": dict(self.notes),
                "points": list(self.points),
                "swept": list(self.swept),
                "sweep": [g.to_dict() for g in self.sweep],
                "sensitivity": [r.to_dict() for r in self.sensitivity],
                "sensitivity_metric": self.sensitivity_metric,
                "engines": list(self.engines),
                "side_by_side": [r.to_dict() for r in self.side_by_side],
                "engine_effect": [r.to_dict() for r in self.engine_effect],
            }
        )


def _no_nan(obj: Any) -> Any:
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: _no_nan(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_no_nan(v) for v in obj]
    return obj


def statistics_note(baseline: Arm, compare: Arm) -> str:
    """How the comparison table is computed, in words."""
    return (
        f"`{baseline.name}` (baseline) against `{compare.name}`, over the trial pairs of each "
        "cell (same trial index: the same push and debris for both arms) in which both trials "
        "completed; falls and errors are counted per arm below. A metric that is NULL in a "
        "pair (a row written before the metric existed) leaves that pair out of that metric "
        "only: the pairs column says how many. Improvement = (baseline - compared) / baseline "
        f"of the means; positive means `{compare.name}` is better (lower). p: two-sided paired "
        "sign-flip (permutation) test of the mean difference; 95 % CI: the improvements that "
        "the same test does not reject at 5 % (test inversion), so the CI excludes 0 exactly "
        "when p < 0.05 ([-inf, +inf]: too few pairs to reject any). A cell whose pairs all "
        "differ by the same amount is deterministic (n_eff = 1): its improvement is exact and "
        "has no CI and no p."
    )


def sweep_note(swept: tuple[str, ...], points: tuple[str, ...], metric: str) -> str:
    """What the rows of a sweep campaign are, in words."""
    fields = ", ".join(f"`{f}`" for f in swept)
    return (
        f"The campaign sweeps {fields} over {len(points)} points: every table has one row per "
        "cell and point (the point's values in its columns; a field its group does not sweep "
        "keeps the spec's value there). Trial `i` has the same seed at every point, so the "
        "push and debris draws are the same unit variates, scaled by the point's scenario. "
        "The sensitivity section follows the improvement of the compared arm and every arm's "
        f"falls along each swept axis (figures: `{metric}`); the per-trial slippage and "
        "tracking curves are not drawn (they would mix the points)."
    )


def engines_note(engines: tuple[str, ...]) -> str:
    """What the tables of a campaign with several engines are, in words."""
    names = ", ".join(f"`{e}`" for e in engines)
    return (
        f"The trials ran in the engines {names}: every table has one row per engine, trial `i` "
        "of a cell meets the same push and debris in each. *Engines side by side* puts the "
        "comparison of the two arms per engine next to each other; *engine effect* pairs each "
        f"arm's trial `i` in `{engines[0]}` with its trial `i` in another engine (improvement "
        f"> 0: lower there). The figures, the sensitivity and the 3-D pair show the "
        f"`{engines[0]}` trials."
    )


def arms_note(arms: tuple[Arm, ...]) -> str:
    names = ", ".join(f"`{a.name}` ({a.planner}, {a.controller})" for a in arms)
    return (
        f"Arms (planner, controller): {names}. Means over each arm's completed trials; a "
        "metric recorded by fewer of them shows their number (n)."
    )


def _sensitivity_figures(
    rows: tuple[SensitivityRow, ...],
    groups: tuple[SweepAxes, ...],
    arms: tuple[Arm, Arm],
    metric: str,
    out: Path,
) -> list[Figure]:
    drawn = []
    base, comp = arms
    for group in groups:
        mine = [r for r in rows if r.group == group.index and r.metric == metric]
        for axis in fig.sensitivity_axes(group):
            title = f"Sensitivity to {axis}"
            caption = (
                f"Top: improvement of `{comp.name}` over `{base.name}` in `{metric}` [%] with "
                "its 95 % CI (paired by trial), per cell, against the swept value; one line per "
                "value of the group's other axes. Bottom: the fraction of trials that fell, per "
                "arm."
            )
            files = fig.sensitivity_lines(mine, group, axis, (base.name, comp.name), out)
            drawn.append(Figure(f"sensitivity/{group.index}/{axis}", title, caption, files))
        for a, b in fig.sensitivity_pairs(group):
            title = f"Sensitivity map: {a} x {b}"
            caption = (
                f"Improvement of `{comp.name}` over `{base.name}` in `{metric}` [%] (its 95 % "
                "CI below it) and each arm's fall rate at every point of the grid, per cell."
            )
            files = fig.sensitivity_heatmap(mine, group, (a, b), (base.name, comp.name), out)
            drawn.append(Figure(f"sensitivity/{group.index}/{a}+{b}", title, caption, files))
    return drawn


def _draw(
    data: Any,
    arms: tuple[Arm, ...],
    cells: tuple[Cell, ...],
    arm_rows: list[ArmRow],
    out: Path,
    sweep: bool = False,
) -> tuple[Figure, ...]:
    planners = list(dict.fromkeys(a.planner for a in arms))
    drawn = [
        Figure(
            "force_ratio",
            "Planned forces (Fig. 4)",
            "Max over feet of ‖f_t‖ / f_z of each planner's plan; the dashed line is the "
            "plan's friction coefficient μ.",
            fig.force_ratio(data.plans, planners, data.db, out),
        ),
    ]
    if sweep:  # the other figures would mix the sweep points
        return tuple(f for f in drawn if f.files)
    drawn += [
        Figure(
            "outcomes",
            "Outcomes",
            "Trials per status (ok, fell, error) per cell and arm.",
            fig.outcomes(arm_rows, out),
        ),
        Figure(
            "slip_split",
            "Where the slip happens",
            "Mean slippage per completed trial, split into the push and its recovery window "
            "and the rest of the motion. Slip inside the window is the push's; slip outside it "
            "is what the plan itself causes, the part a better plan can remove.",
            fig.slip_split(data.trials, arms, cells, out),
        ),
    ]
    for gait, scenario in cells:
        drawn.append(
            Figure(
                f"cell/{gait}/{scenario}",
                f"{gait} — {scenario}",
                "Normalized cumulative slippage and tracking cost: mean and one standard "
                "deviation over each arm's trials (Figs. 5-6).",
                fig.cell_curves(data.trials, arms, data.db, out, gait, scenario),
                cell=(gait, scenario),
            )
        )
    return tuple(f for f in drawn if f.files)


def _all_figures(
    data: Any,
    arms: tuple[Arm, ...],
    compared: tuple[Arm, Arm],
    arm_rows: list[ArmRow],
    sensitivity: tuple[SensitivityRow, ...],
    groups: tuple[SweepAxes, ...],
    out: Path,
) -> tuple[Figure, ...]:
    """Draw the figures of ``data``'s trials (one engine's) into ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    drawn = _draw(data, arms, cells_of(data.trials), arm_rows, out, sweep=bool(groups))
    if sensitivity:
        metric = SENSITIVITY_METRIC
        figures = _sensitivity_figures(sensitivity, groups, compared, metric, out)
        drawn += tuple(f for f in figures if f.files)
    return drawn


def _per_engine(
    rows: list[dict[str, Any]],
    engines: tuple[str, ...],
    arms: tuple[Arm, ...],
    compared: tuple[Arm, Arm],
    points: tuple[str, ...],
    seed: int,
) -> tuple[list[ComparisonRow], list[ArmRow]]:
    """The comparison and the arm table of each engine's rows (rows tagged with the engine)."""
    comparison: list[ComparisonRow] = []
    arm_rows: list[ArmRow] = []
    cells = cells_of(rows)
    for engine in engines:
        mine = rows_in(rows, engine)
        table = comparison_table(mine, *compared, cells, METRICS, seed=seed, points=points)
        comparison += tagged(table, engine)
        arm_rows += tagged(arm_table(mine, arms, cells, METRICS, points=points), engine)
    return comparison, arm_rows


def report_content(
    db_path: str | Path,
    out: str | Path,
    *,
    campaign: str | None = None,
    baseline: str | None = None,
    compare: str | None = None,
    figures: bool = True,
    seed: int = 0,
) -> ReportContent:
    """Read one campaign of ``db_path``, compute its tables and draw its figures into ``out``.

    Args:
        campaign: the campaign (default: the database's only one).
        baseline, compare: arm names (``planner`` or ``planner+controller``); by default the
            first arm of the spec against the other one, when there are two.
        figures: draw the figures (``False``: tables only, nothing written).
        seed: seed of the bootstrap and permutation resampling.

    Raises:
        CampaignError: an unreadable database, an unknown or ambiguous campaign, no trials.
        ConfigError: an unknown arm, or more than two arms without ``compare``.
        PlanFileError: a plan or trial file the figures need cannot be read.
    """
    data = read_campaign(db_path, campaign)
    out = Path(out)
    arms = arms_of(data.spec, data.trials)
    base, comp = select_arms(arms, baseline, compare)
    cells = cells_of(data.trials)
    points = points_of(data.spec, data.trials)
    swept = swept_of(data.spec)
    groups = sweep_axes(data.spec)
    engines = engines_of(data.spec, data.trials)
    comparison, arm_rows = _per_engine(data.trials, engines, arms, (base, comp), points, seed)
    first_arms = [r for r in arm_rows if r.engine == engines[0]]
    first_comparison = [r for r in comparison if r.engine == engines[0]]
    sensitivity = tuple(sensitivity_table(first_comparison, first_arms, groups))
    drawn: tuple[Figure, ...] = ()
    if figures:
        first = dataclasses.replace(data, trials=rows_in(data.trials, engines[0]))
        drawn = _all_figures(first, arms, (base, comp), first_arms, sensitivity, groups, out)
    notes = {
        "statistics": statistics_note(base, comp),
        "metrics": METRIC_NOTE,
        "arms": arms_note(arms),
    }
    if swept:
        notes["sweep"] = sweep_note(swept, points, SENSITIVITY_METRIC)
    effect: list[EngineEffectRow] = []
    if len(engines) > 1:
        notes["engines"] = engines_note(engines)
        effect = engine_effect_table(data.trials, arms, engines, cells, METRICS, seed, points)
    return ReportContent(
        db=data.db,
        out=out,
        campaign=data.name,
        n_trials=len(data.trials),
        arms=arms,
        baseline=base,
        compare=comp,
        cells=cells,
        metrics=METRICS,
        comparison=tuple(comparison),
        arm_rows=tuple(arm_rows),
        figures=drawn,
        notes=notes,
        points=points,
        swept=swept,
        sweep=groups,
        sensitivity=sensitivity,
        engines=engines,
        side_by_side=tuple(side_by_side(comparison)) if len(engines) > 1 else (),
        engine_effect=tuple(effect),
    )
