"""A run that cannot fit the machine is refused before it starts, with the estimate (issue 20).

The estimates are ``diagnose``'s (``ailc validate`` prints them). The machine is made small by replacing what
``run_experiment`` reads of it (``MemAvailable``, the free disk), so the refusal is tried on every machine.
The time estimate (``config/cost.py``) is checked against the steps the loop takes on its own grid and for its
linearity, not against a clock; ``ailc run --converge`` is estimated over its levels and refused like a run.
"""

from __future__ import annotations

from collections import namedtuple
from pathlib import Path

import pytest
from conftest import cli_output, small_config
from hypothesis import given, settings, strategies as st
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


# --- time (config/cost.py): estimated before a run starts, shown and never refused --------------------------------


def _engine_steps(cfg) -> int:
    """The steps the loop takes: its record grid's intervals times the steps in each (from prepare, not diagnose)."""
    from ailc_cli.iterations import prepare

    setup = prepare(cfg)
    per_record = round(cfg.simulation.record_dt / cfg.simulation.dt)
    return cfg.simulation.iterations * (len(setup.time) - 1) * per_record


@settings(max_examples=8, deadline=None, derandomize=True)
@given(
    T=st.sampled_from([0.2, 0.5, 1.0]),
    halvings=st.integers(0, 2),
    iterations=st.integers(1, 6),
)
def test_the_time_estimate_is_the_loop_s_steps_at_the_measured_cost_linear_in_t_dt_and_iterations(
    T, halvings, iterations
) -> None:
    from ailc_cli.config.cost import STEP_SECONDS_PER_JOINT, run_cost

    sets = [f"simulation.T={T}", f"simulation.t_settle={T / 2}", f"simulation.iterations={iterations}"]
    cfg = small_config(*sets, f"simulation.dt={2.5e-5 / 2**halvings}")
    cost = run_cost(cfg)
    assert cost.steps == _engine_steps(cfg)  # the steps the engine will take, counted on its own grid
    assert cost.seconds == pytest.approx(cost.steps * cfg.n_joints * STEP_SECONDS_PER_JOINT)
    # linear: twice the iterations, twice the time; half the step, twice the time; --check-step adds dt/2's run
    twice = run_cost(
        small_config(*sets[:2], f"simulation.iterations={2 * iterations}", f"simulation.dt={cfg.simulation.dt}")
    )
    assert twice.seconds == pytest.approx(2 * cost.seconds)
    finer = run_cost(small_config(*sets, f"simulation.dt={cfg.simulation.dt / 2}"))
    assert finer.seconds == pytest.approx(2 * cost.seconds)
    assert run_cost(cfg, check_step=True).seconds == pytest.approx(3 * cost.seconds)


def test_ailc_run_and_validate_print_the_estimate_before_the_first_iteration(tmp_path: Path) -> None:
    cfg = tmp_path / "c.yaml"
    cfg.write_text("name: c\nsimulation: {T: 0.2, t_settle: 0.1, iterations: 1}\n")
    result = runner.invoke(app, ["validate", str(cfg)])
    text = cli_output(result, collapse=True)
    assert result.exit_code == 0, text
    assert "time for the run: about 0.1 s of CPU (8,000 steps at 6 us a step and joint" in text
    result = runner.invoke(app, ["run", str(cfg), "-o", str(tmp_path / "c.h5")])
    text = cli_output(result, collapse=True)
    assert result.exit_code == 0, text
    estimate = text.index("estimate: memory about 0.1 MiB, results <= 0.1 MiB before compression, time about 0.1 s")
    assert estimate < text.index(" iter ") < text.index("status: complete")  # before the table of iterations


# --- ailc run --converge: the sum over its levels, refused like a run ----------------------------------------------


def test_a_study_s_estimate_sums_its_levels_each_at_its_own_step(tmp_path: Path) -> None:
    from ailc_cli.config.cost import run_cost, study_cost
    from ailc_cli.convergence.levels import study_levels

    cfg = small_config(*SHORT)
    levels = study_levels(cfg, tmp_path / "s.h5", 3, 2.0)
    assert [lv.cfg.simulation.dt for lv in levels] == [2.5e-5, 1.25e-5, 6.25e-6]
    one = run_cost(cfg)
    serial, pooled = study_cost([lv.cfg for lv in levels]), study_cost([lv.cfg for lv in levels], workers=2)
    assert serial.steps == (1 + 2 + 4) * one.steps == sum(_engine_steps(lv.cfg) for lv in levels)
    memories = [diagnose(lv.cfg).memory_bytes for lv in levels]
    files = [diagnose(lv.cfg).file_bytes_uncompressed for lv in levels]
    assert serial.memory_bytes == max(memories)  # one level at a time
    assert pooled.memory_bytes == sum(sorted(memories)[-2:])  # two at once: the two largest
    assert serial.file_bytes == sum(files) + files[-1]  # every level's file, and the study's copy of the finest


def test_a_study_past_the_available_memory_is_refused_and_the_option_overrides(monkeypatch, tmp_path: Path) -> None:
    from ailc_cli.convergence import run_study

    cfg = small_config(*SHORT)
    monkeypatch.setattr(experiment, "available_memory", lambda: 1000)
    with pytest.raises(AilcUserError, match=r"The convergence study \(3 levels\) needs about .* of memory") as err:
        run_study(cfg, tmp_path / "s.h5")
    assert "--no-resource-check" in str(err.value) and "--levels" in str(err.value)
    assert not (tmp_path / "s.levels").exists()  # refused before any level was made
    # the override reaches every level (each checks itself as a run does, and would refuse on this machine)
    assert run_study(cfg, tmp_path / "s.h5", check_resources=False).complete


def test_ailc_run_converge_past_the_free_disk_is_refused_and_the_option_overrides(monkeypatch, tmp_path: Path) -> None:
    monkeypatch.setattr(experiment.shutil, "disk_usage", lambda path: Usage(10**12, 10**12 - 1000, 1000))
    cfg = tmp_path / "c.yaml"
    cfg.write_text("name: c\nsimulation: {T: 0.2, t_settle: 0.1, iterations: 1}\n")
    out = tmp_path / "out" / "s.h5"
    args = ["run", str(cfg), "--converge", "--workers", "1", "-o", str(out)]
    result = runner.invoke(app, args)
    text = cli_output(result, collapse=True)
    assert result.exit_code == 2, text
    assert "Traceback" not in text and "Its results files may take up to" in text and "free" in text
    assert "estimate: memory about" in text and not out.exists()
    result = runner.invoke(app, [*args, "--no-resource-check"])
    assert result.exit_code == 0, cli_output(result)
    assert out.exists()
