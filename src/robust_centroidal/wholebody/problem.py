"""The Crocoddyl shooting problem of the whole-body stages (paper Fig. 1, Table 1).

The warm start and the tracking solve (:mod:`robust_centroidal.wholebody.solver`) both build one
Crocoddyl shooting problem with one running action model per interval of the
:class:`~robust_centroidal.contact.gaits.ContactPlan` (explicit Euler, ``dt = plan.dt``) on the
contact-constrained forward dynamics with a 3-D point contact, expressed in
``pin.LOCAL_WORLD_ALIGNED``, on every foot active in that interval. The costs and their weights are
those of the paper's Table 1 (:class:`~robust_centroidal.config.wholebody.WholeBodyWeights`):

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

Torque limits: the joint torques of every running model are bounded by ``+-u_limit``,
``settings.torque_limit_factor`` times the model's effort limits (``RobotModel.torque_limits``).
FDDP gets them as the action models' control bounds (``u_lb``, ``u_ub``), which Crocoddyl's
``SolverBoxFDDP`` enforces (box QP in the backward pass, clamped forward pass); CSQP as a hard
constraint on the control. The warm start is unbounded unless
``settings.warm_start_torque_limits``: its motion only seeds the SCP and the tracking solve, whose
torques are the plan's, and bounds that bind from its quasi-static guess slow it down. A
quadratic-barrier cost on the excess instead (like the friction cones) does not hold the limits:
the swing-foot tracking outweighs a barrier weak enough for FDDP to converge
(``docs/decisions/wholebody_torque_limits.md``).

Knot convention (as in :mod:`robust_centroidal.contact.gaits`): running model ``k`` acts on state
``x_k`` over interval ``[t_k, t_k + dt)`` with the contacts ``plan.active[k]``; a foot that lands at
knot ``k`` (``active[k]`` and not ``active[k - 1]``) gets the impact cost on ``x_k``.

Crocoddyl is used by this module and :mod:`~robust_centroidal.wholebody.solver` only (the
campaign runner only checks that it imports).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import crocoddyl
import numpy as np
import pinocchio as pin

from ..config.wholebody import WholeBodySettings, WholeBodyWeights
from ..contact.gaits import ContactPlan
from ..errors import ConfigError
from ..robot.model import RobotModel, knee_cap_radius, knee_frame_ids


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


class _Context:
    """Crocoddyl objects shared by all the action models of one problem."""

    def __init__(
        self, robot: RobotModel, settings: WholeBodySettings, torque_limits: bool = True
    ) -> None:
        self.robot = robot
        self.settings = settings
        self.state = crocoddyl.StateMultibody(robot.model)
        self.actuation = crocoddyl.ActuationModelFloatingBase(self.state)
        self.nu = self.actuation.nu
        self.foot_ids = robot.foot_ids
        self.knee_ids = knee_frame_ids(robot)
        self.x0 = np.concatenate([robot.q0, np.zeros(robot.model.nv)])
        self.u_ref = self._standing_torques()
        self.u_limit = self._torque_bounds() if torque_limits else np.full(self.nu, np.inf)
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

    def _torque_bounds(self) -> np.ndarray:
        """Bounds [n_joints] (Nm) on ``|tau|``: ``settings.torque_limit_factor`` times the model's
        effort limits; ``inf`` where the model gives none (a limit that is not finite and > 0)."""
        limits = np.asarray(self.robot.torque_limits, dtype=float)
        usable = np.isfinite(limits) & (limits > 0.0)
        return np.where(usable, self.settings.torque_limit_factor * limits, np.inf)

    def _standing_torques(self) -> np.ndarray:
        """Quasi-static joint torques [n_joints] at ``q0`` on four feet."""
        contacts = self.contacts(np.ones(self.robot.n_feet, dtype=bool), self.robot.feet0)
        costs = crocoddyl.CostModelSum(self.state, self.nu)
        dam = crocoddyl.DifferentialActionModelContactFwdDynamics(
            self.state, self.actuation, contacts, costs
        )
        return np.array(dam.quasiStatic(dam.createData(), self.x0))


def _knee_clearance(ctx: _Context, costs: Any, name: str, fid: int, weight: float) -> None:
    """Quadratic barrier on the knee frame ``fid``'s height: ``0.5 w max(h - z, 0)^2`` with
    ``h`` the radius of the knee's rounded end (:func:`~..robot.model.knee_cap_radius`)."""
    h = knee_cap_radius(ctx.robot.name)
    # the height only (x, y weighted 0); bounds of moderate size keep the activation's
    # centre-radius form exact to rounding
    bounds = crocoddyl.ActivationBounds(np.array([-1.0, -1.0, h]), np.array([1.0, 1.0, 10.0]))
    activation = crocoddyl.ActivationModelWeightedQuadraticBarrier(bounds, np.array([0.0, 0, 1]))
    residual = crocoddyl.ResidualModelFrameTranslation(ctx.state, fid, np.zeros(3), ctx.nu)
    _add(costs, f"{name}_knee", residual, weight, activation)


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


def _torque_limits(ctx: _Context, constraints: Any) -> None:
    """Hard bound ``|u| <= ctx.u_limit`` [n_joints] on the control (CSQP)."""
    residual = crocoddyl.ResidualModelControl(ctx.state, ctx.nu)  # r = u
    constraint = crocoddyl.ConstraintModelResidual(ctx.state, residual, -ctx.u_limit, ctx.u_limit)
    constraints.addConstraint("torque_limits", constraint)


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
        if w.knee_clearance > 0.0:
            _knee_clearance(ctx, costs, name, ctx.knee_ids[i], w.knee_clearance)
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
            ctx.state, ctx.actuation, contacts, costs, ctx.settings.contact_damping, True
        )
    else:
        dam = crocoddyl.DifferentialActionModelContactFwdDynamics(
            ctx.state,
            ctx.actuation,
            contacts,
            costs,
            constraints,
            ctx.settings.contact_damping,
            True,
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
    if constraints is not None and np.isfinite(ctx.u_limit).any():
        _torque_limits(ctx, constraints)
    model = _action_model(ctx, costs, constraints, plan.active[k], plan.positions[k], plan.dt)
    # control bounds of the box-constrained FDDP (Crocoddyl's default: the model's effort limits)
    model.u_lb, model.u_ub = -ctx.u_limit, ctx.u_limit
    return model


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
    torque_limits: bool = True,
) -> crocoddyl.ShootingProblem:
    """Crocoddyl shooting problem of the plan (``N`` running models + terminal) from
    ``x0 = (robot.q0, 0)``; ``torque_limits=False`` leaves the joint torques unbounded."""
    if tuple(plan.feet) != tuple(robot.feet):
        raise ConfigError(f"plan feet {plan.feet} differ from the robot's feet {robot.feet}")
    ctx = _Context(robot, settings, torque_limits)
    running = [_running_model(ctx, plan, refs, k, weights) for k in range(plan.n_knots)]
    terminal = _terminal_model(ctx, plan, refs, weights)
    problem = crocoddyl.ShootingProblem(ctx.x0, running, terminal)
    if settings.n_threads > 1:
        problem.nthreads = settings.n_threads
    return problem
