"""Centroidal quantities of whole-body states (Pinocchio): the one home of ``x(q, v)``."""

from __future__ import annotations

from typing import Any

import numpy as np

from .dynamics import NX
from .errors import ConfigError


def centroidal_states(
    model: Any, q: np.ndarray, v: np.ndarray, renormalize: bool = True
) -> np.ndarray:
    """Centroidal states [K, 9] = (c, l, kappa) of configurations q [K, nq], velocities v [K, nv].

    ``pin.computeCentroidalMomentum`` of the Pinocchio ``model``: ``hg`` is (linear, angular)
    about the CoM. With ``renormalize`` the base quaternions ``q[:, 3:7]`` are divided by their
    norm first (states measured in a simulator); a solver's own states (whole-body DDP, whose
    integrator keeps them unit to rounding) are used as they are with ``renormalize=False``.
    """
    import pinocchio as pin

    q = np.atleast_2d(np.asarray(q, dtype=float))
    v = np.atleast_2d(np.asarray(v, dtype=float))
    if q.shape[0] != v.shape[0]:
        raise ConfigError(f"q and v must have as many rows, got {q.shape[0]} and {v.shape[0]}")
    data = model.createData()
    out = np.empty((q.shape[0], NX))
    for k in range(q.shape[0]):
        qk = q[k]
        if renormalize:
            qk = qk.copy()
            qk[3:7] /= np.linalg.norm(qk[3:7])
        hg = pin.computeCentroidalMomentum(model, data, qk, v[k])
        out[k, 0:3] = data.com[0]
        out[k, 3:6] = hg.linear
        out[k, 6:9] = hg.angular
    return out
