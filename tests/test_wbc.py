"""The whole-body QP controller ``wbc``: certificates of its QP, and closed-loop PyBullet trials."""

from __future__ import annotations

import numpy as np
import pytest

from robust_centroidal.centroidal.problem import friction_faces
from robust_centroidal.control import FeedbackReference, Wbc, WbcSettings, make_controller
from robust_centroidal.control.wbc import QP_FAILED, QP_SOLVED
from robust_centroidal.robot.model import load_robot
from robust_centroidal.sim import run_trial, scenario_for
from robust_centroidal.sim.synthetic import standing_plan

pytestmark = pytest.mark.integration

#: The unactuated rows and the stance-foot accelerations hold to this (the QP's eps_abs 1e-9).
RESIDUAL_TOL = 1e-8
#: A paper-scenario push (flat trot, sigma = 15 N) that makes pd fall and that wbc survives,
#: found by running seeds 0-99 through both (pd fell in 18, wbc in 4, all of them pd falls too).
PD_FALL_SEED = 24


@pytest.fixture(scope="module")
def robot():
    return load_robot("solo12")


@pytest.fixture(scope="module")
def trot_plan(nominal_wb_trot):
    """The nominal whole-body trot (no feedback gains: the controller designs TV-LQR ones)."""
    return nominal_wb_trot


def _independent_terms(robot, q, v, feet):
    """M, h, foot Jacobians [n_f, 3, nv] and dJ v [n_f, 3] by other Pinocchio routes."""
    import pinocchio as pin

    model, data = robot.model, robot.model.createData()
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    h = pin.nonLinearEffects(model, data, q, v)
    ids = [model.getFrameId(f) for f in feet]
    J = np.array(
        [pin.computeFrameJacobian(model, data, q, i, pin.LOCAL_WORLD_ALIGNED)[:3] for i in ids]
    )
    pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
    drift = np.array(
        [
            pin.getFrameClassicalAcceleration(model, data, i, pin.LOCAL_WORLD_ALIGNED).linear
            for i in ids
        ]
    )
    return M, h, J, drift


def _perturbed_states(plan, steps, rng, robot_name="solo12"):
    """Plan states at the control steps, perturbed (joints, base twist, joint velocities)."""
    import pinocchio as pin

    model = load_robot(robot_name).model
    for s in steps:
        k = s // 10
        dq = np.concatenate([rng.normal(0, 0.01, 6), rng.normal(0, 0.05, model.nv - 6)])
        q = pin.integrate(model, plan.q[k], dq)
        v = plan.v[k] + rng.normal(0, 0.1, model.nv)
        yield s, q, v


def _assert_kkt(qp) -> None:
    """KKT conditions of the QP ``min 1/2 x'Hx + g'x, A x = b, l <= C x <= u`` at its solution
    ``x`` with multipliers ``y``, ``z``: stationarity, primal feasibility, dual signs and
    complementarity."""
    stat = qp.H @ qp.x + qp.g + qp.A.T @ qp.y + qp.C.T @ qp.z
    assert np.abs(stat).max() < 1e-6 * max(1.0, np.abs(qp.g).max())
    assert np.abs(qp.A @ qp.x - qp.b).max() < RESIDUAL_TOL
    cx = qp.C @ qp.x
    assert np.all(cx <= qp.u + 1e-9) and np.all(cx >= qp.l - 1e-9)
    upper, lower = np.maximum(qp.z, 0.0), np.maximum(-qp.z, 0.0)
    assert np.abs(upper * (qp.u - cx)).max() < 1e-6
    finite = np.isfinite(qp.l) & (qp.l > -1e19)
    assert np.all(lower[~finite] < 1e-9)
    assert np.abs(lower[finite] * (cx - qp.l)[finite]).max(initial=0.0) < 1e-6


@pytest.mark.slow
def test_qp_solution_is_a_certified_optimum(robot, trot_plan):
    """At perturbed states of all contact patterns: the unactuated rows of the dynamics and the
    stance-foot accelerations hold to 1e-8 (model terms recomputed independently), the forces lie
    in the plan's pyramid, the torques satisfy the actuated rows, and (x, y, z) is a KKT point."""
    N = trot_plan.n_knots
    ref = FeedbackReference.from_plan(trot_plan)
    # perturbed feet are off the ground: let every planned stance foot be in the stance set
    ctrl = Wbc(WbcSettings(contact_height=1.0)).setup(ref, robot, 1e-3, N * 10)
    rng = np.random.default_rng(0)
    patterns = set()
    faces = friction_faces(trot_plan.mu)
    for s, q, v in _perturbed_states(trot_plan, range(0, N * 10, 97), rng):
        ctrl.torques(s, q, v)
        qp = ctrl.last_qp()
        assert qp.status == QP_SOLVED
        st = list(qp.stance)
        patterns.add(tuple(st))
        nv = robot.model.nv
        a, f = qp.x[:nv], qp.x[nv:].reshape(-1, 3)
        M, h, J, drift = _independent_terms(robot, q, v, trot_plan.feet)
        Jc = J[st].reshape(-1, nv)
        gen = M @ a + h - Jc.T @ f.ravel()  # = S' tau
        assert np.abs(gen[:6]).max() < RESIDUAL_TOL
        np.testing.assert_allclose(gen[6:], qp.tau_qp, atol=RESIDUAL_TOL)
        acc = J[st] @ a + drift[st]  # [n_c, 3]
        damping = ctrl.settings.contact_damping * (J[st] @ v)
        assert np.abs(acc + damping).max() < RESIDUAL_TOL
        lhs = f @ faces.T  # [n_c, 5]
        assert lhs[:, :4].max() <= 1e-9 and f[:, 2].min() >= ctrl.settings.min_normal_force - 1e-9
        _assert_kkt(qp)
    assert len(patterns) >= 3  # four feet and both diagonals


@pytest.mark.slow
def test_torque_limits_hold_in_the_qp(robot, trot_plan):
    N = trot_plan.n_knots
    ref = FeedbackReference.from_plan(trot_plan)
    limit = 1.0
    common = {"joint_impedance": 0.0, "contact_height": 1.0}
    ctrl = Wbc(WbcSettings(torque_limit=limit, **common)).setup(ref, robot, 1e-3, N * 10)
    free = Wbc(WbcSettings(**common)).setup(ref, robot, 1e-3, N * 10)
    rng = np.random.default_rng(1)
    saturated = 0
    for s, q, v in _perturbed_states(trot_plan, range(0, N * 10, 211), rng):
        tau = ctrl.torques(s, q, v)
        assert ctrl.last_qp().status == QP_SOLVED
        assert np.abs(tau).max() <= limit + 1e-8
        saturated += np.abs(free.torques(s, q, v)).max() > limit
    assert saturated > 0  # the bound was active somewhere


@pytest.mark.slow
def test_a_failed_step_keeps_the_previous_torques(robot, trot_plan):
    ref = FeedbackReference.from_plan(trot_plan)
    ctrl = Wbc().setup(ref, robot, 1e-3, 20)
    q, v = trot_plan.q[0], trot_plan.v[0]
    tau0 = ctrl.torques(0, q, v).copy()
    tau1 = ctrl.torques(1, np.full_like(q, np.nan), v)
    np.testing.assert_array_equal(tau1, tau0)
    log = ctrl.step_log()
    assert log["qp_status"].tolist() == [QP_SOLVED, QP_FAILED]
    assert ctrl.trial_metrics()["qp_failures"] == 1


@pytest.mark.slow
def test_standing_still_keeps_feet_and_base_within_a_millimetre(robot):
    """2 s standing under wbc, no push: base within 1 mm of its start, feet still."""
    plan = standing_plan(robot, n_intervals=200)
    sc = scenario_for("trot", "flat").with_(push_sigma=0.0)
    res = run_trial(plan, sc, seed=0, controller=make_controller("wbc", kp=sc.kp, kd=sc.kd))
    assert not res.fell and res.metrics["n_steps"] == 2000
    base = res.series["base_position"]
    assert np.abs(base - base[0]).max() < 1e-3
    feet = res.series["feet_positions"]
    assert np.abs(feet - feet[0]).max() < 1e-3
    assert res.metrics["slippage"] < 1e-3
    assert res.metrics["qp_failures"] == 0 and res.metrics["demand_violation_rate"] == 0.0
    assert res.meta()["controller"]["name"] == "wbc"
    assert res.meta()["controller"]["feedback_gains"] == "lqr"


def _com_rms(res) -> float:
    err = res.series["centroidal"][:, :3] - res.series["plan_centroidal"][:, :3]
    return float(np.sqrt((err**2).sum(axis=1).mean()))


@pytest.mark.slow
def test_trot_tracks_the_planned_com_better_than_pd(trot_plan):
    sc = scenario_for("trot", "flat").with_(push_sigma=0.0)
    pd = run_trial(trot_plan, sc, seed=0)
    wbc = run_trial(trot_plan, sc, seed=0, controller=make_controller("wbc", kp=sc.kp, kd=sc.kd))
    assert not pd.fell and not wbc.fell
    assert _com_rms(wbc) < _com_rms(pd)
    log = wbc.series
    assert log["demanded_forces"].shape == log["commanded_forces"].shape == (1650, 4, 3)
    assert np.all(log["commanded_forces"][~log["contact"]] == 0.0)
    # the QP's forces stay in the plan's pyramid, the policy's demands may not
    lhs = log["commanded_forces"][log["contact"]] @ friction_faces(trot_plan.mu).T
    assert lhs.max() <= 1e-8
    assert wbc.metrics["qp_failures"] == 0


@pytest.mark.slow
def test_a_push_that_fells_pd_is_survived_by_wbc(trot_plan):
    sc = scenario_for("trot", "flat")
    pd = run_trial(trot_plan, sc, seed=PD_FALL_SEED)
    wbc = run_trial(
        trot_plan, sc, seed=PD_FALL_SEED, controller=make_controller("wbc", kp=sc.kp, kd=sc.kd)
    )
    assert pd.push == wbc.push and np.hypot(*pd.push.force[:2]) > 15.0
    assert pd.fell
    assert not wbc.fell
    assert 0.0 < wbc.metrics["demand_violation_rate"] < 1.0


def test_a_sensed_foot_above_its_planned_contact_point_joins_the_stance_set(robot):
    """Feet 3 cm above their planned contact points (a box under each): with the contact
    sensors reporting contact they are stance feet of the QP; without sensors (or with
    ``contact_sensing`` off) they keep their swing task until they are within 5 mm."""
    plan = standing_plan(robot, n_intervals=20)
    ref = FeedbackReference.from_plan(plan)
    q, v = plan.q[0].copy(), plan.v[0]
    q[2] += 0.03
    touching = np.ones(4, dtype=bool)
    sensed = Wbc().setup(ref, robot, 1e-3, 3)
    sensed.torques(0, q, v, None)
    sensed.torques(1, q, v, touching)
    sensed.torques(2, q, v, ~touching)  # a latched foot stays in stance until its swing
    assert sensed.step_log()["contact"].tolist() == [[False] * 4, [True] * 4, [True] * 4]
    snap = sensed.last_qp()
    assert snap.stance == (0, 1, 2, 3) and snap.status == QP_SOLVED
    blind = Wbc(WbcSettings(contact_sensing=False)).setup(ref, robot, 1e-3, 2)
    blind.torques(0, q, v, touching)
    blind.torques(1, plan.q[0], v, touching)  # back on the planned contact points
    assert blind.step_log()["contact"].tolist() == [[False] * 4, [True] * 4]


@pytest.mark.slow
def test_bound_on_debris_without_a_push_needs_the_contact_sensors(whole_body):
    """The paper's debris field (seed 2), no push: a bound whose feet land early on the boxes
    falls when the stance feet join the QP only at the planned contact height, and completes
    when the contact sensors latch them (the defect behind wbc's debris falls)."""
    outcome = whole_body("solo12_bound", "nominal")
    assert outcome.converged
    sc = scenario_for("bound", "debris").with_(push_sigma=0.0)
    trials = {
        sensing: run_trial(
            outcome.plan,
            sc,
            seed=2,
            controller=make_controller("wbc", {"contact_sensing": sensing}, kp=sc.kp, kd=sc.kd),
        )
        for sensing in (False, True)
    }
    assert trials[False].fell
    assert not trials[True].fell
    assert trials[True].metrics["qp_failures"] == 0


@pytest.mark.slow
def test_same_seed_same_trial(trot_plan):
    sc = scenario_for("trot", "debris")
    spec = make_controller("wbc", kp=sc.kp, kd=sc.kd)
    a = run_trial(trot_plan, sc, seed=5, controller=spec)
    b = run_trial(trot_plan, sc, seed=5, controller=spec)
    assert a.metrics == b.metrics
    for key in a.series:
        assert np.array_equal(a.series[key], b.series[key]), key


@pytest.fixture(scope="module")
def solo8_trot_plan():
    """The stochastic whole-body Solo8 trot (two-joint, sagittal legs)."""
    from robust_centroidal.config.planner import load_config
    from robust_centroidal.pipeline import plan_motion

    outcome = plan_motion(load_config("solo8_trot"), "stochastic", whole_body=True)
    assert outcome.converged
    return outcome.plan


@pytest.mark.slow
def test_two_joint_legs_four_stance_feet_keep_the_least_squares_contact_rows(solo8_trot_plan):
    """Solo8 with four stance feet: the stacked stance Jacobian [12, 14] is rank-deficient (the
    lateral rows of sagittal legs), so the QP keeps a row basis of it. At perturbed states (whose
    drifts are not in its range) the QP is solved, the unactuated rows hold, the stance-foot
    acceleration error is the least-squares residual (no component in the range of J_C, by an
    independent pseudo-inverse), the forces lie in the pyramid and (x, y, z) is a KKT point."""
    plan = solo8_trot_plan
    robot8 = load_robot("solo8")
    nv = robot8.model.nv
    ref = FeedbackReference.from_plan(plan)
    ctrl = Wbc(WbcSettings(contact_height=1.0)).setup(ref, robot8, 1e-3, plan.n_knots * 10)
    four = np.flatnonzero(plan.contact_active.all(axis=1))
    assert len(four) > 0
    steps = [10 * k + 3 for k in four[:: max(len(four) // 8, 1)]]
    faces = friction_faces(plan.mu)
    for s, q, v in _perturbed_states(plan, steps, np.random.default_rng(2), "solo8"):
        ctrl.torques(s, q, v)
        qp = ctrl.last_qp()
        assert qp.status == QP_SOLVED and qp.stance == (0, 1, 2, 3)
        tol = ctrl.settings.contact_rank_tol
        M, h, J, drift = _independent_terms(robot8, q, v, plan.feet)
        Jc = J.reshape(-1, nv)
        sv = np.linalg.svd(Jc, compute_uv=False)
        assert sv[-1] < 1e-12 * sv[0]  # structurally rank-deficient
        assert qp.A.shape[0] == 6 + int(np.count_nonzero(sv > tol * sv[0])) < 18
        a, f = qp.x[:nv], qp.x[nv:]
        gen = M @ a + h - Jc.T @ f
        assert np.abs(gen[:6]).max() < RESIDUAL_TOL
        np.testing.assert_allclose(gen[6:], qp.tau_qp, atol=RESIDUAL_TOL)
        err = Jc @ a + (drift + ctrl.settings.contact_damping * (J @ v)).ravel()
        in_range = Jc @ (np.linalg.pinv(Jc, rcond=tol) @ err)
        assert np.abs(in_range).max() < RESIDUAL_TOL
        lhs = f.reshape(-1, 3) @ faces.T
        assert lhs[:, :4].max() <= 1e-9
        assert f.reshape(-1, 3)[:, 2].min() >= ctrl.settings.min_normal_force - 1e-9
        _assert_kkt(qp)


@pytest.mark.slow
def test_solo8_trot_without_push_has_no_qp_failures(solo8_trot_plan):
    """The flat Solo8 trot, no push: every QP is solved and only the feet touch the ground
    (with the full stance rows the four-foot QPs were infeasible: 137 failures, a body touch)."""
    sc = scenario_for("trot", "flat", "solo8").with_(push_sigma=0.0)
    res = run_trial(
        solo8_trot_plan, sc, seed=0, controller=make_controller("wbc", kp=sc.kp, kd=sc.kd)
    )
    assert not res.fell and res.metrics["n_steps"] == 1650
    assert res.metrics["qp_failures"] == 0
    assert not res.metrics["non_foot_contact"]


def test_programming_errors_raise_instead_of_counting_as_qp_failures(robot, trot_plan):
    """Only the expected numerical failures become a failed step: an error in a tracked
    policy (here a TypeError) propagates out of ``torques``."""
    ref = FeedbackReference.from_plan(trot_plan)
    ctrl = Wbc().setup(ref, robot, 1e-3, 20)

    def broken(step):
        raise TypeError("a bug in the policy")

    ctrl.track_policy(broken)
    with pytest.raises(TypeError, match="a bug"):
        ctrl.torques(0, trot_plan.q[0], trot_plan.v[0])


def test_daqp_and_piqp_give_the_same_step(robot, trot_plan):
    """The default DAQP (warm-started) and the PIQP reference solve the same QPs at perturbed
    states to the same cost (1e-9 relative) and torques (1e-6 Nm)."""
    N = trot_plan.n_knots
    ref = FeedbackReference.from_plan(trot_plan)
    ctrls = {
        name: Wbc(WbcSettings(contact_height=1.0, qp_solver=name)).setup(ref, robot, 1e-3, N * 10)
        for name in ("daqp", "piqp")
    }
    rng = np.random.default_rng(3)
    for s, q, v in _perturbed_states(trot_plan, range(0, N * 10, 61), rng):
        tau = {name: c.torques(s, q, v) for name, c in ctrls.items()}
        snaps = {name: c.last_qp() for name, c in ctrls.items()}
        a, b = snaps["daqp"], snaps["piqp"]
        assert a.status == QP_SOLVED and b.status == QP_SOLVED
        np.testing.assert_array_equal(a.H, b.H)
        cost = {k: 0.5 * x.x @ x.H @ x.x + x.g @ x.x for k, x in snaps.items()}
        assert abs(cost["daqp"] - cost["piqp"]) <= 1e-9 * max(1.0, abs(cost["piqp"]))
        np.testing.assert_allclose(tau["daqp"], tau["piqp"], atol=1e-6)
        _assert_kkt(a)


def test_the_cost_is_the_sum_of_the_task_terms(robot, trot_plan):
    """At a random point x the QP's cost 1/2 x'Hx + g'x equals sum 1/2 w ||J x - r||^2 over
    the tasks plus the regularization, up to the constant 1/2 sum w ||r||^2 (evaluated
    independently from the task terms)."""
    ref = FeedbackReference.from_plan(trot_plan)
    ctrl = Wbc(WbcSettings(contact_height=1.0)).setup(ref, robot, 1e-3, 400)
    captured = {}
    for s in (25, 150, 375):  # four-foot, diagonal and other-diagonal stance
        ctrl.torques(s, trot_plan.q[s // 10], trot_plan.v[s // 10])
        captured[ctrl.last.stance] = ctrl.last
    assert len(captured) >= 2
    rng = np.random.default_rng(4)
    for p in captured.values():
        x = rng.normal(size=p.n)
        qp_cost = 0.5 * x @ p.H @ x + p.g @ x
        expected, const = 0.5 * ctrl.settings.regularization * x @ x, 0.0
        for term in p.last_terms:
            xi = x[term.cols]
            Jx = xi if term.J is None else term.J @ xi
            w = np.broadcast_to(term.w, term.r.shape)
            expected += 0.5 * np.sum(w * (Jx - term.r) ** 2)
            const += 0.5 * np.sum(w * term.r**2)
        assert qp_cost == pytest.approx(expected - const, rel=1e-9, abs=1e-9)


def test_the_full_row_rank_certificate_never_accepts_a_rank_deficient_jacobian():
    """``full_row_rank`` (one Cholesky factorization) says True only where the singular values
    are all above ``tol`` times the largest, and True for well-conditioned Jacobians (within a
    factor sqrt(m) of the bound it may say False: the controller then takes the SVD)."""
    from robust_centroidal.control.wbc import full_row_rank

    rng = np.random.default_rng(5)
    tol, m, n = 1e-2, 12, 18
    for _ in range(200):
        U = np.linalg.qr(rng.normal(size=(m, m)))[0]
        V = np.linalg.qr(rng.normal(size=(n, m)))[0]
        sv = np.sort(rng.uniform(0.1, 3.0, m))[::-1]
        sv[-1] = sv[0] * 10.0 ** rng.uniform(-4.0, -0.5)  # around and far from the bound
        J = (U * sv) @ V.T
        certified = full_row_rank(J, tol)
        if certified:
            assert sv[-1] > tol * sv[0]
        if sv[-1] > np.sqrt(m) * tol * sv[0] * 1.01:
            assert certified
    assert not full_row_rank(np.vstack([J[:-1], J[:1]]), tol)  # two equal rows


def test_relaxed_torque_limits_solve_the_qp_the_limits_make_infeasible(robot):
    """Standing with a 0.01 Nm torque bound and 20 N of normal force per foot the QP has no
    solution (the unactuated, contact and torque rows leave one point): by default the step fails
    (the previous torques are applied); with ``relax_torque_limits`` it is solved without the
    bound (status QP_RELAXED), and its torques are those of the QP without any torque limit."""
    from robust_centroidal.control.wbc import QP_RELAXED

    plan = standing_plan(robot, n_intervals=20)
    ref = FeedbackReference.from_plan(plan)
    q, v = plan.q[0], plan.v[0]
    down = np.ones(4, dtype=bool)
    taus = {}
    for name, settings in {
        "strict": WbcSettings(torque_limit=0.01, min_normal_force=20.0),
        "relaxed": WbcSettings(torque_limit=0.01, min_normal_force=20.0, relax_torque_limits=True),
        "unbounded": WbcSettings(torque_limit=1e6, min_normal_force=20.0),
    }.items():
        ctrl = Wbc(settings).setup(ref, robot, 1e-3, 2)
        taus[name] = ctrl.torques(0, q, v, down)
        taus[name, "status"] = int(ctrl.step_log()["qp_status"][0])
    assert taus["strict", "status"] == QP_FAILED
    assert taus["relaxed", "status"] == QP_RELAXED
    assert taus["unbounded", "status"] == QP_SOLVED
    assert np.abs(taus["relaxed"]).max() > 0.01  # the bound is not met: the motors clip
    np.testing.assert_allclose(taus["relaxed"], taus["unbounded"], atol=1e-6)
