"""Every page of the report renders its Markdown: links are <a href>, no raw ``](``, ``**`` or backticks."""

from __future__ import annotations

import shutil
from html.parser import HTMLParser
from pathlib import Path

import pytest

from ailc_cli.report import write_report
from ailc_cli.report.compare import write_compare
from ailc_cli.report.summary import inline_html
from ailc_cli.sweep.report import report_sweep
from conftest import ROOT

SWEEP = ROOT / "tests" / "fixtures" / "sweep-main-aa824c1"


class Page(HTMLParser):
    """The visible text and the links of an HTML page."""

    def __init__(self) -> None:
        super().__init__()
        self.text: list[str] = []
        self.links: list[tuple[str, str]] = []
        self._skip = 0
        self._href: str | None = None
        self._label: list[str] = []

    def handle_starttag(self, tag, attrs):
        if tag in ("style", "script"):
            self._skip += 1
        if tag == "a":
            self._href, self._label = dict(attrs).get("href"), []

    def handle_endtag(self, tag):
        if tag in ("style", "script"):
            self._skip -= 1
        if tag == "a" and self._href is not None:
            self.links.append((self._href, "".join(self._label)))
            self._href = None

    def handle_data(self, data):
        if not self._skip:
            self.text.append(data)
            if self._href is not None:
                self._label.append(data)


def parse(path: Path) -> Page:
    page = Page()
    page.feed(path.read_text(encoding="utf-8"))
    page.close()
    return page


def check_page(path: Path) -> Page:
    """No Markdown left in the visible text; every relative link names a file of the report."""
    page = parse(path)
    text = "".join(page.text)
    for raw in ("](", "**", "`", "&lt;", "&gt;"):
        assert raw not in text, (path, raw, text[max(0, text.find(raw) - 80): text.find(raw) + 80])
    for href, _ in page.links:
        if "://" not in href and not href.startswith(("#", "mailto:")):
            assert (path.parent / href).is_file(), (path, href)
    return page


@pytest.fixture(scope="module")
def run_report(small_run, tmp_path_factory):
    return write_report(small_run, tmp_path_factory.mktemp("links") / "rep")


def test_run_report_links_the_metrics_csv_and_the_figures(run_report):
    page = check_page(run_report.html)
    hrefs = dict(page.links)
    assert hrefs.get("metrics.csv") == "metrics.csv"
    assert set(run_report.figures[n].name for n in run_report.figures) <= set(hrefs)


def test_comparison_report_pages_render_their_links(small_run, tmp_path):
    other = tmp_path / "other.h5"
    shutil.copy(small_run, other)
    r = write_compare([small_run, other], tmp_path / "cmp", labels=["a", "b"])
    check_page(r.html)


def test_sweep_report_page_renders_its_links(tmp_path):
    folder = tmp_path / "sweep"
    shutil.copytree(SWEEP, folder)
    out = report_sweep(folder, tmp_path / "rep")
    check_page(out / "report.html")


def test_inline_markdown_is_rendered_and_escaped():
    assert inline_html("see [metrics.csv](metrics.csv).") == 'see <a href="metrics.csv">metrics.csv</a>.'
    assert inline_html("**DIVERGED** in `ailc run`") == "<strong>DIVERGED</strong> in <code>ailc run</code>"
    assert inline_html("<script>x</script> & [a](b c)") == "&lt;script&gt;x&lt;/script&gt; &amp; [a](b c)"
    assert "<a" not in inline_html("[click](javascript:alert(1))")
    assert inline_html('[q"x](a"b.csv)') == '<a href="a&quot;b.csv">q&quot;x</a>'
    assert inline_html("[docs](https://example.org/x)") == '<a href="https://example.org/x">docs</a>'
