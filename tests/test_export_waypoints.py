"""Thinning a smooth path to straight legs that stay clear, stay close and stay short."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from forestnav import GridMap
from forestnav.collision import GridChecker
from forestnav.errors import InvalidParameterError
from forestnav.export.waypoints import (
    Waypoints,
    densify,
    leg_clearances,
    max_deviation,
    thin_waypoints,
)
from forestnav.maps import forest_map, random_map
from forestnav.metrics import min_clearance
from forestnav.planning import PlanningProblem, plan_astar

from conftest import dense_path_free


# ------------------------------------------------------------------ helpers
def _arclength(p: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(p, axis=0).T))])


def _sample(p: NDArray[np.float64], step: float) -> NDArray[np.float64]:
    """Points along polyline ``p`` at most ``step`` apart (vertices included)."""
    out = [p[:1]]
    for a, b in zip(p[:-1], p[1:], strict=True):
        k = max(math.ceil(float(np.hypot(*(b - a))) / step), 1)
        out.append(a + (np.arange(1, k + 1)[:, None] / k) * (b - a))
    return np.concatenate(out)


def _leg_deviations(curve: NDArray[np.float64], wps: NDArray[np.float64]) -> list[float]:
    """Independent check: Hausdorff distance (cells) of each leg to its stretch of the curve.

    Each waypoint is located on the curve by arc length (first match at or after
    the previous one); both the stretch and the leg are sampled every 0.01 cell.
    """
    s = _arclength(curve)
    pos: list[float] = []
    last = 0.0
    for w in wps:
        best = None
        for k in range(len(curve) - 1):
            a, b = curve[k], curve[k + 1]
            d = b - a
            t = float(np.clip(np.dot(w - a, d) / max(float(d @ d), 1e-300), 0, 1))
            if np.hypot(*(a + t * d - w)) < 1e-7 and s[k] + t * (s[k + 1] - s[k]) >= last - 1e-9:
                best = s[k] + t * (s[k + 1] - s[k])
                break
        assert best is not None, "waypoint is not on the curve"
        pos.append(best)
        last = best
    out = []
    for (s0, s1), (w0, w1) in zip(
        zip(pos[:-1], pos[1:], strict=True), zip(wps[:-1], wps[1:], strict=True), strict=True
    ):
        inside = (s > s0) & (s < s1)
        stretch = np.vstack([w0, curve[inside], w1])
        a = _sample(stretch, 0.01)
        b = _sample(np.vstack([w0, w1]), 0.01)
        d_ab = cKDTree(b).query(a)[0].max()
        d_ba = cKDTree(a).query(b)[0].max()
        out.append(float(max(d_ab, d_ba)))
    return out


def _check(grid: GridMap, curve: NDArray[np.float64], wp: Waypoints, clearance_m: float) -> None:
    cells = wp.cells
    np.testing.assert_array_equal(cells[0], curve[0])
    np.testing.assert_array_equal(cells[-1], curve[-1])
    if len(cells) > 1:
        assert GridChecker(grid, clearance_m).segments_are_free(cells[:-1], cells[1:]).all()
        legs = np.hypot(*np.diff(cells, axis=0).T) * grid.resolution
        assert legs.max() <= wp.spacing_m + 1e-9
        dev = max(_leg_deviations(curve, cells)) * grid.resolution
        # the independent check samples at 0.01 cell
        assert dev <= wp.tolerance_m + 0.01 * grid.resolution
        assert wp.max_deviation_m <= wp.tolerance_m + 1e-9
    assert dense_path_free(grid, cells, clearance_m)
    assert wp.forced_legs == 0 and wp.legs_free and wp.legs_within_margin
    assert wp.worst_leg_clearance_m == pytest.approx(float(np.min(wp.leg_clearance_m)))


# -------------------------------------------------------------------- tests
def test_straight_line_spacing_bound() -> None:
    grid = GridMap(np.zeros((20, 20), bool), resolution=0.5)
    curve = np.column_stack([np.linspace(1, 18, 171), np.full(171, 10.0)])
    free_run = thin_waypoints(grid, curve)
    assert free_run.count == 2
    spaced = thin_waypoints(grid, curve, waypoint_spacing_m=2.0)
    # legs of 4 cells from x = 1: 1, 5, 9, 13, 17, then the end at 18
    assert spaced.cells[:, 0].tolist() == [1.0, 5.0, 9.0, 13.0, 17.0, 18.0]
    _check(grid, curve, spaced, 0.0)


def test_spacing_splits_a_long_sparse_segment() -> None:
    grid = GridMap(np.zeros((10, 30), bool), resolution=1.0)
    curve = np.array([[0.0, 5.0], [29.0, 5.0]])
    wp = thin_waypoints(grid, curve, waypoint_spacing_m=5.0)
    assert wp.count == 7
    _check(grid, curve, wp, 0.0)


def _disc_map() -> GridMap:
    yy, xx = np.mgrid[0:40, 0:40]
    return GridMap((xx - 20) ** 2 + (yy - 20) ** 2 <= 9, resolution=0.25)


def _arc(n: int = 400, radius: float = 8.0) -> NDArray[np.float64]:
    t = np.linspace(math.pi, 0.0, n)
    return np.column_stack([20 + radius * np.cos(t), 20 - radius * np.sin(t)])


@pytest.mark.parametrize("tol", [None, 0.02, 0.2, 10.0])
def test_curve_bending_around_an_obstacle(tol: float | None) -> None:
    grid = _disc_map()
    curve = _arc()
    clearance = 0.5  # 2 cells: the inflated disc has radius 5 cells < 8
    assert GridChecker(grid, clearance).path_is_free(curve)
    wp = thin_waypoints(GridChecker(grid, clearance), curve, max_deviation_m=tol)
    _check(grid, curve, wp, clearance)
    assert 2 < wp.count < len(curve)
    # the chord of the half circle would cross the trunk: thinning must not take it
    assert not GridChecker(grid, clearance).path_is_free(curve[[0, -1]])
    if tol is not None and tol >= 10:
        # only the collision check bends the legs: a few long legs, each touching the margin
        assert wp.count <= 6


def test_tighter_tolerance_needs_more_waypoints() -> None:
    grid = _disc_map()
    curve = _arc()
    counts = [
        thin_waypoints(GridChecker(grid, 0.5), curve, max_deviation_m=t).count
        for t in (0.2, 0.05, 0.01)
    ]
    assert counts[0] < counts[1] < counts[2]


def test_default_tolerance_is_a_quarter_cell() -> None:
    grid = _disc_map()
    wp = thin_waypoints(GridChecker(grid, 0.5), _arc())
    assert wp.tolerance_m == pytest.approx(0.25 * grid.resolution)


def test_forest_corridor_zigzag() -> None:
    grid = forest_map(30.0, 20.0, resolution=0.2, seed=4, jitter_m=0.3)
    # rows of trunks run along x at y = 10 + 4k m; corridors are midway between them
    y_mid = 12.0
    xs = np.linspace(1.0, 29.0, 1401)
    ys = y_mid + 0.6 * np.sin(xs * 1.3)  # a smooth zig-zag inside the corridor
    world = np.column_stack([xs, ys])
    curve = grid.world_to_cell(world)
    clearance = 0.4
    assert GridChecker(grid, clearance).path_is_free(curve), (
        "fixture: the corridor curve must be free"
    )
    wp = thin_waypoints(GridChecker(grid, clearance), curve, waypoint_spacing_m=3.0)
    _check(grid, curve, wp, clearance)
    assert wp.count < len(curve) / 10
    assert wp.worst_leg_clearance_m >= clearance - 0.2 * math.sqrt(0.5)


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    tol=st.floats(0.05, 3.0),
    spacing=st.one_of(st.none(), st.floats(1.0, 10.0)),
)
def test_property_thinned_grid_paths(seed: int, tol: float, spacing: float | None) -> None:
    rm = random_map(24, ratio=0.25, seed=seed)
    result = plan_astar(PlanningProblem(rm.grid, rm.start, rm.goal))
    assert result.ok
    curve = densify(result.path, 0.25)
    wp = thin_waypoints(rm.grid, curve, max_deviation_m=tol, waypoint_spacing_m=spacing)
    _check(rm.grid, curve, wp, 0.0)
    assert wp.count <= len(curve)
    assert max_deviation(curve, wp.cells) * rm.grid.resolution == pytest.approx(
        wp.max_deviation_m, abs=1e-12
    )


def test_fallback_keeps_samples_where_the_margin_is_violated() -> None:
    occ = np.zeros((20, 30), bool)
    occ[8, 15] = True
    grid = GridMap(occ, resolution=0.1)
    # passes 2 cells (0.2 m) below the obstacle: free, but not with a 0.3 m margin
    curve = np.column_stack([np.linspace(2, 28, 27), np.full(27, 10.0)])
    assert GridChecker(grid, 0.0).path_is_free(curve)
    assert not GridChecker(grid, 0.3).path_is_free(curve)
    wp = thin_waypoints(GridChecker(grid, 0.3), curve)
    assert wp.forced_legs > 0
    assert not wp.legs_within_margin
    assert wp.legs_free
    near = (curve[:, 0] >= 13) & (curve[:, 0] <= 17)
    kept = {tuple(c) for c in wp.cells.tolist()}
    assert all(tuple(c) in kept for c in curve[near].tolist())


def test_leg_clearances_match_the_metric() -> None:
    occ = np.zeros((12, 12), bool)
    occ[5, 6] = True
    grid = GridMap(occ, resolution=0.5)
    legs = np.array([[1.0, 1.0], [10.0, 1.0], [10.0, 10.0]])
    c = leg_clearances(grid, legs)
    assert c.tolist() == [min_clearance(grid, legs[:2]), min_clearance(grid, legs[1:])]
    # touching the obstacle cell: clearance 0
    assert leg_clearances(grid, [[1.0, 5.0], [11.0, 5.0]]).tolist() == [0.0]
    # one point: one zero-length leg
    assert leg_clearances(grid, [[2.0, 2.0]]).shape == (1,)


def test_single_point_and_repeats() -> None:
    grid = GridMap(np.zeros((5, 5), bool))
    one = thin_waypoints(grid, [[2.0, 2.0]])
    assert one.count == 1 and one.legs_free
    rep = thin_waypoints(grid, [[1.0, 1.0], [1.0, 1.0], [3.0, 1.0], [3.0, 1.0]])
    assert rep.cells.tolist() == [[1.0, 1.0], [3.0, 1.0]]


@pytest.mark.parametrize(
    ("curve", "kwargs"),
    [
        ([[0.0, 0.0], [np.nan, 1.0]], {}),
        (np.zeros((3, 3)), {}),
        (np.zeros((0, 2)), {}),
        ([[0.0, 0.0], [1.0, 1.0]], {"max_deviation_m": -1.0}),
        ([[0.0, 0.0], [1.0, 1.0]], {"max_deviation_m": float("nan")}),
        ([[0.0, 0.0], [1.0, 1.0]], {"waypoint_spacing_m": 0.0}),
    ],
)
def test_bad_input(curve: object, kwargs: dict[str, float]) -> None:
    grid = GridMap(np.zeros((5, 5), bool))
    with pytest.raises(InvalidParameterError) as info:
        thin_waypoints(grid, curve, **kwargs)  # type: ignore[arg-type]
    assert "\n" not in str(info.value)
