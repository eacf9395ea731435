"""Sweep definitions without running anything: expansion, parsing, hashing, validation."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from ailc_cli.config.loader import config_hash, load_config, read_yaml
from ailc_cli.sweep.plan import base_data, check_invalid, make_plan
from ailc_cli.sweep.spec import (
    SEED_KEY,
    SweepError,
    SweepSpec,
    load_sweep_file,
    parse_values_option,
    spec_from_dict,
    spec_from_options,
)

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "configs" / "paper.yaml"
SHORT = {"simulation.T": 0.5, "simulation.t_settle": 0.25, "simulation.iterations": 2}


def spec(**kw) -> SweepSpec:
    return spec_from_dict({"base": str(PAPER), **kw}, "test")


# ----------------------------------------------------------------- expansion
def test_grid_is_the_cartesian_product_last_key_fastest():
    points = spec(grid={"a.x": [1, 2, 3], "b.y": ["p", "q"]}).expand()
    assert points == [
        {"a.x": 1, "b.y": "p"},
        {"a.x": 1, "b.y": "q"},
        {"a.x": 2, "b.y": "p"},
        {"a.x": 2, "b.y": "q"},
        {"a.x": 3, "b.y": "p"},
        {"a.x": 3, "b.y": "q"},
    ]


def test_zip_group_advances_together_and_multiplies_with_the_grid():
    s = spec(grid={"a.x": [1, 2]}, zip={"g.one": [0, 0.5, 1], "g.two": [10, 20, 30]})
    points = s.expand()
    assert len(points) == 6
    assert all((p["g.one"], p["g.two"]) in {(0, 10), (0.5, 20), (1, 30)} for p in points)
    assert [p["a.x"] for p in points] == [1, 1, 1, 2, 2, 2]
    assert s.keys == ["a.x", "g.one", "g.two"]


def test_several_zip_groups_are_crossed():
    s = spec(zip=[{"a.x": [1, 2], "a.y": [3, 4]}, {"b.x": [5, 6, 7], "b.y": [8, 9, 10]}])
    points = s.expand()
    assert len(points) == 6
    assert {(p["a.x"], p["a.y"]) for p in points} == {(1, 3), (2, 4)}
    assert {(p["b.x"], p["b.y"]) for p in points} == {(5, 8), (6, 9), (7, 10)}


def test_zip_lists_of_unequal_length_are_refused_with_the_lengths():
    with pytest.raises(SweepError, match=r"one length.*a\.x has 2.*a\.y has 3"):
        spec(zip={"a.x": [1, 2], "a.y": [1, 2, 3]})


def test_repeat_count_and_seed_list_set_the_random_seed():
    assert [p[SEED_KEY] for p in spec(repeat=3).expand()] == [0, 1, 2]
    points = spec(grid={"a.x": [1, 2]}, repeat={"seeds": [7, 11]}).expand()
    assert [(p["a.x"], p[SEED_KEY]) for p in points] == [(1, 7), (1, 11), (2, 7), (2, 11)]


def test_no_grid_is_one_point_the_base():
    assert spec().expand() == [{}]


def test_a_key_swept_twice_or_both_set_and_swept_is_refused():
    with pytest.raises(SweepError, match="more than once"):
        spec(grid={"a.x": [1]}, zip={"a.x": [2]})
    with pytest.raises(SweepError, match="both set and swept"):
        spec(grid={"a.x": [1]}, set={"a.x": 3})
    with pytest.raises(SweepError, match="by grid and by repeat"):
        spec(grid={SEED_KEY: [1, 2]}, repeat=2)
    with pytest.raises(SweepError, match="by zip group 1 and by zip group 2"):
        spec(zip=[{"a.x": [1]}, {"a.x": [2]}])


def test_two_axes_setting_one_key_are_named():
    axes = {"a": {"pd": {"controller": {"kind": "pd"}}}, "b": {"ct": {"controller": {"kind": "computed_torque"}}}}
    with pytest.raises(SweepError, match=r"'controller\.kind' is swept more than once \(by axis 'a' and by axis 'b'\)"):
        spec(axes=axes)


def test_empty_value_list_is_refused():
    with pytest.raises(SweepError, match="a.x.*empty"):
        spec(grid={"a.x": []})


# ------------------------------------------------------------------ parsing
@pytest.mark.parametrize(
    ("text", "key", "values"),
    [
        ("controller.adaptation.gamma1=0,0.5,1", "controller.adaptation.gamma1", [0, 0.5, 1]),
        ("controller.tau=1e-4,5e-5", "controller.tau", [1e-4, 5e-5]),  # YAML 1.1 would read 1e-4 as text
        ("controller.robust.switching=sign,tanh", "controller.robust.switching", ["sign", "tanh"]),
        ("controller.observer.Ko=[16,9],[16,32]", "controller.observer.Ko", [[16, 9], [16, 32]]),
        ("controller.observer.Ko=auto,[16,9]", "controller.observer.Ko", ["auto", [16, 9]]),
    ],
)
def test_grid_option_values_are_yaml(text, key, values):
    k, v = parse_values_option(text)
    spec_values = spec_from_options(PAPER, [text]).grid[k]
    assert k == key and spec_values == values and len(v) == len(values)


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("controller.lam", "not of the form key=v1,v2"),
        ("=1,2", "no valid dotted key"),
        ("controller.lam=", "no values"),
        ("controller.lam=1,,2", "not a comma-separated list"),
        ("controller.lam=1,~", "empty value"),
        ("controller.lam=[1,2", "not a comma-separated list"),
    ],
)
def test_bad_grid_option_names_the_problem_and_a_fix(text, needle):
    with pytest.raises(SweepError, match="Fix:") as info:
        parse_values_option(text)
    assert needle in str(info.value)


def test_grid_option_given_twice_is_refused():
    with pytest.raises(SweepError, match="twice"):
        spec_from_options(PAPER, ["controller.lam=1,2", "controller.lam=3"])


def test_zip_options_form_one_group():
    s = spec_from_options(PAPER, zip_=["controller.adaptation.gamma1=0,1", "controller.adaptation.gamma2=0,1"])
    assert [sorted(p.values()) for p in s.expand()] == [[0, 0], [1, 1]]


# ------------------------------------------------------------- sweep files
def _write(tmp: Path, name: str, text: str) -> Path:
    p = tmp / name
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(textwrap.dedent(text))
    return p


def test_sweep_file_paths_are_relative_to_the_file(tmp_path):
    base = _write(tmp_path, "cfgs/base.yaml", "name: b\nsimulation: {T: 0.5, t_settle: 0.25, iterations: 2}\n")
    sweep = _write(
        tmp_path,
        "cfgs/sweeps/s.yaml",
        """\
        base: ../base.yaml
        grid: {controller.lam: [5, 10]}
        output: ../../out/s
    """,
    )
    s = load_sweep_file(sweep)
    assert Path(s.base).resolve() == base.resolve()
    assert Path(s.output).resolve() == (tmp_path / "out" / "s").resolve()


def test_unknown_key_in_sweep_file_is_named(tmp_path):
    sweep = _write(tmp_path, "s.yaml", "base: x.yaml\ngrids: {controller.lam: [5]}\n")
    with pytest.raises(SweepError, match=r"grids: unknown key.*Fix:") as info:
        load_sweep_file(sweep)
    # the list of keys is the model's: axes and iterations_to are in it
    assert "base, set, grid, zip, axes, repeat, sample, max_points, store, output, threshold and iterations_to;" in str(
        info.value
    )


def test_sweep_file_needs_lists(tmp_path):
    sweep = _write(tmp_path, "s.yaml", "base: x.yaml\ngrid: {controller.lam: 5}\n")
    with pytest.raises(SweepError, match=r"grid\.controller\.lam"):
        load_sweep_file(sweep)


def test_shipped_sweep_files_expand_and_validate():
    files = sorted((ROOT / "configs" / "sweeps").glob("*.yaml"))
    assert files, "configs/sweeps/ ships example sweep files"
    for f in files:
        s = load_sweep_file(f)
        plan = make_plan(base_data(s), s.expand())
        assert not plan.invalid, (f, plan.invalid)
        assert len(plan.points) == len(s.expand()) > 1
    paper = load_sweep_file(ROOT / "configs" / "sweeps" / "paper-gamma-beta.yaml")
    assert len(paper.expand()) == 15  # gamma in {0, .25, .5, .75, 1} x beta in {50, 500, 5000}


# ----------------------------------------------------------------- hashing
def test_point_hash_ignores_key_order_name_and_output():
    raw = read_yaml(PAPER)
    shuffled = {k: raw[k] for k in reversed(list(raw))}
    shuffled["controller"] = {k: raw["controller"][k] for k in reversed(list(raw["controller"]))}
    shuffled["name"] = "another-name"
    shuffled["output"] = {"path": "elsewhere.h5"}
    assert config_hash(load_config(data=raw)) == config_hash(load_config(data=shuffled))
    changed = json.loads(json.dumps(raw))
    changed["controller"]["lam"] = 11.0
    assert config_hash(load_config(data=changed)) != config_hash(load_config(data=raw))


def _ids_here() -> list[str]:
    s = spec(set=SHORT, grid={"controller.adaptation.gamma1": [0, 1], "controller.lam": [5, 10]})
    return [p.id for p in make_plan(base_data(s), s.expand()).points]


def test_point_ids_are_stable_across_processes():
    code = textwrap.dedent(f"""
        import json, sys
        sys.path.insert(0, {str(Path(__file__).parent)!r})
        from test_sweep_spec import _ids_here
        print(json.dumps(_ids_here()))
    """)
    env = {**os.environ, "PYTHONHASHSEED": "12345"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True, cwd=ROOT)
    ids = _ids_here()
    assert json.loads(out.stdout.strip().splitlines()[-1]) == ids
    assert len(set(ids)) == 4 and all(len(i) == 16 for i in ids)


# --------------------------------------------------------------- validation
def test_invalid_point_is_reported_with_its_values_and_the_sweep_refused():
    s = spec(set=SHORT, grid={"controller.tau": [1e-4, 1e-6]})
    plan = make_plan(base_data(s), s.expand())
    assert len(plan.points) == 1 and len(plan.invalid) == 1
    with pytest.raises(SweepError) as info:
        check_invalid(plan, skip_invalid=False)
    msg = str(info.value)
    assert "1 of 2 sweep points are invalid" in msg and "tau=1e-06" in msg and "simulation.dt" in msg
    assert "--skip-invalid" in msg
    check_invalid(plan, skip_invalid=True)  # the valid point can run


def test_every_point_invalid_is_refused_even_with_skip_invalid():
    s = spec(set=SHORT, grid={"controller.lamda": [1, 2]})
    plan = make_plan(base_data(s), s.expand())
    with pytest.raises(SweepError, match="No valid point"):
        check_invalid(plan, skip_invalid=True)
    with pytest.raises(SweepError, match=r"controller\.lamda: unknown key"):
        check_invalid(plan, skip_invalid=False)


def test_two_values_that_resolve_to_one_config_are_refused():
    s = spec(set=SHORT, grid={"controller.lam": [10, 10.0]})
    with pytest.raises(SweepError, match="same experiment"):
        make_plan(base_data(s), s.expand())


@pytest.mark.parametrize(
    ("extra", "field"),
    [
        ({"threshold": True}, "threshold"),
        ({"iterations_to": True}, "iterations_to"),
        ({"repeat": True}, "repeat"),
        ({"repeat": {"seeds": [True, 2]}}, "repeat.seeds"),
    ],
)
def test_true_or_false_for_a_number_in_a_sweep_file_is_refused(extra, field):
    """Found by review: the experiment config refused them, the sweep file took true as 1 (threshold 1.0,
    one repeat, seed 1)."""
    with pytest.raises(SweepError, match=rf"{re.escape(field)}: must be a number.*true and false are not taken"):
        spec(**extra)
    assert spec(repeat=2).repeat.seeds == [0, 1]  # a count is still a count
