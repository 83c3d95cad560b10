"""Reports: built from a small real campaign, every table number recomputed from the rows."""

import csv
import sqlite3

import numpy as np
import pytest
from scipy.stats import wilcoxon

from robust_centroidal.campaign import run_campaign
from robust_centroidal.cli import main
from robust_centroidal.report import build_report, paired_values
from robust_centroidal.stats import bootstrap_improvement_ci, improvement_pct

SPEC = {
    "name": "report_test",
    "gaits": ["solo12_trot"],
    "planners": ["nominal", "stochastic"],
    "scenarios": ["flat", "debris"],
    "trials": 4,
    "seed": 11,
}


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    root = tmp_path_factory.mktemp("campaign")
    db = root / "results.sqlite"
    run_campaign(SPEC, db, executor="serial", progress=False)
    out = root / "report"
    index = build_report(db, out)
    return db, out, index


def test_report_files(report):
    _, out, index = report
    assert index.is_file()
    stems = ("fig4_force_ratio", "fig_solo12_trot_flat", "fig_solo12_trot_debris", "outcomes")
    for stem in (*stems, "slip_split"):
        for ext in ("png", "svg"):
            assert (out / f"{stem}.{ext}").stat().st_size > 1000
    text = index.read_text()
    assert "slip_split.png" in text
    assert "fig_solo12_trot_debris.png" in text and "| solo12_trot | flat | slippage |" in text


def test_table_equals_independent_recomputation(report):
    db, out, _ = report
    con = sqlite3.connect(db)
    rows = con.execute(
        "SELECT gait, scenario, planner, trial, status, slippage, tracking_cost, "
        "slippage_outside_push FROM trials"
    ).fetchall()
    con.close()
    with open(out / "summary.csv") as fh:
        table = list(csv.DictReader(fh))
    assert len(table) == 6  # 1 gait x 2 scenarios x 3 metrics
    for line in table:
        col = {"slippage": 5, "tracking_cost": 6, "slippage_outside_push": 7}[line["metric"]]
        cell = {}
        for r in rows:
            if r[0] == line["gait"] and r[1] == line["scenario"] and r[4] == "ok":
                cell.setdefault(r[3], {})[r[2]] = r[col]
        pairs = [(v["nominal"], v["stochastic"]) for _, v in sorted(cell.items()) if len(v) == 2]
        a = np.array([p[0] for p in pairs])
        b = np.array([p[1] for p in pairs])
        n_fell = sum(
            1 for r in rows if r[0] == line["gait"] and r[1] == line["scenario"] and r[4] != "ok"
        )
        assert int(line["n_pairs"]) == len(pairs) >= 4 - n_fell
        assert float(line["nominal"]) == pytest.approx(a.mean(), rel=1e-12)
        assert float(line["stochastic"]) == pytest.approx(b.mean(), rel=1e-12)
        imp = 100 * (a.mean() - b.mean()) / a.mean()
        assert float(line["improvement_pct"]) == pytest.approx(imp, rel=1e-9, abs=1e-12)
        d = a - b
        p = 1.0 if np.all(d == 0) else wilcoxon(d).pvalue
        assert float(line["p_value"]) == pytest.approx(p, rel=1e-9)
        lo, hi = float(line["ci_low"]), float(line["ci_high"])
        assert lo <= imp + 1e-9 and imp - 1e-9 <= hi


def test_pairs_with_a_fall_or_an_error_are_left_out():
    """A fallen trial's slip covers only the time before the fall: its pair does not count."""
    rows = []
    for trial, (nom, sto) in enumerate(
        [("ok", "ok"), ("fell", "ok"), ("ok", "error"), ("ok", "ok")]
    ):
        for planner, status in (("nominal", nom), ("stochastic", sto)):
            value = float(trial + 1) if planner == "nominal" else 0.5 * (trial + 1)
            rows.append(
                {
                    "gait": "g",
                    "scenario": "flat",
                    "planner": planner,
                    "trial": trial,
                    "status": status,
                    "slippage": value,
                }
            )
    a, b = paired_values(rows, "g", "flat", "slippage", "nominal", "stochastic")
    np.testing.assert_array_equal(a, [1.0, 4.0])
    np.testing.assert_array_equal(b, [0.5, 2.0])


def test_bootstrap_interval_by_hand():
    """The percentile bootstrap against a direct loop over resamples."""
    rng = np.random.default_rng(3)
    a = rng.uniform(1, 2, 12)
    b = a * rng.uniform(0.6, 1.0, 12)
    lo, hi = bootstrap_improvement_ci(a, b, n_boot=2000, seed=5)
    idx = np.random.default_rng(5).integers(0, 12, size=(2000, 12))
    imps = [improvement_pct(a[i], b[i]) for i in idx]
    assert lo == pytest.approx(np.quantile(imps, 0.025))
    assert hi == pytest.approx(np.quantile(imps, 0.975))
    assert 0 < lo < improvement_pct(a, b) < hi


def test_report_cli_and_missing_db(report, tmp_path, capsys):
    db, _, _ = report
    assert main(["report", str(db), "--out", str(tmp_path / "r")]) == 0
    assert "improvement %" in capsys.readouterr().out
    assert main(["report", str(tmp_path / "none.sqlite"), "--out", str(tmp_path / "x")]) == 2
