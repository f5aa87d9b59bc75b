"""The one line walker: supercover traversal and the corner rule, checked against exact geometry."""

from __future__ import annotations

import itertools
from fractions import Fraction

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from forestnav import GridMap
from forestnav.collision import (
    GridChecker,
    path_is_free,
    segment_blocker,
    segment_is_free,
    segments_are_free,
)


def dense_free(occ: np.ndarray, a, b, n: int = 4000) -> bool:
    """Brute-force reference: sample the segment densely and test the cells hit."""
    h, w = occ.shape
    t = np.linspace(0, 1, n)[:, None]
    p = np.asarray(a, float) + t * (np.asarray(b, float) - np.asarray(a, float))
    ix = np.floor(p[:, 0] + 0.5).astype(int)
    iy = np.floor(p[:, 1] + 0.5).astype(int)
    if (ix < 0).any() or (iy < 0).any() or (ix >= w).any() or (iy >= h).any():
        return False
    return not occ[iy, ix].any()


@settings(max_examples=300, deadline=None)
@given(
    seed=st.integers(0, 10**6),
    a=st.tuples(st.floats(-0.49, 9.49), st.floats(-0.49, 9.49)),
    b=st.tuples(st.floats(-0.49, 9.49), st.floats(-0.49, 9.49)),
)
def test_blocked_whenever_dense_sampling_hits(seed, a, b):
    occ = np.random.default_rng(seed).random((10, 10)) < 0.2
    exact = segment_is_free(occ, a, b)
    if not dense_free(occ, a, b):
        # every cell a dense sample lands in is touched by the segment
        assert not exact


# ----------------------------------------------------------- exact oracle
def box_margin(a, b, cx: int, cy: int) -> Fraction:
    """Exact min over the segment of the L-inf distance to cell (cx, cy)'s centre, minus 1/2.

    Negative: the segment enters the cell's interior; zero: it touches the cell's
    boundary (an edge or a corner) and no more; positive: it misses the closed
    square. The function of the segment parameter t is the max of four linear
    functions, so its minimum on [0, 1] lies at t = 0, 1 or where two of them
    cross; everything is computed in exact rationals.
    """
    ax, ay, bx, by = (Fraction(v) for v in (*a, *b))
    dx, dy = bx - ax, by - ay
    lines = [
        (dx, ax - cx),
        (-dx, cx - ax),
        (dy, ay - cy),
        (-dy, cy - ay),
    ]  # value at t = slope * t + intercept
    ts = {Fraction(0), Fraction(1)}
    for (s1, c1), (s2, c2) in itertools.combinations(lines, 2):
        if s1 != s2:
            t = (c2 - c1) / (s1 - s2)
            if 0 <= t <= 1:
                ts.add(t)
    return min(max(s * t + c for s, c in lines) for t in ts) - Fraction(1, 2)


def oracle_free(occ: np.ndarray, a, b, closed: bool) -> tuple[bool, Fraction]:
    """Exact verdict of the rule, and the smallest |margin| (how close the call was)."""
    h, w = occ.shape
    closest = Fraction(10**9)
    free = True
    for cy in range(-2, h + 2):
        for cx in range(-2, w + 2):
            blocked = not (0 <= cx < w and 0 <= cy < h) or bool(occ[cy, cx])
            if not blocked:
                continue
            m = box_margin(a, b, cx, cy)
            closest = min(closest, abs(m))
            if m < 0 or (closed and m == 0):
                free = False
    return free, closest


_centre = st.integers(0, 9).map(float)  # cell centres: odd offsets pass through vertices
_vertex = st.integers(-1, 9).map(lambda k: k + 0.5)  # cell vertices
_half = st.integers(-1, 19).map(lambda k: k / 2)  # centres, edges and vertices
_quarter = st.integers(-2, 38).map(lambda k: k / 4)
_float = st.floats(-0.45, 9.45, allow_nan=False)
_point = st.one_of(
    *(st.tuples(c, c) for c in (_centre, _vertex, _half, _quarter, _float)),
    st.tuples(_centre, _half),
)


@settings(max_examples=500, deadline=None)
@given(
    seed=st.integers(0, 10**6),
    density=st.sampled_from([0.1, 0.3, 0.5]),
    a=_point,
    b=_point,
    closed=st.booleans(),
)
def test_walker_equals_exact_oracle_both_ways(seed, density, a, b, closed):
    """No missed obstacle and no false block, for the strict and the touching rule.

    On the quarter-cell lattice (segments through centres, edges and vertices)
    the verdicts must agree exactly; for arbitrary floats, calls closer than
    1e-7 cell to the rule's boundary are left out (the walker's tolerance is 1e-9).
    """
    occ = np.random.default_rng(seed).random((10, 10)) < density
    truth, closest = oracle_free(occ, a, b, closed)
    on_lattice = all(float(v) * 4 == int(float(v) * 4) for v in (*a, *b))
    if not on_lattice:
        assume(closest > Fraction(1, 10**7))
    assert segment_is_free(occ, a, b, closed=closed) == truth
    # the blocker the walker names is blocked and touched by the segment
    free, x, y = segment_blocker(occ, *a, *b, closed)
    assert free == truth
    if not free:
        assert not (0 <= x < 10 and 0 <= y < 10) or occ[y, x]
        m = box_margin(a, b, x, y)
        assert m < 0 or (closed and m == 0) or (not on_lattice and abs(m) < Fraction(1, 10**7))


def test_oracle_knows_the_corner_rule():
    occ = np.zeros((2, 2), bool)
    occ[0, 1] = occ[1, 0] = True  # two obstacles meeting at the vertex (0.5, 0.5)
    assert oracle_free(occ, (0, 0), (1, 1), closed=True)[0] is False
    assert oracle_free(occ, (0, 0), (1, 1), closed=False)[0] is True
    assert not segment_is_free(occ, (0, 0), (1, 1))
    assert segment_is_free(occ, (0, 0), (1, 1), closed=False)


def test_shallow_angle_not_skipped():
    occ = np.zeros((3, 50), bool)
    occ[1, 25] = True
    assert not segment_is_free(occ, (0, 0.6), (49, 1.4))
    assert segment_is_free(occ, (0, 0.0), (49, 0.4))


def test_corner_rule_at_vertex():
    occ = np.zeros((2, 2), bool)
    occ[0, 1] = True  # cell (1, 0)
    # (0, 0) -> (1, 1) passes exactly through the vertex (0.5, 0.5): blocked by (1, 0)
    assert not segment_is_free(occ, (0, 0), (1, 1))
    occ2 = np.zeros((2, 2), bool)
    assert segment_is_free(occ2, (0, 0), (1, 1))


def test_boundary_runs_touch_both_sides():
    occ = np.zeros((3, 5), bool)
    occ[0, 2] = True
    # along the boundary between rows 0 and 1 (y = 0.5)
    assert not segment_is_free(occ, (0, 0.5), (4, 0.5))
    assert segment_is_free(occ, (0, 1.0), (4, 1.0))


def test_outside_is_blocked_and_batch_matches():
    occ = np.zeros((4, 4), bool)
    assert not segment_is_free(occ, (0, 0), (5, 0))
    rng = np.random.default_rng(3)
    occ = rng.random((12, 12)) < 0.25
    a = rng.uniform(-0.4, 11.4, (200, 2))
    b = rng.uniform(-0.4, 11.4, (200, 2))
    batch = segments_are_free(occ, a, b)
    assert batch.tolist() == [segment_is_free(occ, p, q) for p, q in zip(a, b, strict=True)]


def test_path_is_free_with_clearance():
    occ = np.zeros((7, 7), bool)
    occ[3, 3] = True
    g = GridMap(occ, 1.0)
    line = [[0, 1], [6, 1]]  # 1.5 cells from the obstacle's square, along cells 1.0 from it
    assert path_is_free(g, line)
    # the margin is kept by whole cells: a motion may lie anywhere in the cells it
    # passes, so the cells of row 1 (their squares 1.0 from the obstacle's) pass 1.0
    assert GridChecker(g, 1.0).path_is_free(line)
    assert not GridChecker(g, 1.01).path_is_free(line)
    assert not GridChecker(g, 1.5).path_is_free(line)
