"""Render a report document as Markdown and as self-contained HTML.

A :class:`ReportDoc` is a title, an optional status line (first line of the
page when the run did not complete), and sections holding text, tables or
figures. ``report.md`` links the figure files relatively; ``report.html``
embeds a PNG rendition of each figure as base64 data, so the one file opens
in any browser, offline, wherever it is copied.
"""

from __future__ import annotations

import base64
import html
import re
from dataclasses import dataclass, field

from .tables import Table


@dataclass
class FigureEntry:
    """A figure of the report: file name (relative to the report), caption, PNG bytes."""

    name: str
    title: str
    file: str
    png: bytes


@dataclass
class Section:
    """A heading followed by paragraphs, then a table and/or figures."""

    heading: str
    paragraphs: list[str] = field(default_factory=list)
    table: Table | None = None
    figures: list[FigureEntry] = field(default_factory=list)


@dataclass
class ReportDoc:
    """A whole report page."""

    title: str
    status_line: str | None
    intro: str
    sections: list[Section]


# ------------------------------------------------------------------ markdown
def _header_lines(head: tuple[str, ...]) -> list[str]:
    """(name, unit, joint) as the lines 'name (unit)' and 'joint'."""
    if len(head) == 3:
        name, unit, joint = head
        return [f"{name} ({unit})" if unit else name, joint]
    return list(head)


def _md_cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def table_markdown(t: Table) -> str:
    """A GitHub-flavoured Markdown table, notes as a paragraph under it."""
    head = ["<br>".join(_md_cell(x) for x in _header_lines(h) if x) for h in t.headers]
    lines = ["| " + " | ".join(head) + " |",
             "|" + "|".join(":---" if k == 0 or not t.numeric else "---:" for k in range(len(head))) + "|"]
    lines += ["| " + " | ".join(_md_cell(c) for c in row) + " |" for row in t.rows]
    if t.notes:
        lines += ["", " ".join(t.notes)]
    return "\n".join(lines)


def render_markdown(doc: ReportDoc) -> str:
    """The report as Markdown; the first line is the status line of an unfinished run."""
    out: list[str] = []
    if doc.status_line:
        out += [f"**{doc.status_line}**", ""]
    out += [f"# {doc.title}", "", doc.intro, ""]
    for s in doc.sections:
        out += [f"## {s.heading}", ""]
        for p in s.paragraphs:
            out += [p, ""]
        if s.table is not None:
            out += [table_markdown(s.table), ""]
        for f in s.figures:
            if f.file.endswith((".png", ".svg")):
                out += [f"### {f.name}", "", f.title, "", f"![{f.name}: {f.title}]({f.file})", ""]
            else:
                out += [f"### {f.name}", "", f"{f.title} [{f.file}]({f.file})", ""]
    return "\n".join(out).rstrip() + "\n"


# ---------------------------------------------------------------------- html
_LINK = re.compile(r"\[([^\]\n]+)\]\(([^)\s]+)\)")
_CODE = re.compile(r"`([^`\n]+)`")
_BOLD = re.compile(r"\*\*([^*\n]+)\*\*")
_SAFE_URL = re.compile(r"^(?![a-zA-Z][a-zA-Z0-9+.-]*:)|^(https?|mailto):", re.ASCII)


def inline_html(text: str) -> str:
    """Escape a paragraph, note or cell and render its inline Markdown: ``[text](url)``, `` `code` ``, ``**bold**``.

    The page text is written once, as Markdown (``report.md`` shows it as
    is); HTML gets the same text with these spans rendered, so a link is an
    ``<a href>`` and never raw ``[...](...)``. Only relative, ``http(s)``
    and ``mailto`` targets become links; any other (``javascript:``...)
    stays text.
    """
    out: list[str] = []
    pos = 0
    for m in _LINK.finditer(text):
        out.append(_spans(text[pos:m.start()]))
        label, url = m.group(1), m.group(2)
        if _SAFE_URL.match(url):
            out.append(f'<a href="{html.escape(url, quote=True)}">{_spans(label)}</a>')
        else:
            out.append(_spans(m.group(0)))
        pos = m.end()
    out.append(_spans(text[pos:]))
    return "".join(out)


def _spans(text: str) -> str:
    """Escaped text with `code` and **bold** rendered (no links)."""
    parts = _CODE.split(text)  # odd indices: code
    out = []
    for k, part in enumerate(parts):
        if k % 2:
            out.append(f"<code>{html.escape(part)}</code>")
        else:
            out.append(_BOLD.sub(lambda m: f"<strong>{m.group(1)}</strong>", html.escape(part)))
    return "".join(out)


CSS = """
body { font-family: -apple-system, "Segoe UI", Helvetica, Arial, sans-serif; max-width: 1100px;
       margin: 2em auto; padding: 0 1em; color: #222; line-height: 1.45; }
h1 { font-size: 1.6em; } h2 { font-size: 1.25em; border-bottom: 1px solid #ddd; padding-bottom: .2em; }
h3 { font-size: 1.05em; }
.status { background: #fff3cd; border: 2px solid #b58100; padding: .6em 1em; font-weight: bold; }
table { border-collapse: collapse; font-size: .85em; margin: .5em 0; display: block; overflow-x: auto; }
th, td { border: 1px solid #ccc; padding: .25em .5em; }
td { font-family: Menlo, Consolas, monospace; text-align: right; white-space: nowrap; }
td:first-child { text-align: left; }
th { background: #f3f3f3; }
.kv td { text-align: left; white-space: normal; }
.notes { font-size: .85em; color: #444; }
figure { margin: 1em 0 2em 0; } figure img { max-width: 100%; border: 1px solid #eee; }
figcaption { font-size: .9em; color: #333; }
"""


def table_html(t: Table, css_class: str = "") -> str:
    """An HTML table (escaped), notes as a paragraph under it."""
    cls = f' class="{css_class}"' if css_class else ""
    head = "".join("<th>" + "<br>".join(html.escape(x) for x in _header_lines(h) if x) + "</th>"
                   for h in t.headers)
    body = "\n".join("<tr>" + "".join(f"<td>{inline_html(c)}</td>" for c in row) + "</tr>" for row in t.rows)
    notes = f'<p class="notes">{inline_html(" ".join(t.notes))}</p>' if t.notes else ""
    return f"<table{cls}><thead><tr>{head}</tr></thead><tbody>\n{body}\n</tbody></table>{notes}"


def render_html(doc: ReportDoc) -> str:
    """The report as one HTML file with every figure embedded (base64 PNG)."""
    esc = html.escape
    parts = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
             f"<title>{esc(doc.title)}</title><style>{CSS}</style></head><body>"]
    if doc.status_line:
        parts.append(f'<p class="status">{inline_html(doc.status_line)}</p>')
    parts += [f"<h1>{esc(doc.title)}</h1>", f"<p>{inline_html(doc.intro)}</p>"]
    for s in doc.sections:
        parts.append(f"<h2>{esc(s.heading)}</h2>")
        parts += [f"<p>{inline_html(p)}</p>" for p in s.paragraphs]
        if s.table is not None:
            parts.append(table_html(s.table, "" if s.table.numeric else "kv"))
        for f in s.figures:
            data = base64.b64encode(f.png).decode("ascii")
            parts.append(f'<figure id="{esc(f.name)}"><h3>{esc(f.name)}</h3>'
                         f'<img alt="{esc(f.name)}: {esc(f.title)}" src="data:image/png;base64,{data}">'
                         f'<figcaption>{inline_html(f.title)} (file: <a href="{esc(f.file, quote=True)}">'
                         f"{esc(f.file)}</a>)</figcaption></figure>")
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"
