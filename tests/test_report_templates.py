"""The report pages from their Jinja2 templates: a document with every kind of content, read back by parsing."""

from __future__ import annotations

import base64
from html.parser import HTMLParser
from importlib import resources

from ailc_cli.report.page import FigureEntry, ReportDoc, Section, render_html, render_markdown
from ailc_cli.report.tables import Table

PNG = b"\x89PNG\r\n\x1a\n" + bytes(range(256))
HOSTILE = "q < 1 & \"quoted\" 'single' <script>alert(1)</script>"


def _doc() -> ReportDoc:
    numeric = Table(
        headers=[("iter",), ("sup|e|", "rad", "joint 1"), ("sup|e|", "rad", "joint 2")],
        rows=[["1", "1.0e-01", "2.0e-01"], ["2", "5.0e-02", HOSTILE]],
        numeric=True,
        notes=["Every metric: [metrics.csv](metrics.csv).", "`code` and **bold**."],
    )
    kv = Table(headers=[("block",), ("settings",)], rows=[["plant", "m1 = 10 | m2 = 2"]], numeric=False, notes=[])
    return ReportDoc(
        title="ailc report: <demo>",
        status_line="This run DIVERGED: in iteration 2.",
        intro=f"Intro with {HOSTILE}.",
        sections=[
            Section("Provenance", paragraphs=["first paragraph", "second [link](other.md)"], table=kv),
            Section("Per-iteration metrics", table=numeric),
            Section(
                "Figures",
                figures=[
                    FigureEntry("convergence", "Error measures.", "convergence.png", PNG),
                    FigureEntry("control", "Torque & more.", "control.pdf", PNG),
                ],
            ),
        ],
    )


class Tree(HTMLParser):
    """Start tags with attributes, and text per enclosing tag."""

    def __init__(self) -> None:
        super().__init__()
        self.tags: list[tuple[str, dict]] = []
        self.stack: list[str] = []
        self.text: list[tuple[str, str]] = []

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))
        if tag not in ("meta", "img", "br"):
            self.stack.append(tag)

    def handle_endtag(self, tag):
        assert self.stack and self.stack[-1] == tag, (self.stack, tag)  # well nested
        self.stack.pop()

    def handle_data(self, data):
        if data.strip():
            self.text.append((self.stack[-1] if self.stack else "", data))


def _parse(page: str) -> Tree:
    t = Tree()
    t.feed(page)
    t.close()
    assert t.stack == []
    return t


def test_html_page_structure_escaping_and_figures():
    page = render_html(_doc())
    tree = _parse(page)
    names = [tag for tag, _ in tree.tags]
    assert "script" not in names  # the hostile text stayed text
    assert names.index("p") < names.index("h1")  # the status line comes first
    assert [d for tag, d in tree.text if tag == "h2"] == ["Provenance", "Per-iteration metrics", "Figures"]
    assert ("title", "ailc report: <demo>") in tree.text and ("h1", "ailc report: <demo>") in tree.text
    assert any(tag == "td" and d == HOSTILE for tag, d in tree.text)  # escaped, read back unchanged
    assert any(tag == "p" and HOSTILE in d for tag, d in tree.text)
    assert names.count("tr") == 1 + 2 + 1 + 1  # header + rows of each table
    assert [a.get("class") for tag, a in tree.tags if tag == "table"] == ["kv", None]
    links = [a["href"] for tag, a in tree.tags if tag == "a"]
    assert links == ["other.md", "metrics.csv", "convergence.png", "control.pdf"]
    assert ("code", "code") in tree.text and ("strong", "bold") in tree.text
    imgs = [a for tag, a in tree.tags if tag == "img"]
    assert len(imgs) == 2 and all(base64.b64decode(a["src"].split(",", 1)[1]) == PNG for a in imgs)
    assert [a["id"] for tag, a in tree.tags if tag == "figure"] == ["convergence", "control"]
    assert "font-family" in page  # the stylesheet is included, not escaped
    assert ("th", "sup|e| (rad)") in tree.text and ("th", "joint 1") in tree.text


def test_markdown_page_from_its_template():
    md = render_markdown(_doc())
    lines = md.splitlines()
    assert lines[0] == "**This run DIVERGED: in iteration 2.**" and lines[2] == "# ailc report: <demo>"
    assert md.endswith("\n") and not md.endswith("\n\n") and "\n\n\n" not in md
    assert "| iter | sup\\|e\\| (rad)<br>joint 1 | sup\\|e\\| (rad)<br>joint 2 |" in lines
    assert "![convergence: Error measures.](convergence.png)" in lines
    assert "Torque & more. [control.pdf](control.pdf)" in lines
    assert "Every metric: [metrics.csv](metrics.csv). `code` and **bold**." in lines
    order = [lines.index(h) for h in ("## Provenance", "## Per-iteration metrics", "## Figures")]
    assert order == sorted(order)


def test_templates_ship_with_the_package():
    folder = resources.files("ailc_cli.report") / "templates"
    assert {p.name for p in folder.iterdir()} >= {"report.md.j2", "report.html.j2", "report.css"}
