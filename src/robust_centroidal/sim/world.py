"""The PyBullet world of one trial: a fresh client, the floor, the debris and the robot.

Ground height. The Solo12 URDF has no foot sphere: the foot collision is a mesh (a ball of radius
0.016 m around the foot frame, flattened to +-8 mm across) and Bullet adds a collision margin of
about 1 mm, so the foot touches the floor 0.0171 m below the foot frame. The planners put the foot
frames at z = 0 at the nominal stance ``RobotModel.q0``. Instead of shifting the robot (and every
plan coordinate), the floor is lowered: :func:`ground_offset` measures, with Bullet's own
closest-point query at ``q0``, how far the lowest foot reaches below z = 0 (-0.0171 m for Solo12),
and the floor plane is placed at that height, so that the robot standing at ``q0`` is exactly in
contact. World x, y, z and all plan quantities are unchanged; only the floor (and the debris on
it) sits at ``z = ground_height`` < 0. A plan whose first configuration has its feet above z = 0
starts that high above the floor.

Friction. Bullet combines the lateral friction of two touching bodies as their product. Every link
of the robot gets lateral friction 1 and the floor and debris get ``mu``, so each contact has
friction ``mu`` whatever the URDF says (it gives the feet 1.0 already).

Inertias. The robot is loaded with ``URDF_USE_INERTIA_FROM_FILE``: without it Bullet replaces the
URDF's inertia tensors by those of the collision shapes (Solo12's base would get 0.0052 instead of
0.0058 kg m^2 about x). Bullet keeps every URDF link, fixed joints included, as a link of its
multibody; Pinocchio merges the links welded by fixed joints into one body per joint. The
simulated rigid body of a joint (its link and the links welded to it) therefore has the mass,
CoM and inertia of Pinocchio's ``model.inertias[joint]`` when every link's own inertial is
loaded as written, which ``tests/test_robots.py`` checks for every robot. Two URDF features break
that:

* a link without ``<inertial>`` (A1's root link ``base``): Pinocchio gives it no mass, Bullet
  1 kg and a unit inertia tensor (1 kg m^2, 60 times the A1 trunk's). Such links
  (``RobotModel.links_without_inertia``) get :data:`MASSLESS_LINK_MASS` and a zero inertia here
  (a mass of 0 would make the root link static);
* ANYmal's and Go1's root link ``base`` is a placeholder (their real base inertia sits on a link
  welded to it, ``base_inertia`` / ``trunk``) with mass 1e-6 kg and all six tensor entries 1e-6,
  a singular tensor; Bullet rejects it ("Bad inertia tensor properties, setting inertia to zero
  for link: base") and uses a zero tensor. That changes the base body's inertia by 3e-6 kg m^2
  only: the warning is harmless.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..config.scenario import ScenarioConfig
from ..errors import SimulationError
from ..robot.kinematics import quat_multiply, quat_to_matrix
from .disturbance import DebrisPiece

#: How far below a foot the closest-point query looks for the floor when measuring the offset [m].
_PROBE_DISTANCE = 1.0
#: Half extent of the (visual only) floor tile drawn for videos [m].
FLOOR_VISUAL_HALF_EXTENT = 20.0
#: Colours (RGBA) of the floor and the debris in videos.
FLOOR_COLOR = [0.55, 0.6, 0.65, 1.0]
DEBRIS_COLOR = [0.6, 0.4, 0.2, 1.0]
#: Mass given to a URDF link without inertial [kg]: the placeholder mass example-robot-data's own
#: placeholder root links carry (Bullet makes a root link of mass 0 static).
MASSLESS_LINK_MASS = 1e-6


@dataclass(frozen=True)
class RobotHandles:
    """Indices of the robot in its PyBullet client.

    Attributes:
        body: body unique id.
        joints: PyBullet joint index of each actuated joint, in Pinocchio's velocity order [nj].
        feet: PyBullet link index of each foot, in the plan's foot order [n_f].
        inertial_pos: position of the base inertial frame in the URDF base frame [3].
        inertial_quat: its orientation (x, y, z, w) [4]. PyBullet reports and resets the base by
            its inertial frame; Pinocchio uses the URDF base frame.
        base_links: PyBullet link indices of the robot's body: the root (-1) and the links
            welded to it.
    """

    body: int
    joints: tuple[int, ...]
    feet: tuple[int, ...]
    inertial_pos: np.ndarray
    inertial_quat: np.ndarray
    base_links: tuple[int, ...] = (-1,)


class Client:
    """One PyBullet physics client: ``client.f(...)`` calls ``pybullet.f(..., physicsClientId=id)``.

    Constants (``client.GEOM_BOX``) pass through. Unlike ``pybullet_utils.bullet_client`` it
    connects without an ``options`` string, which makes PyBullet print to stdout.
    """

    def __init__(self, gui: bool = False) -> None:
        import pybullet

        self._pb = pybullet
        self.id = pybullet.connect(pybullet.GUI if gui else pybullet.DIRECT)
        if self.id < 0:
            raise SimulationError("cannot start a PyBullet physics client")

    def __getattr__(self, name: str) -> Any:
        attr = getattr(self._pb, name)
        if callable(attr):
            return functools.partial(attr, physicsClientId=self.id)
        return attr

    def disconnect(self) -> None:
        """End the client (idempotent)."""
        if self.id >= 0:
            self._pb.disconnect(physicsClientId=self.id)
            self.id = -1


def connect(gravity: np.ndarray, gui: bool = False) -> Client:
    """A fresh PyBullet client (DIRECT by default) with the robot model's gravity [3]."""
    client = Client(gui)
    client.setGravity(*map(float, gravity))
    return client


def load_robot_body(
    client: Any,
    urdf_path: str,
    joint_names: list[str],
    feet: list[str],
    visual: bool = False,
    links_without_inertia: Sequence[str] = (),
    base_links: Sequence[str] = (),
) -> RobotHandles:
    """Load the URDF, disable the default velocity motors, and map joints and feet by name.

    Args:
        joint_names: Pinocchio's actuated joint names in velocity order.
        feet: foot frame names, which are the URDF's foot link names.
        visual: load the visual meshes too (only needed to render).
        links_without_inertia: URDF links without ``<inertial>``; they get
            :data:`MASSLESS_LINK_MASS` and no rotational inertia, as in Pinocchio (see the
            module docstring).
        base_links: URDF links welded to the base (``RobotModel.base_links``); the root link
            is always one.
    """
    flags = client.URDF_USE_INERTIA_FROM_FILE
    if not visual:
        flags |= client.URDF_IGNORE_VISUAL_SHAPES
    try:
        body = client.loadURDF(urdf_path, useFixedBase=False, flags=flags)
    except Exception as exc:  # pybullet raises a bare error without the path
        raise SimulationError(f"PyBullet cannot load the URDF {urdf_path}: {exc}") from None
    by_joint: dict[str, int] = {}
    by_link: dict[str, int] = {}
    for j in range(client.getNumJoints(body)):
        info = client.getJointInfo(body, j)
        by_joint[info[1].decode()] = j
        by_link[info[12].decode()] = j
    missing = [n for n in joint_names if n not in by_joint] + [f for f in feet if f not in by_link]
    if missing:
        raise SimulationError(f"URDF {urdf_path} lacks joints/links named {missing}")
    joints = tuple(by_joint[n] for n in joint_names)
    client.setJointMotorControlArray(
        body, list(joints), client.VELOCITY_CONTROL, forces=[0.0] * len(joints)
    )
    for link in range(-1, client.getNumJoints(body)):
        client.changeDynamics(body, link, lateralFriction=1.0)
    all_links = {client.getBodyInfo(body)[0].decode(): -1, **by_link}
    for name in set(links_without_inertia) & set(all_links):
        client.changeDynamics(
            body, all_links[name], mass=MASSLESS_LINK_MASS, localInertiaDiagonal=[0.0] * 3
        )
    dyn = client.getDynamicsInfo(body, -1)
    welded = {-1} | {all_links[n] for n in base_links if n in all_links}
    return RobotHandles(
        body=body,
        joints=joints,
        feet=tuple(by_link[f] for f in feet),
        inertial_pos=np.array(dyn[3], dtype=float),
        inertial_quat=np.array(dyn[4], dtype=float),
        base_links=tuple(sorted(welded)),
    )


def reset_robot(client: Any, robot: RobotHandles, q: np.ndarray, v: np.ndarray) -> None:
    """Set the robot to a Pinocchio configuration q [nq] and velocity v [nv] (local base twist)."""
    rot = quat_to_matrix(q[3:7])
    com_offset = rot @ robot.inertial_pos
    client.resetBasePositionAndOrientation(
        robot.body, q[:3] + com_offset, quat_multiply(q[3:7], robot.inertial_quat)
    )
    omega = rot @ v[3:6]
    lin = rot @ v[:3] + np.cross(omega, com_offset)
    client.resetBaseVelocity(robot.body, lin, omega)
    for k, j in enumerate(robot.joints):
        client.resetJointState(robot.body, j, q[7 + k], v[6 + k])


def pinocchio_base_state(
    robot: RobotHandles,
    pos: tuple[float, ...],
    orn: tuple[float, ...],
    lin: tuple[float, ...],
    ang: tuple[float, ...],
) -> tuple[list[float], list[float]]:
    """The inverse of :func:`reset_robot` for the base: Pinocchio's base ``q[:7]`` (URDF base
    frame position, quaternion (x, y, z, w)) and ``v[:6]`` (LOCAL linear and angular velocity)
    from PyBullet's base inertial-frame pose and world velocities (one step, plain floats; the
    lists join the joints' before one conversion)."""
    ix, iy, iz, iw = robot.inertial_quat.tolist()
    ax, ay, az, aw = orn
    # orn * conj(inertial_quat)
    x = -aw * ix + ax * iw - ay * iz + az * iy
    y = -aw * iy + ax * iz + ay * iw - az * ix
    z = -aw * iz - ax * iy + ay * ix + az * iw
    w = aw * iw + ax * ix + ay * iy + az * iz
    # rotation matrix of (x, y, z, w), rows r0, r1, r2
    r00, r01, r02 = 1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)
    r10, r11, r12 = 2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)
    r20, r21, r22 = 2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)
    px, py, pz = robot.inertial_pos.tolist()
    ox = r00 * px + r01 * py + r02 * pz  # offset of the inertial frame, world
    oy = r10 * px + r11 * py + r12 * pz
    oz = r20 * px + r21 * py + r22 * pz
    wx, wy, wz = ang
    vx = lin[0] - (wy * oz - wz * oy)  # velocity of the base origin, world
    vy = lin[1] - (wz * ox - wx * oz)
    vz = lin[2] - (wx * oy - wy * ox)
    q = [pos[0] - ox, pos[1] - oy, pos[2] - oz, x, y, z, w]
    v = [
        r00 * vx + r10 * vy + r20 * vz,
        r01 * vx + r11 * vy + r21 * vz,
        r02 * vx + r12 * vy + r22 * vz,
        r00 * wx + r10 * wy + r20 * wz,
        r01 * wx + r11 * wy + r21 * wz,
        r02 * wx + r12 * wy + r22 * wz,
    ]
    return q, v


def ground_offset(client: Any, robot: RobotHandles) -> float:
    """Height of the lowest foot collision point below z = 0 at the current configuration [m].

    Uses a temporary floor at z = 0 and Bullet's closest points (margin included); returns the
    (negative) height at which a floor touches the lowest foot.
    """
    shape = client.createCollisionShape(client.GEOM_PLANE)
    probe = client.createMultiBody(0.0, shape)
    client.performCollisionDetection()
    distances = []
    for link in robot.feet:
        points = client.getClosestPoints(robot.body, probe, _PROBE_DISTANCE, link, -1)
        if not points:
            raise SimulationError("a foot is more than 1 m from the floor at the first knot")
        distances.append(min(pt[8] for pt in points))
    client.removeBody(probe)
    return float(min(distances))


def add_floor(client: Any, height: float, scenario: ScenarioConfig, visual: bool) -> int:
    """Static floor plane at z = ``height`` with friction ``scenario.friction``."""
    shape = client.createCollisionShape(client.GEOM_PLANE)
    vis = -1
    if visual:
        half = FLOOR_VISUAL_HALF_EXTENT
        vis = client.createVisualShape(
            client.GEOM_BOX,
            halfExtents=[half, half, 1e-3],
            visualFramePosition=[0.0, 0.0, -1e-3],
            rgbaColor=FLOOR_COLOR,
        )
    floor = client.createMultiBody(0.0, shape, vis, basePosition=[0.0, 0.0, height])
    client.changeDynamics(
        floor, -1, lateralFriction=scenario.friction, restitution=scenario.restitution
    )
    return floor


def add_debris(
    client: Any,
    pieces: tuple[DebrisPiece, ...],
    height: float,
    scenario: ScenarioConfig,
    visual: bool = False,
) -> list[int]:
    """Fixed (mass 0) tilted boxes on the floor at z = ``height``; returns their body ids.

    One body per box: Bullet's broad phase then only pairs the feet with the boxes near them (a
    single compound body of all boxes was measured twice as slow).
    """
    ids = []
    for piece in pieces:
        half = [0.5 * piece.size[0], 0.5 * piece.size[1], 0.5 * piece.thickness]
        shape = client.createCollisionShape(client.GEOM_BOX, halfExtents=half)
        vis = -1
        if visual:
            vis = client.createVisualShape(
                client.GEOM_BOX, halfExtents=half, rgbaColor=DEBRIS_COLOR
            )
        tilt = np.radians(piece.tilt_deg)
        orn = client.getQuaternionFromEuler([tilt[0], tilt[1], piece.yaw])
        pos = [piece.position[0], piece.position[1], height + half[2]]
        body = client.createMultiBody(0.0, shape, vis, basePosition=pos, baseOrientation=orn)
        client.changeDynamics(
            body, -1, lateralFriction=scenario.friction, restitution=scenario.restitution
        )
        ids.append(body)
    return ids
