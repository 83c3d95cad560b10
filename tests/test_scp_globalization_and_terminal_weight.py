"""SCP globalization and stochastic solver follow-ups: the second-order correction of rejected
steps (the A1 trot behind its whole-body warm start) and the stationary LQR terminal weight of
the final stance at rest (the Solo12 pace)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from robust_centroidal.centroidal import dynamics
from robust_centroidal.centroidal.problem import Trajectory, build_ocp, friction_rows, simple_guess
from robust_centroidal.centroidal.scp import (
    constraint_violation,
    linearize_nominal,
    second_order_correction,
)
from robust_centroidal.centroidal.transcription import QpLayout
from robust_centroidal.cli import main
from robust_centroidal.config.planner import load_config
from robust_centroidal.contact.gaits import make_contact_plan
from robust_centroidal.plans.file_format import load_plan
from robust_centroidal.qp import QpStatus, solve_qp
from robust_centroidal.robot.model import load_robot
from robust_centroidal.stochastic import (
    StochasticLinearizer,
    final_stance_weight,
    lqr_gains,
    solve_stochastic,
    stationary_terminal_weight,
)
from robust_centroidal.stochastic.chance import friction_backoffs
from robust_centroidal.stochastic.covariance import propagate_covariance


def _cycles(name: str, n_steps: int):
    config = load_config(name)
    return dataclasses.replace(config, gait=dataclasses.replace(config.gait, n_steps=n_steps))


def _with_uncertainty(config, **changes):
    extra = dict(config.sections)
    extra["uncertainty"] = {**extra.get("uncertainty", {}), **changes}
    return dataclasses.replace(config, sections=extra)


@pytest.mark.parametrize("frozen_backoffs", [False, True])
def test_second_order_correction_removes_the_remainder_of_a_step(frozen_backoffs):
    """The full QP step from the simple guess leaves a second-order dynamics defect (the
    dynamics are bilinear) and, with frozen back-offs, the change of the back-offs along the
    step as violation; the corrected step, from the same iterate with the candidate's defects
    and back-offs in its constraints, leaves a third-order defect and a much smaller violation."""
    config = _cycles("solo12_trot", 1)
    robot = load_robot(config.robot)
    params = config.uncertainty
    ocp = build_ocp(
        config, robot, make_contact_plan(config.gait, robot.feet0, robot.feet), uncertainty=params
    )
    linearize = (
        StochasticLinearizer(ocp, params, exact=False) if frozen_backoffs else linearize_nominal
    )
    z = simple_guess(ocp)
    layout = QpLayout(ocp)
    settings = config.scp

    def step(lin):
        res = solve_qp(layout.assemble(z, lin, settings.trust_radius, settings.trust_weight))
        assert res.status is QpStatus.SOLVED
        cand = layout.unpack(z, res.x)[0]
        return cand, linearize(ocp, cand)[0]

    lin = linearize(ocp, z)[0]
    cand, lin_c = step(lin)
    soc, lin_s = step(second_order_correction(lin, lin_c, z, cand))
    d_z, d_c, d_s = (np.abs(ln.defects).max() for ln in (lin, lin_c, lin_s))
    assert d_c < 0.1 * d_z  # the step removes the first-order defect
    # the corrected step its second-order remainder (measured: 45x smaller nominal, 34x with
    # frozen back-offs, where the correction also moves the step to absorb their change)
    assert d_s < 0.2 * d_c
    v_c, v_s = constraint_violation(ocp, cand, lin_c), constraint_violation(ocp, soc, lin_s)
    if frozen_backoffs:
        assert v_c > 0.1  # N: the back-offs moved along the step
        assert v_s < 0.1 * v_c
    else:
        assert v_c == v_s == 0.0  # linear rows: the QP meets them exactly
    # the correction only moves the step by its remainder: small next to the step itself
    assert np.abs(soc.U - cand.U).max() < 0.05 * np.abs(cand.U - z.U).max()


@pytest.mark.parametrize("allocate", [False, True])
def test_second_order_correction_rows_give_the_candidate_value_at_the_rejected_step(allocate):
    """Where the back-offs depend on the mean forces themselves (the floor's mu uncertainty, or
    the optimized allocation's (12b')), the friction rows carry that derivative ``J``. The
    corrected rows are the constraint at the candidate continued to first order,
    ``c(z + d) + grad c(z) (d' - d)``: at ``d' = d`` (the rejected step) they must give the
    candidate's value ``g R' f(z + d) + eta(z + d)`` exactly, ``J d`` not counted twice."""
    config = _with_uncertainty(_cycles("solo12_trot", 1), mu_sigma=0.05)
    robot = load_robot(config.robot)
    params = config.uncertainty
    ocp = build_ocp(
        config, robot, make_contact_plan(config.gait, robot.feet0, robot.feet), uncertainty=params
    )
    linearize = StochasticLinearizer(ocp, params, exact=True, lifted=False, allocate=allocate)
    z = simple_guess(ocp)
    layout = QpLayout(ocp)
    radius, weight = config.scp.trust_radius, config.scp.trust_weight
    lin = linearize(ocp, z)[0]
    assert lin.eta_f_force is not None and np.abs(lin.eta_f_force).max() > 0
    res = solve_qp(layout.assemble(z, lin, radius, weight))
    assert res.status is QpStatus.SOLVED
    cand = layout.unpack(z, res.x)[0]
    lin_c = linearize(ocp, cand)[0]
    qp = layout.assemble(z, second_order_correction(lin, lin_c, z, cand), radius, weight)
    n_fric = 5 * layout.n_act
    rows = (qp.G @ res.x)[:n_fric] - qp.g_hi[:n_fric]  # row value at d' = d, [n_act * 5]
    k, i = layout.act_k, layout.act_i
    on = ocp.active[k, i]
    GR = friction_rows(ocp.mu, ocp.orientations[k, i])
    at_candidate = np.einsum("nfb,nb->nf", GR, cand.forces[k, i]) + lin_c.eta_f[k, i]
    step_term = np.abs(
        np.einsum("nfb,nb->nf", lin.eta_f_force[k, i], (cand.forces - z.forces)[k, i])
    )
    assert step_term[on].max() > 1e-3  # N: the double count would show
    np.testing.assert_allclose(rows.reshape(-1, 5)[on], at_candidate[on], rtol=0, atol=1e-8)


def _a1_behind_warm_start(n_steps: int, **uncertainty):
    """The A1 trot's stochastic SCP as the whole-body pipeline poses it: tracking the DDP warm
    start's centroidal states, started from them."""
    from robust_centroidal.wholebody.solver import solve_warm_start

    config = _with_uncertainty(_cycles("a1_trot", n_steps), **uncertainty)
    robot = load_robot(config.robot)
    contacts = make_contact_plan(config.gait, robot.feet0, robot.feet)
    opts = config.wholebody
    warm = solve_warm_start(robot, contacts, opts.weights, opts.settings)
    params = config.uncertainty
    ocp = build_ocp(config, robot, contacts, X_ref=warm.X, uncertainty=params)
    guess = Trajectory(X=warm.X.copy(), U=warm.forces.reshape(warm.forces.shape[0], -1))
    return ocp, solve_stochastic(ocp, guess, config, params), config


@pytest.mark.integration
@pytest.mark.parametrize("n_steps", [1, pytest.param(2, marks=pytest.mark.slow), 4])
def test_a1_trot_behind_the_whole_body_warm_start_converges_to_the_lifted_kkt_point(n_steps):
    """The A1 trot behind its whole-body warm start (4 cycles: as shipped): the first exact
    steps are full steps that the merit rejects for their second-order dynamics defect (penalty
    weight ~1e6); without their correction three rejections left the damping at 6.4 and the SCP
    stopped at max_iterations (violation -14 % per iteration). On one cycle the first exact
    steps even predict a merit increase, and their corrections (merit -1.3) pass only against
    their own model (before: max_iterations). Corrected, it converges well inside the shipped
    budget, to the KKT point of the lifted reference."""
    ocp, adj, config = _a1_behind_warm_start(n_steps)
    assert adj.converged, adj.message
    assert adj.iterations <= config.scp.max_iterations // 2
    assert adj.history[-1].correction_gap <= config.scp.cost_tol
    if n_steps == 4:  # the lifted reference costs seconds on the full gait
        return
    _, lif, _ = _a1_behind_warm_start(n_steps, exact_method="lifted")
    assert lif.converged, lif.message
    c_adj, c_lif = ocp.cost(adj.trajectory), ocp.cost(lif.trajectory)
    assert abs(c_adj - c_lif) <= 1e-6 * abs(c_lif)
    rows = QpLayout(ocp).row_fric
    z_adj, z_lif = adj.duals[rows], lif.duals[rows]
    np.testing.assert_array_equal(z_adj > 1e-3 * z_adj.max(), z_lif > 1e-3 * z_lif.max())


def _rest_jacobians_by_differences(ocp, feet):
    """A, B [1, 9, ...] of (5b) at rest in the final stance by central differences of
    ``dynamics.step`` (the feet ``feet`` carry m g equally)."""
    x = ocp.x_final.copy()
    u = np.zeros((ocp.n_feet, 3))
    u[feet] = -ocp.mass * ocp.gravity / feet.sum()
    u = u.ravel()
    p = ocp.positions[-1]

    def f(x_, u_):
        return dynamics.step(x_[None], u_[None], p[None], ocp.mass, ocp.dt, ocp.gravity)[0]

    h = 1e-6
    A = np.stack([(f(x + h * e, u) - f(x - h * e, u)) / (2 * h) for e in np.eye(9)], axis=1)
    B = np.stack([(f(x, u + h * e) - f(x, u - h * e)) / (2 * h) for e in np.eye(u.size)], axis=1)
    return A[None], B[None]


def test_final_stance_weight_is_the_riccati_solution_of_standing_still():
    """The stationary terminal weight solves the discrete algebraic Riccati equation of the
    final stance at rest (Jacobians by differences of the dynamics), whatever the iterate; the
    last-interval linearization of the pace's simple guess (a 34 m g lateral impulse) gives a
    different, much stiffer weight, and gains about six times those of the middle of the gait."""
    config = load_config("solo12_pace")
    robot = load_robot(config.robot)
    params = config.uncertainty
    ocp = build_ocp(
        config, robot, make_contact_plan(config.gait, robot.feet0, robot.feet), uncertainty=params
    )
    Q, R = params.lqr_weights(ocp.n_feet)
    feet = ocp.active[-1]
    P = final_stance_weight(
        ocp.x_final[:3], ocp.positions[-1], feet, ocp.mass, ocp.gravity, ocp.dt, Q, R
    )
    A, B = _rest_jacobians_by_differences(ocp, feet)
    A, B = A[0], B[0][:, np.repeat(feet, 3)]
    Rf = R[np.ix_(np.repeat(feet, 3), np.repeat(feet, 3))]
    BPB = Rf + B.T @ P @ B
    residual = A.T @ P @ A - P + Q - A.T @ P @ B @ np.linalg.solve(BPB, B.T @ P @ A)
    assert np.abs(residual).max() <= 1e-8 * np.abs(P).max()
    K = -np.linalg.solve(BPB, B.T @ P @ A)
    assert np.abs(np.linalg.eigvals(A + B @ K)).max() < 1.0  # it holds the stance
    # the guess's last interval is far from rest: its weight and the gains it gives differ
    guess = simple_guess(ocp)
    Ag, Bg, Cg = dynamics.jacobians(guess.X[:-1], guess.U, ocp.positions, ocp.mass, ocp.dt)
    P_guess = stationary_terminal_weight(Ag, Bg, ocp.active, Q, R)
    assert np.abs(P_guess - P).max() > 0.5 * np.abs(P).max()
    K_now = lqr_gains(Ag, Bg, ocp.active, Q, R, P)
    K_old = lqr_gains(Ag, Bg, ocp.active, Q, R, P_guess)
    N = ocp.n_knots
    mid = np.abs(K_now[N // 2]).max()
    assert np.abs(K_old[-1]).max() > 4.0 * mid
    assert np.abs(K_now[-1]).max() < 2.0 * mid
    # ... and with them friction back-offs that no pair of stance feet can carry: on the last
    # ten knots the pyramids need normal forces eta / mu summing to more than the weight
    St = params.sigma_theta_stacked(ocp.n_feet)
    for K, infeasible in ((K_old, True), (K_now, False)):
        Sigma = propagate_covariance(Ag, Bg, K, Cg, params.sigma_w, St)
        eta = friction_backoffs(
            K, Sigma, ocp.orientations, ocp.active, ocp.mu, params.friction_risk
        )
        need = (eta.max(axis=2) / ocp.mu).sum(axis=1)[-10:]  # [10] N
        weight = -ocp.mass * ocp.gravity[2]
        assert np.all(need > weight) == infeasible


def test_the_shipped_solo12_pace_plans_stochastic(tmp_path):
    """`plan --config solo12_pace --mode stochastic` converges as shipped (stationary LQR
    terminal weight; its first QP was infeasible with the weight of the last interval), with
    the gains at full strength to the end and every stance foot inside its backed-off pyramid."""
    out = tmp_path / "pace.npz"
    assert main(["plan", "--config", "solo12_pace", "--mode", "stochastic", "--out", str(out)]) == 0
    plan = load_plan(out)
    assert plan.meta["status"] == "converged"
    assert plan.meta["config"]["uncertainty"]["lqr_terminal"] == "stationary"
    norms = np.linalg.norm(plan.stochastic["feedback_gains"], axis=(1, 2))
    assert norms[-1] >= 0.8 * np.median(norms)
    config = load_config("solo12_pace")
    robot = load_robot(config.robot)
    contacts = make_contact_plan(config.gait, robot.feet0, robot.feet)
    np.testing.assert_array_equal(contacts.active, plan.contact_active)
    k, i = np.nonzero(plan.contact_active)
    g = np.einsum(
        "nfb,nb->nf", friction_rows(plan.mu, contacts.orientations[k, i]), plan.forces[k, i]
    )
    assert np.all(g + plan.stochastic["friction_backoffs"][k, i] <= 1e-6)


@pytest.mark.slow
def test_adjoint_and_lifted_agree_on_the_shipped_pace():
    """Two cycles of the shipped pace (stationary terminal weight): the adjoint form and the
    lifted reference reach the same KKT point (cost, forces, states, strongly active rows).
    Both solved to cost_tol 1e-8: at the shipped 1e-6 (1.6 on a cost of 1.6e6) the lifted run
    stops with a lateral force 1.2e-3 N off, a change of the cost of 1.4e-6 (force_y weight 1)."""
    from robust_centroidal.pipeline import plan_motion

    base = _cycles("solo12_pace", 2)
    assert base.sections["uncertainty"]["lqr_terminal"] == "stationary"
    base = dataclasses.replace(base, scp=dataclasses.replace(base.scp, cost_tol=1e-8))
    out = {
        m: plan_motion(_with_uncertainty(base, exact_method=m), "stochastic")
        for m in ("adjoint", "lifted")
    }
    adj, lif = out["adjoint"].scp, out["lifted"].scp
    assert adj.converged and lif.converged, (adj.message, lif.message)
    ocp = out["adjoint"].ocp
    c_adj, c_lif = ocp.cost(adj.trajectory), ocp.cost(lif.trajectory)
    assert abs(c_adj - c_lif) <= 1e-8 * abs(c_lif)
    np.testing.assert_allclose(adj.trajectory.U, lif.trajectory.U, atol=1e-3)
    np.testing.assert_allclose(adj.trajectory.X, lif.trajectory.X, atol=1e-4)
    rows = QpLayout(ocp).row_fric
    z_adj, z_lif = adj.duals[rows], lif.duals[rows]
    np.testing.assert_array_equal(z_adj > 1e-3 * z_adj.max(), z_lif > 1e-3 * z_lif.max())
    assert adj.history[-1].correction_gap <= base.scp.cost_tol
