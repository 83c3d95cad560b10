"""What the viewer reads from plan and trial files, through one small adapter.

A plan is the package's :class:`~robust_centroidal.plans.motion.MotionPlan` (read with
:func:`robust_centroidal.plans.file_format.load_plan`). A trial file (``simulate --out``; format in
:mod:`robust_centroidal.sim.rollout`) is read into :class:`TrialData`, the arrays the viewer
draws plus the disturbance and scenario facts from its ``meta``.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import PlanFileError
from ..plans.motion import MotionPlan

#: Series a trial file must hold for the viewer (shapes in :mod:`robust_centroidal.sim.rollout`).
TRIAL_KEYS = (
    "t",
    "base_position",
    "base_orientation",
    "joint_positions",
    "feet_positions",
    "contact_forces",
    "contact_normals",
    "contact_points",
    "in_contact",
    "slip_velocities",
    "push_force",
)
#: Knot series drawn when present (the planned and measured centroidal paths).
TRIAL_KNOT_KEYS = ("knot_times", "centroidal", "plan_centroidal")


@dataclass(frozen=True, eq=False)
class TrialData:
    """A simulated trial as the viewer needs it.

    Attributes:
        series: the 1 kHz series of :data:`TRIAL_KEYS` (state series [S+1, ...], step series
            [S, ...]) and, when present, the knot series of :data:`TRIAL_KNOT_KEYS`.
        meta: the trial's ``meta`` (seed, scenario, disturbance, ground height, metrics; the
            robot and plan in files that record them, see
            :func:`robust_centroidal.plans.file_format.plan_source`).
        source: where it came from (file name), for titles and messages.
    """

    series: dict[str, np.ndarray]
    meta: dict[str, Any] = field(default_factory=dict)
    source: str = "trial"

    @property
    def sim_dt(self) -> float:
        t = self.series["t"]
        return float(t[1] - t[0]) if len(t) > 1 else float(self.scenario.get("sim_dt", 1e-3))

    @property
    def plan_dt(self) -> float:
        return float(self.meta.get("plan_dt", 0.01))

    @property
    def scenario(self) -> dict[str, Any]:
        return dict(self.meta.get("scenario", {}))

    @property
    def friction(self) -> float:
        """Friction coefficient of the simulated ground."""
        return float(self.scenario.get("friction", np.nan))

    @property
    def slip_speed(self) -> float:
        """Slip speed [m/s] above which a foot counts as slipping (scenario.slip_speed)."""
        return float(self.scenario.get("slip_speed", 0.02))

    @property
    def ground_height(self) -> float:
        return float(self.meta.get("ground_height", 0.0))

    @property
    def push(self) -> dict[str, Any]:
        return dict(self.meta.get("disturbance", {}).get("push", {}))

    @property
    def debris(self) -> list[dict[str, Any]]:
        return list(self.meta.get("disturbance", {}).get("debris", []))

    @property
    def seed(self) -> int | None:
        return self.meta.get("seed")

    @property
    def engine(self) -> str:
        """The physics engine that ran the trial (files written before engines: PyBullet)."""
        return str(self.meta.get("engine", "pybullet"))

    @property
    def robot(self) -> str | None:
        """The example-robot-data name the trial file records (``meta["robot"]``), None in
        files written before it did."""
        robot = self.meta.get("robot")
        return robot if isinstance(robot, str) and robot else None


def trial_from_mapping(
    data: Mapping[str, Any], meta: Mapping[str, Any], source: str = "trial"
) -> TrialData:
    """Validate the series of a trial (an open ``.npz``, a dict, or ``TrialResult.series``).

    Raises:
        PlanFileError: a missing series or inconsistent lengths, naming them.
    """
    missing = [k for k in TRIAL_KEYS if k not in data]
    if missing:
        raise PlanFileError(f"trial file {source} lacks the series {', '.join(missing)}")
    series = {k: np.asarray(data[k]) for k in TRIAL_KEYS + TRIAL_KNOT_KEYS if k in data}
    n_states = len(series["t"])
    for key in ("base_position", "base_orientation", "joint_positions", "feet_positions"):
        if len(series[key]) != n_states:
            raise PlanFileError(
                f"trial file {source}: {key} has {len(series[key])} rows, t has {n_states}"
            )
    for key in ("contact_forces", "contact_normals", "contact_points", "in_contact"):
        if len(series[key]) != n_states - 1:
            raise PlanFileError(
                f"trial file {source}: {key} has {len(series[key])} rows, expected "
                f"{n_states - 1} (one per step)"
            )
    if n_states < 2:
        raise PlanFileError(f"trial file {source}: fewer than two samples")
    return TrialData(series=series, meta=dict(meta), source=source)


def trial_from_result(result: Any) -> TrialData:
    """TrialData of an in-memory :class:`~robust_centroidal.sim.rollout.TrialResult`."""
    return trial_from_mapping(result.series, result.meta(), source=f"trial seed {result.seed}")


def load_trial(path: str | Path) -> TrialData:
    """Read a trial file written by ``simulate --out`` (or a campaign trial file)."""
    from ..file_checks import read_npz

    return _trial_from_arrays(read_npz(path, "trial file"), str(path))


def _trial_from_arrays(arrays: Mapping[str, np.ndarray], source: str) -> TrialData:
    try:
        meta = json.loads(str(arrays["meta"])) if "meta" in arrays else {}
    except json.JSONDecodeError as exc:
        raise PlanFileError(f"trial file {source}: meta is not JSON ({exc})") from None
    return trial_from_mapping(arrays, meta, source=source)


def load_viewable(path: str | Path) -> MotionPlan | TrialData:
    """Read a plan file or a trial file, telling them apart by their keys."""
    from ..file_checks import read_npz
    from ..plans.file_format import plan_from_arrays

    path = Path(path)
    arrays = read_npz(path, "plan or trial file")
    if "base_position" in arrays and "t" in arrays:
        return _trial_from_arrays(arrays, str(path))
    if "forces" in arrays and "dt" in arrays:
        return plan_from_arrays(arrays, source=str(path))
    raise PlanFileError(
        f"{path} is neither a plan file (dt, forces, ...) nor a trial file (t, base_position, ...)"
    )
