"""``ailc run --converge``, the marked run table, ``ailc report`` of a study, and ``ailc sweep --converge``."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest
from conftest import cli_output
from typer.testing import CliRunner

from ailc_cli.cli import app
from ailc_cli.convergence import VERDICTS, load_convergence
from ailc_cli.metrics import PAPER_RUN_COLUMNS

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "configs" / "paper.yaml"
TINY = ["--set", "simulation.T=0.5", "--set", "simulation.t_settle=0.25", "--set", "simulation.iterations=2"]

runner = CliRunner()


def _user_error(result, *needles: str) -> None:
    text = cli_output(result, collapse=True)
    assert result.exit_code == 2, text
    assert "Traceback" not in text and "error:" in text
    for n in needles:
        assert n in text, (n, text)


@pytest.fixture(scope="module")
def cli_study(tmp_path_factory):
    out = tmp_path_factory.mktemp("cli") / "study.h5"
    r = runner.invoke(app, ["run", str(PAPER), *TINY, "--converge", "--workers", "1", "-o", str(out)])
    return out, r


def test_run_converge_prints_the_study_and_marks_the_table(cli_study):
    out, r = cli_study
    text = cli_output(r)
    assert r.exit_code == 0, text
    conv = load_convergence(out)
    assert conv.info.levels == 3 and conv.info.complete
    assert "Convergence study, dt = 2.5e-05, 1.25e-05, 6.25e-06 s" in text
    # every metric and joint appears with its stored verdict at the last iteration
    for name, m in conv.metrics.items():
        rows = [ln.split() for ln in text.splitlines() if ln.split()[:1] == [name]]
        assert rows, name
        verdicts = m.verdict[-1].astype(str).ravel().tolist() if m.verdict.ndim == 2 else [str(m.verdict[-1])]
        assert [row[2] if m.verdict.ndim == 2 else row[1] for row in rows] == verdicts, name
    # the run table marks exactly the columns whose metric is not converged somewhere
    marked = text[text.index("columns marked") :]
    header = next(ln for ln in marked.splitlines() if ln.strip().startswith("iter") and "wall s" in ln)
    bad = set(conv.not_converged())
    for head, metric, _ in PAPER_RUN_COLUMNS:
        assert (f"{head} *" in header) == (metric in bad), (head, header)


def test_report_shows_the_verdicts(cli_study, tmp_path):
    out, _ = cli_study
    r = runner.invoke(app, ["report", str(out), "--table-only"])
    text = cli_output(r)
    assert r.exit_code == 0, text
    verdict_line = next(ln for ln in text.splitlines() if ln.startswith("verdict"))
    assert all(w in VERDICTS for w in verdict_line.split()[1:])
    assert "extrapolated" in text and "GCI" in text
    r = runner.invoke(app, ["report", str(out), "-o", str(tmp_path / "rep")])
    assert r.exit_code == 0, cli_output(r)
    md = (tmp_path / "rep" / "report.md").read_text()
    assert "convergence study" in md and "verdict" in md


def test_resume_of_a_study_through_the_cli(cli_study, tmp_path):
    out, _ = cli_study
    r = runner.invoke(app, ["run", str(PAPER), *TINY, "--converge", "--workers", "1", "-o", str(out)])
    _user_error(r, "already on disk", "--resume")
    r = runner.invoke(app, ["run", str(PAPER), *TINY, "--converge", "-o", str(out), "--resume"])
    _user_error(r, "already complete")
    r = runner.invoke(app, ["run", str(PAPER), *TINY, "--converge", "-o", str(tmp_path / "none.h5"), "--resume"])
    _user_error(r, "no study to continue")
    r = runner.invoke(
        app,
        [
            "run",
            str(PAPER),
            *TINY,
            "--set",
            "simulation.iterations=3",
            "--converge",
            "--levels",
            "3",
            "-o",
            str(out),
            "--resume",
        ],
    )
    _user_error(r, "already complete")


@pytest.mark.parametrize(
    "args,needles",
    [
        (["--converge", "--levels", "2"], ["--levels 2", "3 to 8"]),
        (["--converge", "--ratio", "1.0"], ["--ratio 1", "exceed 1"]),
        (["--converge", "--ratio", "1.7"], ["--ratio 1.7", "simulation.record_dt"]),
        (["--converge", "--check-step"], ["--check-step and --converge"]),
        (["--levels", "4"], ["--levels only apply to a convergence study"]),
        (["--converge", "--workers", "0"], ["--workers 0"]),
    ],
)
def test_bad_study_options_exit_2(args, needles, tmp_path):
    r = runner.invoke(app, ["run", str(PAPER), *TINY, *args, "-o", str(tmp_path / "x.h5")])
    _user_error(r, *needles)
    assert not (tmp_path / "x.h5").exists()


def test_check_step_run_table_marks_the_flagged_columns(tmp_path):
    out = tmp_path / "c.h5"
    r = runner.invoke(
        app, ["run", str(PAPER), *TINY, "--set", "simulation.iterations=1", "-o", str(out), "--check-step"]
    )
    text = cli_output(r)
    assert r.exit_code == 0, text
    import h5py

    with h5py.File(out, "r") as f:
        flagged = {k for k, d in f["step_check"]["relative_change"].items() if d.attrs["flagged"]}
    marked = text[text.index("columns marked") :]
    header = next(ln for ln in marked.splitlines() if ln.strip().startswith("iter") and "wall s" in ln)
    for head, metric, _ in PAPER_RUN_COLUMNS:
        assert (f"{head} *" in header) == (metric in flagged), (head, header)


def test_sweep_converge_adds_study_columns_and_never_mixes(tmp_path):
    sweep_dir = tmp_path / "sw"
    args = [
        "sweep",
        str(PAPER),
        "--set",
        "simulation.T=0.5",
        "--set",
        "simulation.t_settle=0.25",
        "--set",
        "simulation.iterations=1",
        "--grid",
        "controller.robust.theta0=0.1,0.2",
        "--workers",
        "1",
        "-o",
        str(sweep_dir),
    ]
    r = runner.invoke(app, [*args, "--converge"])
    assert r.exit_code == 0, cli_output(r)
    with open(sweep_dir / "summary.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 2
    for row in rows:
        conv = load_convergence(sweep_dir / row["file"])
        m = conv.metrics["sup_abs_e_settled"]
        assert float(row["sup_abs_e_settled_ext_j1"]) == pytest.approx(float(m.f_ext[-1, 0]), rel=1e-15)
        gci = float(m.gci[-1, 0])
        assert (np.isnan(gci) and row["sup_abs_e_settled_gci_j1"] == "") or float(
            row["sup_abs_e_settled_gci_j1"]
        ) == pytest.approx(gci, rel=1e-15)
        assert row["sup_abs_e_settled_verdict_j1"] == str(m.verdict[-1, 0])
        # the summary's plain metrics are the finest level's
        assert float(row["sup_abs_e_settled_j1"]) == float(m.finest[-1, 0])
    # re-running finds every study finished; a plain sweep into the same directory is refused
    r = runner.invoke(app, [*args, "--converge"])
    assert r.exit_code == 0 and "2 already finished" in cli_output(r, collapse=True)
    r = runner.invoke(app, args)
    _user_error(r, "never mixes")
    r = runner.invoke(app, [*args, "--converge", "--executor", "dask-local"])
    _user_error(r, "local executor")
