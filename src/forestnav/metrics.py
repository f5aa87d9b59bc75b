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
    clearance > c). The obstacles are the *raw* ones, blocked before any
    inflation (unknown cells included): a map inflated by ``forestnav ingest
    --inflate`` reports the distance to the trunks, not to the inflated disks.
    Cells outside the map do not count: the planners never leave
    the map, and counting its edge would make every corner start look unsafe.
    A map without obstacles has infinite clearance. The minimum clearance of a
    path is taken over points sampled along every segment at spacing <= ``0.1``
    cell (both endpoints included) and is exact for those points
    (:meth:`forestnav.collision.GridChecker.clearance_at`).
curvature
    For a sampled curve, the Menger curvature of each three consecutive samples
    (1 / radius of the circle through them), in 1/m; ``max_curvature`` is the
    largest. For a polyline with sharp corners it is large and mostly tells how
    short the segments beside the corner are.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from forestnav.collision.checker import CLEARANCE_SPACING, GridChecker, as_checker
from forestnav.geometry import TURN_EPS, dedupe, heading_changes, path_length, resample
from forestnav.maps.grid import GridMap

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

CURVE_KINK_RAD = math.radians(30.0)
SAMPLE_SPACING = CLEARANCE_SPACING


def _as_path(path: ArrayLike) -> NDArray[np.float64]:
    return np.asarray(path, dtype=np.float64).reshape(-1, 2)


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


def clearances(grid: GridMap | GridChecker, points: ArrayLike) -> NDArray[np.float64]:
    """Clearance (metres) of each point: distance to the nearest raw obstacle cell centre."""
    return as_checker(grid).clearance_at(points)


def min_clearance(
    grid: GridMap | GridChecker, path: ArrayLike, spacing: float = SAMPLE_SPACING
) -> float:
    """Smallest clearance (metres) over points sampled along the path every <= ``spacing`` cells."""
    return as_checker(grid).min_clearance(path, spacing)


def max_curvature(path: ArrayLike, resolution: float = 1.0) -> float:
    """Largest Menger curvature over consecutive sample triples, in 1/m (0 for a straight line)."""
    p = dedupe(_as_path(path)) * resolution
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
    grid: GridMap | GridChecker, path: ArrayLike, result: Any = None, *, curve: bool | None = None
) -> dict[str, Any]:
    """Every metric of a path as one JSON-able dict (the CLI's ``metrics`` object).

    Parameters
    ----------
    grid
        The map (or its checker) the path is measured against; clearance is
        measured to the raw obstacles either way.
    path
        ``(N, 2)`` cell points.
    result
        Optional :class:`~forestnav.planning.result.PlanResult` whose search
        statistics are added (``nodes_expanded``, ``nodes_generated``, ``time_s``).
    curve
        Treat the path as a sampled smooth curve when counting turning points;
        ``None`` takes it from ``result.flags["curve"]`` (set by smoothing pipelines).
    """
    if curve is None:
        curve = bool(result is not None and result.flags.get("curve", False))
    checker = as_checker(grid)
    p = _as_path(path)
    length = path_length(p)
    out: dict[str, Any] = {
        "length": length,
        "length_m": length * checker.grid.resolution,
        "turning_points": turning_points(p, curve=curve),
        "total_turning_angle_deg": total_turning_angle_deg(p),
        "min_clearance_m": checker.min_clearance(p) if p.shape[0] else None,
        "max_curvature_per_m": max_curvature(p, checker.grid.resolution),
        "waypoints": int(p.shape[0]),
    }
    if result is not None:
        out["nodes_expanded"] = int(result.stats.expanded)
        out["nodes_generated"] = int(result.stats.generated)
        out["time_s"] = float(result.stats.time_s)
        out["cost"] = float(result.stats.cost) if math.isfinite(result.stats.cost) else None
    return out
