"""write_report: the files of a report, its summary pages, and unfinished runs."""

from __future__ import annotations

import base64
import csv
import re
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest
from conftest import small_config
from html_helpers import check_page

from ailc_cli import run_experiment
from ailc_cli.report import ReportError, default_out_dir, write_report
from ailc_cli.report.context import RunView
from ailc_cli.report.figures import FIGURES
from ailc_cli.report.page import table_markdown
from ailc_cli.report.style import save_figure
from ailc_cli.report.tables import METRIC_COLUMNS, metrics_table
from ailc_cli.storage.reader import load_results

#: the figures of a paper-controller run: every one but pd_ilc's feedforward (tests/test_baselines.py)
PAPER_FIGURES = {k for k in FIGURES if k != "feedforward"}


@pytest.fixture(scope="module")
def report(small_run, tmp_path_factory):
    """The report of the golden run, made with every simulation entry point disabled."""
    import ailc_cli.experiment
    import ailc_cli.iterations

    def boom(*args, **kwargs):
        raise AssertionError("the report ran the simulation")

    with pytest.MonkeyPatch.context() as mp:
        for mod, name in (
            (ailc_cli.iterations, "iterate"),
            (ailc_cli.iterations, "prepare"),
            (ailc_cli.experiment, "simulate_experiment"),
            (ailc_cli.experiment, "run_experiment"),
        ):
            mp.setattr(mod, name, boom)
        return write_report(small_run, tmp_path_factory.mktemp("rep") / "out")


@pytest.fixture(scope="module")
def diverged_run(tmp_path_factory) -> Path:
    """A real run that diverges in iteration 2: its q0 = [0.25, 0.8] is beyond the bound 0.7."""
    path = tmp_path_factory.mktemp("div") / "diverged.h5"
    cfg = small_config("simulation.T=0.5", "simulation.t_settle=0.25", "simulation.divergence_bound=0.7")
    summary = run_experiment(cfg, path)
    assert summary.status == "diverged" and summary.iterations_completed == 1
    return path


def _with_status(src: Path, dst: Path, **attrs) -> Path:
    shutil.copy(src, dst)
    with h5py.File(dst, "r+") as f:
        f.attrs.update(attrs)
    return dst


def test_report_writes_every_figure_and_page(report):
    assert set(report.figures) == PAPER_FIGURES
    for path in [*report.figures.values(), report.markdown, report.html, report.csv]:
        assert path.parent == report.out_dir and path.stat().st_size > 0
    for path in report.figures.values():
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert report.iteration == 3 and report.status == "complete" and report.status_line is None


def test_markdown_has_provenance_settings_metrics_and_relative_figure_links(report, small_run):
    md = report.markdown.read_text(encoding="utf-8")
    data = load_results(small_run)
    assert md.splitlines()[0] == "# ailc report: paper"
    for needle in (
        data.attrs["config_sha256"],
        str(data.attrs["git_commit"]),
        "2.5e-05 s",
        "0.001 s",
        data.attrs["scheme"],
        "ailc 0.1.0",
        "controller.observer",
        "Ko = [16.0, 9.0]",
        "plant",
        "m1 = 10",
        "## Per-iteration metrics",
    ):
        assert needle in md, needle
    order = [
        md.index(h)
        for h in ("## Provenance", "## Controller and plant settings", "## Per-iteration metrics", "## Figures")
    ]
    assert order == sorted(order)
    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", md)
    assert sorted(links) == sorted(p.name for p in report.figures.values())
    assert all((report.out_dir / link).is_file() for link in links)


def test_html_is_self_contained(report):
    page = report.html.read_text(encoding="utf-8")
    images = re.findall(r'<img [^>]*src="([^"]+)"', page)
    assert len(images) == len(PAPER_FIGURES)
    for src in images:
        assert src.startswith("data:image/png;base64,")
        assert base64.b64decode(src.split(",", 1)[1])[:4] == b"\x89PNG"
    assert "<link" not in page and "<script" not in page
    assert "Provenance" in page and "Per-iteration metrics" in page


def test_metrics_table_holds_the_stored_metrics(small_run):
    view = RunView(load_results(small_run))
    table = metrics_table(view)
    assert [r[0] for r in table.rows] == ["1", "2", "3"]
    col = 1
    for mc in METRIC_COLUMNS:
        values = np.asarray(view.data.metrics[mc.name])
        for i in range(values.shape[1] if values.ndim == 2 else 1):
            cells = [float(r[col]) for r in table.rows]
            expected = values[:, i] if values.ndim == 2 else values
            np.testing.assert_allclose(cells, expected, rtol=5e-3, atol=1e-3 if mc.fmt == ".3f" else 0)
            col += 1
    assert col == len(table.headers)


def test_metrics_csv_has_every_metric_at_full_precision(report, small_run):
    data = load_results(small_run)
    rows = list(csv.DictReader(report.csv.open(encoding="utf-8")))
    assert len(rows) == 3
    for name, values in data.metrics.items():
        if values.ndim == 2:
            for i in range(values.shape[1]):
                assert [float(r[f"{name}[{i + 1}]"]) for r in rows] == values[:, i].tolist()
        else:
            assert [float(r[name]) for r in rows] == values.tolist()


def test_step_sensitive_metrics_are_flagged_in_the_table(small_run_checked):
    data = load_results(small_run_checked)
    table = metrics_table(RunView(data))
    for mc in METRIC_COLUMNS:
        heads = [h for h in table.headers if h[0].startswith(mc.header)]
        assert heads and all(h[0].endswith("†") == data.step_check["flagged"][mc.name] for h in heads)
    assert any("step-sensitive" in n for n in table.notes)
    assert "†" in table_markdown(table)


def test_vector_formats_are_written_and_html_still_embeds_png(small_run, tmp_path):
    r = write_report(small_run, tmp_path / "svg", fmt="SVG", iteration=1)
    assert all(p.suffix == ".svg" and p.read_bytes().startswith(b"<?xml") for p in r.figures.values())
    assert r.html.read_text(encoding="utf-8").count("data:image/png;base64,") == len(PAPER_FIGURES)
    assert r.iteration == 1
    assert "![convergence" in r.markdown.read_text(encoding="utf-8")


def test_pdf_figure_has_no_date_stamp(small_run, tmp_path):
    fig = FIGURES["terms"].make(load_results(small_run))
    a, b = save_figure(fig, tmp_path / "a.pdf", "pdf"), save_figure(fig, tmp_path / "b.pdf", "pdf")
    assert a.read_bytes().startswith(b"%PDF") and a.read_bytes() == b.read_bytes()


def test_default_folder_is_next_to_the_file():
    assert default_out_dir(Path("outputs/paper.h5")) == Path("outputs/paper-report")


def test_bad_options_are_refused_before_writing(small_run, tmp_path):
    out = tmp_path / "never"
    with pytest.raises(ReportError, match="Unknown figure format 'jpg'"):
        write_report(small_run, out, fmt="jpg")
    with pytest.raises(ReportError, match="--iteration 4 is out of range"):
        write_report(small_run, out, iteration=4)
    with pytest.raises(ReportError, match="--dpi 72"):
        write_report(small_run, out, dpi=72)
    assert not out.exists()
    blocker = tmp_path / "afile"
    blocker.write_text("x")
    with pytest.raises(ReportError, match="not a folder"):
        write_report(small_run, blocker)


def test_report_html_links_the_metrics_csv_and_the_figures(report):
    page = check_page(report.html)  # no raw Markdown: [metrics.csv](metrics.csv) was shown as text
    hrefs = dict(page.links)
    assert hrefs.get("metrics.csv") == "metrics.csv"
    assert {p.name for p in report.figures.values()} <= set(hrefs)


def test_diverged_run_is_reported_with_what_it_has(diverged_run, tmp_path):
    r = write_report(diverged_run, tmp_path / "rep")
    first = r.markdown.read_text(encoding="utf-8").splitlines()[0]
    assert "DIVERGED" in first and "iteration 2" in first and "1 finished iteration" in first
    assert r.status == "diverged" and r.iteration == 1 and set(r.figures) == PAPER_FIGURES
    page = r.html.read_text(encoding="utf-8")
    assert page.index('class="status"') < page.index("<h1>")


def test_interrupted_file_says_so_first(small_run, tmp_path):
    path = _with_status(
        small_run, tmp_path / "interrupted.h5", status="interrupted", message="interrupted after 3 finished iterations"
    )
    r = write_report(path, tmp_path / "rep")
    first = r.markdown.read_text(encoding="utf-8").splitlines()[0]
    assert "INTERRUPTED" in first and "3 finished iterations" in first
    assert len(r.figures) == len(PAPER_FIGURES)


def test_running_file_status_line(small_run, tmp_path):
    path = _with_status(small_run, tmp_path / "running.h5", status="running", message="")
    line = RunView(load_results(path)).status_line()
    assert line.startswith("This run is still RUNNING") and "3 finished iterations (of 3 planned)" in line
    assert RunView(load_results(small_run)).status_line() is None


def test_file_without_finished_iterations_gets_a_report_without_figures(tmp_path):
    path = tmp_path / "dead.h5"
    # q0 of iteration 1 is [0.05, 0.3]: a bound of 0.2 stops it at t = 0
    run_experiment(small_config("simulation.divergence_bound=0.2"), path)
    r = write_report(path, tmp_path / "rep")
    md = r.markdown.read_text(encoding="utf-8")
    assert md.startswith("**This run DIVERGED") and "0 finished iterations" in md.splitlines()[0]
    assert r.figures == {} and r.iteration is None
    assert "No figures" in md and "No finished iteration" in md
    with pytest.raises(ReportError, match="no finished iteration"):
        write_report(path, tmp_path / "rep2", iteration=1)


def test_file_killed_in_the_middle_of_an_append_shows_complete_iterations(small_run, tmp_path):
    """A run killed while appending iteration 3: some datasets have 3 rows, the rest 2."""
    path = tmp_path / "killed.h5"
    shutil.copy(small_run, path)
    with h5py.File(path, "r+") as f:
        f.attrs.update(status="running", iterations_completed=2)
        for name in ("ea", "phi", "u"):
            f["signals"][name].resize(2, axis=0)
    view = RunView(load_results(path))
    assert view.J == 2
    assert view.data.signals["q"].shape[0] == 2 and view.data.metrics["norm_W"].shape == (2,)
    r = write_report(path, tmp_path / "rep")
    assert r.iteration == 2 and len(r.figures) == len(PAPER_FIGURES)
    assert "RUNNING" in r.markdown.read_text(encoding="utf-8").splitlines()[0]
