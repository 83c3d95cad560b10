"""Scene construction: which objects a plan or a trial shows, where, in every frame.

Pure functions from a :class:`~robust_centroidal.plans.motion.MotionPlan` or a
:class:`~robust_centroidal.viewer.sources.TrialData` to a :class:`Scene`, plain arrays on a
common timeline (``F`` frames). Rendering (meshcat) is :mod:`robust_centroidal.viewer.render`.

What a scene holds, by ``kind``:

* ``robot``: whole-body configurations q [F, nq] (planned, measured, or a ghost of the plan);
* ``force`` / ``planned_force``: contact force arrows, one per foot, ``force_scale`` m per N;
* ``friction_pyramid``: the friction pyramid ``|f_t| <= mu f_n`` of each stance foot, drawn in
  force space at the contact point with the same scale, capped at ``pyramid_height`` N;
* ``backoff_pyramid``: for stochastic plans, the tightened set ``G f <= -eta`` (12b) of each
  stance foot and knot, with the plan's ``friction_backoffs`` eta [N, n_f, 5];
* ``com_path`` / ``measured_com_path``: CoM polylines; ``com``: the CoM as a moving marker;
* ``com_ellipsoid``: 2-sigma CoM ellipsoids of the stochastic plan's ``state_covariance`` every
  ``ellipsoid_every`` knots (first 3x3 block of Sigma_k);
* ``push``: the push as an arrow ending at the base while it acts; ``debris``: the boxes;
  ``slip``: a marker on each foot whose contact slides faster than ``scenario.slip_speed``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import ConfigError
from ..plans.motion import MotionPlan
from .geometry import (
    contact_frames,
    covariance_ellipsoid,
    force_polytope,
    quat_from_matrix,
)
from .sources import TrialData

Color = tuple[float, float, float, float]

FORCE_COLOR: Color = (0.85, 0.2, 0.1, 1.0)
PLANNED_FORCE_COLOR: Color = (0.2, 0.35, 0.95, 0.6)
FRICTION_COLOR: Color = (0.25, 0.55, 0.95, 0.22)
BACKOFF_COLOR: Color = (1.0, 0.6, 0.05, 0.45)
COM_COLOR: Color = (0.1, 0.6, 0.2, 1.0)
MEASURED_COM_COLOR: Color = (0.95, 0.45, 0.0, 1.0)
ELLIPSOID_COLOR: Color = (0.55, 0.25, 0.8, 0.25)
PUSH_COLOR: Color = (0.9, 0.0, 0.75, 1.0)
DEBRIS_COLOR: Color = (0.55, 0.4, 0.25, 1.0)
SLIP_COLOR: Color = (1.0, 0.05, 0.05, 0.9)
GHOST_COLOR: Color = (0.15, 0.75, 0.7, 0.35)
#: The push arrow ends this far above the base origin [m], clear of the body.
PUSH_LIFT = np.array([0.0, 0.0, 0.06])

TIME_VARYING_KINDS = (
    "force",
    "planned_force",
    "push",
    "friction_pyramid",
    "backoff_pyramid",
    "slip",
    "com",
)


@dataclass(frozen=True)
class SceneOptions:
    """How a plan or trial is drawn.

    Attributes:
        force_scale: arrow length per force [m/N]; None: 0.15 m for the reference force (the
            95th percentile of the contact force magnitudes in contact).
        pyramid_height: force-space height of the pyramids [N]; None: 1.2 x the reference force.
        ellipsoid_every: knots between two CoM covariance ellipsoids (>= 1).
        n_sigma: size of the ellipsoids in standard deviations (> 0).
        push_scale: push arrow length per force [m/N] (> 0); the arrow ends just above the base.
        frame_dt: frame period of a trial's animation [s]; None: the plan's knot period. The
            1 kHz series are summarized per frame (see :func:`build_trial_scene`).
        planned_robot: draw the plan's robot as a ghost under a trial given its plan (a second
            set of meshes in the page).
    """

    force_scale: float | None = None
    pyramid_height: float | None = None
    ellipsoid_every: int = 10
    n_sigma: float = 2.0
    push_scale: float = 0.03
    frame_dt: float | None = None
    planned_robot: bool = True

    def __post_init__(self) -> None:
        for name in ("force_scale", "pyramid_height", "frame_dt"):
            value = getattr(self, name)
            if value is not None and not (np.isfinite(value) and value > 0):
                raise ConfigError(f"viewer {name} must be > 0, got {value}")
        if not (isinstance(self.ellipsoid_every, int) and self.ellipsoid_every >= 1):
            raise ConfigError(
                f"viewer ellipsoid_every must be an integer >= 1, got {self.ellipsoid_every!r}"
            )
        for name in ("n_sigma", "push_scale"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ConfigError(f"viewer {name} must be > 0, got {value}")


@dataclass(frozen=True, eq=False)
class RobotTrack:
    """A robot's motion: ``q`` [F, nq] (Pinocchio: base position, quaternion x y z w, joints).

    ``color`` None keeps the model's colours (URDF); an RGBA overrides them (a ghost).
    """

    name: str
    robot: str
    q: np.ndarray
    color: Color | None = None
    kind: str = "robot"


@dataclass(frozen=True, eq=False)
class ArrowTrack:
    """An arrow from ``origin`` [F, 3] along ``vector`` [F, 3] [m], shown where ``visible``."""

    name: str
    kind: str
    origin: np.ndarray
    vector: np.ndarray
    visible: np.ndarray
    color: Color
    radius: float = 0.004


@dataclass(frozen=True, eq=False)
class MeshTrack:
    """A convex mesh (``vertices`` [V, 3] local, ``faces`` [T, 3]) posed per frame.

    ``position`` [F, 3] and ``quaternion`` [F, 4] (x, y, z, w) place the local frame; the mesh
    is shown where ``visible`` [F].
    """

    name: str
    kind: str
    vertices: np.ndarray
    faces: np.ndarray
    position: np.ndarray
    quaternion: np.ndarray
    visible: np.ndarray
    color: Color


@dataclass(frozen=True, eq=False)
class MarkerTrack:
    """A sphere of ``radius`` [m] at ``position`` [F, 3], shown where ``visible`` [F]."""

    name: str
    kind: str
    position: np.ndarray
    visible: np.ndarray
    radius: float
    color: Color


@dataclass(frozen=True, eq=False)
class Polyline:
    """A static line through ``points`` [K, 3]."""

    name: str
    kind: str
    points: np.ndarray
    color: Color


@dataclass(frozen=True, eq=False)
class Ellipsoid:
    """A static ellipsoid: ``center`` [3], ``rotation`` [3, 3] (det +1), semi-axes ``radii``."""

    name: str
    kind: str
    center: np.ndarray
    rotation: np.ndarray
    radii: np.ndarray
    color: Color


@dataclass(frozen=True, eq=False)
class Box:
    """A static box: ``center`` [3], ``rotation`` [3, 3], side lengths ``size`` [3]."""

    name: str
    kind: str
    center: np.ndarray
    rotation: np.ndarray
    size: np.ndarray
    color: Color


@dataclass(frozen=True, eq=False)
class Scene:
    """Everything a view shows, on the timeline ``times`` [F] (uniform, ``frame_dt`` apart)."""

    title: str
    times: np.ndarray
    robots: tuple[RobotTrack, ...] = ()
    arrows: tuple[ArrowTrack, ...] = ()
    meshes: tuple[MeshTrack, ...] = ()
    markers: tuple[MarkerTrack, ...] = ()
    lines: tuple[Polyline, ...] = ()
    ellipsoids: tuple[Ellipsoid, ...] = ()
    boxes: tuple[Box, ...] = ()
    ground_height: float = 0.0
    camera_target: np.ndarray = field(default_factory=lambda: np.zeros(3))
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def n_frames(self) -> int:
        return int(len(self.times))

    @property
    def frame_dt(self) -> float:
        return float(self.times[1] - self.times[0]) if self.n_frames > 1 else 1.0

    def tracks(self) -> tuple[ArrowTrack | MeshTrack | MarkerTrack, ...]:
        """The time-varying objects (arrows, meshes, markers)."""
        return self.arrows + self.meshes + self.markers

    def visible(self, kind: str, frame: int) -> list[str]:
        """Names of the time-varying objects of ``kind`` shown in ``frame``."""
        return [t.name for t in self.tracks() if t.kind == kind and bool(t.visible[frame])]

    def count(self, kind: str, frame: int) -> int:
        """How many objects of ``kind`` are shown in ``frame`` (static objects: always)."""
        if kind in TIME_VARYING_KINDS:
            return len(self.visible(kind, frame))
        static = self.robots + self.lines + self.ellipsoids + self.boxes
        return sum(1 for s in static if s.kind == kind)

    def translated(self, offset: np.ndarray, prefix: str = "") -> Scene:
        """The same scene moved by ``offset`` [3], object names prefixed with ``prefix/``."""
        d = np.asarray(offset, dtype=float)

        def name(n: str) -> str:
            return f"{prefix}/{n}" if prefix else n

        def move_q(q: np.ndarray) -> np.ndarray:
            q = q.copy()
            q[:, :3] += d
            return q

        return dataclasses.replace(
            self,
            robots=tuple(
                dataclasses.replace(r, name=name(r.name), q=move_q(r.q)) for r in self.robots
            ),
            arrows=tuple(
                dataclasses.replace(a, name=name(a.name), origin=a.origin + d) for a in self.arrows
            ),
            meshes=tuple(
                dataclasses.replace(m, name=name(m.name), position=m.position + d)
                for m in self.meshes
            ),
            markers=tuple(
                dataclasses.replace(m, name=name(m.name), position=m.position + d)
                for m in self.markers
            ),
            lines=tuple(
                dataclasses.replace(p, name=name(p.name), points=p.points + d) for p in self.lines
            ),
            ellipsoids=tuple(
                dataclasses.replace(e, name=name(e.name), center=e.center + d)
                for e in self.ellipsoids
            ),
            boxes=tuple(
                dataclasses.replace(b, name=name(b.name), center=b.center + d) for b in self.boxes
            ),
            camera_target=self.camera_target + d,
        )


def _reference_force(forces: np.ndarray, active: np.ndarray) -> float:
    """95th percentile of ||f|| over the feet in contact (1 N if there is none)."""
    norms = np.linalg.norm(forces, axis=-1)[np.asarray(active, dtype=bool)]
    norms = norms[np.isfinite(norms) & (norms > 0)]
    return float(np.percentile(norms, 95)) if norms.size else 1.0


def _scales(options: SceneOptions, f_ref: float) -> tuple[float, float]:
    scale = options.force_scale if options.force_scale is not None else 0.15 / f_ref
    height = options.pyramid_height if options.pyramid_height is not None else 1.2 * f_ref
    return scale, height


def _pad_last(values: np.ndarray, n: int) -> np.ndarray:
    """Rows of ``values`` [M, ...] extended to n >= M rows by repeating the last one."""
    if len(values) >= n:
        return values[:n]
    return np.concatenate([values, np.repeat(values[-1:], n - len(values), axis=0)])


def _pyramid_track(
    name: str,
    kind: str,
    polytope: tuple[np.ndarray, np.ndarray],
    scale: float,
    position: np.ndarray,
    quaternion: np.ndarray,
    visible: np.ndarray,
    color: Color,
) -> MeshTrack:
    vertices, faces = polytope
    return MeshTrack(
        name=name,
        kind=kind,
        vertices=vertices * scale,
        faces=faces,
        position=position,
        quaternion=quaternion,
        visible=visible,
        color=color,
    )


def _camera_target(points: np.ndarray) -> np.ndarray:
    target = np.nanmean(points, axis=0)
    return np.where(np.isfinite(target), target, 0.0)


def build_plan_scene(
    plan: MotionPlan, options: SceneOptions | None = None, title: str | None = None
) -> Scene:
    """Scene of a plan: robot (whole-body plans), forces, pyramids, CoM path and ellipsoids.

    Frames are the knots 0..N (``F = N + 1``, ``plan.dt`` apart); the forces, pyramids and
    back-offs of interval k are shown in frame k (none in the last frame). Contacts lie on flat
    ground (the planner's contact frames are the identity).
    """
    options = options or SceneOptions()
    F = plan.n_knots + 1
    scale, height = _scales(options, _reference_force(plan.forces, plan.contact_active))
    robots: list[RobotTrack] = []
    if plan.has_whole_body and plan.robot:
        robots.append(RobotTrack(name="plan/robot", robot=plan.robot, q=np.asarray(plan.q)))
    arrows, meshes = _plan_contact_tracks(plan, scale, height)
    com = np.asarray(plan.com)
    lines = [Polyline(name="plan/com_path", kind="com_path", points=com, color=COM_COLOR)]
    markers = [
        MarkerTrack(
            name="plan/com",
            kind="com",
            position=com,
            visible=np.ones(F, dtype=bool),
            radius=0.012,
            color=COM_COLOR,
        )
    ]
    mode = plan.meta.get("mode", "plan")
    return Scene(
        title=title or f"{plan.meta.get('config', {}).get('name', 'plan')} ({mode})",
        times=np.arange(F) * plan.dt,
        robots=tuple(robots),
        arrows=tuple(arrows),
        meshes=tuple(meshes),
        markers=tuple(markers),
        lines=tuple(lines),
        ellipsoids=tuple(_com_ellipsoids(plan, options)),
        ground_height=0.0,
        camera_target=_camera_target(com),
        info={"force_scale": scale, "pyramid_height": height, "mu": plan.mu, "mode": mode},
    )


def _plan_contact_tracks(
    plan: MotionPlan, scale: float, height: float
) -> tuple[list[ArrowTrack], list[MeshTrack]]:
    """Per foot of a plan (frames = knots 0..N): its force arrows, its friction pyramid and,
    for a stochastic plan, its backed-off pyramid of every stance knot."""
    N, n_f = plan.n_knots, len(plan.feet)
    F = N + 1
    active = np.zeros((F, n_f), dtype=bool)
    active[:N] = plan.contact_active
    forces = _pad_last(plan.forces, F)
    positions = _pad_last(plan.contact_positions, F)
    identity = np.broadcast_to(np.array([0.0, 0.0, 0.0, 1.0]), (F, 4))
    arrows, meshes = [], []
    pyramid = force_polytope(plan.mu, height)
    for i, foot in enumerate(plan.feet):
        shown = active[:, i] & (np.linalg.norm(forces[:, i], axis=-1) > 0)
        arrows.append(
            ArrowTrack(
                name=f"plan/forces/{foot}",
                kind="force",
                origin=positions[:, i],
                vector=forces[:, i] * scale,
                visible=shown,
                color=FORCE_COLOR,
            )
        )
        if pyramid is not None:
            meshes.append(
                _pyramid_track(
                    f"plan/friction/{foot}",
                    "friction_pyramid",
                    pyramid,
                    scale,
                    positions[:, i],
                    identity,
                    active[:, i],
                    FRICTION_COLOR,
                )
            )
        meshes += _backoff_pyramids(plan, i, scale, height)
    return arrows, meshes


def _backoff_pyramids(plan: MotionPlan, foot: int, scale: float, height: float) -> list[MeshTrack]:
    """The tightened pyramid ``G f <= -eta`` (12b) of foot ``foot`` at each of its stance
    knots, shown in that knot's frame only (none for plans without ``friction_backoffs``)."""
    backoffs = plan.stochastic.get("friction_backoffs")
    if backoffs is None:
        return []
    N, name = plan.n_knots, plan.feet[foot]
    F = N + 1
    identity = np.broadcast_to(np.array([0.0, 0.0, 0.0, 1.0]), (F, 4))
    meshes = []
    for k in np.flatnonzero(plan.contact_active[:, foot]):
        polytope = force_polytope(plan.mu, height, backoffs[k, foot])
        if polytope is None:
            continue
        visible = np.zeros(F, dtype=bool)
        visible[k] = True
        meshes.append(
            _pyramid_track(
                f"plan/backoff/{name}/{k:04d}",
                "backoff_pyramid",
                polytope,
                scale,
                np.broadcast_to(plan.contact_positions[k, foot], (F, 3)),
                identity,
                visible,
                BACKOFF_COLOR,
            )
        )
    return meshes


def _com_ellipsoids(plan: MotionPlan, options: SceneOptions) -> list[Ellipsoid]:
    """``n_sigma`` CoM ellipsoids of the plan's ``state_covariance`` every ``ellipsoid_every``
    knots (none for plans without it, or where the covariance vanishes)."""
    sigma = plan.stochastic.get("state_covariance")
    if sigma is None:
        return []
    com = np.asarray(plan.com)
    ellipsoids = []
    for k in range(0, plan.n_knots + 1, options.ellipsoid_every):
        rotation, radii = covariance_ellipsoid(sigma[k][:3, :3], options.n_sigma)
        if np.max(radii) <= 0:
            continue
        ellipsoids.append(
            Ellipsoid(
                name=f"plan/com_ellipsoids/{k:04d}",
                kind="com_ellipsoid",
                center=com[k],
                rotation=rotation,
                radii=radii,
                color=ELLIPSOID_COLOR,
            )
        )
    return ellipsoids


@dataclass(frozen=True)
class _Windows:
    """Frames of a trial: state rows ``rows`` [F] and the steps each frame summarizes."""

    rows: np.ndarray  # state row of each frame
    starts: np.ndarray  # first step of the frames that have steps [F_s]
    counts: np.ndarray  # steps per such frame [F_s]

    @property
    def n_frames(self) -> int:
        return len(self.rows)

    def sum(self, steps: np.ndarray) -> np.ndarray:
        """Per-frame sums of a step series [S, ...] -> [F, ...] (zero where no step)."""
        out = np.zeros((self.n_frames,) + steps.shape[1:])
        out[: len(self.starts)] = np.add.reduceat(steps.astype(float), self.starts, axis=0)
        return out

    def max(self, steps: np.ndarray) -> np.ndarray:
        out = np.zeros((self.n_frames,) + steps.shape[1:])
        out[: len(self.starts)] = np.maximum.reduceat(steps.astype(float), self.starts, axis=0)
        return out

    def fraction(self, flags: np.ndarray) -> np.ndarray:
        """Share of the steps of each frame where ``flags`` [S, ...] holds."""
        counts = np.zeros(self.n_frames)
        counts[: len(self.counts)] = self.counts
        shape = (-1,) + (1,) * (flags.ndim - 1)
        return self.sum(flags) / np.maximum(counts, 1).reshape(shape)


def _trial_windows(n_states: int, sim_dt: float, frame_dt: float) -> _Windows:
    stride = max(1, int(round(frame_dt / sim_dt)))
    rows = np.arange(0, n_states, stride)
    n_steps = n_states - 1
    starts = rows[rows < n_steps]
    counts = np.diff(np.append(starts, n_steps))
    return _Windows(rows=rows, starts=starts, counts=counts)


def _weighted_mean(windows: _Windows, values: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Per-frame mean of ``values`` [S, n_f, 3] weighted by ``weights`` [S, n_f]."""
    total = windows.sum(values * weights[..., None])
    w = windows.sum(weights)[..., None]
    return np.divide(total, w, out=np.zeros_like(total), where=w > 0)


def _debris_boxes(trial: TrialData) -> list[Box]:
    """Boxes as the simulator places them (:func:`robust_centroidal.sim.world.add_debris`)."""
    from scipy.spatial.transform import Rotation

    boxes = []
    for j, piece in enumerate(trial.debris):
        tilt = np.radians(piece["tilt_deg"])
        # roll about x, pitch about y, then yaw about z (fixed axes), as PyBullet's Euler angles
        rotation = Rotation.from_euler("xyz", [tilt[0], tilt[1], piece["yaw"]]).as_matrix()
        thickness = float(piece["thickness"])
        center = np.array(
            [piece["position"][0], piece["position"][1], trial.ground_height + 0.5 * thickness]
        )
        boxes.append(
            Box(
                name=f"trial/debris/{j:03d}",
                kind="debris",
                center=center,
                rotation=rotation,
                size=np.array([piece["size"][0], piece["size"][1], thickness]),
                color=DEBRIS_COLOR,
            )
        )
    return boxes


def build_trial_scene(
    trial: TrialData,
    plan: MotionPlan | None = None,
    options: SceneOptions | None = None,
    robot: str | None = None,
    title: str | None = None,
) -> Scene:
    """Scene of a simulated trial, overlaid on its plan when ``plan`` is given.

    The 1 kHz series are shown at ``options.frame_dt`` (default: the plan's knot period, 10 ms):
    frame j is the state at ``t_j`` and summarizes the steps from ``t_j`` to ``t_{j+1}``: a
    foot is in contact when it is in more than half of them, its force arrow and contact point
    are the means over its steps in contact, it slips when its slip speed exceeds the
    scenario's ``slip_speed`` in any of them, and the push is shown when it acts in any.

    Shows the measured robot, its contact forces with the ground's friction pyramid
    (``scenario.friction``) oriented along the measured contact normal, slipping feet, the push,
    the debris, and the planned and measured CoM paths. With ``plan`` (a whole-body plan): the
    planned robot as a ghost and the planned forces. The robot drawn is ``robot``, else the one
    the trial file names, else the plan's, else Solo12 (trial files that predate the name).

    Raises:
        ConfigError: without ``robot``, a trial and a plan that name different robots.
    """
    options = options or SceneOptions()
    s = trial.series
    win = _trial_windows(len(s["t"]), trial.sim_dt, options.frame_dt or trial.plan_dt)
    rows = win.rows
    times = s["t"][rows]
    in_contact = s["in_contact"].astype(bool)
    f_ref = _reference_force(s["contact_forces"], in_contact)
    if plan is not None:
        f_ref = _reference_force(plan.forces, plan.contact_active)
    scale, height = _scales(options, f_ref)
    robot_name = _trial_robot(trial, plan, robot)
    q = np.hstack(
        [s["base_position"][rows], s["base_orientation"][rows], s["joint_positions"][rows]]
    )
    robots = [RobotTrack(name="trial/robot", robot=robot_name, q=q)]
    arrows, meshes, markers = _trial_contact_tracks(trial, plan, win, scale, height)
    arrows.append(_push_arrow(s, win, options.push_scale))
    if plan is not None:
        planned_robots, planned_arrows = _planned_overlay(plan, times, robot_name, scale, options)
        robots += planned_robots
        arrows += planned_arrows
    scenario = trial.scenario.get("name", "trial")
    return Scene(
        title=title or f"{scenario} trial, seed {trial.seed}, {trial.engine}",
        times=times,
        robots=tuple(robots),
        arrows=tuple(arrows),
        meshes=tuple(meshes),
        markers=tuple(markers),
        lines=tuple(_trial_com_paths(s)),
        boxes=tuple(_debris_boxes(trial)),
        ground_height=trial.ground_height,
        camera_target=_camera_target(s["base_position"][rows]),
        info={
            "force_scale": scale,
            "pyramid_height": height,
            "mu": trial.friction,
            "frame_stride": int(win.rows[1] - win.rows[0]) if win.n_frames > 1 else 1,
            "metrics": trial.meta.get("metrics", {}),
        },
    )


def _trial_robot(trial: TrialData, plan: MotionPlan | None, robot: str | None) -> str:
    """The robot a trial scene draws: ``robot``, else the trial's, else the plan's, else
    Solo12; a trial and a plan of different robots need ``robot``."""
    planned = plan.robot if plan is not None else None
    if robot is None and trial.robot and planned and trial.robot != planned:
        raise ConfigError(
            f"{trial.source} is a trial of {trial.robot}, the plan is of {planned}: "
            "pass the plan it tracked (or --robot NAME)"
        )
    return robot or trial.robot or planned or "solo12"


def _trial_contact_tracks(
    trial: TrialData, plan: MotionPlan | None, win: _Windows, scale: float, height: float
) -> tuple[list[ArrowTrack], list[MeshTrack], list[MarkerTrack]]:
    """Per foot, frame by frame (see :func:`build_trial_scene`): the measured force arrow, the
    ground's friction pyramid along the measured contact normal, and the slip marker."""
    s, rows = trial.series, win.rows
    in_contact = s["in_contact"].astype(bool)
    contact = win.fraction(in_contact) > 0.5
    forces = _weighted_mean(win, s["contact_forces"], in_contact.astype(float))
    points = _weighted_mean(win, s["contact_points"], in_contact.astype(float))
    normals = _weighted_mean(win, s["contact_normals"], in_contact.astype(float))
    normals[np.linalg.norm(normals, axis=-1) < 1e-9] = (0.0, 0.0, 1.0)
    n_f = in_contact.shape[1]
    arrows, meshes, markers = [], [], []
    pyramid = force_polytope(trial.friction, height) if np.isfinite(trial.friction) else None
    frames = quat_from_matrix(contact_frames(normals))
    feet_names = plan.feet if plan is not None else tuple(f"foot{i}" for i in range(n_f))
    speed = win.max(np.linalg.norm(s["slip_velocities"], axis=-1))
    slipping = contact & (speed > trial.slip_speed)
    for i, foot in enumerate(feet_names):
        arrows.append(
            ArrowTrack(
                name=f"trial/forces/{foot}",
                kind="force",
                origin=points[:, i],
                vector=forces[:, i] * scale,
                visible=contact[:, i],
                color=FORCE_COLOR,
            )
        )
        if pyramid is not None:
            meshes.append(
                _pyramid_track(
                    f"trial/friction/{foot}",
                    "friction_pyramid",
                    pyramid,
                    scale,
                    points[:, i],
                    frames[:, i],
                    contact[:, i],
                    FRICTION_COLOR,
                )
            )
        markers.append(
            MarkerTrack(
                name=f"trial/slip/{foot}",
                kind="slip",
                position=s["feet_positions"][rows, i],
                visible=slipping[:, i],
                radius=0.02,
                color=SLIP_COLOR,
            )
        )
    return arrows, meshes, markers


def _push_arrow(s: Mapping[str, np.ndarray], win: _Windows, push_scale: float) -> ArrowTrack:
    """The push as an arrow ending just above the base (:data:`PUSH_LIFT`), its mean over the
    steps of each frame where it acts, ``push_scale`` m per N."""
    push = win.sum(s["push_force"])
    acting = win.sum(np.linalg.norm(s["push_force"], axis=-1) > 0)
    push_mean = np.divide(push, acting[:, None], out=np.zeros_like(push), where=acting[:, None] > 0)
    push_vec = push_mean * push_scale
    return ArrowTrack(
        name="trial/push",
        kind="push",
        origin=s["base_position"][win.rows] + PUSH_LIFT - push_vec,
        vector=push_vec,
        visible=acting > 0,
        color=PUSH_COLOR,
        radius=0.006,
    )


def _trial_com_paths(s: Mapping[str, np.ndarray]) -> list[Polyline]:
    """The planned and measured CoM paths of a trial's series (those it records)."""
    lines = []
    if "plan_centroidal" in s:
        lines.append(
            Polyline("trial/planned_com_path", "com_path", s["plan_centroidal"][:, :3], COM_COLOR)
        )
    if "centroidal" in s:
        lines.append(
            Polyline(
                "trial/measured_com_path",
                "measured_com_path",
                s["centroidal"][:, :3],
                MEASURED_COM_COLOR,
            )
        )
    return lines


def _planned_overlay(
    plan: MotionPlan, times: np.ndarray, robot: str, scale: float, options: SceneOptions
) -> tuple[list[RobotTrack], list[ArrowTrack]]:
    """The plan under a trial at the trial's frame ``times``: the planned robot as a ghost
    (whole-body plans, ``options.planned_robot``) and the planned force arrows."""
    knots = np.clip(np.rint(times / plan.dt).astype(int), 0, plan.n_knots)
    robots = []
    if plan.has_whole_body and options.planned_robot:
        robots.append(
            RobotTrack(
                name="trial/planned_robot",
                robot=robot,
                q=np.asarray(plan.q)[knots],
                color=GHOST_COLOR,
                kind="planned_robot",
            )
        )
    k_force = np.minimum(knots, plan.n_knots - 1)
    shown = (knots < plan.n_knots) & plan.contact_active[k_force].T
    arrows = [
        ArrowTrack(
            name=f"trial/planned_forces/{foot}",
            kind="planned_force",
            origin=plan.contact_positions[k_force, i],
            vector=plan.forces[k_force, i] * scale,
            visible=shown[i],
            color=PLANNED_FORCE_COLOR,
            radius=0.0025,
        )
        for i, foot in enumerate(plan.feet)
    ]
    return robots, arrows


def build_scene(
    source: MotionPlan | TrialData,
    plan: MotionPlan | None = None,
    options: SceneOptions | None = None,
) -> Scene:
    """Scene of a plan or of a trial (overlaid on ``plan`` when given)."""
    if isinstance(source, TrialData):
        return build_trial_scene(source, plan=plan, options=options)
    if plan is not None:
        raise ConfigError("a second plan can only be overlaid on a trial")
    return build_plan_scene(source, options=options)


def combine_scenes(scenes: Mapping[str, Scene], spacing: float = 0.8, title: str = "") -> Scene:
    """Scenes side by side along -y, ``spacing`` m apart, names prefixed with their keys.

    They must share the frame period; shorter ones hold their last frame.
    """
    if not scenes:
        raise ConfigError("combine_scenes needs at least one scene")
    items = list(scenes.items())
    dt = items[0][1].frame_dt
    for key, sc in items:
        if sc.n_frames > 1 and not np.isclose(sc.frame_dt, dt):
            raise ConfigError(f"scene {key} has frame period {sc.frame_dt}, the first {dt}")
    F = max(sc.n_frames for _, sc in items)
    times = items[0][1].times[0] + np.arange(F) * dt
    parts = [
        _padded(sc, F).translated(np.array([0.0, -j * spacing, 0.0]), prefix=key)
        for j, (key, sc) in enumerate(items)
    ]

    def join(attr: str) -> tuple:
        return tuple(x for p in parts for x in getattr(p, attr))

    return Scene(
        title=title or " | ".join(sc.title for _, sc in items),
        times=times,
        robots=join("robots"),
        arrows=join("arrows"),
        meshes=join("meshes"),
        markers=join("markers"),
        lines=join("lines"),
        ellipsoids=join("ellipsoids"),
        boxes=join("boxes"),
        ground_height=min(p.ground_height for p in parts),
        camera_target=np.mean([p.camera_target for p in parts], axis=0),
        info={key: sc.info for key, sc in items},
    )


def _padded(scene: Scene, F: int) -> Scene:
    """``scene`` extended to F frames by holding its last frame."""
    if scene.n_frames == F:
        return scene

    def pad(track: Any, *attrs: str) -> Any:
        return dataclasses.replace(track, **{a: _pad_last(getattr(track, a), F) for a in attrs})

    return dataclasses.replace(
        scene,
        times=scene.times[0] + np.arange(F) * scene.frame_dt,
        robots=tuple(pad(r, "q") for r in scene.robots),
        arrows=tuple(pad(a, "origin", "vector", "visible") for a in scene.arrows),
        meshes=tuple(pad(m, "position", "quaternion", "visible") for m in scene.meshes),
        markers=tuple(pad(m, "position", "visible") for m in scene.markers),
    )
