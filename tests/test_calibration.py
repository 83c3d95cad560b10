"""Monte Carlo calibration of the chance constraints (`check`): the sampler against independent
computations, the rates against analytic probabilities, the shipped plans, the command line."""

import dataclasses
import json
from statistics import NormalDist

import numpy as np
import pytest

from robust_centroidal.centroidal import dynamics
from robust_centroidal.centroidal.problem import Trajectory
from robust_centroidal.cli import main
from robust_centroidal.config.planner import load_config
from robust_centroidal.pipeline import plan_motion
from robust_centroidal.plans.file_format import save_plan
from robust_centroidal.plans.motion import MotionPlan
from robust_centroidal.stochastic import StochasticLinearizer, UncertaintyParams
from robust_centroidal.stochastic import calibration as cb

GRAVITY = np.array([0.0, 0.0, -9.81])


@pytest.fixture(scope="module")
def outcomes():
    """Planning outcomes of the shipped trot and bound, nominal and stochastic (a few seconds)."""
    out = {}
    for gait in ("trot", "bound"):
        config = load_config(f"solo12_{gait}")
        for mode in ("nominal", "stochastic"):
            out[gait, mode] = plan_motion(config, mode=mode)
    return out


def _scaled(model, factor_w, factor_theta):
    return dataclasses.replace(
        model, sigma_w=model.sigma_w * factor_w, sigma_theta=model.sigma_theta * factor_theta
    )


def test_zero_noise_gives_the_plan_back(outcomes):
    plan = outcomes["trot", "nominal"].plan
    model = _scaled(cb.closed_loop_model(plan), 0.0, 0.0)
    X, U = cb.sample_closed_loop(model, 3, np.random.default_rng(0))
    assert np.abs(X - plan.X).max() < 1e-8
    assert np.abs(U - plan.forces.reshape(plan.n_knots, -1)).max() < 1e-8
    residual = X[:, 1:] - dynamics.step(
        X[:, :-1], U, plan.contact_positions, plan.mass, plan.dt, plan.gravity
    )
    assert np.abs(residual).max() < 1e-9


@pytest.mark.slow
def test_noise_enters_as_the_model_says(outcomes):
    """Residuals of (5b) with the nominal footholds: w_k (sigma_w) plus the lever-arm torque of
    the contact noise, dt (theta_i - p_i) x f_i, on angular momentum only."""
    plan = outcomes["trot", "stochastic"].plan
    model = cb.closed_loop_model(plan)
    S, k = 4000, 60  # knot 60: two feet in contact
    rng = np.random.default_rng(1)
    # additive noise only
    X, U = cb.sample_closed_loop(_scaled(model, 1.0, 0.0), S, rng)
    policy = np.einsum("kuj,skj->sku", model.K, X[:, :-1] - plan.X[:-1])
    assert np.allclose(U, plan.forces.reshape(plan.n_knots, -1) + policy, atol=1e-9)
    r = X[:, k + 1] - dynamics.step(
        X[:, k], U[:, k], plan.contact_positions[k], plan.mass, plan.dt, plan.gravity
    )
    sd = np.sqrt(np.diag(model.sigma_w))
    assert np.all(np.abs(r.mean(axis=0)) < 4 * sd / np.sqrt(S))
    rel = np.diag(np.cov(r.T)) / sd**2
    assert np.all(np.abs(rel - 1) < 4 * np.sqrt(2 / S))
    # contact noise only: linear momentum and CoM residuals vanish
    X, U = cb.sample_closed_loop(_scaled(model, 0.0, 1.0), S, rng)
    r = X[:, k + 1] - dynamics.step(
        X[:, k], U[:, k], plan.contact_positions[k], plan.mass, plan.dt, plan.gravity
    )
    assert np.abs(r[:, :6]).max() < 1e-12
    F = dynamics.skew(U[:, k].reshape(S, -1, 3)) * plan.dt  # [S, n_f, 3, 3]
    expected = np.einsum("siab,ibc,sidc->ad", F, model.sigma_theta, F) / S  # E[Cov(r | f)]
    got = np.cov(r[:, 6:].T)
    assert np.linalg.norm(got - expected) / np.linalg.norm(expected) < 0.1


def test_sample_covariance_matches_linear_propagation_for_small_noise(outcomes):
    plan = outcomes["bound", "nominal"].plan
    model = _scaled(cb.closed_loop_model(plan), 1e-4, 1e-4)
    S = 2000
    X, _ = cb.sample_closed_loop(model, S, np.random.default_rng(2))
    Sigma = cb.linearized_covariance(model)
    for k in range(1, plan.n_knots + 1):
        Shat = np.cov(X[:, k].T)
        floor = np.sqrt((np.linalg.norm(Sigma[k]) ** 2 + np.trace(Sigma[k]) ** 2) / S)
        assert np.linalg.norm(Shat - Sigma[k]) < 4 * floor, k
    # calibrate accumulates the same covariance (one chunk: the same random numbers)
    cal = cb.calibrate(model, min(S, cb.CHUNK), seed=2)
    X1, _ = cb.sample_closed_loop(model, cal.n_samples, np.random.default_rng(2))
    for k in (1, 50, plan.n_knots):
        assert np.allclose(cal.cov_sample[k], np.cov(X1[:, k].T), rtol=1e-9, atol=1e-300)
    assert np.all(np.nan_to_num(cal.cov_error) < 4 * np.nan_to_num(cal.cov_floor, nan=1.0))


def test_large_noise_shows_the_linearization_drift(outcomes):
    """400 times the covariances: the bilinear torque terms make the angular momentum
    covariance depart from (11b) far beyond sampling error (what `check` reports as drift)."""
    model = _scaled(cb.closed_loop_model(outcomes["bound", "stochastic"].plan), 400.0, 400.0)
    cal = cb.calibrate(model, 500, seed=3)
    drift = cal.block_summaries()["angular_momentum"]
    assert drift["max_error"] > 10 * drift["max_error_floor"]
    assert drift["drift_onset_knot"] is not None


def _standing_plan(N=12, mass=2.0, height=0.3):
    """One foot under the CoM carrying the weight: X constant satisfies (5b) exactly."""
    X = np.zeros((N + 1, 9))
    X[:, 2] = height
    forces = np.zeros((N, 1, 3))
    forces[:, 0, 2] = -mass * GRAVITY[2]
    return MotionPlan(
        dt=0.01,
        mass=mass,
        gravity=GRAVITY,
        mu=0.5,
        feet=("FOOT",),
        X=X,
        forces=forces,
        contact_active=np.ones((N, 1), bool),
        contact_positions=np.zeros((N, 1, 3)),
        meta={"mode": "nominal"},
    )


def test_violation_rate_of_a_gaussian_case_matches_its_probability():
    """f_x = -g l_x with l_x a linear Gaussian random walk and f_z fixed: the pyramid is violated
    iff |f_x| > mu f_z, of probability 2 Phi(-mu f_z / (g sd(l_x))) in closed form."""
    plan = _standing_plan()
    N, gain, sd_w = plan.n_knots, 40.0, 0.2
    K = np.zeros((N, 3, 9))
    K[:, 0, 3] = -gain  # f_x feeds back on l_x only; kappa does not feed back
    params = UncertaintyParams(
        sigma_w=[0, 0, 0, sd_w, 0, 0, 0, 0, 0],
        sigma_theta=[0.02] * 3,
        lqr_terminal="stage",  # one foot cannot hold the yaw momentum: no stationary LQR
    )
    model = dataclasses.replace(cb.closed_loop_model(plan, params), K=K)
    a = 1.0 - gain * plan.dt  # l_x+ = a l_x + w
    var_l = sd_w**2 * np.array([np.sum(a ** (2 * np.arange(k))) for k in range(N)])
    fz = plan.forces[0, 0, 2]
    sd_f = gain * np.sqrt(np.maximum(var_l, 1e-300))
    p = np.where(var_l > 0, 2 * np.array([NormalDist().cdf(-plan.mu * fz / s) for s in sd_f]), 0)
    S = 20000
    cal = cb.calibrate(model, S, seed=4)
    assert 0.15 < p[-1] < 0.6  # the case is not degenerate
    tol = 4.5 * np.sqrt(p * (1 - p) / S) + 1e-12
    assert np.all(np.abs(cal.rate[:, 0] - p) <= tol)
    assert np.allclose(cal.linear_bound[:, 0], p, atol=1e-12)  # two disjoint faces: exact
    assert cal.rate[0, 0] == 0.0  # knot 0 is deterministic and inside the pyramid


def test_clopper_pearson_agrees_with_scipy():
    from scipy.stats import binomtest

    n, alpha = 500, 0.025
    k = np.array([0, 1, 37, 250, 499, 500])
    lo, hi = cb.clopper_pearson(k, n, alpha)
    for j, kj in enumerate(k):
        ci = binomtest(int(kj), n).proportion_ci(1 - 2 * alpha, method="exact")
        assert lo[j] == pytest.approx(ci.low, abs=1e-12)
        assert hi[j] == pytest.approx(ci.high, abs=1e-12)


def test_nominal_plans_get_the_gains_the_stochastic_planner_would_use(outcomes):
    outcome = outcomes["trot", "nominal"]
    plan, ocp = outcome.plan, outcome.ocp
    params = cb.plan_uncertainty(plan)
    model = cb.closed_loop_model(plan)
    assert model.gains == "lqr"
    lin = StochasticLinearizer(ocp, params, exact=False)
    traj = Trajectory(X=plan.X, U=plan.forces.reshape(plan.n_knots, -1))
    _, extra = lin(ocp, traj)
    assert np.allclose(model.K, extra.feedback_gains, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(
        cb.linearized_covariance(model), extra.state_covariance, rtol=1e-12, atol=1e-20
    )


def test_stochastic_plan_model_is_the_plans_own(outcomes):
    plan = outcomes["bound", "stochastic"].plan
    model = cb.closed_loop_model(plan)
    assert model.gains == "plan"
    assert np.array_equal(model.K, plan.stochastic["feedback_gains"])
    Sigma = cb.linearized_covariance(model)
    stored = plan.stochastic["state_covariance"]
    assert np.abs(Sigma - stored).max() <= 1e-10 * np.abs(stored).max()
    # the tightened constraints hold the linearized Boole bound at the risk
    assert cb.linearized_violation_bound(model, Sigma).max() <= 0.1 + 1e-6


@pytest.mark.parametrize("gait", ["trot", "bound"])
def test_shipped_stochastic_plans_are_calibrated_and_the_nominal_bound_is_not(outcomes, gait):
    cal = cb.calibrate(cb.closed_loop_model(outcomes[gait, "stochastic"].plan), 1000, seed=5)
    assert not cal.exceeded.any()
    assert max(f["worst_rate"] for f in cal.foot_summaries()) < 0.1
    nominal = cb.calibrate(cb.closed_loop_model(outcomes[gait, "nominal"].plan), 1000, seed=5)
    worst = max(f["worst_rate"] for f in nominal.foot_summaries())
    assert worst > max(f["worst_rate"] for f in cal.foot_summaries())
    if gait == "bound":  # its pyramids are loaded to the edge: about half the samples violate
        assert nominal.exceeded.all()
        assert 0.4 < worst < 0.6


def _save(outcomes, key, tmp_path):
    return str(save_plan(outcomes[key].plan, tmp_path / f"{key[0]}_{key[1]}.npz"))


def test_cli_check_json_and_exit_codes(outcomes, tmp_path, capsys):
    path = _save(outcomes, ("bound", "nominal"), tmp_path)
    png = tmp_path / "check.png"
    code = main(["check", path, "--samples", "300", "--json", "--plot", str(png)])
    out = json.loads(capsys.readouterr().out)
    assert code == 1 and out["exceeded"] is True
    assert out["risk"] == 0.1 and out["samples"] == 300 and out["gains"] == "lqr"
    assert [f["name"] for f in out["feet"]] == list(outcomes["bound", "nominal"].plan.feet)
    for f in out["feet"]:
        assert f["worst_rate"] >= f["mean_rate"] > 0 and f["exceeded"] is True
    assert set(out["covariance"]["blocks"]) == {"com", "linear_momentum", "angular_momentum"}
    assert png.stat().st_size > 0 and out["plot"] == str(png)
    path = _save(outcomes, ("trot", "stochastic"), tmp_path)
    assert main(["check", path, "--samples", "300"]) == 0
    text = capsys.readouterr().out
    assert "OK: no rate exceeds the risk beyond Monte Carlo error" in text
    assert "ANY face" in text and "the plan's gains" in text


@pytest.mark.parametrize(
    "samples,message",
    [
        ("0", "error: --samples must be in [100, 10000000], got 0"),
        ("abc", "error: --samples must be an integer in [100, 10000000], got 'abc'"),
        ("1.5", "error: --samples must be an integer in [100, 10000000], got '1.5'"),
    ],
)
def test_cli_check_bad_samples(tmp_path, capsys, samples, message):
    path = str(save_plan(_standing_plan(), tmp_path / "p.npz"))
    assert main(["check", path, "--samples", samples]) == 2
    err = capsys.readouterr().err
    assert err.strip() == message


def test_cli_check_missing_plan(tmp_path, capsys):
    assert main(["check", str(tmp_path / "none.npz")]) == 2
    assert capsys.readouterr().err.strip().startswith("error: plan file")


def _json_strict(text):
    def reject(name):
        raise ValueError(f"non-standard JSON constant {name}")

    return json.loads(text, parse_constant=reject)


def test_cli_check_without_noise_is_strict_json_and_an_unusable_lqr_is_a_user_error(
    tmp_path, capsys
):
    plan = _standing_plan()
    quiet = {"sigma_w": [0.0] * 9, "sigma_theta": [0.0] * 3, "lqr_terminal": "stage"}
    plan = dataclasses.replace(plan, meta={**plan.meta, "config": {"uncertainty": quiet}})
    path = str(save_plan(plan, tmp_path / "quiet.npz"))
    assert main(["check", path, "--samples", "100", "--json"]) == 0
    out = _json_strict(capsys.readouterr().out)
    assert out["feet"][0]["worst_rate"] == 0.0  # deterministic and inside its pyramid
    assert out["covariance"]["blocks"]["com"]["max_error"] is None  # no covariance to compare
    # one foot cannot hold the yaw momentum: the stationary LQR terminal weight does not exist
    stationary = {"uncertainty": {**quiet, "lqr_terminal": "stationary"}}
    plan = dataclasses.replace(plan, meta={**plan.meta, "config": stationary})
    path = str(save_plan(plan, tmp_path / "stationary.npz"))
    assert main(["check", path, "--samples", "100"]) == 2
    assert capsys.readouterr().err.startswith("error: uncertainty.lqr_terminal: stationary")
