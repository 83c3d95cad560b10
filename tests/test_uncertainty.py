"""Noise parameters, LQR gains, covariance propagation (11b) and its tangent (18)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

import stochastic_reference as ref
from robust_centroidal.centroidal import dynamics as dyn
from robust_centroidal.centroidal import symvec as sv
from robust_centroidal.config import uncertainty as prm
from robust_centroidal.contact import GaitParams, make_contact_plan
from robust_centroidal.errors import ConfigError
from robust_centroidal.stochastic import covariance as cov

MASS = 2.5
FEET0 = np.array([[0.2, 0.15, 0.0], [0.2, -0.15, 0.0], [-0.2, 0.15, 0.0], [-0.2, -0.15, 0.0]])
GRAVITY = np.array([0.0, 0.0, -9.81])


def make_case(gait: str = "trot", seed: int = 0, n_knots: int | None = None) -> dict:
    """A plausible (not dynamically consistent) trajectory with its Jacobians and LQR gains."""
    rng = np.random.default_rng(seed)
    plan = make_contact_plan(GaitParams(type=gait), FEET0)
    N = plan.n_knots if n_knots is None else n_knots
    act = plan.active[:N]
    X = np.zeros((N + 1, 9))
    X[:, 0] = np.linspace(0.0, 0.3, N + 1) + 0.01 * rng.standard_normal(N + 1)
    X[:, 1:3] = [0.0, 0.25] + 0.01 * rng.standard_normal((N + 1, 2))
    X[:, 3:] = 0.2 * rng.standard_normal((N + 1, 6))
    F = np.zeros((N, 4, 3))
    F[..., 2] = MASS * 9.81 / act.sum(axis=1, keepdims=True) * (1 + 0.3 * rng.random((N, 4)))
    F[..., :2] = 2.0 * rng.standard_normal((N, 4, 2))
    U = (F * act[..., None]).reshape(N, 12)
    P = plan.positions[:N] + 0.01 * rng.standard_normal((N, 4, 3))
    A, B, C = dyn.jacobians(X[:-1], U, P, MASS, plan.dt)
    params = ref.PRACTICAL_DEFAULTS
    Q, R = params.lqr_weights(4)
    K = cov.lqr_gains(A, B, act, Q, R)
    St = params.sigma_theta_stacked(4)
    Sigma = cov.propagate_covariance(A, B, K, C, params.sigma_w, St)
    return dict(
        plan=plan, N=N, act=act, X=X, U=U, P=P, A=A, B=B, C=C, K=K, Q=Q, R=R,
        Sw=params.sigma_w, St=St, Sigma=Sigma, dt=plan.dt,
    )  # fmt: skip


def sigma_of(case: dict, X: np.ndarray, U: np.ndarray) -> np.ndarray:
    """Sigma [N+1, 9, 9] re-linearized at (X, U) with the case's gains held fixed."""
    A, B, C = dyn.jacobians(X[:-1], U, case["P"], MASS, case["dt"])
    return cov.propagate_covariance(A, B, case["K"], C, case["Sw"], case["St"])


def tangent_args(case: dict) -> tuple:
    c = case
    return (c["A"], c["B"], c["K"], c["C"], c["Sigma"], c["St"], c["P"], c["X"], c["U"], c["dt"])


@pytest.fixture(scope="module")
def trot() -> dict:
    return make_case("trot")


# ----------------------------------------------------------------------------- symvec


def test_symvec_order_and_round_trip() -> None:
    rng = np.random.default_rng(1)
    S = rng.standard_normal((4, 9, 9))
    S = S + np.swapaxes(S, 1, 2)
    v = sv.symvec(S)
    assert v.shape == (4, 45)
    assert v[0, 0] == S[0, 0, 0] and v[0, 1] == S[0, 0, 1] and v[0, 8] == S[0, 0, 8]
    assert v[0, 9] == S[0, 1, 1] and v[0, 44] == S[0, 8, 8]
    np.testing.assert_array_equal(sv.unsymvec(v), S)
    np.testing.assert_array_equal(sv.symvec(sv.unsymvec(v)), v)


def test_symvec_grad_pairs_with_symmetric_perturbations() -> None:
    rng = np.random.default_rng(2)
    G = rng.standard_normal((3, 9, 9))  # not symmetric on purpose
    dS = rng.standard_normal((3, 9, 9))
    dS = dS + np.swapaxes(dS, 1, 2)
    lhs = np.einsum("kab,kab->k", G, dS)
    rhs = np.einsum("ki,ki->k", sv.symvec_grad(G), sv.symvec(dS))
    np.testing.assert_allclose(rhs, lhs, rtol=1e-12)


# ----------------------------------------------------------------------------- parameters


def test_defaults_are_the_paper_values() -> None:
    p = prm.UncertaintyParams()
    np.testing.assert_allclose(p.sigma_theta, 0.16 * np.eye(3))
    np.testing.assert_allclose(np.sqrt(np.diag(p.sigma_w)), prm.PAPER_SIGMA_W_TROT_STD)
    assert p.friction_risk == 0.1 and p.backoff_gradient == "exact"
    practical = ref.PRACTICAL_DEFAULTS
    np.testing.assert_allclose(practical.sigma_w, 0.01 * p.sigma_w)
    np.testing.assert_allclose(practical.sigma_theta, 0.01 * p.sigma_theta)


def test_from_dict_round_trip_and_shapes() -> None:
    p = prm.UncertaintyParams.from_dict(
        {
            "sigma_w": [0.1] * 9,
            "sigma_theta": np.diag([1e-4, 1e-4, 4e-4]).tolist(),
            "lqr_r": [1, 2, 3],
            "lqr_terminal": "stationary",
        }
    )
    np.testing.assert_allclose(p.sigma_w, 0.01 * np.eye(9))
    q = prm.UncertaintyParams.from_dict(p.to_dict())
    assert q.lqr_terminal == "stationary"
    for name in ("sigma_w", "sigma_theta", "lqr_q", "lqr_r"):
        np.testing.assert_array_equal(getattr(q, name), getattr(p, name))
    Q, R = p.lqr_weights(4)
    np.testing.assert_array_equal(np.diag(R), np.tile([1.0, 2.0, 3.0], 4))
    St = p.sigma_theta_stacked(4)
    assert St.shape == (12, 12)
    np.testing.assert_array_equal(St[9:, 9:], p.sigma_theta)
    assert not St[:3, 3:].any()
    per_foot = prm.UncertaintyParams(sigma_theta=np.stack([np.eye(3) * (i + 1) for i in range(4)]))
    np.testing.assert_array_equal(
        np.diag(per_foot.sigma_theta_stacked(4)), np.repeat([1, 2, 3, 4], 3)
    )
    with pytest.raises(ConfigError, match="sigma_theta has 4 per-foot blocks"):
        per_foot.sigma_theta_stacked(2)
    s = p.scaled(2.0, 0.5)
    np.testing.assert_allclose(s.sigma_w, 2 * p.sigma_w)
    np.testing.assert_allclose(s.sigma_theta, 0.5 * p.sigma_theta)


@pytest.mark.parametrize(
    ("d", "message"),
    [
        ({"friction_risk": 0.7}, r"uncertainty.friction_risk must be in \(0, 0.5\), got 0.7"),
        ({"reachability_risk": 0.0}, r"uncertainty.reachability_risk must be in \(0, 0.5\)"),
        ({"sigma_w": np.triu(np.ones((9, 9)))}, "uncertainty.sigma_w must be symmetric"),
        ({"sigma_w": -np.eye(9)}, "uncertainty.sigma_w must be positive semi-definite"),
        ({"sigma_w": [0.1] * 8}, "uncertainty.sigma_w must be 9 std devs"),
        ({"sigma_w": [-0.1] + [0.1] * 8}, "uncertainty.sigma_w standard deviations"),
        ({"sigma_theta": [[1, 2, 0], [2, 1, 0], [0, 0, 1]]}, "sigma_theta must be positive semi"),
        ({"sigma_theta": np.full((3, 3), np.nan)}, "uncertainty.sigma_theta must be finite"),
        ({"lqr_q": [1.0] * 8}, "uncertainty.lqr_q must have 9 entries"),
        ({"lqr_r": 0.0}, "uncertainty.lqr_r entries must be finite and > 0"),
        ({"backoff_gradient": "auto"}, r"backoff_gradient must be one of \['exact', 'frozen'\]"),
        ({"lqr_terminal": "riccati"}, r"lqr_terminal must be one of \['stage', 'stationary'\]"),
        ({"sigma": 1.0}, r"unknown key\(s\) in uncertainty: sigma; valid keys: sigma_w"),
    ],
)
def test_validation_errors(d: dict, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        prm.UncertaintyParams.from_dict(d)


# ----------------------------------------------------------------------------- LQR


def test_lqr_rows_of_swing_feet_are_exactly_zero(trot: dict) -> None:
    K, act = trot["K"], trot["act"]
    swing = ~np.repeat(act, 3, axis=1)
    assert swing.any()
    assert np.all(K[swing] == 0.0)
    assert np.all(np.abs(K[~swing]).sum(axis=-1) > 0)


@pytest.mark.parametrize("gait", ["stand", "trot"])
def test_lqr_closed_loop_contracts_over_the_horizon(gait: str) -> None:
    case = make_case(gait)
    Acl = cov.closed_loop(case["A"], case["B"], case["K"])
    Phi = np.eye(9)
    for k in range(case["N"]):
        Phi = Acl[k] @ Phi
    # The open loop is unipotent (spectral radius 1); LQR contracts strongly over 165 knots.
    assert np.max(np.abs(np.linalg.eigvals(Phi))) < 0.05


def _random_stance(seed: int, nu: int = 6) -> tuple[np.ndarray, ...]:
    """A random time-invariant (A [9, 9], B [9, nu]) with positive diagonal weights Q, R."""
    rng = np.random.default_rng(seed)
    A = np.eye(9) + 0.05 * rng.standard_normal((9, 9))
    B = 0.1 * rng.standard_normal((9, nu))
    return A, B, np.diag(rng.uniform(0.5, 2.0, 9)), np.diag(rng.uniform(0.5, 2.0, nu))


def test_lqr_matches_the_discrete_are_for_a_long_time_invariant_horizon() -> None:
    N = 400
    A, B, Q, R = _random_stance(3)
    active = np.ones((N, 2), dtype=bool)
    active[:, 1] = False  # the second "foot" is never in contact: its columns are dropped
    K = cov.lqr_gains(np.tile(A, (N, 1, 1)), np.tile(B, (N, 1, 1)), active, Q, R)
    Br, Rr = B[:, :3], R[:3, :3]
    Pinf = scipy.linalg.solve_discrete_are(A, Br, Q, Rr)
    Kinf = -np.linalg.solve(Rr + Br.T @ Pinf @ Br, Br.T @ Pinf @ A)
    np.testing.assert_allclose(K[0, :3], Kinf, rtol=1e-8, atol=1e-10)
    assert np.all(K[:, 3:] == 0.0)


def test_stationary_terminal_weight_holds_the_gains_to_the_end() -> None:
    """Time-invariant stance: with the stationary terminal weight every gain is the infinite-
    horizon gain (the Riccati recursion starts at its fixed point); with Q they fade at the end."""
    N = 60
    A, B, Q, R = _random_stance(4)
    active = np.ones((N, 2), dtype=bool)
    As, Bs = np.tile(A, (N, 1, 1)), np.tile(B, (N, 1, 1))
    P = cov.stationary_terminal_weight(As, Bs, active, Q, R)
    # P solves the Riccati equation (checked directly, not through the solver)
    G = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    np.testing.assert_allclose(A.T @ P @ A - A.T @ P @ B @ G + Q, P, rtol=1e-9, atol=1e-9)
    K = cov.lqr_gains(As, Bs, active, Q, R, Qf=P)
    np.testing.assert_allclose(K, np.broadcast_to(-G, K.shape), rtol=1e-8, atol=1e-10)
    K_stage = cov.lqr_gains(As, Bs, active, Q, R)
    assert np.linalg.norm(K_stage[-1]) < 0.9 * np.linalg.norm(K_stage[0])
    no_contact = active.copy()
    no_contact[-1] = False
    with pytest.raises(np.linalg.LinAlgError, match="no foot in contact"):
        cov.stationary_terminal_weight(As, Bs, no_contact, Q, R)


# ----------------------------------------------------------------------------- propagation


def _assert_matches_samples(Sigma: np.ndarray, Shat: np.ndarray, n: int, n_sigma: float) -> None:
    """Sample covariances Shat of n samples within ``n_sigma`` standard errors, entrywise.

    For Gaussian x the sample covariance entry (a, b) has variance
    ``(S_aa S_bb + S_ab^2) / n``; with ~10^4 entries checked, 5.5 standard errors bounds
    the largest normal deviate far beyond its typical ~4.
    """
    d = np.diagonal(Sigma, axis1=1, axis2=2)
    se = np.sqrt((d[:, :, None] * d[:, None, :] + Sigma**2) / n)
    z = np.abs(Shat - Sigma)[1:] / se[1:]
    assert np.max(z) < n_sigma, np.max(z)


def _sample_covariances(Acl, C, Sw, St, n: int, rng) -> np.ndarray:
    """Sample covariances [N+1, 9, 9] (about the known zero mean) of the linear closed loop
    ``x+ = Acl x + C theta + w`` driven by n sampled noise sequences."""
    N = Acl.shape[0]
    nt = St.shape[0]
    # noise_k = w + C_k theta = z @ L_k with z ~ N(0, I) [n, 9 + nt]
    L = np.empty((N, 9 + nt, 9))
    L[:, :9] = np.linalg.cholesky(Sw).T
    L[:, 9:] = np.linalg.cholesky(St).T @ np.swapaxes(C, 1, 2)
    z = np.empty((n, 9 + nt))
    x = np.zeros((n, 9))
    out = np.zeros((N + 1, 9, 9))
    for k in range(N):  # einsum, not BLAS: multithreaded GEMMs of this shape thrash 2 cores
        rng.standard_normal(out=z)
        x = np.einsum("na,ba->nb", x, Acl[k]) + np.einsum("na,ab->nb", z, L[k])
        out[k + 1] = np.einsum("na,nb->ab", x, x) / n
    return out


def test_propagation_matches_monte_carlo_on_a_random_linear_system() -> None:
    rng = np.random.default_rng(4)
    N, nu = 12, 6
    A = np.eye(9) + 0.2 * rng.standard_normal((N, 9, 9))
    B = 0.3 * rng.standard_normal((N, 9, nu))
    C = 0.5 * rng.standard_normal((N, 9, nu))
    K = 0.3 * rng.standard_normal((N, nu, 9))
    M = rng.standard_normal((9, 9))
    Sw = M @ M.T / 9 + 0.01 * np.eye(9)
    St = scipy.linalg.block_diag(np.diag([0.2, 0.3, 0.1]), np.diag([0.1, 0.1, 0.4]))
    Sigma = cov.propagate_covariance(A, B, K, C, Sw, St)
    assert np.all(Sigma[0] == 0.0)
    Shat = _sample_covariances(A + B @ K, C, Sw, St, 20_000, rng)
    _assert_matches_samples(Sigma, Shat, 20_000, n_sigma=5.5)


@pytest.mark.parametrize(
    ("gait", "n_knots"), [("stand", 60), pytest.param("trot", None, marks=pytest.mark.slow)]
)
def test_propagation_matches_monte_carlo_on_centroidal_jacobians(gait: str, n_knots) -> None:
    case = make_case(gait, seed=5, n_knots=n_knots)
    rng = np.random.default_rng(6)
    Acl = cov.closed_loop(case["A"], case["B"], case["K"])
    Shat = _sample_covariances(Acl, case["C"], case["Sw"], case["St"], 20_000, rng)
    _assert_matches_samples(case["Sigma"], Shat, 20_000, n_sigma=5.5)


# ----------------------------------------------------------------------------- tangent (18)


def test_congruence_operator_and_drive_of_one_step(trot: dict) -> None:
    """T_k and D_k against one step of (11b) with Sigma_k held fixed (central differences)."""
    rng = np.random.default_rng(7)
    T, D = cov.covariance_tangent(*tangent_args(trot))
    N = trot["N"]
    Acl = cov.closed_loop(trot["A"], trot["B"], trot["K"])
    S = rng.standard_normal((N, 9, 9))
    S = S + np.swapaxes(S, 1, 2)
    np.testing.assert_allclose(
        np.einsum("kij,kj->ki", T, sv.symvec(S)),
        sv.symvec(Acl @ S @ np.swapaxes(Acl, 1, 2)),
        rtol=1e-12,
        atol=1e-12,
    )
    Sk = trot["Sigma"][:N]

    def one_step(X, U):
        A, B, C = dyn.jacobians(X[:-1], U, trot["P"], MASS, trot["dt"])
        Ac = A + B @ trot["K"]
        return Ac @ Sk @ np.swapaxes(Ac, 1, 2) + C @ trot["St"] @ np.swapaxes(C, 1, 2)

    h = 1e-4
    for j in rng.choice(D.shape[2], size=6, replace=False):
        dX = np.zeros_like(trot["X"])
        dU = np.zeros_like(trot["U"])
        if j < 3:
            dX[:, j] = 1.0
        else:
            dU[:, j - 3] = 1.0
        X, U = trot["X"], trot["U"]
        fd = (one_step(X + h * dX, U + h * dU) - one_step(X - h * dX, U - h * dU)) / (2 * h)
        scale = np.max(np.abs(fd)) + 1e-300
        np.testing.assert_allclose(D[:, :, j] / scale, sv.symvec(fd) / scale, atol=1e-8)


@pytest.mark.parametrize("seed", range(4))
def test_covariance_jvp_against_central_differences(seed: int) -> None:
    case = make_case("trot" if seed % 2 == 0 else "stand", seed=10 + seed)
    rng = np.random.default_rng(seed)
    dX = rng.standard_normal(case["X"].shape)
    dU = rng.standard_normal(case["U"].shape)
    jvp = ref.covariance_jvp(*tangent_args(case), dX, dU)
    h = 1e-5
    X, U = case["X"], case["U"]
    fd = (sigma_of(case, X + h * dX, U + h * dU) - sigma_of(case, X - h * dX, U - h * dU)) / (2 * h)
    # Sigma is a polynomial in (c, f): central differences are exact up to O(h^2) and rounding.
    scale = np.max(np.abs(fd), axis=(1, 2), keepdims=True) + 1e-12
    np.testing.assert_allclose(jvp / scale, fd / scale, atol=1e-7)
    assert np.all(jvp[0] == 0.0)


@pytest.mark.slow
def test_covariance_jvp_against_jax() -> None:
    """An independent JAX implementation (Jacobians by jacfwd of the Euler step, jax.jvp)."""
    jax = pytest.importorskip("jax")
    jax.config.update("jax_enable_x64", True)
    jnp = jax.numpy
    case = make_case("trot", seed=20, n_knots=30)
    K, P, dt = jnp.asarray(case["K"]), jnp.asarray(case["P"]), case["dt"]
    Sw, St = jnp.asarray(case["Sw"]), jnp.asarray(case["St"])
    g = jnp.asarray(GRAVITY)

    def step(x, u, p):
        f = u.reshape(-1, 3)
        c, l, kap = x[:3], x[3:6], x[6:]
        torque = jnp.cross(p - c, f).sum(axis=0)
        return jnp.concatenate(
            [c + l / MASS * dt, l + (MASS * g + f.sum(axis=0)) * dt, kap + torque * dt]
        )

    jac = jax.vmap(jax.jacfwd(step, argnums=(0, 1, 2)))

    def sigmas(X, U):
        A, B, C = jac(X[:-1], U, P)
        C = C.reshape(C.shape[0], 9, -1)
        Acl = A + B @ K

        def body(S, k):
            S = Acl[k] @ S @ Acl[k].T + C[k] @ St @ C[k].T + Sw
            return S, S

        _, out = jax.lax.scan(body, jnp.zeros((9, 9)), jnp.arange(X.shape[0] - 1))
        return jnp.concatenate([jnp.zeros((1, 9, 9)), out])

    jvp = jax.jit(lambda X, U, dX, dU: jax.jvp(sigmas, (X, U), (dX, dU)))
    rng = np.random.default_rng(21)
    for _ in range(3):
        dX = rng.standard_normal(case["X"].shape)
        dU = rng.standard_normal(case["U"].shape)
        S_jax, dS_jax = jvp(case["X"], case["U"], dX, dU)
        np.testing.assert_allclose(np.asarray(S_jax), case["Sigma"], rtol=1e-10, atol=1e-14)
        dS = ref.covariance_jvp(*tangent_args(case), dX, dU)
        np.testing.assert_allclose(dS, np.asarray(dS_jax), rtol=1e-9, atol=1e-12)


# ----------------------------------------------------------------------------- adjoint (18')


@pytest.mark.parametrize("seed", range(3))
def test_covariance_vjp_is_the_transpose_of_the_tangent(seed: int) -> None:
    """<G, dSigma(dz)> by the forward tangent recursion equals vjp(G) . dz for random G, dz."""
    case = make_case("trot" if seed != 1 else "bound", seed=30 + seed)
    rng = np.random.default_rng(seed)
    T, D = cov.covariance_tangent(*tangent_args(case))
    N = case["N"]
    g = rng.standard_normal((N + 1, sv.NSYM))
    dz = rng.standard_normal((N, D.shape[2]))
    forward = np.sum(g * ref.tangent_rollout(T, D, dz))
    G = sv.grad_matrix(g)
    np.testing.assert_allclose(np.einsum("kab,kab->k", G, sv.unsymvec(g)), np.sum(g * g, 1))
    c = case
    vjp = cov.covariance_vjp(c["A"], c["B"], c["K"], c["C"], c["Sigma"], c["St"], c["dt"], G)
    assert vjp.shape == dz.shape
    np.testing.assert_allclose(np.sum(vjp * dz), forward, rtol=1e-11)


def test_covariance_vjp_against_central_differences() -> None:
    """The gradient of sum <G_k, Sigma_k> by central differences of the re-linearized
    covariance (gains fixed), along random directions of the CoM and of the forces."""
    case = make_case("trot", seed=40)
    rng = np.random.default_rng(4)
    N = case["N"]
    G = rng.standard_normal((N + 1, 9, 9))
    G = G + np.swapaxes(G, 1, 2)
    c = case
    vjp = cov.covariance_vjp(c["A"], c["B"], c["K"], c["C"], c["Sigma"], c["St"], c["dt"], G)
    h = 1e-5
    for _ in range(4):
        dX = np.zeros_like(case["X"])
        dX[:, :3] = rng.standard_normal((N + 1, 3))
        dU = rng.standard_normal(case["U"].shape)
        X, U = case["X"], case["U"]
        up, down = sigma_of(case, X + h * dX, U + h * dU), sigma_of(case, X - h * dX, U - h * dU)
        fd = np.sum(G * (up - down)) / (2 * h)
        dz = ref.trajectory_direction(dX, dU)
        np.testing.assert_allclose(np.sum(vjp * dz), fd, rtol=1e-7)
