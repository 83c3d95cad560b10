"""Helpers shared by the test modules: short campaign specs, older database layouts, a
misbehaving controller."""

from __future__ import annotations

import sqlite3
from collections.abc import Callable
from pathlib import Path

import numpy as np

#: A 55-knot trot (0.55 s): short trials. (With 5 support knots instead of 15 the stochastic
#: SCP is infeasible: its back-offs leave no room on so short a horizon.)
SHORT_GAIT = {"gait": {"n_steps": 1, "step_knots": 5, "support_knots": 15}}


def short_planners() -> list[dict]:
    """The nominal and stochastic planner entries of a campaign spec on the short trot."""
    return [
        {"name": "nominal", "mode": "nominal", "overrides": SHORT_GAIT},
        {"name": "stochastic", "mode": "stochastic", "overrides": SHORT_GAIT},
    ]


#: The trials table before the controller axis (no controller, no point, no other metrics).
TRIALS_TABLE_V1 = """
CREATE TABLE trials (
    id INTEGER PRIMARY KEY, campaign TEXT NOT NULL, gait TEXT NOT NULL, planner TEXT NOT NULL,
    scenario TEXT NOT NULL, trial INTEGER NOT NULL, seed INTEGER NOT NULL,
    status TEXT NOT NULL, error TEXT, fell INTEGER, slippage REAL, metrics TEXT,
    runtime_s REAL, version TEXT NOT NULL, config_hash TEXT NOT NULL, series_path TEXT,
    created TEXT NOT NULL, UNIQUE (campaign, gait, planner, scenario, trial));
"""


def query(db: Path, sql: str) -> list[tuple]:
    """Every row of one SQL query on the database at ``db``, read independently of the store."""
    con = sqlite3.connect(db)
    rows = con.execute(sql).fetchall()
    con.close()
    return rows


def old_database(path: Path, table: str, insert: str) -> None:
    """Write an SQLite database at ``path`` from ``table`` (a CREATE script) and one INSERT."""
    con = sqlite3.connect(path)
    con.executescript(table)
    con.execute(insert)
    con.commit()
    con.close()


class AlteredPd:
    """``pd`` whose torques pass through ``alter(step, tau)`` (which may raise or return other
    torques): a controller that fails or diverges midway."""

    name = "pd"

    def __init__(self, alter: Callable[[int, np.ndarray], np.ndarray]) -> None:
        from robust_centroidal.control import Pd

        self.pd, self.alter = Pd(kp=4.0, kd=0.2), alter

    def setup(self, reference, robot, sim_dt, n_steps):
        inner, alter = self.pd.setup(reference, robot, sim_dt, n_steps), self.alter

        class _Ctrl:
            def torques(self, step, q, v, contacts=None):
                return alter(step, inner.torques(step, q, v, contacts))

            def step_log(self):
                return {}

            def trial_metrics(self):
                return {}

            def meta(self):
                return {}

        return _Ctrl()

    def to_dict(self):
        return self.pd.to_dict()
