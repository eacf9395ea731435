"""The report of a sampled sweep (issue 22): ECDFs with quantiles, metric-vs-parameter scatters, a sensitivity table;
the summary's ``sample`` column, the tables of ``--table-only``, the band of a grid crossed with samples.

Oracles, recomputed from ``summary.csv`` alone (not from the report's rows):
:func:`scipy.stats.spearmanr` of a metric's column with a parameter's column
over the completed points, and :func:`numpy.quantile` of a metric's column;
the draws of :func:`ailc_cli.sweep.sample.draw` for the ``sample`` column;
the files the full report writes (``quantiles.md``, ``sensitivity.md``) for
``--table-only``.
A metric's column is the one the report names: the final iteration, joints
reduced by max (by sum for the dead-zone energy), as in the figure titles.
"""

from __future__ import annotations

import csv
import math
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest
from conftest import cli_output
from scipy import stats

from ailc_cli.report.page import table_markdown
from ailc_cli.report.sweep import figure_final_vs_key, report_sweep
from ailc_cli.report.sweep_sample_stats import QUANTILES_TITLE, SENSITIVITY_TITLE, sweep_report_tables
from ailc_cli.sweep import SerialExecutor, load_manifest, prepare_sweep, read_summary, run_sweep
from ailc_cli.sweep.sample import draw
from ailc_cli.sweep.spec import SweepError, spec_from_dict
from ailc_cli.sweep.summary_table import Row, build_rows, write_csv, write_summary_stream

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "configs" / "paper.yaml"
TINY = {"simulation.T": 0.2, "simulation.t_settle": 0.1, "simulation.iterations": 1}
BETA = "controller.adaptation.beta1"
GAMMA = "controller.adaptation.gamma1"
BOUND = "simulation.divergence_bound"
PARAMS = {
    BETA: {"loguniform": [100.0, 10000.0]},
    GAMMA: {"uniform": [0.5, 1.1]},  # gamma1 > 1 is refused at plan time
    BOUND: {"choice": [100.0, 100.0, 100.0, 0.01]},  # 0.01 rad: the point diverges in its first iteration
}
#: metric -> (summary.csv columns, reduction over joints)
METRICS = {
    "sup_abs_e_settled": (["sup_abs_e_settled_j1", "sup_abs_e_settled_j2"], np.max),
    "rms_e": (["rms_e_j1", "rms_e_j2"], np.max),
    "int_ephi_sq": (["int_ephi_sq_j1", "int_ephi_sq_j2"], np.sum),
    "sup_abs_u": (["sup_abs_u_j1", "sup_abs_u_j2"], np.max),
    "norm_theta": (["norm_theta"], np.max),
    "norm_W": (["norm_W"], np.max),
}


def read_csv(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def num(text: str) -> float:
    return math.nan if text == "" else float(text)


SAMPLE = {"n": 10, "seed": 3, "method": "halton", "params": PARAMS}


@pytest.fixture(scope="module")
def sampled():
    """A sample-only sweep of 10 draws (serial, T = 0.2 s, one iteration), reported once by ``ailc report DIR``."""
    from typer.testing import CliRunner

    from ailc_cli.cli import app

    Path("/tmp/sweeptests").mkdir(parents=True, exist_ok=True)
    d = Path(tempfile.mkdtemp(prefix="sampled-", dir="/tmp/sweeptests"))
    s = spec_from_dict({"base": str(PAPER), "set": TINY, "sample": SAMPLE}, "test")
    sweep = d / "mc"
    prepared = prepare_sweep(s, sweep)
    with SerialExecutor() as ex:
        run_sweep(prepared, ex)
    result = CliRunner().invoke(app, ["report", str(sweep)])
    assert result.exit_code == 0, result.output
    yield sweep, sweep / "report"
    shutil.rmtree(d, ignore_errors=True)


def completed(sweep: Path) -> list[dict[str, str]]:
    return [r for r in read_csv(sweep / "summary.csv") if r["status"] == "complete"]


def metric_column(summary: list[dict[str, str]], metric: str) -> np.ndarray:
    cols, reduce = METRICS[metric]
    return np.array([reduce([float(r[c]) for c in cols]) for r in summary])


def test_the_sweep_has_refused_diverged_and_completed_points(sampled):
    """The fixture meets every case the report must handle (else the other tests would prove less)."""
    sweep, _ = sampled
    manifest = load_manifest(sweep)
    statuses = [r["status"] for r in read_csv(sweep / "summary.csv")]
    assert manifest.skipped_invalid, "no draw was refused"
    assert "diverged" in statuses and statuses.count("complete") >= 4


def test_a_sample_only_sweep_draws_distributions_and_scatters_not_grids(sampled):
    _, out = sampled
    names = {p.name for p in out.iterdir()}
    scatters = {f"sample_vs_{k.replace('.', '_')}.png" for k in PARAMS}
    assert {"sample_ecdf.png", "convergence.png", *scatters} <= names
    assert {"quantiles.csv", "quantiles.md", "sensitivity.csv", "sensitivity.md", "report.md", "report.html"} <= names
    assert not [n for n in names if n.startswith(("final_vs_", "heatmap_"))]  # a drawn value is no grid
    for p in out.glob("*.png"):
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 10_000
    html = (out / "report.html").read_text()
    assert html.count("data:image/png;base64,") == 2 + len(PARAMS)
    assert "Spearman" in html and "scipy.stats.spearmanr" in html


def test_the_page_says_how_many_points_were_left_out_and_why(sampled):
    sweep, out = sampled
    summary = read_csv(sweep / "summary.csv")
    refused = len(load_manifest(sweep).skipped_invalid)
    diverged = sum(r["status"] == "diverged" for r in summary)
    done = sum(r["status"] == "complete" for r in summary)
    md = (out / "report.md").read_text()
    sentence = (
        f"Statistics over the {done} completed of {len(summary) + refused} sampled points; left out: "
        f"{refused} refused at plan time (an invalid draw), {diverged} diverged."
    )
    assert sentence in md and sentence in (out / "sensitivity.md").read_text()
    assert "## Sampled parameters: distributions" in md and "## Sensitivity" in md


def test_the_quantiles_are_numpys_of_the_summary_column(sampled):
    sweep, out = sampled
    summary = completed(sweep)
    table = {r["metric"]: r for r in read_csv(out / "quantiles.csv")}
    assert set(table) == set(METRICS)
    for metric in METRICS:
        y = metric_column(summary, metric)
        row = table[metric]
        assert int(row["n"]) == len(summary)
        expected = np.quantile(y, [0.05, 0.5, 0.95])
        got = [float(row[k]) for k in ("q05", "q50", "q95")]
        np.testing.assert_allclose(got, expected, rtol=1e-12, err_msg=metric)
        assert float(row["min"]) == pytest.approx(y.min(), rel=1e-12)
        assert float(row["max"]) == pytest.approx(y.max(), rel=1e-12)


def test_the_sensitivity_table_is_scipys_spearman_of_the_summary_columns(sampled):
    sweep, out = sampled
    summary = completed(sweep)
    table = {(r["metric"], r["parameter"]): r for r in read_csv(out / "sensitivity.csv")}
    assert set(table) == {(m, k) for m in METRICS for k in PARAMS}
    checked = 0
    for metric in METRICS:
        y = metric_column(summary, metric)
        for key in PARAMS:
            x = np.array([float(r[key]) for r in summary])
            row = table[(metric, key)]
            assert int(row["n"]) == len(summary)
            if np.ptp(x) == 0 or np.ptp(y) == 0:  # no rank order: no correlation (the bound of every completed point)
                assert row["spearman_rho"] == "" and row["p_value"] == ""
                continue
            expected = stats.spearmanr(x, y)
            assert num(row["spearman_rho"]) == pytest.approx(expected.statistic, rel=1e-12, abs=1e-15)
            assert num(row["p_value"]) == pytest.approx(expected.pvalue, rel=1e-9, abs=1e-15)
            checked += 1
    assert checked >= 2 * len(METRICS)  # beta1 and gamma1 against every metric
    md = (out / "sensitivity.md").read_text()
    rho = num(table[("norm_W", BETA)]["spearman_rho"])
    assert f"{rho:+.3f}" in md


LAM = "controller.lam"
CROSSED = {
    "base": str(PAPER),
    "set": TINY,
    "grid": {LAM: [5.0, 10.0]},
    "sample": {"n": 3, "seed": 1, "method": "random", "params": {BETA: PARAMS[BETA]}},
}


@pytest.fixture(scope="module")
def crossed(tmp_path_factory):
    """Two grid values crossed with 3 samples (6 points), run serially and reported once."""
    d = tmp_path_factory.mktemp("crossed")
    prepared = prepare_sweep(spec_from_dict(CROSSED, "test"), d / "x")
    with SerialExecutor() as ex:
        run_sweep(prepared, ex)
    return d / "x", report_sweep(d / "x", d / "r", "png")


def test_samples_crossing_a_grid_keep_the_grids_lines_and_pool_it(crossed):
    """The grid key keeps its figure (median and range of its samples); the statistics pool the grid (said so)."""
    sweep, out = crossed
    names = {p.name for p in out.iterdir()}
    assert "final_vs_controller_lam.png" in names and "sample_vs_controller_adaptation_beta1.png" in names
    assert not [n for n in names if n.startswith("heatmap_") or n == "final_vs_controller_adaptation_beta1.png"]
    assert "The other swept keys (controller.lam) are pooled." in (out / "report.md").read_text()
    summary = completed(sweep)
    assert len(summary) == 6
    row = next(r for r in read_csv(out / "sensitivity.csv") if r["metric"] == "sup_abs_u")
    x = np.array([float(r[BETA]) for r in summary])
    assert num(row["spearman_rho"]) == pytest.approx(stats.spearmanr(x, metric_column(summary, "sup_abs_u")).statistic)


def test_a_choice_of_names_is_drawn_by_category_and_not_ranked():
    """A ``choice`` of things other than numbers has no rank order: no correlation, a category axis."""
    from ailc_cli.report.sweep_sample import figure_vs_param
    from ailc_cli.report.sweep_sample_stats import SampledPoints, sensitivity, sensitivity_table
    from ailc_cli.sweep.summary_table import Row

    def row(k: int, robot: str) -> Row:
        metrics = {"sup_abs_u": np.array([[1.0 + k, 2.0 * k]]), "norm_W": np.array([0.1 * k])}
        return Row(f"p{k}", {"plant.from": robot, BETA: 100.0 * (k + 1)}, "complete", "", 1, -1, {}, "", metrics)

    points = SampledPoints(
        ["plant.from", BETA],
        {"plant.from": {"choice": ["a.yaml", "b.yaml"]}, BETA: PARAMS[BETA]},
        [row(k, "a.yaml" if k % 2 else "b.yaml") for k in range(5)],
    )
    sens = sensitivity(points)
    assert {s.param for s in sens} == {BETA}
    u = next(s for s in sens if s.measure == "sup_abs_u")
    x, y = 100.0 * np.arange(1, 6), np.array([max(1.0 + k, 2.0 * k) for k in range(5)])
    assert u.rho == pytest.approx(stats.spearmanr(x, y).statistic)
    assert "Not ranked (values are not numbers): plant.from." in sensitivity_table(points, sens).notes
    fig = figure_vs_param(points, "plant.from", sens, "test")
    assert [t.get_text() for t in fig.axes[0].get_xticklabels()] == ['"b.yaml"', '"a.yaml"']


# ------------------------------------------------------------------ the summary's sample column
def test_the_sample_column_is_each_points_index_in_the_draws(sampled):
    """Each row's ``sample`` is the j whose draw (:func:`~ailc_cli.sweep.sample.draw`) gave its values."""
    sweep, _ = sampled
    draws = draw(spec_from_dict({"base": str(PAPER), "set": TINY, "sample": SAMPLE}, "test").sample)
    summary = read_csv(sweep / "summary.csv")
    manifest = load_manifest(sweep)
    assert list(summary[0])[:2] == ["point_id", "sample"]
    indices = [int(r["sample"]) for r in summary]
    refused = [e["sample"] for e in manifest.skipped_invalid]
    assert sorted([*indices, *refused]) == list(range(SAMPLE["n"]))  # every draw once: a point, or refused
    assert indices == sorted(indices)  # the points in the order of their draws
    assert indices == [e["sample"] for e in manifest.points]
    for r in summary:
        assert {k: float(r[k]) for k in PARAMS} == draws.values(int(r["sample"])), r["sample"]
    table = read_summary(sweep / "summary.h5")
    assert table.columns == list(summary[0])
    np.testing.assert_array_equal(table.table["sample"], indices)


def test_the_same_file_and_seed_give_the_same_sample_column(sampled, tmp_path):
    """The sweep again (in another folder, keeping metrics only): the same rows, indices and values."""
    sweep, _ = sampled
    s = spec_from_dict({"base": str(PAPER), "set": TINY, "sample": SAMPLE, "store": "metrics"}, "test")
    with SerialExecutor() as ex:
        run_sweep(prepare_sweep(s, tmp_path / "again"), ex)
    first, again = read_csv(sweep / "summary.csv"), read_csv(tmp_path / "again" / "summary.csv")
    assert [r["sample"] for r in again] == [r["sample"] for r in first]
    drop = {"file"}  # store: metrics keeps no file
    assert [{k: v for k, v in r.items() if k not in drop} for r in again] == [
        {k: v for k, v in r.items() if k not in drop} for r in first
    ]


def _entry(pid: str, sample: int | None) -> dict:
    """A manifest entry of a point that keeps no file (its metrics stored), sampled or not."""
    e = {
        "id": pid,
        "sha256": pid * 4,
        "file": f"points/{pid}.h5",
        "values": {LAM: 5.0},
        "status": "complete",
        "message": "",
        "iterations_completed": 1,
        "metrics": {"sup_abs_u": [[1.0, 2.0]], "norm_W": [0.5]},
    }
    return e if sample is None else {**e, "sample": sample}


@pytest.mark.parametrize("sampled_block", [False, True])
def test_a_point_without_a_sample_index_leaves_the_column_empty(tmp_path, sampled_block):
    """A grid point beside the samples (``cross: false``): empty in the CSV, NaN in the HDF5; streamed or not."""
    entries = [_entry("a" * 16, None), _entry("b" * 16, 2)]
    n = write_summary_stream(
        iter(entries), tmp_path, [LAM], None, 1e-3, None, {}, tmp_path / "s.csv", tmp_path / "s.h5", sampled_block
    )
    assert n == 2
    got = read_csv(tmp_path / "s.csv")
    assert list(got[0])[:3] == ["point_id", "sample", LAM]
    assert [r["sample"] for r in got] == ["", "2"]
    col = read_summary(tmp_path / "s.h5").table["sample"]
    assert np.isnan(col[0]) and col[1] == 2.0
    write_csv(build_rows(entries, tmp_path, None, 1e-3), [LAM], tmp_path / "m.csv")  # the in-memory table
    assert (tmp_path / "m.csv").read_bytes() == (tmp_path / "s.csv").read_bytes()


def test_a_sweep_without_samples_has_no_sample_column_unless_it_has_a_sample_block(tmp_path):
    entries = [_entry("a" * 16, None), _entry("b" * 16, None)]
    write_summary_stream(iter(entries), tmp_path, [LAM], None, 1e-3, None, {}, tmp_path / "s.csv", tmp_path / "s.h5")
    assert "sample" not in read_csv(tmp_path / "s.csv")[0]
    assert "sample" not in read_summary(tmp_path / "s.h5").columns
    # a sample block all of whose draws were refused: the column says so, empty
    write_summary_stream(iter(entries), tmp_path, [LAM], None, 1e-3, None, {}, tmp_path / "t.csv", None, True)
    assert [r["sample"] for r in read_csv(tmp_path / "t.csv")] == ["", ""]


def test_an_axis_may_not_be_named_like_the_sample_column():
    with pytest.raises(SweepError, match="summary column 'sample'"):
        spec_from_dict({"base": str(PAPER), "axes": {"sample": {"a": {}, "b": {"controller": {"lam": 5.0}}}}}, "test")


def test_samples_crossing_a_grid_give_each_grid_point_the_same_indices(crossed):
    sweep, _ = crossed
    draws = draw(spec_from_dict(CROSSED, "test").sample)
    summary = read_csv(sweep / "summary.csv")
    assert [(float(r[LAM]), int(r["sample"])) for r in summary] == [(lam, j) for lam in (5.0, 10.0) for j in range(3)]
    for r in summary:
        assert float(r[BETA]) == draws.values(int(r["sample"]))[BETA]


# ------------------------------------------------------------------ ailc report DIR --table-only
def test_table_only_prints_the_sampled_reports_tables_as_the_full_report_writes_them(sampled):
    from typer.testing import CliRunner

    from ailc_cli.cli import app

    sweep, out = sampled
    tables = sweep_report_tables(sweep)
    assert [title for title, _ in tables] == ["Points", QUANTILES_TITLE, SENSITIVITY_TITLE]
    assert table_markdown(tables[1][1]) + "\n" == (out / "quantiles.md").read_text()
    assert table_markdown(tables[2][1]) + "\n" == (out / "sensitivity.md").read_text()
    md = (out / "report.md").read_text()
    for title, table in tables:
        assert table_markdown(table) in md, title  # the page's tables, each under its section
        assert f"## {title}" in md
    before = {p: (p.read_bytes(), p.stat().st_mtime_ns) for p in sweep.rglob("*") if p.is_file()}
    result = CliRunner().invoke(app, ["report", str(sweep), "--table-only"])
    assert result.exit_code == 0, cli_output(result)
    text = cli_output(result)
    assert text.index(tables[0][1].rows[0][0]) < text.index(QUANTILES_TITLE) < text.index(SENSITIVITY_TITLE)
    for _, table in tables:
        for line in table.rows:
            assert all(cell in text for cell in line), line
        for note in table.notes:
            assert note in text
    q05 = {r["metric"]: float(r["q05"]) for r in read_csv(out / "quantiles.csv")}  # the full-precision numbers
    assert f"{q05['rms_e']:.4g}" in text
    assert {p: (p.read_bytes(), p.stat().st_mtime_ns) for p in sweep.rglob("*") if p.is_file()} == before


def test_table_only_of_a_sweep_without_samples_prints_the_points_table_alone():
    tables = sweep_report_tables(ROOT / "tests" / "fixtures" / "sweep-b8f611f")
    assert [title for title, _ in tables] == ["Points"]


# ------------------------------------------------------------------ the band of the lines figure
def _row(k: int, values: dict) -> Row:
    metrics = {"sup_abs_u": np.array([[1.0 + k, 2.0 * k]]), "norm_W": np.array([0.1 * k])}
    return Row(f"p{k}", values, "complete", "", 1, -1, {}, "", metrics)


def _legend(fig) -> list[str]:
    return [t.get_text() for t in fig.legends[0].get_texts()]


def test_the_band_of_a_grid_crossed_with_samples_says_it_is_over_the_samples(crossed):
    sweep, _ = crossed
    m = load_manifest(sweep, with_metrics=True)
    rows = build_rows(m.points, sweep, m.threshold, m.iterations_to, m.base_kind)
    fig = figure_final_vs_key(rows, LAM, [LAM], "test", spread=True)  # as report_sweep draws a crossed grid
    assert _legend(fig) == ["range over the samples", "median"]
    # a second grid key pooled with the samples, named as on the axes
    pooled = [_row(k, {LAM: [5.0, 10.0][k % 2], "controller.kp": [1.0, 2.0][k // 2 % 2]}) for k in range(8)]
    fig = figure_final_vs_key(pooled, LAM, [LAM, "controller.kp"], "test", spread=True)
    assert _legend(fig) == ["range over the samples and kp", "median"]


def test_the_band_of_a_grid_of_many_combinations_is_over_the_other_keys():
    keys = ["a.x", "a.y", "a.z"]
    rows = [_row(k, {"a.x": k % 2, "a.y": k // 2 % 3, "a.z": k // 6 % 3}) for k in range(18)]
    fig = figure_final_vs_key(rows, "a.x", keys, "test")  # 9 combinations of y and z: more than MAX_LINES
    assert _legend(fig) == ["range over the other keys", "median"]
