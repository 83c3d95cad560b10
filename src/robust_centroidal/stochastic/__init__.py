"""The stochastic problem (paper §3): noise model, covariance propagation, chance constraints and
the chance-constrained SCP.

* :class:`UncertaintyParams` (re-exported from :mod:`robust_centroidal.config.uncertainty`), the
  validated config section ``uncertainty``; ``NSYM``, ``symvec`` and ``unsymvec``, the
  symmetric-vector layout of the covariances (:mod:`robust_centroidal.centroidal.symvec`);
* :mod:`.covariance`: LQR feedback gains, covariance propagation (11b) and its tangent (18);
* :mod:`.policy`: the gain design of the policy ``u = v + K (x - s)`` (§3.2), one for all users;
* :mod:`.chance`: risk allocation and back-offs of the chance constraints (12) with gradients;
* :mod:`.solver`: the per-iterate workspace and :func:`solve_stochastic`;
* :mod:`.calibration`: Monte Carlo checks of a plan's chance constraints (``check``).

The solver names are imported lazily (the solver imports the SCP, which imports the layout).
"""

from __future__ import annotations

import importlib
from typing import Any

from ..centroidal.symvec import NSYM, symvec, unsymvec
from ..config.uncertainty import UncertaintyParams
from .chance import (
    backoff_factor,
    empirical_friction_violation,
    face_risk,
    friction_backoffs,
    state_backoffs,
)
from .covariance import (
    covariance_tangent,
    final_stance_weight,
    lqr_gains,
    propagate_covariance,
    stationary_covariance,
    stationary_terminal_weight,
    step_noise,
)
from .policy import lqr_terminal_weight, policy_gains, policy_gains_for_plan

_SOLVER_NAMES = ("StochasticLinearizer", "solve_stochastic")


def __getattr__(name: str) -> Any:
    if name in _SOLVER_NAMES:
        return getattr(importlib.import_module(".solver", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "NSYM",
    "StochasticLinearizer",
    "UncertaintyParams",
    "backoff_factor",
    "covariance_tangent",
    "empirical_friction_violation",
    "face_risk",
    "final_stance_weight",
    "friction_backoffs",
    "lqr_gains",
    "lqr_terminal_weight",
    "policy_gains",
    "policy_gains_for_plan",
    "propagate_covariance",
    "stationary_covariance",
    "solve_stochastic",
    "state_backoffs",
    "step_noise",
    "stationary_terminal_weight",
    "symvec",
    "unsymvec",
]
