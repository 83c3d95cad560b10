"""Receding-horizon centroidal MPC, nominal or stochastic (paper §3 on a moving horizon).

Every ``period`` the controller solves the centroidal OCP over the next ``horizon`` (``N``
intervals of the plan's ``dt``) from the measured centroidal state ``x_hat = (c, l, kappa)``:

* contact schedule, contact positions and references (states and forces) from the offline plan,
  shifted in time (:func:`~.mpc_problem.horizon_window`; past the plan's end the final stance);
* the fixed final state (5g) replaced by a terminal cost: the stationary LQR (discrete algebraic
  Riccati) weight of the OCP's own stage weights for the contact configuration at the window's
  end (:func:`robust_centroidal.stochastic.stationary_terminal_weight`; one per configuration,
  linearized on the plan at set-up);
* the SCP of :func:`robust_centroidal.centroidal.scp.solve_scp` with a small iteration budget
(real-time
  iteration style), warm-started from the previous solution shifted by the elapsed knots, one
  QP layout with every (knot, foot) force variable and one QP solver kept between solves: the
  sparsity pattern never changes, so PIQP only ``update``-s its values;
* ``reachability: soft``: the boxes (and their chance constraints) are an exact L1 penalty
  (:data:`MPC_SOFT_WEIGHT`): after a push the MPC plans outside its box instead of failing,
  and says so (``MpcSolution.soft_violation``, statistics ``soft_violation_max``);
  ``reachability: fallback`` solves the hard QP and the softened one only where the hard one
  is infeasible (``MpcSolution.fallback``, statistics ``fallback_solves``);
* ``stochastic`` mode: the covariance is propagated from ``Sigma_0`` at the measured state over
  the horizon (11b) and the friction pyramids and reachability boxes are backed off (12);
  ``sigma0``: ``zero`` (the state is known: the first knots, those executed before the next
  solve, carry (almost) no back-off), ``plan`` (the offline plan's state covariance at the
  window's start) or ``stationary`` (the covariance that the window's first closed loop
  ``A_0 + B_0 K_0`` keeps under the step noise, :func:`~robust_centroidal.stochastic.
  stationary_covariance`; where that loop is not stable the plan's, counted as
  ``sigma0_fallbacks``), computed at the warm start and held within a solve;
  ``backoff_gradient: frozen`` re-evaluates the back-offs at every accepted iterate (constant
  within a QP; the first ones at the warm start, i.e. the previous solution), ``exact``
  linearizes them exactly (16e-16f, 18): by default in adjoint form (the frozen QP, its cost
  corrected with the previous QP's multipliers, shifted with the horizon), or with the lifted
  QP (``uncertainty.exact_method: lifted``).

The feedback gains ``K_k`` of the policy ``u = v_k + K_k (x - s_k)`` are the planner's
(:func:`robust_centroidal.stochastic.policy_gains`, weights and terminal rule of the plan's
``uncertainty`` section; the stationary terminal weight of the window's end) along the horizon:
at the solution (nominal) or at the warm start, the gains its covariances assume (stochastic).
Every solve has a status; a failed solve returns the previous solution shifted in time, flagged
``stale`` (never a silent stale plan).
"""

from __future__ import annotations

import dataclasses
import enum
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ..centroidal import dynamics
from ..centroidal.problem import CentroidalOCP, Trajectory, reach_excess
from ..centroidal.scp import ScpResult, ScpStatus, linearize_nominal, solve_scp
from ..centroidal.transcription import QpLayout
from ..config.planner import PLANNER_MODES, ScpSettings
from ..errors import ConfigError
from ..qp import make_backend
from ..validation import Choice, Integer, Number, OrNone, Section, check_range, setting
from .mpc_problem import (
    MpcReference,
    Window,
    capture_point_offset,
    configuration_table,
    horizon_window,
    shift_next_touchdown,
)
from .reference import GRID_TOL, PlanLike

if TYPE_CHECKING:
    from ..config.planner import PlannerConfig
    from ..robot.model import RobotModel

BACKOFF_GRADIENTS = ("frozen", "exact")
#: The initial covariance of the stochastic MPC's horizon (``MpcSettings.sigma0``).
SIGMA0_MODES = ("zero", "plan", "stationary")
FOOTHOLDS = ("fixed", "adapt")
REACHABILITY = ("hard", "soft", "fallback")
#: SCP tolerances of one MPC solve (the offline planner's are tighter): nonlinear defect of the
#: dynamics [state units], relative predicted merit decrease, summed constraint violation [N, m]
MPC_DEFECT_TOL = 1e-6
MPC_COST_TOL = 1e-4
MPC_CONSTRAINT_TOL = 1e-5
#: initial proximal damping of every solve (solve_scp's ``initial_prox``): after a push the
#: first, undamped step often overshoots the bilinear (c x f) term of (5b) and is rejected
#: (measurements: docs/decisions/mpc_options.md)
MPC_INITIAL_PROX = 0.1
#: weight [cost / m] of the exact L1 penalty on the reachability rows (5e, 12a) of the MPC's QP
#: (``QpLayout.soft_reach``): exact only above the hard rows' multipliers, which grow with the
#: push; the friction pyramids stay hard (measurements: docs/decisions/mpc_options.md)
MPC_SOFT_WEIGHT = 1e6
#: The numerical failures of a solve that give a stale solution instead of raising (a
#: singular Riccati or KKT step, a floating-point error); anything else is a bug and raises.
NUMERICAL_ERRORS = (np.linalg.LinAlgError, ArithmeticError)


@dataclass(frozen=True)
class MpcSettings(Section):
    """Settings of the receding-horizon controller (config section ``mpc``).

    Attributes:
        mode: ``nominal`` or ``stochastic`` (chance-constrained, Problem 3 on the horizon).
        horizon: prediction horizon [s], a multiple of the plan's ``dt``; in [0.05, 5].
        period: time between solves [s], a multiple of ``dt``, at most ``horizon``.
        max_iterations: SCP iteration budget per solve, in [1, 50]; default 1, one SQP step
            per solve (real-time iteration).
        backoff_gradient: ``frozen`` or ``exact`` back-off linearization (stochastic mode).
        footholds: ``fixed`` (the plan's) or ``adapt`` (capture-point rule on the next
            touch-down of every swing foot: CoM position and velocity error,
            :func:`~.mpc_problem.capture_point_offset`).
        foothold_gain: gain of the capture-point rule, in [0, 5].
        foothold_limit: largest foothold offset [m], in [0, 0.5]; ``adapt`` replaces the wbc's
            own step adaptation (the same rule, uncapped) with this capped one.
        reachability: ``hard`` rows (5e, 12a), ``soft`` (L1 penalty, :data:`MPC_SOFT_WEIGHT`)
            or ``fallback`` (hard, softened only where the hard QP is infeasible).
        max_normal_force: upper bound on the planned normal force of every stance foot, as a
            multiple of the robot's weight ``m |g|`` (rows ``n' f <= f_max`` of the MPC's QP,
            backed off like the pyramid's unilateral face in stochastic mode), in (0, 100];
            None: no bound (the offline planners never have one). It bounds the planned forces
            ``v_k``, not the feedback ``K (x - s)`` on top.
        sigma0: the covariance the stochastic horizon starts from (module docstring):
            ``zero``, ``plan`` (needs a stochastic plan's ``state_covariance``) or
            ``stationary``.

    The defaults and the measurements behind them: docs/decisions/mpc_options.md.
    """

    section = "mpc"

    mode: str = setting("nominal", Choice(PLANNER_MODES))
    horizon: float = setting(0.5, Number(0.05, 5.0, unit="s"))
    period: float = setting(0.02, Number(0.0, 5.0, lo_open=True, unit="s"))
    max_iterations: int = setting(1, Integer(1, 50))
    backoff_gradient: str = setting("frozen", Choice(BACKOFF_GRADIENTS))
    footholds: str = setting("fixed", Choice(FOOTHOLDS))
    foothold_gain: float = setting(1.0, Number(0.0, 5.0))
    foothold_limit: float = setting(0.1, Number(0.0, 0.5, unit="m"))
    reachability: str = setting("hard", Choice(REACHABILITY))
    max_normal_force: float | None = setting(None, OrNone(Number(0.0, 100.0, lo_open=True)))
    sigma0: str = setting("zero", Choice(SIGMA0_MODES))

    def check(self) -> None:
        check_range("mpc.period", self.period, 0.0, self.horizon, lo_open=True, unit="s")

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


class MpcStatus(enum.Enum):
    CONVERGED = "converged"
    ITERATION_BUDGET = "iteration_budget"
    FAILED = "failed"


@dataclass(eq=False)
class MpcSolution:
    """One MPC solve: the policy ``u = v_k + K_k (x - s_k)`` over the horizon.

    Window interval ``k`` covers ``[t + k dt, t + (k+1) dt)``. Attributes:
        t: window start [s] (on the plan's knot grid); knot: its plan knot.
        status: :class:`MpcStatus`; stale: True when this is not a new plan from the measured
            state but the previous solution shifted (a failed solve, or no accepted step);
        iterations: SCP iterations; solve_time_s: wall time of the whole solve; message.
        X: [N+1, 9] states ``s_k``; U: [N, 3 n_f] forces ``v_k``; K: [N, 3 n_f, 9] gains.
        active: [N, n_f] contacts; positions: [N, n_f, 3] contact positions (adapted footholds
            included); friction_backoffs: [N, n_f, 5] (zeros in nominal mode);
        covariance: [N+1, 9, 9] state covariances (stochastic mode) or None.
        fallback: True when the hard QP was infeasible and this solve used the softened one
            (``reachability: fallback``).
        soft_violation: total excess [m] of the planned CoM over its (backed-off) reachability
            boxes, per knot the largest over its feet, summed over knots, axes and sides: the
            slack of the softened rows (0 when the plan stays inside; 0 for a stale solution).
        scp: the SCP result (None for a stale solution); ocp: the window's problem.
    """

    t: float
    knot: int
    dt: float
    status: MpcStatus
    stale: bool
    iterations: int
    solve_time_s: float
    message: str
    X: np.ndarray
    U: np.ndarray
    K: np.ndarray
    active: np.ndarray
    positions: np.ndarray
    friction_backoffs: np.ndarray
    covariance: np.ndarray | None = None
    scp: ScpResult | None = None
    ocp: CentroidalOCP | None = None
    soft_violation: float = 0.0
    fallback: bool = False

    @property
    def n_intervals(self) -> int:
        return int(self.U.shape[0])

    @property
    def forces(self) -> np.ndarray:
        """Planned forces ``v_k`` [N, n_f, 3]."""
        return self.U.reshape(self.n_intervals, -1, 3)

    def interval(self, t: float) -> int:
        """Window interval containing time ``t`` (clipped to the horizon)."""
        k = int(np.floor((t - self.t) / self.dt + GRID_TOL))
        return min(max(k, 0), self.n_intervals - 1)

    def policy(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(s [9], v [3 n_f], K [3 n_f, 9])`` at time ``t``: the state linearly interpolated
        between knots, the force and gain of the interval held."""
        k = self.interval(t)
        a = min(max((t - self.t) / self.dt - k, 0.0), 1.0)
        s = (1.0 - a) * self.X[k] + a * self.X[k + 1]
        return s, self.U[k], self.K[k]

    def command(self, t: float, x: np.ndarray) -> np.ndarray:
        """Forces ``u = v + K (x - s)`` [3 n_f] at time ``t`` for the measured state ``x`` [9]."""
        s, v, K = self.policy(t)
        return v + K @ (np.asarray(x, dtype=float) - s)


def solve_time_statistics(
    times_s: Sequence[float],
    statuses: Sequence[MpcStatus],
    period: float,
    mode: str,
    soft_violations: Sequence[float] = (),
    fallbacks: Sequence[bool] = (),
) -> dict[str, Any]:
    """``{mode, solves, median_ms, p95_ms, max_ms, missed_period, not_converged,
    soft_solves, soft_violation_max, fallback_solves}`` of solves.

    ``missed_period``: solves slower than ``period`` (would not run in real time here);
    ``not_converged``: solves whose status is not ``converged``; ``soft_solves``: solves that
    planned outside the reachability boxes, ``soft_violation_max`` [m]: the largest total
    excess (``MpcSolution.soft_violation``) of one solve; ``fallback_solves``: solves whose
    hard QP was infeasible and that solved the softened one (``reachability: fallback``).
    """
    soft = np.asarray(soft_violations, dtype=float)
    t = np.asarray(times_s, dtype=float) * 1e3
    n = int(t.size)
    pct = (lambda q: float(np.percentile(t, q))) if n else (lambda q: float("nan"))
    return {
        "mode": mode,
        "solves": n,
        "median_ms": pct(50),
        "p95_ms": pct(95),
        "max_ms": float(t.max()) if n else float("nan"),
        "missed_period": int(np.sum(t > period * 1e3)),
        "not_converged": int(sum(s is not MpcStatus.CONVERGED for s in statuses)),
        "soft_solves": int(np.sum(soft > 0)),
        "soft_violation_max": float(soft.max()) if soft.size else 0.0,
        "fallback_solves": int(sum(bool(f) for f in fallbacks)),
    }


class CentroidalMpc:
    """The receding-horizon controller (module docstring). Not thread-safe.

    Args:
        reference: the offline plan (:class:`~.mpc_problem.MpcReference`).
        settings: :class:`MpcSettings` or a mapping of them.
        uncertainty: noise model and LQR design (``UncertaintyParams`` or the config section
            ``uncertainty`` as a mapping; defaults if None); its ``backoff_gradient`` is
            replaced by the option's.
        scp: SCP and QP settings (default: the planner's, with the MPC tolerances above and
            ``max_iterations`` of the options).

    Raises:
        ConfigError: an option out of range, a horizon or period not on the plan's knot grid,
            or a stationary weight that cannot be computed for a contact configuration.
    """

    def __init__(
        self,
        reference: MpcReference,
        options: MpcSettings | Mapping[str, Any] | None = None,
        *,
        uncertainty: Any = None,
        scp: ScpSettings | None = None,
    ):
        from ..stochastic import UncertaintyParams

        self.reference = ref = reference
        self.settings = opts = MpcSettings.from_dict(options)
        self.N = _on_grid("mpc.horizon", opts.horizon, ref.dt)
        self.shift = _on_grid("mpc.period", opts.period, ref.dt)
        if isinstance(uncertainty, UncertaintyParams):
            params = uncertainty
        else:
            params = UncertaintyParams.from_dict(dict(uncertainty or {}))
        self.params = dataclasses.replace(params, backoff_gradient=opts.backoff_gradient)
        self.stochastic = opts.mode == "stochastic"
        self.exact = self.stochastic and opts.backoff_gradient == "exact"
        self.lifted = self.exact and self.params.exact_method == "lifted"
        base = scp or ScpSettings(
            defect_tol=MPC_DEFECT_TOL, cost_tol=MPC_COST_TOL, constraint_tol=MPC_CONSTRAINT_TOL
        )
        self.scp_settings = dataclasses.replace(base, max_iterations=opts.max_iterations)
        n_f = ref.n_feet
        self.Q_lqr, self.R_lqr = self.params.lqr_weights(n_f)
        self._terminal_tables()
        window = horizon_window(ref, 0, self.N)
        self._template = CentroidalOCP(
            mass=ref.mass,
            gravity=ref.gravity,
            dt=ref.dt,
            feet=ref.feet,
            active=window.active,
            positions=window.positions,
            orientations=window.orientations,
            mu=ref.mu,
            reach=ref.reach,
            x_init=ref.X[0],
            x_final=window.X_ref[-1],
            X_ref=window.X_ref,
            state_weights=ref.state_weights,
            force_weights=ref.force_weights,
            uncertainty=self.params if self.stochastic else None,
            U_ref=window.U_ref,
            terminal_weight=self._cost_terminal[self._config_ids[window.intervals[-1]]],
        )
        #: the normal-force bound [N] of the QP rows, or None
        self.max_normal_force = None
        if opts.max_normal_force is not None:
            weight = ref.mass * float(np.linalg.norm(ref.gravity))
            self.max_normal_force = opts.max_normal_force * weight
        self._build_layouts()
        self._fallbacks: list[bool] = []
        self._sigma0_fallbacks = 0
        if self.stochastic and opts.sigma0 == "plan" and reference.state_covariance is None:
            raise ConfigError(
                "mpc.sigma0: plan needs the plan's state_covariance (a stochastic plan); this "
                "plan has none"
            )
        self._last: MpcSolution | None = None
        self._duals: np.ndarray | None = None  # the last QP's multipliers (adjoint exact form)
        self._landing: dict[int, tuple[np.ndarray, int]] = {}  # foot -> (offset, lift-off knot)
        self._times: list[float] = []
        self._statuses: list[MpcStatus] = []
        self._soft: list[float] = []

    @classmethod
    def from_plan(
        cls,
        plan: PlanLike,
        robot: RobotModel,
        options: MpcSettings | Mapping[str, Any] | None = None,
        config: PlannerConfig | None = None,
    ) -> CentroidalMpc:
        """The MPC of a plan object for a robot (see :meth:`MpcReference.from_plan`); the
        noise model and LQR weights from the config section ``uncertainty`` of ``config``, else
        of the plan's ``meta["config"]``, else the plan's ``uncertainty`` attribute (the
        controllers' ``FeedbackReference``), else the defaults."""
        ref = MpcReference.from_plan(plan, robot, config)
        if config is not None:
            unc = config.uncertainty
        else:
            meta = getattr(plan, "meta", None) or {}
            raw = meta.get("config") if isinstance(meta, dict) else None
            if isinstance(raw, dict) and "uncertainty" in raw:
                unc = raw["uncertainty"]
            else:
                unc = getattr(plan, "uncertainty", None)
        return cls(ref, options, uncertainty=unc)

    # -- set-up ---------------------------------------------------------------------------
    def _build_layouts(self) -> None:
        """One QP layout (every (knot, foot) force variable: one sparsity pattern) and one QP
        solver kept for all solves; with ``reachability: fallback`` also the softened QP (same
        rows, slack variables added) and its own solver, solved only where the hard one is
        infeasible."""
        opts = self.settings

        def layout(soft: float | None) -> QpLayout:
            return QpLayout(
                self._template,
                lifted=self.lifted,
                all_feet=True,
                soft_reach=soft,
                max_normal_force=self.max_normal_force,
            )

        self._layout = layout(MPC_SOFT_WEIGHT if opts.reachability == "soft" else None)
        self._backend = make_backend(self.scp_settings.qp)
        self._soft_layout: QpLayout | None = None
        self._soft_backend = None
        if opts.reachability == "fallback":
            self._soft_layout = layout(MPC_SOFT_WEIGHT)
            self._soft_backend = make_backend(self.scp_settings.qp)

    def _terminal_tables(self) -> None:
        """Stationary weights per contact configuration, at the plan's representative knots."""
        from ..stochastic import stationary_terminal_weight

        ref = self.reference
        ids, reps = configuration_table(ref.active)
        self._config_ids = ids
        k = np.asarray(reps)
        A, B, _ = dynamics.jacobians(ref.X[k], ref.U[k], ref.positions[k], ref.mass, ref.dt)
        Qc = np.diag(ref.state_weights)
        Rc = np.diag(np.tile(ref.force_weights, ref.n_feet))
        self._cost_terminal, self._lqr_terminal = [], []
        for c in range(len(reps)):
            sl = slice(c, c + 1)
            act = ref.active[k[c]][None]
            try:
                self._cost_terminal.append(stationary_terminal_weight(A[sl], B[sl], act, Qc, Rc))
                if self.params.lqr_terminal == "stationary":
                    W = stationary_terminal_weight(A[sl], B[sl], act, self.Q_lqr, self.R_lqr)
                    self._lqr_terminal.append(W)
                else:
                    self._lqr_terminal.append(None)
            except np.linalg.LinAlgError as exc:
                raise ConfigError(
                    f"mpc: no stationary terminal weight for the contact configuration "
                    f"{ref.active[k[c]].astype(int).tolist()} ({exc})"
                ) from None

    # -- one solve ------------------------------------------------------------------------
    def reset(self) -> None:
        """Forget the previous solution and foothold offsets (the next solve starts cold)."""
        self._last = None
        self._landing = {}

    @property
    def last(self) -> MpcSolution | None:
        return self._last

    def solve(self, t: float, x_hat: np.ndarray, warm_start: bool = True) -> MpcSolution:
        """Solve the horizon starting at time ``t`` [s] (rounded to the plan's knot grid) from
        the measured state ``x_hat`` [9]. ``warm_start=False`` starts from the plan's window
        instead of the shifted previous solution. Never raises for a numerical failure: the
        returned solution's ``status`` and ``stale`` say what happened."""
        t_start = time.perf_counter()
        x_hat = np.asarray(x_hat, dtype=float)
        if x_hat.shape != (9,):
            raise ValueError(f"x_hat must have shape (9,), got {x_hat.shape}")
        if not np.isfinite(t) or t < -GRID_TOL:
            raise ValueError(f"t must be finite and >= 0, got {t}")
        k0 = int(round(t / self.reference.dt))
        window = horizon_window(self.reference, k0, self.N)
        positions = self._footholds(window, x_hat)
        ocp = dataclasses.replace(
            self._template,
            active=window.active,
            positions=positions,
            orientations=window.orientations,
            x_init=x_hat,
            x_final=window.X_ref[-1],
            X_ref=window.X_ref,
            U_ref=window.U_ref,
            terminal_weight=self._cost_terminal[self._config_ids[window.intervals[-1]]],
        )
        previous = self._last if warm_start else None
        shifted = self._warm_start(ocp, window, previous)
        if not np.all(np.isfinite(x_hat)):
            sol = self._stale(ocp, window, shifted, previous, "the measured state is not finite")
        else:
            try:
                sol = self._solve(ocp, window, shifted)
            except NUMERICAL_ERRORS as exc:  # a programming error raises
                sol = self._stale(ocp, window, shifted, previous, f"solve failed: {exc}")
        sol.solve_time_s = time.perf_counter() - t_start
        self._times.append(sol.solve_time_s)
        self._statuses.append(sol.status)
        self._soft.append(sol.soft_violation)
        self._fallbacks.append(sol.fallback)
        self._last = sol
        return sol

    def _shifted_duals(self) -> np.ndarray | None:
        """The previous solve's QP multipliers moved one period along the horizon."""
        if self._duals is None or self._last is None:
            return None
        return self._layout.shift_duals(self._duals, self.shift)

    def _linearizer(
        self, ocp: CentroidalOCP, window: Window, guess: Trajectory
    ) -> tuple[Any, np.ndarray | None]:
        """The SCP's linearizer of this solve and the frozen gains (stochastic mode: at the
        warm start ``guess``, with the horizon's ``Sigma_0``; nominal: None)."""
        from ..stochastic import StochasticLinearizer

        if not self.stochastic:
            return linearize_nominal, None
        K0 = self._gains(ocp, window, guess.X, guess.U)
        S0 = self._initial_covariance(ocp, window, guess, K0)
        linearizer = StochasticLinearizer(
            ocp, self.params, exact=self.exact, gains=K0, lifted=self.lifted, sigma0=S0
        )
        return linearizer, K0

    def _solve(self, ocp: CentroidalOCP, window: Window, shifted: Trajectory) -> MpcSolution:
        # the iterate starts at the measured state: its mismatch with the prediction is a
        # defect of the first interval, which the SCP's merit function sees
        guess = Trajectory(X=np.vstack([ocp.x_init, shifted.X[1:]]), U=shifted.U)
        linearizer, K0 = self._linearizer(ocp, window, guess)
        duals = self._shifted_duals()

        def scp(layout, backend):
            return solve_scp(
                ocp,
                guess,
                self.scp_settings,
                linearizer=linearizer,
                lifted=self.lifted,
                layout=layout.rebind(ocp),
                backend=backend,
                initial_prox=MPC_INITIAL_PROX,
                duals=duals,
            )

        res = scp(self._layout, self._backend)
        fallback = False
        if res.status is ScpStatus.INFEASIBLE and self._soft_layout is not None:
            # no plan keeps the CoM in its boxes from here: the least-excess plan instead
            fallback = True
            res = scp(self._soft_layout, self._soft_backend)
        self._duals = res.duals
        accepted = any(h.accepted for h in res.history)
        if res.status is ScpStatus.CONVERGED:
            status = MpcStatus.CONVERGED
        elif res.status is ScpStatus.MAX_ITERATIONS:
            status = MpcStatus.ITERATION_BUDGET
        else:
            status = MpcStatus.FAILED
        if status is MpcStatus.FAILED or not accepted:
            # no new plan from the measured state: a stale solution, said so
            sol = self._stale(ocp, window, shifted, self._last, res.message, res)
            sol.fallback = fallback
            return sol
        traj = res.trajectory
        excess = soft_excess(ocp, traj.X, res.linearization.eta_r)
        if self.stochastic:
            K = K0
            backoffs = res.stochastic.friction_backoffs
            cov = res.stochastic.state_covariance
        else:
            lin = res.linearization
            K = self._gains(ocp, window, traj.X, traj.U, lin.A, lin.B)
            backoffs = np.zeros((self.N, ocp.n_feet, 5))
            cov = None
        return MpcSolution(
            t=window.k0 * self.reference.dt,
            knot=window.k0,
            dt=self.reference.dt,
            status=status,
            stale=False,
            iterations=res.iterations,
            solve_time_s=0.0,
            message=res.message,
            X=traj.X,
            U=traj.U,
            K=K,
            active=ocp.active,
            positions=ocp.positions,
            friction_backoffs=backoffs,
            covariance=cov,
            scp=res,
            ocp=ocp,
            soft_violation=excess,
            fallback=fallback,
        )

    def _initial_covariance(
        self, ocp: CentroidalOCP, window: Window, guess: Trajectory, K: np.ndarray
    ) -> np.ndarray | None:
        """``Sigma_0`` [9, 9] of the horizon (``sigma0``; None for zero): the plan's at the
        window's start, or the stationary covariance of the first interval's closed loop at
        the warm start ``guess`` with the gains ``K`` (the plan's where it is not stable)."""
        mode = self.settings.sigma0
        if mode == "zero":
            return None
        plan_cov = self.reference.state_covariance
        planned = None if plan_cov is None else plan_cov[min(window.k0, len(plan_cov) - 1)]
        if mode == "plan":
            return planned
        from ..stochastic import stationary_covariance, step_noise

        A, B, C = dynamics.jacobians(
            guess.X[:1], guess.U[:1], ocp.positions[:1], ocp.mass, ocp.dt
        )  # fmt: skip
        W = step_noise(C, self.params.sigma_w, self.params.sigma_theta_stacked(ocp.n_feet))
        try:
            return stationary_covariance(A[0] + B[0] @ K[0], W[0])
        except np.linalg.LinAlgError:
            self._sigma0_fallbacks += 1
            return planned

    def _gains(
        self,
        ocp: CentroidalOCP,
        window: Window,
        X: np.ndarray,
        U: np.ndarray,
        A: np.ndarray | None = None,
        B: np.ndarray | None = None,
    ) -> np.ndarray:
        """The planner's policy gains [N, 3 n_f, 9] along ``(X, U)`` on this window.

        The design of :func:`robust_centroidal.stochastic.policy_gains` (TV-LQR, weights
        ``lqr_q``, ``lqr_r`` of the ``uncertainty`` section, the dynamics (5b) linearized along
        the trajectory, swing rows 0); only the terminal weight is the window's own: a horizon
        ends mid-gait, so ``lqr_terminal: stationary`` takes the Riccati solution of the contact
        configuration at the window's end, linearized on the plan (set up once per
        configuration), not the final stance at rest of a whole plan
        (:func:`~robust_centroidal.stochastic.lqr_terminal_weight`).
        """
        from ..stochastic import policy_gains

        if A is None or B is None:
            A, B, _ = dynamics.jacobians(X[:-1], U, ocp.positions, ocp.mass, ocp.dt)
        Qf = self._lqr_terminal[self._config_ids[window.intervals[-1]]]
        return policy_gains(A, B, ocp.active, self.params, Qf)

    def _warm_start(
        self, ocp: CentroidalOCP, window: Window, previous: MpcSolution | None
    ) -> Trajectory:
        """The previous solution shifted to this window (its tail from the plan's forces), or
        the plan's window if there is none to shift."""
        mask = np.repeat(ocp.active, 3, axis=1)
        s = None if previous is None else window.k0 - previous.knot
        if s is None or s < 0 or s >= self.N or not np.all(np.isfinite(previous.X)):
            X = window.X_ref.copy()
            U = window.U_ref * mask
            return Trajectory(X=X, U=U)
        U = np.vstack([previous.U[s:], window.U_ref[self.N - s :]]) * mask
        X = np.empty((self.N + 1, 9))
        X[: self.N + 1 - s] = previous.X[s:]
        for k in range(self.N - s, self.N):
            X[k + 1] = dynamics.step(
                X[k][None], U[k][None], ocp.positions[k][None], ocp.mass, ocp.dt, ocp.gravity
            )[0]
        return Trajectory(X=X, U=U)

    def _stale(
        self,
        ocp: CentroidalOCP,
        window: Window,
        guess: Trajectory,
        previous: MpcSolution | None,
        message: str,
        res: ScpResult | None = None,
    ) -> MpcSolution:
        """The warm start (previous solution shifted, or the plan's window), flagged stale."""
        n_f = ocp.n_feet
        K = np.zeros((self.N, 3 * n_f, 9))
        backoffs = np.zeros((self.N, n_f, 5))
        s = None if previous is None else window.k0 - previous.knot
        if previous is not None and s is not None and 0 <= s < self.N:
            K[: self.N - s] = previous.K[s:]
            K[self.N - s :] = previous.K[-1]
            backoffs[: self.N - s] = previous.friction_backoffs[s:]
            backoffs[self.N - s :] = previous.friction_backoffs[-1]
        K *= np.repeat(ocp.active, 3, axis=1)[:, :, None]
        return MpcSolution(
            t=window.k0 * self.reference.dt,
            knot=window.k0,
            dt=self.reference.dt,
            status=MpcStatus.FAILED,
            stale=True,
            iterations=0 if res is None else res.iterations,
            solve_time_s=0.0,
            message=f"stale (previous solution shifted): {message}",
            X=guess.X,
            U=guess.U,
            K=K,
            active=ocp.active,
            positions=ocp.positions,
            friction_backoffs=backoffs,
            covariance=None,
            scp=res,
            ocp=ocp,
        )

    # -- footholds --------------------------------------------------------------------------
    def _footholds(self, window: Window, x_hat: np.ndarray) -> np.ndarray:
        """The window's contact positions; with ``footholds: adapt`` the next touch-down of
        every foot in swing moved by the capture-point rule, and feet that landed on a moved
        foothold kept there until they lift off."""
        positions = window.positions
        if self.settings.footholds != "adapt":
            return positions
        ref, k0 = self.reference, window.k0
        m, g = ref.mass, float(ref.gravity[2])
        for i in range(ref.n_feet):
            if not window.active[0, i]:
                v, v_ref = x_hat[3:6] / m, window.X_ref[0, 3:6] / m
                height = float(x_hat[2] - window.positions[0, i, 2])
                off = capture_point_offset(
                    v,
                    v_ref,
                    height,
                    g,
                    self.settings.foothold_gain,
                    self.settings.foothold_limit,
                    com_error=x_hat[:2] - window.X_ref[0, :2],
                )
                positions, end = shift_next_touchdown(positions, window.active, i, off)
                self._landing[i] = (off, k0 + end)
            elif i in self._landing:
                off, lift = self._landing[i]
                if lift <= k0:
                    del self._landing[i]
                    continue
                positions = positions.copy()
                positions[: lift - k0, i, :2] += off
        return positions

    # -- statistics -------------------------------------------------------------------------
    def statistics(self) -> dict[str, Any]:
        """Solve-time statistics of every solve so far (:func:`solve_time_statistics`), and
        ``sigma0_fallbacks`` (``sigma0: stationary`` solves that took the plan's covariance)."""
        stats = solve_time_statistics(
            self._times,
            self._statuses,
            self.settings.period,
            self.settings.mode,
            self._soft,
            self._fallbacks,
        )
        stats["sigma0_fallbacks"] = self._sigma0_fallbacks
        return stats


def soft_excess(ocp: CentroidalOCP, X: np.ndarray, eta_r: np.ndarray) -> float:
    """Total excess [m] of the CoMs ``X[:N, :3]`` over the backed-off reachability boxes (5e,
    12a; back-offs ``eta_r`` [N, 3]) of the feet in contact: per knot and axis the largest
    over its feet (:func:`~robust_centroidal.centroidal.problem.reach_excess`), summed: the
    slack of the softened QP rows (shared by the feet of a knot) at their solution."""
    k = np.nonzero(ocp.active)[0]
    per_knot = np.zeros((ocp.n_knots, 3))
    np.maximum.at(per_knot, k, reach_excess(ocp, X, eta_r))
    return float(per_knot.sum())


def _on_grid(name: str, value: float, dt: float) -> int:
    """``value / dt`` as an integer >= 1, else a ConfigError naming the field."""
    n = value / dt
    if abs(n - round(n)) > GRID_TOL * max(n, 1.0) or round(n) < 1:
        raise ConfigError(f"{name} must be a multiple of the plan's dt = {dt:g} s, got {value}")
    return int(round(n))
