"""PyBullet trials: scenarios, plan files, draws, and short rollouts of a standing plan."""

from __future__ import annotations

import json

import numpy as np
import pytest

from helpers import AlteredPd
from robust_centroidal import __version__
from robust_centroidal.control.pd import joint_reference
from robust_centroidal.errors import ConfigError, PlanFileError
from robust_centroidal.plans.file_format import load_plan, plan_from_arrays, plan_to_arrays
from robust_centroidal.robot.model import load_robot
from robust_centroidal.sim import (
    ScenarioConfig,
    draw_debris,
    draw_push,
    run_trial,
    save_trial,
    scenario_for,
    trial_streams,
)
from robust_centroidal.sim.synthetic import standing_plan

#: Standing still, the feet may only jitter: total slip path over 1.65 s below 1 mm.
STANDING_SLIP_BOUND = 1e-3


@pytest.fixture(scope="module")
def robot():
    return load_robot("solo12")


@pytest.fixture(scope="module")
def stand(robot):
    """The 165-knot (1.65 s) standing plan of the paper's horizon."""
    return standing_plan(robot, n_intervals=165)


@pytest.fixture(scope="module")
def short_stand(robot):
    """A 0.6 s standing plan for the cheaper trials."""
    return standing_plan(robot, n_intervals=60)


# ---------------------------------------------------------------- scenarios


def test_scenario_for_gives_the_paper_gains():
    assert scenario_for("trot", "flat").kp == 4.0
    assert scenario_for("trot", "debris").kp == 5.0
    assert scenario_for("bound", "flat").kp == 3.0
    assert scenario_for("bound", "debris").kp == 4.7
    for gait in ("trot", "bound"):
        for name in ("flat", "debris"):
            sc = scenario_for(gait, name)
            assert (sc.kd, sc.friction, sc.push_sigma, sc.push_duration) == (0.2, 0.4, 15.0, 0.2)
    assert scenario_for("trot", "flat").debris_count == 0
    assert scenario_for("trot", "debris").debris_count > 0


def test_unknown_scenario_lists_the_valid_ones():
    with pytest.raises(ConfigError, match="flat, debris"):
        scenario_for("trot", "ice")
    with pytest.raises(ConfigError, match="gait"):
        scenario_for("gallop", "flat")


@pytest.mark.parametrize(
    ("field", "value"),
    [("friction", -0.3), ("kp", -1.0), ("push_duration", 20.0), ("debris_height", (0.03, 0.02))],
)
def test_scenario_validation_names_the_field(field, value):
    with pytest.raises(ConfigError, match=f"scenario.{field}"):
        ScenarioConfig(**{field: value})


# ---------------------------------------------------------------- plan files


def test_plan_file_without_whole_body_keys_is_refused(tmp_path, stand):
    arrays = plan_to_arrays(stand)
    for key in ("q", "v", "tau"):
        del arrays[key]
    path = tmp_path / "centroidal_only.npz"
    np.savez(path, **arrays)
    with pytest.raises(PlanFileError, match=r"q, v, tau.*--whole-body"):
        load_plan(path, whole_body=True)


def test_plan_file_round_trip(tmp_path, stand):
    path = tmp_path / "stand.npz"
    np.savez(path, **plan_to_arrays(stand))
    plan = load_plan(path, whole_body=True)
    assert plan.robot == "solo12"
    assert plan.feet == stand.feet
    assert plan.gait_type == "stand"
    for key in ("q", "v", "tau", "com", "contact_active"):
        np.testing.assert_array_equal(getattr(plan, key), getattr(stand, key))


def test_plan_shapes_are_checked(stand):
    arrays = plan_to_arrays(stand)
    arrays["v"] = arrays["v"][:-1]
    with pytest.raises(PlanFileError, match="v must be"):
        plan_from_arrays(arrays, whole_body=True)


def test_resample_is_linear_with_zero_order_hold_torques(stand):
    q = stand.q.copy()
    q[1, 7] += 0.1
    tau = stand.tau.copy()
    tau[1] += 1.0
    plan = stand.with_whole_body(q=q, tau=tau)
    ref = joint_reference(plan.q, plan.v, plan.tau, plan.dt, 0.001, 5)
    assert ref.ratio == 10 and ref.n_steps == 165 * 10 + 5
    np.testing.assert_allclose(ref.q[5, 0] - ref.q[0, 0], 0.05)  # half-way to knot 1
    np.testing.assert_allclose(ref.q[10, 0] - ref.q[0, 0], 0.1)
    np.testing.assert_allclose(ref.tau[9], stand.tau[0])
    np.testing.assert_allclose(ref.tau[10:20], np.tile(stand.tau[1] + 1.0, (10, 1)))
    np.testing.assert_allclose(ref.q[-1], stand.q[-1, 7:])


# ---------------------------------------------------------------- random draws


def test_push_draw_in_its_window_and_common_to_both_streams():
    sc = scenario_for("trot", "debris")
    push = draw_push(trial_streams(3)[0], sc, plan_end=1.65)
    assert sc.push_start_min <= push.start <= 1.65 - sc.push_duration
    assert push.force[2] == 0.0 and push.duration == 0.2
    again = draw_push(trial_streams(3)[0], sc.with_(debris_count=0), plan_end=1.65)
    assert again == push  # the debris stream does not affect the push
    assert draw_push(trial_streams(4)[0], sc, plan_end=1.65) != push


def test_debris_draw_ranges():
    sc = scenario_for("trot", "debris")
    pieces = draw_debris(trial_streams(1)[1], sc, (0.0, 1.0), (-0.2, 0.2))
    assert len(pieces) == sc.debris_count
    for piece in pieces:
        assert 0.02 <= piece.thickness <= 0.03
        assert all(0.0 <= abs(a) <= 17.0 for a in piece.tilt_deg)
        assert -0.05 <= piece.position[0] <= 1.05 and -0.25 <= piece.position[1] <= 0.25


def test_bad_seed():
    with pytest.raises(ConfigError, match="seed"):
        trial_streams(-1)


# ---------------------------------------------------------------- rollouts


@pytest.mark.integration
def test_standing_without_push_neither_slips_nor_falls(stand):
    sc = scenario_for("trot", "flat").with_(push_sigma=0.0)
    res = run_trial(stand, sc, seed=0)
    m = res.metrics
    assert not m["fell"] and m["n_steps"] == 1650 and m["knots_tracked"] == 166
    assert m["slippage"] < STANDING_SLIP_BOUND
    assert res.series["slip_displacements"].max() < 1e-4
    assert m["slip_time"] == 0.0 and not m["non_foot_contact"]
    assert m["max_tangential_ratio"] < 0.05  # far inside the friction cone (mu = 0.4)
    assert res.series["in_contact"].all()
    # The Solo12 foot mesh touches the floor ~17 mm below the foot frame (module world.py).
    assert -0.02 < res.ground_height < -0.015
    # Gravity is carried by the feet and the measured centroidal state stays on the plan.
    total = res.series["contact_forces"][100:].sum(axis=1)
    np.testing.assert_allclose(total.mean(axis=0), [0, 0, 9.81 * stand.mass], atol=0.05)
    assert m["tracking_cost"] < 1e-3


def _frame_path(res):
    """Length of the foot frames' paths while in contact over consecutive steps [m]."""
    feet, contact = res.series["feet_positions"][1:], res.series["in_contact"]
    step = np.linalg.norm(np.diff(feet, axis=0), axis=-1)
    return float(np.where(contact[1:] & contact[:-1], step, 0.0).sum())


@pytest.mark.integration
def test_rolling_feet_do_not_count_as_slip(short_stand):
    """A light push (~4 N) sways the standing robot: the ball feet roll, they do not slide."""
    sc = scenario_for("trot", "flat").with_(friction=1.0, push_sigma=8.0, push_start_min=0.1)
    res = run_trial(short_stand, sc, seed=2)
    m = res.metrics
    assert not m["fell"] and res.series["in_contact"].all()
    assert _frame_path(res) > 3e-3  # the foot frames (ball centres) moved by rolling
    assert m["slippage"] < 2e-4 and m["slip_time"] == 0.0
    assert res.series["slip_displacements"].max() < 1e-4
    assert res.series["feet_displacements"].max() > 1e-3


@pytest.mark.integration
def test_sliding_on_ice_is_slip(short_stand):
    """On mu = 0.05 a 35 N push slides the robot: the slip is the path the feet slide along."""
    sc = scenario_for("trot", "flat").with_(
        friction=0.05, push_sigma=30.0, push_start_min=0.1, push_recovery_time=60.0
    )
    res = run_trial(short_stand, sc, seed=4)
    m = res.metrics
    assert not m["fell"] and m["slippage"] > 0.5
    # all of it from the push on: the window (push + recovery to the end) explains the slip
    assert m["slippage_outside_push"] < 1e-3 * m["slippage"]
    assert m["slippage"] == pytest.approx(_frame_path(res), rel=0.05)
    assert m["slip_time"] > 0.5
    assert res.series["slip_velocities"].shape == res.series["contact_points"].shape
    assert np.all(res.series["slip_velocities"][~res.series["in_contact"]] == 0.0)


@pytest.fixture(scope="module")
def trot_plan(tmp_path_factory):
    """A real whole-body trot plan (DDP warm start, nominal SCP, DDP tracking)."""
    from robust_centroidal.config.planner import load_config
    from robust_centroidal.pipeline import plan_motion
    from robust_centroidal.plans.file_format import save_plan

    outcome = plan_motion(load_config("solo12_trot"), "nominal", whole_body=True)
    assert outcome.converged
    path = save_plan(outcome.plan, tmp_path_factory.mktemp("p") / "trot.npz")
    return load_plan(path, whole_body=True)


@pytest.mark.slow
@pytest.mark.integration
def test_trot_without_push_on_high_friction_hardly_slips(trot_plan):
    """The foot frames of a trot travel ~0.1 m in contact by rolling; the material slip is small."""
    plan = trot_plan
    sc = scenario_for("trot", "flat").with_(push_sigma=0.0, friction=1.0)
    res = run_trial(plan, sc, seed=1)
    assert not res.fell
    assert _frame_path(res) > 0.05
    assert res.metrics["slippage"] < 0.01
    assert res.metrics["slippage_outside_push"] == res.metrics["slippage"]  # nothing pushed


@pytest.mark.integration
def test_same_seed_gives_identical_trials(short_stand):
    sc = scenario_for("trot", "debris").with_(push_start_min=0.2, push_sigma=30.0)
    a = run_trial(short_stand, sc, seed=11)
    b = run_trial(short_stand, sc, seed=11)
    assert a.push == b.push and a.debris == b.debris
    assert a.series.keys() == b.series.keys()
    for key in a.series:
        assert np.array_equal(a.series[key], b.series[key]), key
    assert a.metrics == b.metrics
    c = run_trial(short_stand, sc, seed=12)
    assert not np.array_equal(a.series["base_position"], c.series["base_position"])


@pytest.mark.integration
def test_pushed_over_is_a_fall_not_an_error(short_stand):
    sc = scenario_for("trot", "flat").with_(push_sigma=1000.0, push_start_min=0.1)
    res = run_trial(short_stand, sc, seed=2)
    assert res.fell and res.metrics["fall_time"] is not None
    assert res.metrics["n_steps"] < 600  # stopped early
    assert np.isfinite(res.metrics["slippage"]) and np.isfinite(res.metrics["tracking_cost"])


@pytest.mark.integration
def test_limp_robot_falls(short_stand):
    limp = short_stand.with_whole_body(tau=np.zeros_like(short_stand.tau))
    res = run_trial(limp, scenario_for("trot", "flat").with_(kp=0.0, kd=0.0), seed=0)
    assert res.fell


@pytest.mark.integration
def test_save_trial_and_video(tmp_path, robot):
    plan = standing_plan(robot, n_intervals=20)
    sc = scenario_for("trot", "flat").with_(push_start_min=0.05, push_duration=0.1)
    video = tmp_path / "trial.mp4"
    res = run_trial(plan, sc, seed=5, video_path=video)
    assert video.stat().st_size > 0
    path = save_trial(res, tmp_path / "trial.npz")
    with np.load(path) as data:
        meta = json.loads(str(data["meta"]))
        np.testing.assert_array_equal(data["feet_positions"], res.series["feet_positions"])
        assert data["joint_torques"].shape == (200, 12)
    assert meta["seed"] == 5 and meta["version"] == __version__
    assert meta["scenario"]["name"] == "flat"
    assert meta["disturbance"]["push"]["force"] == list(res.push.force)
    assert meta["metrics"]["fell"] is False


class _Broken(Exception):
    pass


def _failing_at(fail_at: int):
    """``pd`` whose controller raises at step ``fail_at``: a rollout that fails midway."""

    def alter(step, tau):
        if step == fail_at:
            raise _Broken(f"step {step}")
        return tau

    return AlteredPd(alter)


def test_a_failed_rollout_writes_its_video_so_far(tmp_path):
    import imageio.v2 as imageio

    plan = standing_plan(load_robot("solo12"), n_intervals=20)  # a failed rollout
    video = tmp_path / "failed.mp4"
    with pytest.raises(_Broken):
        run_trial(
            plan,
            scenario_for("trot", "flat"),
            seed=1,
            video_path=video,
            controller=_failing_at(120),
        )
    assert video.is_file()
    frames = imageio.mimread(video)
    assert len(frames) == 120 // 40 + 1  # 25 fps at 1 kHz: a frame every 40 steps
    assert np.asarray(frames[0]).ndim == 3


@pytest.mark.integration
def test_initial_state_round_trip_through_pybullet(robot):
    """q[0], v[0] (local base twist) set in PyBullet come back at knot 0 of the measured series."""
    plan = standing_plan(robot, n_intervals=2)
    q, v = plan.q.copy(), plan.v.copy()
    yaw = 0.7
    q[0, 3:7] = [0.0, 0.0, np.sin(yaw / 2), np.cos(yaw / 2)]
    v[0, :6] = [0.1, -0.05, 0.02, 0.1, -0.2, 0.5]
    v[0, 6:] = np.linspace(-0.3, 0.3, robot.n_joints)
    plan = plan.with_whole_body(q=q, v=v)
    res = run_trial(plan, scenario_for("trot", "flat"), seed=0)
    np.testing.assert_allclose(res.series["q_knots"][0], q[0], atol=1e-9)
    np.testing.assert_allclose(res.series["v_knots"][0], v[0], atol=1e-9)


@pytest.mark.integration
def test_measured_momentum_matches_com_motion(short_stand):
    """l = m dc/dt on the measured knots of a pushed trial (frames of v are converted right)."""
    sc = scenario_for("trot", "flat").with_(push_sigma=30.0, push_start_min=0.1)
    res = run_trial(short_stand, sc, seed=4)
    x = res.series["centroidal"]
    dt = short_stand.dt
    central = short_stand.mass * (x[2:, :3] - x[:-2, :3]) / (2 * dt)
    scale = np.abs(x[1:-1, 3:6]).max()
    assert scale > 0.05  # the push moved the robot
    np.testing.assert_allclose(central, x[1:-1, 3:6], atol=0.1 * scale)


def test_scenario_from_lists_round_trips_through_a_dict():
    sc = ScenarioConfig(name="debris", debris_height=[0.02, 0.025], tracking_weights=[1, 2, 3])
    assert sc.debris_height == (0.02, 0.025)
    assert ScenarioConfig(**sc.to_dict()) == sc
    json.dumps(sc.to_dict())
