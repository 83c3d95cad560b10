"""Friction-coefficient uncertainty (``uncertainty.mu_sigma``): the faces' variance against the
sampled one, its derivatives against differences, `check` against an analytic floor, and the
plans (a KKT point of both exact forms; their `check` against the sampled floor)."""

from __future__ import annotations

import dataclasses
from statistics import NormalDist

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from robust_centroidal.centroidal.problem import friction_faces
from robust_centroidal.centroidal.symvec import symvec
from robust_centroidal.config.planner import load_config
from robust_centroidal.errors import ConfigError
from robust_centroidal.pipeline import plan_motion
from robust_centroidal.plans.motion import MotionPlan
from robust_centroidal.stochastic import UncertaintyParams, chance
from robust_centroidal.stochastic import calibration as cb

MU, MU_SIGMA, RISK = 0.5, 0.05, 0.1


def _case(seed: int = 0, N: int = 3, n_f: int = 2) -> dict:
    """Random gains, covariances, tilted contact frames and mean forces of a small problem."""
    rng = np.random.default_rng(seed)
    M = rng.standard_normal((N + 1, 9, 9))
    Sigma = M @ np.swapaxes(M, 1, 2) * 1e-3
    K = rng.standard_normal((N, 3 * n_f, 9)) * 5.0
    R = Rotation.from_rotvec(0.3 * rng.standard_normal((N * n_f, 3))).as_matrix()
    R = R.reshape(N, n_f, 3, 3)
    f_loc = np.stack(
        [rng.normal(0, 2, (N, n_f)), rng.normal(0, 2, (N, n_f)), rng.uniform(8, 15, (N, n_f))], -1
    )
    forces = np.einsum("kiab,kib->kia", R, f_loc)
    active = np.ones((N, n_f), bool)
    active[1, 1] = False
    return dict(Sigma=Sigma, K=K, R=R, forces=forces, active=active, N=N, n_f=n_f)


def _form(c: dict, Sigma=None, forces=None, mu_sigma=MU_SIGMA):
    return chance.friction_backoff_form(
        c["K"], c["Sigma"] if Sigma is None else Sigma, c["R"], c["active"], MU, RISK,
        forces=c["forces"] if forces is None else forces, mu_sigma=mu_sigma,
    )  # fmt: skip


def test_face_variance_is_the_variance_of_the_face_under_a_random_floor():
    """Each face's left-hand side g(mu_floor) R' (v + K dx), sampled with dx ~ N(0, Sigma) and
    mu_floor ~ N(mu, mu_sigma^2) independent, has the mean g(mu) R' v and the variance q."""
    c = _case()
    form = _form(c)
    rng = np.random.default_rng(1)
    S = 200_000
    for k, i in [(0, 0), (1, 0), (2, 1)]:
        Ki = c["K"][k, 3 * i : 3 * i + 3]
        dx = rng.multivariate_normal(np.zeros(9), c["Sigma"][k], size=S)
        mu_s = MU + MU_SIGMA * rng.standard_normal(S)
        f_loc = (c["forces"][k, i] + dx @ Ki.T) @ c["R"][k, i]  # R' u per sample
        fx, fy, fz = f_loc[:, 0], f_loc[:, 1], f_loc[:, 2]
        y = np.stack([fx - mu_s * fz, -fx - mu_s * fz, fy - mu_s * fz, -fy - mu_s * fz, -fz], 1)
        mean0 = friction_faces(MU) @ (c["R"][k, i].T @ c["forces"][k, i])
        sd = np.sqrt(form.var[k, i])
        assert np.all(np.abs(y.mean(axis=0) - mean0) <= 5 * sd / np.sqrt(S))
        np.testing.assert_allclose(y.var(axis=0), form.var[k, i], rtol=0.02)
    assert np.all(form.var[1, 1] == 0.0) and np.all(form.eta[1, 1] == 0.0)  # swing foot


def test_without_mu_sigma_the_backoffs_are_the_known_floors():
    c = _case()
    plain = chance.friction_backoffs(c["K"], c["Sigma"], c["R"], c["active"], MU, RISK)
    zero = _form(c, mu_sigma=0.0)
    assert np.array_equal(zero.eta, plain) and zero.force_gradient() is None
    widened = _form(c)
    assert np.all(widened.eta[c["active"]][:, :4] > plain[c["active"]][:, :4])
    assert np.array_equal(widened.eta[..., 4], plain[..., 4])  # the unilateral face has no mu
    with pytest.raises(ValueError, match="need the mean forces"):
        chance.friction_backoff_form(
            c["K"], c["Sigma"], c["R"], c["active"], MU, RISK, mu_sigma=MU_SIGMA
        )


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_backoff_derivatives_against_central_differences(seed):
    """d eta / d Sigma (E, and its weighted form G) and d eta / d v against differences."""
    c = _case(seed)
    rng = np.random.default_rng(10 + seed)
    form = _form(c)
    N = c["N"]
    M = rng.standard_normal((N + 1, 9, 9))
    dS = (M + np.swapaxes(M, 1, 2)) * 1e-4
    dv = rng.standard_normal(c["forces"].shape)
    h = 1e-3
    fd_s = (_form(c, Sigma=c["Sigma"] + h * dS).eta - _form(c, Sigma=c["Sigma"] - h * dS).eta) / (
        2 * h
    )
    fd_v = (
        _form(c, forces=c["forces"] + h * dv).eta - _form(c, forces=c["forces"] - h * dv).eta
    ) / (2 * h)
    E = form.sigma_gradient()
    lin_s = np.einsum("kijs,ks->kij", E, symvec(dS[:N]))
    lin_v = np.einsum("kijb,kib->kij", form.force_gradient(), dv)
    scale = np.abs(form.eta).max()
    np.testing.assert_allclose(lin_s, fd_s, rtol=1e-6, atol=1e-9 * scale)
    np.testing.assert_allclose(lin_v, fd_v, rtol=1e-6, atol=1e-9 * scale)
    w = rng.random(form.eta.shape)
    G = form.sigma_weight(w)
    np.testing.assert_allclose(np.einsum("kab,kab->", G, dS[:N]), np.sum(w * lin_s), rtol=1e-10)


def _standing_plan(N=6, mass=2.0, ratio=0.42, half_width=0.1, height=0.3):
    """Two feet at (+-d, 0, -h) from the CoM, pushing inwards with f_x = -+ ratio f_z: the
    forces and their torques cancel, so the constant state satisfies (5b) exactly."""
    X = np.zeros((N + 1, 9))
    X[:, 2] = height
    forces = np.zeros((N, 2, 3))
    forces[..., 2] = 9.81 * mass / 2
    forces[:, 0, 0], forces[:, 1, 0] = ratio * forces[:, 0, 2], -ratio * forces[:, 1, 2]
    positions = np.zeros((N, 2, 3))
    positions[:, 0, 0], positions[:, 1, 0] = half_width, -half_width
    return MotionPlan(
        dt=0.01, mass=mass, gravity=np.array([0.0, 0.0, -9.81]), mu=MU, feet=("A", "B"), X=X,
        forces=forces, contact_active=np.ones((N, 2), bool), contact_positions=positions,
        meta={"mode": "nominal"},
    )  # fmt: skip


def test_check_samples_one_floor_per_sample():
    """No state noise, forces of ratio r = |f_x| / f_z = 0.42: a pyramid is violated exactly
    when the sampled floor is below r, with probability Phi((r - mu) / mu_sigma) = 0.0548; every
    knot and foot of a sample sees the same floor."""
    plan = _standing_plan()
    params = UncertaintyParams(sigma_w=[0.0] * 9, sigma_theta=[0.0] * 3, mu_sigma=MU_SIGMA,
                               lqr_terminal="stage")  # fmt: skip
    model = cb.closed_loop_model(plan, params)
    assert model.mu_sigma == MU_SIGMA
    S = 20_000
    cal = cb.calibrate(model, S, seed=2)
    p = NormalDist().cdf((0.42 - MU) / MU_SIGMA)
    assert np.all(np.abs(cal.rate - p) <= 4.5 * np.sqrt(p * (1 - p) / S))
    assert np.all(cal.rate == cal.rate[0, 0])  # one floor per sample: every knot and foot
    np.testing.assert_allclose(cal.linear_bound, p, rtol=1e-9)  # a Gaussian face: exact
    known = cb.calibrate(dataclasses.replace(model, mu_sigma=0.0), 2000, seed=2)
    assert np.all(known.rate == 0.0)  # the plan's own mu: always inside


def _with_uncertainty(config, **changes):
    unc = dict(config.sections["uncertainty"])
    unc.update(changes)
    return dataclasses.replace(config, sections={**config.sections, "uncertainty": unc})


def test_explicit_zero_mu_sigma_is_todays_model_to_the_bit(trot_config, tmp_path):
    """mu_sigma: 0 and risk_allocation: uniform give the plan of a section without them (today's
    plan to the bit: the comparison with the code before either is in docs/decisions/); the
    plan file keeps the new keys (mu_sigma, risk_per_face, meta.cost, the final objective) and
    reads back equal."""
    from robust_centroidal.plans.file_format import load_plan, save_plan

    outcome = plan_motion(trot_config, "stochastic")
    base = outcome.plan
    assert base.meta["cost"] == outcome.ocp.cost(outcome.scp.trajectory)
    back = load_plan(save_plan(base, tmp_path / "p.npz"))
    assert back.meta["cost"] == base.meta["cost"]
    for key in ("mu_sigma", "risk_per_face"):
        assert np.array_equal(back.stochastic[key], base.stochastic[key])
    np.testing.assert_array_equal(back.stochastic["risk_per_face"], 0.1 / 5)
    zero = plan_motion(
        _with_uncertainty(trot_config, mu_sigma=0.0, risk_allocation="uniform"), "stochastic"
    ).plan
    assert np.array_equal(base.X, zero.X) and np.array_equal(base.forces, zero.forces)
    for key, value in base.stochastic.items():
        assert np.array_equal(value, zero.stochastic[key]), key
    assert float(base.stochastic["mu_sigma"]) == 0.0


@pytest.mark.slow
@pytest.mark.parametrize("gait", ["trot", "bound"])
def test_check_of_a_plan_with_mu_sigma_against_the_sampled_floor(gait):
    """Acceptance: a plan with mu_sigma > 0 keeps its worst per-foot rate <= risk against the
    sampled floor, and below that of the plan of the known floor on the same floors."""
    config = load_config(f"solo12_{gait}")
    plan = plan_motion(_with_uncertainty(config, mu_sigma=MU_SIGMA), "stochastic").plan
    model = cb.closed_loop_model(plan)
    assert model.mu_sigma == MU_SIGMA
    cal = cb.calibrate(model, 4000, seed=11)
    worst = max(f["worst_rate"] for f in cal.foot_summaries())
    assert not cal.exceeded.any() and worst <= RISK
    known = plan_motion(config, "stochastic").plan  # planned for mu = 0.5 exactly
    cal_known = cb.calibrate(
        dataclasses.replace(cb.closed_loop_model(known), mu_sigma=MU_SIGMA), 4000, seed=11
    )
    assert max(f["worst_rate"] for f in cal_known.foot_summaries()) > worst


def test_mu_sigma_validation():
    with pytest.raises(ConfigError, match=r"uncertainty.mu_sigma must be in \[0, 1\]"):
        UncertaintyParams.from_dict({"mu_sigma": -0.1})
    assert UncertaintyParams().mu_sigma == 0.0  # the paper's model


def test_stochastic_mpc_backs_off_for_the_floor():
    """The MPC's stochastic solve takes mu_sigma from its uncertainty section (the planner's
    chance code): its back-offs are (12b) with the face variances of the random floor."""
    from robust_centroidal.control.mpc import CentroidalMpc
    from robust_centroidal.control.mpc_problem import MpcReference

    config = load_config("solo12_trot")
    out = plan_motion(config, mode="stochastic")
    ref = MpcReference.from_ocp(out.ocp, out.scp.trajectory)
    k0 = 60
    sols = {}
    for mu_sigma in (0.0, MU_SIGMA):
        unc = dataclasses.replace(config.uncertainty, mu_sigma=mu_sigma)
        mpc = CentroidalMpc(ref, {"mode": "stochastic"}, uncertainty=unc)
        sols[mu_sigma] = sol = mpc.solve(k0 * ref.dt, ref.X[k0])
        assert not sol.stale
    sol = sols[MU_SIGMA]
    n = sol.n_intervals
    Ki = sol.K.reshape(n, 4, 3, 9)
    S = sol.covariance[:-1]
    g = friction_faces(MU)  # flat ground: world frame = contact frame
    var = np.einsum("ja,kiac,kcd,kibd,jb->kij", g, Ki, S, Ki, g)
    var_n = np.einsum("kic,kcd,kid->ki", Ki[:, :, 2], S, Ki[:, :, 2])
    var[..., :4] += MU_SIGMA**2 * (sol.forces[..., 2] ** 2 + var_n)[..., None]
    factor = NormalDist().inv_cdf(1.0 - RISK / 5)
    eta = factor * np.sqrt(var) * sol.active[..., None]
    np.testing.assert_allclose(sol.friction_backoffs, eta, rtol=1e-6, atol=1e-9)
    lateral = sol.active[1:]
    assert np.all(
        sol.friction_backoffs[1:][lateral][:, :4] > sols[0.0].friction_backoffs[1:][lateral][:, :4]
    )
