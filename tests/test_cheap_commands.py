"""Commands that compute nothing do not load the compiler (docs/architecture.md "Layers").

``ailc --version``, ``ailc schema``, ``ailc report`` and ``ailc export`` run
here each in a fresh process of its own, as the console script runs them
(:func:`ailc_cli.cli.entry`); afterwards numba (and the engine) must not be
in ``sys.modules``. The package root is lazy (PEP 562), the kinds load their
compiled functions on first use, and the results reader is apart from the
writer: any of these regressing puts numba back on the list.

The time ``ailc --version`` takes is a benchmark, not a test
(``benchmarks/bench_startup.py``).
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from conftest import CONFIGS

#: Runs the CLI in this process as the console script would, then prints what it imported.
PROBE = """
import json, sys
from ailc_cli.cli import entry
sys.argv = ["ailc", *json.loads(sys.argv[1])]
try:
    entry()
except SystemExit as exc:
    code = exc.code
else:
    code = 0
heavy = sorted(m for m in sys.modules if m == "numba" or m.startswith(("ailc_cli.engine", "ailc_stepper")))
print(json.dumps({"code": code, "heavy": heavy}), file=sys.stderr)
"""


def _imports_of(args: list[str], cwd) -> dict:
    proc = subprocess.run(
        [sys.executable, "-c", PROBE, json.dumps(args)], capture_output=True, text=True, cwd=cwd, timeout=300
    )
    last = proc.stderr.strip().splitlines()[-1]
    return json.loads(last)


@pytest.mark.parametrize(
    "args",
    [
        ["--version"],
        ["schema"],
        ["schema", "sweep"],
        ["schema", "robot"],
        ["report", "{run}", "-o", "{tmp}/report"],
        ["export", "{run}", "--format", "mat", "-o", "{tmp}/run.mat"],
        ["export", "{run}", "--format", "csv", "-o", "{tmp}/csv"],
        ["export", "{run}", "--format", "npz", "-o", "{tmp}/run.npz"],
    ],
    ids=lambda a: " ".join(a[:2]) if a[0] != "export" else f"export {a[3]}",
)
def test_a_command_that_computes_nothing_does_not_import_numba(args, small_run, tmp_path):
    filled = [a.format(run=small_run, tmp=tmp_path) for a in args]
    out = _imports_of(filled, tmp_path)
    assert out["code"] in (0, None), out
    assert out["heavy"] == [], f"ailc {' '.join(args)} imported {out['heavy']}"


def test_the_probe_sees_numba_when_a_command_computes(tmp_path):
    """The check is not vacuous: ``ailc run`` compiles (or loads) the stepper, and the probe shows it."""
    args = ["run", str(CONFIGS / "paper.yaml"), "-o", str(tmp_path / "r.h5")]
    args += ["--set", "simulation.iterations=1", "--set", "simulation.T=0.01", "--set", "simulation.t_settle=0"]
    out = _imports_of(args, tmp_path)
    assert out["code"] in (0, None), out
    assert "numba" in out["heavy"]
