"""The MuJoCo engine of a trial (:class:`~robust_centroidal.sim.engine.Engine`).

The model is :mod:`.mujoco_model`'s: the robot from its URDF, the floor and the debris. A step
is MuJoCo's ``mj_step`` split in two (``mj_step2`` then ``mj_step1`` of the next state), so that
between steps the kinematics, velocities and collisions of the current state are up to date
(MuJoCo's own pattern for control) and the contact forces of the step just taken are read
before the next collision pass replaces them.

Conventions (see :mod:`.engine`): MuJoCo's free joint holds the root link's frame position, its
quaternion (w, x, y, z), the WORLD linear velocity of the frame origin and the LOCAL angular
velocity; Pinocchio's base velocity is LOCAL in both parts. The base is reported by the root
body's CoM and the URDF base frame's orientation (``inertial_quat`` is the identity). A
contact's normal points from its first geom to its second; MuJoCo reports the point midway
between the two surfaces, ``dist`` apart (negative: penetration): the point on the foot is half
``dist`` from it along the normal that points to the robot.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from ..errors import SimulationError
from .engine import FootSums, MeasuredState, StepContacts, WorldSpec
from .mujoco_model import (
    CONTACT,
    MujocoContact,
    add_debris,
    add_floor,
    compile_spec,
    import_mujoco,
    robot_model_spec,
)

#: Kinds of geoms that are not a foot: the body (the root link and the links welded to it),
#: another robot link, the world (the floor and the debris).
_BODY, _LEG, _WORLD = -1, -2, -3
_NO_CONTACT = StepContacts({}, False, False, False)


def _set_qpos(data: Any, joint_qpos: Any, q: np.ndarray) -> None:
    """Write a Pinocchio configuration [nq] into ``data.qpos``."""
    data.qpos[0:3] = q[0:3]
    data.qpos[3:7] = (q[6], q[3], q[4], q[5])
    data.qpos[joint_qpos] = q[7:]


@functools.lru_cache(maxsize=16)
def nominal_ground_height(
    robot: Any, feet: tuple[str, ...], joints: tuple[str, ...], contact: MujocoContact
) -> float:
    """Height of the lowest point of the foot spheres at the robot's nominal stance
    ``robot.q0`` [m] (negative: below the planners' z = 0), from MuJoCo's kinematics of the
    robot alone. Cached per robot."""
    mujoco = import_mujoco()

    model = compile_spec(robot_model_spec(robot, feet, joints, 1e-3, contact))
    data = mujoco.MjData(model)
    _set_qpos(data, [model.joint(n).qposadr[0] for n in joints], robot.q0)
    mujoco.mj_kinematics(model, data)
    foot_bodies = [model.body(f).id for f in feet]
    geoms = np.flatnonzero(np.isin(model.geom_bodyid, foot_bodies))
    return float(np.min(data.geom_xpos[geoms, 2] - model.geom_size[geoms, 0]))


class MujocoEngine:
    """One trial's MuJoCo world (see the module docstring)."""

    name = "mujoco"

    def __init__(self, world: WorldSpec, contact: MujocoContact = CONTACT) -> None:
        mujoco = import_mujoco()

        if world.gui:
            raise SimulationError("the mujoco engine has no window (gui): use pybullet")
        self._mj = mujoco
        robot, scenario = world.robot, world.scenario
        dt = scenario.sim_dt
        spec = robot_model_spec(robot, world.feet, world.joints, dt, contact, world.visual)
        self.ground_height = nominal_ground_height(robot, world.feet, world.joints, contact)
        add_floor(spec, self.ground_height, scenario.friction, contact)
        add_debris(spec, world.debris, self.ground_height, scenario.friction, contact)
        self.model = model = compile_spec(spec)
        self.data = mujoco.MjData(model)
        self._index(world)
        self.inertial_pos = model.body_ipos[self._base].copy()
        self.inertial_quat = np.array([0.0, 0.0, 0.0, 1.0])
        self._reset(world.q0, world.v0)
        self._contacts = _NO_CONTACT
        self._fn_min = float(scenario.contact_force_min)
        #: MuJoCo resets a state it finds non-finite to the model's qpos0 (time 0 again), and
        #: zeroes non-finite controls: such a trial has diverged, as PyBullet's would, and its
        #: base height then reads NaN (a fall).
        self.diverged = False

    def _index(self, world: WorldSpec) -> None:
        """Addresses of the joints, bodies and geoms the engine reads."""
        model, mj = self.model, self._mj
        body = {model.body(b).name: b for b in range(model.nbody)}
        try:
            joints = [model.joint(name) for name in world.joints]
            self._feet = np.array([body[f] for f in world.feet])
        except KeyError as exc:
            raise SimulationError(f"the MuJoCo model lacks {exc}") from None
        self._qpos = np.array([j.qposadr[0] for j in joints])
        self._qvel = np.array([j.dofadr[0] for j in joints])
        self._q_order = np.concatenate([[0, 1, 2, 4, 5, 6, 3], self._qpos])
        self._v_order = np.concatenate([np.arange(6), self._qvel])
        self._actuators = np.array(
            [mj.mj_name2id(model, mj.mjtObj.mjOBJ_ACTUATOR, f"{n}_motor") for n in world.joints]
        )
        self._base = int(model.jnt_bodyid[0])
        self._bodies = np.concatenate([[self._base], self._feet])
        self._body_list = self._bodies.tolist()
        self._velocities = np.zeros((len(self._bodies), 6))
        self._obj_body = int(mj.mjtObj.mjOBJ_BODY)
        welded = {body[n] for n in world.robot.base_links if n in body} | {self._base}
        slot = {b: i for i, b in enumerate(self._feet.tolist())}
        kind = np.full(model.ngeom, _WORLD)  # per geom: foot slot (>= 0) or a kind of link
        for g in range(model.ngeom):
            b = int(model.geom_bodyid[g])
            if b != 0:
                kind[g] = slot.get(b, _BODY if b in welded else _LEG)
        self._kinds = kind.tolist()
        self._floor = mj.mj_name2id(model, mj.mjtObj.mjOBJ_GEOM, "floor")

    def _reset(self, q: np.ndarray, v: np.ndarray) -> None:
        """Set the state to Pinocchio's q [nq], v [nv] and compute its kinematics."""
        model, data = self.model, self.data
        self._mj.mj_resetData(model, data)
        _set_qpos(data, self._qpos, q)
        rot = np.empty(9)
        self._mj.mju_quat2Mat(rot, data.qpos[3:7])
        data.qvel[0:3] = rot.reshape(3, 3) @ v[0:3]
        data.qvel[3:6] = v[3:6]
        data.qvel[self._qvel] = v[6:]
        self._mj.mj_step1(model, data)

    def state(self) -> MeasuredState:
        mj, model, data, base = self._mj, self.model, self.data, self._base
        qpos, qvel = data.qpos, data.qvel
        q = qpos[self._q_order]  # Pinocchio's order: quaternion (x, y, z, w), its joints
        v = qvel[self._v_order]
        v[0:3] = data.xmat[base].reshape(3, 3).T @ qvel[0:3]  # world -> local
        vel = self._velocities  # (angular, linear at the CoM) of the base, then of the feet
        for row, body in zip(vel, self._body_list, strict=True):
            mj.mj_objectVelocity(model, data, self._obj_body, body, row, 0)
        points = data.xipos[self._bodies]
        base_pos = points[0] if not self.diverged else np.full(3, np.nan)
        return MeasuredState(
            q=q,
            v=v,
            base_pos=base_pos,
            base_orn=q[3:7],
            base_lin=vel[0, 3:6].copy(),
            base_ang=vel[0, 0:3].copy(),
            feet=data.xpos[self._feet],
            feet_com=points[1:],
            feet_lin=vel[1:, 3:6].copy(),
            feet_ang=vel[1:, 0:3].copy(),
        )

    def contacts(self) -> StepContacts:
        return self._contacts

    def _read_contacts(self) -> StepContacts:
        """Sum the forces of the step just taken per foot (see :mod:`.engine`). With the
        elliptic cone a contact's first three constraint forces are its force in the contact
        frame (normal, then the two tangents). Plain Python floats: a step has a few contacts,
        and numpy's per-call cost would exceed the work."""
        data = self.data
        n = data.ncon
        if n == 0:
            return _NO_CONTACT
        contact = data.contact
        geoms, frames = contact.geom.tolist(), contact.frame.tolist()
        points, dists = contact.pos.tolist(), contact.dist.tolist()
        addresses, efc = contact.efc_address.tolist(), data.efc_force.tolist()
        kinds, floor, fn_min = self._kinds, self._floor, self._fn_min
        sums = FootSums()
        non_foot = body = leg_floor = False
        for i in range(n):
            g1, g2 = geoms[i]
            kind, sign, other = kinds[g1], -1.0, g2
            if kind == _WORLD:  # the force of geom 1 on geom 2 is +f
                kind, sign, other = kinds[g2], 1.0, g1
            a = addresses[i]
            f_n, f_1, f_2 = efc[a : a + 3] if a >= 0 else (0.0, 0.0, 0.0)
            if kind < 0:
                if kind != _WORLD and f_n > fn_min:
                    non_foot = True
                    body = body or kind == _BODY
                    leg_floor = leg_floor or (kind == _LEG and other == floor)
                continue
            nx, ny, nz, ax, ay, az, bx, by, bz = frames[i]
            normal = (sign * nx, sign * ny, sign * nz)
            half = 0.5 * dists[i]
            px, py, pz = points[i]
            point = (px + half * normal[0], py + half * normal[1], pz + half * normal[2])
            sums.add(kind, f_n, normal, sign * f_1, (ax, ay, az), sign * f_2, (bx, by, bz), point)
        return sums.contacts(non_foot, body, leg_floor)

    def set_torques(self, tau: np.ndarray) -> None:
        if not math.isfinite(float(tau.sum())):
            self.diverged = True  # (MuJoCo would zero them with a warning and go on)
            tau = np.zeros_like(tau)
        self.data.ctrl[self._actuators] = tau

    def push(self, force: Sequence[float]) -> None:
        self.data.xfrc_applied[self._base, 0:3] = force

    def step(self) -> None:
        mj, model, data = self._mj, self.model, self.data
        time = data.time
        mj.mj_step2(model, data)
        self._contacts = self._read_contacts()
        data.xfrc_applied[self._base] = 0.0
        mj.mj_step1(model, data)
        if data.time <= time:  # reset: the state was not finite
            self.diverged = True

    def recorder(self, path: Any, config: Any) -> Any:
        from .mujoco_video import MujocoVideoRecorder

        return MujocoVideoRecorder(self.model, self.data, path, config, self.model.opt.timestep)

    def close(self) -> None:
        """Nothing to release: the model and data are freed with the engine."""
