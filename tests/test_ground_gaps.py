"""The ground under every path: TIN across gaps, gap grid, usable cells, normalised clouds, DTMs."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.spatial import Delaunay

from forestnav.errors import InvalidParameterError, MapFormatError
from forestnav.maps import GridMap, load_map
from forestnav.maps.terrain import GroundRaster, dtm_on_map, read_dtm, write_esri_ascii
from forestnav.pointcloud import IngestConfig, PointCloud, ingest, save_ingest
from forestnav.pointcloud.ground import (
    ground_from_classified,
    ground_model,
    ground_raster,
    normalised_check,
)

from conftest import require_data


def plane(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return 100.0 + 0.3 * x - 0.2 * y


def holed_ground(seed: int = 3, crs: str | None = None) -> PointCloud:
    """Ground returns on a plane over 40 x 40 m, none within 8 m of (20, 20)."""
    rng = np.random.default_rng(seed)
    xy = rng.uniform(0, 40, (6000, 2))
    xy = xy[np.hypot(xy[:, 0] - 20, xy[:, 1] - 20) > 8.0]
    return PointCloud(
        np.column_stack([xy, plane(xy[:, 0], xy[:, 1])]), np.full(len(xy), 2), crs=crs
    )


# ------------------------------------------------------------- TIN and gaps
def test_the_tin_spans_every_gap_inside_the_hull_and_keeps_its_distance() -> None:
    g = ground_from_classified(holed_ground(), cell_m=1.0)
    r = ground_raster(g, (0.0, 0.0, 40.0, 40.0), crs=None, support_m=2.0)
    assert r.gap is not None
    xs, ys = r.cell_centres()
    gx, gy = np.meshgrid(xs, ys)
    centres = np.column_stack([gx.ravel(), gy.ravel()])
    assert g.seeds_xy is not None
    inside = (Delaunay(g.seeds_xy).find_simplex(centres) >= 0).reshape(r.shape)
    # inside the returns' hull: an elevation everywhere, exact on the plane, also in the
    # middle of the hole, 8 m from the nearest return and beyond the 2 m window
    assert inside.sum() > 1000
    np.testing.assert_allclose(r.elevation[inside], plane(gx, gy)[inside], atol=1e-6)
    hole = np.argmin(np.hypot(gx - 20, gy - 20))
    assert r.gap.ravel()[hole] > 7.0 and np.isfinite(r.elevation.ravel()[hole])
    # the gap is the distance to the nearest seed (brute force)
    d = np.sqrt(((centres[:, None, :] - g.seeds_xy[None, :, :]) ** 2).sum(axis=2)).min(axis=1)
    d = d.reshape(r.shape)
    np.testing.assert_allclose(r.gap[inside], d[inside], atol=1e-9)
    # outside the hull the ground is extrapolated: no gap, and no elevation past the window
    outside = ~inside
    assert outside.any() and np.isnan(r.gap[outside & (d > 1e-6)]).all()
    assert np.isnan(r.elevation[outside & (d > 2.0 + 1e-9)]).all()
    near = outside & (d < 1.9)
    assert near.any() and np.isfinite(r.elevation[near]).all()


def _random_raster(rng: np.random.Generator, rows: int, cols: int) -> GroundRaster:
    e = rng.normal(0, 1, (rows, cols))
    e[rng.random((rows, cols)) < 0.05] = np.nan
    gap = rng.choice([0.0, 0.7, 1.0, 2.0, 3.0, 6.0], (rows, cols), p=[0.4, 0.2, 0.1, 0.1, 0.1, 0.1])
    gap[rng.random((rows, cols)) < 0.03] = np.nan  # extrapolated cells
    return GroundRaster(e, 1.0, (-1.0, -1.0), gap=gap)


@pytest.mark.parametrize("seed", range(3))
def test_gap_at_is_the_largest_gap_of_the_cells_the_ground_blends(seed: int) -> None:
    rng = np.random.default_rng(seed)
    r = _random_raster(rng, 5, 6)
    assert r.gap is not None
    x0, y0, x1, y1 = r.extent
    pts = np.vstack(
        [
            rng.uniform([x0, y0], [x1, y1], (200, 2)),
            # on the lines through the centres and on the edges
            np.column_stack(
                [np.round(rng.uniform(x0, x1, 60) - 0.5) + 0.5, rng.uniform(y0, y1, 60)]
            ),
            [[x0, y0], [x1, y1], [x0 + 0.5, y0 + 0.5]],
        ]
    )
    # the oracle: a cell is blended at p when a NaN there makes the ground at p NaN
    full = GroundRaster(np.nan_to_num(r.elevation), 1.0, r.origin)
    base = full.elevation_at(pts)
    assert np.isfinite(base).all()
    want = np.full(len(pts), -np.inf)
    nodata = np.zeros(len(pts), bool)
    for i in range(r.shape[0]):
        for j in range(r.shape[1]):
            e = full.elevation.copy()
            e[i, j] = np.nan
            hit = np.isnan(GroundRaster(e, 1.0, r.origin).elevation_at(pts))
            g = np.inf if np.isnan(r.gap[i, j]) else r.gap[i, j]
            want[hit] = np.maximum(want[hit], g)
            nodata |= hit & np.isnan(r.elevation[i, j])
    want[nodata] = np.nan
    np.testing.assert_array_equal(r.gap_at(pts), want)
    assert np.array_equal(np.isnan(r.gap_at(pts)), np.isnan(r.elevation_at(pts)))


CONFIGS = [
    # grid cell, grid origin (the raster's lower-left corner is at -1, -1), grid shape
    (0.5, (0.0, 0.0), (8, 10)),  # ingest's layout: edges on every other centre line
    (1.0, (0.0, 0.0), (4, 5)),  # edges on the centre lines
    (0.3, (0.17, 0.41), (11, 13)),
    (0.7, (-0.9, 0.05), (6, 7)),  # reaches past the raster: those cells are unusable
]


@pytest.mark.parametrize("cell, origin, shape", CONFIGS)
@pytest.mark.parametrize("seed", range(2))
def test_usable_cells_match_a_dense_sampling_of_every_square(
    cell: float, origin: tuple[float, float], shape: tuple[int, int], seed: int
) -> None:
    rng = np.random.default_rng(10 + seed)
    r = _random_raster(rng, 7, 8)
    grid = GridMap(np.zeros(shape, bool), cell, origin)
    t = np.linspace(-0.5, 0.5, 15)
    seen = set()
    for max_gap in (0.8, 2.5, 10.0):
        got = r.usable_cells(grid, max_gap)
        want = np.zeros(shape, bool)
        for y in range(shape[0]):
            for x in range(shape[1]):
                pts = grid.cell_to_world(np.array([[x + u, y + v] for u in t for v in t]))
                z, g = r.elevation_at(pts), r.gap_at(pts)
                want[y, x] = bool(np.isfinite(z).all() and (g <= max_gap).all())
        np.testing.assert_array_equal(got, want, err_msg=f"max gap {max_gap}")
        seen |= set(want.ravel().tolist())
    assert seen == {True, False}  # the case is not trivial


def test_usable_cells_without_known_gaps_are_the_cells_with_ground() -> None:
    e = np.zeros((4, 4))
    e[0, 3] = np.nan
    r = GroundRaster(e, 1.0, (-1.0, -1.0))  # no gap grid
    assert r.gap_at([[0.0, 0.0]])[0] == np.inf
    usable = r.usable_cells(GridMap(np.zeros((2, 2), bool)), 1.0)
    assert usable.tolist() == [[True, False], [True, True]]


# ------------------------------------------------------------------- files
def _cloud_with_poles(
    ground: PointCloud, base: Callable[[np.ndarray, np.ndarray], np.ndarray] = plane
) -> PointCloud:
    """``ground`` (class 2) and three poles (class 5) standing on ``base``."""
    poles = []
    for px, py in [(8.0, 8.0), (30.0, 12.0), (14.0, 32.0)]:
        t = np.linspace(0, 2 * np.pi, 40, endpoint=False)
        for h in np.linspace(0.0, 4.0, 41):
            ring = np.column_stack([px + 0.2 * np.cos(t), py + 0.2 * np.sin(t)])
            poles.append(np.column_stack([ring, base(ring[:, 0], ring[:, 1]) + h]))
    pts = np.vstack([ground.xyz, *poles])
    cls = np.r_[np.full(len(ground), 2), np.full(len(pts) - len(ground), 5)].astype(np.uint8)
    return PointCloud(pts, cls, crs=ground.crs)


CFG = IngestConfig(band_m=(1.0, 2.0), cell_m=0.5, voxel_m=0.25)


def test_the_gap_grid_round_trips_through_the_map_yaml(tmp_path: Path) -> None:
    r = ingest(_cloud_with_poles(holed_ground(crs="EPSG:32610")), CFG)
    out = tmp_path / "map.yaml"
    save_ingest(r, out)
    doc = yaml.safe_load(out.read_text())
    entry = doc["ground_model"]
    assert entry["gap_file"] == "map.ground.gap.asc" and entry["normalised"] is False
    assert doc["height_normalised"] is False
    g0, g1 = r.grid.ground, load_map(out).ground
    assert g0 is not None and g1 is not None and g0.gap is not None and g1.gap is not None
    np.testing.assert_array_equal(np.isnan(g1.gap), np.isnan(g0.gap))
    ok = np.isfinite(g0.gap)
    assert ok.any() and float(g0.gap[ok].max()) > 7.0  # the hole
    np.testing.assert_allclose(g1.gap[ok], g0.gap[ok], atol=5e-5)  # 4 decimals
    # a map written before gaps were recorded still loads: its gaps are unknown
    old = dict(
        doc, ground_model={k: v for k, v in entry.items() if k not in ("gap_file", "normalised")}
    )
    old.pop("height_normalised")
    out.write_text(yaml.safe_dump(old))
    (tmp_path / "map.ground.gap.asc").unlink()
    legacy = load_map(out).ground
    assert legacy is not None and legacy.gap is None and not legacy.normalised
    np.testing.assert_array_equal(np.isnan(legacy.elevation), np.isnan(g0.elevation))


def test_a_gap_grid_of_other_cells_is_refused(tmp_path: Path) -> None:
    r = ingest(_cloud_with_poles(holed_ground()), CFG)
    out = tmp_path / "map.yaml"
    save_ingest(r, out)
    g = r.grid.ground
    assert g is not None
    small = GroundRaster(np.zeros((2, 2)), g.resolution, g.origin)
    with (tmp_path / "map.ground.gap.asc").open("w") as fh:
        write_esri_ascii(small, fh)
    with pytest.raises(MapFormatError, match=r"map\.ground\.gap\.asc is not the one this map"):
        load_map(out)
    doc = yaml.safe_load(out.read_text())
    del doc["ground_model"]["sha256"]  # as a map written before the digests
    out.write_text(yaml.safe_dump(doc))
    with pytest.raises(MapFormatError, match="does not share the ground grid's cells"):
        load_map(out)
    doc["ground_model"]["normalised"] = "yes"
    out.write_text(yaml.safe_dump(doc))
    with pytest.raises(MapFormatError, match="normalised must be true or false"):
        load_map(out)


# -------------------------------------------------------- normalised clouds
EST = {"cell_m": 1.0, "percentile": 5.0, "rank": 3, "window_m": 8.0, "tolerance_m": 0.5,
       "wide_tolerance_m": 3.0}  # fmt: skip


@pytest.mark.parametrize(
    "ground_z, normalised",
    [
        (lambda x, y: np.zeros_like(x), True),  # heights above ground
        (lambda x, y: 0.3 + 0.005 * x, True),  # a coarse normalising DTM: 0.3..0.5 m
        (lambda x, y: 0.05 * x, False),  # a 5 % slope from 0: relief
        (lambda x, y: 812.0 + 0.0 * x, False),  # flat, but at an elevation
        (lambda x, y: -1.2 + 0.02 * x, False),  # a scanner's frame: the ground below it
    ],
)
def test_normalised_check_on_constructed_grounds(
    ground_z: Callable[[np.ndarray, np.ndarray], np.ndarray], normalised: bool
) -> None:
    rng = np.random.default_rng(0)
    xy = rng.uniform(0, 40, (4000, 2))
    z = ground_z(xy[:, 0], xy[:, 1]) + rng.normal(0, 0.02, len(xy))
    cloud = PointCloud(np.column_stack([xy, z]), np.full(len(xy), 2))
    check = normalised_check(ground_from_classified(cloud, cell_m=1.0))
    assert check.normalised is normalised
    assert check.samples > 1000 and check.low_m <= check.median_m <= check.high_m


SHARED = {
    "lidR_MixedConifer.laz": True,
    "TreeLS_square.laz": True,
    "spanner_MLSSparseCloud.laz": True,
    "lidR_Topography.laz": False,
    "spanner_UAS_Clip.laz": False,
    "treeiso_LPine1_demo.laz": False,  # TLS in the scanner's frame: ground -1.1..-0.1 m
}


@pytest.mark.parametrize("name", sorted(SHARED))
def test_normalised_check_on_the_shared_clouds(name: str) -> None:
    from forestnav.pointcloud import read_cloud

    cloud = read_cloud(require_data("forest", name))
    g = ground_model(cloud, method="auto", **EST)
    assert g is not None
    assert normalised_check(g).normalised is SHARED[name]


def test_ingest_records_a_normalised_cloud(tmp_path: Path) -> None:
    # the holed plot, height-normalised: ground returns at z = 0, poles from 0 up
    g = holed_ground()
    normal = PointCloud(np.column_stack([g.xyz[:, :2], np.zeros(len(g))]), g.classification)
    cloud = _cloud_with_poles(normal, base=lambda x, y: np.zeros_like(x))
    r = ingest(cloud, CFG)
    assert r.normalised is not None and r.normalised.normalised
    assert r.grid.ground is not None and r.grid.ground.normalised
    assert "height-normalised: detected" in next(s.detail for s in r.report if s.name == "ground")
    save_ingest(r, tmp_path / "n.yaml")
    doc = yaml.safe_load((tmp_path / "n.yaml").read_text())
    assert doc["height_normalised"] is True and doc["ground_model"]["normalised"] is True
    loaded = load_map(tmp_path / "n.yaml").ground
    assert loaded is not None and loaded.normalised
    # a map written before the flag: its flat ground at z = 0 tells
    del doc["height_normalised"], doc["ground_model"]["normalised"]
    (tmp_path / "n.yaml").write_text(yaml.safe_dump(doc))
    old = load_map(tmp_path / "n.yaml").ground
    assert old is not None and old.normalised
    # --ground none says so itself
    none = ingest(PointCloud(cloud.xyz), IngestConfig(band_m=(1.0, 2.0), cell_m=0.5, ground="none"))
    assert none.normalised is not None and none.normalised.declared
    save_ingest(none, tmp_path / "z.yaml")
    assert yaml.safe_load((tmp_path / "z.yaml").read_text())["height_normalised"] is True


# --------------------------------------------------------------- ingest CLI
def _parse(*argv: str) -> argparse.Namespace:
    from forestnav.cli.ingest import add_ingest_parser

    p = argparse.ArgumentParser()
    add_ingest_parser(p.add_subparsers(dest="command"))
    return p.parse_args(["ingest", "c.laz", "--out", "m.yaml", *argv])


def test_the_ground_options_of_ingest_map_to_the_config() -> None:
    from forestnav.cli.ingest import _config

    cfg = _config(_parse("--ground-cell", "0.5", "--ground-window", "12", "--ground-percentile",
                         "2", "--ground-tolerance", "0.3:2.5"))  # fmt: skip
    assert (cfg.ground_cell_m, cfg.ground_window_m, cfg.ground_percentile) == (0.5, 12.0, 2.0)
    assert (cfg.ground_tolerance_m, cfg.ground_wide_tolerance_m) == (0.3, 2.5)
    assert _config(_parse("--ground-tolerance", "0.2")).ground_wide_tolerance_m == 3.0
    with pytest.raises(InvalidParameterError, match="--ground-tolerance must be M or M:WIDE"):
        _config(_parse("--ground-tolerance", "a:b"))
    with pytest.raises(InvalidParameterError, match="ground cell size must be > 0"):
        _config(_parse("--ground-cell", "0"))


def test_a_wider_ground_window_extrapolates_farther(tmp_path: Path) -> None:
    from forestnav.cli import main

    cloud = _cloud_with_poles(holed_ground())
    path = tmp_path / "c.xyz"
    np.savetxt(path, np.column_stack([cloud.xyz, cloud.classification]), fmt="%.4f %.4f %.4f %d")
    # a grid past the cloud's returns (bounds): the far cells have ground only with a wide window
    cov = []
    for window in ("1", "20"):
        out = tmp_path / f"w{window}.yaml"
        argv = ["ingest", str(path), "--out", str(out), "--band", "1:2", "--cell", "0.5",
                "--bounds", "-6:-6:46:46", "--ground-window", window, "--quiet"]  # fmt: skip
        assert main(argv) == 0
        g = load_map(out).ground
        assert g is not None
        cov.append(g.coverage)
    assert cov[0] < cov[1]


# ------------------------------------------------------------------- DTMs
def _write_geotiff(path: Path, e: np.ndarray, left: float, top: float, cell: float, epsg: int,
                   nodata: float | None = None) -> None:  # fmt: skip
    tifffile = pytest.importorskip("tifffile")
    # GeoKeyDirectory: version 1.1.0, 3 keys: model type projected, raster type PixelIsArea,
    # ProjectedCSTypeGeoKey = the EPSG code
    keys = [1, 1, 0, 3, 1024, 0, 1, 1, 1025, 0, 1, 1, 3072, 0, 1, epsg]
    tags = [
        (33550, "d", 3, (cell, cell, 0.0), False),
        (33922, "d", 6, (0.0, 0.0, 0.0, left, top, 0.0), False),
        (34735, "H", len(keys), keys, False),
    ]
    if nodata is not None:
        tags.append((42113, "s", 0, f"{nodata:g}", False))
    tifffile.imwrite(path, e.astype(np.float32), extratags=tags)


def _dtm_values(
    rows: int = 30, cols: int = 40, cell: float = 1.0
) -> tuple[np.ndarray, float, float]:
    left, bottom = 0.0, 0.0
    xs = left + (np.arange(cols) + 0.5) * cell
    ys = bottom + (rows - 0.5 - np.arange(rows)) * cell
    gx, gy = np.meshgrid(xs, ys)
    return np.asarray(plane(gx, gy), np.float32).astype(np.float64), left, bottom + rows * cell


def test_a_geotiff_and_an_esri_grid_of_one_dtm_read_alike(tmp_path: Path) -> None:
    e, left, top = _dtm_values()
    e[3, 4] = -9999.0
    _write_geotiff(tmp_path / "dtm.tif", e, left, top, 1.0, 32610, nodata=-9999.0)
    asc = GroundRaster(np.where(e == -9999.0, np.nan, e), 1.0, (left, top - e.shape[0]))
    with (tmp_path / "dtm.asc").open("w") as fh:
        write_esri_ascii(asc, fh)
    from forestnav.maps.terrain import prj_text

    (tmp_path / "dtm.prj").write_text(str(prj_text("EPSG:32610")))
    a, b = read_dtm(tmp_path / "dtm.tif"), read_dtm(tmp_path / "dtm.asc")
    for r in (a, b):
        assert r.crs == "EPSG:32610" and r.method == "dtm" and r.origin == (left, 0.0)
        assert np.isnan(r.elevation[3, 4]) and r.gap is not None and np.nanmax(r.gap) == 0.0
    np.testing.assert_allclose(a.elevation, b.elevation, atol=1e-4, equal_nan=True)


def test_a_dtm_in_the_maps_crs_is_copied_and_in_another_is_reprojected(tmp_path: Path) -> None:
    pyproj = pytest.importorskip("pyproj")
    e, left, top = _dtm_values(60, 80)
    x0, y0 = 500_000.0, 4_000_000.0
    _write_geotiff(tmp_path / "utm.tif", e + 0.0, x0 + left, y0 + top, 1.0, 32610)
    grid = GridMap(np.zeros((20, 30), bool), 0.5, (x0 + 20.3, y0 + 15.7), "EPSG:32610")
    same = dtm_on_map(read_dtm(tmp_path / "utm.tif"), grid)
    # whole-cell shifts of the file's own cells: its values, exactly
    pts = grid.cell_to_world(np.random.default_rng(0).uniform(-0.5, [29.5, 19.5], (300, 2)))
    np.testing.assert_allclose(same.elevation_at(pts), plane(pts[:, 0] - x0, pts[:, 1] - y0),
                               atol=1e-4)  # fmt: skip
    # the same terrain in NAD83 / UTM 10N, 1 m cells placed by pyproj: reprojected
    to_nad = pyproj.Transformer.from_crs("EPSG:32610", "EPSG:26910", always_xy=True)
    nx, ny = to_nad.transform(x0, y0)
    _write_geotiff(tmp_path / "nad.tif", e, nx + left, ny + top, 1.0, 26910)
    other = dtm_on_map(read_dtm(tmp_path / "nad.tif"), grid)
    assert other.crs == "EPSG:32610"
    np.testing.assert_allclose(other.elevation_at(pts), same.elevation_at(pts), atol=0.02)
    # a map in a local frame cannot place a DTM in a CRS; a DTM elsewhere covers nothing
    with pytest.raises(MapFormatError, match="no CRS"):
        dtm_on_map(read_dtm(tmp_path / "utm.tif"), GridMap(np.zeros((4, 4), bool)))
    far = GridMap(np.zeros((4, 4), bool), 1.0, (x0 + 5000.0, y0), "EPSG:32610")
    with pytest.raises(MapFormatError, match="no part of the map"):
        dtm_on_map(read_dtm(tmp_path / "utm.tif"), far)


def test_bad_dtm_files_are_one_line_errors(tmp_path: Path) -> None:
    with pytest.raises(MapFormatError, match=r"\.asc\) or a GeoTIFF"):
        read_dtm(tmp_path / "dtm.png")
    with pytest.raises(MapFormatError, match="not found"):
        read_dtm(tmp_path / "missing.tif")
    (tmp_path / "junk.tif").write_bytes(b"not a tiff at all")
    with pytest.raises(MapFormatError, match="not a readable GeoTIFF"):
        read_dtm(tmp_path / "junk.tif")
    tifffile = pytest.importorskip("tifffile")
    tifffile.imwrite(tmp_path / "plain.tif", np.zeros((3, 3), np.float32))
    with pytest.raises(MapFormatError, match="ModelPixelScale and ModelTiepoint"):
        read_dtm(tmp_path / "plain.tif")


def test_the_ingest_report_of_gaps_leaves_out_the_unknown_ones() -> None:
    """Extrapolated cells have an elevation but no known gap (NaN): the report's
    percentiles are over the known gaps, and the unknown ones are counted."""
    from forestnav.pointcloud.ingest import _gap_note

    gap = np.array([[0.5, 1.0], [np.nan, 2.0]])
    note = _gap_note(GroundRaster(np.zeros((2, 2)), 1.0, (0.0, 0.0), gap=gap))
    assert note == (
        "gap to the nearest ground sample 1.00 (median), 1.80 (90%), 2.00 (max), "
        "unknown for 1 extrapolated cells"
    )
    assert "nan" not in note
