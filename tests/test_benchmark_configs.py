"""The benchmarks' configs stay valid (they are run by hand, so nothing else would notice them rot).

bench_kinds.py once failed after its run had started: the baselines' default gains were restricted to the
paper's arm (no gravity) and the benchmark turned gravity on. Building its configs compiles no stepper.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import bench_kinds

from ailc_cli.config.loader import check_runnable


@pytest.mark.parametrize("kind", bench_kinds.KINDS)
def test_every_kind_of_bench_kinds_gets_a_runnable_config_with_gravity_on(kind):
    cfg = check_runnable(bench_kinds.config(kind, 0.5))
    assert cfg.controller.kind == kind and cfg.plant.gravity == 9.81
    if kind in ("pd", "pd_ilc", "p_ilc"):  # B1's defaults, given explicitly
        assert cfg.controller.Kp == 100.0 and cfg.controller.Kd == [60.0, 20.0]
