"""Turning-point removal and B-spline smoothing keep paths valid."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from forestnav import GridMap, plan
from forestnav.collision import path_is_free, segments_are_free
from forestnav.maps import random_map
from forestnav.metrics import path_length, resample, turning_points
from forestnav.postprocess import corner_points, prune_turning_points, smooth_bspline

from conftest import FIXTURES, grid_from

METHODS = ["classic", "paper", "optimal"]


@settings(max_examples=25, deadline=None)
@given(
    n=st.sampled_from([20, 30, 40]),
    seed=st.integers(0, 10**5),
    clearance=st.sampled_from([0.0, 0.5]),
    planner=st.sampled_from(["astar", "improved_astar"]),
)
def test_pruning_valid_and_never_longer(n, seed, clearance, planner):
    rm = random_map(n, ratio=0.3, seed=seed)
    r = plan(rm.grid, rm.start, rm.goal, planner, clearance_m=clearance)
    if not r.ok:
        return
    lengths = {}
    for m in METHODS:
        q = prune_turning_points(r.path, rm.grid, m, clearance_m=clearance)
        assert q[0].tolist() == r.path[0].tolist() and q[-1].tolist() == r.path[-1].tolist()
        assert path_is_free(rm.grid, q, clearance_m=clearance)
        assert path_length(q) <= path_length(r.path) + 1e-9
        # a sub-sequence of the input nodes
        idx = [int(np.nonzero((r.path == p).all(axis=1))[0][0]) for p in q]
        assert idx == sorted(idx)
        lengths[m] = path_length(q)
    assert lengths["optimal"] <= lengths["paper"] + 1e-9


def test_paper_beats_classic_local_optimum():
    # Fig. 2a: a zig-zag where classic pruning keeps P2 but P1 -> P4 is free
    grid = GridMap(np.zeros((8, 12), bool))
    path = np.array([[0, 0], [3, 3], [6, 0], [9, 3], [11, 3]], float)
    path = np.concatenate(
        [np.linspace(path[i], path[i + 1], 4)[:-1] for i in range(4)] + [path[-1:]]
    )
    assert prune_turning_points(path, grid, "paper").tolist() == [[0, 0], [11, 3]]


def test_pruning_fixtures():
    grid = grid_from(FIXTURES["wall_gap"])
    r = plan(grid, (0, 2), (6, 2), "astar")
    q = prune_turning_points(r.path, grid, "paper")
    assert q.shape[0] == 3 and path_is_free(grid, q)
    assert corner_points(r.path).tolist()[0] == 0


@settings(max_examples=25, deadline=None)
@given(
    n=st.sampled_from([20, 30, 40, 50]),
    seed=st.integers(0, 10**5),
    clearance=st.sampled_from([0.0, 0.5]),
    adaptive=st.booleans(),
)
def test_smoothed_curve_is_free_when_resampled(n, seed, clearance, adaptive):
    rm = random_map(n, ratio=0.4, seed=seed)
    r = plan(rm.grid, rm.start, rm.goal, "improved_astar", clearance_m=clearance)
    if not r.ok:
        return
    q = prune_turning_points(r.path, rm.grid, "paper", clearance_m=clearance)
    s = smooth_bspline(q, rm.grid, clearance_m=clearance, adaptive=adaptive)
    c = s.curve
    assert c[0].tolist() == q[0].tolist() and c[-1].tolist() == q[-1].tolist()
    dense = resample(c, 0.02)
    g = rm.grid.inflate(clearance) if clearance else rm.grid
    assert segments_are_free(g, dense[:-1], dense[1:]).all()
    assert np.hypot(*np.diff(c, axis=0).T).max() <= 0.1 + 1e-9 or s.fallback
    if not adaptive:
        # the curve stays within R = 0.6 cells of the polyline
        assert _max_dist_to_polyline(c, q) <= 0.6 + 1e-9


def _max_dist_to_polyline(pts: np.ndarray, poly: np.ndarray) -> float:
    a, b = poly[:-1], poly[1:]
    ab = b - a
    t = ((pts[:, None, :] - a[None]) * ab[None]).sum(-1) / (ab * ab).sum(-1)[None]
    t = np.clip(t, 0, 1)
    proj = a[None] + t[..., None] * ab[None]
    return float(np.hypot(*(pts[:, None, :] - proj).transpose(2, 0, 1)).min(axis=1).max())


def test_smoothing_removes_turning_points():
    grid = GridMap(np.zeros((10, 10), bool))
    s = smooth_bspline([[0, 0], [8, 0], [8, 8], [0, 8]], grid)
    assert not s.fallback and turning_points(s.curve, curve=True) == 0
    assert path_length(s.curve) < 24


def test_smoothing_tightens_near_obstacles():
    # a corner wrapped tightly around an obstacle: the curve must not clip it
    occ = np.zeros((7, 7), bool)
    occ[1:3, 1:3] = True
    grid = GridMap(occ)
    poly = np.array([[0, 3], [3, 3], [3, 0]], float)
    s = smooth_bspline(poly, grid, radius=3.0)
    d = resample(s.curve, 0.01)
    assert segments_are_free(grid, d[:-1], d[1:]).all()


def test_bad_method():
    from forestnav.errors import InvalidParameterError

    with pytest.raises(InvalidParameterError, match="pruning method"):
        prune_turning_points([[0, 0], [1, 1], [2, 2]], grid_from(FIXTURES["empty"]), "bogus")
