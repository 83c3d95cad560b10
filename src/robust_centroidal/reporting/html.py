"""HTML rendering of a :class:`~.content.ReportContent`: ONE self-contained ``index.html``.

The page is ``index.md`` (:func:`~.markdown.render_markdown` of the same content) rendered to
HTML by markdown-it (CommonMark and its tables; raw HTML in the text is escaped, never passed
through), so that it holds the same sections, notes and tables, cell for cell, as the Markdown.
On top of it:

* every figure is inlined as SVG (its ids prefixed, so that they stay unique in the page) with
  links to its PNG and SVG files, which stay beside the page;
* headings and tables get ids (``summary``, ``summary-table``, ...) and the sections a menu;
* after the first section (the summary) comes the 3-D viewer of one trial pair
  (:mod:`.trial_pair`): the viewer's own self-contained page in a sandboxed ``<iframe srcdoc>``.

Nothing is loaded from the network: no script, style, font or image comes from elsewhere.
"""

from __future__ import annotations

import html
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from .content import Figure, ReportContent
from .markdown import fmt, render_markdown
from .trial_pair import VIEWER_SPACING, TrialPair

_CSS = """
body { font-family: system-ui, sans-serif; margin: 0; color: #222; background: #fff; }
main { max-width: 1180px; margin: 0 auto; padding: 1em 1.5em 3em; line-height: 1.45; }
h1 { margin-bottom: 0.2em; }
h2 { border-bottom: 1px solid #ccc; padding-bottom: 0.2em; margin-top: 1.8em; }
nav a { margin-right: 1em; }
code { background: #f2f2f2; padding: 0 0.25em; border-radius: 3px; }
table { border-collapse: collapse; margin: 0.8em 0; font-size: 0.92em; }
th, td { padding: 0.25em 0.6em; border-bottom: 1px solid #e3e3e3; text-align: left; }
thead th { border-bottom: 2px solid #999; }
td[style*="right"], th[style*="right"] { font-variant-numeric: tabular-nums; white-space: nowrap; }
svg.figure { display: block; max-width: 100%; height: auto; margin: 0.6em 0 0.2em; }
.files { color: #555; font-size: 0.88em; }
iframe.viewer { width: 100%; height: 600px; border: 1px solid #ccc; border-radius: 4px; }
"""


def _markdown() -> Any:
    from markdown_it import MarkdownIt

    return MarkdownIt("commonmark", {"html": False}).enable("table")


def inline_svg(text: str, prefix: str) -> str:
    """An SVG file's ``<svg>`` element for an HTML page: the XML prolog, doctype and metadata
    dropped, every id (and every reference to one) prefixed so that ids stay unique, and the
    class ``figure``."""
    start = text.find("<svg")
    if start < 0:
        raise ValueError("not an SVG document")
    svg = re.sub(r"<metadata>.*?</metadata>\s*", "", text[start:], flags=re.DOTALL)
    svg = re.sub(r'\bid="([^"]+)"', rf'id="{prefix}\1"', svg)
    svg = re.sub(r'(url\(#|href="#)([^")]+)', rf"\g<1>{prefix}\2", svg).strip()
    return svg.replace("<svg", '<svg class="figure"', 1)


def _slug(text: str) -> str:
    return re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-") or "section"


def _figure_html(content: ReportContent, f: Figure) -> str:
    """The figure's SVG file inlined, then links to its files."""
    links = " · ".join(
        f'<a href="{html.escape(n, quote=True)}">{html.escape(Path(n).suffix[1:].upper())}</a>'
        for n in f.files
    )
    svg_name = next((n for n in f.files if n.endswith(".svg")), None)
    svg = ""
    if svg_name is not None:
        text = (content.out / svg_name).read_text(encoding="utf-8")
        svg = inline_svg(text, f"{_slug(f.key)}-")
    return f'{svg}<span class="files">Files: {links}.</span>'


def _value(v: Any) -> Any:
    return float("nan") if v is None else v


def _pair_table(pair: TrialPair, metrics: Sequence[str]) -> str:
    """The two trials' status and metrics (numbers as in the Markdown tables)."""
    right = ' style="text-align:right"'

    def row(tag: str, cells: Sequence[str]) -> str:
        inner = "".join(
            f"<{tag}{right if i >= 2 else ''}>{html.escape(c)}</{tag}>" for i, c in enumerate(cells)
        )
        return f"<tr>{inner}</tr>"

    body = [
        row("td", [arm.name, str(r["status"]), *(fmt(_value(r.get(m))) for m in metrics)])
        for arm, r in zip(pair.arms, pair.rows, strict=True)
    ]
    return (
        f'<table id="pair-table"><thead>{row("th", ["arm", "status", *metrics])}</thead>'
        f"<tbody>{''.join(body)}</tbody></table>"
    )


def _viewer(content: ReportContent, pair: TrialPair | None, page: str | None) -> str:
    parts = ['<h2 id="viewer">One trial pair in 3-D</h2>']
    if pair is None or page is None:
        parts.append(
            "<p>No trial pair of the two arms has both trial files: nothing to show in 3-D.</p>"
        )
        return "\n".join(parts)
    gait, scenario = pair.cell
    base, comp = (a.name for a in pair.arms)
    point = f", sweep point {pair.point}" if pair.point else ""
    parts += [
        f"<p>{html.escape(gait)} — {html.escape(scenario)}{html.escape(point)}, trial "
        f"{pair.trial} (seed {pair.seed}): the same push and debris for both arms. Shown: "
        f"{html.escape(pair.reason)}. <code>{html.escape(base)}</code> (baseline) at the back, "
        f"<code>{html.escape(comp)}</code> {VIEWER_SPACING:g} m in front of it, nearer the "
        "camera. Measured robots with their contact forces and the ground's friction pyramids, "
        "the planned forces, the push while it acts, debris and slipping feet; drag to orbit, "
        "the animation panel plays, pauses and scrubs.</p>",
        _pair_table(pair, content.metrics),
        f'<iframe class="viewer" title="{html.escape(f"3-D viewer: {base} and {comp}")}" '
        f'sandbox="allow-scripts" srcdoc="{html.escape(page, quote=True)}"></iframe>',
    ]
    return "\n".join(parts)


def _parse(content: ReportContent) -> tuple[Any, list[Any], list[tuple[str, str]]]:
    """The renderer and the parsed ``index.md``, with ids on its headings and tables; and the
    (id, title) of its level-2 headings."""
    md = _markdown()
    figures = {f.files[0]: f for f in content.figures if f.files}

    def image(self: Any, tokens: list, idx: int, options: Any, env: dict) -> str:
        f = figures.get(tokens[idx].attrGet("src"))
        if f is None:  # not a figure of the report: never a reference to another file
            return html.escape(tokens[idx].content)
        return _figure_html(content, f)

    md.add_render_rule("image", image)
    tokens = md.parse(render_markdown(content))
    used = {"viewer", "pair-table"}
    sections: list[tuple[str, str]] = []
    section = "report"

    def unique(slug: str) -> str:
        name, n = slug, 1
        while name in used:
            n += 1
            name = f"{slug}-{n}"
        used.add(name)
        return name

    for i, t in enumerate(tokens):
        if t.type == "heading_open":
            section = unique(_slug(tokens[i + 1].content))
            t.attrSet("id", section)
            if t.tag == "h2":
                sections.append((section, tokens[i + 1].content))
        elif t.type == "table_open":
            t.attrSet("id", unique(f"{section}-table"))
    return md, tokens, sections


def render_html(
    content: ReportContent,
    pair: TrialPair | None = None,
    viewer_page: str | None = None,
    viewer: bool = True,
) -> str:
    """The report's ``index.html``: ``index.md`` of ``content`` with its figures inlined and,
    with ``viewer``, the page ``viewer_page`` of the trial pair ``pair`` after the first section
    (see :func:`~.trial_pair.trial_pair_scene` and :func:`robust_centroidal.viewer.scene_html`).
    """
    md, tokens, sections = _parse(content)
    h2 = [i for i, t in enumerate(tokens) if t.type == "heading_open" and t.tag == "h2"]
    first, second = (h2 + [len(tokens), len(tokens)])[:2]
    if viewer:
        sections.insert(min(1, len(sections)), ("viewer", "One trial pair in 3-D"))
    nav = "".join(f'<a href="#{i}">{html.escape(t)}</a>' for i, t in sections)
    parts = [
        md.renderer.render(tokens[:first], md.options, {}),
        f"<nav>{nav}</nav>",
        md.renderer.render(tokens[first:second], md.options, {}),
        _viewer(content, pair, viewer_page) if viewer else "",
        md.renderer.render(tokens[second:], md.options, {}),
    ]
    head = [
        "<!DOCTYPE html>",
        '<html lang="en">',
        "<head>",
        '<meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        f"<title>Campaign report — {html.escape(content.campaign)}</title>",
        f"<style>{_CSS}</style>",
        "</head>",
        "<body>",
        "<main>",
    ]
    return "\n".join([*head, *(p for p in parts if p), "</main>", "</body>", "</html>"]) + "\n"
