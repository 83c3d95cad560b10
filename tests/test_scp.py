"""Nominal SCP: certificates of returned plans, recomputed independently from the saved file."""

import dataclasses

import numpy as np
import pytest

from robust_centroidal.centroidal.problem import build_ocp, simple_guess
from robust_centroidal.centroidal.scp import ScpStatus, linearize_nominal, solve_scp
from robust_centroidal.centroidal.transcription import QpLayout
from robust_centroidal.config.planner import ConstraintParams, ScpSettings, load_config
from robust_centroidal.pipeline import plan_motion
from robust_centroidal.plans.file_format import load_plan, save_plan
from robust_centroidal.qp import QpSettings, kkt_residuals, solve_qp


@pytest.fixture(scope="module", params=["solo12_trot", "solo12_bound", "solo12_pace"])
def saved_plan(request, tmp_path_factory):
    config = load_config(request.param)
    outcome = plan_motion(config, mode="nominal")
    path = save_plan(outcome.plan, tmp_path_factory.mktemp("plans") / f"{request.param}.npz")
    return config, outcome, path


def test_converged(saved_plan):
    _, outcome, _ = saved_plan
    assert outcome.scp.status is ScpStatus.CONVERGED
    assert outcome.plan.meta["status"] == "converged"


def test_saved_plan_certificates(saved_plan):
    """Dynamics (5b), friction (5c-5d), swing forces, boundary states (5f-5g), from the file."""
    config, outcome, path = saved_plan
    data = np.load(path)
    for key in (
        "dt",
        "mass",
        "gravity",
        "mu",
        "feet",
        "com",
        "linear_momentum",
        "angular_momentum",
        "forces",
        "contact_active",
        "contact_positions",
        "meta",
    ):
        assert key in data.files
    dt, m, g = float(data["dt"]), float(data["mass"]), data["gravity"]
    c, l, k = data["com"], data["linear_momentum"], data["angular_momentum"]
    f, act, p = data["forces"], data["contact_active"], data["contact_positions"]
    # independent Euler step, written out without the package's dynamics module
    c_next = c[:-1] + l[:-1] / m * dt
    l_next = l[:-1] + (m * g + f.sum(1)) * dt
    k_next = k[:-1] + np.cross(p - c[:-1, None, :], f).sum(1) * dt
    defect = max(
        np.abs(c[1:] - c_next).max(), np.abs(l[1:] - l_next).max(), np.abs(k[1:] - k_next).max()
    )
    assert defect <= 1e-8
    mu = float(data["mu"])
    assert mu == config.constraints.mu
    fz = f[..., 2]
    tol = 1e-7
    assert np.all(fz[act] >= -tol)
    assert np.all(np.abs(f[act][:, 0]) <= mu * fz[act] + tol)
    assert np.all(np.abs(f[act][:, 1]) <= mu * fz[act] + tol)
    assert np.abs(f[~act]).max() == 0.0  # swing feet cannot push
    # start and end at rest; the CoM advances by the gait's distance
    np.testing.assert_allclose(l[[0, -1]], 0.0, atol=1e-8)
    np.testing.assert_allclose(k[[0, -1]], 0.0, atol=1e-8)
    assert c[-1, 0] - c[0, 0] == pytest.approx(config.gait.distance, abs=1e-8)
    # reachability box around every stance foot
    robot_leg = outcome.ocp.reach
    lever = np.abs(c[:-1, None, :] - p)
    assert np.all(lever[act] <= robot_leg + tol)


def test_loaded_plan_round_trip(saved_plan):
    _, outcome, path = saved_plan
    plan = load_plan(path)
    np.testing.assert_array_equal(plan.X, outcome.plan.X)
    np.testing.assert_array_equal(plan.forces, outcome.plan.forces)
    assert plan.meta["iterations"] == outcome.scp.iterations
    assert plan.meta["solve_time_s"] > 0
    assert plan.meta["version"]


def _first_qp(config, solo12):
    ocp = build_ocp(config, solo12)
    traj = simple_guess(ocp)
    lin, _ = linearize_nominal(ocp, traj)
    layout = QpLayout(ocp)
    return ocp, layout, layout.assemble(traj, lin, radius=0.05, weight=100.0)


@pytest.mark.parametrize("solver", ["piqp", "clarabel"])
def test_qp_subproblem_kkt(trot_config, solo12, solver):
    """KKT residuals of one SCP subproblem, recomputed from the returned primal-dual point."""
    _, _, qp = _first_qp(trot_config, solo12)
    res = solve_qp(qp, QpSettings(solver=solver))
    assert res.status.value == "solved"
    r = kkt_residuals(qp, res)
    scale = max(1.0, np.abs(qp.q).max())
    assert r["primal"] <= 1e-7
    assert r["stationarity"] <= 1e-6 * scale
    assert r["complementarity"] <= 1e-5


def test_backends_agree(trot_config, solo12):
    _, _, qp = _first_qp(trot_config, solo12)
    a = solve_qp(qp, QpSettings(solver="piqp"))
    b = solve_qp(qp, QpSettings(solver="clarabel"))
    obj = lambda x: 0.5 * x @ (qp.P @ x) + qp.q @ x  # noqa: E731
    assert obj(a.x) == pytest.approx(obj(b.x), rel=1e-6)


def test_sparse_qp_has_no_dense_blocks(trot_config, solo12):
    _, layout, qp = _first_qp(trot_config, solo12)
    density = qp.A.nnz / (qp.A.shape[0] * qp.A.shape[1])
    assert density < 0.01
    assert qp.G.nnz / (qp.G.shape[0] * qp.G.shape[1]) < 0.01
    assert 3000 < layout.n < 5000  # paper-sized subproblem (~4k variables)


def test_iteration_limit_is_reported(trot_config, solo12):
    config = dataclasses.replace(trot_config, scp=ScpSettings(max_iterations=1))
    result = solve_scp(build_ocp(config, solo12), settings=config.scp)
    assert result.status is ScpStatus.MAX_ITERATIONS
    assert not result.converged
    assert len(result.history) == 1 and result.history[0].qp_s > 0
    assert result.stochastic is None  # the nominal problem has no stochastic outputs


def test_infeasible_problem_is_reported(trot_config, solo12):
    """With almost no friction the CoM cannot be accelerated forward: infeasible, not wrong."""
    config = dataclasses.replace(trot_config, constraints=ConstraintParams(mu=1e-4))
    result = solve_scp(build_ocp(config, solo12), settings=config.scp)
    assert result.status in (ScpStatus.INFEASIBLE, ScpStatus.QP_FAILED)
    assert not result.converged


def test_history_is_consistent(saved_plan):
    _, outcome, _ = saved_plan
    hist = outcome.scp.history
    assert hist[-1].accepted and hist[-1].defect <= 1e-9
    assert all(h.radius > 0 and h.qp_iterations > 0 for h in hist)
    split = outcome.scp.timing_split()
    assert split["qp_s"] <= outcome.scp.solve_time_s


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_trust_region_rows_are_an_l1_penalty_on_every_knot(trot_config, solo12, sign):
    """Rows (15, 16g): |dkappa_k| - Omega <= t_k, t_k >= 0, at every knot and for both signs.

    A step of +-2 Omega on one angular-momentum axis is feasible for the trust rows when its
    slack is Omega, and infeasible when the slack is below it (the penalty, not a hard limit).
    """
    ocp, layout, qp = _first_qp(trot_config, solo12)
    omega = 0.05
    rows = layout.row_tr.ravel()
    N = layout.N
    for k in (0, N // 4, N // 2 + 1, N):
        for axis in range(3):
            x = np.zeros(qp.n)
            x[layout.ix[k, 6 + axis]] = sign * 2.0 * omega
            x[layout.it[k, axis]] = omega
            g = qp.G[rows] @ x
            assert np.all(g <= qp.g_hi[rows] + 1e-12), (k, axis)
            assert np.all(g >= qp.g_lo[rows] - 1e-12), (k, axis)
            x[layout.it[k, axis]] = 0.5 * omega
            g = qp.G[rows] @ x
            assert np.any((g > qp.g_hi[rows] + 1e-12) | (g < qp.g_lo[rows] - 1e-12)), (k, axis)
