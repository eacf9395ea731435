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
