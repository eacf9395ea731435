"""Results files that are not what they claim, and config values that are not numbers.

Each must give a :class:`~ailc_cli.errors.AilcUserError` naming the problem
(exit code 2 in the CLI), never a traceback.
"""

from __future__ import annotations

import shutil
import subprocess
import sys

import h5py
import numpy as np
import pytest
from conftest import CONFIGS, ROOT, small_config
from typer.testing import CliRunner

from ailc_cli import load_results
from ailc_cli.cli import app
from ailc_cli.errors import ConfigError, ResultsFileError

runner = CliRunner()


def _copy(src, tmp_path, name="f.h5"):
    dst = tmp_path / name
    shutil.copy(src, dst)
    return dst


def test_complete_file_reads_back(small_run, small_cfg):
    data = load_results(small_run)
    assert data.status == "complete" and data.iterations == small_cfg.simulation.iterations
    assert data.signals["e"].shape == (3, data.time.size, 2)
    np.testing.assert_allclose(data.reference["qd"][:, 0], np.sin(data.time))


@pytest.mark.parametrize(
    "damage, expected",
    [
        (lambda f: f.attrs.__setitem__("schema_version", "abc"), "not a number"),
        (lambda f: f.attrs.__setitem__("schema_version", 99), "newer"),
        (lambda f: f.attrs.__delitem__("schema_version"), "schema_version"),
        (lambda f: f["metrics"]["sup_abs_ephi"].resize(2, axis=0), "/metrics/sup_abs_ephi holds 2 iterations"),
        (lambda f: f["signals"]["e"].resize(1, axis=0), "/signals/e holds 1 iterations"),
        (lambda f: f["parameters"]["W_T"].resize(0, axis=0), "/parameters/W_T holds 0 iterations"),
        (lambda f: f.__delitem__("metrics"), "/metrics"),
        (lambda f: (f.__delitem__("config"), f.create_group("config")), "/config is not a dataset"),
        (lambda f: f.__delitem__("time"), "/time"),
    ],
)
def test_foreign_or_damaged_layout_is_a_user_error(small_run, tmp_path, damage, expected):
    path = _copy(small_run, tmp_path)
    with h5py.File(path, "a") as f:
        damage(f)
    with pytest.raises(ResultsFileError, match=expected):
        load_results(path)
    r = runner.invoke(app, ["report", str(path), "-o", str(tmp_path / "rep")])
    assert r.exit_code == 2 and "Traceback" not in r.output


def test_truncated_and_non_hdf5_files(small_run, tmp_path):
    half = tmp_path / "half.h5"
    half.write_bytes(small_run.read_bytes()[: small_run.stat().st_size // 2])
    text = tmp_path / "text.h5"
    text.write_text("not hdf5\n")
    for path in (half, text, tmp_path / "missing.h5"):
        with pytest.raises(ResultsFileError):
            load_results(path)


def test_a_directory_is_neither_a_results_file_nor_a_sweep(tmp_path):
    with pytest.raises(ResultsFileError, match="sweep"):
        load_results(tmp_path)


@pytest.mark.parametrize(
    "override, field",
    [
        ("simulation.T=.inf", "simulation.T"),
        ("controller.tau=.nan", "controller.tau"),
        ("plant.m1=.inf", "plant.m1"),
        ("initial_conditions.positions=[[.nan, 0.0]]", "initial_conditions.positions[0][0]"),
    ],
)
def test_infinite_and_nan_values_are_refused(override, field):
    with pytest.raises(ConfigError, match=field.replace("[", r"\[").replace("]", r"\]")) as err:
        small_config(override)
    assert "finite" in str(err.value) and "Fix:" in str(err.value)
    r = runner.invoke(app, ["validate", str(CONFIGS / "paper.yaml"), "--set", override])
    assert r.exit_code == 2 and "Traceback" not in r.output


def test_a_directory_as_config_names_the_problem(tmp_path):
    r = runner.invoke(app, ["validate", str(tmp_path)])
    assert r.exit_code == 2
    text = r.output + (r.stderr if r.stderr_bytes is not None else "")
    assert "is a directory" in text and "Traceback" not in text


def test_the_reader_and_the_export_load_neither_the_writer_nor_numba():
    """'ailc report' and 'ailc export' read files: the reader, the storage package and the export import none of
    the writer's iteration loop (engine, kernels, numba); the package root and storage.provenance (which
    'ailc --version' imports) load not even h5py. A fresh process, so that nothing is loaded before."""
    code = """
import importlib, sys
heavy = ("numba", "ailc_cli.storage.writer", "ailc_cli.iterations", "ailc_cli.engine")
importlib.import_module("ailc_cli.storage.provenance")
print(sorted(m for m in ("h5py", *heavy) if m in sys.modules))
for name in ("ailc_cli.storage", "ailc_cli.storage.reader", "ailc_cli.export"):
    importlib.import_module(name)
print(sorted(m for m in heavy if m in sys.modules))
"""
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True, cwd=ROOT
    )
    assert out.stdout.split("\n")[:2] == ["[]", "[]"], out.stdout + out.stderr
