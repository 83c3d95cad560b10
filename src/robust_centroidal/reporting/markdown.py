"""Markdown rendering of a :class:`~.content.ReportContent` (``summary.md``, ``index.md``)."""

from __future__ import annotations

import math
from typing import Any

from ..campaign.sweep import format_value, point_values
from .content import ReportContent
from .tables import ArmRow, ComparisonRow, SensitivityRow, SweepAxes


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


def _interval(r: ComparisonRow | SensitivityRow) -> str:
    """The 95 % interval of a comparison or sensitivity row's improvement."""
    if r.deterministic:
        return "deterministic"
    if math.isnan(r.ci_low) or math.isnan(r.ci_high):
        return "n/a"
    return f"[{r.ci_low:+.1f}, {r.ci_high:+.1f}]"


def _point_cells(content: ReportContent, point: str) -> str:
    """`` value | value |`` of the swept fields at a point (``—`` where its group does not
    sweep the field); ``''`` without a sweep."""
    at = point_values(point)
    return "".join(f" {format_value(at[f]) if f in at else '—'} |" for f in content.swept)


def _point_head(content: ReportContent) -> tuple[str, str]:
    names = "".join(f" {f} |" for f in content.swept)
    return names, "---:|" * len(content.swept)


def _engine_head(content: ReportContent) -> tuple[str, str]:
    """`` engine |`` and its rule for a campaign with several engines, else ``''``."""
    return (" engine |", "---|") if content.has_engines else ("", "")


def _engine_cell(content: ReportContent, engine: str) -> str:
    return f" {engine} |" if content.has_engines else ""


def summary_markdown(content: ReportContent) -> str:
    """The comparison table (one row per cell x sweep point x metric, and engine when there
    are several; a sweep campaign's has a column per swept field)."""
    base, comp = content.baseline.name, content.compare.name
    names, rule = _point_head(content)
    engine, engine_rule = _engine_head(content)
    lines = [
        f"| gait | scenario |{engine}{names} metric | pairs | {base} | {comp} | improvement % "
        "| 95 % CI | p |",
        f"|---|---|{engine_rule}{rule}---|---:|---:|---:|---:|---|---:|",
    ]
    for r in content.comparison:
        p = "—" if r.deterministic else fmt(r.p_value)
        lines.append(
            f"| {r.gait} | {r.scenario} |{_engine_cell(content, r.engine)}"
            f"{_point_cells(content, r.point)} {r.metric} | "
            f"{_pairs(r)} | {fmt(r.baseline_mean)} | {fmt(r.compare_mean)} | "
            f"{_signed(r.improvement_pct)} | {_interval(r)} | {p} |"
        )
    return "\n".join(lines) + "\n"


def _improvement(r: ComparisonRow | None) -> str:
    """``+12.3 [+4.0, +20.1] (p 0.01)`` of a comparison row (``n/a`` without one)."""
    if r is None:
        return "n/a"
    p = "" if r.deterministic else f" (p {fmt(r.p_value)})"
    return f"{_signed(r.improvement_pct)} {_interval(r)}{p}"


def side_by_side_markdown(content: ReportContent) -> str:
    """The comparison per engine, one column each: improvement % [95 % CI] (p)."""
    names, rule = _point_head(content)
    engines = " | ".join(content.engines)
    lines = [
        f"| gait | scenario |{names} metric | {engines} |",
        f"|---|---|{rule}---|" + "---|" * len(content.engines),
    ]
    for r in content.side_by_side:
        cols = " | ".join(_improvement(r.by_engine.get(e)) for e in content.engines)
        lines.append(
            f"| {r.gait} | {r.scenario} |{_point_cells(content, r.point)} {r.metric} | {cols} |"
        )
    return "\n".join(lines) + "\n"


def engine_effect_markdown(content: ReportContent) -> str:
    """Each arm against itself in the first engine, paired by trial."""
    names, rule = _point_head(content)
    lines = [
        f"| arm | gait | scenario |{names} metric | engine | pairs | reference | in engine "
        "| improvement % | 95 % CI | p |",
        f"|---|---|---|{rule}---|---|---:|---:|---:|---:|---|---:|",
    ]
    for e in content.engine_effect:
        r = e.row
        p = "—" if r.deterministic else fmt(r.p_value)
        lines.append(
            f"| {e.arm} | {r.gait} | {r.scenario} |{_point_cells(content, r.point)} "
            f"{r.metric} | {e.engine} vs {e.reference} | {_pairs(r)} | {fmt(r.baseline_mean)} "
            f"| {fmt(r.compare_mean)} | {_signed(r.improvement_pct)} | {_interval(r)} | {p} |"
        )
    return "\n".join(lines) + "\n"


def engines_section(content: ReportContent) -> list[str]:
    """The Markdown lines of the engine sections (none for one engine)."""
    if not content.has_engines:
        return []
    comp, base = content.compare.name, content.baseline.name
    return [
        "## Engines side by side",
        "",
        f"Improvement of `{comp}` over `{base}` [%] with its 95 % CI and p, per engine.",
        "",
        side_by_side_markdown(content),
        "## Engine effect",
        "",
        f"Each arm's trials in another engine against its trials in `{content.engines[0]}` "
        "(reference), paired by trial index: the same push and debris.",
        "",
        engine_effect_markdown(content),
    ]


def _mean(row: ArmRow, metric: str) -> str:
    text = fmt(row.means[metric])
    n = row.counts[metric]
    return f"{text} (n={n})" if n < row.ok else text


def arms_markdown(content: ReportContent) -> str:
    """Outcomes and mean metrics of every arm in every cell."""
    metrics = " | ".join(content.metrics)
    names, rule = _point_head(content)
    engine, engine_rule = _engine_head(content)
    lines = [
        f"| gait | scenario |{engine}{names} arm | ok | fell | error | {metrics} |",
        f"|---|---|{engine_rule}{rule}---|---:|---:|---:|" + "---:|" * len(content.metrics),
    ]
    for r in content.arm_rows:
        means = " | ".join(_mean(r, m) for m in content.metrics)
        lines.append(
            f"| {r.gait} | {r.scenario} |{_engine_cell(content, r.engine)}"
            f"{_point_cells(content, r.point)} {r.arm} | {r.ok} | "
            f"{r.fell} | {r.error} | {means} |"
        )
    return "\n".join(lines) + "\n"


def _falls(row: SensitivityRow, arm: str) -> str:
    if not row.ran.get(arm):
        return "n/a"
    return f"{row.fell[arm]}/{row.ran[arm]} ({100 * row.fall_rate(arm):.0f} %)"


def sensitivity_markdown(content: ReportContent, group: SweepAxes, metric: str) -> str:
    """One sweep group's table: per cell and point, the improvement of the compared arm in
    ``metric`` with its CI and p, and every arm's falls (fell / ran)."""
    rows = [r for r in content.sensitivity if r.group == group.index and r.metric == metric]
    arms = [a.name for a in content.arms]
    fields = " | ".join(group.fields)
    falls = " | ".join(f"falls {a}" for a in arms)
    lines = [
        f"| gait | scenario | {fields} | pairs | improvement % | 95 % CI | p | {falls} |",
        "|---|---|" + "---:|" * len(group.fields) + "---:|---:|---|---:|" + "---:|" * len(arms),
    ]
    for r in rows:
        values = " | ".join(format_value(r.values[f]) for f in group.fields)
        p = "—" if r.deterministic else fmt(r.p_value)
        counts = " | ".join(_falls(r, a) for a in arms)
        lines.append(
            f"| {r.gait} | {r.scenario} | {values} | {r.n_pairs} | {_signed(r.improvement_pct)} "
            f"| {_interval(r)} | {p} | {counts} |"
        )
    return "\n".join(lines) + "\n"


def _group_title(group: SweepAxes) -> str:
    fields = " x ".join(f"`{f}`" for f in group.fields)
    mode = "" if len(group.fields) == 1 else f" ({group.mode})"
    gaits = f", {', '.join(group.gaits)} only" if group.gaits is not None else ""
    return f"Sweep {group.index}: {fields}{mode}, {len(group.points)} points{gaits}"


def sensitivity_section(content: ReportContent) -> list[str]:
    """The Markdown lines of the sensitivity section (none without a sweep)."""
    if not content.sensitivity:
        return []
    metric = content.sensitivity_metric
    comp, base = content.compare.name, content.baseline.name
    lines = [
        "## Sensitivity",
        "",
        f"Improvement of `{comp}` over `{base}` in `{metric}` (the comparison above, at each "
        "point of each sweep group) and every arm's falls (fell / trials run). The other "
        "metrics at every point are in the summary table and `report.json`.",
        "",
    ]
    for group in content.sweep:
        lines += [f"### {_group_title(group)}", ""]
        for f in content.figures:
            if f.key.startswith(f"sensitivity/{group.index}/"):
                lines += [f"**{f.title}.** {f.caption}", "", f"![{f.title}]({f.files[0]})", ""]
        lines += [sensitivity_markdown(content, group, metric)]
    return lines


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
        *([content.notes["sweep"]] if "sweep" in content.notes else []),
        *([content.notes["engines"]] if "engines" in content.notes else []),
        "",
        summary_markdown(content),
        "## Arms",
        "",
        content.notes["arms"],
        "",
        arms_markdown(content),
    ]
    lines += engines_section(content)
    lines += sensitivity_section(content)
    for key in ("outcomes", "force_ratio", "slip_split"):
        lines += _figure(content, key)
    cells = [f for f in content.figures if f.cell is not None]
    if cells:
        lines += ["## Slippage and tracking (Figs. 5-6)", "", cells[0].caption, ""]
        for f in cells:
            lines += [f"### {f.title}", "", f"![{f.key}]({f.files[0]})", ""]
    return "\n".join(lines).rstrip() + "\n"
