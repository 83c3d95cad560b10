"""Controller ``mpc``: the receding-horizon centroidal MPC in the PyBullet loop, tracked by wbc."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robust_centroidal.config.planner import config_from_dict, load_config
from robust_centroidal.control import CONTROLLER_NAMES, FeedbackReference, Mpc, make_controller
from robust_centroidal.errors import ConfigError
from robust_centroidal.robot.kinematics import centroidal_states
from robust_centroidal.robot.model import load_robot
from robust_centroidal.sim import run_trial, scenario_for

pytestmark = pytest.mark.integration

#: A 55-knot trot (0.55 s), as in tests/test_campaign.py: short trials.
SHORT_GAIT = {"n_steps": 1, "step_knots": 5, "support_knots": 15}
#: Solve-time fields of the statistics: wall times, the only part of a trial that depends on
#: the machine.
WALL_TIME_FIELDS = ("median_ms", "p95_ms", "max_ms", "missed_period")
#: A paper-scenario push (flat 1.65 s trot, sigma = 15 N: 31 N for 0.2 s from t = 1.09 s) that
#: fells pd (and wbc) and that nominal and stochastic MPC survive; found by running seeds 0-24
#: through pd: it fell on 18, 23 and 24, MPC (both modes) survived all three, wbc 23 and 24.
PD_FALL_SEED = 18


@pytest.fixture(scope="module")
def robot():
    return load_robot("solo12")


@pytest.fixture(scope="module")
def trot(nominal_wb_trot):
    """The nominal whole-body 1.65 s trot of the paper."""
    return nominal_wb_trot


@pytest.fixture(scope="module")
def short_trot():
    """The nominal whole-body 55-knot trot (no gains: the wbc designs TV-LQR ones)."""
    from robust_centroidal.pipeline import plan_motion

    data = load_config("solo12_trot").to_dict()
    data["gait"].update(SHORT_GAIT)
    outcome = plan_motion(config_from_dict(data, "short_trot"), "nominal", whole_body=True)
    assert outcome.converged
    return outcome.plan


def _mpc(sc, **options):
    return make_controller("mpc", options or None, kp=sc.kp, kd=sc.kd)


def _com_rms(res) -> float:
    err = res.series["centroidal"][:, :3] - res.series["plan_centroidal"][:, :3]
    return float(np.sqrt((err**2).sum(axis=1).mean()))


# ------------------------------------------------------------------------------------------
# options and the controller protocol without the simulator
# ------------------------------------------------------------------------------------------


def test_mpc_is_a_controller_with_validated_options():
    assert "mpc" in CONTROLLER_NAMES
    spec = make_controller("mpc", {"mode": "stochastic", "wbc": {"swing_kp": 500.0}}, kp=3, kd=0.2)
    assert isinstance(spec, Mpc)
    d = spec.to_dict()
    assert (d["name"], d["mode"], d["period"], d["wbc"]["swing_kp"]) == (
        "mpc",
        "stochastic",
        0.02,
        500.0,
    )
    bad = [
        ({"mode": "robust"}, "mpc.mode"),
        ({"horizon": 10.0}, "mpc.horizon"),
        ({"period": 1.0}, "mpc.period"),
        ({"footholds": "move"}, "mpc.footholds"),
        ({"wbc": {"swing_kp": -1.0}}, "swing_kp"),
        ({"wbc": 3}, "mpc.wbc"),
        ({"speed": 1}, "speed"),
    ]
    for options, field in bad:
        with pytest.raises(ConfigError, match=field) as info:
            make_controller("mpc", options, kp=3, kd=0.2)
        assert "\n" not in str(info.value)


@pytest.mark.slow
def test_the_wbc_demands_the_latest_solutions_policy_at_the_measured_state(robot, short_trot):
    """At a solve step and between solves, the wbc's force demand is the MPC solution's
    ``v + K (x_hat - s(t))`` at the measured state, on the plan's stance feet."""
    sc = scenario_for("trot", "flat")
    ref = FeedbackReference.from_plan(short_trot)
    ctrl = _mpc(sc).setup(ref, robot, sc.sim_dt, 100)
    rng = np.random.default_rng(0)
    for step in (0, 7, 19, 20, 33):
        k = step // 10
        q, v = short_trot.q[k].copy(), short_trot.v[k] + 0.05 * rng.standard_normal(robot.model.nv)
        tau = ctrl.torques(step, q, v)
        assert tau.shape == (robot.model.nv - 6,) and np.all(np.isfinite(tau))
        solve_step, sol = ctrl.solutions[-1]
        assert solve_step == 20 * (step // 20)
        x_hat = centroidal_states(robot.model, q, v)[0]
        want = sol.command(step * sc.sim_dt, x_hat).reshape(-1, 3)
        stance = ref.contact_active[k]
        np.testing.assert_allclose(ctrl.wbc.demanded[step][stance], want[stance], atol=1e-9)
        assert np.all(ctrl.wbc.demanded[step][~stance] == 0.0)
    assert len(ctrl.solutions) == 2
    assert ctrl.trial_metrics()["mpc"]["solves"] == 2


@pytest.mark.slow
def test_a_failed_solve_is_counted_not_raised(robot, short_trot):
    sc = scenario_for("trot", "flat")
    ctrl = _mpc(sc).setup(FeedbackReference.from_plan(short_trot), robot, sc.sim_dt, 100)
    v = short_trot.v[0].copy()
    v[0] = np.nan  # a measured state the MPC cannot start from
    tau = ctrl.torques(0, short_trot.q[0], v)
    assert np.all(np.isfinite(tau))  # the wbc's step failed too: the previous torques
    stats = ctrl.trial_metrics()["mpc"]
    assert (stats["solves"], stats["stale"], stats["not_converged"]) == (1, 1, 1)
    assert ctrl.solutions[-1][1].stale
    assert ctrl.trial_metrics()["qp_failures"] == 1


# ------------------------------------------------------------------------------------------
# PyBullet trials
# ------------------------------------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["nominal", "stochastic"])
def test_trial_records_the_solve_statistics(short_trot, mode):
    sc = scenario_for("trot", "flat").with_(push_sigma=0.0)
    res = run_trial(short_trot, sc, seed=0, controller=_mpc(sc, mode=mode))
    assert not res.fell
    meta = res.meta()
    stats = meta["metrics"]["mpc"]
    n_steps = res.metrics["n_steps"]
    assert n_steps == 550
    assert stats["solves"] == math.ceil(n_steps / 20)
    assert stats["mode"] == mode and stats["errors"] == 0 and stats["stale"] == 0
    assert 0.0 < stats["median_ms"] <= stats["p95_ms"] <= stats["max_ms"]
    assert 0 <= stats["missed_period"] <= stats["solves"]
    assert 0 <= stats["not_converged"] <= stats["solves"]
    assert meta["controller"]["name"] == "mpc" and meta["controller"]["mode"] == mode
    assert res.metrics["qp_failures"] == 0
    assert 0.0 <= res.metrics["demand_violation_rate"] <= 1.0


@pytest.mark.slow
def test_same_seed_same_trial(short_trot):
    """Nothing but the recorded solve wall times depends on the machine (time stops while the
    MPC solves): two runs of a pushed debris trial agree bitwise."""
    sc = scenario_for("trot", "debris").with_(push_start_min=0.05, push_duration=0.1)
    spec = _mpc(sc, mode="stochastic", footholds="adapt")
    a = run_trial(short_trot, sc, seed=3, controller=spec)
    b = run_trial(short_trot, sc, seed=3, controller=spec)

    def machine_free(metrics):
        out = dict(metrics)
        out["mpc"] = {k: v for k, v in metrics["mpc"].items() if k not in WALL_TIME_FIELDS}
        return out

    assert machine_free(a.metrics) == machine_free(b.metrics)
    for key in a.series:
        assert np.array_equal(a.series[key], b.series[key]), key


@pytest.mark.slow
def test_nominal_mpc_tracks_the_planned_com_about_as_well_as_wbc(short_trot):
    """No push, flat ground: the re-planned trajectory stays on the offline plan."""
    sc = scenario_for("trot", "flat").with_(push_sigma=0.0)
    wbc = run_trial(short_trot, sc, seed=0, controller=make_controller("wbc", kp=sc.kp, kd=sc.kd))
    mpc = run_trial(short_trot, sc, seed=0, controller=_mpc(sc, mode="nominal"))
    assert not wbc.fell and not mpc.fell
    assert _com_rms(mpc) < 5e-3
    assert _com_rms(mpc) < 1.5 * _com_rms(wbc)


@pytest.mark.slow
def test_a_push_that_fells_pd_is_survived_by_mpc(trot):
    sc = scenario_for("trot", "flat")
    pd = run_trial(trot, sc, seed=PD_FALL_SEED)
    assert pd.fell and np.hypot(*pd.push.force[:2]) > 30.0
    for mode in ("nominal", "stochastic"):
        mpc = run_trial(trot, sc, seed=PD_FALL_SEED, controller=_mpc(sc, mode=mode))
        assert mpc.push == pd.push
        assert not mpc.fell, mode
        stats = mpc.metrics["mpc"]
        assert stats["solves"] == math.ceil(1650 / 20) and stats["errors"] == 0, mode


@pytest.mark.slow
def test_simulate_cli_runs_the_mpc_and_writes_its_statistics(short_trot, tmp_path, capsys):
    import json

    from robust_centroidal.cli import main
    from robust_centroidal.plans.file_format import save_plan

    plan = save_plan(short_trot, tmp_path / "wb.npz")
    out = tmp_path / "t.npz"
    args = ["simulate", str(plan), "--scenario", "flat", "--seed", "1", "--out", str(out)]
    assert main([*args, "--controller", "mpc", "--mpc-mode", "stochastic"]) == 0
    assert "stochastic MPC: 28 solves" in capsys.readouterr().out
    with np.load(out) as f:
        meta = json.loads(str(f["meta"]))
    assert meta["controller"]["name"] == "mpc" and meta["controller"]["mode"] == "stochastic"
    assert meta["metrics"]["mpc"]["solves"] == 28
    for bad, field in (
        (["--controller", "mpc", "--mpc-mode", "robust"], "mpc.mode"),
        (["--controller", "wbc", "--mpc-mode", "nominal"], "--mpc-mode"),
        (["--controller", "lqr"], "controller"),
    ):
        out.unlink(missing_ok=True)
        assert main([*args, *bad]) == 2
        err = capsys.readouterr().err.strip()
        assert field in err and "\n" not in err
        assert not out.exists()


@pytest.mark.slow
def test_adapted_footholds_reach_the_swing_targets(robot, short_trot):
    """With ``footholds: adapt`` the wbc's swing feet aim at the MPC's moved touch-downs: the
    shift it gets is the solution's contact positions minus the plan's, the capture-point
    offset of the measured CoM position and velocity error, on the feet in swing."""
    from robust_centroidal.control.mpc_problem import capture_point_offset

    sc = scenario_for("trot", "flat")
    ref = FeedbackReference.from_plan(short_trot)
    ctrl = _mpc(sc, footholds="adapt").setup(ref, robot, sc.sim_dt, 300)
    k = 16  # two feet in swing
    swing = ~ref.contact_active[k]
    assert swing.sum() == 2
    q, v = short_trot.q[k].copy(), short_trot.v[k].copy()
    v[1] += 0.4  # lateral base velocity (the base is level: local ~ world)
    ctrl.torques(10 * k, q, v)
    sol = ctrl.solutions[-1][1]
    shift = ctrl._policy(10 * k)[3]
    np.testing.assert_allclose(
        shift, sol.positions[0, :, :2] - ref.contact_positions[k, :, :2], atol=1e-12
    )
    x_hat = centroidal_states(robot.model, q, v)[0]
    m, g = ctrl.mpc.reference.mass, float(ctrl.mpc.reference.gravity[2])
    for i in np.flatnonzero(swing):
        height = x_hat[2] - ref.contact_positions[k, i, 2]
        dc = x_hat[:2] - ref.X[k, :2]
        want = capture_point_offset(
            x_hat[3:6] / m, ref.X[k, 3:6] / m, height, g, 1.0, 0.1, com_error=dc
        )
        np.testing.assert_allclose(shift[i], want, atol=1e-12)
        assert abs(shift[i, 1]) > 0.02


def test_the_plan_and_the_mpc_view_of_a_reference_are_plan_like(short_trot):
    """The controllers' PlanLike protocol: a MotionPlan and the MPC's view of a feedback
    reference have what it names; an object without the arrays has not."""
    from robust_centroidal.control.mpc_controller import _PlanView
    from robust_centroidal.control.reference import PlanLike

    assert isinstance(short_trot, PlanLike)
    assert isinstance(_PlanView(FeedbackReference.from_plan(short_trot)), PlanLike)
    assert not isinstance(object(), PlanLike)
