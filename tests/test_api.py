"""The Python API (robust_centroidal.api, re-exported as ``rc``): what it returns, that it is
the same computation as the layers below it, and that bad input is a typed error."""

from __future__ import annotations

import importlib
import pkgutil
import sys

import numpy as np
import pytest

import robust_centroidal as rc
from robust_centroidal import api
from robust_centroidal.cli import main
from robust_centroidal.errors import EXTRA_MODULES, MissingExtraError, require_extra


@pytest.fixture(scope="module")
def trot_nominal():
    """Centroidal nominal trot (no whole-body stage: fast)."""
    return rc.plan("solo12_trot", whole_body=False)


def test_the_api_functions_stay_after_importing_every_module():
    """``rc.plan`` and ``rc.report`` are the functions even after every module of the package
    is imported (a subpackage of the same name would replace the attribute)."""
    for module in pkgutil.walk_packages(rc.__path__, "robust_centroidal."):
        importlib.import_module(module.name)
    assert "robust_centroidal.reporting.build" in sys.modules
    assert rc.plan is api.plan and rc.report is api.report
    assert rc.MotionPlan.__module__ == "robust_centroidal.plans.motion"
    assert rc.CalibrationResult.__name__ == "Calibration"
    with pytest.raises(AttributeError):
        rc.no_such_name  # noqa: B018


def test_dotted_settings():
    assert api.dotted({"gait__step_length": 0.2, "uncertainty.friction_risk": 0.05}) == [
        ("gait.step_length", 0.2),
        ("uncertainty.friction_risk", 0.05),
    ]
    assert api.scenario_settings({"push_sigma": 1.0, "debris__debris_count": 3}) == [
        ("simulation.push_sigma", 1.0),
        ("simulation.debris.debris_count", 3),
    ]


def test_plan_is_the_pipelines_plan_with_overrides(trot_nominal, trot_config):
    from robust_centroidal.config.field_paths import config_with_settings
    from robust_centroidal.pipeline import plan_motion

    assert isinstance(trot_nominal, rc.MotionPlan) and not trot_nominal.has_whole_body
    assert trot_nominal.meta["status"] == "converged"
    assert repr(trot_nominal).startswith("MotionPlan(solo12_trot nominal, 165 knots x 10 ms")
    shorter = rc.plan("solo12_trot", whole_body=False, gait__step_length=0.1)
    config = config_with_settings(trot_config, [("gait.step_length", 0.1)])
    reference = plan_motion(config, whole_body=False).plan
    assert shorter.meta["config"]["gait"]["step_length"] == 0.1
    np.testing.assert_array_equal(shorter.X, reference.X)
    np.testing.assert_array_equal(shorter.forces, reference.forces)
    assert not np.allclose(shorter.X, trot_nominal.X)


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda: rc.plan("solo12_trot", mode="robust"), "mode must be one of"),
        (lambda: rc.plan("no_such_config"), "unknown config 'no_such_config'"),
        (
            lambda: rc.plan("solo12_trot", gait__step_length=2),
            "gait.step_length must be in [0, 1] m",
        ),
        (lambda: rc.plan("solo12_trot", gait__step_lenght=0.1), "unknown field"),
        (lambda: rc.check("missing.npz"), "plan file missing.npz does not exist"),
        (lambda: rc.run_campaign("no_such_spec", "x.sqlite"), "no_such_spec"),
    ],
)
def test_bad_input_is_a_typed_error_not_systemexit(call, message):
    with pytest.raises(rc.RobustCentroidalError) as info:
        call()
    assert message in str(info.value)


def test_simulate_needs_a_whole_body_plan_and_checks_its_input(trot_nominal, tmp_path):
    with pytest.raises(rc.PlanFileError, match="whole_body=True"):
        rc.simulate(trot_nominal)
    path = rc.save_plan(trot_nominal, tmp_path / "p.npz")
    loaded = rc.load_plan(path)
    np.testing.assert_array_equal(loaded.X, trot_nominal.X)
    with pytest.raises(rc.PlanFileError, match="whole-body"):
        rc.simulate(path)
    with pytest.raises(rc.ConfigError, match="plan file"):
        rc.save_plan(trot_nominal, tmp_path)


def test_check_of_a_centroidal_plan(trot_nominal):
    from robust_centroidal.stochastic.calibration import calibrate, closed_loop_model

    cal = rc.check(trot_nominal, samples=200, seed=5)
    ref = calibrate(closed_loop_model(trot_nominal), 200, 5)
    np.testing.assert_array_equal(cal.rate, ref.rate)
    assert repr(cal).startswith("Calibration(200 samples, seed 5, lqr gains: worst rate")
    assert isinstance(cal.foot_summaries()[0], dict)
    for bad, message in ((99, "samples must be in [100, 10000000]"), (2.5, "an integer")):
        with pytest.raises(rc.ConfigError, match=message.replace("[", r"\[")):
            rc.check(trot_nominal, samples=bad)
    with pytest.raises(rc.ConfigError, match="seed must be"):
        rc.check(trot_nominal, samples=100, seed=-1)


def test_a_missing_extra_is_one_line_naming_it(monkeypatch, tmp_path, capsys):
    """Every command that needs an extra says which one (exit 2), before any work."""
    monkeypatch.setitem(EXTRA_MODULES, "viewer", ("no_such_module_for_the_test",))
    with pytest.raises(MissingExtraError, match=r"pip install 'robust-centroidal\[viewer\]'"):
        require_extra("viewer", "the test")
    assert main(["view", str(tmp_path / "missing.npz")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0
    assert err.startswith("error: robust-centroidal view needs the 'viewer' extra")
    monkeypatch.setitem(EXTRA_MODULES, "html", ("no_such_module_for_the_test",))
    with pytest.raises(MissingExtraError, match="the HTML report"):
        rc.report(tmp_path / "missing.sqlite", tmp_path / "report", format="both")
    assert not (tmp_path / "report").exists()
    monkeypatch.setitem(EXTRA_MODULES, "ray", ("no_such_module_for_the_test",))
    with pytest.raises(MissingExtraError, match=r"executor 'ray' needs the 'ray' extra"):
        rc.run_campaign("paper", tmp_path / "db.sqlite", executor="ray")


@pytest.mark.slow
def test_plan_and_simulate_as_the_readme_shows(wb_plan):
    """The issue's one-liner: a stochastic plan is whole-body by default and simulates; the
    same seed gives the same trial as the layers below (and as itself)."""
    from robust_centroidal.sim import run_trial, scenario_for

    plan = rc.plan("solo12_trot", mode="stochastic")
    assert plan.has_whole_body
    np.testing.assert_array_equal(plan.q, wb_plan.q)
    trial = rc.simulate(plan, scenario="flat", seed=1)
    ref = run_trial(wb_plan, scenario_for("trot", "flat"), 1)
    assert trial.metrics == ref.metrics
    assert np.isfinite(trial.metrics["slippage"]) and trial.metrics["slippage"] > 0
    assert repr(trial).startswith(
        "TrialResult(flat trial, seed 1, controller pd, engine pybullet: "
    )
    calm = rc.simulate(plan, scenario="flat", seed=1, push_sigma=0.0, controller="wbc")
    assert not np.any(calm.push.force)
    assert calm.controller["name"] == "wbc"
