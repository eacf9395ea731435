"""Plants and controllers are plug-ins: a kind defined here, in a test file, runs through the whole tool.

The issue's proof of the contracts (plants/base.py, controllers/base.py): a
damped pendulum plant and a PD controller with a dirty-derivative velocity
estimate are defined below, registered, and run by the library and the CLI
like the shipped kinds. Nothing in ailc_cli knows them. The closed loop is
checked against the same equations integrated by scipy's DOP853.
"""

from __future__ import annotations

from collections import namedtuple
from typing import Literal

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from ailc_cli import load_config, load_results, run_experiment, simulate_experiment
from ailc_cli.config.schema import ControllerConfig, PlantConfig
from ailc_cli.controllers import ControllerKind, ControllerSetup, SignalInfo, register_controller
from ailc_cli.jit import stage_block
from ailc_cli.plants import PlantKind, register_plant


# ------------------------------------------------------------------ the plant
class Pendulum(PlantConfig):
    """A damped pendulum: m l^2 q'' + b q' + m g l sin q = tau."""

    kind: Literal["test_pendulum"] = "test_pendulum"
    m: float = 1.5
    l: float = 0.7
    b: float = 0.3
    g: float = 9.81

    @property
    def n_joints(self) -> int:
        return 1


@stage_block
def pendulum_forward(q, qd, tau, p, work, qdd):
    """q'' of the pendulum."""
    m, l, b, g = p[0], p[1], p[2], p[3]
    qdd[0] = (tau[0] - b * qd[0] - m * g * l * np.sin(q[0])) / (m * l * l)


@stage_block
def pendulum_inverse(q, qd, qdd, p, work, tau):
    """tau of the pendulum."""
    m, l, b, g = p[0], p[1], p[2], p[3]
    tau[0] = m * l * l * qdd[0] + b * qd[0] + m * g * l * np.sin(q[0])


PENDULUM = register_plant(
    PlantKind(
        name="test_pendulum",
        config=Pendulum,
        parameters=lambda c: np.array([c.m, c.l, c.b, c.g]),
        work_size=lambda c: 0,
        forward_dynamics=pendulum_forward,
        inverse_dynamics=pendulum_inverse,
    ),
    replace=True,
)


# ------------------------------------------------------------- the controller
class PDConfig(ControllerConfig):
    """u = kp e + kd (qd' - v_hat), v_hat = (y - z) / tf, z' = v_hat (dirty derivative of the measured y)."""

    kind: Literal["test_pd"] = "test_pd"
    kp: float = 40.0
    kd: float = 8.0
    tf: float = 0.01


PDParams = namedtuple("PDParams", ["n", "iz", "ts_qd", "ts_qd_dot", "rec", "kp", "kd", "inv_tf"])
PDWork = namedtuple("PDWork", ["v_hat"])


def pd_build(cfg, base, *, dt, profile_dt, aligned=np.zeros, fuse=True):
    n, c = cfg.n_joints, cfg.controller
    P = PDParams(n, base.state, base.reference, base.reference + n, base.record, float(c.kp), float(c.kd), 1.0 / c.tf)
    return ControllerSetup(
        params=P,
        arrays=(np.zeros(1),),
        work=PDWork(aligned(n)),
        n_states=n,
        n_time_signals=0,
        signals=(SignalInfo("v_hat", n, "dirty-derivative velocity estimate", "rad/s"),),
    )


@stage_block
def pd_time_signals(t, CP, CA, CW, carry_prev, ts):
    """Nothing depends on time only."""
    return


@stage_block
def pd_rhs(ts, y, x, CP, CA, CW, dx, u, rk_stage, rk_coef, x_base, ksum, xs_next):
    """PD on the measured position and the filtered velocity."""
    for i in range(CP.n):
        v = (y[i] - x[CP.iz + i]) * CP.inv_tf
        CW.v_hat[i] = v
        dx[CP.iz + i] = v
        u[i] = CP.kp * (ts[CP.ts_qd + i] - y[i]) + CP.kd * (ts[CP.ts_qd_dot + i] - v)


@stage_block
def pd_record(k, x, CP, CA, CW, row):
    """v_hat into its column."""
    for i in range(CP.n):
        row[CP.rec + i] = CW.v_hat[i]


@stage_block
def pd_record_carry(x, CP, CA, CW, row):
    """A PD controller carries nothing."""
    return


@stage_block
def pd_fused_start(CP):
    """No fused states."""
    return -1


def pd_initial_state(setup, j, x0, y0, e0, carry_prev):
    """z(0) = y(0): no derivative kick."""
    P = setup.params
    x0[P.iz : P.iz + P.n] = y0


TEST_PD = register_controller(
    ControllerKind(
        name="test_pd",
        config=PDConfig,
        build=pd_build,
        time_signals=pd_time_signals,
        rhs=pd_rhs,
        record=pd_record,
        record_carry=pd_record_carry,
        fused_start=pd_fused_start,
        initial_state=pd_initial_state,
        initial_carry=lambda setup, n_profile: np.zeros((n_profile, 0)),
        hand_over=lambda setup, c: c,
        carry_arrays=lambda setup, rows: {},
        carry_from_arrays=lambda setup, arrays: np.zeros((0, 0)),
        metrics=lambda setup, time, signals, carry_T, x_final, sim: {},
    ),
    replace=True,
)


def _config(**sim):
    data = {
        "name": "pendulum-pd",
        "plant": {"kind": "test_pendulum"},
        "controller": {"kind": "test_pd"},
        "reference": {"amplitude": 0.5, "frequency": 2.0},
        "initial_conditions": {"positions": [[0.2], [-0.1]]},
        "simulation": {"T": 2.0, "dt": 1e-4, "record_dt": 1e-3, "iterations": 2, "t_settle": 1.0, **sim},
    }
    return load_config(None, data=data)


def test_a_test_defined_plant_and_controller_run_and_match_scipy():
    cfg = _config()
    out = simulate_experiment(cfg)
    assert out.status == "complete" and len(out.iterations) == 2
    p = np.array([1.5, 0.7, 0.3, 9.81])
    kp, kd, tf = 40.0, 8.0, 0.01

    def f(t, s):  # the same closed loop, written independently in numpy
        q, qd, z = s
        ref, ref_d = 0.5 * np.sin(2 * t), 1.0 * np.cos(2 * t)
        v = (q - z) / tf
        u = kp * (ref - q) + kd * (ref_d - v)
        qdd = (u - p[2] * qd - p[0] * p[3] * p[1] * np.sin(q)) / (p[0] * p[1] ** 2)
        return [qd, qdd, v]

    time = out.setup.time
    for it, q0 in zip(out.iterations, (0.2, -0.1), strict=True):
        ref = solve_ivp(f, (0, 2.0), [q0, 0.0, q0], method="DOP853", rtol=1e-11, atol=1e-12, t_eval=time)
        assert ref.success
        np.testing.assert_allclose(it.signals["q"][:, 0], ref.y[0], rtol=0, atol=1e-8)
        np.testing.assert_allclose(it.signals["e"][:, 0], 0.5 * np.sin(2 * time) - ref.y[0], rtol=0, atol=1e-8)
        assert np.ptp(it.signals["q"]) > 0.5  # it moved: the comparison is not vacuous
        # the kind's own signal is recorded, the paper controller's are absent, not zero-filled
        assert "v_hat" in it.signals and "ephi" not in it.signals and it.carry_T == {}
        assert set(it.metrics) == {"sup_abs_e", "rms_e", "sup_abs_e_settled", "sup_abs_u", "l2_u"}


def test_a_test_defined_kind_writes_a_results_file_and_the_cli_reads_it(tmp_path):
    cfg = _config(iterations=2, T=0.5, t_settle=0.2)
    path = tmp_path / "pd.h5"
    summary = run_experiment(cfg, path)
    assert summary.status == "complete"
    data = load_results(path)
    assert data.status == "complete" and data.iterations == 2
    assert "v_hat" in data.signals and "ephi" not in data.signals
    assert "sup_abs_e_settled" in data.metrics and "sup_abs_ephi" not in data.metrics
    np.testing.assert_array_equal(data.metrics["sup_abs_e"], summary.metrics["sup_abs_e"])


def test_unknown_kinds_are_clean_config_errors():
    from ailc_cli.errors import ConfigError

    with pytest.raises(ConfigError, match=r"plant.*unknown plant kind 'nope'.*two_link_planar"):
        load_config(None, data={"plant": {"kind": "nope"}})
    with pytest.raises(ConfigError, match=r"controller.*unknown controller kind 'nope'.*ailc_ffnn"):
        load_config(None, data={"controller": {"kind": "nope"}})
    with pytest.raises(ConfigError, match=r"plant\.zz.*unknown key"):
        load_config(None, data={"plant": {"kind": "test_pendulum", "zz": 1}})
