"""``ailc report SWEEP_DIR`` with the report options: --table-only writes nothing, --dpi is applied,
--iteration, --label and --compare are refused with one paragraph (exit 2)."""

from __future__ import annotations

import shutil
import struct
from pathlib import Path

import pytest
from conftest import cli_output
from sweep_helpers import ROOT
from typer.testing import CliRunner

from ailc_cli.cli import app
from ailc_cli.sweep import load_manifest

FIXTURE = ROOT / "tests" / "fixtures" / "sweep-main-aa824c1"
runner = CliRunner()


@pytest.fixture
def folder(scratch) -> Path:
    out = scratch / "sweep"
    shutil.copytree(FIXTURE, out)
    return out


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def _png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


def test_table_only_prints_the_points_and_writes_nothing(folder, scratch):
    before = _snapshot(folder)
    result = runner.invoke(app, ["report", str(folder), "--table-only", "-o", str(scratch / "rep")])
    text = cli_output(result)
    assert result.exit_code == 0, text
    for e in load_manifest(folder).points:
        assert e["id"] in text
    assert text.count("complete") == 2
    assert _snapshot(folder) == before and not (scratch / "rep").exists()


def test_dpi_sets_the_resolution_of_the_sweep_figures(folder, scratch):
    from ailc_cli.report.style import WIDTH_IN

    out = scratch / "rep"
    result = runner.invoke(app, ["report", str(folder), "-o", str(out), "--dpi", "300"])
    assert result.exit_code == 0, cli_output(result)
    for name in ("convergence.png", "final_vs_controller_adaptation_gamma1.png"):
        width, _ = _png_size(out / name)
        assert width == round(WIDTH_IN * 300), (name, width)  # 7 in wide at 300 dpi (150 dpi by default)
    bad = runner.invoke(app, ["report", str(folder), "-o", str(scratch / "x"), "--dpi", "10"])
    assert bad.exit_code == 2 and "--dpi 10 is out of range" in cli_output(bad, collapse=True)
    assert not (scratch / "x").exists()


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        (["--iteration", "1"], "--iteration selects the time signals of one run"),
        (["--label", "a"], "--label names runs"),
        (["--compare"], "a sweep is reported on its own"),
        (["OTHER"], "a sweep is reported on its own"),
    ],
)
def test_options_without_meaning_for_a_sweep_folder_are_refused(folder, scratch, extra, needle):
    extra = [str(FIXTURE / "points" / "de85144dfe3349de.h5") if a == "OTHER" else a for a in extra]
    before = _snapshot(folder)
    result = runner.invoke(app, ["report", str(folder), *extra, "-o", str(scratch / "rep")])
    text = cli_output(result, collapse=True)
    assert result.exit_code == 2, text
    assert needle in text and "Fix:" in text and "Traceback" not in text
    assert _snapshot(folder) == before and not (scratch / "rep").exists()
