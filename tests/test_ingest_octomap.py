"""``ingest TREE.bt`` on the tree's own voxels, with a tree written by liboctomap (pyoctomap).

The oracle is OctoMap itself: pyoctomap writes the tree (pruned by liboctomap's
``writeBinary``) and reads its leaves back; the map's obstacle cells must be
exactly the tree's columns with an occupied leaf in the band, and its known free
cells exactly the columns whose every band voxel is a free leaf.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from forestnav.cli import main
from forestnav.errors import PointCloudError
from forestnav.maps import load_map
from forestnav.pointcloud import IngestConfig, PointCloud, ingest
from forestnav.pointcloud.formats.octomap import KEY_OFFSET, encode_bt, read_octomap_tree

RES = 0.1
#: (x, y, radius) of the trunks, metres: off the lattice, so that a shift shows
TRUNKS = [(1.23, 1.07, 0.17), (3.51, 2.46, 0.22), (4.8, 0.9, 0.12), (2.2, 3.3, 0.3)]
BAND = (1.0, 3.0)


def _shadow(x: float, y: float) -> bool:
    """A patch the scanner never saw: no leaf at any height."""
    return 4.0 < x < 5.0 and 3.0 < y < 3.6


def _half_seen(x: float, y: float) -> bool:
    """A patch seen only above 2 m (the lower half of the band has no leaf)."""
    return 0.5 < x < 1.0 and 3.0 < y < 3.5


@pytest.fixture(scope="module")
def octomap() -> Any:
    return pytest.importorskip("pyoctomap", reason="OctoMap oracle (pip install pyoctomap)")


@pytest.fixture(scope="module")
def tree_file(octomap: Any, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """6 x 4 x 4 m at 0.1 m: trunk columns occupied, the rest free but for two shadows."""
    tree = octomap.OcTree(RES)
    centres = (np.arange(60) + 0.5) * RES, (np.arange(40) + 0.5) * RES, (np.arange(40) + 0.5) * RES
    for x in centres[0]:
        for y in centres[1]:
            trunk = any((x - tx) ** 2 + (y - ty) ** 2 <= r * r for tx, ty, r in TRUNKS)
            if not trunk and _shadow(x, y):
                continue
            for z in centres[2]:
                if trunk or not (_half_seen(x, y) and z < 2.0):
                    tree.updateNode(np.array([x, y, z]), bool(trunk))
    tree.updateInnerOccupancy()
    path = tmp_path_factory.mktemp("bt") / "scene.bt"
    assert tree.writeBinary(str(path))
    return path


def _octomap_columns(octomap: Any, path: Path) -> tuple[set[tuple[int, int]], set[tuple[int, int]]]:
    """``(occupied, all-free)`` columns of the band as OctoMap reads the file (lattice indices)."""
    tree = octomap.OcTree(RES)
    assert tree.readBinary(str(path))
    occupied: dict[tuple[int, int], int] = {}
    free: dict[tuple[int, int], int] = {}
    for leaf in tree.begin_leafs():
        c = np.asarray(leaf.getCoordinate(), dtype=np.float64)
        side = round(float(leaf.getSize()) / RES)
        lo = np.rint((c - 0.5 * side * RES) / RES).astype(int)
        target = occupied if tree.isNodeOccupied(leaf) else free
        for i in range(side):
            for j in range(side):
                for k in range(side):
                    zc = (lo[2] + k + 0.5) * RES
                    if BAND[0] <= zc <= BAND[1]:
                        key = (int(lo[0] + i), int(lo[1] + j))
                        target[key] = target.get(key, 0) + 1
    layers = sum(BAND[0] <= (k + 0.5) * RES <= BAND[1] for k in range(100))
    all_free = {k for k, n in free.items() if n == layers and k not in occupied}
    return set(occupied), all_free


def _cells(grid: Any, mask: np.ndarray) -> set[tuple[int, int]]:
    """Lattice indices (floor(x / RES), floor(y / RES)) of the cells of ``mask``."""
    rows, cols = np.nonzero(mask)
    xy = grid.cell_to_world(np.column_stack([cols, rows]))
    return {(int(a), int(b)) for a, b in np.floor(xy / RES).astype(int)}


def test_the_tree_is_ingested_on_its_own_voxels(octomap: Any, tree_file: Path) -> None:
    cfg = IngestConfig(band_m=BAND, ground="none", max_hole_m2=0.0)
    r = ingest(tree_file, cfg)
    g = r.grid
    # the tree's resolution and lattice: cells are the tree's columns over all its leaves
    assert g.resolution == RES and g.origin == pytest.approx((0.0, 0.0), abs=1e-12)
    assert (g.width, g.height) == (60, 40)
    assert r.config.voxel_m == RES and r.config.voxel_min_points == 1
    occupied, all_free = _octomap_columns(octomap, tree_file)
    assert len(occupied) > 50 and len(all_free) > 2000
    # the footprint does not shift: exactly the tree's occupied columns, and its free ones
    assert _cells(g, r.obstacles) == occupied
    assert _cells(g, ~g.occupancy) == all_free
    # the shadow (no leaf) is unknown, and nothing else is
    unknown = _cells(g, r.unknown)
    assert unknown == {(i, j) for i in range(60) for j in range(40)} - occupied - all_free
    half = {(i, j) for i, j in unknown if _half_seen((i + 0.5) * RES, (j + 0.5) * RES)}
    assert len(half) == 25  # seen in part of the band: not known free
    assert all(_shadow((i + 0.5) * RES, (j + 0.5) * RES) for i, j in unknown - half)
    assert "OctoMap of 0.1 m leaves" in r.report[0].detail


def test_a_coarser_cell_stays_on_the_lattice_and_loses_no_obstacle(
    octomap: Any, tree_file: Path
) -> None:
    r = ingest(tree_file, IngestConfig(band_m=BAND, ground="none", cell_m=0.2, max_hole_m2=0.0))
    g = r.grid
    assert g.origin == pytest.approx((0.0, 0.0), abs=1e-12) and (g.width, g.height) == (30, 20)
    occupied, all_free = _octomap_columns(octomap, tree_file)
    # every 0.2 m cell holding an occupied column is an obstacle; a free cell's four
    # columns are all free
    blocked = {(i // 2, j // 2) for i, j in occupied}
    got = {(i // 2, j // 2) for i, j in _cells(g, r.obstacles)}
    assert got == blocked
    for i, j in {(i // 2, j // 2) for i, j in _cells(g, ~g.occupancy)}:
        assert {(2 * i + a, 2 * j + b) for a in (0, 1) for b in (0, 1)} <= all_free


def test_the_centres_as_a_cloud_shift_the_footprint(tree_file: Path) -> None:
    """What ingest did before: the occupied centres re-voxelised at 5 cm, half a voxel off."""
    r = ingest(tree_file, IngestConfig(band_m=BAND, ground="none", max_hole_m2=0.0))
    centres = r.band_xyz
    old = ingest(
        PointCloud(centres), IngestConfig(band_m=BAND, ground="none", cell_m=RES, max_hole_m2=0)
    )
    assert old.grid.origin[0] % RES == pytest.approx(RES / 2)  # off the tree's lattice
    assert _cells(old.grid, old.obstacles) != _cells(r.grid, r.obstacles)


def test_cli_ingests_a_tree_and_refuses_what_does_not_apply(
    tree_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "m.yaml"
    argv = ["ingest", str(tree_file), "--out", str(out), "--band", "1:3", "--ground", "none"]
    assert main([*argv, "--max-hole", "0"]) == 0
    text = capsys.readouterr().out
    assert "over the tree's leaves" in text
    m = load_map(out)
    assert m.resolution == RES and m.shape == (40, 60)
    for extra, needle in (
        (["--voxel", "0.05"], "--voxel and --voxel-min do not apply to an OctoMap"),
        (["--voxel-min", "2"], "--voxel and --voxel-min do not apply to an OctoMap"),
        (["--3d"], "is an OctoMap, already a voxel map"),
    ):
        assert main([*argv, *extra]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and needle in err, err


def test_info_suggests_the_trees_own_leaves(
    tree_file: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["info", str(tree_file), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["suggested"]["cell_m"] == RES
    assert "an OctoMap of 0.1 m leaves" in doc["suggested"]["reason"]
    assert doc["points"] == len(read_octomap_tree(tree_file).occupied)


def test_a_tree_of_nanometre_leaves_is_ingested_without_walking_its_layers(
    tmp_path: Path,
) -> None:
    """Found by the fuzz suite: 1e-300 m leaves broke the band's layer count; 1e-9 m is the
    finest a map takes, and its 4e9 layers of a 4 m band are counted, not walked."""
    keys = np.array([[0, 0, 0], [1, 0, 0], [5, 3, 1]]) + KEY_OFFSET
    tiny = tmp_path / "tiny.bt"
    tiny.write_bytes(encode_bt(keys, 1e-300))
    with pytest.raises(PointCloudError, match="resolution 1e-300 m is below 1e-09 m"):
        ingest(tiny, IngestConfig(band_m=(-2.0, 2.0), ground="none"))
    tiny.write_bytes(encode_bt(keys, 1e-9))
    r = ingest(tiny, IngestConfig(band_m=(-2.0, 2.0), ground="none", max_hole_m2=0.0))
    assert r.grid.resolution == 1e-9 and r.grid.shape == (4, 6)
    assert int(r.obstacles.sum()) == 3 and (r.unknown == ~r.obstacles).all()
