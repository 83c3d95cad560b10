"""Robots beyond Solo12: per-robot facts, simulated inertias, scaled configs, plans and trials."""

from __future__ import annotations

import numpy as np
import pytest

from robust_centroidal.robot.model import load_robot

#: The quadrupeds with shipped configs (Solo12 is the paper's reference robot).
ROBOTS = ("solo12", "solo8", "anymal", "go1", "go2", "a1")
#: Mass and inertia differences allowed between the simulated and the model bodies [kg], [kg m^2]:
#: the placeholder root links of ANYmal and Go1 carry a singular 1e-6 tensor that Bullet drops
#: (3e-6 kg m^2 on their base), A1's root without inertial gets MASSLESS_LINK_MASS = 1e-6 kg.
MASS_ATOL = 2e-6
INERTIA_ATOL = 5e-6


# ---------------------------------------------------------------- simulated inertias


def _bullet_composites(client, body, model) -> dict[int, tuple[float, np.ndarray, np.ndarray]]:
    """Mass, CoM [3] and inertia about the CoM [3, 3] (world) of the Bullet links of each
    Pinocchio joint (a link belongs to the joint of the Pinocchio frame of the same name)."""
    from robust_centroidal.sim.world import quat_to_matrix

    parts: dict[int, list[tuple[float, np.ndarray, np.ndarray]]] = {}

    def add(name: str, mass: float, pos, orn, diag) -> None:
        rot = quat_to_matrix(np.asarray(orn))
        joint = model.frames[model.getFrameId(name)].parentJoint
        parts.setdefault(joint, []).append((mass, np.asarray(pos), rot @ np.diag(diag) @ rot.T))

    pos, orn = client.getBasePositionAndOrientation(body)
    dyn = client.getDynamicsInfo(body, -1)
    add(client.getBodyInfo(body)[0].decode(), dyn[0], pos, orn, dyn[2])
    for link in range(client.getNumJoints(body)):
        state = client.getLinkState(body, link, computeForwardKinematics=1)
        dyn = client.getDynamicsInfo(body, link)
        add(client.getJointInfo(body, link)[12].decode(), dyn[0], state[0], state[1], dyn[2])
    out = {}
    for joint, items in parts.items():
        mass = sum(m for m, _, _ in items)
        com = sum(m * p for m, p, _ in items) / mass
        inertia = sum(
            inertia + m * (np.dot(p - com, p - com) * np.eye(3) - np.outer(p - com, p - com))
            for m, p, inertia in items
        )
        out[joint] = (mass, com, inertia)
    return out


@pytest.mark.integration
@pytest.mark.parametrize("name", ROBOTS)
def test_simulated_bodies_have_the_model_inertias(name):
    """Every Pinocchio body (base included) is simulated with its mass, CoM and inertia."""
    import pinocchio as pin

    from robust_centroidal.sim.engine import actuated_joint_names
    from robust_centroidal.sim.world import connect, load_robot_body, reset_robot

    robot = load_robot(name)
    model = robot.model
    client = connect(robot.gravity)
    try:
        handles = load_robot_body(
            client,
            robot.urdf_path,
            actuated_joint_names(model),
            list(robot.feet),
            links_without_inertia=robot.links_without_inertia,
        )
        rng = np.random.default_rng(3)
        q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
        q[:3] = rng.normal(size=3)
        reset_robot(client, handles, q, np.zeros(model.nv))
        simulated = _bullet_composites(client, handles.body, model)
    finally:
        client.disconnect()
    data = model.createData()
    pin.forwardKinematics(model, data, q)
    assert sorted(simulated) == list(range(1, model.njoints))
    for joint, (mass, com, inertia) in simulated.items():
        expected = data.oMi[joint].act(model.inertias[joint])
        what = f"{name} {model.names[joint]}"
        assert mass == pytest.approx(expected.mass, rel=1e-9, abs=MASS_ATOL), what
        np.testing.assert_allclose(com, expected.lever, atol=1e-9, err_msg=what)
        np.testing.assert_allclose(
            inertia, expected.inertia, rtol=1e-9, atol=INERTIA_ATOL, err_msg=what
        )
    total = sum(m for m, _, _ in simulated.values())
    assert total == pytest.approx(robot.mass, rel=1e-9, abs=MASS_ATOL)


# ---------------------------------------------------------------- configs by dynamic similarity

#: Robots with shipped configs derived from Solo12's, and the gaits they have.
DERIVED = ("anymal", "go1", "go2", "a1", "solo8")
GAITS = ("trot", "bound")


def _shipped_data(name: str) -> dict:
    from importlib import resources

    from robust_centroidal.config.planner import read_yaml

    return read_yaml(resources.files("robust_centroidal") / "configs" / f"{name}.yaml")


@pytest.mark.parametrize("gait", GAITS)
@pytest.mark.parametrize("name", DERIVED)
def test_shipped_robot_configs_are_the_rule_applied_to_solo12(name, gait):
    """The shipped YAML is what the rule derives today (regenerate with derive-config)."""
    from robust_centroidal.config.planner import config_from_dict, load_config
    from robust_centroidal.robot.scaling import derive_config

    derived = derive_config(_shipped_data(f"solo12_{gait}"), load_robot(name))
    assert load_config(f"{name}_{gait}").to_dict() == config_from_dict(derived).to_dict()


def _invariants(name: str, gait: str) -> dict[str, np.ndarray]:
    """Dimensionless numbers of a config, written out from the physics (not the module):
    lengths / L, times / sqrt(L / g), quadratic weights * scale^2, stds / scale."""
    from robust_centroidal.config.planner import load_config

    robot = load_robot(name)
    cfg = load_config(f"{name}_{gait}" if name != "solo12" else f"solo12_{gait}")
    L, m, g = robot.leg_length, robot.mass, 9.81
    p = m * np.sqrt(g * L)  # momentum unit
    h = m * L * np.sqrt(g * L)  # angular momentum unit
    f = m * g  # force unit
    unc = {
        k: np.asarray(v, dtype=float)
        for k, v in cfg.sections["uncertainty"].items()
        if k in ("sigma_w", "sigma_theta", "lqr_q", "lqr_r")
    }  # YAML 1.1 reads 1.0e3 as a string
    c_l_k = np.repeat([L, p, h], 3)
    return {
        "steps": np.array([cfg.gait.step_length, cfg.gait.step_height]) / L,
        "weights": np.array(
            [cfg.cost.com * L**2, cfg.cost.linear_momentum * p**2, cfg.cost.angular_momentum * h**2]
            + [cfg.cost.force_x * f**2, cfg.cost.force_y * f**2, cfg.cost.force_z * f**2]
        ),
        "trust": np.array([cfg.scp.trust_radius / h, cfg.scp.trust_weight * h]),
        "sigma_w": unc["sigma_w"] / c_l_k,
        "sigma_theta": unc["sigma_theta"] / L,
        "lqr": np.concatenate([unc["lqr_q"] * c_l_k**2, unc["lqr_r"] * f**2]),
    }


@pytest.mark.parametrize("gait", GAITS)
@pytest.mark.parametrize("name", DERIVED)
def test_derived_configs_are_dynamically_similar_to_solo12(name, gait):
    """Same dimensionless gait, cost balance and noise as the paper's Solo12 config."""
    from robust_centroidal.config.planner import load_config

    ours, paper = _invariants(name, gait), _invariants("solo12", gait)
    for key in paper:
        np.testing.assert_allclose(ours[key], paper[key], rtol=1e-3, err_msg=key)  # 4 digits
    # durations in Froude time: within half a knot of the scaled Solo12 durations
    robot, solo = load_robot(name), load_robot("solo12")
    ratio = np.sqrt(robot.leg_length / solo.leg_length)
    cfg, ref = load_config(f"{name}_{gait}"), load_config(f"solo12_{gait}")
    assert abs(cfg.gait.step_knots - ref.gait.step_knots * ratio) <= 0.5
    assert abs(cfg.gait.support_knots - ref.gait.support_knots * ratio) <= 0.5
    assert (cfg.gait.dt, cfg.gait.n_steps, cfg.constraints.mu) == (
        ref.gait.dt,
        ref.gait.n_steps,
        ref.constraints.mu,
    )


def _numbers(obj):
    """Nested mappings and lists with numeric strings (YAML 1.1 reads 1.0e3 so) as floats."""
    if isinstance(obj, dict):
        return {k: _numbers(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_numbers(v) for v in obj]
    if isinstance(obj, str):
        try:
            return float(obj)
        except ValueError:
            return obj
    return obj


def test_the_reference_robot_scales_to_itself():
    from robust_centroidal.config.planner import config_from_dict, load_config
    from robust_centroidal.robot.scaling import derive_config

    solo = load_robot("solo12")
    for gait in GAITS:
        derived = config_from_dict(derive_config(_shipped_data(f"solo12_{gait}"), solo))
        paper = load_config(f"solo12_{gait}")
        expected = {**paper.to_dict(), "wholebody": derived.sections["wholebody"]}
        assert _numbers(derived.to_dict()) == _numbers(expected)


# ---------------------------------------------------------------- plans of every robot


def _short(config, n_steps: int = 1):
    """The config with ``n_steps`` gait cycles (a shorter horizon, the same gait)."""
    import dataclasses

    return dataclasses.replace(config, gait=dataclasses.replace(config.gait, n_steps=n_steps))


@pytest.fixture(scope="module", params=DERIVED)
def trot_plans(request):
    """Nominal and stochastic one-cycle trots of a robot (the stochastic bound needs the full
    four cycles even on Solo12: with one or two it is reported infeasible)."""
    from robust_centroidal.config.planner import load_config
    from robust_centroidal.pipeline import plan_motion

    config = _short(load_config(f"{request.param}_trot"))
    return config, plan_motion(config, "nominal"), plan_motion(config, "stochastic")


def _check_plan(config, outcome) -> None:
    """Dynamics (5b) by an Euler step written out here, friction (5c-5d), swing feet, rest."""
    from robust_centroidal.centroidal.scp import ScpStatus

    assert outcome.scp.status is ScpStatus.CONVERGED
    plan = outcome.plan
    m, dt, g = plan.mass, plan.dt, plan.gravity
    X, f, act, p = plan.X, plan.forces, plan.contact_active, plan.contact_positions
    c, l, k = X[:, :3], X[:, 3:6], X[:, 6:]
    defect = max(
        np.abs(c[1:] - c[:-1] - l[:-1] / m * dt).max(),
        np.abs(l[1:] - l[:-1] - (m * g + f.sum(1)) * dt).max(),
        np.abs(k[1:] - k[:-1] - np.cross(p - c[:-1, None, :], f).sum(1) * dt).max(),
    )
    assert defect <= config.scp.defect_tol  # the robot's tolerance (scaled with its momentum)
    tol = config.scp.constraint_tol  # summed violation bound, so a bound on each row
    fx, fy, fz = f[..., 0][act], f[..., 1][act], f[..., 2][act]
    assert np.all(fz >= -tol)
    assert np.all(np.abs(fx) <= plan.mu * fz + tol) and np.all(np.abs(fy) <= plan.mu * fz + tol)
    assert np.abs(f[~act]).max() == 0.0
    np.testing.assert_allclose(X[[0, -1], 3:], 0.0, atol=config.scp.defect_tol)
    assert c[-1, 0] - c[0, 0] == pytest.approx(config.gait.distance, abs=1e-6)
    return plan


@pytest.mark.slow
def test_nominal_and_stochastic_trots_of_every_robot_converge_and_certify(trot_plans):
    config, nominal, stochastic = trot_plans
    _check_plan(config, nominal)
    plan = _check_plan(config, stochastic)
    eta = plan.stochastic["friction_backoffs"]
    f, act, mu, tol = plan.forces, plan.contact_active, plan.mu, config.scp.constraint_tol
    fx, fy, fz, e = f[..., 0][act], f[..., 1][act], f[..., 2][act], eta[act]
    assert np.all(fx + e[:, 0] <= mu * fz + tol) and np.all(-fx + e[:, 1] <= mu * fz + tol)
    assert np.all(fy + e[:, 2] <= mu * fz + tol) and np.all(-fy + e[:, 3] <= mu * fz + tol)
    assert np.all(fz >= e[:, 4] - tol)
    # back-offs of Solo12's relative size: the noise was scaled with the robot
    weight = -plan.mass * plan.gravity[2]
    print(f"{config.name}: largest back-off {eta.max():.3g} N = {eta.max() / weight:.3f} weight")
    assert eta.max() > 0.01 * weight


@pytest.mark.slow
@pytest.mark.parametrize("name", DERIVED)
def test_nominal_bound_of_every_robot_converges_and_certifies(name):
    from robust_centroidal.config.planner import load_config
    from robust_centroidal.pipeline import plan_motion

    config = _short(load_config(f"{name}_bound"))
    _check_plan(config, plan_motion(config, "nominal"))


# ---------------------------------------------------------------- scenarios and falls


@pytest.mark.parametrize("name", DERIVED)
def test_scenarios_scale_with_the_robot(name):
    """Push sigma the same share of the weight, debris the same share of the leg, PD gains in
    m g L (stiffness) and m g^0.5 L^1.5 (damping), timing in Froude time; Solo12 the paper's."""
    from robust_centroidal.sim import scenario_for

    robot, solo = load_robot(name), load_robot("solo12")
    for gait in GAITS:
        for scen in ("flat", "debris"):
            ours, paper = scenario_for(gait, scen, name), scenario_for(gait, scen)
            assert scenario_for(gait, scen, "solo12") == paper
            assert ours.push_sigma / robot.weight == pytest.approx(paper.push_sigma / solo.weight)
            assert paper.push_sigma / solo.weight == pytest.approx(0.61, abs=0.01)  # paper: 60 %
            for lo_hi in ("debris_height", "debris_size"):
                np.testing.assert_allclose(
                    np.array(getattr(ours, lo_hi)) / robot.leg_length,
                    np.array(getattr(paper, lo_hi)) / solo.leg_length,
                )
            mgl = robot.weight * robot.leg_length
            assert ours.kp / mgl == pytest.approx(paper.kp / (solo.weight * solo.leg_length))
            assert ours.kd / (mgl * robot.time_scale) == pytest.approx(
                paper.kd / (solo.weight * solo.leg_length * solo.time_scale)
            )
            assert ours.push_start_min / robot.time_scale == pytest.approx(
                paper.push_start_min / solo.time_scale
            )
            assert ours.fall_height / robot.leg_length == pytest.approx(
                paper.fall_height / solo.leg_length
            )
            assert (ours.friction, ours.debris_count, ours.sim_dt) == (
                paper.friction,
                paper.debris_count,
                paper.sim_dt,
            )


def _limp_trial(**changes):
    """A limp Solo12 (no torques) collapsing, with the height and tilt fall tests disabled."""
    from robust_centroidal.sim import run_trial, scenario_for
    from robust_centroidal.sim.synthetic import standing_plan

    stand = standing_plan(load_robot("solo12"), n_intervals=60)
    limp = stand.with_whole_body(tau=np.zeros_like(stand.tau))
    sc = scenario_for("trot", "flat").with_(
        kp=0.0, kd=0.0, fall_height=0.0, fall_tilt_deg=180.0, **changes
    )
    return run_trial(limp, sc, seed=0), sc


def _first(flags: np.ndarray) -> int:
    idx = np.flatnonzero(flags)
    return int(idx[0]) if idx.size else len(flags)


@pytest.mark.integration
def test_a_body_on_the_floor_is_a_fall_with_its_time():
    """The collapsing robot's legs reach the floor first, then its body: the fall is the first
    of the body touching or a leg resting on the floor for fall_contact_time; without the wait
    it is the first leg contact. non_foot_contact is the evidence."""
    res, sc = _limp_trial()
    m, series = res.metrics, res.series
    assert m["fell"] and m["non_foot_contact"]
    assert m["n_steps"] < 600  # stopped at the touch, not at the end of the plan
    body, leg = _first(series["body_contact"]), _first(series["leg_floor_contact"])
    wait = int(round(sc.fall_contact_time / sc.sim_dt))
    on = series["leg_floor_contact"]
    rests = [t for t in range(len(on) - wait + 1) if on[t : t + wait].all()]  # runs of `wait`
    resting = rests[0] if rests and rests[0] + wait - 1 < body else None
    expected = resting + 1 if resting is not None else body + 1
    assert m["fall_time"] == pytest.approx(expected * sc.sim_dt)
    assert leg < body  # the knees land first
    instant, sc0 = _limp_trial(fall_contact_time=0.0)
    assert instant.metrics["fall_time"] == pytest.approx((leg + 1) * sc0.sim_dt)
    assert not series["non_foot_contact"][: min(leg, body)].any()


# ---------------------------------------------------------------- a trial of every robot

#: Largest slip of a foot along the ground, as a share of the distance walked, in a push-free
#: trial on the plan's friction (measured 0.2-0.7 %; Solo12 0.3 %).
SLIP_PER_FOOT_SHARE = 0.01


@pytest.mark.slow
@pytest.mark.integration
@pytest.mark.parametrize("name", DERIVED)
def test_push_free_flat_trot_of_every_robot_walks_without_touching_or_slipping(name):
    """A ~1 s whole-body trot (two cycles) in the flat scenario without the push, on the
    friction the plan assumes (the paper's 0.4 floor is a disturbance like the push): the robot
    completes it, no link but a foot touches the floor, and each foot slides less than 1 % of
    the distance walked (the slip is the touchdown skid of the landing feet)."""
    from robust_centroidal.config.planner import load_config
    from robust_centroidal.pipeline import plan_motion
    from robust_centroidal.sim import run_trial, scenario_for

    config = _short(load_config(f"{name}_trot"), n_steps=2)
    outcome = plan_motion(config, "nominal", whole_body=True)
    assert outcome.converged
    plan = outcome.plan
    assert 0.8 <= plan.duration <= 1.2
    scenario = scenario_for("trot", "flat", name).with_(push_sigma=0.0, friction=plan.mu)
    res = run_trial(plan, scenario, seed=0)
    m = res.metrics
    assert not m["fell"] and not m["non_foot_contact"]
    assert m["knots_tracked"] == m["knots_planned"]
    base_x = res.series["base_position"][:, 0]
    walked = base_x[-1] - base_x[0]
    assert walked == pytest.approx(config.gait.distance, rel=0.15)
    per_foot = m["slippage"] / len(plan.feet)
    print(f"{name}: slip per foot {per_foot:.4f} m = {per_foot / walked:.2%} of {walked:.3f} m")
    assert per_foot < SLIP_PER_FOOT_SHARE * walked


# ---------------------------------------------------------------- command line


def test_derive_config_writes_the_shipped_config(tmp_path, capsys):
    from robust_centroidal.cli import main
    from robust_centroidal.config.planner import load_config

    out = tmp_path / "derived.yaml"
    assert main(["derive-config", "go1", "--from", "solo12_bound", "--out", str(out)]) == 0
    assert load_config(out).to_dict() == load_config("go1_bound").to_dict()
    assert main(["derive-config", "nosuchrobot", "--out", str(out)]) == 2
    assert "nosuchrobot" in capsys.readouterr().err


@pytest.mark.slow
@pytest.mark.integration
def test_reproduce_runs_the_paper_study_on_another_robot(tmp_path):
    """``reproduce --gaits go1_trot``: the study's cells for Go1, with Go1's scenarios."""
    import sqlite3

    from robust_centroidal.campaign import load_campaign_spec
    from robust_centroidal.cli import main
    from robust_centroidal.sim import scenario_for

    spec = load_campaign_spec("paper").with_gaits(["go1_trot"])
    (gait,) = spec.gaits
    assert spec.scenario(gait, "debris") == scenario_for("trot", "debris", "go1")
    out = tmp_path / "study"
    argv = ["reproduce", "--out", str(out), "--trials", "1", "--gaits", "go1_trot"]
    argv += ["--set", "gait.n_steps=1"]  # one gait cycle: the same cells
    assert main([*argv, "--no-progress"]) == 0
    con = sqlite3.connect(out / "results.sqlite")
    rows = con.execute("SELECT gait, planner, scenario, status FROM trials").fetchall()
    con.close()
    assert sorted(r[:3] for r in rows) == sorted(
        ("go1_trot", p, s) for p in ("nominal", "stochastic") for s in ("flat", "debris")
    )
    assert all(r[3] in ("ok", "fell") for r in rows)
