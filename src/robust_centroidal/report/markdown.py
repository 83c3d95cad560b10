"""Markdown rendering of a :class:`~.content.ReportContent` (``summary.md``, ``index.md``)."""

from __future__ import annotations

import math
from typing import Any

from .content import ReportContent
from .tables import ArmRow, ComparisonRow


def fmt(v: Any) -> str:
    """A number for a table: 4 decimals, or 3 significant digits when very small or large."""
    if isinstance(v, float):
        if not math.isfinite(v):
            return "n/a"
        return f"{v:.3g}" if abs(v) < 1e-3 or abs(v) >= 1e4 else f"{v:.4f}".rstrip("0").rstrip(".")
    return str(v)


def _signed(v: float) -> str:
    return f"{v:+.1f}" if math.isfinite(v) else "n/a"


def _pairs(r: ComparisonRow) -> str:
    notes = []
    if r.n_null:
        notes.append(f"{r.n_null} NULL")
    if r.deterministic:
        notes.append(f"deterministic, n_eff {r.n_eff}")
    return f"{r.n_pairs} ({'; '.join(notes)})" if notes else str(r.n_pairs)


def _interval(r: ComparisonRow) -> str:
    if r.deterministic:
        return "deterministic"
    if not (math.isfinite(r.ci_low) and math.isfinite(r.ci_high)):
        return "n/a"
    return f"[{r.ci_low:+.1f}, {r.ci_high:+.1f}]"


def summary_markdown(content: ReportContent) -> str:
    """The comparison table (one row per cell x metric)."""
    base, comp = content.baseline.name, content.compare.name
    lines = [
        f"| gait | scenario | metric | pairs | {base} | {comp} | improvement % | 95 % CI | p |",
        "|---|---|---|---:|---:|---:|---:|---|---:|",
    ]
    for r in content.comparison:
        p = "—" if r.deterministic else fmt(r.p_value)
        lines.append(
            f"| {r.gait} | {r.scenario} | {r.metric} | {_pairs(r)} | {fmt(r.baseline_mean)} | "
            f"{fmt(r.compare_mean)} | {_signed(r.improvement_pct)} | {_interval(r)} | {p} |"
        )
    return "\n".join(lines) + "\n"


def _mean(row: ArmRow, metric: str) -> str:
    text = fmt(row.means[metric])
    n = row.counts[metric]
    return f"{text} (n={n})" if n < row.ok else text


def arms_markdown(content: ReportContent) -> str:
    """Outcomes and mean metrics of every arm in every cell."""
    metrics = " | ".join(content.metrics)
    lines = [
        f"| gait | scenario | arm | ok | fell | error | {metrics} |",
        "|---|---|---|---:|---:|---:|" + "---:|" * len(content.metrics),
    ]
    for r in content.arm_rows:
        means = " | ".join(_mean(r, m) for m in content.metrics)
        lines.append(
            f"| {r.gait} | {r.scenario} | {r.arm} | {r.ok} | {r.fell} | {r.error} | {means} |"
        )
    return "\n".join(lines) + "\n"


def _figure(content: ReportContent, key: str, level: str = "##") -> list[str]:
    f = content.figure(key)
    if f is None:
        return []
    return [f"{level} {f.title}", "", f.caption, "", f"![{f.title}]({f.files[0]})", ""]


def render_markdown(content: ReportContent) -> str:
    """The report's ``index.md``: tables, figures and what they mean."""
    arms = ", ".join(a.name for a in content.arms)
    lines = [
        "# Campaign report",
        "",
        f"Database: `{content.db}` — campaign `{content.campaign}`, {content.n_trials} trials; "
        f"arms: {arms}.",
        "",
        "## Summary",
        "",
        content.notes["statistics"],
        content.notes["metrics"],
        "",
        summary_markdown(content),
        "## Arms",
        "",
        content.notes["arms"],
        "",
        arms_markdown(content),
    ]
    for key in ("outcomes", "force_ratio", "slip_split"):
        lines += _figure(content, key)
    cells = [f for f in content.figures if f.cell is not None]
    if cells:
        lines += ["## Slippage and tracking (Figs. 5-6)", "", cells[0].caption, ""]
        for f in cells:
            lines += [f"### {f.title}", "", f"![{f.key}]({f.files[0]})", ""]
    return "\n".join(lines).rstrip() + "\n"
