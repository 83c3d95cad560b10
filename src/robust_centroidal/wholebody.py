"""Whole-body DDP with Crocoddyl: the two whole-body stages of the paper's Fig. 1.

1. **Warm start** (:func:`solve_warm_start`): a whole-body motion that walks the contact plan while
   its CoM follows a straight progression; its centroidal states and contact forces warm-start the
   centroidal SCP.
2. **Tracking** (:func:`solve_tracking`): a whole-body motion that tracks the SCP's centroidal
   states ``X`` [N+1, 9] and world-frame contact forces ``F`` [N, n_f, 3] on every knot.

Both build one Crocoddyl shooting problem with one running action model per interval of the
:class:`~robust_centroidal.contact.gaits.ContactPlan` (explicit Euler, ``dt = plan.dt``) on the
contact-constrained forward dynamics with a 3-D point contact, expressed in
``pin.LOCAL_WORLD_ALIGNED``, on every foot active in that interval. The costs and their weights are
those of the paper's Table 1 (:class:`WholeBodyWeights`):

============================  =====================================================================
swing foot                    foot translation to the plan's swing curve ``foot_positions[k]``;
                              stance feet to their contact point, scaled by
                              ``settings.stance_foot_factor`` (guards against Euler drift)
CoM tracking                  CoM to the warm-start progression or to ``X_ref[k, 0:3]``
centroidal tracking           centroidal momentum ``(l, kappa)`` to ``X_ref[k, 3:9]`` (tracking)
force tracking                contact force to ``F_ref[k, i]`` (tracking)
friction cone                 inner linearized cone with ``settings.mu`` (quadratic barrier)
state regulation              weighted distance to ``(robot.q0, 0)``
control regulation            torques to the four-foot quasi-static torques at ``robot.q0``
contact impact velocity       at touchdown: foot velocity to zero and foot position to landing point
force regularization          (not in Table 1; warm start only) forces to the static weight share
============================  =====================================================================

Frames: a 3-D ``LOCAL_WORLD_ALIGNED`` contact exposes its force (``ContactData3D.f``, the force
residual and the cone residual) in the world-aligned frame at the foot, so on flat ground the
plan's world forces are used as they are. ``ResidualModelCentroidalMomentum`` orders the momentum
(linear, angular) like Pinocchio's ``hg``, i.e. ``(l, kappa) = X[3:9]``. The impact velocity
residual uses ``pin.LOCAL``: its norm is the same as in the world-aligned frame, and the
``LOCAL_WORLD_ALIGNED`` frame-velocity derivatives of this Crocoddyl build do not match finite
differences (which stalls the line search). For the same reason the terminal node tracks the
momentum with :class:`_TerminalMomentumResidual`: Crocoddyl's centroidal-momentum residual has a
zero gradient on a terminal node, which stalled the tracking solves near their optimum.

With ``settings.solver == "csqp"`` (mim_solvers) the friction cones become hard inequality
constraints instead of the barrier cost.

Knot convention (as in :mod:`robust_centroidal.contact.gaits`): running model ``k`` acts on state
``x_k`` over interval ``[t_k, t_k + dt)`` with the contacts ``plan.active[k]``; a foot that lands at
knot ``k`` (``active[k]`` and not ``active[k - 1]``) gets the impact cost on ``x_k``.

Crocoddyl is imported here only; other modules import this one lazily. ``mim_solvers`` is imported
after Crocoddyl, and only when ``settings.solver == "csqp"``.
"""

from __future__ import annotations

import enum
import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

import crocoddyl
import numpy as np
import pinocchio as pin

from .config import check_range, coerce_number
from .contact.gaits import ContactPlan
from .dynamics import NX
from .errors import ConfigError
from .robot import RobotModel

__all__ = [
    "ProblemReferences",
    "WholeBodyResult",
    "WholeBodySettings",
    "WholeBodyStatus",
    "WholeBodyWeights",
    "build_problem",
    "centroidal_from_wholebody",
    "com_progression",
    "consensus_residual",
    "solve_tracking",
    "solve_warm_start",
    "static_forces",
]

SOLVERS = ("fddp", "csqp")
COM_PROFILES = ("linear", "smooth")


# ----------------------------------------------------------------------------------------------
# Configuration
# ----------------------------------------------------------------------------------------------


def _check_number(section: str, name: str, value: Any, lo: float, lo_open: bool = False) -> float:
    """A finite real ``>= lo`` (``> lo`` if ``lo_open``) or a :class:`ConfigError`."""
    return check_range(f"{section}.{name}", value, lo, lo_open=lo_open)


def _check_int(section: str, name: str, value: Any, lo: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < lo:
        raise ConfigError(f"{section}.{name} must be an integer >= {lo}, got {value!r}")
    return int(value)


def _from_mapping(cls: type, section: str, d: Mapping[str, Any], base: Any) -> Any:
    """Instance of dataclass ``cls`` from ``base`` (or defaults) overridden by ``d``."""
    if not isinstance(d, Mapping):
        raise ConfigError(f"{section} must be a mapping, got {type(d).__name__}")
    valid = [f.name for f in fields(cls)]
    unknown = sorted(set(d) - set(valid))
    if unknown:
        raise ConfigError(f"unknown key(s) {unknown} in {section}; valid keys: {valid}")
    values = {name: getattr(base, name) for name in valid} if base is not None else {}
    # YAML 1.1 reads "1e3" as a string: numeric strings count as numbers, as in every section
    values.update({k: coerce_number(v) for k, v in d.items()})
    return cls(**values)


@dataclass(frozen=True)
class WholeBodyWeights:
    """Cost weights of the whole-body DDP (paper Table 1; defaults: trot column).

    Config section ``wholebody.weights``. Every weight must be finite and ``>= 0`` (0 removes the
    cost). Use :meth:`for_gait` for the bound column. ``force_regularization`` is an addition to
    Table 1 used by the warm start only (the tracking solve tracks the SCP forces instead).
    """

    swing_foot: float = 1e6  #: swing-foot translation tracking
    com_tracking: float = 1e3  #: CoM tracking (progression or SCP CoM)
    centroidal_tracking: float = 1e3  #: centroidal momentum (l, kappa) tracking
    force_tracking: float = 1e2  #: contact-force tracking
    friction_cone: float = 2e2  #: friction-cone barrier
    state_reg: float = 1e-1  #: state regularization
    control_reg: float = 1e0  #: control regularization
    contact_impact: float = 2e1  #: touchdown foot velocity (and landing position)
    #: warm start only (not in Table 1): contact forces to the static share of the weight. Without
    #: it the warm start squeezes the ground with internal forces at the cone's edge (a third of
    #: the trot's and most of the bound's stance forces saturate the pyramid; 4 % and 27 % with
    #: it) and takes more iterations.
    force_regularization: float = 3e-1

    def __post_init__(self) -> None:
        for f in fields(self):
            _check_number("wholebody.weights", f.name, getattr(self, f.name), 0.0)

    @classmethod
    def for_gait(cls, gait: str) -> WholeBodyWeights:
        """The Table 1 column of a gait: ``"bound"`` gets the bound column, others the trot one."""
        if gait == "bound":
            return cls(
                swing_foot=1e6,
                com_tracking=1e1,
                centroidal_tracking=1e3,
                force_tracking=8e1,
                friction_cone=2e0,
                state_reg=1e-1,
                control_reg=1e0,
                contact_impact=2e1,
                force_regularization=1e0,
            )
        return cls()

    @classmethod
    def from_dict(
        cls, d: Mapping[str, Any], base: WholeBodyWeights | None = None
    ) -> WholeBodyWeights:
        """Weights from a config mapping; missing keys keep ``base`` (default: trot column)."""
        return _from_mapping(cls, "wholebody.weights", d, base)


@dataclass(frozen=True)
class WholeBodySettings:
    """Solver and problem settings of the whole-body DDP (config section ``wholebody.settings``).

    Convergence is the solver's own test, never a guess from the iteration count:

    * FDDP converges when Crocoddyl's stopping criterion, the expected cost reduction of a full
      step ``|d1 + d2 / 2|`` (in cost units), falls below ``N * th_stop`` on a dynamically
      feasible trajectory. The cost is a sum over the ``N`` knots, so ``th_stop`` is a reduction
      per knot. With the Table 1 weights and ``dt = 0.01`` the optimal cost is about 0.15-0.5 per
      knot on the paper's trot and bound, so the default ``th_stop = 1e-6`` stops at a relative
      expected reduction below ~1e-5, where the trajectory no longer changes visibly (the last
      iterations before it move the cost in its sixth digit); on the paper's trot and bound it
      is met in 7-13 iterations from standing and in 1-16 when tracking.
    * CSQP converges when its KKT residual (``stop``) falls below ``kkt_tolerance``.
    """

    solver: str = "fddp"  #: "fddp" (Crocoddyl) or "csqp" (mim_solvers, hard friction cones)
    max_iterations: int = 100  #: iteration limit of one solve
    th_stop: float = 1e-6  #: FDDP stopping threshold per knot (see class docstring)
    kkt_tolerance: float = 1e-4  #: CSQP stopping threshold on the KKT residual
    init_reg: float = 1e-9  #: initial regularization of the backward pass
    mu: float = 0.5  #: friction coefficient of the cones (paper §4: 0.5)
    cone_facets: int = 4  #: facets of the inner friction pyramid (even, >= 4)
    min_normal_force: float = 0.0  #: lower bound on the normal force inside the cone (N)
    baumgarte_kp: float = 50.0  #: contact position gain (1/s^2) of the Baumgarte stabilization
    baumgarte_kd: float = 50.0  #: contact velocity gain (1/s) of the Baumgarte stabilization
    base_orientation_weight: float = 500.0  #: state-reg. weight of the base orientation
    joint_position_weight: float = 0.01  #: state-reg. weight of the joint positions
    base_velocity_weight: float = 10.0  #: state-reg. weight of the base twist
    joint_velocity_weight: float = 1.0  #: state-reg. weight of the joint velocities
    stance_foot_factor: float = 0.1  #: stance-foot position weight, relative to the swing foot
    terminal_factor: float = 100.0  #: state regularization factor of the terminal model
    com_profile: str = "linear"  #: warm-start CoM progression: "linear" or "smooth" in time
    #: threads of the shooting problem; only effective with an OpenMP build of Crocoddyl (the
    #: crocoddyl 3.2.1 wheel has none: it then warns and runs on one thread)
    n_threads: int = 1

    def __post_init__(self) -> None:
        s = "wholebody.settings"
        if self.solver not in SOLVERS:
            raise ConfigError(f"{s}.solver must be one of {list(SOLVERS)}, got {self.solver!r}")
        if self.com_profile not in COM_PROFILES:
            raise ConfigError(
                f"{s}.com_profile must be one of {list(COM_PROFILES)}, got {self.com_profile!r}"
            )
        _check_int(s, "max_iterations", self.max_iterations, 1)
        _check_int(s, "n_threads", self.n_threads, 1)
        facets = _check_int(s, "cone_facets", self.cone_facets, 4)
        if facets % 2:
            raise ConfigError(f"{s}.cone_facets must be even, got {facets}")
        for name in ("th_stop", "kkt_tolerance", "init_reg", "mu"):
            _check_number(s, name, getattr(self, name), 0.0, lo_open=True)
        for name in (
            "min_normal_force",
            "baumgarte_kp",
            "baumgarte_kd",
            "base_orientation_weight",
            "joint_position_weight",
            "base_velocity_weight",
            "joint_velocity_weight",
            "stance_foot_factor",
            "terminal_factor",
        ):
            _check_number(s, name, getattr(self, name), 0.0)

    @classmethod
    def from_dict(
        cls, d: Mapping[str, Any], base: WholeBodySettings | None = None
    ) -> WholeBodySettings:
        """Settings from a config mapping; missing keys keep ``base`` (default: the defaults)."""
        return _from_mapping(cls, "wholebody.settings", d, base)


# ----------------------------------------------------------------------------------------------
# Results
# ----------------------------------------------------------------------------------------------


class WholeBodyStatus(enum.Enum):
    """How a whole-body solve ended."""

    CONVERGED = "converged"  #: the solver's own stopping criterion was met
    MAX_ITERATIONS = "max_iterations"  #: iteration limit reached before the criterion
    FAILED = "failed"  #: the solver gave up (regularization limit) or produced non-finite values


@dataclass(frozen=True, eq=False)
class WholeBodyResult:
    """A whole-body trajectory and its centroidal summary (time-major arrays).

    Attributes:
        q: [N+1, nq] configurations.
        v: [N+1, nv] generalized velocities.
        tau: [N, n_joints] joint torques.
        X: [N+1, 9] centroidal states ``(c, l, kappa)`` of ``(q, v)`` (Pinocchio).
        forces: [N, n_f, 3] contact forces in the world frame, feet in ``plan.feet`` order, zero
            for a foot not in contact in that interval.
        status: how the solve ended.
        iterations: solver iterations.
        solve_time_s: wall time of the solve (problem construction excluded).
        cost: final total cost.
        stop: final value of the solver's stopping criterion (FDDP: expected cost reduction of a
            full step; CSQP: KKT residual).
    """

    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray
    X: np.ndarray
    forces: np.ndarray
    status: WholeBodyStatus
    iterations: int
    solve_time_s: float
    cost: float
    stop: float

    @property
    def converged(self) -> bool:
        return self.status is WholeBodyStatus.CONVERGED

    @property
    def n_knots(self) -> int:
        return int(self.tau.shape[0])


# ----------------------------------------------------------------------------------------------
# References
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class ProblemReferences:
    """Per-knot targets of one whole-body problem (None: cost absent).

    Attributes:
        com: [N+1, 3] CoM targets.
        momentum: [N+1, 6] centroidal momentum targets (Pinocchio order: linear, angular).
        forces: [N, n_f, 3] world-frame contact-force targets.
        force_weight: weight of the force targets.
    """

    com: np.ndarray
    momentum: np.ndarray | None = None
    forces: np.ndarray | None = None
    force_weight: float = 0.0


def static_forces(robot: RobotModel, plan: ContactPlan) -> np.ndarray:
    """World forces [N, n_f, 3] that share the weight ``-m g`` equally among the feet in contact
    (zero for swinging feet and for intervals without contact)."""
    n_active = plan.active.sum(axis=1)
    share = np.divide(1.0, n_active, out=np.zeros(plan.n_knots), where=n_active > 0)
    weight = -robot.mass * np.asarray(robot.gravity) + 0.0  # no negative zeros
    return (plan.active * share[:, None])[..., None] * weight


def com_progression(robot: RobotModel, plan: ContactPlan, profile: str = "smooth") -> np.ndarray:
    """Warm-start CoM reference [N+1, 3].

    Goes from ``robot.com0`` to the centroid of the final footholds plus the standing offset
    ``com0 - mean(feet0)``: linearly in time, or (``"smooth"``) with a quintic time scaling that
    starts and ends at rest.
    """
    N = plan.n_knots
    offset = robot.com0 - robot.feet0.mean(axis=0)
    goal = plan.foot_positions[N].mean(axis=0) + offset
    s = np.linspace(0.0, 1.0, N + 1)
    if profile == "smooth":
        s = 10 * s**3 - 15 * s**4 + 6 * s**5
    return robot.com0 + np.outer(s, goal - robot.com0)


# ----------------------------------------------------------------------------------------------
# Problem construction
# ----------------------------------------------------------------------------------------------


class _Context:
    """Crocoddyl objects shared by all the action models of one problem."""

    def __init__(self, robot: RobotModel, settings: WholeBodySettings) -> None:
        self.robot = robot
        self.settings = settings
        self.state = crocoddyl.StateMultibody(robot.model)
        self.actuation = crocoddyl.ActuationModelFloatingBase(self.state)
        self.nu = self.actuation.nu
        self.foot_ids = robot.foot_ids
        self.x0 = np.concatenate([robot.q0, np.zeros(robot.model.nv)])
        self.u_ref = self._standing_torques()
        nj = robot.n_joints
        self.state_weights = np.concatenate(
            [
                np.zeros(3),
                np.full(3, settings.base_orientation_weight),
                np.full(nj, settings.joint_position_weight),
                np.full(6, settings.base_velocity_weight),
                np.full(nj, settings.joint_velocity_weight),
            ]
        )

    def contacts(self, active: np.ndarray, points: np.ndarray) -> crocoddyl.ContactModelMultiple:
        """3-D point contacts (LOCAL_WORLD_ALIGNED) on the active feet [n_f] at ``points``
        [n_f, 3] (Baumgarte position reference), named by foot frame."""
        gains = np.array([self.settings.baumgarte_kp, self.settings.baumgarte_kd])
        model = crocoddyl.ContactModelMultiple(self.state, self.nu)
        for i, fid in enumerate(self.foot_ids):
            if active[i]:
                contact = crocoddyl.ContactModel3D(
                    self.state,
                    fid,
                    np.asarray(points[i], dtype=float),
                    pin.LOCAL_WORLD_ALIGNED,
                    self.nu,
                    gains,
                )
                model.addContact(self.robot.feet[i], contact)
        return model

    def _standing_torques(self) -> np.ndarray:
        """Quasi-static joint torques [n_joints] at ``q0`` on four feet."""
        contacts = self.contacts(np.ones(self.robot.n_feet, dtype=bool), self.robot.feet0)
        costs = crocoddyl.CostModelSum(self.state, self.nu)
        dam = crocoddyl.DifferentialActionModelContactFwdDynamics(
            self.state, self.actuation, contacts, costs
        )
        return np.array(dam.quasiStatic(dam.createData(), self.x0))


def _add(costs: Any, name: str, residual: Any, weight: float, activation: Any = None) -> None:
    """Add a cost if its weight is positive."""
    if weight <= 0.0:
        return
    if activation is None:
        cost = crocoddyl.CostModelResidual(costs.state, residual)
    else:
        cost = crocoddyl.CostModelResidual(costs.state, activation, residual)
    costs.addCost(name, cost, weight)


def _regularization(
    ctx: _Context, costs: Any, weights: WholeBodyWeights, factor: float, control: bool
) -> None:
    """State regularization to ``(q0, 0)`` (weight ``factor * state_reg``) and, if ``control``,
    control regularization to the standing torques."""
    state_act = crocoddyl.ActivationModelWeightedQuad(ctx.state_weights)
    residual = crocoddyl.ResidualModelState(ctx.state, ctx.x0, ctx.nu)
    _add(costs, "state_reg", residual, factor * weights.state_reg, state_act)
    if control:
        residual = crocoddyl.ResidualModelControl(ctx.state, ctx.u_ref)
        _add(costs, "control_reg", residual, weights.control_reg)


class _TerminalMomentumResidual(crocoddyl.ResidualModelAbstract):
    """Centroidal momentum residual ``h_g(q, v) - h_ref`` [6] (linear, angular) for the terminal
    node, with its own Pinocchio derivatives.

    Crocoddyl's ``ResidualModelCentroidalMomentum`` reads the momentum derivatives that the
    running contact dynamics leave in the shared Pinocchio data; a terminal node (``calcDiff(x)``)
    never computes them, so its gradient is zero there. This one node is evaluated in Python.
    """

    def __init__(self, state: Any, href: np.ndarray, nu: int) -> None:
        crocoddyl.ResidualModelAbstract.__init__(self, state, 6, nu, True, True, False)
        self.href = np.array(href, dtype=float)
        self.pin_model = state.pinocchio

    def calc(self, data: Any, x: np.ndarray, u: np.ndarray | None = None) -> None:
        nq = self.pin_model.nq
        hg = pin.computeCentroidalMomentum(self.pin_model, data.pin, x[:nq], x[nq:])
        data.r[:] = hg.vector - self.href

    def calcDiff(self, data: Any, x: np.ndarray, u: np.ndarray | None = None) -> None:
        model, nq, nv = self.pin_model, self.pin_model.nq, self.pin_model.nv
        q, v = x[:nq], x[nq:]
        dh_dq = pin.computeCentroidalDynamicsDerivatives(model, data.pin, q, v, np.zeros(nv))[0]
        data.Rx[:, :nv] = dh_dq
        data.Rx[:, nv:] = pin.computeCentroidalMap(model, data.pin, q)

    def createData(self, collector: Any) -> Any:
        return _TerminalMomentumData(self, collector)


class _TerminalMomentumData(crocoddyl.ResidualDataAbstract):
    def __init__(self, model: _TerminalMomentumResidual, collector: Any) -> None:
        crocoddyl.ResidualDataAbstract.__init__(self, model, collector)
        self.pin = model.pin_model.createData()


def _centroidal(
    ctx: _Context,
    costs: Any,
    refs: ProblemReferences,
    k: int,
    w: WholeBodyWeights,
    terminal: bool = False,
) -> None:
    """CoM and centroidal momentum tracking at state knot ``k``."""
    residual = crocoddyl.ResidualModelCoMPosition(ctx.state, refs.com[k], ctx.nu)
    _add(costs, "com", residual, w.com_tracking)
    if refs.momentum is not None:
        if terminal:
            residual = _TerminalMomentumResidual(ctx.state, refs.momentum[k], ctx.nu)
        else:
            residual = crocoddyl.ResidualModelCentroidalMomentum(
                ctx.state, refs.momentum[k], ctx.nu
            )
        _add(costs, "momentum", residual, w.centroidal_tracking)


def _translation(ctx: _Context, costs: Any, name: str, fid: int, target: Any, w: float) -> None:
    """Foot frame translation to ``target`` [3] (world)."""
    residual = crocoddyl.ResidualModelFrameTranslation(ctx.state, fid, target, ctx.nu)
    _add(costs, name, residual, w)


def _impact(
    ctx: _Context, costs: Any, name: str, fid: int, landing: np.ndarray, w: WholeBodyWeights
) -> None:
    """Touchdown: foot linear velocity to zero (impact weight), foot position to the landing point
    (swing-foot weight). The velocity is taken in the LOCAL frame (see the module notes)."""
    velocity = crocoddyl.ResidualModelFrameVelocity(
        ctx.state, fid, pin.Motion.Zero(), pin.LOCAL, ctx.nu
    )
    linear = crocoddyl.ActivationModelWeightedQuad(np.array([1.0, 1.0, 1.0, 0.0, 0.0, 0.0]))
    _add(costs, f"{name}_impact_velocity", velocity, w.contact_impact, linear)
    _translation(ctx, costs, f"{name}_impact_position", fid, landing, w.swing_foot)


def _friction(
    ctx: _Context, costs: Any, constraints: Any, name: str, fid: int, R: np.ndarray, weight: float
) -> None:
    """Inner friction pyramid of the contact frame ``R`` [3, 3] (columns: tangents, normal): a
    quadratic-barrier cost, or a hard constraint when ``constraints`` is given (CSQP)."""
    s = ctx.settings
    cone = crocoddyl.FrictionCone(R, s.mu, s.cone_facets, True, s.min_normal_force)
    residual = crocoddyl.ResidualModelContactFrictionCone(ctx.state, fid, cone, ctx.nu)
    if constraints is not None:
        constraint = crocoddyl.ConstraintModelResidual(ctx.state, residual, cone.lb, cone.ub)
        constraints.addConstraint(f"{name}_cone", constraint)
        return
    barrier = crocoddyl.ActivationModelQuadraticBarrier(
        crocoddyl.ActivationBounds(cone.lb, cone.ub)
    )
    _add(costs, f"{name}_cone", residual, weight, barrier)


def _force_tracking(
    ctx: _Context, costs: Any, name: str, fid: int, f_ref: np.ndarray, weight: float
) -> None:
    """Contact force to ``f_ref`` [3]: world frame, as the LOCAL_WORLD_ALIGNED contact force."""
    fref = pin.Force(np.asarray(f_ref, dtype=float), np.zeros(3))
    residual = crocoddyl.ResidualModelContactForce(ctx.state, fid, fref, 3, ctx.nu)
    _add(costs, f"{name}_force", residual, weight)


def _foot_costs(
    ctx: _Context,
    costs: Any,
    constraints: Any,
    plan: ContactPlan,
    refs: ProblemReferences,
    k: int,
    w: WholeBodyWeights,
) -> None:
    """Per-foot terms of running knot ``k``: swing tracking for a swinging foot; for a foot in
    contact, the impact cost at touchdown (else the stance-position guard), friction cone and,
    when tracking, force tracking."""
    stance_weight = ctx.settings.stance_foot_factor * w.swing_foot
    for i, (name, fid) in enumerate(zip(plan.feet, ctx.foot_ids, strict=True)):
        if not plan.active[k, i]:
            _translation(ctx, costs, f"{name}_swing", fid, plan.foot_positions[k, i], w.swing_foot)
            continue
        if k > 0 and not plan.active[k - 1, i]:
            _impact(ctx, costs, name, fid, plan.positions[k, i], w)
        else:
            _translation(ctx, costs, f"{name}_stance", fid, plan.positions[k, i], stance_weight)
        _friction(ctx, costs, constraints, name, fid, plan.orientations[k, i], w.friction_cone)
        if refs.forces is not None:
            _force_tracking(ctx, costs, name, fid, refs.forces[k, i], refs.force_weight)


def _action_model(
    ctx: _Context,
    costs: Any,
    constraints: Any,
    active: np.ndarray,
    points: np.ndarray,
    dt: float,
) -> Any:
    """Euler-integrated contact forward dynamics (``dt = 0``: terminal model)."""
    contacts = ctx.contacts(active, points)
    if constraints is None:
        dam = crocoddyl.DifferentialActionModelContactFwdDynamics(
            ctx.state, ctx.actuation, contacts, costs, 0.0, True
        )
    else:
        dam = crocoddyl.DifferentialActionModelContactFwdDynamics(
            ctx.state, ctx.actuation, contacts, costs, constraints, 0.0, True
        )
    return crocoddyl.IntegratedActionModelEuler(dam, dt)


def _running_model(
    ctx: _Context, plan: ContactPlan, refs: ProblemReferences, k: int, w: WholeBodyWeights
) -> Any:
    """Action model of interval ``k``: contacts ``plan.active[k]``, costs on state ``x_k``."""
    costs = crocoddyl.CostModelSum(ctx.state, ctx.nu)
    constraints = None
    if ctx.settings.solver == "csqp":
        constraints = crocoddyl.ConstraintModelManager(ctx.state, ctx.nu)
    _regularization(ctx, costs, w, 1.0, control=True)
    _centroidal(ctx, costs, refs, k, w)
    _foot_costs(ctx, costs, constraints, plan, refs, k, w)
    return _action_model(ctx, costs, constraints, plan.active[k], plan.positions[k], plan.dt)


def _terminal_model(
    ctx: _Context, plan: ContactPlan, refs: ProblemReferences, w: WholeBodyWeights
) -> Any:
    """Terminal model on ``x_N``: contacts of the last interval, centroidal targets, a stronger
    state regularization (``settings.terminal_factor``) that brings the robot to rest."""
    N = plan.n_knots
    costs = crocoddyl.CostModelSum(ctx.state, ctx.nu)
    _regularization(ctx, costs, w, ctx.settings.terminal_factor, control=False)
    _centroidal(ctx, costs, refs, N, w, terminal=True)
    return _action_model(ctx, costs, None, plan.active[N - 1], plan.positions[N - 1], 0.0)


def build_problem(
    robot: RobotModel,
    plan: ContactPlan,
    weights: WholeBodyWeights,
    settings: WholeBodySettings,
    refs: ProblemReferences,
) -> crocoddyl.ShootingProblem:
    """Crocoddyl shooting problem of the plan (``N`` running models + terminal) from
    ``x0 = (robot.q0, 0)``."""
    if tuple(plan.feet) != tuple(robot.feet):
        raise ConfigError(f"plan feet {plan.feet} differ from the robot's feet {robot.feet}")
    ctx = _Context(robot, settings)
    running = [_running_model(ctx, plan, refs, k, weights) for k in range(plan.n_knots)]
    terminal = _terminal_model(ctx, plan, refs, weights)
    problem = crocoddyl.ShootingProblem(ctx.x0, running, terminal)
    if settings.n_threads > 1:
        problem.nthreads = settings.n_threads
    return problem


# ----------------------------------------------------------------------------------------------
# Solving
# ----------------------------------------------------------------------------------------------


def _make_solver(problem: Any, settings: WholeBodySettings) -> Any:
    if settings.solver == "csqp":
        import mim_solvers  # after crocoddyl: it links against its classes

        solver = mim_solvers.SolverCSQP(problem)
        solver.termination_tolerance = settings.kkt_tolerance
        solver.use_filter_line_search = True
        return solver
    solver = crocoddyl.SolverFDDP(problem)
    solver.th_stop = settings.th_stop * problem.T
    return solver


def _initial_guess(
    problem: Any, init: WholeBodyResult | None
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Warm start from ``init`` if given, else standing still with quasi-static torques."""
    N = problem.T
    if init is not None:
        if init.tau.shape[0] != N:
            raise ConfigError(f"init has {init.tau.shape[0]} intervals, the plan has {N}")
        xs = [np.concatenate([q, v]) for q, v in zip(init.q, init.v, strict=True)]
        xs[0] = np.array(problem.x0)
        return xs, [np.array(u) for u in init.tau]
    xs = [np.array(problem.x0) for _ in range(N + 1)]
    return xs, list(problem.quasiStatic(xs[:-1]))


def _solve(
    problem: Any, settings: WholeBodySettings, init: WholeBodyResult | None
) -> tuple[Any, WholeBodyStatus, float]:
    """Run the solver; status from its own stopping test (True return value)."""
    solver = _make_solver(problem, settings)
    xs, us = _initial_guess(problem, init)
    start = time.perf_counter()
    if settings.solver == "csqp":
        done = solver.solve(xs, us, settings.max_iterations, False)
    else:
        done = solver.solve(xs, us, settings.max_iterations, False, settings.init_reg)
    elapsed = time.perf_counter() - start
    finite = math.isfinite(solver.cost) and all(np.all(np.isfinite(x)) for x in solver.xs)
    if done and finite:
        status = WholeBodyStatus.CONVERGED
    elif finite and solver.iter >= settings.max_iterations:
        status = WholeBodyStatus.MAX_ITERATIONS
    else:
        status = WholeBodyStatus.FAILED
    return solver, status, elapsed


def _contact_forces(problem: Any, plan: ContactPlan) -> np.ndarray:
    """World-frame contact forces [N, n_f, 3] from the solved problem's data."""
    forces = np.zeros((plan.n_knots, plan.n_feet, 3))
    for k, data in enumerate(problem.runningDatas):
        contacts = data.differential.multibody.contacts.contacts
        for i, name in enumerate(plan.feet):
            if plan.active[k, i]:
                # LOCAL_WORLD_ALIGNED 3-D contact: f is expressed in the world-aligned frame.
                forces[k, i] = np.asarray(contacts[name].f.linear)
    return forces


def _result(
    robot: RobotModel,
    plan: ContactPlan,
    problem: Any,
    solver: Any,
    status: WholeBodyStatus,
    elapsed: float,
) -> WholeBodyResult:
    nq = robot.model.nq
    xs = np.array(solver.xs)
    q, v = xs[:, :nq], xs[:, nq:]
    problem.calc(list(solver.xs), list(solver.us))  # data at the returned trajectory
    return WholeBodyResult(
        q=q,
        v=v,
        tau=np.array(solver.us),
        X=centroidal_from_wholebody(robot, q, v),
        forces=_contact_forces(problem, plan),
        status=status,
        iterations=int(solver.iter),
        solve_time_s=elapsed,
        cost=float(solver.cost),
        stop=float(solver.KKT if hasattr(solver, "KKT") else solver.stop),
    )


def solve_warm_start(
    robot: RobotModel,
    plan: ContactPlan,
    weights: WholeBodyWeights | None = None,
    settings: WholeBodySettings | None = None,
) -> WholeBodyResult:
    """Whole-body motion that walks ``plan`` with a CoM progression (Fig. 1, first DDP).

    Costs: swing feet, CoM tracking of :func:`com_progression`, friction cones, regularization
    (forces to :func:`static_forces` with ``weights.force_regularization``), contact impact. No
    momentum tracking.
    """
    weights = WholeBodyWeights.for_gait(plan.gait.type) if weights is None else weights
    settings = WholeBodySettings() if settings is None else settings
    refs = ProblemReferences(
        com=com_progression(robot, plan, settings.com_profile),
        forces=static_forces(robot, plan),
        force_weight=weights.force_regularization,
    )
    problem = build_problem(robot, plan, weights, settings, refs)
    solver, status, elapsed = _solve(problem, settings, None)
    return _result(robot, plan, problem, solver, status, elapsed)


def _check_references(plan: ContactPlan, X_ref: np.ndarray, F_ref: np.ndarray) -> None:
    N, n_f = plan.n_knots, plan.n_feet
    if X_ref.shape != (N + 1, NX):
        raise ConfigError(f"X_ref must have shape {(N + 1, NX)}, got {X_ref.shape}")
    if F_ref.shape != (N, n_f, 3):
        raise ConfigError(f"F_ref must have shape {(N, n_f, 3)}, got {F_ref.shape}")
    if not (np.all(np.isfinite(X_ref)) and np.all(np.isfinite(F_ref))):
        raise ConfigError("X_ref and F_ref must be finite")


def solve_tracking(
    robot: RobotModel,
    plan: ContactPlan,
    X_ref: np.ndarray,
    F_ref: np.ndarray,
    weights: WholeBodyWeights | None = None,
    settings: WholeBodySettings | None = None,
    init: WholeBodyResult | None = None,
) -> WholeBodyResult:
    """Whole-body motion that tracks centroidal states and forces (Fig. 1, second DDP).

    Args:
        X_ref: [N+1, 9] centroidal states ``(c, l, kappa)`` to track (CoM and momentum costs on
            every knot).
        F_ref: [N, n_f, 3] world-frame contact forces to track on every contact of every interval
            (entries of swing feet are ignored).
        init: a previous whole-body solution (e.g. the warm start) to start the solver from.
    """
    X_ref = np.asarray(X_ref, dtype=float)
    F_ref = np.asarray(F_ref, dtype=float)
    _check_references(plan, X_ref, F_ref)
    weights = WholeBodyWeights.for_gait(plan.gait.type) if weights is None else weights
    settings = WholeBodySettings() if settings is None else settings
    # Pinocchio / Crocoddyl order the centroidal momentum (linear, angular): (l, kappa) as in X.
    refs = ProblemReferences(
        com=X_ref[:, 0:3], momentum=X_ref[:, 3:9], forces=F_ref, force_weight=weights.force_tracking
    )
    problem = build_problem(robot, plan, weights, settings, refs)
    solver, status, elapsed = _solve(problem, settings, init)
    return _result(robot, plan, problem, solver, status, elapsed)


# ----------------------------------------------------------------------------------------------
# Centroidal summaries
# ----------------------------------------------------------------------------------------------


def centroidal_from_wholebody(robot: RobotModel, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Centroidal states [K, 9] = (c, l, kappa) of configurations q [K, nq], velocities v [K, nv].

    Uses ``pin.computeCentroidalMomentum``; Pinocchio's ``hg`` is (linear, angular) about the CoM.
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    v = np.atleast_2d(np.asarray(v, dtype=float))
    if q.shape[0] != v.shape[0]:
        raise ConfigError(f"q and v must have as many rows, got {q.shape[0]} and {v.shape[0]}")
    data = robot.model.createData()
    X = np.empty((q.shape[0], NX))
    for k in range(q.shape[0]):
        hg = pin.computeCentroidalMomentum(robot.model, data, q[k], v[k])
        X[k, 0:3] = data.com[0]
        X[k, 3:6] = hg.linear
        X[k, 6:9] = hg.angular
    return X


def consensus_residual(X_wb: np.ndarray, X_scp: np.ndarray) -> dict[str, float]:
    """RMS differences between whole-body and SCP centroidal trajectories [N+1, 9].

    Returns ``com_rms`` (m), ``linear_momentum_rms`` (kg m/s) and ``angular_momentum_rms``
    (kg m^2/s): root mean square over knots of the Euclidean norm of each block's difference.
    """
    X_wb = np.asarray(X_wb, dtype=float)
    X_scp = np.asarray(X_scp, dtype=float)
    if X_wb.shape != X_scp.shape or X_wb.ndim != 2 or X_wb.shape[1] != NX:
        raise ConfigError(f"expected two [N+1, 9] arrays, got {X_wb.shape} and {X_scp.shape}")
    d = X_wb - X_scp

    def rms(block: slice) -> float:
        return float(np.sqrt(np.mean(np.sum(d[:, block] ** 2, axis=1))))

    return {
        "com_rms": rms(slice(0, 3)),
        "linear_momentum_rms": rms(slice(3, 6)),
        "angular_momentum_rms": rms(slice(6, 9)),
    }
