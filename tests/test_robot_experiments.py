"""The shipped robot experiments, configs/puma560.yaml, planar3.yaml, panda.yaml and ur5.yaml, end to end.

Each config is run on a short horizon through the real engine and writer
(:func:`ailc_cli.run_experiment`), and the learned network is checked against
something independent of the controller: the inverse dynamics of the robot.
The controller turns ``v`` into torque through ``L(s) / F(tau s)`` (spec 5,
6); with ``tau`` far below the arm's time scales that is ``u ~ v' + l0 v``.
Once the trial has settled, the torque the arm needs to follow the
reference is ``rne(qd, qd', qd'')`` (spec 1, gravity included), computed by
the plant's numpy verbs, which tests/test_serial_dh.py checks against
robotics-toolbox-python (the Panda's and the UR5's, the ``urdf`` kind's, tests/test_urdf.py checks
against Pinocchio). So the network's share of the torque,
``fnn' + l0 fnn``, must match ``rne`` along the reference if the network,
not the robust term, carries the arm.

The full claim (10 iterations of T = 10 s, the settled error per joint of
iteration 1 against the best iteration) takes minutes; docs/robots.md,
section "The paper's controller on these robots", gives the command and the
measured numbers.

Cost: with the compiled steppers in the cache (~/.cache/ailc/steppers) each
test takes a few seconds; a cold cache compiles the planar, the serial_dh and
the urdf stepper once each (about 2.5 min of CPU each; the Panda and the UR5
share the urdf one, issue 19).
"""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from ailc_cli import load_config, load_results, run_experiment
from ailc_cli.cli import app
from ailc_cli.plants import build

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"

# name -> (overrides for a short run, time from which the trial has settled)
SHORT = {
    "planar3": (["simulation.T=2.0", "simulation.t_settle=1.0", "simulation.iterations=2"], 1.0),
    "puma560": (["simulation.T=2.0", "simulation.t_settle=1.25", "simulation.iterations=2"], 1.25),
    # issue 23: the URDF arms, two iterations each (their steppers are the urdf kind's, shared by both arms)
    "panda": (["simulation.T=2.0", "simulation.t_settle=1.25", "simulation.iterations=2"], 1.25),
    "ur5": (["simulation.T=2.0", "simulation.t_settle=1.25", "simulation.iterations=2"], 1.25),
}
JOINTS = {"planar3": 3, "puma560": 6, "panda": 7, "ur5": 6}
KINDS = {"planar3": "planar", "puma560": "serial_dh", "panda": "urdf", "ur5": "urdf"}


@pytest.fixture(scope="module", params=sorted(SHORT))
def short_run(request, tmp_path_factory):
    """(name, config, results path) of the config run on its short horizon."""
    name = request.param
    overrides, _ = SHORT[name]
    cfg = load_config(CONFIGS / f"{name}.yaml", overrides)
    path = tmp_path_factory.mktemp(name) / f"{name}.h5"
    summary = run_experiment(cfg, path)
    assert summary.status == "complete", summary.message
    return name, cfg, path


@pytest.mark.slow
def test_config_runs_end_to_end(short_run):
    name, cfg, path = short_run
    res = load_results(path)
    assert res.status == "complete"
    assert cfg.n_joints == JOINTS[name]
    es = np.asarray(res.metrics["sup_abs_e_settled"])
    assert es.shape == (2, JOINTS[name])
    assert np.isfinite(es).all()
    # the arm follows the reference under gravity: settled errors of milliradians, not a sagging arm
    assert es.max() < 5e-3, es


@pytest.mark.slow
def test_network_carries_the_inverse_dynamics(short_run):
    """fnn' + l0 fnn matches rne(qd, qd', qd'') to 5 % (RMS, settled part) on every loaded joint."""
    name, cfg, path = short_run
    robot = build(cfg.plant)
    with h5py.File(path, "r", locking=False) as f:
        t = f["time"][:]
        qd, qd1, qd2 = (f[f"reference/{k}"][:] for k in ("qd", "qd_dot", "qd_ddot"))
        fnn = f["signals/fnn"][-1]
    need = robot.rne(qd, qd1, qd2)
    given = cfg.controller.l0 * fnn + np.gradient(fnn, t, axis=0)
    sel = t >= SHORT[name][1]
    rms_need = np.sqrt(np.mean(need[sel] ** 2, axis=0))
    rms_err = np.sqrt(np.mean((given[sel] - need[sel]) ** 2, axis=0))
    loaded = rms_need > 0.02 * rms_need.max()  # Puma's wrist needs ~0.04 N m: compare it absolutely
    assert (rms_err[loaded] < 0.05 * rms_need[loaded]).all(), (rms_err, rms_need)
    assert (rms_err < 0.05 * rms_need.max()).all(), (rms_err, rms_need)
    # the loaded joints need real torque (gravity), so a network that carried nothing would fail above
    assert (rms_need[loaded] > 0.5).all()


@pytest.mark.parametrize("name", sorted(SHORT))
def test_validate_resolves_the_robot_file(name):
    """``ailc validate`` reads ``plant: {from: ...}`` as ``ailc run`` does (it used to refuse the key)."""
    r = CliRunner().invoke(app, ["validate", str(CONFIGS / f"{name}.yaml")])
    assert r.exit_code == 0, r.output
    assert f"{KINDS[name]}, {JOINTS[name]} joints" in r.output
    assert "matching condition:      holds" in r.output


@pytest.mark.parametrize("name", ["panda", "ur5"])
def test_the_urdf_experiments_stay_well_inside_the_joint_limits(name):
    """Issue 23: the reference over the whole trial and every iteration's initial position lie inside the URDF's
    position limits, with 0.3 rad to spare (the Panda's fourth joint cannot reach 0; its limits are
    [-3.0718, -0.0698])."""
    cfg = load_config(CONFIGS / f"{name}.yaml")
    tree = cfg.plant.tree
    lo, hi = np.asarray(tree.lower), np.asarray(tree.upper)
    assert np.isfinite(lo).all() and np.isfinite(hi).all()  # both arms' joints are all bounded
    t = np.linspace(0.0, cfg.simulation.T, 4001)
    # the shipped reference, written out (docs/configs.md): qd_i = offset_i + amplitude sin(frequency t + phase)
    ref = cfg.reference
    assert ref.kind == "sinusoid"
    qd = np.asarray(ref.offset)[None, :] + ref.amplitude * np.sin(ref.frequency * t + ref.phase)[:, None]
    q0 = np.asarray(cfg.initial_conditions.positions, dtype=float)
    for q in (qd, q0):
        assert (q > lo + 0.3).all() and (q < hi - 0.3).all(), (q.min(axis=0), q.max(axis=0), lo, hi)
    if name == "panda":
        assert hi[3] == pytest.approx(-0.0698) and lo[3] == pytest.approx(-3.0718)
