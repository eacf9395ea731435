"""Hostile YAML is refused within a bounded cost (issue 20, ``ailc_cli/config/safe_yaml.py``).

Hypothesis builds alias bombs, deep nesting, huge strings, numbers and lists,
and places them in experiment files, sweep files, ``--set`` and ``--grid``
values. In-process, each must end in a :class:`ConfigError` (exit 2 through
the CLI) whose message quotes at most about 100 characters of the value.
The worst of each class is then run as ``ailc validate`` in its own process,
measured with ``os.wait4``: exit 2, no traceback, within 5 s (or, on a loaded
machine, the start-up of the same command on a valid config plus 2.5 s) and
400 MB of peak memory for the whole process (the issue's bound; an alias
bomb of seven levels took 30 s and 1.8 GB before the limits).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from conftest import cli_output
from hypothesis import HealthCheck, given, settings, strategies as st
from typer.testing import CliRunner

from ailc_cli.cli import app
from ailc_cli.config.loader import load_config, parse_override, read_yaml
from ailc_cli.config.messages import MAX_SHOWN, shown
from ailc_cli.config.safe_yaml import MAX_DEPTH, MAX_NODES, MAX_YAML_BYTES, load_yaml
from ailc_cli.errors import ConfigError
from ailc_cli.sweep.spec import SweepError, parse_values_option

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "configs" / "paper.yaml"
HOSTILE = settings(max_examples=25, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
runner = CliRunner()


def alias_bomb(levels: int, fan: int, key: str = "m1") -> str:
    """``levels`` anchors, each a list of ``fan`` aliases of the one before: ``fan ** levels`` numbers."""
    lines = ["name: bomb", "bomb:", "  a0: &a0 [1.0]"]
    lines += [f"  a{i}: &a{i} [{', '.join(f'*a{i - 1}' for _ in range(fan))}]" for i in range(1, levels + 1)]
    lines += ["plant:", "  kind: two_link_planar", f"  {key}: *a{levels}"]
    return "\n".join(lines) + "\n"


def expanded(text: str) -> int:
    """The values a document expands to, counted on the composed graph with every alias copied (the oracle)."""
    counts: dict[int, int] = {}

    def count(node: yaml.Node) -> int:
        if id(node) not in counts:
            if isinstance(node, yaml.ScalarNode):
                counts[id(node)] = 1
            elif isinstance(node, yaml.SequenceNode):
                counts[id(node)] = 1 + sum(count(c) for c in node.value)
            else:
                counts[id(node)] = 1 + sum(count(k) + count(v) for k, v in node.value)
        return counts[id(node)]

    return count(yaml.compose(text, Loader=yaml.SafeLoader))


@HOSTILE
@given(levels=st.integers(1, 9), fan=st.integers(2, 12))
def test_alias_budget_counts_what_the_aliases_expand_to(levels: int, fan: int) -> None:
    text = alias_bomb(levels, fan)
    if expanded(text) <= MAX_NODES:
        assert load_yaml(text)["plant"]["m1"] is not None  # below the budget: read as PyYAML reads it
        assert load_yaml(text) == yaml.safe_load(text)
    else:
        with pytest.raises(ConfigError) as err:
            load_yaml(text, "bomb.yaml")
        message = str(err.value)
        assert "alias *a" in message and "line " in message and f"{MAX_NODES:,}" in message
        line = int(message.split("line ")[1].split()[0])
        assert "*a" in text.splitlines()[line - 1]  # the line named holds the alias that crossed the budget


def test_a_seven_level_bomb_is_refused_naming_the_line(tmp_path: Path) -> None:
    path = tmp_path / "bomb.yaml"
    path.write_text(alias_bomb(7, 12))  # 12**7 = 36 million numbers, about the 43 million
    result = runner.invoke(app, ["validate", str(path)])
    out = cli_output(result)
    assert result.exit_code == 2, out
    assert "Traceback" not in out and "alias *a" in out and "line " in out


@HOSTILE
@given(depth=st.integers(MAX_DEPTH + 1, 20_000), flow=st.booleans())
def test_deep_nesting_is_refused(depth: int, flow: bool) -> None:
    depth = depth if flow else min(depth, 700)  # block style: 700 levels of indentation are about 0.5 MiB
    inner = "[" * depth + "]" * depth if flow else "".join(f"{'  ' * i}k:\n" for i in range(depth)) + "  " * depth + "1"
    with pytest.raises(ConfigError, match="nest more than|nesting depth"):  # ours, or libyaml's own at 1000
        load_yaml(f"x: {inner}\n" if flow else inner)


@HOSTILE
@given(size=st.integers(MAX_SHOWN + 1, 400_000), kind=st.sampled_from(["string", "list", "digits", "mapping"]))
def test_huge_values_are_quoted_in_at_most_about_100_characters(size: int, kind: str) -> None:
    value = {
        "string": "x" * size,
        "list": [1.5] * min(size, MAX_NODES - 100),
        "digits": int("7" * min(size, 4000)),
        "mapping": {f"k{i}": i for i in range(min(size, 20_000))},
    }[kind]
    with pytest.raises(ConfigError) as err:
        load_config(data={"plant": {"kind": "two_link_planar", "m1": value}})
    message = str(err.value)
    assert "plant.m1" in message
    assert len(message) < 600, message[:700]
    assert len(shown(value)) <= MAX_SHOWN


def test_a_number_of_too_many_digits_is_refused_cleanly() -> None:
    with pytest.raises(ConfigError, match="digits"):
        load_yaml("plant: {m1: " + "9" * 5000 + "}")


def test_a_large_file_is_refused_before_it_is_read(tmp_path: Path) -> None:
    path = tmp_path / "comments.yaml"
    with path.open("w") as f:  # a file of comments only: it would be accepted, after parsing it all
        line = "# " + "c" * 78 + "\n"
        f.write(line * (MAX_YAML_BYTES // len(line) + 1))
    with pytest.raises(ConfigError, match="MiB"):
        read_yaml(path)
    small = tmp_path / "small.yaml"
    small.write_text(line * 1000 + "name: fine\n")
    assert read_yaml(small) == {"name": "fine"}


def test_many_values_without_aliases_are_refused() -> None:
    with pytest.raises(ConfigError, match="more than"):
        load_yaml("x: [" + ",".join(["1"] * (MAX_NODES + 1)) + "]")
    assert len(load_yaml("x: [" + ",".join(["1"] * 1000) + "]")["x"]) == 1000


@HOSTILE
@given(levels=st.integers(6, 9))
def test_set_and_grid_values_have_the_same_budget(levels: int) -> None:
    bomb = "[" + "".join(f"&a{i} [" + ", ".join([f"*a{i - 1}" if i else "1"] * 10) + "], " for i in range(levels))
    bomb += f"*a{levels - 1}]"
    with pytest.raises(ConfigError, match="alias"):
        parse_override(f"plant.m1={bomb}")
    with pytest.raises(SweepError, match="alias"):
        parse_values_option(f"plant.m1={bomb}")


def test_shipped_configs_are_far_inside_the_limits() -> None:
    files = sorted(ROOT.glob("configs/**/*.yaml")) + sorted(ROOT.glob("examples/**/*.yaml"))
    assert files
    for path in files:
        text = path.read_text()
        assert len(text) < MAX_YAML_BYTES / 100, path
        assert expanded(text) < MAX_NODES / 100, path


#: Runs one command and prints its exit code, wall time and peak memory, measured by ``os.wait4``. It runs in a
#: small process of its own: Linux starts a child's peak memory at its parent's size at the fork, so a child of the
#: test process (hundreds of MB after the cases above) would be charged for the test process.
_LAUNCHER = """
import json, os, subprocess, sys, time
start = time.perf_counter()
proc = subprocess.Popen(sys.argv[1:], stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
out = proc.stdout.read().decode()
_, status, usage = os.wait4(proc.pid, 0)
print(json.dumps([os.waitstatus_to_exitcode(status), out, time.perf_counter() - start, usage.ru_maxrss / 1024]))
"""


def _measured(args: list[str], cwd: Path) -> tuple[int, str, float, float]:
    """Run ``ailc`` in a child; its exit code, output, wall time (s) and peak memory (MB)."""
    launched = subprocess.run(
        [sys.executable, "-c", _LAUNCHER, sys.executable, "-m", "ailc_cli.cli", *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        env={**os.environ, "COLUMNS": "200"},
        check=True,
    )
    code, out, seconds, megabytes = json.loads(launched.stdout)
    return code, out, seconds, megabytes


@pytest.mark.slow
def test_the_worst_of_each_class_ends_within_5_s_and_400_mb(tmp_path: Path) -> None:
    cases = {
        "bomb": alias_bomb(9, 12),
        "deep": "x: " + "[" * 200_000 + "]" * 200_000 + "\n",
        "wide": "x: [" + ",".join(["1"] * 400_000) + "]\n",
        "string": "plant: {m1: " + "x" * (MAX_YAML_BYTES - 100) + "}\n",
        "comments": "# c\n" * (MAX_YAML_BYTES // 4 + 10),
    }
    # The same command on the paper's config: what start-up costs on this machine now. On an idle machine it is
    # about 1 s and each case below adds at most about 1 s; on a loaded one (the suite's other worker) the start-up
    # grows, so a case may take 5 s or its start-up plus 2.5 s, whichever is more.
    _, _, startup, _ = _measured(["validate", str(PAPER)], tmp_path)
    for name, text in cases.items():
        path = tmp_path / f"{name}.yaml"
        path.write_text(text)
        code, out, seconds, megabytes = _measured(["validate", str(path)], tmp_path)
        assert code == 2, (name, out[-500:])
        assert "Traceback" not in out, (name, out[-2000:])
        assert len(out) < 1500, (name, out[:2000])  # one paragraph, the value quoted in at most ~100 characters
        assert seconds < max(5.0, startup + 2.5), (name, seconds, startup)
        assert megabytes < 400, (name, megabytes)
