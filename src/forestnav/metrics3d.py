"""Metrics of 3D paths, from the one geometry module (:mod:`forestnav.geometry`).

Paths are ``(N, 3)`` voxel points ``(x, y, z)`` on a
:class:`~forestnav.maps.voxel.VoxelMap` (z up, heights above ground).

Definitions
-----------
length
    Sum of the 3D Euclidean segment lengths, in voxels; ``length_m`` in metres.
heading change, turning points, total turning angle
    As in 2D (:mod:`forestnav.metrics`), with the angle between 3D segments
    (:func:`~forestnav.geometry.heading_changes` in any dimension); a sampled
    smooth curve counts kinks above 30 degrees as turning points.
climb
    The climb angle of a segment is ``atan(|dz| / hypot(dx, dy))``
    (:func:`~forestnav.geometry.climb_angles`); ``max_climb_deg`` is the steepest
    segment, ``total_ascent_m`` / ``total_descent_m`` sum the rises and drops, and
    ``min_height_m`` / ``max_height_m`` are the lowest and highest waypoint heights
    above ground.
clearance
    Distance in metres from points sampled every <= 0.1 voxel along the path to
    the nearest raw obstacle voxel centre (exact:
    :meth:`~forestnav.collision.voxel.VoxelChecker.min_clearance`).
curvature
    Menger curvature of consecutive sample triples in 3D, 1/m.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from forestnav.collision.voxel import VoxelChecker, as_voxel_checker
from forestnav.geometry import climb_angles, dedupe, heading_changes, path_length
from forestnav.maps.voxel import VoxelMap
from forestnav.metrics import CURVE_KINK_RAD, TURN_EPS

__all__ = ["max_curvature3", "path_metrics3d"]


def _as_path(path: ArrayLike) -> NDArray[np.float64]:
    return np.asarray(path, dtype=np.float64).reshape(-1, 3)


def max_curvature3(path: ArrayLike, resolution: float = 1.0) -> float:
    """Largest Menger curvature ``2 |AB x AC| / (|AB| |BC| |CA|)`` of sample triples, 1/m.

    >>> round(max_curvature3([[0, 0, 0], [1, 1, 0], [2, 0, 0]]), 6)
    1.0
    """
    p = dedupe(_as_path(path)) * resolution
    if p.shape[0] < 3:
        return 0.0
    a, b, c = p[:-2], p[1:-1], p[2:]
    cross = np.linalg.norm(np.cross(b - a, c - a), axis=1)
    denom = np.linalg.norm(b - a, axis=1) * np.linalg.norm(c - b, axis=1)
    denom *= np.linalg.norm(a - c, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        k = np.where(denom > 0, 2.0 * cross / denom, 0.0)
    return float(k.max())


def path_metrics3d(
    grid: VoxelMap | VoxelChecker,
    path: ArrayLike,
    result: Any = None,
    *,
    curve: bool | None = None,
) -> dict[str, Any]:
    """Every metric of a 3D path as one JSON-able dict (the CLI's ``metrics`` object).

    ``result`` adds the search statistics (``nodes_expanded``, ``nodes_generated``,
    ``time_s``, ``cost``); ``curve`` (default: ``result.flags["curve"]``) counts
    turning points as kinks of a sampled curve.

    Examples
    --------
    >>> vm = VoxelMap(np.zeros((3, 4, 4), bool), resolution=0.5)
    >>> m = path_metrics3d(vm, [[0, 0, 0], [2, 0, 0], [3, 0, 1]])
    >>> m["length"] == 2 + 2 ** 0.5, m["max_climb_deg"], m["total_ascent_m"], m["turning_points"]
    (True, 45.0, 0.5, 1)
    """
    if curve is None:
        curve = bool(result is not None and result.flags.get("curve", False))
    ch = as_voxel_checker(grid)
    vm = ch.grid
    p = _as_path(path)
    r = vm.resolution
    turns = heading_changes(p)
    climbs = climb_angles(p)
    dz = np.diff(p[:, 2]) * r if p.shape[0] > 1 else np.zeros(0)
    heights = vm.origin[2] + (p[:, 2] + 0.5) * r
    length = path_length(p)
    out: dict[str, Any] = {
        "length": length,
        "length_m": length * r,
        "turning_points": int((turns > (CURVE_KINK_RAD if curve else TURN_EPS)).sum()),
        "total_turning_angle_deg": float(np.degrees(turns.sum())),
        "max_climb_deg": float(np.degrees(climbs.max())) if climbs.size else 0.0,
        "total_ascent_m": float(dz[dz > 0].sum()) + 0.0,
        "total_descent_m": float(-dz[dz < 0].sum()) + 0.0,
        "min_height_m": float(heights.min()) if p.shape[0] else None,
        "max_height_m": float(heights.max()) if p.shape[0] else None,
        "min_clearance_m": ch.min_clearance(p) if p.shape[0] else None,
        "max_curvature_per_m": max_curvature3(p, r),
        "waypoints": int(p.shape[0]),
    }
    if result is not None:
        out["nodes_expanded"] = int(result.stats.expanded)
        out["nodes_generated"] = int(result.stats.generated)
        out["time_s"] = float(result.stats.time_s)
        out["cost"] = float(result.stats.cost) if math.isfinite(result.stats.cost) else None
    return out
