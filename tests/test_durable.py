"""The one durable-write module (``ailc_cli/durable.py``): its steps, in order, and its one failure rule."""

from __future__ import annotations

import errno
import os
from pathlib import Path

import pytest

from ailc_cli import durable


@pytest.fixture
def log(monkeypatch):
    """Every fsync (of which file or folder) and every rename, in order."""
    calls: list[tuple[str, str]] = []
    real_fsync, real_replace = os.fsync, os.replace

    def fsync(fd):
        calls.append(("fsync", _name(fd)))
        return real_fsync(fd)

    def replace(src, dst):
        calls.append(("replace", f"{Path(src).name} -> {Path(dst).name}"))
        return real_replace(src, dst)

    monkeypatch.setattr(os, "fsync", fsync)
    monkeypatch.setattr(os, "replace", replace)
    return calls


def _name(fd: int) -> str:
    """The file or folder that ``fd`` is open on, by inode (portable: no /proc needed)."""
    st = os.fstat(fd)
    return f"{st.st_dev}:{st.st_ino}"


def _id(path: Path) -> str:
    st = os.stat(path)
    return f"{st.st_dev}:{st.st_ino}"


def test_a_write_fsyncs_the_file_renames_it_then_fsyncs_the_folder(tmp_path, log):
    target = tmp_path / "out.bin"
    seen = {}

    def write(tmp: Path) -> None:
        assert tmp.parent == tmp_path and tmp.name == f".out.bin.{os.getpid()}.tmp"
        tmp.write_bytes(b"new")
        seen["tmp"] = _id(tmp)

    durable.atomic_write(target, write)
    assert target.read_bytes() == b"new"
    assert log == [
        ("fsync", seen["tmp"]),  # the new file's bytes, before it gets the name
        ("replace", f".out.bin.{os.getpid()}.tmp -> out.bin"),
        ("fsync", _id(tmp_path)),  # then the name itself
    ]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.bin"]


def test_atomic_write_bytes_replaces_an_old_file_the_same_way(tmp_path, log):
    target = tmp_path / "sweep.yaml"
    target.write_text("old")
    durable.atomic_write_bytes(target, b"new")
    assert target.read_bytes() == b"new"
    assert [kind for kind, _ in log] == ["fsync", "replace", "fsync"] and log[-1] == ("fsync", _id(tmp_path))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sweep.yaml"]


@pytest.mark.parametrize("error", [OSError(errno.ENOSPC, "No space left on device"), KeyboardInterrupt()])
def test_a_write_that_fails_midway_leaves_the_old_file_and_no_temporary(tmp_path, log, error):
    target = tmp_path / "summary.csv"
    target.write_bytes(b"old, whole")

    def write(tmp: Path) -> None:
        with open(tmp, "wb") as f:
            f.write(b"half of the n")
        raise error

    with pytest.raises(type(error)):
        durable.atomic_write(target, write)
    assert target.read_bytes() == b"old, whole"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["summary.csv"]
    assert log == []  # nothing synced, nothing renamed


def test_a_new_file_that_fails_midway_leaves_no_file_at_all(tmp_path):
    def write(tmp: Path) -> None:
        tmp.write_bytes(b"part")
        raise OSError(errno.EIO, "Input/output error")

    with pytest.raises(OSError, match="Input/output"):
        durable.atomic_write(tmp_path / "new.h5", write)
    assert list(tmp_path.iterdir()) == []


def test_a_failed_fsync_of_the_file_is_raised_and_nothing_is_renamed(tmp_path, monkeypatch):
    """A file whose bytes may not be on disk never gets the name."""
    target = tmp_path / "out.bin"
    target.write_bytes(b"old")
    renamed = []

    def fsync(fd):
        raise OSError(errno.EIO, "Input/output error")

    monkeypatch.setattr(os, "fsync", fsync)
    monkeypatch.setattr(os, "replace", lambda *a: renamed.append(a))
    with pytest.raises(OSError, match="Input/output"):
        durable.atomic_write_bytes(target, b"new")
    assert not renamed and target.read_bytes() == b"old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.bin"]


def test_a_refused_rename_is_raised_and_removes_the_temporary(tmp_path, monkeypatch):
    target = tmp_path / "out.bin"
    target.write_bytes(b"old")

    def replace(src, dst):
        raise OSError(errno.EACCES, "Permission denied")

    monkeypatch.setattr(os, "replace", replace)
    with pytest.raises(OSError, match="Permission denied"):
        durable.atomic_write_bytes(target, b"new")
    assert target.read_bytes() == b"old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.bin"]


def test_a_folder_that_refuses_fsync_does_not_fail_a_write_that_took_place(tmp_path, monkeypatch):
    """After the rename the write has happened: a folder fsync the file system refuses is skipped."""
    target = tmp_path / "out.bin"
    real_fsync = os.fsync
    folder = _id(tmp_path)

    def fsync(fd):
        if _name(fd) == folder:
            raise OSError(errno.EINVAL, "Invalid argument")
        return real_fsync(fd)

    monkeypatch.setattr(os, "fsync", fsync)
    durable.atomic_write_bytes(target, b"new")
    assert target.read_bytes() == b"new"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.bin"]
    durable.fsync_dir(tmp_path / "missing")  # a folder that cannot be opened: skipped too


def test_make_dirs_durably_fsyncs_each_folder_whose_entries_changed(tmp_path, log):
    durable.make_dirs_durably(tmp_path / "a" / "b")
    assert (tmp_path / "a" / "b").is_dir()
    assert log == [("fsync", _id(tmp_path)), ("fsync", _id(tmp_path / "a"))]
    log.clear()
    durable.make_dirs_durably(tmp_path / "a" / "b")  # nothing new: nothing to sync
    assert log == []
