"""The 3D walker and the voxel checker, checked against exact geometry and brute force."""

from __future__ import annotations

import itertools
import math
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from forestnav.collision.voxel import VoxelChecker, segment_blocker3
from forestnav.errors import InvalidParameterError
from forestnav.maps.morphology import ball, grow
from forestnav.maps.voxel import VoxelMap

N = 6  # the random maps are N x N x N voxels


# ----------------------------------------------------------- exact oracle
def box_margin3(a, b, c) -> Fraction:
    """Exact min over the segment of the L-inf distance to voxel c's centre, minus 1/2.

    Negative: the segment enters the cube's interior; zero: it touches the cube's
    boundary (a face, edge or corner) and no more; positive: it misses the closed
    cube. The function of t is the max of six linear functions, so its minimum on
    [0, 1] lies at t = 0, 1 or where two of them cross; all in exact rationals.
    """
    a = [Fraction(v) for v in a]
    b = [Fraction(v) for v in b]
    lines = []
    for i in range(3):
        d = b[i] - a[i]
        lines.append((d, a[i] - c[i]))
        lines.append((-d, c[i] - a[i]))
    ts = {Fraction(0), Fraction(1)}
    for (s1, c1), (s2, c2) in itertools.combinations(lines, 2):
        if s1 != s2:
            t = (c2 - c1) / (s1 - s2)
            if 0 <= t <= 1:
                ts.add(t)
    return min(max(s * t + k for s, k in lines) for t in ts) - Fraction(1, 2)


def float_margin3(a, b, c) -> float:
    """The same minimum in floats (sampled finely and at the crossings) to skip clear cases."""
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    c = np.asarray(c, float)
    d = b - a
    ts = [0.0, 1.0]
    for i in range(3):
        for j in range(i + 1, 3):
            for si in (1, -1):
                for sj in (1, -1):
                    den = si * d[i] - sj * d[j]
                    # a minimum lies where a falling and a rising line cross, so |den| is at
                    # least either slope: below 1e-12 the function is flat within 1e-12
                    if abs(den) > 1e-12:
                        t = (sj * (a[j] - c[j]) - si * (a[i] - c[i])) / den
                        if 0 <= t <= 1:
                            ts.append(t)
    t = np.asarray(ts)[:, None]
    return float(np.abs(a + t * d - c).max(axis=1).min() - 0.5)


def oracle_free3(occ: np.ndarray, a, b) -> tuple[bool, Fraction]:
    """Exact verdict of the closed-cube rule, and how close the closest call was."""
    lo = np.floor(np.minimum(a, b)).astype(int) - 1
    hi = np.ceil(np.maximum(a, b)).astype(int) + 1
    closest = Fraction(10**9)
    free = True
    for z in range(lo[2], hi[2] + 1):
        for y in range(lo[1], hi[1] + 1):
            for x in range(lo[0], hi[0] + 1):
                inside = 0 <= x < N and 0 <= y < N and 0 <= z < N
                if inside and not occ[z, y, x]:
                    continue
                fm = float_margin3(a, b, (x, y, z))
                if fm > 1e-6:
                    closest = min(closest, Fraction(fm))
                    continue
                m = box_margin3(a, b, (x, y, z))
                closest = min(closest, abs(m))
                if m <= 0:
                    free = False
    return free, closest


_centre = st.integers(0, N - 1).map(float)
_vertex = st.integers(-1, N - 1).map(lambda k: k + 0.5)
_half = st.integers(-1, 2 * N - 1).map(lambda k: k / 2)
_quarter = st.integers(-2, 4 * N - 2).map(lambda k: k / 4)
_float = st.floats(-0.45, N - 0.55, allow_nan=False)
_coord = st.one_of(_centre, _vertex, _half, _quarter)
_point = st.one_of(
    st.tuples(_coord, _coord, _coord),
    st.tuples(_float, _float, _float),
    st.tuples(_centre, _half, _float),
)


@settings(max_examples=400, deadline=None)
@given(seed=st.integers(0, 10**6), density=st.sampled_from([0.1, 0.3, 0.5]), a=_point, b=_point)
def test_walker_equals_exact_oracle_both_ways(seed, density, a, b):
    """No missed obstacle and no false block.

    On the quarter-voxel lattice (segments through centres, faces, edges and
    vertices) the verdict must agree exactly; for arbitrary floats, calls closer
    than 1e-7 voxel to the rule's boundary are left out (the walker's tolerance is 1e-9).
    """
    occ = np.random.default_rng(seed).random((N, N, N)) < density
    truth, closest = oracle_free3(occ, a, b)
    on_lattice = all(float(v) * 4 == int(float(v) * 4) for v in (*a, *b))
    if not on_lattice:
        assume(closest > Fraction(1, 10**7))
    free, x, y, z = segment_blocker3(occ, *a, *b)
    assert free == truth
    if not free:  # the voxel it names is blocked and touched
        assert not (0 <= x < N and 0 <= y < N and 0 <= z < N) or occ[z, y, x]
        m = box_margin3(a, b, (x, y, z))
        assert m <= 0 or (not on_lattice and abs(m) < Fraction(1, 10**7))


def test_oracle_and_walker_know_the_corner_rules():
    # the diagonal move (0,0,0) -> (1,1,1) passes the vertex (.5,.5,.5): all 8 voxels count
    for blocked in [(1, 0, 0), (0, 1, 1), (1, 1, 0), (0, 0, 1)]:
        occ = np.zeros((2, 2, 2), bool)
        occ[blocked[2], blocked[1], blocked[0]] = True
        assert not segment_blocker3(occ, 0, 0, 0, 1, 1, 1)[0]
        assert box_margin3((0, 0, 0), (1, 1, 1), blocked) == 0
    # an edge move (0,0,0) -> (1,1,0) crosses the edge x = y = .5: its 4 voxels of layer 0
    occ = np.zeros((2, 2, 2), bool)
    occ[1, 1, 0] = True  # (0, 1, 1): the layer above, not touched
    assert segment_blocker3(occ, 0, 0, 0, 1, 1, 0)[0]
    occ[0, 1, 0] = True  # (0, 1, 0): beside the edge
    assert not segment_blocker3(occ, 0, 0, 0, 1, 1, 0)[0]


def test_shallow_segments_are_not_skipped():
    occ = np.zeros((3, 3, 40), bool)
    occ[1, 1, 20] = True
    assert not segment_blocker3(occ, 0, 0.6, 0.6, 39, 1.4, 1.4)[0]
    assert segment_blocker3(occ, 0, 0.0, 0.0, 39, 0.4, 0.4)[0]
    # a run along the face between rows 0 and 1 touches both rows
    occ = np.zeros((1, 2, 5), bool)
    occ[0, 1, 2] = True
    assert not segment_blocker3(occ, 0, 0.5, 0, 4, 0.5, 0)[0]
    assert segment_blocker3(occ, 0, 0.4, 0, 4, 0.4, 0)[0]


def test_outside_and_non_finite_are_blocked():
    occ = np.zeros((2, 2, 2), bool)
    assert not segment_blocker3(occ, 0, 0, 0, 0, 0, 2)[0]
    assert not segment_blocker3(occ, 0, 0, 0, math.nan, 0, 0)[0]
    assert segment_blocker3(occ, 0, 0, 0, 1, 1, 1)[0]


# ------------------------------------------------------------------ checker
def brute_clearance(raw: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Exact point-to-cube distance (voxels) to the nearest True voxel's closed cube."""
    zz, yy, xx = np.nonzero(raw)
    c = np.column_stack([xx, yy, zz]).astype(float)
    if len(c) == 0:
        return np.full(len(pts), np.inf)
    gap = np.maximum(np.abs(pts[:, None, :] - c[None]) - 0.5, 0.0)
    return np.sqrt((gap**2).sum(axis=2)).min(axis=1)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 10**6), density=st.sampled_from([0.0, 0.005, 0.03, 0.2]))
def test_clearance_equals_brute_force(seed, density):
    rng = np.random.default_rng(seed)
    raw = rng.random((7, 9, 11)) < density
    ch = VoxelChecker(VoxelMap(raw, resolution=0.5))
    pts = rng.uniform(-0.5, [10.5, 8.5, 6.5], (40, 3))
    got = ch.clearance_at(pts)
    want = brute_clearance(raw, pts) * 0.5
    assert np.allclose(got, want, rtol=0, atol=1e-9) or (
        np.isinf(want).all() and np.isinf(got).all()
    )
    path = rng.uniform(-0.5, [10.5, 8.5, 6.5], (5, 3))
    from forestnav.geometry import resample

    samples = resample(path, 0.1)
    assert ch.min_clearance(path) == pytest.approx(brute_clearance(raw, samples).min() * 0.5)


@pytest.mark.parametrize("radius", [0.5, 1.0, 1.5, 2.2, 3.0, 4.5])
def test_inflation_equals_brute_force(radius):
    rng = np.random.default_rng(int(radius * 10))
    occ = rng.random((8, 12, 14)) < 0.02
    got = grow(occ, radius)
    # brute force: a voxel is in the margin when its cube comes closer than the radius
    # to an obstacle's cube, i.e. when some point of it lies closer than the radius
    zz, yy, xx = np.nonzero(occ)
    obst = np.column_stack([xx, yy, zz]).astype(float)
    gz, gy, gx = np.mgrid[0:8, 0:12, 0:14]
    cells = np.column_stack([gx.ravel(), gy.ravel(), gz.ravel()]).astype(float)
    gap = np.maximum(np.abs(cells[:, None, :] - obst[None]) - 1.0, 0.0)
    d = np.sqrt((gap**2).sum(axis=2)).min(axis=1)
    want = (d.reshape(occ.shape) < radius - 1e-9) | occ
    assert (got == want).all()
    # and the margin holds at least the ball of centres within the radius + 1
    dot = np.zeros((11, 11, 11), bool)
    dot[5, 5, 5] = True
    assert grow(dot, radius)[5 - 3 : 5 + 4, 2:9, 2:9].sum() >= ball(min(radius, 3.0), 3).sum()


def test_checker_clearance_height_limits_and_states():
    occ = np.zeros((6, 7, 7), bool)
    occ[3, 3, 3] = True
    vm = VoxelMap(occ, resolution=0.5, origin=(0.0, 0.0, 1.0))  # layer z at 1.25 + 0.5 z m
    ch = VoxelChecker(vm, clearance_m=1.0, min_height_m=1.5, max_height_m=3.0)
    # layers 0 (1.25 m) and 4, 5 (3.25, 3.75 m) are outside the height limits
    assert ch.height_ok.tolist() == [False, True, True, True, False, False]
    assert ch.cell_state((0, 0, 0)).name == "OUT_OF_BOUNDS"
    assert ch.cell_state((3, 3, 3)).name == "BLOCKED"
    assert ch.cell_state((3, 3, 1)).name == "IN_MARGIN"  # 1.0 m away
    assert ch.cell_state((0, 0, 2)).name == "FREE"
    assert not ch.segment_is_free((0, 0, 1), (0, 0, 4))  # leaves the allowed layers
    assert VoxelChecker(vm, max_height_m=3.0).grid is vm  # the map is never changed
    with pytest.raises(InvalidParameterError, match="corner_cutting"):
        VoxelChecker(vm, corner_cutting=True)
    with pytest.raises(InvalidParameterError, match="max_climb_deg"):
        VoxelChecker(vm, max_climb_deg=0)


@pytest.mark.parametrize(
    "limit, move, ok",
    [
        (30, (1, 0, 1), False),  # 45 degrees
        (30, (2, 0, 1), True),  # 26.57
        (30, (1, 1, 1), False),  # 35.26
        (36, (1, 1, 1), True),
        (45, (1, 0, 1), True),
        (89, (0, 0, 1), False),
        (90, (0, 0, 1), True),
    ],
)
def test_climb_limit_applies_to_every_motion(limit, move, ok):
    ch = VoxelChecker(VoxelMap(np.zeros((4, 4, 4), bool)), max_climb_deg=limit)
    a = np.array([1.0, 1.0, 1.0])
    assert ch.segment_is_free(a, a + move) is ok
    assert ch.segment_is_free(a + move, a) is ok  # descents too
    assert ch.segment_is_collision_free(a, a + move)


@settings(max_examples=50, deadline=None)
@given(
    seed=st.integers(0, 10**6),
    resolution=st.sampled_from([0.1, 0.5, 1.0]),
    clearance=st.sampled_from([0.0, 0.05, 0.3, 0.5, 1.0]),
)
def test_no_accepted_3d_segment_comes_closer_than_the_clearance(seed, resolution, clearance):
    """Every 3D motion the checker accepts keeps ``clearance_m`` from every point of every
    obstacle voxel (exact segment-to-cube distances)."""
    from conftest import segment_box_distance

    rng = np.random.default_rng(seed)
    occ = rng.random((6, 8, 9)) < 0.03
    ch = VoxelChecker(VoxelMap(occ, resolution), clearance)
    centres = np.argwhere(occ)[:, ::-1].astype(float)
    a = rng.uniform(-0.5, [8.5, 7.5, 5.5], (50, 3))
    b = rng.uniform(-0.5, [8.5, 7.5, 5.5], (50, 3))
    cells = rng.integers(0, [9, 8, 6], (50, 3)).astype(float)
    a = np.vstack([a, cells])
    b = np.vstack([b, np.clip(cells + rng.integers(-1, 2, (50, 3)), 0, [8, 7, 5])])
    for p, q, ok in zip(a, b, ch.segments_are_free(a, b), strict=True):
        if ok and centres.size:
            assert segment_box_distance(p, q, centres).min() * resolution >= clearance - 1e-9
