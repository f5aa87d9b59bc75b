"""Path metrics, defined once and used by the CLI, the experiments and the benchmarks.

All functions take a path as an ``(N, 2)`` array of continuous cell points
``(x, y)`` (x = column, y = row from the top; cell centres at integers).

Definitions
-----------
length
    Sum of the Euclidean lengths of the polyline's segments, in cells;
    ``length_m`` multiplies by the map resolution.
heading change
    At an interior vertex, the unsigned angle in [0, pi] between the incoming and
    the outgoing segment. Zero-length segments (repeated points) are dropped first.
turning point
    An interior vertex whose heading change exceeds ``TURN_EPS = 1e-6`` rad. A
    grid path that goes straight through a cell has no turning point there; the
    endpoints are never turning points. For a *sampled smooth curve*
    (``curve=True``, e.g. the B-spline of the ``improved`` pipeline) every
    sample bends a little, so a turning point there is a kink: a sample whose
    heading change exceeds ``CURVE_KINK_RAD`` (30 degrees). The smoother
    (:func:`~forestnav.postprocess.smooth_bspline`) samples its curve so that the
    heading turns by about 10 degrees at most between samples, while a sharp corner
    left in a curve turns by its full angle at one sample.
total turning angle
    Sum of the heading changes over all interior vertices, in degrees. For a
    sampled smooth curve this is the sum over its samples, i.e. a discrete
    approximation of the integral of |curvature| along the curve.
clearance
    Distance in metres from a point to the centre of the nearest obstacle cell
    (obstacle cells are treated as points at their centres, as
    :meth:`GridMap.inflate` does, so a path planned with ``clearance_m = c`` has
    clearance > c). Cells outside the map do not count: the planners never leave
    the map, and counting its edge would make every corner start look unsafe.
    A map without obstacles has infinite clearance. The minimum clearance of a
    path is taken over points sampled along every segment at spacing <= ``0.1``
    cell (both endpoints included) and is exact for those points (a k-d tree over
    the obstacle cells that border free space, which always contain the nearest
    obstacle centre of a free point).
curvature
    For a sampled curve, the Menger curvature of each three consecutive samples
    (1 / radius of the circle through them), in 1/m; ``max_curvature`` is the
    largest. For a polyline with sharp corners it is large and mostly tells how
    short the segments beside the corner are.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.ndimage import binary_dilation
from scipy.spatial import cKDTree

from forestnav.maps.grid import GridMap, occupancy_digest

__all__ = [
    "CURVE_KINK_RAD",
    "SAMPLE_SPACING",
    "TURN_EPS",
    "clearances",
    "heading_changes",
    "max_curvature",
    "min_clearance",
    "path_length",
    "path_metrics",
    "resample",
    "total_turning_angle_deg",
    "turning_points",
]

TURN_EPS = 1e-6
CURVE_KINK_RAD = math.radians(30.0)
SAMPLE_SPACING = 0.1


def _as_path(path: ArrayLike) -> NDArray[np.float64]:
    return np.asarray(path, dtype=np.float64).reshape(-1, 2)


def _dedup(p: NDArray[np.float64]) -> NDArray[np.float64]:
    if p.shape[0] < 2:
        return p
    keep = np.ones(p.shape[0], dtype=bool)
    keep[1:] = np.any(np.abs(np.diff(p, axis=0)) > 1e-12, axis=1)
    return p[keep]


def path_length(path: ArrayLike) -> float:
    """Polyline length in cells.

    >>> path_length([[0, 0], [3, 4], [3, 5]])
    6.0
    """
    p = _as_path(path)
    if p.shape[0] < 2:
        return 0.0
    return float(np.hypot(*np.diff(p, axis=0).T).sum())


def heading_changes(path: ArrayLike) -> NDArray[np.float64]:
    """Unsigned heading change (rad, in [0, pi]) at each interior vertex."""
    p = _dedup(_as_path(path))
    if p.shape[0] < 3:
        return np.zeros(0)
    d = np.diff(p, axis=0)
    a0, a1 = d[:-1], d[1:]
    cross = a0[:, 0] * a1[:, 1] - a0[:, 1] * a1[:, 0]
    dot = (a0 * a1).sum(axis=1)
    return np.abs(np.arctan2(cross, dot))


def turning_points(path: ArrayLike, *, curve: bool = False) -> int:
    """Number of interior vertices whose heading changes by more than ``TURN_EPS`` rad.

    With ``curve=True`` the threshold is ``CURVE_KINK_RAD`` (kinks of a sampled curve).

    >>> turning_points([[0, 0], [1, 0], [2, 0], [2, 1], [3, 2]])
    2
    """
    eps = CURVE_KINK_RAD if curve else TURN_EPS
    return int((heading_changes(path) > eps).sum())


def total_turning_angle_deg(path: ArrayLike) -> float:
    """Sum of the heading changes along the path, in degrees.

    >>> round(total_turning_angle_deg([[0, 0], [1, 0], [1, 1], [2, 1]]), 6)
    180.0
    """
    return float(np.degrees(heading_changes(path).sum()))


def resample(path: ArrayLike, spacing: float = SAMPLE_SPACING) -> NDArray[np.float64]:
    """Points along the polyline at spacing <= ``spacing`` cells, every vertex kept."""
    p = _as_path(path)
    if p.shape[0] < 2:
        return p.copy()
    out = [p[:1]]
    for a, b in zip(p[:-1], p[1:], strict=True):
        n = max(1, math.ceil(float(np.hypot(*(b - a))) / spacing))
        t = np.arange(1, n + 1, dtype=np.float64)[:, None] / n
        out.append(a + t * (b - a))
    return np.concatenate(out)


_TREES: OrderedDict[tuple[Any, ...], cKDTree | None] = OrderedDict()


def _obstacle_tree(occ: NDArray[np.bool_]) -> cKDTree | None:
    """k-d tree of the obstacle cells (x, y) that border free space (None without obstacles)."""
    key = (occ.shape, occupancy_digest(occ))
    if key in _TREES:
        _TREES.move_to_end(key)
        return _TREES[key]
    border = occ & binary_dilation(~occ, structure=np.ones((3, 3), bool))
    ys, xs = np.nonzero(border)
    tree = cKDTree(np.stack([xs, ys], axis=1).astype(np.float64)) if xs.size else None
    _TREES[key] = tree
    if len(_TREES) > 8:
        _TREES.popitem(last=False)
    return tree


def clearances(grid: GridMap, points: ArrayLike) -> NDArray[np.float64]:
    """Clearance (metres) of each point: distance to the nearest obstacle cell centre."""
    pts = _as_path(points)
    tree = _obstacle_tree(np.ascontiguousarray(grid.occupancy))
    if tree is None or pts.shape[0] == 0:
        return np.full(pts.shape[0], np.inf)
    d, _ = tree.query(pts)
    return np.asarray(d, dtype=np.float64) * grid.resolution


def min_clearance(grid: GridMap, path: ArrayLike, spacing: float = SAMPLE_SPACING) -> float:
    """Smallest clearance (metres) over points sampled along the path every <= ``spacing`` cells."""
    p = _as_path(path)
    if p.shape[0] == 0:
        return math.nan
    return float(clearances(grid, resample(p, spacing)).min())


def max_curvature(path: ArrayLike, resolution: float = 1.0) -> float:
    """Largest Menger curvature over consecutive sample triples, in 1/m (0 for a straight line)."""
    p = _dedup(_as_path(path)) * resolution
    if p.shape[0] < 3:
        return 0.0
    a, b, c = p[:-2], p[1:-1], p[2:]
    ab = np.hypot(*(b - a).T)
    bc = np.hypot(*(c - b).T)
    ca = np.hypot(*(a - c).T)
    cross = np.abs((b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0])
    denom = ab * bc * ca
    with np.errstate(divide="ignore", invalid="ignore"):
        k = np.where(denom > 0, 2.0 * cross / denom, 0.0)
    return float(k.max())


def path_metrics(
    grid: GridMap, path: ArrayLike, result: Any = None, *, curve: bool | None = None
) -> dict[str, Any]:
    """Every metric of a path as one JSON-able dict (the CLI's ``metrics`` object).

    Parameters
    ----------
    grid
        The map the path is measured against (clearance uses its raw occupancy).
    path
        ``(N, 2)`` cell points.
    result
        Optional :class:`~forestnav.planning.problem.PlanResult` whose search
        statistics are added (``nodes_expanded``, ``nodes_generated``, ``time_s``).
    curve
        Treat the path as a sampled smooth curve when counting turning points;
        ``None`` takes it from ``result.flags["curve"]`` (set by smoothing pipelines).
    """
    if curve is None:
        curve = bool(result is not None and result.flags.get("curve", False))
    p = _as_path(path)
    length = path_length(p)
    out: dict[str, Any] = {
        "length": length,
        "length_m": length * grid.resolution,
        "turning_points": turning_points(p, curve=curve),
        "total_turning_angle_deg": total_turning_angle_deg(p),
        "min_clearance_m": min_clearance(grid, p) if p.shape[0] else None,
        "max_curvature_per_m": max_curvature(p, grid.resolution),
        "waypoints": int(p.shape[0]),
    }
    if result is not None:
        out["nodes_expanded"] = int(result.stats.expanded)
        out["nodes_generated"] = int(result.stats.generated)
        out["time_s"] = float(result.stats.time_s)
        out["cost"] = float(result.stats.cost) if math.isfinite(result.stats.cost) else None
    return out
