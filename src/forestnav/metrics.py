"""Path metrics, defined once and used by the CLI, the experiments and the benchmarks.

All functions take a path as an ``(N, 2)`` array of continuous cell points
``(x, y)`` (x = column, y = row from the top; cell centres at integers), or on a
voxel map an ``(N, 3)`` array of voxel points ``(x, y, z)`` (z up, heights above
ground); every definition holds in both, with 3D segments and angles.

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
    Distance in metres from a point to the nearest obstacle cell, the cell taken
    as its whole closed square (cube), so a path planned with ``clearance_m = c``
    keeps at least ``c`` from every obstacle (see :mod:`forestnav.collision.checker`).
    The obstacles are the *raw* ones, blocked before any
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
climb (3D)
    The climb angle of a segment is ``atan(|dz| / hypot(dx, dy))``
    (:func:`~forestnav.geometry.climb_angles`); ``max_climb_deg`` is the steepest
    segment, ``total_ascent_m`` / ``total_descent_m`` sum the rises and drops, and
    ``min_height_m`` / ``max_height_m`` are the lowest and highest waypoint heights
    above ground.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from forestnav.collision.checker import CLEARANCE_SPACING
from forestnav.collision.protocol import Checker, checker_of
from forestnav.geometry import (
    TURN_EPS,
    climb_angles,
    dedupe,
    heading_changes,
    path_length,
    resample,
)
from forestnav.maps.grid import GridMap
from forestnav.maps.voxel import VoxelMap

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


def _as_path(path: ArrayLike, dim: int = 2) -> NDArray[np.float64]:
    return np.asarray(path, dtype=np.float64).reshape(-1, dim)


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


def clearances(grid: GridMap | VoxelMap | Checker, points: ArrayLike) -> NDArray[np.float64]:
    """Clearance (metres) of each point: distance to the nearest raw obstacle cell (voxel)."""
    return checker_of(grid).clearance_at(points)


def min_clearance(
    grid: GridMap | VoxelMap | Checker, path: ArrayLike, spacing: float = SAMPLE_SPACING
) -> float:
    """Smallest clearance (metres) over points sampled along the path every <= ``spacing`` cells."""
    return checker_of(grid).min_clearance(path, spacing)


def max_curvature(path: ArrayLike, resolution: float = 1.0) -> float:
    """Largest Menger curvature ``2 |AB x AC| / (|AB| |BC| |CA|)`` of sample triples, in 1/m.

    0 for a straight line; ``path`` is ``(N, 2)`` or ``(N, 3)``.

    >>> round(max_curvature([[0, 0, 0], [1, 1, 0], [2, 0, 0]]), 6)
    1.0
    """
    q = np.asarray(path, dtype=np.float64)
    p = dedupe(q.reshape(-1, q.shape[-1] if q.ndim == 2 else 2)) * resolution
    if p.shape[0] < 3:
        return 0.0
    a, b, c = p[:-2], p[1:-1], p[2:]
    if p.shape[1] == 2:
        ab = np.hypot(*(b - a).T)
        bc = np.hypot(*(c - b).T)
        ca = np.hypot(*(a - c).T)
        cross = np.abs((b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0])
        denom = ab * bc * ca
    else:
        cross = np.linalg.norm(np.cross(b - a, c - a), axis=1)
        denom = np.linalg.norm(b - a, axis=1) * np.linalg.norm(c - b, axis=1)
        denom *= np.linalg.norm(a - c, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        k = np.where(denom > 0, 2.0 * cross / denom, 0.0)
    return float(k.max())


def path_metrics(
    grid: GridMap | VoxelMap | Checker,
    path: ArrayLike,
    result: Any = None,
    *,
    curve: bool | None = None,
) -> dict[str, Any]:
    """Every metric of a path as one JSON-able dict (the CLI's ``metrics`` object).

    Parameters
    ----------
    grid
        The map (or its checker) the path is measured against; clearance is
        measured to the raw obstacles either way. On a voxel map the climb and
        height metrics are added.
    path
        ``(N, 2)`` cell points, or ``(N, 3)`` voxel points on a voxel map.
    result
        Optional :class:`~forestnav.planning.result.PlanResult` whose search
        statistics are added (``nodes_expanded``, ``nodes_generated``, ``time_s``,
        ``cost``).
    curve
        Treat the path as a sampled smooth curve when counting turning points;
        ``None`` takes it from ``result.flags["curve"]`` (set by smoothing pipelines).

    Examples
    --------
    >>> vm = VoxelMap(np.zeros((3, 4, 4), bool), resolution=0.5)
    >>> m = path_metrics(vm, [[0, 0, 0], [2, 0, 0], [3, 0, 1]])
    >>> m["length"] == 2 + 2 ** 0.5, m["max_climb_deg"], m["total_ascent_m"], m["turning_points"]
    (True, 45.0, 0.5, 1)
    """
    if curve is None:
        curve = bool(result is not None and result.flags.get("curve", False))
    checker = checker_of(grid)
    p = _as_path(path, checker.dim)
    r = checker.grid.resolution
    length = path_length(p)
    out: dict[str, Any] = {
        "length": length,
        "length_m": length * r,
        "turning_points": turning_points(p, curve=curve),
        "total_turning_angle_deg": total_turning_angle_deg(p),
    }
    if checker.dim == 3:
        climbs = climb_angles(p)
        dz = np.diff(p[:, 2]) * r if p.shape[0] > 1 else np.zeros(0)
        heights = checker.grid.origin[2] + (p[:, 2] + 0.5) * r
        out.update(
            max_climb_deg=float(np.degrees(climbs.max())) if climbs.size else 0.0,
            total_ascent_m=float(dz[dz > 0].sum()) + 0.0,
            total_descent_m=float(-dz[dz < 0].sum()) + 0.0,
            min_height_m=float(heights.min()) if p.shape[0] else None,
            max_height_m=float(heights.max()) if p.shape[0] else None,
        )
    out.update(
        min_clearance_m=checker.min_clearance(p) if p.shape[0] else None,
        max_curvature_per_m=max_curvature(p, r),
        waypoints=int(p.shape[0]),
    )
    if result is not None:
        out["nodes_expanded"] = int(result.stats.expanded)
        out["nodes_generated"] = int(result.stats.generated)
        out["time_s"] = float(result.stats.time_s)
        out["cost"] = float(result.stats.cost) if math.isfinite(result.stats.cost) else None
    return out
