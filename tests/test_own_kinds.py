"""Own kinds from the command line (issue 21): plugin files and modules named in a config, and entry points.

The shipped example ``examples/own_controller/`` (a PID controller in
``pid.py``, the paper's arm against a constant disturbance in ``pid.yaml``)
is copied to a temporary folder and used from there through the CLI:
``validate`` (which says it ran the plugin's code), ``run``, ``report``,
``export``, and a small ``sweep`` on the local pool and on ``dask-local``.
The physics: with a constant disturbance torque ``d`` PD holds the arm off
by ``-d / Kp`` (at rest ``Kp e + d = 0``), and the integral term removes
that error. A plant kind in a plugin file, named by a robot file, runs from
the CLI against scipy; an edited plugin changes the config hash and a resume
refuses; an installed package's entry point registers a kind; a plugin that
fails or registers nothing ends in exit 2 without a traceback.
"""

from __future__ import annotations

import inspect
import json
import re
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import h5py
import numpy as np
import pytest
from conftest import cli_output
from scipy.integrate import solve_ivp
from typer.testing import CliRunner

from ailc_cli import load_config, registry as registry_module, simulate_experiment
from ailc_cli.cli import app
from ailc_cli.config.loader import config_hash
from ailc_cli.config.plugins import digest
from ailc_cli.registry import CONTROLLERS, PluginError

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "own_controller"
TINY = ["simulation.T=0.2", "simulation.t_settle=0.1", "simulation.dt=2e-4", "simulation.record_dt=2e-3"]

runner = CliRunner()


def _sets(overrides):
    return [a for s in overrides for a in ("--set", s)]


def _invoke(*args):
    result = runner.invoke(app, [str(a) for a in args])
    return result, cli_output(result, collapse=True)


@pytest.fixture(scope="module")
def example(tmp_path_factory) -> Path:
    """A copy of examples/own_controller somewhere else on disk (one per module: its stepper compiles once)."""
    folder = tmp_path_factory.mktemp("anywhere") / "own_controller"
    shutil.copytree(EXAMPLE, folder)
    return folder


def test_the_example_stays_within_35_non_blank_lines():
    lines = [ln for ln in (EXAMPLE / "pid.py").read_text().splitlines() if ln.strip()]
    assert len(lines) <= 35, f"pid.py has {len(lines)} non-blank lines"


def test_validate_says_it_ran_the_plugins_code(example):
    result, text = _invoke("validate", example / "pid.yaml")
    assert result.exit_code == 0, text
    assert f"ran the code of the file {example / 'pid.py'}" in text
    assert "controller kind 'pid'" in text and "runnable" in text


def test_run_from_a_copy_records_the_plugin_and_report_and_export_load_it(example, tmp_path):
    out = tmp_path / "pid.h5"
    result, text = _invoke("run", example / "pid.yaml", *_sets(TINY), "-o", out)
    assert result.exit_code == 0, text
    with h5py.File(out, "r") as f:
        recorded = json.loads(f.attrs["plugins"])
        assert f.attrs["controller_kind"] == "pid"
        assert f.attrs["config_sha256"] == config_hash(load_config(example / "pid.yaml", TINY))
    assert recorded == [{"file": str(example / "pid.py"), "sha256": digest((example / "pid.py").read_bytes())}]
    result, text = _invoke("report", out, "--table-only")
    assert result.exit_code == 0 and "warning" not in text, text
    result, text = _invoke("export", out, "-f", "npz", "-o", tmp_path / "pid.npz")
    assert result.exit_code == 0 and "warning" not in text, text
    # the plugin file gone: report and export still read the numbers, and say so
    moved = tmp_path / "pid.py.away"
    shutil.move(example / "pid.py", moved)
    try:
        for args in (["report", out, "--table-only"], ["export", out, "-f", "npz", "-o", tmp_path / "again.npz"]):
            result, text = _invoke(*args)
            assert result.exit_code == 0, text
            assert f"warning: the plugin file '{example / 'pid.py'}' this results file was made with is gone" in text
    finally:
        shutil.move(moved, example / "pid.py")


def test_pid_removes_the_error_of_a_constant_disturbance_that_pd_leaves(example):
    """At rest, Kp e + d = 0 for PD (its error is -d / Kp); the integral of e drives PID's to zero."""
    sim = ["simulation.dt=2e-4", "simulation.record_dt=1e-2"]
    cfg = load_config(example / "pid.yaml", sim)
    d, kp = np.array(cfg.plant.disturbance.amplitude), cfg.controller.kp
    pid = simulate_experiment(cfg).iterations[0].signals["e"][-1]
    pd_cfg = load_config(example / "pid.yaml", [*sim, "controller.ki=0"])
    pd = simulate_experiment(pd_cfg).iterations[0].signals["e"][-1]
    np.testing.assert_allclose(pd, -d / kp, rtol=1e-3)  # ki = 0: the plugin's PD against the closed form
    # the shipped pd kind (a dirty derivative of the error, not of y): the same rest point
    shipped = load_config(
        example / "pid.yaml", [*sim, "controller.kind=pd", f"controller.Kp={kp}", "controller.Kd=100"]
    )
    np.testing.assert_allclose(simulate_experiment(shipped).iterations[0].signals["e"][-1], -d / kp, rtol=1e-3)
    assert np.all(np.abs(pid) < 1e-3 * np.abs(d / kp)), (pid, d / kp)


@pytest.mark.parametrize("executor", ["local", "dask-local"])
def test_a_small_sweep_of_the_example_on_workers(example, tmp_path, executor):
    if executor == "dask-local":
        pytest.importorskip("distributed")
    out = tmp_path / "sweep"
    args = ["sweep", example / "pid.yaml", *_sets(TINY), "--grid", "controller.ki=0,300", "-o", out]
    result, text = _invoke(*args, "--executor", executor, "--workers", "2")
    assert result.exit_code == 0, text
    files = sorted((out / "points").glob("*/*.h5"))
    assert len(files) == 2
    for f in files:
        with h5py.File(f, "r") as h:
            assert h.attrs["status"] == "complete" and h.attrs["controller_kind"] == "pid"
            assert json.loads(h.attrs["plugins"])[0]["file"] == str(example / "pid.py")
    if executor != "local":
        return
    # an edited plugin: the sweep's resume refuses (before anything runs), naming the file
    original = (example / "pid.py").read_bytes()
    try:
        (example / "pid.py").write_bytes(original + b"# an edit: other code\n")
        result, text = _invoke("sweep", "--resume", out)
        assert result.exit_code == 2, text
        assert "pid.py" in text and "changed since" in text and "Traceback" not in text
    finally:
        (example / "pid.py").write_bytes(original)


def test_run_converge_loads_the_plugin_in_its_level_workers(example, tmp_path):
    out = tmp_path / "study.h5"
    args = ["run", example / "pid.yaml", *_sets(TINY), "-o", out, "--converge", "--levels", "3", "--workers", "2"]
    result, text = _invoke(*args)
    assert result.exit_code in (0, 1), text  # 1: a verdict the tiny study may give; never 2 (a config error)
    levels = sorted(tmp_path.rglob("level-*.h5"))
    assert len(levels) == 3, text
    for f in levels:
        with h5py.File(f, "r") as h:
            assert h.attrs["status"] == "complete" and json.loads(h.attrs["plugins"])[0]["file"].endswith("pid.py")


def test_a_worker_without_the_plugin_file_loads_the_shipped_bytes(example, tmp_path):
    """A Dask task carries the plugin's bytes (PointTask.plugin_files): a worker without the path loads them."""
    src = tmp_path / "only_on_the_coordinator" / "pid.py"
    src.parent.mkdir()
    src.write_bytes((example / "pid.py").read_bytes().replace(b'"pid"', b'"pid_shipped"'))
    data = {"plugins": [str(src)], "controller": {"kind": "pid_shipped"}}
    cfg = load_config(None, data=data, check=False)
    from ailc_cli.config.plugins import shipped_files

    files = shipped_files(cfg.model_dump(mode="json")["plugins"])
    shutil.rmtree(src.parent)  # the worker's machine: no such folder
    code = (
        "import pickle, sys; from ailc_cli import load_config; from ailc_cli.config.loader import config_hash\n"
        "from ailc_cli.config.plugins import provide\n"
        "files, config, sha = pickle.load(sys.stdin.buffer)\n"
        "try:\n    load_config(data=config, check=False)\nexcept Exception as exc:\n    print('without:', exc)\n"
        "provide(files)\nprint('with:', config_hash(load_config(data=config, check=False)) == sha)\n"
    )
    import pickle

    payload = pickle.dumps((files, cfg.model_dump(mode="json"), config_hash(cfg)))
    env = {**__import__("os").environ, "AILC_CACHE_DIR": str(tmp_path / "cache")}
    out = subprocess.run([sys.executable, "-c", code], input=payload, capture_output=True, cwd=ROOT, env=env)
    text = out.stdout.decode() + out.stderr.decode()
    assert out.returncode == 0, text
    assert "without: plugins: cannot read the plugin file" in text and "with: True" in text
    assert list((tmp_path / "cache" / "plugins").rglob("pid.py")), "the shipped bytes were not written locally"


def test_an_edited_plugin_changes_the_hash_and_a_resume_refuses(example, tmp_path):
    folder = tmp_path / "edited"
    shutil.copytree(example, folder)
    cfg = folder / "pid.yaml"
    before = config_hash(load_config(cfg, TINY))
    out = tmp_path / "pid.h5"
    # the file's config hash is this config's: made by the run of the test above in another folder would do,
    # but a run here keeps the test on its own; only the file's header matters, so one tiny iteration
    result, text = _invoke("run", cfg, *_sets(TINY), "-o", out)
    assert result.exit_code == 0, text
    with (folder / "pid.py").open("a") as fh:
        fh.write("# an edit: other code\n")
    after = config_hash(load_config(cfg, TINY))
    assert after != before
    result, text = _invoke("run", cfg, *_sets([*TINY, "simulation.iterations=2"]), "-o", out, "--resume")
    assert result.exit_code == 2, text
    assert "pid.py" in text and "changed since" in text and "Traceback" not in text


def test_the_hash_covers_the_plugins_bytes_not_its_path(example, tmp_path):
    other = tmp_path / "elsewhere"
    shutil.copytree(example, other)
    assert config_hash(load_config(other / "pid.yaml")) == config_hash(load_config(example / "pid.yaml"))
    # a config without plugins hashes as before plugins existed: the key is left out of the payload
    plain = load_config(ROOT / "configs" / "pd.yaml")
    assert plain.plugins == [] and "plugins" not in json.dumps(plain.model_dump(exclude={"plugins"}))


PLANT_PLUGIN = '''
import numpy as np
from typing import Literal
from ailc_cli.config.schema import PlantConfig
from ailc_cli.jit import stage_block
from ailc_cli.plants import PlantKind, register_plant


class Spring(PlantConfig):
    """m q'' + c q' + k q = tau."""

    kind: Literal["my_spring"] = "my_spring"
    m: float = 2.0
    c: float = 0.5
    k: float = 30.0

    @property
    def n_joints(self):
        return 1


@stage_block
def forward(q, qd, tau, p, work, qdd):
    qdd[0] = (tau[0] - p[1] * qd[0] - p[2] * q[0]) / p[0]


@stage_block
def inverse(q, qd, qdd, p, work, tau):
    tau[0] = p[0] * qdd[0] + p[1] * qd[0] + p[2] * q[0]


register_plant(PlantKind("my_spring", Spring, lambda c: np.array([c.m, c.c, c.k]), lambda c: 0, forward, inverse))
'''


def test_a_plant_kind_in_a_plugin_file_named_by_a_robot_file_runs_from_the_cli(tmp_path):
    (tmp_path / "robots" / "code").mkdir(parents=True)
    (tmp_path / "robots" / "code" / "spring.py").write_text(PLANT_PLUGIN)
    # the robot file's plugins are relative to the robot file
    (tmp_path / "robots" / "spring.yaml").write_text("plugins: [code/spring.py]\nplant: {kind: my_spring, k: 40.0}\n")
    (tmp_path / "exp.yaml").write_text(
        textwrap.dedent(
            """
            name: spring
            plant: {from: robots/spring.yaml}
            reference: {kind: sinusoid, amplitude: 0.3, frequency: 3.0}
            initial_conditions: {positions: [[0.1]], then: repeat_last}
            controller: {kind: pd, Kp: 50.0, Kd: 5.0, velocity: measured}
            simulation: {T: 1.0, dt: 1.0e-4, record_dt: 1.0e-3, iterations: 1, t_settle: 0.5}
            """
        )
    )
    out = tmp_path / "spring.h5"
    result, text = _invoke("run", tmp_path / "exp.yaml", "-o", out)
    assert result.exit_code == 0, text
    m, c, k, kp, kd = 2.0, 0.5, 40.0, 50.0, 5.0

    def f(t, s):  # the same closed loop, independently
        q, qd = s
        u = kp * (0.3 * np.sin(3 * t) - q) + kd * (0.9 * np.cos(3 * t) - qd)
        return [qd, (u - c * qd - k * q) / m]

    with h5py.File(out, "r") as h:
        time = h["time"][:]
        q = h["signals/q"][0, :, 0]
        assert h.attrs["plant_kind"] == "my_spring"
        assert "spring.py" in json.loads(h.attrs["plugins"])[0]["file"]
    ref = solve_ivp(f, (0, 1.0), [0.1, 0.0], method="DOP853", rtol=1e-11, atol=1e-12, t_eval=time)
    np.testing.assert_allclose(q, ref.y[0], rtol=0, atol=1e-8)
    assert np.ptp(q) > 0.1  # it moved: the comparison is not vacuous


@pytest.mark.parametrize(
    ("body", "expected"),
    [
        ("import not_a_module_anywhere\n", "ModuleNotFoundError: No module named 'not_a_module_anywhere'"),
        ("x = 1\n", "registers no plant or controller kind"),
        ("raise RuntimeError('the lab PC is offline')\n", "RuntimeError: the lab PC is offline"),
    ],
)
def test_a_failing_plugin_ends_in_exit_2_naming_the_file_and_the_error(tmp_path, body, expected):
    (tmp_path / "bad.py").write_text(body)
    (tmp_path / "c.yaml").write_text("plugins: [bad.py]\ncontroller: {kind: pid}\n")
    result, text = _invoke("validate", tmp_path / "c.yaml")
    assert result.exit_code == 2, text
    assert str(tmp_path / "bad.py") in text and expected in text
    assert "Traceback" not in text and "ailc_cli" not in text


def test_a_missing_plugin_file_and_an_unknown_kind_say_what_to_do(tmp_path):
    (tmp_path / "c.yaml").write_text("plugins: [gone.py]\n")
    result, text = _invoke("validate", tmp_path / "c.yaml")
    assert result.exit_code == 2 and "gone.py" in text and "cannot read" in text, text
    (tmp_path / "d.yaml").write_text("controller: {kind: not_registered_anywhere}\n")
    result, text = _invoke("validate", tmp_path / "d.yaml")
    assert result.exit_code == 2 and "plugins:" in text, text


ENTRY_KIND = """
from ailc_cli.controllers import ControllerKind, register_controller
from ailc_cli.controllers.baselines.kind import PD
from ailc_cli.config.schema import ControllerConfig
from typing import Literal


class EpConfig(ControllerConfig):
    kind: Literal["ep_pd"] = "ep_pd"


KIND = ControllerKind("ep_pd", EpConfig, PD.build, kernels="ailc_cli.controllers.baselines.kernel")
"""


def test_an_installed_packages_entry_point_registers_its_kinds(tmp_path, monkeypatch):
    """A dist-info on sys.path stands for an installed package: its ailc.kinds entry point names a kind object."""
    (tmp_path / "ep_kinds_pkg.py").write_text(ENTRY_KIND)
    info = tmp_path / "ailc_ep_test-1.2.3.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: ailc-ep-test\nVersion: 1.2.3\n")
    (info / "entry_points.txt").write_text("[ailc.kinds]\nep_pd = ep_kinds_pkg:KIND\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(registry_module, "_DISCOVERED", None)
    try:
        kind = CONTROLLERS.get("ep_pd")
        assert kind.name == "ep_pd" and registry_module.origin_of("controller", "ep_pd").version == "1.2.3"
        data = {"controller": {"kind": "ep_pd"}}
        cfg = load_config(None, data=data, check=False)
        from ailc_cli.config.loader import _payload

        assert {"entry_point": "ep_pd", "distribution": "ailc-ep-test", "version": "1.2.3"} in _payload(cfg)["plugins"]
        assert "plugins" not in _payload(load_config(None, data={"controller": {"kind": "pd"}}, check=False))
    finally:
        CONTROLLERS.pop("ep_pd")
        sys.modules.pop("ep_kinds_pkg", None)


def test_a_config_without_plugins_runs_no_code_and_reads_no_entry_points():
    code = (
        "from ailc_cli import load_config; import ailc_cli.registry as r; import sys\n"
        "load_config('configs/pd.yaml')\n"
        "print(r._DISCOVERED is None, any(m.startswith('ailc_plugin_') for m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["True", "False"]


def test_a_module_plugin_is_recorded_by_name_and_version(tmp_path, monkeypatch):
    (tmp_path / "lab_kinds_mod.py").write_text(ENTRY_KIND.replace("ep_pd", "mod_pd") + "\nregister_controller(KIND)\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    try:
        cfg = load_config(None, data={"plugins": ["lab_kinds_mod"], "controller": {"kind": "mod_pd"}}, check=False)
        assert cfg.plugins[0].module == "lab_kinds_mod" and cfg.plugins[0].version is None
        from ailc_cli.config.loader import _payload

        assert _payload(cfg)["plugins"] == [{"module": "lab_kinds_mod", "version": None}]
        with pytest.raises(PluginError, match="resolved with version 9.9"):
            load_config(None, data={"plugins": [{"module": "lab_kinds_mod", "version": "9.9"}]}, check=False)
    finally:
        CONTROLLERS.pop("mod_pd")
        sys.modules.pop("lab_kinds_mod", None)


# ------------------------------------------------------------------ the docs
DOCS = ROOT / "docs" / "extending.md"


def _contract_block() -> dict[str, list[str]]:
    """Each ``name(params) -> ...`` line of the contract's code block in docs/extending.md, by side."""
    text = DOCS.read_text()
    block = text.split("## The contract in full", 1)[1].split("```text\n", 1)[1].split("```", 1)[0]
    sides: dict[str, dict[str, tuple[str, ...]]] = {}
    side = ""
    for line in block.splitlines():
        if line.startswith("#"):
            side = line.lstrip("# ").split(" (")[0]
            continue
        name, params = re.match(r"(\w+)\((.*?)\)", line).groups()
        sides.setdefault(side, {})[name] = tuple(p.strip() for p in params.split(",") if p.strip())
    return sides


def test_the_signatures_the_docs_show_are_the_ones_the_code_checks_and_calls():
    from ailc_cli.controllers import base
    from ailc_cli.engine import defaults

    sides = _contract_block()
    assert sides["controller, Python side"] == base.PYTHON_SIDE
    assert sides["controller, compiled side"] == base.COMPILED_SIDE
    # the engine's defaults are the contract's reference implementations: their parameters, by name
    for name, default in [
        ("initial_state", base.leave_states_at_zero),
        ("initial_carry", base.zero_carry),
        ("hand_over", base.same_carry),
        ("carry_arrays", base.carry_by_name),
        ("carry_from_arrays", base.carry_from_names),
        ("metrics", base.no_metrics),
        ("check", base.no_checks),
        ("resolve", base.as_given),
        ("uses_true_state", base.always),
    ]:
        assert tuple(inspect.signature(default).parameters) == base.PYTHON_SIDE[name], name
    for name, default in [
        ("time_signals", defaults.no_time_signals),
        ("record", defaults.no_record),
        ("record_carry", defaults.no_record_carry),
        ("fused_rhs", defaults.no_fused_rhs),
    ]:
        assert tuple(inspect.signature(default.py_func).parameters) == base.COMPILED_SIDE[name], name
    # the plant's, against the contract's own docstring and a shipped kind's compiled functions
    from ailc_cli.plants import plant_kind

    two_link = plant_kind("two_link_planar")
    plant_compiled = sides["plant, compiled side"]
    for name in ("forward_dynamics", "inverse_dynamics"):
        shipped = tuple(inspect.signature(getattr(two_link, name).py_func).parameters)
        assert len(shipped) == len(plant_compiled[name]), name  # called by position: the count is the contract
    assert set(sides["plant, Python side"]) == {"parameters", "work_size", "with_payload", "scale_inertia"}


def test_a_kind_whose_function_cannot_take_the_contracts_arguments_is_refused():
    from ailc_cli.controllers import ControllerKind
    from ailc_cli.controllers.baselines.kind import PD

    with pytest.raises(ValueError, match=r"hand_over\(setup, carry_profile\)"):
        ControllerKind("bad", PD.config, PD.build, kernels=PD.kernels, hand_over=lambda carry: carry)
    with pytest.raises(ValueError, match=r"build\(cfg, base, \*, dt"):
        ControllerKind("bad", PD.config, lambda cfg, base: None, kernels=PD.kernels)


def test_every_relative_link_of_the_extending_and_baselines_pages_resolves_inside_the_repository():
    for page in (DOCS, ROOT / "docs" / "baselines.md"):
        text = page.read_text()
        for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", text):
            if re.match(r"[a-z]+://", target):
                continue
            path = (page.parent / target).resolve()
            assert path.exists() and ROOT in path.parents, f"{page.name}: {target}"
        assert "../shared" not in text
