"""Heights above ground: classified, estimated (slopes, ground-removed scans), or none."""

from __future__ import annotations

import numpy as np
import pytest

from forestnav.errors import InvalidParameterError, PointCloudError
from forestnav.pointcloud import PointCloud, estimate_ground, ground_model, height_above_ground
from forestnav.pointcloud.ground import _interpolate, smooth_plane_preserving

EST = {
    "cell_m": 1.0,
    "percentile": 5.0,
    "rank": 3,
    "window_m": 8.0,
    "tolerance_m": 0.5,
    "wide_tolerance_m": 3.0,
}


def sloped_scene(
    *, slope: tuple[float, float] = (0.3, -0.1), ground_fraction: float = 0.4, seed: int = 0
) -> tuple[PointCloud, np.ndarray, np.ndarray]:
    """Ground on a plane plus vegetation up to 15 m; returns cloud, ground truth z, is-ground."""
    rng = np.random.default_rng(seed)
    n = 30_000
    xy = rng.uniform(0, 40, (n, 2))
    ground_z = 100.0 + slope[0] * xy[:, 0] + slope[1] * xy[:, 1]
    is_ground = rng.random(n) < ground_fraction
    z = ground_z + np.where(is_ground, rng.normal(0, 0.02, n), rng.uniform(0.5, 15.0, n))
    cls = np.where(is_ground, 2, 1).astype(np.uint8)
    return PointCloud(np.column_stack([xy, z]), cls), ground_z, is_ground


def test_classified_ground_gives_heights_on_a_slope() -> None:
    cloud, gz, _ = sloped_scene()
    h, g = height_above_ground(cloud, method="auto", **EST)
    assert g is not None and g.method == "classified"
    assert np.abs(h - (cloud.xyz[:, 2] - gz)).max() < 0.15


def test_estimated_ground_matches_the_slope_without_classes() -> None:
    cloud, gz, _ = sloped_scene(ground_fraction=0.2)
    unclassified = PointCloud(cloud.xyz)
    h, g = height_above_ground(unclassified, method="auto", **EST)
    assert g is not None and g.method == "estimated"
    err = h - (cloud.xyz[:, 2] - gz)
    assert np.median(np.abs(err)) < 0.05
    assert np.percentile(np.abs(err), 99) < 0.25


def test_estimated_ground_from_trunk_bases_when_ground_was_removed() -> None:
    """A TLS plot with its ground cut away: only trunks (down to the ground) and crowns."""
    rng = np.random.default_rng(4)
    pts = []
    centres = rng.uniform(1, 19, (25, 2))
    for cx, cy in centres:
        ground = 0.05 * cx
        a = rng.uniform(0, 2 * np.pi, 3000)
        z = ground + rng.uniform(0.0, 8.0, 3000)
        pts.append(np.column_stack([cx + 0.15 * np.cos(a), cy + 0.15 * np.sin(a), z]))
    crowns = np.column_stack([rng.uniform(0, 20, (40_000, 2)), rng.uniform(8, 16, 40_000)])
    cloud = PointCloud(np.vstack([*pts, crowns]))
    g = estimate_ground(cloud, **EST)
    truth = 0.05 * centres[:, 0]
    got = g.elevation_at(centres)
    assert np.abs(got - truth).max() < 0.2
    assert float(g.elevation.max()) < 2.0  # crowns never taken for ground


def test_none_keeps_z_and_classified_needs_classes() -> None:
    cloud, _, _ = sloped_scene()
    h, g = height_above_ground(cloud, method="none", **EST)
    assert g is None
    np.testing.assert_array_equal(h, cloud.xyz[:, 2])
    with pytest.raises(PointCloudError, match="classification"):
        ground_model(PointCloud(cloud.xyz), method="classified", **EST)
    with pytest.raises(InvalidParameterError, match="ground method"):
        ground_model(cloud, method="bogus", **EST)  # type: ignore[arg-type]


def test_noise_class_below_ground_is_ignored() -> None:
    cloud, gz, _ = sloped_scene(ground_fraction=0.3)
    rng = np.random.default_rng(1)
    deep = np.column_stack([rng.uniform(0, 40, (200, 2)), np.full(200, 50.0)])
    xyz = np.vstack([cloud.xyz, deep])
    cls = np.r_[np.ones(len(cloud), np.uint8), np.full(200, 7, np.uint8)]
    g = estimate_ground(PointCloud(xyz, cls), **EST)
    pts = cloud.xyz[:500, :2]
    assert np.abs(g.elevation_at(pts) - gz[:500]).max() < 0.3


def test_estimate_parameter_checks() -> None:
    cloud = PointCloud(np.zeros((5, 3)))
    bad = [
        {"cell_m": 0.0},
        {"percentile": 101.0},
        {"rank": 0},
        {"window_m": 0.5},
        {"tolerance_m": -1.0},
        {"wide_tolerance_m": float("nan")},
    ]
    for change in bad:
        with pytest.raises(InvalidParameterError):
            estimate_ground(cloud, **{**EST, **change})


def test_tin_raster_matches_matplotlib_linear_interpolation() -> None:
    """Oracle: matplotlib's independent linear interpolator on the same triangulation."""
    from matplotlib.tri import LinearTriInterpolator, Triangulation
    from scipy.spatial import Delaunay

    rng = np.random.default_rng(3)
    origin = (481000.0, 3812000.0)
    local = rng.uniform(0, 50, (400, 2))
    seeds = np.column_stack([local + origin, rng.normal(0, 3, 400)])
    out = _interpolate(seeds, origin, (60, 55), 1.0)
    tri = Triangulation(local[:, 0], local[:, 1], Delaunay(local).simplices)
    gx, gy = np.meshgrid(np.arange(55.0), np.arange(60.0))
    ref = np.ma.filled(LinearTriInterpolator(tri, seeds[:, 2])(gx, gy), np.nan)
    inside = np.isfinite(ref)
    assert inside.sum() > 2000
    np.testing.assert_allclose(out[inside], ref[inside], atol=1e-9)
    assert np.isfinite(out).all()  # outside the hull: extrapolated


def test_extrapolation_continues_a_slope_past_the_seeds() -> None:
    rng = np.random.default_rng(5)
    xy = rng.uniform(10, 30, (300, 2))
    seeds = np.column_stack([xy, 5.0 + 0.4 * xy[:, 0] - 0.2 * xy[:, 1]])
    out = _interpolate(seeds, (0.0, 0.0), (40, 40), 1.0)
    jj, ii = np.mgrid[0:40, 0:40]
    np.testing.assert_allclose(out, 5.0 + 0.4 * ii - 0.2 * jj, atol=1e-6)


def test_smoothing_preserves_planes_at_the_edges() -> None:
    jj, ii = np.mgrid[0:7, 0:9]
    plane = 2.0 + 0.4 * ii - 0.25 * jj
    np.testing.assert_allclose(smooth_plane_preserving(plane), plane, atol=1e-12)
