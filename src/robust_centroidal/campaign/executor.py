"""Where trials run: in-process (``serial``), a local process pool (``local``) or Ray (``ray``).

Every executor runs the same function, :func:`run_batch`, on :class:`BatchTask` objects (a few
trials of one plan in one scenario, under one controller) and hands back :class:`BatchOutcome`
objects; only the campaign's main process writes to the database. Trial seeds travel with the
task, so the metrics do not depend on the executor, the number of workers or the batch size.

Worker processes run single-threaded numerics: the ``*_NUM_THREADS`` variables are set in the
parent's environment while a pool lives (a ``spawn`` child reads them before importing NumPy).
Each worker process loads a plan file once (:data:`_PLAN_CACHE`) and writes its trials' ``.npz``
files itself (atomically, see :func:`~robust_centroidal.campaign.store.atomic_write`); with a
remote Ray cluster, whose nodes may not share the file system, the results travel back and the
main process writes the files.

A local pool worker that dies (killed, out of memory, a crash in a native library) breaks its
pool: :class:`LocalExecutor` starts a new pool, submits again the batches that had not started,
and re-runs each batch that was running, once, alone in a process of its own; a batch whose
process dies there too becomes error rows. The campaign goes on and reports how many trials were
re-run (:attr:`LocalExecutor.retried_trials`).
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections import deque
from collections.abc import Callable, Iterator, Mapping
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

from ..config.scenario import ScenarioConfig
from ..errors import ConfigError, require_extra
from .store import atomic_write

EXECUTORS = ("local", "serial", "ray")
#: Thread-pool sizes of the numerical libraries in worker processes.
THREAD_ENV = {
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "NUMEXPR_NUM_THREADS": "1",
    "VECLIB_MAXIMUM_THREADS": "1",
}
#: How often a pool worker checks that the main process is still alive [s].
PARENT_POLL_S = 1.0

#: Plans loaded by this process, by plan file path or config hash.
_PLAN_CACHE: dict[str, Any] = {}
#: In a pool worker: where it reports the number of each task it starts (see LocalExecutor).
_STARTED: Any = None

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class BatchTask:
    """Some trials of one plan in one scenario under one controller.

    Attributes:
        campaign, gait, planner: labels of the cell.
        scenario: the scenario (a frozen :class:`~robust_centroidal.sim.ScenarioConfig`).
        config_hash: hash of the plan's config (key of the plan cache).
        plan_path: absolute path of the plan ``.npz``.
        trials: (trial index, trial seed) pairs.
        series_dir: absolute folder where the worker writes ``trial_<index>.npz``; ``None``: the
            worker returns the results and the main process writes the files.
        controller: label of the controller arm (the store's ``controller`` column).
        controller_type, controller_options: the controller and its options
            (:func:`robust_centroidal.control.make_controller`; ``pd`` takes the scenario's
            gains); built in the worker.
        point: key of the sweep point (``''``: none).
    """

    campaign: str
    gait: str
    planner: str
    scenario: ScenarioConfig
    config_hash: str
    plan_path: str
    trials: tuple[tuple[int, int], ...]
    series_dir: str | None = None
    controller: str = "pd"
    controller_type: str = "pd"
    controller_options: Mapping[str, Any] = field(default_factory=dict)
    point: str = ""

    def make_controller(self) -> Any:
        """The task's :class:`~robust_centroidal.control.ControllerSpec`."""
        from ..control import make_controller

        return make_controller(
            self.controller_type,
            dict(self.controller_options),
            kp=self.scenario.kp,
            kd=self.scenario.kd,
        )


@dataclass
class TrialOutcome:
    """What a worker reports of one trial (``result`` only when it did not write the file;
    ``controller_spec``: the controller's ``to_dict()``, when it could be built)."""

    trial: int
    seed: int
    status: str
    metrics: dict[str, Any] = field(default_factory=dict)
    error: str | None = None
    runtime_s: float = 0.0
    written: bool = False
    result: Any = None
    controller_spec: dict[str, Any] | None = None


@dataclass
class BatchOutcome:
    task: BatchTask
    trials: list[TrialOutcome]


def trial_filename(index: int) -> str:
    """File name of trial ``index``'s time series."""
    return f"trial_{index:05d}.npz"


def describe_error(exc: BaseException) -> str:
    """``Type: message`` of an exception, one line."""
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def failed_batch(task: BatchTask, exc: BaseException, prefix: str = "") -> BatchOutcome:
    """Every trial of ``task`` as an error with the exception's message."""
    message = prefix + describe_error(exc)
    return BatchOutcome(
        task, [TrialOutcome(i, seed, "error", error=message) for i, seed in task.trials]
    )


def _load_plan(task: BatchTask, arrays: Mapping[str, Any] | None) -> Any:
    """The task's plan as a MotionPlan, loaded once per process."""
    from ..plans.file_format import load_plan, plan_from_arrays

    key = task.config_hash if arrays is not None else task.plan_path
    plan = _PLAN_CACHE.get(key)
    if plan is None:
        if arrays is not None:
            plan = plan_from_arrays(arrays, source=f"plan {task.config_hash}", whole_body=True)
        else:
            plan = load_plan(task.plan_path, whole_body=True)
        _PLAN_CACHE[key] = plan
    return plan


def _run_trial(task: BatchTask, plan: Any, index: int, seed: int) -> TrialOutcome:
    """One trial; an exception becomes an error outcome."""
    from ..sim import run_trial, save_trial

    start = time.perf_counter()
    spec = None
    try:
        controller = task.make_controller()
        spec = controller.to_dict()
        result = run_trial(plan, task.scenario, seed, controller=controller)
        written = task.series_dir is not None
        if written:
            path = Path(task.series_dir) / trial_filename(index)
            atomic_write(path, lambda tmp: save_trial(result, tmp))
        return TrialOutcome(
            trial=index,
            seed=seed,
            status="fell" if result.fell else "ok",
            metrics=dict(result.metrics),
            runtime_s=time.perf_counter() - start,
            written=written,
            result=None if written else result,
            controller_spec=spec,
        )
    except Exception as exc:
        return TrialOutcome(
            index,
            seed,
            "error",
            error=describe_error(exc),
            runtime_s=time.perf_counter() - start,
            controller_spec=spec,
        )


def run_batch(task: BatchTask, plan_arrays: Mapping[str, Any] | None = None) -> BatchOutcome:
    """Run the trials of ``task`` (in a worker or in-process); never raises for a trial."""
    try:
        plan = _load_plan(task, plan_arrays)
    except Exception as exc:
        return failed_batch(task, exc, prefix="plan not loadable: ")
    return BatchOutcome(task, [_run_trial(task, plan, i, seed) for i, seed in task.trials])


def quiet_import_pybullet() -> None:
    """Import PyBullet with its C-level build-time banner (on stderr) sent to /dev/null."""
    if "pybullet" in sys.modules:
        return
    sys.stdout.flush()
    sys.stderr.flush()
    saved = {fd: os.dup(fd) for fd in (1, 2)}
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        for fd in saved:
            os.dup2(devnull, fd)
        import pybullet  # noqa: F401

        _flush_c_streams()
    finally:
        for fd, copy in saved.items():
            os.dup2(copy, fd)
            os.close(copy)
        os.close(devnull)


def _flush_c_streams() -> None:
    try:
        import ctypes

        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):
        pass


def _watch_parent(parent_pid: int) -> None:
    """Exit this worker when the main process is gone (e.g. killed with SIGKILL)."""
    while True:
        time.sleep(PARENT_POLL_S)
        if os.getppid() != parent_pid:
            os._exit(1)


def init_worker(parent_pid: int, started: Any = None) -> None:
    """Pool worker initializer: ignore Ctrl-C (the parent stops the pool), watch the parent;
    ``started``: a queue that gets the number of every task this worker starts."""
    global _STARTED
    _STARTED = started
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    threading.Thread(target=_watch_parent, args=(parent_pid,), daemon=True).start()
    quiet_import_pybullet()


#: What a pool runs on each task (the default: :func:`run_batch`).
BatchFunction = Callable[[BatchTask], BatchOutcome]


def _pool_task(batch: BatchFunction, number: int, task: BatchTask) -> BatchOutcome:
    """Run one task in a pool worker, after telling the parent that task ``number`` started."""
    if _STARTED is not None:
        _STARTED.put(number)
    return batch(task)


class Executor(Protocol):
    """What the campaign runner needs from an executor."""

    name: str
    workers: int
    workers_write_series: bool
    #: Trials re-run because the process running them died, and pool restarts.
    retried_trials: int
    restarts: int

    def submit(self, task: BatchTask, plan_arrays: Mapping[str, Any]) -> None: ...

    def completed(self, block: bool) -> Iterator[BatchOutcome]: ...

    def close(self) -> None: ...


class _ThreadEnv:
    """Set :data:`THREAD_ENV` in ``os.environ`` until :meth:`restore`."""

    def __init__(self) -> None:
        self._saved = {k: os.environ.get(k) for k in THREAD_ENV}
        os.environ.update(THREAD_ENV)

    def restore(self) -> None:
        for key, value in self._saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


class SerialExecutor:
    """Runs the tasks one after the other in this process, when results are asked for."""

    name = "serial"
    workers = 1
    workers_write_series = True
    retried_trials = 0
    restarts = 0

    def __init__(self) -> None:
        self._queue: list[BatchTask] = []

    def submit(self, task: BatchTask, plan_arrays: Mapping[str, Any]) -> None:
        self._queue.append(task)

    def completed(self, block: bool) -> Iterator[BatchOutcome]:
        if not block:
            return
        quiet_import_pybullet()
        while self._queue:
            yield run_batch(self._queue.pop(0))

    def close(self) -> None:
        self._queue.clear()


class _StartLog:
    """The numbers of the tasks a pool's workers started, read from their queue by a thread of
    this process (so that the queue's pipe never fills while the main thread is busy)."""

    def __init__(self, ctx: Any) -> None:
        self.queue = ctx.SimpleQueue()
        self._numbers: set[int] = set()
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self) -> None:
        while not self._stop.is_set():
            if self.queue.empty():
                self._stop.wait(0.05)
                continue
            number = self.queue.get()
            with self._lock:
                self._numbers.add(number)

    def discard(self, number: int) -> None:
        with self._lock:
            self._numbers.discard(number)

    def stop(self) -> set[int]:
        """Stop reading (call once the pool's workers are gone); every number still logged."""
        self._stop.set()
        self._thread.join()
        while not self.queue.empty():
            self._numbers.add(self.queue.get())
        self.queue.close()
        return self._numbers


class LocalExecutor:
    """A ``ProcessPoolExecutor`` of ``workers`` spawned processes that survives a dead worker.

    When a worker dies its pool breaks and every unfinished future fails. The executor then
    starts a new pool and submits again the tasks that had not started (each worker logs the
    task it starts); the tasks that had started (the dead worker's, and those of the workers
    the broken pool stopped) are re-run once each, one at a time in a separate one-process
    pool, so that a death there is that task's own: its trials become error outcomes.

    Args:
        workers: worker processes.
        batch: the function run on each task (default :func:`run_batch`; a module-level
            function, since it is sent to spawned processes).
    """

    name = "local"
    workers_write_series = True

    def __init__(self, workers: int, batch: BatchFunction = run_batch) -> None:
        self.workers = workers
        self.retried_trials = 0
        self.restarts = 0
        self._batch = batch
        self._ctx = multiprocessing.get_context("spawn")
        self._env = _ThreadEnv()
        self._submitted = 0
        self._tasks: dict[int, BatchTask] = {}  # unfinished tasks by number
        self._pending: dict[Future, int] = {}
        self._pool, self._starts = self._new_pool(workers)
        self._retry_queue: deque[int] = deque()
        self._retry_pool: ProcessPoolExecutor | None = None
        self._retry: tuple[Future, int] | None = None

    def _new_pool(self, workers: int, log_starts: bool = True) -> tuple[ProcessPoolExecutor, Any]:
        starts = _StartLog(self._ctx) if log_starts else None
        pool = ProcessPoolExecutor(
            max_workers=workers,
            mp_context=self._ctx,
            initializer=init_worker,
            initargs=(os.getpid(), starts.queue if starts else None),
        )
        return pool, starts

    def submit(self, task: BatchTask, plan_arrays: Mapping[str, Any]) -> None:
        number = self._submitted
        self._submitted += 1
        self._tasks[number] = task
        self._submit(number)

    def _submit(self, number: int) -> None:
        """Submit task ``number``; a pool that broke since the last collection (a worker died)
        is replaced first (:meth:`_restart`), as :meth:`completed` would have done."""
        try:
            future = self._pool.submit(_pool_task, self._batch, number, self._tasks[number])
        except BrokenProcessPool:
            self._restart()
            future = self._pool.submit(_pool_task, self._batch, number, self._tasks[number])
        self._pending[future] = number

    def _start_retry(self) -> None:
        """Submit the next task to re-run, when none is running."""
        if self._retry is not None or not self._retry_queue:
            return
        if self._retry_pool is None:
            self._retry_pool, _ = self._new_pool(1, log_starts=False)
        number = self._retry_queue.popleft()
        future = self._retry_pool.submit(_pool_task, self._batch, number, self._tasks[number])
        self._retry = (future, number)

    def completed(self, block: bool) -> Iterator[BatchOutcome]:
        while self._pending or self._retry is not None or self._retry_queue:
            self._start_retry()
            futures = list(self._pending)
            if self._retry is not None:
                futures.append(self._retry[0])
            done = [f for f in futures if f.done()]
            if not done:
                if not block:
                    return
                done = list(wait(futures, return_when=FIRST_COMPLETED).done)
            for future in done:
                yield from self._collect(future)

    def _collect(self, future: Future) -> Iterator[BatchOutcome]:
        if self._retry is not None and future is self._retry[0]:
            number = self._retry[1]
            self._retry = None
            yield self._retried_outcome(future, self._tasks.pop(number))
            return
        if future not in self._pending:  # already handled by a restart
            return
        number = self._pending[future]
        try:
            outcome = future.result()
        except BrokenProcessPool:
            self._restart()
            return
        except Exception as exc:
            outcome = failed_batch(self._tasks[number], exc, prefix="task failed: ")
        del self._pending[future]
        self._starts.discard(number)
        del self._tasks[number]
        yield outcome

    def _retried_outcome(self, future: Future, task: BatchTask) -> BatchOutcome:
        try:
            return future.result()
        except BrokenProcessPool as exc:
            self._retry_pool.shutdown(wait=True, cancel_futures=True)
            self._retry_pool = None
            log.warning("a worker process died twice running a batch: its trials are errors")
            return failed_batch(task, exc, prefix="worker process died twice running this batch: ")
        except Exception as exc:
            return failed_batch(task, exc, prefix="task failed: ")

    def _restart(self) -> None:
        """Replace the broken pool; submit again the tasks that had not started, queue the others
        for a re-run."""
        self._pool.shutdown(wait=True, cancel_futures=True)
        started = self._starts.stop()
        self._pool, self._starts = self._new_pool(self.workers)
        self.restarts += 1
        lost = []
        for future, number in list(self._pending.items()):
            if future.done() and not future.cancelled() and future.exception() is None:
                continue  # finished before the break: collected as usual
            del self._pending[future]
            if number in started:
                lost.append(number)
            else:
                self._submit(number)
        self._retry_queue.extend(lost)
        trials = sum(len(self._tasks[n].trials) for n in lost)
        self.retried_trials += trials
        log.warning(
            "a worker process died: pool restarted, %d batch(es) (%d trials) to re-run",
            len(lost),
            trials,
        )

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)
        self._starts.stop()
        if self._retry_pool is not None:
            self._retry_pool.shutdown(wait=True, cancel_futures=True)
        self._env.restore()


class RayExecutor:
    """Ray remote tasks, on a running cluster (``address``) or a local one started here."""

    name = "ray"
    retried_trials = 0  # Ray re-runs a task whose worker died itself (max_retries)
    restarts = 0

    def __init__(self, workers: int, address: str | None) -> None:
        require_extra("ray", "executor 'ray'")
        import ray

        self._ray = ray
        self.workers = workers
        self.workers_write_series = address is None  # a local cluster shares the file system
        self._env = _ThreadEnv()
        self._started = not ray.is_initialized()
        if self._started:
            options: dict[str, Any] = {
                "address": address,
                "include_dashboard": False,
                "log_to_driver": False,
                "logging_level": logging.WARNING,
                "runtime_env": {"env_vars": dict(THREAD_ENV)},
            }
            if address is None:
                options["num_cpus"] = workers
            ray.init(**options)
        self._remote = ray.remote(num_cpus=1, max_retries=2)(run_batch)
        self._plan_refs: dict[str, Any] = {}
        self._pending: dict[Any, BatchTask] = {}

    def submit(self, task: BatchTask, plan_arrays: Mapping[str, Any]) -> None:
        ref = self._plan_refs.get(task.config_hash)
        if ref is None:
            ref = self._plan_refs[task.config_hash] = self._ray.put(dict(plan_arrays))
        self._pending[self._remote.remote(task, ref)] = task

    def completed(self, block: bool) -> Iterator[BatchOutcome]:
        while self._pending:
            ready, _ = self._ray.wait(
                list(self._pending), num_returns=1, timeout=None if block else 0
            )
            if not ready:
                return
            task = self._pending.pop(ready[0])
            try:
                yield self._ray.get(ready[0])
            except Exception as exc:
                yield failed_batch(task, exc, prefix="task failed: ")

    def close(self) -> None:
        for ref in list(self._pending):
            self._ray.cancel(ref, force=True)
        self._pending.clear()
        self._plan_refs.clear()
        if self._started:
            self._ray.shutdown()
        self._env.restore()


def check_executor(executor: str, address: str | None) -> None:
    """Raise ConfigError for an unknown executor or an address without Ray, MissingExtraError
    for the ``ray`` executor without the ``ray`` extra."""
    if executor not in EXECUTORS:
        raise ConfigError(f"executor must be one of {', '.join(EXECUTORS)}, got {executor!r}")
    if address is not None and executor != "ray":
        raise ConfigError(f"address is used by the ray executor only, got executor {executor!r}")
    if executor == "ray":
        require_extra("ray", "executor 'ray'")


def make_executor(executor: str, workers: int, address: str | None = None) -> Executor:
    """An executor by name: ``local`` (process pool), ``serial`` or ``ray``."""
    check_executor(executor, address)
    if executor == "serial":
        return SerialExecutor()
    if executor == "local":
        return LocalExecutor(workers)
    return RayExecutor(workers, address)
