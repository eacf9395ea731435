"""Plants and controllers are plug-ins: a kind defined here, in a test file, runs through the whole tool.

The issue's proof of the contracts (plants/base.py, controllers/base.py): a
damped pendulum plant and a PD controller with a dirty-derivative velocity
estimate are defined below, registered, and run by the library like the
shipped kinds; the CLI (in this process, through typer's runner) reports the
results file they make. Nothing in ailc_cli knows them. The closed loop is
checked against the same equations integrated by scipy's DOP853. A kind in a
file of one's own, named by a config's ``plugins:`` and run by the CLI in
processes of its own (and sweep workers), is ``tests/test_own_kinds.py``.

The PD controller is the contract's smallest complete kind: a config block,
``build`` and one compiled ``rhs`` (and an initial state), everything else
the engine's defaults. Its block, between the two marker comments, is what
``docs/extending.md`` shows, and a test holds it to 35 lines. A second kind,
a P-type ILC, uses the optional parts: time signals, recorded signals, a
carry handed between trials, metrics of its own and a headline.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from collections import namedtuple
from pathlib import Path
from typing import Literal

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from ailc_cli import load_config, load_results, run_experiment, simulate_experiment
from ailc_cli.config.schema import ControllerConfig, PlantConfig
from ailc_cli.controllers import CarryInfo, ControllerKind, ControllerSetup, SignalInfo, register_controller
from ailc_cli.controllers.profile import profile_at
from ailc_cli.jit import stage_block
from ailc_cli.metrics import MetricInfo
from ailc_cli.plants import PlantKind, register_plant

HERE = Path(__file__)
DOCS = HERE.resolve().parents[1] / "docs" / "extending.md"
BEGIN, END = "# --- begin: the PD controller of docs/extending.md", "# --- end: the PD controller"
MAX_LINES = 35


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
# --- begin: the PD controller of docs/extending.md
class PDConfig(ControllerConfig):
    """u = kp e + kd (qd' - v) with v = (y - z) / tf, z' = v: a dirty derivative of the measured y."""

    kind: Literal["test_pd"] = "test_pd"
    kp: float = 40.0
    kd: float = 8.0
    tf: float = 0.01


PDParams = namedtuple("PDParams", ["n", "iz", "kp", "kd", "tf"])


def pd_build(cfg, base, **_):
    """Its n states z start at base.state."""
    c, n = cfg.controller, cfg.n_joints
    return ControllerSetup(PDParams(n, base.state, c.kp, c.kd, c.tf), n_states=n)


@stage_block
def pd_rhs(ts, y, x, CP, CA, CW, dx, u):
    """The reference opens ts: qd_i = ts[i], qd'_i = ts[n + i]. y: measured positions. z_i = x[iz + i]."""
    for i in range(CP.n):
        v = (y[i] - x[CP.iz + i]) / CP.tf
        dx[CP.iz + i] = v
        u[i] = CP.kp * (ts[i] - y[i]) + CP.kd * (ts[CP.n + i] - v)


def pd_start(setup, j, x0, y0, e0, carry_prev):
    """z(0) = y(0): no derivative kick."""
    x0[setup.params.iz : setup.params.iz + len(y0)] = y0


TEST_PD = register_controller(ControllerKind("test_pd", PDConfig, pd_build, pd_rhs, initial_state=pd_start))
# --- end: the PD controller


# ------------------------------------------- a P-type ILC: the optional parts
class IlcConfig(ControllerConfig):
    """u = uff_j(t) + kp e, uff_(j+1) = uff_j + L e_j on the profile grid."""

    kind: Literal["test_ilc"] = "test_ilc"
    kp: float = 30.0
    L: float = 20.0


IlcParams = namedtuple("IlcParams", ["n", "ts_uff", "rec", "kp", "L", "inv_profile_dt"])
IlcWork = namedtuple("IlcWork", ["uff", "next"])


def ilc_build(cfg, base, *, profile_dt, aligned, **_):
    n, c = cfg.n_joints, cfg.controller
    P = IlcParams(n, base.time_signal, base.record, c.kp, c.L, 1.0 / profile_dt)
    return ControllerSetup(
        P,
        work=IlcWork(aligned(n), aligned(n)),
        n_time_signals=n,
        signals=(SignalInfo("uff", n, "learned feedforward the trial applied", "N m"),),
        carry=(CarryInfo("uff", (n,), "next trial's feedforward on the profile grid"),),
        reads_carry=True,
    )


@stage_block
def ilc_time_signals(t, CP, CA, CW, carry_prev, ts):
    """uff_j(t), the previous trial's profile at t."""
    profile_at(carry_prev, 0, CP.n, t, CP.inv_profile_dt, ts, CP.ts_uff)


@stage_block
def ilc_rhs(ts, y, x, CP, CA, CW, dx, u):
    """P feedback plus the learned feedforward; keeps uff and uff + L e for record and record_carry."""
    for i in range(CP.n):
        e = ts[i] - y[i]
        uff = ts[CP.ts_uff + i]
        CW.uff[i] = uff
        CW.next[i] = uff + CP.L * e
        u[i] = uff + CP.kp * e


@stage_block
def ilc_record(k, x, CP, CA, CW, row):
    for i in range(CP.n):
        row[CP.rec + i] = CW.uff[i]


@stage_block
def ilc_record_carry(x, CP, CA, CW, row):
    for i in range(CP.n):
        row[i] = CW.next[i]


TEST_ILC = register_controller(
    ControllerKind(
        "test_ilc",
        IlcConfig,
        ilc_build,
        ilc_rhs,
        time_signals=ilc_time_signals,
        record=ilc_record,
        record_carry=ilc_record_carry,
        metrics=lambda setup, time, signals, carry_T, x_final, sim: {
            "sup_abs_uff": np.max(np.abs(signals["uff"]), axis=0)
        },
        metric_info=(MetricInfo("sup_abs_uff", "sup_t |uff_ij(t)|, N m"),),
        headline="sup_abs_uff",
    ),
    replace=True,
)

ENGINE_SIGNALS = {"q", "q_dot", "e", "u"}
COMMON = {"sup_abs_e", "rms_e", "sup_abs_e_settled", "sup_abs_u", "l2_u"}


def _config(controller="test_pd", **sim):
    data = {
        "name": "pendulum-pd",
        "plant": {"kind": "test_pendulum"},
        "controller": {"kind": controller},
        "reference": {"amplitude": 0.5, "frequency": 2.0},
        "initial_conditions": {"positions": [[0.2], [-0.1]]},
        "simulation": {"T": 2.0, "dt": 1e-4, "record_dt": 1e-3, "iterations": 2, "t_settle": 1.0, **sim},
    }
    return load_config(None, data=data)


def _block(text: str) -> str:
    """The lines from the begin marker's next line through the end marker's previous one."""
    found = re.search(rf"^{re.escape(BEGIN)}\n(.*?)^{re.escape(END)}$", text, re.S | re.M)
    assert found, "the PD controller's markers are missing"
    return found.group(1)


def test_the_pd_controller_takes_at_most_35_lines_formatted_by_ruff():
    block = _block(HERE.read_text())
    lines = block.splitlines()
    assert lines[0].startswith("class PDConfig(") and lines[-1].startswith("TEST_PD = register_controller(")
    ruff = shutil.which("ruff") or str(Path(__import__("sys").executable).with_name("ruff"))
    if not Path(ruff).exists():
        pytest.skip("ruff is not installed")
    formatted = subprocess.run(
        [ruff, "format", "--config", str(DOCS.parents[1] / "pyproject.toml"), "--stdin-filename", "pd.py", "-"],
        input=block,
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    assert formatted == block  # as ruff formats it: the count is not won by long or joined lines
    assert len(lines) <= MAX_LINES, f"the PD controller takes {len(lines)} lines"


def test_the_docs_show_the_pd_controller_of_this_file():
    docs = DOCS.read_text()
    code = re.findall(r"```python\n(.*?)```", docs, re.S)
    assert any(_block(HERE.read_text()) in c for c in code), "docs/extending.md does not show the test's PD controller"
    assert f"{MAX_LINES} lines" in docs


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
        # the engine's defaults: no signals of its own (the paper controller's are absent, not zero-filled),
        # nothing carried, no metrics of its own
        assert set(it.signals) == ENGINE_SIGNALS and it.carry_T == {} and it.carry_profile == {}
        assert set(it.metrics) == COMMON
    assert TEST_PD.headline == "sup_abs_e_settled"


def test_a_test_defined_kind_writes_a_results_file_and_the_cli_reads_it(tmp_path):
    cfg = _config(iterations=2, T=0.5, t_settle=0.2)
    path = tmp_path / "pd.h5"
    summary = run_experiment(cfg, path)
    assert summary.status == "complete"
    data = load_results(path)
    assert data.status == "complete" and data.iterations == 2
    assert set(data.signals) == ENGINE_SIGNALS and "ephi" not in data.signals
    assert "sup_abs_e_settled" in data.metrics and "sup_abs_ephi" not in data.metrics
    np.testing.assert_array_equal(data.metrics["sup_abs_e"], summary.metrics["sup_abs_e"])
    from typer.testing import CliRunner

    from ailc_cli.cli import app

    result = CliRunner().invoke(app, ["report", str(path), "--table-only"])
    assert result.exit_code == 0, result.output
    settled = data.metrics["sup_abs_e_settled"]  # the table shows each iteration's settled error, as the file has it
    assert all(f"{v:.2e}" in result.output for v in settled[:, 0]), result.output


def test_the_optional_parts_of_the_contract_time_signals_record_carry_metrics(tmp_path):
    """The ILC's feedforward of trial 2 is trial 1's ``L e_1`` on the grid; it records, carries and reports it."""
    cfg = _config("test_ilc", T=1.0, t_settle=0.5, iterations=3)
    out = simulate_experiment(cfg)
    assert out.status == "complete"
    first, second, third = out.iterations
    np.testing.assert_array_equal(first.signals["uff"], 0.0)  # the default initial carry: zeros
    # record_dt = profile_dt: trial 2 reads trial 1's carry at the samples (to the rounding of t / profile_dt)
    np.testing.assert_allclose(second.signals["uff"], 20.0 * first.signals["e"], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(third.carry_profile["uff"], third.signals["uff"] + 20.0 * third.signals["e"])
    assert first.carry_T["uff"].shape == (1,) and first.carry_profile["uff"].shape == (1001, 1)
    assert set(first.metrics) == COMMON | {"sup_abs_uff"}
    assert np.max(np.abs(third.signals["e"] - first.signals["e"])) > 1e-3  # the feedforward acted
    # the file: its signal, its carry (the default carry_arrays, part by part) and its metric
    path = tmp_path / "ilc.h5"
    run_experiment(cfg, path)
    data = load_results(path)
    assert "uff" in data.signals and "sup_abs_uff" in data.metrics
    np.testing.assert_array_equal(
        data.metrics["sup_abs_uff"], np.stack([it.metrics["sup_abs_uff"] for it in out.iterations])
    )


def test_a_kind_needs_a_compiled_rhs_and_the_functions_its_setup_asks_for():
    with pytest.raises(ValueError, match="has no compiled rhs"):
        ControllerKind("test_none", PDConfig, pd_build)
    with pytest.raises(ValueError, match="not both"):
        ControllerKind("test_both", PDConfig, pd_build, pd_rhs, kernels="ailc_cli.controllers.baselines.kernel")
    # a setup that records a signal, but no record function: refused before anything compiles
    from ailc_cli.engine.layout import build_engine

    def noisy_build(cfg, base, **_):
        setup = pd_build(cfg, base)
        setup.signals = (SignalInfo("v", 1, "velocity"),)
        return setup

    register_controller(ControllerKind("test_pd", PDConfig, noisy_build, pd_rhs), replace=True)
    try:
        with pytest.raises(ValueError, match="defines no compiled record"):
            build_engine(_config())
    finally:
        register_controller(TEST_PD, replace=True)


def test_unknown_kinds_are_clean_config_errors():
    from ailc_cli.errors import ConfigError

    with pytest.raises(ConfigError, match=r"plant.*unknown plant kind 'nope'.*two_link_planar"):
        load_config(None, data={"plant": {"kind": "nope"}})
    with pytest.raises(ConfigError, match=r"controller.*unknown controller kind 'nope'.*ailc_ffnn"):
        load_config(None, data={"controller": {"kind": "nope"}})
    with pytest.raises(ConfigError, match=r"plant\.zz.*unknown key"):
        load_config(None, data={"plant": {"kind": "test_pendulum", "zz": 1}})
