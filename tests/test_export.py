"""ailc export: every exported array against the HDF5 source (read here with h5py), sweeps, bad input."""

from __future__ import annotations

import csv
import json
import os
import re
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest
import scipy.io
from conftest import ROOT, cli_output, small_config
from typer.testing import CliRunner

from ailc_cli import load_config, run_experiment
from ailc_cli.cli import app
from ailc_cli.controllers import CONTROLLERS
from ailc_cli.errors import AilcUserError, OutputExistsError, OutputPathError, ResultsFileError
from ailc_cli.export import export_results, matlab_name
from ailc_cli.metrics import COMMON_METRICS, METRIC_UNITS

runner = CliRunner()


def _source(path: Path) -> dict:
    """The file as h5py gives it, per finished iteration; independent of load_results."""
    with h5py.File(path, "r") as f:
        J = int(f.attrs["iterations_completed"])
        out = {
            "J": J,
            "status": f.attrs["status"],
            "time": f["time"][...],
            "signals": {k: d[:J] for k, d in f["signals"].items()},
            "units": {k: d.attrs.get("units", "") for k, d in f["signals"].items()},
            "metrics": {k: d[:J] for k, d in f["metrics"].items()},
            "parameters": {k: d[:J] for k, d in f["parameters"].items() if k.endswith("_T")},
            "reference": {k: d[...] for k, d in f["reference"].items()},
            "config": f["config"].asstr()[()],
            "sha": f.attrs["config_sha256"],
            "diverged": ({k: d[...] for k, d in f["diverged/signals"].items()} if "diverged" in f else None),
        }
    assert out["signals"] and out["metrics"]
    return out


@pytest.fixture(scope="module")
def diverged_run(tmp_path_factory) -> Path:
    """A real run whose iteration 2 diverges (q0 = [0.25, 0.8] beyond the bound 0.7): 1 finished + /diverged."""
    path = tmp_path_factory.mktemp("div") / "diverged.h5"
    summary = run_experiment(
        small_config("simulation.T=0.5", "simulation.t_settle=0.25", "simulation.divergence_bound=0.7"), path
    )
    assert summary.status == "diverged" and summary.iterations_completed == 1
    return path


def _mat_field(struct, name):
    return struct[0, 0][name]


def test_mat_round_trip_every_array(small_run, tmp_path):
    src = _source(small_run)
    r = export_results(small_run, "mat", out=tmp_path / "run.mat")
    assert r.paths == [tmp_path / "run.mat"] and r.iterations == [1, 2, 3] and r.status == "complete"
    m = scipy.io.loadmat(tmp_path / "run.mat")
    assert m["config"][0] == src["config"] and m["status"][0] == "complete"
    assert _mat_field(m["provenance"], "config_sha256")[0] == src["sha"]
    for j in range(src["J"]):
        it = m[f"iter_{j + 1}"]
        assert int(_mat_field(it, "iteration")[0, 0]) == j + 1
        np.testing.assert_array_equal(_mat_field(it, "time")[:, 0], src["time"])
        for group in ("signals", "metrics", "parameters"):
            struct = _mat_field(it, group)
            assert set(struct.dtype.names) == set(src[group]), group
            for name, arr in src[group].items():
                got = struct[0, 0][name]
                want = arr[j]
                if want.ndim >= 2:
                    assert got.shape == want.shape, (group, name)
                np.testing.assert_array_equal(got.reshape(want.shape), want, err_msg=f"{group}/{name}")
    units = _mat_field(m["units"], "signals")
    for name, unit in src["units"].items():
        assert units[0, 0][name][0] == unit
    assert _mat_field(_mat_field(m["units"], "metrics"), "sup_abs_e")[0] == "rad"
    for name, arr in src["reference"].items():
        np.testing.assert_array_equal(_mat_field(m["reference"], name), arr)


def test_npz_round_trip_every_array_and_one_iteration(small_run, tmp_path):
    src = _source(small_run)
    export_results(small_run, "npz", iteration=2, out=tmp_path / "two")  # suffix added
    with np.load(tmp_path / "two.npz") as z:  # no pickles
        assert not any(k.startswith("iter_1/") or k.startswith("iter_3/") for k in z)
        for group in ("signals", "metrics", "parameters"):
            for name, arr in src[group].items():
                got = z[f"iter_2/{group}/{name}"]
                assert got.shape == arr[1].shape
                np.testing.assert_array_equal(got, arr[1])
        assert str(z["config"]) == src["config"] and str(z["attrs/config_sha256"]) == src["sha"]
        assert str(z["units/signals/u"]) == "N m" and list(z["iterations"]) == [2]


def test_csv_round_trip_every_signal_and_metric(small_run, tmp_path):
    src = _source(small_run)
    r = export_results(small_run, "csv", out=tmp_path / "csv")
    names = sorted(p.name for p in r.paths)
    assert names == ["iter_1.csv", "iter_2.csv", "iter_3.csv", "meta.json", "metrics.csv", "reference.csv"]
    path = tmp_path / "csv" / "reference.csv"
    header = next(csv.reader(path.open()))
    table = np.loadtxt(path, delimiter=",", skiprows=1)
    np.testing.assert_array_equal(table[:, 0], src["time"])
    units = {"qd": "rad", "qd_dot": "rad/s", "qd_ddot": "rad/s^2"}  # in this order, as docs/toolbox.md says
    assert header == ["t [s]", *(f"{k}_{i} [{u}]" for k, u in units.items() for i in (1, 2))]
    for name, arr in src["reference"].items():
        idx = [header.index(f"{name}_{i + 1} [{units[name]}]") for i in range(arr.shape[1])]
        np.testing.assert_array_equal(table[:, idx], arr, err_msg=name)
    for j in range(src["J"]):
        path = tmp_path / "csv" / f"iter_{j + 1}.csv"
        header = next(csv.reader(path.open()))
        table = np.loadtxt(path, delimiter=",", skiprows=1)
        assert header[0] == "t [s]"
        np.testing.assert_array_equal(table[:, 0], src["time"])
        for name, arr in src["signals"].items():
            rows = arr[j].reshape(arr.shape[1], -1)
            cols = (
                [f"{name} [{src['units'][name]}]"]
                if arr.ndim == 2
                else [f"{name}_{i + 1} [{src['units'][name]}]" for i in range(rows.shape[1])]
            )
            idx = [header.index(c) for c in cols]
            np.testing.assert_array_equal(table[:, idx], rows, err_msg=name)
        assert len(header) == 1 + sum(a[0].reshape(a.shape[1], -1).shape[1] for a in src["signals"].values())
    path = tmp_path / "csv" / "metrics.csv"
    header = next(csv.reader(path.open()))
    table = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    np.testing.assert_array_equal(table[:, 0], [1, 2, 3])
    for name, arr in src["metrics"].items():
        flat = arr.reshape(arr.shape[0], -1)
        idx = [
            k
            for k, h in enumerate(header)
            if h.split(" [")[0] in ([name] if arr.ndim == 1 else [f"{name}_{i + 1}" for i in range(flat.shape[1])])
        ]
        assert len(idx) == flat.shape[1], name
        np.testing.assert_array_equal(table[:, idx], flat, err_msg=name)
    assert "wall_time [s]" in header and "sup_abs_u_1 [N m]" in header
    meta = json.loads((tmp_path / "csv" / "meta.json").read_text())
    assert meta["status"] == "complete" and meta["config"] == src["config"]
    assert meta["units"]["signals"]["q_dot"] == "rad/s"


def test_diverged_file_exports_what_it_holds_and_says_so(diverged_run, tmp_path):
    src = _source(diverged_run)
    assert src["diverged"] is not None and src["J"] == 1
    result = runner.invoke(app, ["export", str(diverged_run), "--format", "mat", "-o", str(tmp_path / "d.mat")])
    assert result.exit_code == 0, cli_output(result)
    assert "status: diverged" in cli_output(result, collapse=True)
    m = scipy.io.loadmat(tmp_path / "d.mat")
    assert m["status"][0] == "diverged" and "iter_1" in m and "iter_2" not in m
    div = m["diverged"]
    assert int(_mat_field(div, "iteration")[0, 0]) == 2
    for name, arr in src["diverged"].items():
        got = _mat_field(_mat_field(div, "signals"), name)
        np.testing.assert_array_equal(got.reshape(arr.shape), arr)
    r = export_results(diverged_run, "csv", out=tmp_path / "c")
    assert "diverged.csv" in [p.name for p in r.paths]
    table = np.loadtxt(tmp_path / "c" / "diverged.csv", delimiter=",", skiprows=1)
    header = next(csv.reader((tmp_path / "c" / "diverged.csv").open()))
    np.testing.assert_array_equal(table[:, header.index("q_2 [rad]")], src["diverged"]["q"][:, 1])
    assert json.loads((tmp_path / "c" / "meta.json").read_text())["diverged"]["iteration"] == 2


def test_sweep_summary_exports_its_table(tmp_path):
    sweep = tmp_path / "sweep"
    shutil.copytree(ROOT / "tests" / "fixtures" / "sweep-main-aa824c1", sweep)
    with h5py.File(sweep / "summary.h5", "r") as f:
        cols = json.loads(f.attrs["columns"])
        table = {
            c: (f["table"][c].asstr()[...] if h5py.check_string_dtype(f["table"][c].dtype) else f["table"][c][...])
            for c in cols
        }
        metrics = {k: d[...] for k, d in f["metrics"].items()}
    r = export_results(sweep, "mat")
    assert r.output == sweep / "summary-export.mat" and r.status == "sweep"
    m = scipy.io.loadmat(r.output)
    assert m["columns"].shape == (1, len(cols)) and [str(c[0]) for c in m["columns"][0]] == cols
    for c, col in table.items():
        got = _mat_field(m["summary"], matlab_name(c))
        if col.dtype.kind in "OUS":
            assert [str(x[0]) if x.size else "" for x in got.ravel()] == [str(x) for x in col], c
        else:
            np.testing.assert_array_equal(got.ravel(), col.astype(float), err_msg=c)
    for name, arr in metrics.items():
        np.testing.assert_array_equal(_mat_field(m["metrics"], matlab_name(name)), arr)
    r = export_results(sweep, "csv", out=tmp_path / "s.csv")
    rows = list(csv.reader((tmp_path / "s.csv").open()))
    assert rows[0] == cols and len(rows) == 1 + len(table[cols[0]])
    for k, c in enumerate(cols):
        col = table[c]
        got = [row[k] for row in rows[1:]]
        if col.dtype.kind in "OUS":
            assert got == [str(x) for x in col]
        else:
            np.testing.assert_array_equal(np.asarray(got, dtype=float), col.astype(float), err_msg=c)
    r = export_results(sweep, "npz")
    with np.load(r.output) as z:
        for name, arr in metrics.items():
            np.testing.assert_array_equal(z[f"metrics/{name}"], arr)
        assert list(z["columns"]) == cols


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--format", "xlsx"], "Unknown export format 'xlsx'"),
        (["--iteration", "9"], "--iteration 9 is out of range"),
        (["--iteration", "0"], "--iteration 0 is out of range"),
        (["--iteration", "last"], "neither a number nor 'all'"),
    ],
)
def test_bad_options_are_one_paragraph_exit_2(small_run, tmp_path, args, needle):
    result = runner.invoke(app, ["export", str(small_run), *args, "-o", str(tmp_path / "x.mat")])
    out = cli_output(result, collapse=True)
    assert result.exit_code == 2 and needle in out and "Fix:" in out and "Traceback" not in out
    assert not (tmp_path / "x.mat").exists()


def test_bad_sources_and_outputs(small_run, tmp_path):
    garbage = tmp_path / "garbage.h5"
    garbage.write_bytes(b"not hdf5 at all" * 10)
    truncated = tmp_path / "truncated.h5"
    truncated.write_bytes(small_run.read_bytes()[:4096])
    for bad in (tmp_path / "missing.h5", garbage, truncated, tmp_path):
        result = runner.invoke(app, ["export", str(bad), "-o", str(tmp_path / "y.mat")])
        assert result.exit_code == 2 and "Traceback" not in cli_output(result), (bad, cli_output(result))
        assert "Fix:" in cli_output(result)
        with pytest.raises(ResultsFileError):
            export_results(bad, "mat", out=tmp_path / "y.mat")
    export_results(small_run, "mat", out=tmp_path / "once.mat")
    with pytest.raises(OutputExistsError):
        export_results(small_run, "mat", out=tmp_path / "once.mat")
    export_results(small_run, "mat", iteration=1, out=tmp_path / "once.mat", overwrite=True)
    assert "iter_2" not in scipy.io.loadmat(tmp_path / "once.mat")
    blocker = tmp_path / "file"
    blocker.write_text("x")
    for out in (blocker / "sub" / "z.mat", blocker):
        with pytest.raises(AilcUserError, match="Fix:"):
            export_results(small_run, "csv" if out == blocker else "mat", out=out)
    if os.geteuid() != 0:
        locked = tmp_path / "locked"
        locked.mkdir()
        locked.chmod(0o500)
        try:
            result = runner.invoke(app, ["export", str(small_run), "-o", str(locked / "z.mat")])
            assert result.exit_code == 2 and "no permission" in cli_output(result, collapse=True)
        finally:
            locked.chmod(0o700)
    assert not list(tmp_path.glob(".*.tmp"))


def test_a_full_disk_leaves_the_previous_export_and_no_temporary_file(small_run, tmp_path, monkeypatch):
    import errno

    import ailc_cli.export.npz as export

    target = tmp_path / "run.npz"
    export_results(small_run, "npz", iteration=1, out=target)
    before = target.read_bytes()

    def full(f, **content):
        f.write(b"partial")
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(export.np, "savez_compressed", full)
    result = runner.invoke(app, ["export", str(small_run), "-f", "npz", "-o", str(target), "--overwrite"])
    out = cli_output(result, collapse=True)
    assert result.exit_code == 2 and "No space left on device" in out and "Fix:" in out, out
    assert target.read_bytes() == before and sorted(p.name for p in tmp_path.iterdir()) == ["run.npz"]


def test_iteration_does_not_apply_to_a_sweep(tmp_path):
    sweep = tmp_path / "sweep"
    shutil.copytree(ROOT / "tests" / "fixtures" / "sweep-main-aa824c1", sweep)
    result = runner.invoke(app, ["export", str(sweep), "--iteration", "1"])
    assert result.exit_code == 2 and "is a sweep folder" in cli_output(result, collapse=True)


def _kind_run(root: Path, kind: str) -> Path:
    """A short run of controller ``kind`` at its defaults on the default arm."""
    cfg = root / f"{kind}.yaml"
    cfg.write_text(f"name: {kind}\ncontroller: {{kind: {kind}}}\n")
    path = root / f"{kind}.h5"
    summary = run_experiment(
        load_config(cfg, ["simulation.T=0.5", "simulation.t_settle=0.2", "simulation.iterations=2"]), path
    )
    assert summary.status == "complete"
    return path


@pytest.fixture(scope="module")
def pd_ilc_run(tmp_path_factory) -> Path:
    """A short pd_ilc run: its /parameters hold uff0, uff_T, uff_profile and the error's e_m/ed."""
    return _kind_run(tmp_path_factory.mktemp("pd_ilc"), "pd_ilc")


@pytest.fixture(scope="module")
def computed_torque_run(tmp_path_factory) -> Path:
    """A short computed_torque run: no carried parameters, only the common metrics."""
    return _kind_run(tmp_path_factory.mktemp("ct"), "computed_torque")


def test_every_metric_a_shipped_kind_can_record_has_a_unit():
    shipped = [k for k in CONTROLLERS.values() if k.config.__module__.startswith("ailc_cli.")]
    assert {k.name for k in shipped} >= {"ailc_ffnn", "pd", "pd_ilc", "p_ilc", "computed_torque"}
    names = {m.name for k in shipped for m in k.metric_info} | {m.name for m in COMMON_METRICS} | {"wall_time"}
    assert sorted(n for n in names if not METRIC_UNITS.get(n)) == []


def test_every_metric_of_a_run_file_is_exported_with_its_unit(small_run, pd_ilc_run, computed_torque_run, tmp_path):
    for run in (small_run, pd_ilc_run, computed_torque_run):
        with h5py.File(run, "r") as f:
            names = list(f["metrics"])
        export_results(run, "npz", out=tmp_path / f"{run.stem}.npz")
        with np.load(tmp_path / f"{run.stem}.npz") as z:
            assert {n: str(z[f"units/metrics/{n}"]) for n in names if not str(z[f"units/metrics/{n}"])} == {}, run
    with np.load(tmp_path / "pd_ilc.npz") as z:
        assert str(z["units/metrics/l2_uff"]) == "N m s^0.5" and str(z["units/metrics/sup_abs_uff"]) == "N m"


@pytest.mark.parametrize("fmt", ["mat", "npz"])
def test_an_existing_folder_as_output_is_refused_not_written_beside(small_run, tmp_path, fmt):
    folder = tmp_path / "outd"
    folder.mkdir()
    result = runner.invoke(app, ["export", str(small_run), "-f", fmt, "-o", f"{folder}/"])
    out = cli_output(result, collapse=True)
    assert result.exit_code == 2 and "is a folder" in out and f"-o {folder / f'small.{fmt}'}" in out, out
    assert "Traceback" not in out and sorted(p.name for p in tmp_path.iterdir()) == ["outd"]
    assert not any(folder.iterdir())


@pytest.mark.parametrize("fmt", ["mat", "npz"])
def test_exporting_a_file_onto_itself_is_refused(small_run, tmp_path, fmt):
    source = tmp_path / f"r.{fmt}"
    shutil.copy(small_run, source)
    before = source.read_bytes()
    for args in ([], ["-o", str(source)], ["-o", str(tmp_path / "r")]):
        result = runner.invoke(app, ["export", str(source), "-f", fmt, "--overwrite", *args])
        out = cli_output(result, collapse=True)
        assert result.exit_code == 2 and "is the file being exported" in out and "Fix:" in out, (args, out)
    assert source.read_bytes() == before


def test_a_sweep_summary_is_not_overwritten_by_its_csv_export(tmp_path):
    sweep = tmp_path / "sweep"
    shutil.copytree(ROOT / "tests" / "fixtures" / "sweep-main-aa824c1", sweep)
    before = (sweep / "summary.h5").read_bytes()
    result = runner.invoke(app, ["export", str(sweep), "-f", "csv", "-o", str(sweep / "summary.h5"), "--overwrite"])
    assert result.exit_code == 2 and "is the file being exported" in cli_output(result, collapse=True)
    assert (sweep / "summary.h5").read_bytes() == before


@pytest.mark.parametrize("name", ["F3.MAT", "F3.Mat", "F3.mat"])
def test_the_suffix_is_matched_in_any_case(small_run, tmp_path, name):
    r = export_results(small_run, "mat", iteration=1, out=tmp_path / name)
    assert r.output == tmp_path / name and [p.name for p in tmp_path.iterdir()] == [name]
    assert "iter_1" in scipy.io.loadmat(tmp_path / name)


@pytest.mark.parametrize("fmt", ["mat", "npz"])
def test_a_write_error_names_the_path_and_the_os_reason(small_run, tmp_path, fmt):
    target = tmp_path / f"x.{fmt}"
    (tmp_path / f".x.{fmt}.{os.getpid()}.tmp").mkdir()  # the temporary file cannot be opened: a folder is there
    result = runner.invoke(app, ["export", str(small_run), "-f", fmt, "-o", str(target)])
    out = cli_output(result, collapse=True)
    assert result.exit_code == 2 and f"'{target}' (Is a directory)" in out and "Fix:" in out, out
    assert "Reader needs" not in out and not target.exists()
    if Path("/proc/self").is_dir():  # procfs: no files can be made there, whoever runs the tests
        result = runner.invoke(app, ["export", str(small_run), "-f", fmt, "-o", f"/proc/x.{fmt}"])
        out = cli_output(result, collapse=True)
        assert result.exit_code == 2 and f"/proc/x.{fmt}" in out and "Reader needs" not in out, out


@pytest.fixture(scope="module")
def diverged_first_run(tmp_path_factory) -> Path:
    """A real run whose iteration 1 diverges (|q| beyond 0.4): no finished iteration, only /diverged."""
    path = tmp_path_factory.mktemp("div1") / "d.h5"
    summary = run_experiment(
        small_config("simulation.T=0.5", "simulation.t_settle=0.2", "simulation.divergence_bound=0.4"), path
    )
    assert summary.status == "diverged" and summary.iterations_completed == 0
    return path


def test_the_time_vector_is_exported_when_no_iteration_finished(diverged_first_run, tmp_path):
    with h5py.File(diverged_first_run, "r") as f:
        time, at = f["time"][...], float(f["diverged"].attrs["time"])
        q = f["diverged/signals/q"][...]
    assert q.shape[0] == time.shape[0] and 0 < at < time[-1]
    m = scipy.io.loadmat(export_results(diverged_first_run, "mat", out=tmp_path / "d.mat").output)
    assert not any(k.startswith("iter_") for k in m)
    np.testing.assert_array_equal(m["time"], time[:, None])
    assert set(m["diverged"].dtype.names) == {"iteration", "diverged_at", "signals"}  # no 'time' to mistake
    assert float(_mat_field(m["diverged"], "diverged_at")[0, 0]) == at
    np.testing.assert_array_equal(_mat_field(_mat_field(m["diverged"], "signals"), "q"), q)
    with np.load(export_results(diverged_first_run, "npz", out=tmp_path / "d.npz").output) as z:
        np.testing.assert_array_equal(z["time"], time)
        assert float(z["diverged/diverged_at"]) == at and "diverged/time" not in z
        np.testing.assert_array_equal(z["diverged/signals/q"], q)
    export_results(diverged_first_run, "csv", out=tmp_path / "c")
    assert json.loads((tmp_path / "c" / "meta.json").read_text())["diverged"]["diverged_at"] == at


def test_the_time_vector_is_at_top_level_of_a_finished_run(small_run, tmp_path):
    with h5py.File(small_run, "r") as f:
        time = f["time"][...]
    m = scipy.io.loadmat(export_results(small_run, "mat", iteration=2, out=tmp_path / "r.mat").output)
    np.testing.assert_array_equal(m["time"], time[:, None])
    with np.load(export_results(small_run, "npz", iteration=2, out=tmp_path / "r.npz").output) as z:
        np.testing.assert_array_equal(z["time"], time)


@pytest.mark.parametrize("run", ["small_run", "pd_ilc_run", "diverged_first_run"])
def test_every_parameter_dataset_is_exported_with_its_attributes(run, request, tmp_path):
    path = request.getfixturevalue(run)
    with h5py.File(path, "r") as f:
        J = int(f.attrs["iterations_completed"])
        want = {k: (d[:J] if k.endswith("_T") else d[...]) for k, d in f["parameters"].items()}
        attrs = {k: dict(d.attrs) for k, d in f["parameters"].items() if d.attrs}
    assert want
    if run != "diverged_first_run":  # the learned profile the next trial would apply, with its grid
        assert any(k.endswith("_profile") for k in want) and attrs
        assert all(set(a) == {"iteration", "dt"} for a in attrs.values())
    if run == "pd_ilc_run":
        assert {"uff0", "uff_T", "uff_profile"} <= set(want)
    m = scipy.io.loadmat(export_results(path, "mat", out=tmp_path / "r.mat").output)
    assert set(m["parameters"].dtype.names) == set(want)
    for name, arr in want.items():
        got = _mat_field(m["parameters"], name)
        assert got.shape == (arr.shape if arr.ndim >= 2 else (arr.size, 1)), name
        np.testing.assert_array_equal(got.reshape(arr.shape), arr, err_msg=name)
    for name, a in attrs.items():
        for key, value in a.items():
            assert _mat_field(_mat_field(m["parameter_attrs"], name), key)[0, 0] == value, (name, key)
    with np.load(export_results(path, "npz", out=tmp_path / "r.npz").output) as z:
        assert {k.split("/", 1)[1] for k in z if k.startswith("parameters/")} == set(want)
        for name, arr in want.items():
            assert z[f"parameters/{name}"].shape == arr.shape
            np.testing.assert_array_equal(z[f"parameters/{name}"], arr, err_msg=name)
        for name, a in attrs.items():
            for key, value in a.items():
                assert z[f"parameter_attrs/{name}/{key}"] == value, (name, key)


def _tree(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def test_csv_overwrite_replaces_the_whole_earlier_export(small_run, tmp_path):
    export_results(small_run, "csv", out=tmp_path / "c")
    r = runner.invoke(
        app, ["export", str(small_run), "-f", "csv", "--iteration", "2", "-o", str(tmp_path / "c"), "--overwrite"]
    )
    assert r.exit_code == 0, cli_output(r)
    assert sorted(_tree(tmp_path / "c")) == ["iter_2.csv", "meta.json", "metrics.csv", "reference.csv"]  # no iter_1
    files = json.loads((tmp_path / "c" / "meta.json").read_text())["files"]
    assert files == ["iter_2.csv", "metrics.csv", "reference.csv"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c"]  # no temporary or old folder left


def test_csv_overwrite_refuses_a_folder_holding_other_files(small_run, tmp_path):
    export_results(small_run, "csv", iteration=1, out=tmp_path / "c")
    (tmp_path / "c" / "notes.txt").write_text("mine")
    before = _tree(tmp_path / "c")
    r = runner.invoke(app, ["export", str(small_run), "-f", "csv", "-o", str(tmp_path / "c"), "--overwrite"])
    out = cli_output(r, collapse=True)
    assert r.exit_code == 2 and "notes.txt" in out and "Fix:" in out, out
    assert _tree(tmp_path / "c") == before


@pytest.mark.parametrize("fail", ["disk", "interrupt"])
def test_a_failed_csv_export_leaves_the_previous_one_byte_identical(
    small_run, diverged_run, tmp_path, monkeypatch, fail
):
    import errno

    import ailc_cli.export.csv as export

    folder = tmp_path / "c"
    export_results(diverged_run, "csv", out=folder)  # another run's export: the new one differs file by file
    before = _tree(folder)
    write, calls = export.atomic_write_bytes, []

    def failing(path, data):  # the second file finds the disk full, or a Ctrl-C, half written
        calls.append(path)
        if len(calls) == 2:
            path.write_bytes(data[:10])
            if fail == "interrupt":
                raise KeyboardInterrupt
            raise OSError(errno.ENOSPC, "No space left on device")
        write(path, data)

    monkeypatch.setattr(export, "atomic_write_bytes", failing)
    r = runner.invoke(app, ["export", str(small_run), "-f", "csv", "-o", str(folder), "--overwrite"])
    out = cli_output(r, collapse=True)
    if fail == "disk":
        assert r.exit_code == 2 and "No space left on device" in out and "Fix:" in out, out
    else:
        assert r.exit_code == 130 and "the previous export, if any, is as it was" in out, out
    assert _tree(folder) == before and sorted(p.name for p in tmp_path.iterdir()) == ["c"]
    assert not [p for p in folder.iterdir() if p.name.startswith(".")]  # no temporary folder left inside


def test_a_new_csv_folder_that_cannot_be_renamed_into_place_leaves_nothing(small_run, tmp_path, monkeypatch):
    import errno

    import ailc_cli.export.csv as export

    rename = os.rename

    def refuse(src, dst):
        if Path(src).name.endswith(".tmp"):
            raise OSError(errno.ENOSPC, "No space left on device")
        rename(src, dst)

    monkeypatch.setattr(export.os, "rename", refuse)
    r = runner.invoke(app, ["export", str(small_run), "-f", "csv", "-o", str(tmp_path / "new")])
    assert r.exit_code == 2 and "No space left on device" in cli_output(r, collapse=True)
    assert list(tmp_path.iterdir()) == []  # neither the folder nor its temporary sibling


def test_csv_overwrite_keeps_the_folder_itself_the_current_directory_or_a_symlinks_target(
    small_run, diverged_run, tmp_path, monkeypatch
):
    """The folder is written into, not replaced: '-o .' leaves the shell's current directory in place, and a
    symlink stays a symlink with the export in the folder it points to."""
    here = tmp_path / "here"
    export_results(diverged_run, "csv", out=here)
    inode = here.stat().st_ino
    monkeypatch.chdir(here)
    r = runner.invoke(app, ["export", str(small_run), "-f", "csv", "-o", ".", "--overwrite"])
    assert r.exit_code == 0, cli_output(r)
    assert here.stat().st_ino == inode and Path.cwd().samefile(here)
    assert sorted(p.name for p in here.iterdir()) == [
        "iter_1.csv",
        "iter_2.csv",
        "iter_3.csv",
        "meta.json",
        "metrics.csv",
        "reference.csv",
    ]
    assert not (here / "diverged.csv").exists()  # the earlier (diverged) export's file is gone
    real, link = tmp_path / "real", tmp_path / "link"
    real.mkdir()
    link.symlink_to(real)
    r = runner.invoke(app, ["export", str(small_run), "-f", "csv", "-o", str(link)])
    assert r.exit_code == 0, cli_output(r)
    assert link.is_symlink() and (real / "metrics.csv").is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["here", "link", "real"]  # nothing left beside them


def test_metrics_csv_writes_the_iteration_as_an_integer(small_run, tmp_path):
    export_results(small_run, "csv", out=tmp_path / "c")
    rows = list(csv.reader((tmp_path / "c" / "metrics.csv").open()))
    assert rows[0][0] == "iteration" and [row[0] for row in rows[1:]] == ["1", "2", "3"]


def test_the_documented_csv_header_is_the_real_one(small_run, tmp_path):
    doc = (ROOT / "docs" / "toolbox.md").read_text()
    example = re.search(r"a header row (?:\(the paper\s+controller's\) )?`([^`]+)`", doc)
    assert example, "docs/toolbox.md lost its CSV header example"
    shown = example.group(1).split(",")
    export_results(small_run, "csv", iteration=1, out=tmp_path / "c")
    header = next(csv.reader((tmp_path / "c" / "iter_1.csv").open()))
    head = shown[: shown.index("...")]
    assert header[: len(head)] == head and header[-1] == shown[-1] and shown[shown.index("...") + 1] in header
    signals = [re.sub(r"_\d+$", "", h.split(" [")[0]) for h in header[1:]]
    assert signals == sorted(signals)  # alphabetical, as the docs say


def test_the_toolbox_page_names_every_example_notebook():
    doc = (ROOT / "docs" / "toolbox.md").read_text()
    notebooks = sorted(p.name for p in (ROOT / "examples").glob("*.ipynb"))
    assert "custom_plant.ipynb" in notebooks and [n for n in notebooks if f"examples/{n}" not in doc] == []


def test_a_killed_exports_temporary_folder_beside_a_new_one_is_removed_by_the_next(small_run, tmp_path):
    """kill -9 of an export into a new folder leaves '.NAME.PID.tmp/' beside it (hidden, possibly large)."""
    left = tmp_path / ".c.12345.tmp"
    left.mkdir()
    (left / "iter_1.csv").write_text("half")
    keep = tmp_path / ".c.notes.tmp"  # not an export's: left alone
    keep.mkdir()
    r = runner.invoke(app, ["export", str(small_run), "-f", "csv", "-o", str(tmp_path / "c")])
    assert r.exit_code == 0, cli_output(r)
    assert not left.exists() and keep.exists() and (tmp_path / "c" / "metrics.csv").is_file()


@pytest.mark.parametrize("fmt", ["mat", "npz"])
def test_a_folder_yet_to_be_made_as_output_is_refused_not_written_as_a_file_named_like_it(small_run, tmp_path, fmt):
    """-o newdir/ lost its '/' to Path() and wrote newdir.mat; the library call is refused the same way."""
    result = runner.invoke(app, ["export", str(small_run), "-f", fmt, "-o", f"{tmp_path}/newdir/"])
    out = cli_output(result, collapse=True)
    assert result.exit_code == 2 and "newdir/' names a folder, but a" in out, out
    assert f"-o {tmp_path / 'newdir' / f'small.{fmt}'}" in out and "Traceback" not in out, out
    with pytest.raises(OutputPathError, match="names a folder"):
        export_results(small_run, fmt, out=f"{tmp_path}/newdir/")
    assert not list(tmp_path.glob("newdir*"))


@pytest.mark.parametrize("fmt", ["mat", "npz", "csv"])
def test_an_output_name_too_long_for_the_file_system_is_refused_in_one_paragraph(small_run, tmp_path, fmt):
    """Found by review: a 300-character -o ended in 'OSError: File name too long' and a traceback."""
    for name in ("e" * 300, "e" * 245):  # too long to look up; too long for the temporary .NAME.<pid>.tmp
        result = runner.invoke(app, ["export", str(small_run), "-f", fmt, "-o", str(tmp_path / name)])
        out = cli_output(result, collapse=True)
        assert result.exit_code == 2 and "bytes long; this file system takes names of at most" in out, out
        assert "Fix: choose a name of at most" in out and "Traceback" not in out, out
        with pytest.raises(OutputPathError, match="bytes long"):
            export_results(small_run, fmt, out=tmp_path / name)
    report = runner.invoke(app, ["report", str(small_run), "-o", str(tmp_path / ("f" * 300))])
    out = cli_output(report, collapse=True)
    assert report.exit_code == 2 and "its name is too long for the file system" in out and "Traceback" not in out
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("typed", ["", " "])
def test_an_empty_or_blank_folder_output_is_refused(small_run, tmp_path, monkeypatch, typed):
    """Found by the second review: report, sweep and a CSV export took -o ' ' for a new folder named ' ', and
    report and sweep took -o '' for the current directory (Path('') is '.')."""
    from ailc_cli.sweep import prepare_sweep, spec_from_options

    monkeypatch.chdir(tmp_path)
    short = ["--set", "simulation.T=0.3", "--set", "simulation.t_settle=0.1", "--set", "simulation.iterations=1"]
    for args in (
        ["report", str(small_run), "-o", typed],
        ["export", str(small_run), "-f", "csv", "-o", typed],
        ["sweep", str(ROOT / "configs" / "paper.yaml"), *short, "--grid", "controller.lam=1,2", "-o", typed],
    ):
        result = runner.invoke(app, args)
        out = cli_output(result, collapse=True)
        assert result.exit_code == 2 and ("-o is empty" if not typed else "-o ' ' is blank") in out, (args, out)
        assert "Fix: name the folder, e.g. -o " in out and "Traceback" not in out, out
    assert not list(tmp_path.iterdir())
    with pytest.raises(OutputPathError, match="is blank"):
        export_results(small_run, "csv", out=" ")
    with pytest.raises(OutputPathError, match="sweep_dir ' ' is blank"):
        prepare_sweep(spec_from_options(ROOT / "configs" / "paper.yaml"), Path(" "))


@pytest.fixture
def read_only_folder(tmp_path):
    """A real read-only file system (a tmpfs mounted ro); skipped where mounting is not allowed."""
    import subprocess

    folder = tmp_path / "ro"
    folder.mkdir()
    made = subprocess.run(["mount", "-t", "tmpfs", "-o", "ro", "tmpfs", str(folder)], capture_output=True)
    if made.returncode != 0:
        pytest.skip("cannot mount a read-only tmpfs here (needs root)")
    try:
        yield folder
    finally:
        subprocess.run(["umount", str(folder)], check=True)


def test_a_read_only_file_system_is_named_as_one_not_as_no_permission(small_run, read_only_folder):
    """As root os.access says only 'no' on a read-only mount; the message said 'no permission', a wrong fix."""
    for args in (
        ["export", str(small_run), "-o", str(read_only_folder / "z.mat")],
        ["report", str(small_run), "-o", str(read_only_folder)],
        ["run", str(ROOT / "configs" / "paper.yaml"), "-o", str(read_only_folder / "r.h5")],
    ):
        result = runner.invoke(app, args)
        out = cli_output(result, collapse=True)
        assert result.exit_code == 2 and "(a read-only file system)" in out and "no permission" not in out, out
        assert "Traceback" not in out


def test_every_export_file_is_fsynced_before_its_rename_and_its_folder_after(small_run, tmp_path, monkeypatch):
    """Exports are durable writes (ailc_cli.durable): a .npz file, each CSV file and the CSV folder swapped in.

    Each file is fsynced before it is renamed, and each folder a name is renamed into is fsynced after.
    """
    import stat

    log: list[tuple] = []
    real_fsync, real_replace, real_rename = os.fsync, os.replace, os.rename

    def ident(path) -> tuple[int, int]:
        st = os.stat(path)
        return (st.st_dev, st.st_ino)

    def fsync(fd):
        st = os.fstat(fd)
        log.append(("fsync", (st.st_dev, st.st_ino)))
        return real_fsync(fd)

    def renaming(real):
        def call(src, dst):
            is_dir = stat.S_ISDIR(os.stat(src).st_mode)
            moved = ident(src)
            out = real(src, dst)
            log.append(("rename", moved, ident(os.path.dirname(os.path.realpath(dst))), is_dir))
            return out

        return call

    monkeypatch.setattr(os, "fsync", fsync)
    monkeypatch.setattr(os, "replace", renaming(real_replace))
    monkeypatch.setattr(os, "rename", renaming(real_rename))
    export_results(small_run, "npz", out=tmp_path / "r.npz")
    export_results(small_run, "csv", out=tmp_path / "c")  # a new folder: written beside, renamed into place
    export_results(small_run, "csv", iteration=1, out=tmp_path / "c", overwrite=True)  # files replaced in place
    renames = [(i, e) for i, e in enumerate(log) if e[0] == "rename"]
    assert sum(is_dir for _, (_, _, _, is_dir) in renames) == 1  # the new CSV folder
    assert len(renames) > 10  # the .npz, the files of both CSV exports (each written, then moved in)
    for i, (_, moved, folder, is_dir) in renames:
        if not is_dir:
            assert ("fsync", moved) in log[:i], "a file renamed before its bytes were fsynced"
        assert ("fsync", folder) in log[i + 1 :], "a folder renamed into was never fsynced after"
