"""Writing a report folder: ``summary.csv``, ``summary.md``, ``report.json``, the figures, and
the index page(s): ``index.md`` and/or the self-contained ``index.html``."""

from __future__ import annotations

import csv
import dataclasses
import json
from pathlib import Path

from ..errors import ConfigError, require_extra
from .content import ReportContent, report_content
from .data import read_campaign
from .engines import engines_of, rows_in
from .html import render_html
from .markdown import render_markdown, summary_markdown
from .tables import SUMMARY_COLUMNS, Arm, Cell, arms_of, select_arms
from .trial_pair import TrialPair, choose_trial_pair, trial_pair_scene

#: Index pages a report can have: ``md`` (``index.md``), ``html`` (``index.html``), ``both``.
REPORT_FORMATS = ("md", "html", "both")


def write_summary_csv(content: ReportContent, path: str | Path) -> Path:
    """The comparison table as CSV (columns :data:`~.tables.SUMMARY_COLUMNS`, ``engine`` when
    the trials ran in several engines, then one per swept field: its value at the row's sweep
    point)."""
    from .tables import summary_values

    path = Path(path)
    columns = (*SUMMARY_COLUMNS, *(["engine"] if content.has_engines else []), *content.swept)
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=columns)
        w.writeheader()
        for row in content.comparison:
            values = summary_values(row, content.swept)
            values.update(baseline=content.baseline.name, compare=content.compare.name)
            w.writerow({k: values[k] for k in columns})
    return path


def write_html(
    content: ReportContent,
    path: str | Path,
    pair: TrialPair | None = None,
    viewer: bool = True,
) -> Path:
    """Write :func:`~.html.render_html` of ``content`` to ``path``, with the 3-D viewer of
    ``pair`` (``viewer``: a section that says so when ``pair`` is None); returns the path.

    Raises:
        PlanFileError: a trial or plan file of the pair cannot be read.
    """
    page = None
    if viewer and pair is not None:
        from ..viewer import scene_html

        page = scene_html(trial_pair_scene(pair, content.db))
    path = Path(path)
    path.write_text(render_html(content, pair, page, viewer=viewer), encoding="utf-8")
    return path


def _viewer_pair(
    db_path: str | Path,
    campaign: str | None,
    arms: tuple[str | None, str | None],
    cell: str | Cell | None,
    trial: int | None,
) -> TrialPair | None:
    data = read_campaign(db_path, campaign)
    chosen: tuple[Arm, Arm] = select_arms(arms_of(data.spec, data.trials), *arms)
    first = engines_of(data.spec, data.trials)[0]  # the pair of the first engine's trials
    data = dataclasses.replace(data, trials=rows_in(data.trials, first))
    return choose_trial_pair(data, chosen, cell=cell, trial=trial)


def build_report(
    db_path: str | Path,
    out: str | Path,
    *,
    campaign: str | None = None,
    baseline: str | None = None,
    compare: str | None = None,
    format: str = "both",
    viewer: bool = True,
    viewer_cell: str | Cell | None = None,
    viewer_trial: int | None = None,
) -> Path:
    """Write the figures, tables and index page(s) of one campaign; returns ``index.md``'s
    path, or ``index.html``'s with ``format="html"``.

    Args:
        campaign, baseline, compare: as in :func:`~.content.report_content`.
        format: ``md``, ``html`` or ``both`` (:data:`REPORT_FORMATS`): which index pages to
            write; the tables (``summary.csv``, ``summary.md``, ``report.json``) and the
            figures are always written.
        viewer: embed the 3-D viewer of one trial pair in ``index.html``.
        viewer_cell, viewer_trial: the pair's cell (``GAIT/SCENARIO``) and trial index; by
            default the median pair of the first cell (see :mod:`.trial_pair`).

    Raises:
        ConfigError: an unknown format, arm, viewer cell or trial (before anything is written).
        MissingExtraError: ``index.html`` without the ``html`` extra, or its viewer without the
            ``viewer`` extra (before anything is written).
    """
    if format not in REPORT_FORMATS:
        raise ConfigError(f"format must be one of {', '.join(REPORT_FORMATS)}, got {format!r}")
    html = format in ("html", "both")
    if html:
        require_extra("html", f"the HTML report (format {format!r}; 'md' needs no extra)")
    if html and viewer:
        require_extra("viewer", "the 3-D viewer of the HTML report (or leave it out: no viewer)")
    if not (html and viewer) and (viewer_cell is not None or viewer_trial is not None):
        raise ConfigError(
            "--viewer-cell and --viewer-trial choose the trial pair of the HTML report's 3-D "
            "viewer: they need --format html or both, without --no-viewer"
        )
    pair = None
    if html and viewer:  # a bad viewer cell or trial fails before the figures are drawn
        pair = _viewer_pair(db_path, campaign, (baseline, compare), viewer_cell, viewer_trial)
    out = Path(out)
    content = report_content(db_path, out, campaign=campaign, baseline=baseline, compare=compare)
    write_summary_csv(content, out / "summary.csv")
    (out / "summary.md").write_text(summary_markdown(content))
    (out / "report.json").write_text(json.dumps(content.to_dict(), indent=2))
    index = out / "index.html"
    if html:
        write_html(content, index, pair, viewer=viewer)
    if format != "html":
        index = out / "index.md"
        index.write_text(render_markdown(content))
    return index
