"""Temporaries a killed run leaves beside its targets are removed by the next write of them.

A SIGKILLed ``forestnav ingest`` keeps the earlier map intact but leaves its
``.<name>.XXXXXXXX.tmp`` files; the next write of the same targets removes them,
and only them: other files' temporaries, other names, links, folders and the
temporaries of a run younger than the writing process stay.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

import forestnav.fileio as fileio
from forestnav.fileio import OutputSet, atomic_write, clean_stale_temporaries
from forestnav.pointcloud import write_las
from test_pointcloud_pipeline import synthetic_forest

SRC = Path(__file__).resolve().parent.parent / "src"


def _age(p: Path, seconds: float) -> Path:
    """Date ``p`` ``seconds`` before this process started (what "left by an earlier run" means)."""
    t = min(time.time(), fileio._STARTED) - seconds
    os.utime(p, (t, t), follow_symlinks=False)
    return p


def test_only_our_stale_temporaries_of_the_target_are_removed(tmp_path: Path) -> None:
    target = tmp_path / "map.yaml"
    stale = tmp_path / ".map.yaml.ab12cd_9.tmp"
    stale.write_text("half a map")
    _age(stale, 3600)
    keep = {
        "young": tmp_path / ".map.yaml.zz99zz99.tmp",  # newer than this process: a live run's
        "other target": tmp_path / ".map.pgm.ab12cd_9.tmp",
        "other name": tmp_path / ".map.yaml.ab12cd_99.tmp",
        "no dot": tmp_path / "map.yaml.ab12cd_9.tmp",
        "upper case": tmp_path / ".map.yaml.AB12CD_9.tmp",
    }
    for name, p in keep.items():
        p.write_text(name)
        if name != "young":
            _age(p, 3600)
    link = tmp_path / ".map.yaml.linklink.tmp"
    link.symlink_to(tmp_path / "elsewhere")
    folder = tmp_path / ".map.yaml.folderxx.tmp"
    folder.mkdir()
    _age(folder, 3600)
    with atomic_write(target, "w") as fh:
        fh.write("image: map.pgm\n")
    assert not stale.exists()
    assert all(p.exists() for p in keep.values())
    assert link.is_symlink() and folder.is_dir()
    assert target.read_text() == "image: map.pgm\n"
    assert clean_stale_temporaries(target) == []


def test_output_set_cleans_every_target(tmp_path: Path) -> None:
    names = ["m.yaml", "m.pgm", "m.ground.asc"]
    stale = [tmp_path / f".{n}.0000aaaa.tmp" for n in names]
    for p in stale:
        p.write_text("x")
        _age(p, 60)
    with OutputSet([tmp_path / n for n in names]) as out:
        for n in names:
            out.write_bytes(tmp_path / n, n.encode())
        out.commit()
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(names)


def _ingest(cloud: Path, out: Path, *, killed: bool) -> subprocess.CompletedProcess[str]:
    """``forestnav ingest`` in a new process; ``killed``: SIGKILL just before the renames."""
    code = textwrap.dedent(
        f"""
        import os, signal, sys
        import forestnav.fileio as fileio
        if {killed!r}:
            fileio.OutputSet.commit = lambda self: os.kill(os.getpid(), signal.SIGKILL)
        from forestnav.cli import main
        sys.exit(main(["ingest", {str(cloud)!r}, "--out", {str(out)!r}, "--band", "1:1.6",
                       "--cell", "0.1", "--inflate", "0.2", "--quiet"]))
        """
    )
    env = dict(os.environ, PYTHONPATH=str(SRC))
    return subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=600
    )


@pytest.mark.slow
def test_a_killed_ingest_leaves_the_map_and_its_debris_is_cleaned(tmp_path: Path) -> None:
    cloud = tmp_path / "plot.laz"
    write_las(synthetic_forest(outliers=0)[0], cloud)
    out = tmp_path / "map.yaml"
    first = _ingest(cloud, out, killed=False)
    assert first.returncode == 0, first.stderr
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir() if p.name != "plot.laz"}
    assert set(before) >= {"map.yaml", "map.pgm", "map.raw.pgm", "map.ground.asc"}
    killed = _ingest(cloud, out, killed=True)
    assert killed.returncode == -9
    debris = sorted(p.name for p in tmp_path.iterdir() if p.name.endswith(".tmp"))
    assert len(debris) == len(before) and all(d.startswith(".map.") for d in debris)
    for name, data in before.items():  # the earlier map is intact
        assert (tmp_path / name).read_bytes() == data
    again = _ingest(cloud, out, killed=False)
    assert again.returncode == 0, again.stderr
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([*before, "plot.laz"])
