"""The benchmarks' configs stay valid (they are run by hand, so nothing else would notice them rot).

bench_kinds.py once failed after its run had started: the baselines' default gains were restricted to the
paper's arm (no gravity) and the benchmark turned gravity on. Building its configs compiles no stepper.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import bench_instructions
import bench_kinds
from conftest import CONFIGS

from ailc_cli.config.loader import check_runnable, load_config


@pytest.mark.parametrize("kind", bench_kinds.KINDS)
def test_every_kind_of_bench_kinds_gets_a_runnable_config_with_gravity_on(kind):
    cfg = check_runnable(bench_kinds.config(kind, 0.5))
    assert cfg.controller.kind == kind and cfg.plant.gravity == 9.81
    if kind in ("pd", "pd_ilc", "p_ilc"):  # B1's defaults, given explicitly
        assert cfg.controller.Kp == 100.0 and cfg.controller.Kd == [60.0, 20.0]


@pytest.mark.parametrize("case", sorted(bench_instructions.CASES))
def test_bench_instructions_cases_are_runnable_at_both_horizons(case):
    sets, t1, t2 = bench_instructions.CASES[case]
    assert 0 < t1 < t2
    for T in (t1, t2):
        cfg = check_runnable(
            load_config(CONFIGS / "paper.yaml", [*sets, f"simulation.T={T}", "simulation.iterations=1"])
        )
        assert cfg.simulation.T == T and cfg.simulation.t_settle < T


def test_bench_instructions_without_valgrind_says_how_to_get_it(monkeypatch, capsys):
    monkeypatch.setattr(bench_instructions.shutil, "which", lambda name: None)
    monkeypatch.setattr(sys, "argv", ["bench_instructions.py"])
    assert bench_instructions.main() == 2
    assert "apt install valgrind" in capsys.readouterr().out
