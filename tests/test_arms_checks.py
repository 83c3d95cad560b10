"""benchmarks/arms.py: the issue-22 checks on a synthetic robust_loop table whose answers are
known (which arm is best, which cells pass, the paired comparisons' direction)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

ARMS_PY = Path(__file__).resolve().parents[1] / "benchmarks" / "arms.py"
CELLS = [(g, s) for g in ("solo12_trot", "solo12_bound") for s in ("flat", "debris")]


def _arms():
    spec = importlib.util.spec_from_file_location("arms_benchmark", ARMS_PY)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _rows(outside: dict[str, float], falls: dict[str, int], n: int = 12) -> list[dict]:
    """n trials per cell and arm; slip outside the push ``outside[arm]`` times a per-trial
    factor shared by the arms (paired), total slip twice that, the first ``falls[arm]`` trials
    fell."""
    rng = np.random.default_rng(3)
    factor = 1.0 + 0.2 * rng.random(n)
    rows = []
    for g, s in CELLS:
        for arm, level in outside.items():
            planner, controller = arm.split("+")
            for i in range(n):
                fell = i < falls.get(arm, 0)
                rows.append({
                    "gait": g, "scenario": s, "planner": planner, "controller": controller,
                    "trial": i, "status": "fell" if fell else "ok",
                    "slippage_outside_push": level * factor[i], "slippage": 2 * level * factor[i],
                    "floor_violation_rate": 0.05 if controller == "wbc_robust" else 0.2,
                })  # fmt: skip
    return rows


def test_checks_name_the_best_arm_and_grade_each_goal():
    arms = _arms()
    outside = {
        "nominal+pd": 0.11, "stochastic+pd": 0.10, "nominal+wbc": 0.30,
        "nominal+wbc_margin": 0.20, "stochastic+wbc_robust": 0.09, "nominal+mpc": 0.25,
        "stochastic+smpc_robust": 0.26,
    }  # fmt: skip
    rows = _rows(outside, {"stochastic+smpc_robust": 3, "nominal+pd": 2})
    text = "\n".join(arms.checks(rows, risk=0.1))
    assert "1. best robust arm: stochastic+wbc_robust" in text  # no falls against 3 per cell
    assert "outside the push in all cells: PASS" in text  # 0.09 <= 0.10 in every pair
    assert "total slip <= 1.5 x pd's in all cells: PASS" in text
    assert (
        "stochastic+wbc_robust vs nominal+wbc, outside push: CI > 0 in 4 / 4 cells -> PASS" in text
    )
    # the smpc slips more than its nominal counterpart: no interval above 0
    assert (
        "stochastic+smpc_robust vs nominal+mpc, outside push: CI > 0 in 0 / 4 cells -> FAIL" in text
    )
    assert "3. falls of stochastic+wbc_robust: PASS" in text
    assert "4. floor_violation_rate of stochastic+wbc_robust <= friction_risk 0.1: PASS" in text


def test_checks_fail_where_the_robust_arm_slips_more_than_pd():
    arms = _arms()
    outside = {"stochastic+pd": 0.10, "nominal+wbc": 0.30, "stochastic+wbc_robust": 0.12}
    text = "\n".join(arms.checks(_rows(outside, {"stochastic+wbc_robust": 1}), risk=0.01))
    assert "outside the push in all cells: FAIL" in text
    assert "MORE" in text
    assert "total slip <= 1.5 x pd's in all cells: PASS" in text  # 1.2 x
    assert "3. falls of stochastic+wbc_robust: FAIL" in text  # 1 / 12 > 2 / 100 on the trot
    assert "<= friction_risk 0.01: FAIL" in text


def test_without_a_pd_arm_the_pd_check_says_so_instead_of_failing():
    arms = _arms()
    outside = {"nominal+wbc": 0.30, "stochastic+wbc_robust": 0.09}
    text = "\n".join(arms.checks(_rows(outside, {}), risk=0.1))
    assert "1. best robust arm: stochastic+wbc_robust" in text
    assert "no stochastic+pd arm in the database" in text
    assert "outside the push in all cells: FAIL" not in text
    assert "CI > 0 in 4 / 4 cells -> PASS" in text  # the other checks still run


def test_pair_table_gives_each_cells_falls_and_paired_improvements():
    arms = _arms()
    rows = _rows({"stochastic+a": 0.10, "stochastic+b": 0.05}, {"stochastic+b": 2}, n=12)
    lines = arms.pair_table(rows, "stochastic+a", "stochastic+b")
    assert lines[0].startswith("stochastic+b against stochastic+a")
    assert len(lines) == 1 + len(CELLS)
    for line in lines[1:]:
        assert "falls 0 / 12 -> 2 / 12" in line
        # half the slip on the 10 pairs both completed: +50 % exactly, outside and in total
        assert line.count("+50.0 % [+50.0, +50.0]") == 2, line
        assert "10 pairs" in line


def test_the_inscribed_pyramid_arms_are_robust_arms_with_their_own_checks():
    arms = _arms()
    outside = {
        "stochastic+pd": 0.10, "nominal+wbc_margin": 0.20, "stochastic+wbc_robust": 0.15,
        "stochastic+wbc_robust_cone": 0.08,
    }  # fmt: skip
    rows = _rows(outside, {"stochastic+wbc_robust": 2})
    text = "\n".join(arms.checks(rows, risk=0.1))
    assert "1. best robust arm: stochastic+wbc_robust_cone" in text
    assert "stochastic+wbc_robust_cone vs nominal+wbc_margin, outside push: CI > 0 in 4 / 4" in text
    assert "floor_violation_rate of stochastic+wbc_robust_cone <= friction_risk" in text


def test_pair_of_an_arm_not_in_the_database_is_a_usage_error(monkeypatch, capsys):
    arms = _arms()
    rows = _rows({"stochastic+pd": 0.1}, {})
    monkeypatch.setattr(arms, "read_trials", lambda db, campaign: rows)
    monkeypatch.setattr("sys.argv", ["arms.py", "db.sqlite", "--pair", "stochastic+pd", "x+y"])
    with pytest.raises(SystemExit) as exc:
        arms.main()
    assert exc.value.code == 2
    captured = capsys.readouterr()
    assert captured.out == ""  # nothing printed before the error
    assert "--pair: no arm x+y in the database (it has stochastic+pd)" in captured.err


def test_push_table_bins_falls_by_the_push_over_the_floors_friction_capacity():
    arms = _arms()
    # 3-4-5 triangle: |f_xy| = 5 N against mu m g = 0.5 * 1 kg * 9.81
    assert arms.push_capacity_ratio([3.0, 4.0, 0.0], 0.5, 1.0) == pytest.approx(5.0 / 4.905)
    ratios = [0.5, 0.9, 1.2, 1.7, 2.5, 2.6, 4.0]
    fell = [False, True, False, False, True, True, True]
    rows = [
        {"gait": "solo12_trot", "planner": "stochastic", "controller": "pd", "trial": i,
         "status": "fell" if f else "ok", "fall_time": 0.4 if i == 1 else (1.5 if f else None),
         "push_ratio": x, "push_start": 1.0}
        for i, (x, f) in enumerate(zip(ratios, fell, strict=True))
    ]  # fmt: skip
    lines = arms.push_table(rows)
    assert lines[1].startswith("| gait | arm | 0-1 | 1-1.5 | 1.5-2 | 2-3 | >= 3 |")
    row = lines[3].split(" | ")
    assert row[1] == "stochastic+pd"
    assert [cell.split(" [")[0] for cell in row[2:7]] == [
        "1 / 2",
        "0 / 1",
        "0 / 1",
        "2 / 2",
        "1 / 1",
    ]
    assert row[7] == "1" and row[8] == "7 |"  # one fall before the push (t 0.4 < 1.0), 7 trials


def test_pushes_are_read_from_the_trial_files_with_the_robots_mass(tmp_path):
    from robust_centroidal.plans.file_format import save_trial_file
    from robust_centroidal.robot.model import load_robot

    arms = _arms()
    push = {"start": 1.2, "duration": 0.2, "force": [6.0, -8.0, 0.0]}
    meta = {"robot": "solo12", "scenario": {"friction": 0.4}, "disturbance": {"push": push}}
    save_trial_file({"t": np.zeros(2)}, meta, tmp_path / "trials" / "t0.npz")
    rows = [
        {"status": "ok", "series_path": "trials/t0.npz"},
        {"status": "ok", "series_path": "trials/missing.npz"},  # left out
        {"status": "error", "series_path": "trials/t0.npz"},  # not a completed trial
    ]
    out = arms.attach_trial_files(rows, tmp_path)
    assert len(out) == 1
    mass = load_robot("solo12").mass
    assert out[0]["push_ratio"] == pytest.approx(10.0 / (0.4 * mass * 9.81))
    assert out[0]["push_start"] == 1.2


def test_fall_cause_names_the_part_of_the_fall_rule_at_the_fall():
    arms = _arms()
    scenario = {"sim_dt": 0.001, "fall_contact_time": 0.02}
    n = 100
    none = np.zeros(n, dtype=bool)
    leg = none.copy()
    leg[40:60] = True  # a leg on the floor for 20 steps from row 40: the fall's step is 41
    assert arms.fall_cause({"body_contact": none, "leg_floor_contact": leg}, 0.041, scenario) == (
        "leg"
    )
    short = none.copy()
    short[40:59] = True  # 19 steps: not the leg rule; the base fell there
    assert arms.fall_cause({"body_contact": none, "leg_floor_contact": short}, 0.041, scenario) == (
        "base"
    )
    body = none.copy()
    body[70] = True  # the body touching is a fall at once, in the row of the fall's step
    assert arms.fall_cause({"body_contact": body, "leg_floor_contact": none}, 0.071, scenario) == (
        "body"
    )


def test_fall_cause_table_splits_falls_before_and_after_the_push():
    arms = _arms()
    base = {
        "gait": "solo12_bound",
        "scenario": "debris",
        "planner": "stochastic",
        "push_start": 1.0,
    }
    rows = [
        {**base, "controller": "pd", "status": "fell", "fall_time": 0.6, "fall_cause": "leg"},
        {**base, "controller": "pd", "status": "fell", "fall_time": 1.3, "fall_cause": "base"},
        {**base, "controller": "pd", "status": "ok", "fall_time": None, "fall_cause": None},
    ]
    row = arms.fall_cause_table(rows)[3]
    assert row == "| solo12_bound | debris | stochastic+pd | 2 | 1 | 0 | 0 | 0 | 0 | 1 | 3 |"


def test_swing_slip_splits_the_slip_outside_the_push_by_the_plans_contact_state(
    tmp_path, monkeypatch
):
    """benchmarks/swing_slip.py: a trial whose feet slide 1 mm a sample; the parts of the slip
    outside the push window (push 0.10-0.15 s plus 0.05 s recovery) counted by hand per foot
    group and planned contact state, and their sum is that window's complement."""
    from robust_centroidal.plans.file_format import save_trial_file

    monkeypatch.syspath_prepend(str(ARMS_PY.parent))  # it imports arms.py, as when run
    spec = importlib.util.spec_from_file_location(
        "swing_slip_benchmark", ARMS_PY.parent / "swing_slip.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    T, ratio = 300, 10
    inc = np.full((T, 4), 1e-3)
    push = np.zeros((T, 3))
    push[100:150, 0] = 5.0
    meta = {"plan_dt": 0.01, "scenario": {"sim_dt": 0.001, "push_recovery_time": 0.05}}
    save_trial_file({"slip_increments": inc, "push_force": push}, meta, tmp_path / "t.npz")
    stance = np.ones((T // ratio, 4), dtype=bool)
    stance[5:10, 0] = False  # front foot 0 swings over samples 50-99 (outside the window)
    stance[12:18, 2] = False  # hind foot 2 over 120-179: 120-199 is the window, so none
    stance[25:28, 3] = False  # hind foot 3 over 250-279
    front = np.array([True, True, False, False])
    parts = module.split_slip(tmp_path / "t.npz", stance, front)
    outside = T - 100  # samples outside [100, 200)
    want_front_swing = 50e-3
    want_hind_swing = 30e-3
    np.testing.assert_allclose(parts, [
        want_front_swing, 2 * outside * 1e-3 - want_front_swing,
        want_hind_swing, 2 * outside * 1e-3 - want_hind_swing,
    ], rtol=1e-12)  # fmt: skip
    assert parts.sum() == pytest.approx(4 * outside * 1e-3)
