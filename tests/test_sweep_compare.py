"""Sweeps that compare controllers (issue "Baselines, scenarios and comparisons"): axes of named variants.

The points are the product of the axes; a variant naming another controller
kind replaces the base's controller block; points are named by their
variants; ``iterations_to`` (B5) compares kinds on their common metrics; the
sweep report has the controller x scenario table.
"""

from __future__ import annotations

import csv
import json
import math
import re
from html.parser import HTMLParser
from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml
from conftest import CONFIGS, cli_output
from sweep_helpers import as_format_1
from typer.testing import CliRunner

from ailc_cli import load_config
from ailc_cli.cli import app
from ailc_cli.sweep import SerialExecutor, load_manifest, prepare_sweep, run_sweep
from ailc_cli.sweep.plan import plan_sweep
from ailc_cli.sweep.spec import SweepError, load_sweep_file
from ailc_cli.sweep.summary_columns import iterations_to
from ailc_cli.sweep.summary_table import read_summary

runner = CliRunner()
SHORT = {"simulation.T": 0.3, "simulation.t_settle": 0.1, "simulation.iterations": 2}
AXES = {
    "controller": {
        "ailc": {"controller": {"kind": "ailc_ffnn"}},
        "ct": {"controller": {"kind": "computed_torque", "Kp": 400.0, "Kd": 40.0}},
    },
    "scenario": {"nominal": {}, "noise": {"measurement": {"noise": {"sigma": 1.0e-3}}}},
}


def sweep_file(tmp_path: Path, **extra) -> Path:
    data = {"base": str(CONFIGS / "paper.yaml"), "set": SHORT, "axes": AXES, **extra}
    path = tmp_path / "compare.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))  # variants keep their order
    return path


def test_axes_expand_to_the_product_and_a_new_kind_replaces_the_block(tmp_path):
    spec = load_sweep_file(sweep_file(tmp_path))
    plan = plan_sweep(spec)
    assert not plan.invalid
    names = [(p.labels["controller"], p.labels["scenario"]) for p in plan.points]
    assert names == [("ailc", "nominal"), ("ailc", "noise"), ("ct", "nominal"), ("ct", "noise")]
    ct = plan.points[2].cfg.controller
    assert ct.kind == "computed_torque" and ct.Kp == 400.0  # none of the base's ailc_ffnn keys came along
    assert plan.points[0].cfg.controller.observer.Kc == [4.0, 4.0]  # the same kind merges into the base
    assert plan.points[1].cfg.measurement.noise.sigma == 1.0e-3
    assert len({p.sha256 for p in plan.points}) == 4


def test_points_are_named_by_the_variants_they_were_expanded_from_not_by_their_resolved_values(tmp_path):
    """A robot file's block replaces plant.from when the config resolves: its values no longer look like the
    variant's, and the old guess named the point after the {} variant."""
    robot = str(CONFIGS / "robots" / "paper_two_link.yaml")
    axes = {"plant": {"nominal": {}, "heavy": {"plant": {"from": robot, "m2": 6.0}}}, "scenario": AXES["scenario"]}
    spec = load_sweep_file(sweep_file(tmp_path, axes=axes))
    plan = plan_sweep(spec)
    assert [p.labels["plant"] for p in plan.points] == ["nominal", "nominal", "heavy", "heavy"]
    assert plan.points[2].cfg.plant.m2 == 6.0
    manifest = prepare_sweep(spec, tmp_path / "out").manifest  # what the summary's columns say
    assert [e["labels"]["plant"] for e in manifest.points] == ["nominal", "nominal", "heavy", "heavy"]


def test_two_empty_variants_are_named_apart_when_they_resolve_to_one_experiment(tmp_path):
    axes = {"controller": {"a": {}, "b": {}}}
    with pytest.raises(SweepError, match="Points controller=a and controller=b resolve to the same experiment"):
        plan_sweep(load_sweep_file(sweep_file(tmp_path, axes=axes)))


def test_a_variant_that_is_not_a_mapping_is_refused(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump({"base": str(CONFIGS / "paper.yaml"), "axes": {"controller": {"x": 3}}}))
    with pytest.raises(SweepError, match="controller.x"):
        load_sweep_file(path)


def test_iterations_to_is_the_first_iteration_below_on_every_joint():
    e = np.array([[2e-3, 5e-4], [9e-4, 2e-3], [9e-4, 9e-4], [1e-4, 1e-4]])
    assert iterations_to(e, 1e-3) == 3
    assert iterations_to(e, 1e-5) == -1
    assert iterations_to(np.empty((0, 2)), 1e-3) == -1


@pytest.fixture(scope="module")
def compared(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("compare")
    spec = load_sweep_file(sweep_file(tmp, iterations_to=5.0e-3))
    out = tmp / "sweep"
    with SerialExecutor() as ex:
        run_sweep(prepare_sweep(spec, out), ex)
    return out


def test_the_comparison_runs_and_its_summary_names_every_point(compared):
    with open(compared / "summary.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [(r["controller"], r["scenario"]) for r in rows] == [
        ("ailc", "nominal"),
        ("ailc", "noise"),
        ("ct", "nominal"),
        ("ct", "noise"),
    ]
    assert all(r["status"] == "complete" for r in rows)
    ct = [r for r in rows if r["controller"] == "ct"]
    assert ct[0]["sup_abs_e_settled_j1"] == ct[1]["sup_abs_e_settled_j1"]  # the oracle does not see the noise
    for r in rows:  # iterations_to from the point's own metrics, with the sweep file's threshold
        with __import__("h5py").File(compared / r["file"], "r") as f:
            expected = iterations_to(f["metrics/sup_abs_e_settled"][...], 5.0e-3)
        assert int(r["iterations_to"]) == expected
    assert load_manifest(compared).points[0]["labels"] == {"controller": "ailc", "scenario": "nominal"}


class _Cells(HTMLParser):
    def __init__(self):
        super().__init__()
        self.cells, self._in = [], False

    def handle_starttag(self, tag, attrs):
        self._in = tag in ("td", "th")

    def handle_data(self, data):
        if self._in and data.strip():
            self.cells.append(data.strip())


def test_the_report_has_the_controller_by_scenario_table_and_figures(compared, tmp_path):
    result = runner.invoke(app, ["report", str(compared), "-o", str(tmp_path / "r"), "--iterations-to", "1e-2"])
    assert result.exit_code == 0, cli_output(result)
    md = (tmp_path / "r" / "report.md").read_text()
    assert "## Comparison: controller x scenario" in md and "settled |e| < 0.01 rad" in md.replace("\\|", "|")
    assert (tmp_path / "r" / "compare_bars.png").stat().st_size > 0
    assert (tmp_path / "r" / "compare_convergence.png").stat().st_size > 0
    parser = _Cells()
    parser.feed((tmp_path / "r" / "report.html").read_text())
    assert "ct (oracle)" in parser.cells and "ailc" in parser.cells
    bad = runner.invoke(app, ["report", str(compared), "--iterations-to", "-1"])
    assert bad.exit_code == 2 and "iterations-to" in cli_output(bad) and "Traceback" not in cli_output(bad)


def test_a_resumed_comparison_keeps_the_names(compared):
    result = runner.invoke(app, ["sweep", "--resume", str(compared)])
    assert result.exit_code == 0, cli_output(result)
    assert re.search(r"4 points,\s+4\s+already\s+finished,\s+0\s+to\s+run", cli_output(result))
    assert [e["labels"]["controller"] for e in load_manifest(compared).points] == ["ailc", "ailc", "ct", "ct"]


def test_a_computed_torque_file_gets_a_report_that_calls_it_an_oracle(compared, tmp_path):
    """The single-run report draws what the kind records and says which paper figures it leaves out."""
    ct = [e for e in load_manifest(compared).points if e["labels"]["controller"] == "ct"][0]
    result = runner.invoke(app, ["report", str(compared / ct["file"]), "-o", str(tmp_path / "ct")])
    assert result.exit_code == 0, cli_output(result)
    md = (tmp_path / "ct" / "report.md").read_text()
    assert "computed_torque — ORACLE" in md
    assert "Not drawn: boundary_layer, parameters, terms, observer" in md and "computed_torque does not record" in md
    assert (tmp_path / "ct" / "convergence.png").is_file() and not (tmp_path / "ct" / "observer.png").exists()
    assert "Kp = 400" in md  # B3's defaults, resolved into the stored config


# ------------------------------------------------------------ the shipped comparisons
TINY = {"simulation.T": 0.1, "simulation.t_settle": 0.05, "simulation.iterations": 6}


def _shipped(name: str, tmp_path: Path, keep: dict[str, list[str]] | None = None):
    """A shipped comparison on a tiny horizon (6 iterations: the payload starts at 6), optionally fewer variants."""
    spec = load_sweep_file(CONFIGS / "compare" / name)
    spec.set = {**spec.set, **TINY}
    spec.output = str(tmp_path / "out")
    if keep:
        spec.axes = {
            a: {v: p for v, p in variants.items() if a not in keep or v in keep[a]} for a, variants in spec.axes.items()
        }
    return spec


#: The scenarios of each shipped comparison beyond the four common ones (issue 23: the Panda's URDF torque limits).
EXTRA_SCENARIOS = {"panda/compare.yaml": {"torque_limits"}}


@pytest.mark.parametrize("name", ["paper.yaml", "puma560/compare.yaml", "panda/compare.yaml", "ur5/compare.yaml"])
def test_every_point_of_the_shipped_comparisons_validates(name, tmp_path):
    spec = _shipped(name, tmp_path)
    plan = plan_sweep(spec)
    assert not plan.invalid, [p.error for p in plan.invalid]
    extra = EXTRA_SCENARIOS.get(name, set())
    assert len(plan.points) == 7 * (4 + len(extra))
    assert {p.labels["controller"] for p in plan.points} == {
        "ailc_ffnn_g0",
        "ailc_ffnn_g0.5",
        "ailc_ffnn_g1",
        "pd",
        "pd_ilc",
        "p_ilc",
        "computed_torque",
    }
    assert {p.labels["scenario"] for p in plan.points} == {"nominal", "noise", "payload", "varying_disturbance", *extra}


def test_the_paper_comparison_runs_end_to_end_on_a_short_horizon(tmp_path):
    spec = _shipped("paper.yaml", tmp_path)
    with SerialExecutor() as ex:
        result = run_sweep(prepare_sweep(spec, tmp_path / "out"), ex)
    assert result.exit_code == 0
    with open(tmp_path / "out" / "summary.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 28 and {r["status"] for r in rows} == {"complete"}


def test_the_puma_comparison_runs_end_to_end_on_a_short_horizon(tmp_path):
    """Every point of the shipped Puma comparison: its baselines' steppers (the PD family's and computed
    torque's on serial_dh) are compiled here and nowhere else in the suite."""
    spec = _shipped("puma560/compare.yaml", tmp_path)
    with SerialExecutor() as ex:
        result = run_sweep(prepare_sweep(spec, tmp_path / "out"), ex)
    assert result.exit_code == 0
    with open(tmp_path / "out" / "summary.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 28 and {r["status"] for r in rows} == {"complete"}
    assert {r["controller.kind"] for r in rows} == {"ailc_ffnn", "pd", "pd_ilc", "p_ilc", "computed_torque"}
    assert all(r["sup_abs_e_j6"] not in ("", "nan") for r in rows)  # six joints, each with its metric


#: The URDF comparisons on a tinier horizon than TINY: 5 iterations (their payload starts at 5) of T = 0.02 s.
URDF_TINY = {"simulation.T": 0.02, "simulation.t_settle": 0.01, "simulation.iterations": 5}


@pytest.mark.parametrize("name,joints", [("panda", 7), ("ur5", 6)])
def test_the_urdf_comparisons_run_end_to_end_on_a_short_horizon(name, joints, tmp_path):
    """Issue 23: every point of the shipped Panda and UR5 comparisons, end to end. Both arms are the urdf kind, so
    the second reuses the first's compiled steppers (the robot is data, issue 19); the baselines' gains are checked
    against the inertia they were chosen from, and the Panda's torque-limit scenario clips to the URDF's efforts."""
    spec = _shipped(f"{name}/compare.yaml", tmp_path)
    spec.set = {**spec.set, **URDF_TINY}
    plan = plan_sweep(spec)
    # the PD family's gains: each joint a mass-spring-damper at 10 rad/s, damping 0.9, on M_ii at qd(0)
    from ailc_cli.plants import build

    nominal = next(p.cfg for p in plan.points if p.labels == {"controller": "pd", "scenario": "nominal"})
    m = np.diag(build(nominal.plant).inertia(np.asarray(nominal.reference.offset)))
    np.testing.assert_allclose(nominal.controller.Kp, 100.0 * m, rtol=2e-3)
    np.testing.assert_allclose(nominal.controller.Kd, 18.0 * m, rtol=2e-3)
    if name == "panda":
        limited = next(p.cfg for p in plan.points if p.labels["scenario"] == "torque_limits")
        assert limited.plant.torque_limit == [87.0] * 4 + [12.0] * 3
    with SerialExecutor() as ex:
        result = run_sweep(prepare_sweep(spec, tmp_path / "out"), ex)
    with open(tmp_path / "out" / "summary.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == len(plan.points)
    assert {r["controller.kind"] for r in rows} == {"ailc_ffnn", "pd", "pd_ilc", "p_ilc", "computed_torque"}
    assert result.exit_code == 0, [(r["controller"], r["scenario"], r["status"]) for r in rows]
    assert {r["status"] for r in rows} == {"complete"}
    assert all(r[f"sup_abs_e_j{joints}"] not in ("", "nan") for r in rows)  # every joint has its metric
    if name == "panda":  # the applied torque never exceeds the URDF's effort, whatever the law asked for
        for r in (r for r in rows if r["scenario"] == "torque_limits"):
            sup = [float(r[f"sup_abs_u_j{j}"]) for j in range(1, 8)]
            assert all(u <= lim * (1 + 1e-12) for u, lim in zip(sup, [87.0] * 4 + [12.0] * 3, strict=True)), sup


def test_an_invalid_variant_is_named_by_its_variants_not_its_raw_values(tmp_path):
    axes = {
        **AXES,
        "controller": {**AXES["controller"], "bad_ct": {"controller": {"kind": "computed_torque", "Kp": -1.0}}},
    }
    path = sweep_file(tmp_path, axes=axes)
    result = runner.invoke(app, ["sweep", str(path), "--dry-run", "-o", str(tmp_path / "out")])
    out = cli_output(result)
    assert result.exit_code == 2, out
    assert "2 of 6 sweep points are invalid" in out
    assert "[controller=bad_ct scenario=nominal]" in out and "[controller=bad_ct scenario=noise]" in out
    assert "controller.kind" not in out.split("invalid", 1)[1]  # no raw dotted values in the listing
    assert "Kp" in out  # the reason still names the field
    # skipped, they are named the same way on the terminal and in the manifest
    result = runner.invoke(app, ["sweep", str(path), "--skip-invalid", "-o", str(tmp_path / "out")])
    assert result.exit_code == 0, cli_output(result)
    assert "[controller=bad_ct scenario=noise]" in cli_output(result)
    skipped = load_manifest(tmp_path / "out").skipped_invalid
    assert [s["labels"] for s in skipped] == [
        {"controller": "bad_ct", "scenario": "nominal"},
        {"controller": "bad_ct", "scenario": "noise"},
    ]


# ------------------------------------------------------------ scripts/compare_step_check.py
def _step_check_script():
    import importlib.util

    path = Path(__file__).resolve().parents[1] / "scripts" / "compare_step_check.py"
    spec = importlib.util.spec_from_file_location("compare_step_check", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_step_check_script_compares_a_comparison_with_itself_at_half_the_step(compared, tmp_path, capsys):
    script = _step_check_script()
    fine = tmp_path / "fine"
    path = sweep_file(tmp_path, iterations_to=5.0e-3)
    result = runner.invoke(app, ["sweep", str(path), "--set", "simulation.dt=1.25e-5", "-o", str(fine)])
    assert result.exit_code == 0, cli_output(result)
    rows, names, dt_a, dt_b = script.compare(compared, fine)
    assert names == ["controller", "scenario"] and (dt_a, dt_b) == (2.5e-5, 1.25e-5)

    def csv_rows(d):
        with open(d / "summary.csv", newline="") as fh:
            return {(r["controller"], r["scenario"]): r for r in csv.DictReader(fh)}

    a, b = csv_rows(compared), csv_rows(fine)
    seen = set()
    for ctl, scen, col, va, vb, change, flagged in rows:
        assert va == float(a[ctl, scen][col]) and vb == float(b[ctl, scen][col])
        assert change == pytest.approx(abs(va - vb) / max(abs(va), abs(vb), 1e-12), rel=1e-12)
        assert flagged == (change > 0.02)
        seen.add((ctl, scen, col))
    for key in a:  # every point, its counts and every joint of the three B5 metrics
        for col in ("iterations_completed", "iterations_to", "sup_abs_e_settled_j2", "l2_u_j1", "sup_abs_u_j2"):
            assert (*key, col) in seen
    # the counts of these short runs do not move; the paper controller's switching effort does, and the smooth
    # loop of computed torque (an oracle, exact model) is step-converged in every number
    assert not any(r[-1] for r in rows if r[2] in ("iterations_completed", "iterations_to"))
    assert any(r[-1] for r in rows if r[0] == "ailc" and r[2].startswith(("l2_u", "sup_abs_u")))
    assert not any(r[-1] for r in rows if r[0] == "ct")
    assert not any(r[-1] for r in script.compare(compared, fine, tolerance=math.inf)[0])

    assert script.main([str(compared), str(fine)]) == 0
    out = capsys.readouterr().out
    assert out.startswith("| controller | scenario | column | dt = 2.5e-05 | dt = 1.25e-05 | relative change |")
    assert f"{sum(r[-1] for r in rows)} of {len(rows)} numbers change by more than 2 %" in out


def test_the_step_check_script_refuses_sweeps_with_other_points(compared, tmp_path, capsys):
    script = _step_check_script()
    other = tmp_path / "other"
    axes = {"controller": {"ailc": AXES["controller"]["ailc"]}, "scenario": AXES["scenario"]}
    result = runner.invoke(app, ["sweep", str(sweep_file(tmp_path, axes=axes)), "-o", str(other)])
    assert result.exit_code == 0, cli_output(result)
    assert script.main([str(compared), str(other)]) == 2
    assert "do not have the same points" in capsys.readouterr().err
    # --subset (issue 23: a step check on a table's leading points): the other sweep's points only, counted
    assert script.main(["--subset", str(compared), str(other)]) == 0
    out = capsys.readouterr().out
    assert "Compared 2 of the 4 points (--subset)" in out
    rows = script.compare(compared, other, subset=True)[0]
    assert {(r[0], r[1]) for r in rows} == {("ailc", "nominal"), ("ailc", "noise")}
    assert not any(r[-1] for r in rows)  # the same points at the same step: nothing moves
    assert script.main(["--subset", str(other), str(compared)]) == 2  # the finer one may not hold more points
    assert "do not have the same points" in capsys.readouterr().err
    assert script.main([str(compared), str(tmp_path / "nowhere")]) == 2
    assert "sweep.yaml" in capsys.readouterr().err


def test_the_summary_counts_iterations_to_with_the_sweep_files_threshold_also_on_resume(tmp_path):
    """10 rad: every point is below it at its first iteration (the default 1e-3 would give -1)."""
    out = tmp_path / "sweep"
    result = runner.invoke(
        app, ["sweep", str(sweep_file(tmp_path, iterations_to=10.0)), "-o", str(out), "--workers", "1"]
    )
    assert result.exit_code == 0, cli_output(result)
    for rebuilt in (False, True):
        if rebuilt:  # the summary is rebuilt by a resume, from the threshold the manifest recorded
            (out / "summary.csv").unlink()
            (out / "summary.h5").unlink()
            result = runner.invoke(app, ["sweep", "--resume", str(out), "--workers", "1"])
            assert result.exit_code == 0, cli_output(result)
        with open(out / "summary.csv", newline="") as fh:
            assert [r["iterations_to"] for r in csv.DictReader(fh)] == ["1"] * 4
        assert read_summary(out / "summary.h5").attrs["iterations_to_threshold"] == 10.0


@pytest.mark.parametrize(
    ("axis", "clash"),
    [
        ("status", "the summary column 'status'"),
        ("point_id", "the summary column 'point_id'"),
        ("file", "the summary column 'file'"),
        ("iterations_to", "the summary column 'iterations_to'"),
        ("message", "the summary column 'message'"),
        ("controller.kind", "the swept key 'controller.kind'"),
        ("sup_abs_e_j1", "the metric column 'sup_abs_e_j1'"),
    ],
)
def test_an_axis_named_like_a_summary_column_is_refused_when_the_file_is_loaded(tmp_path, axis, clash):
    path = sweep_file(tmp_path, axes={"controller": AXES["controller"], axis: AXES["scenario"]})
    with pytest.raises(SweepError, match=re.escape(f"Axis '{axis}' is named like {clash}")):
        load_sweep_file(path)
    result = runner.invoke(app, ["sweep", str(path), "-o", str(tmp_path / "out")])
    out = cli_output(result)
    assert result.exit_code == 2 and f"Axis '{axis}'" in out and "Fix:" in out and "Traceback" not in out
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    ("axes", "needle"),
    [
        ({"": AXES["scenario"]}, "An axis of the sweep has an empty name"),
        ({"scenario": {"": {}, "noise": AXES["scenario"]["noise"]}}, "A variant of axis 'scenario' has an empty name"),
    ],
)
def test_an_axis_or_variant_without_a_name_is_refused(tmp_path, axes, needle):
    with pytest.raises(SweepError, match=needle):
        load_sweep_file(sweep_file(tmp_path, axes=axes))


def test_resuming_a_folder_whose_axis_clashes_with_a_column_is_refused_without_a_traceback(compared, tmp_path):
    """A folder made before the check (its axis 'status' crashed every summary) gets one paragraph, exit 2."""
    import shutil

    folder = tmp_path / "old"
    shutil.copytree(compared, folder)
    as_format_1(folder)
    text = (folder / "sweep.yaml").read_text().replace("scenario:", "status:")
    (folder / "sweep.yaml").write_text(text)
    result = runner.invoke(app, ["sweep", "--resume", str(folder)])
    out = cli_output(result)
    assert result.exit_code == 2, out
    assert "Axis 'status' is named like the summary column 'status'" in out and "Traceback" not in out


def test_points_of_axes_and_a_grid_are_named_by_their_variants_and_their_grid_values(tmp_path):
    path = sweep_file(tmp_path, grid={"plant.m2": [5.0, 6.0]})
    out = tmp_path / "out"
    result = runner.invoke(app, ["sweep", str(path), "-o", str(out), "--workers", "1"])
    text = cli_output(result)
    assert result.exit_code == 0, text
    assert "controller=ct scenario=noise m2=5.0" in text and "controller=ct scenario=noise m2=6.0" in text
    dry = runner.invoke(app, ["sweep", str(path), "-o", str(out), "--dry-run"])  # every point done: no estimate
    assert dry.exit_code == 0 and re.search(r"controller\s.*scenario\s.*plant\.m2\s.*state", cli_output(dry))
    result = runner.invoke(app, ["report", str(out), "-o", str(tmp_path / "r")])
    assert result.exit_code == 0, cli_output(result)
    md = (tmp_path / "r" / "report.md").read_text()
    comparison = md.split("## Comparison", 1)[1].split("##", 1)[0]
    header, _, *body = [line for line in comparison.splitlines() if line.startswith("|")]
    assert header.startswith("| controller | scenario | m2 |")
    assert len({tuple(line.split("|")[1:4]) for line in body}) == 8  # eight rows, eight names


def test_invalid_points_of_axes_and_a_grid_are_listed_with_their_grid_values(tmp_path):
    axes = {**AXES, "controller": {"bad_ct": {"controller": {"kind": "computed_torque", "Kp": -1.0}}}}
    path = sweep_file(tmp_path, axes=axes, grid={"plant.m2": [5.0, 6.0]})
    result = runner.invoke(app, ["sweep", str(path), "--dry-run", "-o", str(tmp_path / "out")])
    out = cli_output(result)
    assert result.exit_code == 2, out
    for name in (
        "scenario=nominal m2=5.0",
        "scenario=noise m2=5.0",
        "scenario=nominal m2=6.0",
        "scenario=noise m2=6.0",
    ):
        assert f"[controller=bad_ct {name}]" in out


def test_the_table_only_report_of_a_comparison_names_points_by_their_variants(compared):
    result = runner.invoke(app, ["report", str(compared), "--table-only"])
    out = cli_output(result)
    assert result.exit_code == 0, out
    header = out.splitlines()[0].split()
    assert header[:3] == ["point", "controller", "scenario"], header
    assert '"computed_torque"' not in out and "null" not in out and " ct " in out


def test_file_names_in_variants_set_and_grid_are_relative_to_the_sweep_file(tmp_path, monkeypatch):
    folder = tmp_path / "sweeps"
    folder.mkdir()
    t = np.arange(0, 0.6 + 1e-12, 1e-3)
    np.save(folder / "sine.npy", np.column_stack([t, np.sin(t), np.sin(t)]))
    np.save(folder / "cosine.npy", np.column_stack([t, np.cos(t), np.cos(t)]))
    axes = {"reference": {"sine": {"reference": {"kind": "table", "path": "sine.npy"}}}}
    robot = {"controller": {"ailc": {}, "heavy": {"plant": {"from": "../robots/arm.yaml"}}}}
    (tmp_path / "robots").mkdir()
    (tmp_path / "robots" / "arm.yaml").write_text(yaml.safe_dump({"plant": {"kind": "two_link_planar", "m2": 6.0}}))
    cases = [
        {"axes": axes},
        {"axes": robot},
        {"axes": {}, "set": {**SHORT, "reference": {"kind": "table", "path": "sine.npy"}}},
        {
            "axes": {},
            "set": {**SHORT, "reference": {"kind": "table", "path": "sine.npy"}},
            "grid": {"reference.path": ["sine.npy", "cosine.npy"]},
        },
    ]
    paths = []
    for k, extra in enumerate(cases):
        path = sweep_file(folder, **extra).rename(folder / f"s{k}.yaml")
        paths.append(path)
    monkeypatch.chdir(tmp_path)  # neither file is here
    for path in paths:
        plan = plan_sweep(load_sweep_file(path))
        assert not plan.invalid, [p.error for p in plan.invalid]
    assert plan.points[1].cfg.reference.path == str((folder / "cosine.npy").resolve())
    assert plan_sweep(load_sweep_file(paths[1])).points[1].cfg.plant.m2 == 6.0
    result = runner.invoke(app, ["sweep", str(paths[0].relative_to(tmp_path)), "-o", "out", "--dry-run"])
    assert result.exit_code == 0, cli_output(result)


def test_a_variant_naming_a_robot_file_replaces_the_base_plant_with_the_files(tmp_path):
    """Like another kind: the base's plant values (m1 = 10) must not override the robot file's."""
    robot = tmp_path / "arm.yaml"
    robot.write_text(yaml.safe_dump({"plant": {"kind": "two_link_planar", "m1": 3.0}}))
    axes = {"plant": {"paper": {}, "light": {"plant": {"from": str(robot), "m2": 6.0}}}}
    points = plan_sweep(load_sweep_file(sweep_file(tmp_path, axes=axes))).points
    assert (points[0].cfg.plant.m1, points[0].cfg.plant.m2) == (10.0, 5.0)
    assert (points[1].cfg.plant.m1, points[1].cfg.plant.m2) == (3.0, 6.0)


def test_a_robot_file_variant_is_rebuilt_from_the_manifest_alone(tmp_path):
    """The manifest records plant.from, which resolving leaves out of the config: --resume DIR (no sweep file)
    rebuilds the same point, instead of the base arm under the variant's name and a new hash."""
    robot = tmp_path / "arm.yaml"
    robot.write_text(yaml.safe_dump({"plant": {"kind": "two_link_planar", "m1": 3.0}}))
    axes = {"plant": {"paper": {}, "light": {"plant": {"from": str(robot), "m2": 6.0}}}}
    spec = load_sweep_file(sweep_file(tmp_path, axes=axes))
    out = tmp_path / "out"
    first = prepare_sweep(spec, out)
    out.mkdir()
    first.manifest.save(out)
    again = prepare_sweep(None, out)
    assert not again.warnings
    arms = {p.labels["plant"]: (p.cfg.plant.m1, p.cfg.plant.m2) for p in again.to_run}
    assert arms == {"paper": (10.0, 5.0), "light": (3.0, 6.0)}
    assert {p.id for p in again.to_run} == {p.id for p in first.to_run}
    assert len(prepare_sweep(spec, out).manifest.points) == 2  # the sweep file again: the same two points


def _recorded_light_arm(tmp_path: Path) -> tuple[Path, Path, Path]:
    """A two-point sweep directory whose 'light' variant reads a robot file; (robot file, sweep file, folder)."""
    robot = tmp_path / "arm.yaml"
    robot.write_text(yaml.safe_dump({"plant": {"kind": "two_link_planar", "m1": 3.0}}))
    axes = {"plant": {"paper": {}, "light": {"plant": {"from": str(robot), "m2": 6.0}}}}
    path = sweep_file(tmp_path, axes=axes)
    out = tmp_path / "out"
    out.mkdir()
    prepare_sweep(load_sweep_file(path), out).manifest.save(out)
    return robot, path, out


def test_an_edited_robot_file_of_a_variant_stops_a_resume_that_would_rerun_its_points_silently(tmp_path):
    """--resume DIR reads a variant's robot file again: an edit changed the point's experiment, and the resume
    reran it under a new name with a warning that blamed the ailc version. Now it is refused, naming the
    file and the point, unless --force; the base's points are not touched either way."""
    robot, path, out = _recorded_light_arm(tmp_path)
    before = {e["labels"]["plant"]: e["id"] for e in load_manifest(out).points}
    assert load_manifest(out).entry(before["light"])["inputs"].keys() == {str(robot)}
    robot.write_text(yaml.safe_dump({"plant": {"kind": "two_link_planar", "m1": 4.0}}))
    for spec in (None, load_sweep_file(path)):  # --resume DIR, and the sweep file again
        with pytest.raises(SweepError) as caught:
            prepare_sweep(spec, out)
        message = str(caught.value)
        assert f"File '{robot}' changed since sweep directory '{out}'" in message, message
        assert f"{before['light']} [plant=light]" in message and before["paper"] not in message, message
        assert "Fix: restore the file" in message and "--force" in message, message
    forced = prepare_sweep(None, out, force=True)
    (warning,) = forced.warnings
    assert f"point {before['light']} [plant=light] reads '{robot}', edited since it was recorded" in warning
    after = {p.labels["plant"]: p for p in forced.points.values()}
    assert after["paper"].id == before["paper"] and after["light"].id != before["light"]
    assert after["light"].cfg.plant.m1 == 4.0
    forced.manifest.save(out)
    assert not prepare_sweep(None, out).warnings  # the manifest now records the edited file's bytes


def test_an_edit_that_leaves_a_robot_file_variant_unchanged_resumes_as_before(tmp_path):
    robot, _, out = _recorded_light_arm(tmp_path)
    ids = load_manifest(out).ids()
    robot.write_text(robot.read_text() + "# a comment: the same arm\n")
    again = prepare_sweep(None, out)
    assert not again.warnings and set(again.points) == ids


def test_an_edited_table_reference_of_the_base_stops_a_resume_of_every_point(tmp_path):
    t = np.linspace(0.0, 0.5, 101)
    table = tmp_path / "traj.csv"
    np.savetxt(table, np.c_[t, np.sin(t), np.sin(t)], delimiter=",")
    path = sweep_file(tmp_path, set={**SHORT, "reference": {"kind": "table", "path": "traj.csv"}})
    out = tmp_path / "out"
    out.mkdir()
    prepare_sweep(load_sweep_file(path), out).manifest.save(out)
    np.savetxt(table, np.c_[t, np.sin(t), 0.5 * np.sin(t)], delimiter=",")
    every_point = r"File '.*traj\.csv' changed since .*: (\w{16} \[[^]]+\], ){2}\w{16} .* and 1 more\."
    with pytest.raises(SweepError, match=every_point):
        prepare_sweep(None, out)


def test_a_manifest_without_recorded_files_says_which_file_may_have_changed(tmp_path):
    """Folders of earlier ailc versions record no inputs: the warning names the file instead of only the version."""
    robot, _, out = _recorded_light_arm(tmp_path)
    manifest = load_manifest(out)
    for e in manifest.points:
        e.pop("inputs", None)
    manifest.save(out)
    robot.write_text(yaml.safe_dump({"plant": {"kind": "two_link_planar", "m1": 4.0}}))
    (warning,) = prepare_sweep(None, out).warnings
    assert f"[plant=light] resolves to another config hash (it reads '{robot}': if that was not edited" in warning


def test_an_edit_that_makes_two_points_one_experiment_is_refused_even_with_force(tmp_path):
    """Found by review: grid plant.from: [a, b], then b := a. --resume --force listed four entries under two ids
    (the summary had duplicate rows, the a-points were gone); the same happened on a plain --resume of a folder
    without recorded inputs."""
    arms = []
    for name, m1 in (("a", 10.0), ("b", 8.0)):
        arm = tmp_path / f"{name}.yaml"
        arm.write_text(yaml.safe_dump({"plant": {"kind": "two_link_planar", "m1": m1}}))
        arms.append(str(arm))
    path = sweep_file(tmp_path, axes={}, grid={"plant.from": arms})
    out = tmp_path / "out"
    out.mkdir()
    prepare_sweep(load_sweep_file(path), out).manifest.save(out)
    Path(arms[1]).write_text(Path(arms[0]).read_text())
    for force in (False, True):
        with pytest.raises(SweepError) as caught:
            prepare_sweep(None, out, force=force)
        if force:
            message = str(caught.value)
            assert "that were different experiments now resolve to the same one" in message, message
            assert f"a file they read ('{arms[0]}', '{arms[1]}') was edited" in message and "Fix: restore" in message
    assert len(load_manifest(out).ids()) == 2  # nothing written


def test_the_same_command_after_an_edit_of_a_file_in_set_names_the_file_not_only_the_base(tmp_path):
    """A robot file in set is part of the base: the refusal said 'the base config differs' of an untouched base."""
    robot = tmp_path / "arm.yaml"
    robot.write_text(yaml.safe_dump({"plant": {"kind": "two_link_planar", "m1": 3.0}}))
    path = sweep_file(tmp_path, axes={"only": {"one": {}}}, set={**SHORT, "plant.from": str(robot)})
    out = tmp_path / "out"
    out.mkdir()
    prepare_sweep(load_sweep_file(path), out).manifest.save(out)
    robot.write_text(yaml.safe_dump({"plant": {"kind": "two_link_planar", "m1": 4.0}}))
    with pytest.raises(
        SweepError,
        match=rf"The base config differs .* It reads '{robot}', edited since .* restore the "
        "base config or that file",
    ):
        prepare_sweep(load_sweep_file(path), out)
    with pytest.raises(SweepError, match=rf"File '{robot}' changed since"):
        prepare_sweep(None, out)


def test_a_deleted_robot_file_is_named_with_the_fix_of_restoring_it(tmp_path):
    robot, _, out = _recorded_light_arm(tmp_path)
    robot.unlink()
    with pytest.raises(SweepError) as caught:
        prepare_sweep(None, out)
    message = str(caught.value)
    assert f"It reads '{robot}': one may have been edited or removed since." in message, message
    assert "Fix for the sweep: restore that file, or start the sweep in a new directory with -o." in message


def test_a_manifest_whose_recorded_files_are_mangled_is_refused_as_unreadable(tmp_path):
    robot, _, out = _recorded_light_arm(tmp_path)
    as_format_1(out)
    text = (out / "sweep.yaml").read_text()
    (out / "sweep.yaml").write_text(re.sub(r"inputs: \{[^}]*\}", "inputs: [oops]", text))
    with pytest.raises(SweepError, match=r"Cannot read sweep manifest .* mangles .*points\[\]\.inputs"):
        prepare_sweep(None, out)


def test_a_robot_file_in_set_replaces_the_base_plant_as_a_variant_does(tmp_path):
    robot = tmp_path / "arm.yaml"
    robot.write_text(yaml.safe_dump({"plant": {"kind": "two_link_planar", "m1": 3.0}}))
    path = sweep_file(tmp_path, axes={"only": {"one": {}}}, set={**SHORT, "plant.from": str(robot)})
    (point,) = plan_sweep(load_sweep_file(path)).points
    assert (point.cfg.plant.m1, point.cfg.plant.m2) == (3.0, 5.0)  # the file's m1, the default m2 (not the base's)


def test_a_kind_in_set_replaces_the_base_block_as_a_variant_does(tmp_path):
    """set: {reference.kind: table, reference.path: ...} as dotted keys: the sinusoid's own keys do not stay."""
    t = np.linspace(0.0, 0.5, 101)
    np.savetxt(tmp_path / "traj.csv", np.c_[t, np.sin(t), np.sin(t)], delimiter=",")
    path = sweep_file(
        tmp_path, axes={"only": {"one": {}}}, set={**SHORT, "reference.kind": "table", "reference.path": "traj.csv"}
    )
    plan = plan_sweep(load_sweep_file(path))
    assert not plan.invalid, [p.error for p in plan.invalid]
    assert plan.points[0].cfg.reference.kind == "table"


@pytest.mark.parametrize("key", ["iterations_to", "threshold"])
@pytest.mark.parametrize("value", [math.inf, math.nan, 0.0])
def test_a_sweep_file_threshold_that_is_not_positive_and_finite_is_refused(tmp_path, key, value):
    with pytest.raises(SweepError, match=rf"{key}: .* is not a positive finite number\. Fix:"):
        load_sweep_file(sweep_file(tmp_path, **{key: value}))


@pytest.mark.parametrize("text", ["inf", "1e400", "nan", "abc", "0"])
def test_a_threshold_option_that_is_not_a_positive_finite_number_is_one_paragraph(compared, tmp_path, text):
    for args, option in (
        (["report", str(compared), "-o", str(tmp_path / "r"), "--iterations-to", text], "--iterations-to"),
        (["sweep", "--resume", str(compared), "--threshold", text], "--threshold"),
    ):
        result = runner.invoke(app, args)
        out = cli_output(result)
        assert result.exit_code == 2, out
        assert out.startswith(f"error: {option} ") and "Fix:" in out, out
        assert "Traceback" not in out and "╭" not in out  # not Typer's box
    assert not (tmp_path / "r").exists()
    # a results file's report has no comparison table: the option is refused there, not ignored
    point = compared / load_manifest(compared).points[0]["file"]
    result = runner.invoke(app, ["report", str(point), "-o", str(tmp_path / "r"), "--iterations-to", text])
    assert result.exit_code == 2 and "--iterations-to" in cli_output(result) and not (tmp_path / "r").exists()


def test_file_names_given_on_the_command_line_are_read_as_ailc_run_reads_them_and_recorded_absolute(
    tmp_path, monkeypatch
):
    """Found by review: 'ailc sweep paper.yaml --set plant.from=arm.yaml' recorded 'arm.yaml' as written, so
    --resume DIR from another folder said the file was missing, or read (and with --force ran) another
    folder's arm.yaml. --set, --grid and --zip values are read relative to the config's folder, as
    'ailc run --set' reads them (the second review: the sweep read them from the current directory, so the
    same --set that ran with 'ailc run' failed, with a fix naming the config's folder), and recorded absolute."""
    from ailc_cli.sweep import spec_from_options

    here = tmp_path / "here"
    here.mkdir()
    (here / "paper.yaml").write_text((CONFIGS / "paper.yaml").read_text())
    (here / "arm.yaml").write_text(yaml.safe_dump({"plant": {"kind": "two_link_planar", "m1": 3.0}}))
    t = np.linspace(0.0, 0.5, 101)
    np.savetxt(here / "traj.csv", np.c_[t, np.sin(t), np.sin(t)], delimiter=",")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "arm.yaml").write_text(yaml.safe_dump({"plant": {"kind": "two_link_planar", "m1": 9.0}}))
    monkeypatch.chdir(elsewhere)  # the shell is elsewhere, with an arm.yaml of its own
    sets = [f"{k}={v}" for k, v in SHORT.items()] + ["reference.kind=table", "reference.path=traj.csv"]
    run_cfg = load_config(here / "paper.yaml", ["plant.from=arm.yaml", *sets])
    spec = spec_from_options(here / "paper.yaml", grid=["plant.from=arm.yaml"], set_=sets)
    out = tmp_path / "out"
    out.mkdir()
    prepare_sweep(spec, out).manifest.save(out)
    (entry,) = load_manifest(out).points
    assert set(entry["inputs"]) == {str(here / "arm.yaml"), str(here / "traj.csv")}
    monkeypatch.chdir(tmp_path)
    again = prepare_sweep(None, out)
    assert not again.warnings and set(again.points) == {entry["id"]}
    (point,) = again.points.values()
    assert point.cfg.plant.m1 == 3.0 and point.cfg.reference.path == str(here / "traj.csv")
    assert (run_cfg.plant.m1, run_cfg.reference.path) == (point.cfg.plant.m1, point.cfg.reference.path)


def test_a_changed_base_names_a_table_only_when_the_tables_numbers_changed_it(tmp_path):
    """Found by review: a table rewritten with the same numbers in another format, then a change of the base
    itself: the refusal said the table, 'edited since', alone changed the base."""
    t = np.linspace(0.0, 0.5, 101)
    table = tmp_path / "traj.csv"
    np.savetxt(table, np.c_[t, np.sin(t), np.sin(t)], delimiter=",")
    path = sweep_file(
        tmp_path, axes={"only": {"one": {}}}, set={**SHORT, "reference": {"kind": "table", "path": "traj.csv"}}
    )
    out = tmp_path / "out"
    out.mkdir()
    prepare_sweep(load_sweep_file(path), out).manifest.save(out)
    np.savetxt(table, np.c_[t, np.sin(t), np.sin(t)], delimiter=",", fmt="%.17g")  # other bytes, same numbers
    data = yaml.safe_load(path.read_text())
    data["set"] = {**data["set"], "controller.lam": 7.0}  # the base itself changes
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    with pytest.raises(SweepError) as caught:
        prepare_sweep(load_sweep_file(path), out)
    message = str(caught.value)
    assert message.startswith("The base config differs") and "traj.csv" not in message, message
    assert "restore the base config, or pass --force" in message, message
    np.savetxt(table, np.c_[t, np.sin(t), 0.5 * np.sin(t)], delimiter=",")  # now the numbers change too
    with pytest.raises(SweepError, match=r"It reads '.*traj\.csv', edited since"):
        prepare_sweep(load_sweep_file(path), out)


def test_a_set_on_the_command_line_of_a_sweep_file_is_read_as_if_written_in_its_set(tmp_path, monkeypatch):
    """One rule for file names on the command line: read as if written in the file they change (the config for
    'ailc run' and a sweep of a config, the sweep file's set here), not from the shell's folder."""
    folder = tmp_path / "sweeps"
    folder.mkdir()
    t = np.arange(0, 0.6 + 1e-12, 1e-3)
    np.save(folder / "sine.npy", np.column_stack([t, np.sin(t), np.sin(t)]))
    path = sweep_file(folder, axes={"only": {"one": {}}})
    monkeypatch.chdir(tmp_path)  # no sine.npy here
    result = runner.invoke(
        app,
        ["sweep", "sweeps/compare.yaml", "--set", "reference={kind: table, path: sine.npy}", "-o", "o", "--dry-run"],
    )
    assert result.exit_code == 0, cli_output(result)
    assert path.exists()


# ------------------------------------------------------- headline columns
PAPER_FIRST = "first_iter_int_ephi_sq_below"
SETTLED_FIRST = "first_iter_sup_abs_e_settled_below"


def _first_iter_below(per_iteration: np.ndarray, threshold: float) -> int:
    """Written apart from the package: the first iteration (1-based) whose values summed over joints are below."""
    totals = [float(np.sum(v)) for v in per_iteration]
    return next((i + 1 for i, t in enumerate(totals) if t < threshold), -1)


def test_a_mixed_sweep_has_a_first_below_column_per_headline_empty_for_the_other_kind(compared):
    """ailc_ffnn's headline is int_ephi_sq, computed_torque's the settled error: both columns, each kind its own."""
    with open(compared / "summary.csv", newline="") as fh:
        reader = csv.DictReader(fh)
        header, rows = list(reader.fieldnames or []), list(reader)
    assert header.index(PAPER_FIRST) < header.index(SETTLED_FIRST) < header.index("iterations_to")
    manifest = load_manifest(compared)
    assert manifest.threshold is None  # no threshold given: each headline its own default
    for r in rows:
        with h5py.File(compared / r["file"], "r") as f:
            if r["controller"] == "ailc":
                assert int(r[PAPER_FIRST]) == _first_iter_below(f["metrics/int_ephi_sq"][...], 1.0e-5)
                assert r[SETTLED_FIRST] == ""
            else:
                assert r[PAPER_FIRST] == ""
                assert int(r[SETTLED_FIRST]) == _first_iter_below(f["metrics/sup_abs_e_settled"][...], 1.0e-3)
    table = read_summary(compared / "summary.h5")
    assert json.loads(table.attrs["thresholds"]) == {PAPER_FIRST: 1.0e-5, SETTLED_FIRST: 1.0e-3}
    assert "threshold" not in table.attrs
    ct = [i for i, c in enumerate(table.table["controller"]) if c == "ct"]
    assert np.isnan(table.table[PAPER_FIRST][ct]).all()


def test_a_baseline_sweep_counts_its_settled_error_not_the_papers_metric(tmp_path):
    """A pd_ilc sweep's column is first_iter_sup_abs_e_settled_below at 1e-3 rad (was -1 in the paper's column)."""
    axes = {"controller": {"pd_ilc": {"controller": {"kind": "pd_ilc"}}}, "scenario": AXES["scenario"]}
    out = tmp_path / "sweep"
    with SerialExecutor() as ex:
        run_sweep(prepare_sweep(load_sweep_file(sweep_file(tmp_path, axes=axes)), out), ex)
    assert load_manifest(out).threshold == 1.0e-3  # the headline's default, recorded as the paper's 1e-5 is
    with open(out / "summary.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert rows and all(PAPER_FIRST not in r for r in rows)
    totals = []
    for r in rows:
        with h5py.File(out / r["file"], "r") as f:
            settled = f["metrics/sup_abs_e_settled"][...]
        assert int(r[SETTLED_FIRST]) == _first_iter_below(settled, 1.0e-3)
        totals.append(settled.reshape(len(settled), -1).sum(axis=1))
    # a threshold above every iteration's total: the first iteration, on resume with --threshold
    above = 2 * float(np.max(totals))
    result = runner.invoke(app, ["sweep", "--resume", str(out), "--workers", "1", "--threshold", repr(above)])
    assert result.exit_code == 0, cli_output(result)
    with open(out / "summary.csv", newline="") as fh:
        assert [r[SETTLED_FIRST] for r in csv.DictReader(fh)] == ["1"] * len(rows)
    assert read_summary(out / "summary.h5").attrs["threshold"] == above


def test_a_threshold_given_to_a_mixed_sweep_serves_every_headline_with_a_warning(tmp_path):
    spec = load_sweep_file(sweep_file(tmp_path, threshold=1.0e-4))
    prepared = prepare_sweep(spec, tmp_path / "out")
    assert prepared.manifest.threshold == 1.0e-4
    assert any(PAPER_FIRST in w and SETTLED_FIRST in w for w in prepared.warnings)


def test_an_axis_named_like_any_first_below_column_is_refused(tmp_path):
    axes = {SETTLED_FIRST: {"a": {}}, "scenario": AXES["scenario"]}
    with pytest.raises(SweepError, match=SETTLED_FIRST):
        load_sweep_file(sweep_file(tmp_path, axes=axes))
