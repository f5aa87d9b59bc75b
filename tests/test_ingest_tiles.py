"""Tiled ingest: four tiles of lidR_Topography.laz make the map of the whole cloud, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from forestnav.batch.tiles import ingest_tiles, merge_clouds, tile_paths
from forestnav.cli import main
from forestnav.errors import PointCloudError
from forestnav.maps.io import load_map
from forestnav.pointcloud import IngestConfig, PointCloud, ingest

from conftest import require_data

OPTIONS = ["--band", "2:10", "--cell", "1", "--voxel", "1", "--closing", "1", "--inflate", "1.5"]
CONFIG = IngestConfig(band_m=(2.0, 10.0), cell_m=1.0, voxel_m=1.0, closing_cells=1, inflate_m=1.5)


@pytest.fixture(scope="module")
def tiles(tmp_path_factory):
    """The shared ALS cloud split into four quadrant tiles, each an exact subset of its points."""
    import laspy

    src = require_data("forest", "lidR_Topography.laz")
    folder = tmp_path_factory.mktemp("tiles")
    las = laspy.read(src)
    x, y = np.asarray(las.x), np.asarray(las.y)
    mx, my = float(np.median(x)), float(np.median(y))
    for i, (east, north) in enumerate([(0, 0), (0, 1), (1, 0), (1, 1)]):
        keep = ((x >= mx) == bool(east)) & ((y >= my) == bool(north))
        tile = laspy.LasData(las.header)
        tile.points = las.points[keep].copy()
        tile.write(folder / f"tile_{i}.laz")
    return src, folder


def _same_map(a, b) -> None:
    assert a.shape == b.shape and a.resolution == b.resolution and a.origin == b.origin
    assert a.crs == b.crs
    assert np.array_equal(a.occupancy, b.occupancy)
    assert np.array_equal(a.raw_occupancy, b.raw_occupancy)


def test_tiles_mosaic_equals_the_merged_cloud(tiles):
    src, folder = tiles
    whole = ingest(src, CONFIG)
    parts = ingest_tiles([folder], CONFIG)
    _same_map(parts.grid, whole.grid)
    assert np.array_equal(parts.unknown, whole.unknown)
    assert np.array_equal(parts.obstacles, whole.obstacles)
    assert parts.report[0].name == "read" and "4 tiles" in parts.report[0].detail
    assert parts.report[0].points_out == whole.report[0].points_out
    # the tiles really are parts: none of them alone covers the map
    alone = ingest(tile_paths([folder])[0], CONFIG)
    assert alone.grid.shape != whole.grid.shape


@pytest.mark.slow
def test_cli_tiles_in_parallel_write_the_single_file_map(tiles, tmp_path, capsys):
    pytest.importorskip("distributed")
    src, folder = tiles
    assert main(["ingest", str(src), "--out", str(tmp_path / "one.yaml"), *OPTIONS]) == 0
    files = [str(p) for p in sorted(folder.iterdir())]
    argv = ["ingest", *files, "--out", str(tmp_path / "tiles.yaml"), *OPTIONS, "--workers", "2"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "4 tiles in parallel" in out
    _same_map(load_map(tmp_path / "tiles.yaml"), load_map(tmp_path / "one.yaml"))
    one = (tmp_path / "one.pgm").read_bytes()
    assert (tmp_path / "tiles.pgm").read_bytes() == one


def test_tile_errors_are_one_line(tiles, tmp_path, capsys):
    _, folder = tiles
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(PointCloudError, match="holds no point cloud"):
        tile_paths([empty])
    with pytest.raises(PointCloudError, match="named twice"):
        tile_paths([folder, next(folder.iterdir())])
    with pytest.raises(PointCloudError, match="different coordinate systems"):
        merge_clouds([PointCloud(np.zeros((1, 3)), crs="EPSG:2949"), PointCloud(np.ones((1, 3)))])
    out = str(tmp_path / "m.yaml")
    assert main(["ingest", str(folder), str(tmp_path / "nope.laz"), "--out", out]) == 2
    err = capsys.readouterr().err
    assert "not found" in err and err.count("\n") == 1
    assert not (tmp_path / "m.yaml").exists()
    src = tile_paths([folder])[0]
    assert main(["ingest", str(src), "--out", out, "--workers", "2"]) == 2
    assert "several tiles" in capsys.readouterr().err
