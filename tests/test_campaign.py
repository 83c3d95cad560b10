"""Monte Carlo campaigns: spec validation, crash-safe store, resume, executors, status.

The campaigns here are tiny (one gait of 55 knots, flat ground, a few trials). They plan with the
real pipeline (whole-body DDP warm start, SCP, DDP tracking); a few tests that are about failures
use synthetic standing plans.
"""

from __future__ import annotations

import importlib.util
import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from helpers import SHORT_GAIT, TRIALS_TABLE_V1, old_database, short_planners
from robust_centroidal.campaign import (
    METRIC_NAMES,
    NULLABLE_METRICS,
    CampaignError,
    CampaignStore,
    campaign_status,
    default_planner,
    format_status,
    load_campaign_spec,
    run_campaign,
    synthetic_planner,
    trial_seed,
    whole_body_available,
)
from robust_centroidal.campaign.executor import _PLAN_CACHE
from robust_centroidal.errors import ConfigError

pytestmark = pytest.mark.integration

PLANNER_NAME = "default"
PLANNER = default_planner


def tiny_spec(name: str = "tiny", trials: int = 2, **extra: object) -> dict:
    """One gait, nominal and stochastic planners, flat ground, pushes early enough to matter."""
    spec = {
        "name": name,
        "gaits": ["solo12_trot"],
        "planners": short_planners(),
        "scenarios": ["flat"],
        "trials": trials,
        "seed": 7,
        "simulation": {"push_start_min": 0.05, "push_duration": 0.1, "push_sigma": 30.0},
    }
    spec.update(extra)
    return spec


def rows_of(db: Path, campaign: str | None = None) -> list[dict]:
    with CampaignStore(db, create=False) as store:
        return store.trials(campaign)


def metrics_by_key(db: Path, campaign: str) -> dict[tuple, tuple]:
    return {
        (r["gait"], r["planner"], r["scenario"], r["trial"]): (
            r["status"],
            r["seed"],
            *(r[m] for m in METRIC_NAMES),
        )
        for r in rows_of(db, campaign)
    }


def assert_complete(db: Path, spec: dict) -> None:
    """Every trial once, complete rows, every series file present and loadable."""
    rows = rows_of(db, spec["name"])
    n_cells = len(spec["gaits"]) * len(spec["planners"]) * len(spec["scenarios"])
    keys = [(r["gait"], r["planner"], r["scenario"], r["trial"]) for r in rows]
    assert len(keys) == len(set(keys)) == n_cells * spec["trials"]
    for row in rows:
        assert row["seed"] == trial_seed(spec["seed"], row["trial"])
        assert row["status"] in ("ok", "fell"), row["error"]
        for name in METRIC_NAMES:
            if name not in NULLABLE_METRICS:
                assert row[name] is not None, (name, row)
        assert (row["fall_time"] is not None) == (row["status"] == "fell")
        assert row["runtime_s"] > 0 and row["version"] and row["config_hash"]
        path = db.parent / row["series_path"]
        with np.load(path) as data:
            meta = json.loads(str(data["meta"]))
            assert data["t"].size > 1
        assert meta["seed"] == row["seed"]
        assert meta["metrics"]["slippage"] == pytest.approx(row["slippage"])


def test_paper_spec_loads():
    spec = load_campaign_spec("paper")
    assert [g.name for g in spec.gaits] == ["solo12_trot", "solo12_bound"]
    assert [p.mode for p in spec.planners] == ["nominal", "stochastic"]
    assert spec.scenarios == ("flat", "debris") and spec.trials == 100
    assert len(spec.cells()) == 8
    json.dumps(spec.to_dict())
    assert spec.with_trials(5).trials == 5


def test_whole_body_probe_finds_the_real_dependencies():
    """The probe looks for what the whole-body stage imports (Crocoddyl, example-robot-data)."""
    found = all(importlib.util.find_spec(m) for m in ("crocoddyl", "example_robot_data"))
    assert whole_body_available() is found is True


def _plan_meta(db: Path) -> dict[str, dict]:
    metas = {}
    for plan in campaign_status(db)["plans"]:
        with np.load(db.parent / plan["path"]) as data:
            metas[plan["planner"]] = json.loads(str(data["meta"]))
            assert {"q", "v", "tau"} <= set(data.files)
    return metas


def test_trial_seeds_depend_on_base_and_index_only():
    seeds = [trial_seed(3, i) for i in range(50)]
    assert seeds == [trial_seed(3, i) for i in range(50)]
    assert len(set(seeds)) == 50 and all(0 <= s < 2**32 for s in seeds)
    assert trial_seed(4, 0) != trial_seed(3, 0)


def _overrides(overrides: dict) -> dict:
    """A spec change: one stochastic planner with these config overrides."""
    return {"planners": [{"name": "custom", "mode": "stochastic", "overrides": overrides}]}


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"trials": 0}, "campaign.trials must be >= 1, got 0"),
        ({"seed": -1}, "campaign.seed must be"),
        ({"scenarios": ["rocky"]}, "campaign.scenarios[0] must be one of ['flat', 'debris']"),
        ({"planners": ["robust"]}, "campaign.planners[0].mode must be one of ['nominal', 'sto"),
        ({"planners": [{"name": "a", "mode": "nominal", "extra": 1}]}, "unknown key(s)"),
        (
            {"planners": [{"name": "a", "mode": "nominal", "overrides": {"cost": {"com": -1}}}]},
            "cost.com must be >= 0",
        ),
        ({"gaits": ["solo12_gallop"]}, "campaign.gaits[0]: unknown config 'solo12_gallop'"),
        ({"gaits": []}, "campaign.gaits must be a non-empty list"),
        ({"simulation": {"push_sigma": -1.0}}, "scenario.push_sigma must be in"),
        ({"simulation": {"gravity": 1.0}}, "unknown key(s) in campaign.simulation: gravity"),
        ({"batch_size": 0}, "campaign.batch_size must be"),
        ({"workerz": 2}, "unknown key(s) in campaign: workerz"),
        ({"name": "a b"}, "campaign.name must be a name"),
        # every section of a planner's overrides is validated when the spec loads
        (_overrides({"uncertainty": {"friction_rsk": 0.1}}), "uncertainty: friction_rsk; valid"),
        (_overrides({"uncertainty": {"friction_risk": 0.7}}), "friction_risk must be in (0, 0.5)"),
        (_overrides({"wholebody": {"rounds": 0}}), "wholebody.rounds must be in [1, 20], got 0"),
        (_overrides({"wholebody": {"settings": {"sovler": "fddp"}}}), "wholebody.settings: sovler"),
        (_overrides({"wholebody": {"weights": {"swing_foot": -1}}}), "swing_foot must be >= 0"),
        (_overrides({"simulation": {"fricton": 0.3}}), "unknown key(s) in simulation: fricton"),
        (_overrides({"simulation": {"debris": {"kp": -1}}}), "simulation: scenario.kp must be in"),
    ],
)
def test_bad_spec_field_fails_before_any_work(tmp_path, change, message):
    """Nothing is written: the spec (every planner config, every scenario) is checked first."""
    db = tmp_path / "bad.sqlite"
    with pytest.raises(ConfigError) as info:
        run_campaign(tiny_spec(**change), db, executor="serial", progress=False)
    assert message in str(info.value)
    assert not db.exists() and not list(tmp_path.iterdir())


def test_bad_run_options_fail_before_any_work(tmp_path):
    db = tmp_path / "bad.sqlite"
    with pytest.raises(ConfigError, match="executor must be one of local, serial, ray"):
        run_campaign(tiny_spec(), db, executor="slurm", progress=False)
    with pytest.raises(ConfigError, match="workers must be"):
        run_campaign(tiny_spec(), db, workers=0, progress=False)
    with pytest.raises(ConfigError, match="campaign.trials must be"):
        run_campaign(tiny_spec(), db, trials=-3, progress=False)
    assert not db.exists()


_KILLED_SCRIPT = """
import json, sys
from robust_centroidal.campaign import default_planner, run_campaign, synthetic_planner
planner = synthetic_planner if sys.argv[3] == "synthetic" else default_planner
run_campaign(json.loads(sys.argv[1]), sys.argv[2], executor="local", workers=1,
             planner=planner, progress=False)
"""


def _count_rows(db: Path) -> int:
    if not db.exists():
        return 0
    try:
        with sqlite3.connect(db, timeout=1.0) as conn:
            return conn.execute("SELECT COUNT(*) FROM trials").fetchone()[0]
    except sqlite3.OperationalError:  # schema not created yet
        return 0


def _run_until_rows(spec: dict, db: Path, timeout_s: float = 60.0) -> int:
    """Start a campaign in a subprocess and SIGKILL it once some rows exist; rows at the kill."""
    proc = subprocess.Popen(
        [sys.executable, "-c", _KILLED_SCRIPT, json.dumps(spec), str(db), PLANNER_NAME],
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    try:
        deadline = time.monotonic() + timeout_s
        while (rows := _count_rows(db)) == 0 and proc.poll() is None:
            assert time.monotonic() < deadline, "no trial stored in time"
            time.sleep(0.02)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
        assert proc.returncode == -signal.SIGKILL, proc.stderr.read().decode()
        assert _group_exits(proc.pid, timeout_s=10.0), "orphaned workers still run"
        return rows
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.stderr.close()


def _group_exits(pgid: int, timeout_s: float) -> bool:
    """Whether every process of the group ends (pool workers watch their parent) in time."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            os.killpg(pgid, 0)
        except ProcessLookupError:
            return True
        time.sleep(0.1)
    return False


@pytest.mark.slow
def test_sigkill_mid_campaign_then_resume(tmp_path):
    spec = tiny_spec("killed", trials=8, batch_size=1)
    db = tmp_path / "results.sqlite"
    rows_at_kill = _run_until_rows(spec, db)
    total = 2 * spec["trials"]
    assert 0 < rows_at_kill < total

    status = campaign_status(db)["campaigns"][0]
    assert status["name"] == "killed" and 0 < status["totals"]["missing"] < total
    with pytest.raises(CampaignError, match="resume"):
        run_campaign(spec, db, executor="serial", planner=PLANNER, progress=False)

    summary = run_campaign(
        spec, db, executor="serial", resume=True, planner=PLANNER, progress=False
    )
    assert summary.ran + summary.skipped == total and summary.ran < total
    assert not any(p.planned for p in summary.plans), "resume must reuse the stored plans"
    assert_complete(db, spec)
    assert not list(tmp_path.rglob("*.tmp.npz"))

    again = run_campaign(spec, db, resume=True, planner=PLANNER, progress=False)
    assert again.ran == 0 and again.skipped == total
    with pytest.raises(ConfigError, match="run with other seed"):
        run_campaign({**spec, "seed": 8}, db, resume=True, planner=PLANNER, progress=False)
    totals = campaign_status(db)["campaigns"][0]["totals"]
    assert [totals[k] for k in ("trials", "done", "missing", "error")] == [total, total, 0, 0]
    assert totals["ok"] + totals["fell"] == total

    # More trials per cell: only the new indices run.
    more = run_campaign(
        spec, db, trials=9, executor="serial", resume=True, planner=PLANNER, progress=False
    )
    assert more.ran == 2 and more.skipped == total
    assert_complete(db, {**spec, "trials": 9})


@pytest.mark.slow
def test_executors_give_the_same_metrics(tmp_path):
    """Serial, local pool and Ray runs of one spec, as three campaigns of one store."""
    db = tmp_path / "same.sqlite"
    spec = tiny_spec("serial", trials=2, batch_size=1)
    run_campaign(spec, db, executor="serial", planner=PLANNER, progress=False)
    plan_paths = {str((db.parent / p["path"]).resolve()) for p in campaign_status(db)["plans"]}
    assert plan_paths <= set(_PLAN_CACHE), "plans are cached per process"
    reference = metrics_by_key(db, "serial")
    for planner, meta in _plan_meta(db).items():  # planned by the real whole-body pipeline
        assert meta["mode"] == planner and meta["status"] == "converged"
        assert meta["wholebody"]["tracking"]["status"] == "converged"

    events = []
    spec["name"] = "local"
    summary = run_campaign(
        spec, db, executor="local", workers=2, planner=PLANNER, progress=events.append
    )
    assert not any(p.planned for p in summary.plans), "plans are shared by the store"
    assert_complete(db, spec)
    assert events[-1].done == events[-1].total == 4
    assert metrics_by_key(db, "local") == reference

    # Common random numbers: trial i of both planners met the same push.
    pushes = {}
    for row in rows_of(db, "local"):
        with np.load(db.parent / row["series_path"]) as data:
            meta = json.loads(str(data["meta"]))
        pushes.setdefault(row["trial"], []).append(meta["disturbance"]["push"])
    assert all(p[0] == p[1] for p in pushes.values())
    assert pushes[0] != pushes[1]

    pytest.importorskip("ray", reason="ray is not installed: the Ray executor is not tested")
    spec["name"] = "ray"
    run_campaign(spec, db, executor="ray", workers=2, planner=PLANNER, progress=False)
    assert metrics_by_key(db, "ray") == reference
    assert [c["name"] for c in campaign_status(db)["campaigns"]] == ["serial", "local", "ray"]


def _fragile_planner(config, mode):
    """Plans that break: a planner that raises, and a plan whose nq does not fit the robot."""
    if config.gait.step_height == 0.05:
        raise RuntimeError("planner exploded")
    plan = synthetic_planner(config, mode)
    if mode == "stochastic":
        pad = lambda a: np.hstack([a, np.zeros((a.shape[0], 1))])  # noqa: E731
        plan = plan.with_whole_body(q=pad(plan.q), v=pad(plan.v), tau=pad(plan.tau))
    return plan


def test_errors_are_recorded_and_the_campaign_finishes(tmp_path):
    crash = {"gait": {**SHORT_GAIT["gait"], "step_height": 0.05}}
    spec = tiny_spec("fragile", trials=2)
    spec["planners"].append({"name": "crash", "mode": "nominal", "overrides": crash})
    db = tmp_path / "fragile.sqlite"
    summary = run_campaign(spec, db, executor="serial", planner=_fragile_planner, progress=False)
    assert summary.ran == 6 and summary.counts["error"] == 4
    by_planner = {}
    for row in rows_of(db):
        by_planner.setdefault(row["planner"], []).append(row)
    assert {r["status"] for r in by_planner["nominal"]} <= {"ok", "fell"}
    for row in by_planner["stochastic"]:
        assert row["status"] == "error" and "nq=19" in row["error"]
        assert row["series_path"] is None and row["slippage"] is None
    for row in by_planner["crash"]:
        assert row["status"] == "error" and "planner exploded" in row["error"]
    plans = {p["planner"]: p for p in campaign_status(db)["plans"]}
    assert plans["crash"]["status"] == "error" and plans["nominal"]["status"] == "converged"

    status = campaign_status(db)
    cells = {c["planner"]: c for c in status["campaigns"][0]["cells"]}
    assert cells["stochastic"]["error"] == 2 and cells["stochastic"]["missing"] == 0
    assert cells["nominal"]["ok"] + cells["nominal"]["fell"] == 2
    assert cells["nominal"]["mean_slippage"] is not None
    table = format_status(status)
    assert "campaign fragile" in table and "crash" in table and "6/6 trials" in table


def test_store_adds_metric_columns_to_an_older_database(tmp_path):
    """A database written before a metric column existed gets it, NULL in its old rows."""
    db = tmp_path / "old.sqlite"
    old_database(
        db,
        TRIALS_TABLE_V1,
        "INSERT INTO trials (campaign, gait, planner, scenario, trial, seed, status, slippage, "
        "version, config_hash, created) VALUES ('c', 'g', 'p', 'flat', 0, 1, 'ok', 0.5, 'v', "
        "'h', 'now')",
    )
    with CampaignStore(db) as store:
        rows = store.trials()
        assert len(rows) == 1 and rows[0]["slippage"] == 0.5
        assert rows[0]["slippage_outside_push"] is None
        cols = {r["name"] for r in store.conn.execute("PRAGMA table_info(trials)")}
        assert set(METRIC_NAMES) <= cols


def test_resume_plans_again_when_a_stored_plan_file_is_damaged(tmp_path):
    """A truncated plan file in the store is planned again on resume (not a crash)."""
    spec = tiny_spec("damaged", trials=1)
    db = tmp_path / "damaged.sqlite"
    first = run_campaign(spec, db, executor="serial", planner=synthetic_planner, progress=False)
    for plan in first.plans:
        data = plan.path.read_bytes()
        plan.path.write_bytes(data[: len(data) // 3])
    again = run_campaign(
        spec, db, trials=2, executor="serial", resume=True, planner=synthetic_planner,
        progress=False,
    )  # fmt: skip
    assert again.ran == 2 and all(p.planned for p in again.plans)
    assert_complete(db, {**spec, "trials": 2})


def test_store_migrates_an_older_database_to_the_controller_axis(tmp_path):
    """Old rows get controller 'pd' (ids kept); the key includes the controller, so another
    controller's trial of the same cell and index is a new row, not a duplicate."""
    from robust_centroidal.campaign.store import TrialRow, series_relpath

    db = tmp_path / "old.sqlite"
    old_database(
        db,
        TRIALS_TABLE_V1,
        "INSERT INTO trials (id, campaign, gait, planner, scenario, trial, seed, status, "
        "slippage, version, config_hash, created) VALUES (7, 'c', 'g', 'p', 'flat', 0, 1, 'ok', "
        "0.5, 'v', 'h', 'now')",
    )
    with CampaignStore(db) as store:
        (row,) = store.trials()
        assert (row["id"], row["controller"], row["slippage"]) == (7, "pd", 0.5)
        assert store.done_keys("c") == {("g", "p", "flat", 0)}
        assert store.done_keys("c", controller="wbc") == set()
        new = [
            TrialRow("c", "g", "p", "flat", 0, 1, "ok", "h", "v", controller=c)
            for c in ("pd", "wbc")
        ]
        assert store.insert_trials(new) == 1  # the pd row exists already
        rows = {r["controller"]: r for r in store.trials("c")}
        assert set(rows) == {"pd", "wbc"} and rows["pd"]["slippage"] == 0.5
        counts = store.cell_counts("c")
        assert counts[("g", "p", "pd", "flat")]["done"] == 1
        assert counts[("g", "p", "wbc", "flat")]["done"] == 1
    with CampaignStore(db) as store:  # opening again changes nothing
        assert len(store.trials()) == 2
    assert series_relpath(db, "c", "g", "p", "flat", 3).endswith("c/g/p/flat/trial_00003.npz")
    wbc = series_relpath(db, "c", "g", "p", "flat", 3, controller="wbc")
    assert wbc.endswith("c/g/p+wbc/flat/trial_00003.npz")
