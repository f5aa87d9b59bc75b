"""The triangle test of corner cuts, against exact clipping in rational arithmetic."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from forestnav.collision.segment import segment_free_rule
from forestnav.collision.triangle import triangle_free, triangle_free3


def _clip(poly: list[tuple[Fraction, ...]], axis: int, bound: Fraction, keep_below: bool):
    """Sutherland-Hodgman against one closed half-space ``x[axis] <= bound`` (or >=)."""
    out: list[tuple[Fraction, ...]] = []
    n = len(poly)
    for i in range(n):
        p, q = poly[i], poly[(i + 1) % n]
        fp = (p[axis] - bound) if keep_below else (bound - p[axis])
        fq = (q[axis] - bound) if keep_below else (bound - q[axis])
        if fp <= 0:
            out.append(p)
        if (fp < 0 < fq) or (fq < 0 < fp):
            t = fp / (fp - fq)
            out.append(tuple(a + t * (b - a) for a, b in zip(p, q, strict=True)))
    return out


def meets(tri: list[tuple[Fraction, ...]], centre: tuple[int, ...]) -> bool:
    """True when the closed triangle shares a point with the closed unit box at ``centre``."""
    poly = list(tri)
    half = Fraction(1, 2)
    for axis, c in enumerate(centre):
        poly = _clip(poly, axis, c + half, True)
        if not poly:
            return False
        poly = _clip(poly, axis, c - half, False)
        if not poly:
            return False
    return True


def oracle_free(occ: np.ndarray, tri: list[tuple[Fraction, ...]]) -> bool:
    dim = occ.ndim
    lo = [min(v[a] for v in tri) for a in range(dim)]
    hi = [max(v[a] for v in tri) for a in range(dim)]
    half = Fraction(1, 2)
    ranges = [
        range(int(np.floor(lo[a] + half)) - 1, int(np.floor(hi[a] + half)) + 2) for a in range(dim)
    ]
    shape = occ.shape[::-1]  # (x, y[, z])
    for cell in np.ndindex(*[len(r) for r in ranges]):
        c = tuple(ranges[a][cell[a]] for a in range(dim))
        inside = all(0 <= c[a] < shape[a] for a in range(dim))
        if inside and not occ[c[::-1]]:
            continue
        if meets(tri, c):
            return False
    return True


coord = st.integers(-4, 60).map(lambda v: Fraction(v, 8))


@settings(max_examples=300, deadline=None)
@given(
    pts=st.lists(st.tuples(coord, coord), min_size=3, max_size=3),
    seed=st.integers(0, 10**6),
)
def test_triangle_free_equals_exact_clipping(pts, seed):
    rng = np.random.default_rng(seed)
    occ = rng.random((7, 8)) < 0.15
    (ax, ay), (bx, by), (qx, qy) = pts
    got = triangle_free(occ, float(ax), float(ay), float(bx), float(by), float(qx), float(qy), True)
    assert got == oracle_free(occ, pts)


@settings(max_examples=150, deadline=None)
@given(
    pts=st.lists(
        st.tuples(coord, coord, st.integers(-4, 36).map(lambda v: Fraction(v, 8))),
        min_size=3,
        max_size=3,
    ),
    seed=st.integers(0, 10**6),
)
def test_triangle_free3_equals_exact_clipping(pts, seed):
    rng = np.random.default_rng(seed)
    occ = rng.random((4, 7, 8)) < 0.1
    v = np.array([[float(c) for c in p] for p in pts])
    assert triangle_free3(occ, v) == oracle_free(occ, pts)


def test_a_degenerate_triangle_is_its_segment():
    rng = np.random.default_rng(4)
    occ = rng.random((10, 10)) < 0.2
    for _ in range(300):
        a, b = rng.uniform(-0.4, 9.4, (2, 2))
        m = (a + b) / 2
        for closed in (True, False):
            seg = segment_free_rule(occ, a[0], a[1], b[0], b[1], closed)
            assert triangle_free(occ, a[0], a[1], b[0], b[1], m[0], m[1], closed) == seg


def test_a_triangle_between_two_free_legs_can_still_hit_a_trunk():
    occ = np.zeros((9, 9), bool)
    occ[4, 4] = True  # inside the corner (0, 8) -> (8, 8) -> (8, 0)? no: at the centre
    # legs along the bottom row and the right column, clear of the obstacle
    assert triangle_free(occ, 8.0, 8.0, 6.0, 8.0, 8.0, 6.0, True)
    assert not triangle_free(occ, 8.0, 8.0, 0.0, 8.0, 8.0, 0.0, True)  # the cut crosses it
    assert not triangle_free(occ, 8.0, 8.0, 9.0, 8.0, 8.0, 6.0, True)  # off the map
    assert not triangle_free(occ, np.nan, 8.0, 6.0, 8.0, 8.0, 6.0, True)
