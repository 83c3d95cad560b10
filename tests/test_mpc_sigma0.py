"""The stochastic MPC's initial covariance (``mpc.sigma0``): the horizon's Sigma_0, and the
back-offs of the knots it executes before the next solve."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from robust_centroidal.centroidal import dynamics
from robust_centroidal.config.planner import load_config
from robust_centroidal.control.mpc import CentroidalMpc
from robust_centroidal.control.mpc_problem import MpcReference
from robust_centroidal.errors import ConfigError
from robust_centroidal.pipeline import plan_motion
from robust_centroidal.stochastic import propagate_covariance, stationary_covariance, step_noise

K0 = 60


@pytest.fixture(scope="module")
def trot_stochastic():
    """(config, MpcReference with the plan's state covariance) of the stochastic trot."""
    config = load_config("solo12_trot")
    out = plan_motion(config, mode="stochastic")
    ref = MpcReference.from_ocp(out.ocp, out.scp.trajectory)
    return config, dataclasses.replace(ref, state_covariance=out.scp.stochastic.state_covariance)


def _solve(setup, sigma0: str):
    config, ref = setup
    options = {"mode": "stochastic", "sigma0": sigma0}
    mpc = CentroidalMpc(ref, options, uncertainty=config.uncertainty)
    x = ref.X[K0].copy()
    x[4] += ref.mass * 0.3  # a lateral push of 0.3 m/s
    return mpc, mpc.solve(K0 * ref.dt, x)


def test_propagation_from_a_given_initial_covariance():
    """(11b) from Sigma_0, written out; Sigma_0 = 0 by default."""
    rng = np.random.default_rng(3)
    N, nu = 6, 12
    A = np.eye(9) + 0.05 * rng.normal(size=(N, 9, 9))
    B, C = 0.1 * rng.normal(size=(N, 9, nu)), 0.1 * rng.normal(size=(N, 9, nu))
    K = 0.2 * rng.normal(size=(N, nu, 9))
    sw, st = np.diag(rng.uniform(0.1, 1, 9)), np.diag(rng.uniform(0.1, 1, nu))
    L = rng.normal(size=(9, 9))
    S0 = L @ L.T
    S = propagate_covariance(A, B, K, C, sw, st, S0)
    want = S0
    for k in range(N):
        Acl = A[k] + B[k] @ K[k]
        want = Acl @ want @ Acl.T + C[k] @ st @ C[k].T + sw
        np.testing.assert_allclose(S[k + 1], want, rtol=1e-12)
    np.testing.assert_array_equal(S[0], S0)
    assert np.all(propagate_covariance(A, B, K, C, sw, st)[0] == 0.0)


def test_stationary_covariance_solves_the_lyapunov_equation():
    rng = np.random.default_rng(4)
    Acl = 0.9 * np.linalg.qr(rng.normal(size=(9, 9)))[0]  # spectral radius 0.9
    L = rng.normal(size=(9, 9))
    W = L @ L.T
    S = stationary_covariance(Acl, W)
    np.testing.assert_allclose(Acl @ S @ Acl.T + W, S, rtol=1e-10, atol=1e-12)
    assert np.all(np.linalg.eigvalsh(S) > 0)
    with pytest.raises(np.linalg.LinAlgError, match="spectral radius"):
        stationary_covariance(np.eye(9), W)  # the open loop of a double integrator


def test_executed_knots_carry_backoffs_under_plan_and_stationary(trot_stochastic):
    """sigma0 zero: Sigma_0 = 0 and the first interval's pyramids are not backed off (mu
    known: only the covariance of the state enters). plan: Sigma_0 is the plan's at the
    window's knot; stationary: it solves the Lyapunov equation of the first interval's closed
    loop at the warm start. Both back off the executed interval by more than 0.1 N."""
    _, ref = trot_stochastic
    _, zero = _solve(trot_stochastic, "zero")
    assert np.all(zero.covariance[0] == 0.0)
    np.testing.assert_allclose(zero.friction_backoffs[0], 0.0, atol=1e-12)
    mpc, plan = _solve(trot_stochastic, "plan")
    np.testing.assert_array_equal(plan.covariance[0], ref.state_covariance[K0])
    mpc_s, stat = _solve(trot_stochastic, "stationary")
    p = mpc_s.params
    # the first solve's warm start is the plan's window from the measured (pushed) state,
    # whose first interval has the plan's forces and contact points at knot K0
    A, B, C = dynamics.jacobians(
        ref.X[K0 : K0 + 1], ref.U[K0 : K0 + 1], ref.positions[K0 : K0 + 1], ref.mass, ref.dt
    )
    W = step_noise(C, p.sigma_w, p.sigma_theta_stacked(ref.n_feet))[0]
    S0 = stat.covariance[0]
    Acl = A[0] + B[0] @ stat.K[0]
    assert np.linalg.norm(Acl @ S0 @ Acl.T + W - S0) < 0.05 * np.linalg.norm(S0)
    for sol in (plan, stat):
        on = sol.active[0]
        assert sol.friction_backoffs[0][on].min() > 0.1
    assert mpc.statistics()["sigma0_fallbacks"] == 0 == mpc_s.statistics()["sigma0_fallbacks"]


def test_plan_covariance_is_required_for_sigma0_plan(trot_stochastic):
    config, ref = trot_stochastic
    bare = dataclasses.replace(ref, state_covariance=None)
    with pytest.raises(ConfigError, match="sigma0: plan needs the plan's state_covariance"):
        options = {"mode": "stochastic", "sigma0": "plan"}
        CentroidalMpc(bare, options, uncertainty=config.uncertainty)
    with pytest.raises(ConfigError, match="sigma0"):
        CentroidalMpc(ref, {"mode": "stochastic", "sigma0": "initial"})
