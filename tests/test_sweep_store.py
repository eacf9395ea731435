"""``store: full | metrics`` (issue 22): a metrics point writes no file and gives the summary of a full one.

The oracle of a metrics sweep is the same sweep with ``store: full``: the
same points, run into their HDF5 files, must give a summary equal in every
column but ``file`` (empty for a point without a file), bit for bit, and the
same per-iteration metrics in ``summary.h5``. A refused point (invalid
values) is refused with the same message in both modes. Also the two
per-point costs this issue removed, checked by what they must not redo: the
stepper of a pair is keyed once per process, and one run diagnoses its
config once.
"""

from __future__ import annotations

import csv
from pathlib import Path

import h5py
import numpy as np
import pytest
from conftest import cli_output
from typer.testing import CliRunner

from ailc_cli.cli import app
from ailc_cli.sweep import LocalExecutor, SerialExecutor, load_manifest, prepare_sweep, run_sweep
from ailc_cli.sweep.spec import spec_from_options

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "configs" / "paper.yaml"
SHORT = ["simulation.T=0.3", "simulation.t_settle=0.15", "simulation.iterations=2"]
GAMMA = "controller.adaptation.gamma1"
#: gamma1 = 2 is invalid (at most 1): a refused point; divergence_bound 0.01 makes the points diverge
GRID = [f"{GAMMA}=0,0.5,2", "simulation.divergence_bound=100,0.01"]

runner = CliRunner()


def _rows(sweep_dir: Path) -> list[dict[str, str]]:
    with open(sweep_dir / "summary.csv", newline="") as fh:
        return list(csv.DictReader(fh))


def _sweep(out: Path, store: str, executor) -> None:
    spec = spec_from_options(PAPER, grid=GRID, set_=SHORT)
    # check_all=2: a lazy plan, so points are planned (and the invalid one refused) one at a time as they run
    prepared = prepare_sweep(spec, out, skip_invalid=True, store=store, check_all=2)
    with executor as ex:
        run_sweep(prepared, ex)


@pytest.fixture(scope="module")
def both(tmp_path_factory) -> tuple[Path, Path]:
    base = tmp_path_factory.mktemp("store")
    full, metrics = base / "full", base / "metrics"
    _sweep(full, "full", SerialExecutor())
    _sweep(metrics, "metrics", LocalExecutor(2))  # the local pool's route
    return full, metrics


def test_metrics_sweep_writes_no_point_file_and_records_its_mode(both):
    full, metrics = both
    assert len(list((full / "points").rglob("*.h5"))) == 4
    assert list((metrics / "points").rglob("*.h5")) == []
    m = load_manifest(metrics)
    assert m.definition["store"] == "metrics"
    assert "store" not in load_manifest(full).definition  # full is today's manifest, unchanged
    statuses = sorted(e["status"] for e in m.points)
    assert statuses == ["complete", "complete", "diverged", "diverged"]
    for e in m.points:
        assert e["iterations_completed"] == (2 if e["status"] == "complete" else 0)


def test_metrics_summary_equals_full_summary_but_the_file_column(both):
    full, metrics = both
    a = {r["point_id"]: r for r in _rows(full)}
    b = {r["point_id"]: r for r in _rows(metrics)}
    assert a.keys() == b.keys() and len(a) == 4
    assert list(next(iter(a.values()))) == list(next(iter(b.values())))  # the same columns, in order
    files = {e["id"]: e["file"] for e in load_manifest(full).points}
    for pid, row in a.items():
        assert row["file"] == files[pid] and (full / row["file"]).is_file() and b[pid]["file"] == ""
        assert {k: v for k, v in row.items() if k != "file"} == {k: v for k, v in b[pid].items() if k != "file"}
    with h5py.File(full / "summary.h5", "r") as fa, h5py.File(metrics / "summary.h5", "r") as fb:
        order_a = list(fa["table/point_id"].asstr()[...])
        order_b = list(fb["table/point_id"].asstr()[...])
        assert set(fa["metrics"]) == set(fb["metrics"]) and "sup_abs_e_settled" in fa["metrics"]
        for name in fa["metrics"]:
            x = fa["metrics"][name][...][[order_a.index(p) for p in order_b]]
            assert np.array_equal(x, fb["metrics"][name][...], equal_nan=True), name


def test_an_invalid_point_is_refused_with_its_message_in_both_modes(both):
    full, metrics = both
    refused = [load_manifest(d).skipped_invalid for d in both]
    assert refused[0] == refused[1]
    assert len(refused[0]) == 2 and {r["values"][GAMMA] for r in refused[0]} == {2}
    assert all(GAMMA in r["error"] for r in refused[0])


def test_a_resumed_metrics_sweep_reruns_nothing(both, tmp_path):
    _, metrics = both
    before = _rows(metrics)
    prepared = prepare_sweep(None, metrics)
    assert prepared.to_run == [] and prepared.manifest.definition["store"] == "metrics"
    with SerialExecutor() as ex:
        result = run_sweep(prepared, ex)
    assert result.results == [] and _rows(metrics) == before


@pytest.mark.parametrize("in_file", [False, True])
def test_store_metrics_with_converge_is_refused(tmp_path, in_file):
    out = tmp_path / "s"
    if in_file:
        sweep = tmp_path / "sweep.yaml"
        sweep.write_text(
            f"base: {PAPER}\nset: {{simulation.T: 0.3, simulation.t_settle: 0.15}}\n"
            "grid: {controller.lam: [5, 10]}\nstore: metrics\n"
        )
        args = ["sweep", str(sweep)]
    else:
        args = ["sweep", str(PAPER), "--grid", "controller.lam=5,10", "--store", "metrics"]
    result = runner.invoke(app, [*args, "--converge", "-o", str(out)])
    text = cli_output(result, collapse=True)
    assert result.exit_code == 2, text
    assert "--converge" in text and "store: metrics keeps no file" in text and "Fix:" in text
    assert "Traceback" not in text and not out.exists()


def test_dask_metrics_points_return_their_metrics_not_files(both, tmp_path):
    pytest.importorskip("distributed")
    full, _ = both
    out = tmp_path / "dask"
    args = ["sweep", str(PAPER), *[a for s in SHORT for a in ("--set", s)], "--grid", f"{GAMMA}=0,0.5"]
    result = runner.invoke(app, [*args, "-o", str(out), "--store", "metrics", "--executor", "dask-local"])
    assert result.exit_code == 0, cli_output(result, collapse=True)
    assert list((out / "points").rglob("*.h5")) == []
    want = {r["point_id"]: r for r in _rows(full) if r["simulation.divergence_bound"] == "100.0"}
    got = {r["point_id"]: r for r in _rows(out)}
    assert got.keys() == want.keys()
    metric_cols = [c for c in next(iter(got.values())) if c.startswith(("sup_abs_e", "int_ephi", "rms_e", "norm_"))]
    assert metric_cols
    for pid, row in got.items():
        assert row["status"] == "complete" and row["file"] == ""
        assert {c: row[c] for c in metric_cols} == {c: want[pid][c] for c in metric_cols}


def test_a_pairs_stepper_is_keyed_once_per_process(monkeypatch):
    import ailc_cli.engine.compose as compose

    first = compose.stepper_for("two_link_planar", "ailc_ffnn")
    calls = []
    real = compose.stepper_key
    monkeypatch.setattr(compose, "stepper_key", lambda *a: calls.append(a) or real(*a))
    assert compose.stepper_for("two_link_planar", "ailc_ffnn") is first
    assert calls == []  # no source file read and hashed again


def test_one_run_diagnoses_its_config_once(monkeypatch):
    import ailc_cli.config.diagnostics as diagnostics
    from ailc_cli import load_config, run_experiment

    cfg = load_config(PAPER, SHORT)
    made = []
    real = diagnostics._diagnose
    monkeypatch.setattr(diagnostics, "_diagnose", lambda c: made.append(c) or real(c))
    summary = run_experiment(cfg, None)
    assert summary.status == "complete" and len(made) == 1  # the resource estimate and check_runnable's
    diagnostics.diagnose(cfg)
    diagnostics.diagnose(cfg)
    assert len(made) == 3  # outside a run every call diagnoses afresh


def test_the_dry_run_estimates_a_metrics_point_without_a_file(tmp_path):
    args = ["sweep", str(PAPER), *[a for s in SHORT for a in ("--set", s)], "--grid", "controller.lam=5,10"]
    full = cli_output(runner.invoke(app, [*args, "-o", str(tmp_path / "a"), "--dry-run"]), collapse=True)
    metrics = runner.invoke(app, [*args, "-o", str(tmp_path / "b"), "--dry-run", "--store", "metrics"])
    text = cli_output(metrics, collapse=True)
    assert metrics.exit_code == 0, text
    assert "plus 0.26 s a point" in full and "results files <= 0.0 MiB" not in full
    assert "plus 0.015 s a point" in text and "results files <= 0.0 MiB" in text
    assert not (tmp_path / "b").exists()
