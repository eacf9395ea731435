"""Fuzzed sweep files and ``ailc sweep`` command lines: exit 0, 1 or 2, never a traceback, and a refused
sweep (exit 2) leaves no file behind.

Inputs: wrong types, NaN, inf, huge numbers, empty and nested lists, unknown keys, truncated YAML,
random option sequences. What would only make a valid run long is capped (T = 0.05 s, one
iteration, one worker in process); half the sweep files run with --dry-run. More examples:
AILC_FUZZ_EXAMPLES=500.
"""

from __future__ import annotations

import math
import os
import shutil
import tempfile
from pathlib import Path

import yaml
from conftest import cli_output
from hypothesis import HealthCheck, event, given, settings, strategies as st
from sweep_helpers import PAPER
from typer.testing import CliRunner

from ailc_cli.cli import app

EXAMPLES = int(os.environ.get("AILC_FUZZ_EXAMPLES", "25"))
CAPS = [
    "--workers",
    "1",
    "--set",
    "simulation.T=0.05",
    "--set",
    "simulation.t_settle=0.0",
    "--set",
    "simulation.iterations=1",
]
KEYS = [
    "controller.lam",
    "controller.adaptation.gamma1",
    "controller.adaptation.beta1",
    "controller.tau",
    "controller.observer.Ko",
    "initial_conditions.random.seed",
    "initial_conditions.then",
    "simulation.divergence_bound",
    "no.such.key",
    "controller",
    "",
    "controller..lam",
]
FUZZ = settings(
    max_examples=EXAMPLES,
    deadline=None,
    derandomize=False,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)

runner = CliRunner()

scalars = (
    st.none()
    | st.booleans()
    | st.integers(-2, 20)
    | st.integers(-(10**30), 10**30)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.sampled_from([0.0, 1.0, 5.0, 1e-6, 1e308, -0.0])
    | st.text(max_size=6)
)
junk = st.recursive(
    scalars, lambda c: st.lists(c, max_size=3) | st.dictionaries(st.text(max_size=4), c, max_size=2), max_leaves=6
)
value_lists = st.lists(junk, max_size=3)
grids = st.dictionaries(st.sampled_from(KEYS), value_lists | junk, max_size=2)
documents = st.fixed_dictionaries(
    {"base": st.just(str(PAPER)) | st.just("missing.yaml") | junk},
    optional={
        "set": st.dictionaries(st.sampled_from(KEYS), junk, max_size=2) | junk,
        "grid": grids | junk,
        "zip": grids | st.lists(grids, max_size=2) | junk,
        "repeat": st.integers(-1, 2) | st.fixed_dictionaries({"seeds": st.lists(junk, max_size=2)}) | junk,
        "threshold": junk,
        "output": junk,
        "workers": junk,
    },
)

# near-valid documents, so that the fuzz also runs sweeps and not only refuses them
GAINS = ["controller.adaptation.gamma1", "controller.adaptation.beta1", "controller.lam", "simulation.divergence_bound"]
numbers = st.floats(0.0, 100.0) | st.integers(0, 100) | st.sampled_from([0.01, 1e-6, -1.0, math.nan])
near_valid = st.fixed_dictionaries(
    {
        "base": st.just(str(PAPER)),
        "grid": st.dictionaries(
            st.sampled_from(GAINS), st.lists(numbers, min_size=1, max_size=2, unique=True), min_size=1, max_size=2
        ),
    },
    optional={"repeat": st.integers(1, 2), "threshold": numbers, "bogus": st.just(1)},
)
documents = near_valid | documents


def _yaml_text(draw_doc, cut):
    text = yaml.safe_dump(draw_doc, sort_keys=False)
    return text if cut is None else text[: cut % (len(text) + 1)]


def _check(result, out: Path) -> None:
    text = cli_output(result, collapse=True)
    event(f"exit {result.exit_code}")
    assert result.exit_code in (0, 1, 2), text
    assert result.exception is None or isinstance(result.exception, SystemExit), repr(result.exception)
    assert "Traceback" not in text, text
    if result.exit_code == 2:
        assert "error" in text.lower(), text  # one paragraph from ailc, or click's usage box
        assert not out.exists(), f"a refused sweep left {sorted(p.name for p in out.rglob('*'))}: {text}"


@FUZZ
@given(doc=documents, cut=st.none() | st.integers(0, 10_000), dry=st.booleans())
def test_fuzzed_sweep_files(doc, cut, dry):
    d = Path(tempfile.mkdtemp(prefix="fuzz-file-"))
    try:
        f = d / "s.yaml"
        f.write_text(_yaml_text(doc, cut))
        out = d / "out"
        result = runner.invoke(app, ["sweep", str(f), *CAPS, "-o", str(out), *(["--dry-run"] if dry else [])])
        _check(result, out)
    finally:
        shutil.rmtree(d, ignore_errors=True)


TOKENS = [
    "--grid",
    "--zip",
    "--set",
    "--workers",
    "--threshold",
    "--executor",
    "--scheduler",
    "--resume",
    "--dry-run",
    "--skip-invalid",
    "--force",
    "controller.lam=5,10",
    "controller.lam=",
    "=1",
    "controller.lam",
    "controller.lam=[1,2",
    "controller.adaptation.gamma1=0,1",
    "controller.lam=nan",
    "controller.lam=.inf",
    "controller.lam=1e400",
    "controller.lam=-1",
    "simulation.nope=1",
    "controller.observer.Ko=[[1,2],[3]]",
    "controller.tau=1e-4,1e-6",
    "local",
    "dask",
    "bogus",
    "tcp://127.0.0.1:9",
    "0",
    "-1",
    "1",
    "abc",
    "nan",
    "inf",
    "1e-5",
    "",
    "PAPER",
    "MISSING",
    "DIR",
]


@FUZZ
@given(tokens=st.lists(st.sampled_from(TOKENS), max_size=8), dry=st.booleans())
def test_fuzzed_command_lines(tokens, dry):
    import ailc_cli.sweep.executors.dask_cluster as de

    d = Path(tempfile.mkdtemp(prefix="fuzz-cli-"))
    saved = de.CONNECT_TIMEOUT
    de.CONNECT_TIMEOUT = "1s"  # an unreachable scheduler is refused quickly
    try:
        (d / "empty").mkdir()
        where = {"PAPER": str(PAPER), "MISSING": str(d / "missing.yaml"), "DIR": str(d / "empty")}
        argv = ["sweep", *CAPS[:2], *[where.get(t, t) for t in tokens], *CAPS[2:], "-o", str(d / "out")]
        result = runner.invoke(app, [*argv, *(["--dry-run"] if dry else [])])
        _check(result, d / "out")
        assert sorted(p.name for p in (d / "empty").iterdir()) == [], "a refused --resume wrote into DIR"
    finally:
        de.CONNECT_TIMEOUT = saved
        shutil.rmtree(d, ignore_errors=True)


def test_the_strategies_reach_valid_sweeps_too():
    """The fuzz is not only refusals: a drawn document of the valid shape runs (guards the strategies)."""
    d = Path(tempfile.mkdtemp(prefix="fuzz-ok-"))
    try:
        f = d / "s.yaml"
        f.write_text(
            yaml.safe_dump(
                {"base": str(PAPER), "grid": {"controller.adaptation.gamma1": [0.0, 1.0]}, "threshold": 1.0e300}
            )
        )
        result = runner.invoke(app, ["sweep", str(f), *CAPS, "-o", str(d / "out")])
        assert result.exit_code == 0, cli_output(result)
    finally:
        shutil.rmtree(d, ignore_errors=True)
