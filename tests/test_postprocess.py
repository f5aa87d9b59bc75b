"""Turning-point removal and B-spline smoothing keep paths valid."""

from __future__ import annotations

import os

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from forestnav import GridMap, plan
from forestnav.collision import GridChecker
from forestnav.geometry import heading_changes
from forestnav.maps import random_map
from forestnav.metrics import path_length, resample, turning_points
from forestnav.postprocess import corner_points, prune_turning_points, smooth_bspline

from conftest import FIXTURES, dense_path_free, grid_from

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
        q = prune_turning_points(r.path, GridChecker.for_map(rm.grid, clearance), m)
        assert q[0].tolist() == r.path[0].tolist() and q[-1].tolist() == r.path[-1].tolist()
        assert dense_path_free(rm.grid, q, clearance)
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
    assert q.shape[0] == 3 and dense_path_free(grid, q)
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
    q = prune_turning_points(r.path, GridChecker.for_map(rm.grid, clearance), "paper")
    s = smooth_bspline(q, GridChecker.for_map(rm.grid, clearance), adaptive=adaptive)
    c = s.curve
    assert c[0].tolist() == q[0].tolist() and c[-1].tolist() == q[-1].tolist()
    dense = resample(c, 0.02)
    assert GridChecker(rm.grid, clearance).segments_are_free(dense[:-1], dense[1:]).all()
    assert dense_path_free(rm.grid, c, clearance)
    if not adaptive:
        # the curve stays within R = 0.6 cells of the polyline
        assert _max_dist_to_polyline(c, q) <= 0.6 + 1e-9


def _max_dist_to_polyline(pts: np.ndarray, poly: np.ndarray) -> float:
    a, b = poly[:-1], poly[1:]
    ab = b - a
    t = ((pts[:, None, :] - a[None]) * ab[None]).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-300)[
        None
    ]
    t = np.clip(t, 0, 1)
    proj = a[None] + t[..., None] * ab[None]
    return float(np.hypot(*(pts[:, None, :] - proj).transpose(2, 0, 1)).min(axis=1).max())


def test_smoothing_removes_turning_points():
    grid = GridMap(np.zeros((10, 10), bool))
    s = smooth_bspline([[0, 0], [8, 0], [8, 8], [0, 8]], grid)
    assert not s.fallback and turning_points(s.curve, curve=True) == 0
    assert path_length(s.curve) < 24


def _corner_case() -> tuple[GridMap, np.ndarray]:
    """A corner wrapped around a 2x2 obstacle half a cell inside it: a wide spline cuts it.

    The corner (6, 6) turns from +x to -y; the obstacle covers [3.5, 5.5]^2. With
    ``radius=3`` the radius is capped at 0.45 of the 6-cell legs, 2.7 cells, and
    the curve bends about 0.8 cell into the corner, into the obstacle.
    """
    occ = np.zeros((8, 8), bool)
    occ[4:6, 4:6] = True
    return GridMap(occ), np.array([[0, 6], [6, 6], [6, 0]], float)


def test_smoothing_tightens_a_corner_the_first_spline_cuts():
    grid, poly = _corner_case()
    first = smooth_bspline(poly, grid, radius=3.0, max_iterations=0)
    # the first curve, before any tightening, does cut the obstacle ...
    assert first.fallback and np.array_equal(first.curve, poly)
    # ... so the smoother halves the corner's radius until the curve is free
    s = smooth_bspline(poly, grid, radius=3.0)
    assert not s.fallback and s.iterations == 1
    assert s.radii.tolist() == [1.35]  # 2.7 halved once, not dropped to a sharp corner
    assert dense_path_free(grid, s.curve, step=0.005)
    assert s.curve[0].tolist() == [0.0, 6.0] and s.curve[-1].tolist() == [6.0, 0.0]


def test_smoothing_falls_back_to_the_polyline_when_no_curve_is_free():
    grid, poly = _corner_case()
    s = smooth_bspline(poly, grid, radius=3.0, max_iterations=0)
    assert s.fallback and s.notes and np.array_equal(s.curve, poly)
    assert dense_path_free(grid, s.curve)


def test_pipeline_reports_tightening_and_stays_free():
    occ = np.zeros((8, 8), bool)
    occ[0:6, 0:6] = True  # the only way round is the corner (6, 6), hugging the block
    grid = GridMap(occ)
    r = plan(grid, (0, 6), (6, 0), "astar", prune="paper", smooth=True, radius=3.0)
    assert r.stages["pruned"].tolist() == [[0.0, 6.0], [6.0, 6.0], [6.0, 0.0]]
    assert r.ok and not r.flags["smoothing_fallback"]
    assert r.flags["smoothing_iterations"] >= 1
    assert dense_path_free(grid, r.path, step=0.005)


def test_smoothing_an_any_angle_path_stays_free():
    # RRT vertices are not cell centres: the curve between them is verified too
    rm = random_map(40, ratio=0.3, seed=11)
    for seed in range(5):
        r = plan(rm.grid, rm.start, rm.goal, "rrt", seed=seed, prune="paper", smooth=True)
        if r.ok:
            assert dense_path_free(rm.grid, r.path), seed


def test_bad_method():
    from forestnav.errors import InvalidParameterError

    with pytest.raises(InvalidParameterError, match="pruning method"):
        prune_turning_points([[0, 0], [1, 1], [2, 2]], grid_from(FIXTURES["empty"]), "bogus")


# ------------------------------------------------- B-spline against scipy's
@settings(max_examples=int(os.environ.get("FORESTNAV_BSPLINE_EXAMPLES", "60")), deadline=None)
@given(seed=st.integers(0, 10**6), n_ctrl=st.integers(4, 14))
def test_bspline_matches_scipy(seed, n_ctrl):
    """The compiled de Boor evaluation equals scipy.interpolate.BSpline on random polygons."""
    from scipy.interpolate import BSpline

    from forestnav.postprocess.bspline import _clamped_knots, _de_boor, _span_points

    rng = np.random.default_rng(seed)
    ctrl = np.ascontiguousarray(rng.uniform(-10, 10, (n_ctrl, 2)))
    knots = _clamped_knots(n_ctrl, 3)
    ref = BSpline(knots, ctrl, 3)
    out = np.empty(2)
    for u in rng.uniform(0, 1, 40):
        j = (
            int(np.searchsorted(knots, u, side="right")) - 4
        )  # span with knots[j+3] <= u < knots[j+4]
        j = min(max(j, 0), n_ctrl - 4)
        _de_boor(ctrl, knots, j, float(u), out)
        np.testing.assert_allclose(out, ref(u), rtol=0, atol=1e-9)
    # a span's points, as the sampler evaluates them, lie on scipy's curve
    for j in range(n_ctrl - 3):
        u = np.sort(rng.uniform(knots[j + 3], knots[j + 4], 25))
        np.testing.assert_allclose(_span_points(ctrl, knots, j, u), ref(u), rtol=0, atol=1e-9)


@settings(max_examples=int(os.environ.get("FORESTNAV_BSPLINE_EXAMPLES", "60")), deadline=None)
@given(
    seed=st.integers(0, 10**6),
    n=st.integers(3, 9),
    spacing=st.sampled_from([1.0, np.inf]),
    radius=st.sampled_from([0.6, 3.0]),
)
def test_one_pass_sampler_lies_on_the_curve_and_keeps_its_bounds(seed, n, spacing, radius):
    """The smoother's samples are points of scipy's B-spline of its control polygon;
    the polyline they make follows that curve within the tolerance (0.01 cell), its
    chords are at most ``spacing`` long and turn by at most 10 degrees each."""
    from scipy.interpolate import BSpline

    from forestnav.postprocess.bspline import MAX_SAMPLE_TURN, _clamped_knots, _smooth_kernel

    rng = np.random.default_rng(seed)
    poly = np.cumsum(rng.uniform(1, 8, (n, 2)) * rng.choice([-1, 1], (n, 2)), axis=0)
    poly = poly[corner_points(poly)]
    if len(poly) < 3 or np.degrees(heading_changes(poly)).max() > 150:
        return  # the tip of an almost reversing corner cannot keep the turn bound
    seg = np.hypot(*np.diff(poly, axis=0).T)
    radii = np.minimum(radius, 0.45 * np.minimum(seg[:-1], seg[1:]))
    lo = poly.min(axis=0)  # shifted into an empty map: the walker is not what is tested here
    curve, ctrl, _, it, fallback = _smooth_kernel(
        np.ascontiguousarray(poly - lo + 1), radii, np.zeros((200, 200), bool), True, spacing,
        MAX_SAMPLE_TURN, 0, 0.01,
    )  # fmt: skip
    assert not fallback and it == 0
    curve = curve + lo - 1
    ctrl = ctrl + lo - 1
    np.testing.assert_allclose(curve[[0, -1]], poly[[0, -1]], rtol=0, atol=1e-12)
    ref = BSpline(_clamped_knots(len(ctrl), 3), ctrl, 3)
    dense = ref(np.linspace(0, 1, 200001))
    from scipy.spatial import cKDTree

    d, _ = cKDTree(dense).query(curve)
    assert d.max() < 2e-3  # the dense reference is a sampling itself
    # every point of the curve is within the tolerance of the polyline
    probe = dense[::10]
    worst = max(_max_dist_to_polyline(probe[k : k + 500], curve) for k in range(0, len(probe), 500))
    assert worst <= 0.01 + 1e-6
    if spacing < np.inf:  # chords of curved spans are at most spacing long
        assert np.hypot(*np.diff(curve, axis=0).T).max() <= max(spacing, seg.max()) + 1e-9
    # the turn from each chord to the next one that has a direction (>= 1e-4 cell long)
    chords = [c for c in np.diff(curve, axis=0) if np.hypot(*c) >= 1e-4]
    turn = heading_changes(np.cumsum([curve[0], *chords], axis=0))
    assert turn.max(initial=0.0) <= MAX_SAMPLE_TURN + 1e-9


@settings(max_examples=40, deadline=None)
@given(
    n=st.sampled_from([20, 40, 60]),
    ratio=st.sampled_from([0.1, 0.3, 0.4]),
    seed=st.integers(0, 10**5),
    planner=st.sampled_from(["astar", "improved_astar", "rrt", "theta_star"]),
    clearance=st.sampled_from([0.0, 0.5]),
    corner_cutting=st.booleans(),
)
def test_shadow_skipping_keeps_exactly_the_plain_sweep(
    n, ratio, seed, planner, clearance, corner_cutting
):
    """The fast Fig. 2b sweep keeps the very nodes of the plain scan, on any kind of path."""
    rm = random_map(n, ratio=ratio, seed=seed, corner_cutting=corner_cutting)
    kw = {"seed": seed} if planner == "rrt" else {}
    r = plan(rm.grid, rm.start, rm.goal, planner, clearance_m=clearance,
             corner_cutting=corner_cutting, **kw)  # fmt: skip
    if not r.ok:
        return
    ch = GridChecker.for_map(rm.grid, clearance, corner_cutting=corner_cutting)
    fast = prune_turning_points(r.path, ch, "paper")
    plain = prune_turning_points(r.path, ch, "paper", skip=False)
    assert np.array_equal(fast, plain)
    assert ch.path_is_free(fast)


@pytest.mark.parametrize("seed", range(8))
@pytest.mark.parametrize("corner_cutting", [False, True])
def test_each_sweep_direction_with_shadows_keeps_exactly_its_plain_scan(seed, corner_cutting):
    """Both sweeps of Fig. 2b, on their own and on long paths (the whole sweep runs
    them on the few kept nodes of a first sweep, where short lists are scanned
    plainly): the shadow scan keeps the plain scan's nodes in either direction."""
    from forestnav.collision.protocol import motion_rule
    from forestnav.postprocess import pruning as P

    rm = random_map(60, ratio=0.3, seed=seed, corner_cutting=corner_cutting)
    ch = GridChecker.for_map(rm.grid, 0.0, corner_cutting=corner_cutting)
    r = plan(ch, rm.start, rm.goal, "astar")
    if not r.ok:
        return
    p = np.ascontiguousarray(r.path)
    none = np.full(2, -1, np.int64)
    seen = np.full(4, -1, np.int64)
    no_queue = np.empty(0, np.int64)
    for sweep in (P._sweep_backward, P._sweep_forward):
        args = (motion_rule(ch), p)
        fast, _ = sweep(*args, True, none, seen, no_queue, 0)
        plain, _ = sweep(*args, False, none, seen, no_queue, 0)
        assert np.array_equal(fast, plain)
        assert ch.path_is_free(p[fast])


def _maze(size: int, corridor: int, seed: int) -> np.ndarray:
    """A perfect maze (randomised DFS), corridors ``corridor`` wide behind 1-cell walls."""
    rng = np.random.default_rng(seed)
    n = (size + 1) // (corridor + 1)
    occ = np.ones((size, size), bool)
    seen = np.zeros((n, n), bool)
    stack = [(0, 0)]
    seen[0, 0] = True
    pitch = corridor + 1

    def open_cell(i: int, j: int) -> None:
        occ[j * pitch : j * pitch + corridor, i * pitch : i * pitch + corridor] = False

    open_cell(0, 0)
    while stack:
        i, j = stack[-1]
        nbrs = [(i + di, j + dj) for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1))
                if 0 <= i + di < n and 0 <= j + dj < n and not seen[j + dj, i + di]]  # fmt: skip
        if not nbrs:
            stack.pop()
            continue
        a, b = nbrs[rng.integers(len(nbrs))]
        seen[b, a] = True
        open_cell(a, b)
        # the wall between the two cells
        x0, x1 = sorted((i * pitch, a * pitch))
        y0, y1 = sorted((j * pitch, b * pitch))
        occ[y0 : y1 + corridor, x0 : x1 + corridor] = False
        stack.append((a, b))
    return occ


@pytest.mark.parametrize("corner_cutting", [False, True])
@pytest.mark.parametrize(("corridor", "seed", "clearance"), [(1, 0, 0.0), (1, 1, 0.0),
                                                             (3, 2, 0.0), (4, 3, 1.0)])  # fmt: skip
def test_monotone_region_candidates_keep_exactly_the_plain_sweep_in_mazes(
    corridor: int, seed: int, clearance: float, corner_cutting: bool
) -> None:
    """In corridors the sweeps walk only the monotone region's nodes: the nodes of the scan."""
    occ = _maze(63, corridor, seed)
    grid = GridMap(occ)
    ch = GridChecker.for_map(grid, clearance, corner_cutting=corner_cutting)
    free = np.argwhere(~ch.occupancy)  # outside the margin too
    start = tuple(int(v) for v in free[0][::-1])
    goal = tuple(int(v) for v in free[-1][::-1])
    for planner in ("astar", "theta_star"):
        r = plan(ch, start, goal, planner)
        assert r.ok and len(r.path) > 20
        fast = prune_turning_points(r.path, ch, "paper")
        plain = prune_turning_points(r.path, ch, "paper", skip=False)
        assert np.array_equal(fast, plain)
        assert ch.path_is_free(fast)
