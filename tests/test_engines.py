"""The two physics engines: the same robot, the same scenarios, and physics checks that need no
tuning (sliding and sticking boxes, free fall, standing, trotting), in PyBullet and MuJoCo."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from helpers import AlteredPd
from robust_centroidal.config.scenario import ENGINE_NAMES, ScenarioConfig
from robust_centroidal.errors import ConfigError
from robust_centroidal.robot.model import load_robot
from robust_centroidal.sim import run_trial, scenario_for
from robust_centroidal.sim.engine import WorldSpec, actuated_joint_names
from robust_centroidal.sim.engines import open_engine
from robust_centroidal.sim.mujoco_model import import_mujoco
from robust_centroidal.sim.synthetic import standing_plan

pytestmark = pytest.mark.integration

#: The quadrupeds with shipped configs.
ROBOTS = ("solo12", "solo8", "anymal", "go1", "go2", "a1")
#: Mass and inertia differences allowed between MuJoCo's and Pinocchio's bodies [kg], [kg m^2]:
#: ANYmal's and Go1's placeholder root tensors (all six entries 1e-6, singular) become the
#: isotropic 1e-6 tensor (:func:`~robust_centroidal.sim.mujoco_model._valid_inertia`).
MASS_ATOL = 1e-12
INERTIA_ATOL = 2e-6
G = 9.81


def _world(robot, engine: str, q0=None, v0=None, **scenario) -> WorldSpec:
    q = robot.q0 if q0 is None else q0
    v = np.zeros(robot.model.nv) if v0 is None else v0
    return WorldSpec(
        robot=robot,
        feet=tuple(robot.feet),
        joints=tuple(actuated_joint_names(robot.model)),
        scenario=ScenarioConfig(engine=engine, **scenario),
        debris=(),
        q0=q,
        v0=v,
    )


# ---------------------------------------------------------------- the same robot


def _mujoco_composites(model, data, pin_model) -> dict[int, tuple[float, np.ndarray, np.ndarray]]:
    """Mass, CoM [3] and inertia about the CoM [3, 3] (world) of the MuJoCo bodies of each
    Pinocchio joint (a body belongs to the joint of the Pinocchio frame of the same name)."""
    parts: dict[int, list] = {}
    for b in range(1, model.nbody):
        joint = pin_model.frames[pin_model.getFrameId(model.body(b).name)].parentJoint
        rot = data.ximat[b].reshape(3, 3)
        inertia = rot @ np.diag(model.body_inertia[b]) @ rot.T
        parts.setdefault(joint, []).append((model.body_mass[b], data.xipos[b].copy(), inertia))
    out = {}
    for joint, items in parts.items():
        mass = sum(m for m, _, _ in items)
        com = sum(m * p for m, p, _ in items) / mass
        out[joint] = (
            mass,
            com,
            sum(
                i + m * (np.dot(p - com, p - com) * np.eye(3) - np.outer(p - com, p - com))
                for m, p, i in items
            ),
        )
    return out


@pytest.mark.parametrize("name", ROBOTS)
def test_mujoco_bodies_have_the_model_inertias_limits_and_sphere_feet(name):
    """Every Pinocchio body is a MuJoCo body (or bodies welded together) with its mass, CoM and
    inertia; the joints have the URDF's position limits, the motors its effort limits, the feet
    one sphere each."""
    import pinocchio as pin

    mujoco = import_mujoco()
    robot = load_robot(name)
    model = robot.model
    q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
    q[:3] = np.random.default_rng(3).normal(size=3)
    engine = open_engine("mujoco", _world(robot, "mujoco", q0=q))
    mj, data = engine.model, engine.data
    simulated = _mujoco_composites(mj, data, model)
    pdata = model.createData()
    pin.forwardKinematics(model, pdata, q)
    assert sorted(simulated) == list(range(1, model.njoints))
    for joint, (mass, com, inertia) in simulated.items():
        expected = pdata.oMi[joint].act(model.inertias[joint])
        what = f"{name} {model.names[joint]}"
        assert mass == pytest.approx(expected.mass, rel=1e-9, abs=MASS_ATOL), what
        np.testing.assert_allclose(com, expected.lever, atol=1e-9, err_msg=what)
        np.testing.assert_allclose(inertia, expected.inertia, atol=INERTIA_ATOL, err_msg=what)
    joints = actuated_joint_names(model)
    for k, joint in enumerate(joints):
        j = model.getJointId(joint)
        lo, hi = (
            model.lowerPositionLimit[model.idx_qs[j]],
            model.upperPositionLimit[model.idx_qs[j]],
        )
        np.testing.assert_allclose(mj.joint(joint).range, [lo, hi], err_msg=joint)
        np.testing.assert_allclose(
            mj.actuator(f"{joint}_motor").ctrlrange, np.array([-1.0, 1.0]) * robot.torque_limits[k]
        )
    for foot in robot.feet:
        geoms = np.flatnonzero(mj.geom_bodyid == mj.body(foot).id)
        assert [mj.geom_type[g] for g in geoms] == [mujoco.mjtGeom.mjGEOM_SPHERE], foot
        if robot.foot_radius > 0:  # the URDF's own sphere
            assert mj.geom_size[geoms[0], 0] == pytest.approx(robot.foot_radius)


def test_solo12_foot_sphere_bounds_its_foot_mesh():
    """Solo12's foot mesh is a ball of radius 16 mm around the foot frame, flattened across:
    its sphere is that ball, and at the nominal stance the floor sits one radius below."""
    robot = load_robot("solo12")
    engine = open_engine("mujoco", _world(robot, "mujoco"))
    mj = engine.model
    geom = np.flatnonzero(mj.geom_bodyid == mj.body("FL_FOOT").id)[0]
    assert mj.geom_size[geom, 0] == pytest.approx(np.hypot(0.016, 0.002), abs=1e-6)
    np.testing.assert_allclose(mj.geom_pos[geom], 0.0, atol=1e-12)
    assert engine.ground_height == pytest.approx(-mj.geom_size[geom, 0], abs=1e-9)


@pytest.mark.parametrize("name", ["solo12", "a1", "go2"])
def test_mujoco_integrates_the_robot_as_pinocchio_does(name):
    """Without gravity or contacts, under constant joint torques, MuJoCo's joints follow
    Pinocchio's dynamics integrated by the same semi-implicit Euler step (with MuJoCo's implicit
    joint damping: ``(M + dt D) a = tau - h - D v``) over 0.2 s. (ANYmal's and Go1's
    placeholder root tensors, made isotropic, change their accelerations by ~1e-7.)"""
    import pinocchio as pin

    robot = dataclasses.replace(load_robot(name), gravity=np.zeros(3))
    model, dt = robot.model, 1e-3
    rng = np.random.default_rng(0)
    q = robot.q0.copy()
    q[2] += 1.0
    v = np.r_[0.2 * rng.normal(size=6), 0.5 * rng.normal(size=model.nv - 6)]
    tau = 0.1 * rng.normal(size=model.nv - 6)
    engine = open_engine("mujoco", _world(robot, "mujoco", q0=q, v0=v))
    data, damping = model.createData(), np.diag(model.damping)
    model_gravity = model.gravity.linear.copy()
    model.gravity.linear[:] = 0.0
    try:
        for _ in range(200):
            engine.set_torques(tau)
            engine.step()
            mass = pin.crba(model, data, q)
            mass = np.triu(mass) + np.triu(mass, 1).T
            force = np.r_[np.zeros(6), tau] - pin.nle(model, data, q, v) - damping @ v
            v = v + dt * np.linalg.solve(mass + dt * damping, force)
            q = pin.integrate(model, q, v * dt)
    finally:
        model.gravity.linear[:] = model_gravity
    state = engine.state()
    np.testing.assert_allclose(state.q[7:], q[7:], atol=1e-12)
    np.testing.assert_allclose(state.v[6:], v[6:], atol=1e-10)


# ---------------------------------------------------------------- contact and motion physics


def _box_slide(engine: str, mu: float, tilt: float, duration: float = 0.5) -> np.ndarray:
    """Positions [T, 3] of a 10 cm box resting on the floor of friction ``mu`` under gravity
    tilted by ``tilt`` [rad] about y: a box on a plane inclined by ``tilt``."""
    gravity = G * np.array([math.sin(tilt), 0.0, -math.cos(tilt)])
    steps = int(round(duration / 1e-3))
    if engine == "pybullet":
        from robust_centroidal.sim.world import add_floor, connect

        client = connect(gravity)
        try:
            client.setTimeStep(1e-3)
            add_floor(client, 0.0, ScenarioConfig(friction=mu), visual=False)
            shape = client.createCollisionShape(client.GEOM_BOX, halfExtents=[0.05] * 3)
            box = client.createMultiBody(1.0, shape, basePosition=[0.0, 0.0, 0.05])
            client.changeDynamics(box, -1, lateralFriction=1.0)  # the robot links' rule
            out = []
            for _ in range(steps):
                client.stepSimulation()
                out.append(client.getBasePositionAndOrientation(box)[0])
        finally:
            client.disconnect()
        return np.array(out)
    from robust_centroidal.sim.mujoco_model import CONTACT, add_floor, compile_spec

    mujoco = import_mujoco()
    spec = mujoco.MjSpec()
    spec.option.timestep, spec.option.gravity = 1e-3, gravity.tolist()
    spec.option.cone, spec.option.impratio = mujoco.mjtCone.mjCONE_ELLIPTIC, CONTACT.impratio
    add_floor(spec, 0.0, mu, CONTACT)
    body = spec.worldbody.add_body(pos=[0.0, 0.0, 0.05])
    body.add_freejoint()
    geom = body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.05] * 3, mass=1.0)
    geom.contype, geom.conaffinity, geom.condim = 1, 0, 3
    geom.solref, geom.solimp = list(CONTACT.solref), list(CONTACT.solimp)
    model = compile_spec(spec)
    data = mujoco.MjData(model)
    out = []
    for _ in range(steps):
        mujoco.mj_step(model, data)
        out.append(data.qpos[:3].copy())
    return np.array(out)


@pytest.mark.parametrize("engine", ENGINE_NAMES)
def test_a_box_slides_past_the_friction_angle_and_sticks_below_it(engine):
    """Coulomb friction: on a plane tilted 5 deg past atan(mu) a box slides down with
    acceleration g (sin a - mu cos a); 5 deg below it, it stays put."""
    mu = 0.4
    angle = math.atan(mu)
    slide = _box_slide(engine, mu, angle + math.radians(5.0))
    t = 1e-3 * np.arange(1, len(slide) + 1)
    tilt = angle + math.radians(5.0)
    expected = 0.5 * G * (math.sin(tilt) - mu * math.cos(tilt)) * t**2
    # one step of semi-implicit Euler adds a * dt * t / 2 to the distance
    bound = 0.5 * G * 1e-3 * t[-1] + 0.02 * expected[-1]
    assert slide[-1, 0] == pytest.approx(expected[-1], abs=bound)
    stick = _box_slide(engine, mu, angle - math.radians(5.0))
    assert np.abs(stick[:, 0] - stick[0, 0]).max() < 1e-4


@pytest.mark.parametrize("engine", ENGINE_NAMES)
def test_a_falling_robot_s_com_follows_g_t2_over_2(engine):
    """Dropped from 1 m above the floor with zero torques, the CoM falls as g t^2 / 2 (to one
    step of the semi-implicit Euler integration, g dt t / 2). PyBullet damps every link's
    velocity by default (linear and angular damping 0.04, kept in the trials); the check of its
    integration switches that off."""
    import pinocchio as pin

    robot = load_robot("solo12")
    q = robot.q0.copy()
    q[2] += 1.0
    world = _world(robot, engine, q0=q)
    sim = open_engine(engine, world)
    if engine == "pybullet":
        for link in range(-1, sim.client.getNumJoints(sim.robot.body)):
            sim.client.changeDynamics(sim.robot.body, link, linearDamping=0, angularDamping=0)
    data = robot.model.createData()
    z0 = pin.centerOfMass(robot.model, data, q)[2]
    try:
        heights = []
        for _ in range(300):
            sim.set_torques(np.zeros(robot.n_joints))
            sim.step()
            heights.append(pin.centerOfMass(robot.model, data, sim.state().q)[2])
    finally:
        sim.close()
    t = 1e-3 * np.arange(1, 301)
    drop = z0 - np.array(heights)
    assert np.all(np.abs(drop - 0.5 * G * t**2) <= 0.5 * G * 1e-3 * t + 1e-9)


@pytest.mark.parametrize("engine", ENGINE_NAMES)
def test_standing_2_s_under_pd_holds_within_1_mm(engine):
    """The standing plan under the PD law for 2 s: the base stays within 1 mm of its start, the
    feet slide less than 1 mm, the feet carry the weight, nothing falls or touches."""
    robot = load_robot("solo12")
    stand = standing_plan(robot, n_intervals=200)
    sc = scenario_for("stand", "flat").with_(push_sigma=0.0, engine=engine)
    res = run_trial(stand, sc, seed=0)
    m, base = res.metrics, res.series["base_position"]
    assert not m["fell"] and not m["non_foot_contact"] and m["n_steps"] == 2000
    assert np.abs(base - base[0]).max() < 1e-3
    assert m["slippage"] < 1e-3
    total = res.series["contact_forces"][100:].sum(axis=1)
    np.testing.assert_allclose(total.mean(axis=0), [0, 0, robot.weight], atol=0.05)
    assert res.engine == engine and res.meta()["engine"] == engine


@pytest.mark.parametrize("engine", ENGINE_NAMES)
def test_foot_velocities_are_those_of_the_foot_points(engine):
    """The logged foot point velocity is that of the logged point (a pushed, swaying robot), as
    the slip formula assumes: semi-implicit Euler moves a point by dt times its new velocity
    (to second order in the rotation of a step)."""
    robot = load_robot("solo12")
    plan = standing_plan(robot, n_intervals=40)
    sc = scenario_for("stand", "flat").with_(
        engine=engine, push_sigma=30.0, push_start_min=0.1, friction=1.0
    )
    res = run_trial(plan, sc, seed=2)
    com, lin = res.series["feet_com_positions"], res.series["feet_linear_velocities"]
    moved = (com[1:] - com[:-1]) / sc.sim_dt
    scale = np.abs(lin).max()
    assert scale > 0.1
    np.testing.assert_allclose(moved, lin[1:], atol=2e-3 * scale)


def test_same_seed_same_mujoco_trial_bitwise():
    robot = load_robot("solo12")
    plan = standing_plan(robot, n_intervals=60)
    sc = scenario_for("trot", "debris").with_(engine="mujoco", push_start_min=0.2, push_sigma=30)
    a, b = run_trial(plan, sc, seed=11), run_trial(plan, sc, seed=11)
    assert a.push == b.push and a.debris == b.debris and a.series.keys() == b.series.keys()
    for key in a.series:
        assert np.array_equal(a.series[key], b.series[key]), key
    assert a.metrics == b.metrics
    c = run_trial(plan, sc, seed=12)
    assert not np.array_equal(a.series["base_position"], c.series["base_position"])


def test_both_engines_meet_the_same_disturbance():
    """Trial i of a cell: the same push and the same debris in both engines."""
    plan = standing_plan(load_robot("solo12"), n_intervals=30)
    sc = scenario_for("trot", "debris").with_(push_start_min=0.1)
    a = run_trial(plan, sc, seed=7)
    b = run_trial(plan, sc.with_(engine="mujoco"), seed=7)
    assert a.push == b.push and a.debris == b.debris and len(a.debris) > 0
    np.testing.assert_array_equal(a.series["push_force"], b.series["push_force"])
    assert (a.engine, b.engine) == ("pybullet", "mujoco")


def test_mujoco_has_no_restitution():
    plan = standing_plan(load_robot("solo12"), n_intervals=5)
    with pytest.raises(ConfigError, match="restitution"):
        run_trial(plan, scenario_for("trot", "flat").with_(engine="mujoco", restitution=0.5), 0)


def test_an_unknown_engine_names_the_field():
    with pytest.raises(ConfigError, match="scenario.engine"):
        ScenarioConfig(engine="gazebo")


def test_a_mujoco_video_is_written(tmp_path):
    """MuJoCo renders offscreen (EGL): a short trial's video has a frame every 40 steps."""
    import imageio.v2 as imageio

    from robust_centroidal.errors import SimulationError

    plan = standing_plan(load_robot("solo12"), n_intervals=12)
    video = tmp_path / "mujoco.mp4"
    try:
        run_trial(plan, scenario_for("trot", "flat").with_(engine="mujoco"), 0, video_path=video)
    except SimulationError as exc:  # no OpenGL context on this machine
        pytest.skip(str(exc))
    frames = imageio.mimread(video)
    assert len(frames) == 120 // 40 and np.asarray(frames[0]).std() > 0


@pytest.mark.slow
@pytest.mark.parametrize("engine", ENGINE_NAMES)
@pytest.mark.parametrize("controller", ["pd", "wbc"])
def test_push_free_trot_completes(wb_plan, engine, controller):
    """The stochastic whole-body trot without the push completes under pd and wbc in both
    engines: no fall, no link but a foot touching, every knot tracked."""
    from robust_centroidal.control import make_controller

    sc = scenario_for("trot", "flat").with_(push_sigma=0.0, engine=engine)
    ctrl = make_controller(controller, None, kp=sc.kp, kd=sc.kd)
    m = run_trial(wb_plan, sc, seed=0, controller=ctrl).metrics
    assert not m["fell"] and not m["non_foot_contact"]
    assert m["knots_tracked"] == m["knots_planned"]


def test_mujoco_debris_boxes_have_pybullet_s_poses():
    """The boxes of a debris trial stand where PyBullet puts them: same centre, same rotation
    (PyBullet's Euler convention), on the floor."""
    import pybullet

    from robust_centroidal.sim.mujoco_model import debris_quaternion

    plan = standing_plan(load_robot("solo12"), n_intervals=5)
    sc = scenario_for("trot", "debris").with_(engine="mujoco")
    res = run_trial(plan, sc, seed=3)
    assert len(res.debris) > 10
    for piece in res.debris:
        tilt = np.radians(piece.tilt_deg)
        x, y, z, w = pybullet.getQuaternionFromEuler([tilt[0], tilt[1], piece.yaw])
        q = debris_quaternion(piece)
        assert min(np.abs(q - [w, x, y, z]).max(), np.abs(q + [w, x, y, z]).max()) < 1e-12


def test_view_draws_a_mujoco_trial(tmp_path):
    """A MuJoCo trial file is a trial file: the viewer draws it (its title names the engine)."""
    from robust_centroidal.sim import save_trial
    from robust_centroidal.viewer import build_trial_scene, trial_from_result
    from robust_centroidal.viewer.sources import load_trial

    plan = standing_plan(load_robot("solo12"), n_intervals=20)
    res = run_trial(plan, scenario_for("trot", "debris").with_(engine="mujoco"), seed=3)
    path = save_trial(res, tmp_path / "mujoco.npz")
    scene = build_trial_scene(load_trial(path))
    assert scene.title.endswith(", mujoco") and scene.count("debris", 0) == len(res.debris)
    assert build_trial_scene(trial_from_result(res)).title == scene.title


@pytest.mark.parametrize("engine", ENGINE_NAMES)
def test_a_diverged_simulation_is_a_fall(engine):
    """NaN torques make the state non-finite (MuJoCo resets such a state to its model's
    qpos0): the trial is a fall at the step after, never a trial that goes on."""
    plan = standing_plan(load_robot("solo12"), n_intervals=30)
    sc = scenario_for("trot", "flat").with_(engine=engine, push_sigma=0.0)
    res = run_trial(
        plan,
        sc,
        seed=0,
        controller=AlteredPd(lambda step, tau: tau * np.nan if step >= 100 else tau),
    )
    assert res.fell and res.metrics["fall_time"] == pytest.approx(0.101)


def test_mujoco_s_reset_of_a_bad_state_is_reported_as_divergence(tmp_path, monkeypatch):
    """MuJoCo silently restarts a simulation whose state it finds non-finite: the engine says
    so (a NaN base height, which the fall rule reads as a fall)."""
    monkeypatch.chdir(tmp_path)  # MuJoCo logs its warning to MUJOCO_LOG.TXT in the folder
    robot = load_robot("solo12")
    sim = open_engine("mujoco", _world(robot, "mujoco"))
    sim.step()
    assert not sim.diverged and math.isfinite(sim.state().base_pos[2])
    sim.data.qvel[0] = float("inf")
    sim.step()
    assert sim.diverged and math.isnan(sim.state().base_pos[2])


def test_meshes_mujoco_cannot_read_are_converted_once(tmp_path, monkeypatch):
    """A COLLADA mesh (ANYmal's visuals) becomes an STL in the cache, with the same vertices;
    asked again, the cached file is reused; STL and OBJ files are used as they are."""
    import trimesh

    from robust_centroidal.sim.mujoco_model import _resolve, mujoco_mesh

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    urdf = load_robot("anymal").urdf_path
    dae = _resolve(
        "package://example-robot-data/robots/anymal_b_simple_description/meshes/base/"
        "anymal_base.dae",
        Path(urdf),
    )
    stl = mujoco_mesh(dae)
    assert stl.suffix == ".stl" and tmp_path in stl.parents
    source, converted = trimesh.load(str(dae), force="mesh"), trimesh.load(str(stl), force="mesh")
    np.testing.assert_allclose(converted.bounds, source.bounds, atol=1e-6)
    written = stl.stat().st_mtime_ns
    assert mujoco_mesh(dae) == stl and stl.stat().st_mtime_ns == written
    solo = load_robot("solo12").urdf_path
    foot = _resolve(
        "package://example-robot-data/robots/solo_description/meshes/stl/with_foot/solo_foot.stl",
        Path(solo),
    )
    assert mujoco_mesh(foot) == foot.resolve()
