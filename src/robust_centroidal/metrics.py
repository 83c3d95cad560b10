"""Trial metrics of the paper's evaluation (§4.1): pure functions on time-major arrays.

Conventions: ``T`` samples at period ``dt``; ``n_f`` feet. ``positions`` [T, n_f, 3] are foot frame
positions, ``contact`` [T, n_f] says whether foot i touches the ground at sample t (in the trials:
MEASURED contact, a normal force above a threshold in the simulator, not the plan's schedule, so
that a foot that lands early, late or on debris is judged by what it did).

Foot slippage. A contact phase of foot i is a maximal run of samples with ``contact[t, i]``; its
touchdown point is the foot position at the first sample of the run.

* ``slip_displacements`` d[t, i] = ||p[t, i] - p[touchdown of the phase containing t, i]|| while
  in contact, 0 otherwise: the contact position deviation of the paper;
* ``slip_increments`` s[t, i] = ||p[t, i] - p[t-1, i]|| when the foot is in contact at t-1 and t
  (same phase), 0 otherwise (s[0] = 0);
* ``total_slippage`` = sum over t and over ALL feet of s[t, i] [m]: the length of the path the feet
  slide along while in contact (= the integral of the slip speed).

Normalized cumulative sum (paper §4.1: "computed by subtracting the average cumulative sum of the
previous samples from the current integral quantity at each point in time"): with the integral
``S_k = dt * sum_{j<=k} x_j``, ``NCS_k = S_k - (1/k) sum_{j<k} S_j`` for k >= 1 and
``NCS_0 = S_0`` (no previous samples).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

_EZ = np.array([0.0, 0.0, 1.0])


def _phase_starts(contact: np.ndarray) -> np.ndarray:
    """Index of the first sample of the current contact phase [T, n_f] (-1 where not in contact)."""
    contact = np.asarray(contact, dtype=bool)
    t = np.arange(contact.shape[0])[:, None]
    prev = np.vstack([np.zeros((1, contact.shape[1]), dtype=bool), contact[:-1]])
    start = np.where(contact & ~prev, t, -1)
    start = np.maximum.accumulate(start, axis=0)
    return np.where(contact, start, -1)


def slip_displacements(positions: np.ndarray, contact: np.ndarray) -> np.ndarray:
    """Distance of each foot from its touchdown point while in contact [T, n_f] (0 in swing)."""
    positions = np.asarray(positions, dtype=float)
    start = _phase_starts(contact)
    feet = np.arange(positions.shape[1])[None, :]
    anchor = positions[np.maximum(start, 0), feet]  # [T, n_f, 3]
    dist = np.linalg.norm(positions - anchor, axis=-1)
    return np.where(start >= 0, dist, 0.0)


def slip_increments(positions: np.ndarray, contact: np.ndarray) -> np.ndarray:
    """Per-sample foot displacement while staying in contact [T, n_f] (row 0 is 0)."""
    positions = np.asarray(positions, dtype=float)
    contact = np.asarray(contact, dtype=bool)
    out = np.zeros(contact.shape)
    step = np.linalg.norm(np.diff(positions, axis=0), axis=-1)
    out[1:] = np.where(contact[1:] & contact[:-1], step, 0.0)
    return out


def total_slippage(positions: np.ndarray, contact: np.ndarray) -> float:
    """Sum over samples and all feet of :func:`slip_increments` [m]."""
    return float(slip_increments(positions, contact).sum())


def normalized_cumulative_sum(x: np.ndarray, dt: float = 1.0) -> np.ndarray:
    """The paper's normalized cumulative sum of a signal x [T] (see the module docstring) [T]."""
    x = np.asarray(x, dtype=float)
    integral = np.cumsum(x) * dt
    out = integral.copy()
    if x.size > 1:
        previous_mean = np.cumsum(integral)[:-1] / np.arange(1, x.size)
        out[1:] -= previous_mean
    return out


def tracking_errors(
    x_sim: np.ndarray, x_ref: np.ndarray, weights: Sequence[float] = (1.0, 1.0, 1.0)
) -> np.ndarray:
    """Weighted squared centroidal errors per knot [K].

    ``e_k = w_c ||c_k - c*_k||^2 + w_l ||l_k - l*_k||^2 + w_kappa ||kappa_k - kappa*_k||^2`` for
    states x = (c, l, kappa) [K, 9] (CoM [m], linear momentum [kg m/s], angular momentum about
    the CoM [kg m^2/s]).
    """
    err = (np.asarray(x_sim, dtype=float) - np.asarray(x_ref, dtype=float)).reshape(-1, 3, 3)
    return (np.square(err).sum(axis=-1) * np.asarray(weights, dtype=float)).sum(axis=-1)


def tracking_cost(
    x_sim: np.ndarray, x_ref: np.ndarray, weights: Sequence[float] = (1.0, 1.0, 1.0)
) -> float:
    """Centroidal tracking cost: the sum over knots of :func:`tracking_errors` (no dt factor)."""
    return float(tracking_errors(x_sim, x_ref, weights).sum())


def _split_force(forces: np.ndarray, normals: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """Normal component [T, n_f] and tangential norm [T, n_f] of forces [T, n_f, 3]."""
    forces = np.asarray(forces, dtype=float)
    n = _EZ if normals is None else np.asarray(normals, dtype=float)
    fn = np.sum(forces * n, axis=-1)
    ft = np.linalg.norm(forces - fn[..., None] * n, axis=-1)
    return fn, ft


def max_tangential_ratio(
    forces: np.ndarray, normals: np.ndarray | None = None, fn_min: float = 0.5
) -> float:
    """Largest ||f_t|| / f_n over samples and feet where f_n > fn_min (0 if there is none).

    Args:
        forces: contact forces on the feet [T, n_f, 3] (world frame).
        normals: unit contact normals [T, n_f, 3]; default the world z axis (flat ground).
        fn_min: normal force below which a sample is ignored [N].
    """
    fn, ft = _split_force(forces, normals)
    mask = fn > fn_min
    return float((ft[mask] / fn[mask]).max()) if mask.any() else 0.0


def finite_difference_velocity(positions: np.ndarray, dt: float) -> np.ndarray:
    """Backward differences (p[t] - p[t-1]) / dt of positions [T, ...] (row 0 is 0)."""
    positions = np.asarray(positions, dtype=float)
    out = np.zeros_like(positions)
    out[1:] = np.diff(positions, axis=0) / dt
    return out


def slip_time(
    velocities: np.ndarray,
    contact: np.ndarray,
    dt: float,
    speed_threshold: float,
    normals: np.ndarray | None = None,
) -> float:
    """Foot-seconds spent slipping: dt * #{(t, i): contact and tangential speed > threshold} [s].

    Args:
        velocities: foot velocities [T, n_f, 3].
        contact: [T, n_f] bool.
        normals: unit contact normals [T, n_f, 3] (default z); the tangential speed is the norm
            of the velocity minus its normal component.
    """
    _, vt = _split_force(velocities, normals)
    return float(dt * np.count_nonzero(np.asarray(contact, dtype=bool) & (vt > speed_threshold)))


def base_tilt(quat: np.ndarray) -> np.ndarray:
    """Angle between the base z axis and the world z axis [rad] for quaternions [..., 4] (xyzw)."""
    quat = np.asarray(quat, dtype=float)
    cos = 1.0 - 2.0 * (quat[..., 0] ** 2 + quat[..., 1] ** 2)
    return np.arccos(np.clip(cos, -1.0, 1.0))


def is_fallen(height: float, quat: Sequence[float], min_height: float, max_tilt: float) -> bool:
    """Scalar fall test: base height above ground < min_height [m] or tilt > max_tilt [rad].

    A non-finite height (a diverged simulation) counts as a fall.
    """
    if not math.isfinite(height) or height < min_height:
        return True
    return 1.0 - 2.0 * (quat[0] * quat[0] + quat[1] * quat[1]) < math.cos(max_tilt)


def first_fall_index(
    heights: np.ndarray, quats: np.ndarray, min_height: float, max_tilt: float
) -> int | None:
    """First sample at which :func:`is_fallen` holds, for heights [T] and quaternions [T, 4]."""
    heights = np.asarray(heights, dtype=float)
    fallen = ~np.isfinite(heights) | (heights < min_height) | (base_tilt(quats) > max_tilt)
    idx = np.flatnonzero(fallen)
    return int(idx[0]) if idx.size else None
