"""Stochastic SCP: the chance constraints hold when the planner's own noise model is sampled.

The verification samples w_k ~ N(0, Sigma_w) and theta_k ~ N(0, Sigma_theta) i.i.d. per knot and
rolls them through the NONLINEAR centroidal dynamics (written out here, independently of the
package) under the plan's policy u = v + K (x - s). Every active (knot, foot) must violate its
friction pyramid no more often than the allowed risk, up to a binomial margin.
"""

import dataclasses

import numpy as np
import pytest

from robust_centroidal.centroidal.problem import friction_rows
from robust_centroidal.centroidal.scp import ScpStatus
from robust_centroidal.centroidal.transcription import QpLayout
from robust_centroidal.config.planner import load_config
from robust_centroidal.pipeline import plan_motion
from robust_centroidal.plans.file_format import load_plan, save_plan
from robust_centroidal.stochastic import UncertaintyParams, lqr_gains

N_SAMPLES = 4000


def _with_uncertainty(config, **changes):
    unc = dict(config.sections["uncertainty"])
    unc.update(changes)
    return dataclasses.replace(config, sections={**config.sections, "uncertainty": unc})


@pytest.fixture(scope="module", params=["solo12_trot", "solo12_bound"])
def plans(request):
    config = load_config(request.param)
    stochastic = plan_motion(config, mode="stochastic")
    nominal = plan_motion(config, mode="nominal")
    return config, stochastic, nominal


def _closed_loop_forces(plan, K, sigma_w, sigma_theta, rng):
    """Sampled forces [S, N, n_f, 3] of the nonlinear closed loop u = v + K (x - s)."""
    N, n_f = plan.forces.shape[:2]
    m, dt, g = plan.mass, plan.dt, plan.gravity
    s, v, P = plan.X, plan.forces.reshape(N, -1), plan.contact_positions
    Lw = np.linalg.cholesky(sigma_w + 1e-300 * np.eye(9))
    Lt = np.linalg.cholesky(np.broadcast_to(sigma_theta, (n_f, 3, 3)))
    x = np.repeat(s[:1], N_SAMPLES, axis=0)
    out = np.empty((N_SAMPLES, N, n_f, 3))
    for k in range(N):
        u = v[k] + (x - s[k]) @ K[k].T
        f = u.reshape(N_SAMPLES, n_f, 3)
        out[:, k] = f
        theta = np.einsum("iab,sib->sia", Lt, rng.standard_normal((N_SAMPLES, n_f, 3)))
        p = P[k] + theta
        c, l, kap = x[:, :3], x[:, 3:6], x[:, 6:]
        w = rng.standard_normal((N_SAMPLES, 9)) @ Lw.T
        x = (
            np.concatenate(
                [
                    c + l / m * dt,
                    l + (m * g + f.sum(1)) * dt,
                    kap + np.cross(p - c[:, None, :], f).sum(1) * dt,
                ],
                axis=1,
            )
            + w
        )
    return out


def _violation_rates(forces, active, mu):
    fx, fy, fz = forces[..., 0], forces[..., 1], forces[..., 2]
    bad = (np.abs(fx) > mu * fz) | (np.abs(fy) > mu * fz) | (fz < 0)
    return np.where(active, bad.mean(axis=0), 0.0)


def test_stochastic_plans_converge_and_certify(plans):
    config, stochastic, _ = plans
    assert stochastic.scp.status is ScpStatus.CONVERGED
    plan = stochastic.plan
    assert np.abs(stochastic.ocp.defects(stochastic.scp.trajectory)).max() <= 1e-8
    eta = plan.stochastic["friction_backoffs"]
    f, act, mu = plan.forces, plan.contact_active, plan.mu
    # tightened pyramid (12b) on the mean forces
    tol = 1e-7
    fx, fy, fz = f[..., 0][act], f[..., 1][act], f[..., 2][act]
    e = eta[act]
    assert np.all(fx + e[:, 0] <= mu * fz + tol)
    assert np.all(-fx + e[:, 1] <= mu * fz + tol)
    assert np.all(fy + e[:, 2] <= mu * fz + tol)
    assert np.all(-fy + e[:, 3] <= mu * fz + tol)
    assert np.all(fz >= e[:, 4] - tol)
    # a swing foot cannot push: its rows of K are exactly zero
    K = plan.stochastic["feedback_gains"].reshape(plan.n_knots, 4, 3, 9)
    assert np.all(K[~act] == 0.0)
    assert eta.max() > 0.5  # the back-offs are not negligible


def test_empirical_violation_rate_below_risk(plans):
    """Monte Carlo of the planner's own noise model: per-foot violation rate <= risk."""
    config, stochastic, nominal = plans
    params = config.uncertainty
    plan = stochastic.plan
    sig_w, sig_t = params.sigma_w, params.sigma_theta
    rng = np.random.default_rng(7)
    rates = _violation_rates(
        _closed_loop_forces(plan, plan.stochastic["feedback_gains"], sig_w, sig_t, rng),
        plan.contact_active,
        plan.mu,
    )
    risk = params.friction_risk
    # one-sided binomial margin: 4 standard errors at the allowed risk
    margin = 4.0 * np.sqrt(risk * (1 - risk) / N_SAMPLES)
    assert rates.max() <= risk + margin
    print(f"{config.name}: worst per-foot violation rate {rates.max():.4f} (risk {risk})")
    # the nominal plan, under the same feedback design and the same samples, violates more
    nom = nominal.plan
    A, B = _jacobians(nom)
    Q, R = params.lqr_weights(4)
    K_nom = lqr_gains(A, B, nom.contact_active, Q, R)
    rng = np.random.default_rng(7)
    rates_nom = _violation_rates(
        _closed_loop_forces(nom, K_nom, sig_w, sig_t, rng), nom.contact_active, nom.mu
    )
    print(f"{config.name}: nominal plan, worst rate {rates_nom.max():.4f}")
    assert rates_nom.max() > rates.max()
    if config.gait.type == "bound":  # the nominal bound saturates its pyramids (Fig. 4)
        assert rates_nom.max() > risk + margin


def _jacobians(plan):
    from robust_centroidal.centroidal import dynamics

    N = plan.n_knots
    A, B, _ = dynamics.jacobians(
        plan.X[:-1], plan.forces.reshape(N, -1), plan.contact_positions, plan.mass, plan.dt
    )
    return A, B


def test_frozen_and_exact_reach_the_same_feasible_set(trot_config):
    frozen = plan_motion(_with_uncertainty(trot_config, backoff_gradient="frozen"), "stochastic")
    exact = plan_motion(_with_uncertainty(trot_config, backoff_gradient="exact"), "stochastic")
    assert frozen.scp.converged and exact.scp.converged
    # the exact linearization reaches a KKT point of Problem 3: never a higher cost
    assert exact.scp.history[-1].cost <= frozen.scp.history[-1].cost * (1 + 1e-9)


def test_paper_literal_covariances_are_reported_infeasible(trot_config):
    """The paper's Sigma_w and Sigma_theta taken per Euler step cannot be satisfied."""
    config = _with_uncertainty(
        trot_config,
        sigma_w=[0.85, 0.4, 0.01, 0.75, 0.4, 0.01, 0.85, 0.4, 0.01],
        sigma_theta=[0.4, 0.4, 0.4],
        backoff_gradient="frozen",
    )
    result = plan_motion(config, "stochastic").scp
    assert result.status in (ScpStatus.INFEASIBLE, ScpStatus.QP_FAILED)
    assert not result.converged


def test_stochastic_plan_file(tmp_path, trot_config):
    out = plan_motion(_with_uncertainty(trot_config, backoff_gradient="frozen"), "stochastic")
    path = save_plan(out.plan, tmp_path / "s.npz")
    data = np.load(path)
    N = out.plan.n_knots
    shapes = {
        "feedback_gains": (N, 12, 9),
        "state_covariance": (N + 1, 9, 9),
        "sigma_w": (9, 9),
        "sigma_theta": (4, 3, 3),
        "friction_backoffs": (N, 4, 5),
        "risk_per_foot": (4,),
    }
    for key, shape in shapes.items():
        assert data[key].shape == shape, key
    S = data["state_covariance"]
    np.testing.assert_allclose(S, np.swapaxes(S, 1, 2))
    assert np.all(np.linalg.eigvalsh(S[1:]) > -1e-12)
    assert load_plan(path).stochastic.keys() >= shapes.keys()
    # the plan stores the solver's typed outputs field by field, in their order
    solution = out.scp.stochastic
    assert list(out.plan.stochastic) == [f.name for f in dataclasses.fields(solution)]
    for key, value in out.plan.stochastic.items():
        assert np.array_equal(value, getattr(solution, key)), key
    with pytest.raises(dataclasses.FrozenInstanceError):
        solution.feedback_gains = None


@pytest.mark.parametrize(
    "changes,match",
    [
        ({"friction_risk": 0.7}, "friction_risk"),
        ({"sigma_w": [[1.0, 2.0], [3.0, 4.0]]}, "sigma_w"),
        ({"sigma_theta": [[1.0, 0, 0], [0, -1.0, 0], [0, 0, 1.0]]}, "sigma_theta"),
        ({"backoff_gradient": "approx"}, "backoff_gradient"),
        ({"colour": 1}, "colour"),
    ],
)
def test_bad_uncertainty_values(trot_config, changes, match):
    from robust_centroidal.errors import ConfigError

    with pytest.raises(ConfigError, match=match):
        plan_motion(_with_uncertainty(trot_config, **changes), "stochastic")


def test_stationary_terminal_gains_hold_to_the_end_and_certify(trot_config):
    """lqr_terminal: stationary keeps the feedback at full strength on the last knots (with the
    stage weight it fades there), and the plan still meets its risk under its own noise model."""
    config = _with_uncertainty(trot_config, lqr_terminal="stationary")
    out = plan_motion(config, mode="stochastic")
    assert out.scp.status is ScpStatus.CONVERGED
    plan = out.plan
    norms = np.linalg.norm(plan.stochastic["feedback_gains"], axis=(1, 2))
    assert norms[-1] >= 0.8 * np.median(norms)
    stage = plan_motion(_with_uncertainty(trot_config, lqr_terminal="stage"), "stochastic").plan
    stage_norms = np.linalg.norm(stage.stochastic["feedback_gains"], axis=(1, 2))
    assert stage_norms[-1] < 0.5 * np.median(stage_norms)
    params = config.uncertainty
    rates = _violation_rates(
        _closed_loop_forces(
            plan,
            plan.stochastic["feedback_gains"],
            params.sigma_w,
            params.sigma_theta,
            np.random.default_rng(8),
        ),
        plan.contact_active,
        plan.mu,
    )
    risk = params.friction_risk
    assert rates.max() <= risk + 4.0 * np.sqrt(risk * (1 - risk) / N_SAMPLES)


def test_stationary_terminal_without_final_contact_is_a_config_error(trot_config):
    from robust_centroidal.centroidal import dynamics
    from robust_centroidal.centroidal.problem import build_ocp, simple_guess
    from robust_centroidal.contact.gaits import make_contact_plan
    from robust_centroidal.errors import ConfigError
    from robust_centroidal.robot.model import load_robot
    from robust_centroidal.stochastic import StochasticLinearizer

    robot = load_robot(trot_config.robot)
    ocp = build_ocp(
        trot_config, robot, make_contact_plan(trot_config.gait, robot.feet0, robot.feet)
    )
    traj = simple_guess(ocp)
    A, B, _ = dynamics.jacobians(traj.X[:-1], traj.U, ocp.positions, ocp.mass, ocp.dt)
    lin = StochasticLinearizer(ocp, UncertaintyParams(lqr_terminal="stationary"), exact=False)
    flight = ocp.active.copy()
    flight[-1] = False
    with pytest.raises(ConfigError, match="uncertainty.lqr_terminal: stationary cannot be used"):
        lin._gains(A, B, flight)


@pytest.mark.parametrize(
    ("name", "terminal"), [("solo12_trot", "stationary"), ("solo12_bound", "stage")]
)
def test_stored_gains_are_the_policy_design_on_the_plans_trajectory(name, terminal):
    """The gains a stochastic plan stores are :func:`policy_gains_for_plan` on its trajectory,
    the one design of the planner, the calibration and the controllers. The solver holds its
    gains after ``gain_updates`` accepted iterates, so a converged plan's gains are those of an
    earlier iterate (5e-5 relative off on the trot); here the solve stops after the warm-up
    with the gains never held, so its last linearization designed them on the plan's
    trajectory."""
    from robust_centroidal.stochastic import policy_gains_for_plan
    from robust_centroidal.stochastic.solver import WARMUP_MAX_ITERATIONS

    config = _with_uncertainty(load_config(name), lqr_terminal=terminal, gain_updates=1000)
    scp = dataclasses.replace(config.scp, max_iterations=WARMUP_MAX_ITERATIONS)
    out = plan_motion(dataclasses.replace(config, scp=scp), "stochastic")
    assert "warm-up" in out.scp.message  # no phase with held gains ran
    assert any(record.accepted for record in out.scp.history)  # not the guess's gains
    plan = out.plan
    params = UncertaintyParams.from_dict(plan.meta["config"]["uncertainty"])
    assert params.lqr_terminal == terminal
    expected = policy_gains_for_plan(plan, params)
    K = plan.stochastic["feedback_gains"]
    assert K.shape == expected.shape
    assert np.abs(K - expected).max() <= 1e-9 * np.abs(expected).max()


def _short(config, n_steps, **uncertainty):
    """The config with fewer gait cycles and changed uncertainty settings."""
    gait = dataclasses.replace(config.gait, n_steps=n_steps)
    return _with_uncertainty(dataclasses.replace(config, gait=gait), **uncertainty)


def _strongly_active(result, layout_rows, rel=1e-3):
    """Friction rows [n_act, 5] whose multiplier in the last QP exceeds rel * the largest."""
    z = result.duals[layout_rows]
    return z > rel * z.max()


@pytest.mark.parametrize(
    "name, n_steps, uncertainty",
    [
        ("solo12_trot", 4, {}),
        pytest.param("solo12_bound", 2, {}, marks=pytest.mark.slow),
        # the stage terminal weight here; the shipped (stationary) pace: test_solver_followups
        pytest.param("solo12_pace", 2, {"lqr_terminal": "stage"}, marks=pytest.mark.slow),
        # the floor's friction uncertainty: back-offs that depend on the forces directly
        ("solo12_trot", 4, {"mu_sigma": 0.05}),
        pytest.param("solo12_bound", 2, {"mu_sigma": 0.05}, marks=pytest.mark.slow),
        # the optimized risk allocation: the designated faces' back-offs (12b')
        pytest.param("solo12_bound", 2, {"risk_allocation": "optimized"}, marks=pytest.mark.slow),
    ],
)
def test_adjoint_and_lifted_exact_gradients_reach_the_same_kkt_point(name, n_steps, uncertainty):
    """The adjoint form (frozen QP, back-off gradient in the cost) and the lifted reference
    (covariance perturbation as QP variables, PIQP) converge to the same solution: the same
    cost to 1e-6 relative, the same forces, the same strongly active friction rows, and the
    adjoint run's multipliers have settled (its stationarity gap is below cost_tol)."""
    base = _short(load_config(name), n_steps, **uncertainty)
    out = {
        method: plan_motion(_with_uncertainty(base, exact_method=method), "stochastic")
        for method in ("adjoint", "lifted")
    }
    adj, lif = out["adjoint"].scp, out["lifted"].scp
    assert adj.converged and lif.converged, (adj.message, lif.message)
    assert "adjoint" in adj.message and "lifted" in lif.message
    c_adj, c_lif = out["adjoint"].ocp.cost(adj.trajectory), out["lifted"].ocp.cost(lif.trajectory)
    assert abs(c_adj - c_lif) <= 1e-6 * abs(c_lif)
    # two runs stopped by cost_tol = 1e-6 (relative) differ to first order along the cost's
    # flat directions: forces to 1e-3 N, states to 1e-4 (m, kg m/s, kg m^2/s)
    np.testing.assert_allclose(adj.trajectory.U, lif.trajectory.U, atol=1e-3)
    np.testing.assert_allclose(adj.trajectory.X, lif.trajectory.X, atol=1e-4)
    rows = QpLayout(out["adjoint"].ocp).row_fric  # the same rows in both layouts
    active = _strongly_active(adj, rows)
    assert active.sum() > 0
    np.testing.assert_array_equal(active, _strongly_active(lif, rows))
    # both plans are on these faces of their tightened pyramids
    for o in out.values():
        plan, eta = o.plan, o.plan.stochastic["friction_backoffs"]
        k, i = np.nonzero(plan.contact_active)
        g = np.einsum(
            "nfb,nb->nf", friction_rows(plan.mu, o.ocp.orientations[k, i]), plan.forces[k, i]
        )
        assert np.all(np.abs(g + eta[k, i])[active] <= 1e-6)
    assert adj.history[-1].correction_gap <= base.scp.cost_tol


def test_an_adjoint_phase_out_of_iterations_is_finished_by_the_lifted_form():
    """The adjoint form converges only linearly where the back-offs' covariance dependence is
    large (Go2's whole-body trot with ``mu_sigma``: every step's ratio 0.40, 66 iterations);
    one that runs out of iterations is continued by the lifted form from its last iterate, and
    reaches the KKT point of the full adjoint solve. Here the bound's adjoint phase is cut at 5
    iterations (it needs 17)."""
    config = load_config("solo12_bound")
    full = plan_motion(config, "stochastic").scp
    assert full.converged and "lifted" not in full.message  # enough iterations: unchanged
    cut = dataclasses.replace(config, scp=dataclasses.replace(config.scp, max_iterations=8))
    out = plan_motion(cut, "stochastic").scp
    assert out.status is ScpStatus.CONVERGED, out.message
    assert "3 warm-up + 5 exact (adjoint) back-off + " in out.message
    assert "exact (lifted) back-off iterations" in out.message
    assert out.iterations == len(out.history) > 8
    assert abs(out.history[-1].cost - full.history[-1].cost) <= 1e-6 * abs(full.history[-1].cost)
    np.testing.assert_allclose(
        out.trajectory.forces,
        full.trajectory.forces,
        atol=1e-4 * np.abs(full.trajectory.forces).max(),
    )
