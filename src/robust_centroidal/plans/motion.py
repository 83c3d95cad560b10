"""MotionPlan: the one plan type (centroidal, stochastic, whole-body) that planners return, the
simulator tracks, the campaign stores and the reports draw. Its file format is :mod:`.io`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import PlanFileError
from .frozen import freeze_arrays, freeze_record, readonly_array

#: Arrays of the whole-body part of a plan (``MotionPlan.wholebody``), as in the plan file.
WHOLEBODY_KEYS = ("q", "v", "tau", "wholebody_forces", "wholebody_centroidal")
#: The array fields of :class:`MotionPlan`.
_ARRAY_FIELDS = ("gravity", "X", "forces", "contact_active", "contact_positions")


@dataclass(frozen=True, eq=False)
class MotionPlan:
    """A planned motion, SI units, world frame, time-major (``N`` intervals, ``n_f`` feet).

    ``X`` [N+1, 9] = (c, l, kappa); ``forces`` [N, n_f, 3]; ``contact_active`` [N, n_f];
    ``contact_positions`` [N, n_f, 3]. ``stochastic`` holds the arrays of the stochastic planner
    (``feedback_gains``, ``state_covariance``, ...), ``wholebody`` those of the whole-body stage:
    ``q`` [N+1, nq] (base position, quaternion (x, y, z, w), joints), ``v`` [N+1, nv] (base twist
    in the LOCAL base frame, joint velocities), ``tau`` [N, nv-6] (feed-forward torques),
    ``wholebody_forces`` [N, n_f, 3] and ``wholebody_centroidal`` [N+1, 9]. ``meta`` is
    JSON-serializable (``meta["config"]`` is the planner config; its ``robot`` names the robot).

    A plan is immutable: its arrays are read-only copies, ``meta``, ``stochastic`` and
    ``wholebody`` read-only records (:mod:`.frozen`); derive a changed plan with
    :meth:`with_whole_body` or ``dataclasses.replace``.
    """

    dt: float
    mass: float
    gravity: np.ndarray
    mu: float
    feet: tuple[str, ...]
    X: np.ndarray
    forces: np.ndarray
    contact_active: np.ndarray
    contact_positions: np.ndarray
    meta: dict[str, Any] = field(default_factory=dict)
    stochastic: dict[str, np.ndarray] = field(default_factory=dict)
    wholebody: dict[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in _ARRAY_FIELDS:
            object.__setattr__(self, name, readonly_array(getattr(self, name)))
        object.__setattr__(self, "feet", tuple(self.feet))
        object.__setattr__(self, "meta", freeze_record(self.meta))
        object.__setattr__(self, "stochastic", freeze_arrays(self.stochastic))
        object.__setattr__(self, "wholebody", freeze_arrays(self.wholebody))

    def __reduce__(self) -> tuple[type, tuple[Any, ...]]:
        # through __init__, so that an unpickled or deep-copied plan is read-only too
        return (type(self), tuple(getattr(self, f.name) for f in dataclasses.fields(self)))

    @property
    def n_knots(self) -> int:
        """N, the number of intervals (control knots)."""
        return int(self.forces.shape[0])

    @property
    def n_intervals(self) -> int:
        """N (the same as :attr:`n_knots`)."""
        return self.n_knots

    @property
    def duration(self) -> float:
        """Plan length N * dt in s."""
        return self.n_knots * self.dt

    @property
    def centroidal(self) -> np.ndarray:
        """Planned centroidal states x = (c, l, kappa) [N+1, 9]."""
        return self.X

    @property
    def com(self) -> np.ndarray:
        return self.X[:, 0:3]

    @property
    def linear_momentum(self) -> np.ndarray:
        return self.X[:, 3:6]

    @property
    def angular_momentum(self) -> np.ndarray:
        return self.X[:, 6:9]

    @property
    def time(self) -> np.ndarray:
        return np.arange(self.n_knots + 1) * self.dt

    @property
    def robot(self) -> str | None:
        """The example-robot-data name in ``meta["config"]["robot"]`` (None if absent)."""
        robot = self.meta.get("config", {}).get("robot", self.meta.get("robot"))
        if isinstance(robot, Mapping):
            robot = robot.get("name")
        return robot if isinstance(robot, str) else None

    @property
    def gait_type(self) -> str | None:
        """``meta["config"]["gait"]["type"]`` when the plan records it."""
        gait = self.meta.get("config", {}).get("gait", {})
        return gait.get("type") if isinstance(gait, Mapping) else None

    @property
    def has_whole_body(self) -> bool:
        """Whether the plan carries the whole-body trajectory ``q, v, tau``."""
        return all(k in self.wholebody for k in ("q", "v", "tau"))

    def _whole_body(self, key: str) -> np.ndarray:
        if key not in self.wholebody:
            raise PlanFileError(
                f"the plan has no whole-body trajectory ({key}): plan it with --whole-body"
            )
        return self.wholebody[key]

    @property
    def q(self) -> np.ndarray:
        """Whole-body configurations [N+1, nq]."""
        return self._whole_body("q")

    @property
    def v(self) -> np.ndarray:
        """Whole-body velocities [N+1, nv]."""
        return self._whole_body("v")

    @property
    def tau(self) -> np.ndarray:
        """Feed-forward joint torques [N, nv-6]."""
        return self._whole_body("tau")

    def with_whole_body(self, **arrays: np.ndarray) -> MotionPlan:
        """Copy with some whole-body arrays (keys of :data:`WHOLEBODY_KEYS`) replaced."""
        unknown = sorted(set(arrays) - set(WHOLEBODY_KEYS))
        if unknown:
            raise ValueError(f"unknown whole-body arrays {unknown}; valid: {list(WHOLEBODY_KEYS)}")
        return dataclasses.replace(self, wholebody={**self.wholebody, **arrays})

    def summary(self) -> str:
        """One line: config and mode, knots, whole-body or not, the SCP's status."""
        m = self.meta
        name = m.get("config", {}).get("name") if isinstance(m.get("config"), Mapping) else None
        parts = [f"{name or self.robot or '?'} {m.get('mode', '?')}"]
        parts.append(f"{self.n_knots} knots x {self.dt * 1e3:g} ms = {self.duration:.2f} s")
        parts.append(f"{len(self.feet)} feet" + (", whole-body" if self.has_whole_body else ""))
        if "status" in m:
            parts.append(f"SCP {m['status']} in {m.get('iterations', '?')} iterations")
        return ", ".join(parts)

    def __repr__(self) -> str:
        return f"MotionPlan({self.summary()})"

    def tangential_ratio(self) -> np.ndarray:
        """||f_t|| / f_z per knot and foot [N, n_f] (NaN where the foot is not in contact)."""
        ft = np.linalg.norm(self.forces[..., :2], axis=-1)
        fz = self.forces[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            r = ft / fz
        return np.where(self.contact_active & (fz > 1e-9), r, np.nan)
