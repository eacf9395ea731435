"""What a results file promises besides surviving kills (issue 9; kills: test_crash_safety.py).

--overwrite keeps the old file until the new run has an iteration; creating
is exclusive; a file a live run holds is refused; a full disk, an unwritable
folder and a file from a newer ailc are exit code 2 with one paragraph;
resume checks the code version; files of ailc up to aa824c1 (the fixture)
are read and resumed; the config hash tolerates options added later.
"""

from __future__ import annotations

import errno
import hashlib
import os
import shutil
import signal
import subprocess
from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml
from conftest import CONFIGS, cli_output, small_config
from typer.testing import CliRunner

from ailc_cli import interrupts, load_results, run_experiment
from ailc_cli.cli import app
from ailc_cli.config import loader
from ailc_cli.config.loader import config_differences, config_hash, legacy_config_hash
from ailc_cli.errors import CodeVersionError, DiskFullError, FileInUseError, OutputExistsError
from ailc_cli.iterations import prepare
from ailc_cli.storage import commit as commit_mod, writer as writer_mod
from ailc_cli.storage.writer import ResultsWriter

FIXTURE = Path(__file__).parent / "fixtures" / "schema1-interrupted.h5"
FIXTURE_SETS = ["simulation.T=0.3", "simulation.t_settle=0.1", "simulation.iterations=3"]  # make_schema1.py
runner = CliRunner()


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


#: Metrics that files written before the norms were correctly rounded hold as the BLAS of the machine that
#: wrote them computed them (last bit; see ``ailc_cli.metrics.euclidean_norm``). The parameters they are norms
#: of are compared bit for bit.
BLAS_NORMS = ("norm_W", "norm_theta")


def _same_values(group: str, name: str, x, y) -> None:
    if group == "metrics" and name in BLAS_NORMS:
        np.testing.assert_allclose(x, y, rtol=4.5e-16, atol=0, err_msg=f"{group}/{name}")
    else:
        np.testing.assert_array_equal(x, y, err_msg=f"{group}/{name}")


def _same_run(a, b) -> None:
    """Bit-identical signals, metrics (but wall time; the old norms to the last bit) and parameters."""
    assert a.iterations == b.iterations
    for group in ("signals", "metrics", "parameters"):
        x, y = getattr(a, group), getattr(b, group)
        assert set(x) == set(y), (group, set(x) ^ set(y))
        for k in x:
            if k != "wall_time":
                _same_values(group, k, x[k], y[k])


def _user_error(result, *needles: str) -> str:
    text = cli_output(result, collapse=True)
    assert result.exit_code == 2, text
    assert "Traceback" not in text and isinstance(result.exception, SystemExit), repr(result.exception)
    for n in needles:
        assert n in text, (n, text)
    return text


@pytest.fixture(scope="module")
def fixture_cfg():
    return small_config(*FIXTURE_SETS)


@pytest.fixture(scope="module")
def clean_fixture_run(tmp_path_factory, fixture_cfg):
    path = tmp_path_factory.mktemp("clean") / "clean.h5"
    run_experiment(fixture_cfg, path)
    return load_results(path)


# ------------------------------------------------------------------ overwrite
def test_overwrite_keeps_the_old_file_until_the_first_iteration_is_committed(small_run, tmp_path, monkeypatch):
    target = tmp_path / "run.h5"
    shutil.copy(small_run, target)
    old = _sha(target)
    cfg = small_config("simulation.iterations=2", "controller.lam=12")
    seen = []
    real_append = ResultsWriter.append

    def append_then_stop(self, it):
        seen.append((_sha(target), sorted(p.name for p in tmp_path.iterdir())))
        raise KeyboardInterrupt  # the first iteration is computed, not yet committed

    monkeypatch.setattr(ResultsWriter, "append", append_then_stop)
    with pytest.raises(KeyboardInterrupt):
        run_experiment(cfg, target, overwrite=True)
    assert seen == [(old, ["run.h5", "run.h5.partial"])]  # the new run worked beside it
    assert _sha(target) == old and sorted(p.name for p in tmp_path.iterdir()) == ["run.h5"]

    monkeypatch.setattr(ResultsWriter, "append", real_append)
    run_experiment(cfg, target, overwrite=True)
    new = load_results(target)
    assert new.status == "complete" and new.iterations == 2 and "lam: 12" in new.config_yaml
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.h5"]


def test_creation_is_exclusive_and_a_live_file_is_refused(small_cfg, tmp_path):
    target = tmp_path / "run.h5"
    setup = prepare(small_cfg)
    with ResultsWriter(target, small_cfg, setup) as live:  # a live run: its header is committed at once
        assert target.exists() and load_results(target).status == "running"
        with pytest.raises(OutputExistsError):
            ResultsWriter(target, small_cfg, setup)
        with pytest.raises(FileInUseError, match="live ailc run"):
            ResultsWriter(target, small_cfg, setup, overwrite=True)
        with pytest.raises(FileInUseError, match="live ailc run"):
            ResultsWriter.reopen(target, small_cfg, setup)
        live.finish("interrupted", "test")
    assert load_results(target).status == "interrupted"


def test_cli_refuses_a_file_held_by_a_live_run(small_run, tmp_path):
    target = tmp_path / "run.h5"
    cfg = small_config()
    with ResultsWriter(target, cfg, prepare(cfg)) as live:
        for flag in ("--resume", "--overwrite"):
            r = runner.invoke(
                app,
                [
                    "run",
                    str(CONFIGS / "paper.yaml"),
                    "-o",
                    str(target),
                    flag,
                    "--set",
                    "simulation.T=1.0",
                    "--set",
                    "simulation.t_settle=0.5",
                    "--set",
                    "simulation.iterations=3",
                ],
            )
            _user_error(r, "held by a live ailc run")
        live.finish("interrupted")


def _status(path: Path) -> str | None:
    try:
        with h5py.File(path, "r", locking=False) as f:
            return str(f.attrs.get("status"))
    except (OSError, FileNotFoundError):
        return None


@pytest.mark.parametrize("overwrite", [False, True])
def test_a_finished_file_never_has_a_working_copy_beside_it(small_run, tmp_path, monkeypatch, overwrite):
    """After every rename, link and unlink of a run: if ``run.h5`` says complete, no ``.partial`` exists.

    A SIGKILL can fall between any two of those calls, so each instant is a
    state a killed run could leave (the CI failure of stop 15: a kill after
    the final commit's swap left ``run.h5.partial`` beside a complete file,
    which no later command would remove).
    """
    target = tmp_path / "run.h5"
    if overwrite:
        shutil.copy(small_run, target)
    states: list[tuple[str, str | None, list[str]]] = []

    def watched(name, real):
        def call(*args, **kwargs):
            out = real(*args, **kwargs)
            states.append((name, _status(target), sorted(p.name for p in tmp_path.iterdir())))
            return out

        return call

    for name in ("replace", "link", "unlink"):
        monkeypatch.setattr(commit_mod.os, name, watched(name, getattr(os, name)))
    monkeypatch.setattr(Path, "unlink", watched("Path.unlink", Path.unlink))
    run_experiment(small_config("simulation.iterations=2"), target, overwrite=overwrite)
    assert states and load_results(target).status == "complete"
    finished = [s for s in states if s[1] == "complete"]
    assert finished, states  # the watch saw the final commit
    assert all(s[2] == ["run.h5"] for s in finished), finished
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.h5"]


def test_without_hard_links_the_run_commits_by_whole_copies_and_ends_the_same(tmp_path, monkeypatch):
    """A file system that refuses ``link(NAME.h5, NAME.h5.spare)``: each commit's second copy is a whole copy.

    The results equal those of the normal protocol bit for bit, and nothing but the file is left.
    """
    cfg = small_config("simulation.iterations=2")
    clean = tmp_path / "clean" / "run.h5"
    clean.parent.mkdir()
    run_experiment(cfg, clean)
    real_link, refused = os.link, []

    def link(src, dst, *args, **kwargs):
        if str(dst).endswith(".spare"):
            refused.append(dst)
            raise OSError(errno.EPERM, "Operation not permitted", str(dst))
        return real_link(src, dst, *args, **kwargs)

    monkeypatch.setattr(commit_mod.os, "link", link)
    out = tmp_path / "nolinks" / "run.h5"
    out.parent.mkdir()
    run_experiment(cfg, out)
    assert refused  # the fallback was taken
    data = load_results(out)
    assert data.status == "complete"
    _same_run(data, load_results(clean))
    assert sorted(p.name for p in out.parent.iterdir()) == ["run.h5"]


# ---------------------------------------------------------- user errors
SHORT = ["--set", "simulation.T=0.2", "--set", "simulation.t_settle=0.1", "--set", "simulation.iterations=1"]


def test_output_folder_and_unwritable_paths_are_user_errors(tmp_path, monkeypatch):
    paper = str(CONFIGS / "paper.yaml")
    for extra in ([], ["--overwrite"], ["--resume"]):
        _user_error(runner.invoke(app, ["run", paper, "-o", str(tmp_path), *SHORT, *extra]), "folder")
    (tmp_path / "plain").write_text("x")
    _user_error(runner.invoke(app, ["run", paper, "-o", str(tmp_path / "plain" / "r.h5"), *SHORT]), "is a file")
    real_open = os.open

    def no_permission(path, flags, *args, **kw):
        if str(path).endswith(".partial"):
            raise PermissionError(errno.EACCES, "Permission denied", str(path))
        return real_open(path, flags, *args, **kw)

    monkeypatch.setattr(os, "open", no_permission)
    out = tmp_path / "denied" / "r.h5"
    _user_error(runner.invoke(app, ["run", paper, "-o", str(out), *SHORT]), "permission denied", "Fix:")
    assert not out.exists()


def test_a_file_from_a_newer_ailc_is_refused_for_resume_and_report(small_run, tmp_path):
    path = tmp_path / "new.h5"
    shutil.copy(small_run, path)
    with h5py.File(path, "a") as f:
        f.attrs["schema_version"] = 99
        f.attrs["status"] = "interrupted"
    r = runner.invoke(
        app,
        [
            "run",
            str(CONFIGS / "paper.yaml"),
            "-o",
            str(path),
            "--resume",
            "--set",
            "simulation.T=1.0",
            "--set",
            "simulation.t_settle=0.5",
            "--set",
            "simulation.iterations=3",
        ],
    )
    _user_error(r, "newer ailc", "upgrade")
    _user_error(runner.invoke(app, ["report", str(path), "--table-only"]), "newer")


def test_a_full_disk_keeps_the_committed_iterations(tmp_path, monkeypatch, fixture_cfg, clean_fixture_run):
    """Simulated: the write of the third iteration fails with ENOSPC, as h5py reports it."""
    cfg = fixture_cfg
    target = tmp_path / "run.h5"
    real = writer_mod._append_rows

    def fill_up(group, name, j, row, **kw):
        if j == 2:
            raise OSError(
                errno.ENOSPC,
                "Can't write data (file write failed: errno = 28, error message = 'No space left on device')",
            )
        return real(group, name, j, row, **kw)

    monkeypatch.setattr(writer_mod, "_append_rows", fill_up)
    with pytest.raises(DiskFullError, match="full"):
        run_experiment(cfg, target)
    data = load_results(target)
    assert data.iterations == 2 and data.status == "failed"  # here the status could still be written
    assert "No space left" in data.attrs["message"] or "full" in data.attrs["message"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.h5"]
    monkeypatch.setattr(writer_mod, "_append_rows", real)  # space freed: resume
    run_experiment(cfg, target, resume=True)
    _same_run(load_results(target), clean_fixture_run)


def _can_mount() -> bool:
    return hasattr(os, "geteuid") and os.geteuid() == 0 and shutil.which("mount") is not None


@pytest.mark.skipif(not _can_mount(), reason="needs root to mount a tiny tmpfs")
def test_a_real_full_disk_is_a_user_error_and_the_file_opens(tmp_path):
    mnt = tmp_path / "tiny"
    mnt.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", str(mnt)], capture_output=True).returncode:
        pytest.skip("mount refused")
    try:
        out = mnt / "r.h5"
        args = ["run", str(CONFIGS / "paper.yaml"), "-o", str(out)]
        args += ["--set", "simulation.T=1.0", "--set", "simulation.t_settle=0.5", "--set", "simulation.iterations=30"]
        # the estimate (30 iterations, uncompressed) exceeds the 1 MB: refused before anything is written
        _user_error(runner.invoke(app, args), "before compression", "--no-resource-check")
        assert not out.exists()
        # past the estimate, the disk fills during the run: a user error, and the file keeps what fitted
        r = runner.invoke(app, [*args, "--no-resource-check"])
        _user_error(r, "is full", "--resume")
        data = load_results(out)
        assert 1 <= data.iterations < 30
        clean = tmp_path / "clean.h5"
        run_experiment(small_config(f"simulation.iterations={data.iterations}"), clean)
        ref = load_results(clean)
        for k in ref.signals:
            np.testing.assert_array_equal(data.signals[k], ref.signals[k])
    finally:
        subprocess.run(["umount", str(mnt)], capture_output=True)


# ----------------------------------------------------- provenance, old files
def test_schema1_fixture_reads_and_resume_checks_the_code_version(tmp_path, fixture_cfg, clean_fixture_run):
    path = tmp_path / "old.h5"
    shutil.copy(FIXTURE, path)
    old = load_results(path)
    assert old.status == "interrupted" and old.iterations == 2 and old.attrs["git_commit"].startswith("aa824c1")
    _same_prefix(old, clean_fixture_run, 2)
    with pytest.raises(CodeVersionError, match="aa824c1"):
        run_experiment(fixture_cfg, path, resume=True)
    assert _sha(path) == _sha(FIXTURE)  # the refusal changed nothing
    r = runner.invoke(
        app,
        [
            "run",
            str(CONFIGS / "paper.yaml"),
            "-o",
            str(path),
            "--resume",
            *[a for s in FIXTURE_SETS for a in ("--set", s)],
        ],
    )
    _user_error(r, "--force")
    run_experiment(fixture_cfg, path, resume=True, force=True)
    done = load_results(path)
    assert done.status == "complete" and "aa824c1" in done.attrs["forced_resume"]
    assert done.attrs["git_commit"].startswith("aa824c1")  # the creation's record is kept
    _same_run(done, clean_fixture_run)
    with h5py.File(path, "r", locking=False) as f:
        assert [v.decode() for v in f["provenance"]["git_commit"][...]][2:] == [done.attrs["resumed_git_commit"]]


def _same_prefix(data, clean, k):
    for group in ("signals", "metrics"):
        x, y = getattr(data, group), getattr(clean, group)
        assert set(x) == set(y)
        for n in x:
            if n != "wall_time":
                _same_values(group, n, x[n], y[n][:k])
    for n in ("W_T", "theta_T"):
        np.testing.assert_array_equal(data.parameters[n], clean.parameters[n][:k])


def test_same_code_resumes_without_force_and_records_each_iteration(tmp_path):
    cfg = small_config()
    path = tmp_path / "r.h5"

    def stop(it):
        if it.j == 1:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_experiment(cfg, path, on_iteration=stop)
    run_experiment(cfg, path, resume=True)
    with h5py.File(path, "r", locking=False) as f:
        commits = [c.decode() for c in f["provenance"]["git_commit"][...]]
        assert len(commits) == 3 and len(set(commits)) == 1 and "forced_resume" not in f.attrs


def test_an_old_file_without_a_later_metric_reads_it_as_absent_and_resumes(tmp_path, fixture_cfg, clean_fixture_run):
    path = tmp_path / "old.h5"
    shutil.copy(FIXTURE, path)
    with h5py.File(path, "a") as f:  # as if sup_abs_stab had been added after this file was written
        del f["metrics"]["sup_abs_stab"]
    data = load_results(path)
    assert "sup_abs_stab" not in data.metrics and data.iterations == 2
    run_experiment(fixture_cfg, path, resume=True, force=True)
    after = load_results(path)
    stab = after.metrics["sup_abs_stab"]
    assert np.isnan(stab[:2]).all()  # not computed for those iterations: NaN, never 0
    np.testing.assert_array_equal(stab[2], clean_fixture_run.metrics["sup_abs_stab"][2])


def test_a_profile_labelled_with_another_iteration_is_refused(tmp_path, fixture_cfg):
    """The mislabelling of issue 9: W's profile of iteration 3 beside theta's of iteration 2."""
    path = tmp_path / "old.h5"
    shutil.copy(FIXTURE, path)
    with h5py.File(path, "a") as f:
        f["parameters"]["W_profile"].attrs["iteration"] = 3
    with pytest.raises(Exception, match="W profile of iteration 2"):
        run_experiment(fixture_cfg, path, resume=True, force=True)


# ------------------------------------------------------------- config hash
def test_config_hash_of_a_file_made_by_aa824c1_is_still_its_hash(monkeypatch):
    with h5py.File(FIXTURE, "r", locking=False) as f:
        stored = f.attrs["config_sha256"]
    cfg = small_config(*FIXTURE_SETS)
    assert config_hash(cfg) == stored  # sweeps and resume keep recognising today's hashes
    monkeypatch.setattr(loader, "ADDED_OPTIONS", {})
    assert config_hash(cfg) == legacy_config_hash(cfg)  # nothing registered: the two are one function


def test_an_option_added_later_keeps_old_files_resumable(monkeypatch):
    """A file written before ``simulation.profile_dt`` existed: its /config lacks the key."""
    with h5py.File(FIXTURE, "r", locking=False) as f:
        stored = yaml.safe_load(f["config"][()].decode())
    del stored["simulation"]["profile_dt"]
    payload = {k: v for k, v in stored.items() if k not in ("output", "name")}
    old_hash = loader._digest(payload)  # what that older ailc stored
    old_yaml = yaml.safe_dump(stored)
    cfg = small_config(*FIXTURE_SETS)
    assert cfg.simulation.profile_dt is None and config_hash(cfg) != old_hash
    assert config_differences(old_yaml, old_hash, cfg) == []  # the stored values, read with today's defaults
    monkeypatch.setattr(loader, "ADDED_OPTIONS", {**loader.ADDED_OPTIONS, "simulation.profile_dt": None})
    assert config_hash(cfg) == old_hash  # registered: left out at its neutral value
    assert config_hash(small_config(*FIXTURE_SETS, "simulation.profile_dt=0.002")) != old_hash
    changed = config_differences(old_yaml, "x", small_config(*FIXTURE_SETS, "controller.lam=11"))
    assert changed == ["controller.lam: 10.0 in the file, 11.0 now"]


def test_a_refused_resume_lists_only_the_keys_that_differ():
    """A stored config keeps per-joint values as written (friction: 0.0); the differences compare both sides in
    the hash's form, so the scalars and today's per-joint lists are not listed as changes."""
    cfg = small_config()
    stored = yaml.safe_dump(cfg.model_dump(mode="json"))
    assert "viscous: 0.0" in stored  # the scalar form, as a results file stores it
    changed = config_differences(stored, "x", small_config("simulation.iterations=4"))
    assert changed == ["simulation.iterations: 3 in the file, 4 now"]
    assert config_differences(stored, "x", small_config("plant.friction.viscous=[0.0, 0.5]")) == [
        "plant.friction.viscous: [0.0, 0.0] in the file, [0.0, 0.5] now"
    ]


# -------------------------------------------------------------- interrupts
def test_deferred_holds_sigint_and_sigterm_until_the_block_ends():
    interrupts.sigterm_as_keyboard_interrupt()
    try:
        reached = []
        with pytest.raises(KeyboardInterrupt):
            with interrupts.deferred():
                os.kill(os.getpid(), signal.SIGTERM)
                os.kill(os.getpid(), signal.SIGINT)
                for _ in range(1000):  # bytecodes at which Python would deliver them
                    pass
                with interrupts.deferred():  # re-entrant
                    pass
                reached.append(True)
            for _ in range(1000):
                pass
        assert reached == [True]
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
