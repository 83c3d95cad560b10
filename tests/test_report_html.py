"""The self-contained HTML report: the same tables as the Markdown (every cell, every number),
the outcomes counted from the database, every figure inlined, nothing from the network, text
escaped, the trial pair of the 3-D viewer chosen as documented; and in a real headless
Chromium (marked ``browser``; see ``test_viewer_browser.py``): the page loads offline from
file:// without a console error, its summary table has the expected rows and the embedded
viewer draws both trials.

The study here is small and real: the campaign runner's synthetic standing planner (no solver)
and PyBullet trials of a 0.55 s trot, flat and debris, nominal and stochastic arms. The browser
test plans the trot with the real pipeline (for the README screenshot of a walking robot).
"""

from __future__ import annotations

import html
import os
import re
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

from helpers import query, short_planners
from robust_centroidal.campaign import CampaignStore, run_campaign, synthetic_planner
from robust_centroidal.campaign.store import TrialRow
from robust_centroidal.cli import main
from robust_centroidal.reporting import (
    build_report,
    choose_trial_pair,
    read_campaign,
    render_html,
    report_content,
)
from robust_centroidal.reporting.html import inline_svg
from robust_centroidal.reporting.markdown import fmt

SPEC = {
    "name": "html_test",
    "gaits": ["solo12_trot"],
    "planners": short_planners(),
    "scenarios": ["flat", "debris"],
    "trials": 4,
    "seed": 5,
    "simulation": {"push_start_min": 0.05, "push_duration": 0.1, "push_sigma": 8.0},
}
#: The only URLs the page may hold: XML namespace names (identifiers, never fetched).
NAMESPACES = {
    "http://www.w3.org/2000/svg",
    "http://www.w3.org/1999/xlink",
    "http://www.w3.org/1999/xhtml",
}


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    root = tmp_path_factory.mktemp("study")
    db = root / "results.sqlite"
    run_campaign(SPEC, db, executor="serial", planner=synthetic_planner, progress=False)
    out = root / "report"
    index = build_report(db, out, format="html")
    return db, out, index


class Tables(HTMLParser):
    """The text of every table cell, per table id, per row; the text of the headings; and
    every tag's attributes."""

    def __init__(self) -> None:
        super().__init__()
        self.tables: dict[str, list[list[str]]] = {}
        self.right: dict[str, list[bool]] = {}  # per table: right-aligned cells of its last row
        self.headings: list[tuple[str, str]] = []
        self.attrs: list[tuple[str, dict[str, str | None]]] = []
        self._table: str | None = None
        self._cell: list[str] | None = None
        self._heading: list[str] | None = None

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        self.attrs.append((tag, a))
        if tag == "table":
            self._table = a.get("id")
            self.tables[self._table] = []
        elif tag == "tr" and self._table:
            self.tables[self._table].append([])
            self.right[self._table] = []
        elif tag in ("td", "th") and self._table:
            self._cell = []
            self.right[self._table].append("text-align:right" in (a.get("style") or ""))
        elif re.fullmatch(r"h[1-6]", tag):
            self._heading = [tag]

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None:
            self.tables[self._table][-1].append("".join(self._cell).strip())
            self._cell = None
        elif tag == "table":
            self._table = None
        elif self._heading is not None and tag == self._heading[0]:
            self.headings.append((tag, "".join(self._heading[1:]).strip()))
            self._heading = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)
        if self._heading is not None:
            self._heading.append(data)

    def body_rows(self, table: str) -> list[list[str]]:
        """The rows under the header."""
        return self.tables[table][1:]


def parse(text: str) -> Tables:
    p = Tables()
    p.feed(text)
    return p


def markdown_rows(text: str, header_start: str) -> list[list[str]]:
    """The rows of the Markdown table whose header starts with ``header_start``."""
    lines = text.splitlines()
    start = next(i for i, ln in enumerate(lines) if ln.startswith(header_start))
    rows = []
    for ln in lines[start + 2 :]:
        if not ln.startswith("|"):
            break
        rows.append([c.strip() for c in ln.strip("|").split("|")])
    return rows


@pytest.mark.slow
def test_summary_and_arm_tables_equal_the_markdown_and_the_content(study, tmp_path):
    db, out, index = study
    page = parse(index.read_text())
    content = report_content(db, tmp_path / "c", figures=False)
    md = build_report(db, tmp_path / "md", format="md").read_text()
    summary = page.body_rows("summary-table")
    assert summary == markdown_rows(md, "| gait | scenario | metric |")
    assert len(summary) == len(content.cells) * len(content.metrics) == 6
    assert page.tables["summary-table"][0][3:6] == ["pairs", "nominal", "stochastic"]
    assert page.right["summary-table"] == [False] * 3 + [True] * 4 + [False, True]  # numbers
    for gait, scenario in content.cells:  # a heading per cell (its figure)
        assert ("h3", f"{gait} — {scenario}") in page.headings
    # the text is the number: parsed back, the means are the content's to 4 decimals / 3 digits
    for cells, row in zip(summary, content.comparison, strict=True):
        assert cells[:3] == [row.gait, row.scenario, row.metric]
        assert int(cells[3].split()[0]) == row.n_pairs
        for text, value in ((cells[4], row.baseline_mean), (cells[5], row.compare_mean)):
            assert float(text) == pytest.approx(value, rel=5e-3, abs=5e-5)
        assert float(cells[6]) == pytest.approx(row.improvement_pct, abs=0.05)
    arms = page.body_rows("arms-table")
    assert arms == markdown_rows(md, "| gait | scenario | arm |")
    for cells, row in zip(arms, content.arm_rows, strict=True):
        assert cells[:6] == [
            row.gait,
            row.scenario,
            row.arm,
            *map(str, (row.ok, row.fell, row.error)),
        ]
        for text, metric in zip(cells[6:], content.metrics, strict=True):
            assert float(text.split()[0]) == pytest.approx(row.means[metric], rel=5e-3, abs=5e-5)


@pytest.mark.slow
def test_outcomes_of_every_arm_are_counted_from_the_database(study):
    db, _, index = study
    counts = query(
        db, "SELECT gait, scenario, planner, status, COUNT(*) FROM trials GROUP BY 1, 2, 3, 4"
    )
    expected = {}
    for gait, scenario, planner, status, n in counts:
        expected.setdefault((gait, scenario, planner), {"ok": 0, "fell": 0, "error": 0})
        expected[(gait, scenario, planner)][status] = n
    rows = parse(index.read_text()).body_rows("arms-table")
    got = {
        (r[0], r[1], r[2]): {"ok": int(r[3]), "fell": int(r[4]), "error": int(r[5])} for r in rows
    }
    assert got == expected and len(got) == 4


@pytest.mark.slow
def test_every_figure_is_inlined_as_svg_and_its_files_stay_beside(study, tmp_path):
    db, out, index = study
    text = index.read_text()
    content = report_content(db, tmp_path / "c")
    assert len(content.figures) == 5  # force ratio, outcomes, slip split, two cells
    outside_viewer = re.sub(r'srcdoc="[^"]*"', "", text)
    assert outside_viewer.count("<svg") == len(content.figures)
    page = parse(text)
    links = {a["href"] for tag, a in page.attrs if tag == "a" and "href" in a}
    for f in content.figures:
        key = re.sub(r"[^a-z0-9]+", "-", f.key.lower())
        svg = (out / f.files[1]).read_text()
        inlined = inline_svg(svg, f"{key}-")
        assert inlined.count("<svg") == 1 and text.count(inlined) == 1
        paths = re.findall(r' d="([^"]+)"', svg)
        assert paths and all(d in inlined for d in paths)  # every drawn path is in the page
        assert set(f.files) <= links and all((out / n).stat().st_size > 1000 for n in f.files)
    assert "<img" not in outside_viewer
    ids = [a["id"] for _, a in page.attrs if "id" in a]
    assert len(ids) == len(set(ids))  # the figures' ids were made unique


def test_inline_svg_prefixes_ids_and_references():
    svg = (
        '<?xml version="1.0"?>\n<!DOCTYPE svg>\n<svg viewBox="0 0 1 1"><metadata><x/></metadata>'
        '<defs><path id="m1" d="M 0 0"/><clipPath id="p2"/></defs>'
        '<use xlink:href="#m1" clip-path="url(#p2)"/></svg>'
    )
    out = inline_svg(svg, "f-")
    assert out.startswith("<svg") and "metadata" not in out and "DOCTYPE" not in out
    assert 'id="f-m1"' in out and 'href="#f-m1"' in out and "url(#f-p2)" in out
    assert 'id="m1"' not in out and "url(#p2)" not in out


@pytest.mark.slow
def test_nothing_comes_from_the_network(study):
    _, _, index = study
    text = index.read_text()
    assert set(re.findall(r"https?://[^\s\"'&<>);,]+", text)) <= NAMESPACES
    page = parse(text)
    for tag, attrs in page.attrs:
        for name in ("src", "href", "action", "poster", "data"):
            value = attrs.get(name)
            if value is not None:
                assert not re.match(r"^[a-z][a-z0-9+.-]*:", value) or value.startswith("data:"), (
                    tag,
                    name,
                    value,
                )
        assert not (tag == "script" and "src" in attrs)
        assert not (tag == "link" and attrs.get("rel") == "stylesheet")
    frame = next(a for tag, a in page.attrs if tag == "iframe")
    inner = parse(frame["srcdoc"])  # the viewer's page: its scripts are inlined too
    assert all("src" not in a for tag, a in inner.attrs if tag == "script")
    assert "@import" not in text and not re.search(r"url\((?![\"']?(#|data:))", text)


@pytest.mark.slow
def test_the_viewer_shows_the_median_pair_of_the_first_cell(study):
    db, _, index = study
    rows = query(
        db,
        "SELECT trial, planner, status, slippage, seed FROM trials "
        "WHERE gait = 'solo12_trot' AND scenario = 'debris'",
    )
    by_trial = {}
    for trial, planner, status, slip, seed in rows:
        by_trial.setdefault(trial, {})[planner] = (status, slip, seed)
    complete = {
        t: v["nominal"][1] - v["stochastic"][1]
        for t, v in by_trial.items()
        if v["nominal"][0] == v["stochastic"][0] == "ok"
    }
    assert len(complete) >= 3
    ranked = sorted(complete, key=lambda t: (complete[t], t))
    median = ranked[(len(ranked) - 1) // 2]
    data = read_campaign(db)
    content = report_content(db, Path("unused"), figures=False)
    pair = choose_trial_pair(data, (content.baseline, content.compare))
    assert pair.cell == ("solo12_trot", "debris") and pair.trial == median
    assert pair.seed == by_trial[median]["nominal"][2] == by_trial[median]["stochastic"][2]
    assert [r["planner"] for r in pair.rows] == ["nominal", "stochastic"]
    text = index.read_text()
    assert f"trial {median} (seed {pair.seed})" in text
    page = parse(text)
    assert page.body_rows("pair-table") == [
        [r["planner"], r["status"], *(fmt(r[m]) for m in content.metrics)] for r in pair.rows
    ]
    frame = next(a for tag, a in page.attrs if tag == "iframe")
    assert frame["sandbox"] == "allow-scripts"
    inner = frame["srcdoc"]
    assert "new MeshCat.Viewer" in inner and inner.startswith("<!DOCTYPE html>")
    assert f"trial {median} (seed {pair.seed})" in inner  # the viewer's legend title
    other = choose_trial_pair(data, (content.baseline, content.compare), "solo12_trot/flat", 0)
    assert other.cell == ("solo12_trot", "flat") and other.trial == 0


@pytest.mark.slow
def test_report_cli_formats_viewer_options_and_errors(study, tmp_path, capsys):
    db, _, _ = study
    out = tmp_path / "both"
    assert main(["report", str(db), "--out", str(out)]) == 0  # default: both index pages
    printed = capsys.readouterr().out
    assert f"wrote {out / 'index.md'}" in printed and f"wrote {out / 'index.html'}" in printed
    assert (out / "index.md").is_file() and (out / "index.html").is_file()
    md_only = tmp_path / "md"
    assert main(["report", str(db), "--out", str(md_only), "--format", "md"]) == 0
    assert (md_only / "index.md").is_file() and not (md_only / "index.html").exists()
    light = tmp_path / "light"
    argv = ["report", str(db), "--out", str(light), "--format", "html", "--no-viewer"]
    assert main(argv) == 0
    text = (light / "index.html").read_text()
    assert "<iframe" not in text and "MeshCat" not in text and "3-D" not in text
    assert not (light / "index.md").exists()
    chosen = tmp_path / "chosen"
    argv = ["report", str(db), "--out", str(chosen), "--viewer-cell", "solo12_trot/flat"]
    assert main([*argv, "--viewer-trial", "2", "--format", "html"]) == 0
    assert "solo12_trot — flat, trial 2 (seed" in (chosen / "index.html").read_text()
    capsys.readouterr()
    bad = tmp_path / "bad"
    for extra, message in (
        (["--viewer-cell", "trot/ice"], "--viewer-cell must be one of solo12_trot/debris, "),
        (["--viewer-trial", "9"], "(those: 0, 1, 2, 3), got 9"),
        (["--viewer-trial", "1", "--format", "md"], "they need --format html or both"),
        (["--viewer-cell", "solo12_trot/flat", "--no-viewer"], "without --no-viewer"),
    ):
        assert main(["report", str(db), "--out", str(bad), *extra]) == 2
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and message in err, err
    assert not bad.exists()  # the errors come before anything is written


def test_text_is_escaped(tmp_path):
    """Campaign and planner names are free text: they appear escaped, never as markup."""
    db = tmp_path / "names.sqlite"
    name, planners = "<script>alert(1)</script>", ['<b>bold</b> & "co"', "o'brien"]
    spec = {
        "name": name,
        "planners": [{"name": p, "mode": "nominal"} for p in planners],
        "gait_names": ["g"],
        "scenarios": ["flat"],
        "trials": 4,
    }
    rows = [
        TrialRow(name, "g", p, "flat", t, 100 + t, "ok", "h", "v",
                 metrics={"slippage": 1.0 + j + 0.1 * t, "tracking_cost": 2.0})
        for j, p in enumerate(planners)
        for t in range(4)
    ]  # fmt: skip
    with CampaignStore(db) as store:
        store.save_campaign(name, spec, "v")
        store.insert_trials(rows)
    content = report_content(db, tmp_path / "r", figures=False)
    text = render_html(content)
    assert "<script>" not in text and "<b>" not in text and "alert(1)</script>" not in text
    assert html.escape(name) in text and html.escape(planners[0]) in text
    assert "o'brien" in text  # an apostrophe in text needs no escaping
    page = parse(text)
    assert page.tables["summary-table"][0][4:6] == planners  # the parsed text: the names again
    assert "No trial pair of the two arms has both trial files" in text  # no trial files here


@pytest.mark.slow
@pytest.mark.browser
@pytest.mark.integration
def test_report_page_in_chromium(browser, tmp_path):
    """The README screenshot: a real (planned) trot study, loaded offline from file://."""
    from io import BytesIO

    from PIL import Image

    spec = {
        **SPEC,
        "name": "html_browser",
        "planners": ["nominal", "stochastic"],
        "scenarios": ["flat"],
        "trials": 3,
        "simulation": {"push_sigma": 8.0},
    }
    db = tmp_path / "results.sqlite"
    run_campaign(spec, db, executor="serial", progress=False)
    out = tmp_path / "report"
    index = build_report(db, out, format="html")
    content = report_content(db, tmp_path / "c", figures=False)
    context = browser.new_context(viewport={"width": 1280, "height": 1620}, offline=True)
    page = context.new_page()
    errors, requests = [], []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.on("requestfailed", lambda r: errors.append(f"request failed: {r.url}"))
    page.on("request", lambda r: requests.append(r.url))
    try:
        page.goto(index.as_uri())
        frame = page.frame_locator("iframe.viewer")
        viewer = next(f for f in page.frames if f != page.main_frame)
        viewer.wait_for_function(
            "() => window.viewer !== undefined && viewer.animator.actions.length > 0",
            timeout=120_000,
        )
        rows = page.locator("#summary-table tbody tr")
        assert rows.count() == len(content.comparison) == 3
        cells = [rows.nth(i).locator("td").all_inner_texts() for i in range(rows.count())]
        md = (out / "summary.md").read_text()
        assert cells == markdown_rows(md, "| gait | scenario | metric |")
        assert [c[2] for c in cells] == list(content.metrics)
        robots = viewer.evaluate(
            """() => ['nominal', 'stochastic'].map(k =>
                viewer.scene_tree.find(['meshcat', k, 'trial', 'robot']).object.children.length)"""
        )
        assert min(robots) > 0
        frame.locator("canvas").wait_for()
        viewer.evaluate(  # mid-trial, paused: the same picture on every run
            """() => { viewer.animator.pause();
                viewer.animator.seek(viewer.animator.duration / 2); viewer.set_dirty(); }"""
        )
        viewer.evaluate(
            "() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))"
        )
        image = np.asarray(
            Image.open(BytesIO(page.locator("iframe.viewer").screenshot())).convert("RGB")
        ).astype(float)
        page.evaluate("() => window.scrollTo(0, 0)")
        assert image.std(axis=(0, 1)).max() > 20  # the canvas is not blank
        assert len(np.unique((image // 16).reshape(-1, 3), axis=0)) > 50
        folder = os.environ.get("ROBUST_CENTROIDAL_FIGURES")
        if folder:
            Path(folder).mkdir(parents=True, exist_ok=True)
            page.screenshot(path=str(Path(folder) / "report_html.png"))
        assert errors == []
        assert all(u.startswith(("file:", "data:", "blob:", "about:")) for u in requests)
    finally:
        context.close()


@pytest.mark.slow
def test_figures_read_only_the_series_they_draw(study):
    """read_npz(keys=...) returns those arrays (as a full read does) and skips missing keys."""
    from robust_centroidal.file_checks import read_npz

    db, _, _ = study
    rel = query(db, "SELECT series_path FROM trials WHERE series_path IS NOT NULL")[0]
    path = db.parent / rel[0]
    full = read_npz(path, "trial file")
    some = read_npz(path, "trial file", keys=("slip_ncs", "t", "no_such_series"))
    assert list(some) == ["slip_ncs", "t"] and len(full) > 10
    for k, v in some.items():
        np.testing.assert_array_equal(v, full[k])
