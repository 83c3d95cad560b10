"""Sweeps: dotted field paths, grids, push axes, ``--set``, sweep campaigns and their report.

Campaigns here use the synthetic standing planner of :mod:`robust_centroidal.campaign.runner`
(no solver) on very short horizons: what is tested is the bookkeeping (grid, plans, seeds, store,
report), not the planner.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from helpers import short_planners
from robust_centroidal.config.scenario import ScenarioConfig
from robust_centroidal.errors import ConfigError
from robust_centroidal.sim.disturbance import draw_push, trial_streams

# ------------------------------------------------------------------------------------------
# push axes
# ------------------------------------------------------------------------------------------


def test_lateral_push_has_no_x_and_the_planar_push_y_distribution():
    """``push_axes: [y]``: f_x = 0 in every trial, f_y the planar push's own draw (common random
    numbers) and distributed N(0, sigma^2) (KS test against the normal law, 4000 seeds)."""
    planar = ScenarioConfig(push_sigma=3.87)
    lateral = ScenarioConfig(push_sigma=3.87, push_axes=["y"])
    seeds = range(4000)
    fp = np.array([draw_push(trial_streams(s)[0], planar, 1.65).force for s in seeds])
    fl = np.array([draw_push(trial_streams(s)[0], lateral, 1.65).force for s in seeds])
    starts = [draw_push(trial_streams(s)[0], lateral, 1.65).start for s in range(20)]
    assert np.all(fl[:, 0] == 0.0) and np.all(fl[:, 2] == 0.0)
    assert np.array_equal(fl[:, 1], fp[:, 1])
    assert starts == [draw_push(trial_streams(s)[0], planar, 1.65).start for s in range(20)]
    assert stats.kstest(fl[:, 1] / 3.87, "norm").pvalue > 1e-3
    assert np.std(fl[:, 1]) == pytest.approx(3.87, rel=0.05)
    assert np.std(fp[:, 0]) == pytest.approx(3.87, rel=0.05)  # the planar push keeps its x


def test_push_axes_are_validated_and_normalized():
    assert ScenarioConfig().push_axes == ("x", "y")
    assert ScenarioConfig(push_axes=["y", "x"]).push_axes == ("x", "y")
    assert ScenarioConfig(push_axes="y").push_axes == ("y",)
    with pytest.raises(ConfigError, match=r"scenario.push_axes entries must be one of"):
        ScenarioConfig(push_axes=["z"])
    with pytest.raises(ConfigError, match="scenario.push_axes must be a non-empty list"):
        ScenarioConfig(push_axes=[])
    with pytest.raises(ConfigError, match="names an axis twice"):
        ScenarioConfig(push_axes=["y", "y"])


# ------------------------------------------------------------------------------------------
# dotted paths and spec validation
# ------------------------------------------------------------------------------------------


def sweep_spec(name: str = "sweep", trials: int = 2, **extra: object) -> dict:
    """One short trot, nominal and stochastic, two pd arms, flat and debris, six sweep points."""
    spec = {
        "name": name,
        "gaits": ["solo12_trot"],
        "planners": short_planners(),
        "controllers": ["pd", {"name": "pd2", "controller": "pd"}],
        "scenarios": ["flat", "debris"],
        "sweep": [
            {"simulation.push_sigma": [0.0, 20.0], "uncertainty.friction_risk": [0.05, 0.1]},
            {"gait.step_length": [0.05, 0.1]},
        ],
        "trials": trials,
        "seed": 11,
        "simulation": {
            "push_start_min": 0.05,
            "push_duration": 0.1,
            "push_sigma": 20.0,
            "debris_count": 6,
        },
    }
    spec.update(extra)
    return spec


def _with_sweep(sweep, **extra):
    return sweep_spec(sweep=sweep, **extra)


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        (
            _with_sweep({"simulation.push_sigmaa": [1.0]}),
            "campaign.sweep: simulation.push_sigmaa: unknown scenario field push_sigmaa; "
            "valid fields: friction",
        ),
        (
            _with_sweep({"gait.step_lenght": [0.1]}),
            "unknown field gait.step_lenght; valid fields of gait: type, step_length",
        ),
        (_with_sweep({"scp.qp": [1]}), "scp.qp is a section; name one of its fields"),
        (_with_sweep({"robot.mass": [1]}), "robot.mass: not a planner config field"),
        (_with_sweep({"step_length": [1]}), "a field path must be dotted"),
        (
            _with_sweep({"controllers.wbc.force_weight": [1.0]}),
            "controllers.wbc.force_weight: no controller arm 'wbc'; the arms are pd, pd2",
        ),
        (
            _with_sweep({"simulation.push_sigma": [5.0, -1.0]}),
            "campaign.sweep.simulation.push_sigma[1]: campaign.simulation: scenario.push_sigma "
            "must be in [0, 10000], got -1.0",
        ),
        (
            _with_sweep([{"gaits": ["solo12_trot"], "gait.step_length": [0.1, 2.0]}]),
            "campaign.sweep[0].gait.step_length[1]: campaign.planners: planner 'nominal' "
            "overrides: gait.step_length must be in [0, 1] m, got 2.0",
        ),
        (
            _with_sweep({"uncertainty.sigma_w_scale": [-2.0]}),
            "uncertainty.sigma_w_scale must be in [0, 1000], got -2.0",
        ),
        (
            _with_sweep({"controllers.pd2.kp": [3.0]}),
            "campaign.sweep.controllers.pd2.kp[0]: controller pd takes no options",
        ),
        (_with_sweep({"simulation.friction": 0.3}), "must be a non-empty list of values"),
        (_with_sweep({"simulation.friction": [0.3, 0.3]}), "has a value twice"),
        (
            _with_sweep(
                {"simulation.friction": [0.3, 0.4], "simulation.kp": [1.0]}, sweep_mode="zip"
            ),
            "mode zip needs lists of one length, got simulation.friction: 2, simulation.kp: 1",
        ),
        (_with_sweep({"simulation.friction": [0.3]}, sweep_mode="grid"), "campaign.sweep_mode"),
        (
            _with_sweep([{"gaits": ["solo12_bound"], "simulation.friction": [0.3]}]),
            "campaign.sweep[0].gaits must be one of ['solo12_trot']",
        ),
        (_with_sweep([{"mode": "zip"}]), "campaign.sweep[0] sweeps no field"),
        (
            sweep_spec(controllers=["pd", {"name": "w", "controller": "wbc", "options": {"x": 1}}]),
            "campaign.controllers[1] (w): unknown key(s) in",
        ),
    ],
)
def test_bad_sweep_fails_in_one_line_before_any_work(tmp_path, spec, message):
    from robust_centroidal.campaign import run_campaign, synthetic_planner

    db = tmp_path / "bad.sqlite"
    with pytest.raises(ConfigError) as info:
        run_campaign(spec, db, executor="serial", planner=synthetic_planner, progress=False)
    assert message in str(info.value)
    assert "\n" not in str(info.value)
    assert not db.exists()


def test_dotted_paths_resolve_against_the_validation_tables():
    from robust_centroidal.config.field_paths import CONTROLLER, PLANNER, SIMULATION, parse_path

    assert parse_path("gait.step_length").domain == PLANNER
    assert parse_path("scp.qp.eps_abs").keys == ("scp", "qp", "eps_abs")
    assert parse_path("wholebody.weights.swing_foot").domain == PLANNER
    assert parse_path("uncertainty.sigma_w_scale").keys == ("uncertainty", "sigma_w_scale")
    assert parse_path("simulation.push_sigma").keys == ("push_sigma",)
    assert parse_path("simulation.debris.debris_count").keys == ("debris", "debris_count")
    assert parse_path("controllers.smpc.mode", arms=["smpc"]).domain == CONTROLLER
    assert parse_path("simulation.friction", (SIMULATION,)).domain == SIMULATION
    with pytest.raises(ConfigError, match="not a planner config field"):
        parse_path("simulation.friction", (PLANNER,))
    with pytest.raises(ConfigError, match="step_length is a field, not a section"):
        parse_path("gait.step_length.x")


def test_sigma_w_scale_scales_the_noise_standard_deviations():
    """``uncertainty.sigma_w_scale = s``: std devs times s (covariance times s^2), on top of the
    config's own sigma_w; the other noise settings unchanged."""
    from robust_centroidal.config.field_paths import apply_planner_overrides
    from robust_centroidal.config.planner import load_config

    config = load_config("solo12_trot")
    base = config.uncertainty
    scaled = apply_planner_overrides(config, {"uncertainty": {"sigma_w_scale": 2.5}})
    got = scaled.uncertainty
    np.testing.assert_allclose(got.sigma_w, 6.25 * base.sigma_w, rtol=1e-12)
    np.testing.assert_array_equal(got.sigma_theta, base.sigma_theta)
    assert got.friction_risk == base.friction_risk
    same = apply_planner_overrides(config, {"uncertainty": {"sigma_w_scale": 1.0}})
    assert same.to_dict() == config.to_dict()  # std devs given: scale 1 is the config itself
    matrix = apply_planner_overrides(
        config, {"uncertainty": {"sigma_w": (4 * base.sigma_w).tolist(), "sigma_w_scale": 0.5}}
    )
    got = matrix.uncertainty.sigma_w
    np.testing.assert_allclose(got, base.sigma_w, rtol=1e-12)


# ------------------------------------------------------------------------------------------
# grids
# ------------------------------------------------------------------------------------------


def test_grid_product_zip_groups_and_gait_restriction():
    from robust_centroidal.campaign import load_campaign_spec

    product = load_campaign_spec(sweep_spec())
    trot = product.gaits[0]
    keys = [p.key for p in product.points(trot)]
    assert keys == [
        '{"simulation.push_sigma":0.0,"uncertainty.friction_risk":0.05}',
        '{"simulation.push_sigma":0.0,"uncertainty.friction_risk":0.1}',
        '{"simulation.push_sigma":20.0,"uncertainty.friction_risk":0.05}',
        '{"simulation.push_sigma":20.0,"uncertainty.friction_risk":0.1}',
        '{"gait.step_length":0.05}',
        '{"gait.step_length":0.1}',
    ]
    assert len(product.cells()) == 6 * 2 * 2 * 2  # points x planners x controllers x scenarios
    assert len({c.key for c in product.cells()}) == len(product.cells())

    zipped = load_campaign_spec(
        sweep_spec(
            sweep={
                "simulation.push_sigma": [0.0, 5.0, 9.0],
                "simulation.friction": [0.3, 0.4, 0.6],
            },
            sweep_mode="zip",
        )
    )
    assert [p.values for p in zipped.points(trot)] == [
        {"simulation.push_sigma": 0.0, "simulation.friction": 0.3},
        {"simulation.push_sigma": 5.0, "simulation.friction": 0.4},
        {"simulation.push_sigma": 9.0, "simulation.friction": 0.6},
    ]
    point = zipped.points(trot)[1]
    scenario = zipped.scenario(trot, "debris", point)
    assert (scenario.push_sigma, scenario.friction, scenario.debris_count) == (5.0, 0.4, 6)
    stochastic = zipped.planners[1]
    assert zipped.planner_config(trot, stochastic, point) == zipped.planner_config(trot, stochastic)

    two = sweep_spec(
        gaits=["solo12_trot", "solo12_bound"],
        sweep=[
            {"simulation.friction": [0.3, 0.6]},
            {"gaits": ["solo12_trot"], "gait.step_length": [0.2, 0.28]},
        ],
    )
    spec = load_campaign_spec(two)
    counts = {g.name: len(spec.points(g)) for g in spec.gaits}
    assert counts == {"solo12_trot": 4, "solo12_bound": 2}
    assert spec.swept_fields() == ["simulation.friction", "gait.step_length"]
    stored = spec.to_dict()
    from robust_centroidal.campaign.sweep import stored_points

    for gait in spec.gaits:
        assert stored_points(stored, gait.name) == [p.key for p in spec.points(gait)]


# ------------------------------------------------------------------------------------------
# a sweep campaign (synthetic standing plans)
# ------------------------------------------------------------------------------------------


#: Knots of the sweep's synthetic standing plans (0.2 s): the sweep's bookkeeping (plans,
#: cells, seeds, resumption, sensitivity rows) does not depend on the trial length, and a
#: trial costs its PyBullet set-up and 200 control steps instead of 550.
SWEEP_KNOTS = 20


class CountingPlanner:
    """The synthetic planner (``SWEEP_KNOTS`` knots), recording (mode, step length, friction
    risk) of every call."""

    __qualname__ = "CountingPlanner"

    def __init__(self) -> None:
        self.calls: list[tuple[str, float, float]] = []

    def __call__(self, config, mode):
        from robust_centroidal.campaign import synthetic_planner
        from robust_centroidal.config.uncertainty import UncertaintyParams

        risk = UncertaintyParams.from_dict(config.uncertainty).friction_risk
        self.calls.append((mode, config.gait.step_length, risk))
        return synthetic_planner(config, mode, n_intervals=SWEEP_KNOTS)


class Interrupt(Exception):
    """Raised by a progress callback to stop a campaign midway."""


def _interrupt_after(n: int):
    def callback(progress):
        if progress.done >= n:
            raise Interrupt

    return callback


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    """The sweep campaign, interrupted after some trials, then resumed to the end."""
    from robust_centroidal.campaign import run_campaign

    db = tmp_path_factory.mktemp("sweep") / "sweep.sqlite"
    spec = sweep_spec()
    first, second = CountingPlanner(), CountingPlanner()
    spec = {**spec, "batch_size": 2}
    with pytest.raises(Interrupt):
        run_campaign(spec, db, executor="serial", planner=first, progress=_interrupt_after(20))
    summary = run_campaign(spec, db, executor="serial", planner=second, resume=True, progress=False)
    return {"db": db, "spec": spec, "first": first, "second": second, "summary": summary}


def _rows(db):
    from robust_centroidal.campaign import CampaignStore

    with CampaignStore(db, read_only=True) as store:
        return store.trials()


def _meta(db, row):
    import json

    with np.load(db.parent / row["series_path"]) as data:
        return json.loads(str(data["meta"]))


@pytest.mark.slow
def test_sweep_plans_once_per_distinct_planner_config(swept):
    """7 configs: nominal at step 0.12 (every point of group 0: friction_risk is not the nominal
    planner's), 0.05 and 0.1; stochastic at friction_risk 0.05 and 0.1 (step 0.12) and at
    step 0.05 and 0.1 (friction_risk 0.1) -- whatever the controllers and scenario fields."""
    calls = swept["first"].calls
    assert sorted(calls) == sorted(
        [
            ("nominal", 0.12, 0.1),
            ("nominal", 0.05, 0.1),
            ("nominal", 0.1, 0.1),
            ("stochastic", 0.12, 0.05),
            ("stochastic", 0.12, 0.1),
            ("stochastic", 0.05, 0.1),
            ("stochastic", 0.1, 0.1),
        ]
    )
    assert swept["second"].calls == [], "the resumed run reuses the stored plans"
    hashes = {r["config_hash"] for r in _rows(swept["db"])}
    assert len(hashes) == 7


@pytest.mark.slow
def test_sweep_resumes_to_every_cell_once(swept):
    from robust_centroidal.campaign import load_campaign_spec

    spec, summary = swept["spec"], swept["summary"]
    rows = _rows(swept["db"])
    total = 6 * 2 * 2 * 2 * spec["trials"]
    keys = [
        (r["gait"], r["planner"], r["controller"], r["scenario"], r["point"], r["trial"])
        for r in rows
    ]
    assert len(keys) == len(set(keys)) == total
    assert summary.skipped == 20 and summary.ran == total - 20
    assert all(r["status"] in ("ok", "fell") for r in rows), [r["error"] for r in rows][:3]
    loaded = load_campaign_spec(spec)
    assert {r["point"] for r in rows} == {p.key for p in loaded.points(loaded.gaits[0])}
    paths = [r["series_path"] for r in rows]
    assert len(set(paths)) == total and all((swept["db"].parent / p).is_file() for p in paths)


@pytest.mark.slow
def test_sweep_common_random_numbers_across_arms_and_points(swept):
    """Trial i meets the same push start, the same unit push direction and the same debris in
    every cell; the force is the point's push_sigma times the same normal draws."""
    from robust_centroidal.campaign import trial_seed

    rows = _rows(swept["db"])
    by_trial: dict[int, list] = {}
    for row in rows:
        assert row["seed"] == trial_seed(11, row["trial"])
        meta = _meta(swept["db"], row)
        push = meta["disturbance"]["push"]
        sigma = json_point(row["point"]).get("simulation.push_sigma", 20.0)
        assert meta["scenario"]["push_sigma"] == sigma
        unit = tuple(np.asarray(push["force"]) / sigma) if sigma else None
        debris = meta["disturbance"]["debris"] if row["scenario"] == "debris" else None
        by_trial.setdefault(row["trial"], []).append((push["start"], unit, debris, row))
    for trial, items in by_trial.items():
        starts = {round(s, 12) for s, _, _, _ in items}
        assert len(starts) == 1, trial
        units = [u for _, u, _, _ in items if u is not None]
        assert all(np.allclose(u, units[0], rtol=0, atol=1e-12) for u in units)
        zero = [r for _, u, _, r in items if u is None]
        assert zero and all(
            _meta(swept["db"], r)["disturbance"]["push"]["force"] == [0.0, 0.0, 0.0] for r in zero
        )
        fields = [d for _, _, d, _ in items if d is not None]
        assert fields and all(d == fields[0] for d in fields)
    assert by_trial[0][0][1] != by_trial[1][0][1]  # another trial, another push


def json_point(key):
    from robust_centroidal.campaign.sweep import point_values

    return point_values(key)


@pytest.mark.slow
def test_sweep_status_lists_every_point(swept):
    from robust_centroidal.campaign import campaign_status, format_status

    status = campaign_status(swept["db"])
    (campaign,) = status["campaigns"]
    assert campaign["controllers"] == ["pd", "pd2"]
    assert campaign["swept"] == [
        "simulation.push_sigma",
        "uncertainty.friction_risk",
        "gait.step_length",
    ]
    assert len(campaign["cells"]) == 48 and all(c["missing"] == 0 for c in campaign["cells"])
    assert campaign["totals"]["done"] == 96
    table = format_status(status)
    assert "controller" in table and "point" in table
    assert "simulation.push_sigma=20, uncertainty.friction_risk=0.05" in table
    assert "gait.step_length=0.05" in table


@pytest.mark.slow
def test_sensitivity_rows_are_the_comparison_rows_of_each_point(swept, tmp_path):
    """Every sensitivity number is the paired comparison of that cell at that point, computed
    here from the rows; falls are counted from the rows; the files carry them."""
    import csv

    from robust_centroidal.reporting import build_report, paired_values, report_content
    from robust_centroidal.reporting.tables import Arm
    from robust_centroidal.stats import compare_paired

    db = swept["db"]
    content = report_content(db, tmp_path, baseline="nominal+pd", compare="stochastic+pd")
    rows = _rows(db)
    base, comp = Arm("nominal", "pd"), Arm("stochastic", "pd")
    assert content.swept == (
        "simulation.push_sigma",
        "uncertainty.friction_risk",
        "gait.step_length",
    )
    assert [g.fields for g in content.sweep] == [
        ("simulation.push_sigma", "uncertainty.friction_risk"),
        ("gait.step_length",),
    ]
    # groups x cells (trot flat, trot debris) x their points x metrics
    assert len(content.sensitivity) == (4 + 2) * 2 * len(content.metrics)
    for r in content.sensitivity:
        pairs = paired_values(rows, r.gait, r.scenario, r.metric, base, comp, point=r.point)
        c = compare_paired(pairs.baseline, pairs.compare, seed=0)
        assert r.n_pairs == c.n and r.deterministic == c.deterministic
        np.testing.assert_equal(
            [r.improvement_pct, r.ci_low, r.ci_high, r.p_value],
            [c.improvement_pct, c.ci_low, c.ci_high, c.p_value],
        )
        assert r.values == json_point(r.point)
        for arm in content.arms:
            mine = [
                x
                for x in rows
                if arm.holds(x)
                and (x["gait"], x["scenario"], x["point"]) == (r.gait, r.scenario, r.point)
            ]
            assert r.fell[arm.name] == sum(x["status"] == "fell" for x in mine)
            assert r.ran[arm.name] == len(mine) == 2
    # the comparison has one row per cell x point x metric, each point once per cell
    assert len(content.comparison) == 2 * 6 * len(content.metrics)
    keys = [(c.gait, c.scenario, c.point, c.metric) for c in content.comparison]
    assert len(set(keys)) == len(keys)

    out = tmp_path / "report"
    build_report(db, out, baseline="nominal+pd", compare="stochastic+pd", format="md")
    with open(out / "summary.csv") as fh:
        table = list(csv.DictReader(fh))
    assert len(table) == len(content.comparison)
    for line, row in zip(table, content.comparison, strict=True):
        at = json_point(row.point)
        for field in content.swept:
            assert line[field] == (str(at[field]) if field in at else "")
    text = (out / "index.md").read_text()
    assert "## Sensitivity" in text and "### Sweep 0" in text and "### Sweep 1" in text
    assert "falls nominal+pd" in text
    figures = {f.key: f for f in content.figures}
    assert {
        "sensitivity/0/simulation.push_sigma",
        "sensitivity/0/uncertainty.friction_risk",
        "sensitivity/0/simulation.push_sigma+uncertainty.friction_risk",
        "sensitivity/1/gait.step_length",
    } <= set(figures)
    for f in figures.values():
        assert all((tmp_path / name).is_file() for name in f.files)
    assert not any(k.startswith("cell/") for k in figures), "curves would mix the points"


# ------------------------------------------------------------------------------------------
# --set FIELD=VALUE
# ------------------------------------------------------------------------------------------


def _cli(*argv):
    from robust_centroidal.cli import main

    return main([str(a) for a in argv])


def test_set_on_plan(tmp_path, capsys):
    """A valid --set reaches the plan's config; a bad one is a one-line error, exit 2, no file."""
    from robust_centroidal.plans.file_format import load_plan

    out = tmp_path / "plan.npz"
    sets = ["gait.step_length=0.1", "gait.n_steps=1", "gait.step_knots=5", "gait.support_knots=15"]
    argv = ["plan", "--config", "solo12_trot", "--out", out]
    assert _cli(*argv, *(x for s in sets for x in ("--set", s))) == 0
    gait = load_plan(out).meta["config"]["gait"]
    assert (gait["step_length"], gait["n_steps"], gait["step_knots"]) == (0.1, 1, 5)
    capsys.readouterr()
    bad = tmp_path / "bad.npz"
    cases = [
        ("gait.step_lenght=0.1", "--set gait.step_lenght: unknown field gait.step_lenght"),
        ("gait.step_length=2", "--set gait.step_length: gait.step_length must be in [0, 1] m"),
        ("simulation.push_sigma=3", "simulation.push_sigma: not a planner config field"),
        ("gait.step_length", "--set takes FIELD=VALUE"),
        ("gait.step_length=[0.1", "is not valid YAML"),
        ("uncertainty.sigma_w_scale=-1", "uncertainty.sigma_w_scale must be in [0, 1000]"),
    ]
    for setting, message in cases:
        assert _cli("plan", "--out", bad, "--set", setting) == 2
        err = capsys.readouterr().err
        assert message in err and err.count("\n") == 1, err
    assert not bad.exists()


def test_set_on_simulate(tmp_path, capsys):
    """--set simulation.* changes the trial's scenario: no push at sigma 0; a lateral push has
    no x force."""
    import json

    from robust_centroidal.campaign import synthetic_planner
    from robust_centroidal.config.planner import load_config
    from robust_centroidal.plans.file_format import save_plan

    plan = tmp_path / "stand.npz"
    save_plan(synthetic_planner(load_config("solo12_trot"), "nominal", n_intervals=40), plan)
    for sets, check in [
        (["simulation.push_sigma=0"], lambda f: f == [0.0, 0.0, 0.0]),
        (
            ["simulation.push_axes=[y]", "simulation.push_start_min=0.05"],
            lambda f: f[0] == 0.0 != f[1],
        ),
    ]:
        out = tmp_path / "trial.npz"
        args = [x for s in sets for x in ("--set", s)]
        assert _cli("simulate", plan, "--seed", 3, "--out", out, *args) == 0
        with np.load(out) as data:
            meta = json.loads(str(data["meta"]))
        assert check(meta["disturbance"]["push"]["force"]), meta["disturbance"]
        for s in sets:
            field, value = s.split("=")
            want = [value.strip("[]")] if value.startswith("[") else float(value)
            assert meta["scenario"][field.split(".")[1]] == want
    capsys.readouterr()
    cases = [
        ("simulation.push_sigma=-1", "--set: scenario.push_sigma must be in [0, 10000], got -1"),
        ("simulation.push_axes=[z]", "scenario.push_axes entries must be one of ['x', 'y']"),
        ("gait.step_length=0.1", "--set gait.step_length: not a scenario field"),
        ("simulation.fricton=0.3", "--set simulation.fricton: unknown scenario field fricton"),
    ]
    bad = tmp_path / "bad.npz"
    for setting, message in cases:
        assert _cli("simulate", plan, "--out", bad, "--set", setting) == 2
        err = capsys.readouterr().err
        assert message in err and err.count("\n") == 1, err
    assert not bad.exists()


@pytest.mark.slow
def test_set_on_campaign(tmp_path, capsys):
    """--set edits the spec before it is validated and stored (and before any work)."""
    import yaml

    from robust_centroidal.campaign import CampaignStore

    spec = sweep_spec("cli", trials=3)
    spec.update(planners=spec["planners"][:1], controllers=["pd"], scenarios=["flat"])
    del spec["sweep"]
    path = tmp_path / "spec.yaml"
    path.write_text(yaml.safe_dump(spec))
    db = tmp_path / "cli.sqlite"
    sets = ["trials=1", "simulation.push_sigma=0", "gait.step_height=0.08", "name=renamed"]
    argv = ["campaign", path, "--out", db, "--no-progress", "--executor", "serial"]
    assert _cli(*argv, *(x for s in sets for x in ("--set", s))) == 0
    with CampaignStore(db, read_only=True) as store:
        (row,) = store.trials()
        stored = store.campaign("renamed")["spec"]
    assert stored["trials"] == 1 and stored["simulation"]["push_sigma"] == 0
    assert stored["planners"][0]["overrides"]["gait"]["step_height"] == 0.08
    assert row["campaign"] == "renamed" and row["status"] in ("ok", "fell")
    capsys.readouterr()
    swept = tmp_path / "swept.yaml"
    swept.write_text(yaml.safe_dump(sweep_spec("cli2")))
    cases = [
        (path, "simulation.push_sigma=-3", "--set simulation.push_sigma: campaign.simulation"),
        (path, "controllers.wbc.force_weight=1", "no controller arm 'wbc'; the arms are pd"),
        (path, "trials=0", "--set trials: campaign.trials must be"),
        (path, "seeds=1", "--set seeds: a field path must be dotted"),
        (swept, "simulation.push_sigma=3", "the spec sweeps this field"),
    ]
    bad = tmp_path / "bad.sqlite"
    for spec_path, setting, message in cases:
        assert _cli("campaign", spec_path, "--out", bad, "--set", setting) == 2
        err = capsys.readouterr().err
        assert message in err and err.count("\n") == 1, err
    assert not bad.exists()
