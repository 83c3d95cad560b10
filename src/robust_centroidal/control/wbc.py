"""Controller ``wbc``: a whole-body inverse-dynamics QP that executes the plan's feedback policy.

At every control step, with the measured state ``(q, v)`` and the stance feet ``C``, the dense QP
in ``x = (a, f)`` (accelerations [nv], free-flyer included, and the world-frame forces [3 |C|] of
the stance feet; the torques are eliminated through the actuated rows)

    min  sum of weighted squared task errors (below) + reg ||x||^2
    s.t. M_u a + h_u = J_u' f                    (the 6 unactuated rows of M a + h = S'tau + J'f)
         J_C a + dJ_C v = -k_c J_C v              (stance feet do not accelerate; Baumgarte k_c;
                                                  rank-deficient J_C: its row basis, least squares)
         G f_i <= (0, 0, 0, 0, -f_min)            (the friction pyramid, f_z >= f_min; ``cone``)
         -tau_max <= M_a a + h_a - J_a' f <= tau_max    (torque limits, actuated rows)

gives the joint torques ``tau = M_a a + h_a - J_a' f`` (``_u``/``_a``: the unactuated/actuated
rows). Model terms from Pinocchio (``computeAllTerms``: M, h, the centroidal momentum; frame
Jacobians and ``dJ v`` of the feet in LOCAL_WORLD_ALIGNED). The tasks and constraints are
objects (:mod:`.wbc_qp`; :func:`default_tasks`, :func:`default_constraints`); the QP is solved
by a dense backend of :mod:`robust_centroidal.qp` (``qp_solver``: DAQP warm-started with the
previous active set, by default; PIQP's dense solver), one workspace per contact pattern, set
up once and updated at every step. The solver must be deterministic run to run ("same seed,
same trial"); the choice and its measurements: docs/decisions/closed_loop_speed.md.

Tasks (weights and gains in :class:`WbcSettings`):

* forces: ``f -> f_des = v_k + K_k (x_hat - s_k)`` (paper §3.2), ``x_hat = (c, l, kappa)`` the
  measured centroidal state, ``s_k`` interpolated between knots, ``v_k`` and ``K_k`` held;
* momentum rate: the net wrench of ``f`` about the CoM toward that of ``f_des`` (by the
  unactuated rows, the centroidal momentum rate), horizontal, vertical and angular weights;
* swing feet: ``J a + dJ v -> a_ref + kp (p_ref - p) + kd (v_ref - J v)`` on the plan's swing
  trajectories (forward kinematics of the plan's ``q``, monotone cubic between knots), shifted
  by the measured capture-point error as the swing proceeds (step adaptation);
* base orientation: ``omega_dot -> alpha_ref + kp log3(R_ref R') + kd (omega_ref - omega)``;
* posture: joint accelerations toward a PD on the plan's joint trajectory (low weight).

The pyramid (``cone``): ``plan``, the plan's mu (times ``friction_scale``); ``margin``, that
pyramid with every lateral face tightened by ``cone_margin`` (a fraction of f_z, i.e. a smaller
mu, or a fixed force in N); ``backed_off``, the stochastic plan's backed-off pyramid at the
current time, ``G f <= -eta_k`` (12b; ``friction_backoffs`` held over each interval like the
gains, :class:`~.wbc_qp.BackedOffPyramid`), or the tracked MPC solution's. On the commanded
force ``f``, so the feedback ``K (x - s)`` is held to the robust set too, not only ``v``.

A foot the plan puts in stance joins the stance set when its contact sensor reports contact
(``contact_sensing``; e.g. an early touch-down on a debris box above the planned contact point)
or when it is within ``contact_height`` of its planned contact point (without sensors); a late
touch-down keeps its swing task until then. The QP's torques get
a low-gain joint impedance on the plan's joint trajectory added (``joint_impedance``).

Per step the controller records ``demanded_forces`` (``f_des`` of every foot, 0 out of the
plan's stance), ``commanded_forces`` (the QP's forces, 0 out of the stance set), ``stance`` (the
plan's), ``contact`` (the QP's stance set), ``qp_status`` (:data:`QP_SOLVED`, or
:data:`QP_FAILED`: no solution, the previous torques are applied; :data:`QP_RELAXED`: solved
without the torque limits, ``relax_torque_limits``), ``qp_iterations`` and
``slipping`` (the stance feet whose material contact point slides faster than ``slip_speed``:
the foot frame's velocity plus ``omega x (-r e_z)``, ``r`` the foot radius, tangential part;
the definition of the slip metrics, :mod:`robust_centroidal.metrics`, on the measured state).
Trial metrics: :func:`demand_violation_rate`, :func:`qp_failures` and ``slipping_rate`` (the
share of the QP's stance foot-steps that slipped).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from scipy.linalg.blas import dsyrk
from scipy.linalg.lapack import dpotrf

from ..errors import ConfigError, PlanFileError
from ..qp import DENSE_BACKENDS, QpSettings, QpStatus
from ..robot.kinematics import normalized, quat_to_matrix
from ..robot.model import RobotModel
from ..validation import Choice, Integer, Number, OrNone, Section, setting
from .reference import FeedbackReference, hold_intervals, interval_index, lerp_knots, steps_per_knot
from .wbc_qp import (
    BackedOffPyramid,
    BaseOrientationTask,
    Constraint,
    FloatingBaseDynamics,
    ForceTask,
    FrictionPyramid,
    MomentumRateTask,
    PostureTask,
    QpWorkspace,
    StanceContact,
    StepTerms,
    SwingFootTask,
    Task,
    TorqueLimits,
)

#: ``qp_status`` values of the step log: solved, failed (the previous torques were applied).
QP_SOLVED, QP_FAILED = 0, 1
#: the QP failed with the torque limits and was solved without them (``relax_torque_limits``)
QP_RELAXED = 2
#: What a tracked policy gives at one step (see :meth:`WbcController.track_policy`).
PolicyAt = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None, np.ndarray | None]
#: The QP's friction pyramid (``WbcSettings.cone``) and the units of a ``margin``.
CONES = ("plan", "backed_off", "margin")
CONE_MARGIN_UNITS = ("fz", "N")


_NONNEG = Number(0.0)


@dataclass(frozen=True)
class WbcSettings(Section):
    """Weights and gains of the whole-body QP (config section ``controller`` of ``wbc``).

    Attributes:
        force_weight: weight of ``||f - f_des||^2`` [1/N^2].
        momentum_linear_weight: weight of the horizontal net force error (linear momentum rate)
            [1/N^2].
        momentum_vertical_weight: weight of the vertical net force error [1/N^2]: high, so that
            the QP does not buy horizontal force (a wider pyramid) with vertical force when the
            policy's demand is outside the pyramid.
        momentum_angular_weight: weight of the net torque error about the CoM [1/(N m)^2].
        swing_weight: weight of the swing-foot acceleration error [s^4/m^2].
        swing_kp, swing_kd: task-space PD of the swing feet [1/s^2], [1/s].
        base_weight: weight of the base angular acceleration error [s^4/rad^2].
        base_kp, base_kd: base orientation PD [1/s^2], [1/s].
        posture_weight: weight of the joint acceleration error (low) [s^4/rad^2].
        posture_kp, posture_kd: joint posture PD [1/s^2], [1/s].
        step_adaptation: gain of the swing-foot shift by the measured capture-point error
            ``(c - c_ref) + sqrt(z_ref / g) (cdot - cdot_ref)`` (horizontal; 0: land on the
            planned footholds).
        joint_impedance: a joint impedance is added to the QP's torques, the PD of eq. (19)
            on the plan's joint trajectory (without its feed-forward) with this fraction of the
            scenario's gains ``kp``, ``kd`` (:class:`Wbc`): it keeps the legs near the plan's
            posture relative to the body when a push exceeds what the friction pyramid lets
            the QP reject (the stance feet then slide instead of the legs stretching to
            singularity); 0 disables it.
        regularization: weight of ``||x||^2`` (strict convexity).
        contact_damping: Baumgarte velocity gain of the stance feet, ``k_c`` [1/s].
        contact_rank_tol: relative tolerance of the rank of the stacked stance-foot Jacobian
            ``J_C`` [3 |C|, nv]: where it has singular values below ``contact_rank_tol`` times
            its largest, the stance-foot rows are those of a row basis ``U_r' J_C`` (the left
            singular vectors of the others) with the right-hand side projected on it, i.e.
            the least-squares part of the contact condition (two-joint legs: four 3-D contacts
            have rank 11 at most, 10 on level ground, and the measured state's drift is not in
            the range of ``J_C``); full row rank: the rows ``J_C`` as they are.
        contact_height: a foot the plan puts in stance joins the QP's stance set once its
            frame is this close above its planned contact point [m] (and stays until its
            next swing); until then it keeps its swing task (late touch-down).
        contact_sensing: a foot the plan puts in stance also joins the stance set when its
            contact sensor (the ``contacts`` of :meth:`WbcController.torques`) reports
            contact, wherever it is (a foot on a box higher than the planned contact point).
        min_normal_force: smallest normal force of a stance foot [N].
        friction_scale: the QP's pyramid has ``friction_scale * mu`` (1: the plan's pyramid,
            whose edges reach sqrt(2) mu; 1/sqrt(2): the inscribed pyramid, inside the
            isotropic friction cone of mu).
        cone: the QP's pyramid (module docstring): ``plan``, ``margin`` or ``backed_off``
            (a stochastic plan's back-offs, or the tracked MPC solution's).
        cone_margin: the tightening of every lateral face with ``cone: margin``, in the unit
            ``cone_margin_unit``: ``fz``, a fraction of the normal force (the pyramid of
            ``friction_scale * mu - cone_margin``), or ``N``. The default was tuned on held-out
            seeds (docs/decisions/closed_loop_robustness.md).
        slip_speed: a stance foot whose material contact point slides faster than this counts
            as slipping in the step log [m/s] (the scenario's ``slip_speed`` by default).
        relax_torque_limits: when the QP has no solution with the torque limits, solve it again
            without them (step status :data:`QP_RELAXED`); the simulator's motors clip the
            torques at their limits. Off: the previous torques are applied (:data:`QP_FAILED`).
            Measured on ANYmal: docs/decisions/relaxed_torque_limits.md.
        torque_limit: joint torque bound [Nm]; None: the robot model's ``torque_limits``
            (its URDF ``effort``; Solo12's says 1000 Nm, i.e. no effective bound).
        eps_abs: absolute tolerance of the QP (the unactuated rows hold to about this).
        max_iter: iteration limit of the QP solver.
        qp_solver: the dense QP solver (:data:`~robust_centroidal.qp.DENSE_BACKENDS`):
            ``daqp`` (dual active set warm-started with the previous step's active set of the
            same stance set; deterministic, see docs/decisions/closed_loop_speed.md) or
            ``piqp`` (interior point, the reference).
    """

    section = "controller"

    force_weight: float = setting(1.0, _NONNEG)
    momentum_linear_weight: float = setting(10.0, _NONNEG)
    momentum_vertical_weight: float = setting(1000.0, _NONNEG)
    momentum_angular_weight: float = setting(10.0, _NONNEG)
    swing_weight: float = setting(10.0, _NONNEG)
    swing_kp: float = setting(900.0, _NONNEG)
    swing_kd: float = setting(60.0, _NONNEG)
    base_weight: float = setting(10.0, _NONNEG)
    base_kp: float = setting(400.0, _NONNEG)
    base_kd: float = setting(40.0, _NONNEG)
    posture_weight: float = setting(1e-2, _NONNEG)
    posture_kp: float = setting(100.0, _NONNEG)
    posture_kd: float = setting(20.0, _NONNEG)
    step_adaptation: float = setting(1.0, Number(0.0, 5.0))
    joint_impedance: float = setting(0.25, Number(0.0, 1.0))
    regularization: float = setting(1e-6, Number(0.0, lo_open=True))
    contact_damping: float = setting(10.0, _NONNEG)
    contact_rank_tol: float = setting(1e-2, Number(0.0, 1.0))
    contact_height: float = setting(0.005, _NONNEG)
    contact_sensing: bool = setting(True, Choice((True, False)))
    min_normal_force: float = setting(0.5, _NONNEG)
    friction_scale: float = setting(1.0, Number(0.0, 1.0, lo_open=True))
    cone: str = setting("plan", Choice(CONES))
    cone_margin: float = setting(0.15, Number(0.0, 100.0))
    cone_margin_unit: str = setting("fz", Choice(CONE_MARGIN_UNITS))
    slip_speed: float = setting(0.02, Number(0.0, 10.0, lo_open=True, unit="m/s"))
    torque_limit: float | None = setting(None, OrNone(Number(0.0, lo_open=True)))
    relax_torque_limits: bool = setting(False, Choice((True, False)))
    eps_abs: float = setting(1e-9, Number(0.0, 1.0, lo_open=True))
    max_iter: int = setting(1000, Integer(1))
    qp_solver: str = setting("daqp", Choice(tuple(sorted(DENSE_BACKENDS))))

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class Wbc:
    """Controller ``wbc`` (see the module docstring): its settings and the scenario's joint
    gains ``kp`` [Nm/rad], ``kd`` [Nm s/rad] of eq. (19), of which the joint impedance takes
    the fraction ``settings.joint_impedance`` (0 gains: no impedance)."""

    settings: WbcSettings = field(default_factory=WbcSettings)
    kp: float = 0.0
    kd: float = 0.0
    name: str = "wbc"

    def __post_init__(self) -> None:
        Number(0.0)("controller.kp", self.kp)
        Number(0.0)("controller.kd", self.kd)

    def setup(
        self, reference: FeedbackReference, robot: RobotModel, sim_dt: float, n_steps: int
    ) -> WbcController:
        """The controller of one trial; PlanFileError: ``cone: backed_off`` on a plan
        without friction back-offs (a nominal plan)."""
        if self.settings.cone == "backed_off" and reference.friction_backoffs is None:
            raise PlanFileError(
                "wbc.cone: backed_off needs the plan's friction_backoffs (a stochastic plan); "
                "this plan has none"
            )
        impedance = (
            self.settings.joint_impedance * self.kp,
            self.settings.joint_impedance * self.kd,
        )
        return WbcController(reference, robot, sim_dt, n_steps, self.settings, impedance)

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "kp": self.kp, "kd": self.kd, **self.settings.to_dict()}


# --------------------------------------------------------------------------------------------
# trial metrics (pure functions of the step log)
# --------------------------------------------------------------------------------------------


def demand_violation_rate(
    demanded: np.ndarray, stance: np.ndarray, mu: float, tol: float = 0.0
) -> float:
    """Fraction of stance foot-steps whose demanded force leaves the friction pyramid.

    The empirical violation rate of the plan's chance constraint in the closed loop, to compare
    with its ``friction_risk``. A foot-step violates when any face ``g . f > tol`` of the plan's
    pyramid (world frame, flat ground; ``f_z >= 0`` is a face) is exceeded.

    Args:
        demanded: [S, n_f, 3] policy forces ``v + K (x_hat - s)``; stance: [S, n_f] bool.
        mu: the plan's friction coefficient. Returns NaN when there is no stance foot-step.
    """
    from ..centroidal.problem import friction_faces

    stance = np.asarray(stance, dtype=bool)
    n = int(stance.sum())
    if n == 0:
        return float("nan")
    lhs = np.asarray(demanded, dtype=float)[stance] @ friction_faces(mu).T  # [n, 5]
    return float(np.count_nonzero(np.any(lhs > tol, axis=-1)) / n)


def full_row_rank(J: np.ndarray, tol: float) -> bool:
    """Whether ``J`` [m, n], m <= n, certainly has all its singular values above ``tol`` times
    its largest, by one Cholesky factorization instead of an SVD: ``J J' - tol^2 ||J||_F^2 I``
    positive definite means ``sigma_min^2 > tol^2 ||J||_F^2 >= tol^2 sigma_max^2``. False
    where that does not hold, i.e. also for some full-rank ``J`` with ``sigma_min`` within a
    factor ``||J||_F / sigma_max <= sqrt(m)`` of the bound: there the caller takes the SVD."""
    eye = _EYES.get(J.shape[0])
    if eye is None:
        eye = _EYES[J.shape[0]] = np.eye(J.shape[0], order="F")
    # the upper triangle of J J' - tol^2 ||J||_F^2 I (BLAS syrk), factored in place
    G = dsyrk(1.0, J.T, beta=-(tol * tol) * float(np.vdot(J, J)), c=eye, trans=1)
    return dpotrf(G, lower=0, clean=0, overwrite_a=1)[1] == 0


_EYES: dict[int, np.ndarray] = {}  # identities of full_row_rank by size (BLAS's column order)


def qp_failures(qp_status: np.ndarray) -> int:
    """Number of control steps whose QP gave no solution (status :data:`QP_FAILED`)."""
    return int(np.count_nonzero(np.asarray(qp_status) == QP_FAILED))


# --------------------------------------------------------------------------------------------
# references at the controller rate
# --------------------------------------------------------------------------------------------


def _foot_tracks(P: np.ndarray, ratio: int, dt: float, extra: int) -> tuple[np.ndarray, ...]:
    """Position, velocity, acceleration [S, n_f, 3] through the knot positions P [N+1, n_f, 3].

    A monotone piecewise-cubic (PCHIP) interpolant: C1, no overshoot (a landing foot does not
    dip below the ground); after the plan's end the last position at rest.
    """
    from scipy.interpolate import PchipInterpolator

    n = P.shape[0] - 1
    spline = PchipInterpolator(np.arange(n + 1) * dt, P, axis=0)
    t = np.arange(n * ratio) * (dt / ratio)
    tail = (extra,) + P.shape[1:]
    pos = np.concatenate([spline(t), np.broadcast_to(P[-1], tail)])
    vel = np.concatenate([spline(t, 1), np.zeros(tail)])
    acc = np.concatenate([spline(t, 2), np.zeros(tail)])
    return pos, vel, acc


@dataclass(frozen=True, eq=False)
class _Tracks:
    """Task references at every control step (rows [S, ...])."""

    interval: np.ndarray  # [S] int
    state: np.ndarray  # [S, 9] s(t)
    forces: np.ndarray  # [S, 3 n_f] v(t)
    stance: np.ndarray  # [S, n_f] bool
    foot_pos: np.ndarray  # [S, n_f, 3]
    foot_vel: np.ndarray
    foot_acc: np.ndarray
    base_rot: np.ndarray  # [S, 3, 3]
    base_omega: np.ndarray  # [S, 3] world
    base_alpha: np.ndarray  # [S, 3] world
    joint_q: np.ndarray  # [S, nj]
    joint_v: np.ndarray
    joint_a: np.ndarray
    swing_phase: np.ndarray  # [S, n_f] in (0, 1] during a swing, 0 in stance
    ground: np.ndarray  # [S, n_f] height of the planned contact point (of the current interval)


def _tracks(ref: FeedbackReference, robot: RobotModel, sim_dt: float, n_steps: int) -> _Tracks:
    import pinocchio as pin

    ratio = steps_per_knot(ref.dt, sim_dt)
    N, n_f = ref.n_intervals, ref.n_feet
    extra = max(n_steps - N * ratio, 0)  # a shorter trial uses the first n_steps rows
    model = robot.model
    data = model.createData()
    fids = [model.getFrameId(f) for f in ref.feet]
    P = np.empty((N + 1, n_f, 3))
    omega = np.empty((N + 1, 3))
    for k in range(N + 1):
        pin.forwardKinematics(model, data, ref.q[k])
        for i, fid in enumerate(fids):
            P[k, i] = pin.updateFramePlacement(model, data, fid).translation
        omega[k] = data.oMi[1].rotation @ ref.v[k, 3:6]
    foot_pos, foot_vel, foot_acc = _foot_tracks(P, ratio, ref.dt, extra)
    quat = ref.q[:, 3:7].copy()
    flip = np.einsum("ki,ki->k", quat[1:], quat[:-1]) < 0  # shortest path between knots
    for k in np.flatnonzero(flip):
        quat[k + 1 :] *= -1.0
    dv = np.diff(ref.v[:, 6:], axis=0) / ref.dt
    tracks = _Tracks(
        interval=interval_index(N, ratio, N * ratio + extra),
        state=lerp_knots(ref.X, ratio, extra),
        forces=hold_intervals(ref.forces.reshape(N, 3 * n_f), ratio, extra),
        stance=hold_intervals(ref.contact_active, ratio, extra).astype(bool),
        foot_pos=foot_pos,
        foot_vel=foot_vel,
        foot_acc=foot_acc,
        base_rot=quat_to_matrix(normalized(lerp_knots(quat, ratio, extra))),
        base_omega=lerp_knots(omega, ratio, extra),
        base_alpha=hold_intervals(np.diff(omega, axis=0) / ref.dt, ratio, extra),
        joint_q=lerp_knots(ref.q[:, 7:], ratio, extra),
        joint_v=lerp_knots(ref.v[:, 6:], ratio, extra),
        joint_a=np.vstack([hold_intervals(dv, ratio, 0), np.zeros((extra, dv.shape[1]))]),
        swing_phase=_swing_phase(hold_intervals(ref.contact_active, ratio, extra).astype(bool)),
        ground=hold_intervals(ref.contact_positions[..., 2], ratio, extra),
    )
    rows = {f.name: getattr(tracks, f.name)[:n_steps] for f in dataclasses.fields(_Tracks)}
    return _Tracks(**rows)


def _swing_phase(stance: np.ndarray) -> np.ndarray:
    """Progress (s - start + 1) / length [S, n_f] of every step through its swing; 0 in stance."""
    out = np.zeros(stance.shape)
    for i in range(stance.shape[1]):
        swing = np.concatenate([[False], ~stance[:, i], [False]])
        edges = np.flatnonzero(np.diff(swing.astype(np.int8)))
        for a, b in zip(edges[::2], edges[1::2], strict=True):
            out[a:b, i] = np.arange(1, b - a + 1) / (b - a)
    return out


@dataclass(eq=False)
class QpSnapshot:
    """The QP of one step and its solution: ``min 1/2 x'Hx + g'x`` s.t. ``A x = b``,
    ``l <= C x <= u``; duals ``y`` [n_eq], ``z`` [n_in] with ``H x + g + A'y + C'z = 0``
    (``z > 0`` at an active upper bound). ``stance`` are the feet of ``f`` in order; ``tau_qp``
    the QP's torques (before the joint impedance); ``status`` a ``qp_status``."""

    H: np.ndarray
    g: np.ndarray
    A: np.ndarray
    b: np.ndarray
    C: np.ndarray
    l: np.ndarray
    u: np.ndarray
    x: np.ndarray
    y: np.ndarray
    z: np.ndarray
    status: int
    stance: tuple[int, ...]
    tau_qp: np.ndarray


def default_tasks(tracks: _Tracks, s: WbcSettings, mass: float, g: float) -> list[Task]:
    """The tasks of the module docstring with the weights and gains of ``s``."""
    return [
        BaseOrientationTask(tracks, s.base_weight, s.base_kp, s.base_kd),
        PostureTask(tracks, s.posture_weight, s.posture_kp, s.posture_kd),
        SwingFootTask(tracks, s.swing_weight, s.swing_kp, s.swing_kd, s.step_adaptation, mass, g),
        ForceTask(s.force_weight),
        MomentumRateTask(
            s.momentum_linear_weight, s.momentum_vertical_weight, s.momentum_angular_weight
        ),
    ]


def cone_mu(mu: float, s: WbcSettings) -> float:
    """The friction coefficient of the QP's pyramid: ``friction_scale * mu``, less
    ``cone_margin`` for a margin in units of f_z. ConfigError if it is not positive."""
    out = s.friction_scale * mu
    if s.cone == "margin" and s.cone_margin_unit == "fz":
        out -= s.cone_margin
    if not out > 0.0:
        raise ConfigError(
            f"wbc.cone_margin must be < friction_scale * mu = {s.friction_scale * mu:g} (a "
            f"fraction of f_z), got {s.cone_margin}"
        )
    return out


def _backed_off(s: WbcSettings) -> bool:
    """Whether the QP's pyramid takes per-step back-offs (``BackedOffPyramid``)."""
    return s.cone == "backed_off" or (s.cone == "margin" and s.cone_margin_unit == "N")


def default_constraints(mu: float, s: WbcSettings, tau_max: np.ndarray | None) -> list[Constraint]:
    """The constraints of the module docstring: unactuated dynamics, stance contacts, the
    pyramid of ``cone`` (:func:`cone_mu`) with ``f_z >= min_normal_force``, torque limits (if
    any)."""
    kind = BackedOffPyramid if _backed_off(s) else FrictionPyramid
    out: list[Constraint] = [
        FloatingBaseDynamics(),
        StanceContact(),
        kind(cone_mu(mu, s), s.min_normal_force),
    ]
    if tau_max is not None:
        out.append(TorqueLimits(tau_max))
    return out


class WbcController:
    """One trial of the whole-body QP (see the module docstring). With ``profile = True`` it
    records the wall times [s] of every step in ``times`` [S, 3]: the model terms (Pinocchio,
    the policy force, the stance set), the QP (assembly and solve) and the whole step."""

    def __init__(
        self,
        reference: FeedbackReference,
        robot: RobotModel,
        sim_dt: float,
        n_steps: int,
        settings: WbcSettings,
        impedance: tuple[float, float] = (0.0, 0.0),
    ) -> None:
        import pinocchio as pin

        self._pin = pin
        self.joint_kp, self.joint_kd = impedance
        reference.require_contacts()
        ref = reference.with_gains(robot.mass)
        self.reference, self.settings = ref, settings
        self.model, self.data = robot.model, robot.model.createData()
        # Pinocchio's vectors of frame and joint placements, read at every step
        self._oMf, self._oMi = self.data.oMf, self.data.oMi
        self.nv, self.n_f, self.n_steps = robot.model.nv, ref.n_feet, n_steps
        self.fids = [robot.model.getFrameId(f) for f in ref.feet]
        self.tracks = _tracks(ref, robot, sim_dt, n_steps)
        self.K = np.ascontiguousarray(ref.K)
        self.mass, self.g = float(robot.mass), float(-robot.gravity[2])
        limit = (
            np.asarray(robot.torque_limits, dtype=float)
            if settings.torque_limit is None
            else np.full(self.nv - 6, float(settings.torque_limit))
        )
        self.tau_max = limit if np.all(np.isfinite(limit)) and np.all(limit > 0) else None
        self.tasks = default_tasks(self.tracks, settings, self.mass, self.g)
        self.constraints = default_constraints(ref.mu, settings, self.tau_max)
        self._relaxed = (
            default_constraints(ref.mu, settings, None)
            if settings.relax_torque_limits and self.tau_max is not None
            else None
        )
        self.qp_settings = QpSettings(
            eps_abs=settings.eps_abs, eps_rel=0.0, max_iter=settings.max_iter
        )
        self.patterns: dict[bytes, QpWorkspace] = {}
        self.demanded = np.zeros((n_steps, self.n_f, 3))
        self.commanded = np.zeros((n_steps, self.n_f, 3))
        self.contacts = np.zeros((n_steps, self.n_f), dtype=bool)
        self.status = np.zeros(n_steps, dtype=np.int8)
        self.iterations = np.zeros(n_steps, dtype=np.int32)
        self.steps = 0
        self.tau = np.asarray(ref.tau[0], dtype=float).copy()
        self.last: QpWorkspace | None = None
        self._tau_qp = np.zeros(self.nv - 6)
        self._contact = np.zeros(self.n_f, dtype=bool)  # latched stance set
        self._J = np.zeros((self.n_f, 3, self.nv))
        self._drift = np.zeros((self.n_f, 3))
        self._J_rows, self._drift_rows = self._J.reshape(-1, self.nv), self._drift.reshape(-1)
        self._stance_mask = self.tracks.stance[:, :, None]  # the plan's stance, per force entry
        self._pos = np.zeros((self.n_f, 3))
        self._x = np.zeros(9)
        self.profile = False
        self.times = np.zeros((n_steps, 3))
        self.policy: Callable[[int], PolicyAt] | None = None
        self.foot_radius = float(robot.foot_radius)
        self.slipping = np.zeros((n_steps, self.n_f), dtype=bool)
        self._plan_backoffs = self._backoff_tracks(ref, sim_dt, n_steps)

    def track_policy(self, policy: Callable[[int], PolicyAt] | None) -> None:
        """Track another policy than the plan's (e.g. a receding-horizon MPC's).

        ``policy(s)`` gives at control step ``s`` the tuple ``(s_ref [9], v [3 n_f], K [3 n_f,
        9], foot_shift, backoffs)`` of the force demand ``v + K (x_hat - s_ref)``;
        ``foot_shift`` [n_f, 2] moves the swing feet's targets horizontally (adapted footholds;
        blended in as the swing proceeds) in place of the capture-point step adaptation, or is
        None to keep it; ``backoffs`` [n_f, 5] are the policy's friction back-offs (the QP's
        pyramid with ``cone: backed_off``), or None. The contact schedule stays the plan's.
        ``None``: the plan's policy again.
        """
        self.policy = policy

    # ---------------------------------------------------------------- protocol

    def torques(
        self, step: int, q: np.ndarray, v: np.ndarray, contacts: np.ndarray | None = None
    ) -> np.ndarray:
        t0 = time.perf_counter() if self.profile else 0.0
        s = min(step, self.n_steps - 1)
        self.steps = max(self.steps, s + 1)
        tau = None
        if np.isfinite(q).all() and np.isfinite(v).all():
            try:
                tau = self._step(s, q, v, t0, contacts)
            except np.linalg.LinAlgError:  # the stance Jacobian's SVD did not converge
                tau = None
        if tau is None or not np.isfinite(tau).all():
            self.status[s] = QP_FAILED  # never crash a trial: the previous torques instead
            tau = self.tau
        self.tau = tau
        if self.profile:
            self.times[s, 2] = time.perf_counter() - t0
        return tau

    def step_log(self) -> dict[str, np.ndarray]:
        n = self.steps
        return {
            "demanded_forces": self.demanded[:n].copy(),
            "commanded_forces": self.commanded[:n].copy(),
            "stance": self.tracks.stance[:n].copy(),
            "contact": self.contacts[:n].copy(),
            "qp_status": self.status[:n].copy(),
            "qp_iterations": self.iterations[:n].copy(),
            "slipping": self.slipping[:n].copy(),
        }

    def trial_metrics(self) -> dict[str, Any]:
        n = self.steps
        on = int(self.contacts[:n].sum())
        return {
            "demand_violation_rate": demand_violation_rate(
                self.demanded[:n], self.tracks.stance[:n], self.reference.mu
            ),
            "qp_failures": qp_failures(self.status[:n]),
            "slipping_rate": float(self.slipping[:n].sum() / on) if on else float("nan"),
        }

    def meta(self) -> dict[str, Any]:
        return {
            "feedback_gains": self.reference.gains_source,
            "torque_limited": self.tau_max is not None,
        }

    def last_qp(self) -> QpSnapshot | None:
        """Copies of the last step's QP and its solution (for checks and diagnostics)."""
        p = self.last
        if p is None or p.result is None:
            return None
        r = p.result
        return QpSnapshot(
            H=p.H.copy(),
            g=p.g.copy(),
            A=p.A.copy(),
            b=p.b.copy(),
            C=p.C.copy(),
            l=p.l.copy(),
            u=p.u.copy(),
            x=r.x.copy(),
            y=r.y.copy(),
            z=r.z.copy(),
            status=int(self.status[self.steps - 1]),
            stance=p.stance,
            tau_qp=self._tau_qp.copy(),
        )

    # ---------------------------------------------------------------- one step

    def _workspace(
        self, stance: np.ndarray, n_rows: int | None = None, relaxed: bool = False
    ) -> QpWorkspace:
        """The QP workspace of the stance set ``stance`` [n_f] bool with ``n_rows``
        stance-foot equality rows (None: ``3 |C|``); ``relaxed``: without the torque limits."""
        key = stance.tobytes() + (b"" if n_rows is None else b"r%d" % n_rows)
        key += b"x" if relaxed else b""
        p = self.patterns.get(key)
        if p is None:
            feet = tuple(int(i) for i in np.flatnonzero(stance))
            constraints = self._relaxed if relaxed else self.constraints
            p = QpWorkspace(
                feet, self.n_f, self.nv, self.tasks, constraints,
                self.settings.qp_solver, self.qp_settings, n_rows,
            )  # fmt: skip
            self.patterns[key] = p
        return p

    def _model_terms(self, q: np.ndarray, v: np.ndarray) -> None:
        """M, h, com, momentum, foot Jacobians, drifts ``dJ v`` and positions at (q, v)."""
        pin, model, data, oMf = self._pin, self.model, self.data, self._oMf
        lwa, J, drift, pos = pin.LOCAL_WORLD_ALIGNED, self._J, self._drift, self._pos
        jacobian, acceleration = pin.getFrameJacobian, pin.getFrameClassicalAcceleration
        pin.computeAllTerms(model, data, q, v)  # M, nle, joint Jacobians, com, hg, a(a=0)
        for i, fid in enumerate(self.fids):
            J[i] = jacobian(model, data, fid, lwa)[:3]  # updates oMf[fid] too
            drift[i] = acceleration(model, data, fid, lwa).linear
            pos[i] = oMf[fid].translation
        x = self._x
        x[:3] = data.com[0]
        x[3:] = data.hg.vector  # (linear, angular)

    def _backoff_tracks(
        self, ref: FeedbackReference, sim_dt: float, n_steps: int
    ) -> np.ndarray | None:
        """The pyramid's back-offs at every step [S, n_f, 5] (``cone``), or None: the plan's
        ``friction_backoffs`` held over each interval (``backed_off``), or the fixed margin
        on the lateral faces (``margin`` in N)."""
        st = self.settings
        if st.cone == "margin" and st.cone_margin_unit == "N":
            eta = np.zeros((n_steps, self.n_f, 5))
            eta[..., :4] = st.cone_margin
            return eta
        if st.cone != "backed_off" or ref.friction_backoffs is None:
            return None
        ratio = steps_per_knot(ref.dt, sim_dt)
        extra = max(n_steps - ref.n_intervals * ratio, 0)
        return hold_intervals(ref.friction_backoffs, ratio, extra)[:n_steps]

    def _step_backoffs(self, s: int, policy_backoffs: np.ndarray | None) -> np.ndarray | None:
        """The back-offs of step ``s`` [n_f, 5] for a :class:`~.wbc_qp.BackedOffPyramid`:
        the tracked policy's (``backed_off``), else the plan's or the margin's; zeros before a
        tracked policy has any."""
        if not _backed_off(self.settings):
            return None
        if self.settings.cone == "backed_off" and self.policy is not None:
            if policy_backoffs is not None:
                return policy_backoffs
        if self._plan_backoffs is not None:
            return self._plan_backoffs[s]
        return np.zeros((self.n_f, 5))

    def _slipping(self, s: int, stance: np.ndarray) -> None:
        """Record the stance feet whose material contact point (``r`` below the foot frame,
        flat ground) slides faster than ``slip_speed`` (module docstring)."""
        velocity, lwa = self._pin.getFrameVelocity, self._pin.LOCAL_WORLD_ALIGNED
        model, data, r, limit = self.model, self.data, self.foot_radius, self.settings.slip_speed
        row = self.slipping[s]
        for i in np.flatnonzero(stance).tolist():
            vx, vy, _, wx, wy, _ = velocity(model, data, self.fids[i], lwa).vector.tolist()
            # omega x (0, 0, -r) = (-r w_y, r w_x, 0): scalars (np.cross costs ~15 us a call)
            row[i] = math.hypot(vx - r * wy, vy + r * wx) > limit

    def _stance(self, s: int, contacts: np.ndarray | None) -> np.ndarray:
        """Latch planned-stance feet that are down or sensed; the stance set [n_f] bool."""
        down = self._pos[:, 2] - self.tracks.ground[s] <= self.settings.contact_height
        if contacts is not None and self.settings.contact_sensing:
            down |= np.asarray(contacts, dtype=bool)
        down |= self._contact  # latched ...
        down &= self.tracks.stance[s]  # ... until the plan's next swing
        self._contact = self.contacts[s] = down
        return down

    def _contact_rows(
        self, p: QpWorkspace, v: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, int | None]:
        """``(J_C [3 |C|, nv], rows, rhs, n_rows)`` of the stance-foot rows of workspace
        ``p``'s stance set, ``J_C a = -(dJ v + k_c J_C v)``; where ``J_C`` is rank-deficient
        (``contact_rank_tol``) the rows ``U_r' J_C a = U_r' rhs`` of its row basis instead
        (``U_r``: the left singular vectors of the kept singular values; ``n_rows`` their
        number, None for full row rank)."""
        Jc = self._J_rows[p.rows]  # [3 |C|, nv]
        rhs = -(self._drift_rows[p.rows] + self.settings.contact_damping * (Jc @ v))
        tol = self.settings.contact_rank_tol
        if p.nc and not full_row_rank(Jc, tol):
            U, sv, _ = np.linalg.svd(Jc, full_matrices=False)
            rank = int(np.count_nonzero(sv > tol * sv[0]))
            if rank < Jc.shape[0]:
                basis = U[:, :rank].T  # [rank, 3 |C|], orthonormal rows
                return Jc, basis @ Jc, basis @ rhs, rank
        return Jc, Jc, rhs, None

    def _step(
        self, s: int, q: np.ndarray, v: np.ndarray, t0: float, contacts: np.ndarray | None
    ) -> np.ndarray | None:
        tr, nv = self.tracks, self.nv
        self._model_terms(q, v)
        if self.policy is None:
            state, force, K = tr.state[s], tr.forces[s], self.K[tr.interval[s]]
            foot_shift = policy_backoffs = None
        else:
            state, force, K, foot_shift, policy_backoffs = self.policy(s)
        f_des = force + K @ (self._x - state)
        np.multiply(f_des.reshape(self.n_f, 3), self._stance_mask[s], out=self.demanded[s])
        stance = self._stance(s, contacts)
        self._slipping(s, stance)
        if self.profile:
            t1 = time.perf_counter()
            self.times[s, 0] = t1 - t0
        p = self._workspace(stance)
        Jc, rows, rhs, n_rows = self._contact_rows(p, v)
        if n_rows is not None:
            p = self._workspace(stance, n_rows)
        M, h = self.data.M, self.data.nle
        terms = StepTerms(
            s, q, v, M, h, self._J, self._drift, self._pos, self._x, self._oMi[1].rotation,
            f_des, foot_shift, Jc, rows, rhs, self._step_backoffs(s, policy_backoffs),
        )  # fmt: skip
        p.assemble(terms, self.settings.regularization)
        res = p.solve()
        status = QP_SOLVED
        if res.status is not QpStatus.SOLVED and self._relaxed is not None:
            p = self._workspace(stance, n_rows, relaxed=True)
            p.assemble(terms, self.settings.regularization)
            res = p.solve()
            status = QP_RELAXED
        self.last = p
        self.iterations[s] = res.iterations
        if self.profile:
            self.times[s, 1] = time.perf_counter() - t1
        if res.status is not QpStatus.SOLVED:
            self.status[s] = QP_FAILED
            return None
        self.status[s] = status
        a, f = res.x[:nv], res.x[nv:]
        self.commanded[s] = 0.0
        self.commanded[s, p.stance_index] = f.reshape(-1, 3)
        tau = M[6:] @ a + h[6:] - Jc[:, 6:].T @ f
        self._tau_qp[:] = tau
        tau += self.joint_kp * (tr.joint_q[s] - q[7:])
        tau += self.joint_kd * (tr.joint_v[s] - v[6:])
        return tau
