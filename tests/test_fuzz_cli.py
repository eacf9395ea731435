"""Broken configs and broken arguments never end in a traceback (issue 9).

Hypothesis mutates the paper config at every level (wrong types, NaN,
infinity, huge and empty values, lists of the wrong shape, unknown keys,
removed keys) or truncates its YAML text, and builds broken ``--set``,
``-o`` and flag combinations. ``ailc validate`` and ``ailc run`` must end
with exit code 0, 1 or 2, print no traceback, and a run refused with 2 must
leave no file behind. Values that would only make a valid run long (T,
iterations, dt, record grids) are capped so every case runs in well under a
second. More cases: ``AILC_FUZZ_EXAMPLES=500``.
"""

from __future__ import annotations

import copy
import math
import os
from pathlib import Path

import yaml
from conftest import cli_output
from hypothesis import HealthCheck, Phase, given, settings, strategies as st
from typer.testing import CliRunner

from ailc_cli.cli import app
from ailc_cli.config.loader import read_yaml

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "configs" / "paper.yaml"
EXAMPLES = int(os.environ.get("AILC_FUZZ_EXAMPLES", "30"))
FUZZ = settings(
    max_examples=EXAMPLES,
    deadline=None,
    derandomize=True,
    database=None,
    phases=[Phase.explicit, Phase.generate],  # no shrinking: each case is a whole command
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)

runner = CliRunner()


def _short(cfg: dict) -> dict:
    cfg = copy.deepcopy(cfg)
    cfg.setdefault("simulation", {}).update({"T": 0.02, "t_settle": 0.01, "iterations": 2})
    cfg.pop("output", None)
    return cfg


BASE = _short(read_yaml(PAPER))

broken_scalar = st.one_of(
    st.none(),
    st.booleans(),
    st.just(float("nan")),
    st.just(float("inf")),
    st.just(-float("inf")),
    st.just(1e308),
    st.just(-1e308),
    st.just(10**40),
    st.just(0),
    st.just(-1),
    st.just(""),
    st.just("auto"),
    st.text(max_size=8),
    st.integers(-3, 3),
    st.floats(allow_nan=True, allow_infinity=True),
)
broken_value = st.one_of(
    broken_scalar,
    st.just([]),
    st.just([[]]),
    st.just([[], [], [], []]),
    st.just([[1.0, 2.0, 3.0]]),
    st.just([[0.1], []]),
    st.just({}),
    st.just({"unknown": 1}),
    st.lists(broken_scalar, max_size=4),
    st.lists(st.lists(broken_scalar, max_size=3), max_size=3),
)


def _paths(node, prefix=()):
    """Every place in the config a value sits: keys of every mapping, items of every list."""
    yield prefix
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _paths(v, (*prefix, k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _paths(v, (*prefix, i))


PATHS = [p for p in _paths(BASE) if p]


def _set(cfg, path, value):
    node = cfg
    for part in path[:-1]:
        node = node[part]
    node[path[-1]] = value


def _delete(cfg, path):
    node = cfg
    for part in path[:-1]:
        node = node[part]
    del node[path[-1]]


def _cap(cfg):
    """Keep a valid run short: cap the horizon, the iteration count and the grids."""
    sim = cfg.setdefault("simulation", {})  # a removed section or key would bring back the long defaults
    if not isinstance(sim, dict):
        return
    sim.setdefault("T", 0.02)
    sim.setdefault("iterations", 2)

    def num(x):
        return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)

    if num(sim.get("T")) and sim["T"] > 0.02:
        sim["T"] = 0.02
    if num(sim.get("iterations")) and sim["iterations"] > 2:
        sim["iterations"] = 2
    for key, low in (("dt", 1e-5), ("record_dt", 1e-4), ("profile_dt", 1e-4)):
        if num(sim.get(key)) and 0 < sim[key] < low:
            sim[key] = low


@st.composite
def broken_configs(draw):
    cfg = copy.deepcopy(BASE)
    for _ in range(draw(st.integers(1, 3))):
        paths = [p for p in _paths(cfg) if p]
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        action = draw(st.sampled_from(["replace", "replace", "replace", "unknown", "delete"]))
        try:
            if action == "replace":
                _set(cfg, path, copy.deepcopy(draw(broken_value)))
            elif action == "delete":
                _delete(cfg, path)
            else:
                parent = cfg
                for part in path[:-1]:
                    parent = parent[part]
                target = parent[path[-1]] if isinstance(parent[path[-1]], dict) else parent
                if isinstance(target, dict):
                    target[draw(st.sampled_from(["bogus", "Kc ", "lamda", "kind2"]))] = copy.deepcopy(
                        draw(broken_value)
                    )
        except (KeyError, IndexError, TypeError):
            pass
    _cap(cfg)
    text = yaml.safe_dump(cfg, sort_keys=False, default_flow_style=None, allow_unicode=True)
    if draw(st.integers(0, 5)) == 0:  # truncated YAML
        text = text[: draw(st.integers(0, max(len(text) - 1, 0)))]
        try:
            parsed = yaml.safe_load(text)
        except yaml.YAMLError:
            return text  # broken YAML: refused before anything runs
        if isinstance(parsed, dict) or parsed is None:  # cut between keys: a shorter config, kept short
            parsed = parsed or {}
            _cap(parsed)
            text = yaml.safe_dump(parsed, sort_keys=False, default_flow_style=None, allow_unicode=True)
    return text


def _check(result, out: Path | None = None) -> None:
    text = cli_output(result)
    assert result.exit_code in (0, 1, 2), (result.exit_code, text, repr(result.exception))
    assert "Traceback" not in text, text
    assert result.exception is None or isinstance(result.exception, SystemExit), repr(result.exception)
    if out is not None:
        leftovers = [p.name for p in out.parent.iterdir() if p.name.startswith(out.name)] if out.parent.exists() else []
        if result.exit_code == 2:
            assert leftovers == [], (leftovers, text)
        else:
            assert leftovers == [out.name], (leftovers, text)


@FUZZ
@given(text=broken_configs())
def test_broken_configs_are_refused_cleanly(tmp_path_factory, text):
    folder = tmp_path_factory.mktemp("fuzz")
    config = folder / "broken.yaml"
    config.write_text(text, encoding="utf-8")
    _check(runner.invoke(app, ["validate", str(config)]))
    out = folder / "out" / "run.h5"
    _check(runner.invoke(app, ["run", str(config), "-o", str(out)]), out)


KEYS = [
    "simulation.T",
    "controller.lam",
    "controller.fnn.centers",
    "plant",
    "a..b",
    ".",
    "",
    "controller",
    "initial_conditions.positions",
    "simulation.iterations",
    "controller.observer.Ko",
    "nope.deeper.key",
]
VALUES = [
    "",
    "[",
    "]]",
    "{a: 1",
    ".nan",
    ".inf",
    "1e999",
    "[[], []]",
    "[[1, 2, 3]]",
    "abc",
    "null",
    "-1",
    "0",
    "{}",
    "[]",
    "'unterminated",
    "!!python/object:os.system",
    "auto",
    "5",
]


@st.composite
def broken_arguments(draw, folder: Path):
    args = []
    for _ in range(draw(st.integers(0, 3))):
        form = draw(st.sampled_from(["kv", "novalue", "noequals"]))
        key, value = draw(st.sampled_from(KEYS)), draw(st.sampled_from(VALUES))
        args += ["--set", {"kv": f"{key}={value}", "novalue": f"{key}=", "noequals": key}[form]]
    out = draw(st.sampled_from(["file", "folder", "under_a_file", "existing", "empty"]))
    outputs = {
        "file": folder / "new.h5",
        "folder": folder,
        "under_a_file": folder / "plain.txt" / "x.h5",
        "existing": folder / "existing.h5",
        "empty": Path(""),
    }
    args += ["-o", str(outputs[out])]
    args += draw(
        st.lists(st.sampled_from(["--overwrite", "--resume", "--force", "--check-step"]), max_size=3, unique=True)
    )
    return args


@FUZZ
@given(data=st.data())
def test_broken_arguments_are_refused_cleanly(tmp_path_factory, data):
    folder = tmp_path_factory.mktemp("args")
    (folder / "plain.txt").write_text("a file, not a folder\n")
    (folder / "existing.h5").write_text("not a results file\n")
    config = folder / "short.yaml"
    config.write_text(yaml.safe_dump(BASE), encoding="utf-8")
    args = data.draw(broken_arguments(folder))
    before = {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()}
    result = runner.invoke(app, ["run", str(config), *args])
    _check(result)
    if result.exit_code == 2:  # refused: nothing written, nothing replaced
        after = {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()}
        assert after == before, sorted(set(after) ^ set(before))
    if "--set" in args or data.draw(st.booleans()):
        _check(
            runner.invoke(
                app,
                [
                    "validate",
                    str(config),
                    *[a for a in args if a not in ("--overwrite", "--resume", "--force", "--check-step")][:-2],
                ],
            )
        )
