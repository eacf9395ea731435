"""The report of a sampled sweep (issue 22): ECDFs with quantiles, metric-vs-parameter scatters, a sensitivity table.

Oracles, recomputed from ``summary.csv`` alone (not from the report's rows):
:func:`scipy.stats.spearmanr` of a metric's column with a parameter's column
over the completed points, and :func:`numpy.quantile` of a metric's column.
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
from scipy import stats

from ailc_cli.report.sweep import report_sweep
from ailc_cli.sweep import SerialExecutor, load_manifest, prepare_sweep, run_sweep
from ailc_cli.sweep.spec import spec_from_dict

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


@pytest.fixture(scope="module")
def sampled():
    """A sample-only sweep of 10 draws (serial, T = 0.2 s, one iteration), reported once by ``ailc report DIR``."""
    from typer.testing import CliRunner

    from ailc_cli.cli import app

    Path("/tmp/sweeptests").mkdir(parents=True, exist_ok=True)
    d = Path(tempfile.mkdtemp(prefix="sampled-", dir="/tmp/sweeptests"))
    s = spec_from_dict(
        {"base": str(PAPER), "set": TINY, "sample": {"n": 10, "seed": 3, "method": "halton", "params": PARAMS}},
        "test",
    )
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


def test_samples_crossing_a_grid_keep_the_grids_lines_and_pool_it(tmp_path):
    """The grid key keeps its figure (median and range of its samples); the statistics pool the grid (said so)."""
    s = spec_from_dict(
        {
            "base": str(PAPER),
            "set": TINY,
            "grid": {"controller.lam": [5.0, 10.0]},
            "sample": {"n": 3, "seed": 1, "method": "random", "params": {BETA: PARAMS[BETA]}},
        },
        "test",
    )
    prepared = prepare_sweep(s, tmp_path / "x")
    with SerialExecutor() as ex:
        run_sweep(prepared, ex)
    out = report_sweep(tmp_path / "x", tmp_path / "r", "png")
    names = {p.name for p in out.iterdir()}
    assert "final_vs_controller_lam.png" in names and "sample_vs_controller_adaptation_beta1.png" in names
    assert not [n for n in names if n.startswith("heatmap_") or n == "final_vs_controller_adaptation_beta1.png"]
    assert "The other swept keys (controller.lam) are pooled." in (out / "report.md").read_text()
    summary = completed(tmp_path / "x")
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
