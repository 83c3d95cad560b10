"""A pool worker killed with SIGKILL: the pool restarts, the lost batch is re-run once, a batch
whose process dies twice becomes error rows, and the campaign finishes."""

from __future__ import annotations

import multiprocessing
import os
import signal
import sqlite3
import threading
import time
from pathlib import Path

import pytest
import yaml

from robust_centroidal.campaign import run_campaign, synthetic_planner, trial_seed
from robust_centroidal.campaign.executor import BatchTask, LocalExecutor, run_batch
from robust_centroidal.cli import main
from test_campaign import assert_complete, tiny_spec

pytestmark = pytest.mark.integration

#: trial index whose worker kills itself every time, and the one that does so only once
ALWAYS, ONCE = 2, 4


def dying_batch(task: BatchTask):
    """Run the batch, unless it holds trial ALWAYS (SIGKILL of this worker every time) or
    trial ONCE on its first start (a marker file in the batch's series folder says so)."""
    index = task.trials[0][0]
    marker = Path(task.series_dir) / f"started_{index}"
    first = not marker.exists()
    marker.touch()
    if index == ALWAYS or (index == ONCE and first):
        os.kill(os.getpid(), signal.SIGKILL)
    return run_batch(task)


def _task_maker(tmp_path: Path):
    """``task(i)``: a one-trial batch of trial i on a synthetic plan (planned once, serially)."""
    from robust_centroidal.campaign import load_campaign_spec

    spec = tiny_spec("plans", trials=1)
    spec["planners"] = spec["planners"][:1]
    summary = run_campaign(
        spec, tmp_path / "plans.sqlite", executor="serial", planner=synthetic_planner,
        progress=False,
    )  # fmt: skip
    plan = summary.plans[0]
    loaded = load_campaign_spec(spec)
    scenario = loaded.scenario(loaded.gaits[0], "flat")
    series = tmp_path / "series"
    series.mkdir()

    def task(i: int) -> BatchTask:
        return BatchTask(
            campaign="c",
            gait="g",
            planner="p",
            scenario=scenario,
            config_hash=plan.config_hash,
            plan_path=str(plan.path.resolve()),
            trials=((i, trial_seed(3, i)),),
            series_dir=str(series),
        )

    return task


@pytest.mark.slow
def test_lost_batches_are_rerun_once_and_twice_dead_batches_are_errors(tmp_path):
    task = _task_maker(tmp_path)
    pool = LocalExecutor(2, batch=dying_batch)
    try:
        for i in range(7):
            pool.submit(task(i), {})
        outcomes = {o.trials[0].trial: o.trials[0] for o in pool.completed(block=True)}
    finally:
        pool.close()
    assert sorted(outcomes) == list(range(7))
    assert outcomes[ALWAYS].status == "error"
    assert "worker process died twice running this batch" in outcomes[ALWAYS].error
    # ALWAYS and ONCE were lost (once each, or together in one break) and re-run
    assert pool.restarts >= 1 and pool.retried_trials >= 2
    # every other batch ran to completion, with the metrics it has when nothing dies
    for i, got in outcomes.items():
        if i == ALWAYS:
            continue
        assert got.status in ("ok", "fell"), got.error
        reference = run_batch(task(i)).trials[0]
        assert got.metrics == reference.metrics


def _kill_one_worker_once_rows_exist(db: Path, killed: list[int], timeout_s: float = 120.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            with sqlite3.connect(db, timeout=1.0) as conn:
                query = "SELECT COUNT(*) FROM trials WHERE status != 'error'"
                rows = conn.execute(query).fetchone()[0]
        except sqlite3.Error:
            rows = 0
        workers = multiprocessing.active_children()
        if rows and workers:
            os.kill(workers[0].pid, signal.SIGKILL)
            killed.append(workers[0].pid)
            return
        time.sleep(0.05)


@pytest.mark.slow
def test_campaign_survives_a_killed_worker(tmp_path, capsys):
    """The command line run of a campaign whose pool worker gets SIGKILL: exit 0, every trial
    stored, the restart reported."""
    spec = tiny_spec("sigkill", trials=8, batch_size=1)
    path = tmp_path / "spec.yaml"
    path.write_text(yaml.safe_dump(spec))
    db = tmp_path / "results.sqlite"
    killed: list[int] = []
    killer = threading.Thread(target=_kill_one_worker_once_rows_exist, args=(db, killed))
    killer.start()
    try:
        code = main(["campaign", str(path), "--out", str(db), "--workers", "2", "--no-progress"])
    finally:
        killer.join()
    out = capsys.readouterr().out
    assert killed, "no worker was killed"
    assert code == 0
    assert "a worker process died 1 time(s): pool restarted" in out and "retried" in out
    assert_complete(db, spec)


@pytest.mark.slow
def test_a_task_submitted_to_a_broken_pool_runs_on_its_replacement(tmp_path):
    """A worker dies before the runner collects: submitting the next task restarts the pool
    instead of raising BrokenProcessPool, and both tasks give outcomes (the lost one re-run)."""
    from concurrent.futures import wait

    task = _task_maker(tmp_path)
    pool = LocalExecutor(1, batch=dying_batch)
    try:
        pool.submit(task(ONCE), {})
        done, _ = wait(list(pool._pending), timeout=60.0)  # the worker kills itself
        assert done, "the worker did not die"
        pool.submit(task(0), {})
        outcomes = {o.trials[0].trial: o.trials[0] for o in pool.completed(block=True)}
    finally:
        pool.close()
    assert sorted(outcomes) == [0, ONCE]
    assert all(o.status in ("ok", "fell") for o in outcomes.values())
    assert pool.restarts == 1 and pool.retried_trials == 1
