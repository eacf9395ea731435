"""Sweeps at scale (issue 22): the size check, lazy planning, list elements in dotted keys, the sample block.

Oracles: :func:`itertools.product` for the index decode, scipy.stats' CDFs for
the drawn distributions (a Latin hypercube puts exactly one draw in each of
its n strata of the CDF), an eager run of the same grid for the lazy one.
"""

from __future__ import annotations

import csv
import itertools
import os
import re
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings, strategies as st
from scipy import stats

from ailc_cli.config.loader import load_config
from ailc_cli.errors import ConfigError
from ailc_cli.sweep import SerialExecutor, load_manifest, prepare as prepare_module, prepare_sweep, run_sweep
from ailc_cli.sweep.plan import LazyPlan, base_data
from ailc_cli.sweep.sample import draw, sobol_warning
from ailc_cli.sweep.spec import Sample, SweepError, spec_from_dict

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "configs" / "paper.yaml"
TINY = {"simulation.T": 0.2, "simulation.t_settle": 0.1, "simulation.iterations": 1}
GAMMA = "controller.adaptation.gamma1"


def spec(**kw):
    return spec_from_dict({"base": str(PAPER), "set": TINY, **kw}, "test")


def rows(sweep_dir: Path) -> list[dict[str, str]]:
    with open(sweep_dir / "summary.csv", newline="") as fh:
        return list(csv.DictReader(fh))


def serial(s, sweep_dir: Path, **kw):
    prepared = prepare_sweep(s, sweep_dir, **kw)
    with SerialExecutor() as ex:
        return prepared, run_sweep(prepared, ex)


# ----------------------------------------------------------------- size first
def test_a_trillion_point_grid_is_refused_at_once_through_the_cli(tmp_path):
    values = list(range(1, 101))
    sweep = tmp_path / "huge.yaml"
    grid = {f"controller.{k}": values for k in ("lam", "l0", "tau")}
    grid |= {f"controller.adaptation.{k}": values for k in ("gamma1", "beta1", "beta2")}
    sweep.write_text(yaml.safe_dump({"base": str(PAPER), "grid": grid}))
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, "-m", "ailc_cli.cli", "sweep", str(sweep), "-o", str(tmp_path / "out"), "--dry-run"],
        capture_output=True,
        text=True,
        env=env,
        timeout=60,
    )
    elapsed = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    text = " ".join((proc.stdout + proc.stderr).split())
    assert proc.returncode == 2, text
    # 3 s asked; bounded generously, the import included, in CPU time (the wall clock of a shared machine is not
    # the command's), and in wall time far below the minutes of an expansion
    assert cpu < 10 and elapsed < 45, f"refused after {cpu:.1f} s of CPU, {elapsed:.1f} s wall"
    assert "1,000,000,000,000 points" in text and "100 x 100 x 100 x 100 x 100 x 100" in text
    assert "of CPU on one core" in text and "TiB" in text and "--max-points" in text and "Traceback" not in text
    assert not (tmp_path / "out").exists()


def test_max_points_from_the_file_or_the_option(tmp_path):
    s = spec(grid={"controller.lam": [5, 10, 20]}, max_points=2)
    with pytest.raises(SweepError, match=r"3 points \(3\).*limit of 2"):
        prepare_sweep(s, tmp_path / "a")
    assert prepare_sweep(s, tmp_path / "a", max_points=3).count == 3  # the option overrides the file
    with pytest.raises(SweepError, match="limit of 1"):
        prepare_sweep(spec(grid={"controller.lam": [5, 10]}), tmp_path / "b", max_points=1)


def test_max_points_on_the_command_line(tmp_path):
    from conftest import cli_output
    from typer.testing import CliRunner

    from ailc_cli.cli import app

    argv = ["sweep", str(PAPER), "--grid", "controller.lam=5,10,20", "-o", str(tmp_path / "o"), "--dry-run"]
    result = CliRunner().invoke(app, [*argv, "--max-points", "2"])
    text = cli_output(result, collapse=True)
    assert result.exit_code == 2 and "3 points (3)" in text and "limit of 2" in text and "Traceback" not in text
    assert not (tmp_path / "o").exists()


def test_the_count_is_the_product_of_the_parts_with_the_samples():
    sample = {"n": 4, "params": {"controller.lam": {"uniform": [5.0, 10.0]}}}
    grid = {"controller.l0": [5, 10, 20]}
    axes = {"a": {"x": {}, "y": {"controller": {"tau": 2e-4}}}}
    assert spec(grid=grid, axes=axes).count == 6
    assert spec(grid=grid, axes=axes, sample=sample).count == 24
    assert spec(grid=grid, axes=axes, sample={**sample, "cross": False}).count == 10
    assert spec(sample=sample).count == 4


# ------------------------------------------------------------------ lazy plan
@settings(max_examples=30, deadline=None)
@given(st.lists(st.integers(1, 4), min_size=0, max_size=4), st.integers(1, 3))
def test_the_index_decode_is_the_cartesian_product(lengths, zip_len):
    grid = {f"k.g{i}": list(range(n)) for i, n in enumerate(lengths)}
    s = spec_from_dict(
        {"base": str(PAPER), "grid": grid, "zip": {"z.a": list(range(zip_len)), "z.b": list(range(zip_len))}}, "t"
    )
    expected = [
        {**{f"k.g{i}": v for i, v in enumerate(combo[:-1])}, "z.a": combo[-1], "z.b": combo[-1]}
        for combo in itertools.product(*[range(n) for n in lengths], range(zip_len))
    ]
    exp = s.expansion()
    assert exp.count == s.count == len(expected)
    assert [exp.at(i)[0] for i in range(exp.count)] == expected
    assert all(exp.index(exp.digits(i)) == i for i in range(exp.count))


def test_a_large_sweep_checks_each_value_once_and_a_sample():
    s = spec(grid={"controller.lam": list(range(1, 41)), "controller.l0": list(range(1, 41))})  # 1600 points
    lazy = LazyPlan(s, base_data(s))
    chosen = lazy.check_indices(limit=1000, combinations=10)
    values = [lazy.values_at(i)[0] for i in chosen]
    assert {v["controller.lam"] for v in values} == set(range(1, 41))
    assert {v["controller.l0"] for v in values} == set(range(1, 41))
    assert 79 <= len(chosen) <= 89  # 40 + 40 - 1 one-value points, up to 10 random ones
    assert lazy.check_indices(limit=1000, combinations=10) == chosen  # seeded: the same sweep checks the same
    assert len(lazy.check_indices(limit=2000)) == 1600


def test_a_repeated_value_is_refused_at_plan_time(tmp_path, monkeypatch):
    s = spec(grid={"controller.lam": [5, 10, 5.0], "controller.l0": [1, 2]})
    with pytest.raises(SweepError, match=r"grid 'controller.lam' repeats its value at positions 1 and 3"):
        prepare_sweep(s, tmp_path / "s", check_all=2)


@pytest.fixture(scope="module")
def lazy_and_eager(tmp_path_factory):
    """One grid run lazily (checked on a sample, planned as it runs) and eagerly (validated whole)."""
    base = tmp_path_factory.mktemp("lazy")
    # t_settle 0.3 with T 0.2 is invalid: a combination no one-value check meets (T's first value is 0.4)
    s = spec_from_dict(
        {
            "base": str(PAPER),
            "set": {"simulation.iterations": 1},
            "grid": {"simulation.t_settle": [0.1, 0.3], "simulation.T": [0.4, 0.2]},
        },
        "test",
    )
    mp = pytest.MonkeyPatch()
    mp.setattr(prepare_module, "CHECK_COMBINATIONS", 0)
    try:
        lazy_prepared, lazy_result = serial(s, base / "lazy", check_all=1)
        eager_prepared, eager_result = serial(s, base / "eager", skip_invalid=True)
    finally:
        mp.undo()
    return s, base, (lazy_prepared, lazy_result), (eager_prepared, eager_result)


def test_a_lazy_sweep_refuses_an_invalid_point_as_it_runs_and_goes_on(lazy_and_eager):
    _, base, (prepared, result), _ = lazy_and_eager
    assert prepared.lazy is not None and prepared.checked == 3 and prepared.to_run == []
    manifest = load_manifest(base / "lazy")
    assert manifest.definition["lazy"] is True
    assert [e["status"] for e in manifest.points] == ["complete"] * 3
    (refused,) = manifest.skipped_invalid
    assert refused["values"] == {"simulation.t_settle": 0.3, "simulation.T": 0.2}
    assert "t_settle" in refused["error"]
    assert result.exit_code == 0 and result.ran == 3 and result.results == []  # streamed: in the database only


def test_a_lazy_sweep_gives_the_eager_sweeps_summary(lazy_and_eager):
    _, base, _, _ = lazy_and_eager
    assert rows(base / "lazy") == [{**r, "file": r["file"]} for r in rows(base / "eager")]


def test_a_lazy_sweep_resumes_from_its_definition_after_an_interrupt(lazy_and_eager, tmp_path, monkeypatch):
    s, base, _, _ = lazy_and_eager
    monkeypatch.setattr(prepare_module, "CHECK_COMBINATIONS", 0)
    out = tmp_path / "cut"
    prepared = prepare_sweep(s, out, check_all=1)

    class Stop(SerialExecutor):
        def collect(self, handle, task):
            raise KeyboardInterrupt  # the coordinator stops after its first point

    with pytest.raises(KeyboardInterrupt), Stop() as ex:
        run_sweep(prepared, ex)
    assert len(load_manifest(out).points) == 1  # the others were never reached: no entry
    again = prepare_sweep(None, out)  # --resume: the rest is planned from the recorded definition
    assert again.lazy is not None and again.lazy.count == 4
    with SerialExecutor() as ex:
        result = run_sweep(again, ex)
    assert result.exit_code == 0
    assert rows(out) == rows(base / "eager")


# ------------------------------------------------------------ list elements
def test_a_dotted_key_addresses_a_list_element_from_zero(tmp_path):
    s = spec(grid={"controller.observer.Kc.1": [3.0, 5.0]})
    prepared = prepare_sweep(s, tmp_path / "s")
    assert [p.cfg.controller.observer.Kc for p in prepared.to_run] == [[4.0, 3.0], [4.0, 5.0]]
    assert [e["values"] for e in prepared.manifest.points] == [
        {"controller.observer.Kc.1": 3.0},
        {"controller.observer.Kc.1": 5.0},
    ]
    assert load_config(PAPER, ["reference.amplitude.0=0.5"]).reference.amplitude == [0.5, 1.0]


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("controller.observer.Kc.2=1", r"list of 2 elements \(positions 0 to 1\), so it has no element 2"),
        ("controller.observer.Kc.first=1", "is a list, so 'first' names none of its elements"),
    ],
)
def test_a_list_element_that_is_not_there_is_named(override, message):
    with pytest.raises(ConfigError, match=message):
        load_config(PAPER, [override])


# ---------------------------------------------------------------- sampling
DISTS = {
    "uniform": ({"uniform": [0.5, 2.0]}, stats.uniform(0.5, 1.5)),
    "loguniform": ({"loguniform": [100.0, 10000.0]}, stats.loguniform(100.0, 10000.0)),
    "normal": ({"normal": [0.5, 0.1]}, stats.norm(0.5, 0.1)),
    "truncnormal": ({"truncnormal": [0.5, 0.2, 0.3, 1.0]}, stats.truncnorm(-1.0, 2.5, loc=0.5, scale=0.2)),
}


@pytest.mark.parametrize("name", list(DISTS))
def test_a_latin_hypercube_puts_one_draw_in_each_stratum_of_scipys_cdf(name):
    dist, frozen = DISTS[name]
    n = 256
    (values,) = draw(Sample(n=n, seed=3, method="latin_hypercube", params={"k.x": dist})).columns
    strata = np.floor(frozen.cdf(np.sort(np.asarray(values))) * n).astype(int)
    np.testing.assert_array_equal(strata, np.arange(n))


@pytest.mark.parametrize("name", list(DISTS))
def test_random_draws_follow_the_distribution(name):
    dist, frozen = DISTS[name]
    (values,) = draw(Sample(n=2000, seed=1, method="random", params={"k.x": dist})).columns
    assert stats.kstest(values, frozen.cdf).pvalue > 1e-3


def test_choice_and_sobol_and_halton_cover_their_targets():
    (picks,) = draw(Sample(n=300, method="latin_hypercube", params={"k.c": {"choice": ["a", "b", "c"]}})).columns
    assert sorted(picks.count(c) for c in "abc") == [100, 100, 100]
    for method in ("sobol", "halton"):
        (u,) = draw(Sample(n=1024, seed=2, method=method, params={"k.x": {"uniform": [0.0, 1.0]}})).columns
        # a low-discrepancy sequence fills every one of 64 bins about evenly (random draws would not be this even)
        counts = np.histogram(u, bins=64, range=(0, 1))[0]
        assert counts.min() >= 12 and counts.max() <= 20, (method, counts)


def test_the_same_file_and_seed_draw_the_same_values():
    params = {"k.x": {"normal": [0.0, 1.0]}, "k.y": {"choice": [1, 2, 3]}}
    for method in ("random", "sobol", "halton", "latin_hypercube"):
        a = draw(Sample(n=16, seed=5, method=method, params=params))
        b = draw(Sample(n=16, seed=5, method=method, params=params))
        c = draw(Sample(n=16, seed=6, method=method, params=params))
        assert [a.values(j) for j in range(16)] == [b.values(j) for j in range(16)]
        assert [a.values(j) for j in range(16)] != [c.values(j) for j in range(16)]


def test_sobol_warns_when_n_is_not_a_power_of_two(tmp_path):
    params = {"controller.lam": {"uniform": [5.0, 15.0]}}
    assert sobol_warning(Sample(n=16, method="sobol", params=params)) is None
    s = spec(sample={"n": 12, "method": "sobol", "params": params})
    prepared = prepare_sweep(s, tmp_path / "s")
    assert any("not a power of two" in w and "n: 8 or n: 16" in w for w in prepared.warnings)


@pytest.mark.parametrize(
    ("params", "message"),
    [
        ({"k.x": {"uniform": [2.0, 1.0]}}, "lower bound 2.0 must be below its upper 1.0"),
        ({"k.x": {"loguniform": [0.0, 1.0]}}, "bounds must be positive"),
        ({"k.x": {"normal": [0.0, -1.0]}}, "standard deviation must be positive"),
        ({"k.x": {"truncnormal": [0.0, 1.0, 0.0]}}, "truncnormal takes 4 finite numbers"),
        ({"k.x": {"beta": [1.0, 1.0]}}, "must be one distribution"),
        ({"k.x": {"choice": []}}, "choice takes a list"),
    ],
)
def test_a_bad_distribution_is_refused_when_the_file_is_read(params, message):
    with pytest.raises(SweepError, match=message):
        spec(sample={"n": 4, "params": params})


def test_samples_cross_the_grid_each_grid_point_gets_the_same_draws(tmp_path):
    sample = {"n": 3, "seed": 7, "params": {"controller.lam": {"uniform": [5.0, 15.0]}}}
    s = spec(grid={"controller.l0": [5.0, 10.0]}, sample=sample)
    prepared = prepare_sweep(s, tmp_path / "s")
    points = prepared.to_run
    assert [p.values["controller.l0"] for p in points] == [5.0] * 3 + [10.0] * 3
    assert [p.sample for p in points] == [0, 1, 2, 0, 1, 2]
    lams = [p.cfg.controller.lam for p in points]
    assert lams[:3] == lams[3:] and len(set(lams[:3])) == 3 and all(5 <= v <= 15 for v in lams)
    assert "controller.lam" in prepared.manifest.keys  # a summary column under its dotted key
    assert [e["sample"] for e in prepared.manifest.points] == [0, 1, 2, 0, 1, 2]
    alone = prepare_sweep(spec(grid={"controller.l0": [5.0, 10.0]}, sample={**sample, "cross": False}), tmp_path / "t")
    assert [(p.values.get("controller.l0"), p.sample) for p in alone.to_run] == [
        (5.0, None),
        (10.0, None),
        (None, 0),
        (None, 1),
        (None, 2),
    ]
    assert [p.cfg.controller.lam for p in alone.to_run][2:] == lams[:3]


def test_two_equal_choice_draws_are_two_points(tmp_path):
    s = spec(sample={"n": 6, "params": {"controller.lam": {"choice": [5.0, 10.0]}}})
    prepared = prepare_sweep(s, tmp_path / "s")
    assert len(prepared.to_run) == 6 and len({p.id for p in prepared.to_run}) == 6
    assert len({p.sha256 for p in prepared.to_run}) == 2  # two experiments, six samples


def test_a_draw_that_makes_the_config_invalid_is_a_refused_point(tmp_path):
    s = spec(sample={"n": 8, "seed": 0, "params": {GAMMA: {"uniform": [0.5, 1.5]}}})  # gamma1 <= 1
    prepared = prepare_sweep(s, tmp_path / "s")  # not refused: a drawn value may be invalid
    refused = prepared.manifest.skipped_invalid
    assert refused and len(refused) + len(prepared.to_run) == 8
    assert all(r["values"][GAMMA] > 1 and "less than or equal to 1" in r["error"] for r in refused)
    assert sorted(r["sample"] for r in refused) == sorted(set(range(8)) - {p.sample for p in prepared.to_run})


def test_a_large_dry_run_prints_the_count_a_sample_and_the_estimate(tmp_path):
    from conftest import cli_output
    from typer.testing import CliRunner

    from ailc_cli.cli import app

    sweep = tmp_path / "big.yaml"
    grid = {"controller.lam": list(range(1, 101)), "controller.l0": list(range(1, 101))}
    sweep.write_text(yaml.safe_dump({"base": str(PAPER), "set": TINY, "grid": grid}))
    result = CliRunner().invoke(app, ["sweep", str(sweep), "-o", str(tmp_path / "out"), "--dry-run", "--workers", "2"])
    text = cli_output(result, collapse=True)
    assert result.exit_code == 0, text
    assert "10,000 points, 10 of them shown" in text
    checked = int(re.search(r"Checked before the start: (\d+) points", text).group(1))
    assert 100 + 100 - 1 <= checked <= 100 + 100 - 1 + 200  # each value once, and 200 random combinations
    assert "of CPU on one core" in text and "with 2 workers" in text and "a worker and" in text
    assert not (tmp_path / "out").exists()
