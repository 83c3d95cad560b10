"""The closed loop's floor check: the trial's ``floor_violation_rate`` is the share of the
controller's stance foot-steps whose commanded force the floor's pyramid cannot carry."""

from __future__ import annotations

import numpy as np
import pytest

from robust_centroidal.control import make_controller
from robust_centroidal.robot.model import load_robot
from robust_centroidal.sim import run_trial, scenario_for
from robust_centroidal.sim.synthetic import standing_plan

pytestmark = pytest.mark.integration


@pytest.mark.slow
def test_a_wbc_trial_reports_its_commands_against_the_floor_and_pd_reports_none():
    """Standing on a 0.4 floor with a plan of mu 0.5, pushed (seed 0, 17 N): the QP keeps its
    commands in the plan's pyramid, some of them outside the floor's; the rate recomputed face
    by face from the step log."""
    robot = load_robot("solo12")
    plan = standing_plan(robot, n_intervals=150)
    sc = scenario_for("trot", "flat")
    assert plan.mu == 0.5 and sc.friction == 0.4
    res = run_trial(plan, sc, seed=0, controller=make_controller("wbc", kp=sc.kp, kd=sc.kd))
    f, on = res.series["commanded_forces"], res.series["contact"]
    fx, fy, fz = f[..., 0], f[..., 1], f[..., 2]
    tol = 1e-6
    outside = (np.abs(fx) > 0.4 * fz + tol) | (np.abs(fy) > 0.4 * fz + tol) | (fz < -tol)
    assert res.metrics["floor_violation_rate"] == pytest.approx(outside[on].mean(), abs=1e-15)
    assert 0.0 < res.metrics["floor_violation_rate"] < 1.0
    in_plan = (np.abs(fx) <= 0.5 * fz + tol) & (np.abs(fy) <= 0.5 * fz + tol)
    assert np.all(in_plan[on])
    pd = run_trial(plan, sc.with_(push_sigma=0.0), seed=0)
    assert pd.metrics["floor_violation_rate"] is None
