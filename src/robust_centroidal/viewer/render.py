"""Rendering of a :class:`~robust_centroidal.viewer.scene.Scene` with meshcat.

A scene becomes a list of meshcat commands: the robot meshes once (through Pinocchio's
``MeshcatVisualizer``, which reads example-robot-data's mesh files; COLLADA files and meshes
above the face budget go as decimated triangle arrays with the file's colours, :mod:`.meshes`),
every other object once, and
one three.js animation clip per moving object with its poses and visibility per frame (keyframes
only where a value changes). Meshes are therefore sent once, however many frames there are.

The commands either go into ONE self-contained HTML page (:func:`scene_html`,
:func:`export_html`: meshcat's viewer JavaScript inlined, the commands inlined as base64 msgpack
and applied in order; no network, no server), or to a live meshcat server (:func:`serve`).
Meshcat's animation panel (play, pause, reset, time scrubber, speed) drives the playback, at
real time: the clip runs at ``1 / frame_dt`` frames per second.
"""

from __future__ import annotations

import base64
import functools
import html
import json
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import require_extra
from ..robot.kinematics import normalized, quat_to_matrix
from .geometry import hull_edges, quat_from_matrix, quat_from_y
from .meshes import DEFAULT_MAX_FACES, check_max_faces
from .scene import ArrowTrack, Color, MarkerTrack, MeshTrack, RobotTrack, Scene

#: Viewer-side camera placement relative to the scene's target [m] (world frame, z up).
CAMERA_OFFSET = np.array([0.4, -0.7, 0.35])
#: Floor slab drawn under the scene [m], and its colour.
FLOOR_SIZE = (4.0, 4.0, 0.01)
FLOOR_COLOR = (0.82, 0.82, 0.8, 1.0)
#: Share of the arrow length taken by its head, and the head radius in shaft radii.
HEAD_LENGTH, HEAD_RADIUS = 0.025, 2.6
#: Loop count of the animation in the HTML page (three.js LoopRepeat).
REPETITIONS = 1000


class _Recorder:
    """A meshcat window that keeps the commands it is given instead of sending them."""

    def __init__(self) -> None:
        self.commands: list[Any] = []

    def send(self, command: Any) -> None:
        self.commands.append(command)


def _color_int(color: Color) -> int:
    r, g, b = (int(round(255 * c)) for c in color[:3])
    return (r << 16) + (g << 8) + b


def _material(color: Color, **extra: Any) -> Any:
    import meshcat.geometry as mg

    opacity = float(color[3])
    if opacity < 1.0:
        extra.setdefault("depthWrite", False)
    return mg.MeshLambertMaterial(color=_color_int(color), opacity=opacity, **extra)


def _key_frames(values: np.ndarray) -> np.ndarray:
    """Frames [K] to keep of a per-frame track [F, ...]: the ends and each side of a change.

    Linear (positions) and discrete (visibility) interpolation between the kept frames
    reproduce every frame's value exactly.
    """
    v = np.asarray(values).reshape(len(values), -1)
    if len(v) <= 2:
        return np.arange(len(v))
    change = np.any(v[1:] != v[:-1], axis=1)  # between j and j+1
    keep = np.zeros(len(v), dtype=bool)
    keep[[0, -1]] = True
    keep[1:] |= change
    keep[:-1] |= change
    return np.flatnonzero(keep)


class _Animation:
    """The scene's animation clips, one per moving path, frame-indexed at ``fps``."""

    def __init__(self, fps: float) -> None:
        from meshcat.animation import Animation

        self.fps = fps
        self.animation = Animation(default_framerate=fps)

    def track(self, vis: Any, name: str, jstype: str, values: np.ndarray) -> None:
        """A track of ``name`` (position, quaternion, scale, visible) on the node ``vis``."""
        from meshcat.animation import AnimationClip, AnimationTrack

        clips = self.animation.clips
        if vis.path not in clips:
            clips[vis.path] = AnimationClip(fps=self.fps)
        frames = _key_frames(values)
        if jstype == "boolean":
            vals = [bool(values[j]) for j in frames]
        else:
            vals = [[float(x) for x in np.ravel(values[j])] for j in frames]
        clips[vis.path].tracks[name] = AnimationTrack(name, jstype, [int(j) for j in frames], vals)

    def pose(self, vis: Any, position: np.ndarray, quaternion: np.ndarray | None = None) -> None:
        self.track(vis, "position", "vector3", np.asarray(position, dtype=np.float32))
        if quaternion is not None:
            self.track(vis, "quaternion", "quaternion", np.asarray(quaternion, dtype=np.float32))

    def visible(self, vis: Any, visible: np.ndarray) -> None:
        self.track(vis, "visible", "boolean", np.asarray(visible, dtype=bool))


@functools.lru_cache(maxsize=8)
def _visual_model(robot_name: str) -> tuple[Any, Any]:
    """Pinocchio model and VISUAL geometry model of an example-robot-data robot (read-only:
    cached, reading the meshes takes seconds)."""
    import pinocchio as pin

    from ..robot.model import load_robot

    robot = load_robot(robot_name)
    urdf = Path(robot.urdf_path).resolve()
    # package://<package>/... URIs resolve against the folders that contain the package
    package_dirs = [str(p) for p in urdf.parents]
    visual = pin.buildGeomFromUrdf(
        robot.model, str(urdf), pin.GeometryType.VISUAL, package_dirs=package_dirs
    )
    return robot.model, visual


def _compact_mesh(obj: Any, max_faces: int) -> Any:
    """The :class:`~.meshes.VisualMesh` that replaces a geometry object's mesh file in the page,
    or None to let Pinocchio send the file itself (STL/OBJ files within the face budget; not a
    mesh file; a file from which trimesh reads no triangle). COLLADA files are replaced
    otherwise: their text is ~80 bytes per face."""
    from .meshes import NoTriangles, load_visual_mesh

    path = Path(obj.meshPath) if obj.meshPath else None
    if path is None or not path.is_file() or not hasattr(obj.geometry, "num_tris"):
        return None
    if path.suffix.lower() != ".dae" and obj.geometry.num_tris <= max_faces:
        return None
    try:
        return load_visual_mesh(path, max_faces)
    except NoTriangles:  # meshcat's own COLLADA loader draws the file
        return None


def _mesh_object(mesh: Any, urdf_color: np.ndarray, color: Color | None) -> tuple[Any, Any]:
    """Meshcat geometry and material of a compact mesh: the file's colours per face (the URDF
    colour where the file gives none), or the one colour ``color`` (a ghost)."""
    import meshcat.geometry as mg

    rgba = np.asarray(urdf_color if color is None else color, dtype=float)
    vertex_colors = None
    if color is None and np.any(np.isfinite(mesh.face_colors[:, 0])):
        per_vertex = mesh.vertex_colors(rgba[:3])
        colors = np.unique(per_vertex, axis=0)
        if len(colors) == 1:
            rgba = np.r_[colors[0], rgba[3]]
        else:
            vertex_colors = per_vertex
            rgba = np.r_[1.0, 1.0, 1.0, rgba[3]]
    extra: dict[str, Any] = {"vertexColors": vertex_colors is not None}
    if rgba[3] < 1.0:
        extra.update(transparent=True, opacity=float(rgba[3]), depthWrite=False)
    material = mg.MeshPhongMaterial(color=_color_int(tuple(rgba)), **extra)
    return mg.TriangularMeshGeometry(mesh.vertices, mesh.faces, vertex_colors), material


def _add_robot(vis: Any, anim: _Animation, track: RobotTrack, models: dict, max_faces: int) -> None:
    import pinocchio as pin
    from pinocchio.visualize import MeshcatVisualizer

    class _CompactVisualizer(MeshcatVisualizer):
        """Pinocchio's visualizer, sending big or COLLADA meshes as compact triangle arrays."""

        def loadViewerGeometryObject(self, geometry_object, geometry_type, color=None):
            mesh = _compact_mesh(geometry_object, max_faces)
            if mesh is None:
                return super().loadViewerGeometryObject(geometry_object, geometry_type, color)
            node = self.viewer[self.getViewerNodeName(geometry_object, geometry_type)]
            node.set_object(*_mesh_object(mesh, geometry_object.meshColor, color))

    if track.robot not in models:
        models[track.robot] = _visual_model(track.robot)
    model, visual = models[track.robot]
    if track.q.shape[1] != model.nq:
        from ..errors import PlanFileError

        raise PlanFileError(
            f"{track.name}: configurations have {track.q.shape[1]} entries, robot "
            f"{track.robot} has nq = {model.nq}"
        )
    viz = _CompactVisualizer(model, None, visual)
    viz.initViewer(viewer=vis)
    color = None if track.color is None else list(track.color)
    viz.loadViewerModel(rootNodeName=track.name, visual_color=color)
    data, gdata = model.createData(), pin.GeometryData(visual)
    n_geom = len(visual.geometryObjects)
    H = np.empty((len(track.q), n_geom, 4, 4))
    for j, q in enumerate(track.q):
        pin.forwardKinematics(model, data, q)
        pin.updateGeometryPlacements(model, data, visual, gdata)
        for g in range(n_geom):
            H[j, g] = gdata.oMg[g].homogeneous
    quats = quat_from_matrix(H[:, :, :3, :3])
    for g, obj in enumerate(visual.geometryObjects):
        node = vis[viz.getViewerNodeName(obj, pin.GeometryType.VISUAL)]
        anim.pose(node, H[:, g, :3, 3], quats[:, g])
        if not np.allclose(obj.meshScale, 1.0):
            node.set_property("scale", [float(s) for s in obj.meshScale])


def _add_arrow(vis: Any, anim: _Animation, arrow: ArrowTrack) -> None:
    import meshcat.geometry as mg

    node = vis[arrow.name]
    material = _material(arrow.color)
    node["shaft"].set_object(mg.Cylinder(1.0, arrow.radius), material)
    head = HEAD_RADIUS * arrow.radius
    node["head"].set_object(mg.Cylinder(HEAD_LENGTH, radiusTop=0.0, radiusBottom=head), material)
    length = np.linalg.norm(arrow.vector, axis=-1)
    s = np.minimum(1.0, length / HEAD_LENGTH)  # short arrows: shrink the head
    shaft = np.maximum(length - s * HEAD_LENGTH, 1e-5)
    zero, one = np.zeros_like(length), np.ones_like(length)
    anim.pose(node, arrow.origin, quat_from_y(arrow.vector))
    anim.visible(node, arrow.visible & (length > 0))
    anim.track(node["shaft"], "position", "vector3", np.stack([zero, 0.5 * shaft, zero], -1))
    anim.track(node["shaft"], "scale", "vector3", np.stack([one, shaft, one], -1))
    head_y = length - 0.5 * s * HEAD_LENGTH
    anim.track(node["head"], "position", "vector3", np.stack([zero, head_y, zero], -1))
    anim.track(node["head"], "scale", "vector3", np.stack([s, s, s], -1))


def _add_mesh(vis: Any, anim: _Animation, mesh: MeshTrack) -> None:
    import meshcat.geometry as mg

    node = vis[mesh.name]
    node["faces"].set_object(
        mg.TriangularMeshGeometry(mesh.vertices, mesh.faces), _material(mesh.color)
    )
    edges = hull_edges(mesh.vertices, mesh.faces)
    points = mesh.vertices[edges.reshape(-1)].T.astype(np.float32)
    line_color = (*mesh.color[:3], min(1.0, 2.5 * mesh.color[3]))
    node["edges"].set_object(
        mg.LineSegments(
            mg.PointsGeometry(points),
            mg.LineBasicMaterial(
                color=_color_int(line_color), opacity=line_color[3], transparent=True
            ),
        )
    )
    moving = np.ptp(mesh.position, axis=0).max() > 0 or np.ptp(mesh.quaternion, axis=0).max() > 0
    if moving:
        anim.pose(node, mesh.position, mesh.quaternion)
    else:
        T = np.eye(4)
        T[:3, 3] = mesh.position[0]
        T[:3, :3] = quat_to_matrix(normalized(mesh.quaternion[0]))
        node.set_transform(T)
    anim.visible(node, mesh.visible)


def _add_marker(vis: Any, anim: _Animation, marker: MarkerTrack) -> None:
    import meshcat.geometry as mg

    node = vis[marker.name]
    node.set_object(mg.Sphere(marker.radius), _material(marker.color))
    anim.pose(node, marker.position)
    anim.visible(node, marker.visible)


def _add_static(vis: Any, scene: Scene) -> None:
    import meshcat.geometry as mg

    for line in scene.lines:
        vis[line.name].set_object(
            mg.Line(
                mg.PointsGeometry(np.asarray(line.points, dtype=np.float32).T),
                mg.LineBasicMaterial(color=_color_int(line.color), linewidth=2),
            )
        )
    for e in scene.ellipsoids:
        T = np.eye(4)
        T[:3, :3] = e.rotation @ np.diag(np.maximum(e.radii, 1e-5))
        T[:3, 3] = e.center
        vis[e.name].set_object(mg.Sphere(1.0), _material(e.color))
        vis[e.name].set_transform(T)
    for b in scene.boxes:
        T = np.eye(4)
        T[:3, :3] = b.rotation
        T[:3, 3] = b.center
        vis[b.name].set_object(mg.Box(b.size), _material(b.color))
        vis[b.name].set_transform(T)


def _add_floor(vis: Any, scene: Scene) -> None:
    """A floor slab under the scene (top at ``ground_height``) in place of meshcat's grid and
    axes.

    (Software WebGL, as in headless browsers, drops the grid's long lines that cross the
    camera plane, which leaves a stray band in the sky.)
    """
    import meshcat.geometry as mg

    vis["/Grid"].set_property("visible", False)
    vis["/Axes"].set_property("visible", False)
    T = np.eye(4)
    T[:2, 3] = scene.camera_target[:2]
    T[2, 3] = scene.ground_height - 0.5 * FLOOR_SIZE[2]
    vis["floor"].set_object(mg.Box(FLOOR_SIZE), _material(FLOOR_COLOR))
    vis["floor"].set_transform(T)


def scene_commands(scene: Scene, max_faces: int = DEFAULT_MAX_FACES) -> list[Any]:
    """The meshcat commands that draw and animate ``scene``, in order.

    ``max_faces``: face budget of each robot mesh sent (see :mod:`.meshes`; >= 100).

    Raises:
        MissingExtraError: the ``viewer`` extra (meshcat, trimesh, ...) is not installed.
    """
    require_extra("viewer", "the 3-D viewer")
    import meshcat
    from meshcat.commands import SetAnimation

    max_faces = check_max_faces(max_faces)
    recorder = _Recorder()
    vis = meshcat.Visualizer(window=recorder)
    anim = _Animation(fps=1.0 / scene.frame_dt)
    _add_floor(vis, scene)
    camera = scene.camera_target + CAMERA_OFFSET
    # the camera lives in three.js's y-up frame: world (x, y, z) -> (x, z, -y)
    vis["/Cameras/default/rotated/<object>"].set_property(
        "position", [float(camera[0]), float(camera[2]), float(-camera[1])]
    )
    models: dict = {}
    for robot in scene.robots:
        _add_robot(vis, anim, robot, models, max_faces)
    for arrow in scene.arrows:
        _add_arrow(vis, anim, arrow)
    for mesh in scene.meshes:
        _add_mesh(vis, anim, mesh)
    for marker in scene.markers:
        _add_marker(vis, anim, marker)
    _add_static(vis, scene)
    recorder.commands.append(SetAnimation(anim.animation, play=True, repetitions=REPETITIONS))
    return recorder.commands


def _packed(commands: Iterable[Any]) -> list[str]:
    import umsgpack

    return [base64.b64encode(umsgpack.packb(c.lower())).decode("ascii") for c in commands]


def _viewer_js() -> str:
    import meshcat

    path = Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js"
    return path.read_text(encoding="utf-8")


_PAGE = """<!DOCTYPE html>
<html>
<head>
<meta charset="utf-8">
<title>{title}</title>
<style>
body {{ margin: 0; font-family: sans-serif; }}
#meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
#legend {{ position: absolute; left: 8px; top: 8px; padding: 6px 10px; font-size: 13px;
  background: rgba(255, 255, 255, 0.85); border-radius: 4px; line-height: 1.5; }}
#legend span {{ display: inline-block; width: 10px; height: 10px; margin-right: 5px; }}
</style>
</head>
<body>
<div id="meshcat-pane"></div>
<div id="legend"><b>{title}</b><br>{legend}</div>
<script>{viewer_js}</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
var commands = {commands};
function decode(b64) {{
  var s = atob(b64), bytes = new Uint8Array(s.length);
  for (var i = 0; i < s.length; i++) bytes[i] = s.charCodeAt(i);
  return bytes;
}}
for (var i = 0; i < commands.length; i++) viewer.handle_command_bytearray(decode(commands[i]));
viewer.controls.target.set({target});
viewer.controls.update();
viewer.set_dirty();
</script>
</body>
</html>
"""

_LEGEND = {
    "force": "contact force",
    "planned_force": "planned force",
    "friction_pyramid": "friction pyramid",
    "backoff_pyramid": "backed-off pyramid",
    "com_path": "planned CoM",
    "measured_com_path": "measured CoM",
    "com_ellipsoid": "CoM 2-sigma ellipsoid",
    "push": "push",
    "slip": "slipping foot",
    "debris": "debris",
    "planned_robot": "planned robot",
}


def _legend(scene: Scene) -> str:
    seen: dict[str, Color] = {}
    for obj in (*scene.robots, *scene.tracks(), *scene.lines, *scene.ellipsoids, *scene.boxes):
        if obj.kind in _LEGEND and obj.kind not in seen and obj.color is not None:
            seen[obj.kind] = obj.color
    items = []
    for kind, color in seen.items():
        rgb = ",".join(str(int(round(255 * c))) for c in color[:3])
        items.append(f'<span style="background: rgb({rgb})"></span>{html.escape(_LEGEND[kind])}')
    return "<br>".join(items)


def scene_html(scene: Scene, max_faces: int = DEFAULT_MAX_FACES) -> str:
    """ONE self-contained HTML document that shows and animates ``scene`` (works offline).

    ``max_faces``: face budget of each robot mesh (see :mod:`.meshes`).
    """
    t = scene.camera_target
    return _PAGE.format(
        title=html.escape(scene.title),
        legend=_legend(scene),
        viewer_js=_viewer_js(),
        commands=json.dumps(_packed(scene_commands(scene, max_faces))),
        target=f"{t[0]:.6g}, {t[2]:.6g}, {-t[1]:.6g}",
    )


def export_html(scene: Scene, path: str | Path, max_faces: int = DEFAULT_MAX_FACES) -> Path:
    """Write :func:`scene_html` to ``path`` (parent folders created); returns the path."""
    page = scene_html(scene, max_faces)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(page, encoding="utf-8")
    return path


def serve(scene: Scene, max_faces: int = DEFAULT_MAX_FACES) -> Any:
    """Draw ``scene`` in a new live meshcat server; returns its ``meshcat.Visualizer``.

    The server runs until the returned visualizer's process ends; its URL is ``vis.url()``.
    """
    require_extra("viewer", "the live 3-D viewer")
    import meshcat

    vis = meshcat.Visualizer()
    for command in scene_commands(scene, max_faces):
        vis.window.send(command)
    return vis
