"""Run a campaign: plan every distinct planner config once, run the missing trials, store them.

The cells of a campaign are (gait, planner, controller, scenario, sweep point). The main process
groups them by the plan they need, (gait, planner, config hash): the controllers, the scenarios
and the sweep points that do not change the planner config share one plan. It makes the plans
one after the other (a plan already in the store under the same config hash is reused) and
submits the trial batches of each plan as soon as it exists, so the workers simulate while the
next plan is being made. Results are written to the store as batches complete (see
:mod:`robust_centroidal.campaign.store`).
"""

from __future__ import annotations

import functools
import hashlib
import json
import logging
import math
import os
import sys
import time
from collections.abc import Callable, Iterable, Mapping
from contextlib import ExitStack
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..config.planner import PlannerConfig, check_int
from ..errors import ConfigError
from .executor import (
    BatchOutcome,
    BatchTask,
    Executor,
    SerialExecutor,
    check_executor,
    describe_error,
    make_executor,
)
from .spec import (
    FINGERPRINT_DEFAULTS,
    MAX_WORKERS,
    CampaignCell,
    CampaignError,
    CampaignSpec,
    GaitSpec,
    PlannerSpec,
    load_campaign_spec,
    trial_seed,
)
from .store import (
    CampaignStore,
    TrialRow,
    atomic_write,
    plans_dir,
    remove_stale_temporaries,
    series_relpath,
)

log = logging.getLogger(__name__)

#: A planner: (config, mode) -> PlanningOutcome, MotionPlan or a mapping of plan-file arrays.
Planner = Callable[[PlannerConfig, str], Any]
#: Wanted length of one task (a batch of trials) [s]: long enough to hide the task overhead.
TARGET_TASK_S = 1.0
#: Rough simulation speed used to size batches: control steps per second, and the time to save
#: one trial's series [s] (benchmarks/sim.py).
SIM_STEPS_PER_S = 5000.0
SAVE_S = 0.05
#: Tasks per worker at least, so that the last batches spread over the workers.
MIN_TASKS_PER_WORKER = 4
#: Rough cost of a control step of each controller relative to ``pd`` (batch sizing only).
CONTROLLER_COST = {"pd": 1.0, "wbc": 4.0, "mpc": 10.0}


def default_planner(config: PlannerConfig, mode: str) -> Any:
    """The paper's pipeline with the whole-body stage (the simulator needs q, v, tau)."""
    from ..pipeline import plan_motion

    return plan_motion(config, mode=mode, whole_body=True)


def synthetic_planner(config: PlannerConfig, mode: str, n_intervals: int | None = None) -> Any:
    """Standing plans for tests and benchmarks, no solver: the gait's horizon and knot period.

    ``nominal``: gravity-compensating feed-forward torques at ``q0``; ``stochastic``: the same
    with 2 % less feed-forward torque, so that the two plans (and their metrics) differ.
    """
    import dataclasses

    from ..robot.model import load_robot
    from ..sim.synthetic import standing_plan

    n = n_intervals or config.gait.n_knots
    plan = standing_plan(load_robot(config.robot), n_intervals=n, dt=config.gait.dt)
    meta = {**plan.meta, "mode": f"synthetic-{mode}"}
    if mode == "stochastic":
        return dataclasses.replace(plan, meta=meta).with_whole_body(tau=plan.tau * 0.98)
    return dataclasses.replace(plan, meta=meta)


def whole_body_available() -> bool:
    """Whether ``plan_motion(..., whole_body=True)`` can run: Crocoddyl (the DDP solver) and
    example-robot-data (the robot models) import."""
    try:
        import crocoddyl  # noqa: F401
        import example_robot_data  # noqa: F401
    except ImportError:
        return False
    return True


def planner_id(planner: Planner) -> str:
    """A stable name of a planner function (part of the plan's config hash)."""
    if isinstance(planner, functools.partial):
        kwargs = ",".join(f"{k}={v!r}" for k, v in sorted(planner.keywords.items()))
        args = ",".join(map(repr, planner.args))
        return f"{planner_id(planner.func)}({args};{kwargs})"
    module = getattr(planner, "__module__", "?")
    return f"{module}.{getattr(planner, '__qualname__', type(planner).__name__)}"


def config_hash(config: PlannerConfig, mode: str, planner: Planner) -> str:
    """16 hex digits identifying a plan: config, mode and planner function."""
    payload = {"config": config.to_dict(), "mode": mode, "planner": planner_id(planner)}
    text = json.dumps(payload, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def plan_arrays_of(result: Any) -> tuple[dict[str, Any], bool]:
    """A planner's result as plan-file arrays
    (:func:`robust_centroidal.plans.file_format.plan_to_arrays`), and
    whether it converged."""
    from ..plans.file_format import plan_to_arrays
    from ..plans.motion import MotionPlan

    converged = True
    if hasattr(result, "plan") and hasattr(result, "converged"):  # a PlanningOutcome
        converged = bool(result.converged)
        result = result.plan
    if isinstance(result, MotionPlan):
        return plan_to_arrays(result), converged
    if isinstance(result, Mapping):
        return {k: np.asarray(v) for k, v in result.items()}, converged
    raise TypeError(f"a planner must return a plan, got {type(result).__name__}")


@dataclass(frozen=True)
class PlanInfo:
    """The plan of one (gait, planner) in this run."""

    gait: str
    planner: str
    config_hash: str
    path: Path
    status: str
    planned: bool
    planning_s: float = 0.0
    error: str | None = None
    arrays: Mapping[str, Any] | None = field(default=None, repr=False)
    duration_s: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        return {
            "gait": self.gait,
            "planner": self.planner,
            "config_hash": self.config_hash,
            "path": str(self.path),
            "status": self.status,
            "planned": self.planned,
            "planning_s": self.planning_s,
            "error": self.error,
        }


@dataclass(frozen=True)
class CampaignProgress:
    """Passed to a progress callback after each stored batch and at each planning stage."""

    stage: str
    done: int
    total: int
    ok: int
    fell: int
    error: int


@dataclass(frozen=True)
class CampaignSummary:
    """What one :func:`run_campaign` call did.

    Attributes:
        name, db_path, executor, workers, batch_sizes: how it ran.
        trials_per_cell: the campaign's trial count per cell.
        ran: trials run in this call; skipped: trials already in the store.
        counts: ok / fell / error of the trials of this call.
        plans: the plan of each (gait, planner) (``planned``: made in this call).
        planning_s: time spent planning; wall_s: the whole call; trial_runtime_s: the sum of the
            trials' own run times (in their workers).
        retried: trials re-run because the worker process running them died; restarts: worker
            pools restarted after such a death (local executor).
    """

    name: str
    db_path: Path
    executor: str
    workers: int
    trials_per_cell: int
    ran: int
    skipped: int
    counts: dict[str, int]
    plans: tuple[PlanInfo, ...]
    planning_s: float
    wall_s: float
    trial_runtime_s: float
    batch_sizes: tuple[int, ...] = ()
    retried: int = 0
    restarts: int = 0

    def summary(self) -> str:
        """One line: trials run and skipped, their outcomes, the wall time."""
        c = self.counts
        return (
            f"campaign {self.name}: {self.ran} trials run ({self.skipped} already done), "
            f"{c.get('ok', 0)} ok, {c.get('fell', 0)} fell, {c.get('error', 0)} error, "
            f"{self.wall_s:.1f} s{self.retry_note()}"
        )

    def __repr__(self) -> str:
        return f"CampaignSummary({self.summary()})"

    def retry_note(self) -> str:
        """``'; a worker died: ...'`` when a worker process died, else ``''``."""
        if not self.restarts:
            return ""
        return (
            f"; a worker process died {self.restarts} time(s): pool restarted, "
            f"{self.retried} trial(s) retried"
        )


class _Progress:
    """tqdm bar on stderr (``progress=True``), a callback, or nothing."""

    def __init__(self, progress: bool | Callable[[CampaignProgress], Any], total: int, name: str):
        self.total = total
        self.done = 0
        self.counts = {"ok": 0, "fell": 0, "error": 0}
        self.stage = "trials"
        self._callback = progress if callable(progress) else None
        self._bar = None
        if progress is True:
            from tqdm import tqdm

            # to a log file (not a terminal) the bar is redrawn every 30 s, not on every trial
            interval = 0.1 if sys.stderr.isatty() else 30.0
            self._bar = tqdm(
                total=total,
                desc=name,
                unit="trial",
                file=sys.stderr,
                dynamic_ncols=True,
                mininterval=interval,
            )

    def set_stage(self, stage: str) -> None:
        self.stage = stage
        if self._bar is not None:
            self._bar.set_description_str(stage, refresh=True)
        self._notify()

    def add(self, rows: Iterable[TrialRow]) -> None:
        rows = list(rows)
        for row in rows:
            self.counts[row.status] += 1
        self.done += len(rows)
        if self._bar is not None:
            self._bar.set_postfix(self.counts, refresh=False)
            self._bar.update(len(rows))
        self._notify()

    def _notify(self) -> None:
        if self._callback is not None:
            self._callback(CampaignProgress(self.stage, self.done, self.total, **self.counts))

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


@dataclass
class PlanWork:
    """The missing trials of the cells that share one plan: (gait, planner, config hash)."""

    gait: GaitSpec
    planner: PlannerSpec
    config: PlannerConfig
    config_hash: str
    cells: list[tuple[CampaignCell, list[int]]] = field(default_factory=list)

    @property
    def n_trials(self) -> int:
        return sum(len(ix) for _, ix in self.cells)


@dataclass
class _Run:
    """State of one run_campaign call."""

    spec: CampaignSpec
    db: Path
    store: CampaignStore
    planner: Planner
    executor: Executor
    progress: _Progress
    version: str
    todo: list[PlanWork]
    plans: list[PlanInfo] = field(default_factory=list)
    batch_sizes: list[int] = field(default_factory=list)
    runtime_s: float = 0.0


def _register(store: CampaignStore, spec: CampaignSpec, resume: bool, version: str) -> None:
    """Check the campaign against the store (resume, same spec) and record its spec."""
    stored = store.count_trials(spec.name)
    existing = store.campaign(spec.name)
    if stored and not resume:
        raise CampaignError(
            f"{store.path} already holds {stored} trials of campaign {spec.name!r}: resume it "
            "(resume=True, --resume) or write to another database"
        )
    if existing is not None and stored:
        new = spec.fingerprint()
        old = {**FINGERPRINT_DEFAULTS, **{k: v for k, v in existing["spec"].items() if k in new}}
        changed = sorted(k for k, v in new.items() if old.get(k) != v)
        if changed:
            raise ConfigError(
                f"campaign {spec.name!r} in {store.path} was run with other "
                f"{', '.join(changed)}: resume it with the same spec or give it another name"
            )
    store.save_campaign(spec.name, spec.to_dict(), version)


def plan_work(
    spec: CampaignSpec, done: set[tuple[str, str, str, str, str, str, int]], planner: Planner
) -> list[PlanWork]:
    """The cells with missing trials, grouped by the plan they need, in spec order.

    Args:
        done: the (gait, planner, controller, scenario, point, engine, trial) keys already
            stored.
        planner: the planner function (part of the config hash).
    """
    todo: dict[tuple[str, str, str], PlanWork] = {}
    hashes: dict[tuple[str, str, str], tuple[PlannerConfig, str]] = {}
    for cell in spec.cells():
        missing = [i for i in range(spec.trials) if (*cell.key, i) not in done]
        if not missing:
            continue
        pair = (cell.gait.name, cell.planner.name, cell.point.key)
        if pair not in hashes:
            config = spec.planner_config(cell.gait, cell.planner, cell.point)
            hashes[pair] = (config, config_hash(config, cell.planner.mode, planner))
        config, key = hashes[pair]
        work = todo.setdefault(
            (cell.gait.name, cell.planner.name, key),
            PlanWork(cell.gait, cell.planner, config, key),
        )
        work.cells.append((cell, missing))
    return list(todo.values())


def _load_arrays(path: Path) -> dict[str, Any] | None:
    """The arrays of a stored plan file; None (and a warning) when it cannot be read."""
    from ..errors import PlanFileError
    from ..file_checks import read_npz

    try:
        return read_npz(path, "stored plan file")
    except PlanFileError as exc:
        log.warning("%s: planning it again", exc)
        return None


def _plan_duration(arrays: Mapping[str, Any]) -> float:
    return float(np.asarray(arrays["tau"]).shape[0] * float(np.asarray(arrays["dt"])))


def _plan_info(info: dict[str, Any], arrays: Mapping[str, Any], **kwargs: Any) -> PlanInfo:
    return PlanInfo(**info, **kwargs, arrays=arrays, duration_s=_plan_duration(arrays))


def _plan_and_save(run: _Run, config: PlannerConfig, mode: str, path: Path, label: str) -> tuple:
    """Run the planner, check that the simulator can use its plan, write the plan file."""
    from ..plans.file_format import plan_from_arrays

    arrays, converged = plan_arrays_of(run.planner(config, mode))
    plan_from_arrays(arrays, source=f"{label} plan", whole_body=True)
    atomic_write(path, lambda tmp: np.savez(tmp, **arrays))
    return arrays, converged


def _make_plan(run: _Run, work: PlanWork) -> PlanInfo:
    """The plan of a work item: from the store when its config hash is there, else planned."""
    gait, planner, config, key = work.gait, work.planner, work.config, work.config_hash
    path = plans_dir(run.db) / f"{key}.npz"
    record = run.store.plan(gait.name, planner.name, key)
    info = {"gait": gait.name, "planner": planner.name, "config_hash": key, "path": path}
    if record is not None and record["status"] != "error" and path.is_file():
        arrays = _load_arrays(path)
        if arrays is not None:
            return _plan_info(info, arrays, status=record["status"], planned=False)
    label = f"{gait.name}/{planner.name}"
    run.progress.set_stage(f"planning {label}")
    start = time.perf_counter()
    try:
        arrays, converged = _plan_and_save(run, config, planner.mode, path, label)
    except Exception as exc:
        elapsed = time.perf_counter() - start
        message = f"planning failed: {describe_error(exc)}"
        run.store.save_plan(
            gait.name,
            planner.name,
            key,
            path=None,
            status="error",
            error=message,
            planning_s=elapsed,
            version=run.version,
        )
        return PlanInfo(**info, status="error", planned=True, planning_s=elapsed, error=message)
    elapsed = time.perf_counter() - start
    status = "converged" if converged else "not_converged"
    rel = path.relative_to(run.db.parent).as_posix()
    run.store.save_plan(
        gait.name,
        planner.name,
        key,
        path=rel,
        status=status,
        planning_s=elapsed,
        version=run.version,
    )
    return _plan_info(info, arrays, status=status, planned=True, planning_s=elapsed)


def auto_batch_size(
    trial_s: float, n_trials: int, workers: int, target_s: float = TARGET_TASK_S
) -> int:
    """Trials per task: about ``target_s`` of work, but enough tasks for every worker."""
    by_time = max(1, math.ceil(target_s / max(trial_s, 1e-3)))
    by_spread = max(1, math.ceil(n_trials / (MIN_TASKS_PER_WORKER * max(workers, 1))))
    return min(by_time, by_spread)


def _estimated_trial_s(plan: PlanInfo, scenario: Any, controller: str) -> float:
    steps = (plan.duration_s + scenario.extra_time) / scenario.sim_dt
    return steps * CONTROLLER_COST.get(controller, 1.0) / SIM_STEPS_PER_S + SAVE_S


def _chunks(items: list[int], size: int) -> list[list[int]]:
    return [items[i : i + size] for i in range(0, len(items), size)]


def _submit_trials(run: _Run, work: PlanWork, plan: PlanInfo) -> None:
    """Submit the missing trials of the cells of a plan, in batches."""
    spec, total = run.spec, run.progress.total
    for cell, indices in work.cells:
        scenario = spec.scenario(cell.gait, cell.scenario, cell.point, cell.engine)
        arm = cell.controller
        size = spec.batch_size or auto_batch_size(
            _estimated_trial_s(plan, scenario, arm.controller), total, run.executor.workers
        )
        run.batch_sizes.append(size)
        rel = series_relpath(
            run.db,
            spec.name,
            *cell.key[:2],
            cell.scenario,
            0,
            arm.name,
            cell.point.key,
            cell.engine,
        )
        series_dir = (run.db.parent / rel).parent
        for chunk in _chunks(indices, size):
            task = BatchTask(
                campaign=spec.name,
                gait=cell.gait.name,
                planner=cell.planner.name,
                scenario=scenario,
                config_hash=plan.config_hash,
                plan_path=str(plan.path.resolve()),
                trials=tuple((i, trial_seed(spec.seed, i)) for i in chunk),
                series_dir=str(series_dir) if run.executor.workers_write_series else None,
                controller=arm.name,
                controller_type=arm.controller,
                controller_options=dict(arm.options),
                point=cell.point.key,
            )
            run.executor.submit(task, plan.arrays or {})


def _plan_error_rows(run: _Run, work: PlanWork, plan: PlanInfo) -> list[TrialRow]:
    rows = []
    for cell, indices in work.cells:
        for i in indices:
            rows.append(
                TrialRow(
                    campaign=run.spec.name,
                    gait=plan.gait,
                    planner=plan.planner,
                    scenario=cell.scenario,
                    trial=i,
                    seed=trial_seed(run.spec.seed, i),
                    status="error",
                    config_hash=plan.config_hash,
                    version=run.version,
                    error=plan.error,
                    controller=cell.controller.name,
                    point=cell.point.key,
                    engine=cell.engine,
                )
            )
    return rows


def _rows_of(run: _Run, outcome: BatchOutcome) -> list[TrialRow]:
    """Store rows of a finished batch; writes the series files the worker did not write."""
    from ..sim import save_trial

    task, rows = outcome.task, []
    for trial in outcome.trials:
        rel = series_relpath(
            run.db,
            task.campaign,
            task.gait,
            task.planner,
            task.scenario.name,
            trial.trial,
            task.controller,
            task.point,
            task.scenario.engine,
        )
        if trial.status != "error" and not trial.written:
            result = trial.result
            atomic_write(run.db.parent / rel, lambda tmp, r=result: save_trial(r, tmp))
        rows.append(
            TrialRow(
                campaign=task.campaign,
                gait=task.gait,
                planner=task.planner,
                scenario=task.scenario.name,
                trial=trial.trial,
                seed=trial.seed,
                status=trial.status,
                config_hash=task.config_hash,
                version=run.version,
                metrics=trial.metrics,
                error=trial.error,
                runtime_s=trial.runtime_s,
                series_path=None if trial.status == "error" else rel,
                controller=task.controller,
                point=task.point,
                controller_spec=trial.controller_spec,
                engine=task.scenario.engine,
            )
        )
        run.runtime_s += trial.runtime_s
    return rows


def _store(run: _Run, rows: list[TrialRow]) -> None:
    run.store.insert_trials(rows)
    run.progress.add(rows)


def _drain(run: _Run, block: bool) -> None:
    for outcome in run.executor.completed(block):
        _store(run, _rows_of(run, outcome))


def _execute(run: _Run) -> None:
    """Make each plan with work left and submit its trials; store results as they come."""
    for work in run.todo:
        plan = _make_plan(run, work)
        run.plans.append(plan)
        if plan.status == "error":
            _store(run, _plan_error_rows(run, work, plan))
        else:
            _submit_trials(run, work, plan)
        _drain(run, block=False)
    run.progress.set_stage(run.spec.name)
    _drain(run, block=True)


def _resolve_workers(spec: CampaignSpec, workers: int | None, executor: str) -> int:
    if executor == "serial":
        return 1
    value = workers if workers is not None else spec.workers
    if value is None:
        return os.cpu_count() or 1
    return check_int("workers", value, 1, MAX_WORKERS)


def run_campaign(
    spec: CampaignSpec | str | Path | Mapping[str, Any],
    db_path: str | Path,
    trials: int | None = None,
    workers: int | None = None,
    executor: str = "local",
    address: str | None = None,
    resume: bool = False,
    planner: Planner | None = None,
    progress: bool | Callable[[CampaignProgress], Any] = True,
) -> CampaignSummary:
    """Run (or resume) a Monte Carlo campaign into the SQLite database ``db_path``.

    Args:
        spec: a :class:`CampaignSpec`, a spec YAML path, a shipped spec name or a mapping.
        db_path: the database; plans and trial series are written beside it.
        trials: trials per cell instead of the spec's.
        workers: worker processes instead of the spec's (default ``os.cpu_count()``).
        executor: ``local`` (process pool), ``serial`` (in this process) or ``ray``.
        address: Ray cluster address (``ray`` only; default: start a local Ray).
        resume: complete a campaign already in the database (only missing trials are run).
        planner: ``planner(config, mode)`` returning a plan (default :func:`default_planner`).
        progress: a tqdm bar on stderr (True), nothing (False), or a callback.

    Raises:
        ConfigError: a bad spec, executor or worker count (before any work starts), or a resume
            with a spec that differs from the stored one.
        CampaignError: the database holds trials of this campaign and ``resume`` is False.
    """
    from .. import __version__

    spec = load_campaign_spec(spec).with_trials(trials)
    check_executor(executor, address)
    n_workers = _resolve_workers(spec, workers, executor)
    db = Path(db_path)
    start = time.perf_counter()
    with CampaignStore(db) as store, ExitStack() as stack:
        _register(store, spec, resume, __version__)
        remove_stale_temporaries(db)
        store.drop_rows_without_series(spec.name)
        planner = planner or default_planner
        todo = plan_work(spec, store.done_trials(spec.name), planner)
        total = sum(w.n_trials for w in todo)
        bar = _Progress(progress, total, spec.name)
        stack.callback(bar.close)
        pool = make_executor(executor, n_workers, address) if total else SerialExecutor()
        stack.callback(pool.close)
        run = _Run(spec, db, store, planner, pool, bar, __version__, todo)
        if total:
            _execute(run)
    return _summary(run, executor, n_workers, time.perf_counter() - start)


def _summary(run: _Run, executor: str, workers: int, wall_s: float) -> CampaignSummary:
    ran = run.progress.done
    return CampaignSummary(
        name=run.spec.name,
        db_path=run.db,
        executor=executor,
        workers=workers,
        trials_per_cell=run.spec.trials,
        ran=ran,
        skipped=len(run.spec.cells()) * run.spec.trials - run.progress.total,
        counts=dict(run.progress.counts),
        plans=tuple(run.plans),
        planning_s=sum(p.planning_s for p in run.plans),
        wall_s=wall_s,
        trial_runtime_s=run.runtime_s,
        batch_sizes=tuple(run.batch_sizes),
        retried=run.executor.retried_trials,
        restarts=run.executor.restarts,
    )
