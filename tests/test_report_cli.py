"""``ailc report`` through the CLI: output, --table-only, and clean errors (exit 2, no traceback)."""

from __future__ import annotations

import shutil

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from ailc_cli.cli import app
from ailc_cli.storage.layout import SCHEMA_VERSION
from ailc_cli.storage.reader import load_results

runner = CliRunner()


def invoke(*args: str):
    return runner.invoke(app, ["report", *map(str, args)])


def assert_user_error(result, *needles: str) -> None:
    text = result.output
    assert result.exit_code == 2, text
    assert "Traceback" not in text
    assert result.exception is None or isinstance(result.exception, SystemExit)
    for n in needles:
        assert n in text, f"{n!r} not in {text!r}"


def test_table_only_prints_the_metrics_and_writes_nothing(small_run, tmp_path):
    copy = tmp_path / "run.h5"
    shutil.copy(small_run, copy)
    result = invoke(copy, "--table-only")
    assert result.exit_code == 0, result.output
    data = load_results(copy)
    lines = result.output.splitlines()
    for j in range(3):
        row = next(ln for ln in lines if ln.split() and ln.split()[0] == str(j + 1))
        cells = [float(c) for c in row.split()[1:]]
        # first columns: sup|e| over t >= t_settle, joint 1 and joint 2
        np.testing.assert_allclose(cells[:2], data.metrics["sup_abs_e_settled"][j], rtol=5e-3)
    assert "sup|e| t≥t_s" in result.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.h5"]


def test_report_writes_next_to_the_file_and_prints_table(small_run, tmp_path):
    copy = tmp_path / "paper-short.h5"
    shutil.copy(small_run, copy)
    result = invoke(copy, "--iteration", "2")
    assert result.exit_code == 0, result.output
    out = tmp_path / "paper-short-report"
    assert (out / "report.md").is_file() and (out / "report.html").is_file() and (out / "convergence.png").is_file()
    assert "iteration 2" in result.output and "report.md" in result.output
    assert "figures show iteration 2" in (out / "report.md").read_text(encoding="utf-8")


def test_unfinished_run_warns(small_run, tmp_path):
    copy = tmp_path / "int.h5"
    shutil.copy(small_run, copy)
    with h5py.File(copy, "r+") as f:
        f.attrs["status"] = "interrupted"
    result = invoke(copy, "--table-only")
    assert result.exit_code == 0
    assert "INTERRUPTED" in result.output


def test_missing_file(tmp_path):
    assert_user_error(invoke(tmp_path / "nope.h5"), "no such file")


def test_not_hdf5(tmp_path):
    bad = tmp_path / "bad.h5"
    bad.write_bytes(b"this is not HDF5 at all\n" * 10)
    assert_user_error(invoke(bad), "not an HDF5 file")


def test_hdf5_without_the_layout(tmp_path):
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f.create_dataset("x", data=np.arange(3))
    assert_user_error(invoke(other), "schema_version")


def test_hdf5_with_version_but_missing_groups(tmp_path):
    other = tmp_path / "partial.h5"
    with h5py.File(other, "w") as f:
        f.attrs["schema_version"] = 1
        f.create_dataset("time", data=np.arange(3.0))
    assert_user_error(invoke(other), "lacks", "/signals")


def test_newer_schema_version(small_run, tmp_path):
    newer = tmp_path / "newer.h5"
    shutil.copy(small_run, newer)
    with h5py.File(newer, "r+") as f:
        f.attrs["schema_version"] = SCHEMA_VERSION + 1
    assert_user_error(invoke(newer), "newer", "schema_version")


@pytest.mark.parametrize(
    "args, needles",
    [
        (["--iteration", "9"], ["out of range", "1 to 3"]),
        (["--iteration", "0"], ["out of range"]),
        (["--format", "jpg"], ["Unknown figure format 'jpg'", "png, pdf or svg"]),
        (["--dpi", "20"], ["--dpi 20"]),
        (["--label", "a", "--label", "b"], ["--label"]),
    ],
)
def test_bad_options(small_run, tmp_path, args, needles):
    assert_user_error(invoke(small_run, "-o", tmp_path / "r", *args), *needles)
    assert not (tmp_path / "r").exists()


def test_several_files_need_compare(small_run):
    assert_user_error(invoke(small_run, small_run), "--compare")


def test_directory_that_is_not_a_sweep(tmp_path):
    assert_user_error(invoke(tmp_path), "directory")


def _unmakeable(tmp_path, where: str):
    if where == "under a file":
        (tmp_path / "afile").write_text("x")
        return tmp_path / "afile" / "sub"
    return "/proc/ailc-report"  # a file system that takes no folder


@pytest.mark.parametrize("where", ["under a file", "/proc"])
@pytest.mark.parametrize("compare", [False, True])
def test_a_report_folder_that_cannot_be_made_is_a_user_error(small_run, tmp_path, where, compare):
    """``-o`` under a file or on /proc: exit 2 and one paragraph (was a FileNotFoundError/NotADirectoryError)."""
    files = [small_run, small_run] if compare else [small_run]
    extra = ["--compare", "--label", "a", "--label", "b"] if compare else []
    result = invoke(*files, *extra, "-o", _unmakeable(tmp_path, where))
    assert_user_error(result, "Cannot create the report folder", "Fix:")
    assert "\n\n" not in result.output.strip()
