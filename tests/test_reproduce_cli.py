"""End to end through the command line: reproduce, resume it with more trials, status, report."""

import sqlite3

import pytest

from robust_centroidal.cli import main


@pytest.mark.slow
def test_reproduce_is_resumable(tmp_path, capsys):
    out = tmp_path / "study"
    short = ["--set", "gait.n_steps=1", "--no-progress"]  # one gait cycle: the same cells
    assert main(["reproduce", "--out", str(out), "--trials", "1", *short]) == 0
    db = out / "results.sqlite"
    con = sqlite3.connect(db)
    first = con.execute("SELECT gait, planner, scenario, trial, created FROM trials").fetchall()
    con.close()
    assert len(first) == 8  # 2 gaits x 2 planners x 2 scenarios x 1 trial
    assert (out / "report" / "index.md").is_file()
    assert "One trial pair in 3-D" in (out / "report" / "index.html").read_text()
    capsys.readouterr()

    # running again on the same folder with more trials finishes only what is missing (in this
    # process this time: --executor serial)
    argv = ["reproduce", "--out", str(out), "--trials", "2", "--executor", "serial", *short]
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert "campaign: 8 trials run, 8 already done" in text
    con = sqlite3.connect(db)
    rows = con.execute("SELECT gait, planner, scenario, trial, created FROM trials").fetchall()
    n_plans = con.execute("SELECT COUNT(*) FROM plans").fetchone()[0]
    con.close()
    assert len(rows) == 16 and len(set(r[:4] for r in rows)) == 16
    assert set(first) <= set(rows)  # finished trials were kept, not redone
    assert n_plans == 4  # each (gait, planner) planned once

    assert main(["campaign", "--status", str(db)]) == 0
    status = capsys.readouterr().out
    assert "16/16 trials" in status and "0 missing" in status

    # the study's report, arms swapped: the stochastic plans as the baseline
    argv = ["report", str(db), "--out", str(tmp_path / "r"), "--baseline", "stochastic"]
    assert main(argv) == 0
    assert "| gait | scenario | metric | pairs | stochastic | nominal |" in capsys.readouterr().out


def test_reproduce_takes_settings_like_campaign(tmp_path, capsys):
    """``--set`` changes the paper's spec (here a bad engine: one line, exit 2, before any
    planning)."""
    out = tmp_path / "study"
    code = main(["reproduce", "--out", str(out), "--set", "simulation.engine=gazebo"])
    assert code == 2
    err = capsys.readouterr().err
    assert "scenario.engine must be one of" in err and "gazebo" in err
    assert len(err.strip().splitlines()) == 1
    assert not (out / "results.sqlite").exists()
