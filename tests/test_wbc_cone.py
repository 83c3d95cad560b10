"""The whole-body QP's friction pyramid (``wbc.cone``: plan, margin, backed_off) and its
slipping-foot report: the commanded forces checked face by face against the set asked for."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from robust_centroidal.control import FeedbackReference, Wbc, WbcSettings, make_controller
from robust_centroidal.control.wbc import QP_SOLVED
from robust_centroidal.errors import ConfigError, PlanFileError
from robust_centroidal.robot.model import load_robot
from robust_centroidal.sim.synthetic import standing_plan

pytestmark = pytest.mark.integration

#: The QP's inequality rows hold to its tolerance (eps_abs 1e-9) [N].
ROW_TOL = 1e-7


@pytest.fixture(scope="module")
def robot():
    return load_robot("solo12")


@pytest.fixture(scope="module")
def stand(robot):
    """A standing reference with synthetic back-offs: lateral 1.5 N, unilateral 2 N, except
    foot 0 (lateral 0.5 N) from interval 10 on."""
    ref = FeedbackReference.from_plan(standing_plan(robot, n_intervals=20))
    eta = np.zeros((20, 4, 5))
    eta[..., :4], eta[..., 4] = 1.5, 2.0
    eta[10:, 0, :4] = 0.5
    return dataclasses.replace(ref, friction_backoffs=eta)


def _pushed(robot, stand, vy: float = 1.0):
    """The standing state with a lateral base velocity: the policy demands large lateral
    forces, beyond any of the pyramids."""
    q = stand.q[0].copy()
    v = np.zeros(robot.model.nv)
    v[1] = vy
    return q, v


def _forces(ctrl):
    """The last QP's forces [4, 3] (all four feet in stance)."""
    qp = ctrl.last_qp()
    assert qp.status == QP_SOLVED and qp.stance == (0, 1, 2, 3)
    return qp.x[ctrl.nv :].reshape(4, 3)


def _lateral_slack(f: np.ndarray, mu: float) -> np.ndarray:
    """mu f_z - |f_t| per foot and axis [n, 2]: positive inside the pyramid of mu."""
    return mu * f[:, 2:3] - np.abs(f[:, :2])


def test_backed_off_cone_holds_the_commands_to_the_plans_robust_set(robot, stand):
    """At step 5 (interval 0) every lateral face has slack >= 1.5 N, foot 0 at step 105
    (interval 10) >= 0.5 N; f_z >= 2 N; the binding faces are on the backed-off bound (the
    demand lies beyond it), which the plan's pyramid leaves behind."""
    q, v = _pushed(robot, stand)
    ctrl = Wbc(WbcSettings(cone="backed_off", contact_height=1.0)).setup(stand, robot, 1e-3, 200)
    plain = Wbc(WbcSettings(contact_height=1.0)).setup(stand, robot, 1e-3, 200)
    for step, eta0 in ((5, 1.5), (105, 0.5)):
        ctrl.torques(step, q, v)
        plain.torques(step, q, v)
        f, g = _forces(ctrl), _forces(plain)
        slack = _lateral_slack(f, stand.mu)
        bound = np.array([[eta0, eta0], [1.5, 1.5], [1.5, 1.5], [1.5, 1.5]])
        assert np.all(slack >= bound - ROW_TOL)
        assert np.any(np.abs(slack - bound) < 1e-6)  # a face is active at its back-off
        assert np.all(f[:, 2] >= 2.0 - ROW_TOL)
        assert np.any(_lateral_slack(g, stand.mu) < bound - 1e-3)  # the plan's cone does not
        hi = ctrl.last_qp().u[: 5 * 4].reshape(4, 5)
        np.testing.assert_array_equal(hi[:, :4], -bound.repeat(2, axis=1))


def test_margin_cone_in_units_of_fz_and_in_newtons(robot, stand):
    q, v = _pushed(robot, stand)
    frac = Wbc(WbcSettings(cone="margin", cone_margin=0.15, contact_height=1.0))
    ctrl = frac.setup(stand, robot, 1e-3, 20)
    ctrl.torques(3, q, v)
    slack = _lateral_slack(_forces(ctrl), stand.mu - 0.15)
    assert np.all(slack >= -ROW_TOL) and np.any(np.abs(slack) < 1e-6)
    newton = WbcSettings(cone="margin", cone_margin=1.0, cone_margin_unit="N", contact_height=1)
    ctrl = Wbc(newton).setup(stand, robot, 1e-3, 20)
    ctrl.torques(3, q, v)
    slack = _lateral_slack(_forces(ctrl), stand.mu)
    assert np.all(slack >= 1.0 - ROW_TOL) and np.any(np.abs(slack - 1.0) < 1e-6)


def test_cone_settings_are_checked(robot, stand):
    nominal = dataclasses.replace(stand, friction_backoffs=None)
    with pytest.raises(PlanFileError, match="backed_off needs the plan's friction_backoffs"):
        Wbc(WbcSettings(cone="backed_off")).setup(nominal, robot, 1e-3, 20)
    with pytest.raises(ConfigError, match="wbc.cone_margin must be < friction_scale"):
        Wbc(WbcSettings(cone="margin", cone_margin=0.5)).setup(stand, robot, 1e-3, 20)
    with pytest.raises(ConfigError, match="cone"):
        make_controller("wbc", {"cone": "robust"}, kp=1.0, kd=0.1)


def test_a_tracked_policys_backoffs_bound_the_qp(robot, stand):
    """An MPC-like policy with its own back-offs (3 N lateral): the QP's pyramid is the
    policy's, not the plan's."""
    q, v = _pushed(robot, stand)
    ctrl = Wbc(WbcSettings(cone="backed_off", contact_height=1.0)).setup(stand, robot, 1e-3, 20)
    eta = np.full((4, 5), 3.0)
    K = np.asarray(ctrl.K[0])
    ctrl.track_policy(lambda s: (stand.X[0], stand.forces[0].ravel(), K, None, eta))
    ctrl.torques(2, q, v)
    slack = _lateral_slack(_forces(ctrl), stand.mu)
    assert np.all(slack >= 3.0 - ROW_TOL) and np.any(np.abs(slack - 3.0) < 1e-6)


def test_slipping_feet_are_the_simulators_slipping_feet(robot):
    """A pushed standing trial under wbc: the controller's per-step slipping flags (from the
    measured state) agree with the simulator's slip velocities above the scenario's threshold
    (contact points from the collision detection) on >= 95 % of the stance foot-steps, and
    some feet do slip."""
    from robust_centroidal.sim import run_trial, scenario_for

    plan = standing_plan(robot, n_intervals=150)
    sc = scenario_for("trot", "flat")
    res = run_trial(plan, sc, seed=0, controller=make_controller("wbc", kp=sc.kp, kd=sc.kd))
    flags = res.series["slipping"][1:]  # at the state after each simulated step
    speed = np.linalg.norm(res.series["slip_velocities"][:-1], axis=-1)
    sim = res.series["in_contact"][:-1] & (speed > sc.slip_speed)
    both = res.series["contact"][1:] & res.series["in_contact"][:-1]
    assert sim[both].sum() > 50
    agree = np.mean(flags[both] == sim[both])
    assert agree >= 0.95
    rate = res.metrics["slipping_rate"]
    assert rate == pytest.approx(res.series["slipping"].sum() / res.series["contact"].sum())
