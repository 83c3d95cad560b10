"""The whole-body plan a trial tracks: arrays of a plan file, validated once.

Shapes (``N`` control intervals, ``n_f`` feet, Pinocchio conventions):

* ``q`` [N+1, nq]: base position, base quaternion (x, y, z, w), joint positions;
* ``v`` [N+1, nv]: base linear and angular velocity in the LOCAL base frame, joint velocities;
* ``tau`` [N, nv-6]: feed-forward joint torques of the PD law (19);
* ``com``, ``linear_momentum``, ``angular_momentum`` [N+1, 3]: the centroidal plan;
* ``forces`` [N, n_f, 3] (world), ``contact_active`` [N, n_f], ``contact_positions`` [N, n_f, 3].
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import PlanFileError

WHOLE_BODY_KEYS = ("q", "v", "tau")
CENTROIDAL_KEYS = ("com", "linear_momentum", "angular_momentum")
OPTIONAL_KEYS = ("forces", "contact_active", "contact_positions")


@dataclass(frozen=True, eq=False)
class SimPlan:
    """A whole-body plan for the simulator (see the module docstring for shapes)."""

    dt: float
    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray
    com: np.ndarray
    linear_momentum: np.ndarray
    angular_momentum: np.ndarray
    robot: str
    feet: tuple[str, ...] = ()
    mass: float = float("nan")
    forces: np.ndarray | None = None
    contact_active: np.ndarray | None = None
    contact_positions: np.ndarray | None = None
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def n_intervals(self) -> int:
        """N, the number of control intervals."""
        return int(self.tau.shape[0])

    @property
    def duration(self) -> float:
        """Plan length N * dt in s."""
        return self.n_intervals * self.dt

    @property
    def centroidal(self) -> np.ndarray:
        """Planned centroidal states x = (c, l, kappa) [N+1, 9]."""
        return np.hstack([self.com, self.linear_momentum, self.angular_momentum])

    @property
    def gait_type(self) -> str | None:
        """``meta['config']['gait']['type']`` when the plan file records it."""
        gait = self.meta.get("config", {}).get("gait", {})
        return gait.get("type") if isinstance(gait, Mapping) else None

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], source: str = "plan") -> SimPlan:
        """Validate a mapping of plan arrays (an open ``.npz`` or a dict).

        Raises:
            PlanFileError: missing keys or inconsistent shapes, naming them.
        """
        missing = [k for k in WHOLE_BODY_KEYS if k not in data]
        if missing:
            raise PlanFileError(
                f"plan file {source} has no whole-body keys {', '.join(WHOLE_BODY_KEYS)} "
                f"(missing: {', '.join(missing)}): run `robust-centroidal plan ... --whole-body`"
            )
        missing = [k for k in ("dt", *CENTROIDAL_KEYS) if k not in data]
        if missing:
            raise PlanFileError(f"plan file {source} lacks keys: {', '.join(missing)}")
        meta = _parse_meta(data.get("meta"), source)
        robot = meta.get("config", {}).get("robot")
        if isinstance(robot, Mapping):
            robot = robot.get("name")
        if not isinstance(robot, str):
            raise PlanFileError(f"plan file {source}: meta has no config.robot (the robot name)")
        arrays = {k: np.asarray(data[k], dtype=float) for k in (*WHOLE_BODY_KEYS, *CENTROIDAL_KEYS)}
        optional = {k: np.asarray(data[k]) for k in OPTIONAL_KEYS if k in data}
        if "contact_active" in optional:
            optional["contact_active"] = optional["contact_active"].astype(bool)
        for k in ("forces", "contact_positions"):
            if k in optional:
                optional[k] = optional[k].astype(float)
        feet = tuple(str(f) for f in np.atleast_1d(data["feet"])) if "feet" in data else ()
        mass = float(np.asarray(data["mass"])) if "mass" in data else float("nan")
        plan = cls(
            dt=float(np.asarray(data["dt"])),
            robot=robot,
            feet=feet,
            mass=mass,
            meta=meta,
            **arrays,
            **optional,
        )
        plan.check(source)
        return plan

    def check(self, source: str = "plan") -> None:
        """Raise PlanFileError if the array shapes disagree."""
        n = self.tau.shape[0] if self.tau.ndim == 2 else -1
        if n < 1:
            raise PlanFileError(
                f"{source}: tau must be [N, n_joints] with N >= 1, got {self.tau.shape}"
            )
        if self.q.ndim != 2 or self.q.shape[0] != n + 1:
            raise PlanFileError(f"{source}: q must be [N+1={n + 1}, nq], got {self.q.shape}")
        if self.v.ndim != 2 or self.v.shape != (n + 1, self.tau.shape[1] + 6):
            raise PlanFileError(
                f"{source}: v must be [N+1={n + 1}, {self.tau.shape[1] + 6}], got {self.v.shape}"
            )
        if self.q.shape[1] != self.v.shape[1] + 1:
            raise PlanFileError(
                f"{source}: q {self.q.shape} and v {self.v.shape} disagree (nq != nv+1)"
            )
        for k in CENTROIDAL_KEYS:
            if getattr(self, k).shape != (n + 1, 3):
                raise PlanFileError(
                    f"{source}: {k} must be [N+1={n + 1}, 3], got {getattr(self, k).shape}"
                )
        if not (np.isfinite(self.dt) and self.dt > 0):
            raise PlanFileError(f"{source}: dt must be > 0, got {self.dt}")
        for k in ("q", "v", "tau"):
            if not np.all(np.isfinite(getattr(self, k))):
                raise PlanFileError(f"{source}: {k} has non-finite values")


def _parse_meta(raw: Any, source: str) -> dict[str, Any]:
    if raw is None:
        return {}
    if isinstance(raw, Mapping):
        return dict(raw)
    try:
        meta = json.loads(str(np.asarray(raw).item() if isinstance(raw, np.ndarray) else raw))
    except (json.JSONDecodeError, ValueError) as exc:
        raise PlanFileError(f"plan file {source}: meta is not valid JSON ({exc})") from None
    if not isinstance(meta, dict):
        raise PlanFileError(f"plan file {source}: meta must be a JSON object")
    return meta


def load_plan_for_sim(path: str | Path) -> SimPlan:
    """Load a whole-body plan ``.npz`` for :func:`robust_centroidal.sim.run_trial`.

    Raises:
        PlanFileError: unreadable file, or no whole-body keys ``q, v, tau`` (a centroidal-only
            plan), or inconsistent shapes.
    """
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            return SimPlan.from_mapping({k: data[k] for k in data.files}, source=str(path))
    except (OSError, ValueError) as exc:
        if isinstance(exc, PlanFileError):
            raise
        raise PlanFileError(f"plan file {path} cannot be read: {exc}") from None
