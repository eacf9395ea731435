"""The benchmarks' configs stay valid (they are run by hand, so nothing else would notice them rot).

bench_kinds.py once failed after its run had started: the baselines' default gains were restricted to the
paper's arm (no gravity) and the benchmark turned gravity on. Building its configs compiles no stepper.
bench_dynamics.py keeps the articulated-body variant of serial_dh that it times; it reads serial_dh's
parameter array, so a change of that layout would break it unnoticed; so does its articulated-body variant of
the tree dynamics (issue 19) with the tree's. Checking them interpreted compiles nothing.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import bench_dynamics
import bench_instructions
import bench_kinds
import numpy as np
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


def test_bench_dynamics_articulated_body_variant_is_the_puma_560s_forward_dynamics(monkeypatch):
    pytest.importorskip("roboticstoolbox")  # the reference: the toolbox's DHRobot of the same table
    plant = load_config(CONFIGS / "puma560.yaml").plant
    p = bench_dynamics.PLANTS["serial_dh"].parameters(plant)
    # interpreted, so that nothing is compiled: the variant's own block too
    monkeypatch.setattr(bench_dynamics, "_spatial_inertia", bench_dynamics._spatial_inertia.py_func)
    rng = np.random.default_rng(3)
    for _ in range(3):
        q, qd, tau = rng.uniform(-1, 1, 6), rng.uniform(-1, 1, 6), rng.uniform(-10, 10, 6)
        qdd = np.zeros(6)
        bench_dynamics.aba_forward_dynamics.py_func(q, qd, tau, p, np.zeros(bench_dynamics.aba_work_size(6)), qdd)
        ref = bench_dynamics.toolbox_robot(plant).accel(q, qd, tau)
        assert np.max(np.abs(qdd - ref)) <= 1e-10 * np.max(np.abs(ref))


def test_bench_dynamics_tree_articulated_body_variant_is_pinocchios_aba(monkeypatch):
    """The tree variant on the Panda with its two prismatic fingers (a branch), against ``pin.aba``."""
    pin = pytest.importorskip("pinocchio")
    from ailc_cli.plants import tree
    from tests.tree_oracle import from_pinocchio, reduced_urdf_model

    model = reduced_urdf_model(Path(__file__).resolve().parents[1] / "configs" / "robots" / "panda.urdf")
    panda = from_pinocchio(model)
    n = panda.n_joints
    p, data = tree.parameters(panda), model.createData()
    # interpreted, so that nothing is compiled: the variant's own block too
    monkeypatch.setattr(bench_dynamics, "_tree_s6", bench_dynamics._tree_s6.py_func)
    rng = np.random.default_rng(4)
    for _ in range(2):
        q, qd, tau = rng.uniform(-1, 1, n) * 0.5, rng.uniform(-1, 1, n), rng.uniform(-10, 10, n)
        qdd = np.zeros(n)
        bench_dynamics.tree_aba_forward_dynamics.py_func(
            q, qd, tau, p, np.zeros(bench_dynamics.tree_aba_work_size(n)), qdd
        )
        ref = pin.aba(model, data, q, qd, tau)
        assert np.max(np.abs(qdd - ref)) <= 1e-10 * np.max(np.abs(ref))
