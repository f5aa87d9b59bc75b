"""The ingest pipeline on synthetic forests with known truth.

Trunks are vertical cylinders (points on their surface, like a scanner sees them)
at known positions, standing on flat or sloped ground, with crowns above the band,
millimetre noise and isolated outliers in the band. Checks: every trunk is an
obstacle at the right cells; no obstacle lies farther from a trunk than the cell
geometry (plus the inflation) allows; outliers leave no obstacle.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy import ndimage

from forestnav.errors import InvalidParameterError, PointCloudError
from forestnav.maps import load_map
from forestnav.pointcloud import IngestConfig, PointCloud, format_report, ingest, save_ingest
from forestnav.pointcloud.preview import preview_png, save_preview
from forestnav.pointcloud.voxelmap import ingest_voxels

#: (x, y, radius) of the synthetic trunks, metres.
TRUNKS = np.array(
    [
        [2.0, 2.0, 0.15],
        [5.5, 3.0, 0.10],
        [9.0, 6.0, 0.20],
        [3.0, 6.5, 0.12],
        [8.0, 1.5, 0.18],
        [10.5, 3.5, 0.14],
    ]
)
EXTENT = (0.0, 0.0, 12.0, 8.0)


def ground_z(x: np.ndarray, y: np.ndarray, slope: tuple[float, float]) -> np.ndarray:
    return 50.0 + slope[0] * x + slope[1] * y


def synthetic_forest(
    *,
    slope: tuple[float, float] = (0.0, 0.0),
    classified: bool = True,
    outliers: int = 60,
    noise: float = 0.003,
    seed: int = 0,
    crs: str | None = None,
    trunks: np.ndarray = TRUNKS,
) -> tuple[PointCloud, np.ndarray]:
    """A plot of ``EXTENT`` with ``trunks``; returns the cloud and the outlier points."""
    rng = np.random.default_rng(seed)
    parts, classes = [], []
    # ground: jittered 0.2 m lattice (25 points / m2)
    gx, gy = np.meshgrid(np.arange(0.1, 12.0, 0.2), np.arange(0.1, 8.0, 0.2))
    gx = gx.ravel() + rng.uniform(-0.09, 0.09, gx.size)
    gy = gy.ravel() + rng.uniform(-0.09, 0.09, gy.size)
    parts.append(np.column_stack([gx, gy, ground_z(gx, gy, slope) + rng.normal(0, 0.01, gx.size)]))
    classes.append(np.full(gx.size, 2))
    # trunks: rings every 3 cm of height, a point every 4 degrees, up to 5 m
    ang = np.deg2rad(np.arange(0, 360, 4.0))
    hs = np.arange(0.0, 5.0, 0.03)
    for x, y, r in trunks:
        a, h = np.meshgrid(ang, hs)
        px = x + r * np.cos(a.ravel()) + rng.normal(0, noise, a.size)
        py = y + r * np.sin(a.ravel()) + rng.normal(0, noise, a.size)
        parts.append(np.column_stack([px, py, ground_z(x, y, slope) + h.ravel()]))
        classes.append(np.full(a.size, 1))
        # crown: a blob between 5 and 8 m
        c = np.clip(rng.normal(0, 1.0, (1500, 2)) + np.array([x, y]), EXTENT[:2], EXTENT[2:])
        parts.append(np.column_stack([c, ground_z(x, y, slope) + rng.uniform(5, 8, 1500)]))
        classes.append(np.full(1500, 5))
    # outliers: isolated returns inside the band, away from the trunks
    out = []
    while len(out) < outliers:
        q = rng.uniform([0.5, 0.5], [11.5, 7.5])
        if np.min(np.hypot(trunks[:, 0] - q[0], trunks[:, 1] - q[1]) - trunks[:, 2]) > 0.6:
            out.append([q[0], q[1], float(ground_z(q[0], q[1], slope)) + rng.uniform(1.05, 1.55)])
    outl = np.asarray(out, dtype=np.float64).reshape(-1, 3)
    parts.append(outl)
    classes.append(np.full(len(outl), 1))
    xyz = np.vstack(parts)
    cls = np.concatenate(classes).astype(np.uint8) if classified else None
    return PointCloud(xyz, cls, crs=crs, source="synthetic"), outl


def trunk_distance(grid_xy: np.ndarray, trunks: np.ndarray = TRUNKS) -> np.ndarray:
    """Distance in metres from each point to the nearest trunk surface (0 inside)."""
    d = np.hypot(grid_xy[:, None, 0] - trunks[None, :, 0], grid_xy[:, None, 1] - trunks[None, :, 1])
    return np.maximum(d - trunks[None, :, 2], 0.0).min(axis=1)


def check_truth(result, *, inflation: float = 0.0, trunks: np.ndarray = TRUNKS) -> None:
    grid = result.grid
    res = grid.resolution
    vox = result.config.voxel_m
    # every trunk: its surface and its centre are blocked
    for x, y, r in trunks:
        ang = np.linspace(0, 2 * np.pi, 72, endpoint=False)
        ring = np.column_stack([x + r * np.cos(ang), y + r * np.sin(ang)])
        cells = grid.world_to_index(ring)
        assert result.obstacles[cells[:, 1], cells[:, 0]].all(), f"trunk at ({x}, {y}) missing"
        cx, cy = grid.world_to_index([[x, y]])[0]
        assert result.obstacles[cy, cx], f"inside of trunk ({x}, {y}) not filled"
    # no obstacle farther from a trunk than the cell and voxel geometry allow
    ys, xs = np.nonzero(grid.occupancy & ~result.unknown)
    centres = grid.cell_to_world(np.column_stack([xs, ys]))
    slack = res * np.sqrt(0.5) + vox * np.sqrt(2.0) + 0.02
    assert trunk_distance(centres, trunks).max() <= inflation + slack + (res if inflation else 0)
    # one obstacle component per trunk
    _, n = ndimage.label(result.obstacles, structure=np.ones((3, 3), bool))
    assert n == len(trunks)


CFG = IngestConfig(
    band_m=(1.0, 1.6),
    voxel_m=0.05,
    cell_m=0.1,
    outlier_radius_m=0.1,
    outlier_min_neighbors=4,
)


def test_flat_ground_trunks_at_the_right_cells() -> None:
    cloud, _ = synthetic_forest()
    r = ingest(cloud, CFG)
    check_truth(r)
    assert r.ground is not None and r.ground.method == "classified"
    assert r.grid.resolution == pytest.approx(0.1)
    names = [s.name for s in r.report]
    assert names == ["input", "ground", "band", "radius outliers", "voxelise", "project",
                     "rasterise", "fill holes", "inflate", "ground raster"]  # fmt: skip
    outl = next(s for s in r.report if s.name == "radius outliers")
    assert outl.points_in is not None and outl.points_out is not None
    assert outl.points_in - outl.points_out >= 60  # every outlier removed
    assert "radius outliers" in format_report(r.report)


def test_outliers_make_obstacles_without_the_filter() -> None:
    cloud, outl = synthetic_forest()
    r = ingest(cloud, IngestConfig(band_m=(1.0, 1.6), voxel_m=0.05, cell_m=0.1))
    cells = r.grid.world_to_index(outl[:, :2])
    assert r.obstacles[cells[:, 1], cells[:, 0]].all()  # so the filter above did remove them


@pytest.mark.parametrize("classified", [True, False])
def test_sloped_ground_uses_heights_above_ground(classified: bool) -> None:
    slope = (0.25, -0.15)
    cloud, _ = synthetic_forest(slope=slope, classified=classified)
    r = ingest(cloud, CFG)
    assert r.ground is not None
    assert r.ground.method == ("classified" if classified else "estimated")
    check_truth(r)
    hag = r.band_xyz[:, 2]
    assert hag.min() >= 1.0 and hag.max() <= 1.6
    raw_span = np.ptp(cloud.xyz[:, 2])
    assert raw_span > 3.0  # the trunks' band spans metres of elevation ...
    # ... while a band on raw z cuts the sloped ground itself into obstacles
    r_raw = ingest(
        cloud, IngestConfig(band_m=(51.0, 51.6), ground="none", voxel_m=0.05, cell_m=0.1)
    )
    ys, xs = np.nonzero(r_raw.obstacles)
    assert trunk_distance(r_raw.grid.cell_to_world(np.column_stack([xs, ys]))).max() > 1.0


def test_grid_shape_fits_the_cloud_and_marks_the_rest_unknown() -> None:
    cloud, _ = synthetic_forest()
    cfg = IngestConfig(band_m=(1.0, 1.6), voxel_m=0.05, grid_shape=(120, 40),
                       outlier_radius_m=0.1, outlier_min_neighbors=4)  # fmt: skip
    r = ingest(cloud, cfg)
    g = r.grid
    assert g.shape == (40, 120)
    # fitted to all the cloud's returns (the ground reaches the plot's edges), not the band's
    ex, ey = np.ptp(cloud.xyz[:, 0]), np.ptp(cloud.xyz[:, 1])
    assert g.resolution == pytest.approx(max(ex / 120, ey / 40))
    assert g.resolution == pytest.approx(ey / 40)  # y is the binding axis here
    # columns beyond the plot (x < -1 m or x > 13 m) are unknown and blocked
    xc = g.cell_to_world(np.column_stack([np.arange(120), np.zeros(120)]))[:, 0]
    beyond = (xc < EXTENT[0] - 1.0) | (xc > EXTENT[2] + 1.0)
    assert beyond.any()
    assert r.unknown[:, beyond].all() and g.occupancy[:, beyond].all()
    inside = (xc > EXTENT[0] + 1.0) & (xc < EXTENT[2] - 1.0)
    assert not r.unknown[:, inside].any()
    check_truth(r)


def test_the_map_covers_the_whole_scan_not_only_the_band() -> None:
    """Trunks only in the north of a plot whose ground returns reach its southern edge."""
    north = TRUNKS[TRUNKS[:, 1] > 5.0]
    cloud, _ = synthetic_forest(trunks=north, outliers=0)
    r = ingest(cloud, CFG)
    assert r.band_xyz[:, 1].min() > 5.0  # the band's returns: the trunks only
    g = r.grid
    lo, hi = cloud.xyz[:, :2].min(axis=0), cloud.xyz[:, :2].max(axis=0)
    top = np.asarray(g.origin) + g.resolution * np.array([g.width, g.height])
    assert (np.asarray(g.origin) <= lo).all() and (top >= hi).all()
    assert (np.asarray(g.origin) > lo - CFG.voxel_m).all() and (top < hi + g.resolution).all()
    # the southern 5 m (ground returns, no band return) is scanned: free, not unknown
    ys = g.cell_to_world(np.column_stack([np.zeros(g.height, int), np.arange(g.height)]))[:, 1]
    south = (ys > 0.5) & (ys < 4.5)
    assert south.sum() >= 35
    assert not r.unknown[south, 5:-5].any() and not g.occupancy[south, 5:-5].any()
    check_truth(r, trunks=north)
    # the voxel map of the same cloud shares the frame
    vm = ingest_voxels(cloud, CFG).vmap
    assert (vm.nx, vm.ny) == (g.width, g.height) and vm.origin[:2] == pytest.approx(g.origin)
    assert not vm.meta["unknown"][:, south, 5:-5].any()


def test_inflation_grows_obstacles_by_the_radius_only() -> None:
    cloud, _ = synthetic_forest()
    r = ingest(cloud, IngestConfig(**{**CFG.__dict__, "inflate_m": 0.4}))
    check_truth(r, inflation=0.4)
    free = ~r.grid.occupancy
    d = ndimage.distance_transform_edt(~r.obstacles) * r.grid.resolution
    assert free.any() and (d[free] > 0.4 - 1e-9).all()
    # the raw obstacles are kept apart from the inflated map
    assert r.obstacles.sum() < (r.grid.occupancy & ~r.unknown).sum()


def test_statistical_filter_and_voxel_minimum_are_reported() -> None:
    cloud, _ = synthetic_forest(outliers=20)
    cfg = IngestConfig(band_m=(1.0, 1.6), voxel_m=0.05, cell_m=0.1, statistical_k=8,
                       statistical_std_ratio=1.0, voxel_min_points=2)  # fmt: skip
    r = ingest(cloud, cfg)
    sor = next(s for s in r.report if s.name == "statistical outliers")
    assert sor.points_out is not None and sor.points_in is not None
    assert sor.points_out < sor.points_in
    vox = next(s for s in r.report if s.name == "voxelise")
    assert vox.points_out is not None and vox.points_in is not None
    assert vox.points_out <= vox.points_in
    check_truth(r)


def test_bounds_crop_the_cloud_and_set_the_extent() -> None:
    cloud, _ = synthetic_forest()
    cfg = IngestConfig(**{**CFG.__dict__, "bounds": (0.0, 0.0, 6.0, 8.0)})
    r = ingest(cloud, cfg)
    assert r.grid.origin == pytest.approx((0.0, 0.0))
    assert r.grid.width == 60 and r.grid.height == 80
    check_truth(r, trunks=TRUNKS[TRUNKS[:, 0] < 6.0])


def test_errors_are_point_cloud_errors() -> None:
    cloud, _ = synthetic_forest()
    with pytest.raises(PointCloudError, match="no points between 30 and 40 m"):
        ingest(cloud, IngestConfig(band_m=(30.0, 40.0)))
    with pytest.raises(PointCloudError, match="has no points"):
        ingest(PointCloud(np.zeros((0, 3))), CFG)
    with pytest.raises(PointCloudError, match="NaN"):
        PointCloud(np.array([[0.0, 0.0, np.nan]]))
    with pytest.raises(PointCloudError, match="removed all"):
        ingest(cloud, IngestConfig(band_m=(1.0, 1.6), outlier_radius_m=0.001,
                                   outlier_min_neighbors=50))  # fmt: skip
    with pytest.raises(PointCloudError, match="no points inside the bounds"):
        ingest(cloud, IngestConfig(band_m=(1.0, 1.6), bounds=(100.0, 100.0, 101.0, 101.0)))
    with pytest.raises(PointCloudError, match="voxel"):
        ingest(cloud, IngestConfig(band_m=(1.0, 1.6), voxel_min_points=10**6))


@pytest.mark.parametrize(
    "bad",
    [
        {"band_m": (2.0, 1.0)},
        {"band_m": (1.0, float("inf"))},
        {"ground": "lidar"},
        {"voxel_m": 0.0},
        {"cell_m": 0.1, "grid_shape": (10, 10)},
        {"grid_shape": (0, 10)},
        {"outlier_radius_m": -0.1},
        {"outlier_min_neighbors": 0},
        {"closing_cells": -1},
        {"inflate_m": float("nan")},
        {"bounds": (1.0, 1.0, 0.0, 2.0)},
    ],
)
def test_config_validation(bad: dict) -> None:  # type: ignore[type-arg]
    with pytest.raises(InvalidParameterError):
        IngestConfig(**bad)


def test_saved_map_loads_back_in_the_cloud_frame(tmp_path: Path) -> None:
    offset = np.array([481000.0, 3812000.0, 0.0])
    cloud, _ = synthetic_forest()
    utm = PointCloud(cloud.xyz + offset, cloud.classification, crs="EPSG:32610", source="utm")
    r = ingest(utm, CFG)
    pgm = save_ingest(r, tmp_path / "forest.yaml")
    assert pgm.exists()
    m = load_map(tmp_path / "forest.yaml")
    assert m.crs == "EPSG:32610"
    assert m.resolution == pytest.approx(r.grid.resolution)
    assert m.origin == pytest.approx(r.grid.origin)
    np.testing.assert_array_equal(m.occupancy, r.grid.occupancy)
    np.testing.assert_array_equal(m.meta["unknown"], r.unknown)
    for x, y, _ in TRUNKS:
        cx, cy = m.world_to_index([[x + offset[0], y + offset[1]]])[0]
        assert m.occupancy[cy, cx]


def test_preview_is_a_png(tmp_path: Path) -> None:
    cloud, _ = synthetic_forest()
    r = ingest(cloud, IngestConfig(**{**CFG.__dict__, "inflate_m": 0.2}))
    data = preview_png(r, dpi=60)
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    save_preview(r, tmp_path / "p.png", dpi=60)
    assert (tmp_path / "p.png").read_bytes()[:4] == b"\x89PNG"
