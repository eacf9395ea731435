"""A sweep point is checked once, with the same checks (issue 22, "Small points are cheap").

The coordinator validates and diagnoses every point as ``ailc run`` would
(:func:`~ailc_cli.sweep.plan.point_config`) and hands its diagnosis to the
worker with the task (:class:`~ailc_cli.config.diagnostics.Checked`); a
worker of the same code runs the point inside
:func:`~ailc_cli.config.diagnostics.already_checked` instead of diagnosing
and validating it again. The oracle of every test is the path before this
change: ``load_config(data=...)`` of the base with the point's values (its
hash, its errors), and a run of the point with every check made afresh (its
metrics, bit for bit).
"""

from __future__ import annotations

import dataclasses
import json
import pickle
from pathlib import Path

import numpy as np
import pytest

import ailc_cli.config.diagnostics as diagnostics
import ailc_cli.sweep.run as runmod
from ailc_cli.config.diagnostics import Checked, already_checked, code_fingerprint, diagnose
from ailc_cli.config.loader import apply_values, check_runnable, config_hash, load_config
from ailc_cli.errors import ConfigError
from ailc_cli.experiment import run_experiment
from ailc_cli.sweep import SerialExecutor, SweepEvents, prepare_sweep, run_sweep
from ailc_cli.sweep.plan import InvalidPoint, LazyPlan, Point, base_data
from ailc_cli.sweep.spec import spec_from_options
from ailc_cli.sweep.state import DB_NAME, FINISHED_STATUSES, StateWriter, connect_readonly
from ailc_cli.sweep.tasks import PointTask, execute_point

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "configs" / "paper.yaml"
SHORT = ["simulation.T=0.05", "simulation.t_settle=0.02", "simulation.iterations=1"]
#: lam and Kc: valid points; tau = 5e-6 puts the filter beyond RK4's stability at the paper's step and
#: Kc = [-4, 4] makes Ac unstable (both refused by the design checks, not the schema); lam = -1 breaks the schema
GRID = ["controller.lam=5,12.5", "controller.tau=1e-4,5e-6", "controller.observer.Kc=[4.0, 4.0],[-4.0, 4.0]"]
BAD = {"controller.lam": -1}


@pytest.fixture(scope="module")
def lazy() -> LazyPlan:
    spec = spec_from_options(PAPER, grid=GRID, set_=SHORT)
    return LazyPlan(spec, base_data(spec))


def _old_config(base_raw: dict, values: dict):
    """The point's config as the coordinator built it before issue 22's cheap path (the oracle)."""
    data = json.loads(json.dumps(base_raw))
    apply_values(data, values)
    return load_config(data=data)


def _old_error(base_raw: dict, values: dict) -> str:
    with pytest.raises(ConfigError) as err:
        _old_config(base_raw, values)
    return " ".join(str(i) for i in err.value.issues)


def test_every_point_hashes_and_is_refused_as_before(lazy):
    valid = refused = 0
    for i in range(lazy.count):
        p = lazy.point_at(i)
        if isinstance(p, InvalidPoint):
            assert p.error == _old_error(lazy.base_raw, p.values)  # the same message, word for word
            refused += 1
            continue
        old = _old_config(lazy.base_raw, p.values)
        assert p.sha256 == config_hash(old)  # existing sweep folders name their points by it
        assert p.cfg.model_dump_json() == old.model_dump_json()
        assert p.checked is not None and p.checked.diagnostics.errors == []
        valid += 1
    assert valid == 2 and refused == 6  # an unstable tau or Kc is refused by the design checks, as before


def test_a_schema_error_is_refused_with_the_message_of_before(lazy):
    from ailc_cli.sweep.plan import point_config

    with pytest.raises(ConfigError) as err:
        point_config(lazy.base_raw, BAD)
    assert " ".join(str(i) for i in err.value.issues) == _old_error(lazy.base_raw, BAD)


def _valid(lazy: LazyPlan) -> list[Point]:
    return [p for p in (lazy.point_at(i) for i in range(lazy.count)) if isinstance(p, Point)]


def _task(p: Point, **extra) -> PointTask:
    fields = {"sha256": p.sha256, "store": "metrics", "checked": p.checked, "cfg": p.cfg, **extra}
    return PointTask(p.id, config=p.cfg.model_dump(mode="json"), path="/nonexistent/p.h5", threshold=None, **fields)


def test_the_worker_takes_the_diagnosis_and_computes_what_a_fully_checked_run_does(lazy, monkeypatch):
    p = _valid(lazy)[0]
    want = run_experiment(load_config(data=p.cfg.model_dump(mode="json")), None)  # every check made afresh
    made = []
    real = diagnostics._diagnose
    monkeypatch.setattr(diagnostics, "_diagnose", lambda c: made.append(c) or real(c))
    in_process = execute_point(_task(p))
    shipped = pickle.loads(pickle.dumps(_task(p)))  # a pool's route: the task without the coordinator's config
    assert shipped.cfg is None and shipped.checked is not None
    assert (shipped.checked.values, shipped.checked.code) == (p.checked.values, p.checked.code)
    pooled = execute_point(shipped)
    assert made == []  # neither route diagnosed again: the coordinator did
    for got in (in_process, pooled):
        assert got.status == "complete", got.message
        assert got.metrics is not None and set(got.metrics) <= set(want.metrics)
        for name, values in got.metrics.items():
            assert np.array_equal(np.asarray(values), want.metrics[name]), name


def test_a_worker_of_other_code_checks_the_point_itself(lazy, monkeypatch):
    p = _valid(lazy)[0]
    other = dataclasses.replace(p.checked, code="another ailc")
    made = []
    real = diagnostics._diagnose
    monkeypatch.setattr(diagnostics, "_diagnose", lambda c: made.append(c) or real(c))
    got = execute_point(pickle.loads(pickle.dumps(_task(p, checked=other))))
    assert got.status == "complete" and len(made) == 1  # diagnosed here, as before issue 22
    with already_checked(Checked(p.checked.values, diagnostics.Diagnostics(), "")):  # unknown code: never trusted
        assert diagnose(p.cfg) is not p.checked.diagnostics and len(made) == 2


def test_a_worker_given_a_config_of_another_hash_refuses_it(lazy):
    a, b = _valid(lazy)[:2]
    for task in (_task(a, sha256=b.sha256, cfg=None), _task(a, sha256=b.sha256)):  # shipped, and in process
        got = execute_point(task)
        assert got.status == "failed"
        assert f"resolves this point to config hash {a.sha256[:16]}, not {task.id}" in got.message


def test_only_the_values_checked_are_taken_as_checked(lazy):
    p = _valid(lazy)[0]
    assert p.checked is not None and p.checked.code == code_fingerprint()
    with already_checked(p.checked):
        assert diagnose(p.cfg) is p.checked.diagnostics
        changed = p.cfg.model_copy(deep=True)
        changed.controller.tau = 5e-6  # valid alone, unstable at this step: the design checks must see it
        assert diagnose(changed) is not p.checked.diagnostics
        with pytest.raises(ConfigError, match="stability bound"):
            check_runnable(changed)
        with pytest.raises(ConfigError, match="stability bound"):  # another step: checked again too
            check_runnable(p.cfg, dt=5e-4)


def test_a_serial_sweep_diagnoses_each_point_once(tmp_path, monkeypatch):
    made = []
    real = diagnostics._diagnose
    monkeypatch.setattr(diagnostics, "_diagnose", lambda c: made.append(c) or real(c))
    spec = spec_from_options(PAPER, grid=["controller.lam=5,7,9"], set_=SHORT)
    prepared = prepare_sweep(spec, tmp_path / "s", store="metrics")
    planned = len(made)
    with SerialExecutor() as ex:
        result = run_sweep(prepared, ex)
    assert [r.status for r in result.results] == ["complete"] * 3
    assert planned == 3 and len(made) == 3  # planned once per point; run_sweep's re-plan reuses the plan's points


class _Commits(SweepEvents):
    """Counts the state's transactions and checks, as each point is reported, that ``sweep.db`` already holds it
    finished (read on a connection of its own: only what was committed is seen)."""

    def __init__(self, sweep_dir: Path) -> None:
        self.db = sweep_dir / DB_NAME
        self.reported = 0
        self.uncommitted: list[str] = []

    def point_finished(self, point, result, finished: int, total: int) -> None:
        con = connect_readonly(self.db)
        try:
            row = con.execute("SELECT status FROM points WHERE id = ?", (point.id,)).fetchone()
        finally:
            con.close()
        self.reported += 1
        if row is None or row[0] not in FINISHED_STATUSES:
            self.uncommitted.append(point.id)


@pytest.mark.parametrize("commit_seconds", [0.0, 60.0])
def test_finished_points_are_committed_in_batches_each_durable_before_it_is_reported(
    tmp_path, monkeypatch, commit_seconds
):
    """Issue 22, "commit finished points in batches, each batch durable before it is reported": with the
    batch's wait set to 0 every point is its own transaction; with a minute, the 8 points of a serial sweep
    share one at its end (plus the first save), and no point is reported before its row is committed."""
    monkeypatch.setattr(runmod, "COMMIT_SECONDS", commit_seconds)
    writes = []
    real = StateWriter.write
    monkeypatch.setattr(StateWriter, "write", lambda self, *a, **k: writes.append(1) or real(self, *a, **k))
    spec = spec_from_options(PAPER, grid=["controller.lam=5,6,7,8,9,10,11,12"], set_=SHORT)
    out = tmp_path / "s"
    prepared = prepare_sweep(spec, out, store="metrics")
    events = _Commits(out)
    with SerialExecutor() as ex:
        result = run_sweep(prepared, ex, events)
    assert [r.status for r in result.results] == ["complete"] * 8
    assert events.reported == 8 and not events.uncommitted, events.uncommitted
    if commit_seconds:
        assert len(writes) <= 3, len(writes)  # the start, the batch, the end's save (nothing new)
    else:
        assert len(writes) >= 8, len(writes)


def test_the_metric_table_follows_the_registered_kinds_and_is_not_rebuilt_otherwise(monkeypatch):
    """:data:`~ailc_cli.metrics.METRICS` is rebuilt only when the controller registry changes (a sweep asks it
    about 20 times a point); a kind registered later, and its removal, are still seen at once."""
    from ailc_cli.metrics import METRICS, MetricInfo
    from ailc_cli.registry import CONTROLLERS

    assert "sup_abs_e" in METRICS
    built = []
    real = type(METRICS)._refresh

    def counted(self):
        before = self._built_at
        real(self)
        if self._built_at != before:
            built.append(1)

    monkeypatch.setattr(type(METRICS), "_refresh", counted)
    for _ in range(50):
        assert "sup_abs_e" in METRICS and "norm_W" in METRICS
    assert not built
    base = CONTROLLERS.get("pd")
    kind = dataclasses.replace(base, name="pd_with_a_metric", metric_info=(MetricInfo("sup_abs_extra", "extra"),))
    CONTROLLERS.register(kind)
    try:
        assert "sup_abs_extra" in METRICS and METRICS["sup_abs_extra"].description == "extra"
    finally:
        CONTROLLERS.pop(kind.name)
    assert "sup_abs_extra" not in METRICS
    assert len(built) == 2
