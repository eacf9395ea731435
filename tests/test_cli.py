"""The ``ailc`` command line through typer's CliRunner.

click 8.2+ (installed: 8.5) always captures stderr separately: ``result.output``
is what a terminal shows (stdout and stderr interleaved), ``result.stdout``
and ``result.stderr`` the two streams. The helpers below read both so the
tests hold for either behaviour.
"""

from __future__ import annotations

import hashlib
import json
import re
from pathlib import Path

import h5py
import numpy as np
import pytest
from conftest import cli_output
from typer.testing import CliRunner

from ailc_cli.cli import app

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "configs" / "paper.yaml"
SHORT = ["--set", "simulation.T=0.5", "--set", "simulation.t_settle=0.25", "--set", "simulation.iterations=2"]

runner = CliRunner()


def _compact(text: str) -> str:
    """Whitespace removed: rich wraps long lines (paths) at the console width."""
    return "".join(text.split())


def _assert_user_error(result, *needles: str) -> None:
    text = cli_output(result)
    assert result.exit_code == 2, text
    assert "Traceback" not in text
    assert isinstance(result.exception, SystemExit), repr(result.exception)  # typer.Exit, not a crash
    assert "error:" in text
    for n in needles:
        assert _compact(n) in _compact(text), (n, text)


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


# ----------------------------------------------------------------- validate
def test_validate_paper():
    r = runner.invoke(app, ["validate", str(PAPER)])
    text = cli_output(r)
    assert r.exit_code == 0, text
    assert "Traceback" not in text
    # spec 2: printed gains give s^2 + 20 s + 77 with poles -5.204, -14.796; Ac has a double pole at -2
    assert "s^2 + 20 s + 77" in text
    assert "s^2 + 20 s + 100" in text
    assert "VIOLATED" in text
    assert "-5.204" in text and "-14.79" in text
    assert re.search(r"poles of Ac.*-2", text)
    assert re.search(r"FNN rules:\s+5\b", text)  # diagonal: K = 5 rules (spec 4)
    assert "memory" in text
    assert "runnable" in text


def test_validate_matched_config_holds():
    r = runner.invoke(app, ["validate", str(ROOT / "configs" / "paper-matched.yaml")])
    text = cli_output(r)
    assert r.exit_code == 0, text
    assert "VIOLATED" not in text and "holds" in text
    assert "s^2 + 20 s + 100" in text


def test_validate_grid_rules_count():
    r = runner.invoke(app, ["validate", str(PAPER), "--set", "controller.fnn.rules=grid"])
    assert r.exit_code == 0, cli_output(r)
    assert re.search(r"FNN rules:\s+625\b", cli_output(r))  # K^(2n) = 5^4


def test_validate_prints_resolved_auto_gains_and_step_warning():
    r = runner.invoke(
        app,
        [
            "validate",
            str(PAPER),
            "--set",
            "controller.observer.Ko=auto",
            "--set",
            "simulation.dt=6e-5",
            "--set",
            "simulation.record_dt=1.2e-3",
            "--set",
            "simulation.T=1.2",
            "--set",
            "simulation.t_settle=0.5",
        ],
    )
    text = cli_output(r)
    assert r.exit_code == 0, text
    assert re.search(r"Ko: \[16\.0, 32\.0\]", text)  # spec 2 matched gains, resolved in the printed config
    assert "holds" in text and "VIOLATED" not in text
    assert "warning: simulation.dt" in cli_output(r)  # dt = 6e-5 > tau/2 = 5e-5


@pytest.mark.parametrize(
    "overrides,field",
    [
        (["--set", "controller.observer.Kc=[4.0, -1.0]"], "controller.observer.Kc"),
        (["--set", "controller.observer.matching=strict"], "controller.observer.Ko"),
        (["--set", "controller.bogus=1"], "controller.bogus"),
        (["--set", "simulation.t_settle=20"], "simulation.t_settle"),
    ],
)
def test_validate_bad_config_exits_2(overrides, field):
    r = runner.invoke(app, ["validate", str(PAPER), *overrides])
    _assert_user_error(r, field)
    assert "runnable" not in cli_output(r)


def test_validate_prints_negative_coefficient_with_minus_sign():
    # Kc = [k2c, k1c] = [4, -1], Ko = [16, 9]: s^2 + (k1o + k1c) s + (k1o k1c + k2c + k2o) = s^2 + 15 s - 3
    r = runner.invoke(app, ["validate", str(PAPER), "--set", "controller.observer.Kc=[4.0, -1.0]"])
    assert r.exit_code == 2
    assert "s^2 + 15 s - 3" in cli_output(r)


# ---------------------------------------------------------------------- run
@pytest.fixture
def short_run(scratch):
    out = scratch / "r.h5"
    r = runner.invoke(app, ["run", str(PAPER), *SHORT, "-o", str(out)])
    return r, out


def test_run_short_config(short_run):
    r, out = short_run
    text = cli_output(r)
    assert r.exit_code == 0, text
    assert "Traceback" not in text
    # one table row per iteration: the iteration number right-aligned at the start
    rows = [ln for ln in r.output.splitlines() if re.match(r"^\s+[12]\s+\d\.\d{3}e[+-]\d\d", ln)]
    assert [int(ln.split()[0]) for ln in rows] == [1, 2]
    assert _compact(str(out)) in _compact(text)
    assert "status: complete" in text
    # the file opens with plain h5py (no ailc code)
    with h5py.File(out, "r") as f:
        assert f.attrs["status"] == "complete"
        assert int(f.attrs["iterations_completed"]) == 2
        # T = 0.5 s at record_dt = 1e-3: 501 samples, 2 joints
        assert f["signals/e"].shape == (2, 501, 2)
        np.testing.assert_allclose(f["time"][-1], 0.5, rtol=1e-12)
        # the stored reference is the paper's qd = sin t (spec 8)
        np.testing.assert_allclose(f["reference/qd"][:, 0], np.sin(f["time"][:]), atol=1e-12)
        # e = qd - q by definition (spec 2)
        np.testing.assert_allclose(f["signals/e"][1], f["reference/qd"][:] - f["signals/q"][1], atol=1e-12)
        assert "step_check" not in f


def test_run_refuses_existing_output_then_overwrite(short_run):
    r, out = short_run
    assert r.exit_code == 0, cli_output(r)
    before = (_sha(out), out.stat().st_mtime_ns)
    again = runner.invoke(app, ["run", str(PAPER), *SHORT, "-o", str(out)])
    _assert_user_error(again, "--overwrite")
    assert (_sha(out), out.stat().st_mtime_ns) == before  # untouched
    # and nothing ran: no iteration rows
    assert not re.search(r"^\s+1\s+\d\.\d{3}e", again.output, re.M)

    ok = runner.invoke(
        app, ["run", str(PAPER), *SHORT, "--set", "simulation.iterations=1", "-o", str(out), "--overwrite"]
    )
    assert ok.exit_code == 0, cli_output(ok)
    with h5py.File(out, "r") as f:
        assert f.attrs["status"] == "complete"
        assert int(f.attrs["iterations_completed"]) == 1  # really replaced


@pytest.mark.parametrize("where", ["-o", "output.path", "library"])
def test_run_refuses_an_output_ending_in_a_slash_instead_of_writing_a_file_named_like_the_folder(scratch, where):
    """'ailc run -o newrun/' lost the '/' to Path() and wrote a results file called 'newrun'."""
    folder = f"{scratch}/newrun/"
    if where == "library":
        from ailc_cli import load_config, run_experiment
        from ailc_cli.errors import OutputPathError

        with pytest.raises(OutputPathError, match="names a folder, but a run writes one results file"):
            run_experiment(load_config(PAPER, SHORT[1::2]), folder)
    else:
        option = ["-o", folder] if where == "-o" else ["--set", f"output.path={folder}"]
        result = runner.invoke(app, ["run", str(PAPER), *SHORT, *option])
        _assert_user_error(
            result, "names a folder", "results file", f"{scratch}/newrun/paper.h5" if where == "-o" else "run.h5"
        )
    assert not list(Path(scratch).glob("newrun*"))


@pytest.mark.parametrize(("typed", "suggested"), [("a/.", "a/paper.h5"), ("win\\", "win\\paper.h5"), ("", "paper.h5")])
def test_run_refuses_the_other_ways_of_naming_a_folder(scratch, typed, suggested):
    """Found by review: 'a/.' wrote a file 'a' (Path() drops the '.'), 'win\\' a file named 'win\\'."""
    result = runner.invoke(app, ["run", str(PAPER), *SHORT, "-o", f"{scratch}/{typed}" if typed else ""])
    _assert_user_error(
        result, "but a run writes one results file", f"-o {scratch}/{suggested}" if typed else "-o paper.h5"
    )
    assert not list(Path(scratch).glob("a*")) and not list(Path(scratch).glob("win*"))


@pytest.mark.parametrize("where", ["-o", "--resume", "library"])
@pytest.mark.parametrize("size", [250, 300, 5000])
def test_a_path_too_long_for_the_file_system_is_refused_in_one_paragraph(scratch, where, size):
    """Found by review: a 300-character -o ended in 'OSError: File name too long' and a traceback (from
    Path.is_dir, which raises on ENAMETOOLONG); 250 bytes fit, but the working copy NAME.h5.partial did not;
    a path of 5000 bytes is over PATH_MAX whatever its names. The longest name that leaves room for the
    working copy runs (the second review: a reserve of 16 bytes refused names that had run)."""
    from ailc_cli.storage.paths import WORKING_COPY_BYTES, name_max

    limit = name_max(Path(scratch))
    name = "b" * (size - 3) + ".h5" if size < 1000 else "/".join(["c" * 200] * 25) + "/r.h5"
    out = f"{scratch}/{name}"
    if where == "library":
        from ailc_cli import load_config, run_experiment
        from ailc_cli.errors import OutputPathError

        with pytest.raises(OutputPathError, match="Fix: choose a .* with output"):
            run_experiment(load_config(PAPER, SHORT[1::2]), out)
    else:
        result = runner.invoke(app, ["run", str(PAPER), *SHORT, "-o", out, *([where] if where != "-o" else [])])
        _assert_user_error(result, "Fix: ")
        if size < 1000 and where == "-o":
            text = cli_output(result)
            assert f"most {limit} bytes" in text and f"at most {limit - WORKING_COPY_BYTES} bytes with -o" in text
    assert not list(Path(scratch).iterdir())
    fits = f"{scratch}/{'d' * (limit - WORKING_COPY_BYTES - 3)}.h5"  # the longest name that is taken
    ok = runner.invoke(app, ["run", str(PAPER), *SHORT, "--set", "simulation.iterations=1", "-o", fits])
    assert ok.exit_code == 0, cli_output(ok)
    again = runner.invoke(
        app, ["run", str(PAPER), *SHORT, "--set", "simulation.iterations=1", "-o", fits, "--overwrite"]
    )
    assert again.exit_code == 0, cli_output(again)


def test_a_long_name_is_refused_only_where_it_names_the_file(scratch, monkeypatch):
    """Found by the second review: name was capped at 200 bytes even when -o names the file; the cap belongs
    to the default outputs/<name>.h5, and the fix there says so. output.path's fix names output.path."""
    monkeypatch.chdir(scratch)
    long = "n" * 250
    ok = runner.invoke(
        app, ["run", str(PAPER), *SHORT, "--set", "simulation.iterations=1", "--set", f"name={long}", "-o", "x.h5"]
    )
    assert ok.exit_code == 0, cli_output(ok)
    refused = runner.invoke(app, ["run", str(PAPER), *SHORT, "--set", f"name={long}", "--set", "output.path=null"])
    _assert_user_error(refused, "with -o, or a shorter config name")
    refused = runner.invoke(app, ["run", str(PAPER), *SHORT, "--set", f"output.path={long}.h5"])
    _assert_user_error(refused, "with output.path (or -o)")
    assert sorted(p.name for p in Path(scratch).iterdir()) == ["x.h5"]


def test_a_study_whose_name_leaves_no_room_for_its_temporary_file_is_refused_before_any_level_runs(scratch):
    """Found by the second review: --converge -o <245 bytes> ran every level, then failed at .NAME.<pid>.tmp."""
    out = f"{scratch}/{'s' * 242}.h5"
    result = runner.invoke(app, ["run", str(PAPER), *SHORT, "--converge", "--levels", "3", "-o", out])
    _assert_user_error(result, "ailc needs 13 more for the temporary file")
    assert not list(Path(scratch).iterdir())


@pytest.mark.parametrize(
    "args",
    [
        ["validate", "{long}.yaml"],
        ["run", "{long}.yaml"],
        ["run", str(PAPER), "--set", "reference={{kind: table, path: {long}.csv}}"],
        ["report", "{long}.h5"],
        ["export", "{long}.h5"],
        ["sweep", str(PAPER), "--grid", "controller.lam=1,2", "-o", "{long}", "--dry-run"],
        ["sweep", "--resume", "{long}"],
        ["report", "{deep}"],
    ],
)
def test_an_input_path_too_long_to_look_up_is_refused_in_one_paragraph(scratch, args):
    """Found by review: Path.is_dir() raises on ENAMETOOLONG, so any command given a 300-byte name ended in
    'OSError: File name too long' and a traceback; the CLI's net maps it too, for the places not checked."""
    long, deep = f"{scratch}/{'i' * 300}", f"{scratch}/" + "/".join(["j" * 200] * 25)
    result = runner.invoke(app, [a.format(long=long, deep=deep) for a in args])
    _assert_user_error(result, "Fix: ")
    assert re.search(r"too long|File name too long", cli_output(result)), cli_output(result)
    assert not list(Path(scratch).iterdir())


def test_the_library_refuses_paths_too_long_to_look_up_as_user_errors(scratch):
    from ailc_cli import load_config, load_results
    from ailc_cli.errors import ConfigError, ResultsFileError

    with pytest.raises(ConfigError, match="File name too long"):
        load_config(f"{scratch}/{'k' * 300}.yaml")
    with pytest.raises(ResultsFileError, match="File name too long"):
        load_results(f"{scratch}/{'k' * 300}.h5")


@pytest.mark.parametrize("typed", ["", " ", "\t"])
@pytest.mark.parametrize("where", ["-o", "output.path", "library"])
def test_an_empty_or_blank_output_is_refused_everywhere(scratch, monkeypatch, where, typed):
    """Found by review: run_experiment(cfg, output="") ran and wrote nothing (the '' was taken for 'no file');
    output.path: '' wrote outputs/<name>.h5; -o ' ' and output.path: ' ' wrote a file named ' '."""
    monkeypatch.chdir(scratch)
    if where == "library":
        from ailc_cli import load_config, run_experiment
        from ailc_cli.errors import OutputPathError

        with pytest.raises(OutputPathError, match="is empty|is blank"):
            run_experiment(load_config(PAPER, SHORT[1::2]), typed)
    else:
        option = ["-o", typed] if where == "-o" else ["--set", f"output.path={json.dumps(typed)}"]
        result = runner.invoke(app, ["run", str(PAPER), *SHORT, *option])
        _assert_user_error(result, "but a run writes one results file")
        assert re.search("is empty|is blank", cli_output(result)), cli_output(result)
    assert not list(Path(scratch).iterdir())


def test_run_check_step(scratch):
    out = scratch / "c.h5"
    r = runner.invoke(
        app, ["run", str(PAPER), *SHORT, "--set", "simulation.iterations=1", "-o", str(out), "--check-step"]
    )
    text = cli_output(r)
    assert r.exit_code == 0, text
    with h5py.File(out, "r") as f:
        g = f["step_check"]
        assert float(g.attrs["dt_fine"]) == pytest.approx(float(g.attrs["dt"]) / 2, rel=1e-15)
        tol = float(g.attrs["tolerance"])
        rel = {k: float(v[()]) for k, v in g["relative_change"].items()}
        assert rel
        # independent recomputation of each relative change from the stored metrics
        # of both runs: max over entries of |a - b| / max(|a|, |b|) (experiment.check_step),
        # with the documented floor 1e-12 of metrics.relative_change for all-zero metrics
        for name, value in rel.items():
            a = np.asarray(f["metrics"][name][:], dtype=float)
            b = np.asarray(g["metrics_fine"][name][:], dtype=float)
            den = np.maximum(np.maximum(np.abs(a), np.abs(b)), 1e-12)
            expected = float(np.max(np.abs(a - b) / den))
            assert value == pytest.approx(expected, rel=1e-12, abs=1e-300), name
            assert bool(g["relative_change"][name].attrs["flagged"]) == (value > tol)
    # the printed table marks exactly the metrics above the tolerance
    table = {}
    for ln in r.output.splitlines():
        cells = [c.strip() for c in re.split(r"[│|]", ln) if c.strip()]
        if len(cells) == 3 and cells[0] in rel:
            table[cells[0]] = cells[2]
    assert set(table) == set(rel)
    for name, mark in table.items():
        assert (mark == "STEP-SENSITIVE") == (rel[name] > tol), (name, mark, rel[name])
        assert mark in ("STEP-SENSITIVE", "ok")


@pytest.mark.parametrize(
    "content,needle",
    [
        ("name: x\ncontroller:\n  lam: 10\n   l0: 3\n", "line 4"),  # malformed YAML
        ("name: x\ncontroler: {lam: 10}\n", "controler"),  # unknown key
        ("name: x\ncontroller: {observer: {Kc: [-4.0, 4.0]}}\n", "controller.observer.Kc"),  # non-Hurwitz Ac
    ],
)
def test_run_bad_configs_exit_2(scratch, content, needle):
    cfg = scratch / "bad.yaml"
    cfg.write_text(content)
    out = scratch / "never.h5"
    r = runner.invoke(app, ["run", str(cfg), "-o", str(out)])
    _assert_user_error(r, needle)
    assert not out.exists()


def test_run_missing_config_file(scratch):
    missing = scratch / "missing.yaml"
    r = runner.invoke(app, ["run", str(missing), "-o", str(scratch / "x.h5")])
    _assert_user_error(r, "missing.yaml")
    r = runner.invoke(app, ["validate", str(missing)])
    _assert_user_error(r, "missing.yaml")


def test_run_bad_set_syntax(scratch):
    r = runner.invoke(app, ["run", str(PAPER), "--set", "simulation.T", "-o", str(scratch / "x.h5")])
    _assert_user_error(r, "--set")


def test_version():
    import ailc_cli

    r = runner.invoke(app, ["--version"])
    assert r.exit_code == 0, cli_output(r)
    assert f"ailc {ailc_cli.__version__}" in r.output


def test_no_args_shows_help():
    r = runner.invoke(app, [])
    text = cli_output(r)
    assert "validate" in text and "run" in text
    assert "Traceback" not in text


# ------------------------------------------------ every shipped controller kind, end to end
def _shipped_kinds() -> list[str]:
    from ailc_cli.controllers import CONTROLLERS

    return sorted(k for k, v in CONTROLLERS.items() if v.build.__module__.startswith("ailc_cli."))


@pytest.mark.parametrize("kind", _shipped_kinds())
def test_every_shipped_controller_kind_runs_and_reads_back(scratch, kind):
    """``ailc run`` of each registered kind on the paper's arm, short horizon; the file reads back."""
    from ailc_cli import load_results
    from ailc_cli.controllers import CONTROLLERS

    cfg = scratch / f"{kind}.yaml"
    cfg.write_text(f"name: {kind}\ncontroller: {{kind: {kind}}}\n")
    out = scratch / f"{kind}.h5"
    r = runner.invoke(app, ["run", str(cfg), *SHORT, "-o", str(out)])
    text = cli_output(r)
    assert r.exit_code == 0, text
    data = load_results(out)
    assert data.status == "complete" and data.iterations == 2
    assert data.attrs["controller_kind"] == kind
    # computed torque is an oracle by definition (B3); the others are not with their defaults
    assert bool(data.attrs["oracle"]) == (kind == "computed_torque")
    assert data.signals["e"].shape == (2, 501, 2)
    for name in ("sup_abs_e", "rms_e", "sup_abs_e_settled", "sup_abs_u", "l2_u"):  # B5, for every kind
        assert data.metrics[name].shape == (2, 2) and np.all(np.isfinite(data.metrics[name]))
    for info in CONTROLLERS[kind].metric_info:
        assert info.name in data.metrics
