"""The whole-body alternation (paper Fig. 1) through the pipeline and the plan file."""

import json

import numpy as np
import pytest

from robust_centroidal.centroidal.problem import Trajectory, build_ocp, simple_guess
from robust_centroidal.config.planner import config_from_dict, load_config
from robust_centroidal.errors import ConfigError
from robust_centroidal.pipeline import plan_motion


@pytest.fixture(scope="module")
def trot_wb(wb_plan_file):
    """(exit code, file) of ``plan --config solo12_trot --mode stochastic --whole-body``."""
    return wb_plan_file


@pytest.mark.slow
def test_whole_body_plan_file(trot_wb, solo12):
    rc, path = trot_wb
    assert rc == 0
    data = np.load(path)
    N = data["forces"].shape[0]
    model = solo12.model
    assert data["q"].shape == (N + 1, model.nq)
    assert data["v"].shape == (N + 1, model.nv)
    assert data["tau"].shape == (N, model.nv - 6)
    assert data["wholebody_forces"].shape == (N, 4, 3)
    meta = json.loads(str(data["meta"]))
    wb = meta["wholebody"]
    assert wb["warm_start"]["status"] == "converged"
    assert wb["tracking"]["status"] == "converged"
    assert meta["status"] == "converged"
    assert wb["consensus"]["com_rms"] <= 5e-3  # CoM consensus between whole body and SCP


@pytest.mark.slow
def test_momentum_of_q_v_matches_plan(trot_wb, solo12):
    """Centroidal momentum recomputed with Pinocchio's centroidal map from q, v."""
    import pinocchio as pin

    _, path = trot_wb
    data = np.load(path)
    model = solo12.model
    pdata = model.createData()
    q, v = data["q"], data["v"]
    X_scp = np.hstack([data["com"], data["linear_momentum"], data["angular_momentum"]])
    err = []
    for k in range(q.shape[0]):
        Ag = pin.computeCentroidalMap(model, pdata, q[k])
        h = Ag @ v[k]
        com = pin.centerOfMass(model, pdata, q[k])
        err.append(np.concatenate([com, h]) - X_scp[k])
        np.testing.assert_allclose(
            np.concatenate([com, h]), data["wholebody_centroidal"][k], atol=1e-9
        )
    err = np.array(err)
    rms = np.sqrt(np.mean(err**2, axis=0))  # per component, over knots
    # stated tolerances: CoM 5 mm, linear momentum 0.05 kg m/s, angular momentum 0.01 kg m^2/s
    assert np.linalg.norm(rms[:3]) <= 5e-3
    assert np.linalg.norm(rms[3:6]) <= 5e-2
    assert np.linalg.norm(rms[6:]) <= 1e-2


@pytest.mark.slow
def test_feet_of_whole_body_motion(trot_wb, solo12):
    """Swing feet clear the ground; stance feet stay on their contact points."""
    import pinocchio as pin

    _, path = trot_wb
    data = np.load(path)
    model = solo12.model
    pdata = model.createData()
    act = data["contact_active"]
    P = data["contact_positions"]
    feet = [model.getFrameId(f) for f in solo12.feet]
    height = np.zeros(act.shape)
    drift = []
    for k in range(act.shape[0]):
        pin.framesForwardKinematics(model, pdata, data["q"][k])
        for i, fid in enumerate(feet):
            pos = pdata.oMf[fid].translation
            height[k, i] = pos[2]
            if act[k, i] and (k == 0 or act[k - 1, i]):
                drift.append(np.linalg.norm(pos - P[k, i]))
    assert max(drift) <= 5e-3
    swing_apex = [height[~act[:, i], i].max() for i in range(4)]
    assert min(swing_apex) >= 0.05  # half the 0.1 m step height


@pytest.mark.slow
def test_warm_start_improves_starting_defect(solo12):
    from robust_centroidal.wholebody import solve_warm_start

    config = load_config("solo12_trot")
    ocp = build_ocp(config, solo12)
    plan = ocp.contact_plan
    warm = solve_warm_start(solo12, plan)
    guess = Trajectory(X=warm.X, U=warm.forces.reshape(plan.n_knots, -1))
    simple = simple_guess(ocp)
    assert np.abs(ocp.defects(guess)).max() < np.abs(ocp.defects(simple)).max()


@pytest.mark.slow
def test_scp_reference_option():
    """With the gait's reference the SCP is decoupled from the DDP motion (and says so)."""
    config = config_from_dict(
        {"gait": {"n_steps": 1}, "wholebody": {"scp_reference": "gait"}}, name="short"
    )
    outcome = plan_motion(config, "nominal", whole_body=True)
    assert outcome.converged
    assert outcome.plan.meta["wholebody"]["scp_reference"] == "gait"
    ocp = outcome.ocp
    np.testing.assert_allclose(ocp.X_ref, simple_guess(ocp).X)
    with pytest.raises(
        ConfigError, match=r"wholebody.scp_reference must be one of \['ddp', 'gait'\]"
    ):
        config_from_dict({"wholebody": {"scp_reference": "warm"}})


def test_wholebody_section_validation():
    """The section is checked when the config loads, not when the whole-body stage runs."""
    with pytest.raises(ConfigError, match=r"wholebody.rounds must be in \[1, 20\], got 0"):
        config_from_dict({"wholebody": {"rounds": 0}})
    with pytest.raises(ConfigError, match="unknown key.*weight.*valid keys"):
        config_from_dict({"wholebody": {"weight": {}}})


@pytest.mark.slow
def test_bound_whole_body_converges(whole_body):
    outcome = whole_body("solo12_bound", "stochastic")
    assert outcome.converged
    assert outcome.plan.meta["wholebody"]["tracking"]["status"] == "converged"


@pytest.mark.slow
def test_simulated_trot_completes_without_push(trot_wb):
    """The whole-body trot tracked in PyBullet (no push) walks its distance without falling."""
    from robust_centroidal.plans.file_format import load_plan
    from robust_centroidal.sim import run_trial, scenario_for

    _, path = trot_wb
    plan = load_plan(path, whole_body=True)
    result = run_trial(plan, scenario_for("trot", "flat").with_(push_sigma=0.0), seed=0)
    assert not result.fell
    advance = result.series["base_position"][-1, 0] - result.series["base_position"][0, 0]
    assert advance >= 0.8 * 0.48  # 4 cycles of 0.12 m steps
    assert result.metrics["slippage"] < 0.05


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["nominal", "stochastic"])
def test_bound_whole_body_follows_the_scp(mode, solo12, whole_body):
    """The bound's tracking solve reproduces the SCP: the CoM recomputed with Pinocchio from the
    returned q is within 5 mm RMS of the SCP's CoM, and the whole-body contact forces are inside
    the plan's friction pyramids (5c-5d) to 1e-3 N."""
    import pinocchio as pin

    from robust_centroidal.centroidal.problem import friction_rows

    out = whole_body("solo12_bound", mode)
    track = out.stages["tracking"]
    assert out.scp.converged and track.converged
    data = solo12.model.createData()
    com = np.array([pin.centerOfMass(solo12.model, data, q) for q in track.q])
    err = np.linalg.norm(com - out.scp.trajectory.X[:, :3], axis=1)
    assert np.sqrt(np.mean(err**2)) <= 5e-3
    k, i = np.nonzero(out.ocp.active)
    g = np.einsum(
        "nfb,nb->nf", friction_rows(out.ocp.mu, out.ocp.orientations[k, i]), track.forces[k, i]
    )
    assert g.max() <= 1e-3


@pytest.mark.slow
def test_knee_clearance_lifts_the_bounds_front_knees_off_the_floor(solo12, whole_body):
    """Without the barrier the stochastic bound's front knees come within 2 mm of the floor
    (closer than their rounded end's radius); with it (weight 1e6) they stay near that radius.
    Heights by Pinocchio from the plan's q, independently of the DDP's costs."""
    import pinocchio as pin

    from robust_centroidal.config.field_paths import apply_planner_overrides
    from robust_centroidal.robot.model import knee_cap_radius, knee_frame_ids

    h = knee_cap_radius("solo12")
    knees = knee_frame_ids(solo12)
    data = solo12.model.createData()

    def lowest_knee(plan) -> float:
        z = []
        for q in plan.q:
            pin.framesForwardKinematics(solo12.model, data, q)
            z.append(min(data.oMf[k].translation[2] for k in knees))
        return float(min(z))

    without = whole_body("solo12_bound", "stochastic")
    config = apply_planner_overrides(
        load_config("solo12_bound"), {"wholebody": {"weights": {"knee_clearance": 1e6}}}
    )
    with_ = plan_motion(config, mode="stochastic", whole_body=True)
    assert without.converged and with_.converged
    assert lowest_knee(without.plan) < 0.5 * h
    assert lowest_knee(with_.plan) > 0.85 * h
