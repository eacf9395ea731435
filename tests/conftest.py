"""Shared fixtures: small real runs made once per test session.

``small_cfg`` is the paper case on a short horizon (T = 1 s, 3 iterations);
``small_run`` is its results file, written by the real engine and writer.
Tests must not modify the file (copy it first).
"""

from __future__ import annotations

import re
import signal
from pathlib import Path

import pytest

from ailc_cli import load_config, run_experiment

if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    # Started in the background by a shell (`pytest &`, nohup): SIGINT arrives ignored and every child would
    # inherit that, so the interrupt tests' Ctrl-C would do nothing. A handler (unlike SIG_IGN) is reset to
    # the default in the children at exec.
    signal.signal(signal.SIGINT, signal.default_int_handler)

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"

SMALL = [
    "simulation.T=1.0",
    "simulation.t_settle=0.5",
    "simulation.iterations=3",
]


def small_config(*overrides: str):
    """The paper config on a short horizon, with extra ``path=value`` overrides."""
    return load_config(CONFIGS / "paper.yaml", [*SMALL, *overrides])


@pytest.fixture(scope="session")
def small_cfg():
    return small_config()


@pytest.fixture(scope="session")
def small_run(tmp_path_factory, small_cfg) -> Path:
    """Results file of the short paper run (status complete, 3 iterations)."""
    path = tmp_path_factory.mktemp("golden") / "small.h5"
    run_experiment(small_cfg, path)
    return path


@pytest.fixture(scope="session")
def small_run_checked(tmp_path_factory, small_cfg) -> Path:
    """Like ``small_run`` but with ``--check-step`` data in the file."""
    path = tmp_path_factory.mktemp("golden") / "small-checked.h5"
    run_experiment(small_cfg, path, check_step_too=True)
    return path


def cli_output(result, collapse: bool = False) -> str:
    """Everything a CliRunner result printed: stdout, then stderr where click keeps it apart."""
    out = result.output or ""
    try:
        out += "\n" + (result.stderr or "")
    except (ValueError, AttributeError):  # older click: stderr is mixed into output
        pass
    return re.sub(r"\s+", " ", out) if collapse else out


@pytest.fixture
def scratch(tmp_path) -> Path:
    """A fresh directory for one test's files."""
    return tmp_path


# Files that take longest go first, so that the two xdist workers do not end with one of them alone on a long
# file (--dist loadfile with --no-loadscope-reorder, pyproject.toml, hands out whole files in collection order;
# without that flag xdist would put the files with the most tests first, which are not the longest).
# test_compile_cache second: it compiles its own small pair, so the two workers do not both start by
# compiling the paper's stepper.
LONG_FIRST = [
    "test_engine.py",
    "test_compile_cache.py",
    "test_convergence_study.py",
    "test_blocks.py",
    "test_interrupt.py",
    "test_report_build.py",
    "test_sweep_compare.py",
    "test_sweep_report.py",
    "test_sweep_dask.py",
    "test_crash_safety.py",
    "test_sweep_kill.py",
    "test_sweep_run.py",
]


def pytest_collection_modifyitems(session, config, items):
    rank = {name: k for k, name in enumerate(LONG_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(LONG_FIRST)))  # stable: the rest keep their order
