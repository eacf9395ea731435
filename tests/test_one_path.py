"""One path to a results file: a stored in-memory outcome (write_outcome) is the file a live run writes."""

from __future__ import annotations

import h5py
import numpy as np
import pytest
from conftest import small_config

from ailc_cli import run_experiment, simulate_experiment, write_outcome

SHORT = ("simulation.T=0.3", "simulation.t_settle=0.1", "simulation.iterations=3")
TIMES = {"created_utc", "finished_utc", "wall_time_total"}  # when and how long: the only differences allowed


def _contents(path) -> tuple[dict, dict]:
    attrs, arrays = {}, {}
    with h5py.File(path, "r") as f:

        def visit(name, obj):
            for k, v in obj.attrs.items():
                if k not in TIMES:
                    attrs[f"{name}@{k}"] = v.decode() if isinstance(v, bytes) else v
            if isinstance(obj, h5py.Dataset) and name != "metrics/wall_time":
                arrays[name] = obj[()]

        for k, v in f.attrs.items():
            if k not in TIMES:
                attrs[k] = v
        f.visititems(visit)
    return attrs, arrays


@pytest.mark.parametrize("bound, status, J", [("100.0", "complete", 3), ("0.7", "diverged", 1)])
def test_stored_outcome_equals_the_live_file(tmp_path, bound, status, J):
    cfg = small_config(*SHORT, f"simulation.divergence_bound={bound}")
    live = run_experiment(cfg, tmp_path / "live.h5")
    outcome = simulate_experiment(cfg)
    assert live.status == outcome.status == status and len(outcome.iterations) == J
    write_outcome(outcome, tmp_path / "stored.h5")
    a_attrs, a = _contents(tmp_path / "live.h5")
    b_attrs, b = _contents(tmp_path / "stored.h5")
    assert a_attrs.keys() == b_attrs.keys() and a.keys() == b.keys()
    for k in a_attrs:
        assert np.array_equal(np.asarray(a_attrs[k]), np.asarray(b_attrs[k])), k
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    if status == "diverged":
        assert "diverged/signals/q" in a and b_attrs["diverged_iteration"] == 2
