"""Controller ``mpc``: the receding-horizon centroidal MPC in the loop, tracked by ``wbc``.

Every ``period`` (default 20 ms, i.e. 20 steps at 1 kHz) the controller measures the centroidal
state ``x_hat = (c, l, kappa)`` (Pinocchio's centroidal momentum,
:func:`robust_centroidal.robot.kinematics.centroidal_states`) and solves the MPC of
:class:`~robust_centroidal.control.mpc.CentroidalMpc` from it at time ``t = step * sim_dt``.
Between solves the whole-body QP of :mod:`.wbc` tracks the latest solution's policy

    u(t) = v_k + K_k (x_hat - s(t))          (k the solution's interval at t; §3.2, eq. 11b)

instead of the offline plan's (:meth:`~.wbc.WbcController.track_policy`); with
``footholds: adapt`` the swing feet aim at the solution's adapted touch-downs (the offset of
its contact positions from the plan's), otherwise the wbc's own step adaptation applies. The
contact schedule is the plan's (the MPC's window is the plan's schedule shifted in time).

Time stops while the MPC solves: the simulation waits for the solution, so a trial does not
depend on the machine's speed (solve wall times are only recorded). A solve that fails or
returns a stale solution is counted in the statistics and the previous solution (or, before
the first one, the plan's policy) is tracked; nothing is raised during a trial.

Trial metrics: the wbc's (``demand_violation_rate``, ``qp_failures``) and ``mpc``, the
solve-time statistics ``{mode, solves, median_ms, p95_ms, max_ms, missed_period,
not_converged}`` of :meth:`CentroidalMpc.statistics` with ``stale`` (solves that tracked the
previous solution shifted) and ``errors`` (solves from a measured state that is not finite)
added.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import ConfigError, PlanFileError
from ..robot.model import RobotModel
from ..validation import Number
from .mpc import CentroidalMpc, MpcSettings, MpcSolution
from .reference import FeedbackReference, steps_per_knot
from .wbc import PolicyAt, WbcController, WbcSettings

#: The options key of the tracking QP's settings (:class:`WbcSettings`).
WBC_KEY = "wbc"


@dataclass(frozen=True)
class Mpc:
    """Controller ``mpc`` (module docstring): MPC settings, the tracking QP's settings and the
    scenario's joint gains ``kp``, ``kd`` of eq. (19) (for the wbc's joint impedance)."""

    settings: MpcSettings = field(default_factory=MpcSettings)
    wbc: WbcSettings = field(default_factory=WbcSettings)
    kp: float = 0.0
    kd: float = 0.0
    name: str = "mpc"

    def __post_init__(self) -> None:
        Number(0.0)("controller.kp", self.kp)
        Number(0.0)("controller.kd", self.kd)

    @classmethod
    def from_options(
        cls, options: Mapping[str, Any] | None, *, kp: float = 0.0, kd: float = 0.0
    ) -> Mpc:
        """``options``: :class:`MpcSettings` fields and optionally ``wbc:`` (a mapping of
        :class:`WbcSettings`). Raises ConfigError naming a bad field."""
        opts = dict(options or {})
        wbc = opts.pop(WBC_KEY, None)
        if wbc is not None and not isinstance(wbc, Mapping):
            raise ConfigError(f"mpc.{WBC_KEY} must be a mapping of wbc settings, got {wbc!r}")
        return cls(
            settings=MpcSettings.from_dict(opts),
            wbc=WbcSettings.from_dict(dict(wbc or {})),
            kp=kp,
            kd=kd,
        )

    def setup(
        self, reference: FeedbackReference, robot: RobotModel, sim_dt: float, n_steps: int
    ) -> MpcController:
        return MpcController(self, reference, robot, sim_dt, n_steps)

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            **self.settings.to_dict(),
            WBC_KEY: self.wbc.to_dict(),
            "kp": self.kp,
            "kd": self.kd,
        }


class _PlanView:
    """The attributes :meth:`CentroidalMpc.from_plan` reads, from a :class:`FeedbackReference`."""

    def __init__(self, ref: FeedbackReference) -> None:
        self.X, self.forces, self.dt, self.mu = ref.X, ref.forces, ref.dt, ref.mu
        self.contact_active, self.contact_positions = ref.contact_active, ref.contact_positions
        self.mass = ref.mass if np.isfinite(ref.mass) else None
        self.gravity = getattr(ref, "gravity", None)
        self.feet = ref.feet or None
        self.uncertainty = ref.uncertainty
        self.state_covariance = ref.state_covariance
        self.meta = {"config": dict(ref.config)} if ref.config else {}


class MpcController:
    """One trial of controller ``mpc`` (module docstring). ``solutions`` keeps every solve's
    ``(step, MpcSolution)`` of the trial (for checks and diagnostics)."""

    def __init__(
        self,
        spec: Mpc,
        reference: FeedbackReference,
        robot: RobotModel,
        sim_dt: float,
        n_steps: int,
    ) -> None:
        from ..robot.kinematics import centroidal_states

        reference.require_contacts()
        self._centroidal = centroidal_states
        self.model = robot.model
        impedance = (spec.wbc.joint_impedance * spec.kp, spec.wbc.joint_impedance * spec.kd)
        self.wbc = WbcController(reference, robot, sim_dt, n_steps, spec.wbc, impedance)
        self.mpc = CentroidalMpc.from_plan(_PlanView(reference), robot, spec.settings)
        self.sim_dt = float(sim_dt)
        try:
            self.every = steps_per_knot(spec.settings.period, sim_dt)
        except PlanFileError:
            raise ConfigError(
                f"mpc.period must be a multiple of the simulator dt {sim_dt:g} s, got "
                f"{spec.settings.period}"
            ) from None
        self.adapt = spec.settings.footholds == "adapt"
        self.plan_positions = np.asarray(reference.contact_positions, dtype=float)
        self.n_f = reference.n_feet
        self.solution: MpcSolution | None = None
        self.solutions: list[tuple[int, MpcSolution]] = []
        self.errors = 0
        self.stale = 0
        self._next = 0

    # ---------------------------------------------------------------- protocol

    def torques(
        self, step: int, q: np.ndarray, v: np.ndarray, contacts: np.ndarray | None = None
    ) -> np.ndarray:
        if step >= self._next:
            self._solve(step, q, v)
            self._next = (step // self.every + 1) * self.every
        return self.wbc.torques(step, q, v, contacts)

    def step_log(self) -> dict[str, np.ndarray]:
        return self.wbc.step_log()

    def trial_metrics(self) -> dict[str, Any]:
        stats = self.mpc.statistics()
        stats["stale"] = self.stale
        stats["errors"] = self.errors
        return {**self.wbc.trial_metrics(), "mpc": stats}

    def meta(self) -> dict[str, Any]:
        return self.wbc.meta()

    # ---------------------------------------------------------------- solves

    def _solve(self, step: int, q: np.ndarray, v: np.ndarray) -> None:
        """Solve from the measured state at ``step``. A numerical failure never raises: the
        solver returns a stale solution, counted (``errors`` counts those from a measured
        state that is not finite); a programming error raises."""
        x_hat = self._centroidal(self.model, q, v)[0]
        if not np.all(np.isfinite(x_hat)):
            self.errors += 1
        sol = self.mpc.solve(step * self.sim_dt, x_hat)
        self.solutions.append((step, sol))
        if sol.stale:
            self.stale += 1
        self.solution = sol
        self.wbc.track_policy(self._policy)

    def _policy(self, step: int) -> PolicyAt:
        """The latest solution's ``(s, v, K, foot_shift, backoffs)`` at ``step`` (for the
        wbc; ``backoffs``: the solution's friction back-offs of the interval, the pyramid of
        a tracking QP with ``cone: backed_off``)."""
        sol = self.solution
        assert sol is not None
        t = step * self.sim_dt
        s, u, K = sol.policy(t)
        k = sol.interval(t)
        shift = None
        if self.adapt:
            plan_k = min(sol.knot + k, self.plan_positions.shape[0] - 1)
            shift = sol.positions[k, :, :2] - self.plan_positions[plan_k, :, :2]
        return s, u, K, shift, sol.friction_backoffs[k]
