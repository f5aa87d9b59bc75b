"""The ground model kept by ingest: GroundRaster, its file, and its accuracy on real clouds."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from forestnav.errors import InvalidParameterError, MapFormatError
from forestnav.maps import GridMap, load_map, save_ros_yaml
from forestnav.maps.terrain import READER_MIN_WEIGHT, GroundRaster, read_esri_ascii, split_crs
from forestnav.pointcloud import IngestConfig, PointCloud, ingest, read_cloud, save_ingest

from conftest import require_data


# --------------------------------------------------------------- GroundRaster
def plane(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return 100.0 + 0.3 * x - 0.2 * y


def plane_raster(rows: int = 6, cols: int = 8, res: float = 2.0) -> GroundRaster:
    origin = (10.0, 20.0)
    xs = origin[0] + (np.arange(cols) + 0.5) * res
    ys = origin[1] + (rows - 0.5 - np.arange(rows)) * res
    gx, gy = np.meshgrid(xs, ys)
    return GroundRaster(plane(gx, gy), res, origin, crs="EPSG:32610")


def test_elevation_at_is_exact_on_a_plane_between_the_outer_centres() -> None:
    g = plane_raster()
    rng = np.random.default_rng(0)
    (x0, y0, x1, y1), r = g.extent, g.resolution
    pts = rng.uniform([x0 + r / 2, y0 + r / 2], [x1 - r / 2, y1 - r / 2], (500, 2))
    np.testing.assert_allclose(g.elevation_at(pts), plane(pts[:, 0], pts[:, 1]), atol=1e-9)


def test_elevation_at_is_nan_outside_and_next_to_no_data() -> None:
    g = plane_raster()
    x0, y0, x1, y1 = g.extent
    out = g.elevation_at([[x0 - 0.01, y0 + 1], [x1 + 0.01, y0 + 1], [x0 + 1, y1 + 1e-6]])
    assert np.isnan(out).all()
    e = g.elevation.copy()
    e[2, 3] = np.nan
    holed = GroundRaster(e, g.resolution, g.origin)
    xs, ys = g.cell_centres()
    # a point weighing the missing cell is NaN; the centre of a neighbour is not
    assert np.isnan(holed.elevation_at([[xs[3] + 0.5, ys[2] - 0.5]]))[0]
    assert holed.elevation_at([[xs[4], ys[2]]])[0] == pytest.approx(g.elevation[2, 4])


def test_a_reader_counts_on_a_centre_line_what_the_writer_counted_on_it() -> None:
    """A point on a centre line blends one side's cells; a rounding off it, the writer's
    rule (weight above 0) adds the other side's, the reader's (above READER_MIN_WEIGHT)
    does not, until they weigh something; out of range the weight is refused."""
    gap = np.zeros((2, 3))
    gap[:, 2] = 5.0  # a wide gap in the right column
    e = np.zeros((2, 3))
    e[:, 2] = np.nan  # ... and no data there, in a second raster
    writer = GroundRaster(np.zeros((2, 3)), 1.0, (0.0, 0.0), gap=gap)
    reader = GroundRaster(np.zeros((2, 3)), 1.0, (0.0, 0.0), gap=gap, min_weight=READER_MIN_WEIGHT)
    holed = GroundRaster(e + np.array([[0.0, 1.0, 0.0]]), 1.0, (0.0, 0.0))
    holed_reader = GroundRaster(holed.elevation, 1.0, (0.0, 0.0), min_weight=READER_MIN_WEIGHT)
    line, off, inside = [[1.5, 1.0]], [[1.5 + 1e-9, 1.0]], [[1.5 + 0.01, 1.0]]
    assert writer.gap_at(line).tolist() == reader.gap_at(line).tolist() == [0.0]
    assert writer.gap_at(off).tolist() == [5.0]  # the writer's rule: a rounding changes it
    assert reader.gap_at(off).tolist() == [0.0]
    assert writer.gap_at(inside).tolist() == reader.gap_at(inside).tolist() == [5.0]
    # no data beyond the line: the reader blends the rest, scaled to 1
    assert holed.elevation_at(line).tolist() == [1.0]
    assert np.isnan(holed.elevation_at(off)).all()
    assert holed_reader.elevation_at(off)[0] == pytest.approx(1.0, abs=1e-12)
    assert np.isnan(holed_reader.elevation_at(inside)).all()
    for bad in (-0.1, 0.25, float("nan")):
        with pytest.raises(MapFormatError, match="min_weight"):
            GroundRaster(np.zeros((2, 2)), 1.0, (0.0, 0.0), min_weight=bad)


def test_sample_along_leaves_no_gap_longer_than_the_spacing() -> None:
    g = plane_raster()
    legs = np.array([[11.0, 21.0], [25.0, 30.0], [12.0, 31.0]])
    d, xy, z = g.sample_along(legs, spacing=0.7)
    assert np.diff(d).max() <= 0.7 + 1e-12
    np.testing.assert_allclose(xy[0], legs[0])
    np.testing.assert_allclose(xy[-1], legs[-1])
    assert any(np.allclose(p, legs[1]) for p in xy)  # the vertex itself is sampled
    np.testing.assert_allclose(z, plane(xy[:, 0], xy[:, 1]), atol=1e-9)
    assert g.max_along(legs) == pytest.approx(plane(xy[:, 0], xy[:, 1]).max(), abs=0.15)
    assert np.isnan(g.max_along([[11.0, 21.0], [40.0, 21.0]]))  # leaves the raster
    with pytest.raises(InvalidParameterError, match="spacing"):
        g.sample_along(legs, spacing=0.0)


def test_split_crs_compound_and_feet() -> None:
    assert split_crs("EPSG:6341+5703") == ("EPSG:6341", "EPSG:5703", "metre", 1.0)
    h, datum, unit, f = split_crs("EPSG:2227")  # California zone 3, US survey feet
    assert (h, datum, unit) == ("EPSG:2227", None, "US survey foot")
    assert f == pytest.approx(1200 / 3937)
    assert split_crs(None) == (None, None, None, None)


# ------------------------------------------------------------------ ingest
def tilted_cloud(n: int = 20000, seed: int = 0, crs: str | None = None) -> PointCloud:
    """Ground on the plane, classified 2, and vertical poles standing on it."""
    rng = np.random.default_rng(seed)
    xy = rng.uniform(0, 30, (n, 2))
    ground = np.column_stack([xy, plane(xy[:, 0], xy[:, 1])])
    poles = []
    for px, py in [(8.0, 8.0), (20.0, 12.0), (14.0, 24.0)]:
        t = np.linspace(0, 2 * np.pi, 40, endpoint=False)
        for h in np.linspace(0.0, 4.0, 41):
            ring = np.column_stack([px + 0.2 * np.cos(t), py + 0.2 * np.sin(t)])
            poles.append(np.column_stack([ring, plane(ring[:, 0], ring[:, 1]) + h]))
    pts = np.vstack([ground, *poles])
    cls = np.r_[np.full(n, 2), np.full(len(pts) - n, 5)].astype(np.uint8)
    return PointCloud(pts, cls, crs=crs)


CFG = IngestConfig(band_m=(1.0, 2.0), cell_m=0.25, voxel_m=0.25, ground_cell_m=1.0)


def test_ground_raster_of_a_tilted_plane_is_the_plane() -> None:
    r = ingest(tilted_cloud(), CFG)
    g = r.grid.ground
    assert g is not None and g.method == "classified"
    # it covers the whole grid, one ground cell beyond it on every side
    gx0, gy0, gx1, gy1 = g.extent
    ox, oy = r.grid.origin
    assert gx0 <= ox - 1.0 + 1e-9 and gy0 <= oy - 1.0 + 1e-9
    assert gx1 >= ox + r.grid.width * r.grid.resolution + 1.0 - 1e-9
    assert gy1 >= oy + r.grid.height * r.grid.resolution + 1.0 - 1e-9
    xs, ys = g.cell_centres()
    gx, gy = np.meshgrid(xs, ys)
    # the grid covers the whole cloud (0..30 m), so its outer ring of ground cells lies
    # past the ground returns: extrapolated, with no gap; inside their hull, a gap
    assert g.gap is not None
    tin = np.isfinite(g.gap)
    assert tin.mean() > 0.7 and np.isfinite(g.elevation[tin]).all()
    assert not tin[0].any() and not tin[-1].any() and not tin[:, 0].any()
    # cell centroids of points on a plane lie on it, and a TIN of them is the plane
    np.testing.assert_allclose(g.elevation[tin], plane(gx, gy)[tin], atol=1e-6)
    rng = np.random.default_rng(1)
    pts = rng.uniform([1.0, 1.0], [29.0, 29.0], (300, 2))  # inside the ground returns' hull
    np.testing.assert_allclose(g.elevation_at(pts), plane(pts[:, 0], pts[:, 1]), atol=1e-6)
    assert g.vertical_datum is None and g.vertical_unit == "metre"


def test_ground_raster_holds_no_data_far_from_any_ground() -> None:
    cloud = tilted_cloud()
    # a larger grid (bounds) than the cloud: its far corner has no ground near it
    r = ingest(cloud, IngestConfig(band_m=(1.0, 2.0), cell_m=0.5, voxel_m=0.25,
                                   bounds=(0.0, 0.0, 60.0, 60.0)))  # fmt: skip
    g = r.grid.ground
    assert g is not None
    assert np.isnan(g.elevation_at([[55.0, 55.0]]))[0]
    assert np.isfinite(g.elevation_at([[15.0, 15.0]]))[0]


def test_ground_raster_round_trips_through_the_map_yaml(tmp_path: Path) -> None:
    r = ingest(tilted_cloud(crs="EPSG:32610"), CFG)
    out = tmp_path / "map.yaml"
    save_ingest(r, out)
    doc = yaml.safe_load(out.read_text())
    assert doc["ground_model"]["file"] == "map.ground.asc"
    assert doc["ground_model"]["vertical_unit"] == "metre"
    assert (tmp_path / "map.ground.prj").read_text().startswith("PROJCS[")
    m = load_map(out)
    g0, g1 = r.grid.ground, m.ground
    assert g0 is not None and g1 is not None
    assert g1.shape == g0.shape and g1.resolution == g0.resolution and g1.origin == g0.origin
    np.testing.assert_array_equal(np.isnan(g1.elevation), np.isnan(g0.elevation))
    ok = np.isfinite(g0.elevation)
    np.testing.assert_allclose(g1.elevation[ok], g0.elevation[ok], atol=5e-5)  # 4 decimals
    assert (g1.crs, g1.vertical_datum, g1.method) == ("EPSG:32610", None, "classified")
    # derived maps keep it
    assert m.inflate(0.5).ground is g1 and m.with_occupancy(m.occupancy).ground is g1


def test_normalised_cloud_with_ground_none_has_no_ground_model(tmp_path: Path) -> None:
    cloud = tilted_cloud()
    h = cloud.xyz[:, 2] - plane(cloud.xyz[:, 0], cloud.xyz[:, 1])
    normalised = PointCloud(np.column_stack([cloud.xyz[:, :2], h]))  # no classes
    r = ingest(normalised, IngestConfig(band_m=(1.0, 2.0), cell_m=0.25, ground="none"))
    assert r.grid.ground is None
    assert r.report[-1].name == "ground raster" and r.report[-1].detail.startswith("none")
    out = tmp_path / "flat.yaml"
    save_ingest(r, out)
    assert "ground_model" not in yaml.safe_load(out.read_text())
    assert not (tmp_path / "flat.ground.asc").exists()
    assert load_map(out).ground is None


def test_maps_without_ground_load_as_before(tmp_path: Path) -> None:
    g = GridMap(np.eye(4, dtype=bool), 0.5)
    save_ros_yaml(g, tmp_path / "m.yaml")
    assert load_map(tmp_path / "m.yaml").ground is None
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.pgm", "m.yaml"]


def test_cloud_in_feet_keeps_resolution_and_origin_in_feet() -> None:
    cloud = tilted_cloud(crs="EPSG:2227")  # coordinates read as US survey feet
    r = ingest(cloud, CFG)
    g = r.grid.ground
    assert g is not None
    assert g.crs == "EPSG:2227" and g.vertical_unit == "US survey foot"
    assert g.to_metres == pytest.approx(1200 / 3937)
    # same horizontal units as the grid: the lower-left ground cell starts one
    # ground cell (1.0 ft) below and left of the grid's corner
    assert g.origin == pytest.approx((r.grid.origin[0] - 1.0, r.grid.origin[1] - 1.0))
    np.testing.assert_allclose(g.in_metres(), g.elevation * 1200 / 3937)


def test_bad_ground_model_entries_are_one_line_errors(tmp_path: Path) -> None:
    r = ingest(tilted_cloud(), CFG)
    out = tmp_path / "map.yaml"
    save_ingest(r, out)
    doc = yaml.safe_load(out.read_text())
    for entry, match in [
        (["x"], "'file' name"),
        ({"file": "missing.asc"}, "not found"),
        ({"file": "map.ground.asc", "format": "geotiff"}, "esri_ascii"),
    ]:
        bad = dict(doc, ground_model=entry)
        out.write_text(yaml.safe_dump(bad))
        with pytest.raises(MapFormatError, match=match):
            load_map(out)
    (tmp_path / "map.ground.asc").write_text("ncols 2\nnrows 2\n1 2 3\n")
    out.write_text(yaml.safe_dump(doc))
    with pytest.raises(MapFormatError, match="not the one this map was written with"):
        load_map(out)
    # a map written before the digests were recorded: the parser says what is wrong
    del doc["ground_model"]["sha256"]
    out.write_text(yaml.safe_dump(doc))
    with pytest.raises(MapFormatError, match="ESRI ASCII"):
        load_map(out)


def test_esri_ascii_reads_centre_headers_and_no_data(tmp_path: Path) -> None:
    p = tmp_path / "g.asc"
    p.write_text(
        "ncols 3\nnrows 2\nxllcenter 1.0\nyllcenter 2.0\ncellsize 2\nNODATA_value -1\n"
        "1 2 3\n4 -1 6\n"
    )
    g = read_esri_ascii(p)
    assert g.origin == (0.0, 1.0) and g.shape == (2, 3)
    assert np.isnan(g.elevation[1, 1]) and g.elevation[0, 2] == 3.0


# --------------------------------------------------------------- real clouds
def test_topography_raster_agrees_with_the_class_2_returns() -> None:
    """ALS on hilly ground (26 m relief): the raster at the cloud's own ground returns.

    Measured: median 0.035 m, 95th percentile 0.124 m (1 m ground cells); the
    test allows about three times that.
    """
    path = require_data("forest", "lidR_Topography.laz")
    r = ingest(path, IngestConfig(band_m=(2.0, 10.0), cell_m=1.0, voxel_m=1.0))
    g = r.grid.ground
    assert g is not None and g.method == "classified" and g.crs == "EPSG:2949"
    cloud = read_cloud(path)
    assert cloud.classification is not None
    p = cloud.xyz[cloud.classification == 2]
    z = g.elevation_at(p[:, :2])
    assert np.isfinite(z).mean() > 0.99
    err = np.abs(z - p[:, 2])[np.isfinite(z)]
    assert np.median(err) < 0.1
    assert np.percentile(err, 95) < 0.3
    finite = g.elevation[np.isfinite(g.elevation)]
    assert finite.max() - finite.min() > 20  # the relief is there


def test_drone_cloud_gets_its_vertical_datum() -> None:
    path = require_data("forest", "spanner_UAS_Clip.laz")
    r = ingest(path, IngestConfig(band_m=(2.0, 10.0), cell_m=0.5, voxel_m=0.5))
    g = r.grid.ground
    assert g is not None
    assert r.grid.crs is not None and r.grid.crs.startswith("COMPOUNDCRS")
    assert g.crs == "EPSG:6341"  # NAD83(2011) / UTM zone 12N
    assert g.vertical_datum == "EPSG:5703"  # NAVD88 height
    assert g.vertical_unit == "metre" and g.to_metres == 1.0
    finite = g.elevation[np.isfinite(g.elevation)]
    assert 2270 < finite.min() < finite.max() < 2300  # NAVD88 heights of the site


def test_sample_along_with_breaks_sees_every_bend_of_the_bilinear_ground() -> None:
    # a ridge peaked on a column of centres and a ditch on a row: bends between even samples
    rows, cols = 9, 12
    xs = np.arange(cols) + 0.5
    ys = rows - 0.5 - np.arange(rows)
    gx, gy = np.meshgrid(xs, ys)
    e = 10.0 + np.clip(2.0 - np.abs(gx - 5.5), 0, None) - np.clip(1.0 - np.abs(gy - 3.5), 0, None)
    g = GroundRaster(e, 1.0, (0.0, 0.0))
    leg = np.array([[0.7, 0.9], [11.2, 8.1]])
    d, xy, z = g.sample_along(leg, spacing=0.45, breaks=True)
    assert np.all(np.diff(d) > 0) and np.diff(d).max() <= 0.45 + 1e-12
    fx, fy = xy[:, 0] - 0.5, xy[:, 1] - 0.5
    # every crossing of a centre line is a sample ...
    for f, span in ((fx, (0.2, 10.7)), (fy, (0.4, 7.6))):
        for k in range(int(np.ceil(span[0])), int(np.floor(span[1])) + 1):
            assert np.isclose(f, k, atol=1e-9).any()
    # ... so the ridge's peak and the ditch's floor along the leg are seen (dense brute
    # force: never beyond them, and within its own step)
    t = np.linspace(0, 1, 200001)
    dense = g.elevation_at(leg[0] + t[:, None] * (leg[1] - leg[0]))
    assert dense.max() - 1e-4 <= z.max() and z.max() >= dense.max() - 1e-12
    assert z.min() <= dense.min() + 1e-12 and z.min() >= dense.min() - 1e-4
    _, _, plain = g.sample_along(leg, spacing=0.45)
    assert plain.max() < dense.max() - 1e-3  # even samples alone miss it
