"""Writing a report folder: ``summary.csv``, ``summary.md``, ``report.json``, ``index.md``."""

from __future__ import annotations

import csv
import json
from pathlib import Path

from .content import ReportContent, report_content
from .markdown import render_markdown, summary_markdown
from .tables import SUMMARY_COLUMNS


def write_summary_csv(content: ReportContent, path: str | Path) -> Path:
    """The comparison table as CSV (columns :data:`~.tables.SUMMARY_COLUMNS`, then one per swept
    field: its value at the row's sweep point)."""
    from .tables import summary_values

    path = Path(path)
    columns = (*SUMMARY_COLUMNS, *content.swept)
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=columns)
        w.writeheader()
        for row in content.comparison:
            values = summary_values(row, content.swept)
            values.update(baseline=content.baseline.name, compare=content.compare.name)
            w.writerow({k: values[k] for k in columns})
    return path


def build_report(
    db_path: str | Path,
    out: str | Path,
    *,
    campaign: str | None = None,
    baseline: str | None = None,
    compare: str | None = None,
) -> Path:
    """Write the figures, tables and ``index.md`` of one campaign; returns ``index.md``'s path.

    The arguments are those of :func:`~.content.report_content`.
    """
    out = Path(out)
    content = report_content(db_path, out, campaign=campaign, baseline=baseline, compare=compare)
    write_summary_csv(content, out / "summary.csv")
    (out / "summary.md").write_text(summary_markdown(content))
    (out / "report.json").write_text(json.dumps(content.to_dict(), indent=2))
    index = out / "index.md"
    index.write_text(render_markdown(content))
    return index
