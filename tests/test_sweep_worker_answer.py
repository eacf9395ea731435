"""The Dask route's worker answer: only the file the coordinator stores, not every iteration's
signals and profiles. (A killed Dask worker: tests/test_sweep_dask.py.)"""

from __future__ import annotations

import pickle

import h5py
from sweep_helpers import GAMMA, PAPER

from ailc_cli.sweep import prepare_sweep
from ailc_cli.sweep.spec import spec_from_options
from ailc_cli.sweep.tasks import PointTask, execute_point_detached, store_detached


def test_a_worker_answer_is_the_point_file_and_nothing_more(scratch):
    prepared = prepare_sweep(
        spec_from_options(
            PAPER, [f"{GAMMA}=1"], set_=["simulation.T=0.5", "simulation.t_settle=0.25", "simulation.iterations=3"]
        ),
        scratch / "s",
    )
    (point,) = prepared.to_run
    task = PointTask(point.id, point.sha256, point.cfg.model_dump(mode="json"), str(scratch / "p.h5"), 1e-5)
    answer = execute_point_detached(task)
    assert answer.result.status == "complete" and answer.result.iterations_completed == 3
    shipped = len(pickle.dumps(answer))
    assert shipped <= len(answer.data) + 8192  # the file, plus a small record
    assert not (scratch / "p.h5").exists()  # the worker wrote nothing at the coordinator's path
    store_detached(task, answer)
    assert (scratch / "p.h5").read_bytes() == answer.data
    with h5py.File(scratch / "p.h5", "r") as f:
        assert f.attrs["status"] == "complete" and f["signals/e"].shape[0] == 3
        assert f["parameters/W_profile"].attrs["iteration"] == 3  # one profile, the last iteration's


def test_a_resumed_point_whose_file_is_already_finished_is_not_recomputed(scratch, monkeypatch):
    """A Dask worker killed after it finished a point but before it answered: the scheduler reruns the task, whose
    file now holds every iteration. The rerun reads the file and computes nothing (it used to rerun the whole
    point from the start, because the resume refused a complete file)."""
    import dataclasses

    from ailc_cli import experiment
    from ailc_cli.sweep.tasks import execute_point

    prepared = prepare_sweep(
        spec_from_options(
            PAPER, [f"{GAMMA}=1"], set_=["simulation.T=0.2", "simulation.t_settle=0.1", "simulation.iterations=2"]
        ),
        scratch / "s",
    )
    (point,) = prepared.to_run
    task = PointTask(point.id, point.sha256, point.cfg.model_dump(mode="json"), str(scratch / "p.h5"), 1e-5)
    first = execute_point(task)
    assert first.status == "complete" and first.resumed_from == 0
    monkeypatch.setattr(experiment, "run_experiment", lambda *a, **k: (_ for _ in ()).throw(AssertionError("ran")))
    again = execute_point(dataclasses.replace(task, resume=True))
    assert again.status == "complete" and again.iterations_completed == 2 and again.resumed_from == 3
    assert again.final == first.final and again.first_below == first.first_below
