"""``ailc report a.h5 b.h5 --compare``: overlaid figures labelled by run, and their errors."""

from __future__ import annotations

import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest
from conftest import CONFIGS, SMALL
from typer.testing import CliRunner

from ailc_cli import run_experiment
from ailc_cli.cli import app
from ailc_cli.report.compare import (
    fig_compare_convergence,
    fig_compare_settled,
    load_views,
    resolve_labels,
    write_compare,
)
from ailc_cli.report.context import ReportError
from ailc_cli.report.style import caption_of
from ailc_cli.storage.reader import load_results

runner = CliRunner()


@pytest.fixture(scope="module")
def gamma0_run(tmp_path_factory) -> Path:
    """The short paper case with gamma1 = gamma2 = 0 (configs/paper-gamma0.yaml)."""
    from ailc_cli import load_config

    path = tmp_path_factory.mktemp("g0") / "g0.h5"
    run_experiment(load_config(CONFIGS / "paper-gamma0.yaml", SMALL), path)
    return path


def test_convergence_overlays_every_run_per_joint(small_run, gamma0_run):
    views = load_views([small_run, gamma0_run])
    assert [v.label for v in views] == ["paper", "paper-gamma0"]
    fig = fig_compare_convergence(views)
    axes = np.array(fig.axes).reshape(2, 3)
    for i in range(2):
        for c, metric in enumerate(("sup_abs_ephi", "int_ephi_sq", "sup_abs_e_settled")):
            ax = axes[i, c]
            assert ax.get_yscale() == "log" and ax.get_ylabel() and "iteration" in ax.get_xlabel()
            for v in views:
                (ln,) = [x for x in ax.get_lines() if x.get_label() == v.label]
                np.testing.assert_array_equal(ln.get_xdata(), np.arange(1, v.J + 1))
                np.testing.assert_array_equal(ln.get_ydata(), v.data.metrics[metric][:, i])
    legend = [t.get_text() for t in fig.legends[0].get_texts()]
    assert legend == ["paper", "paper-gamma0"]
    assert "paper-gamma0: dt = 2.5e-05 s" in caption_of(fig)


def test_settled_bars_are_the_last_iteration_values(small_run, gamma0_run):
    views = load_views([small_run, gamma0_run], ["printed", "no iteration learning"])
    fig = fig_compare_settled(views)
    ax = fig.axes[0]
    for v in views:
        (bars,) = [c for c in ax.containers if c.get_label() == f"{v.label}, iteration {v.J}"]
        np.testing.assert_allclose([b.get_height() for b in bars], v.data.metrics["sup_abs_e_settled"][-1])
        (first,) = [ln for ln in ax.get_lines() if ln.get_gid() == f"first:{v.label}"]
        np.testing.assert_array_equal(first.get_ydata(), v.data.metrics["sup_abs_e_settled"][0])
    assert ax.get_yscale() == "log" and "rad" in ax.get_ylabel()
    assert [t.get_text() for t in ax.get_xticklabels()] == ["joint 1", "joint 2"]
    assert fig.legends


def test_labels_default_to_names_and_fall_back_to_stems(small_run, tmp_path):
    twin = tmp_path / "again.h5"
    shutil.copy(small_run, twin)
    datas = [load_results(small_run), load_results(twin)]
    assert resolve_labels(datas, None) == [small_run.stem, "again"]
    same = tmp_path / "x" / small_run.name
    same.parent.mkdir()
    shutil.copy(small_run, same)
    assert resolve_labels([datas[0], load_results(same)], None) == [f"{small_run.stem}#1", f"{small_run.stem}#2"]
    with pytest.raises(ReportError, match="2 --label given for 3"):
        resolve_labels(datas + [datas[0]], ["a", "b"])
    with pytest.raises(ReportError, match="given twice"):
        resolve_labels(datas, ["a", "a"])


def test_write_compare_files_and_unfinished_run(small_run, gamma0_run, tmp_path):
    diverged = tmp_path / "div.h5"
    shutil.copy(gamma0_run, diverged)
    with h5py.File(diverged, "r+") as f:
        f.attrs.update(status="diverged", message="diverged in iteration 4 near t = 0.3 s")
    r = write_compare([small_run, diverged], tmp_path / "cmp", labels=["g=0.5", "g=0"])
    assert set(r.figures) == {"convergence", "settled_error"}
    assert all(p.stat().st_size > 0 for p in r.figures.values())
    md = r.markdown.read_text(encoding="utf-8")
    assert md.splitlines()[0].startswith("**Not every run completed: g=0 is DIVERGED")
    assert "g=0.5" in md and "![convergence" in md
    assert r.html.read_text(encoding="utf-8").count("data:image/png;base64,") == 2


def test_cli_compare_with_labels(small_run, gamma0_run, tmp_path):
    out = tmp_path / "cmp"
    result = runner.invoke(
        app,
        [
            "report",
            str(small_run),
            str(gamma0_run),
            "--compare",
            "-o",
            str(out),
            "--label",
            "g=0.5",
            "--label",
            "g=0",
            "--format",
            "svg",
        ],
    )
    assert result.exit_code == 0, result.output
    assert (out / "convergence.svg").is_file() and (out / "settled_error.svg").is_file()
    assert "g=0.5" in result.output and "g=0" in result.output


@pytest.mark.parametrize(
    "extra, needle",
    [
        (["--label", "only-one"], "1 --label given for 2"),
        (["--format", "gif"], "Unknown figure format"),
    ],
)
def test_cli_compare_errors(small_run, gamma0_run, tmp_path, extra, needle):
    result = runner.invoke(
        app, ["report", str(small_run), str(gamma0_run), "--compare", "-o", str(tmp_path / "c"), *extra]
    )
    assert result.exit_code == 2 and needle in result.output and "Traceback" not in result.output


def test_cli_compare_needs_two_files_and_good_files(small_run, tmp_path):
    result = runner.invoke(app, ["report", str(small_run), "--compare"])
    assert result.exit_code == 2 and "at least two" in result.output
    result = runner.invoke(app, ["report", str(small_run), str(tmp_path / "missing.h5"), "--compare"])
    assert result.exit_code == 2 and "no such file" in result.output and "Traceback" not in result.output


def test_cli_compare_refuses_iteration(small_run, gamma0_run, tmp_path):
    result = runner.invoke(
        app, ["report", str(small_run), str(gamma0_run), "--compare", "--iteration", "2", "-o", str(tmp_path / "c")]
    )
    assert result.exit_code == 2 and "--iteration" in result.output and not (tmp_path / "c").exists()


def test_compare_names_the_controller_kind_and_marks_oracles(small_run, tmp_path):
    """Computed torque (B3) and pd with measured velocity (B1) are oracles: the compare report says so in its
    table, legends, captions and title, as validate, the single-run report and the sweep report do."""
    from ailc_cli import load_config

    runs = {}
    for name, ctl in {"ct": {"kind": "computed_torque"}, "pdm": {"kind": "pd", "velocity": "measured"}}.items():
        runs[name] = tmp_path / f"{name}.h5"
        data = {"name": name, "controller": ctl, "simulation": {"T": 1.0, "t_settle": 0.5, "iterations": 3}}
        run_experiment(load_config(None, data=data), runs[name])
    paths = [small_run, runs["ct"], runs["pdm"]]
    r = write_compare(paths, tmp_path / "cmp")
    head = [h[0] for h in r.table.headers]
    cells = [row[head.index("controller")] for row in r.table.rows]
    assert cells == ["ailc_ffnn", "computed_torque (oracle)", "pd (oracle)"]
    md = r.markdown.read_text(encoding="utf-8")
    assert "computed_torque (oracle)" in md and "ct (oracle) vs pdm (oracle)" in md
    views = load_views(paths)
    fig = fig_compare_convergence(views)
    assert [t.get_text() for t in fig.legends[0].get_texts()] == ["paper", "ct (oracle)", "pdm (oracle)"]
    assert "ct (oracle): dt = " in caption_of(fig) and "paper: dt = " in caption_of(fig)
    bars = fig_compare_settled(views)
    assert "ct (oracle), iteration 3" in [t.get_text() for t in bars.legends[0].get_texts()]
    out = runner.invoke(app, ["report", *map(str, paths), "--compare", "--table-only"])
    assert out.exit_code == 0 and "computed_torque (oracle)" in " ".join(out.output.split()), out.output
