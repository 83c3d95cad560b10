"""Reports: built from a small real campaign, every table number recomputed from the rows; and
from crafted databases (two campaigns, other planner names, several controllers, NULL metrics,
deterministic cells, an older format)."""

import csv
import itertools
import json
import sqlite3

import numpy as np
import pytest

from helpers import query, short_planners
from robust_centroidal.campaign import CampaignStore, run_campaign
from robust_centroidal.campaign.store import TrialRow
from robust_centroidal.cli import main
from robust_centroidal.errors import ConfigError
from robust_centroidal.reporting import (
    Arm,
    build_report,
    paired_values,
    read_trials,
    report_content,
)

#: The small real campaign: the whole-body pipeline's plans of the 0.55 s trot (as in
#: test_report_html.py), pushed early, so that its trials are a third of the paper's 1.65 s.
SPEC = {
    "name": "report_test",
    "gaits": ["solo12_trot"],
    "planners": short_planners(),
    "scenarios": ["flat", "debris"],
    "trials": 4,
    "seed": 11,
    "simulation": {"push_start_min": 0.05, "push_duration": 0.1, "push_sigma": 8.0},
}


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    root = tmp_path_factory.mktemp("campaign")
    db = root / "results.sqlite"
    run_campaign(SPEC, db, executor="serial", progress=False)
    out = root / "report"
    index = build_report(db, out)
    return db, out, index


@pytest.mark.slow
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
    assert "| solo12_trot | debris | stochastic |" in text  # the arm table
    data = json.loads((out / "report.json").read_text())
    assert data["baseline"] == "nominal" and data["compare"] == "stochastic"
    assert len(data["comparison"]) == 6 and len(data["arm_rows"]) == 4
    assert {f["key"] for f in data["figures"]} >= {"force_ratio", "outcomes", "slip_split"}


def _sign_flip_p(d):
    """Exact two-sided p of the paired mean difference, every sign pattern enumerated."""
    flips = np.array(list(itertools.product((1.0, -1.0), repeat=d.size)))
    return np.mean(np.abs((flips * d).mean(axis=1)) >= abs(d.mean()) * (1 - 1e-12))


@pytest.mark.slow
def test_table_equals_independent_recomputation(report):
    db, out, _ = report
    rows = query(
        db,
        "SELECT gait, scenario, planner, trial, status, slippage, tracking_cost, "
        "slippage_outside_push FROM trials",
    )
    with open(out / "summary.csv") as fh:
        table = list(csv.DictReader(fh))
    assert len(table) == 6  # 1 gait x 2 scenarios x 3 metrics
    compared = 0
    for line in table:
        assert (line["baseline"], line["compare"]) == ("nominal", "stochastic")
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
        assert int(line["n_null"]) == 0
        if not pairs:  # every pair had a fall: nothing to compare
            assert all(line[k] == "nan" for k in ("baseline_mean", "improvement_pct", "p_value"))
            continue
        compared += 1
        assert float(line["baseline_mean"]) == pytest.approx(a.mean(), rel=1e-12)
        assert float(line["compare_mean"]) == pytest.approx(b.mean(), rel=1e-12)
        imp = 100 * (a.mean() - b.mean()) / a.mean()
        assert float(line["improvement_pct"]) == pytest.approx(imp, rel=1e-9, abs=1e-12)
        assert float(line["mean_difference"]) == pytest.approx((a - b).mean(), rel=1e-9)
        d = a - b
        if line["deterministic"] == "True":
            assert np.ptp(d) <= 1e-12 * np.abs(a).max() and line["p_value"] == "nan"
            continue
        assert float(line["p_value"]) == pytest.approx(_sign_flip_p(d), rel=1e-9)
        lo, hi = float(line["ci_low"]), float(line["ci_high"])
        assert lo <= hi
    assert compared >= 3, "no cell with completed pairs: the test compared nothing"


def test_pairs_with_a_fall_or_an_error_are_left_out():
    """A fallen trial's slip covers only the time before the fall: its pair does not count."""
    rows = []
    statuses = [("ok", "ok"), ("fell", "ok"), ("ok", "error"), ("ok", "ok"), ("ok", "ok")]
    for trial, (nom, sto) in enumerate(statuses):
        for planner, status in (("nominal", nom), ("stochastic", sto)):
            value = float(trial + 1) if planner == "nominal" else 0.5 * (trial + 1)
            if trial == 4 and planner == "stochastic":
                value = None  # completed, metric not recorded
            rows.append(
                {
                    "gait": "g",
                    "scenario": "flat",
                    "planner": planner,
                    "controller": "pd",
                    "trial": trial,
                    "status": status,
                    "slippage": value,
                }
            )
    a, b, n_null = paired_values(rows, "g", "flat", "slippage", "nominal", "stochastic")
    np.testing.assert_array_equal(a, [1.0, 4.0])
    np.testing.assert_array_equal(b, [0.5, 2.0])
    assert n_null == 1


# ------------------------------------------------------------------------------------------
# crafted databases: real store, metrics chosen so that the expected tables are known
# ------------------------------------------------------------------------------------------


def _spec(name, planners, controllers=None, scenarios=("flat",), trials=6):
    spec = {
        "name": name,
        "planners": [{"name": p, "mode": "nominal"} for p in planners],
        "gait_names": ["g"],
        "scenarios": list(scenarios),
        "trials": trials,
    }
    if controllers:
        spec["controllers"] = list(controllers)
    return spec


def _write(db, spec, metric_of, statuses=None):
    """One row per (planner, controller, scenario, trial) of ``spec``; ``metric_of(planner,
    controller, scenario, trial)`` gives the metrics dict."""
    rows = []
    for p in spec["planners"]:
        for c in spec.get("controllers", ["pd"]):
            for s in spec["scenarios"]:
                for t in range(spec["trials"]):
                    status = (statuses or {}).get((p["name"], c, s, t), "ok")
                    m = metric_of(p["name"], c, s, t)
                    rows.append(
                        TrialRow(
                            spec["name"], "g", p["name"], s, t, 100 + t, status, "h", "v",
                            metrics=m, controller=c,
                        )
                    )  # fmt: skip
    with CampaignStore(db) as store:
        store.save_campaign(spec["name"], spec, "v")
        store.insert_trials(rows)


def _slip(base):
    """Metrics around ``base[planner]`` with noise of each (planner, controller, trial)."""

    def metrics(p, c, s, t):
        seed = [len(p), sum(map(ord, p + c + s)), t]
        e = np.random.default_rng(seed).normal(0, 0.01, 3)
        return {
            "slippage": base[p] + e[0],
            "slippage_outside_push": 0.5 * base[p] + e[1],
            "tracking_cost": 10.0 + e[2],
        }

    return metrics


def _improvement(metric_of, a, b, metric="slippage", trials=range(6), ca="pd", cb="pd"):
    va = np.array([metric_of(a, ca, "flat", t)[metric] for t in trials])
    vb = np.array([metric_of(b, cb, "flat", t)[metric] for t in trials])
    return 100 * (va.mean() - vb.mean()) / va.mean()


def _row(content, metric="slippage", scenario="flat"):
    return next(r for r in content.comparison if r.metric == metric and r.scenario == scenario)


def test_two_campaigns_in_one_database_are_not_mixed(tmp_path, capsys):
    db = tmp_path / "two.sqlite"
    first = _slip({"nominal": 1.0, "stochastic": 0.8})
    second = _slip({"nominal": 1.0, "stochastic": 1.3})
    _write(db, _spec("first", ["nominal", "stochastic"]), first)
    _write(db, _spec("second", ["nominal", "stochastic"]), second)
    assert {r["campaign"] for r in read_trials(db, "second")} == {"second"}
    assert main(["report", str(db), "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "first, second" in err and "--campaign" in err
    for name, metric_of in (("first", first), ("second", second)):
        imp = _improvement(metric_of, "nominal", "stochastic")
        out = tmp_path / name
        assert main(["report", str(db), "--out", str(out), "--campaign", name]) == 0
        content = report_content(db, out, campaign=name, figures=False)
        assert content.campaign == name and content.n_trials == 12
        row = _row(content)
        assert row.n_pairs == 6 and row.improvement_pct == pytest.approx(imp, rel=1e-12)
        assert not row.deterministic and row.ci_low < imp < row.ci_high
    assert main(["report", str(db), "--out", str(tmp_path / "x"), "--campaign", "third"]) == 2
    assert "has no campaign 'third'; it holds: first, second" in capsys.readouterr().err


def test_planner_names_are_free_and_arms_are_chosen(tmp_path, capsys):
    """No name matching: 'cautious' against 'bold', the spec's first planner is the baseline."""
    db = tmp_path / "names.sqlite"
    metric_of = _slip({"cautious": 0.5, "bold": 1.0})
    _write(db, _spec("c", ["cautious", "bold"]), metric_of)
    content = report_content(db, tmp_path / "r", figures=False)
    assert (content.baseline.name, content.compare.name) == ("cautious", "bold")
    imp = _improvement(metric_of, "cautious", "bold")
    assert imp < -90 and _row(content).improvement_pct == pytest.approx(imp, rel=1e-12)
    swapped = report_content(db, tmp_path / "r", baseline="bold", compare="cautious", figures=False)
    imp = _improvement(metric_of, "bold", "cautious")
    assert imp > 45 and _row(swapped).improvement_pct == pytest.approx(imp, rel=1e-12)
    out = tmp_path / "cli"
    assert main(["report", str(db), "--out", str(out), "--baseline", "bold"]) == 0
    line = next(ln for ln in capsys.readouterr().out.splitlines() if "| slippage |" in ln)
    assert float(line.split("|")[7]) == pytest.approx(imp, abs=0.05)
    assert (
        "| gait | scenario | metric | pairs | bold | cautious |" in (out / "summary.md").read_text()
    )
    assert main(["report", str(db), "--out", str(out), "--compare", "timid"]) == 2
    assert "--compare must be one of cautious, bold, got 'timid'" in capsys.readouterr().err


def test_arms_with_several_controllers(tmp_path):
    """An arm is (planner, controller): four arms, any two compared, every arm in the table."""
    db = tmp_path / "arms.sqlite"
    base = {"nominal": 1.0, "stochastic": 0.9}
    spec = _spec("fb", ["nominal", "stochastic"], controllers=["pd", "wbc"])

    def metrics(p, c, s, t):
        m = _slip(base)(p, c, s, t)
        m["slippage"] *= 0.5 if c == "wbc" else 1.0
        return m

    falls = {("stochastic", "wbc", "flat", 2): "fell", ("nominal", "pd", "flat", 0): "error"}
    _write(db, spec, metrics, statuses=falls)
    with pytest.raises(ConfigError, match="nominal\\+pd, nominal\\+wbc, stochastic\\+pd"):
        report_content(db, tmp_path / "r", figures=False)
    content = report_content(
        db, tmp_path / "r", baseline="nominal+pd", compare="stochastic+wbc", figures=False
    )
    assert [a.name for a in content.arms] == [
        "nominal+pd",
        "nominal+wbc",
        "stochastic+pd",
        "stochastic+wbc",
    ]
    assert content.compare == Arm("stochastic", "wbc", "stochastic+wbc")
    row = _row(content)
    assert row.n_pairs == 4  # trial 0: baseline error, trial 2: compared arm fell
    imp = _improvement(metrics, "nominal", "stochastic", trials=(1, 3, 4, 5), cb="wbc")
    assert row.improvement_pct == pytest.approx(imp, rel=1e-12)
    by_arm = {r.arm: r for r in content.arm_rows}
    assert (by_arm["stochastic+wbc"].ok, by_arm["stochastic+wbc"].fell) == (5, 1)
    assert (by_arm["nominal+pd"].ok, by_arm["nominal+pd"].error) == (5, 1)
    assert by_arm["nominal+wbc"].means["slippage"] == pytest.approx(
        np.mean([metrics("nominal", "wbc", "flat", t)["slippage"] for t in range(6)])
    )
    # a campaign with one controller names its arms by planner only; full names still work
    other = tmp_path / "one.sqlite"
    _write(other, _spec("one", ["nominal", "stochastic"]), _slip(base))
    content = report_content(other, tmp_path / "r", baseline="nominal+pd", figures=False)
    assert [a.name for a in content.arms] == ["nominal", "stochastic"]


def test_null_metrics_are_skipped_and_counted(tmp_path, capsys):
    """Rows of an older version lack newer metrics (NULL): the report skips them per metric."""
    db = tmp_path / "nulls.sqlite"

    def metrics(p, c, s, t):
        m = _slip({"nominal": 1.0, "stochastic": 0.9})(p, c, s, t)
        if t < 2:
            m.pop("slippage_outside_push")  # both planners
        if t == 5 and p == "stochastic":
            m.pop("slippage")
            m.pop("tracking_cost")
        return m

    _write(db, _spec("n", ["nominal", "stochastic"]), metrics)
    out = tmp_path / "r"
    assert main(["report", str(db), "--out", str(out)]) == 0
    capsys.readouterr()
    content = report_content(db, out, figures=False)
    assert (_row(content).n_pairs, _row(content).n_null) == (5, 1)
    outside = _row(content, "slippage_outside_push")
    assert (outside.n_pairs, outside.n_null) == (4, 2)
    ref = [metrics("nominal", "pd", "flat", t)["slippage_outside_push"] for t in range(2, 6)]
    assert outside.baseline_mean == pytest.approx(np.mean(ref))
    text = (out / "summary.md").read_text()
    assert "| g | flat | slippage_outside_push | 4 (2 NULL) |" in text
    assert "| g | flat | stochastic | 6 | 0 | 0 | " in (out / "index.md").read_text()
    assert "(n=5)" in (out / "index.md").read_text()


def test_deterministic_cell_is_reported_as_one_sample(tmp_path):
    """No push, flat ground: every trial is the same, which is one sample, not twenty."""
    db = tmp_path / "det.sqlite"
    values = {"nominal": 0.25, "stochastic": 0.2035}
    _write(
        db,
        _spec("d", ["nominal", "stochastic"], trials=20),
        lambda p, c, s, t: {
            "slippage": values[p],
            "slippage_outside_push": values[p] / 2,
            "tracking_cost": 3.0 + t,
        },
    )
    out = tmp_path / "r"
    build_report(db, out)
    text = (out / "summary.md").read_text()
    line = next(ln for ln in text.splitlines() if "| slippage |" in ln)
    assert line == (
        "| g | flat | slippage | 20 (deterministic, n_eff 1) | 0.25 | 0.2035 | +18.6 | "
        "deterministic | — |"
    )
    with open(out / "summary.csv") as fh:
        rows = {r["metric"]: r for r in csv.DictReader(fh)}
    assert rows["slippage"]["n_eff"] == "1" and rows["slippage"]["p_value"] == "nan"
    assert rows["tracking_cost"]["deterministic"] == "True"  # same difference (0) in each pair


def test_report_reads_an_older_database_without_changing_it(tmp_path):
    """No controller column, no slippage_outside_push: read as 'pd' and NULL, file untouched."""
    db = tmp_path / "old.sqlite"
    con = sqlite3.connect(db)
    con.executescript(OLD_SCHEMA)
    spec = json.dumps(_spec("old", ["nominal", "stochastic"], trials=3))
    con.execute("INSERT INTO campaigns VALUES ('old', ?, 'now', 'now', '0.0')", (spec,))
    for t in range(3):
        for p, slip in (("nominal", 1.0 + t), ("stochastic", 0.7 + 1.1 * t)):
            con.execute(
                "INSERT INTO trials (campaign, gait, planner, scenario, trial, seed, status, "
                "slippage, tracking_cost, version, config_hash, created) "
                "VALUES ('old', 'g', ?, 'flat', ?, 1, 'ok', ?, 2.0, 'v', 'h', 'now')",
                (p, t, slip),
            )
    con.commit()
    con.close()
    before = db.read_bytes()
    content = report_content(db, tmp_path / "r")
    assert db.read_bytes() == before
    assert [a.full_name for a in content.arms] == ["nominal+pd", "stochastic+pd"]
    assert _row(content).n_pairs == 3
    outside = _row(content, "slippage_outside_push")
    assert outside.n_pairs == 0 and outside.n_null == 3


OLD_SCHEMA = """
CREATE TABLE campaigns (name TEXT PRIMARY KEY, spec TEXT NOT NULL, created TEXT NOT NULL,
    updated TEXT NOT NULL, version TEXT NOT NULL);
CREATE TABLE plans (gait TEXT NOT NULL, planner TEXT NOT NULL, config_hash TEXT NOT NULL,
    path TEXT, status TEXT NOT NULL, error TEXT, planning_s REAL, created TEXT NOT NULL,
    version TEXT NOT NULL, UNIQUE (gait, planner, config_hash));
CREATE TABLE trials (
    id INTEGER PRIMARY KEY, campaign TEXT NOT NULL, gait TEXT NOT NULL, planner TEXT NOT NULL,
    scenario TEXT NOT NULL, trial INTEGER NOT NULL, seed INTEGER NOT NULL,
    status TEXT NOT NULL, error TEXT, fell INTEGER, slippage REAL, tracking_cost REAL,
    metrics TEXT, runtime_s REAL, version TEXT NOT NULL, config_hash TEXT NOT NULL,
    series_path TEXT, created TEXT NOT NULL, UNIQUE (campaign, gait, planner, scenario, trial));
"""


@pytest.mark.slow
def test_report_cli_and_missing_db(report, tmp_path, capsys):
    db, _, _ = report
    assert main(["report", str(db), "--out", str(tmp_path / "r")]) == 0
    assert "improvement %" in capsys.readouterr().out
    assert main(["report", str(tmp_path / "none.sqlite"), "--out", str(tmp_path / "x")]) == 2
    assert "none.sqlite does not exist" in capsys.readouterr().err


@pytest.mark.slow
def test_damaged_trial_or_plan_file_is_one_line_error(report, tmp_path, capsys):
    import shutil

    db, _, _ = report
    for kind in ("series_path", "path"):
        root = tmp_path / kind
        shutil.copytree(db.parent, root, ignore=shutil.ignore_patterns("report"))
        table = "trials" if kind == "series_path" else "plans"
        rel = query(root / db.name, f"SELECT {kind} FROM {table} WHERE {kind} IS NOT NULL")[0][0]
        victim = root / rel
        victim.write_bytes(victim.read_bytes()[:100])
        assert main(["report", str(root / db.name), "--out", str(root / "r")]) == 2
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and str(victim) in err and "not an .npz file" in err
