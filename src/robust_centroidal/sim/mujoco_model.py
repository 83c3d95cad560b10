"""The MuJoCo model of a trial's world: the robot compiled from its example-robot-data URDF (the
one the planners load), the floor and the debris.

The robot. MuJoCo compiles the URDF itself; before that its ``package://`` URIs are resolved to
files and meshes MuJoCo cannot read (COLLADA) are converted to STL with trimesh and cached on
disk (:func:`mujoco_mesh`). After parsing, the root link gets a free joint, every actuated joint
a motor whose control range is the URDF's effort limit (``RobotModel.torque_limits``), and the
joints keep the URDF's position limits and viscous damping (Go1: 0.01 N m s/rad) but not its
Coulomb joint friction (Go1: 0.2 N m): PyBullet applies the one and not the other, and the
planners model neither. Bodies are not fused (``fusestatic`` off): every URDF
link stays a MuJoCo body, so that the feet are bodies of their own as in PyBullet. Each foot's
collision geometry becomes one sphere (:func:`foot_sphere`): the URDF's sphere where it has one
(ANYmal, A1, Go1), else the smallest sphere around the foot's collision mesh (Solo12's foot mesh
is a ball of radius 16 mm flattened across; Go2's a convex cup).

Collisions. Only the robot against the floor and the debris (``contype`` 1 / ``conaffinity`` 0
on the robot, the reverse on the world), as in PyBullet, which loads URDFs without
self-collision. The floor and the debris have a higher ``priority`` than the robot, so that every
contact takes their friction ``mu`` whatever the robot's geoms say (MuJoCo would otherwise take
the larger of the two coefficients). All contacts have ``condim`` 3: Coulomb friction at a
point, no torsional or rolling friction (PyBullet has neither by default).

The contact settings live in :class:`MujocoContact`, with the reasons for each.
"""

from __future__ import annotations

import functools
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import SimulationError
from ..robot.asset_cache import derived_file
from .disturbance import DebrisPiece

#: Mesh formats MuJoCo reads itself; other files are converted to STL (:func:`mujoco_mesh`).
MUJOCO_MESH_SUFFIXES = (".stl", ".obj", ".msh")
#: Version of the mesh conversion: part of the disk cache key.
MESH_CACHE_VERSION = 1
#: Geom groups (for renderers): collision geoms, visual geoms, the floor and the debris.
COLLISION_GROUP, VISUAL_GROUP, WORLD_GROUP = 3, 1, 0
#: Colours (RGBA) of the floor and the debris, as in PyBullet's videos.
FLOOR_RGBA = (0.55, 0.6, 0.65, 1.0)
DEBRIS_RGBA = (0.6, 0.4, 0.2, 1.0)


@dataclass(frozen=True)
class MujocoContact:
    """MuJoCo's contact and solver settings of every trial, in one place (measured in
    docs/decisions/mujoco_contact.md).

    Attributes:
        cone: ``"elliptic"``: the friction cone is the Coulomb cone ``||f_t|| <= mu f_n`` itself,
            not a pyramid (MuJoCo's default, whose edges widen or narrow the cone by direction).
        impratio: ratio of the frictional to the normal constraint impedance. MuJoCo's soft
            contacts let a foot creep tangentially under a load within its friction cone; a
            large ratio makes friction nearly hard, which is what Coulomb sticking means. 100
            is what mujoco_menagerie's quadruped scenes (ANYmal, A1, Go1, Go2) use with the
            elliptic cone.
        solref: (time constant [s], damping ratio) of the contact's reference acceleration:
            the stiffest time constant MuJoCo allows at a 1 ms step (two steps), critically
            damped (no bounce: PyBullet's restitution 0). MuJoCo's default, 0.02 s, lets a
            standing robot sink and its feet creep by millimetres.
        solimp: (d0, dwidth, width [m], midpoint, power) of the constraint impedance: close to
            1 over the whole width, so that contacts are as hard as the soft model allows.
        integrator: ``"Euler"`` (MuJoCo's semi-implicit Euler, like PyBullet's), timestep
            ``scenario.sim_dt`` (1 ms).
    """

    cone: str = "elliptic"
    impratio: float = 100.0
    solref: tuple[float, float] = (0.002, 1.0)
    solimp: tuple[float, float, float, float, float] = (0.99, 0.999, 0.001, 0.5, 2.0)
    integrator: str = "Euler"


#: The settings every trial uses.
CONTACT = MujocoContact()


@dataclass(frozen=True)
class RobotSpec:
    """The robot's URDF ready for MuJoCo, and the names the engine maps.

    Attributes:
        urdf: URDF text with absolute mesh paths and sphere feet.
        feet: foot link names (the plan's foot order).
        joints: actuated joint names in Pinocchio's velocity order.
    """

    urdf: str
    feet: tuple[str, ...]
    joints: tuple[str, ...]


def import_mujoco() -> Any:
    """The ``mujoco`` module, its OpenGL backend EGL (headless) unless ``MUJOCO_GL`` names
    another: trials render their videos offscreen, without a display."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    import mujoco

    return mujoco


def mujoco_mesh(path: str | Path) -> Path:
    """``path`` itself if MuJoCo reads its format, else an STL copy made with trimesh and kept in
    ``$XDG_CACHE_HOME/robust_centroidal/mujoco_meshes`` (default ``~/.cache``; keyed by the
    file's path, modification time and size; without a writable cache, a temporary file)."""
    import tempfile

    import trimesh

    path = Path(path).resolve()
    if path.suffix.lower() in MUJOCO_MESH_SUFFIXES:
        return path
    cache = derived_file("mujoco_meshes", path, ".stl", MESH_CACHE_VERSION)
    if cache.is_file():
        return cache
    try:
        mesh = trimesh.load(str(path), force="mesh")
    except (OSError, ValueError) as exc:
        raise SimulationError(f"cannot read the mesh {path}: {exc}") from None
    try:
        cache.parent.mkdir(parents=True, exist_ok=True)
        partial = cache.with_suffix(f".{os.getpid()}.tmp.stl")
        mesh.export(str(partial))
        partial.replace(cache)
        return cache
    except OSError:
        fallback = Path(tempfile.gettempdir()) / cache.name
        mesh.export(str(fallback))
        return fallback


def _resolve(uri: str, urdf: Path) -> Path:
    """The file of a URDF mesh URI: ``package://<package>/<rest>`` is looked up in the folders
    that contain the URDF; a relative path is relative to the URDF."""
    if uri.startswith("package://"):
        rest = uri[len("package://") :]
        for folder in urdf.parents:
            if (folder / rest).is_file():
                return folder / rest
        raise SimulationError(f"cannot find the mesh {uri} of {urdf}")
    path = Path(uri.removeprefix("file://"))
    return path if path.is_absolute() else urdf.parent / path


def _origin(element: ET.Element) -> tuple[np.ndarray, np.ndarray]:
    """Translation [3] and rotation [3, 3] of an element's ``<origin>`` (URDF rpy: fixed axes
    x, y, z)."""
    from scipy.spatial.transform import Rotation

    origin = element.find("origin")
    xyz = np.zeros(3) if origin is None else np.array(origin.get("xyz", "0 0 0").split(), float)
    rpy = np.zeros(3) if origin is None else np.array(origin.get("rpy", "0 0 0").split(), float)
    return xyz, Rotation.from_euler("xyz", rpy).as_matrix()


def _collision_points(link: ET.Element, urdf: Path) -> np.ndarray:
    """Vertices [P, 3] (link frame) of a link's collision meshes."""
    import trimesh

    points = []
    for collision in link.iter("collision"):
        mesh = collision.find("geometry/mesh")
        if mesh is None:
            continue
        scale = np.array(mesh.get("scale", "1 1 1").split(), float)
        data = trimesh.load(str(_resolve(mesh.get("filename", ""), urdf)), force="mesh")
        xyz, rot = _origin(collision)
        points.append((np.asarray(data.vertices) * scale) @ rot.T + xyz)
    return np.vstack(points) if points else np.zeros((0, 3))


def foot_sphere(link: ET.Element, urdf: Path) -> tuple[np.ndarray, float]:
    """Centre [3] (link frame) and radius [m] of a foot's collision sphere: the URDF's sphere if
    the link has one, else the smallest sphere around its collision meshes (trimesh)."""
    import trimesh

    for collision in link.iter("collision"):
        sphere = collision.find("geometry/sphere")
        if sphere is not None:
            xyz, _ = _origin(collision)
            return xyz, float(sphere.get("radius", "0"))
    points = _collision_points(link, urdf)
    if len(points) == 0:
        raise SimulationError(f"foot link {link.get('name')} of {urdf} has no collision geometry")
    centre, radius = trimesh.nsphere.minimum_nsphere(points)
    return np.asarray(centre, dtype=float), float(radius)


#: Names of the six entries of a URDF ``<inertia>``.
_INERTIA_KEYS = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")


def _valid_inertia(element: ET.Element) -> None:
    """Replace a URDF inertia tensor that is not a physical one (not positive definite, or
    principal moments breaking the triangle inequality, which MuJoCo refuses) by the isotropic
    tensor of the same trace. Only placeholder links have such tensors: ANYmal's and Go1's root
    link ``base`` (1e-6 kg, all six entries 1e-6, rank one), whose change is 1e-6 kg m^2 per
    entry (PyBullet drops the same tensor)."""
    xx, xy, xz, yy, yz, zz = (float(element.get(k, "0")) for k in _INERTIA_KEYS)
    moments = np.linalg.eigvalsh(np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]]))
    if moments[0] > 0.0 and moments[0] + moments[1] >= moments[2]:
        return
    iso = (xx + yy + zz) / 3.0
    for key in _INERTIA_KEYS:
        element.set(key, repr(iso if key in ("ixx", "iyy", "izz") else 0.0))


def _fmt(values: Any) -> str:
    return " ".join(repr(float(x)) for x in np.ravel(values))


@functools.lru_cache(maxsize=8)
def robot_spec(
    urdf_path: str, feet: tuple[str, ...], joints: tuple[str, ...], visual: bool = False
) -> RobotSpec:
    """The URDF at ``urdf_path`` prepared for MuJoCo: mesh files resolved (converted where
    MuJoCo cannot read them, :func:`mujoco_mesh`), each foot link's collisions replaced by its
    :func:`foot_sphere`, the visual elements dropped unless ``visual``. Cached per robot."""
    urdf = Path(urdf_path).resolve()
    try:
        root = ET.parse(urdf).getroot()
    except (OSError, ET.ParseError) as exc:
        raise SimulationError(f"cannot read the URDF {urdf}: {exc}") from None
    links = {link.get("name"): link for link in root.iter("link")}
    if not visual:
        for link in links.values():
            for element in link.findall("visual"):
                link.remove(element)
    missing = [f for f in feet if f not in links]
    if missing:
        raise SimulationError(f"URDF {urdf} lacks foot links named {missing}")
    for name in feet:
        link = links[name]
        centre, radius = foot_sphere(link, urdf)
        for collision in list(link.iter("collision")):
            link.remove(collision)
        collision = ET.SubElement(link, "collision", name=f"{name}_sphere")
        ET.SubElement(collision, "origin", xyz=_fmt(centre), rpy="0 0 0")
        ET.SubElement(ET.SubElement(collision, "geometry"), "sphere", radius=repr(radius))
    for mesh in root.iter("mesh"):
        mesh.set("filename", str(mujoco_mesh(_resolve(mesh.get("filename", ""), urdf))))
    for inertia in root.iter("inertia"):
        _valid_inertia(inertia)
    options = ET.Element("mujoco")
    ET.SubElement(options, "compiler", discardvisual="false" if visual else "true")
    root.insert(0, options)
    return RobotSpec(
        urdf=ET.tostring(root, encoding="unicode"),
        feet=tuple(feet),
        joints=tuple(joints),
    )


def _parse(robot: RobotSpec, contact: MujocoContact) -> Any:
    """The MjSpec of the robot alone: URDF parsed, free root, collision filters."""
    mujoco = import_mujoco()

    try:
        spec = mujoco.MjSpec.from_string(robot.urdf)
    except ValueError as exc:
        raise SimulationError(f"MuJoCo cannot parse the URDF: {exc}") from None
    spec.compiler.fusestatic = False
    spec.compiler.balanceinertia = False
    spec.compiler.autolimits = True
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    spec.worldbody.first_body().add_freejoint()
    for joint in spec.joints:
        joint.frictionloss = 0.0
    for geom in spec.geoms:
        if geom.contype == 0 and geom.conaffinity == 0:  # a URDF <visual>
            geom.group = VISUAL_GROUP
            continue
        geom.contype, geom.conaffinity, geom.condim = 1, 0, 3
        geom.solref, geom.solimp = list(contact.solref), list(contact.solimp)
        geom.group = COLLISION_GROUP
    return spec


def _add_motors(spec: Any, joints: tuple[str, ...], torque_limits: np.ndarray) -> None:
    mujoco = import_mujoco()

    for name, limit in zip(joints, torque_limits, strict=True):
        motor = spec.add_actuator(name=f"{name}_motor", target=name)
        motor.trntype = mujoco.mjtTrn.mjTRN_JOINT
        motor.set_to_motor()
        motor.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        motor.ctrlrange = [-float(limit), float(limit)]


def _set_options(spec: Any, gravity: np.ndarray, dt: float, contact: MujocoContact) -> None:
    mujoco = import_mujoco()

    spec.option.timestep = dt
    spec.option.gravity = [float(g) for g in gravity]
    spec.option.cone = getattr(mujoco.mjtCone, f"mjCONE_{contact.cone.upper()}")
    spec.option.impratio = contact.impratio
    spec.option.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{contact.integrator.upper()}")


def _world_geom(spec: Any, name: str, friction: float, contact: MujocoContact) -> Any:
    """A static geom of the world: collides with the robot, its friction wins (priority)."""
    geom = spec.worldbody.add_geom(name=name)
    geom.contype, geom.conaffinity, geom.condim, geom.priority = 0, 1, 3, 1
    geom.friction = [friction, 0.0, 0.0]
    geom.solref = list(contact.solref)
    geom.solimp = list(contact.solimp)
    geom.group = WORLD_GROUP
    return geom


def add_floor(spec: Any, height: float, friction: float, contact: MujocoContact) -> None:
    """An infinite floor plane at z = ``height`` with friction ``friction``."""
    mujoco = import_mujoco()

    floor = _world_geom(spec, "floor", friction, contact)
    floor.type = mujoco.mjtGeom.mjGEOM_PLANE
    floor.size = [0.0, 0.0, 1.0]
    floor.pos = [0.0, 0.0, height]
    floor.rgba = list(FLOOR_RGBA)


def debris_quaternion(piece: DebrisPiece) -> np.ndarray:
    """Orientation (w, x, y, z) of a box: tilts about x and y, then the yaw, about the fixed
    world axes (PyBullet's ``getQuaternionFromEuler([tilt_x, tilt_y, yaw])``)."""
    from scipy.spatial.transform import Rotation

    tilt = np.radians(piece.tilt_deg)
    x, y, z, w = Rotation.from_euler("xyz", [tilt[0], tilt[1], piece.yaw]).as_quat()
    return np.array([w, x, y, z])


def add_debris(
    spec: Any,
    pieces: tuple[DebrisPiece, ...],
    height: float,
    friction: float,
    contact: MujocoContact,
) -> None:
    """Fixed tilted boxes whose centres sit half their thickness above z = ``height``."""
    mujoco = import_mujoco()

    for k, piece in enumerate(pieces):
        box = _world_geom(spec, f"debris_{k}", friction, contact)
        box.type = mujoco.mjtGeom.mjGEOM_BOX
        box.size = [0.5 * piece.size[0], 0.5 * piece.size[1], 0.5 * piece.thickness]
        box.pos = [piece.position[0], piece.position[1], height + 0.5 * piece.thickness]
        box.quat = debris_quaternion(piece).tolist()
        box.rgba = list(DEBRIS_RGBA)


def robot_model_spec(
    robot: Any,
    feet: tuple[str, ...],
    joints: tuple[str, ...],
    dt: float,
    contact: MujocoContact,
    visual: bool = False,
) -> Any:
    """The MjSpec of ``robot`` (a :class:`~robust_centroidal.robot.RobotModel`) without a floor:
    free base, motors limited to the effort limits, sphere feet, ``contact``'s options."""
    prepared = robot_spec(robot.urdf_path, tuple(feet), tuple(joints), visual)
    spec = _parse(prepared, contact)
    _add_motors(spec, prepared.joints, robot.torque_limits)
    _set_options(spec, robot.gravity, dt, contact)
    return spec


def compile_spec(spec: Any) -> Any:
    """``spec.compile()`` with MuJoCo's error as a :class:`SimulationError`."""
    try:
        return spec.compile()
    except ValueError as exc:
        raise SimulationError(f"MuJoCo cannot compile the model: {exc}") from None
