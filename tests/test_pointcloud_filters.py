"""Pass-through, radius and statistical outlier removal, against brute-force oracles."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.distance import cdist

from forestnav.errors import InvalidParameterError
from forestnav.pointcloud import (
    band_mask,
    bounds_mask,
    radius_outlier_mask,
    statistical_outlier_mask,
)


def test_band_and_bounds() -> None:
    h = np.array([0.99, 1.0, 1.5, 1.6, 1.61])
    assert band_mask(h, (1.0, 1.6)).tolist() == [False, True, True, True, False]
    for bad in [(1.6, 1.0), (1.0, 1.0), (float("nan"), 2.0)]:
        with pytest.raises(InvalidParameterError, match="LO < HI"):
            band_mask(h, bad)
    xy = np.array([[0, 0], [1, 1], [2, 2], [1, 3]], float)
    assert bounds_mask(xy, (0.5, 0.5, 2.0, 2.5)).tolist() == [False, True, True, False]
    with pytest.raises(InvalidParameterError, match="XMIN < XMAX"):
        bounds_mask(xy, (2.0, 0.0, 1.0, 1.0))


def brute_radius(p: np.ndarray, r: float, k: int) -> np.ndarray:
    d = cdist(p, p)
    return (d <= r).sum(axis=1) - 1 >= k


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    n=st.integers(1, 300),
    r=st.floats(0.05, 0.5),
    k=st.integers(1, 12),
    spread=st.floats(0.2, 3.0),
)
def test_radius_outliers_match_brute_force(
    seed: int, n: int, r: float, k: int, spread: float
) -> None:
    rng = np.random.default_rng(seed)
    # dense clusters (pre-binned) and scattered points (queried)
    centres = rng.uniform(0, spread, (3, 3))
    p = np.vstack(
        [
            centres[rng.integers(0, 3, n)] + rng.normal(0, r / 3, (n, 3)),
            rng.uniform(0, 3, (n // 4, 3)),
        ]
    )
    np.testing.assert_array_equal(radius_outlier_mask(p, radius_m=r, min_neighbors=k),
                                  brute_radius(p, r, k))  # fmt: skip


def test_radius_outliers_remove_isolated_points_and_report_progress() -> None:
    rng = np.random.default_rng(0)
    trunk = rng.normal(0, 0.05, (5000, 3))
    lone = rng.uniform(5, 50, (30, 3))
    calls: list[tuple[int, int]] = []
    keep = radius_outlier_mask(
        np.vstack([trunk, lone]), radius_m=0.1, min_neighbors=5,
        progress=lambda d, t: calls.append((d, t)),
    )  # fmt: skip
    assert keep[:5000].mean() > 0.99 and not keep[5000:].any()
    assert calls and calls[-1][0] == calls[-1][1]
    with pytest.raises(InvalidParameterError):
        radius_outlier_mask(trunk, radius_m=0.0, min_neighbors=5)
    with pytest.raises(InvalidParameterError):
        radius_outlier_mask(trunk, radius_m=0.1, min_neighbors=0)


def test_statistical_outliers_match_definition() -> None:
    rng = np.random.default_rng(2)
    p = np.vstack([rng.normal(0, 0.1, (400, 3)), [[3.0, 3.0, 3.0], [-4.0, 2.0, 0.0]]])
    k, ratio = 6, 1.5
    d = np.sort(cdist(p, p), axis=1)[:, 1 : k + 1].mean(axis=1)
    expected = d <= d.mean() + ratio * d.std()
    got = statistical_outlier_mask(p, k=k, std_ratio=ratio)
    np.testing.assert_array_equal(got, expected)
    assert not got[-2:].any()
    with pytest.raises(InvalidParameterError):
        statistical_outlier_mask(p, k=0, std_ratio=1.0)
