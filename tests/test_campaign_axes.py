"""The controller axis of campaigns: arms with options, cells, store rows, migration, specs."""

from __future__ import annotations

import json
import sqlite3

import numpy as np
import pytest

from helpers import TRIALS_TABLE_V1, old_database, short_planners
from robust_centroidal.campaign import (
    CampaignStore,
    campaign_status,
    format_status,
    load_campaign_spec,
    run_campaign,
    synthetic_planner,
)
from robust_centroidal.campaign.runner import plan_work
from robust_centroidal.campaign.store import TrialRow
from robust_centroidal.errors import ConfigError


def axes_spec(name: str = "axes", **extra: object) -> dict:
    spec = {
        "name": name,
        "gaits": ["solo12_trot"],
        "planners": short_planners(),
        "controllers": [
            "pd",
            {"name": "wbc_soft", "controller": "wbc", "options": {"force_weight": 0.5}},
        ],
        "scenarios": ["flat"],
        "trials": 2,
        "seed": 5,
        "simulation": {"push_start_min": 0.05, "push_duration": 0.1, "push_sigma": 20.0},
    }
    spec.update(extra)
    return spec


def test_controller_arms_parse_with_their_options():
    spec = load_campaign_spec(axes_spec())
    assert [c.to_dict() for c in spec.controllers] == [
        {"name": "pd", "controller": "pd", "options": {}},
        {"name": "wbc_soft", "controller": "wbc", "options": {"force_weight": 0.5}},
    ]
    built = spec.controllers[1].build(spec.scenario(spec.gaits[0], "flat"))
    assert built.name == "wbc" and built.to_dict()["force_weight"] == 0.5
    pd = spec.controllers[0].build(spec.scenario(spec.gaits[0], "flat"))
    assert (pd.kp, pd.kd) == (4.0, 0.2)  # the trot flat scenario's gains (paper §4.1)
    keys = [c.key for c in spec.cells()]
    assert keys == [
        ("solo12_trot", p, c, "flat", "", "pybullet")
        for p in ("nominal", "stochastic")
        for c in ("pd", "wbc_soft")
    ]
    default = load_campaign_spec({k: v for k, v in axes_spec().items() if k != "controllers"})
    assert [c.name for c in default.controllers] == ["pd"] and len(default.cells()) == 2


def test_controller_arms_can_be_restricted_to_planners():
    spec = load_campaign_spec(
        axes_spec(
            controllers=["pd", {"name": "w", "controller": "wbc", "planners": ["stochastic"]}]
        )
    )
    arms = [(c.planner.name, c.controller.name) for c in spec.cells()]
    assert arms == [("nominal", "pd"), ("stochastic", "pd"), ("stochastic", "w")]
    with pytest.raises(ConfigError, match=r"campaign.controllers\[1\].planners must be one of"):
        load_campaign_spec(
            axes_spec(controllers=["pd", {"name": "w", "controller": "wbc", "planners": ["x"]}])
        )


@pytest.mark.parametrize(
    ("controllers", "message"),
    [
        (["lqr"], "campaign.controllers[0].controller must be one of"),
        (
            [{"name": "w", "controller": "wbc", "options": {"force_wieght": 1.0}}],
            "force_wieght; valid keys: force_weight",
        ),
        (
            [{"name": "w", "controller": "wbc", "options": {"force_weight": -1.0}}],
            "campaign.controllers[0] (w): ",
        ),
        ([{"name": "p", "controller": "pd", "options": {"kp": 3}}], "pd takes no options"),
        (["pd", {"name": "pd", "controller": "wbc"}], "has the name 'pd' twice"),
        ([{"name": "w", "controler": "wbc"}], "unknown key(s) in campaign.controllers[0]"),
        ([{"name": "w", "controller": "wbc", "options": [1]}], "options must be a mapping"),
        ([{"name": "a b", "controller": "wbc"}], "campaign.controllers[0].name must be a name"),
        ([], "campaign.controllers must be a non-empty list"),
    ],
)
def test_bad_controller_arms_fail_in_one_line_before_any_work(tmp_path, controllers, message):
    db = tmp_path / "bad.sqlite"
    with pytest.raises(ConfigError) as info:
        run_campaign(
            axes_spec(controllers=controllers), db, executor="serial", planner=synthetic_planner
        )
    assert message in str(info.value) and "\n" not in str(info.value)
    assert not db.exists()


def test_shipped_feedback_and_sensitivity_specs():
    feedback = load_campaign_spec("feedback")
    arms = {(c.planner.name, c.controller.name) for c in feedback.cells()}
    assert arms == {(p, c) for p in ("nominal", "stochastic") for c in ("pd", "wbc")}
    assert [g.name for g in feedback.gaits] == ["solo12_trot", "solo12_bound"]
    assert feedback.scenarios == ("flat", "debris") and feedback.trials == 100
    assert len(feedback.cells()) == 16
    assert len(plan_work(feedback, set(), synthetic_planner)) == 4  # controllers share plans

    sens = load_campaign_spec("sensitivity")
    counts = {g.name: len(sens.points(g)) for g in sens.gaits}
    assert counts == {"solo12_trot": 15, "solo12_bound": 12}
    assert len(sens.cells()) == 108
    # plans: 2 gaits x 2 planners, plus the trot's step lengths 0.2 and 0.28 x 2 planners
    assert len(plan_work(sens, set(), synthetic_planner)) == 8
    trot = sens.gaits[0]
    values = [
        (p.values.get("simulation.push_sigma"), p.values.get("simulation.friction"))
        for p in sens.points(trot)
    ]
    assert (3.87, 0.3) in values and (15.0, 0.6) in values
    scenario = sens.scenario(trot, "debris", sens.points(trot)[1])
    assert (scenario.push_sigma, scenario.friction) == (0.0, 0.4)


def test_shipped_closed_loop_spec():
    from robust_centroidal.control import CONTROLLER_NAMES

    if "mpc" not in CONTROLLER_NAMES:
        pytest.skip("the mpc controller is not in robust_centroidal.control yet")
    spec = load_campaign_spec("closed_loop")
    arms = [(c.planner.name, c.controller.name) for c in spec.cells() if c.scenario == "flat"]
    assert arms[:6] == [
        ("nominal", "pd"),
        ("nominal", "mpc"),
        ("nominal", "mpc_bounded"),
        ("stochastic", "pd"),
        ("stochastic", "smpc"),
        ("stochastic", "smpc_adapt"),
    ]
    modes = {
        c.name: c.build(spec.scenario(spec.gaits[0], "flat")).to_dict() for c in spec.controllers
    }
    assert modes["smpc"]["mode"] == "stochastic" and modes["mpc"]["mode"] == "nominal"
    assert modes["smpc_adapt"]["footholds"] == "adapt"
    bounded = modes["mpc_bounded"]
    assert bounded["mode"] == "nominal" and bounded["reachability"] == "fallback"
    assert bounded["max_normal_force"] == 1.0
    assert spec.trials == 100 and len(spec.cells()) == 2 * 6 * 2


def test_shipped_robust_loop_spec():
    """The seven arms of the robust closed loop, their cones and the MPC's sigma0; the seed
    is not the tuning seed (77) of the spec's comment."""
    spec = load_campaign_spec("robust_loop")
    arms = {f"{c.planner.name}+{c.controller.name}" for c in spec.cells()}
    assert arms == {
        "nominal+pd", "stochastic+pd", "nominal+wbc", "nominal+wbc_margin",
        "stochastic+wbc_robust", "nominal+mpc", "stochastic+smpc_robust",
    }  # fmt: skip
    built = {
        c.name: c.build(spec.scenario(spec.gaits[0], "flat")).to_dict() for c in spec.controllers
    }
    assert built["wbc"]["cone"] == "plan" and built["wbc_robust"]["cone"] == "backed_off"
    assert (built["wbc_margin"]["cone"], built["wbc_margin"]["cone_margin"]) == ("margin", 0.15)
    smpc = built["smpc_robust"]
    assert (smpc["mode"], smpc["sigma0"]) == ("stochastic", "plan")
    assert smpc["wbc"]["cone"] == "backed_off"
    stochastic = next(p for p in spec.planners if p.name == "stochastic")
    assert stochastic.overrides["uncertainty"]["mu_sigma"] == 0.05
    assert spec.trials == 100 and spec.seed != 77 and len(spec.cells()) == 2 * 7 * 2


# ------------------------------------------------------------------------------------------
# store
# ------------------------------------------------------------------------------------------

#: The trials table with the controller axis but before sweeps and the controller metrics.
_TABLE_V2 = """
CREATE TABLE trials (
    id INTEGER PRIMARY KEY, campaign TEXT NOT NULL, gait TEXT NOT NULL, planner TEXT NOT NULL,
    controller TEXT NOT NULL DEFAULT 'pd', scenario TEXT NOT NULL, trial INTEGER NOT NULL,
    seed INTEGER NOT NULL, status TEXT NOT NULL, error TEXT, fell INTEGER, slippage REAL,
    slippage_outside_push REAL, metrics TEXT, runtime_s REAL, version TEXT NOT NULL,
    config_hash TEXT NOT NULL, series_path TEXT, created TEXT NOT NULL,
    UNIQUE (campaign, gait, planner, controller, scenario, trial));
"""


def _old_db(path, table, controller):
    cols = "id, campaign, gait, planner, scenario, trial, seed, status, slippage, version, "
    cols += "config_hash, created" + (", controller" if controller else "")
    values = "9, 'c', 'g', 'p', 'flat', 0, 1, 'ok', 0.5, 'v', 'h', 'now'"
    values += ", 'wbc'" if controller else ""
    old_database(path, table, f"INSERT INTO trials ({cols}) VALUES ({values})")


@pytest.mark.parametrize(("table", "controller"), [(TRIALS_TABLE_V1, None), (_TABLE_V2, "wbc")])
def test_store_migrates_older_databases_to_points_and_controller_metrics(
    tmp_path, table, controller
):
    db = tmp_path / "old.sqlite"
    _old_db(db, table, controller)
    with CampaignStore(db, read_only=True) as store:  # read as migrated, nothing written
        (row,) = store.trials()
        assert (row["point"], row["controller"]) == ("", controller or "pd")
        assert row["demand_violation_rate"] is None and row["controller_spec"] is None
    with sqlite3.connect(db) as con:
        assert "point" not in {r[1] for r in con.execute("PRAGMA table_info(trials)")}
    with CampaignStore(db) as store:
        cols = {r["name"] for r in store.conn.execute("PRAGMA table_info(trials)")}
        assert {
            "point",
            "controller",
            "controller_spec",
            "demand_violation_rate",
            "qp_failures",
        } <= cols
        assert store._trial_key() == [
            "campaign", "gait", "planner", "controller", "scenario", "point", "engine", "trial"
        ]  # fmt: skip
        (row,) = store.trials()
        assert (row["id"], row["point"], row["slippage"]) == (9, "", 0.5)
        assert row["controller"] == (controller or "pd") and row["qp_failures"] is None
        arm = controller or "pd"
        new = [
            TrialRow("c", "g", "p", "flat", 0, 1, "ok", "h", "v", controller=arm, point=pt)
            for pt in ("", '{"simulation.friction":0.3}')
        ]
        assert store.insert_trials(new) == 1  # the row without a point exists already
        assert store.done_trials("c") == {
            ("g", "p", arm, "flat", "", "pybullet", 0),
            ("g", "p", arm, "flat", '{"simulation.friction":0.3}', "pybullet", 0),
        }
        counts = store.cell_counts("c", by_point=True)
        assert counts[("g", "p", arm, "flat", "")]["done"] == 1
    with CampaignStore(db) as store:  # opening again changes nothing
        assert len(store.trials()) == 2


def test_controller_spec_and_metrics_columns_round_trip(tmp_path):
    db = tmp_path / "new.sqlite"
    spec = {"name": "wbc", "force_weight": 1.0}
    metrics = {"slippage": 0.1, "demand_violation_rate": 0.25, "qp_failures": 3}
    with CampaignStore(db) as store:
        store.insert_trials(
            [
                TrialRow(
                    "c", "g", "p", "flat", 0, 1, "ok", "h", "v", metrics=metrics,
                    controller="w", controller_spec=spec,
                )
            ]
        )  # fmt: skip
        (row,) = store.trials()
    assert json.loads(row["controller_spec"]) == spec
    assert (row["demand_violation_rate"], row["qp_failures"]) == (0.25, 3)


def test_a_campaign_stored_before_the_axes_resumes(tmp_path):
    """A stored spec without controllers / sweep keys (an older version) means [pd], no sweep:
    resuming it with today's spec is allowed; another controller list is not."""
    spec = {k: v for k, v in axes_spec("old").items() if k != "controllers"}
    db = tmp_path / "old.sqlite"
    run_campaign(spec, db, trials=1, executor="serial", planner=synthetic_planner, progress=False)
    with CampaignStore(db) as store:
        stored = store.campaign("old")["spec"]
        for key in ("controllers", "sweep", "sweep_mode"):
            stored.pop(key)
        store.save_campaign("old", stored, "0.1.0")
    again = run_campaign(
        spec, db, trials=2, executor="serial", resume=True, planner=synthetic_planner,
        progress=False,
    )  # fmt: skip
    assert again.ran == 2 and again.skipped == 2
    with pytest.raises(ConfigError, match="was run with other controllers"):
        run_campaign(
            {**spec, "controllers": ["pd", "wbc"]}, db, resume=True, executor="serial",
            planner=synthetic_planner, progress=False,
        )  # fmt: skip


# ------------------------------------------------------------------------------------------
# a campaign with two controllers
# ------------------------------------------------------------------------------------------


@pytest.mark.slow
def test_controller_campaign_runs_resumes_and_records_each_controller(tmp_path):
    """pd and a wbc arm with an option on synthetic standing plans: one plan per planner, the
    rows name the arm and store the controller's settings; wbc rows carry its metrics, pd rows
    NULL; trial i meets the same push under both controllers."""
    db = tmp_path / "axes.sqlite"
    calls = []

    def planner(config, mode):
        calls.append(mode)
        return synthetic_planner(config, mode)

    first = run_campaign(
        axes_spec(), db, trials=1, executor="serial", planner=planner, progress=False
    )
    assert first.ran == 4 and sorted(calls) == ["nominal", "stochastic"]
    again = run_campaign(
        axes_spec(), db, executor="local", workers=2, resume=True, planner=planner, progress=False
    )
    assert again.ran == 4 and again.skipped == 4 and len(calls) == 2

    with CampaignStore(db, read_only=True) as store:
        rows = store.trials("axes")
    assert len(rows) == 8 and all(r["status"] in ("ok", "fell") for r in rows), rows[0]["error"]
    pushes: dict[int, list] = {}
    for row in rows:
        settings = json.loads(row["controller_spec"])
        with np.load(db.parent / row["series_path"]) as data:
            meta = json.loads(str(data["meta"]))
        pushes.setdefault(row["trial"], []).append(meta["disturbance"]["push"])
        if row["controller"] == "pd":
            assert settings == {"name": "pd", "kp": 4.0, "kd": 0.2}  # the scenario's gains
            assert row["demand_violation_rate"] is None and row["qp_failures"] is None
            assert "+" not in row["series_path"].split("/")[-3]
        else:
            assert row["controller"] == "wbc_soft" and settings["name"] == "wbc"
            assert settings["force_weight"] == 0.5
            assert 0.0 <= row["demand_violation_rate"] <= 1.0 and row["qp_failures"] >= 0
            assert row["series_path"].split("/")[-3] == f"{row['planner']}+wbc_soft"
    assert all(len(p) == 4 and all(x == p[0] for x in p) for p in pushes.values())
    assert pushes[0] != pushes[1]
    table = format_status(campaign_status(db))
    assert "wbc_soft" in table and "controller" in table and "8/8 trials" in table


def test_a_controller_option_sweep_changes_only_that_arm():
    """``controllers.<arm>.<option>``: the arm's cells carry the point's option (built into the
    task's controller), the other arms and the plans do not change."""
    from robust_centroidal.campaign.executor import BatchTask

    spec = load_campaign_spec(axes_spec(sweep={"controllers.wbc_soft.force_weight": [0.5, 2.0]}))
    cells = spec.cells()
    assert len(cells) == 2 * 2 * 2
    for cell in cells:
        options = dict(cell.controller.options)
        if cell.controller.name == "wbc_soft":
            assert options == {
                "force_weight": cell.point.values["controllers.wbc_soft.force_weight"]
            }
        else:
            assert options == {}
    assert len(plan_work(spec, set(), synthetic_planner)) == 2  # one plan per planner
    cell = next(c for c in cells if c.controller.name == "wbc_soft" and c.point.values[
        "controllers.wbc_soft.force_weight"] == 2.0)  # fmt: skip
    task = BatchTask(
        campaign="c", gait="g", planner="p", scenario=spec.scenario(cell.gait, "flat"),
        config_hash="h", plan_path="x", trials=((0, 1),), controller=cell.controller.name,
        controller_type=cell.controller.controller, controller_options=cell.controller.options,
    )  # fmt: skip
    assert task.make_controller().to_dict()["force_weight"] == 2.0
    with pytest.raises(ConfigError, match=r"campaign.sweep.controllers.wbc_soft.force_weight\[0\]"):
        load_campaign_spec(axes_spec(sweep={"controllers.wbc_soft.force_weight": [-1.0]}))


def test_set_chooses_the_gaits_and_scenarios_of_a_shipped_campaign():
    spec = load_campaign_spec("robust_loop")
    assert {(c.gait.name, c.scenario) for c in spec.cells()} == {
        (g, s) for g in ("solo12_trot", "solo12_bound") for s in ("flat", "debris")
    }
    one = spec.with_settings([("gaits", ["solo12_trot"]), ("scenarios", ["flat"])])
    assert {(c.gait.name, c.scenario) for c in one.cells()} == {("solo12_trot", "flat")}
    assert [c.name for c in one.controllers] == [c.name for c in spec.controllers]
    other = spec.with_settings([("gaits", ["anymal_trot"])])  # another robot, as reproduce --gaits
    assert [g.name for g in other.gaits] == ["anymal_trot"]


@pytest.mark.parametrize(
    ("setting", "message"),
    [
        (("gaits", "solo12_trot"), r"--set gaits: campaign.gaits must be a non-empty list"),
        (("gaits", ["no_such_gait"]), r"--set gaits: .*no_such_gait"),
        (("scenarios", ["flat", "ice"]), r"--set scenarios: .*ice"),
    ],
)
def test_set_gaits_and_scenarios_reject_bad_values_naming_the_field(setting, message):
    with pytest.raises(ConfigError, match=message):
        load_campaign_spec("robust_loop").with_settings([setting])
