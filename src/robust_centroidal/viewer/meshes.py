"""Compact copies of a robot's visual meshes for the viewer page (trimesh, fast-simplification).

A mesh file (COLLADA, STL, OBJ: whatever trimesh reads) becomes one triangle mesh in the file's
frame: ``vertices`` [V, 3] (float32, the file's units scaled to metres as trimesh reads them),
``faces`` [F, 3] (uint32) and per-face ``face_colors`` [F, 4] (RGBA in [0, 1], the colour of
each sub-mesh's material in the file; NaN where the file gives none). Meshes above a face
budget are decimated (quadric edge collapse, each colour's faces apart, the budget shared by
face count); vertices are then split where faces meet at more than ``SHARP_ANGLE`` so
that per-vertex normals (three.js computes them) keep the hard edges of CAD parts.

Decimating a large CAD file takes seconds (``docs/decisions/viewer_page_size.md``), so results
are kept in
memory and on disk, in ``$XDG_CACHE_HOME/robust_centroidal/meshes`` (default ``~/.cache``), one
``.npz`` per file, modification time, size and budget; a cache that cannot be written is skipped.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from ..robot.asset_cache import derived_file

#: Default face budget of one visual mesh (Go1's trunk has 351k faces;
#: docs/decisions/viewer_page_size.md).
DEFAULT_MAX_FACES = 8000
#: Smallest allowed face budget (a few faces per part of a multi-part CAD file).
MIN_MAX_FACES = 100
#: Faces meeting at more than this angle [rad] get their own vertices (a hard edge).
SHARP_ANGLE = np.radians(30.0)
#: First grid cell of the vertex clustering that precedes decimation where decimation alone
#: cannot reach the budget, in mesh diagonals.
CLUSTER_CELL = 1e-3


@dataclass(frozen=True, eq=False)
class VisualMesh:
    """One visual mesh: ``vertices`` [V, 3] [m], ``faces`` [F, 3], ``face_colors`` [F, 4].

    ``n_faces_file`` is the face count of the file (before decimation).
    """

    vertices: np.ndarray
    faces: np.ndarray
    face_colors: np.ndarray
    n_faces_file: int

    @property
    def has_colors(self) -> bool:
        """Whether the file gives a colour to every face."""
        return bool(np.all(np.isfinite(self.face_colors)))

    def vertex_colors(self, fill: np.ndarray) -> np.ndarray:
        """Per-vertex RGB [V, 3]: each vertex takes the colour of its faces (``fill`` [3] where
        the file gives none). Vertices are never shared by faces of two colours."""
        colors = np.where(np.isfinite(self.face_colors[:, :3]), self.face_colors[:, :3], fill)
        out = np.tile(np.asarray(fill, dtype=np.float32), (len(self.vertices), 1))
        out[self.faces.reshape(-1)] = np.repeat(colors, 3, axis=0)
        return out


def check_max_faces(max_faces: object, field: str = "viewer max_faces") -> int:
    """``max_faces`` if it is an integer >= :data:`MIN_MAX_FACES`, else a ConfigError naming
    ``field``."""
    integer = isinstance(max_faces, int | np.integer) and not isinstance(max_faces, bool)
    if not integer or max_faces < MIN_MAX_FACES:
        raise ConfigError(f"{field} must be an integer >= {MIN_MAX_FACES}, got {max_faces!r}")
    return int(max_faces)


def _material_color(visual) -> np.ndarray:
    """RGBA in [0, 1] of a trimesh visual's material or colours (NaN when it has none)."""
    material = getattr(visual, "material", None)
    color = getattr(material, "main_color", None) if material is not None else None
    if color is None and getattr(visual, "kind", None) in ("face", "vertex"):
        color = visual.main_color
    if color is None:
        return np.full(4, np.nan)
    return np.asarray(color, dtype=float) / 255.0


class NoTriangles(ValueError):
    """trimesh reads no triangle from a mesh file (ANYmal's COLLADA feet: a broken texture
    reference makes pycollada drop the file's only node)."""


def _parts(path: Path) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Sub-meshes of a file in its frame, one per colour: (vertices [V, 3], faces [F, 3],
    RGBA [4]) with coincident vertices merged (whatever their normals)."""
    import trimesh

    scene = trimesh.load(str(path), force="scene")
    groups: dict[tuple, list] = {}
    for name in scene.graph.nodes_geometry:
        transform, geometry_name = scene.graph[name]
        mesh = scene.geometry[geometry_name]
        if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
            continue
        color = _material_color(mesh.visual)
        part = trimesh.Trimesh(
            trimesh.transform_points(mesh.vertices, transform), mesh.faces, process=False
        )
        groups.setdefault(tuple(np.round(color, 4)), []).append(part)
    if not groups:
        raise NoTriangles(f"{path}: no triangles")
    out = []
    for color, parts in groups.items():
        mesh = trimesh.util.concatenate(parts)
        mesh.merge_vertices(merge_tex=True, merge_norm=True)
        out.append((np.asarray(mesh.vertices), np.asarray(mesh.faces), np.array(color)))
    return out


def _budgets(n_faces: list[int], max_faces: int) -> list[int]:
    """Faces [G] allowed per colour group: shares of ``max_faces`` by face count, >= 1 each,
    summing to at most ``max_faces`` (at most the group's own count)."""
    total = sum(n_faces)
    budget = [min(n, max(1, max_faces * n // total)) for n in n_faces]
    while sum(budget) > max_faces:
        budget[int(np.argmax(budget))] -= sum(budget) - max_faces
    return budget


def _cluster(vertices: np.ndarray, faces: np.ndarray, cell: float) -> tuple[np.ndarray, np.ndarray]:
    """Vertices merged on a grid of ``cell`` [m] (trimesh), collapsed and repeated faces dropped."""
    import trimesh

    mesh = trimesh.Trimesh(vertices / cell, faces, process=False)
    mesh.merge_vertices(digits_vertex=0)
    mesh.update_faces(mesh.nondegenerate_faces())
    mesh.update_faces(mesh.unique_faces())
    mesh.remove_unreferenced_vertices()
    return np.asarray(mesh.vertices) * cell, np.asarray(mesh.faces)


def _decimate(
    vertices: np.ndarray, faces: np.ndarray, max_faces: int
) -> tuple[np.ndarray, np.ndarray]:
    """At most ``max_faces`` faces: quadric decimation (fast-simplification).

    Where it stops above the budget (CAD files with thousands of small closed parts: screws,
    each kept at >= 4 faces), vertices are first merged on a grid of :data:`CLUSTER_CELL`
    times the mesh diagonal, doubled until the budget is met (vertices move by at most half a
    cell per axis).
    """
    import fast_simplification

    diagonal = float(np.linalg.norm(np.ptp(vertices, axis=0)))
    v, f = vertices, faces
    for k in range(12):
        if len(f) > max_faces:
            v, f = fast_simplification.simplify(v, f, target_count=max_faces)
        if len(f) <= max_faces:
            return v, f
        v, f = _cluster(vertices, faces, CLUSTER_CELL * diagonal * 2**k)
    raise ValueError(f"decimation did not reach {max_faces} faces ({len(f)})")


def _sharp_edges_split(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The same faces (reordered) with vertices split where faces meet at more than
    :data:`SHARP_ANGLE`, so that averaged vertex normals keep hard edges."""
    import trimesh

    mesh = trimesh.Trimesh(vertices, faces, process=False)
    smooth = trimesh.graph.smooth_shade(mesh, angle=SHARP_ANGLE)
    if len(smooth.faces) != len(faces):  # (trimesh warns) keep the mesh as it is
        return vertices, faces
    return np.asarray(smooth.vertices), np.asarray(smooth.faces)


#: Version of the decimation: part of the disk cache key (change it when the output changes).
CACHE_VERSION = 1


def _cache_file(path: Path, max_faces: int) -> Path:
    return derived_file("meshes", path, ".npz", CACHE_VERSION, max_faces)


def _freeze(mesh: VisualMesh) -> VisualMesh:
    for array in (mesh.vertices, mesh.faces, mesh.face_colors):
        array.flags.writeable = False
    return mesh


@lru_cache(maxsize=64)
def _load(path: str, mtime: float, max_faces: int) -> VisualMesh:
    cache = _cache_file(Path(path), max_faces)
    try:
        with np.load(cache) as data:
            return _freeze(
                VisualMesh(
                    vertices=data["vertices"],
                    faces=data["faces"],
                    face_colors=data["face_colors"],
                    n_faces_file=int(data["n_faces_file"]),
                )
            )
    except (OSError, KeyError, ValueError):
        pass
    mesh = _decimated(Path(path), max_faces)
    try:
        cache.parent.mkdir(parents=True, exist_ok=True)
        partial = cache.with_suffix(f".{os.getpid()}.tmp.npz")
        np.savez(
            partial,
            vertices=mesh.vertices,
            faces=mesh.faces,
            face_colors=mesh.face_colors,
            n_faces_file=mesh.n_faces_file,
        )
        partial.replace(cache)
    except OSError:
        pass
    return mesh


def _decimated(path: Path, max_faces: int) -> VisualMesh:
    groups = _parts(path)
    n_faces = [len(f) for _, f, _ in groups]
    vertices, faces, colors, offset = [], [], [], 0
    for (v, f, color), budget in zip(groups, _budgets(n_faces, max_faces), strict=True):
        if budget < len(f):
            v, f = _decimate(v, f, budget)
        v, f = _sharp_edges_split(v, f)
        vertices.append(v)
        faces.append(f + offset)
        colors.append(np.tile(color, (len(f), 1)))
        offset += len(v)
    out = VisualMesh(
        vertices=np.vstack(vertices).astype(np.float32),
        faces=np.vstack(faces).astype(np.uint32),
        face_colors=np.vstack(colors).astype(np.float32),
        n_faces_file=sum(n_faces),
    )
    return _freeze(out)


def load_visual_mesh(path: str | Path, max_faces: int = DEFAULT_MAX_FACES) -> VisualMesh:
    """The mesh file ``path`` as one :class:`VisualMesh` of at most ``max_faces`` faces.

    Cached per file (and its modification time) and budget, in memory and on disk.
    """
    max_faces = check_max_faces(max_faces)
    path = Path(path).resolve()
    return _load(str(path), path.stat().st_mtime, max_faces)
