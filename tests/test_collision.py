"""The one line walker: supercover traversal and the corner rule."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from forestnav import GridMap
from forestnav.collision import path_is_free, segment_is_free, segments_are_free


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
    line = [[0, 1], [6, 1]]
    assert path_is_free(g, line)
    assert path_is_free(g, line, clearance_m=1.5)
    assert not path_is_free(g, line, clearance_m=2.0)
