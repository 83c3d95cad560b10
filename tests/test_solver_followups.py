"""SCP globalization and stochastic solver follow-ups: the second-order correction of rejected
steps (the A1 trot behind its whole-body warm start)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from robust_centroidal.config import load_config
from robust_centroidal.contact.gaits import make_contact_plan
from robust_centroidal.problem import Trajectory, build_ocp, simple_guess
from robust_centroidal.qp import QpStatus, solve_qp
from robust_centroidal.robot import load_robot
from robust_centroidal.scp import (
    constraint_violation,
    linearize_nominal,
    second_order_correction,
)
from robust_centroidal.stochastic import (
    StochasticLinearizer,
    solve_stochastic,
    stochastic_model_from_config,
)
from robust_centroidal.transcription import QpLayout


def _cycles(name: str, n_steps: int):
    config = load_config(name)
    return dataclasses.replace(config, gait=dataclasses.replace(config.gait, n_steps=n_steps))


def _with_uncertainty(config, **changes):
    extra = dict(config.extra)
    extra["uncertainty"] = {**extra.get("uncertainty", {}), **changes}
    return dataclasses.replace(config, extra=extra)


@pytest.mark.parametrize("frozen_backoffs", [False, True])
def test_second_order_correction_removes_the_remainder_of_a_step(frozen_backoffs):
    """The full QP step from the simple guess leaves a second-order dynamics defect (the
    dynamics are bilinear) and, with frozen back-offs, the change of the back-offs along the
    step as violation; the corrected step, from the same iterate with the candidate's defects
    and back-offs in its constraints, leaves a third-order defect and a much smaller violation."""
    config = _cycles("solo12_trot", 1)
    robot = load_robot(config.robot)
    params = stochastic_model_from_config(config)
    ocp = build_ocp(
        config, robot, make_contact_plan(config.gait, robot.feet0, robot.feet), stochastic=params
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
    soc, lin_s = step(second_order_correction(lin, lin_c))
    d_z, d_c, d_s = (np.abs(ln.defects).max() for ln in (lin, lin_c, lin_s))
    assert d_c < 0.1 * d_z  # the step removes the first-order defect
    # the corrected step its second-order remainder (measured: 45x smaller nominal, 9x with
    # frozen back-offs, where the correction also moves the step to absorb their change)
    assert d_s < 0.2 * d_c
    v_c, v_s = constraint_violation(ocp, cand, lin_c), constraint_violation(ocp, soc, lin_s)
    if frozen_backoffs:
        assert v_c > 1.0  # N: the back-offs moved along the step
        assert v_s < 0.1 * v_c
    else:
        assert v_c == v_s == 0.0  # linear rows: the QP meets them exactly
    # the correction only moves the step by its remainder: small next to the step itself
    assert np.abs(soc.U - cand.U).max() < 0.05 * np.abs(cand.U - z.U).max()


def _a1_behind_warm_start(n_steps: int, **uncertainty):
    """The A1 trot's stochastic SCP as the whole-body pipeline poses it: tracking the DDP warm
    start's centroidal states, started from them."""
    from robust_centroidal.wholebody.settings import wholebody_options
    from robust_centroidal.wholebody.solver import solve_warm_start

    config = _with_uncertainty(_cycles("a1_trot", n_steps), **uncertainty)
    robot = load_robot(config.robot)
    contacts = make_contact_plan(config.gait, robot.feet0, robot.feet)
    opts = wholebody_options(config)
    warm = solve_warm_start(robot, contacts, opts.weights, opts.settings)
    params = stochastic_model_from_config(config)
    ocp = build_ocp(config, robot, contacts, X_ref=warm.X, stochastic=params)
    guess = Trajectory(X=warm.X.copy(), U=warm.forces.reshape(warm.forces.shape[0], -1))
    return ocp, solve_stochastic(ocp, guess, config, params), config


@pytest.mark.integration
def test_a1_trot_behind_the_whole_body_warm_start_converges_to_the_lifted_kkt_point():
    """Two A1 trot cycles behind their whole-body warm start: the first exact steps are full
    steps that the merit rejects for their second-order dynamics defect (penalty weight ~1e6);
    without their correction three rejections left the damping at 6.4 and the SCP stopped at
    max_iterations (violation -14 % per iteration). Corrected, it converges well inside the
    shipped budget, to the KKT point of the lifted reference."""
    ocp, adj, config = _a1_behind_warm_start(2)
    assert adj.converged, adj.message
    assert any(h.second_order for h in adj.history)
    assert adj.iterations <= config.scp.max_iterations // 2
    assert adj.history[-1].correction_gap <= config.scp.cost_tol
    _, lif, _ = _a1_behind_warm_start(2, exact_method="lifted")
    assert lif.converged, lif.message
    c_adj, c_lif = ocp.cost(adj.trajectory), ocp.cost(lif.trajectory)
    assert abs(c_adj - c_lif) <= 1e-6 * abs(c_lif)
    rows = QpLayout(ocp).row_fric
    z_adj, z_lif = adj.duals[rows], lif.duals[rows]
    np.testing.assert_array_equal(z_adj > 1e-3 * z_adj.max(), z_lif > 1e-3 * z_lif.max())
