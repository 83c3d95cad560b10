"""The PyBullet engine of a trial (:class:`~robust_centroidal.sim.engine.Engine`): a fresh
DIRECT client (GUI on request) with the world of :mod:`.world`.

The reads run at every step and use plain Python floats (PyBullet returns tuples); the client's
functions they call are bound once (a ``Client`` attribute costs a lookup and a partial).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from .engine import FootSums, MeasuredState, StepContacts, WorldSpec
from .video import VideoRecorder
from .world import (
    add_debris,
    add_floor,
    connect,
    ground_offset,
    load_robot_body,
    pinocchio_base_state,
    reset_robot,
)


class PyBulletEngine:
    """One trial's PyBullet world. The floor sits where it touches the lowest foot at the
    nominal stance (:func:`~.world.ground_offset`); the robot starts at ``world.q0, v0``."""

    name = "pybullet"

    def __init__(self, world: WorldSpec) -> None:
        robot, scenario = world.robot, world.scenario
        self.client = client = connect(robot.gravity, world.gui)
        try:
            client.setTimeStep(scenario.sim_dt)
            visual = world.visual or world.gui
            self.robot = handles = load_robot_body(
                client,
                robot.urdf_path,
                list(world.joints),
                list(world.feet),
                visual=visual,
                links_without_inertia=robot.links_without_inertia,
                base_links=robot.base_links,
            )
            # The planners' floor z = 0 is where the feet are at the nominal stance q0.
            reset_robot(client, handles, robot.q0, np.zeros(robot.model.nv))
            self.ground_height = ground_offset(client, handles)
            reset_robot(client, handles, world.q0, world.v0)
            self._floor = add_floor(client, self.ground_height, scenario, visual=visual)
            add_debris(client, world.debris, self.ground_height, scenario, visual=visual)
        except BaseException:
            client.disconnect()
            raise
        self.inertial_pos = handles.inertial_pos
        self.inertial_quat = handles.inertial_quat
        self._dt = scenario.sim_dt
        self._fn_min = scenario.contact_force_min
        self._body = handles.body
        self._joints, self._feet = list(handles.joints), list(handles.feet)
        self._slot = {link: i for i, link in enumerate(self._feet)}
        self._base_links = frozenset(handles.base_links)
        self._joint_states, self._link_states = client.getJointStates, client.getLinkStates
        self._base_pose = client.getBasePositionAndOrientation
        self._base_velocity = client.getBaseVelocity
        self._contact_points = client.getContactPoints
        self._motor_control, self._torque_mode = (
            client.setJointMotorControlArray,
            client.TORQUE_CONTROL,
        )
        self._step = client.stepSimulation

    def state(self) -> MeasuredState:
        body = self._body
        states = self._joint_states(body, self._joints)
        pos, orn = self._base_pose(body)
        lin, ang = self._base_velocity(body)
        qb, vb = pinocchio_base_state(self.robot, pos, orn, lin, ang)
        links = self._link_states(
            body, self._feet, computeLinkVelocity=1, computeForwardKinematics=1
        )
        # one conversion: link frame origin, CoM, CoM velocity, angular velocity [4, n_f, 3]
        feet = np.array([ls[k] for k in (4, 0, 6, 7) for ls in links]).reshape(4, -1, 3)
        return MeasuredState(
            q=np.array(qb + [st[0] for st in states]),
            v=np.array(vb + [st[1] for st in states]),
            base_pos=pos,
            base_orn=orn,
            base_lin=lin,
            base_ang=ang,
            feet=feet[0],
            feet_com=feet[1],
            feet_lin=feet[2],
            feet_ang=feet[3],
        )

    def contacts(self) -> StepContacts:
        """The force of contact point j on the robot (body A) is ``f_n n + f_1 d_1 + f_2 d_2``
        (Bullet's normal on B, pointing to A, and its two lateral friction directions); its
        point is on A (the foot surface)."""
        body, slots, fn_min = self._body, self._slot, self._fn_min
        sums = FootSums()
        non_foot = touch = leg_floor = False
        for pt in self._contact_points(bodyA=body):
            slot = slots.get(pt[3], -1) if pt[1] == body else -1
            f_n = pt[9]
            if slot < 0:
                if f_n > fn_min:
                    non_foot = True
                    if pt[3] in self._base_links:
                        touch = True
                    elif pt[2] == self._floor:
                        leg_floor = True
                continue
            sums.add(slot, f_n, pt[7], pt[10], pt[11], pt[12], pt[13], pt[5])
        return sums.contacts(non_foot, touch, leg_floor)

    def set_torques(self, tau: np.ndarray) -> None:
        self._motor_control(self._body, self._joints, self._torque_mode, forces=tau.tolist())

    def push(self, force: Sequence[float]) -> None:
        client = self.client
        pos, _ = client.getBasePositionAndOrientation(self._body)
        client.applyExternalForce(self._body, -1, list(force), pos, client.WORLD_FRAME)

    def step(self) -> None:
        self._step()

    def recorder(self, path: Any, config: Any) -> VideoRecorder:
        return VideoRecorder(self.client, path, config, self._dt)

    def close(self) -> None:
        self.client.disconnect()
