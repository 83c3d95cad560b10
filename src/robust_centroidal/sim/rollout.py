"""One trial: track a whole-body plan with a controller (default: the PD law (19)) under a push
and debris (§4.1), in the scenario's physics engine (:mod:`.engine`).

``run_trial`` builds a fresh world, rolls the robot out at 1 kHz, stops early when it falls, and
computes the metrics after the rollout (vectorized, Pinocchio only at the plan's 10 ms knots).
The engines report the same quantities in the same conventions, so the series and the metrics
are computed alike for both.

Sampling conventions of :attr:`TrialResult.series` (``S`` control steps, ``dt = sim_dt``):

* state series [S+1, ...], row s is the state at ``t_s = s * dt`` (row 0 the initial state):
  ``t``, ``base_position`` (URDF base frame origin, world), ``base_orientation`` (x, y, z, w),
  ``base_linear_velocity`` (of the base origin, world), ``base_angular_velocity`` (world),
  ``joint_positions``, ``joint_velocities`` [S+1, nj] (Pinocchio joint order),
  ``feet_positions`` [S+1, n_f, 3] (foot frames, plan foot order), ``feet_com_positions``,
  ``feet_linear_velocities`` (of the foot links' centres of mass) and ``feet_angular_velocities``
  [S+1, n_f, 3] (world);
* step series [S, ...], row s is the step from t_s to t_{s+1}: ``joint_torques`` [S, nj] (the
  applied controller torques, saturated at the model's effort limits), ``push_force`` [S, 3],
  ``contact_forces`` [S, n_f, 3] (total force of the ground on each foot, world),
  ``contact_normals`` [S, n_f, 3] (force-weighted unit normal),
  ``contact_points`` [S, n_f, 3] (normal-force-weighted mean of the contact points on the foot
  surface, 0 without contact), ``in_contact`` [S, n_f] (normal force > ``contact_force_min``),
  ``non_foot_contact`` [S] (any other link pressing on the floor or the debris),
  ``body_contact`` [S] (the base or a link welded to it pressing), ``leg_floor_contact`` [S] (a
  leg link other than a foot pressing on the floor), ``slip_velocities``
  [S, n_f, 3] (tangential velocity of the foot's material contact point during the step, 0 out of
  contact), ``slip_increments`` and ``slip_displacements`` [S, n_f] (see
  :mod:`robust_centroidal.metrics`), ``feet_displacements`` [S, n_f] (foot frame distance from
  its touchdown position, rolling included: a diagnostic), ``slip_ncs`` [S] (normalized
  cumulative sum of the slip displacements summed over the feet); the controller's step log
  (``wbc``: ``demanded_forces``, ``commanded_forces`` [S, n_f, 3], ``stance``, ``contact``
  [S, n_f], ``qp_status``, ``qp_iterations`` [S]; see :mod:`robust_centroidal.control.wbc`);
* slip during step s: the foot's material point at the contact point p (found by the engine's
  collision detection at the start of the step, configuration s) moves with the velocities the
  step's solver produced (row s+1): ``v_com[s+1] + omega[s+1] x (p[s] - com[s])``, tangential
  part. This is the quantity both engines' friction constraints drive to zero; a ball foot that
  rolls has none.
* knot series [K, ...] at the plan's knots reached (K <= N+1): ``knot_times``, ``q_knots``,
  ``v_knots`` (Pinocchio convention, measured), ``centroidal`` (measured (c, l, kappa)) and
  ``plan_centroidal`` [K, 9], ``tracking_errors`` and ``tracking_ncs`` [K].
"""

from __future__ import annotations

import contextlib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import metrics as M
from ..config.scenario import DEFAULT_ENGINE, ScenarioConfig
from ..control import ControllerSpec, FeedbackReference, Pd, steps_per_knot
from ..control.base import Controller
from ..errors import PlanFileError
from ..plans.file_format import check_whole_body, plan_from_arrays, plan_source, save_trial_file
from ..plans.motion import MotionPlan
from ..robot.kinematics import centroidal_states, quat_conjugate, quat_multiply, quat_to_matrix
from .disturbance import DebrisPiece, Push, clear_of, draw_debris, draw_push, trial_streams
from .engine import Engine, MeasuredState, StepContacts, WorldSpec, actuated_joint_names
from .engines import open_engine
from .video import VideoConfig


@dataclass(frozen=True, eq=False)
class TrialResult:
    """Outcome of one trial.

    Attributes:
        seed: the trial seed.
        scenario: the scenario simulated.
        push: the push drawn.
        debris: the debris drawn (empty for ``flat``).
        ground_height: z of the floor [m] (see :mod:`robust_centroidal.sim.world`).
        plan_dt: knot period of the plan [s].
        series: time series (see the module docstring for keys and shapes).
        metrics: ``fell``, ``fall_time``, ``slippage``, ``slippage_outside_push``,
            ``slip_deviation_integral``,
            ``slip_ncs_final``, ``tracking_cost``, ``tracking_ncs_final``,
            ``max_tangential_ratio``, ``slip_time``, ``non_foot_contact``, ``n_steps``,
            ``knots_tracked``, ``knots_planned``. ``slippage`` is the length the feet's material
            contact points slid along the ground [m] (the sum of the ``slip_increments`` series),
            ``slippage_outside_push`` the part of it outside the push and the
            ``scenario.push_recovery_time`` after it (the slip the push does not explain),
            ``slip_time`` the foot-seconds with a slip speed above ``scenario.slip_speed``,
            ``slip_deviation_integral`` and ``slip_ncs_final`` the integral and the final
            normalized cumulative sum of the summed ``slip_displacements``;
            ``floor_violation_rate`` the fraction of the controller's stance foot-steps whose
            commanded force leaves the floor's pyramid (``scenario.friction``;
            :func:`robust_centroidal.metrics.floor_violation_rate`; None for a controller
            without commanded forces, ``pd``). After a fall the
            series, the slippage and the tracking cost cover the time before the fall only:
            compare them between trials together with ``fell``. The controller adds its own
            (``wbc``: ``demand_violation_rate``, ``qp_failures``, ``qp_relaxed``).
        controller: the controller's ``to_dict()`` (``name`` and settings) and ``meta()``.
        source: where the plan came from (:func:`~robust_centroidal.io.plan_source`).
        engine: the physics engine that ran the trial (:data:`~.engine.ENGINE_NAMES`).
    """

    seed: int
    scenario: ScenarioConfig
    push: Push
    debris: tuple[DebrisPiece, ...]
    ground_height: float
    plan_dt: float
    series: dict[str, np.ndarray] = field(repr=False)
    metrics: dict[str, Any] = field(default_factory=dict)
    controller: dict[str, Any] = field(default_factory=lambda: {"name": "pd"})
    source: dict[str, Any] = field(default_factory=dict)
    engine: str = DEFAULT_ENGINE

    @property
    def fell(self) -> bool:
        return bool(self.metrics["fell"])

    def summary(self) -> str:
        """One line: scenario, seed, controller, engine, outcome and the main metrics."""
        m = self.metrics
        return (
            f"{self.scenario.name} trial, seed {self.seed}, controller "
            f"{self.controller.get('name', '?')}, engine {self.engine}: "
            f"{'FELL' if m['fell'] else 'completed'}; "
            f"slippage {m['slippage']:.4f} m, tracking cost {m['tracking_cost']:.4g}, "
            f"max |f_t|/f_z {m['max_tangential_ratio']:.3f}"
        )

    def __repr__(self) -> str:
        return f"TrialResult({self.summary()})"

    def meta(self) -> dict[str, Any]:
        """JSON-serializable description: seed, scenario, draws, controller, metrics, version."""
        from .. import __version__

        return {
            "seed": self.seed,
            "engine": self.engine,
            "scenario": self.scenario.to_dict(),
            "disturbance": {
                "push": self.push.to_dict(),
                "debris": [d.to_dict() for d in self.debris],
            },
            "ground_height": self.ground_height,
            "plan_dt": self.plan_dt,
            "controller": self.controller,
            "metrics": self.metrics,
            "version": __version__,
            **self.source,
        }


@dataclass
class _Log:
    """Preallocated raw rollout arrays (the engine's conventions: base by its inertial frame).
    ``force``, ``normal``, ``fn`` and ``point`` are views of ``contact`` [S, n_f, 10], which a
    step's contacts fill in one assignment."""

    com_pos: np.ndarray
    com_orn: np.ndarray
    com_lin: np.ndarray
    ang: np.ndarray
    jq: np.ndarray
    jv: np.ndarray
    feet: np.ndarray
    foot_com: np.ndarray
    foot_lin: np.ndarray
    foot_ang: np.ndarray
    tau: np.ndarray
    push: np.ndarray
    force: np.ndarray
    normal: np.ndarray
    point: np.ndarray
    fn: np.ndarray
    non_foot: np.ndarray
    base_touch: np.ndarray
    leg_floor: np.ndarray
    contact: np.ndarray
    n_states: int = 0

    @classmethod
    def empty(cls, n_steps: int, nj: int, nf: int) -> _Log:
        s1 = n_steps + 1
        contact = np.zeros((n_steps, nf, 10))  # force, normal, normal force, point
        return cls(
            com_pos=np.zeros((s1, 3)),
            com_orn=np.zeros((s1, 4)),
            com_lin=np.zeros((s1, 3)),
            ang=np.zeros((s1, 3)),
            jq=np.zeros((s1, nj)),
            jv=np.zeros((s1, nj)),
            feet=np.zeros((s1, nf, 3)),
            foot_com=np.zeros((s1, nf, 3)),
            foot_lin=np.zeros((s1, nf, 3)),
            foot_ang=np.zeros((s1, nf, 3)),
            tau=np.zeros((n_steps, nj)),
            push=np.zeros((n_steps, 3)),
            force=contact[..., 0:3],
            normal=contact[..., 3:6],
            point=contact[..., 7:10],
            fn=contact[..., 6],
            non_foot=np.zeros(n_steps, dtype=bool),
            base_touch=np.zeros(n_steps, dtype=bool),
            leg_floor=np.zeros(n_steps, dtype=bool),
            contact=contact,
        )

    def record_state(self, s: int, st: MeasuredState) -> None:
        """Row ``s`` of the state series."""
        self.jq[s], self.jv[s] = st.q[7:], st.v[6:]
        self.com_pos[s], self.com_orn[s] = st.base_pos, st.base_orn
        self.com_lin[s], self.ang[s] = st.base_lin, st.base_ang
        self.feet[s], self.foot_com[s] = st.feet, st.feet_com
        self.foot_lin[s], self.foot_ang[s] = st.feet_lin, st.feet_ang
        self.n_states = s + 1

    def record_contacts(self, row: int, contacts: StepContacts) -> None:
        """Row ``row`` of the contact series (the step from ``row`` to ``row + 1``)."""
        feet = contacts.feet
        if feet:
            self.contact[row, list(feet)] = [
                (*f.force, *f.normal, f.normal_force, *f.point) for f in feet.values()
            ]
        self.non_foot[row] = contacts.non_foot
        self.base_touch[row] = contacts.body
        self.leg_floor[row] = contacts.leg_floor


def _as_plan(plan: Mapping[str, Any] | MotionPlan) -> MotionPlan:
    if not isinstance(plan, MotionPlan):
        return plan_from_arrays(plan, whole_body=True)
    check_whole_body(plan)
    return plan


def _feet_extent(plan: MotionPlan) -> tuple[tuple[float, float], tuple[float, float]]:
    """x and y ranges of the plan's contact positions, for the debris field."""
    pts = plan.contact_positions.reshape(-1, 3)
    return (float(pts[:, 0].min()), float(pts[:, 0].max())), (
        float(pts[:, 1].min()),
        float(pts[:, 1].max()),
    )


def _initial_feet(robot: Any, plan: MotionPlan) -> np.ndarray:
    """Foot frame positions [n_f, 3] at the plan's first configuration (Pinocchio)."""
    import pinocchio as pin

    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, plan.q[0])
    names = plan.feet or robot.feet
    return np.array([data.oMf[robot.model.getFrameId(f)].translation for f in names])


class _FallRule:
    """The contact part of the fall rule (:func:`_rollout`), step by step: the body touching
    is a fall at once, a leg link other than a foot pressing on the floor one after
    ``scenario.fall_contact_time`` of consecutive steps (the fall's step is then the first)."""

    def __init__(self, log: _Log, scenario: ScenarioConfig) -> None:
        self._log = log
        self._leg_steps = max(1, int(round(scenario.fall_contact_time / scenario.sim_dt)))
        self._on_floor = 0  # consecutive steps with a leg link on the floor

    def touched(self, row: int) -> tuple[bool, int]:
        """Whether the body has touched by step ``row`` (inclusive), and the fall's step."""
        log = self._log
        self._on_floor = self._on_floor + 1 if log.leg_floor[row] else 0
        if log.base_touch[row]:
            return True, row + 1
        if self._on_floor >= self._leg_steps:
            return True, row + 2 - self._on_floor
        return False, row + 1


def _rollout(
    engine: Engine,
    controller: Controller,
    log: _Log,
    scenario: ScenarioConfig,
    push: Push,
    recorder: Any,
    torque_limits: np.ndarray,
) -> int | None:
    """Step the engine, filling ``log`` (sized for the trial's steps); returns the step at which
    the robot fell (or None).

    At every step the controller gets the measured state in Pinocchio's conventions and the
    feet's contact sensors: the feet whose ground normal force exceeded
    ``scenario.contact_force_min`` during the previous step (None at the first step). Its torques
    saturate at the joints' ``torque_limits`` [nj] (the model's effort limits: the motors cannot
    give more). A fall (:func:`robust_centroidal.metrics.is_fallen`) is a base too low or tilted,
    the body (the root link and the links welded to it) touching the floor or the debris, or a
    leg link other than a foot pressing on the floor for ``scenario.fall_contact_time``
    (:class:`_FallRule`).

    This is the loop that runs at every simulated millisecond: it is kept whole, in the order
    the physics happens (read, decide, act, step), with the per-step work in local variables.
    """
    n_steps = log.tau.shape[0]
    t = np.arange(n_steps) * scenario.sim_dt
    push_on = (t >= push.start) & (t < push.start + push.duration)
    log.push[push_on] = push.force
    push_force = list(push.force)
    max_tilt = np.radians(scenario.fall_tilt_deg)
    fn_min, fall_height = scenario.contact_force_min, scenario.fall_height
    ground_z = engine.ground_height
    rule = _FallRule(log, scenario)
    state, contacts, step = engine.state, engine.contacts, engine.step
    set_torques, apply_push = engine.set_torques, engine.push
    for s in range(n_steps):
        st = state()
        log.record_state(s, st)
        contact, fall_step, sensed = False, s, None
        if s > 0:
            log.record_contacts(s - 1, contacts())
            contact, fall_step = rule.touched(s - 1)
            sensed = log.fn[s - 1] > fn_min  # the feet's contact sensors
        pos, orn = st.base_pos, st.base_orn
        if M.is_fallen(pos[2] - ground_z, orn, fall_height, max_tilt, contact):
            return fall_step
        if recorder is not None and s % recorder.every == 0:
            recorder.capture(np.asarray(pos))
        tau = controller.torques(s, st.q, st.v, sensed)
        tau = np.clip(tau, -torque_limits, torque_limits)
        log.tau[s] = tau
        set_torques(tau)
        if push_on[s]:
            apply_push(push_force)
        step()
    st = state()
    log.record_state(n_steps, st)
    log.record_contacts(n_steps - 1, contacts())
    contact, fall_step = rule.touched(n_steps - 1)
    if M.is_fallen(st.base_pos[2] - ground_z, st.base_orn, fall_height, max_tilt, contact):
        return fall_step
    return None


@dataclass(frozen=True)
class _BaseFrame:
    """What the series need of the engine after it closed: its name, the floor height and the
    base inertial frame in the URDF base frame (position [3], quaternion (x, y, z, w) [4])."""

    engine: str
    ground_height: float
    inertial_pos: np.ndarray
    inertial_quat: np.ndarray


def _base_frames(log: _Log, frame: _BaseFrame) -> dict[str, np.ndarray]:
    """URDF base frame pose and base-origin velocity (world) from the logged inertial frame."""
    n = log.n_states
    quat = quat_multiply(log.com_orn[:n], quat_conjugate(frame.inertial_quat))
    offset = np.einsum("tij,j->ti", quat_to_matrix(quat), frame.inertial_pos)
    ang = log.ang[:n]
    return {
        "base_position": log.com_pos[:n] - offset,
        "base_orientation": quat,
        "base_linear_velocity": log.com_lin[:n] - np.cross(ang, offset),
        "base_angular_velocity": ang.copy(),
    }


def _knot_states(
    base: dict[str, np.ndarray], log: _Log, ratio: int, n_knots: int
) -> tuple[np.ndarray, np.ndarray]:
    """Pinocchio q [K, nq] and v [K, nv] (local base twist) at the knots reached."""
    idx = np.arange(n_knots) * ratio
    quat = base["base_orientation"][idx]
    rot_t = np.swapaxes(quat_to_matrix(quat), -1, -2)
    q = np.hstack([base["base_position"][idx], quat, log.jq[idx]])
    v_lin = np.einsum("tij,tj->ti", rot_t, base["base_linear_velocity"][idx])
    v_ang = np.einsum("tij,tj->ti", rot_t, base["base_angular_velocity"][idx])
    v = np.hstack([v_lin, v_ang, log.jv[idx]])
    return q, v


def _metrics(
    series: dict[str, np.ndarray], scenario: ScenarioConfig, fell_step: int | None, plan: MotionPlan
) -> dict[str, Any]:
    dt = scenario.sim_dt
    contact = series["in_contact"]
    normals = series["contact_normals"]
    ncs = series["slip_ncs"]
    skip = int(round(scenario.ratio_skip_time / dt))
    tracking = series["tracking_errors"]
    return {
        "fell": fell_step is not None,
        "fall_time": float(fell_step * dt) if fell_step is not None else None,
        "slippage": float(series["slip_increments"].sum()),
        "slippage_outside_push": M.slippage_outside(
            series["slip_increments"],
            M.push_window(series["push_force"], dt, scenario.push_recovery_time),
        ),
        "slip_deviation_integral": float(series["slip_displacements"].sum() * dt),
        "slip_ncs_final": float(ncs[-1]) if ncs.size else 0.0,
        "tracking_cost": float(tracking.sum()),
        "tracking_ncs_final": float(series["tracking_ncs"][-1]) if tracking.size else 0.0,
        "max_tangential_ratio": M.max_tangential_ratio(
            series["contact_forces"][skip:], normals[skip:], scenario.contact_force_min
        ),
        "slip_time": M.slip_time(
            series["slip_velocities"], contact, dt, scenario.slip_speed, normals
        ),
        "non_foot_contact": bool(series["non_foot_contact"].any()),
        "floor_violation_rate": M.floor_violation_rate(
            series.get("commanded_forces"), series.get("contact"), scenario.friction
        ),
        "n_steps": int(contact.shape[0]),
        "knots_tracked": int(series["knot_times"].size),
        "knots_planned": plan.n_intervals + 1,
    }


def _series(
    log: _Log,
    frame: _BaseFrame,
    model: Any,
    plan: MotionPlan,
    ratio: int,
    scenario: ScenarioConfig,
) -> dict[str, np.ndarray]:
    """Time series in the documented conventions, with the slip and tracking metrics."""
    n = log.n_states
    dt = scenario.sim_dt
    series = _base_frames(log, frame)
    series["t"] = np.arange(n) * dt
    series["joint_positions"] = log.jq[:n]
    series["joint_velocities"] = log.jv[:n]
    series["feet_positions"] = log.feet[:n]
    series["feet_com_positions"] = log.foot_com[:n]
    series["feet_linear_velocities"] = log.foot_lin[:n]
    series["feet_angular_velocities"] = log.foot_ang[:n]
    steps = n - 1
    part = np.ascontiguousarray  # the contact series from their views of log.contact
    fn = part(log.fn[:steps])
    normals = part(log.normal[:steps])
    norm = np.linalg.norm(normals, axis=-1, keepdims=True)
    series["joint_torques"] = log.tau[:steps]
    series["push_force"] = log.push[:steps]
    series["contact_forces"] = part(log.force[:steps])
    series["contact_normals"] = np.divide(normals, norm, out=np.zeros_like(normals), where=norm > 0)
    series["contact_points"] = part(log.point[:steps])
    contact = fn > scenario.contact_force_min
    series["in_contact"] = contact
    series["non_foot_contact"] = log.non_foot[:steps]
    series["body_contact"] = log.base_touch[:steps]
    series["leg_floor_contact"] = log.leg_floor[:steps]
    slip_vel = M.slip_velocities(
        log.foot_lin[1:n],
        log.foot_ang[1:n],
        log.foot_com[: n - 1],
        series["contact_points"],
        series["contact_normals"],
    )
    series["slip_velocities"] = np.where(contact[..., None], slip_vel, 0.0)
    series["slip_increments"] = M.slip_increments(slip_vel, contact, dt)
    series["slip_displacements"] = M.slip_displacements(slip_vel, contact, dt)
    series["feet_displacements"] = M.frame_displacements(series["feet_positions"][1:], contact)
    series["slip_ncs"] = M.normalized_cumulative_sum(series["slip_displacements"].sum(axis=1), dt)
    n_knots = min(steps // ratio + 1, plan.n_intervals + 1)
    q_k, v_k = _knot_states(series, log, ratio, n_knots)
    series["knot_times"] = np.arange(n_knots) * plan.dt
    series["q_knots"], series["v_knots"] = q_k, v_k
    series["centroidal"] = centroidal_states(model, q_k, v_k)
    series["plan_centroidal"] = plan.centroidal[:n_knots]
    series["tracking_errors"] = M.tracking_errors(
        series["centroidal"], series["plan_centroidal"], scenario.tracking_weights
    )
    series["tracking_ncs"] = M.normalized_cumulative_sum(series["tracking_errors"], plan.dt)
    return series


def _draws(
    plan: MotionPlan, robot: Any, scenario: ScenarioConfig, seed: int
) -> tuple[Push, tuple[DebrisPiece, ...]]:
    """The push and the debris of trial ``seed`` (boxes near the first stance left out)."""
    push_rng, debris_rng = trial_streams(seed)
    push = draw_push(push_rng, scenario, plan.duration)
    x_range, y_range = _feet_extent(plan)
    debris = draw_debris(debris_rng, scenario, x_range, y_range)
    return push, clear_of(debris, _initial_feet(robot, plan), scenario.debris_clearance)


def _simulate(
    world: WorldSpec,
    controller: Controller,
    log: _Log,
    push: Push,
    video_path: str | Path | None,
    video: VideoConfig | None,
) -> tuple[int | None, _BaseFrame]:
    """Open the scenario's engine, roll out into ``log`` and close the engine and the video
    (written with the frames taken so far even when the rollout fails). Returns the fall's step
    (or None) and what the series need of the engine."""
    with contextlib.ExitStack() as stack:
        engine = open_engine(world.scenario.engine, world)
        stack.callback(engine.close)
        recorder = None
        if video_path is not None:
            recorder = engine.recorder(video_path, video or VideoConfig())
            stack.callback(recorder.close)
        limits = world.robot.torque_limits
        fell_step = _rollout(engine, controller, log, world.scenario, push, recorder, limits)
        frame = _BaseFrame(
            engine.name, engine.ground_height, engine.inertial_pos, engine.inertial_quat
        )
    return fell_step, frame


def run_trial(
    plan: Mapping[str, Any] | MotionPlan,
    scenario: ScenarioConfig,
    seed: int,
    video_path: str | Path | None = None,
    gui: bool = False,
    video: VideoConfig | None = None,
    controller: ControllerSpec | None = None,
) -> TrialResult:
    """Simulate one trial of ``plan`` in ``scenario`` with the push and debris drawn from ``seed``.

    A fresh world of ``scenario.engine`` (:mod:`.engine`; PyBullet: DIRECT unless ``gui``) is
    built and closed at the end. The robot starts at ``q[0]``, ``v[0]``; ``controller``
    (default: ``pd``, eq. (19) with the scenario's gains) is set up from the plan and gives the
    joint torques at every ``scenario.sim_dt``; its step log joins the series and its metrics
    the trial's; a fall (see :func:`_rollout`) stops the trial and is reported as
    ``metrics['fell']`` with ``fall_time``, never raised; ``non_foot_contact`` says whether a
    link other than a foot pressed on anything.

    Raises:
        PlanFileError: the plan's shapes do not fit the robot.
        ConfigError: a scenario setting the engine cannot simulate.
        SimulationError: the engine cannot build the world or write the video.
    """
    from ..robot.model import load_robot

    plan = _as_plan(plan)
    robot = load_robot(plan.robot)
    if plan.q.shape[1] != robot.model.nq:
        raise PlanFileError(
            f"plan q has {plan.q.shape[1]} columns, robot {plan.robot} has nq={robot.model.nq}"
        )
    push, debris = _draws(plan, robot, scenario, seed)
    ratio = steps_per_knot(plan.dt, scenario.sim_dt)
    n_steps = plan.n_intervals * ratio + int(round(scenario.extra_time / scenario.sim_dt))
    spec = controller if controller is not None else Pd(kp=scenario.kp, kd=scenario.kd)
    ctrl = spec.setup(FeedbackReference.from_plan(plan), robot, scenario.sim_dt, n_steps)
    world = WorldSpec(
        robot=robot,
        feet=tuple(plan.feet) if plan.feet else tuple(robot.feet),
        joints=tuple(actuated_joint_names(robot.model)),
        scenario=scenario,
        debris=debris,
        q0=plan.q[0],
        v0=plan.v[0],
        visual=video_path is not None,
        gui=gui,
    )
    log = _Log.empty(n_steps, len(world.joints), len(world.feet))
    fell_step, frame = _simulate(world, ctrl, log, push, video_path, video)
    series = _series(log, frame, robot.model, plan, ratio, scenario)
    series.update(ctrl.step_log())
    metrics = _metrics(series, scenario, fell_step, plan)
    metrics.update(ctrl.trial_metrics())
    return TrialResult(
        seed=int(seed),
        scenario=scenario,
        push=push,
        debris=debris,
        ground_height=frame.ground_height,
        plan_dt=plan.dt,
        series=series,
        metrics=metrics,
        controller={**spec.to_dict(), **ctrl.meta()},
        source=plan_source(plan),
        engine=frame.engine,
    )


def save_trial(result: TrialResult, path: str | Path) -> Path:
    """Write the time series and ``meta`` (JSON: seed, scenario, draws, metrics, version) to npz."""
    return save_trial_file(result.series, result.meta(), path)
