"""Missions from 3D paths: waypoints that carry their own heights above ground.

A path planned on a :class:`~forestnav.maps.voxel.VoxelMap` is a polyline in
voxel coordinates whose ``z`` is a **height above ground** (the map's layers
are bands of heights above ground). :func:`build_mission3d` makes it a mission
with the same files, frames and summary as the 2D export
(:mod:`forestnav.export.mission`):

Altitudes
---------
Waypoint ``k`` at planned height ``h_k`` above ground is written, as in 2D
(:mod:`forestnav.export.altitude`), in

* ``MAV_FRAME_GLOBAL_RELATIVE_ALT`` (3) at ``alt_k = h_k + ground(k) - ground(home)``
  when the map has a ground model (home is the start; its altitude above mean
  sea level is the ground there when the vertical datum is known);
* the same frame at ``alt_k = h_k`` when the map has no ground model (a
  synthetic map in heights above ground): ``h_k`` above take-off, which is
  ``h_k`` above ground only on level ground (stated in the altitude line). An
  OctoMap's heights are in its builder's frame (``z_frame: octomap``), which says
  nothing of the ground: no mission is made from it;
* ``MAV_FRAME_GLOBAL_TERRAIN_ALT`` (10) at ``h_k`` with ``altitude_frame="terrain"``:
  the vehicle holds its height above the terrain itself.

The take-off climbs to ``h_0``.

What the vehicle flies
----------------------
An autopilot flies a straight line in *altitude* between two waypoints. In the
relative frame over a ground model, the height above ground it flies along a
leg ``a -> b`` at fraction ``t`` is::

    h(t) = h_a + t (h_b - h_a) + [g_a + t (g_b - g_a)] - g(x(t), y(t))

the planned leg plus the ground's chord less the ground. Where the ground
bulges above its chord (a ridge) the vehicle flies lower than planned; over a
hollow, higher. So:

1. the 3D path is thinned to legs that are valid for the plan's voxel checker
   (clearance margin, height limits, climb limit) and stay within
   ``max_deviation_m`` of the curve and ``waypoint_spacing_m`` long
   (:func:`thin_waypoints3d`, the 2D thinning's farthest-reach pass in 3D);
2. every leg whose ground departs from its chord by more than a quarter voxel
   is split at points *on the planned leg*
   (:meth:`~forestnav.export.altitude.VerticalBound.split`, as in 2D), and a
   leg whose flight the verification below still refuses is split on itself
   where it fails, until it passes or cannot be split
   (:func:`split_for_ground`);
3. the flight of every leg is **verified** (:func:`verify_flight3d`): sampled
   at most a quarter of a voxel and of a ground cell apart horizontally, and at
   every crossing of the ground cells' centre lines, in world ``x, y`` and
   flown height, converted to voxel coordinates, and the polyline through the
   samples walked through the checker's occupancy (the inflated obstacles, the
   height limits, and the map's layers and bounds: outside them is blocked).
   A mission that fails is refused with one line naming where; nothing is
   written.

In the terrain frame, and without a ground model (flat ground assumed), the
flown height is the planned one interpolated: the legs are checked in voxel
coordinates as they are.

The vertical margin and the corners
-----------------------------------
As in 2D, the flight keeps ``vertical_margin_m`` inside the map's band: the
export's checker (:func:`export_checker3d`) blocks every layer whose voxels
reach below ``lo + margin`` or above ``hi - margin``, so a vehicle anywhere in a
free voxel keeps the band less the margin; ``forestnav plan --export`` plans on
that checker. Each waypoint's acceptance radius is the largest whose corner cut
keeps the voxels free (:mod:`forestnav.export.corners`; the ArduPilot model
likewise): the cut's surface, the triangle between the waypoint and the points
at the radius along its legs with the flown height over every point of it
(the planned heights linear over the triangle, plus the ground's plane through
its corners less the ground), sampled at most a quarter voxel and a quarter
ground cell apart and its small triangles checked against the voxels
(:func:`~forestnav.collision.triangle.triangle_free3`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray

from forestnav.collision.triangle import triangle_free3
from forestnav.collision.voxel import VoxelChecker, segment_blocker3, segment_valid3
from forestnav.errors import ForestnavError, InvalidParameterError
from forestnav.export._checks import positive
from forestnav.export.altitude import (
    SAMPLES_PER_GROUND_CELL,
    AltitudeMode,
    VerticalBound,
    export_ground,
)
from forestnav.export.corners import plan_corners
from forestnav.export.flight import summary_of
from forestnav.export.formats import MissionData, _yaws
from forestnav.export.geo import Georeference
from forestnav.export.mission import (
    MAX_MISSION_ITEMS,
    ExportOptions,
    Mission,
    check_item_total,
    check_spacing_items,
    check_vehicle_margin,
    legs_summary,
)
from forestnav.export.vehicle import margin_warnings
from forestnav.export.waypoints import Waypoints
from forestnav.fileio import jsonable
from forestnav.geometry import REPEAT_TOL, as_points, dedupe, resample, segment_lengths
from forestnav.limits import check_allocation
from forestnav.maps.grid import GridMap
from forestnav.maps.voxel import Z_ABOVE_GROUND, VoxelMap

__all__ = [
    "GROUND_TOLERANCE_VOXELS",
    "FlownProfile",
    "altitude_mode3d",
    "build_mission3d",
    "plane_of",
    "split_for_ground",
    "thin_waypoints3d",
    "verify_flight3d",
]

#: How far (voxels) the ground may depart from a leg's chord before the leg is split.
GROUND_TOLERANCE_VOXELS = 0.25
#: Samples per voxel (and per ground cell) of the flight verification.
SAMPLES_PER_VOXEL = 4
#: Shortest leg (voxels, horizontal) the splitting still cuts.
_MIN_SPLIT_VOXELS = 1e-3


def plane_of(vmap: VoxelMap) -> GridMap:
    """The map's x/y frame as a :class:`GridMap` (same cells, origin, CRS and ground)."""
    return vmap.project(0, vmap.nz - 1)


# ------------------------------------------------------------------ the mode
def altitude_mode3d(
    vmap: VoxelMap, options: ExportOptions, heights_m: NDArray[np.float64]
) -> AltitudeMode:
    """The :class:`AltitudeMode` of a 3D path with planned heights ``heights_m``.

    As in 2D (:func:`~forestnav.export.altitude.altitude_mode`), a voxel map of a
    height-normalised cloud (its ground model marked ``normalised``, or ingested
    from a cloud without a ground model: ``--ground none``) is refused in the relative frame unless
    ``ground_model`` gives the terrain (it replaces the map's ground) or
    ``flat_ground`` vouches for a flat site (heights above take-off).

    Raises
    ------
    InvalidParameterError
        ``height_band_m`` given (the voxel layers are the band), a ground
        model not in metres (the voxel heights are metres), a height-normalised
        map without ``ground_model`` or ``flat_ground``, or ``flat_ground`` for a
        map with a real ground model.
    """
    if options.height_band_m is not None:
        raise InvalidParameterError(
            "height_band_m does not apply to a 3D path: the voxel map's layers are its band; "
            "drop it",
            field="height_band_m",
        )
    relative = options.altitude_frame == "relative"
    own = vmap.ground
    normalised = own.normalised if own is not None else _from_cloud(vmap)
    if relative and options.flat_ground and not normalised:
        raise InvalidParameterError(
            "flat_ground is for a map whose ground is not the terrain (a height-normalised "
            "cloud); this voxel map has a ground model of the terrain; drop flat_ground",
            field="flat_ground",
        )
    if relative and normalised and options.ground_model is None and not options.flat_ground:
        what = (
            "ground model is flat because its cloud was height-normalised"
            if own is not None
            else "heights are above a ground it does not hold (--ground none)"
        )
        raise InvalidParameterError(
            f"the voxel map's {what}, so nothing says where the terrain is: following it "
            "would fly flat over the real terrain; nothing was written (give a terrain "
            "model of the site with ground_model DTM.tif|DTM.asc, or flat_ground if the "
            "site is flat)",
            field="ground_model",
            also=("flat_ground",),
        )
    g, source = export_ground(plane_of(vmap), options) if relative else (own, "map")
    if g is not None and g.to_metres != 1.0:
        raise InvalidParameterError(
            f"the voxel map's ground model is in {g.vertical_unit}, not metres; a 3D mission "
            "needs metric heights (re-ingest the cloud in metres)"
        )
    h = np.asarray(heights_m, dtype=np.float64)
    return AltitudeMode(
        frame=options.altitude_frame,
        height_m=float(h[0]),
        ground=g,
        band_m=vmap.band_m,
        margin_m=0.0,
        planned_m=(float(h.min()), float(h.max())),
        max_gap_m=options.max_ground_gap_m,
        flat_ground=bool(options.flat_ground and relative),
        ground_source=source,
    )


def _from_cloud(vmap: VoxelMap) -> bool:
    """True for a voxel map ingested from a cloud (in memory, or its YAML names the source)."""
    doc = vmap.meta.get("yaml")
    return vmap.meta.get("format") == "ingest" or (isinstance(doc, dict) and "source" in doc)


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
    return _waypoints(checker, cells, worst * res, tol, spacing, int(forced))


def _waypoints(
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


# -------------------------------------------------------- the flown samples
def _step(vmap: VoxelMap) -> float:
    """Largest horizontal gap between verification samples, world units."""
    step = vmap.resolution / SAMPLES_PER_VOXEL
    if vmap.ground is not None:
        step = min(step, vmap.ground.resolution / SAMPLES_PER_GROUND_CELL)
    return step


def _leg_samples(
    vmap: VoxelMap, mode: AltitudeMode, a: NDArray[np.float64], b: NDArray[np.float64]
) -> tuple[
    NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], float
]:
    """``t, xy (world), ground (m, NaN unknown), flown height above ground (m), length``.

    The flight of the leg ``a -> b`` (voxels) as the vehicle flies it (module docstring).
    """
    w = vmap.voxel_to_world(np.stack([a, b]))
    length = float(np.hypot(*(w[1, :2] - w[0, :2])))
    g = mode.ground
    step = _step(vmap)
    if g is not None and length > 0:
        d, xy, z = g.sample_along(w[:, :2], step, breaks=True)
        t = d / d[-1]
        ground = np.asarray(z * g.to_metres, dtype=np.float64)
    else:
        n = max(int(math.ceil(length / step - 1e-9)), 1)
        t = np.linspace(0.0, 1.0, n + 1)
        xy = w[0, :2] + t[:, None] * (w[1, :2] - w[0, :2])
        ground = (
            np.asarray(g.elevation_at(xy) * g.to_metres, dtype=np.float64)
            if g is not None
            else np.full(t.size, np.nan)
        )
    planned = w[0, 2] + t * (w[1, 2] - w[0, 2])
    if mode.follows_ground:
        chord = ground[0] + t * (ground[-1] - ground[0])
        flown = planned + chord - ground
    else:
        flown = planned
    return t, xy, ground, np.asarray(flown, dtype=np.float64), length


@nb.njit(cache=True)
def _first_blocked(occ: NDArray[np.bool_], pts: NDArray[np.float64]) -> tuple[int, int, int, int]:
    """First piece ``k`` of the polyline ``pts`` (voxels) that touches a blocked voxel."""
    if pts.shape[0] == 1:
        r = segment_blocker3(occ, pts[0, 0], pts[0, 1], pts[0, 2], pts[0, 0], pts[0, 1], pts[0, 2])
        if not r[0]:
            return 0, r[1], r[2], r[3]
    for k in range(pts.shape[0] - 1):
        p = pts[k]
        q = pts[k + 1]
        r = segment_blocker3(occ, p[0], p[1], p[2], q[0], q[1], q[2])
        if not r[0]:
            return k, r[1], r[2], r[3]
    return -1, 0, 0, 0


def _to_voxels(
    vmap: VoxelMap,
    a: NDArray[np.float64],
    b: NDArray[np.float64],
    t: NDArray[np.float64],
    flown: NDArray[np.float64],
) -> NDArray[np.float64]:
    pts = np.empty((t.size, 3))
    pts[:, 0] = a[0] + t * (b[0] - a[0])
    pts[:, 1] = a[1] + t * (b[1] - a[1])
    pts[:, 2] = (flown - vmap.origin[2]) / vmap.resolution - 0.5
    return np.ascontiguousarray(pts)


@dataclass(frozen=True, eq=False)
class FlownProfile:
    """The verified flight along a 3D mission's legs, sampled.

    Attributes
    ----------
    distance_m
        ``(S,)`` horizontal distance of each sample from the start, world units.
    xy
        ``(S, 2)`` world position of each sample.
    leg
        ``(S,)`` index of the leg each sample lies on.
    ground_m
        ``(S,)`` ground elevation, metres (``NaN`` without a ground model).
    height_m
        ``(S,)`` height above ground the vehicle flies, metres.
    voxels
        ``(S, 3)`` the samples in voxel coordinates, as checked.
    step
        Largest horizontal gap between samples (before the ground's breaks), world units.
    """

    distance_m: NDArray[np.float64]
    xy: NDArray[np.float64]
    leg: NDArray[np.int64]
    ground_m: NDArray[np.float64]
    height_m: NDArray[np.float64]
    voxels: NDArray[np.float64]
    step: float


def _blocked_reason(checker: VoxelChecker, x: int, y: int, z: int) -> str:
    vmap = checker.grid
    lo, hi = vmap.band_m
    if not 0 <= z < vmap.nz:
        return f"outside the map's layers {lo:g}..{hi:g} m above ground"
    if not (0 <= x < vmap.nx and 0 <= y < vmap.ny):
        return "off the map"
    if not checker.height_ok[z]:
        return "outside the height limits (min_height_m, max_height_m)"
    if vmap.raw_occupancy[z, y, x]:
        return "into an obstacle (or unknown) voxel"
    return f"inside the {checker.clearance_m:g} m clearance margin of an obstacle"


def verify_flight3d(
    checker: VoxelChecker, mode: AltitudeMode, waypoints: ArrayLike
) -> FlownProfile:
    """Sample and check the flight of every leg of ``waypoints`` (voxels); see the module.

    Raises
    ------
    ForestnavError
        The ground model has no data under a sample (relative frame), or the
        flight touches a blocked voxel of ``checker`` (an obstacle or its
        margin, the height limits, the layers, the map's edge); one line
        naming the leg, the place and the height, nothing written.
    """
    vmap = checker.grid
    pts = as_points(waypoints, 3, what="waypoints", unit="voxels")
    legs = max(pts.shape[0] - 1, 1)
    parts: list[tuple[Any, ...]] = []
    start = 0.0
    for k in range(legs):
        a, b = pts[k], pts[min(k + 1, pts.shape[0] - 1)]
        t, xy, ground, flown, length = _leg_samples(vmap, mode, a, b)
        dist = start + t * length
        if mode.follows_ground:
            bad = np.flatnonzero(np.isnan(flown))
            if bad.size:
                i = int(bad[0])
                raise ForestnavError(
                    f"the ground model has no data under the path near ({xy[i, 0]:.2f}, "
                    f"{xy[i, 1]:.2f}) on leg {k + 1}, {dist[i]:.1f} m from the start: the "
                    "height above ground is unknown there, so nothing was written (plan "
                    "around it, or ingest with a larger ground window)"
                )
            gap = mode.gaps(xy)
            far = np.flatnonzero(~(gap <= mode.max_gap_m))
            if far.size:
                i = int(far[0])
                what = (
                    "is extrapolated past the last ground returns"
                    if math.isinf(gap[i])
                    else f"is {gap[i]:.1f} m from the nearest ground return, more than "
                    f"max_ground_gap_m {mode.max_gap_m:g} m"
                )
                raise ForestnavError(
                    f"the ground under the path near ({xy[i, 0]:.2f}, {xy[i, 1]:.2f}) on leg "
                    f"{k + 1}, {dist[i]:.1f} m from the start, {what}: the height above ground "
                    "is not known well enough there, so nothing was written (plan around it, "
                    "or give a terrain model, ground_model)",
                    field="max_ground_gap_m",
                    also=("ground_model",),
                )
        vox = _to_voxels(vmap, a, b, t, flown)
        hit, x, y, z = _first_blocked(checker.occupancy, vox)
        if hit >= 0:
            i = min(hit + 1, t.size - 1)
            raise ForestnavError(
                f"the flight of leg {k + 1} would go {_blocked_reason(checker, x, y, z)} near "
                f"({xy[i, 0]:.2f}, {xy[i, 1]:.2f}), {dist[i]:.1f} m from the start, at "
                f"{flown[i]:.2f} m above ground (voxel {x},{y},{z}); nothing was written"
            )
        parts.append((dist, xy, np.full(t.size, k, dtype=np.int64), ground, flown, vox))
        start += length
    cols = list(zip(*parts, strict=True))
    return FlownProfile(
        distance_m=np.concatenate(cols[0]),
        xy=np.concatenate(cols[1]),
        leg=np.concatenate(cols[2]),
        ground_m=np.concatenate(cols[3]),
        height_m=np.concatenate(cols[4]),
        voxels=np.concatenate(cols[5]),
        step=_step(vmap),
    )


# ----------------------------------------------------------------- splitting
def _on_leg(a: NDArray[np.float64], b: NDArray[np.float64], xy: NDArray[np.float64]) -> Any:
    """Points of the leg ``a -> b`` (voxels) above the horizontal points ``xy`` (cells)."""
    d = b[:2] - a[:2]
    ll = float(d @ d)
    t = np.clip((xy - a[:2]) @ d / ll, 0.0, 1.0) if ll > 0 else np.zeros(len(xy))
    return a + t[:, None] * (b - a)


def split_for_ground(
    checker: VoxelChecker, mode: AltitudeMode, waypoints: NDArray[np.float64]
) -> tuple[NDArray[np.float64], int, int]:
    """Split the legs whose flight departs from the plan; returns ``(waypoints, split, added)``.

    When the altitudes follow the ground, every leg whose ground departs from
    its chord by more than :data:`GROUND_TOLERANCE_VOXELS` is split
    (:meth:`~forestnav.export.altitude.VerticalBound.split`); then every leg
    whose flight :func:`verify_flight3d` would refuse is split where it fails,
    until it passes or is shorter than a thousandth of a voxel. All cuts lie on
    the planned legs (checked free), so the track and the planned heights do not change.
    """
    vmap = checker.grid
    pts = np.asarray(waypoints, dtype=np.float64).reshape(-1, 3)
    if pts.shape[0] < 2:
        return pts, 0, 0
    out = [pts[:1]]
    split = added = 0
    bound = None
    if mode.follows_ground and mode.ground is not None:
        tol = GROUND_TOLERANCE_VOXELS * vmap.resolution
        bound = VerticalBound(plane_of(vmap), mode.ground, tol, tol, _step(vmap))
    budget = MAX_MISSION_ITEMS
    for a, b in zip(pts[:-1], pts[1:], strict=True):
        if bound is not None:
            cells, _, _, _ = bound.split(np.stack([a[:2], b[:2]]))
            seq = _on_leg(a, b, cells)
            seq[0], seq[-1] = a, b
        else:
            seq = np.stack([a, b])
        stack = [(seq[k], seq[k + 1]) for k in range(len(seq) - 2, -1, -1)]
        before = added
        added += len(seq) - 2
        while stack:
            s, e = stack.pop()
            t, _, _, flown, _ = _leg_samples(vmap, mode, s, e)
            hit = -1
            if np.isfinite(flown).all():
                hit = _first_blocked(checker.occupancy, _to_voxels(vmap, s, e, t, flown))[0]
            short = float(np.hypot(*(e[:2] - s[:2]))) < _MIN_SPLIT_VOXELS
            if hit < 0 or short or added >= budget or t.size < 2:
                out.append(e[None, :])
                continue
            u = 0.5 * (t[hit] + t[min(hit + 1, t.size - 1)])
            if not 0.0 < u < 1.0:
                u = 0.5
            p = s + u * (e - s)
            added += 1
            stack.append((p, e))
            stack.append((s, p))
        split += int(added > before)
    return np.concatenate(out), split, added


# ------------------------------------------------------------------ corners
def export_checker3d(checker: VoxelChecker, options: ExportOptions) -> VoxelChecker:
    """The checker of a 3D mission: ``checker`` with the layers the vertical margin leaves.

    A layer is kept when its voxels lie within ``[lo + margin, hi - margin]`` of the
    map's band ``[lo, hi]`` (its centre half a voxel inside), and within the
    checker's own height limits.
    """
    vmap = checker.grid
    m = float(options.vertical_margin_m)
    if m <= 0:
        return checker
    lo, hi = vmap.band_m
    half = 0.5 * vmap.resolution
    low = lo + m + half
    high = hi - m - half
    if checker.min_height_m is not None:
        low = max(low, checker.min_height_m)
    if checker.max_height_m is not None:
        high = min(high, checker.max_height_m)
    if low > high:
        raise InvalidParameterError(
            f"the voxel map's layers {lo:g}..{hi:g} m leave no voxel inside the vertical margin "
            f"of {m:g} m (voxels of {vmap.resolution:g} m); lower vertical_margin_m",
            field="vertical_margin_m",
        )
    return VoxelChecker.for_map(
        vmap,
        checker.clearance_m,
        min_height_m=low,
        max_height_m=high,
        max_climb_deg=checker.max_climb_deg,
    )


def _corner_ok3d(checker: VoxelChecker, mode: AltitudeMode, pts: NDArray[np.float64]) -> Any:
    """``ok(k, r)`` of the 3D corners: the flown surface of the cut is free (module docs)."""
    vmap = checker.grid
    g = mode.ground
    follows = mode.follows_ground and g is not None
    step = _step(vmap)

    def ok(k: int, r: float) -> bool:
        a, w, b = pts[k - 1], pts[k], pts[k + 1]
        la = float(np.hypot(*(a[:2] - w[:2])))
        lb = float(np.hypot(*(b[:2] - w[:2])))
        if la <= 0 or lb <= 0:
            return True
        tri = np.stack([w, w + (a - w) * (r / la), w + (b - w) * (r / lb)])
        xy = vmap.voxel_to_world(tri)[:, :2]
        edge = max(float(np.hypot(*(xy[i] - xy[j]))) for i, j in ((0, 1), (1, 2), (2, 0)))
        n = max(int(math.ceil(edge / step - 1e-9)), 1)
        # the barycentric lattice of the triangle, n parts a side
        idx = [(i, j) for i in range(n + 1) for j in range(n + 1 - i)]
        bary = np.array([[i / n, j / n, 1.0 - (i + j) / n] for i, j in idx])
        q_xy = bary @ xy
        planned = bary @ vmap.voxel_to_world(tri)[:, 2]
        if follows and g is not None:
            z = np.asarray(g.elevation_at(q_xy) * g.to_metres, dtype=np.float64)
            corner_ground = z[[idx.index((n, 0)), idx.index((0, n)), idx.index((0, 0))]]
            if not np.isfinite(z).all():
                return False
            flown = planned + bary @ corner_ground - z
        else:
            flown = planned
        vox = np.column_stack(
            [bary @ tri[:, 0], bary @ tri[:, 1], (flown - vmap.origin[2]) / vmap.resolution - 0.5]
        )
        pos = {ij: t for t, ij in enumerate(idx)}
        occ = checker.occupancy
        for i, j in idx:
            here = pos[(i, j)]
            if (i + 1, j) in pos and (i, j + 1) in pos:
                up = np.ascontiguousarray(vox[[here, pos[(i + 1, j)], pos[(i, j + 1)]]])
                if not triangle_free3(occ, up):
                    return False
            if (i + 1, j - 1) in pos and (i + 1, j) in pos and j > 0:
                down = np.ascontiguousarray(vox[[here, pos[(i + 1, j - 1)], pos[(i + 1, j)]]])
                if not triangle_free3(occ, down):
                    return False
        return True

    return ok


# ------------------------------------------------------------------ mission
def build_mission3d(
    checker: VoxelChecker,
    path_voxels: ArrayLike,
    options: ExportOptions | None = None,
    *,
    georeference: Georeference | None = None,
    metrics: Mapping[str, Any] | None = None,
) -> Mission:
    """Thin a 3D path, set and verify its altitudes, estimate the flight.

    The 3D twin of :func:`~forestnav.export.mission.build_mission` (same
    :class:`~forestnav.export.mission.Mission`, same summary keys where they
    apply; ``options.altitude_m`` and ``vertical_margin_m`` are not used: the
    path carries its heights, and every flown point is checked against the voxels).

    Raises
    ------
    ForestnavError
        A map whose heights are not heights above ground (an OctoMap's own
        frame); a path whose legs cross an obstacle of the map; ground without data
        under the flight; a flight that leaves the free voxels (naming where).
    ResourceLimitError
        More than :data:`~forestnav.export.mission.MAX_MISSION_ITEMS` items.
    """
    vmap = checker.grid
    frame = str(vmap.meta.get("z_frame", Z_ABOVE_GROUND))
    if frame != Z_ABOVE_GROUND:
        # an OctoMap's z is the frame its builder used (sensor, odometry, sea level):
        # flying it as a height above take-off could put the vehicle into the ground
        raise ForestnavError(
            f"the voxel map's heights are in its own frame ({frame!r}), not heights above "
            "ground, so no mission altitude can be derived from them; nothing was written "
            "(ingest the cloud with `forestnav ingest --3d` for a map in heights above ground)"
        )
    opts = ExportOptions() if options is None else options
    check_vehicle_margin(checker.margin_to_raw_m, opts)
    checker = export_checker3d(checker, opts)
    pts = as_points(path_voxels, 3, what="path", unit="voxels")
    check_spacing_items(float(segment_lengths(dedupe(pts)).sum()) * vmap.resolution, opts)
    heights = vmap.voxel_to_world(pts)[:, 2]
    mode = altitude_mode3d(vmap, opts, heights)
    wp = thin_waypoints3d(
        checker,
        pts,
        max_deviation_m=opts.max_deviation_m,
        waypoint_spacing_m=opts.waypoint_spacing_m,
    )
    if not wp.legs_free:
        raise ForestnavError(
            "the path to export crosses an obstacle of the map, so its mission legs would too; "
            "nothing was written (export a collision-free path)"
        )
    cells, split, added = split_for_ground(checker, mode, wp.cells)
    items = check_item_total(cells.shape[0], opts)
    wp = _waypoints(
        checker, cells, wp.max_deviation_m, wp.tolerance_m, wp.spacing_m, wp.forced_legs,
        split, added,
    )  # fmt: skip
    if wp.forced_legs:
        raise ForestnavError(
            f"{wp.forced_legs} legs of the path leave the free voxels of the mission's checker "
            f"(the clearance of {checker.clearance_m:g} m and the layers inside the "
            f"{opts.vertical_margin_m:g} m vertical margin); nothing was written (plan on "
            "those layers: forestnav plan --export does)"
        )
    data, profile = mission_data3d(
        checker, cells, opts, georeference=georeference, properties={"metrics": dict(metrics or {})}
    )
    corners = plan_corners(
        cells[:, :2],
        _corner_ok3d(checker, data.mode, cells),
        unit_m=vmap.resolution,
        acceptance_radius_m=opts.acceptance_radius_m,
        min_acceptance_radius_m=opts.min_acceptance_radius_m,
        autopilot=opts.autopilot,
        speed_mps=opts.speed_mps,
        wpnav_accel_mps2=opts.wpnav_accel_mps2,
    )
    data = dataclasses.replace(data, corners=corners)
    summary = legs_summary(wp, items, opts, vmap.crs, georeference)
    summary["corners"] = corners.summary()
    summary["warnings"] = margin_warnings(
        checker.margin_to_raw_m, opts.uav_radius_m, opts.vertical_margin_m
    )
    summary["safety"] = _safety3d(checker, wp, profile, opts)
    summary["altitude"] = _altitude_summary(data, wp, profile)
    alt = data.relative_altitude_m
    keep = np.r_[True, np.any(np.abs(np.diff(data.world, axis=0)) > REPEAT_TOL, axis=1)]
    climb = alt[keep] if np.isfinite(alt).all() else None
    summary["flight"] = summary_of(
        dedupe(data.world),
        opts.speed_mps,
        opts.max_lateral_accel_mps2,
        opts.max_accel_mps2,
        opts.power_model,
        climb,
    )
    summary = jsonable(summary)
    data.properties["export"] = summary
    return Mission(waypoints=wp, data=data, summary=summary)


def mission_data3d(
    checker: VoxelChecker,
    waypoints: ArrayLike,
    options: ExportOptions | None = None,
    *,
    georeference: Georeference | None = None,
    properties: Mapping[str, Any] | None = None,
) -> tuple[MissionData, FlownProfile]:
    """The mission of 3D waypoints (voxels, used as given) and its verified flight.

    Raises
    ------
    ForestnavError
        As :func:`verify_flight3d`; no data under a waypoint in the relative frame.
    """
    opts = ExportOptions() if options is None else options
    vmap = checker.grid
    pts = as_points(waypoints, 3, what="waypoints", unit="voxels")
    world3 = vmap.voxel_to_world(pts)
    heights = np.asarray(world3[:, 2], dtype=np.float64)
    mode = altitude_mode3d(vmap, opts, heights)
    profile = verify_flight3d(checker, mode, pts)
    world = np.ascontiguousarray(world3[:, :2])
    ground = None if mode.ground is None else mode.ground_m(world)
    if mode.follows_ground and ground is not None:
        altitude = heights + ground - ground[0]
    else:
        altitude = heights.copy()
    home = None
    if mode.datum_known and ground is not None and np.isfinite(ground[0]):
        home = float(ground[0])
    lonlat = None if georeference is None else georeference.to_lonlat(world)
    data = MissionData(
        cells=np.ascontiguousarray(pts[:, :2]),
        world=world,
        lonlat=lonlat,
        yaw_deg=np.zeros(pts.shape[0]) if lonlat is None else _yaws(lonlat),
        altitude_m=np.asarray(altitude, dtype=np.float64),
        frame=mode.mav_frame,
        height_m=float(heights[0]),
        ground_m=ground,
        home_amsl_m=home,
        mode=mode,
        profile=None,
        acceptance_radius_m=opts.acceptance_radius_m,
        speed_mps=opts.speed_mps,
        georeference=georeference,
        map_crs=None if vmap.crs is None else str(vmap.crs),
        properties=jsonable(dict(properties or {})),
        takeoff=bool(opts.takeoff),
        land=bool(opts.land),
        heights_m=heights,
    )
    return data, profile


def _safety3d(
    checker: VoxelChecker, wp: Waypoints, profile: FlownProfile, opts: ExportOptions
) -> dict[str, Any]:
    """The safety summary of a 3D mission: the flight's clearance and heights (as 2D's)."""
    raw = VoxelChecker.for_map(checker.grid)
    flown = float(raw.min_clearance(profile.voxels)) if profile.voxels.shape[0] else None
    order = np.argsort(wp.leg_clearance_m)[:3]
    lo, hi = checker.grid.band_m
    m = opts.vertical_margin_m
    return {
        "ok": True,
        "clearance_m": checker.margin_to_raw_m,
        "min_clearance_cells_m": flown,
        "min_clearance_returns_m": None,
        "min_height_above_ground_m": float(profile.height_m.min()),
        "max_height_above_ground_m": float(profile.height_m.max()),
        "window_m": (lo + m, hi - m),
        "nearest_unknown_m": None,
        "closest_legs": [
            {"leg": int(k) + 1, "clearance_cells_m": float(wp.leg_clearance_m[k])} for k in order
        ],
        "uav_radius_m": opts.uav_radius_m,
    }


def _altitude_summary(data: MissionData, wp: Waypoints, p: FlownProfile) -> dict[str, Any]:
    mode = data.mode
    h = data.agl_m
    return {
        "mode": mode.describe(),
        "frame": mode.frame,
        "mav_frame": mode.mav_frame,
        "follows_ground": mode.follows_ground,
        "height_above_ground_m": None,
        "planned_heights_m": [float(h.min()), float(h.max())],
        "band_m": mode.band_m,
        "vertical_margin_m": None,
        "window_m": None,
        "vertical_datum": None if mode.ground is None else mode.ground.vertical_datum,
        "home_amsl_m": data.home_amsl_m,
        "legs_split_for_ground": wp.vertical_splits,
        "waypoints_added_for_ground": wp.vertical_added,
        "flight_samples": int(p.height_m.size),
        "flight_sample_spacing_m": p.step,
        "min_height_above_ground_m": float(p.height_m.min()),
        "max_height_above_ground_m": float(p.height_m.max()),
        "flat_ground_assumed": mode.ground is None,
        "flat_ground": mode.flat_ground,
        "ground_source": mode.ground_source if mode.follows_ground else None,
        "max_ground_gap_m": mode.max_gap_m,
        "ground_gaps_known": mode.gaps_known if mode.follows_ground else None,
    }
