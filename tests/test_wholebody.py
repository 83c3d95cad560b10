"""Whole-body DDP (Crocoddyl): config validation, warm start and tracking certificates.

The solves use a one-cycle trot (N = 45 knots) so the whole file stays within a few tens of
seconds of CPU; the paper's 165-knot motions are timed in ``benchmarks/wholebody.py``.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("crocoddyl")
import pinocchio as pin  # noqa: E402

from robust_centroidal.errors import ConfigError  # noqa: E402
from robust_centroidal.robot.kinematics import centroidal_states  # noqa: E402
from robust_centroidal.wholebody import (  # noqa: E402
    ProblemReferences,
    WholeBodyResult,
    WholeBodySettings,
    WholeBodyStatus,
    WholeBodyWeights,
    build_problem,
    com_progression,
    consensus_residual,
    solve_tracking,
    solve_warm_start,
    static_forces,
)


@pytest.fixture(scope="module")
def robot(solo12):
    return solo12


@pytest.fixture(scope="module")
def plan(solo12_one_step_plan):
    return solo12_one_step_plan


@pytest.fixture(scope="module")
def warm(robot, plan) -> WholeBodyResult:
    return solve_warm_start(robot, plan)


def _foot_positions(robot, q: np.ndarray) -> np.ndarray:
    """Foot frame positions [K, n_f, 3] of configurations q [K, nq]."""
    data = robot.model.createData()
    out = np.empty((q.shape[0], robot.n_feet, 3))
    for k, qk in enumerate(q):
        pin.framesForwardKinematics(robot.model, data, qk)
        out[k] = [data.oMf[fid].translation for fid in robot.foot_ids]
    return out


# ------------------------------------------------------------------------------ configuration


def test_default_weights_are_table1_trot() -> None:
    w = WholeBodyWeights()
    assert (w.swing_foot, w.com_tracking, w.centroidal_tracking, w.force_tracking) == (
        1e6,
        1e3,
        1e3,
        1e2,
    )
    assert (w.friction_cone, w.state_reg, w.control_reg, w.contact_impact) == (2e2, 1e-1, 1e0, 2e1)
    assert w.force_regularization == 0.3  # warm start only, not in Table 1
    assert WholeBodyWeights.for_gait("trot") == w


def test_bound_weights_are_table1_bound() -> None:
    w = WholeBodyWeights.for_gait("bound")
    assert (w.swing_foot, w.com_tracking, w.centroidal_tracking, w.force_tracking) == (
        1e6,
        1e1,
        1e3,
        8e1,
    )
    assert (w.friction_cone, w.state_reg, w.control_reg, w.contact_impact) == (2e0, 1e-1, 1e0, 2e1)
    assert w.force_regularization == 1.0


def test_weights_from_dict_overrides_base() -> None:
    base = WholeBodyWeights.for_gait("bound")
    w = WholeBodyWeights.from_dict({"friction_cone": 5.0}, base=base)
    assert w.friction_cone == 5.0 and w.com_tracking == 1e1


def test_negative_weight_is_rejected_with_field_and_range() -> None:
    with pytest.raises(ConfigError, match=r"wholebody\.weights\.swing_foot must be >= 0, got -1"):
        WholeBodyWeights.from_dict({"swing_foot": -1})


@pytest.mark.parametrize("value", [float("nan"), float("inf"), "lots", None, True])
def test_non_numeric_weight_is_rejected(value) -> None:
    with pytest.raises(ConfigError, match=r"wholebody\.weights\.com_tracking"):
        WholeBodyWeights.from_dict({"com_tracking": value})


def test_yaml_exponent_string_is_a_number() -> None:
    """PyYAML (YAML 1.1) reads ``1e3`` as a string; the config accepts it as 1000."""
    assert WholeBodyWeights.from_dict({"com_tracking": "1e3"}).com_tracking == 1000.0


def test_unknown_weight_key_lists_valid_ones() -> None:
    with pytest.raises(
        ConfigError, match=r"unknown key\(s\) in wholebody.weights: swing; valid keys:.*swing_foot"
    ):
        WholeBodyWeights.from_dict({"swing": 1.0})


@pytest.mark.parametrize(
    ("key", "value", "message"),
    [
        ("solver", "ipopt", r"solver must be one of \['fddp', 'csqp'\]"),
        ("max_iterations", 0, r"max_iterations must be >= 1, got 0"),
        ("max_iterations", 2.5, r"max_iterations must be an integer >= 1"),
        ("th_stop", 0.0, r"th_stop must be > 0, got 0"),
        ("mu", -0.3, r"mu must be > 0, got -0.3"),
        ("cone_facets", 5, r"cone_facets must be even, got 5"),
        ("baumgarte_kd", -1.0, r"baumgarte_kd must be >= 0"),
        ("com_profile", "cubic", r"com_profile must be one of"),
    ],
)
def test_bad_settings_are_rejected(key, value, message) -> None:
    with pytest.raises(ConfigError, match=message):
        WholeBodySettings.from_dict({key: value})


def test_unknown_settings_key_is_rejected() -> None:
    with pytest.raises(ConfigError, match=r"valid keys:.*max_iterations"):
        WholeBodySettings.from_dict({"maxiter": 10})


def test_com_progression_ends_over_the_final_footholds(robot, plan) -> None:
    com = com_progression(robot, plan, "linear")
    assert com.shape == (plan.n_knots + 1, 3)
    np.testing.assert_allclose(com[0], robot.com0)
    offset = robot.com0 - robot.feet0.mean(axis=0)
    np.testing.assert_allclose(com[-1], plan.foot_positions[-1].mean(axis=0) + offset)
    smooth = com_progression(robot, plan, "smooth")
    np.testing.assert_allclose(smooth[[0, -1]], com[[0, -1]])


def test_static_forces_carry_the_weight(robot, plan) -> None:
    F = static_forces(robot, plan)
    assert F.shape == (plan.n_knots, plan.n_feet, 3)
    np.testing.assert_allclose(F.sum(axis=1), np.tile(-robot.mass * robot.gravity, (F.shape[0], 1)))
    assert np.all(F[~plan.active] == 0.0)


def _fd_gradient(model, data, x: np.ndarray, u: np.ndarray | None, h: float = 1e-7) -> np.ndarray:
    """Forward-difference cost gradient [ndx] of an action model in the state tangent space."""
    state = model.state

    def cost(xx: np.ndarray) -> float:
        model.calc(data, xx) if u is None else model.calc(data, xx, u)
        return data.cost

    c0 = cost(x)
    return np.array([(cost(state.integrate(x, h * e)) - c0) / h for e in np.eye(state.ndx)])


def test_tracking_problem_gradients_match_finite_differences(robot, plan, warm) -> None:
    """Analytic cost gradients of a running and the terminal tracking node (momentum, force, CoM
    tracking included) against forward differences at a perturbed state. Forward differences
    with h = 1e-7 are accurate to ~1e-6 relative on these smooth costs."""
    weights = WholeBodyWeights()
    refs = ProblemReferences(
        com=warm.X[:, :3],
        momentum=warm.X[:, 3:],
        forces=warm.forces,
        force_weight=weights.force_tracking,
    )
    problem = build_problem(robot, plan, weights, WholeBodySettings(), refs)
    rng = np.random.default_rng(3)
    nq = robot.model.nq
    for k in (8, plan.n_knots):
        x = np.concatenate([warm.q[k], warm.v[k]])
        x[7:nq] += 0.02 * rng.standard_normal(robot.n_joints)
        x[nq:] += 0.2 * rng.standard_normal(robot.model.nv)
        if k < plan.n_knots:
            model, u = problem.runningModels[k], warm.tau[k] + 0.1
            data = model.createData()
            model.calc(data, x, u)
            model.calcDiff(data, x, u)
        else:
            model, u = problem.terminalModel, None
            data = model.createData()
            model.calc(data, x)
            model.calcDiff(data, x)
        analytic = np.array(data.Lx)
        numeric = _fd_gradient(model, data, x, u)
        np.testing.assert_allclose(analytic, numeric, atol=1e-5 * np.abs(numeric).max())


# ------------------------------------------------------------------------------ warm start


def test_warm_start_converges_with_shapes(robot, plan, warm) -> None:
    N, n_f = plan.n_knots, plan.n_feet
    assert warm.status is WholeBodyStatus.CONVERGED and warm.converged
    assert 0 < warm.iterations < WholeBodySettings().max_iterations
    assert warm.stop < WholeBodySettings().th_stop * N
    assert warm.q.shape == (N + 1, robot.model.nq)
    assert warm.v.shape == (N + 1, robot.model.nv)
    assert warm.tau.shape == (N, robot.n_joints)
    assert warm.X.shape == (N + 1, 9)
    assert warm.forces.shape == (N, n_f, 3)
    assert np.isfinite(warm.cost) and warm.solve_time_s > 0
    np.testing.assert_allclose(warm.q[0], robot.q0)


def test_centroidal_states_match_pinocchio(robot, warm) -> None:
    """X recomputed independently: CoM by pin.centerOfMass, momentum by the centroidal map."""
    data = robot.model.createData()
    for k in range(0, warm.q.shape[0], 4):
        q, v = warm.q[k], warm.v[k]
        hg = pin.computeCentroidalMap(robot.model, data, q) @ v  # (linear, angular)
        com = pin.centerOfMass(robot.model, data, q)
        np.testing.assert_allclose(warm.X[k, 0:3], com, atol=1e-12)
        np.testing.assert_allclose(warm.X[k, 3:6], hg[:3], atol=1e-10)
        np.testing.assert_allclose(warm.X[k, 6:9], hg[3:], atol=1e-10)
    np.testing.assert_array_equal(centroidal_states(robot.model, warm.q, warm.v, False), warm.X)
    # measured states are renormalized first: the same to rounding on these unit quaternions
    np.testing.assert_allclose(centroidal_states(robot.model, warm.q, warm.v), warm.X, atol=1e-14)


def test_swing_feet_clear_the_ground_and_stance_feet_stay(robot, plan, warm) -> None:
    feet = _foot_positions(robot, warm.q)
    height = plan.gait.step_height
    for i, k0, k1 in plan.swing_intervals():
        ground = plan.positions[k1, i, 2]
        assert feet[k0 : k1 + 1, i, 2].max() - ground > 0.5 * height
    for i in range(plan.n_feet):
        stance = plan.active[:, i]
        err = np.linalg.norm(feet[:-1][stance, i] - plan.positions[stance, i], axis=1)
        assert err.max() < 2e-3, f"foot {plan.feet[i]} slides {err.max():.4f} m"


def test_forces_are_world_frame_and_balance_momentum(robot, plan, warm) -> None:
    """Swing feet push nothing; the total impulse of gravity and contact forces equals the change
    of linear momentum (Euler discretization errors cancel over the horizon to ~1e-2 N s, against
    a weight impulse m g T of ~11 N s)."""
    assert np.all(warm.forces[~plan.active] == 0.0)
    stance = warm.forces[plan.active]
    assert stance[:, 2].min() > -1e-2  # unilateral, up to the barrier's tolerance
    impulse = (robot.mass * robot.gravity + warm.forces.sum(axis=1)).sum(axis=0) * plan.dt
    np.testing.assert_allclose(impulse, warm.X[-1, 3:6] - warm.X[0, 3:6], atol=5e-2)


def test_warm_start_moves_the_com_forward(robot, plan, warm) -> None:
    assert warm.X[-1, 0] - warm.X[0, 0] == pytest.approx(plan.gait.distance, abs=0.02)
    assert np.abs(warm.X[:, 1]).max() < 0.02


def test_iteration_limit_is_reported_honestly(robot, plan) -> None:
    result = solve_warm_start(robot, plan, settings=WholeBodySettings(max_iterations=2))
    assert result.status is WholeBodyStatus.MAX_ITERATIONS
    assert result.iterations == 2 and not result.converged


# ------------------------------------------------------------------------------ tracking


def test_tracking_a_perturbed_reference(robot, plan, warm) -> None:
    """Cold-start tracking of the warm start's own trajectory with the CoM raised 5 mm in the
    middle of the motion: CoM RMS error <= 5 mm, forces close to the reference."""
    X_ref = warm.X.copy()
    s = np.linspace(0.0, np.pi, X_ref.shape[0])
    X_ref[:, 2] += 0.005 * np.sin(s) ** 2
    result = solve_tracking(robot, plan, X_ref, warm.forces)
    assert result.status is WholeBodyStatus.CONVERGED
    residual = consensus_residual(result.X, X_ref)
    assert residual["com_rms"] <= 5e-3
    assert residual["linear_momentum_rms"] < 0.05
    stance = plan.active
    force_rms = np.sqrt(np.mean(np.sum((result.forces - warm.forces)[stance] ** 2, axis=-1)))
    assert force_rms < 0.5


def test_tracking_warm_started_from_the_warm_start(robot, plan, warm) -> None:
    result = solve_tracking(robot, plan, warm.X, warm.forces, init=warm)
    assert result.status is WholeBodyStatus.CONVERGED
    assert result.iterations <= 10
    assert consensus_residual(result.X, warm.X)["com_rms"] <= 5e-3


def test_tracking_rejects_bad_reference_shapes(robot, plan, warm) -> None:
    with pytest.raises(ConfigError, match=r"X_ref must have shape"):
        solve_tracking(robot, plan, warm.X[:-1], warm.forces)
    with pytest.raises(ConfigError, match=r"F_ref must have shape"):
        solve_tracking(robot, plan, warm.X, warm.forces[:, :2])


def test_csqp_enforces_friction_cones(robot, plan) -> None:
    """mim_solvers CSQP with hard cones: no cone violation beyond 1e-6 N."""
    settings = WholeBodySettings(solver="csqp", max_iterations=30)
    result = solve_warm_start(robot, plan, settings=settings)
    assert result.status is WholeBodyStatus.CONVERGED
    assert result.stop < settings.kkt_tolerance
    f = result.forces[plan.active]
    bound = settings.mu / np.sqrt(2.0) * f[:, 2]
    assert np.all(np.abs(f[:, :2]).max(axis=1) - bound < 1e-6)
    assert f[:, 2].min() > -1e-6


# ------------------------------------------------------------------------------ summaries


def test_consensus_residual_values() -> None:
    X = np.zeros((5, 9))
    Y = X.copy()
    Y[:, 0] = 0.003
    Y[:, 4] = 0.04
    Y[:, 8] = -0.2
    r = consensus_residual(X, Y)
    assert r == pytest.approx(
        {"com_rms": 0.003, "linear_momentum_rms": 0.04, "angular_momentum_rms": 0.2}
    )
    assert consensus_residual(X, X) == {
        "com_rms": 0.0,
        "linear_momentum_rms": 0.0,
        "angular_momentum_rms": 0.0,
    }
    with pytest.raises(ConfigError):
        consensus_residual(X, X[:, :6])


def test_centroidal_states_rejects_mismatched_rows(robot) -> None:
    q = np.tile(robot.q0, (3, 1))
    with pytest.raises(ConfigError):
        centroidal_states(robot.model, q, np.zeros((2, robot.model.nv)))


def test_knee_clearance_is_a_barrier_on_each_knees_height(robot, plan) -> None:
    """The knee frames are the feet's parent joints; the cost term of each knee is
    0.5 w max(h - z, 0)^2 with h the knee cap's radius and z its height by Pinocchio
    (independently)."""
    from robust_centroidal.robot.model import knee_cap_radius, knee_frame_ids

    model = robot.model
    knees = knee_frame_ids(robot)
    for foot, knee in zip(robot.foot_ids, knees, strict=True):
        assert model.frames[knee].parentJoint == model.frames[foot].parentJoint
        assert model.frames[knee].type == pin.FrameType.JOINT
    w = 3.0
    weights = WholeBodyWeights(knee_clearance=w)
    refs = ProblemReferences(com=com_progression(robot, plan))
    problem = build_problem(robot, plan, weights, WholeBodySettings(), refs)
    data = model.createData()
    h = knee_cap_radius(robot.name)
    assert 0.01 < h < 0.02  # Solo12's lower leg: 27 mm wide, its knee end rounded
    for drop in (0.0, 0.2):  # the standing pose (knees high), the base lowered by 0.2 m
        q = robot.q0.copy()
        q[2] -= drop
        x = np.concatenate([q, np.zeros(model.nv)])
        running = problem.runningModels[0]
        rdata = problem.runningDatas[0]
        running.calc(rdata, x, np.zeros(running.nu))
        pin.framesForwardKinematics(model, data, q)
        terms = running.differential.costs.costs.todict()
        for name, knee in zip(plan.feet, knees, strict=True):
            z = data.oMf[knee].translation[2]
            expected = 0.5 * max(h - z, 0.0) ** 2  # the term's value; the sum weighs it by w
            cost = rdata.differential.costs.costs[f"{name}_knee"].cost
            assert cost == pytest.approx(expected, rel=1e-9, abs=1e-15)
            assert terms[f"{name}_knee"].weight == w
            if drop > 0.0:
                assert expected > 0.0  # the lowered pose puts every knee below h
    # off by default: no knee term in the problem
    default = build_problem(robot, plan, WholeBodyWeights(), WholeBodySettings(), refs)
    names = list(default.runningModels[0].differential.costs.costs.todict())
    assert not any(n.endswith("_knee") for n in names)
