"""Stochastic SCP (paper Problems 2-4): the per-iteration workspace of the chance-constrained
problem and the solver entry point.

At every iterate the linearization computes, in this order: the dynamics Jacobians ``A, B, C``;
pre-stabilizing LQR gains ``K`` (:func:`~.policy.policy_gains`, rows of swing feet exactly
zero); the covariance recursion (11b); the friction and reachability back-offs (12) with their
gradients wrt the covariance (17); and, for exact back-off linearization, either the adjoint
product of the covariance recursion (18 transposed), which adds the back-offs' gradient,
weighted by the QP multipliers, to the cost of the frozen QP (``exact_method: adjoint``), or the
tangent recursion (18) itself, which the QP carries as extra variables (``lifted``). Both
linearize every back-off exactly (16e-16f).

The gains are recomputed at the first ``gain_updates`` accepted iterates and then held, so the
plan's policy ``u = v + K (x - s)`` is the one its covariances were computed with; the
stationary terminal weight is that of the final stance at rest
(:func:`~.covariance.final_stance_weight`), the same at every iterate.
:func:`solve_stochastic` runs two phases: a short warm-up with frozen back-offs while the gains
settle, then, on the problem with fixed gains and a fresh trust region, the exact iterations
(KKT point of Problem 3) or, for ``backoff_gradient: frozen``, frozen ones to their fixed point.
An adjoint phase that runs out of iterations is continued by the lifted form from its last
iterate (at most ``scp.max_iterations`` more; the message counts each phase).
The restart matters for the frozen mode: a frozen step's model cannot predict the change of the
back-offs, so its merit ratio stays near ``1 -`` (contraction of the back-off fixed point) and
never reaches ``ratio_good``; a trust region tightened by rejected warm-up steps would never
relax. The measurements behind the phases: ``docs/decisions/stochastic_solver_phases.md``.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from ..centroidal import dynamics
from ..centroidal.problem import N_FRICTION_FACES, CentroidalOCP, Trajectory, friction_rows
from ..centroidal.scp import ScpResult, ScpStatus, StochasticSolution, solve_scp
from ..centroidal.transcription import Linearization, QpLayout
from ..config.planner import PlannerConfig
from ..config.uncertainty import UncertaintyParams
from .allocation import allocated_backoffs, recorded_allocation, redesignate
from .chance import (
    friction_backoff_form,
    state_backoff_gradient,
    state_backoff_slopes,
    state_backoffs,
)
from .covariance import covariance_tangent, covariance_vjp, propagate_covariance
from .policy import lqr_terminal_weight, policy_gains

#: relative cost / absolute constraint tolerance of the warm-up phase
WARMUP_TOL = 1e-3
#: at most this many warm-up iterations (frozen back-offs, the gains settle in the first
#: ``gain_updates`` accepted ones): longer warm-ups cost more iterations than they save
WARMUP_MAX_ITERATIONS = 3
#: initial proximal damping of the second phase: undamped first steps can overshoot the
#: curvature of the back-offs
SECOND_PHASE_PROX = 0.1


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
        lifted: bool | None = None,
        allocate: bool = False,
        sigma0: np.ndarray | None = None,
    ):
        """``lifted`` (exact only): T, D, E for the lifted QP instead of the adjoint product;
        default from ``params.exact_method``. ``allocate``: the friction back-offs of the
        optimized risk allocation (:mod:`.allocation`), faces designated at the first call and
        then at accepted iterates; :func:`solve_stochastic` sets it from
        ``params.risk_allocation`` for its second phase (a receding horizon keeps the uniform
        split). ``sigma0`` [9, 9]: the covariance of the initial state (a receding horizon's;
        held fixed), None for 0."""
        self.params = params
        self.exact = exact
        self.lifted = exact and (params.exact_method == "lifted" if lifted is None else lifted)
        self.n_f, self.N = ocp.n_feet, ocp.n_knots
        self.St = params.sigma_theta_stacked(self.n_f)
        self.sigma_theta = np.broadcast_to(params.sigma_theta, (self.n_f, 3, 3)).copy()
        self.K = gains  # frozen gains, once set
        self.allocate = allocate
        self.designated: np.ndarray | None = None  # designated faces, once set
        #: with an optimized allocation: compute the split the plan records (False while a
        #: solve iterates: it is needed at the end only, :func:`solve_stochastic`)
        self.record = True
        self._used: dict[int, np.ndarray] = {}  # the faces' used risks by solution (designation)
        self.sigma0 = sigma0
        self.accepted = 0
        self._ocp = ocp
        self._terminal: dict[bytes, np.ndarray | None] = {}  # terminal weights by final contacts
        self._last: tuple | None = None  # (problem, iterate, gains, what _covariance computed)
        self._rows: tuple | None = None  # (problem, its friction rows g R')

    def on_accept(self, solution: StochasticSolution) -> bool:
        """Hold the gains after ``gain_updates`` accepted iterates; with an optimized risk
        allocation designate at the accepted iterate (:func:`~.allocation.redesignate`).
        True when the designation changed (the SCP then linearizes the iterate again)."""
        self.accepted += 1
        if self.K is None and self.accepted >= self.params.gain_updates:
            self.K = solution.feedback_gains
        if not self.allocate:
            return False
        used = self._used.get(id(solution))
        self._used.clear()
        if used is None:
            return False
        new = redesignate(self.designated, used)
        changed = not np.array_equal(new, self.designated)
        self.designated = new
        return changed

    def _gains(self, A: np.ndarray, B: np.ndarray, active: np.ndarray) -> np.ndarray:
        """The policy gains [N, 3 n_f, 9] at Jacobians ``A``, ``B`` (:func:`~.policy.policy_gains`).

        The stationary terminal weight is that of the final stance at rest, not of the
        iterate's last interval: at a guess that ends in motion, that interval's Riccati solution
        can raise the last knots' gains and back-offs until their pyramids need more normal
        force than the weight, and the first QP is infeasible
        (``docs/decisions/lqr_terminal_weight.md``).
        """
        key = np.asarray(active[-1], dtype=bool).tobytes()
        if key not in self._terminal:  # the iterate does not enter it: one per solve
            ocp = self._ocp
            self._terminal[key] = lqr_terminal_weight(
                self.params, ocp.x_final[:3], ocp.positions[-1], active[-1], ocp.mass,
                ocp.gravity, ocp.dt,
            )  # fmt: skip
        return policy_gains(A, B, active, self.params, self._terminal[key])

    def _covariance(self, problem: CentroidalOCP, traj: Trajectory) -> tuple[np.ndarray, ...]:
        """``A, B, C`` (5b), the gains ``K``, the covariance (11b) and the friction back-offs'
        form (12b) at ``traj``. The last call's are kept: the SCP linearizes an accepted iterate
        again when its designation changes, and the plan's record is made at the last one, and
        then only the allocation of (12b') changes."""
        last = self._last
        if last is not None and last[0] is problem and last[1] is traj and last[2] is self.K:
            return last[3]
        p = self.params
        A, B, C = dynamics.jacobians(
            traj.X[:-1], traj.U, problem.positions, problem.mass, problem.dt
        )
        K = self.K if self.K is not None else self._gains(A, B, problem.active)
        Sigma = propagate_covariance(A, B, K, C, p.sigma_w, self.St, self.sigma0)
        form = friction_backoff_form(
            K, Sigma, problem.orientations, problem.active, problem.mu, p.friction_risk,
            forces=traj.forces, mu_sigma=p.mu_sigma,
        )  # fmt: skip
        self._last = (problem, traj, self.K, (A, B, C, K, Sigma, form))
        return self._last[3]

    def __call__(
        self, problem: CentroidalOCP, traj: Trajectory
    ) -> tuple[Linearization, StochasticSolution]:
        p, N = self.params, self.N
        A, B, C, K, Sigma, form = self._covariance(problem, traj)
        eta_rec = risk_rec = used = None
        if self.allocate:  # the QP's rows carry (12b'); the plan records the guarantee's split
            if self._rows is None or self._rows[0] is not problem:  # fixed per problem
                self._rows = (problem, friction_rows(problem.mu, problem.orientations))
            form = allocated_backoffs(
                form, problem.orientations, problem.active, problem.mu, traj.forces,
                p.friction_risk, self.designated, rows=self._rows[1],
            )  # fmt: skip
            self.designated = form.designated
            used = form.used
            if self.record:
                risk_rec, eta_rec = recorded_allocation(form, used, p.friction_risk)
        eta_f = form.eta
        eta_r = state_backoffs(Sigma, p.reachability_risk)[:N]
        lin = Linearization(problem.defects(traj), A, B, eta_f, eta_r)
        if self.exact:  # the back-offs' direct dependence on the forces, in the friction rows
            lin.eta_f_force = form.force_gradient()
            if self.allocate:
                lin.eta_f_force_hessian = form.force_hessian()
        if self.lifted:
            lin.T, lin.D = covariance_tangent(
                A, B, K, C, Sigma, self.St, problem.positions, traj.X, traj.U, problem.dt
            )
            lin.E_f = form.sigma_gradient()
            lin.E_r = state_backoff_gradient(Sigma, p.reachability_risk)[:N]
        elif self.exact:
            s_r = state_backoff_slopes(Sigma[:N], p.reachability_risk)[1]
            St, dt = self.St, problem.dt

            def backoff_vjp(w_f: np.ndarray, w_r: np.ndarray) -> np.ndarray:
                """Gradient [N, 3 + 3 n_f] of sum w_f eta_f + w_r eta_r (17, 18 transposed)."""
                # d(sum w eta) = <G_k, dSigma_k>: G_k = sum w s a a' + diag of the CoM rows
                G = form.sigma_weight(w_f)
                G[:, np.arange(3), np.arange(3)] += w_r * s_r
                return covariance_vjp(A, B, K, C, Sigma, St, dt, G)

            lin.backoff_vjp = backoff_vjp
        solution = StochasticSolution(
            feedback_gains=K,
            state_covariance=Sigma,
            sigma_w=p.sigma_w,
            sigma_theta=self.sigma_theta,
            friction_backoffs=eta_f if eta_rec is None else eta_rec,
            reachability_backoffs=eta_r,
            risk_per_foot=np.full(self.n_f, p.friction_risk),
            risk_per_face=(
                np.full(eta_f.shape, p.friction_risk / N_FRICTION_FACES)
                if risk_rec is None
                else risk_rec
            ),
            mu_sigma=float(p.mu_sigma),
        )
        if used is not None:
            self._used[id(solution)] = used
        return lin, solution


def solve_stochastic(
    ocp: CentroidalOCP,
    guess: Trajectory | None,
    config: PlannerConfig,
    params: UncertaintyParams | None = None,
    callback: Callable[..., Any] | None = None,
) -> ScpResult:
    """Chance-constrained SCP of ``ocp`` (noise model from ``params`` or the config)."""
    params = params or ocp.uncertainty or config.uncertainty
    t0 = time.perf_counter()
    exact = params.backoff_gradient == "exact"
    settings = config.scp
    warmup = dataclasses.replace(  # the first phase only brings the iterate near the solution
        settings,
        cost_tol=max(settings.cost_tol, WARMUP_TOL),
        constraint_tol=max(settings.constraint_tol, WARMUP_TOL),
        max_iterations=min(settings.max_iterations, WARMUP_MAX_ITERATIONS),
    )
    first = solve_scp(
        ocp,
        guess,
        warmup,
        linearizer=StochasticLinearizer(ocp, params, exact=False),
        callback=callback,
    )
    if first.status not in (ScpStatus.CONVERGED, ScpStatus.MAX_ITERATIONS):
        return first
    remaining = settings.max_iterations - first.iterations  # scp.max_iterations: both phases
    if remaining < 1:
        return dataclasses.replace(
            first,
            status=ScpStatus.MAX_ITERATIONS,
            message="maximum number of SCP iterations "
            "reached (in the warm-up with frozen back-offs)",
        )
    linearizer = StochasticLinearizer(
        ocp,
        params,
        exact=exact,
        gains=first.stochastic.feedback_gains,
        allocate=params.risk_allocation == "optimized",
    )
    layout = None
    if linearizer.allocate:
        linearizer.record = False  # the recorded split: once, at the end
        if exact:  # the curvature of (12b') in the QP's force blocks
            layout = QpLayout(ocp, lifted=linearizer.lifted, force_curvature=True)
    second = solve_scp(
        ocp,
        first.trajectory,
        dataclasses.replace(settings, max_iterations=remaining),
        linearizer=linearizer,
        lifted=linearizer.lifted,
        callback=callback,
        initial_prox=SECOND_PHASE_PROX,
        layout=layout,
        duals=first.duals,
    )
    kind = f"exact ({params.exact_method})" if exact else "frozen"
    phases = [(first, "warm-up"), (second, f"{kind} back-off")]
    if second.status is ScpStatus.MAX_ITERATIONS and linearizer.exact and not linearizer.lifted:
        linearizer, second = _lifted_phase(ocp, params, first, second, settings, callback)
        phases.append((second, "exact (lifted) back-off"))
    if linearizer.allocate:  # the plan's record of the split at the last iterate
        linearizer.record = True
        second = dataclasses.replace(second, stochastic=linearizer(ocp, second.trajectory)[1])
    history = [record for phase, _ in phases for record in phase.history]
    for n, record in enumerate(history, start=1):
        record.iteration = n
    counts = " + ".join(f"{phase.iterations} {name}" for phase, name in phases)
    return dataclasses.replace(
        second,
        history=history,
        iterations=len(history),
        solve_time_s=time.perf_counter() - t0,
        message=f"{second.message} ({counts} iterations)",
    )


def _lifted_phase(
    ocp: CentroidalOCP,
    params: UncertaintyParams,
    first: ScpResult,
    adjoint: ScpResult,
    settings: Any,
    callback: Callable[..., Any] | None,
) -> tuple[StochasticLinearizer, ScpResult]:
    """A third phase for an adjoint phase that ran out of iterations: the lifted form from its
    last iterate, the same gains, at most ``scp.max_iterations`` more. The adjoint form carries
    the back-offs' dependence on the covariance through the previous QP's multipliers and can
    converge only linearly (every step's ratio the same, below ``ratio_good``); the lifted QP
    has it in its rows (docs/decisions/stochastic_solver_phases.md)."""
    linearizer = StochasticLinearizer(
        ocp,
        params,
        exact=True,
        gains=first.stochastic.feedback_gains,
        lifted=True,
        allocate=params.risk_allocation == "optimized",
    )
    layout = None
    if linearizer.allocate:
        linearizer.record = False
        layout = QpLayout(ocp, lifted=True, force_curvature=True)
    result = solve_scp(
        ocp,
        adjoint.trajectory,
        settings,
        linearizer=linearizer,
        lifted=True,
        callback=callback,
        initial_prox=SECOND_PHASE_PROX,
        layout=layout,
        duals=adjoint.duals,
    )
    return linearizer, result
