"""The step-convergence study on real runs (issue 12).

- a smooth loop converges at RK4's order, and Richardson extrapolation
  predicts the next finer level;
- the dead zone's kink at |ea| = phi lowers the order to about 1, and the
  level-to-level differences grow at the crossings of that kink (the cause);
- the paper's sign case: the study runs, stores its verdicts, and the CLI,
  the report and resume (level by level, bit-identical) do what they promise.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import CONFIGS

from ailc_cli import load_config, load_results
from ailc_cli.convergence import VERDICTS, load_convergence, run_study
from ailc_cli.convergence.levels import levels_dir
from ailc_cli.convergence.study import level_state

SMOOTH = [
    "controller.robust.switching=tanh",
    "controller.robust.width=0.01",
    "initial_conditions.positions=[[0.0, 0.0]]",
    "initial_conditions.boundary_layer={width: [0.0, 0.0]}",
    "simulation.T=3.0",
    "simulation.t_settle=1.5",
    "simulation.iterations=2",
    "simulation.dt=1.0e-4",
]
KINK = [
    "controller.robust.switching=tanh",
    "controller.robust.width=1.0e-3",
    "simulation.T=2.0",
    "simulation.t_settle=1.0",
    "simulation.iterations=1",
]
SIGN = ["simulation.T=1.0", "simulation.t_settle=0.5", "simulation.iterations=2"]


def test_smooth_loop_converges_at_the_order_of_rk4(tmp_path):
    """tanh width 0.01, no boundary layer, q(0) = qd(0): order 4.3-4.6 at dt = 1e-4, 5e-5, 2.5e-5 (issue 12).

    A fourth level (1.25e-5) checks the extrapolation: the Richardson value of
    the first three levels is far closer to it than the third level is.
    """
    cfg = load_config(CONFIGS / "paper.yaml", SMOOTH)
    study = run_study(cfg, tmp_path / "smooth.h5", levels=4, ratio=2.0)
    assert study.complete
    conv = load_convergence(tmp_path / "smooth.h5")
    assert conv.info.dt == pytest.approx([1e-4, 5e-5, 2.5e-5, 1.25e-5])
    for name in ("l2_u", "sup_abs_u"):
        a = study.analyses[name]
        assert np.all((a.orders[0] > 4.0) & (a.orders[0] < 5.0)), (name, a.orders[0])  # measured 4.3-4.6
        assert np.all((a.orders[1] > 3.5) & (a.orders[1] < 5.5)), (name, a.orders[1])
        assert np.all(conv.metrics[name].verdict == "converged")
        v = a.values
        from ailc_cli.convergence.richardson import triple

        first = triple(v[0], v[1], v[2], 2.0, 0.02)
        assert np.all(np.abs(first.f_ext - v[3]) < 0.25 * np.abs(v[2] - v[3])), name
        # the band of the third level holds the fourth (closer to the limit)
        assert np.all(np.abs(v[3] - v[2]) <= first.gci * np.abs(v[2]))
    for name, a in study.analyses.items():
        if name in ("l2_u", "sup_abs_u"):
            continue
        rel = np.abs(a.finest.e32) / np.maximum(np.abs(a.values[-1]), 1e-300)
        assert np.all(rel < 1e-8), (name, rel.max())  # already at round-off (measured <= 4e-10)


def _crossing_share(sig_coarse, sig_fine, ephi_fine, joint):
    """Share of the growth of |q_coarse - q_fine| within one record sample of a crossing of |ea| = phi."""
    inside = ephi_fine[:, joint] == 0.0
    cross = np.flatnonzero(inside[1:] != inside[:-1]) + 1
    near = np.zeros(inside.shape, dtype=bool)
    for c in cross:
        near[max(c - 1, 0) : c + 2] = True
    dq = np.abs(sig_coarse[:, joint] - sig_fine[:, joint])
    growth = np.clip(np.diff(dq), 0.0, None)
    return cross.size, float(growth[near[1:]].sum() / growth.sum()), float(near.mean())


def test_the_dead_zone_kink_lowers_the_order_and_the_study_says_so(tmp_path):
    """Paper case, tanh width 1e-3, default boundary layer: joint 2's l2_u and int_ephi_sq have order ~1.

    Cause: the dead zone ephi = ea - phi sat(ea/phi) has a kink at |ea| = phi,
    and u = (L(s)/F(tau s)) v differentiates v, so each crossing puts a
    near-jump into u that a step resolves only to O(dt). Evidence: (1) the
    difference between levels grows at the crossings (> 80 % of its growth
    within one record sample of one, in 0.5 % of the samples); (2) the same
    loop without a layer (width 0, q(0) = qd(0)) converges at order 4.
    """
    cfg = load_config(CONFIGS / "paper.yaml", KINK)
    study = run_study(cfg, tmp_path / "kink.h5", levels=4)
    for name in ("l2_u", "int_ephi_sq"):
        orders = study.analyses[name].orders[:, 0, 1]  # triples, iteration 1, joint 2
        assert np.all((orders > 0.5) & (orders < 1.8)), (name, orders)  # measured 0.97-1.43
    assert np.ptp(study.analyses["l2_u"].orders[:, 0, 1]) > 0.2  # non-monotone: the order does not settle
    stored = load_convergence(tmp_path / "kink.h5")
    np.testing.assert_array_equal(stored.metrics["l2_u"].orders, study.analyses["l2_u"].orders)

    runs = [load_results(lv.path).signals for lv in study.levels]
    for k in range(len(runs) - 1):
        n_cross, share, fraction = _crossing_share(runs[k]["q"][0], runs[k + 1]["q"][0], runs[-1]["ephi"][0], 1)
        assert n_cross >= 2 and fraction < 0.02
        assert share > 0.8, (k, share)  # measured 0.94-0.96

    smooth = load_config(
        CONFIGS / "paper.yaml",
        [*KINK, "initial_conditions.boundary_layer={width: [0.0, 0.0]}", "initial_conditions.positions=[[0.0, 0.0]]"],
    )
    ctrl = run_study(smooth, tmp_path / "nolayer.h5", levels=3)
    p = ctrl.analyses["l2_u"].finest.p
    assert np.all((p > 3.5) & (p < 5.0)), p  # measured 4.1-4.2


@pytest.fixture(scope="module")
def sign_study(tmp_path_factory):
    out = tmp_path_factory.mktemp("sign") / "sign.h5"
    cfg = load_config(CONFIGS / "paper.yaml", SIGN)
    return cfg, out, run_study(cfg, out)


def test_sign_case_study_stores_every_level_and_the_finest_signals(sign_study):
    cfg, out, study = sign_study
    conv = load_convergence(out)
    data = load_results(out)
    finest = load_results(study.levels[-1].path)
    assert data.attrs["config_sha256"] == study.levels[0].sha256  # the study's own config (its dt)
    assert data.attrs["dt"] == pytest.approx(cfg.simulation.dt / 4)
    for name in ("q", "u", "ephi"):
        np.testing.assert_array_equal(data.signals[name], finest.signals[name])
    assert set(conv.metrics) == {k for k in data.metrics if k != "wall_time"}
    for k, lv in enumerate(study.levels):
        lm = load_results(lv.path).metrics
        for name, m in conv.metrics.items():
            np.testing.assert_array_equal(m.values[k], lm[name])
    for m in conv.metrics.values():
        assert set(np.unique(m.verdict.astype(str))) <= set(VERDICTS) - {"missing"}
        assert m.orders.shape == (1, *m.p.shape)
    # the sliding mode's ephi metrics are not all converged, and the study says so
    assert "int_ephi_sq" in conv.not_converged()


def test_study_resumes_level_by_level_bit_identically(sign_study, tmp_path):
    cfg, _, reference = sign_study
    out = tmp_path / "r.h5"

    def stop(level, it):
        if level.index == 1 and it.j == 1:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_study(cfg, out, on_iteration=stop)
    lv = reference.levels
    from ailc_cli.convergence.levels import study_levels

    mine = study_levels(cfg, out, 3, 2.0)
    assert [level_state(x) for x in mine] == ["finished", "resumable", "missing"]
    assert not out.exists()  # only a finished study makes the output
    assert load_results(mine[1].path).status == "interrupted"
    with pytest.raises(Exception, match="already on disk"):
        run_study(cfg, out)
    again = run_study(cfg, out, resume=True)
    assert again.reused == [0] and "resumed_utc" in load_results(mine[1].path).attrs
    a, b = load_convergence(out), load_convergence(lv[-1].path.parent.parent / "sign.h5")
    for name in a.metrics:
        np.testing.assert_array_equal(a.metrics[name].values, b.metrics[name].values)
        np.testing.assert_array_equal(a.metrics[name].verdict, b.metrics[name].verdict)
    with pytest.raises(Exception, match="already complete"):
        run_study(cfg, out, resume=True)
    assert levels_dir(out).is_dir()


def test_levels_in_parallel_processes_match_the_serial_study(sign_study, tmp_path):
    cfg, out, _ = sign_study
    par = run_study(cfg, tmp_path / "p.h5", workers=2)
    assert par.complete
    a, b = load_convergence(tmp_path / "p.h5"), load_convergence(out)
    for name in a.metrics:
        np.testing.assert_array_equal(a.metrics[name].values, b.metrics[name].values)


def test_a_study_killed_mid_level_resumes_to_the_same_numbers(sign_study, tmp_path):
    """kill -9 while level 1 runs (after its first iteration), then --resume: the same study, bit for bit."""
    import os
    import signal
    import subprocess
    import sys
    import time

    import h5py

    cfg, ref_out, _ = sign_study
    out = tmp_path / "k.h5"
    args = [
        sys.executable,
        "-m",
        "ailc_cli.cli",
        "run",
        str(CONFIGS / "paper.yaml"),
        "--converge",
        "--workers",
        "1",
        "-o",
        str(out),
    ] + [a for s in SIGN for a in ("--set", s)]
    level1 = levels_dir(out) / "level-1.h5"
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline and proc.poll() is None:
            try:
                with h5py.File(level1, "r", locking=False) as f:
                    if int(f.attrs.get("iterations_completed", 0)) >= 1:
                        break
            except (OSError, KeyError):
                pass
            time.sleep(0.05)
        assert proc.poll() is None, "the study ended before it could be killed"
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert not out.exists()
    with h5py.File(level1, "r", locking=False) as f:
        assert f.attrs["status"] == "running" and int(f.attrs["iterations_completed"]) >= 1
    done = subprocess.run(args + ["--resume"], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "finished earlier, reused" in done.stdout
    a, b = load_convergence(out), load_convergence(ref_out)
    for name in b.metrics:
        np.testing.assert_array_equal(a.metrics[name].values, b.metrics[name].values)


def test_sigterm_to_a_parallel_study_marks_the_running_levels_interrupted(tmp_path):
    """SIGTERM to the coordinator of a --workers 2 study: exit 130, no level file left 'running', resume completes."""
    import os
    import signal
    import subprocess
    import sys
    import time

    import h5py

    out = tmp_path / "t.h5"
    sets = ["simulation.T=2.0", "simulation.t_settle=1.0", "simulation.iterations=4"]
    args = [
        sys.executable,
        "-m",
        "ailc_cli.cli",
        "run",
        str(CONFIGS / "paper.yaml"),
        "--converge",
        "--workers",
        "2",
        "-o",
        str(out),
    ] + [a for s in sets for a in ("--set", s)]
    finest = levels_dir(out) / "level-2.h5"
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline and proc.poll() is None:
            try:
                with h5py.File(finest, "r", locking=False) as f:
                    if int(f.attrs.get("iterations_completed", 0)) >= 1:
                        break
            except (OSError, KeyError):
                pass
            time.sleep(0.05)
        assert proc.poll() is None, "the study ended before the signal"
        os.kill(proc.pid, signal.SIGTERM)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    assert "--resume" in err
    statuses = []
    for k in range(3):
        p = levels_dir(out) / f"level-{k}.h5"
        if p.exists():
            with h5py.File(p, "r", locking=False) as f:
                statuses.append(str(f.attrs["status"]))
    assert "running" not in statuses and "interrupted" in statuses, statuses
    done = subprocess.run(args + ["--resume"], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout + done.stderr
    assert load_convergence(out).info.complete
