"""The engine axis of campaigns: specs, cells, the store's engine column and its migration,
runs in both engines, and the report's per-engine, side-by-side and engine-effect tables."""

from __future__ import annotations

import json
import sqlite3

import pytest

from helpers import old_database, short_planners
from robust_centroidal.campaign import (
    CampaignStore,
    campaign_status,
    format_status,
    load_campaign_spec,
    run_campaign,
    synthetic_planner,
)
from robust_centroidal.campaign.runner import plan_work
from robust_centroidal.campaign.store import TrialRow, series_relpath
from robust_centroidal.errors import ConfigError


def engines_spec(name: str = "engines", **extra: object) -> dict:
    spec = {
        "name": name,
        "gaits": ["solo12_trot"],
        "planners": short_planners(),
        "scenarios": ["flat"],
        "engines": ["pybullet", "mujoco"],
        "trials": 3,
        "seed": 5,
        "simulation": {"push_start_min": 0.05, "push_duration": 0.1, "push_sigma": 20.0},
    }
    spec.update(extra)
    return spec


def test_engines_are_an_axis_of_the_cells():
    spec = load_campaign_spec(engines_spec())
    assert spec.engine_names == ("pybullet", "mujoco")
    assert [c.key for c in spec.cells()] == [
        ("solo12_trot", p, "pd", "flat", "", e)
        for p in ("nominal", "stochastic")
        for e in ("pybullet", "mujoco")
    ]
    cell = spec.cells()[1]
    assert spec.scenario(cell.gait, "flat", cell.point, cell.engine).engine == "mujoco"
    assert spec.to_dict()["engines"] == ["pybullet", "mujoco"]


def test_one_engine_by_default_or_by_the_simulation_section():
    plain = load_campaign_spec({k: v for k, v in engines_spec().items() if k != "engines"})
    assert plain.engine_names == ("pybullet",) and len(plain.cells()) == 2
    assert plain.to_dict()["engines"] == ["pybullet"]
    mujoco = plain.with_settings([("simulation.engine", "mujoco")])
    assert mujoco.engine_names == ("mujoco",)
    assert {c.engine for c in mujoco.cells()} == {"mujoco"}
    both = plain.with_settings([("engines", ["mujoco", "pybullet"])])
    assert both.engine_names == ("mujoco", "pybullet")


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"engines": ["pybullet", "gazebo"]}, r"campaign.engines\[1\] must be one of"),
        ({"engines": ["mujoco", "mujoco"]}, "campaign.engines has the name 'mujoco' twice"),
        ({"engines": []}, "campaign.engines must be a non-empty list"),
        (
            {"simulation": {"engine": "pybullet"}},
            "campaign.simulation.engine and campaign.engines both choose the engine",
        ),
        (
            {"engines": None, "simulation": {"flat": {"engine": "mujoco"}}},
            "campaign.simulation.flat.engine: the engine is the campaign's",
        ),
        (
            {"engines": None, "sweep": {"simulation.engine": ["pybullet", "mujoco"]}},
            "sweep the engines with campaign.engines",
        ),
        (
            {"engines": ["mujoco"], "simulation": {"restitution": 0.5}},
            "restitution must be 0 with the mujoco engine",
        ),
    ],
)
def test_bad_engine_choices_fail_in_one_line(changes, message):
    spec = engines_spec(**changes)
    spec = {k: v for k, v in spec.items() if v is not None}
    with pytest.raises(ConfigError, match=message):
        load_campaign_spec(spec)


_TABLE_V3 = """
CREATE TABLE trials (
    id INTEGER PRIMARY KEY, campaign TEXT NOT NULL, gait TEXT NOT NULL, planner TEXT NOT NULL,
    controller TEXT NOT NULL DEFAULT 'pd', scenario TEXT NOT NULL,
    point TEXT NOT NULL DEFAULT '', trial INTEGER NOT NULL, seed INTEGER NOT NULL,
    status TEXT NOT NULL, error TEXT, fell INTEGER, slippage REAL, metrics TEXT,
    runtime_s REAL, version TEXT NOT NULL, config_hash TEXT NOT NULL, series_path TEXT,
    created TEXT NOT NULL,
    UNIQUE (campaign, gait, planner, controller, scenario, point, trial));
"""


def test_store_migrates_databases_before_engines_with_pybullet(tmp_path):
    db = tmp_path / "v3.sqlite"
    old_database(
        db,
        _TABLE_V3,
        "INSERT INTO trials (id, campaign, gait, planner, controller, scenario, point, trial, "
        "seed, status, slippage, version, config_hash, created) "
        "VALUES (4, 'c', 'g', 'p', 'wbc', 'flat', '', 0, 1, 'ok', 0.5, 'v', 'h', 'now')",
    )
    with CampaignStore(db, read_only=True) as store:  # read as migrated, nothing written
        (row,) = store.trials()
        assert row["engine"] == "pybullet"
    with sqlite3.connect(db) as con:
        assert "engine" not in {r[1] for r in con.execute("PRAGMA table_info(trials)")}
    with CampaignStore(db) as store:
        assert "engine" in store._trial_key()
        (row,) = store.trials()
        assert (row["id"], row["engine"], row["controller"], row["slippage"]) == (
            4,
            "pybullet",
            "wbc",
            0.5,
        )
        new = [
            TrialRow("c", "g", "p", "flat", 0, 1, "ok", "h", "v", controller="wbc", engine=e)
            for e in ("pybullet", "mujoco")
        ]
        assert store.insert_trials(new) == 1  # the pybullet row exists already
        assert store.done_trials("c") == {
            ("g", "p", "wbc", "flat", "", "pybullet", 0),
            ("g", "p", "wbc", "flat", "", "mujoco", 0),
        }
        assert store.done_keys("c", "wbc", engine="mujoco") == {("g", "p", "flat", 0)}
        counts = store.cell_counts("c", by_engine=True)
        assert counts[("g", "p", "wbc", "flat", "mujoco")]["done"] == 1
    old = series_relpath(db, "c", "g", "p", "flat", 3)
    assert old.endswith("v3_trials/c/g/p/flat/trial_00003.npz")  # PyBullet's paths unchanged
    mujoco = series_relpath(db, "c", "g", "p", "flat", 3, engine="mujoco")
    assert mujoco.endswith("v3_trials/c/mujoco/g/p/flat/trial_00003.npz")


def test_a_campaign_stored_before_engines_resumes_in_pybullet(tmp_path):
    """A spec stored without ``engines`` has the fingerprint of one in PyBullet."""
    db = tmp_path / "old.sqlite"
    plain = {k: v for k, v in engines_spec("old", trials=1).items() if k != "engines"}
    run_campaign(plain, db, executor="serial", planner=synthetic_planner, progress=False)
    with sqlite3.connect(db) as con:
        (text,) = con.execute("SELECT spec FROM campaigns").fetchone()
        stored = json.loads(text)
        assert stored.pop("engines") == ["pybullet"]
        con.execute("UPDATE campaigns SET spec = ?", (json.dumps(stored),))
    again = run_campaign(
        plain, db, executor="serial", planner=synthetic_planner, progress=False, resume=True
    )
    assert again.ran == 0 and again.skipped == 2


@pytest.mark.slow
@pytest.mark.integration
def test_an_engines_campaign_stores_both_engines_and_reports_them(tmp_path):
    """Every cell has rows of both engines with the same seeds; resuming adds nothing; the
    report compares the arms per engine, side by side, and each arm across the engines."""
    from robust_centroidal.reporting import build_report

    db = tmp_path / "engines.sqlite"
    summary = run_campaign(
        engines_spec(), db, executor="serial", planner=synthetic_planner, progress=False
    )
    assert summary.ran == 12
    with CampaignStore(db, read_only=True) as store:
        rows = store.trials("engines")
    by = {(r["planner"], r["engine"], r["trial"]): r for r in rows}
    assert {e for _, e, _ in by} == {"pybullet", "mujoco"}
    for (planner, engine, trial), row in by.items():
        twin = by[(planner, "pybullet" if engine == "mujoco" else "mujoco", trial)]
        assert row["seed"] == twin["seed"] and row["status"] == "ok"
        assert (tmp_path / row["series_path"]).is_file()
        assert (f"/{engine}/" in row["series_path"]) == (engine == "mujoco")
    assert by[("nominal", "pybullet", 0)]["slippage"] != by[("nominal", "mujoco", 0)]["slippage"]
    status = format_status(campaign_status(db))
    assert "engine" in status.splitlines()[1] and "mujoco" in status
    again = run_campaign(
        engines_spec(), db, executor="serial", planner=synthetic_planner, progress=False,
        resume=True,
    )  # fmt: skip
    assert again.ran == 0
    spec = load_campaign_spec(engines_spec())
    with CampaignStore(db, read_only=True) as store:
        assert plan_work(spec, store.done_trials("engines"), synthetic_planner) == []
    out = tmp_path / "report"
    build_report(db, out, format="md", viewer=False)
    text = (out / "index.md").read_text()
    assert "## Engines side by side" in text and "## Engine effect" in text
    summary_md = (out / "summary.md").read_text()
    assert summary_md.count("| mujoco |") == 3 and summary_md.count("| pybullet |") == 3
    effect = [line for line in text.splitlines() if "mujoco vs pybullet" in line]
    assert len(effect) == 2 * 3  # two arms, three metrics, one cell
    csv = (out / "summary.csv").read_text().splitlines()
    assert "engine" in csv[0].split(",") and len(csv) == 1 + 2 * 3
