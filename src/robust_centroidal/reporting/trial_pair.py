"""The trial pair a report shows in 3-D: the baseline's and the compared arm's trial of one cell
with the same trial index (the same seed: the same push and debris), side by side.

By default the pair is taken from the first cell (sorted by gait, scenario) that has one: among
its completed pairs (both trials ``ok``, slippage recorded, both trial files present) the one
whose slippage difference (baseline - compared) is the median (the lower one for an even count,
ties by sweep point and trial index), a typical pair rather than the best or the worst. A cell
without completed pairs falls back to its first pair with both trial files (fallen trials). A
cell and a trial index can be chosen instead. In a sweep campaign the two trials also share
their sweep point (a trial index recurs at every point: the first point that has it is taken).
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..errors import ConfigError
from ..file_checks import check_npz, npz_errors
from .data import CampaignData
from .figures import resolve
from .tables import Arm, Cell, cells_of

if TYPE_CHECKING:
    from ..viewer import Scene

#: Distance between the two trials in the 3-D view [m] (the compared one along -y, in front).
VIEWER_SPACING = 0.8
#: How much farther than for one trial the camera stands, in viewer camera offsets (both
#: robots in view).
CAMERA_BACK_OFF = 0.3


@dataclass(frozen=True)
class TrialPair:
    """Two trials of one cell with the same trial index.

    Attributes:
        cell: (gait, scenario); trial: the trial index; seed: its seed.
        arms: (baseline, compared); rows: their ``trials`` rows, in the same order.
        plans: their ``plans`` rows (None where the database has none).
        reason: how the pair was chosen, a noun phrase.
        point: their sweep point key (``''`` without a sweep).
    """

    cell: Cell
    trial: int
    seed: int
    arms: tuple[Arm, Arm]
    rows: tuple[Mapping[str, Any], Mapping[str, Any]]
    plans: tuple[Mapping[str, Any] | None, Mapping[str, Any] | None]
    reason: str
    point: str = ""


def parse_cell(text: str, cells: tuple[Cell, ...]) -> Cell:
    """``GAIT/SCENARIO`` as a cell of ``cells``.

    Raises:
        ConfigError: not of that form or not a cell of the campaign (listing them).
    """
    names = ", ".join(f"{g}/{s}" for g, s in cells)
    gait, _, scenario = text.partition("/")
    if (gait, scenario) not in cells:
        raise ConfigError(f"--viewer-cell must be one of {names}, got {text!r}")
    return gait, scenario


def _has_file(data: CampaignData, row: Mapping[str, Any] | None) -> bool:
    if row is None:
        return False
    path = resolve(data.db, row.get("series_path"))
    return path is not None and path.is_file()


Key = tuple[str, int]  # (sweep point, trial index)


def _by_trial(
    data: CampaignData, cell: Cell, arms: tuple[Arm, Arm]
) -> dict[Key, list[Mapping[str, Any] | None]]:
    """(point, trial index) -> [baseline row, compared row] of the cell (None where missing),
    sorted."""
    out: dict[Key, list[Mapping[str, Any] | None]] = {}
    for r in data.trials:
        if (r["gait"], r["scenario"]) != cell:
            continue
        for side, arm in enumerate(arms):
            if arm.holds(r):
                key = (r.get("point") or "", int(r["trial"]))
                out.setdefault(key, [None, None])[side] = r
    return dict(sorted(out.items()))


def _with_files(data: CampaignData, cell: Cell, arms: tuple[Arm, Arm]) -> dict[Key, list]:
    return {k: rows for k, rows in _by_trial(data, cell, arms).items() if _both_files(data, rows)}


def _both_files(data: CampaignData, rows: list) -> bool:
    return all(_has_file(data, r) for r in rows)


def _plan_row(data: CampaignData, row: Mapping[str, Any]) -> Mapping[str, Any] | None:
    key = (row["gait"], row["planner"], row["config_hash"])
    return next((p for p in data.plans if (p["gait"], p["planner"], p["config_hash"]) == key), None)


def _pair(
    data: CampaignData, cell: Cell, key: Key, rows: list, arms: tuple[Arm, Arm], reason: str
) -> TrialPair:
    a, b = rows
    return TrialPair(
        cell=cell,
        trial=key[1],
        seed=int(a["seed"]),
        arms=arms,
        rows=(a, b),
        plans=(_plan_row(data, a), _plan_row(data, b)),
        reason=reason,
        point=key[0],
    )


def _median_pair(
    data: CampaignData, cell: Cell, arms: tuple[Arm, Arm]
) -> tuple[Key, list, str] | None:
    pairs = _with_files(data, cell, arms)
    complete = {
        k: rows
        for k, rows in pairs.items()
        if all(r["status"] == "ok" and r.get("slippage") is not None for r in rows)
    }
    if complete:
        order = sorted(
            complete, key=lambda k: (complete[k][0]["slippage"] - complete[k][1]["slippage"], k)
        )
        k = order[(len(order) - 1) // 2]
        reason = (
            f"the pair with the median slippage difference ({arms[0].name} - {arms[1].name}) "
            f"of the cell's {len(order)} completed pairs"
        )
        return k, complete[k], reason
    if pairs:
        k = next(iter(pairs))
        return k, pairs[k], "the cell's first pair with both trial files (no pair completed)"
    return None


def choose_trial_pair(
    data: CampaignData,
    arms: tuple[Arm, Arm],
    cell: str | Cell | None = None,
    trial: int | None = None,
) -> TrialPair | None:
    """The pair of ``arms`` (baseline, compared) to show; None when no cell has one.

    Args:
        cell: ``GAIT/SCENARIO`` or (gait, scenario); default: the first cell with a pair.
        trial: a trial index; default: the median pair (see the module docstring).

    Raises:
        ConfigError: an unknown cell, or a trial index without both arms' trial files (naming
            the indices that have them).
    """
    cells = cells_of(data.trials)
    if isinstance(cell, str):
        cell = parse_cell(cell, cells)
    elif cell is not None and tuple(cell) not in cells:
        cell = parse_cell("/".join(cell), cells)
    if trial is not None:
        candidates = [cell] if cell is not None else list(cells)
        have: set[int] = set()
        for c in candidates:
            pairs = _with_files(data, c, arms)
            for key, rows in pairs.items():
                if key[1] == trial:
                    reason = f"the trial asked for (--viewer-trial {trial})"
                    return _pair(data, c, key, rows, arms, reason)
            have |= {i for _, i in pairs}
        where = f"cell {cell[0]}/{cell[1]}" if cell is not None else "any cell"
        shown = ", ".join(map(str, sorted(have))) or "none"
        raise ConfigError(
            f"--viewer-trial must be a trial index with both arms' trial files in {where} "
            f"(those: {shown}), got {trial}"
        )
    for c in [cell] if cell is not None else cells:
        found = _median_pair(data, c, arms)
        if found is not None:
            key, rows, reason = found
            return _pair(data, c, key, rows, arms, reason)
    return None


def _scene_key(name: str) -> str:
    """An arm name as a meshcat path element (no ``/``)."""
    return re.sub(r"[^A-Za-z0-9_.+-]", "_", name) or "arm"


def trial_pair_scene(pair: TrialPair, db_path: str | Path) -> Scene:
    """The two trials side by side (baseline first, along -y), each over its plan's forces.

    The plans' ghost robots are left out (one robot's meshes per trial in the page).

    Raises:
        PlanFileError: a trial or plan file cannot be read.
    """
    from ..plans.file_format import load_plan
    from ..viewer import SceneOptions, build_trial_scene, combine_scenes, load_trial
    from ..viewer.render import CAMERA_OFFSET

    db = Path(db_path)
    options = SceneOptions(planned_robot=False)
    scenes: dict[str, Scene] = {}
    for arm, row, plan_row in zip(pair.arms, pair.rows, pair.plans, strict=True):
        trial = load_trial(resolve(db, row["series_path"]))
        plan = None
        plan_path = resolve(db, plan_row["path"]) if plan_row is not None else None
        if plan_path is not None:
            path = check_npz(plan_path, "plan file")
            with npz_errors(path, "plan file"):
                plan = load_plan(path)
        key = _scene_key(arm.name)
        key = key if key not in scenes else f"{key}_2"
        title = f"{arm.name}: {row['status']}"
        scenes[key] = build_trial_scene(trial, plan=plan, options=options, title=title)
    gait, scenario = pair.cell
    base, comp = (a.name for a in pair.arms)
    point = f", point {pair.point}" if pair.point else ""
    title = (
        f"{gait} — {scenario}{point}, trial {pair.trial} (seed {pair.seed}): {base} at the "
        f"back, {comp} in front"
    )
    scene = combine_scenes(scenes, spacing=VIEWER_SPACING, title=title)
    # the page's camera stands at target + CAMERA_OFFSET, looking at the target: a target moved
    # toward the camera along that line keeps the view's direction and centre, farther away
    target = scene.camera_target + CAMERA_BACK_OFF * CAMERA_OFFSET
    return dataclasses.replace(scene, camera_target=target)
