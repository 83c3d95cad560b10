"""Reports of a campaign database: tables, figures and an index page, per campaign.

The layers, each with one job:

* :mod:`.data`: read one campaign of a database (read-only) -> :class:`CampaignData`;
* :mod:`.tables`: arms, cells, the paired comparison and the arm table (pure functions);
* :mod:`.figures`: matplotlib figures into the report folder;
* :mod:`.content`: :func:`report_content` ties them together into a :class:`ReportContent`,
  the data every renderer uses;
* :mod:`.markdown`: ``summary.md`` and ``index.md`` from a :class:`ReportContent`;
* :mod:`.trial_pair`: the trial pair shown in 3-D (both arms' trial with the same seed);
* :mod:`.html`: the self-contained ``index.html``: ``index.md`` of the same
  :class:`ReportContent` as HTML, figures inlined as SVG, the trial pair in a 3-D viewer;
* :mod:`.build`: :func:`build_report` writes the folder (``summary.csv``, ``summary.md``,
  ``report.json``, the figures, ``index.md`` and/or ``index.html``).

Example::

    from robust_centroidal.reporting import build_report, report_content
    build_report("results.sqlite", "report/", campaign="paper")  # index.md and index.html
    content = report_content("results.sqlite", "report/", baseline="nominal", compare="stochastic")
    for row in content.comparison:
        print(row.gait, row.scenario, row.metric, row.improvement_pct, row.p_value)
"""

from .build import REPORT_FORMATS, build_report, write_html, write_summary_csv
from .content import Figure, ReportContent, report_content
from .data import CampaignData, campaign_names, read_campaign, read_trials
from .html import render_html
from .markdown import arms_markdown, render_markdown, sensitivity_markdown, summary_markdown
from .tables import (
    METRICS,
    SUMMARY_COLUMNS,
    Arm,
    ArmRow,
    ComparisonRow,
    Pairs,
    SensitivityRow,
    SweepAxes,
    arm_table,
    arms_of,
    cells_of,
    comparison_table,
    paired_values,
    points_of,
    select_arms,
    sensitivity_table,
)
from .trial_pair import TrialPair, choose_trial_pair, trial_pair_scene

__all__ = [
    "METRICS",
    "REPORT_FORMATS",
    "SUMMARY_COLUMNS",
    "Arm",
    "ArmRow",
    "CampaignData",
    "ComparisonRow",
    "Figure",
    "Pairs",
    "ReportContent",
    "SensitivityRow",
    "SweepAxes",
    "TrialPair",
    "arm_table",
    "arms_markdown",
    "arms_of",
    "build_report",
    "campaign_names",
    "cells_of",
    "choose_trial_pair",
    "comparison_table",
    "paired_values",
    "points_of",
    "read_campaign",
    "read_trials",
    "render_html",
    "render_markdown",
    "report_content",
    "select_arms",
    "sensitivity_markdown",
    "sensitivity_table",
    "summary_markdown",
    "trial_pair_scene",
    "write_html",
    "write_summary_csv",
]
