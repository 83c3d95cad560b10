"""Feedback gains of a plan's policy ``u = v + K (x - s)`` (paper §3.2, eq. 11b).

A stochastic plan stores the gains its covariances were computed with. A nominal plan has none:
:func:`feedback_gains_for` designs them along its trajectory with the stochastic planner's own
LQR (:func:`robust_centroidal.stochastic.lqr_gains`, the weights ``lqr_q``, ``lqr_r`` and the
terminal weight ``lqr_terminal`` of the plan's ``uncertainty`` section, defaults if absent;
``stationary``: :func:`robust_centroidal.stochastic.final_stance_weight` of the plan's final
stance at rest), so that both planners run under the same controller design.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from .. import dynamics
from ..errors import ConfigError


def lqr_policy_gains(
    X: np.ndarray,
    forces: np.ndarray,
    contact_positions: np.ndarray,
    contact_active: np.ndarray,
    mass: float,
    dt: float,
    uncertainty: Mapping[str, Any] | Any | None = None,
    gravity: np.ndarray | None = None,
) -> np.ndarray:
    """TV-LQR gains [N, 3 n_f, 9] along a centroidal trajectory, the stochastic planner's design.

    Args:
        X: [N+1, 9] states; forces: [N, n_f, 3]; contact_positions: [N, n_f, 3];
        contact_active: [N, n_f] bool; mass [kg]; dt [s].
        uncertainty: the config section ``uncertainty`` (a mapping) or an ``UncertaintyParams``;
            None for the defaults.
        gravity: [3] (default the robot model's, (0, 0, -9.81)).

    Raises:
        ConfigError: invalid ``uncertainty`` section, or a stationary terminal weight that
            cannot be computed (no foot in contact at the end).
    """
    from ..robot import GRAVITY
    from ..stochastic import UncertaintyParams, final_stance_weight, lqr_gains

    params = (
        uncertainty
        if isinstance(uncertainty, UncertaintyParams)
        else UncertaintyParams.from_dict(dict(uncertainty or {}))
    )
    N, n_f = forces.shape[:2]
    U = np.asarray(forces, dtype=float).reshape(N, 3 * n_f)
    A, B, _ = dynamics.jacobians(X[:-1], U, contact_positions, mass, dt)
    Q, R = params.lqr_weights(n_f)
    Qf = None
    if params.lqr_terminal == "stationary":
        g = GRAVITY if gravity is None else np.asarray(gravity, dtype=float)
        try:
            Qf = final_stance_weight(
                X[-1, :3], contact_positions[-1], contact_active[-1], mass, g, dt, Q, R
            )
        except np.linalg.LinAlgError as exc:
            raise ConfigError(
                f"uncertainty.lqr_terminal: stationary cannot be used here ({exc}); "
                "use lqr_terminal: stage"
            ) from None
    return lqr_gains(A, B, contact_active, Q, R, Qf)


def feedback_gains_for(plan: Any, mass: float | None = None) -> np.ndarray:
    """Gains K [N, 3 n_f, 9] of a plan: its stored ``feedback_gains``, else TV-LQR gains.

    ``plan`` is any plan object :meth:`FeedbackReference.from_plan` reads; ``mass`` stands in for
    a plan without one.
    """
    from .reference import FeedbackReference

    ref = FeedbackReference.from_plan(plan).with_gains(mass)
    assert ref.K is not None
    return ref.K
