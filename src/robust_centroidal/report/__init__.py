"""Reports of a campaign database: tables, figures and an index page, per campaign.

The layers, each with one job:

* :mod:`.data`: read one campaign of a database (read-only) -> :class:`CampaignData`;
* :mod:`.tables`: arms, cells, the paired comparison and the arm table (pure functions);
* :mod:`.figures`: matplotlib figures into the report folder;
* :mod:`.content`: :func:`report_content` ties them together into a :class:`ReportContent`,
  the data every renderer uses;
* :mod:`.markdown`: ``summary.md`` and ``index.md`` from a :class:`ReportContent`;
* :mod:`.build`: :func:`build_report` writes the folder (``summary.csv``, ``summary.md``,
  ``report.json``, ``index.md`` and the figures).

Example::

    from robust_centroidal.report import build_report, report_content
    build_report("results.sqlite", "report/", campaign="paper")
    content = report_content("results.sqlite", "report/", baseline="nominal", compare="stochastic")
    for row in content.comparison:
        print(row.gait, row.scenario, row.metric, row.improvement_pct, row.p_value)
"""

from .build import build_report, write_summary_csv
from .content import Figure, ReportContent, report_content
from .data import CampaignData, campaign_names, read_campaign, read_trials
from .markdown import arms_markdown, render_markdown, summary_markdown
from .tables import (
    METRICS,
    SUMMARY_COLUMNS,
    Arm,
    ArmRow,
    ComparisonRow,
    Pairs,
    arm_table,
    arms_of,
    cells_of,
    comparison_table,
    paired_values,
    select_arms,
)

__all__ = [
    "METRICS",
    "SUMMARY_COLUMNS",
    "Arm",
    "ArmRow",
    "CampaignData",
    "ComparisonRow",
    "Figure",
    "Pairs",
    "ReportContent",
    "arm_table",
    "arms_markdown",
    "arms_of",
    "build_report",
    "campaign_names",
    "cells_of",
    "comparison_table",
    "paired_values",
    "read_campaign",
    "read_trials",
    "render_markdown",
    "report_content",
    "select_arms",
    "summary_markdown",
    "write_summary_csv",
]
