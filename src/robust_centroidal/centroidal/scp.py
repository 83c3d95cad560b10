"""Sequential convex programming for the centroidal problem (paper §3.4, Problem 4).

``solve_scp(ocp, guess, settings)`` iterates: linearize at the iterate, solve the sparse QP of
:mod:`transcription`, and accept or reject the step by the ratio of the actual to the predicted
decrease of the exact-penalty merit

    phi(z) = cost(z) + lam * ||nonlinear dynamics defect(z)||_1 + lam_c * sum(chance violations)

The linearized dynamics (and linearized back-offs) hold exactly at a QP solution, so the model's
prediction is ``phi(z^j) - cost(z^j + d)``. Accepted steps update the iterate; the trust radius
grows after good steps and shrinks (with a heavier trust penalty) after rejected ones; a
rejected step also adds a proximal term (the cost's diagonal Hessian times ``1 + prox``,
Levenberg-Marquardt style) that shortens the steps in CoM and forces, where exact back-offs are
nonlinear too. Before a step is rejected, its second-order correction is tried (one more QP at
the same iterate, see :func:`second_order_correction`) and taken if it passes the ratio test
against its own model: a full step that the merit rejects only for the dynamics defect it
leaves (the penalty weight is large, a step's defect is second order) and for the change of the
frozen back-offs is often the right step (Maratos effect), and damping it instead can stall the
SCP, whose damped steps then never reach ``ratio_good``. The corrected step is judged against
the model of its corrected rows: an adjoint step's own model can even predict a merit increase
(it pays cost now for lower back-offs that its frozen rows cannot use yet). The measurements:
``docs/decisions/scp_second_order_correction.md``.

The result is ``converged`` only when the returned trajectory's nonlinear defect is below
``defect_tol`` and the predicted decrease is below ``cost_tol`` relative to the cost.

With a linearization that carries an adjoint back-off gradient (``backoff_vjp``), each QP adds
that gradient weighted by the previous QP's multipliers to the cost (see :mod:`transcription`);
such a run is converged only when, in addition, the multipliers have settled: the change of that
correction term between the last two QPs (``IterationRecord.correction_gap``, the stationarity
residual of Problem 4 with exact back-off gradients) is below ``cost_tol`` relative to the QP's
gradient.
"""

from __future__ import annotations

import dataclasses
import enum
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..config.planner import ScpSettings
from ..qp import QpBackend, QpProblem, QpResult, QpStatus, make_backend, solve_qp
from . import dynamics
from .problem import (
    N_FRICTION_FACES,
    CentroidalOCP,
    Trajectory,
    friction_rows,
    reach_excess,
    simple_guess,
)
from .transcription import Linearization, QpLayout


class ScpStatus(enum.Enum):
    CONVERGED = "converged"
    MAX_ITERATIONS = "max_iterations"
    INFEASIBLE = "infeasible"
    QP_FAILED = "qp_failed"
    TRUST_REGION_COLLAPSED = "trust_region_collapsed"


@dataclass
class IterationRecord:
    iteration: int
    cost: float
    defect: float
    violation: float
    merit: float
    predicted: float
    actual: float
    ratio: float
    accepted: bool
    radius: float
    trust_weight: float
    qp_status: str
    qp_iterations: int
    linearize_s: float
    assemble_s: float
    qp_s: float
    #: max-abs change of the adjoint back-off correction of the QP's gradient between the last
    #: two QPs, relative to the gradient; computed when the other convergence tests pass
    correction_gap: float = float("nan")
    #: the step taken is the second-order correction of a rejected QP step (see
    #: :func:`second_order_correction`; ``qp_*`` and the timings then cover both QPs)
    second_order: bool = False


@dataclass(frozen=True, eq=False)
class StochasticSolution:
    """What a chance-constrained solve adds to its trajectory (paper §3), at the linearization
    of the returned iterate: the feedback policy, the covariance it propagates, the noise it was
    computed for, and the back-offs and risks of the chance constraints (``N`` intervals,
    ``n_f`` feet). A plan file stores each field under its name (:meth:`arrays`).

    Attributes:
        feedback_gains: K [N, 3 n_f, 9] of the policy ``u = v + K (x - s)``.
        state_covariance: Sigma [N+1, 9, 9] of the closed loop (11b).
        sigma_w: [9, 9] covariance of the additive noise per Euler step.
        sigma_theta: [n_f, 3, 3] covariance of each contact position.
        friction_backoffs: eta_f [N, n_f, 5] of the pyramid faces (12b).
        reachability_backoffs: eta_r [N, 3] of the CoM boxes (12a).
        risk_per_foot: [n_f] allowed violation probability of a foot's pyramid at a knot.
        risk_per_face: [N, n_f, 5] the risk allocated to each face (summing to at most its
            foot's risk).
        mu_sigma: () std of the floor's friction coefficient.
    """

    feedback_gains: np.ndarray
    state_covariance: np.ndarray
    sigma_w: np.ndarray
    sigma_theta: np.ndarray
    friction_backoffs: np.ndarray
    reachability_backoffs: np.ndarray
    risk_per_foot: np.ndarray
    risk_per_face: np.ndarray
    mu_sigma: float

    def arrays(self) -> dict[str, np.ndarray]:
        """The fields as arrays by name, in declaration order (the plan file's keys)."""
        return {f.name: np.asarray(getattr(self, f.name)) for f in dataclasses.fields(self)}


@dataclass
class ScpResult:
    """Outcome of :func:`solve_scp`. ``trajectory`` is the last accepted iterate; ``duals`` the
    inequality multipliers of the last solved QP (to continue an adjoint-form solve);
    ``stochastic`` what a chance-constrained linearizer adds (None for the nominal problem)."""

    status: ScpStatus
    trajectory: Trajectory
    iterations: int
    history: list[IterationRecord]
    solve_time_s: float
    message: str
    linearization: Linearization | None = None
    stochastic: StochasticSolution | None = None
    duals: np.ndarray | None = None

    @property
    def converged(self) -> bool:
        return self.status is ScpStatus.CONVERGED

    @property
    def max_defect(self) -> float:
        return self.history[-1].defect if self.history else float("nan")

    def timing_split(self) -> dict[str, float]:
        """Total seconds spent linearizing, assembling and solving QPs."""
        return {
            "linearize_s": sum(h.linearize_s for h in self.history),
            "assemble_s": sum(h.assemble_s for h in self.history),
            "qp_s": sum(h.qp_s for h in self.history),
        }


#: The per-iterate workspace: (problem, iterate) -> (linearization, stochastic outputs or None).
Linearizer = Callable[[CentroidalOCP, Trajectory], tuple[Linearization, StochasticSolution | None]]


def linearize_nominal(
    ocp: CentroidalOCP, traj: Trajectory
) -> tuple[Linearization, StochasticSolution | None]:
    """Defects and Jacobians of (5b) at ``traj``; no back-offs."""
    Xk = traj.X[:-1]
    A, B, _ = dynamics.jacobians(Xk, traj.U, ocp.positions, ocp.mass, ocp.dt)
    d = ocp.defects(traj)
    N, n_f = ocp.n_knots, ocp.n_feet
    lin = Linearization(d, A, B, np.zeros((N, n_f, N_FRICTION_FACES)), np.zeros((N, 3)))
    return lin, None


def constraint_violation(ocp: CentroidalOCP, traj: Trajectory, lin: Linearization) -> float:
    """Sum of violations of the friction and reachability rows (with back-offs) at ``traj``."""
    k, i = np.nonzero(ocp.active)
    F = traj.forces[k, i]
    GR = friction_rows(ocp.mu, ocp.orientations[k, i])
    g = np.einsum("nfb,nb->nf", GR, F) + lin.eta_f[k, i]
    reach = reach_excess(ocp, traj.X, lin.eta_r)
    swing = np.abs(traj.forces[~ocp.active]).sum()
    return float(np.maximum(g, 0).sum() + np.maximum(reach, 0).sum() + swing)


def solve_scp(
    ocp: CentroidalOCP,
    guess: Trajectory | None = None,
    settings: ScpSettings | None = None,
    linearizer: Linearizer | None = None,
    lifted: bool = False,
    callback: Callable[[IterationRecord], None] | None = None,
    initial_prox: float = 0.0,
    layout: QpLayout | None = None,
    backend: QpBackend | None = None,
    duals: np.ndarray | None = None,
) -> ScpResult:
    """Solve the centroidal OCP by SCP from ``guess`` (the simple guess if None).

    ``linearizer`` computes the per-iteration workspace (defaults to the nominal problem);
    ``lifted`` says it provides the exact back-off derivative (extra QP variables).
    ``initial_prox`` starts the proximal damping above zero (see the module docstring).
    ``layout`` and ``backend`` (optional) are kept by a caller that solves many problems of one
    structure (receding horizon): the layout rebound to ``ocp``, the backend with its QP solver.
    ``duals``: inequality multipliers of an earlier QP of this layout (``ScpResult.duals``) that
    weight the first adjoint back-off correction; without them the first QP has none.
    """
    settings = settings or ScpSettings()
    t_start = time.perf_counter()
    traj = guess if guess is not None else simple_guess(ocp)
    _check_guess(ocp, traj)
    layout = _layout_for(ocp, layout, lifted)
    if backend is None:  # keeps the QP solver's factorization pattern between iterations
        backend = make_backend(settings.qp)
    run = _ScpRun(ocp, settings, linearizer or linearize_nominal, layout, backend, initial_prox)
    lin, stochastic, t_lin = run.linearize(traj)
    history: list[IterationRecord] = []
    status, message = ScpStatus.MAX_ITERATIONS, "maximum number of SCP iterations reached"
    for it in range(1, settings.max_iterations + 1):
        qp, res, t_asm = run.subproblem(traj, lin, duals)
        if res.status is not QpStatus.SOLVED:
            history.append(run.failed_record(it, traj, lin, res, t_lin, t_asm))
            status, message = _qp_failure(res)
            break
        step = run.step(traj, lin, duals, res, t_asm)
        history.append(run.record(it, step, t_lin))
        if callback is not None:
            callback(history[-1])
        t_lin, duals_used, duals = step.t_lin, duals, step.duals
        if step.accepted:
            lin_used, (traj, lin, stochastic) = lin, (step.traj, step.lin, step.stochastic)
            # the linearizer may change its problem's form at the new iterate (the designated
            # faces of an optimized risk allocation): then it is linearized again
            if hasattr(run.linearizer, "on_accept") and run.linearizer.on_accept(stochastic):
                lin, stochastic, _ = run.linearize(traj)
            run.after_accepted(step.ratio)
            done = step.small and step.merit.defect <= settings.defect_tol
            done = done and step.merit.violation <= settings.constraint_tol
            if done and lin_used.backoff_vjp is not None:  # the multipliers' change, scaled
                gap = run.correction_gap(lin_used, duals_used, duals, qp)
                history[-1].correction_gap = gap
                done = gap <= settings.cost_tol
            if done:
                status, message = ScpStatus.CONVERGED, "converged"
                break
        else:
            run.after_rejected()
            if run.radius < settings.min_radius:
                status = ScpStatus.TRUST_REGION_COLLAPSED
                message = "trust region collapsed: no step improves the merit"
                break
    return ScpResult(
        status=status,
        trajectory=traj,
        iterations=len(history),
        history=history,
        solve_time_s=time.perf_counter() - t_start,
        message=message,
        linearization=lin,
        stochastic=stochastic,
        duals=duals,
    )


@dataclass(frozen=True)
class _Merit:
    """The exact-penalty merit ``phi`` at a point, with its parts: cost, max-abs dynamics
    defect and summed constraint violation."""

    phi: float
    cost: float
    defect: float
    violation: float


@dataclass(frozen=True)
class _Step:
    """A candidate iterate ``traj`` (linearized as ``lin``, ``stochastic``) and the ratio test of
    the model's ``predicted`` against the merit's ``actual`` decrease.

    ``small``: the predicted decrease is within ``cost_tol``; ``duals``: the inequality
    multipliers of the QP that gave it; ``res``: the QP result to record (both QPs of a
    second-order correction); ``t_lin``/``t_asm``: seconds of linearizing the candidate(s) and
    of assembling the QP(s).
    """

    traj: Trajectory
    lin: Linearization
    stochastic: StochasticSolution | None
    merit: _Merit
    predicted: float
    actual: float
    ratio: float
    accepted: bool
    small: bool
    duals: np.ndarray
    res: QpResult
    t_lin: float
    t_asm: float
    second_order: bool = False


class _ScpRun:
    """What one :func:`solve_scp` call keeps between iterations: the problem, its QP layout and
    backend, and the globalization state (trust radius and penalty, proximal damping, and the
    exact-penalty weights ``lam``, ``lam_c`` of the dynamics defect and constraint violation)."""

    def __init__(
        self,
        ocp: CentroidalOCP,
        settings: ScpSettings,
        linearizer: Linearizer,
        layout: QpLayout,
        backend: QpBackend,
        initial_prox: float,
    ):
        self.ocp, self.settings, self.linearizer = ocp, settings, linearizer
        self.layout, self.backend = layout, backend
        self.radius, self.weight = settings.trust_radius, settings.trust_weight
        self.lam, self.lam_c = 1.0, 1.0
        self.prox = float(initial_prox)

    def linearize(self, traj: Trajectory) -> tuple[Linearization, StochasticSolution | None, float]:
        """The linearizer's workspace at ``traj`` and the seconds it took."""
        t0 = time.perf_counter()
        lin, stochastic = self.linearizer(self.ocp, traj)
        return lin, stochastic, time.perf_counter() - t0

    def merit(self, traj: Trajectory, lin: Linearization) -> _Merit:
        c = self.ocp.cost(traj)
        d = float(np.abs(lin.defects).sum())
        v = constraint_violation(self.ocp, traj, lin)
        phi = c + self.lam * d + self.lam_c * v
        return _Merit(phi, c, float(np.abs(lin.defects).max(initial=0.0)), v)

    def subproblem(
        self, traj: Trajectory, lin: Linearization, duals: np.ndarray | None
    ) -> tuple[QpProblem, QpResult, float]:
        """The QP at ``traj`` under the current trust region, its result and assembly seconds."""
        t0 = time.perf_counter()
        qp = self.layout.assemble(traj, lin, self.radius, self.weight, self.prox, duals)
        t_asm = time.perf_counter() - t0
        return qp, solve_qp(qp, self.settings.qp, self.backend), t_asm

    def step(
        self,
        traj: Trajectory,
        lin: Linearization,
        duals: np.ndarray | None,
        res: QpResult,
        t_asm: float,
    ) -> _Step:
        """The step of the solved QP ``res`` at ``traj``, judged by the ratio test; a rejected
        step is replaced by its second-order correction when that one passes."""
        layout, settings = self.layout, self.settings
        cand, _ = layout.unpack(traj, res.x)
        # exact-penalty weights must dominate the multipliers of the linearized constraints
        self.lam = max(self.lam, 2.0 * float(np.abs(layout.dynamics_duals(res.y)).max(initial=0.0)))
        self.lam_c = max(self.lam_c, 2.0 * float(np.abs(res.z).max(initial=0.0)))
        here = self.merit(traj, lin)
        lin_c, stochastic_c, t_lin = self.linearize(cand)
        there = self.merit(cand, lin_c)
        # softened rows (``QpLayout.soft_reach``): the model keeps its slack's merit share
        predicted = here.phi - there.cost - self.lam_c * layout.reach_slack(res.x)
        actual = here.phi - there.phi
        ratio = actual / predicted if predicted > 0 else (1.0 if actual >= 0 else -np.inf)
        small = abs(predicted) <= settings.cost_tol * max(1.0, abs(here.cost))
        accepted = ratio >= settings.ratio_accept or small
        step = _Step(
            cand, lin_c, stochastic_c, there, predicted, actual, ratio, accepted, small, res.z, res,
            t_lin, t_asm,
        )  # fmt: skip
        if accepted:
            return step
        return self.second_order_step(traj, lin, duals, here, step)

    def second_order_step(
        self,
        traj: Trajectory,
        lin: Linearization,
        duals: np.ndarray | None,
        here: _Merit,
        rejected: _Step,
    ) -> _Step:
        """The second-order correction of the ``rejected`` step (:func:`second_order_correction`)
        if its ratio against its own model passes, else ``rejected`` (with both QPs' counts)."""
        t0 = time.perf_counter()
        lin_soc = second_order_correction(
            lin, rejected.lin, traj, rejected.traj, self.layout.lifted
        )
        qp = self.layout.assemble(traj, lin_soc, self.radius, self.weight, self.prox, duals)
        t_asm = rejected.t_asm + time.perf_counter() - t0
        res = solve_qp(qp, self.settings.qp, self.backend)
        both = _joined(rejected.res, res)
        rejected = dataclasses.replace(rejected, res=both, t_asm=t_asm)
        if res.status is not QpStatus.SOLVED:
            return rejected
        cand, _ = self.layout.unpack(traj, res.x)
        lin_c, stochastic_c, t_lin = self.linearize(cand)
        rejected = dataclasses.replace(rejected, t_lin=rejected.t_lin + t_lin)
        there = self.merit(cand, lin_c)
        # judged by its own model: the corrected rows hold at cand (the original model, without
        # the back-offs' change, can even predict an increase)
        predicted = here.phi - there.cost - self.lam_c * self.layout.reach_slack(res.x)
        ratio = (here.phi - there.phi) / predicted if predicted > 0 else -np.inf
        if ratio < self.settings.ratio_accept:
            return rejected
        return dataclasses.replace(
            rejected, traj=cand, lin=lin_c, stochastic=stochastic_c, merit=there,
            predicted=predicted, actual=here.phi - there.phi, ratio=ratio, accepted=True,
            duals=res.z, second_order=True,
        )  # fmt: skip

    def record(self, it: int, step: _Step, t_lin: float) -> IterationRecord:
        """History entry of iteration ``it``: the point ``step`` ends on and its ratio test."""
        m, res = step.merit, step.res
        return IterationRecord(
            it, m.cost, m.defect, m.violation, m.phi, step.predicted, step.actual,
            float(step.ratio), step.accepted, self.radius, self.weight, res.status.value,
            res.iterations, t_lin, step.t_asm, res.solve_time_s, second_order=step.second_order,
        )  # fmt: skip

    def failed_record(
        self,
        it: int,
        traj: Trajectory,
        lin: Linearization,
        res: QpResult,
        t_lin: float,
        t_asm: float,
    ) -> IterationRecord:
        """History entry of an iteration whose QP failed: the iterate stays, no step."""
        m = self.merit(traj, lin)
        return IterationRecord(
            it, m.cost, m.defect, m.violation, m.phi, np.nan, np.nan, np.nan, False,
            self.radius, self.weight, res.status.value, res.iterations, t_lin, t_asm,
            res.solve_time_s,
        )  # fmt: skip

    def after_accepted(self, ratio: float) -> None:
        settings = self.settings
        if ratio >= settings.ratio_good:
            self.radius *= settings.radius_grow
            # relax the damping and the trust penalty slowly: halving undoes two rejections'
            # worth of growth only after two good steps, so accept/reject never cycles
            self.prox = self.prox / 2.0 if self.prox > 1e-6 else 0.0
            self.weight = max(settings.trust_weight, self.weight * settings.radius_shrink)

    def after_rejected(self) -> None:
        settings = self.settings
        self.radius *= settings.radius_shrink
        self.weight *= 1.0 / settings.radius_shrink
        self.prox = max(4.0 * self.prox, 1e-2)

    def correction_gap(
        self,
        lin: Linearization,
        duals_before: np.ndarray | None,
        duals: np.ndarray,
        qp: QpProblem,
    ) -> float:
        """Max-abs change of the adjoint back-off correction between two QPs' multipliers,
        relative to the gradient of ``qp`` (inf without the earlier multipliers)."""
        if duals_before is None:
            return np.inf
        change = self.layout.backoff_correction(lin, duals - duals_before)
        return float(np.abs(change).max()) / max(1.0, float(np.abs(qp.q).max(initial=1.0)))


def _layout_for(ocp: CentroidalOCP, layout: QpLayout | None, lifted: bool) -> QpLayout:
    """The QP layout of ``ocp``: a new one, or the caller's after checking it is for ``ocp``."""
    if layout is None:
        return QpLayout(ocp, lifted=lifted)
    if layout.ocp is not ocp or layout.lifted != lifted:
        raise ValueError("solve_scp: the layout must be built (or rebound) for this problem")
    return layout


def _qp_failure(res: QpResult) -> tuple[ScpStatus, str]:
    """Status and message of a solve stopped by a failed QP."""
    if res.status is QpStatus.PRIMAL_INFEASIBLE:
        return (
            ScpStatus.INFEASIBLE,
            "the convexified subproblem is infeasible (constraints or back-offs)",
        )
    return ScpStatus.QP_FAILED, f"QP solver failed: {res.status.value}"


def second_order_correction(
    lin: Linearization,
    lin_c: Linearization,
    traj: Trajectory,
    candidate: Trajectory,
    lifted: bool = False,
) -> Linearization:
    """The linearization of a second-order correction step (Fletcher; Nocedal-Wright 18.3):
    the QP at the same iterate ``traj`` = ``z`` whose constraints also remove what the rejected
    step ``d`` left at its ``candidate`` ``z + d`` (linearization ``lin_c``).

    Dynamics: ``J d' = -defect(z) - defect(z + d)`` (the QP's step satisfied
    ``J d = -defect(z)``, so ``defect(z + d)`` is its second-order remainder). Back-offs: the
    rows become the constraint at the candidate continued to first order,
    ``c(z + d) + grad c(z) (d' - d)``: the frozen and adjoint rows (linear in ``c`` and ``f``)
    take the candidate's ``eta(z + d)``; where a row also carries the back-offs' derivative in
    the mean forces (``lin.eta_f_force``: the floor's mu uncertainty, the optimized allocation)
    its part along ``d``, already in ``eta(z + d)``, is taken out of the constant. Jacobians,
    cost and adjoint gradient stay those of ``lin``. :func:`solve_scp` takes the corrected step
    when its ratio against the model of this linearization (``phi(z) - cost(z + d')``) passes
    ``ratio_accept``.
    """
    if lifted:
        return dataclasses.replace(lin, defects=lin.defects + lin_c.defects)
    eta_f = lin_c.eta_f
    if lin.eta_f_force is not None:
        step = candidate.forces - traj.forces  # [N, n_f, 3]
        eta_f = eta_f - np.einsum("kijb,kib->kij", lin.eta_f_force, step)
    return dataclasses.replace(
        lin, defects=lin.defects + lin_c.defects, eta_f=eta_f, eta_r=lin_c.eta_r
    )


def _joined(first: QpResult, second: QpResult) -> QpResult:
    """``first`` with the iterations and solve time of both QPs (one iteration's record)."""
    return dataclasses.replace(
        first,
        iterations=first.iterations + second.iterations,
        solve_time_s=first.solve_time_s + second.solve_time_s,
    )


def _check_guess(ocp: CentroidalOCP, traj: Trajectory) -> None:
    N = ocp.n_knots
    if traj.X.shape != (N + 1, 9) or traj.U.shape != (N, ocp.nu):
        raise ValueError(
            f"warm start must have X [{N + 1}, 9] and U [{N}, {ocp.nu}], "
            f"got {traj.X.shape} and {traj.U.shape}"
        )
    if not (np.all(np.isfinite(traj.X)) and np.all(np.isfinite(traj.U))):
        raise ValueError("warm start contains non-finite values")


def result_summary(result: ScpResult) -> dict[str, Any]:
    """JSON-friendly summary of a result (status, iterations, timings, last defect)."""
    return {
        "status": result.status.value,
        "iterations": result.iterations,
        "solve_time_s": result.solve_time_s,
        "max_defect": result.max_defect,
        "message": result.message,
        **result.timing_split(),
    }
