"""``ailc report`` and the CSV export read one iteration at a time (issue 20, ``storage/reader.py:open_run``).

Before, both read every finished iteration at once (``load_results``), bounded
only by the memory check. Now they read through :func:`open_run`, whose
signals are :class:`Rows`: an iteration's slice is read when asked for.

- The outputs are byte-identical to the whole read's (the report's figures,
  pages and ``metrics.csv``; every file of the CSV export): the same
  functions get the same numbers, row by row instead of at once.
- The report reads, of the signals, only the iteration its figures show,
  whatever the file holds: every read is recorded at :class:`_Source`.
- The CSV export's peak memory (tracemalloc, in process) grows by less than
  one iteration's slice when the file holds more iterations, where the whole
  read grows by every added iteration's slice.
- The memory check asks for one iteration (``bytes_to_read`` with
  ``one_iteration``) and refuses, naming the estimate, past it.
"""

from __future__ import annotations

import filecmp
import shutil
import tracemalloc
from pathlib import Path

import h5py
import numpy as np
import pytest

from ailc_cli.errors import ResultsFileError
from ailc_cli.export import export_results
from ailc_cli.export.content import read_extras
from ailc_cli.export.csv import write_run_csv
from ailc_cli.storage import bounds, reader
from ailc_cli.storage.reader import Rows, load_results, open_run


def inflate(src: Path, dst: Path, J: int) -> Path:
    """``src`` (a real run) holding ``J`` finished iterations: its rows repeated, as a longer run would store."""
    shutil.copyfile(src, dst)
    with h5py.File(dst, "r+") as f:
        count = int(f.attrs["iterations_completed"])

        def grow(d: h5py.Dataset) -> None:
            old = d[:count]
            d.resize(J, axis=0)
            for j in range(count, J):
                d[j] = old[j % count]

        for group in ("signals", "metrics", "provenance"):
            for d in f[group].values():
                grow(d)
        for name, d in f["parameters"].items():
            if name.endswith("_T"):
                grow(d)
        for name in list(f["schedule"]):  # planned up front: not resizable
            old = f["schedule"][name][...]
            del f["schedule"][name]
            f["schedule"].create_dataset(name, data=old[[j % count for j in range(J)]])
        f.attrs["iterations_completed"] = J
        f.attrs["iterations_planned"] = J
    return dst


def slice_bytes(path: Path) -> int:
    """One iteration's slice: a row of every signal."""
    with h5py.File(path, "r") as f:
        return sum(int(np.prod(d.shape[1:])) * d.dtype.itemsize for d in f["signals"].values())


def same_tree(a: Path, b: Path) -> None:
    names = sorted(p.relative_to(a) for p in a.rglob("*") if p.is_file())
    assert names == sorted(p.relative_to(b) for p in b.rglob("*") if p.is_file())
    for name in names:
        assert filecmp.cmp(a / name, b / name, shallow=False), name


@pytest.fixture(scope="module")
def long_run(tmp_path_factory, small_run: Path) -> Path:
    return inflate(small_run, tmp_path_factory.mktemp("long") / "long.h5", 12)


def test_the_report_reads_only_its_iteration_and_is_byte_identical_to_the_whole_read_s(
    monkeypatch, tmp_path: Path, long_run: Path
) -> None:
    from ailc_cli.report.build import write_report

    write_report(load_results(long_run), tmp_path / "whole", iteration=5)  # every array in memory, as before
    reads: list[tuple[str, int]] = []
    real = reader.Rows.__getitem__

    def recorded(self, key):
        if isinstance(key, int):
            reads.append((self.name, key))
        return real(self, key)

    monkeypatch.setattr(reader.Rows, "__getitem__", recorded)
    lazy = write_report(long_run, tmp_path / "lazy", iteration=5)  # the path: read one iteration at a time
    assert lazy.iteration == 5 and len(lazy.figures) >= 7 and "boundary_layer" in lazy.figures
    same_tree(tmp_path / "whole", tmp_path / "lazy")
    signals = {(name, j) for name, j in reads if name.startswith("signals/")}
    assert signals and {j for _, j in signals} == {4}  # iteration 5's row, and no other of the 12
    assert not any(name == "parameters/W_T" for name, _ in reads)
    with open_run(long_run) as data:  # nothing reads every iteration of a signal at once by mistake
        with pytest.raises(TypeError, match="one iteration at a time"):
            np.asarray(data.signals["q"])
        assert isinstance(data.signals["q"], Rows) and data.signals["q"].shape == (12, 1001, 2)
        np.testing.assert_array_equal(data.signals["q"][-1], load_results(long_run).signals["q"][11])


def test_the_csv_export_is_byte_identical_to_the_whole_read_s(tmp_path: Path, long_run: Path) -> None:
    js = list(range(12))
    write_run_csv(tmp_path / "whole", load_results(long_run), read_extras(long_run, 12), js)
    export_results(long_run, "csv", out=tmp_path / "lazy")
    meta = [(tmp_path / d / "meta.json").read_text() for d in ("whole", "lazy")]
    assert meta[0] == meta[1] and len(list((tmp_path / "lazy").glob("iter_*.csv"))) == 12
    same_tree(tmp_path / "whole", tmp_path / "lazy")


def _peak(work) -> int:
    tracemalloc.start()
    try:
        work()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def test_the_csv_export_s_memory_grows_by_less_than_an_iteration_when_iterations_are_added(
    tmp_path: Path, small_run: Path
) -> None:
    few, many = (inflate(small_run, tmp_path / f"j{J}.h5", J) for J in (2, 6))
    one = slice_bytes(few)  # 216 KB: 13 signals of 1001 x 2 and one of 1001
    export_results(few, "csv", out=tmp_path / "warm")  # imports and caches outside the measurement

    def lazy(path: Path, name: str) -> int:
        return _peak(lambda: export_results(path, "csv", out=tmp_path / name))

    def whole(path: Path, name: str, J: int) -> int:  # what the export read before: every iteration at once
        return _peak(lambda: write_run_csv(tmp_path / name, load_results(path), read_extras(path, J), list(range(J))))

    grown = lazy(many, "l6") - lazy(few, "l2")
    grown_whole = whole(many, "w6", 6) - whole(few, "w2", 2)
    assert grown < one, (grown, one)  # four more iterations: less than one more slice
    assert grown_whole > 3 * one, (grown_whole, one)  # the measurement sees the slices the whole read holds


def test_the_memory_check_asks_for_one_iteration(monkeypatch, long_run: Path) -> None:
    with h5py.File(long_run, "r") as f:
        whole, one = bounds.bytes_to_read(f, 12), bounds.bytes_to_read(f, 12, one_iteration=True)
    slice_ = slice_bytes(long_run)
    assert whole - one == pytest.approx(11 * slice_, rel=0.01)  # W_T's rows of 5 x 2 weights are one row too
    monkeypatch.setattr(bounds, "available_memory", lambda: (one + whole) // 2)
    with pytest.raises(ResultsFileError, match="Reading it whole needs about"):
        load_results(long_run)
    open_run(long_run).close()  # fits: it holds one iteration
    monkeypatch.setattr(bounds, "available_memory", lambda: one - 1)
    with pytest.raises(ResultsFileError, match="Reading one iteration needs about"):
        open_run(long_run)


def test_a_row_read_across_a_commit_is_read_again_from_the_new_copy(tmp_path: Path, small_run: Path) -> None:
    """A live run's commit renames a new copy into place, then writes into the old one (``storage/commit.py``):
    a row is kept only when the file at the path is still the copy it was read from, else read from the new one."""
    path = inflate(small_run, tmp_path / "live.h5", 3)
    data = open_run(path)
    first = data.signals["q"][0]  # opens the copy at the path
    new = inflate(small_run, tmp_path / "next.h5", 4)  # the run finished another iteration: a new copy
    with h5py.File(new, "r+") as f:  # marked, to see where the next read comes from
        f["signals/q"][0] = first + 1.0
    (tmp_path / "live.h5").rename(tmp_path / "old.h5")  # the commit's swap
    new.rename(path)
    np.testing.assert_array_equal(data.signals["q"][0], first + 1.0)  # from the copy now at the path
    other = inflate(small_run, tmp_path / "other.h5", 3)
    with h5py.File(other, "r+") as f:
        f.attrs["created_utc"] = "another run"
    other.rename(path)  # another run made at that path
    with pytest.raises(ResultsFileError, match="replaced by another run"):
        data.signals["q"][1]
    data.close()
