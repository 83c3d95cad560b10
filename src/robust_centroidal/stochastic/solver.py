"""Stochastic SCP (paper Problems 2-4): the per-iteration workspace of the chance-constrained
problem and the solver entry point.

At every iterate the linearization computes, in this order: the dynamics Jacobians ``A, B, C``;
pre-stabilizing LQR gains ``K`` (rows of swing feet exactly zero); the covariance recursion (11b);
the friction and reachability back-offs (12) with their gradients wrt the covariance (17); and,
for exact back-off linearization, the tangent recursion of the covariance (18), which the QP
carries as extra variables so that every back-off is linearized exactly (16e-16f).

The gains are recomputed at the first ``gain_updates`` accepted iterates and then held, so the
plan's policy ``u = v + K (x - s)`` is the one its covariances were computed with.
``backoff_gradient: exact`` first converges with frozen back-offs (cheap QPs), then continues
from that point with the exact linearization until the KKT point of Problem 3 is reached.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from .. import dynamics
from ..config import PlannerConfig
from ..errors import ConfigError
from ..problem import CentroidalOCP, Trajectory
from ..scp import ScpResult, ScpStatus, solve_scp
from ..transcription import Linearization
from .chance import friction_backoffs, state_backoff_gradient, state_backoffs
from .covariance import (
    covariance_tangent,
    lqr_gains,
    propagate_covariance,
    stationary_terminal_weight,
)
from .params import UncertaintyParams

#: relative cost / absolute constraint tolerance of the frozen phase before exact iterations
WARMUP_TOL = 1e-3
#: at most this many frozen iterations before the exact ones: with frozen back-offs the
#: violation can creep down linearly (measured on the bound: x0.8 per iteration, 27 iterations
#: to reach WARMUP_TOL), while the exact phase converges from there in a few iterations
WARMUP_MAX_ITERATIONS = 8
#: initial proximal damping of the exact phase: undamped first steps can overshoot the curvature
#: of the back-offs (measured with the uncapped warm-up: three rejected steps on the bound without
#: it); after the capped warm-up 0.1 takes the fewest iterations (trot 6, bound 12; 1.0: 7, 14)
EXACT_PHASE_PROX = 0.1


def stochastic_model_from_config(config: PlannerConfig) -> UncertaintyParams:
    """The validated noise model of a config (section ``uncertainty``; defaults if absent)."""
    return UncertaintyParams.from_dict(config.extra.get("uncertainty"))


class StochasticLinearizer:
    """Per-iterate workspace of the stochastic problem (see the module docstring).

    Called on every candidate iterate; :meth:`on_accept` is told by the SCP when a candidate is
    accepted, so that the gains are frozen after ``params.gain_updates`` accepted iterates.
    """

    def __init__(
        self,
        ocp: CentroidalOCP,
        params: UncertaintyParams,
        exact: bool,
        gains: np.ndarray | None = None,
    ):
        self.params = params
        self.exact = exact
        self.n_f, self.N = ocp.n_feet, ocp.n_knots
        self.Q, self.R = params.lqr_weights(self.n_f)
        self.St = params.sigma_theta_stacked(self.n_f)
        self.sigma_theta = np.broadcast_to(params.sigma_theta, (self.n_f, 3, 3)).copy()
        self.K = gains  # frozen gains, once set
        self.accepted = 0

    def on_accept(self, extra: dict[str, np.ndarray]) -> None:
        self.accepted += 1
        if self.K is None and self.accepted >= self.params.gain_updates:
            self.K = extra["feedback_gains"]

    def _gains(self, A: np.ndarray, B: np.ndarray, active: np.ndarray) -> np.ndarray:
        Qf = None
        if self.params.lqr_terminal == "stationary":
            try:
                Qf = stationary_terminal_weight(A, B, active, self.Q, self.R)
            except np.linalg.LinAlgError as exc:
                raise ConfigError(
                    f"uncertainty.lqr_terminal: stationary cannot be used here ({exc}); "
                    "use lqr_terminal: stage"
                ) from None
        return lqr_gains(A, B, active, self.Q, self.R, Qf)

    def __call__(
        self, problem: CentroidalOCP, traj: Trajectory
    ) -> tuple[Linearization, dict[str, np.ndarray]]:
        p, N = self.params, self.N
        Xk = traj.X[:-1]
        A, B, C = dynamics.jacobians(Xk, traj.U, problem.positions, problem.mass, problem.dt)
        K = self.K if self.K is not None else self._gains(A, B, problem.active)
        Sigma = propagate_covariance(A, B, K, C, p.sigma_w, self.St)
        fric = friction_backoffs(
            K, Sigma, problem.orientations, problem.active, problem.mu, p.friction_risk, self.exact
        )
        eta_f, E_f = fric if self.exact else (fric, None)  # the gradient only where it is used
        eta_r = state_backoffs(Sigma, p.reachability_risk)[:N]
        lin = Linearization(problem.defects(traj), A, B, eta_f, eta_r)
        if self.exact:
            lin.T, lin.D = covariance_tangent(
                A, B, K, C, Sigma, self.St, problem.positions, traj.X, traj.U, problem.dt
            )
            lin.E_f = E_f
            lin.E_r = state_backoff_gradient(Sigma, p.reachability_risk)[:N]
        extra = {
            "feedback_gains": K,
            "state_covariance": Sigma,
            "sigma_w": p.sigma_w,
            "sigma_theta": self.sigma_theta,
            "friction_backoffs": eta_f,
            "reachability_backoffs": eta_r,
            "risk_per_foot": np.full(self.n_f, p.friction_risk),
        }
        return lin, extra


def solve_stochastic(
    ocp: CentroidalOCP,
    guess: Trajectory | None,
    config: PlannerConfig,
    params: UncertaintyParams | None = None,
    callback: Callable[..., Any] | None = None,
) -> ScpResult:
    """Chance-constrained SCP of ``ocp`` (noise model from ``params`` or the config)."""
    params = params or ocp.stochastic or stochastic_model_from_config(config)
    t0 = time.perf_counter()
    exact = params.backoff_gradient == "exact"
    settings = config.scp
    if exact:  # the frozen phase only brings the iterate near the solution
        settings = dataclasses.replace(
            settings,
            cost_tol=max(settings.cost_tol, WARMUP_TOL),
            constraint_tol=max(settings.constraint_tol, WARMUP_TOL),
            max_iterations=min(settings.max_iterations, WARMUP_MAX_ITERATIONS),
        )
    frozen = solve_scp(
        ocp,
        guess,
        settings,
        linearizer=StochasticLinearizer(ocp, params, exact=False),
        callback=callback,
    )
    warmed_up = (ScpStatus.CONVERGED, ScpStatus.MAX_ITERATIONS)
    if not exact or frozen.status not in warmed_up:
        return frozen
    gains = frozen.stochastic["feedback_gains"]
    exact = solve_scp(
        ocp,
        frozen.trajectory,
        config.scp,
        linearizer=StochasticLinearizer(ocp, params, exact=True, gains=gains),
        lifted=True,
        callback=callback,
        initial_prox=EXACT_PHASE_PROX,
    )
    history = frozen.history + exact.history
    for n, record in enumerate(history, start=1):
        record.iteration = n
    return dataclasses.replace(
        exact,
        history=history,
        iterations=len(history),
        solve_time_s=time.perf_counter() - t0,
        message=f"{exact.message} ({frozen.iterations} frozen + {exact.iterations} exact "
        "back-off iterations)",
    )
