"""Robot models: where a robot's description (URDF, SRDF) is found and its Pinocchio model built;
the simulators and the viewer load the files a :class:`RobotModel` names.

A :class:`RobotModel` wraps a Pinocchio model loaded from example-robot-data together with what the
centroidal planner needs: the total mass, the foot frames (ordered front-left, front-right,
hind-left, hind-right), a nominal standing configuration with its CoM and foot positions, and the
leg length used for the CoM reachability constraint (5e). The per-robot facts that scale configs
and scenarios from one robot to another (weight, leg length, nominal height, the Froude time
``sqrt(leg_length / g)``, joint torque limits) are derived here from the model, never typed in.
"""

from __future__ import annotations

import functools
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import RobotError

GRAVITY = np.array([0.0, 0.0, -9.81])

#: Quadrupeds of example-robot-data that this code has been used with (others may load too).
KNOWN_QUADRUPEDS = ("solo12", "solo8", "anymal", "hyq", "a1", "go1", "go2", "b1")


@dataclass(frozen=True, eq=False)
class RobotModel:
    """A legged robot: Pinocchio model plus the quantities the planners use.

    Attributes:
        name: example-robot-data name, e.g. ``"solo12"``.
        model: the Pinocchio model (free-flyer root joint).
        feet: foot frame names, ordered FL, FR, HL, HR (quadrupeds).
        mass: total mass in kg, from the model.
        q0: nominal standing configuration [nq].
        com0: CoM at ``q0`` [3].
        feet0: foot frame positions at ``q0`` [n_f, 3] (world frame, ground at the feet).
        leg_length: hip-to-foot length of a straight leg in m.
        hip_offset: [3] largest per-axis distance between the CoM and a hip (first leg joint)
            at ``q0``, in m (the reachability box of a foot is centred on the CoM at this
            distance plus a multiple of the leg length).
        foot_radius: radius of the foot collision sphere in m (0 if none is found).
        urdf_path: the URDF file, for the physics simulator.
        torque_limits: [nj] joint torque limits in Nm, the model's ``effortLimit`` of the
            actuated joints (Pinocchio velocity order). Solo's URDFs state 1000 Nm.
        links_without_inertia: URDF links that have no ``<inertial>`` element. Pinocchio gives
            them no mass; PyBullet would give them 1 kg and a unit inertia (see
            :mod:`robust_centroidal.sim.world`).
    """

    name: str
    model: Any
    feet: tuple[str, ...]
    mass: float
    q0: np.ndarray
    com0: np.ndarray
    feet0: np.ndarray
    leg_length: float
    hip_offset: np.ndarray
    foot_radius: float
    urdf_path: str
    torque_limits: np.ndarray
    links_without_inertia: tuple[str, ...]
    gravity: np.ndarray = field(default_factory=lambda: GRAVITY.copy())

    @property
    def n_feet(self) -> int:
        return len(self.feet)

    @property
    def foot_ids(self) -> list[int]:
        return [self.model.getFrameId(f) for f in self.feet]

    @property
    def n_joints(self) -> int:
        return self.model.nv - 6

    @property
    def weight(self) -> float:
        """Weight m |g| in N."""
        return float(self.mass * np.linalg.norm(self.gravity))

    @property
    def time_scale(self) -> float:
        """Froude time ``sqrt(leg_length / |g|)`` in s: dynamically similar motions of two robots
        take the same number of these units (same Froude number ``v^2 / (g L)``)."""
        return float(np.sqrt(self.leg_length / np.linalg.norm(self.gravity)))

    @property
    def base_links(self) -> tuple[str, ...]:
        """Links welded to the base (the root link and those fixed to it): the robot's body."""
        import pinocchio as pin

        return tuple(
            f.name for f in self.model.frames if f.type == pin.FrameType.BODY and f.parentJoint == 1
        )

    @property
    def leg_joints(self) -> int:
        """Fewest joints between the base and a foot (3 for Solo12, 2 for Solo8): a leg with
        fewer than 3 cannot place its foot freely, and 3-D contacts on such legs have a
        rank-deficient Jacobian."""
        counts = []
        for fid in self.foot_ids:
            joint, n = self.model.frames[fid].parentJoint, 0
            while joint > 1:  # joint 1 is the free flyer
                joint, n = self.model.parents[joint], n + 1
            counts.append(n)
        return min(counts)

    def create_data(self) -> Any:
        return self.model.createData()


def _foot_frames(model: Any, q0: np.ndarray) -> tuple[str, ...]:
    """Frames named ``*foot`` ordered FL, FR, HL, HR from their position at ``q0``."""
    import pinocchio as pin

    data = model.createData()
    pin.framesForwardKinematics(model, data, q0)
    names: list[str] = []
    for frame in model.frames:
        if frame.name.lower().endswith("foot") and frame.name not in names:
            names.append(frame.name)
    if len(names) > 4:  # e.g. ANYmal also has '*_ADAPTER_TO_FOOT' frames: keep the plain ones
        names = [n for n in names if re.fullmatch(r"[A-Za-z]{2}_foot", n, flags=re.IGNORECASE)]
    if len(names) != 4:
        raise RobotError(f"expected 4 foot frames named '*foot', found {len(names)}: {names}")
    pos = {n: data.oMf[model.getFrameId(n)].translation - data.oMf[1].translation for n in names}

    def key(n: str) -> tuple[int, int]:
        x, y, _ = pos[n]
        return (0 if x > 0 else 1, 0 if y > 0 else 1)

    ordered = sorted(names, key=key)
    if sorted(key(n) for n in ordered) != [(0, 0), (0, 1), (1, 0), (1, 1)]:
        raise RobotError(f"foot frames {names} are not one per quadrant around the base")
    return tuple(ordered)


def _leg_length(model: Any, data: Any, foot: str) -> float:
    """Length of the last two links of the foot's chain (thigh + shank)."""
    fid = model.getFrameId(foot)
    knee = model.frames[fid].parentJoint
    hip = model.parents[knee]
    p_foot = data.oMf[fid].translation
    p_knee = data.oMi[knee].translation
    p_hip = data.oMi[hip].translation
    return float(np.linalg.norm(p_knee - p_hip) + np.linalg.norm(p_foot - p_knee))


def _hip_offset(model: Any, data: Any, feet: tuple[str, ...], com: np.ndarray) -> np.ndarray:
    """Per-axis max |hip - CoM| over the legs; the hip is the leg's first joint after the base."""
    out = np.zeros(3)
    for foot in feet:
        j = model.frames[model.getFrameId(foot)].parentJoint
        while model.parents[j] > 1:
            j = model.parents[j]
        out = np.maximum(out, np.abs(data.oMi[j].translation - com))
    return out


def _foot_radius(model_path: str, foot_link_names: list[str]) -> float:
    """Radius of a sphere collision element on a foot link, read from the URDF (0 if none)."""
    import xml.etree.ElementTree as ET

    try:
        root = ET.parse(model_path).getroot()
    except (OSError, ET.ParseError):
        return 0.0
    for link in root.iter("link"):
        if link.get("name") in foot_link_names:
            for collision in link.iter("collision"):
                for sphere in collision.iter("sphere"):
                    return float(sphere.get("radius", 0.0))
    return 0.0


def _links_without_inertia(model_path: str) -> tuple[str, ...]:
    """Names of the URDF links without an ``<inertial>`` element (empty if unreadable)."""
    import xml.etree.ElementTree as ET

    try:
        root = ET.parse(model_path).getroot()
    except (OSError, ET.ParseError):
        return ()
    return tuple(
        link.get("name", "") for link in root.iter("link") if link.find("inertial") is None
    )


@functools.lru_cache(maxsize=8)
def load_robot(name: str = "solo12") -> RobotModel:
    """Load a quadruped from example-robot-data by name (config key ``robot``)."""
    import pinocchio as pin

    try:
        model, q_ref, urdf = _load_kinematics(name)
    except Exception as exc:  # erd raises a bare ValueError / KeyError with little context
        raise RobotError(
            f"robot '{name}' could not be loaded from example-robot-data ({exc}); "
            f"known quadrupeds: {', '.join(KNOWN_QUADRUPEDS)}"
        ) from None
    if model.joints[1].shortname() != "JointModelFreeFlyer":
        raise RobotError(f"robot '{name}' has no free-flyer root joint: not a legged robot")
    if "standing" in model.referenceConfigurations:
        q0 = np.array(model.referenceConfigurations["standing"], dtype=float)
    else:
        q0 = np.array(q_ref, dtype=float)
    feet = _foot_frames(model, q0)
    data = model.createData()
    pin.forwardKinematics(model, data, q0)
    pin.updateFramePlacements(model, data)
    feet0 = np.array([data.oMf[model.getFrameId(f)].translation for f in feet])
    links = [model.frames[model.frames[model.getFrameId(f)].parentFrame].name for f in feet]
    radius = _foot_radius(urdf, links + list(feet))
    # Put the ground under the feet: foot frames sit one foot radius above z = 0.
    q0 = q0.copy()
    q0[2] += -float(feet0[:, 2].min()) + radius
    pin.forwardKinematics(model, data, q0)
    pin.updateFramePlacements(model, data)
    feet0 = np.array([data.oMf[model.getFrameId(f)].translation for f in feet])
    com0 = np.array(pin.centerOfMass(model, data, q0), dtype=float)
    return RobotModel(
        name=name,
        model=model,
        feet=feet,
        mass=float(pin.computeTotalMass(model)),
        q0=q0,
        com0=com0,
        feet0=feet0,
        leg_length=_leg_length(model, data, feet[0]),
        hip_offset=_hip_offset(model, data, feet, com0),
        foot_radius=radius,
        urdf_path=urdf,
        torque_limits=np.array(model.effortLimit[6:], dtype=float),
        links_without_inertia=_links_without_inertia(urdf),
    )


def knee_frame_ids(robot: RobotModel) -> tuple[int, ...]:
    """The frame of each foot's knee: the joint frame of the foot frame's parent joint."""
    import pinocchio as pin

    model = robot.model
    joints = [model.frames[fid].parentJoint for fid in robot.foot_ids]
    return tuple(model.getFrameId(model.names[j], pin.FrameType.JOINT) for j in joints)


@functools.lru_cache(maxsize=16)
def knee_cap_radius(name: str) -> float:
    """The radius of the knees' rounded ends [m]: over the collision meshes fixed to each foot's
    parent joint (the knee), the largest distance from the joint axis of the vertices on the
    far side of the axis from the foot (0 where the knee has no collision mesh: primitive
    shapes or none). How high a knee joint must stay for its end to clear the floor
    (``wholebody.weights.knee_clearance``). Reads the collision meshes: cached."""
    import pinocchio as pin

    robot = load_robot(name)
    model = robot.model
    urdf = Path(robot.urdf_path).resolve()
    geometry = pin.buildGeomFromUrdf(
        model, str(urdf), pin.GeometryType.COLLISION, package_dirs=[str(p) for p in urdf.parents]
    )
    data = model.createData()
    pin.framesForwardKinematics(model, data, robot.q0)
    radius = 0.0
    for fid, knee in zip(robot.foot_ids, knee_frame_ids(robot), strict=True):
        joint = model.frames[knee].parentJoint
        axis = _joint_axis(model, joint)
        foot = data.oMi[joint].actInv(data.oMf[fid].translation)  # the foot in the knee's frame
        for obj in geometry.geometryObjects:
            if obj.parentJoint != joint or not hasattr(obj.geometry, "vertices"):
                continue
            v = np.asarray(obj.geometry.vertices(), dtype=float)
            v = v @ obj.placement.rotation.T + obj.placement.translation
            behind = v[v @ foot <= 0.0]
            if behind.size:
                off_axis = behind - np.outer(behind @ axis, axis)
                radius = max(radius, float(np.linalg.norm(off_axis, axis=1).max()))
    return radius


def _joint_axis(model: Any, joint: int) -> np.ndarray:
    """The rotation axis [3] of a revolute joint in its own frame."""
    short = model.joints[joint].shortname()
    if short.startswith("JointModelR") and short[-1] in "XYZ":
        return np.eye(3)["XYZ".index(short[-1])]
    if short == "JointModelRevoluteUnaligned":
        axis = np.asarray(model.joints[joint].extract().axis, dtype=float)
        return axis / np.linalg.norm(axis)
    raise RobotError(f"the knee joint {model.names[joint]} is not a revolute joint ({short})")


def _load_kinematics(name: str) -> tuple[Any, np.ndarray, str]:
    """Pinocchio model, reference configuration and URDF path of an example-robot-data robot.

    The model is the one ``example_robot_data.load`` builds (URDF, free flyer, the SRDF's
    reference configurations and rotor parameters), without the collision and visual geometry
    it also parses, which no planner uses and which is most of the load time
    (``docs/decisions/lazy_loading.md``); loaders that are not plain URDF ones go through
    ``load``.
    """
    import example_robot_data as erd
    import pinocchio as pin
    from example_robot_data.robots_loader import ROBOTS
    from example_robot_data.utils import RobotLoader, getModelPath, readParamsFromSrdf

    cls = ROBOTS.get(name)
    plain = (
        cls is not None
        and cls.__init__ is RobotLoader.__init__
        and cls.urdf_filename
        and not cls.sdf_filename
    )
    if not plain:
        wrapper = erd.load(name)
        return wrapper.model, np.asarray(wrapper.q0), str(getattr(wrapper, "urdf", ""))
    rel = Path(cls.path) / cls.urdf_subpath / cls.urdf_filename
    base = cls.model_path or getModelPath(str(rel))
    urdf = str(Path(base) / rel)
    root = pin.JointModelFreeFlyer() if cls.free_flyer else None
    model = pin.buildModelFromUrdf(urdf, root) if root is not None else pin.buildModelFromUrdf(urdf)
    if cls.free_flyer:  # the free flyer's position limits that example-robot-data sets
        lo, hi = model.lowerPositionLimit, model.upperPositionLimit
        lo[:7], hi[:7] = -1.0, 1.0
        model.lowerPositionLimit, model.upperPositionLimit = lo, hi
    q_ref = pin.neutral(model)
    if cls.srdf_filename:
        srdf = str(Path(base) / cls.path / cls.srdf_subpath / cls.srdf_filename)
        q_ref = readParamsFromSrdf(model, srdf, False, cls.has_rotor_parameters, cls.ref_posture)
    return model, np.asarray(q_ref), urdf
