"""The sweep report, called as ``ailc report DIR`` will call it: figures and a summary page."""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import pytest

from ailc_cli.errors import AilcUserError
from ailc_cli.report.sweep import report_sweep
from ailc_cli.sweep import SerialExecutor, prepare_sweep, run_sweep
from ailc_cli.sweep.spec import spec_from_options

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "configs" / "paper.yaml"
SHORT = ["simulation.T=0.5", "simulation.t_settle=0.25", "simulation.iterations=2"]
GAMMA = "controller.adaptation.gamma1"
BETA = "controller.adaptation.beta1"


@pytest.fixture(scope="module")
def scratch():
    Path("/tmp/sweeptests").mkdir(parents=True, exist_ok=True)
    d = Path(tempfile.mkdtemp(prefix="report-", dir="/tmp/sweeptests"))
    yield d
    shutil.rmtree(d, ignore_errors=True)


def _sweep(out: Path, grid: list[str], sets: list[str] = ()) -> Path:
    prepared = prepare_sweep(spec_from_options(PAPER, grid, set_=[*SHORT, *sets]), out)
    with SerialExecutor() as ex:
        run_sweep(prepared, ex)
    return out


@pytest.fixture(scope="module")
def two_keys(scratch) -> Path:
    return _sweep(scratch / "two", [f"{GAMMA}=0,1", f"{BETA}=50,500,5000"])


def test_two_key_sweep_gives_lines_per_key_a_heatmap_convergence_and_a_page(two_keys, scratch):
    out = report_sweep(two_keys, scratch / "rep2", "png")
    assert out == scratch / "rep2"
    names = sorted(p.name for p in out.iterdir())
    assert names == sorted(
        [
            "final_vs_controller_adaptation_gamma1.png",
            "final_vs_controller_adaptation_beta1.png",
            "heatmap_controller_adaptation_gamma1__controller_adaptation_beta1.png",
            "convergence.png",
            "report.md",
            "report.html",
        ]
    )
    for p in out.glob("*.png"):
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 10_000
    md = (out / "report.md").read_text()
    assert md.startswith("# Sweep two")  # every point complete: no status line first
    assert md.count("| complete |") == 6 and "## Failures" not in md
    assert "(heatmap_controller_adaptation_gamma1__controller_adaptation_beta1.png)" in md
    html = (out / "report.html").read_text()
    assert html.count("data:image/png;base64,") == 4


def test_default_output_is_inside_the_sweep_and_other_formats_work(two_keys):
    out = report_sweep(two_keys, None, "svg")
    assert out == two_keys / "report"
    assert (out / "convergence.svg").read_text().lstrip().startswith("<?xml")
    assert "data:image/png;base64," in (out / "report.html").read_text()


def test_failures_lead_the_page_and_one_key_has_no_heatmap(scratch):
    sweep = _sweep(scratch / "one", [f"{GAMMA}=0,0.5,1"], [])
    bad = _sweep(scratch / "div", ["simulation.divergence_bound=100,0.01"])
    out = report_sweep(bad, scratch / "rep-div", "png")
    md = (out / "report.md").read_text()
    assert md.startswith("**1 of 2 points did not complete (1 diverged)")
    assert "## Failures" in md and "diverged in iteration 1" in md
    assert not list(out.glob("heatmap_*"))
    out1 = report_sweep(sweep, scratch / "rep-one", "pdf")
    assert (out1 / "final_vs_controller_adaptation_gamma1.pdf").read_bytes()[:5] == b"%PDF-"
    assert not list(out1.glob("heatmap_*"))


def test_bad_format_and_unfinished_sweep_are_user_errors(two_keys, scratch):
    with pytest.raises(AilcUserError, match="png, pdf or svg"):
        report_sweep(two_keys, scratch / "x", "jpeg")
    with pytest.raises(AilcUserError, match="sweep manifest"):
        report_sweep(scratch / "nothing-here", None, "png")
    only_diverged = _sweep(scratch / "all-div", ["simulation.divergence_bound=0.01,0.02"])
    with pytest.raises(AilcUserError, match="no point with a finished iteration"):
        report_sweep(only_diverged, None, "png")


@pytest.mark.parametrize("where", ["under a file", "/proc"])
def test_a_sweep_report_folder_that_cannot_be_made_is_a_user_error(scratch, where):
    """``ailc report DIR -o X`` where X cannot be made: exit 2 with the fix (was a FileNotFoundError traceback)."""
    from typer.testing import CliRunner

    from ailc_cli.cli import app

    sweep = scratch / "one"
    if not (sweep / "sweep.yaml").exists():
        _sweep(sweep, [f"{GAMMA}=0"])
    (scratch / "afile").write_text("x")
    out = scratch / "afile" / "sub" if where == "under a file" else Path("/proc/ailc-report")
    result = CliRunner().invoke(app, ["report", str(sweep), "-o", str(out)])
    assert result.exit_code == 2 and isinstance(result.exception, SystemExit), result.output
    assert "Cannot create the report folder" in result.output and "Traceback" not in result.output
