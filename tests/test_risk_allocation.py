"""Optimized risk allocation (``uncertainty.risk_allocation: optimized``): the designated-face
constraint (12b') against the joint Boole constraint it stands for, its derivatives against
differences, the recorded split against a general optimizer, and the plans (guarantee, cost,
back-offs, `check`)."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from scipy.optimize import minimize
from scipy.spatial.transform import Rotation
from scipy.stats import norm

from robust_centroidal.centroidal.problem import friction_rows
from robust_centroidal.centroidal.symvec import symvec
from robust_centroidal.cli import main
from robust_centroidal.config.planner import load_config
from robust_centroidal.pipeline import plan_motion
from robust_centroidal.plans.file_format import load_plan, plan_to_arrays, save_plan
from robust_centroidal.stochastic import allocation as al
from robust_centroidal.stochastic import calibration as cb
from robust_centroidal.stochastic import chance

MU, RISK = 0.5, 0.1


def _case(seed: int, N: int = 4, n_f: int = 2, load: float | None = 0.42) -> dict:
    """Random gains, covariances and contact frames; mean forces whose tangential part is
    ``load`` times mu f_z in a random direction (some faces near their bound; a random load in
    [0.2, 1) per (knot, foot) if None)."""
    rng = np.random.default_rng(seed)
    M = rng.standard_normal((N + 1, 9, 9))
    Sigma = M @ np.swapaxes(M, 1, 2) * 1e-3
    K = rng.standard_normal((N, 3 * n_f, 9)) * 4.0
    R = Rotation.from_rotvec(0.2 * rng.standard_normal((N * n_f, 3))).as_matrix()
    R = R.reshape(N, n_f, 3, 3)
    fz = rng.uniform(10, 14, (N, n_f))
    angle = rng.uniform(0, 2 * np.pi, (N, n_f))
    if load is None:
        load = rng.uniform(0.2, 1.0, (N, n_f))
    tang = load * MU * fz
    f_loc = np.stack([tang * np.cos(angle), tang * np.sin(angle), fz], axis=-1)
    forces = np.einsum("kiab,kib->kia", R, f_loc)
    return dict(Sigma=Sigma, K=K, R=R, forces=forces, active=np.ones((N, n_f), bool))


def _alloc(c, Sigma=None, forces=None, mu_sigma=0.0, designated=None):
    Sigma = c["Sigma"] if Sigma is None else Sigma
    forces = c["forces"] if forces is None else forces
    form = chance.friction_backoff_form(
        c["K"], Sigma, c["R"], c["active"], MU, RISK, forces=forces, mu_sigma=mu_sigma
    )
    return al.allocated_backoffs(form, c["R"], c["active"], MU, forces, RISK, designated)


def _used(c, forces=None, mu_sigma=0.0):
    form = _alloc(c, forces=forces, mu_sigma=mu_sigma)
    return al.used_risk_of(form, c["forces"] if forces is None else forces)


@pytest.mark.parametrize("seed", range(4))
def test_the_designated_row_is_the_joint_boole_constraint_for_every_designation(seed):
    """g_d R' v + eta_d <= 0 holds iff the faces' used risks sum to at most the risk, whichever
    face is designated; its back-off is the quantile of what the other faces leave."""
    c = _case(seed, N=12, load=None)
    used = _used(c)
    inside = used.sum(axis=-1) <= RISK
    assert inside.any() and not inside.all()  # both kinds in the cases
    rows = friction_rows(MU, c["R"])
    lhs = np.einsum("kijb,kib->kij", rows, c["forces"])
    for d in range(5):
        form = _alloc(c, designated=np.full(inside.shape, d))
        others = used.sum(axis=-1) - used[..., d]
        sd_d = np.sqrt(form.var[..., d])
        expected = sd_d * norm.isf(np.clip(RISK - others, al.LINEAR_BELOW * RISK, None))
        ok = RISK - others >= al.LINEAR_BELOW * RISK
        np.testing.assert_allclose(form.eta[..., d][ok], expected[ok], rtol=1e-10)
        holds = lhs[..., d] + form.eta[..., d] <= 1e-12
        np.testing.assert_array_equal(holds, inside)
        # the other faces: a trust box of the step, satisfied at the point itself
        assert np.all(np.delete(lhs + form.eta, d, axis=-1) <= 1e-12)


@pytest.mark.parametrize("seed", range(3))
def test_no_face_grows_past_the_risk_the_designated_face_has(seed):
    """The trust box of a face that is not designated lets the risk it uses grow by at most
    the risk left to the designated face (``r = risk - sum_{l != d} u_l``; none where the
    others already use it all), still at most RISK_GROWTH-fold or to the floor, and it holds
    at the point itself."""
    c = _case(seed, N=12, load=None)
    form = _alloc(c)
    used = _used(c)
    k, i = np.indices(form.designated.shape)
    own = np.zeros(used.shape, bool)
    own[k, i, form.designated] = True
    left = RISK - np.where(own, 0.0, used).sum(axis=-1, keepdims=True)
    assert (left > 0).any() and (left < used.max(axis=-1, keepdims=True)).any()
    sd = np.sqrt(form.var)
    bound = norm.sf(form.eta / sd)  # the risk a face uses at its row's bound
    grow = np.maximum(al.RISK_GROWTH * used, al.RISK_FLOOR * RISK)
    allowed = np.maximum(np.minimum(grow, used + np.maximum(left, 0.0)), used)
    assert np.all((bound <= allowed * (1 + 1e-9) + 1e-300)[~own])
    rows = friction_rows(MU, c["R"])
    lhs = np.einsum("kijb,kib->kij", rows, c["forces"])
    assert np.all((lhs + form.eta)[~own] <= 1e-12)


@pytest.mark.parametrize("mu_sigma", [0.0, 0.05])
def test_allocated_backoff_derivatives_against_central_differences(mu_sigma):
    """d eta_d / d Sigma (E and the weighted G) and d eta_d / d v of the designated faces against
    differences, with the designation held; d^2 eta_d / d v^2 (through the margins) against
    differences of the gradient where the floor is known."""
    c = _case(7, load=0.35)
    rng = np.random.default_rng(8)
    form = _alloc(c, mu_sigma=mu_sigma)
    d = form.designated
    N = c["K"].shape[0]
    M = rng.standard_normal((N + 1, 9, 9))
    dS = (M + np.swapaxes(M, 1, 2)) * 1e-4
    dv = rng.standard_normal(c["forces"].shape)
    h = 1e-4

    def eta(S=None, v=None):
        return _alloc(c, Sigma=S, forces=v, mu_sigma=mu_sigma, designated=d).eta

    S0, v0 = c["Sigma"], c["forces"]
    own = np.zeros(form.eta.shape, bool)  # the other faces' trust rows carry no derivative
    own[(*np.indices(d.shape), d)] = True
    fd_s = np.where(own, eta(S=S0 + h * dS) - eta(S=S0 - h * dS), 0.0) / (2 * h)
    fd_v = np.where(own, eta(v=v0 + h * dv) - eta(v=v0 - h * dv), 0.0) / (2 * h)
    lin_s = np.einsum("kijs,ks->kij", form.sigma_gradient(), symvec(dS[:N]))
    lin_v = np.einsum("kijb,kib->kij", form.force_gradient(), dv)
    scale = np.abs(form.eta).max()
    np.testing.assert_allclose(lin_s, fd_s, rtol=1e-5, atol=1e-8 * scale)
    np.testing.assert_allclose(lin_v, fd_v, rtol=1e-5, atol=1e-8 * scale)
    w = rng.random(form.eta.shape)
    G = form.sigma_weight(w)
    np.testing.assert_allclose(np.einsum("kab,kab->", G, dS[:N]), np.sum(w * lin_s), rtol=1e-9)
    if mu_sigma == 0.0:
        grad = lambda v: _alloc(c, forces=v, designated=d).force_gradient()  # noqa: E731
        fd_h = (grad(v0 + h * dv) - grad(v0 - h * dv)) / (2 * h)
        lin_h = np.einsum("kijab,kib->kija", form.force_hessian(), dv)
        np.testing.assert_allclose(lin_h, fd_h, rtol=1e-5, atol=1e-8 * np.abs(fd_h).max())


def test_spread_allocation_is_the_least_total_backoff():
    """Against SLSQP on min sum_j sd_j Phi^-1(1 - eps_j), eps_j >= used_j, sum_j eps_j <= risk."""
    rng = np.random.default_rng(3)
    used = np.array([[0.03, 1e-4, 2e-6, 0.01, 1e-9], [0.0, 0.0, 0.0, 0.0, 0.0]])
    sd = np.abs(rng.normal(1.0, 0.4, used.shape))
    eps = al.spread_allocation(used, sd, RISK)
    assert np.all(eps >= np.clip(used, al.MIN_FACE_RISK, None)) and np.all(eps.sum(-1) <= RISK)
    for j in range(used.shape[0]):
        lo = np.clip(used[j], 1e-9, None)
        res = minimize(
            lambda e, s=sd[j]: np.sum(s * norm.isf(e)),
            np.full(5, RISK / 5),
            bounds=[(b, 0.5) for b in lo],
            constraints=[{"type": "ineq", "fun": lambda e: RISK - e.sum()}],
            method="SLSQP",
            options={"ftol": 1e-14, "maxiter": 500},
        )
        ours = np.sum(sd[j] * norm.isf(eps[j]))
        assert ours <= res.fun + 1e-7, (ours, res.fun)
    full = al.spread_allocation(np.array([[0.06, 0.05, 0.0, 0.0, 0.0]]), np.ones((1, 5)), RISK)
    np.testing.assert_allclose(full.sum(), RISK, rtol=1e-12)  # used over the budget: scaled


def _optimized(name: str):
    config = load_config(name)
    unc = {**config.sections["uncertainty"], "risk_allocation": "optimized"}
    config = dataclasses.replace(config, sections={**config.sections, "uncertainty": unc})
    return plan_motion(config, "stochastic")


@pytest.fixture(scope="module", params=["solo12_trot", "solo12_bound"])
def pair(request):
    """(uniform, optimized) stochastic planning outcomes of a shipped gait."""
    return plan_motion(load_config(request.param), "stochastic"), _optimized(request.param)


def test_optimized_plans_keep_the_guarantee_and_cost_less(pair):
    uniform, optimized = pair
    assert optimized.scp.converged, optimized.scp.message
    plan = optimized.plan
    assert plan.meta["cost"] < uniform.plan.meta["cost"]
    act = plan.contact_active
    eps = plan.stochastic["risk_per_face"]
    assert np.all(eps[act].sum(axis=-1) <= RISK + 1e-15) and eps[act].min() > 0
    assert eps[act].sum(axis=-1).max() >= RISK * (1 - 1e-9)  # the whole budget is spent
    eta = plan.stochastic["friction_backoffs"]  # the recorded split's back-offs (12b)
    rows = friction_rows(plan.mu, optimized.ocp.orientations)
    lhs = np.einsum("kijb,kib->kij", rows, plan.forces)
    assert np.max((lhs + eta)[act]) <= 1e-6
    model = cb.closed_loop_model(plan)
    assert model.allocation == "plan"
    bound = cb.linearized_violation_bound(model, cb.linearized_covariance(model))
    assert bound[act].max() <= RISK + 1e-6  # the joint Boole constraint, tight where it binds
    assert bound[act].max() >= RISK - 1e-6 or plan.meta["cost"] < uniform.plan.meta["cost"]


def test_check_of_an_optimized_plan_against_its_allocation(pair, tmp_path, capsys):
    """`check --json`: the worst per-foot rate is within Monte Carlo error of the risk at most
    (not exceeded) and at least half of it; the rates per (knot, foot) against the allocated
    risk; an old plan file without risk_per_face and mu_sigma checks as uniform."""
    _, optimized = pair
    path = save_plan(optimized.plan, tmp_path / "ora.npz")
    code = main(["check", str(path), "--samples", "2000", "--seed", "3", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == 0 and out["exceeded"] is False and out["allocation"] == "plan"
    worst = max(f["worst_rate"] for f in out["feet"])
    assert 0.5 * RISK <= worst and min(f["worst_lower"] for f in out["feet"]) <= RISK
    for foot in out["feet"]:
        assert foot["allocated_at_worst"] <= RISK + 1e-15
    allocated = out["per_knot"]["allocated"][optimized.plan.feet[0]]
    assert max(allocated) <= RISK + 1e-15
    # the pooled rate of the pairs at their budget: the mean of their rates (recomputed from the
    # per-knot series), and where the plan spends its whole risk its interval holds the risk
    # (the linearization is exact to Monte Carlo error: the worst knot's excess is the maximum's)
    per = out["per_knot"]
    feet = optimized.plan.feet
    rate, lin, alloc = (
        np.array([[np.nan if x is None else x for x in per[key][f]] for f in feet]).T
        for key in ("rate", "linear_bound", "allocated")
    )
    mask = optimized.plan.contact_active & (lin >= cb.BUDGET_SHARE * alloc)
    pooled = out["at_budget"]
    assert pooled["pairs"] == int(mask.sum())
    if mask.any():
        np.testing.assert_allclose(pooled["rate"], rate[mask].mean(), rtol=1e-12)
        lo, hi = pooled["interval"]
        assert lo <= pooled["linear_bound"] <= hi and lo <= RISK <= hi
    else:
        assert pooled["rate"] is None
    arrays = plan_to_arrays(optimized.plan)
    for key in ("risk_per_face", "mu_sigma"):
        del arrays[key]
    np.savez(tmp_path / "old.npz", **arrays)
    old = cb.closed_loop_model(load_plan(tmp_path / "old.npz"))
    assert old.allocation == "uniform" and old.face_risk is None and old.mu_sigma == 0.0


def test_backoff_of_the_binding_faces_is_smaller(pair):
    """Summed over the stance (knot, foot) pairs, the back-off of each pyramid's most used face
    (the one the plan pays for) is smaller with the optimized split."""
    sums = []
    for outcome in pair:
        plan = outcome.plan
        eta, eps = plan.stochastic["friction_backoffs"], plan.stochastic["risk_per_face"]
        sd = np.where(eta > 0, eta / norm.isf(eps), 0.0)
        rows = friction_rows(plan.mu, outcome.ocp.orientations)
        margins = -np.einsum("kijb,kib->kij", rows, plan.forces)
        most = np.argmax(al.used_risk(margins, sd), axis=-1)
        k, i = np.nonzero(plan.contact_active)
        sums.append(eta[k, i, most[k, i]].sum())
    assert sums[1] < sums[0]


def test_shipped_risk_allocation_spec():
    """Three planners (nominal, stochastic, stochastic_ora) x trot, bound x flat, debris under
    the joint PD, 100 trials per cell; stochastic_ora is the stochastic planner with the
    optimized allocation, its only difference."""
    from robust_centroidal.campaign.spec import load_campaign_spec

    spec = load_campaign_spec("risk_allocation")
    assert [p.name for p in spec.planners] == ["nominal", "stochastic", "stochastic_ora"]
    assert [c.name for c in spec.controllers] == ["pd"]
    assert spec.scenarios == ("flat", "debris") and spec.trials == 100
    assert len(spec.cells()) == 2 * 3 * 2
    for gait in spec.gaits:
        configs = {p.name: spec.planner_config(gait, p) for p in spec.planners}
        ora, sto = configs["stochastic_ora"].uncertainty, configs["stochastic"].uncertainty
        assert ora.risk_allocation == "optimized" and sto.risk_allocation == "uniform"
        assert {**ora.to_dict(), "risk_allocation": "uniform"} == sto.to_dict()


def test_shipped_risk_allocation_loop_spec():
    """nominal+wbc, stochastic+wbc_robust and stochastic_ora+wbc_robust x trot, bound x flat,
    debris; both stochastic planners model the floor's friction, the allocation is their only
    difference."""
    from robust_centroidal.campaign.spec import load_campaign_spec

    spec = load_campaign_spec("risk_allocation_loop")
    arms = sorted({(c.planner.name, c.controller.name) for c in spec.cells()})
    assert arms == [
        ("nominal", "wbc"),
        ("stochastic", "wbc_robust"),
        ("stochastic_ora", "wbc_robust"),
    ]
    assert len(spec.cells()) == 2 * 3 * 2 and spec.seed == 5150
    for gait in spec.gaits:
        configs = {p.name: spec.planner_config(gait, p) for p in spec.planners}
        ora, sto = configs["stochastic_ora"].uncertainty, configs["stochastic"].uncertainty
        assert ora.risk_allocation == "optimized" and sto.risk_allocation == "uniform"
        assert sto.mu_sigma == 0.05
        assert {**ora.to_dict(), "risk_allocation": "uniform"} == sto.to_dict()
