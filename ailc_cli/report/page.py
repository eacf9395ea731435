"""The report page: a report document, rendered as ``report.md`` and as the self-contained ``report.html``.

A :class:`ReportDoc` is a title, an optional status line (first line of the
page when the run did not complete), and sections holding text, tables or
figures. ``report.md`` links the figure files relatively; ``report.html``
embeds a PNG rendition of each figure as base64 data, so the one file opens
in any browser, offline, wherever it is copied.

Both pages are Jinja2 templates beside this module (``templates/report.md.j2``,
``templates/report.html.j2``, ``templates/report.css``); the HTML template
escapes every text (autoescape) and renders its inline Markdown with
:func:`inline_html`.
"""

from __future__ import annotations

import base64
import html
import re
from dataclasses import dataclass, field
from functools import cache

import jinja2
from markupsafe import Markup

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
    lines = [
        "| " + " | ".join(head) + " |",
        "|" + "|".join(":---" if k == 0 or not t.numeric else "---:" for k in range(len(head))) + "|",
    ]
    lines += ["| " + " | ".join(_md_cell(c) for c in row) + " |" for row in t.rows]
    if t.notes:
        lines += ["", " ".join(t.notes)]
    return "\n".join(lines)


def render_markdown(doc: ReportDoc) -> str:
    """The report as Markdown; the first line is the status line of an unfinished run."""
    return _environment().get_template("report.md.j2").render(doc=doc).rstrip() + "\n"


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
        out.append(_spans(text[pos : m.start()]))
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


@cache
def _environment() -> jinja2.Environment:
    """The templates beside this module; HTML ones escape every value unless marked safe."""
    env = jinja2.Environment(
        loader=jinja2.PackageLoader("ailc_cli.report", "templates"),
        autoescape=jinja2.select_autoescape(enabled_extensions=("html.j2",), default_for_string=False),
        undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True,
    )
    env.filters.update(
        md_table=table_markdown,
        header_lines=_header_lines,
        inline=lambda text: Markup(inline_html(str(text))),
        b64=lambda data: base64.b64encode(data).decode("ascii"),
    )
    return env


def render_html(doc: ReportDoc) -> str:
    """The report as one HTML file with every figure embedded (base64 PNG)."""
    return _environment().get_template("report.html.j2").render(doc=doc).rstrip() + "\n"
