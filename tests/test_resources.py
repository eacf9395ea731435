"""A run that cannot fit the machine is refused before it starts, with the estimate (issue 20).

The estimates are ``diagnose``'s (``ailc validate`` prints them). The machine is made small by replacing what
``run_experiment`` reads of it (``MemAvailable``, the free disk), so the refusal is tried on every machine.
"""

from __future__ import annotations

from collections import namedtuple
from pathlib import Path

import pytest
from conftest import cli_output, small_config
from typer.testing import CliRunner

from ailc_cli import experiment
from ailc_cli.cli import app
from ailc_cli.config.diagnostics import diagnose
from ailc_cli.errors import AilcUserError

runner = CliRunner()
SHORT = ["simulation.T=0.2", "simulation.t_settle=0.1", "simulation.iterations=1"]
Usage = namedtuple("Usage", "total used free")


def test_a_run_past_the_available_memory_is_refused_with_its_estimate(monkeypatch, tmp_path: Path) -> None:
    cfg = small_config(*SHORT)
    need = diagnose(cfg).memory_bytes
    assert need is not None and need > 0
    monkeypatch.setattr(experiment, "available_memory", lambda: need - 1)
    with pytest.raises(AilcUserError, match="needs about .* of memory") as err:
        experiment.run_experiment(cfg, tmp_path / "run.h5")
    assert "--no-resource-check" in str(err.value)
    assert not (tmp_path / "run.h5").exists()  # refused before the file was made
    monkeypatch.setattr(experiment, "available_memory", lambda: need)
    assert experiment.run_experiment(cfg, tmp_path / "run.h5").status == "complete"  # exactly enough: runs


def test_a_results_file_past_the_free_disk_is_refused_and_the_option_overrides(monkeypatch, tmp_path: Path) -> None:
    monkeypatch.setattr(experiment.shutil, "disk_usage", lambda path: Usage(10**12, 10**12 - 1000, 1000))
    cfg = tmp_path / "c.yaml"
    cfg.write_text("name: c\nsimulation: {T: 0.2, t_settle: 0.1, iterations: 1}\n")
    out = tmp_path / "out" / "run.h5"
    result = runner.invoke(app, ["run", str(cfg), "-o", str(out)])
    text = cli_output(result, collapse=True)
    assert result.exit_code == 2, text
    assert "Traceback" not in text and "before compression" in text and "free" in text and not out.exists()
    result = runner.invoke(app, ["run", str(cfg), "-o", str(out), "--no-resource-check"])
    assert result.exit_code == 0, cli_output(result)
    assert out.exists()


@pytest.mark.parametrize("fmt", ["mat", "npz"])
def test_a_mat_or_npz_export_past_the_available_memory_is_refused(monkeypatch, tmp_path: Path, small_run, fmt):
    from ailc_cli.export import ExportError, export_results as export
    from ailc_cli.storage import bounds

    answers = iter([10**12, 1000])  # the read fits; the format's copy of the content does not
    monkeypatch.setattr(bounds, "available_memory", lambda: next(answers))
    with pytest.raises(ExportError, match=rf"The \.{fmt} export .* needs about"):
        export(small_run, fmt, out=tmp_path / f"x.{fmt}")
    assert not (tmp_path / f"x.{fmt}").exists()
    monkeypatch.setattr(bounds, "available_memory", lambda: 10**12)
    export(small_run, fmt, out=tmp_path / f"x.{fmt}")
    assert (tmp_path / f"x.{fmt}").exists()


def test_a_sweep_worker_checks_its_own_memory_before_it_starts_a_point(monkeypatch, tmp_path: Path) -> None:
    """Issue 20: on a Dask worker (or a pool worker) the point's run checks that machine's memory and disk
    before it starts; a point that does not fit is a failed point naming the estimate, and the sweep goes on."""
    from sweep_helpers import GAMMA, PAPER

    from ailc_cli.sweep import prepare_sweep
    from ailc_cli.sweep.spec import spec_from_options
    from ailc_cli.sweep.tasks import PointTask, execute_point, execute_point_detached

    sets = ["simulation.T=0.2", "simulation.t_settle=0.1", "simulation.iterations=1"]
    (point,) = prepare_sweep(spec_from_options(PAPER, [f"{GAMMA}=1"], set_=sets), tmp_path / "s").to_run
    task = PointTask(point.id, point.sha256, point.cfg.model_dump(mode="json"), str(tmp_path / "p.h5"), None)
    monkeypatch.setattr(experiment, "available_memory", lambda: 1000)  # this worker's machine is tiny
    for run in (execute_point, execute_point_detached):
        answer = run(task)
        result = getattr(answer, "result", answer)
        assert result.status == "failed" and "needs about" in result.message, result.message
    assert not (tmp_path / "p.h5").exists()
