"""Resuming a large streamed sweep: what reading its state costs, against the point count (issue 22).

Issue 22: "Resuming a 10^6-point sweep reads the state in seconds." A sweep
of more than 1000 points is streamed (``docs/sweep.md``, "Size, validation,
duplicates"): its finished points are rows of ``sweep.db`` with their plan
index, and a resume reads one flag per row instead of every entry.

For each count (10^4 to 10^6 by default) the script makes a folder of that
many points, all but the last 10 finished: a real ``store: metrics`` sweep
of three grid keys on the paper case (``bench_sweep_plan.sweep_file``) is
run by the library for its first 50 points, with an executor that answers
each point at once (the bookkeeping is measured, not the simulation); then
the finished rows of the other points are written into its ``sweep.db``
with SQL, copies of a real row under the point's own plan index. Then, each
in a fresh process, with its wall time, CPU time and peak resident memory
(``os.wait4``):

- ``resume``: ``prepare_sweep(None, DIR)``, the planning of ``ailc sweep
  --resume DIR`` (reads the flags; the 10 unfinished points are planned one
  at a time as they run, so none is planned here);
- ``dry-run``: ``ailc sweep --resume DIR --dry-run``, the whole command;
- ``full read`` (the baseline, in the same run): ``load_manifest(DIR)``,
  every row read as an entry, which is what a resume read before the points
  were streamed (78553fc to 016f82c: then each entry was also rebuilt,
  validated and hashed, about 5 ms a point, which is not counted here).

The ratio column is resume against full read. Not a test: run it by hand
from the repository root::

    python benchmarks/bench_sweep_resume.py
    python benchmarks/bench_sweep_resume.py --counts 10000 --keep
"""

from __future__ import annotations

import argparse
import os
import shutil
import sqlite3
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(Path(__file__).resolve().parent)]  # this tree's ailc, whatever is installed

from bench_sweep_plan import sweep_file  # noqa: E402

#: Runs in a fresh process: the first 50 points of the sweep, answered at once, then interrupted.
MAKE_SCRIPT = r"""
import concurrent.futures as cf, sys
from ailc_cli.sweep import SerialExecutor, prepare_sweep, run_sweep
from ailc_cli.sweep.spec import load_sweep_file
from ailc_cli.sweep.tasks import PointResult

class Instant(SerialExecutor):
    capacity = 4
    answered = 0
    def wait(self, handles, timeout):
        done = []
        for fut in handles:
            task = self._pending.pop(fut, None)
            if task is not None:
                if self.answered >= 50:
                    raise KeyboardInterrupt
                lam = float(task.config["controller"]["lam"])
                m = {"int_ephi_sq": [1.0 / lam], "sup_abs_e_settled": [[1e-3 / lam, 2e-3 / lam]]}
                fut.set_result(PointResult(task.id, "complete", "", 1, {"int_ephi_sq": 1.0 / lam}, -1, 0.001,
                                           "instant", 0, "int_ephi_sq", m))
                self.answered += 1
            done.append(fut)
        return done

prepared = prepare_sweep(load_sweep_file(sys.argv[1]), sys.argv[2])
try:
    with Instant() as ex:
        run_sweep(prepared, ex)
except KeyboardInterrupt:
    pass
"""

RESUME_SCRIPT = r"""
import sys, time
t = time.perf_counter()
from ailc_cli.sweep import prepare_sweep
p = prepare_sweep(None, sys.argv[1])
print(f"done={p.done} to_run={p.run_total} planned_in={time.perf_counter() - t:.2f}s")
"""

FULL_READ_SCRIPT = r"""
import sys
from ailc_cli.sweep import load_manifest
m = load_manifest(sys.argv[1])
print(f"entries={len(m.points)}")
"""


def measure(cmd: list[str]) -> tuple[float, float, float, str]:
    """Wall time (s), CPU time (s) and peak RSS (MB) of ``cmd`` in a fresh process, and its last output line."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    out = proc.stdout.read() if proc.stdout else ""
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    code = os.waitstatus_to_exitcode(status)
    if code != 0:
        raise SystemExit(f"{' '.join(cmd)} exited {code}:\n{out[-3000:]}")
    last = out.strip().splitlines()[-1] if out.strip() else ""
    return wall, usage.ru_utime + usage.ru_stime, usage.ru_maxrss / 1024, last


def fill(sweep_dir: Path, count: int, unfinished: int = 10) -> None:
    """Write the finished rows of every plan index from the first one not in ``sweep.db`` to ``count - unfinished``.

    Each is a copy of a real finished row (its values, metrics and status), under the point's own plan index
    and a made-up id; the resume reads only the index and the status of a streamed row.
    """
    from ailc_cli.sweep.state import DB_NAME, STREAM_BASE

    con = sqlite3.connect(sweep_dir / DB_NAME)
    cols = [r[1] for r in con.execute("PRAGMA table_info(points)")]
    template = con.execute(
        "SELECT * FROM points WHERE idx IS NOT NULL AND status = 'complete' ORDER BY idx LIMIT 1"
    ).fetchone()
    have = {r[0] for r in con.execute("SELECT idx FROM points WHERE idx IS NOT NULL")}
    row = dict(zip(cols, template, strict=True))
    slots = ", ".join("?" for _ in cols)

    def rows():
        for idx in range(count - unfinished):
            if idx not in have:
                row.update(seq=STREAM_BASE + idx, id=f"f{idx:015x}", idx=idx)
                yield tuple(row[c] for c in cols)

    with con:
        con.executemany(f"INSERT INTO points ({', '.join(cols)}) VALUES ({slots})", rows())
    con.close()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--counts", type=int, nargs="+", default=[10**4, 10**5, 10**6])
    ap.add_argument("--keep", action="store_true", help="keep the temporary folders (their paths are printed)")
    args = ap.parse_args(argv)
    head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True)
    print(f"tree {ROOT} at {head.stdout.strip() or '?'}; load average {os.getloadavg()[0]:.1f}")
    print(
        "| points | state (MB) | resume wall (s) | resume CPU (s) | resume peak (MB) | dry-run wall (s) "
        "| dry-run peak (MB) | full read wall (s) | full read peak (MB) | resume / full read (wall) |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    tmp = Path(tempfile.mkdtemp(prefix="ailc-bench-resume-"))
    try:
        for count in args.counts:
            folder = tmp / str(count)
            folder.mkdir()
            spec = sweep_file(folder, count)
            text = spec.read_text().replace("max_points:", "store: metrics\nmax_points:")
            spec.write_text(text)
            out = folder / "sweep"
            measure([sys.executable, "-c", MAKE_SCRIPT, str(spec), str(out)])
            fill(out, count)
            size = sum(p.stat().st_size for p in out.glob("sweep.db*")) / 2**20
            r = measure([sys.executable, "-c", RESUME_SCRIPT, str(out)])
            if not r[3].startswith("done=") or int(r[3].split()[0][5:]) < count - 20:  # 10, and those in flight
                raise SystemExit(f"the resume did not find {count - 10} finished points: {r[3]}")
            d = measure([sys.executable, "-m", "ailc_cli.cli", "sweep", "--resume", str(out), "--dry-run"])
            f = measure([sys.executable, "-c", FULL_READ_SCRIPT, str(out)])
            print(
                f"| {count:,} | {size:.0f} | {r[0]:.2f} | {r[1]:.2f} | {r[2]:.0f} | {d[0]:.2f} | {d[2]:.0f} "
                f"| {f[0]:.2f} | {f[2]:.0f} | {r[0] / f[0]:.2f}x |",
                flush=True,
            )
    finally:
        if args.keep:
            print(f"kept {tmp}")
        else:
            shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
