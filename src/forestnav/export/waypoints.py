"""Thin a sampled smooth path to the waypoints an autopilot flies.

An autopilot flies *straight legs* between waypoints, not the B-spline the
planner smoothed. :func:`thin_waypoints` keeps as few samples of the curve as it
can while every straight leg between consecutive waypoints

1. is valid for the plan's checker (:class:`~forestnav.collision.GridChecker`:
   the same clearance margin and corner rule as the planner and its
   post-processing);
2. deviates from the curve by at most ``max_deviation_m``: the Hausdorff distance
   between the leg and the stretch of the curve it replaces, which for a
   polyline curve equals the largest distance of the curve's samples on that
   stretch to the leg (the curve projects continuously onto the whole leg, so no
   point of the leg is farther from the curve than that);
3. is at most ``waypoint_spacing_m`` long, and leaves room at its start for the
   smallest corner cut (``corner_m``: the corner triangle there is free,
   :mod:`forestnav.export.corners`);
4. for a mission whose altitudes follow the ground (:mod:`forestnav.export.altitude`),
   keeps the height above ground inside the flight band: the ground under the
   leg, sampled every quarter ground cell, departs from the straight altitude
   line between the leg's ends by no more than the band less the margin allows.

Algorithm: the curve is first densified by linear interpolation so that no
sample gap exceeds the spacing (the curve polyline itself is unchanged). Then a
greedy farthest-reach pass starts at the first sample and, from each waypoint,
tries the following samples in order until the length or deviation bound first
fails; the farthest sample whose leg is also collision-free becomes the next
waypoint. The first and last samples are always kept. A leg between two
consecutive samples is always accepted when the curve itself is free with the
margin, so thinning never fails on a valid curve; where even consecutive samples
collide with the inflated map the pass keeps every sample there ("forced" legs,
reported) -- the fall-back of keeping the samples.

The vertical bound (4) then splits the legs that break it, at points *on* the
leg (:meth:`~forestnav.export.altitude.VerticalBound.split`): the horizontal
track is unchanged, so bounds 1-3 still hold, and only the altitude line gets
more corners. A leg over ground without data cannot be split into the band; it
is kept and counted (``vertical_forced``), and the export refuses the mission.

Leg clearance (:func:`leg_clearances`) is the project's clearance metric
(:mod:`forestnav.metrics`) along each leg, so it compares directly with the
planned path's ``min_clearance_m``.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray

from forestnav.collision.checker import GridChecker, as_checker
from forestnav.collision.segment import segment_free_rule
from forestnav.collision.triangle import triangle_free
from forestnav.collision.voxel import VoxelChecker, segment_valid3
from forestnav.errors import InvalidParameterError
from forestnav.export._checks import points, positive
from forestnav.export.altitude import VerticalBound
from forestnav.geometry import as_points, dedupe, point_segment_distance, resample, segment_lengths
from forestnav.limits import check_allocation
from forestnav.maps.grid import GridMap

__all__ = [
    "DEFAULT_DEVIATION_CELLS",
    "Waypoints",
    "densify",
    "leg_clearances",
    "max_deviation",
    "thin_waypoints",
]

#: Default ``max_deviation_m`` in cells (multiplied by the map resolution).
DEFAULT_DEVIATION_CELLS = 0.25


@dataclass(frozen=True, eq=False)
class Waypoints:
    """Waypoints thinned from a curve, with what was checked.

    Attributes
    ----------
    cells
        ``(M, 2)`` waypoints in cell coordinates, first and last equal to the curve's.
    leg_clearance_m
        ``(L,)`` clearance of each leg in metres (:func:`leg_clearances`); ``L = M - 1``,
        or 1 for a one-waypoint path (its zero-length leg).
    worst_leg_clearance_m
        Minimum of ``leg_clearance_m``, metres.
    max_deviation_m
        Largest measured deviation of a leg from the curve, metres.
    tolerance_m
        The deviation bound used, metres.
    spacing_m
        The leg-length bound used, metres (``inf``: no bound).
    clearance_m
        The clearance margin the legs were checked with, metres.
    forced_legs
        Number of legs kept although they are not free on the inflated map
        (0 whenever the input curve is free with the margin).
    legs_free
        True when every leg is free on the raw (not inflated) map.
    vertical_splits
        Legs of the lateral thinning that the vertical bound split.
    vertical_added
        Waypoints added on those legs for the ground.
    vertical_forced
        Legs kept although they cross ground without data (the height above
        ground is unknown there; the export refuses the mission).
    """

    cells: NDArray[np.float64]
    leg_clearance_m: NDArray[np.float64]
    worst_leg_clearance_m: float
    max_deviation_m: float
    tolerance_m: float
    spacing_m: float
    clearance_m: float
    forced_legs: int
    legs_free: bool
    vertical_splits: int = 0
    vertical_added: int = 0
    vertical_forced: int = 0

    @property
    def count(self) -> int:
        """Number of waypoints ``M``."""
        return int(self.cells.shape[0])

    @property
    def legs_within_margin(self) -> bool:
        """True when every leg is free on the map inflated by ``clearance_m``."""
        return self.forced_legs == 0


# ---------------------------------------------------------------- geometry
@nb.njit(cache=True)
def _stretch_deviation(pts: NDArray[np.float64], i: int, j: int) -> float:
    worst = 0.0
    for k in range(i + 1, j):
        d = point_segment_distance(pts[k, 0], pts[k, 1], pts[i, 0], pts[i, 1], pts[j, 0], pts[j, 1])
        worst = max(worst, d)
    return worst


@nb.njit(cache=True)
def _corner_free(
    occ: NDArray[np.bool_],
    closed: bool,
    pts: NDArray[np.float64],
    h: int,
    i: int,
    j: int,
    corner: float,
) -> bool:
    """True when the corner triangle at ``i`` (legs ``h -> i -> j``) of radius ``corner`` is free.

    The radius is capped at half of each leg, as :mod:`forestnav.export.corners` caps it.
    """
    ax = pts[h, 0] - pts[i, 0]
    ay = pts[h, 1] - pts[i, 1]
    bx = pts[j, 0] - pts[i, 0]
    by = pts[j, 1] - pts[i, 1]
    la = math.sqrt(ax * ax + ay * ay)
    lb = math.sqrt(bx * bx + by * by)
    if la <= 0.0 or lb <= 0.0:
        return True
    r = min(corner, 0.5 * la, 0.5 * lb)
    wx = pts[i, 0]
    wy = pts[i, 1]
    return triangle_free(
        occ, wx, wy, wx + ax * r / la, wy + ay * r / la, wx + bx * r / lb, wy + by * r / lb, closed
    )


@nb.njit(cache=True)
def _greedy(
    occ: NDArray[np.bool_],
    closed: bool,
    pts: NDArray[np.float64],
    max_dev: float,
    max_len: float,
    corner: float,
) -> tuple[NDArray[np.int64], int]:
    n = pts.shape[0]
    keep = np.empty(n, dtype=np.int64)
    keep[0] = 0
    m = 1
    forced = 0
    i = 0
    h = -1  # the waypoint before i: the corner at i is h -> i -> j
    cap = n  # the next waypoint is chosen below cap (lowered when backing up)
    backups = 4 * n  # a bound on the backing up: the pass ends
    while i < n - 1:
        best = -1
        free = -1
        j = i + 1
        while j < cap:
            dx = pts[j, 0] - pts[i, 0]
            dy = pts[j, 1] - pts[i, 1]
            if j > i + 1:
                # length and deviation bounds: stop at their first failure
                if math.sqrt(dx * dx + dy * dy) > max_len:
                    break
                dev_ok = True
                for k in range(i + 1, j):
                    d = point_segment_distance(
                        pts[k, 0], pts[k, 1], pts[i, 0], pts[i, 1], pts[j, 0], pts[j, 1]
                    )
                    if d > max_dev:
                        dev_ok = False
                        break
                if not dev_ok:
                    break
            if segment_free_rule(occ, pts[i, 0], pts[i, 1], pts[j, 0], pts[j, 1], closed):
                free = j
                # the vehicle cuts the corner at i: its smallest triangle must be free too
                if h < 0 or corner <= 0.0 or _corner_free(occ, closed, pts, h, i, j, corner):
                    best = j
            j += 1
        if best < 0 and free > i and h >= 0 and backups > 0 and i > h + 1:
            # no corner at i has room: i was a bad choice from h; choose an earlier one
            backups -= 1
            m -= 1
            cap = i
            i = h
            h = keep[m - 2] if m >= 2 else -1
            continue
        if best < 0 and free > i:
            best = free  # no corner with room: the farthest free leg (corners.py decides)
        if best < 0:
            best = i + 1
            forced += 1
        keep[m] = best
        m += 1
        h = i
        i = best
        cap = n
    return keep[:m], forced


def _as_curve(curve_cells: ArrayLike) -> NDArray[np.float64]:
    return points(curve_cells, "path", "cells")


def densify(curve_cells: ArrayLike, max_gap_cells: float) -> NDArray[np.float64]:
    """Drop repeated samples and insert points so no gap exceeds ``max_gap_cells``.

    The inserted points lie on the polyline (:func:`forestnav.geometry.resample`),
    so the curve is unchanged; with ``max_gap_cells = inf`` only repeats are dropped.

    Examples
    --------
    >>> densify([[0, 0], [0, 0], [3, 0]], 1.0).tolist()
    [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0]]
    """
    return resample(dedupe(_as_curve(curve_cells)), max_gap_cells)


def max_deviation(curve_cells: ArrayLike, waypoint_cells: ArrayLike) -> float:
    """Hausdorff distance in *cells* between the curve and its waypoint polyline.

    Each waypoint must be a sample of ``curve_cells`` (as returned by
    :func:`thin_waypoints` on a densified curve); the curve samples between two
    waypoints are measured against the leg joining them.
    """
    pts = np.ascontiguousarray(_as_curve(curve_cells))
    wps = _as_curve(waypoint_cells)
    idx: list[int] = []
    start = 0
    for w in wps:
        d = np.hypot(*(pts[start:] - w).T)
        hit = int(np.argmin(d)) + start
        if d[hit - start] > 1e-9:
            raise InvalidParameterError("waypoints are not samples of the curve")
        idx.append(hit)
        start = hit
    return max(
        (float(_stretch_deviation(pts, a, b)) for a, b in itertools.pairwise(idx)),
        default=0.0,
    )


# --------------------------------------------------------------- clearance
def leg_clearances(grid: GridMap | GridChecker, points: ArrayLike) -> NDArray[np.float64]:
    """Clearance in metres of each leg of the polyline ``points`` (N x 2 cells).

    The project's clearance metric (:meth:`forestnav.collision.GridChecker.min_clearance`):
    distance to the nearest point of a raw obstacle cell, minimised over points
    sampled every <= 0.1 cell along the leg. A leg that touches an obstacle of
    the raw map (by the checker's corner rule) has clearance 0. A single point
    is one zero-length leg.

    Examples
    --------
    >>> import numpy as np
    >>> occ = np.zeros((5, 9), bool); occ[2, 8] = True
    >>> g = GridMap(occ, resolution=0.5)
    >>> leg_clearances(g, [[2, 1], [2, 3], [5, 3]]).round(3).tolist()
    [2.75, 1.275]
    """
    ch = as_checker(grid)
    raw = GridChecker.for_map(ch.grid, corner_cutting=ch.corner_cutting)
    pts = _as_curve(points)
    a = pts[:-1] if pts.shape[0] > 1 else pts
    b = pts[1:] if pts.shape[0] > 1 else pts
    free = raw.segments_are_free(a, b)
    out = np.zeros(a.shape[0])
    for n in np.flatnonzero(free):
        out[n] = raw.min_clearance(np.stack([a[n], b[n]]))
    return out


# ----------------------------------------------------------------- thinning
def thin_waypoints(
    checker: GridChecker | GridMap,
    curve_cells: ArrayLike,
    *,
    max_deviation_m: float | None = None,
    waypoint_spacing_m: float | None = None,
    vertical: VerticalBound | None = None,
    corner_m: float = 0.0,
) -> Waypoints:
    """Thin a sampled curve to waypoints whose straight legs stay clear (and in the band).

    Parameters
    ----------
    checker
        The plan's validity checker (its clearance margin and corner rule); a
        map means its checker without clearance.
    curve_cells
        ``(N, 2)`` samples of the smoothed path in cell coordinates, in flight order.
    max_deviation_m
        Largest allowed distance between a leg and the curve, metres;
        ``None`` means ``DEFAULT_DEVIATION_CELLS * grid.resolution`` (a quarter cell).
    waypoint_spacing_m
        Longest allowed leg, metres; ``None`` means no bound.
    vertical
        The ground bound of a mission whose altitudes follow the ground
        (:meth:`~forestnav.export.altitude.AltitudeMode.vertical_bound`): legs
        that break it are split on themselves
        (:meth:`~forestnav.export.altitude.VerticalBound.split`). ``None``: no
        vertical bound.
    corner_m
        The smallest corner cut a waypoint must leave room for, metres (the
        export's ``min_acceptance_radius_m``): a waypoint is kept only where the
        corner triangle of that radius (capped at half of each leg) is free too,
        so that :mod:`forestnav.export.corners` finds a radius for every corner.
        0: corners are not looked at.

    Returns
    -------
    Waypoints
        The waypoints (first and last curve samples always kept) and the checks.

    Examples
    --------
    >>> import numpy as np
    >>> g = GridMap(np.zeros((10, 10), bool), resolution=0.5)
    >>> curve = np.column_stack([np.linspace(1, 8, 15), np.full(15, 5.0)])
    >>> wp = thin_waypoints(g, curve, waypoint_spacing_m=2.0)
    >>> wp.cells.tolist()
    [[1.0, 5.0], [5.0, 5.0], [8.0, 5.0]]
    """
    ch = as_checker(checker)
    grid = ch.grid
    pts = _as_curve(curve_cells)
    if max_deviation_m is None:
        tol = DEFAULT_DEVIATION_CELLS * grid.resolution
    else:
        tol = positive("max_deviation_m", max_deviation_m, "metres")
    spacing = (
        math.inf
        if waypoint_spacing_m is None
        else positive("waypoint_spacing_m", waypoint_spacing_m, "metres", allow_inf=True)
    )
    res = grid.resolution
    if math.isfinite(spacing):
        # the densified curve: one point per `spacing` of path, plus the samples;
        # about 6 arrays of 16 bytes a point live at once (points, keep, waypoints)
        length = float(segment_lengths(dedupe(pts)).sum())
        n = length * res / spacing + pts.shape[0]
        check_allocation(
            n * 96.0,
            f"waypoints every {spacing:g} m along {length * res:.6g} m of path "
            "(waypoint_spacing_m)",
            hint="use a larger waypoint_spacing_m",
        )
    dense = np.ascontiguousarray(densify(pts, spacing / res))
    occ = ch.occupancy
    if dense.shape[0] == 1:
        keep = np.zeros(1, dtype=np.int64)
        forced = 0 if ch.segment_is_free(dense[0], dense[0]) else 1
    else:
        # tiny slack so a leg of exactly the bound is accepted despite rounding
        keep, forced = _greedy(
            occ, ch.closed, dense, tol / res + 1e-9, spacing / res + 1e-9, corner_m / res
        )
    cells = dense[keep]
    split = added = v_forced = 0
    if vertical is not None:
        cells, split, added, v_forced = vertical.split(cells)
    legs_a = cells[:-1] if cells.shape[0] > 1 else cells
    legs_b = cells[1:] if cells.shape[0] > 1 else cells
    raw = GridChecker.for_map(grid, corner_cutting=ch.corner_cutting)
    legs_free = bool(raw.segments_are_free(legs_a, legs_b).all())
    clear = leg_clearances(ch, cells)
    dev = max(
        (float(_stretch_deviation(dense, int(i), int(j))) for i, j in itertools.pairwise(keep)),
        default=0.0,
    )
    return Waypoints(
        cells=cells,
        leg_clearance_m=clear,
        worst_leg_clearance_m=float(np.min(clear)),
        max_deviation_m=dev * res,
        tolerance_m=tol,
        spacing_m=spacing,
        clearance_m=ch.clearance_m,
        forced_legs=int(forced),
        legs_free=legs_free,
        vertical_splits=int(split),
        vertical_added=int(added),
        vertical_forced=int(v_forced),
    )


# ------------------------------------------------------------------ thinning
@nb.njit(cache=True, inline="always")
def _dist3(p: NDArray[np.float64], a: NDArray[np.float64], b: NDArray[np.float64]) -> float:
    """Distance from point ``p`` to the segment ``a-b`` (3D)."""
    dx, dy, dz = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    ll = dx * dx + dy * dy + dz * dz
    t = 0.0
    if ll > 0:
        t = ((p[0] - a[0]) * dx + (p[1] - a[1]) * dy + (p[2] - a[2]) * dz) / ll
        t = min(max(t, 0.0), 1.0)
    ex = p[0] - a[0] - t * dx
    ey = p[1] - a[1] - t * dy
    ez = p[2] - a[2] - t * dz
    return math.sqrt(ex * ex + ey * ey + ez * ez)


@nb.njit(cache=True)
def _greedy3(
    occ: NDArray[np.bool_],
    climb_tan: float,
    pts: NDArray[np.float64],
    max_dev: float,
    max_len: float,
) -> tuple[NDArray[np.int64], int, float]:
    """Farthest reach in 3D: the 2D thinning's pass (:mod:`forestnav.export.waypoints`)."""
    n = pts.shape[0]
    keep = np.empty(n, dtype=np.int64)
    keep[0] = 0
    m = 1
    forced = 0
    worst = 0.0
    i = 0
    while i < n - 1:
        best = -1
        best_dev = 0.0
        j = i + 1
        while j < n:
            dev = 0.0
            if j > i + 1:
                d = pts[j] - pts[i]
                if math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) > max_len:
                    break
                for k in range(i + 1, j):
                    dev = max(dev, _dist3(pts[k], pts[i], pts[j]))
                    if dev > max_dev:
                        break
                if dev > max_dev:
                    break
            a = pts[i]
            b = pts[j]
            if segment_valid3(occ, climb_tan, a[0], a[1], a[2], b[0], b[1], b[2]):
                best = j
                best_dev = dev
            j += 1
        if best < 0:
            best = i + 1
            forced += 1
        worst = max(worst, best_dev)
        keep[m] = best
        m += 1
        i = best
    return keep[:m], forced, worst


def thin_waypoints3d(
    checker: VoxelChecker,
    path_voxels: ArrayLike,
    *,
    max_deviation_m: float | None = None,
    waypoint_spacing_m: float | None = None,
) -> Waypoints:
    """Thin a 3D path (voxel coordinates) to waypoints whose straight legs are valid.

    Every leg is valid for ``checker`` (clearance, height limits, climb limit),
    within ``max_deviation_m`` (default a quarter voxel) of the curve it
    replaces (3D distance) and at most ``waypoint_spacing_m`` long (3D length).
    The returned :class:`~forestnav.export.waypoints.Waypoints` has ``(M, 3)`` cells.
    """
    vmap = checker.grid
    res = vmap.resolution
    pts = as_points(path_voxels, 3, what="path", unit="voxels")
    tol = 0.25 * res if max_deviation_m is None else positive("max_deviation_m", max_deviation_m)
    spacing = (
        math.inf
        if waypoint_spacing_m is None
        else positive("waypoint_spacing_m", waypoint_spacing_m, "metres", allow_inf=True)
    )
    base = dedupe(pts)
    if math.isfinite(spacing):
        length = float(segment_lengths(base).sum())
        n = length * res / spacing + pts.shape[0]
        check_allocation(
            n * 120.0,
            f"waypoints every {spacing:g} m along {length * res:.6g} m of path "
            "(waypoint_spacing_m)",
            hint="use a larger waypoint_spacing_m",
        )
    dense = np.ascontiguousarray(resample(base, spacing / res), dtype=np.float64)
    if dense.shape[0] == 1:
        keep = np.zeros(1, dtype=np.int64)
        forced = 0 if checker.segment_is_free(dense[0], dense[0]) else 1
        worst = 0.0
    else:
        keep, forced, worst = _greedy3(
            checker.occupancy, checker.climb_tan, dense, tol / res + 1e-9, spacing / res + 1e-9
        )
    cells = dense[keep]
    return waypoints3d(checker, cells, worst * res, tol, spacing, int(forced))


def waypoints3d(
    checker: VoxelChecker,
    cells: NDArray[np.float64],
    deviation_m: float,
    tol: float,
    spacing: float,
    forced: int,
    split: int = 0,
    added: int = 0,
) -> Waypoints:
    a = cells[:-1] if cells.shape[0] > 1 else cells
    b = cells[1:] if cells.shape[0] > 1 else cells
    raw = VoxelChecker.for_map(checker.grid)
    legs_free = bool(raw.segments_are_free(a, b).all())
    clear = np.array(
        [raw.min_clearance(np.stack([p, q])) for p, q in zip(a, b, strict=True)], dtype=np.float64
    )
    return Waypoints(
        cells=cells,
        leg_clearance_m=clear,
        worst_leg_clearance_m=float(np.min(clear)),
        max_deviation_m=float(deviation_m),
        tolerance_m=float(tol),
        spacing_m=float(spacing),
        clearance_m=checker.clearance_m,
        forced_legs=forced,
        legs_free=legs_free,
        vertical_splits=split,
        vertical_added=added,
    )
