"""Point filters in the vocabulary of PCL and PDAL, as boolean masks.

Every filter returns a boolean ``(N,)`` mask, ``True`` for the points to keep, so
filters compose with ``&`` and the caller decides when to copy the cloud.

* :func:`band_mask`: PCL ``PassThrough`` on height above ground (the flight band).
* :func:`bounds_mask`: pass-through on x/y (a rectangle in the cloud's frame).
* :func:`radius_outlier_mask`: PCL ``RadiusOutlierRemoval`` / PDAL
  ``filters.outlier method=radius``: a point is kept when at least
  ``min_neighbors`` *other* points lie within ``radius_m`` of it.
* :func:`statistical_outlier_mask`: PCL ``StatisticalOutlierRemoval`` / PDAL
  ``filters.outlier method=statistical``: a point is dropped when its mean distance
  to its ``k`` nearest neighbours exceeds the mean of that distance over the cloud
  by more than ``std_ratio`` standard deviations.

Distances are Euclidean in metres, in the frame of the coordinates passed in.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from forestnav.errors import InvalidParameterError
from forestnav.limits import check_allocation, memory_limit

__all__ = [
    "band_mask",
    "bounds_mask",
    "cell_keys",
    "radius_outlier_mask",
    "statistical_outlier_mask",
]

#: Points queried per cKDTree call in :func:`radius_outlier_mask` (one progress step).
_QUERY_CHUNK = 200_000


def cell_keys(xyz: NDArray[np.float64], edge: float) -> NDArray[np.int64]:
    """One int64 key per point naming its cube of ``edge`` metres (cubes from the minimum).

    Falls back to ranking the index triples when their product would overflow int64.
    """
    idx = np.floor((xyz - xyz.min(axis=0)) / edge).astype(np.int64)
    dims = idx.max(axis=0) + 1
    if float(dims[0]) * float(dims[1]) * float(dims[2]) < 2.0**62:
        return np.asarray((idx[:, 0] * dims[1] + idx[:, 1]) * dims[2] + idx[:, 2])
    _, inverse = np.unique(idx, axis=0, return_inverse=True)
    return np.asarray(inverse.reshape(-1), dtype=np.int64)


def _points(xyz: ArrayLike) -> NDArray[np.float64]:
    p = np.asarray(xyz, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise InvalidParameterError(f"points must have shape (N, 3), got {p.shape}")
    return p


def band_mask(heights: ArrayLike, band: tuple[float, float]) -> NDArray[np.bool_]:
    """Points whose height lies in the closed band ``[lo, hi]`` metres.

    Parameters
    ----------
    heights
        ``(N,)`` heights above ground in metres.
    band
        ``(lo, hi)`` in metres above ground, ``lo < hi``.

    Examples
    --------
    >>> band_mask([0.5, 1.0, 1.3, 1.6, 2.0], (1.0, 1.6)).tolist()
    [False, True, True, True, False]
    """
    lo, hi = (float(v) for v in band)
    if not (math.isfinite(lo) and math.isfinite(hi)) or lo >= hi:
        raise InvalidParameterError(
            f"height band must be LO:HI metres with LO < HI, got {lo:g}:{hi:g}"
        )
    h = np.asarray(heights, dtype=np.float64)
    return np.asarray((h >= lo) & (h <= hi))


def bounds_mask(xy: ArrayLike, bounds: tuple[float, float, float, float]) -> NDArray[np.bool_]:
    """Points inside the closed rectangle ``(xmin, ymin, xmax, ymax)`` in metres.

    Parameters
    ----------
    xy
        ``(N, 2)`` or ``(N, 3)`` coordinates in metres (only x and y are used).
    bounds
        ``(xmin, ymin, xmax, ymax)`` in the cloud's frame, ``xmin < xmax``, ``ymin < ymax``.
    """
    xmin, ymin, xmax, ymax = (float(v) for v in bounds)
    if not all(math.isfinite(v) for v in (xmin, ymin, xmax, ymax)) or xmin >= xmax or ymin >= ymax:
        raise InvalidParameterError(
            f"bounds must be XMIN:YMIN:XMAX:YMAX metres with XMIN < XMAX and YMIN < YMAX, "
            f"got {xmin:g}:{ymin:g}:{xmax:g}:{ymax:g}"
        )
    p = np.asarray(xy, dtype=np.float64)
    x, y = p[:, 0], p[:, 1]
    return np.asarray((x >= xmin) & (x <= xmax) & (y >= ymin) & (y <= ymax))


def radius_outlier_mask(
    xyz: ArrayLike,
    *,
    radius_m: float,
    min_neighbors: int,
    progress: Callable[[int, int], None] | None = None,
) -> NDArray[np.bool_]:
    """Radius outlier removal: keep points with >= ``min_neighbors`` others within ``radius_m``.

    Voxel pre-binning makes it fast on dense clouds: the points are binned into
    cubes of edge ``radius_m / sqrt(3)``, whose diagonal is ``radius_m``, so all
    points of one cube lie within ``radius_m`` of each other; every point of a cube
    holding more than ``min_neighbors`` points is kept without a query. Only the
    points of sparser cubes are counted with a cKDTree ball query.

    Parameters
    ----------
    xyz
        ``(N, 3)`` coordinates in metres.
    radius_m
        Search radius in metres (> 0); a neighbour at exactly ``radius_m`` counts.
    min_neighbors
        Neighbours (other points) a point needs to be kept (>= 1).
    progress
        Called as ``progress(done, total)`` with the number of queried points.

    Returns
    -------
    numpy.ndarray
        ``(N,)`` boolean mask, ``True`` for the inliers.

    Examples
    --------
    >>> import numpy as np
    >>> pts = np.array([[0, 0, 0], [0.05, 0, 0], [0, 0.05, 0], [5, 5, 5]], float)
    >>> radius_outlier_mask(pts, radius_m=0.1, min_neighbors=2).tolist()
    [True, True, True, False]
    """
    p = _points(xyz)
    r = float(radius_m)
    k = int(min_neighbors)
    if not math.isfinite(r) or r <= 0:
        raise InvalidParameterError(f"outlier radius must be > 0 metres, got {radius_m}")
    if k < 1:
        raise InvalidParameterError(f"outlier min neighbours must be >= 1, got {min_neighbors}")
    n = len(p)
    keep = np.zeros(n, dtype=bool)
    if n <= k:
        return keep
    edge = r / math.sqrt(3.0) * (1.0 - 1e-9)
    _, inverse, counts = np.unique(cell_keys(p, edge), return_inverse=True, return_counts=True)
    keep = counts[inverse] > k
    todo = np.flatnonzero(~keep)
    if len(todo):
        from scipy.spatial import cKDTree  # imported on use: scipy.spatial is slow to import

        tree = cKDTree(p)
        for start in range(0, len(todo), _QUERY_CHUNK):
            chunk = todo[start : start + _QUERY_CHUNK]
            found = tree.query_ball_point(p[chunk], r, return_length=True, workers=-1)
            keep[chunk] = np.asarray(found) - 1 >= k  # the point itself is in its ball
            if progress is not None:
                progress(min(start + _QUERY_CHUNK, len(todo)), len(todo))
    return np.asarray(keep)


def statistical_outlier_mask(xyz: ArrayLike, *, k: int, std_ratio: float) -> NDArray[np.bool_]:
    """Statistical outlier removal on the mean distance to the ``k`` nearest neighbours.

    For every point, ``d`` is the mean distance in metres to its ``k`` nearest other
    points; a point is kept when ``d <= mean(d) + std_ratio * std(d)`` over the cloud.

    Parameters
    ----------
    xyz
        ``(N, 3)`` coordinates in metres.
    k
        Neighbours per point (>= 1).
    std_ratio
        Threshold in standard deviations (> 0; PCL's ``setStddevMulThresh``).

    Examples
    --------
    >>> import numpy as np
    >>> g = np.stack(np.meshgrid(np.arange(5.0), np.arange(5.0), [0.0]), -1).reshape(-1, 3)
    >>> pts = np.vstack([g * 0.1, [[3.0, 3.0, 3.0]]])
    >>> statistical_outlier_mask(pts, k=4, std_ratio=2.0)[-1]
    np.False_
    """
    p = _points(xyz)
    kk = int(k)
    ratio = float(std_ratio)
    if kk < 1:
        raise InvalidParameterError(f"statistical outlier k must be >= 1, got {k}")
    if not math.isfinite(ratio) or ratio <= 0:
        raise InvalidParameterError(f"statistical outlier std ratio must be > 0, got {std_ratio}")
    n = len(p)
    if n <= kk:
        return np.zeros(n, dtype=bool)

    # the query returns (n, k + 1) distances and indices, 16 bytes each
    check_allocation(
        float(n) * (kk + 1) * 16.0,
        f"statistical outlier removal with k = {kk} over {n} points (--statistical K)",
        hint=f"use --statistical {max(1, int(memory_limit() / (16.0 * n)) - 1)} or less",
    )
    from scipy.spatial import cKDTree

    dist, _ = cKDTree(p).query(p, k=kk + 1, workers=-1)
    mean_d = np.asarray(dist, dtype=np.float64)[:, 1:].mean(axis=1)
    return np.asarray(mean_d <= mean_d.mean() + ratio * mean_d.std())
