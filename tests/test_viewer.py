"""The 3-D viewer: scene content per frame, its geometry, and the self-contained HTML page.

Browser checks of the page are in ``test_viewer_browser.py``.
"""

from __future__ import annotations

import base64
import json
import re
from itertools import combinations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from scipy.stats import chi2

from robust_centroidal.centroidal.problem import friction_faces
from robust_centroidal.cli import main
from robust_centroidal.errors import ConfigError, PlanFileError
from robust_centroidal.pipeline import plan_motion
from robust_centroidal.plans.file_format import save_plan
from robust_centroidal.sim import save_trial
from robust_centroidal.viewer import (
    SceneOptions,
    TrialData,
    build_plan_scene,
    build_scene,
    build_trial_scene,
    combine_scenes,
    load_trial,
    load_viewable,
    scene_commands,
    scene_html,
    trial_from_result,
)
from robust_centroidal.viewer.geometry import (
    contact_frames,
    covariance_ellipsoid,
    force_polytope,
    hull_edges,
    quat_from_y,
)
from robust_centroidal.viewer.render import _key_frames
from robust_centroidal.viewer.scene import PUSH_LIFT
from robust_centroidal.viewer.sources import trial_from_mapping

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def trial(trial_result):
    return trial_from_result(trial_result)


@pytest.fixture(scope="module")
def plan_scene(wb_plan):
    return build_plan_scene(wb_plan)


def _unpack_page(page: str) -> list[dict]:
    """The meshcat commands inlined in a page written by scene_html."""
    import umsgpack

    match = re.search(r"var commands = (\[.*?\]);\n", page, flags=re.S)
    assert match, "no command list in the page"
    return [umsgpack.unpackb(base64.b64decode(c)) for c in json.loads(match.group(1))]


# --- geometry ---------------------------------------------------------------------------------


def _brute_force_vertices(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Vertices of {A x <= b} by solving every triple of planes (independent of Qhull)."""
    points = []
    for rows in combinations(range(len(A)), 3):
        M = A[list(rows)]
        if abs(np.linalg.det(M)) < 1e-12:
            continue
        x = np.linalg.solve(M, b[list(rows)])
        if np.all(A @ x <= b + 1e-9):
            points.append(x)
    return np.unique(np.round(points, 9), axis=0)


@pytest.mark.parametrize("seed", range(6))
def test_force_polytope_vertices_match_plane_triples(seed):
    rng = np.random.default_rng(seed)
    mu, height = rng.uniform(0.3, 1.0), rng.uniform(5.0, 30.0)
    eta = rng.uniform(0.0, 0.3 * mu * height, size=5) if seed else np.zeros(5)
    polytope = force_polytope(mu, height, eta)
    assert polytope is not None
    vertices, faces = polytope
    A = np.vstack([friction_faces(mu), [0.0, 0.0, 1.0]])
    b = np.concatenate([-eta, [height]])
    expected = _brute_force_vertices(A, b)
    got = np.unique(np.round(vertices, 9), axis=0)
    assert got.shape == expected.shape
    np.testing.assert_allclose(got, expected, atol=1e-7)
    # the triangles close a surface: every edge is shared by exactly two triangles
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), 1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    assert np.all(counts == 2)


def test_plain_pyramid_has_apex_at_origin_and_square_cap():
    vertices, faces = force_polytope(0.5, 10.0)
    assert len(vertices) == 5
    np.testing.assert_allclose(np.min(np.linalg.norm(vertices, axis=1)), 0.0, atol=1e-9)
    cap = vertices[vertices[:, 2] > 5.0]
    np.testing.assert_allclose(np.sort(np.abs(cap[:, :2]).ravel()), 5.0, atol=1e-9)
    # drawn edges: 4 lateral + 4 around the cap, no diagonal of the square cap
    assert len(hull_edges(vertices, faces)) == 8


def test_force_polytope_empty_when_backoffs_close_it():
    assert force_polytope(0.5, 10.0, np.array([0.0, 0.0, 0.0, 0.0, 10.5])) is None
    # the x faces meet at f_z = (eta_1 + eta_2) / (2 mu): above the cap of 10 N, nothing is left
    assert force_polytope(0.5, 10.0, np.array([5.5, 5.5, 0.0, 0.0, 0.0])) is None  # 11 N
    assert force_polytope(0.5, 10.0, np.array([0.0, 0.0, 5.0, 5.5, 0.0])) is None  # 10.5 N
    vertices, _ = force_polytope(0.5, 10.0, np.array([4.0, 4.0, 0.0, 0.0, 0.0]))  # 8 N
    assert vertices[:, 2].min() == pytest.approx(8.0)


def test_covariance_ellipsoid_axes_and_coverage():
    rng = np.random.default_rng(1)
    L = rng.normal(size=(3, 3))
    cov = L @ L.T * 1e-3
    R, radii = covariance_ellipsoid(cov, n_sigma=2.0)
    np.testing.assert_allclose(R @ np.diag(radii**2) @ R.T, 4.0 * cov, rtol=1e-10, atol=1e-15)
    assert np.linalg.det(R) == pytest.approx(1.0)
    samples = rng.multivariate_normal(np.zeros(3), cov, size=40000)
    inside = np.sum(((samples @ R) / radii) ** 2, axis=1) <= 1.0
    assert inside.mean() == pytest.approx(chi2.cdf(4.0, 3), abs=0.01)


def test_quat_from_y_rotates_y_onto_direction():
    rng = np.random.default_rng(2)
    d = np.vstack([rng.normal(size=(20, 3)), [[0.0, -2.0, 0.0], [0.0, 3.0, 0.0]]])
    q = quat_from_y(d)
    y = Rotation.from_quat(q).apply([0.0, 1.0, 0.0])
    np.testing.assert_allclose(y, d / np.linalg.norm(d, axis=1, keepdims=True), atol=1e-12)
    np.testing.assert_allclose(quat_from_y(np.zeros((1, 3))), [[0.0, 0.0, 0.0, 1.0]])


def test_contact_frames_are_rotations_with_the_normal_last():
    rng = np.random.default_rng(3)
    n = np.vstack([rng.normal(size=(30, 3)), [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    R = contact_frames(n)
    np.testing.assert_allclose(
        R.transpose(0, 2, 1) @ R, np.broadcast_to(np.eye(3), R.shape), atol=1e-12
    )
    np.testing.assert_allclose(np.linalg.det(R), 1.0)
    np.testing.assert_allclose(R[..., 2], n, atol=1e-12)
    np.testing.assert_allclose(R[-1], np.eye(3), atol=1e-12)


def test_key_frames_reproduce_every_frame():
    rng = np.random.default_rng(4)
    F = 200
    steps = np.repeat(rng.normal(size=(20, 3)), 10, axis=0)  # piecewise constant
    ramp = np.outer(np.arange(F), [1.0, -2.0, 0.5])
    values = steps + np.where(np.arange(F)[:, None] % 50 < 25, ramp, 0.0)
    keys = _key_frames(values)
    assert len(keys) < F
    for c in range(3):
        np.testing.assert_allclose(np.interp(np.arange(F), keys, values[keys, c]), values[:, c])
    flags = rng.random(F) < 0.1
    keys = _key_frames(flags)
    held = flags[keys][np.searchsorted(keys, np.arange(F), side="right") - 1]
    np.testing.assert_array_equal(held, flags)


def test_scene_options_are_validated():
    with pytest.raises(ConfigError, match="force_scale must be > 0"):
        SceneOptions(force_scale=-1.0)
    with pytest.raises(ConfigError, match="ellipsoid_every must be an integer >= 1"):
        SceneOptions(ellipsoid_every=0)


# --- plan scenes ------------------------------------------------------------------------------


@pytest.mark.slow
def test_plan_scene_counts_per_frame(wb_plan, plan_scene):
    N = wb_plan.n_knots
    assert plan_scene.n_frames == N + 1
    assert plan_scene.frame_dt == pytest.approx(wb_plan.dt)
    active = wb_plan.contact_active
    assert active.sum(axis=1).min() >= 2  # a trot: two or four feet on the ground
    for k in range(N):
        n_active = int(active[k].sum())
        assert plan_scene.count("force", k) == n_active
        assert plan_scene.count("friction_pyramid", k) == n_active
        assert plan_scene.count("backoff_pyramid", k) == n_active
        stance = {f"plan/forces/{wb_plan.feet[i]}" for i in np.flatnonzero(active[k])}
        assert set(plan_scene.visible("force", k)) == stance
    for kind in ("force", "friction_pyramid", "backoff_pyramid"):
        assert plan_scene.count(kind, N) == 0
    assert plan_scene.count("robot", 0) == 1
    assert plan_scene.count("com", N) == 1


@pytest.mark.slow
def test_plan_scene_arrows_are_the_scaled_plan_forces(wb_plan, plan_scene):
    scale = plan_scene.info["force_scale"]
    for i, foot in enumerate(wb_plan.feet):
        arrow = next(a for a in plan_scene.arrows if a.name == f"plan/forces/{foot}")
        np.testing.assert_allclose(arrow.vector[:-1], wb_plan.forces[:, i] * scale)
        np.testing.assert_allclose(arrow.origin[:-1], wb_plan.contact_positions[:, i])


@pytest.mark.slow
def test_backoff_pyramids_hold_the_planned_forces(wb_plan, plan_scene):
    """Each knot's backed-off pyramid is the plan's tightened friction set (12b)."""
    scale, height = plan_scene.info["force_scale"], plan_scene.info["pyramid_height"]
    G = friction_faces(wb_plan.mu)
    eta = wb_plan.stochastic["friction_backoffs"]
    foot_index = {f: i for i, f in enumerate(wb_plan.feet)}
    meshes = [m for m in plan_scene.meshes if m.kind == "backoff_pyramid"]
    assert len(meshes) == int(wb_plan.contact_active.sum())
    assert np.max(eta) > 0.1  # the back-offs are not negligible in this plan
    for mesh in meshes:
        _, _, foot, knot = mesh.name.split("/")
        k, i = int(knot), foot_index[foot]
        assert np.flatnonzero(mesh.visible).tolist() == [k]
        np.testing.assert_allclose(mesh.position[k], wb_plan.contact_positions[k, i])
        f_vertices = mesh.vertices / scale
        lhs = f_vertices @ G.T
        assert np.all(lhs <= -eta[k, i] + 1e-6)  # inside every tightened face
        assert np.all(f_vertices[:, 2] <= height + 1e-6)
        tight = np.isclose(lhs, -eta[k, i], atol=1e-6).any(axis=0)
        assert tight[:4].all()  # each lateral face bounds the drawn set
        f = wb_plan.forces[k, i]
        assert np.all(G @ f <= -eta[k, i] + 1e-6 * max(1.0, np.abs(f).max()))
        assert f[2] <= height


@pytest.mark.slow
def test_friction_pyramid_contains_the_forces_and_backoff(wb_plan, plan_scene):
    scale = plan_scene.info["force_scale"]
    G = friction_faces(wb_plan.mu)
    for mesh in plan_scene.meshes:
        assert np.all(mesh.vertices / scale @ G.T <= 1e-9)  # inside the plain pyramid
    nominal = next(m for m in plan_scene.meshes if m.kind == "friction_pyramid")
    assert len(nominal.vertices) == 5
    assert plan_scene.info["mu"] == wb_plan.mu


@pytest.mark.slow
def test_plan_scene_ellipsoids_are_two_sigma_of_the_com_covariance(wb_plan, plan_scene):
    sigma = wb_plan.stochastic["state_covariance"]
    ellipsoids = plan_scene.ellipsoids
    expected = [k for k in range(0, wb_plan.n_knots + 1, 10) if np.trace(sigma[k][:3, :3]) > 0]
    assert [int(e.name.rsplit("/", 1)[1]) for e in ellipsoids] == expected
    for e in ellipsoids:
        k = int(e.name.rsplit("/", 1)[1])
        np.testing.assert_allclose(e.center, wb_plan.com[k])
        shape = e.rotation @ np.diag(e.radii**2) @ e.rotation.T
        np.testing.assert_allclose(shape, 4.0 * sigma[k][:3, :3], atol=1e-12)


def test_nominal_plan_has_no_stochastic_objects(trot_config):
    plan = plan_motion(trot_config, mode="nominal").plan  # centroidal only
    scene = build_scene(plan)
    assert scene.robots == ()
    assert not [m for m in scene.meshes if m.kind == "backoff_pyramid"]
    assert scene.ellipsoids == ()
    assert scene.count("friction_pyramid", 0) == int(plan.contact_active[0].sum())


# --- trial scenes -----------------------------------------------------------------------------


@pytest.mark.slow
def test_trial_scene_frames_summarize_the_1khz_series(trial, trial_result):
    scene = build_trial_scene(trial)
    s = trial_result.series
    stride = 10
    S = len(s["t"]) - 1
    assert scene.info["frame_stride"] == stride
    assert scene.n_frames == S // stride + 1
    np.testing.assert_allclose(scene.frame_dt, 0.01)
    scenario = trial_result.scenario
    push = trial_result.push
    forces = {a.name: a for a in scene.arrows if a.kind == "force"}
    slips = {m.name: m for m in scene.markers if m.kind == "slip"}
    for j in range(scene.n_frames):
        lo, hi = j * stride, min((j + 1) * stride, S)
        acts = np.any(np.linalg.norm(s["push_force"][lo:hi], axis=-1) > 0)
        assert scene.count("push", j) == int(acts), j
        for i in range(4):
            in_contact = s["in_contact"][lo:hi, i]
            on = hi > lo and in_contact.mean() > 0.5
            assert forces[f"trial/forces/foot{i}"].visible[j] == on
            speed = np.linalg.norm(s["slip_velocities"][lo:hi, i], axis=-1)
            slipping = on and speed.max() > scenario.slip_speed
            assert slips[f"trial/slip/foot{i}"].visible[j] == slipping
            if on:
                mean_force = s["contact_forces"][lo:hi, i][in_contact].mean(axis=0)
                np.testing.assert_allclose(
                    forces[f"trial/forces/foot{i}"].vector[j],
                    mean_force * scene.info["force_scale"],
                    rtol=1e-9,
                    atol=1e-12,
                )
        assert scene.count("friction_pyramid", j) == scene.count("force", j)
    assert scene.info["mu"] == scenario.friction
    arrow = next(a for a in scene.arrows if a.kind == "push")
    for j in np.flatnonzero(arrow.visible):  # the drawn push, while it acted before any fall
        assert push.start - 0.01 < scene.times[j] < push.start + push.duration
        np.testing.assert_allclose(
            arrow.vector[j] / np.linalg.norm(arrow.vector[j]),
            np.array(push.force) / np.linalg.norm(push.force),
        )


def _synthetic_trial(solo12) -> TrialData:
    """A 0.4 s trial with known events: a trot stance swap at 0.2 s, foot 0 slipping for 5 ms
    from 50 ms, a push of (0, -10, 0) N from 120 ms to 220 ms, two debris boxes."""
    S, dt = 400, 1e-3
    t = np.arange(S + 1) * dt
    base = np.column_stack([0.1 * t, np.zeros_like(t), np.full_like(t, 0.2)])
    in_contact = np.zeros((S, 4), dtype=bool)
    in_contact[:200, [0, 3]] = True
    in_contact[200:, [1, 2]] = True
    forces = np.where(in_contact[..., None], np.array([1.0, -0.5, 12.0]), 0.0)
    slip = np.zeros((S, 4, 3))
    slip[50:55, 0] = (0.05, 0.0, 0.0)
    push = np.zeros((S, 3))
    push[120:220] = (0.0, -10.0, 0.0)
    feet = np.repeat(solo12.feet0[None], S + 1, axis=0)
    series = {
        "t": t,
        "base_position": base,
        "base_orientation": np.tile([0.0, 0.0, 0.0, 1.0], (S + 1, 1)),
        "joint_positions": np.tile(solo12.q0[7:], (S + 1, 1)),
        "feet_positions": feet,
        "contact_forces": forces,
        "contact_normals": np.where(in_contact[..., None], np.array([0.0, 0.0, 1.0]), 0.0),
        "contact_points": np.where(in_contact[..., None], feet[:-1], 0.0),
        "in_contact": in_contact,
        "slip_velocities": slip,
        "push_force": push,
    }
    debris = [
        {
            "position": [0.1, 0.0],
            "size": [0.05, 0.06],
            "thickness": 0.02,
            "tilt_deg": [5.0, 0.0],
            "yaw": 0.3,
        },
        {
            "position": [0.3, 0.1],
            "size": [0.04, 0.08],
            "thickness": 0.03,
            "tilt_deg": [0.0, -9.0],
            "yaw": 1.0,
        },
    ]
    meta = {
        "seed": 0,
        "scenario": {"name": "debris", "friction": 0.4, "slip_speed": 0.02, "sim_dt": dt},
        "disturbance": {
            "push": {"start": 0.12, "duration": 0.1, "force": [0, -10, 0]},
            "debris": debris,
        },
        "ground_height": -0.01,
        "plan_dt": 0.01,
    }
    return trial_from_mapping(series, meta, source="synthetic")


def test_trial_scene_of_known_events(solo12):
    scene = build_trial_scene(_synthetic_trial(solo12))
    assert scene.n_frames == 41
    for j in range(40):
        assert scene.count("force", j) == 2
        expected = (
            ["trial/forces/foot0", "trial/forces/foot3"]
            if j < 20
            else ["trial/forces/foot1", "trial/forces/foot2"]
        )
        assert sorted(scene.visible("force", j)) == expected
        assert scene.count("friction_pyramid", j) == 2
        assert scene.visible("slip", j) == (["trial/slip/foot0"] if j == 5 else [])
        assert scene.count("push", j) == int(12 <= j < 22)
    assert scene.count("force", 40) == scene.count("push", 40) == 0  # the last state: no step
    assert scene.count("debris", 0) == 2
    assert scene.ground_height == -0.01
    scale = scene.info["force_scale"]
    assert scale == pytest.approx(0.15 / np.linalg.norm([1.0, -0.5, 12.0]))
    arrow = next(a for a in scene.arrows if a.name == "trial/forces/foot0")
    np.testing.assert_allclose(arrow.vector[3], np.array([1.0, -0.5, 12.0]) * scale)
    np.testing.assert_allclose(arrow.origin[3], solo12.feet0[0])
    push = next(a for a in scene.arrows if a.kind == "push")
    np.testing.assert_allclose(push.vector[15], [0.0, -10.0 * SceneOptions().push_scale, 0.0])
    np.testing.assert_allclose(
        push.origin[15] + push.vector[15], [0.1 * 0.15, 0.0, 0.2] + PUSH_LIFT, atol=1e-12
    )
    pyramid = next(m for m in scene.meshes if m.name == "trial/friction/foot0")
    G = friction_faces(0.4)
    assert np.all(pyramid.vertices / scale @ G.T <= 1e-9)
    np.testing.assert_allclose(pyramid.quaternion[3], [0.0, 0.0, 0.0, 1.0], atol=1e-12)
    assert scene.info["mu"] == 0.4


def test_trial_file_lacking_series_is_named(solo12):
    trial = _synthetic_trial(solo12)
    series = dict(trial.series)
    del series["push_force"]
    with pytest.raises(PlanFileError, match="lacks the series push_force"):
        trial_from_mapping(series, trial.meta)
    series = dict(trial.series, in_contact=trial.series["in_contact"][:-3])
    with pytest.raises(PlanFileError, match="in_contact has 397 rows, expected 400"):
        trial_from_mapping(series, trial.meta)


@pytest.mark.slow
def test_trial_debris_boxes_match_pybullet_poses(trial, trial_result):
    import pybullet

    scene = build_trial_scene(trial)
    assert scene.count("debris", 0) == len(trial_result.debris) > 0
    for box, piece in zip(scene.boxes, trial_result.debris, strict=True):
        tilt = np.radians(piece.tilt_deg)
        quat = pybullet.getQuaternionFromEuler([tilt[0], tilt[1], piece.yaw])
        R = np.array(pybullet.getMatrixFromQuaternion(quat)).reshape(3, 3)
        np.testing.assert_allclose(box.rotation, R, atol=1e-12)
        np.testing.assert_allclose(box.center[:2], piece.position)
        assert box.center[2] - 0.5 * box.size[2] == pytest.approx(trial_result.ground_height)


@pytest.mark.slow
def test_trial_overlaid_on_its_plan(trial, wb_plan):
    scene = build_trial_scene(trial, plan=wb_plan)
    kinds = sorted(r.kind for r in scene.robots)
    assert kinds == ["planned_robot", "robot"]
    ghost = next(r for r in scene.robots if r.kind == "planned_robot")
    np.testing.assert_allclose(ghost.q, wb_plan.q[: scene.n_frames])
    for k in range(min(scene.n_frames, wb_plan.n_knots)):
        assert scene.count("planned_force", k) == int(wb_plan.contact_active[k].sum())
    measured = next(r for r in scene.robots if r.kind == "robot")
    np.testing.assert_allclose(measured.q[:, :3], trial.series["base_position"][::10])
    lean = build_trial_scene(trial, plan=wb_plan, options=SceneOptions(planned_robot=False))
    assert [r.kind for r in lean.robots] == ["robot"]
    for k in range(scene.n_frames):
        assert lean.count("planned_force", k) == scene.count("planned_force", k)


@pytest.mark.slow
def test_trial_file_round_trip(tmp_path, trial_result, wb_plan):
    path = save_trial(trial_result, tmp_path / "t.npz")
    loaded = load_viewable(path)
    a = build_scene(loaded)
    b = build_scene(trial_from_result(trial_result))
    assert a.n_frames == b.n_frames
    for x, y in zip(a.arrows, b.arrows, strict=True):
        np.testing.assert_array_equal(x.visible, y.visible)
    plan_path = save_plan(wb_plan, tmp_path / "wb.npz")
    assert build_scene(load_viewable(plan_path)).count("backoff_pyramid", 10) == 2
    assert load_trial(path).seed == 3


@pytest.mark.slow
def test_combined_scenes_sit_side_by_side(trial, wb_plan):
    one = build_trial_scene(trial)
    both = combine_scenes({"nominal": one, "stochastic": one}, spacing=0.8)
    assert both.n_frames == one.n_frames
    for j in range(one.n_frames):
        assert both.count("force", j) == 2 * one.count("force", j)
    a = next(r for r in both.robots if r.name == "nominal/trial/robot")
    b = next(r for r in both.robots if r.name == "stochastic/trial/robot")
    np.testing.assert_allclose(b.q[:, 1] - a.q[:, 1], -0.8)
    with pytest.raises(ConfigError):
        combine_scenes(
            {
                "plan": build_plan_scene(wb_plan),
                "t": build_trial_scene(trial, options=SceneOptions(frame_dt=0.02)),
            }
        )


# --- rendering --------------------------------------------------------------------------------


@pytest.mark.slow
def test_html_page_is_self_contained_and_reuses_meshes(plan_scene):
    page = scene_html(plan_scene)
    assert len(page.encode()) <= 15e6
    urls = set(re.findall(r"(?:https?|wss?|ftp)://[^\s\"'<>)]+", page))
    # an XML namespace name, and the template of meshcat's Viewer.connect (live mode only)
    assert urls <= {"http://www.w3.org/1999/xhtml", "ws://${location.host}`"}
    assert "viewer.connect(" not in page
    assert not re.search(r"<(?:script|link|img|iframe)[^>]+(?:src|href)=", page)
    commands = _unpack_page(page)
    meshes = [c for c in commands if c["type"] == "set_object" and "/visuals/" in c["path"]]
    assert len(meshes) == 17  # one per visual geometry of Solo12, whatever the frame count
    animations = [c for c in commands if c["type"] == "set_animation"]
    assert len(animations) == 1 and commands[-1]["type"] == "set_animation"
    clips = {a["path"]: a["clip"] for a in animations[0]["animations"]}
    assert all(c["fps"] == pytest.approx(1.0 / plan_scene.frame_dt) for c in clips.values())
    base = clips["/meshcat/plan/robot/visuals/base_link_0"]
    position = next(t for t in base["tracks"] if t["name"] == ".position")
    assert position["keys"][-1]["time"] == plan_scene.n_frames - 1  # the whole plan, real time
    n_backoff = len([m for m in plan_scene.meshes if m.kind == "backoff_pyramid"])
    assert len([p for p in clips if "/plan/backoff/" in p]) == n_backoff


@pytest.mark.slow
def test_scene_commands_draw_every_object_once(trial, wb_plan):
    scene = build_trial_scene(trial, plan=wb_plan)
    commands = [c.lower() for c in scene_commands(scene)]
    paths = [c["path"] for c in commands if c["type"] == "set_object"]
    assert len(paths) == len(set(paths))
    for arrow in scene.arrows:
        assert f"/meshcat/{arrow.name}/shaft" in paths
    for box in scene.boxes:
        assert f"/meshcat/{box.name}" in paths
    assert sum("/visuals/" in p for p in paths) == 2 * 17  # measured robot and its plan


@pytest.mark.slow
def test_cli_view_writes_pages(tmp_path, wb_plan, trial_result, capsys):
    plan_path = save_plan(wb_plan, tmp_path / "wb.npz")
    trial_path = save_trial(trial_result, tmp_path / "t.npz")
    assert main(["view", str(plan_path), "--html", str(tmp_path / "wb.html")]) == 0
    assert (tmp_path / "wb.html").stat().st_size > 1e6
    assert main(["view", str(trial_path), "--plan", str(plan_path)]) == 0
    assert (tmp_path / "t.html").is_file()
    out = capsys.readouterr().out
    assert "wrote" in out and "166 frames" in out
    assert main(["view", str(tmp_path / "missing.npz")]) == 2
    assert main(["view", str(plan_path), "--robot", "solo12"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("error: --plan and --robot apply to trial files")
    (tmp_path / "other.npz").write_bytes(b"not a zip")
    assert main(["view", str(tmp_path / "other.npz")]) == 2


@pytest.mark.slow
def test_serve_sends_the_scene_to_a_live_meshcat_server(trial):
    """--open's path: a real meshcat server gets the scene (its own static page shows it)."""
    from robust_centroidal.viewer import serve

    scene = build_trial_scene(trial, options=SceneOptions(frame_dt=0.1))
    vis = serve(scene)
    try:
        assert vis.url().startswith("http://127.0.0.1:")
        page = vis.static_html()
        blobs = re.findall(r'fetch\("data:application/octet-binary;base64,([^"]+)"\)', page)
        import umsgpack

        served = [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]
        assert any(c["type"] == "set_animation" for c in served)
        assert sum(c["type"] == "set_object" and "/visuals/" in c["path"] for c in served) == 17
    finally:
        vis.window.server_proc.kill()
        vis.window.server_proc.wait()
