"""The report's blocks and their two renderings: ``report.md`` and one self-contained
``report.html``.

A report is a list of blocks (``h1``/``h2``/``h3``, ``p``, ``list``, ``table``, ``img``)
whose text is trusted markup (``**bold**`` only), :class:`Text` (user text, always
escaped) or :class:`Link`. Both renderings open with a table of contents of the ``h2`` and
``h3`` headings, each heading carrying an anchor (``id``); the HTML embeds each figure as
SVG where an SVG was drawn (else PNG), and every table sits in a box that scrolls
sideways when it is wider than the page, so the page itself never does. A small script
marks the page with what the browser test checks (images loaded, page and table widths).
"""

from __future__ import annotations

import base64
import html
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from cueing_bench.report.escape import html_escape, md_escape

__all__ = ["Block", "Inline", "Link", "Text", "anchors", "render_html", "render_md"]


@dataclass(frozen=True)
class Text:
    """User-provided text inside a report paragraph: always escaped, never markup."""

    value: str


@dataclass(frozen=True)
class Link:
    """A link: its text (escaped) and its URL (a trusted address the suite writes)."""

    text: str
    url: str


#: A paragraph: trusted markup strings (``**bold**`` only), :class:`Text` and :class:`Link`.
Inline = tuple[str | Text | Link, ...]
Block = tuple[str, Any]


def md_inline(parts: Inline) -> str:
    """Markdown of a paragraph."""
    out = []
    for p in parts:
        if isinstance(p, Text):
            out.append(md_escape(p.value))
        elif isinstance(p, Link):
            out.append(f"[{md_escape(p.text)}](<{p.url}>)")
        else:
            out.append(p)
    return "".join(out)


def html_inline(parts: Inline) -> str:
    """HTML of a paragraph: ``**`` in the trusted parts toggles bold across parts (so
    ``"**", Text(name), "**"`` makes a user's name bold); user text is escaped."""
    out: list[str] = []
    bold = False
    for p in parts:
        if isinstance(p, Text):
            out.append(html_escape(p.value))
            continue
        if isinstance(p, Link):
            out.append(f'<a href="{html.escape(p.url, quote=True)}">'
                       f"{html_escape(p.text)}</a>")
            continue
        for i, piece in enumerate(p.split("**")):
            if i:
                out.append("</strong>" if bold else "<strong>")
                bold = not bold
            out.append(html.escape(piece))
    if bold:
        out.append("</strong>")
    return "".join(out)


def anchors(blocks: list[Block]) -> dict[int, str]:
    """A unique anchor (``id``) for every heading block, by block index: the heading
    lower-cased, runs of characters other than letters and digits (any script) as ``-``
    (``sec`` for an empty one), ``-2``,
    ``-3`` ... for repeats."""
    seen: dict[str, int] = {}
    out = {}
    for i, (kind, val) in enumerate(blocks):
        if kind not in ("h1", "h2", "h3"):
            continue
        slug = re.sub(r"[\W_]+", "-", str(val).lower()).strip("-") or "sec"
        n = seen.get(slug, 0) + 1
        seen[slug] = n
        out[i] = slug if n == 1 else f"{slug}-{n}"
    return out


#: A section with more subsections than this lists only itself in the contents.
TOC_MAX_CHILDREN = 12


def _toc(blocks: list[Block], ids: dict[int, str]) -> list[tuple[int, str, str]]:
    """``(level, text, anchor)`` of the ``h2`` headings and of the ``h3`` headings of
    sections with at most :data:`TOC_MAX_CHILDREN` of them (the metric tables are one
    entry, not thirty)."""
    entries = [(int(k[1]), str(v), ids[i]) for i, (k, v) in enumerate(blocks)
               if k in ("h2", "h3")]
    out: list[tuple[int, str, str]] = []
    section: list[tuple[int, str, str]] = []
    for e in [*entries, (2, "", "")]:
        if e[0] == 2:
            if section:
                out.append(section[0])
                if len(section) - 1 <= TOC_MAX_CHILDREN:
                    out += section[1:]
            section = [e]
        else:
            section.append(e)
    return out


def render_md(blocks: list[Block]) -> str:
    """``report.md``: a contents list after the title, an anchor before each heading."""
    ids = anchors(blocks)
    lines: list[str] = []
    for i, (kind, val) in enumerate(blocks):
        if kind in ("h1", "h2", "h3"):
            lines += [f'<a id="{ids[i]}"></a>', "", "#" * int(kind[1]) + " " + md_escape(val),
                      ""]
            if kind == "h1":
                lines += ["**Contents**", ""]
                lines += [f"{'  ' * (lvl - 2)}- [{md_escape(t)}](#{a})"
                          for lvl, t, a in _toc(blocks, ids)] + [""]
        elif kind == "p":
            lines += [md_inline(val), ""]
        elif kind == "list":
            lines += [f"- {md_inline(item)}" for item in val] + [""]
        elif kind in ("table", "leaderboard"):
            head, rows = val
            lines.append("| " + " | ".join(md_escape(h) for h in head) + " |")
            lines.append("|" + "---|" * len(head))
            for r in rows:
                lines.append("| " + " | ".join(md_escape(c) for c in r) + " |")
            lines.append("")
        elif kind == "img":
            name, caption = val
            lines += [f"![{md_escape(caption)}](figures/{name})", ""]
    return "\n".join(lines)


def _td(text: str) -> str:
    # short cells (numbers, intervals such as [0.0961, 0.354]) never wrap
    cls = ' class="nw"' if len(text) <= 24 else ""
    return f"<td{cls}>{html.escape(text)}</td>"


def _image(fig_dir: Path, name: str) -> tuple[str, bytes]:
    """The figure's SVG when one was drawn beside the PNG, else the PNG."""
    svg = fig_dir / (Path(name).stem + ".svg")
    if svg.is_file():
        return "image/svg+xml", svg.read_bytes()
    return "image/png", (fig_dir / name).read_bytes()


_STYLE = (
    "body{font-family:sans-serif;max-width:1240px;margin:1.5em auto;padding:0 1em;"
    "color:#222;line-height:1.35}"
    ".tbl{overflow-x:auto;max-width:100%;margin:0.6em 0}"
    "table{border-collapse:collapse;font-size:0.8em}"
    "td,th{border:1px solid #bbb;padding:2px 5px;text-align:left;vertical-align:top}"
    "th{background:#eee;position:sticky;top:0}td.nw{white-space:nowrap}"
    "img.figure{max-width:100%;height:auto}figure{margin:1em 0}"
    "figcaption{font-size:0.85em;color:#555}"
    "nav.toc{background:#f6f6f6;border:1px solid #ddd;padding:0.4em 1em;font-size:0.9em;"
    "columns:2 18em}nav.toc ul{margin:0.2em 0;padding-left:1.2em}"
    "h2,h3{scroll-margin-top:0.5em}"
)
#: Marks the page with what the browser test reads: images loaded, the page's widths and
#: the widest table's box (a table wider than the page scrolls inside its box).
_SCRIPT = (
    "window.addEventListener('load',function(){var im=document.images,ok=0;"
    "for(var i=0;i<im.length;i++){if(im[i].complete&&im[i].naturalWidth>0)ok++;}"
    "var b=document.body;b.setAttribute('data-images-loaded',ok+'/'+im.length);"
    "var de=document.documentElement;b.setAttribute('data-page-width',de.scrollWidth+'/'"
    "+de.clientWidth);var lb=document.querySelector('.tbl.leaderboard'),out=0;"
    "document.querySelectorAll('.tbl').forEach(function(t){var r=t.getBoundingClientRect();"
    "if(r.right>de.clientWidth+1)out++;});b.setAttribute('data-tables-outside',out);"
    "if(lb){b.setAttribute('data-leaderboard-width',lb.scrollWidth+'/'+lb.clientWidth);}});"
)


def render_html(blocks: list[Block], fig_dir: Path, title: str = "cueing-bench report"
                ) -> str:
    """``report.html``: self-contained, a contents box after the title."""
    ids = anchors(blocks)
    body: list[str] = []
    for i, (kind, val) in enumerate(blocks):
        if kind in ("h1", "h2", "h3"):
            body.append(f'<{kind} id="{ids[i]}">{html.escape(val)}</{kind}>')
            if kind == "h1":
                body.append(_toc_html(_toc(blocks, ids)))
        elif kind == "p":
            body.append(f"<p>{html_inline(val)}</p>")
        elif kind == "list":
            body.append("<ul>" + "".join(f"<li>{html_inline(i)}</li>" for i in val) + "</ul>")
        elif kind in ("table", "leaderboard"):
            head, rows = val
            th = "".join(f"<th>{html.escape(h)}</th>" for h in head)
            trs = "".join("<tr>" + "".join(_td(str(c)) for c in r) + "</tr>" for r in rows)
            cls = "tbl leaderboard" if kind == "leaderboard" else "tbl"
            body.append(f'<div class="{cls}"><table><thead><tr>{th}</tr></thead>'
                        f"<tbody>{trs}</tbody></table></div>")
        elif kind == "img":
            name, caption = val
            mime, data = _image(fig_dir, name)
            body.append(f'<figure><img class="figure" alt="{html.escape(caption)}" '
                        f'src="data:{mime};base64,{base64.b64encode(data).decode()}">'
                        f"<figcaption>{html.escape(caption)}</figcaption></figure>")
    return ("<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\">"
            '<meta name="viewport" content="width=device-width, initial-scale=1">'
            f"<title>{html.escape(title)}</title><style>{_STYLE}</style></head><body>"
            + "\n".join(body) + f"<script>{_SCRIPT}</script></body></html>\n")


def _toc_html(entries: list[tuple[int, str, str]]) -> str:
    out = ['<nav class="toc"><strong>Contents</strong><ul>']
    open_sub = False
    for level, text, anchor in entries:
        if level == 3 and not open_sub:
            out.append("<ul>")
            open_sub = True
        elif level == 2 and open_sub:
            out.append("</ul>")
            open_sub = False
        out.append(f'<li><a href="#{anchor}">{html.escape(text)}</a></li>')
    if open_sub:
        out.append("</ul>")
    out.append("</ul></nav>")
    return "".join(out)
