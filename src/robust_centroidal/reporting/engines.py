"""The report's engine tables (pure functions, no files), for a campaign whose trials ran in
several physics engines (the store's ``engine`` column, ``campaign.engines``):

* every table of the report is computed per engine (its rows carry the engine);
* **side by side**: the comparison of the two arms (baseline against compared), one column per
  engine, cell by cell: does the comparison come out the same in both engines?
* **engine effect**: each arm against itself in another engine, paired by trial index (trial
  ``i`` meets the same push and debris in every engine): how much the engine alone changes
  each metric, with the same paired statistics as the comparison.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from ..campaign.status import spec_engines
from ..campaign.store import DEFAULT_ENGINE
from .tables import METRICS, Arm, Cell, ComparisonRow, comparison_table


def _engine(row: Mapping[str, Any]) -> str:
    return row.get("engine") or DEFAULT_ENGINE


def engines_of(spec: Mapping[str, Any], rows: Sequence[Mapping[str, Any]]) -> tuple[str, ...]:
    """The engines of the rows, in spec order (then any others, sorted)."""
    found = {_engine(r) for r in rows}
    listed = [e for e in spec_engines(dict(spec)) if e in found] if spec else []
    return tuple(listed + sorted(found - set(listed)))


def rows_in(rows: Sequence[Mapping[str, Any]], engine: str) -> list[Mapping[str, Any]]:
    """The rows of one engine."""
    return [r for r in rows if _engine(r) == engine]


def tagged(rows: Sequence[Any], engine: str) -> list[Any]:
    """Table rows (:class:`~.tables.ComparisonRow`, :class:`~.tables.ArmRow`) of ``engine``."""
    return [dataclasses.replace(r, engine=engine) for r in rows]


@dataclass(frozen=True)
class SideBySideRow:
    """One cell, point and metric of the comparison, per engine (``by_engine``: the engines
    that have the row)."""

    gait: str
    scenario: str
    point: str
    metric: str
    by_engine: dict[str, ComparisonRow]

    def to_dict(self) -> dict[str, Any]:
        return {
            "gait": self.gait,
            "scenario": self.scenario,
            "point": self.point,
            "metric": self.metric,
            "by_engine": {e: r.to_dict() for e, r in self.by_engine.items()},
        }


def side_by_side(comparison: Sequence[ComparisonRow]) -> list[SideBySideRow]:
    """The comparison rows grouped by (gait, scenario, point, metric), in their order."""
    groups: dict[tuple[str, str, str, str], dict[str, ComparisonRow]] = {}
    for r in comparison:
        groups.setdefault((r.gait, r.scenario, r.point, r.metric), {})[r.engine] = r
    return [SideBySideRow(*key, by_engine=rows) for key, rows in groups.items()]


@dataclass(frozen=True)
class EngineEffectRow:
    """One arm in one cell: its trials in ``engine`` against its trials in ``reference`` (the
    campaign's first engine), paired by trial index (``row``: baseline = ``reference``)."""

    arm: str
    reference: str
    engine: str
    row: ComparisonRow

    def to_dict(self) -> dict[str, Any]:
        return {
            "arm": self.arm,
            "reference": self.reference,
            "engine": self.engine,
            **self.row.to_dict(),
        }


def engine_effect_table(
    rows: Sequence[Mapping[str, Any]],
    arms: Sequence[Arm],
    engines: Sequence[str],
    cells: Sequence[Cell] | None = None,
    metrics: Sequence[str] = METRICS,
    seed: int = 0,
    points: Sequence[str] | None = None,
) -> list[EngineEffectRow]:
    """Per arm and every engine after the first: :func:`~.tables.comparison_table` of the
    arm's trials in the first engine (baseline) against its trials in that engine."""
    reference, out = engines[0], []
    for arm in arms:
        base = dataclasses.replace(arm, name=f"{arm.name}@{reference}", engine=reference)
        for engine in engines[1:]:
            other = dataclasses.replace(arm, name=f"{arm.name}@{engine}", engine=engine)
            table = comparison_table(rows, base, other, cells, metrics, seed=seed, points=points)
            out += [EngineEffectRow(arm.name, reference, engine, r) for r in table]
    return out
