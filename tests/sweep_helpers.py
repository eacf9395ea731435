"""Helpers shared by the sweep safety tests: coordinator subprocesses, process trees, hash patching."""

from __future__ import annotations

import csv
import os
import subprocess
import sys
import time
from pathlib import Path

import ailc_cli.experiment as experiment
from ailc_cli.sweep import load_manifest
from ailc_cli.sweep.spec import SweepError

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "configs" / "paper.yaml"
GAMMA = "controller.adaptation.gamma1"


def set_opts(sets: list[str]) -> list[str]:
    return [a for s in sets for a in ("--set", s)]


def rows(sweep_dir: Path) -> list[dict[str, str]]:
    with open(sweep_dir / "summary.csv", newline="") as fh:
        return list(csv.DictReader(fh))


#: Summary columns added after the fixture folders were made (aa824c1): absent from their summaries.
NEWER_COLUMNS = ("iterations_to",)


def old_rows(sweep_dir: Path) -> list[dict[str, str]]:
    """:func:`rows` without the columns added since aa824c1, to compare with a fixture made by that version."""
    return [{k: v for k, v in r.items() if k not in NEWER_COLUMNS} for r in rows(sweep_dir)]


def as_format_1(sweep_dir: Path) -> Path:
    """Turn a sweep folder of format 2 (``sweep.db``) into one of format 1 (the whole manifest in ``sweep.yaml``).

    What an ailc before issue 22 left: tests that edit a manifest's text edit it there, and the loader of
    format-1 folders is what they check.
    """
    import yaml

    from ailc_cli.sweep.state import DB_NAME

    data = load_manifest(sweep_dir, with_metrics=True).to_dict()
    data["ailc_sweep"] = 1
    text = yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=100)
    (sweep_dir / "sweep.yaml").write_text(text)
    for suffix in ("", "-wal", "-shm", "-journal"):
        (sweep_dir / f"{DB_NAME}{suffix}").unlink(missing_ok=True)
    return sweep_dir / "sweep.yaml"


def start_coordinator(args: list[str], prelude: str = "") -> subprocess.Popen:
    """``ailc sweep ARGS`` in a new process (its own process group, output captured), after the Python
    statements ``prelude`` (a test's setting, e.g. of :data:`ailc_cli.sweep.prepare.CHECK_ALL`)."""
    code = f"{prelude}; from ailc_cli.cli import app; app()" if prelude else "from ailc_cli.cli import app; app()"
    return subprocess.Popen(
        [sys.executable, "-c", code, "sweep", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        cwd=ROOT,
        start_new_session=True,
    )


def wait_until_running(proc: subprocess.Popen, sweep_dir: Path, timeout: float = 120.0) -> bool:
    """Wait until ``proc`` holds the folder (its pid is the manifest's coordinator); False if it ended first."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if proc.poll() is not None:
            return False
        try:
            if load_manifest(sweep_dir).coordinator.get("pid") == proc.pid:
                return True
        except SweepError:
            pass
        time.sleep(0.05)
    raise AssertionError(f"coordinator {proc.pid} did not start within {timeout} s")


def children(pid: int) -> list[int]:
    """Direct children of ``pid`` (Linux /proc)."""
    out = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            stat = Path(f"/proc/{entry}/stat").read_text()
        except OSError:
            continue
        fields = stat.rsplit(")", 1)[1].split()
        if int(fields[1]) == pid:
            out.append(int(entry))
    return out


def alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


def wait_gone(pids: list[int], timeout: float = 15.0) -> list[int]:
    """Wait until none of ``pids`` runs; return those still alive after ``timeout``."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        left = [p for p in pids if alive(p)]
        if not left:
            return []
        time.sleep(0.05)
    return [p for p in pids if alive(p)]


def interrupt_first_point_after(monkeypatch, n_done: int):
    """Make the first point's run stop with Ctrl-C after ``n_done`` iterations (as a kill between iterations)."""
    real = experiment.run_experiment
    calls = []

    def run(cfg, path, **kw):
        calls.append(path)
        if len(calls) == 1:
            count = []

            def stop(it):
                count.append(it)
                if len(count) == n_done:
                    raise KeyboardInterrupt

            return real(cfg, path, on_iteration=stop, **kw)
        return real(cfg, path, **kw)

    monkeypatch.setattr(experiment, "run_experiment", run)
    return real
