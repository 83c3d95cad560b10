"""MotionPlan: the in-memory result of planning (centroidal, stochastic, whole-body)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass(eq=False)
class MotionPlan:
    """A planned motion, SI units, world frame, time-major.

    ``X`` [N+1, 9] = (c, l, kappa); ``forces`` [N, n_f, 3]; ``contact_active`` [N, n_f];
    ``contact_positions`` [N, n_f, 3]. ``stochastic`` holds the arrays of the stochastic planner
    (``feedback_gains``, ``state_covariance``, ...), ``wholebody`` those of the whole-body stage
    (``q``, ``v``, ``tau``, ...). ``meta`` is JSON-serializable.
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

    @property
    def n_knots(self) -> int:
        return int(self.forces.shape[0])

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

    def tangential_ratio(self) -> np.ndarray:
        """||f_t|| / f_z per knot and foot [N, n_f] (NaN where the foot is not in contact)."""
        ft = np.linalg.norm(self.forces[..., :2], axis=-1)
        fz = self.forces[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            r = ft / fz
        return np.where(self.contact_active & (fz > 1e-9), r, np.nan)
