"""Every page of the report renders its Markdown: links are <a href>, no raw ``](``, ``**`` or backticks.

The single-run page is checked in test_report_build.py, on the report made there once."""

from __future__ import annotations

import shutil

from conftest import ROOT
from html_helpers import check_page

from ailc_cli.report.compare import write_compare
from ailc_cli.report.page import inline_html
from ailc_cli.report.sweep import report_sweep

SWEEP = ROOT / "tests" / "fixtures" / "sweep-main-aa824c1"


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
