"""ailc run --json: stdout is one JSON document (the file's gist), also when the run diverges or is interrupted."""

from __future__ import annotations

import json
import math
import os
import re
import signal

import h5py
import numpy as np
import pytest
from conftest import CONFIGS, cli_output
from typer.testing import CliRunner

from ailc_cli.cli import app

runner = CliRunner()
SHORT = ["--set", "simulation.T=0.3", "--set", "simulation.t_settle=0.1", "--set", "simulation.iterations=2"]


def _run(tmp_path, *extra: str):
    path = tmp_path / "run.h5"
    result = runner.invoke(app, ["run", str(CONFIGS / "paper.yaml"), *SHORT, *extra, "-o", str(path), "--json"])
    return path, result


def _same_as_file(doc: dict, path) -> None:
    with h5py.File(path, "r") as f:
        J = int(f.attrs["iterations_completed"])
        assert doc["status"] == f.attrs["status"] and doc["config_sha256"] == f.attrs["config_sha256"]
        assert doc["iterations_completed"] == J == len(doc["iterations"])
        for j, it in enumerate(doc["iterations"]):
            assert it["iteration"] == j + 1
            assert set(it["metrics"]) == set(f["metrics"])
            for name, d in f["metrics"].items():
                want = d[j]
                got = np.asarray([math.nan if v is None else v for v in np.atleast_1d(it["metrics"][name])])
                np.testing.assert_array_equal(got.reshape(want.shape), want, err_msg=name)


def test_complete_run_prints_only_json_on_stdout(tmp_path):
    path, result = _run(tmp_path)
    assert result.exit_code == 0, cli_output(result)
    doc = json.loads(result.stdout)  # nothing but the document: no table, no progress, no status line
    assert doc["status"] == "complete" and doc["path"] == str(path) and doc["diverged"] is None
    _same_as_file(doc, path)
    assert doc["metric_units"]["sup_abs_e_settled"] == "rad"
    assert "status: complete" in result.stderr and "sup|e|" in result.stderr


def test_diverged_run_json_says_how(tmp_path):
    # iteration 2 starts at q0 = [0.25, 0.8], beyond the bound 0.7
    path, result = _run(tmp_path, "--set", "simulation.divergence_bound=0.7")
    assert result.exit_code == 1, cli_output(result)
    doc = json.loads(result.stdout)
    assert doc["status"] == "diverged" and doc["diverged"]["iteration"] == 2
    assert "diverged in iteration 2" in doc["message"]
    with h5py.File(path, "r") as f:  # the exports' name for it, and the first version's
        assert doc["diverged"]["diverged_at"] == doc["diverged"]["time"] == f.attrs["diverged_time"]
    _same_as_file(doc, path)


def test_interrupted_run_json_lists_the_kept_iterations(tmp_path, monkeypatch):
    import ailc_cli.experiment

    real = ailc_cli.experiment.iterate

    def ctrl_c_after_one(*args, **kwargs):
        for k, it in enumerate(real(*args, **kwargs)):
            if k == 1:
                raise KeyboardInterrupt
            yield it

    monkeypatch.setattr(ailc_cli.experiment, "iterate", ctrl_c_after_one)
    path, result = _run(tmp_path)
    assert result.exit_code == 130, cli_output(result)
    doc = json.loads(result.stdout)
    assert doc["status"] == "interrupted" and doc["iterations_completed"] == 1
    _same_as_file(doc, path)


def test_json_refused_with_converge(tmp_path):
    _, result = _run(tmp_path, "--converge")
    assert result.exit_code == 2 and "--json is not available with --converge" in cli_output(result, collapse=True)
    assert result.stdout == ""


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_during_a_commit_counts_the_iteration_it_committed(tmp_path, monkeypatch, sig):
    """The signal arrives inside the second iteration's commit: that iteration is in the file, so the message,
    the JSON and the file's count all say 2 (the message said 1 while the file held 2)."""
    from ailc_cli.storage.commit import FilePair

    real = FilePair.commit
    calls = []

    def commit(self, change=None):
        if change is None:
            return real(self)

        def change_and_signal(f):
            change(f)
            if f.attrs.get("iterations_completed") == 2 and not calls:
                calls.append(1)
                os.kill(os.getpid(), sig)  # held back by the commit, raised when it ends

        return real(self, change_and_signal)

    monkeypatch.setattr(FilePair, "commit", commit)
    path, result = _run(tmp_path, "--set", "simulation.iterations=3")
    assert calls and result.exit_code == 130, cli_output(result)
    doc = json.loads(result.stdout)
    assert doc["status"] == "interrupted" and doc["iterations_completed"] == 2
    assert doc["message"] == "interrupted after 2 finished iterations", doc["message"]
    _same_as_file(doc, path)
    # the row of the committed iteration may be missing: the signal takes effect once the trial is counted,
    # before the row is printed (a signal is not held back while a callback runs)
    rows = [line for line in result.stderr.splitlines() if re.match(r"\s*\d+\s+\S*\d\.\d+e[-+]\d\d", line)]
    assert len(rows) == 1, result.stderr


def test_overwrite_interrupted_before_its_first_commit_does_not_print_the_old_files_summary(tmp_path, monkeypatch):
    path, result = _run(tmp_path)  # a complete file, which the next run is to replace
    assert result.exit_code == 0, cli_output(result)
    before, old_doc = path.read_bytes(), json.loads(result.stdout)
    import ailc_cli.experiment

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt
        yield  # a generator, as iterate is

    monkeypatch.setattr(ailc_cli.experiment, "iterate", interrupted)
    result = runner.invoke(app, ["run", str(CONFIGS / "paper.yaml"), *SHORT, "-o", str(path), "--json", "--overwrite"])
    assert result.exit_code == 130, cli_output(result)
    doc = json.loads(result.stdout)
    assert doc["status"] == "interrupted" and doc["iterations_completed"] == 0 and doc["iterations"] == []
    assert "previous file, untouched" in doc["message"] and doc["path"] == str(path.resolve())
    assert doc["iterations_planned"] == 2 and doc["config_sha256"] == h5py.File(path, "r").attrs["config_sha256"]
    assert path.read_bytes() == before  # the old result is kept, byte for byte
    assert set(doc) == set(old_doc)  # the keys of a file's summary


def test_a_signal_while_the_file_is_made_marks_it_interrupted(tmp_path, monkeypatch):
    """The Ctrl-C lands inside ResultsWriter(...), before the run's block: the file said 'running' for ever."""
    from ailc_cli.storage.writer import ResultsWriter

    real = ResultsWriter._header

    def header_then_signal(self, *args, **kwargs):
        real(self, *args, **kwargs)
        os.kill(os.getpid(), signal.SIGINT)

    monkeypatch.setattr(ResultsWriter, "_header", header_then_signal)
    path, result = _run(tmp_path)
    assert result.exit_code == 130, cli_output(result)
    doc = json.loads(result.stdout)
    assert doc["status"] == "interrupted" and doc["iterations_completed"] == 0
    with h5py.File(path, "r") as f:
        assert f.attrs["status"] == "interrupted"


def test_a_signal_before_the_file_exists_still_prints_a_json_document(tmp_path, monkeypatch):
    import ailc_cli.experiment

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(ailc_cli.experiment, "prepare", interrupted)
    path, result = _run(tmp_path)
    assert result.exit_code == 130 and not path.exists(), cli_output(result)
    doc = json.loads(result.stdout)
    assert doc["status"] == "interrupted" and doc["iterations"] == [] and "nothing was written" in doc["message"]


def test_a_signal_during_the_first_compiled_call_is_not_lost(tmp_path, monkeypatch):
    """numba compiles at the run's first call and drops a KeyboardInterrupt raised in its LLVM callbacks
    ("Exception ignored on calling ctypes callback function"); the run then went on to exit 0. The wrapper
    below drops it the same way: held back during that call, the signal takes effect after it."""
    import ailc_cli.iterations

    real = ailc_cli.iterations.stepper_for

    class Dropping:
        def __init__(self, module):
            self.module, self.calls = module, 0

        def __getattr__(self, name):
            return getattr(self.module, name)

        def simulate_chunk(self, *args):
            self.calls += 1
            if self.calls == 1:
                try:
                    os.kill(os.getpid(), signal.SIGINT)
                    for _ in range(1000):  # the handler runs at one of these bytecodes unless it is held back
                        pass
                except KeyboardInterrupt:
                    pass  # what the compiler's callback does with it
            return self.module.simulate_chunk(*args)

    monkeypatch.setattr(ailc_cli.iterations, "stepper_for", lambda *a: Dropping(real(*a)))
    path, result = _run(tmp_path)
    assert result.exit_code == 130, cli_output(result)
    assert json.loads(result.stdout)["status"] == "interrupted"
