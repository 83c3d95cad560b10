"""The campaign store: one SQLite database (WAL mode) plus ``.npz`` files beside it.

Layout for a database ``results.sqlite``::

    results.sqlite                       the tables below
    results_plans/<config_hash>.npz      one plan per (gait, planner) config (io.save_plan format)
    results_trials/<campaign>[/<engine>]/<gait>/<arm>/<scenario>[/<point>]/trial_00042.npz
                                         the time series of one trial (sim.save_trial format);
                                         <engine> is there for an engine other than the default
                                         ``pybullet``; <arm> is the planner, or
                                         <planner>+<controller> for a controller other than the
                                         default ``pd``; <point> (sweeps only) names the sweep
                                         point (sweep.point_dirname)

Schema (paths are relative to the database's folder)::

    campaigns(name TEXT PRIMARY KEY,  spec TEXT    -- the campaign spec as JSON
              created TEXT, updated TEXT,          -- ISO 8601, UTC
              version TEXT)                        -- robust_centroidal.__version__ at creation
    plans(gait TEXT, planner TEXT, config_hash TEXT,   UNIQUE(gait, planner, config_hash)
          path TEXT,                               -- the plan .npz
          status TEXT,                             -- converged | not_converged | error
          error TEXT, planning_s REAL, created TEXT, version TEXT)
    trials(id INTEGER PRIMARY KEY,
           campaign TEXT, gait TEXT, planner TEXT,
           controller TEXT,                        -- the trial's controller arm ('pd': joint PD)
           scenario TEXT,
           point TEXT,                             -- the sweep point: canonical JSON of the
                                                   -- swept {field: value} ('' without a sweep)
           engine TEXT,                            -- the physics engine (pybullet | mujoco)
           trial INTEGER,                          -- index 0 .. trials-1 in its cell
           seed INTEGER,                           -- spec.trial_seed(campaign seed, trial)
           status TEXT,                            -- ok | fell | error
           error TEXT,                             -- exception type and message (error rows)
           fell INTEGER, fall_time REAL,           -- fall_time NULL unless the robot fell
           slippage REAL, slippage_outside_push REAL,
           slip_deviation_integral REAL, slip_ncs_final REAL,
           tracking_cost REAL, tracking_ncs_final REAL, max_tangential_ratio REAL,
           slip_time REAL, non_foot_contact INTEGER, n_steps INTEGER,
           knots_tracked INTEGER, knots_planned INTEGER,
           demand_violation_rate REAL, qp_failures INTEGER,   -- TrialResult.metrics, one column
           floor_violation_rate REAL,              -- each (the last three: NULL for pd)
           metrics TEXT,                           -- every metric as JSON (also future ones)
           controller_spec TEXT,                   -- the controller and all its settings, JSON
                                                   -- (ControllerSpec.to_dict())
           runtime_s REAL,                         -- trial wall time in its worker (with saving)
           version TEXT, config_hash TEXT,         -- package version, the plan's config hash
           series_path TEXT,                       -- the trial .npz (NULL for error rows)
           created TEXT,
           UNIQUE(campaign, gait, planner, controller, scenario, point, engine, trial))

Format changes (older databases are migrated when opened for writing, and read as migrated when
opened read-only):

* ``slippage_outside_push``, ``demand_violation_rate``, ``qp_failures``,
  ``floor_violation_rate`` (and any later metric
  column), ``controller_spec``: added, NULL in older rows;
* ``controller``, ``point`` and ``engine``: added with the values ``'pd'``, ``''`` and
  ``'pybullet'`` in older rows (the table is rebuilt, since its unique key gains the columns;
  row ids are kept).

Crash safety: a trial's ``.npz`` is written to a temporary file, flushed to disk and renamed into
place (``os.replace``) before its row is inserted; rows are inserted only by the main process, a
batch of rows in one transaction with ``INSERT OR IGNORE``. A crash or ``kill -9`` at any point
leaves either no row (the trial is redone on resume, its file overwritten) or a complete row whose
file exists. Error rows (a trial that raised) count as done and are not retried.
"""

from __future__ import annotations

import json
import os
import sqlite3
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..config.scenario import DEFAULT_ENGINE  # also that of rows stored before engines existed
from .spec import CampaignError

#: Metric columns of the ``trials`` table and their SQLite types (TrialResult.metrics keys).
METRIC_COLUMNS: tuple[tuple[str, str], ...] = (
    ("fell", "INTEGER"),
    ("fall_time", "REAL"),
    ("slippage", "REAL"),
    ("slippage_outside_push", "REAL"),
    ("slip_deviation_integral", "REAL"),
    ("slip_ncs_final", "REAL"),
    ("tracking_cost", "REAL"),
    ("tracking_ncs_final", "REAL"),
    ("max_tangential_ratio", "REAL"),
    ("slip_time", "REAL"),
    ("non_foot_contact", "INTEGER"),
    ("n_steps", "INTEGER"),
    ("knots_tracked", "INTEGER"),
    ("knots_planned", "INTEGER"),
    ("demand_violation_rate", "REAL"),
    ("qp_failures", "INTEGER"),
    ("floor_violation_rate", "REAL"),
)
METRIC_NAMES = tuple(name for name, _ in METRIC_COLUMNS)
#: Metrics that are NULL by design in a complete row (fall_time: the robot did not fall; the
#: controller metrics: a controller that has none, ``pd``).
NULLABLE_METRICS = ("fall_time", "demand_violation_rate", "qp_failures", "floor_violation_rate")
#: Columns added to older tables by ALTER TABLE (NULL in their rows), besides the metrics.
ADDED_COLUMNS: tuple[tuple[str, str], ...] = (("controller_spec", "TEXT"),)
TRIAL_STATUSES = ("ok", "fell", "error")
#: The controller of rows written before the controller column existed.
DEFAULT_CONTROLLER = "pd"
#: The sweep point of rows without a sweep (and of rows written before the point column).
NO_POINT = ""
#: The columns of the trials table's unique key.
TRIAL_KEY = ("campaign", "gait", "planner", "controller", "scenario", "point", "engine", "trial")
#: Columns a table must have for the file to be read as a campaign database.
_REQUIRED_COLUMNS = {
    "campaigns": ("name", "spec", "created", "updated", "version"),
    "plans": ("gait", "planner", "config_hash", "path", "status"),
    "trials": (
        "campaign",
        "gait",
        "planner",
        "scenario",
        "trial",
        "seed",
        "status",
        "error",
        "version",
        "config_hash",
        "series_path",
    ),
}

_SCHEMA = """
CREATE TABLE IF NOT EXISTS campaigns (
    name TEXT PRIMARY KEY,
    spec TEXT NOT NULL,
    created TEXT NOT NULL,
    updated TEXT NOT NULL,
    version TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS plans (
    gait TEXT NOT NULL,
    planner TEXT NOT NULL,
    config_hash TEXT NOT NULL,
    path TEXT,
    status TEXT NOT NULL CHECK (status IN ('converged', 'not_converged', 'error')),
    error TEXT,
    planning_s REAL,
    created TEXT NOT NULL,
    version TEXT NOT NULL,
    UNIQUE (gait, planner, config_hash)
);
"""

_TRIALS_TABLE = f"""
CREATE TABLE IF NOT EXISTS {{table}} (
    id INTEGER PRIMARY KEY,
    campaign TEXT NOT NULL,
    gait TEXT NOT NULL,
    planner TEXT NOT NULL,
    controller TEXT NOT NULL DEFAULT 'pd',
    scenario TEXT NOT NULL,
    point TEXT NOT NULL DEFAULT '',
    engine TEXT NOT NULL DEFAULT 'pybullet',
    trial INTEGER NOT NULL,
    seed INTEGER NOT NULL,
    status TEXT NOT NULL CHECK (status IN ('ok', 'fell', 'error')),
    error TEXT,
    {", ".join(f"{name} {kind}" for name, kind in METRIC_COLUMNS)},
    metrics TEXT,
    controller_spec TEXT,
    runtime_s REAL,
    version TEXT NOT NULL,
    config_hash TEXT NOT NULL,
    series_path TEXT,
    created TEXT NOT NULL,
    UNIQUE (campaign, gait, planner, controller, scenario, point, engine, trial)
);
"""

_TRIAL_COLUMNS = (
    "campaign",
    "gait",
    "planner",
    "controller",
    "scenario",
    "point",
    "engine",
    "trial",
    "seed",
    "status",
    "error",
    *METRIC_NAMES,
    "metrics",
    "controller_spec",
    "runtime_s",
    "version",
    "config_hash",
    "series_path",
    "created",
)
_INSERT_TRIAL = (
    f"INSERT OR IGNORE INTO trials ({', '.join(_TRIAL_COLUMNS)}) "
    f"VALUES ({', '.join('?' for _ in _TRIAL_COLUMNS)})"
)

CellKey = tuple[str, str, str, int]
#: (gait, planner, controller, scenario, point, engine, trial): a row of one campaign.
TrialKey = tuple[str, str, str, str, str, str, int]


def now_iso() -> str:
    """Current UTC time, ISO 8601 to the second."""
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())


def plans_dir(db_path: str | Path) -> Path:
    """Folder of the plan files of a database."""
    db = Path(db_path)
    return db.parent / f"{db.stem}_plans"


def trials_dir(db_path: str | Path) -> Path:
    """Folder of the trial files of a database."""
    db = Path(db_path)
    return db.parent / f"{db.stem}_trials"


def arm_dirname(planner: str, controller: str = DEFAULT_CONTROLLER) -> str:
    """Folder of an arm's trial files: the planner, or ``planner+controller`` (not ``pd``)."""
    return planner if controller == DEFAULT_CONTROLLER else f"{planner}+{controller}"


def series_relpath(
    db_path: str | Path,
    campaign: str,
    gait: str,
    planner: str,
    scenario: str,
    trial: int,
    controller: str = DEFAULT_CONTROLLER,
    point: str = NO_POINT,
    engine: str = DEFAULT_ENGINE,
) -> str:
    """Path of a trial's ``.npz``, relative to the database's folder (POSIX separators); an
    engine other than PyBullet and a sweep point (its key) add a folder level each
    (:func:`~.sweep.point_dirname`)."""
    from .sweep import point_dirname

    arm = arm_dirname(planner, controller)
    runs = campaign if engine == DEFAULT_ENGINE else f"{campaign}/{engine}"
    name = f"{Path(db_path).stem}_trials/{runs}/{gait}/{arm}/{scenario}"
    if point:
        name = f"{name}/{point_dirname(point)}"
    return f"{name}/trial_{trial:05d}.npz"


def _fsync_path(path: Path, directory: bool = False) -> None:
    flags = os.O_RDONLY | (getattr(os, "O_DIRECTORY", 0) if directory else 0)
    try:
        fd = os.open(path, flags)
    except OSError:  # e.g. directories cannot be opened on some platforms
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def atomic_write(path: str | Path, write: Callable[[Path], Any]) -> Path:
    """Write a ``.npz`` with ``write(tmp_path)``, flush it, then rename it to ``path``.

    The temporary file sits in the same folder (``.<stem>.<pid>.tmp.npz``), so that the rename is
    atomic: readers see the old file or the whole new one, never a part.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp.npz")
    try:
        write(tmp)
        _fsync_path(tmp)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    _fsync_path(path.parent, directory=True)
    return path


def remove_stale_temporaries(db_path: str | Path) -> int:
    """Delete temporary files left by a crash under the plan and trial folders; their count."""
    count = 0
    for root in (plans_dir(db_path), trials_dir(db_path)):
        if root.is_dir():
            for tmp in root.rglob(".*.tmp.npz"):
                tmp.unlink(missing_ok=True)
                count += 1
    return count


def _json_value(value: Any) -> Any:
    if hasattr(value, "item"):
        return value.item()
    return value


@dataclass(frozen=True)
class TrialRow:
    """One row of the ``trials`` table (see the module docstring)."""

    campaign: str
    gait: str
    planner: str
    scenario: str
    trial: int
    seed: int
    status: str
    config_hash: str
    version: str
    metrics: dict[str, Any] = field(default_factory=dict)
    error: str | None = None
    runtime_s: float | None = None
    series_path: str | None = None
    controller: str = DEFAULT_CONTROLLER
    point: str = NO_POINT
    controller_spec: dict[str, Any] | None = None
    engine: str = DEFAULT_ENGINE

    @property
    def key(self) -> CellKey:
        """(gait, planner, scenario, trial): the key among the rows of one controller, point
        and engine."""
        return (self.gait, self.planner, self.scenario, self.trial)

    @property
    def trial_key(self) -> TrialKey:
        """(gait, planner, controller, scenario, point, engine, trial): the row's key in its
        campaign."""
        return (
            self.gait,
            self.planner,
            self.controller,
            self.scenario,
            self.point,
            self.engine,
            self.trial,
        )

    def values(self) -> tuple[Any, ...]:
        """Values in the order of the INSERT statement."""
        metrics = {k: _json_value(v) for k, v in self.metrics.items()}
        head = (
            self.campaign,
            self.gait,
            self.planner,
            self.controller,
            self.scenario,
            self.point,
            self.engine,
            int(self.trial),
            int(self.seed),
            self.status,
            self.error,
        )
        spec = json.dumps(self.controller_spec) if self.controller_spec is not None else None
        tail = (
            json.dumps(metrics) if metrics else None,
            spec,
            self.runtime_s,
            self.version,
            self.config_hash,
            self.series_path,
            now_iso(),
        )
        return head + tuple(_metric_value(metrics.get(k)) for k in METRIC_NAMES) + tail


def _metric_value(value: Any) -> Any:
    if isinstance(value, bool):
        return int(value)
    return value


def _describe_sqlite(exc: sqlite3.Error) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


@contextmanager
def database_errors(path: str | Path) -> Iterator[None]:
    """Turn SQLite's errors about the file (not a database, malformed) into a CampaignError."""
    try:
        yield
    except sqlite3.DatabaseError as exc:
        if isinstance(exc, sqlite3.IntegrityError | sqlite3.ProgrammingError):
            raise
        raise CampaignError(
            f"{path} cannot be used as a campaign database (SQLite: {_describe_sqlite(exc)})"
        ) from None


class CampaignStore:
    """Connection to a campaign database; creates the schema when it is missing.

    Only one process should write (the campaign's main process); readers may open it at any time
    (WAL mode lets them read while it writes). ``read_only=True`` opens it without writing
    anything (no schema, no migration, no journal change): reports and status do that.

    Raises:
        CampaignError: the file is missing (``create=False`` or ``read_only``), a folder, not an
            SQLite database, or a database of another schema.
    """

    def __init__(self, path: str | Path, create: bool = True, read_only: bool = False) -> None:
        self.path = Path(path)
        self.read_only = read_only
        if self.path.is_dir():
            raise CampaignError(f"campaign database {self.path} is a folder, not a file")
        if (read_only or not create) and not self.path.is_file():
            raise CampaignError(f"campaign database {self.path} does not exist")
        if not read_only:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        with database_errors(self.path):
            if read_only:
                uri = f"{self.path.resolve().as_uri()}?mode=ro"
                self.conn = sqlite3.connect(uri, uri=True, timeout=60.0, isolation_level=None)
            else:
                self.conn = sqlite3.connect(self.path, timeout=60.0, isolation_level=None)
            self.conn.row_factory = sqlite3.Row
            try:
                self._open(create and not read_only)
            except BaseException:
                self.conn.close()
                raise

    def _open(self, create: bool) -> None:
        self._check_schema()
        if self.read_only:
            return
        self.conn.execute("PRAGMA journal_mode=WAL")
        self.conn.execute("PRAGMA synchronous=NORMAL")
        if create:
            self.conn.executescript(_SCHEMA + _TRIALS_TABLE.format(table="trials"))
            self._migrate_trials()

    def _tables(self) -> set[str]:
        rows = self.conn.execute("SELECT name FROM sqlite_master WHERE type = 'table'")
        return {r["name"] for r in rows}

    def _columns(self, table: str) -> set[str]:
        return {row["name"] for row in self.conn.execute(f"PRAGMA table_info({table})")}

    def _check_schema(self) -> None:
        """A database with tables must have the campaign tables and their key columns."""
        tables = self._tables()
        ours = set(_REQUIRED_COLUMNS)
        if tables and not tables & ours:
            raise CampaignError(
                f"{self.path} is not a campaign database: it holds the tables "
                f"{', '.join(sorted(tables))}, not {', '.join(sorted(ours))}"
            )
        for table in sorted(tables & ours):
            missing = [c for c in _REQUIRED_COLUMNS[table] if c not in self._columns(table)]
            if missing:
                raise CampaignError(
                    f"{self.path} is not a campaign database of this format: its table {table} "
                    f"lacks the column(s) {', '.join(missing)}"
                )

    def _trial_key(self) -> list[str]:
        """Columns of the unique key of the trials table (empty if it has none)."""
        for index in self.conn.execute("PRAGMA index_list(trials)").fetchall():
            if index["unique"]:
                cols = [r["name"] for r in self.conn.execute(f"PRAGMA index_info({index['name']})")]
                if "campaign" in cols and "trial" in cols:
                    return cols
        return []

    def _migrate_trials(self) -> None:
        """Bring an older trials table to this format (see the module docstring)."""
        if not set(TRIAL_KEY) <= set(self._trial_key()):
            self._rebuild_trials()
        self._add_missing_metric_columns()

    def _rebuild_trials(self) -> None:
        """Copy the rows into a table with the controller, point and engine columns and key
        (``'pd'``, ``''`` and ``'pybullet'`` in old rows)."""
        old = self._columns("trials")
        new_table = _TRIALS_TABLE.format(table="trials_migrated")
        with self.transaction() as conn:
            conn.execute("DROP TABLE IF EXISTS trials_migrated")
            conn.execute(new_table.strip().rstrip(";"))
            new = self._columns("trials_migrated")
            common = ", ".join(c for c in ("id", *_TRIAL_COLUMNS) if c in old and c in new)
            conn.execute(f"INSERT INTO trials_migrated ({common}) SELECT {common} FROM trials")
            conn.execute("DROP TABLE trials")
            conn.execute("ALTER TABLE trials_migrated RENAME TO trials")

    def _add_missing_metric_columns(self) -> None:
        """Databases written before a metric column existed get it (NULL in their old rows)."""
        have = self._columns("trials")
        for name, kind in (*METRIC_COLUMNS, *ADDED_COLUMNS):
            if name not in have:
                self.conn.execute(f"ALTER TABLE trials ADD COLUMN {name} {kind}")

    def _complete(self, row: sqlite3.Row) -> dict[str, Any]:
        """A trials row as a dict with every current column (read-only: older formats)."""
        out = dict(row)
        if "controller" not in out:
            out["controller"] = DEFAULT_CONTROLLER
        if "point" not in out:
            out["point"] = NO_POINT
        if "engine" not in out:
            out["engine"] = DEFAULT_ENGINE
        for name in (*METRIC_NAMES, *(c for c, _ in ADDED_COLUMNS)):
            out.setdefault(name, None)
        return out

    def close(self) -> None:
        self.conn.close()

    def __enter__(self) -> CampaignStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @contextmanager
    def transaction(self) -> Iterator[sqlite3.Connection]:
        """``BEGIN IMMEDIATE`` ... ``COMMIT``, rolled back on any exception."""
        self.conn.execute("BEGIN IMMEDIATE")
        try:
            yield self.conn
        except BaseException:
            self.conn.execute("ROLLBACK")
            raise
        self.conn.execute("COMMIT")

    def has_table(self, name: str) -> bool:
        row = self.conn.execute(
            "SELECT 1 FROM sqlite_master WHERE type = 'table' AND name = ?", (name,)
        ).fetchone()
        return row is not None

    # -- campaigns ---------------------------------------------------------------------------

    def campaigns(self) -> list[dict[str, Any]]:
        """Every campaign row, the spec parsed, in the order they were first stored."""
        if not self.has_table("campaigns"):
            return []
        rows = self.conn.execute("SELECT * FROM campaigns ORDER BY rowid").fetchall()
        return [{**dict(r), "spec": json.loads(r["spec"])} for r in rows]

    def campaign(self, name: str) -> dict[str, Any] | None:
        """The campaign row ``name`` (spec parsed) or None."""
        return next((c for c in self.campaigns() if c["name"] == name), None)

    def save_campaign(self, name: str, spec: dict[str, Any], version: str) -> None:
        """Insert the campaign, or update its spec (keeping ``created`` and ``version``)."""
        stamp = now_iso()
        with self.transaction() as conn:
            conn.execute(
                "INSERT INTO campaigns (name, spec, created, updated, version) "
                "VALUES (?, ?, ?, ?, ?) "
                "ON CONFLICT(name) DO UPDATE SET spec = excluded.spec, updated = excluded.updated",
                (name, json.dumps(spec), stamp, stamp, version),
            )

    # -- plans -------------------------------------------------------------------------------

    def plan(self, gait: str, planner: str, config_hash: str) -> dict[str, Any] | None:
        row = self.conn.execute(
            "SELECT * FROM plans WHERE gait = ? AND planner = ? AND config_hash = ?",
            (gait, planner, config_hash),
        ).fetchone()
        return dict(row) if row else None

    def plans(self) -> list[dict[str, Any]]:
        """Every plan record, in the order they were first stored."""
        if not self.has_table("plans"):
            return []
        return [dict(r) for r in self.conn.execute("SELECT * FROM plans ORDER BY rowid")]

    def save_plan(
        self,
        gait: str,
        planner: str,
        config_hash: str,
        *,
        path: str | None,
        status: str,
        version: str,
        error: str | None = None,
        planning_s: float | None = None,
    ) -> None:
        """Insert or replace the plan record of (gait, planner, config_hash)."""
        with self.transaction() as conn:
            conn.execute(
                "INSERT INTO plans (gait, planner, config_hash, path, status, error, planning_s, "
                "created, version) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?) "
                "ON CONFLICT(gait, planner, config_hash) DO UPDATE SET path = excluded.path, "
                "status = excluded.status, error = excluded.error, "
                "planning_s = excluded.planning_s, created = excluded.created, "
                "version = excluded.version",
                (gait, planner, config_hash, path, status, error, planning_s, now_iso(), version),
            )

    # -- trials ------------------------------------------------------------------------------

    def trial_campaigns(self) -> list[str]:
        """Names of the campaigns that have trial rows, sorted."""
        if not self.has_table("trials"):
            return []
        rows = self.conn.execute("SELECT DISTINCT campaign FROM trials ORDER BY campaign")
        return [r[0] for r in rows]

    def count_trials(self, campaign: str) -> int:
        row = self.conn.execute("SELECT COUNT(*) FROM trials WHERE campaign = ?", (campaign,))
        return int(row.fetchone()[0])

    def done_keys(
        self,
        campaign: str,
        controller: str = DEFAULT_CONTROLLER,
        point: str = NO_POINT,
        engine: str = DEFAULT_ENGINE,
    ) -> set[CellKey]:
        """(gait, planner, scenario, trial) of every row of the campaign, controller, point and
        engine."""
        rows = self.conn.execute(
            "SELECT gait, planner, scenario, trial FROM trials "
            "WHERE campaign = ? AND controller = ? AND point = ? AND engine = ?",
            (campaign, controller, point, engine),
        )
        return {(g, p, s, int(t)) for g, p, s, t in rows}

    def done_trials(self, campaign: str) -> set[TrialKey]:
        """(gait, planner, controller, scenario, point, engine, trial) of every row of the
        campaign."""
        rows = self.conn.execute(
            "SELECT gait, planner, controller, scenario, point, engine, trial FROM trials "
            "WHERE campaign = ?",
            (campaign,),
        )
        return {(g, p, c, s, pt, e, int(t)) for g, p, c, s, pt, e, t in rows}

    def drop_rows_without_series(self, campaign: str) -> int:
        """Delete ok / fell rows whose series file is gone (so they are redone); their count."""
        rows = self.conn.execute(
            "SELECT id, series_path FROM trials WHERE campaign = ? AND status != 'error'",
            (campaign,),
        ).fetchall()
        root = self.path.parent
        gone = [
            r["id"] for r in rows if not r["series_path"] or not (root / r["series_path"]).is_file()
        ]
        if gone:
            with self.transaction() as conn:
                conn.executemany("DELETE FROM trials WHERE id = ?", [(i,) for i in gone])
        return len(gone)

    def insert_trials(self, rows: Sequence[TrialRow]) -> int:
        """Insert rows in one transaction (existing keys are kept); the number inserted."""
        if not rows:
            return 0
        with self.transaction() as conn:
            before = conn.total_changes
            conn.executemany(_INSERT_TRIAL, [r.values() for r in rows])
            return conn.total_changes - before

    def trials(self, campaign: str | None = None) -> list[dict[str, Any]]:
        """Trial rows as dicts with every current column, ordered by cell and index."""
        if not self.has_table("trials"):
            return []
        query = "SELECT * FROM trials"
        args: tuple[Any, ...] = ()
        if campaign is not None:
            query += " WHERE campaign = ?"
            args = (campaign,)
        cols = self._columns("trials")
        order = "".join(f"{c}, " for c in ("controller", "point", "engine") if c in cols)
        query += f" ORDER BY campaign, gait, planner, {order}scenario, trial"
        return [self._complete(r) for r in self.conn.execute(query, args)]

    def cell_counts(
        self, campaign: str, by_point: bool = False, by_engine: bool = False
    ) -> dict[tuple[str, ...], dict[str, Any]]:
        """Per (gait, planner, controller, scenario), with ``by_point`` and ``by_engine`` also
        per point and engine (in that order, after the scenario): counts per status, mean
        metrics of run trials (NULLs left out) and their summed run time."""
        if not self.has_table("trials"):
            return {}
        cols = self._columns("trials")
        controller = "controller" if "controller" in cols else f"'{DEFAULT_CONTROLLER}'"
        point = "point" if "point" in cols else f"'{NO_POINT}'"
        engine = "engine" if "engine" in cols else f"'{DEFAULT_ENGINE}'"
        group = ["gait", "planner", "controller", "scenario"]
        group += ["point"] * by_point + ["engine"] * by_engine
        rows = self.conn.execute(
            f"SELECT gait, planner, {controller} AS controller, scenario, {point} AS point, "
            f"{engine} AS engine, "
            "SUM(status = 'ok') AS ok, SUM(status = 'fell') AS fell, "
            "SUM(status = 'error') AS error, COUNT(*) AS done, "
            "AVG(CASE WHEN status != 'error' THEN slippage END) AS mean_slippage, "
            "AVG(CASE WHEN status != 'error' THEN tracking_cost END) AS mean_tracking_cost, "
            "SUM(runtime_s) AS runtime_s "
            f"FROM trials WHERE campaign = ? GROUP BY {', '.join(group)}",
            (campaign,),
        )
        return {tuple(r[k] for k in group): dict(r) for r in rows}
