"""Damaged results files that declare huge shapes are refused before any read (issue 20, ``storage/bounds.py``).

HDF5 lets a dataset declare any shape at no cost on disk. Before the checks,
a file whose ``/signals/q`` declared 2x10^9 samples ended ``ailc report`` and
``ailc export`` in numpy's ``_ArrayMemoryError`` traceback, exit 1. Here
hypothesis re-declares one dataset of a real results file (the session's
short paper run) with a hostile shape; every reader entry point must then
either read the file as before (a shape the attributes allow) or refuse it
naming that dataset, exit 2 and no traceback. The worst case runs as
``ailc report`` and ``ailc export`` in processes of their own, measured with
``os.wait4`` (as in ``test_bounded_yaml.py``).

Reference tables (``config/tables.py``) get the same treatment: an NPY file
is refused from its header when it declares more numbers than the limit, or
more than it holds; a CSV file past the byte limit is refused unparsed.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest
from conftest import cli_output
from hypothesis import HealthCheck, given, settings, strategies as st
from test_bounded_yaml import _measured
from typer.testing import CliRunner

from ailc_cli.cli import app
from ailc_cli.errors import ConfigError, ResultsFileError
from ailc_cli.storage import bounds
from ailc_cli.storage.reader import load_results

runner = CliRunner()
SETTINGS = settings(
    max_examples=30,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
HUGE = 2_000_000_000


def redeclare(path: Path, name: str, shape: tuple[int, ...]) -> None:
    """Replace dataset ``name`` by an empty chunked one of ``shape`` (nothing written: no cost on disk)."""
    with h5py.File(path, "r+") as f:
        old = f[name]
        dtype = old.dtype
        del f[name]
        chunks = tuple(max(1, min(s, 64)) for s in shape) if shape else None
        fill = np.nan if dtype.kind == "f" else 0
        maxshape = (None,) * len(shape)
        f.create_dataset(name, shape=shape, maxshape=maxshape, dtype=dtype, chunks=chunks, fillvalue=fill)


@pytest.fixture
def damaged(tmp_path: Path, small_run: Path):
    def make(name: str, shape: tuple[int, ...]) -> Path:
        path = tmp_path / "damaged.h5"
        shutil.copyfile(small_run, path)
        redeclare(path, name, shape)
        return path

    return make


def test_the_issue_s_file_is_refused_naming_the_dataset(damaged) -> None:
    path = damaged("signals/q", (3, HUGE, 2))
    with pytest.raises(ResultsFileError, match=r"/signals/q declares the shape \(3, 2000000000, 2\)"):
        load_results(path)
    for args in (["report", str(path)], ["export", str(path), "--format", "csv"]):
        result = runner.invoke(app, args)
        out = cli_output(result)
        assert result.exit_code == 2, out
        assert "Traceback" not in out and "/signals/q" in out and "damaged" in out


@SETTINGS
@given(
    name=st.sampled_from(["time", "signals/q", "signals/u", "metrics/sup_abs_e_settled", "parameters/W_T"]),
    axis=st.integers(0, 2),
    size=st.sampled_from([0, 1, 2, 7, 1001, 10**5, HUGE, 2**40]),
)
def test_any_declared_shape_reads_or_is_refused_naming_it(damaged, small_run: Path, name, axis, size) -> None:
    with h5py.File(small_run, "r") as f:
        shape = list(f[name].shape)
    axis = min(axis, len(shape) - 1)
    shape[axis] = size
    path = damaged(name, tuple(shape))
    try:
        data = load_results(path)
    except ResultsFileError as exc:
        assert f"/{name}" in str(exc) or "iterations_completed" in str(exc), str(exc)
        return
    # read: so the shape is one the attributes allow, and what was read is small
    read = sum(a.nbytes for group in (data.signals, data.metrics, data.parameters) for a in group.values())
    assert read < 50 * 2**20
    assert abs(data.time.shape[0] - (round(data.attrs["T"] / data.attrs["record_dt"]) + 1)) <= 1


def test_rows_past_the_finished_iterations_are_not_damage(tmp_path: Path, small_run: Path) -> None:
    path = tmp_path / "killed.h5"
    shutil.copyfile(small_run, path)
    with h5py.File(path, "r+") as f:  # a run killed inside an append: one row more than iterations_completed
        f.attrs["iterations_completed"] = 2
    data = load_results(path)
    assert data.iterations == 2 and data.signals["q"].shape[0] == 2


def test_more_than_the_available_memory_is_refused_with_the_estimate(monkeypatch, small_run: Path) -> None:
    with h5py.File(small_run, "r") as f:
        needed = bounds.bytes_to_read(f, 3)
    expected = sum(a.nbytes for a in _arrays(load_results(small_run)))
    assert needed == pytest.approx(expected, rel=0.05)  # the estimate is what the read takes
    monkeypatch.setattr(bounds, "available_memory", lambda: needed // 2)
    with pytest.raises(ResultsFileError, match="needs about .* of memory"):
        load_results(small_run)


def _arrays(data):
    yield data.time
    for group in (data.reference, data.schedule, data.signals, data.metrics, data.parameters):
        yield from group.values()


@pytest.mark.slow
def test_report_and_export_of_the_worst_file_end_within_bounds(damaged, tmp_path: Path) -> None:
    path = damaged("signals/q", (3, HUGE, 2))
    for command, extra in (("report", ["-o", str(tmp_path / "r")]), ("export", ["--format", "mat"])):
        # the same command on a missing file: its start-up on this machine now (about 1 s idle)
        _, _, startup, _ = _measured([command, str(tmp_path / "missing.h5"), *extra], tmp_path)
        code, out, seconds, megabytes = _measured([command, str(path), *extra], tmp_path)
        assert code == 2 and "Traceback" not in out and "/signals/q" in out, out[-2000:]
        assert megabytes < 400, (command, megabytes)
        assert seconds < max(5.0, startup + 2.5), (command, seconds, startup)


# --- reference tables (config/tables.py): limits on bytes and numbers, checked before the samples are read ---


def _table_config(tmp_path: Path, table: Path) -> Path:
    cfg = tmp_path / "table.yaml"
    cfg.write_text(f"name: t\nreference: {{kind: table, path: {table.name}}}\nsimulation: {{T: 1.0, t_settle: 0.5}}\n")
    return cfg


def _npy_declaring(path: Path, shape: tuple[int, ...], data_bytes: int) -> Path:
    """An NPY file whose header declares ``shape`` of float64 and that holds ``data_bytes`` of data."""
    with path.open("wb") as f:
        np.lib.format.write_array_header_1_0(f, {"descr": "<f8", "fortran_order": False, "shape": shape})
        f.write(b"\0" * data_bytes)
    return path


@SETTINGS
@given(rows=st.sampled_from([10**6, 10**9, 2**40]), cols=st.integers(2, 8), held=st.sampled_from([0, 64, 4096]))
def test_an_npy_table_declaring_more_than_it_holds_is_refused_from_its_header(tmp_path_factory, rows, cols, held):
    from ailc_cli.config.tables import MAX_TABLE_NUMBERS, read_table

    path = _npy_declaring(tmp_path_factory.mktemp("npy") / "q.npy", (rows, cols), held)
    with pytest.raises(ConfigError, match="declares") as err:
        read_table(path)
    assert ("truncated" in str(err.value)) == (rows * cols <= MAX_TABLE_NUMBERS)


def test_a_csv_table_past_the_byte_limit_is_refused_before_it_is_read(tmp_path: Path, monkeypatch) -> None:
    from ailc_cli.config import tables

    path = tmp_path / "q.csv"
    with path.open("wb") as f:  # sparse: 65 MiB on the file system's word, nothing on disk
        f.truncate(tables.MAX_CSV_BYTES + 1)
    monkeypatch.setattr(np, "loadtxt", lambda *a, **k: pytest.fail("a refused table was parsed"))
    with pytest.raises(ConfigError, match="MiB"):
        tables.read_table(path)


def test_a_long_1_khz_table_passes(tmp_path: Path) -> None:
    from ailc_cli.config.tables import read_table

    t = np.arange(0.0, 60.0, 1e-3)  # a minute at 1 kHz, two joints
    q = np.column_stack([t, 0.1 * np.sin(t), 0.2 * np.cos(t)])
    np.save(tmp_path / "long.npy", q)
    np.savetxt(tmp_path / "long.csv", q, delimiter=",", header="t,q1,q2", comments="")
    for name in ("long.npy", "long.csv"):
        np.testing.assert_allclose(read_table(tmp_path / name, 2), q, rtol=1e-15)


@pytest.mark.slow
def test_validate_of_a_config_naming_a_hostile_table_ends_within_bounds(tmp_path: Path) -> None:
    from ailc_cli.config.tables import MAX_CSV_BYTES

    csv = tmp_path / "huge.csv"
    with csv.open("wb") as f:
        f.truncate(MAX_CSV_BYTES * 4)
    npy = _npy_declaring(tmp_path / "bomb.npy", (2**40, 3), 64)
    for table in (csv, npy):
        cfg = _table_config(tmp_path, table)
        _, _, startup, _ = _measured(["validate", str(tmp_path / "missing.yaml")], tmp_path)
        code, out, seconds, megabytes = _measured(["validate", str(cfg)], tmp_path)
        assert code == 2 and "Traceback" not in out and "reference.path" in out, out[-2000:]
        assert megabytes < 400 and seconds < max(5.0, startup + 2.5), (table.name, megabytes, seconds, startup)


# --- URDF files (plants/urdf_reader.py): parsed with entities off, within a size and a link count ---

ENTITY_BOMB = (
    """<?xml version="1.0"?>
<!DOCTYPE robot [
  <!ENTITY a "aaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaa">
"""
    + "".join(f'  <!ENTITY {chr(98 + i)} "{("&" + chr(97 + i) + ";") * 10}">\n' for i in range(9))
    + """]>
<robot name="bomb"><link name="&j;"/></robot>
"""
)


@pytest.mark.slow
def test_validate_of_a_config_naming_a_hostile_urdf_ends_within_bounds(tmp_path: Path) -> None:
    from ailc_cli.plants.urdf_reader import MAX_LINKS

    (tmp_path / "bomb.urdf").write_text(ENTITY_BOMB)  # 10^9 characters if the entities were expanded
    links = "".join(f'<link name="l{i}"/>' for i in range(MAX_LINKS * 20))
    joints = "".join(
        f'<joint name="j{i}" type="revolute"><parent link="l{i - 1}"/><child link="l{i}"/><axis xyz="0 0 1"/></joint>'
        for i in range(1, MAX_LINKS * 20)
    )
    (tmp_path / "many.urdf").write_text(f'<robot name="many">{links}{joints}</robot>')
    _, _, startup, _ = _measured(["validate", str(tmp_path / "missing.yaml")], tmp_path)
    for name in ("bomb.urdf", "many.urdf"):
        cfg = tmp_path / f"{name}.yaml"
        cfg.write_text(f"name: u\nplant: {{kind: urdf, path: {name}}}\nsimulation: {{T: 0.2, t_settle: 0.1}}\n")
        code, out, seconds, megabytes = _measured(["validate", str(cfg)], tmp_path)
        assert code == 2 and "Traceback" not in out and "plant" in out, out[-2000:]
        assert megabytes < 400 and seconds < max(5.0, startup + 2.5), (name, megabytes, seconds, startup)
