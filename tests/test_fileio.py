"""Atomic outputs: one file, several files together, nothing left behind on failure."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from forestnav.errors import OutputError
from forestnav.fileio import OutputSet, atomic_write


def test_atomic_write_keeps_old_file_on_failure(tmp_path: Path) -> None:
    target = tmp_path / "a.txt"
    target.write_text("old")
    with pytest.raises(RuntimeError), atomic_write(target, "w") as fh:
        fh.write("new")
        raise RuntimeError("boom")
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt"]


def test_output_set_writes_all_or_nothing(tmp_path: Path) -> None:
    keep = tmp_path / "keep.yaml"
    keep.write_text("good map")
    other = tmp_path / "keep.pgm"
    other.write_bytes(b"P5")
    with pytest.raises(RuntimeError), OutputSet([keep, other]) as out:
        out.write_bytes(other, b"new image")
        with out.open(keep, "w") as fh:
            fh.write("new yaml")
        raise RuntimeError("a later step failed")
    # nothing renamed, no temporary left, the old files untouched
    assert keep.read_text() == "good map"
    assert other.read_bytes() == b"P5"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.pgm", "keep.yaml"]


def test_output_set_checks_every_target_first(tmp_path: Path) -> None:
    with pytest.raises(OutputError, match="does not exist"):
        OutputSet([tmp_path / "a.txt", tmp_path / "missing" / "b.txt"])
    with pytest.raises(OutputError, match="named twice"):
        OutputSet([tmp_path / "a.txt", tmp_path / "." / "a.txt"])
    (tmp_path / "d").mkdir()
    with pytest.raises(OutputError, match="is a folder"):
        OutputSet([tmp_path / "d"])


@pytest.mark.skipif(os.geteuid() == 0, reason="root can write into read-only folders")
def test_output_set_refuses_read_only_folder(tmp_path: Path) -> None:
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        with pytest.raises(OutputError, match="not writable"):
            OutputSet([ro / "a.txt"])
    finally:
        ro.chmod(0o700)


def test_output_set_commit_renames_all(tmp_path: Path) -> None:
    a, b = tmp_path / "a.bin", tmp_path / "b.bin"
    a.write_bytes(b"old")
    with OutputSet([a, b]) as out:
        out.write_bytes(a, b"A")
        out.write_bytes(b, b"B")
        assert out.commit() == [a, b]
    assert a.read_bytes() == b"A" and b.read_bytes() == b"B"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.bin", "b.bin"]


def test_a_folder_that_refuses_the_temporary_is_one_line_naming_the_target(
    tmp_path, monkeypatch
) -> None:
    """A folder access() calls writable but that refuses a new file (/sys, /proc, a
    read-only mount as root): one line naming the file asked for, not the temporary."""
    import tempfile

    def refuse(*a: object, **k: object) -> None:
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(tempfile, "mkstemp", refuse)
    target = tmp_path / "m.plan"
    with pytest.raises(OutputError) as e:
        with atomic_write(target) as fh:
            fh.write(b"x")
    assert str(e.value) == (
        f"cannot write {target}: Permission denied in folder {tmp_path}; write it to a folder "
        "you can write to"
    )
    assert list(tmp_path.iterdir()) == []
