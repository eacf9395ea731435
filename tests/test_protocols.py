"""The typed interfaces (issue 11): the sweep's Executor and the run's ResultsSink.

Each shipped implementation has every member of its protocol with the protocol's parameters
(checked by signature, not only by ``isinstance``, which sees names alone); and objects written
in this file against the protocols alone, inheriting nothing, drive ``run_sweep`` and
``run_experiment`` end to end, their results checked against in-memory runs of the same configs.
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType

import numpy as np
import pytest
from conftest import CONFIGS, small_config

from ailc_cli import AilcUserError, run_experiment, simulate_experiment
from ailc_cli.iterations import IterationResult, prepare
from ailc_cli.metrics import stack_metrics
from ailc_cli.storage import ResultsSink, ResultsWriter, StepCheck, load_results
from ailc_cli.sweep import Executor, LocalExecutor, SerialExecutor, load_manifest, prepare_sweep, run_sweep
from ailc_cli.sweep.executors.dask_cluster import DaskExecutor
from ailc_cli.sweep.spec import spec_from_options
from ailc_cli.sweep.tasks import PointResult, PointTask, execute_point

SHORT = ("simulation.T=0.3", "simulation.t_settle=0.1", "simulation.iterations=2")
GAMMA = "controller.adaptation.gamma1"


# ------------------------------------------------------------ structural check
def _members(proto: type) -> tuple[list[str], list[str]]:
    """The protocol's methods (with the context-manager dunders) and its data attributes."""
    methods = [
        n
        for n, v in vars(proto).items()
        if (not n.startswith("_") or n in ("__enter__", "__exit__")) and (callable(v) or isinstance(v, property))
    ]
    return methods, list(getattr(proto, "__annotations__", {}))


def protocol_mismatches(obj: object, proto: type) -> list[str]:
    """What ``obj`` lacks of ``proto``: members, or parameters of a method (by name and kind)."""
    methods, attrs = _members(proto)
    wrong = [f"no attribute {a}" for a in attrs if not hasattr(obj, a)]
    for name in methods:
        want = vars(proto)[name]
        if isinstance(want, property):
            if not hasattr(obj, name):
                wrong.append(f"no {name}")
            continue
        have = getattr(type(obj), name, None)
        if have is None:
            wrong.append(f"no method {name}")
            continue
        got = inspect.signature(have).parameters
        kinds = {q.kind for q in got.values()}
        for p in list(inspect.signature(want).parameters.values())[1:]:  # after self
            q = got.get(p.name)
            if q is not None and q.kind == p.kind:
                continue
            positional = p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD, p.VAR_POSITIONAL)
            if (p.VAR_POSITIONAL if positional else p.VAR_KEYWORD) in kinds:  # taken by *args or **kwargs
                continue
            wrong.append(f"{name}() lacks parameter {p.name} ({p.kind.description})")
    return wrong


def test_the_structural_check_finds_a_missing_method_and_a_renamed_parameter():
    class Almost:  # what an executor written against the old docstring with a typo would look like
        capacity, description, ships_files = 1, "", False

        def __enter__(self):
            return self

        def __exit__(self, *exc) -> None:
            return None

        def submit(self, point):  # 'task' renamed
            return 0

        def wait(self, handles, timeout):
            return []

        def collect(self, handle, task):
            return None

    assert not isinstance(Almost(), Executor)  # no interrupt
    assert sorted(protocol_mismatches(Almost(), Executor)) == [
        "no method interrupt",
        "submit() lacks parameter task (positional or keyword)",
    ]


@pytest.mark.parametrize(
    "make", [SerialExecutor, lambda: LocalExecutor(2), DaskExecutor], ids=["serial", "local", "dask"]
)
def test_the_three_executors_are_executors(make):
    ex = make()  # not entered: no process or cluster is started
    assert isinstance(ex, Executor)
    assert protocol_mismatches(ex, Executor) == []
    assert isinstance(ex.ships_files, bool) and isinstance(ex.capacity, int) and ex.capacity >= 1


def test_the_results_writer_is_a_results_sink(tmp_path):
    cfg = small_config(*SHORT)
    with ResultsWriter(tmp_path / "w.h5", cfg, prepare(cfg)) as w:
        assert isinstance(w, ResultsSink)
        assert protocol_mismatches(w, ResultsSink) == []
        w.finish("interrupted", "only the header was written")
    assert not isinstance({}, ResultsSink)


# -------------------------------------------------------------- a fake executor
@dataclass(frozen=True)
class Ticket:
    """This executor's handle: not a Future, so the coordinator can only hand it back."""

    n: int


class InProcessTickets:
    """An executor written against the protocol only: points run in this process when waited for."""

    ships_files = False

    def __init__(self, capacity: int = 2, interrupt_on_wait: int | None = None) -> None:
        self.capacity = capacity
        self.description = "this test's executor"
        self.tasks: dict[Ticket, PointTask] = {}
        self.results: dict[Ticket, PointResult] = {}
        self.collected: list[Ticket] = []
        self.in_flight_seen: list[int] = []
        self.interrupted_with: list[Ticket] | None = None
        self.interrupt_on_wait = interrupt_on_wait
        self.waits = 0
        self.open = False

    def __enter__(self) -> InProcessTickets:
        self.open = True
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.open = False

    def submit(self, task: PointTask) -> Ticket:
        assert self.open
        ticket = Ticket(len(self.tasks))
        self.tasks[ticket] = task
        return ticket

    def wait(self, handles: list[Ticket], timeout: float) -> list[Ticket]:
        self.waits += 1
        if self.waits == self.interrupt_on_wait:
            raise KeyboardInterrupt
        self.in_flight_seen.append(len(handles))
        first = handles[0]
        self.results[first] = execute_point(self.tasks[first])
        return [first]

    def collect(self, handle: Ticket, task: PointTask) -> PointResult:
        assert self.tasks[handle] is task
        self.collected.append(handle)
        return self.results.pop(handle)

    def interrupt(self, handles: list[Ticket], timeout: float) -> list[Ticket]:
        self.interrupted_with = list(handles)
        return []  # none of them had run


def _spec():
    return spec_from_options(CONFIGS / "paper.yaml", [f"{GAMMA}=0,1"], set_=list(SHORT))


def _metrics(metrics: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    return {k: v for k, v in metrics.items() if k != "wall_time"}


def test_a_fake_executor_written_against_the_protocol_runs_a_sweep(tmp_path):
    ex = InProcessTickets(capacity=2)
    assert isinstance(ex, Executor) and protocol_mismatches(ex, Executor) == []
    prepared = prepare_sweep(_spec(), tmp_path / "s")
    with ex:
        result = run_sweep(prepared, ex)
    assert result.exit_code == 0 and len(result.results) == 2
    assert ex.in_flight_seen == [2, 1]  # both submitted at once (capacity 2), never more
    assert sorted(ex.collected, key=lambda t: t.n) == list(ex.tasks) and not ex.results  # each collected once
    manifest = load_manifest(tmp_path / "s")
    assert [e["status"] for e in manifest.points] == ["complete", "complete"]
    for e in manifest.points:  # each point's file holds what an in-memory run of its config computes
        point = prepared.points[e["id"]]
        stored = _metrics(load_results(tmp_path / "s" / e["file"]).metrics)
        direct = stack_metrics([it.metrics for it in simulate_experiment(point.cfg).iterations])
        assert stored.keys() == direct.keys()
        for k in direct:
            np.testing.assert_array_equal(stored[k], direct[k], err_msg=k)


def test_ctrl_c_reaches_a_fake_executor_through_interrupt(tmp_path):
    ex = InProcessTickets(capacity=2, interrupt_on_wait=2)  # the first point finishes, then Ctrl-C
    prepared = prepare_sweep(_spec(), tmp_path / "s")
    with pytest.raises(KeyboardInterrupt), ex:
        run_sweep(prepared, ex)
    assert ex.interrupted_with == [Ticket(1)]  # the point still in flight
    statuses = {e["id"]: e["status"] for e in load_manifest(tmp_path / "s").points}
    first, second = (ex.tasks[Ticket(k)].id for k in (0, 1))
    assert statuses == {first: "complete", second: "interrupted"}


# ------------------------------------------------------------------ a fake sink
@dataclass
class MemorySink:
    """A results sink written against the protocol only: keeps what the run hands it, in order."""

    calls: list[str] = field(default_factory=list)
    trials: list[IterationResult] = field(default_factory=list)
    diverged: IterationResult | None = None
    step_check: StepCheck | None = None
    ended: tuple[str, str, dict[str, float]] | None = None
    exit_with: type[BaseException] | None = None

    @property
    def count(self) -> int:
        return len(self.trials)

    def __len__(self) -> int:  # a sized sink is falsy while empty, and must be used all the same
        return self.count

    def __enter__(self) -> MemorySink:
        self.calls.append("enter")
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.calls.append("exit")
        self.exit_with = exc_type

    def append(self, it: IterationResult) -> None:
        self.calls.append(f"append {it.j}")
        self.trials.append(it)

    def write_diverged(self, it: IterationResult) -> None:
        self.calls.append(f"diverged {it.j}")
        self.diverged = it

    def write_step_check(self, check: StepCheck) -> None:
        self.calls.append("step_check")
        self.step_check = check

    def finish(self, status: str, message: str = "", **attrs: float) -> None:
        self.calls.append(f"finish {status}")
        self.ended = (status, message, attrs)


def test_a_fake_sink_takes_a_run_in_the_order_the_protocol_states():
    cfg = small_config(*SHORT)
    sink = MemorySink()
    assert isinstance(sink, ResultsSink) and protocol_mismatches(sink, ResultsSink) == []
    summary = run_experiment(cfg, sink=sink, check_step_too=True)
    assert sink.calls == ["enter", "append 1", "append 2", "step_check", "finish complete", "exit"]
    assert summary.path is None and summary.status == "complete" and summary.iterations_completed == sink.count == 2
    assert sink.step_check is summary.step_check and sink.exit_with is None
    assert sink.ended[2]["wall_time_total"] > 0
    direct = simulate_experiment(cfg).iterations
    for got, want in zip(sink.trials, direct, strict=True):  # the very trials an in-memory run computes
        assert got.j == want.j and got.metrics.keys() == want.metrics.keys()
        for k in want.metrics:
            np.testing.assert_array_equal(got.metrics[k], want.metrics[k], err_msg=k)
        np.testing.assert_array_equal(got.signals["e"], want.signals["e"])


def test_a_fake_sink_gets_the_diverged_trial_and_an_interrupt():
    cfg = small_config(*SHORT, "simulation.divergence_bound=0.7")  # q0 of iteration 2 is beyond the bound
    sink = MemorySink()
    summary = run_experiment(cfg, sink=sink)
    assert sink.calls == ["enter", "append 1", "diverged 2", "finish diverged", "exit"]
    status, message, attrs = sink.ended
    assert status == summary.status == "diverged" and message == summary.message
    assert attrs["diverged_iteration"] == 2
    assert attrs["diverged_time"] == summary.diverged_time == sink.diverged.diverged_at

    def stop(it):
        raise KeyboardInterrupt

    stopped = MemorySink()
    with pytest.raises(KeyboardInterrupt):
        run_experiment(small_config(*SHORT), sink=stopped, on_iteration=stop)
    assert stopped.calls == ["enter", "append 1", "exit"] and stopped.exit_with is KeyboardInterrupt


@pytest.mark.parametrize("kwargs, field_name", [({"output": "x.h5"}, "sink"), ({"resume": True}, "resume")])
def test_a_sink_with_an_output_or_resume_is_refused_by_name(tmp_path, kwargs, field_name):
    kwargs = {k: (tmp_path / v if k == "output" else v) for k, v in kwargs.items()}
    with pytest.raises(AilcUserError, match=f"'{field_name}'.*Fix:"):
        run_experiment(small_config(*SHORT), sink=MemorySink(), **kwargs)
    assert not Path(tmp_path / "x.h5").exists()
