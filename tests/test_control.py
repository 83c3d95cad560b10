"""The controller layer: plan reference, resampling, policy gains, metrics, pd in the rollout."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from robust_centroidal.control import (
    FeedbackReference,
    Pd,
    demand_violation_rate,
    feedback_gains_for,
    make_controller,
    qp_failures,
)
from robust_centroidal.control.reference import hold_intervals, interval_index, lerp_knots
from robust_centroidal.errors import ConfigError, PlanFileError
from robust_centroidal.plans.file_format import plan_to_arrays
from robust_centroidal.robot.model import load_robot
from robust_centroidal.sim.synthetic import standing_plan

#: LQR state weights and force weight used to check the gains against scipy's DARE.
Q_DIAG = (1e3, 1e3, 1e3, 1e1, 1e1, 1e1, 1e1, 1e1, 1e1)


@pytest.fixture(scope="module")
def robot():
    return load_robot("solo12")


@pytest.fixture(scope="module")
def stand(robot):
    return standing_plan(robot, n_intervals=40)


# ---------------------------------------------------------------- time grid


def test_lerp_and_hold_follow_the_knots():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(4, 2, 3))  # N = 3 intervals, a [2, 3] value per knot
    u = rng.normal(size=(3, 5))
    ratio, extra = 4, 3
    xs, us = lerp_knots(x, ratio, extra), hold_intervals(u, ratio, extra)
    assert xs.shape == (3 * ratio + extra, 2, 3) and us.shape == (3 * ratio + extra, 5)
    for s in range(3 * ratio):
        k, j = divmod(s, ratio)
        np.testing.assert_allclose(xs[s], (1 - j / ratio) * x[k] + (j / ratio) * x[k + 1])
        np.testing.assert_array_equal(us[s], u[k])
    np.testing.assert_array_equal(xs[-extra:], np.broadcast_to(x[-1], (extra, 2, 3)))
    np.testing.assert_array_equal(us[-extra:], np.broadcast_to(u[-1], (extra, 5)))
    np.testing.assert_array_equal(interval_index(3, ratio, 3 * ratio + extra)[-extra - 1 :], 2)


# ---------------------------------------------------------------- the plan reference


def test_reference_reads_a_plan_object_and_its_arrays_alike(stand):
    a = FeedbackReference.from_plan(stand)
    b = FeedbackReference.from_plan(plan_to_arrays(stand))
    for key in ("q", "v", "tau", "X", "forces", "contact_active", "contact_positions"):
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key), err_msg=key)
    assert (
        (a.mu, a.dt, a.feet, a.mass)
        == (b.mu, b.dt, b.feet, b.mass)
        == (
            stand.mu,
            stand.dt,
            stand.feet,
            stand.mass,
        )
    )
    assert a.K is None and a.gains_source == "none"


def test_reference_without_whole_body_arrays_is_refused(stand):
    centroidal = dataclasses.replace(stand, wholebody={})
    with pytest.raises(PlanFileError, match="whole-body"):
        FeedbackReference.from_plan(centroidal)
    arrays = plan_to_arrays(stand)
    arrays["contact_active"] = arrays["contact_active"][:-1]
    with pytest.raises(PlanFileError, match="contact_active"):
        FeedbackReference.from_plan(arrays)


def _dare_gain(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray) -> np.ndarray:
    from scipy.linalg import solve_discrete_are

    P = solve_discrete_are(A, B, Q, R)
    return -np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)


@pytest.mark.parametrize("lqr_r", [None, 0.1])
def test_gains_of_a_standing_plan_are_the_stationary_lqr(stand, lqr_r):
    """Standing still the linearized dynamics are time-invariant; with the stationary terminal
    weight every stage's TV-LQR gain is the DARE gain (scipy, computed here independently),
    with the LQR weights of the plan's ``uncertainty`` section (default lqr_r = 1e-2)."""
    from robust_centroidal.centroidal import dynamics

    plan = stand
    if lqr_r is not None:
        meta = {**stand.meta, "config": {**stand.meta["config"], "uncertainty": {"lqr_r": [lqr_r]}}}
        plan = dataclasses.replace(stand, meta=meta)
    K = feedback_gains_for(plan)
    N, n_f = stand.forces.shape[:2]
    assert K.shape == (N, 3 * n_f, 9)
    U = stand.forces.reshape(N, -1)
    A, B, _ = dynamics.jacobians(stand.X[:-1], U, stand.contact_positions, stand.mass, stand.dt)
    R = np.eye(3 * n_f) * (1e-2 if lqr_r is None else lqr_r)
    expected = _dare_gain(A[0], B[0], np.diag(Q_DIAG), R)
    np.testing.assert_allclose(K, np.broadcast_to(expected, K.shape), rtol=1e-6, atol=1e-8)


def test_stored_gains_are_used_as_they_are(stand):
    K = np.random.default_rng(1).normal(size=(stand.n_knots, 12, 9))
    plan = dataclasses.replace(stand, stochastic={"feedback_gains": K})
    ref = FeedbackReference.from_plan(plan)
    assert ref.gains_source == "plan"
    np.testing.assert_array_equal(feedback_gains_for(plan), K)
    assert ref.with_gains() is ref


def test_swing_rows_of_designed_gains_are_zero(stand):
    active = stand.contact_active.copy()
    active[10:20, 1] = False
    plan = dataclasses.replace(stand, contact_active=active)
    K = feedback_gains_for(plan)
    assert np.all(K[10:20, 3:6] == 0.0) and np.abs(K[10:20, :3]).max() > 1.0


# ---------------------------------------------------------------- metrics


def test_demand_violation_rate_counts_stance_foot_steps_outside_the_pyramid():
    rng = np.random.default_rng(2)
    mu = 0.5
    forces = rng.normal(size=(400, 4, 3)) * [3.0, 3.0, 4.0] + [0.0, 0.0, 4.0]
    stance = rng.random((400, 4)) < 0.7
    fx, fy, fz = forces[..., 0], forces[..., 1], forces[..., 2]
    outside = (np.abs(fx) > mu * fz) | (np.abs(fy) > mu * fz) | (fz < 0)
    expected = outside[stance].mean()
    assert 0.1 < expected < 0.9
    assert demand_violation_rate(forces, stance, mu) == pytest.approx(expected, abs=0)
    assert np.isnan(demand_violation_rate(forces, np.zeros((400, 4), bool), mu))
    assert qp_failures(np.array([0, 1, 2, 1, 0], dtype=np.int8)) == 2


# ---------------------------------------------------------------- controller choice


def test_make_controller_validates_names_and_options():
    assert make_controller("pd", kp=4.0, kd=0.2) == Pd(kp=4.0, kd=0.2)
    wbc = make_controller("wbc", {"base_kp": 300.0}, kp=4.0, kd=0.2)
    assert wbc.to_dict()["name"] == "wbc" and wbc.to_dict()["base_kp"] == 300.0
    with pytest.raises(ConfigError, match="controller must be one of pd, wbc"):
        make_controller("lqr", kp=4.0, kd=0.2)
    with pytest.raises(ConfigError, match="unknown key.*base_kq"):
        make_controller("wbc", {"base_kq": 1.0}, kp=4.0, kd=0.2)
    with pytest.raises(ConfigError, match="controller.friction_scale must be in"):
        make_controller("wbc", {"friction_scale": 1.5}, kp=4.0, kd=0.2)
    with pytest.raises(ConfigError, match="controller.max_iter must be an integer"):
        make_controller("wbc", {"max_iter": 0.5}, kp=4.0, kd=0.2)
    with pytest.raises(ConfigError, match="pd takes no options"):
        make_controller("pd", {"kp": 3.0}, kp=4.0, kd=0.2)
    with pytest.raises(ConfigError, match="controller.kp must be >= 0"):
        Pd(kp=-1.0, kd=0.2)


# ---------------------------------------------------------------- through PyBullet


@pytest.mark.integration
def test_measured_state_is_the_inverse_of_the_reset(robot):
    """PyBullet reports the base by its inertial frame; the rollout hands the controller
    Pinocchio's base frame and LOCAL twist: reset to (q, v), read back, compare."""
    import pinocchio as pin

    from robust_centroidal.sim.engine import actuated_joint_names
    from robust_centroidal.sim.world import (
        connect,
        load_robot_body,
        pinocchio_base_state,
        reset_robot,
    )

    client = connect(robot.gravity)
    try:
        handles = load_robot_body(
            client, robot.urdf_path, actuated_joint_names(robot.model), list(robot.feet)
        )
        rng = np.random.default_rng(3)
        for _ in range(5):
            q = pin.randomConfiguration(robot.model, -np.ones(19), np.ones(19))
            v = rng.normal(size=robot.model.nv)
            reset_robot(client, handles, q, v)
            pos, orn = client.getBasePositionAndOrientation(handles.body)
            lin, ang = client.getBaseVelocity(handles.body)
            qb, vb = map(np.array, pinocchio_base_state(handles, pos, orn, lin, ang))
            np.testing.assert_allclose(qb[:3], q[:3], atol=1e-12)
            rot = pin.Quaternion(qb[3:7]).matrix()
            np.testing.assert_allclose(rot, pin.Quaternion(q[3:7]).matrix(), atol=1e-12)
            np.testing.assert_allclose(vb, v[:6], atol=1e-12)
    finally:
        client.disconnect()


class _Eq19:
    """Eq. (19) written out here from the plan arrays (the controller the rollout replaced)."""

    def __init__(self, plan, kp, kd, ratio):
        self.plan, self.kp, self.kd, self.ratio = plan, kp, kd, ratio

    def setup(self, reference, robot, sim_dt, n_steps):
        return self

    def to_dict(self):
        return {"name": "eq19"}

    def torques(self, step, q, v, contacts=None):
        k, j = divmod(step, self.ratio)
        frac = j / self.ratio
        qp, vp = self.plan.q[:, 7:], self.plan.v[:, 6:]
        q_des = (1.0 - frac) * qp[k] + frac * qp[k + 1]
        v_des = (1.0 - frac) * vp[k] + frac * vp[k + 1]
        return self.plan.tau[k] + self.kp * (q_des - q[7:]) + self.kd * (v_des - v[6:])

    def step_log(self):
        return {}

    def trial_metrics(self):
        return {}

    def meta(self):
        return {}


@pytest.mark.integration
def test_pd_through_the_protocol_is_eq19_bitwise(stand):
    """The default controller of a trial (pd) gives bit for bit the trial of eq. (19) written
    out independently: same series, same metrics (debris and a push, so that it matters)."""
    from robust_centroidal.sim import run_trial, scenario_for

    sc = scenario_for("trot", "debris").with_(push_start_min=0.1, push_sigma=30.0)
    default = run_trial(stand, sc, seed=11)
    explicit = run_trial(stand, sc, seed=11, controller=Pd(kp=sc.kp, kd=sc.kd))
    written = run_trial(stand, sc, seed=11, controller=_Eq19(stand, sc.kp, sc.kd, 10))
    for other in (explicit, written):
        assert other.metrics == default.metrics
        assert other.series.keys() == default.series.keys()
        for key in default.series:
            assert np.array_equal(other.series[key], default.series[key]), key
    assert default.meta()["controller"] == {"name": "pd", "kp": sc.kp, "kd": sc.kd}


@pytest.mark.parametrize("terminal", ["stationary", "stage"])
def test_designed_gains_are_the_stochastic_planners_design(stand, terminal):
    """A nominal plan gets from the controllers exactly the gains of the calibration's
    closed-loop model (one design, :func:`policy_gains_for_plan`), and they are the planner's
    LQR written out here: its weights and terminal rule, for ``stationary`` the final stance at
    rest, not the plan's last interval (whose forces are off the weight here)."""
    from robust_centroidal.centroidal import dynamics
    from robust_centroidal.stochastic import (
        UncertaintyParams,
        final_stance_weight,
        lqr_gains,
        policy_gains_for_plan,
        stationary_terminal_weight,
    )
    from robust_centroidal.stochastic import calibration as cb

    active = stand.contact_active.copy()
    active[5:25, 0] = active[5:25, 3] = False  # a diagonal swing
    forces = stand.forces.copy()
    forces[-1] *= 1.6  # the plan stops its motion on the last interval
    section = {"lqr_r": [0.05], "lqr_terminal": terminal}
    meta = {**stand.meta, "config": {**stand.meta["config"], "uncertainty": section}}
    plan = dataclasses.replace(stand, contact_active=active, forces=forces, meta=meta)
    params = UncertaintyParams.from_dict(section)
    K = feedback_gains_for(plan)
    model = cb.closed_loop_model(plan)
    assert model.gains == "lqr"
    np.testing.assert_array_equal(K, model.K)
    np.testing.assert_array_equal(K, policy_gains_for_plan(plan, params))

    N, n_f = plan.forces.shape[:2]
    A, B, _ = dynamics.jacobians(
        plan.X[:-1], forces.reshape(N, -1), plan.contact_positions, plan.mass, plan.dt
    )
    Q, R = params.lqr_weights(n_f)
    Qf = None
    if terminal == "stationary":
        Qf = final_stance_weight(
            plan.X[-1, :3], plan.contact_positions[-1], active[-1], plan.mass, plan.gravity,
            plan.dt, Q, R,
        )  # fmt: skip
        last = lqr_gains(A, B, active, Q, R, stationary_terminal_weight(A, B, active, Q, R))
        assert np.abs(K[-1] - last[-1]).max() > 1e-3 * np.abs(K[-1]).max()
    np.testing.assert_allclose(K, lqr_gains(A, B, active, Q, R, Qf), rtol=1e-12, atol=1e-12)
