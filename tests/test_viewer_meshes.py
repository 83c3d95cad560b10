"""The viewer's compact robot meshes: decimation within a face budget, pages of big robots.

The reference geometry is Pinocchio's own copy of each mesh (coal's BVH, read by assimp), an
independent reader of the same files.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from robust_centroidal.errors import ConfigError
from robust_centroidal.robot.model import load_robot
from robust_centroidal.viewer import Scene, export_html, meshes, scene_html
from robust_centroidal.viewer.meshes import DEFAULT_MAX_FACES, check_max_faces, load_visual_mesh
from robust_centroidal.viewer.render import _visual_model
from robust_centroidal.viewer.scene import RobotTrack
from test_viewer import _unpack_page
from test_viewer_browser import Page, _check_rendered

#: Largest move of a face of the bounding box by decimation, in mesh diagonals.
BBOX_TOLERANCE = 0.02
#: Size budget of a Go1 page with two robots (measured robot and its ghost) [bytes].
PAGE_BUDGET = 10e6


@pytest.fixture(autouse=True, scope="module")
def _fresh_mesh_cache(tmp_path_factory):
    """Decimate afresh here: an empty disk cache of this module's own, an empty memory cache."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("XDG_CACHE_HOME", str(tmp_path_factory.mktemp("cache")))
        meshes._load.cache_clear()
        yield
    meshes._load.cache_clear()


def _geometry(robot: str, name: str):
    _, visual = _visual_model(robot)
    return visual.geometryObjects[visual.getGeometryId(name)]


def _coal_vertices(obj) -> np.ndarray:
    return np.asarray(obj.geometry.vertices())


@pytest.mark.parametrize(
    ("robot", "name", "max_faces"),
    [
        pytest.param("go1", "trunk_0", DEFAULT_MAX_FACES, marks=pytest.mark.slow),
        pytest.param("go1", "FL_calf_0", 2000, marks=pytest.mark.slow),
        pytest.param("a1", "trunk_0", 500, marks=pytest.mark.slow),
    ],
)
def test_decimated_mesh_keeps_bounding_box_within_budget(robot, name, max_faces):
    obj = _geometry(robot, name)
    mesh = load_visual_mesh(obj.meshPath, max_faces)
    assert obj.geometry.num_tris > max_faces  # decimated
    assert mesh.n_faces_file == obj.geometry.num_tris
    assert len(mesh.faces) <= max_faces
    assert len(mesh.faces) > 0.5 * max_faces  # not degenerate: most of the budget is used
    reference = _coal_vertices(obj)
    diagonal = np.linalg.norm(np.ptp(reference, axis=0))
    used = mesh.vertices[np.unique(mesh.faces)]
    np.testing.assert_allclose(used.min(0), reference.min(0), atol=BBOX_TOLERANCE * diagonal)
    np.testing.assert_allclose(used.max(0), reference.max(0), atol=BBOX_TOLERANCE * diagonal)


def test_disk_cache_gives_the_decimated_mesh_again(tmp_path, monkeypatch):
    """A second process (memory cache cleared) reads the disk cache: the same arrays (A1's hip,
    9014 faces decimated to 500: a cheap decimation)."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    obj = _geometry("a1", "FR_hip_0")
    assert obj.geometry.num_tris > 500
    path = obj.meshPath
    meshes._load.cache_clear()
    first = load_visual_mesh(path, 500)
    (cached,) = (tmp_path / "robust_centroidal" / "meshes").glob("*.npz")
    meshes._load.cache_clear()
    again = load_visual_mesh(path, 500)
    assert again is not first
    for name in ("vertices", "faces", "face_colors", "n_faces_file"):
        np.testing.assert_array_equal(getattr(again, name), getattr(first, name))
    cached.write_bytes(b"not an npz")  # a broken cache file is decimated again
    meshes._load.cache_clear()
    np.testing.assert_array_equal(load_visual_mesh(path, 500).faces, first.faces)
    meshes._load.cache_clear()


def test_small_mesh_kept_with_its_colour():
    """Go1's depth camera (1232 faces): every face kept, the COLLADA diffuse colour on each."""
    obj = _geometry("go1", "camera_chin_0")
    mesh = load_visual_mesh(obj.meshPath)
    assert len(mesh.faces) == obj.geometry.num_tris
    reference = _coal_vertices(obj)
    np.testing.assert_allclose(mesh.vertices.min(0), reference.min(0), atol=1e-6)
    np.testing.assert_allclose(mesh.vertices.max(0), reference.max(0), atol=1e-6)
    ns = {"c": "http://www.collada.org/2005/11/COLLADASchema"}
    diffuse = ET.parse(obj.meshPath).find(".//c:diffuse/c:color", ns)
    rgba = np.array(diffuse.text.split(), dtype=float)
    np.testing.assert_allclose(mesh.face_colors, np.tile(rgba, (len(mesh.faces), 1)), atol=3e-3)


def test_face_budget_is_validated():
    for bad in (50, 1.5, True, "8000", None):
        with pytest.raises(ConfigError, match="max_faces must be an integer >= 100"):
            check_max_faces(bad)
    assert check_max_faces(np.int64(100)) == 100


@pytest.mark.slow
def test_a_collada_file_trimesh_reads_no_triangle_from_is_sent_as_the_file():
    """ANYmal's feet (a broken texture reference: pycollada drops the node): the page sends the
    file for meshcat to draw instead of failing (a reproduce on ANYmal failed writing its HTML)."""
    from robust_centroidal.viewer.render import _compact_mesh

    foot = _geometry("anymal", "LF_ADAPTER_0")
    assert foot.meshPath.endswith(".dae") and foot.geometry.num_tris > 0
    with pytest.raises(meshes.NoTriangles):
        load_visual_mesh(foot.meshPath)
    assert _compact_mesh(foot, DEFAULT_MAX_FACES) is None
    robot = RobotTrack(name="r", robot="anymal", q=load_robot("anymal").q0[None])
    commands = _unpack_page(scene_html(Scene(title="anymal", times=np.zeros(1), robots=(robot,))))
    feet = [
        c["object"]["object"]
        for c in commands
        if c["type"] == "set_object" and c["path"].endswith("_ADAPTER_0")
    ]
    assert len(feet) == 4 and all(f.get("format") == "dae" for f in feet)


def _go1_scene() -> Scene:
    """A few frames of Go1 standing, with a ghost copy (as a trial over its plan)."""
    robot = load_robot("go1")
    q = np.tile(robot.q0, (5, 1))
    q[:, 0] = np.linspace(0.0, 0.1, 5)
    return Scene(
        title="go1",
        times=0.02 * np.arange(5),
        robots=(
            RobotTrack(name="trial/robot", robot="go1", q=q),
            RobotTrack(
                name="trial/planned_robot",
                robot="go1",
                q=q,
                color=(0.2, 0.5, 0.9, 0.3),
                kind="planned_robot",
            ),
        ),
    )


@pytest.fixture(scope="module")
def go1_page() -> str:
    return scene_html(_go1_scene())


@pytest.mark.slow
def test_go1_page_is_small_and_has_every_visual(go1_page):
    assert len(go1_page.encode()) < PAGE_BUDGET
    _, visual = _visual_model("go1")
    commands = _unpack_page(go1_page)
    for root in ("trial/robot", "trial/planned_robot"):
        paths = [
            c["path"]
            for c in commands
            if c["type"] == "set_object" and c["path"].startswith(f"/meshcat/{root}/visuals/")
        ]
        assert len(paths) == len(set(paths)) == len(visual.geometryObjects)
    objects = [c["object"].get("object", {}) for c in commands if c["type"] == "set_object"]
    assert not [o for o in objects if o.get("format") == "dae"]  # no COLLADA text left
    with pytest.raises(ConfigError, match="max_faces"):
        scene_html(_go1_scene(), max_faces=10)


@pytest.mark.slow
def test_go1_ghost_takes_its_colour(go1_page):
    commands = _unpack_page(go1_page)
    trunk = next(c for c in commands if c["path"] == "/meshcat/trial/planned_robot/visuals/trunk_0")
    (material,) = trunk["object"]["materials"]
    assert material["color"] == (51 << 16) + (128 << 8) + 230
    assert material["opacity"] == pytest.approx(0.3) and material["transparent"]
    assert not material.get("vertexColors")


@pytest.mark.slow
@pytest.mark.browser
@pytest.mark.integration
def test_go1_page_renders(browser, tmp_path):
    path = export_html(_go1_scene(), tmp_path / "go1.html")
    page = Page(browser, path)
    try:
        page.seek(0.03)
        image = page.screenshot(tmp_path / "go1.png")
        _check_rendered(image)
        assert page.errors == []
        assert re.match(r"file:", page.requests[0])
    finally:
        page.close()


def test_view_rejects_a_small_face_budget_before_any_work(tmp_path, capsys):
    from robust_centroidal.cli import main

    missing = tmp_path / "no_such_plan.npz"  # not read: the budget is checked first
    assert main(["view", str(missing), "--max-faces", "50"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.splitlines() == [err] and "--max-faces must be an integer >= 100, got 50" in err
