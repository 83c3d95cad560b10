"""The report's tables, computed from trial rows (pure functions, no files).

* an **arm** is a (planner, controller) pair; it is named after its planner when the campaign
  has one controller, else ``planner+controller``;
* a **cell** is a (gait, scenario) pair; every arm of a cell ran the same trial indices with the
  same seeds (common random numbers);
* a **point** is a sweep point (its key, :mod:`robust_centroidal.campaign.sweep`; ``''`` for a
  campaign without a sweep): the tables have one row per cell and point;
* the **comparison** pairs the baseline arm's trial ``i`` with the compared arm's trial ``i`` in
  each cell at each point, over the pairs in which both trials completed (status ``ok``: a
  fallen trial's metrics cover only the time before its fall) and the metric is recorded (NULL
  values are skipped per metric and counted), and computes
  :func:`robust_centroidal.stats.compare_paired`;
* the **arm table** gives every arm's outcome counts and mean metrics per cell and point;
* the **sensitivity table** takes, for each sweep group, the comparison rows and every arm's
  falls at each of its points: the improvement of the compared arm along the swept axes.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any, NamedTuple

import numpy as np

from ..campaign.status import spec_controllers, swept_fields
from ..campaign.store import DEFAULT_CONTROLLER, DEFAULT_ENGINE, NO_POINT, TRIAL_STATUSES
from ..campaign.sweep import point_values, stored_groups
from ..errors import ConfigError
from ..stats import compare_paired

#: The metrics of the tables: total slippage, the slippage outside the push window (the slip the
#: plan causes, see :func:`robust_centroidal.metrics.push_window`) and the centroidal tracking
#: cost.
METRICS = ("slippage", "slippage_outside_push", "tracking_cost")

Cell = tuple[str, str]


@dataclass(frozen=True)
class Arm:
    """A (planner, controller) pair and its display name; with ``engine``, its trials in that
    engine only (None: in any)."""

    planner: str
    controller: str = DEFAULT_CONTROLLER
    name: str = ""
    engine: str | None = None

    def __post_init__(self) -> None:
        if not self.name:
            object.__setattr__(self, "name", self.planner)

    @property
    def full_name(self) -> str:
        return f"{self.planner}+{self.controller}"

    def holds(self, row: Mapping[str, Any]) -> bool:
        """Whether a trial row belongs to this arm."""
        controller = row.get("controller") or DEFAULT_CONTROLLER
        if self.engine is not None and (row.get("engine") or DEFAULT_ENGINE) != self.engine:
            return False
        return row["planner"] == self.planner and controller == self.controller


def _in_order(listed: Iterable[str], found: Iterable[str]) -> list[str]:
    listed = list(dict.fromkeys(listed))
    return listed + sorted(set(found) - set(listed))


def arms_of(spec: Mapping[str, Any], rows: Sequence[Mapping[str, Any]]) -> tuple[Arm, ...]:
    """The arms with trials, in spec order (planners, then controllers of each planner)."""
    present = {(r["planner"], r.get("controller") or DEFAULT_CONTROLLER) for r in rows}
    planners = _in_order((p["name"] for p in spec.get("planners", [])), (p for p, _ in present))
    controllers = _in_order(spec_controllers(spec) if spec else [], (c for _, c in present))
    single = len(controllers) == 1
    return tuple(
        Arm(p, c, p if single else f"{p}+{c}")
        for p in planners
        for c in controllers
        if (p, c) in present
    )


def find_arm(arms: Sequence[Arm], name: str, option: str) -> Arm:
    """The arm called ``name`` (its name or ``planner+controller``).

    Raises:
        ConfigError: no such arm, naming ``option`` and the arms.
    """
    for arm in arms:
        if name in (arm.name, arm.full_name):
            return arm
    raise ConfigError(f"{option} must be one of {', '.join(a.name for a in arms)}, got {name!r}")


def select_arms(
    arms: Sequence[Arm], baseline: str | None = None, compare: str | None = None
) -> tuple[Arm, Arm]:
    """The baseline and compared arms. By default the baseline is the first arm of the spec and
    the compared arm the other one when there are exactly two.

    Raises:
        ConfigError: fewer than two arms, an unknown name, the same arm twice, or more than two
            arms and no ``compare``.
    """
    names = ", ".join(a.name for a in arms)
    if len(arms) < 2:
        raise ConfigError(
            f"a report compares two arms (planner, controller); the campaign has {names}"
        )
    base = find_arm(arms, baseline, "--baseline") if baseline is not None else None
    comp = find_arm(arms, compare, "--compare") if compare is not None else None
    if base is None:
        base = next(a for a in arms if a != comp)
    if comp is None:
        others = [a for a in arms if a != base]
        if len(others) > 1:
            raise ConfigError(
                f"the campaign has the arms {names}: choose the compared one with --compare ARM"
            )
        comp = others[0]
    if base == comp:
        raise ConfigError(f"--baseline and --compare must be two different arms, got {base.name}")
    return base, comp


def cells_of(rows: Iterable[Mapping[str, Any]]) -> tuple[Cell, ...]:
    """(gait, scenario) of the rows, sorted."""
    return tuple(sorted({(r["gait"], r["scenario"]) for r in rows}))


def _point(row: Mapping[str, Any]) -> str:
    return row.get("point") or NO_POINT


def points_of(spec: Mapping[str, Any], rows: Sequence[Mapping[str, Any]]) -> tuple[str, ...]:
    """The sweep point keys of the rows, in spec order (then any others, sorted); ``('',)`` for
    a campaign without a sweep."""
    listed = [key for g in stored_groups(spec) for key in g["points"]]
    return tuple(_in_order(listed, {_point(r) for r in rows}))


class Pairs(NamedTuple):
    """Paired values of one cell and metric: ``baseline``, ``compare`` of shape ``(n,)``, and
    ``n_null``, the completed pairs left out because the metric is NULL in one of them."""

    baseline: np.ndarray
    compare: np.ndarray
    n_null: int


def _arm(arm: Arm | str) -> Arm:
    return arm if isinstance(arm, Arm) else Arm(arm)


def paired_values(
    rows: Iterable[Mapping[str, Any]],
    gait: str,
    scenario: str,
    metric: str,
    baseline: Arm | str,
    compare: Arm | str,
    point: str | None = None,
) -> Pairs:
    """The metric of the two arms' completed trials of one cell (at one sweep point, or at any
    with ``point=None``), paired by trial index."""
    base, comp = _arm(baseline), _arm(compare)
    by_trial: dict[int, dict[str, Any]] = {}
    for r in rows:
        if r["gait"] != gait or r["scenario"] != scenario or r["status"] != "ok":
            continue
        if point is not None and _point(r) != point:
            continue
        for side, arm in (("a", base), ("b", comp)):
            if arm.holds(r):
                by_trial.setdefault(int(r["trial"]), {})[side] = r.get(metric)
    both = [v for _, v in sorted(by_trial.items()) if "a" in v and "b" in v]
    pairs = [(v["a"], v["b"]) for v in both if v["a"] is not None and v["b"] is not None]
    a = np.array([p[0] for p in pairs], dtype=float)
    b = np.array([p[1] for p in pairs], dtype=float)
    return Pairs(a, b, len(both) - len(pairs))


@dataclass(frozen=True)
class ComparisonRow:
    """One cell, sweep point and metric of the comparison (improvement in %, positive: compared
    arm better; NaN where undefined, see :mod:`robust_centroidal.stats`)."""

    gait: str
    scenario: str
    metric: str
    n_pairs: int
    n_null: int
    n_eff: int
    baseline_mean: float
    compare_mean: float
    mean_difference: float
    improvement_pct: float
    ci_low: float
    ci_high: float
    p_value: float
    deterministic: bool
    point: str = NO_POINT
    engine: str = DEFAULT_ENGINE

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


#: Columns of ``summary.csv``, in order (``baseline``, ``compare``: the arms' names); a sweep
#: campaign's has one more column per swept field (:func:`summary_values`).
SUMMARY_COLUMNS = (
    "gait",
    "scenario",
    "metric",
    "baseline",
    "compare",
    "n_pairs",
    "n_null",
    "n_eff",
    "baseline_mean",
    "compare_mean",
    "mean_difference",
    "improvement_pct",
    "ci_low",
    "ci_high",
    "p_value",
    "deterministic",
)


def summary_values(row: ComparisonRow, swept: Sequence[str]) -> dict[str, Any]:
    """A comparison row's values by column name, with its point's value of each swept field
    (empty where its sweep group does not sweep the field)."""
    values = row.to_dict()
    at = point_values(row.point)
    values.update({f: at.get(f, "") for f in swept})
    return values


def _cell_points(
    rows: Sequence[Mapping[str, Any]], cells: Sequence[Cell], points: Sequence[str] | None
) -> list[tuple[str, str, str]]:
    """(gait, scenario, point) of each cell at each point that has rows in it, in order."""
    present = {(r["gait"], r["scenario"], _point(r)) for r in rows}
    if points is None:
        points = sorted({p for _, _, p in present})
    return [(g, s, p) for g, s in cells for p in points if (g, s, p) in present]


def comparison_table(
    rows: Sequence[Mapping[str, Any]],
    baseline: Arm | str,
    compare: Arm | str,
    cells: Sequence[Cell] | None = None,
    metrics: Sequence[str] = METRICS,
    seed: int = 0,
    points: Sequence[str] | None = None,
) -> list[ComparisonRow]:
    """One row per cell x point (those with rows, in the order of ``points``; default: sorted)
    x metric: the baseline arm against the compared arm."""
    out = []
    cells = cells if cells is not None else cells_of(rows)
    for gait, scenario, point in _cell_points(rows, cells, points):
        for metric in metrics:
            pairs = paired_values(rows, gait, scenario, metric, baseline, compare, point)
            c = compare_paired(pairs.baseline, pairs.compare, seed=seed)
            out.append(
                ComparisonRow(
                    gait=gait,
                    scenario=scenario,
                    metric=metric,
                    n_pairs=c.n,
                    n_null=pairs.n_null,
                    n_eff=c.n_eff,
                    baseline_mean=c.baseline,
                    compare_mean=c.compare,
                    mean_difference=c.mean_difference,
                    improvement_pct=c.improvement_pct,
                    ci_low=c.ci_low,
                    ci_high=c.ci_high,
                    p_value=c.p_value,
                    deterministic=c.deterministic,
                    point=point,
                )
            )
    return out


@dataclass(frozen=True)
class ArmRow:
    """One arm in one cell at one sweep point: trials per status, and per metric the mean over
    its completed trials (``means``, NaN if none) and how many completed trials recorded it
    (``counts``)."""

    gait: str
    scenario: str
    arm: str
    ok: int
    fell: int
    error: int
    means: dict[str, float] = field(default_factory=dict)
    counts: dict[str, int] = field(default_factory=dict)
    point: str = NO_POINT
    engine: str = DEFAULT_ENGINE

    @property
    def trials(self) -> int:
        return self.ok + self.fell + self.error

    @property
    def ran(self) -> int:
        """Trials that ran to the end or to a fall (errors left out)."""
        return self.ok + self.fell

    @property
    def fall_rate(self) -> float:
        """Falls per trial that ran (NaN if none ran)."""
        return self.fell / self.ran if self.ran else float("nan")

    def to_dict(self) -> dict[str, Any]:
        return {**asdict(self), "trials": self.trials}


def arm_table(
    rows: Sequence[Mapping[str, Any]],
    arms: Sequence[Arm],
    cells: Sequence[Cell] | None = None,
    metrics: Sequence[str] = METRICS,
    points: Sequence[str] | None = None,
) -> list[ArmRow]:
    """One row per cell x point (as in :func:`comparison_table`) x arm (arms without trials in
    a cell included, with zero counts)."""
    out = []
    cells = cells if cells is not None else cells_of(rows)
    for gait, scenario, point in _cell_points(rows, cells, points):
        cell = [
            r
            for r in rows
            if r["gait"] == gait and r["scenario"] == scenario and _point(r) == point
        ]
        for arm in arms:
            mine = [r for r in cell if arm.holds(r)]
            status = {s: sum(r["status"] == s for r in mine) for s in TRIAL_STATUSES}
            means, counts = {}, {}
            for metric in metrics:
                values = [r.get(metric) for r in mine if r["status"] == "ok"]
                values = [float(v) for v in values if v is not None]
                counts[metric] = len(values)
                means[metric] = float(np.mean(values)) if values else float("nan")
            out.append(
                ArmRow(gait, scenario, arm.name, **status, means=means, counts=counts, point=point)
            )
    return out


# ------------------------------------------------------------------------------------------
# sensitivity
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SweepAxes:
    """One sweep group of a campaign, as the report sees it.

    Attributes:
        index: its position in the spec's sweep; fields: the swept paths (the axes).
        mode: ``product`` or ``zip``; gaits: the gaits it applies to (None: all).
        points: its point keys, in grid order.
    """

    index: int
    fields: tuple[str, ...]
    mode: str
    gaits: tuple[str, ...] | None
    points: tuple[str, ...]

    def values(self, field_name: str) -> list[Any]:
        """The values of one axis, in grid order, each once."""
        seen: dict[str, Any] = {}
        for key in self.points:
            value = point_values(key)[field_name]
            seen.setdefault(repr(value), value)
        return list(seen.values())

    def to_dict(self) -> dict[str, Any]:
        return {
            "index": self.index,
            "fields": list(self.fields),
            "mode": self.mode,
            "gaits": list(self.gaits) if self.gaits is not None else None,
            "points": list(self.points),
        }


def sweep_axes(spec: Mapping[str, Any]) -> tuple[SweepAxes, ...]:
    """The sweep groups of a stored spec (none without a sweep)."""
    return tuple(
        SweepAxes(
            g["index"],
            tuple(g["fields"]),
            g["mode"],
            tuple(g["gaits"]) if g["gaits"] is not None else None,
            tuple(g["points"]),
        )
        for g in stored_groups(spec)
    )


def swept_of(spec: Mapping[str, Any]) -> tuple[str, ...]:
    """The swept fields of a stored spec, in order."""
    return tuple(swept_fields(dict(spec)))


@dataclass(frozen=True)
class SensitivityRow:
    """The comparison at one point of a sweep group, in one cell, for one metric, with every
    arm's falls there.

    Attributes:
        group: the sweep group's index; point: the point's key; values: its ``{field: value}``.
        gait, scenario, metric: as in :class:`ComparisonRow`; n_pairs, improvement_pct,
            ci_low, ci_high, p_value, deterministic: that comparison row's.
        fell, ran: per arm name, the trials that fell and that ran (ok + fell) at the point.
    """

    group: int
    gait: str
    scenario: str
    metric: str
    point: str
    values: dict[str, Any]
    n_pairs: int
    improvement_pct: float
    ci_low: float
    ci_high: float
    p_value: float
    deterministic: bool
    fell: dict[str, int]
    ran: dict[str, int]

    def fall_rate(self, arm: str) -> float:
        """Falls per trial run of ``arm`` at the point (NaN if none ran)."""
        return self.fell[arm] / self.ran[arm] if self.ran.get(arm) else float("nan")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def sensitivity_table(
    comparison: Sequence[ComparisonRow],
    arm_rows: Sequence[ArmRow],
    groups: Sequence[SweepAxes],
) -> list[SensitivityRow]:
    """One row per sweep group x cell x point of the group x metric, taken from the comparison
    rows (so the numbers are theirs) and the arm rows (falls) of that cell and point."""
    arms: dict[tuple[str, str, str], list[ArmRow]] = {}
    for a in arm_rows:
        arms.setdefault((a.gait, a.scenario, a.point), []).append(a)
    out = []
    for group in groups:
        order = {key: i for i, key in enumerate(group.points)}
        mine = [r for r in comparison if r.point in order]
        if group.gaits is not None:
            mine = [r for r in mine if r.gait in group.gaits]
        mine.sort(key=lambda r: (r.gait, r.scenario, r.metric, order[r.point]))
        for r in mine:
            here = arms.get((r.gait, r.scenario, r.point), [])
            out.append(
                SensitivityRow(
                    group=group.index,
                    gait=r.gait,
                    scenario=r.scenario,
                    metric=r.metric,
                    point=r.point,
                    values=point_values(r.point),
                    n_pairs=r.n_pairs,
                    improvement_pct=r.improvement_pct,
                    ci_low=r.ci_low,
                    ci_high=r.ci_high,
                    p_value=r.p_value,
                    deterministic=r.deterministic,
                    fell={a.arm: a.fell for a in here},
                    ran={a.arm: a.ran for a in here},
                )
            )
    return out
