"""The gain design of the stochastic planner's policy ``u = v + K (x - s)`` (paper §3.2).

One home for the TV-LQR design that the stochastic solver, the closed-loop model of
:mod:`robust_centroidal.stochastic.calibration` and the controllers (gains of nominal plans) share:
:func:`~.covariance.lqr_gains` with the weights ``lqr_q``, ``lqr_r`` of the ``uncertainty``
section and the terminal weight its ``lqr_terminal`` names (``stage``: ``Q``; ``stationary``:
:func:`~.covariance.final_stance_weight` of the final stance held at rest).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..centroidal import dynamics
from ..config.uncertainty import UncertaintyParams
from ..errors import ConfigError
from .covariance import final_stance_weight, lqr_gains


def lqr_terminal_weight(
    params: UncertaintyParams,
    c: np.ndarray,
    positions: np.ndarray,
    feet: np.ndarray,
    mass: float,
    gravity: np.ndarray,
    dt: float,
) -> np.ndarray | None:
    """Terminal weight [9, 9] of the gains by ``params.lqr_terminal``; None for ``stage`` (Q).

    ``stationary``: the final stance at rest, CoM ``c`` [3], the feet in contact ``feet``
    [n_f] (bool) at ``positions`` [n_f, 3], mass [kg], gravity [3], dt [s].

    Raises:
        ConfigError: ``stationary`` with no stabilizing Riccati solution (no foot in contact).
    """
    if params.lqr_terminal != "stationary":
        return None
    Q, R = params.lqr_weights(np.asarray(feet).size)
    try:
        return final_stance_weight(c, positions, feet, mass, gravity, dt, Q, R)
    except np.linalg.LinAlgError as exc:
        raise ConfigError(
            f"uncertainty.lqr_terminal: stationary cannot be used here ({exc}); "
            "use lqr_terminal: stage"
        ) from None


def policy_gains(
    A: np.ndarray,
    B: np.ndarray,
    active: np.ndarray,
    params: UncertaintyParams,
    terminal_weight: np.ndarray | None,
) -> np.ndarray:
    """Policy gains K [N, 3 n_f, 9] at Jacobians ``A`` [N, 9, 9], ``B`` [N, 9, 3 n_f] with the
    contact mask ``active`` [N, n_f] (swing rows exactly 0), weights of ``params`` and
    ``terminal_weight`` (:func:`lqr_terminal_weight`)."""
    Q, R = params.lqr_weights(np.asarray(active).shape[1])
    return lqr_gains(A, B, active, Q, R, terminal_weight)


def policy_gains_for_plan(plan: Any, params: UncertaintyParams) -> np.ndarray:
    """The planner's policy gains K [N, 3 n_f, 9] along a plan's trajectory.

    ``plan`` has ``X`` [N+1, 9], ``forces`` [N, n_f, 3], ``contact_positions`` [N, n_f, 3],
    ``contact_active`` [N, n_f], ``mass``, ``gravity`` [3] and ``dt`` (a
    :class:`~robust_centroidal.plans.motion.MotionPlan`, for one); the stationary terminal weight is
    that
    of its final stance at rest (its last state's CoM, last interval's contacts).

    Raises:
        ConfigError: as :func:`lqr_terminal_weight`.
    """
    X = np.asarray(plan.X, dtype=float)
    N = X.shape[0] - 1
    U = np.asarray(plan.forces, dtype=float).reshape(N, -1)
    positions = np.asarray(plan.contact_positions, dtype=float)
    active = np.asarray(plan.contact_active, dtype=bool)
    mass, dt = float(plan.mass), float(plan.dt)
    A, B, _ = dynamics.jacobians(X[:-1], U, positions, mass, dt)
    Qf = lqr_terminal_weight(
        params, X[-1, :3], positions[-1], active[-1], mass, np.asarray(plan.gravity, float), dt
    )
    return policy_gains(A, B, active, params, Qf)
