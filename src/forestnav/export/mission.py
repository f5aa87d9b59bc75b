"""One call from a planned path to mission files: thin, check, estimate, write.

:func:`export_mission` writes the mission files of a planned path in one call;
:func:`build_mission` is the same without the files (the mission, its checks
and its summary, for a figure, a web page, or ``forestnav plan --export``,
which writes them with the command's other outputs: :mod:`forestnav.job`).
Before planning, :func:`check_export_request` checks the options and targets
so that bad ones fail fast and nothing is written, and :func:`mission_checker`
is the checker a mission is planned on (the cells over ground the export
cannot use blocked), for the command and the page alike. The altitudes are
those of :mod:`forestnav.export.altitude`.

3D paths
========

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
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from forestnav.collision.checker import GridChecker, as_checker
from forestnav.collision.voxel import VoxelChecker
from forestnav.errors import ForestnavError, InvalidParameterError, ResourceLimitError
from forestnav.export.altitude import (
    AltitudeMode,
    altitude_mode,
    altitude_mode3d,
    gap_margin,
    not_terrain,
)
from forestnav.export.corners import (
    Corners,
    plan_corners,
    triangle_band_ok,
    triangle_cells_free,
)
from forestnav.export.flight import (
    summary_of,
)
from forestnav.export.formats import (
    MAX_MISSION_ITEMS,
    MissionData,
    assemble_mission_data,
    check_export_paths,
    mission_data,
    write_exports,
)
from forestnav.export.geo import Georeference, georeference_for
from forestnav.export.options import LIMITS, ExportOptions
from forestnav.export.vehicle import (
    DEFAULT_SAFETY_MARGIN_M,
    margin_warnings,
)
from forestnav.export.verify import (
    FlownProfile,
    corner_ok3d,
    flight_of,
    raise_if_failed,
    split_for_ground,
    verify_flight,
    verify_flight3d,
)
from forestnav.export.waypoints import Waypoints, thin_waypoints, thin_waypoints3d, waypoints3d
from forestnav.fileio import OutputSet, jsonable
from forestnav.geometry import REPEAT_TOL, as_points, dedupe, segment_lengths
from forestnav.maps.grid import GridMap
from forestnav.maps.voxel import Z_ABOVE_GROUND

__all__ = [
    "LIMITS",
    "MAX_MISSION_ITEMS",
    "ExportOptions",
    "Mission",
    "build_mission",
    "check_export_request",
    "check_ground_under",
    "check_item_total",
    "check_spacing_items",
    "export_mission",
    "ground_blocked",
    "ground_usable_map",
    "mission_checker",
    "mission_item_count",
]


def check_vehicle_margin(clearance_m: float, opts: ExportOptions) -> None:
    """Refuse a mission whose clearance is below the vehicle's radius (one line)."""
    if clearance_m < opts.uav_radius_m - 1e-12:
        raise InvalidParameterError(
            f"the plan keeps {clearance_m:g} m from the obstacles, less than the vehicle's "
            f"radius of {opts.uav_radius_m:g} m (uav_radius_m): the airframe would touch what "
            "the mission is said to clear; nothing was written (plan with clearance_m at least "
            f"{opts.uav_radius_m + DEFAULT_SAFETY_MARGIN_M:g}, or give the real uav_radius_m)",
            field="clearance_m",
            also=("uav_radius_m",),
        )


def mission_item_count(waypoints: int, options: ExportOptions) -> int:
    """Items of the mission with ``waypoints`` waypoints: home, take-off, waypoints, landing.

    >>> mission_item_count(10, ExportOptions(land=True))
    13
    """
    return 1 + int(options.takeoff) + int(waypoints) + int(options.land)


def _check_item_count(path_cells: ArrayLike, grid: GridMap, opts: ExportOptions) -> None:
    """Refuse, before any waypoint is made, a spacing that needs more items than MAVLink holds.

    Legs of at most ``spacing`` along a path of length ``L`` need at least
    ``ceil(L / spacing) + 1`` waypoints, whatever the thinning does.
    """
    length = float(segment_lengths(as_points(path_cells, 2)).sum()) * grid.resolution
    check_spacing_items(length, opts)


def check_spacing_items(length: float, opts: ExportOptions) -> None:
    """:func:`_check_item_count` for a path ``length`` metres long (any dimension)."""
    if opts.waypoint_spacing_m is None:
        return
    least = math.ceil(length / opts.waypoint_spacing_m - 1e-9) + 1
    items = mission_item_count(least, opts)
    if items > MAX_MISSION_ITEMS:
        fit = length / (MAX_MISSION_ITEMS - mission_item_count(1, opts))
        step = 10.0 ** (math.floor(math.log10(fit)) - 2)
        fit = math.ceil(fit / step) * step  # 3 significant digits, rounded up
        raise ResourceLimitError(
            f"waypoint_spacing_m {opts.waypoint_spacing_m:g} m along {length:.6g} m of path "
            f"needs at least {items:,} mission items, more than the {MAX_MISSION_ITEMS:,} "
            f"a MAVLink mission holds (16-bit count); use waypoint_spacing_m {fit:.3g} or more",
            field="waypoint_spacing_m",
        )


def legs_summary(
    wp: Waypoints,
    items: int,
    opts: ExportOptions,
    crs: str | None,
    georeference: Georeference | None,
    **extra: Any,
) -> dict[str, Any]:
    """The summary keys of a mission's waypoints and legs, 2D or 3D (``extra`` in order)."""
    return {
        "waypoints": wp.count,
        "mission_items": items,
        "worst_leg_clearance_m": wp.worst_leg_clearance_m,
        "clearance_margin_m": wp.clearance_m,
        "legs_within_margin": wp.legs_within_margin,
        "forced_legs": wp.forced_legs,
        "max_deviation_m": wp.max_deviation_m,
        "deviation_tolerance_m": wp.tolerance_m,
        "waypoint_spacing_m": wp.spacing_m,
        **extra,
        "acceptance_radius_m": opts.acceptance_radius_m,
        "takeoff": opts.takeoff,
        "land": opts.land,
        "map_crs": crs,
        "georeference": None if georeference is None else georeference.description,
    }


def check_item_total(waypoints: int, opts: ExportOptions) -> int:
    """The mission's item count for ``waypoints``; refused above :data:`MAX_MISSION_ITEMS`."""
    items = mission_item_count(waypoints, opts)
    if items > MAX_MISSION_ITEMS:
        raise ResourceLimitError(
            f"the mission would have {items:,} items, more than the {MAX_MISSION_ITEMS:,} a "
            f"MAVLink mission holds (16-bit count); nothing was written (use a larger "
            f"max_deviation_m or waypoint_spacing_m, or split the path)"
        )
    return items


def prepare_export(
    grid: GridMap, paths: Sequence[str | os.PathLike[str]], options: ExportOptions
) -> tuple[Georeference | None, AltitudeMode | None]:
    """:func:`check_export_request`, and the :class:`AltitudeMode` it validated
    (``None`` without ``paths``), to hand on to :func:`ground_usable_map` and
    :func:`build_mission` so that an export builds it once."""
    georef = None
    if paths or options.geo_origin is not None:
        georef = georeference_for(grid, options.geo_origin)
    check_export_paths(paths, georef is not None)
    mode = altitude_mode(grid, options) if paths else None
    return georef, mode


def check_export_request(
    grid: GridMap, paths: Sequence[str | os.PathLike[str]], options: ExportOptions
) -> Georeference | None:
    """Validate export targets, georeferencing and altitudes before planning.

    Returns the georeference (``None`` without one); :func:`prepare_export` also
    returns the altitude mode.

    Raises
    ------
    InvalidParameterError
        Unknown extension, missing folder, a lat/lon format without a georeference,
        a CRS pyproj cannot parse, a map CRS together with ``geo_origin``, or (with
        ``paths``) an altitude outside the map's flight band
        (:func:`~forestnav.export.altitude.altitude_mode`).
    """
    return prepare_export(grid, paths, options)[0]


def ground_usable_map(
    grid: GridMap, options: ExportOptions, mode: AltitudeMode | None = None
) -> tuple[GridMap, NDArray[np.bool_] | None]:
    """The map to plan a path on that this export will fly: unusable ground blocked.

    When the altitudes follow a ground (:func:`~forestnav.export.altitude.altitude_mode`),
    the cells over which the export cannot use it
    (:meth:`~forestnav.export.altitude.AltitudeMode.usable_cells`: no data, a
    gap beyond ``max_ground_gap_m`` or extrapolated ground, or a gap whose
    widened margin leaves no room for ``altitude_m`` in the band) are blocked, so
    a path planned on the result is never refused for the ground. They are
    blocked in the occupancy only: the raw obstacles (``GridMap.obstacles``)
    stay those of ``grid``, so a planner's clearance is measured to real
    obstacles and not grown around them (they hold no obstacle, only uncertain
    ground; every point of a leg lies in the closed square of a usable cell,
    which is all the verification samples).

    Returns
    -------
    grid, usable
        The map to plan on (``grid`` itself when every cell is usable or the
        altitudes follow no ground; else a copy whose ``meta["ground_unusable"]``
        holds the blocked cells) and the ``(H, W)`` usable mask (``None`` when
        the altitudes follow no ground).

    ``mode``: the export's altitude mode when the caller has it (else built here).
    """
    mode = altitude_mode(grid, options) if mode is None else mode
    if not mode.follows_ground:
        return grid, None
    usable = mode.usable_cells(grid)
    if usable.all():
        return grid, usable
    meta = dict(grid.meta)
    meta["ground_unusable"] = ~usable
    blocked = GridMap(
        grid.occupancy | ~usable,
        grid.resolution,
        grid.origin,
        grid.crs,
        meta,
        inflation_m=grid.inflation_m,
        obstacles=grid.raw_occupancy,
        ground=grid.ground,
    )
    return blocked, usable


def check_ground_under(
    grid: GridMap, usable: NDArray[np.bool_], options: ExportOptions, what: str,
    cell: tuple[int, ...], mode: AltitudeMode | None = None,
) -> None:  # fmt: skip
    """A one-line error when a free start or goal lies over ground the export cannot use.

    ``what`` names the point in the message (``"start"``, the CLI's ``"--start"``).
    """
    x, y = cell[0], cell[1]
    if not (0 <= x < grid.width and 0 <= y < grid.height) or grid.occupancy[y, x]:
        return  # off the map or blocked: the planner's own status says so
    if usable[y, x]:
        return
    mode = altitude_mode(grid, options) if mode is None else mode
    t = np.linspace(-0.5, 0.5, 9)  # the cell's square, edges included
    square = grid.cell_to_world(np.array([[x + u, y + v] for u in t for v in t]))
    raise InvalidParameterError(
        f"{what} {x},{y} lies over ground the export cannot use: "
        f"{mode.unusable_reason(square)}; choose another {what.lstrip('-')} (a mission is "
        "planned round such cells), or give a terrain model with ground_model",
        field="ground_model",
        also=("max_ground_gap_m",),
    )


def mission_checker(
    grid: GridMap, clearance_m: float, options: ExportOptions, *, corner_cutting: bool = False,
    mode: AltitudeMode | None = None, endpoints: Sequence[tuple[int, ...]] = (),
    labels: Sequence[str] = ("start", "goal"), given: GridChecker | None = None,
) -> tuple[GridChecker, NDArray[np.bool_] | None]:  # fmt: skip
    """The checker a mission on ``grid`` is planned and flown on, and the usable-ground
    mask (:func:`ground_usable_map`; ``None`` when the altitudes follow no ground).

    The cells over ground the export cannot use are blocked, so the plan goes round
    them; a start or goal (``endpoints``, named by ``labels``) over such ground is
    refused (:func:`check_ground_under`), and so is a clearance below the vehicle's
    radius (:func:`check_vehicle_margin`), before any search. ``forestnav plan
    --export`` and the page's missions both plan on it.

    ``given``: the caller's own checker of ``grid`` for this clearance and corner
    rule (a server's bounded cache), used when no cell is blocked; otherwise the
    checker is the one :meth:`GridChecker.for_map` keeps with the map.
    """
    plan_grid, usable = ground_usable_map(grid, options, mode)
    if usable is not None:
        for what, cell in zip(labels, endpoints, strict=False):
            check_ground_under(grid, usable, options, what, cell, mode)
    if given is not None and plan_grid is grid:
        checker = given
    else:
        checker = GridChecker.for_map(plan_grid, clearance_m, corner_cutting=corner_cutting)
    check_vehicle_margin(checker.margin_to_raw_m, options)
    return checker, usable


def ground_blocked(grid: GridMap, usable: NDArray[np.bool_]) -> dict[str, Any]:
    """How many free cells of ``grid`` a mission's plan went round for lack of usable
    ground (``usable`` from :func:`mission_checker`), and their share of the free cells."""
    free = ~grid.occupancy
    cells = int((free & ~usable).sum())
    return {"cells": cells, "fraction": cells / max(int(free.sum()), 1)}


@dataclass(frozen=True, eq=False)
class Mission:
    """A path made a mission: its waypoints, the files' data and the JSON summary.

    Attributes
    ----------
    waypoints
        The thinned :class:`~forestnav.export.waypoints.Waypoints` and their checks.
    data
        The :class:`~forestnav.export.formats.MissionData` every writer renders
        (altitudes set and verified).
    summary
        JSON-able summary (see :func:`export_mission`), without ``files``.
    """

    waypoints: Waypoints
    data: MissionData
    summary: dict[str, Any]

    @property
    def mode(self) -> AltitudeMode:
        """How the altitudes were set."""
        return self.data.mode


def build_mission(
    checker: GridChecker | GridMap | VoxelChecker,
    path_cells: ArrayLike,
    options: ExportOptions | None = None,
    *,
    georeference: Georeference | None = None,
    metrics: Mapping[str, Any] | None = None,
    mode: AltitudeMode | None = None,
) -> Mission:
    """Thin ``path_cells`` to waypoints, set and verify their altitudes, estimate the flight.

    :func:`export_mission` without writing; the parameters are its own.
    ``georeference`` and ``mode`` come from :func:`prepare_export` (``None``:
    none, and the mode built here; a 3D mission builds its own).
    A voxel checker and an ``(N, 3)`` path make a 3D mission
    (:func:`build_mission3d`).

    Raises
    ------
    ForestnavError
        As :func:`export_mission`.
    """
    if isinstance(checker, VoxelChecker):
        return build_mission3d(
            checker, path_cells, options, georeference=georeference, metrics=metrics
        )
    ch = as_checker(checker)
    grid = ch.grid
    opts = ExportOptions() if options is None else options
    check_vehicle_margin(ch.margin_to_raw_m, opts)
    mode = altitude_mode(grid, opts) if mode is None else mode
    _check_item_count(path_cells, grid, opts)
    wp = thin_waypoints(
        ch,
        path_cells,
        max_deviation_m=opts.max_deviation_m,
        waypoint_spacing_m=opts.waypoint_spacing_m,
        vertical=mode.vertical_bound(grid),
        corner_m=opts.min_acceptance_radius_m,
    )
    items = check_item_total(wp.count, opts)
    _refuse_crossing(wp)
    if not wp.legs_within_margin:
        raise ForestnavError(
            f"{wp.forced_legs} legs of the path come closer than the clearance margin of "
            f"{ch.clearance_m:g} m to an obstacle; nothing was written (export a path planned "
            "with this clearance_m)"
        )
    summary = legs_summary(wp, items, opts, grid.crs, georeference, altitude_m=opts.altitude_m)
    # the altitudes are set and every leg verified against the ground here
    data = mission_data(
        grid,
        wp.cells,
        opts,
        georeference=georeference,
        mode=mode,
        properties={"metrics": dict(metrics or {}), "export": summary},
    )
    # then each corner gets its acceptance radius (the legs are known to be good)
    corners = corners_2d(ch, wp.cells, mode, opts)
    summary["corners"] = corners.summary()
    data = dataclasses.replace(data, corners=corners)
    # and the mission is flown as the autopilot flies it, measured exactly: the check
    # `forestnav verify` runs on any mission file
    report = verify_flight(
        grid,
        flight_of(data),
        clearance_m=ch.margin_to_raw_m,
        band_m=mode.band_m if mode.follows_ground else None,
        margin_m=mode.margin_m,
        max_ground_gap_m=mode.max_gap_m,
        ground=mode.ground if mode.follows_ground else None,
        autopilot=opts.autopilot,
        wpnav_accel_mps2=opts.wpnav_accel_mps2,
    )
    raise_if_failed(report)
    summary["safety"] = report.summary()
    summary["safety"]["uav_radius_m"] = opts.uav_radius_m
    summary["warnings"] = (
        margin_warnings(
            ch.margin_to_raw_m, opts.uav_radius_m, mode.margin_m if mode.follows_ground else 1.0
        )
        + corners.warnings()
    )
    summary["altitude"] = _altitude_summary(data, wp, grid)
    return _finished(wp, data, summary, opts)


def _refuse_crossing(wp: Waypoints) -> None:
    """A path whose legs cross an obstacle of the map makes no mission (2D and 3D)."""
    if not wp.legs_free:
        raise ForestnavError(
            "the path to export crosses an obstacle of the map, so its mission legs would too; "
            "nothing was written (export a collision-free path)"
        )


def _finished(
    wp: Waypoints, data: MissionData, summary: dict[str, Any], opts: ExportOptions
) -> Mission:
    """The mission with its flight estimate (2D and 3D); the files' properties (GeoJSON)
    carry the whole summary, that estimate included. The options were validated once,
    when ExportOptions was built."""
    summary["flight"] = summary_of(
        dedupe(data.world),
        opts.speed_mps,
        opts.max_lateral_accel_mps2,
        opts.max_accel_mps2,
        opts.power_model,
        _climb_altitudes(data),
    )
    summary = jsonable(summary)
    data.properties["export"] = summary
    return Mission(waypoints=wp, data=data, summary=summary)


def corners_2d(
    checker: GridChecker, cells: NDArray[np.float64], mode: AltitudeMode, opts: ExportOptions
) -> Corners:
    """The corners of 2D waypoints ``cells``: each triangle clear for the checker, and
    in the band when the altitudes follow the ground (:mod:`forestnav.export.corners`)."""
    grid = checker.grid
    world = grid.cell_to_world(cells)
    follows = mode.follows_ground and mode.ground is not None and mode.band_m is not None
    flight = mode.height_m + mode.ground_m(world) if follows else None
    step = 1.0 if mode.ground is None else mode.ground.resolution / 4

    def ok(k: int, r: float) -> bool:
        a, w, b = cells[k - 1], cells[k], cells[k + 1]
        tri = np.stack(
            [w, w + (a - w) * (r / np.hypot(*(a - w))), w + (b - w) * (r / np.hypot(*(b - w)))]
        )
        if not triangle_cells_free(checker, tri):
            return False
        if flight is None or mode.band_m is None:
            return True
        la, lb = np.hypot(*(a - w)), np.hypot(*(b - w))
        f = np.array(
            [
                flight[k],
                flight[k] + (r / la) * (flight[k - 1] - flight[k]),
                flight[k] + (r / lb) * (flight[k + 1] - flight[k]),
            ]
        )
        return triangle_band_ok(mode.ground, grid.cell_to_world(tri), f, mode.band_m, margin, step)

    def margin(xy: NDArray[np.float64]) -> NDArray[np.float64]:
        gaps = mode.gaps(xy)
        if np.any(gaps > mode.max_gap_m):
            return np.full(len(xy), np.inf)  # ground the export does not fly over
        return gap_margin(mode.margin_m, gaps)

    def where(k: int) -> str:
        x, y = world[k]
        return f"waypoint {k + 1} ({x:.2f}, {y:.2f})"

    return plan_corners(
        cells,
        ok,
        unit_m=grid.resolution,
        acceptance_radius_m=opts.acceptance_radius_m,
        min_acceptance_radius_m=opts.min_acceptance_radius_m,
        autopilot=opts.autopilot,
        speed_mps=opts.speed_mps,
        wpnav_accel_mps2=opts.wpnav_accel_mps2,
        where=where,
    )


def _climb_altitudes(data: MissionData) -> NDArray[np.float64] | None:
    """Altitudes for the flight estimate: above home, known at every (de-duplicated) waypoint
    (a 2D mission's without a ground are all the same: none; a 3D path carries its own)."""
    if data.ground_m is None and data.heights_m is None:
        return None
    alt = data.relative_altitude_m
    keep = np.r_[True, np.any(np.abs(np.diff(data.world, axis=0)) > REPEAT_TOL, axis=1)]
    alt = alt[keep]
    return alt if np.isfinite(alt).all() else None


def _altitude_summary(data: MissionData, wp: Waypoints, grid: GridMap) -> dict[str, Any]:
    """The ``altitude`` entry of the summary: mode, band, datum and what was verified."""
    mode = data.mode
    out: dict[str, Any] = {
        "mode": mode.describe(),
        "frame": mode.frame,
        "mav_frame": mode.mav_frame,
        "follows_ground": mode.follows_ground,
        "height_above_ground_m": mode.height_m,
        "band_m": mode.band_m,
        "vertical_margin_m": mode.margin_m,
        "window_m": mode.window_m,
        "vertical_datum": None if mode.ground is None else mode.ground.vertical_datum,
        "home_amsl_m": data.home_amsl_m,
        "legs_split_for_ground": wp.vertical_splits,
        "waypoints_added_for_ground": wp.vertical_added,
        "flat_ground": mode.flat_ground,
        "ground_source": mode.ground_source if mode.follows_ground else None,
        "height_normalised_map": not_terrain(grid) is not None,
        "max_ground_gap_m": mode.max_gap_m,
        "ground_gaps_known": mode.gaps_known if mode.follows_ground else None,
    }
    p = data.profile
    if p is not None and mode.follows_ground:
        h = p.height_m
        out["ground_samples"] = int(h.size)
        out["ground_sample_spacing_m"] = None if mode.ground is None else mode.ground.resolution / 4
        out["min_height_above_ground_m"] = float(h.min())
        out["max_height_above_ground_m"] = float(h.max())
        if p.gap_m is not None and p.gap_m.size:
            out["max_ground_gap_along_m"] = float(p.gap_m.max())
            out["max_vertical_margin_m"] = float(gap_margin(mode.margin_m, p.gap_m.max()))
    return out


def export_mission(
    checker: GridChecker | GridMap,
    path_cells: ArrayLike,
    paths: Sequence[str | os.PathLike[str]],
    options: ExportOptions | None = None,
    *,
    metrics: Mapping[str, Any] | None = None,
    out: OutputSet | None = None,
) -> dict[str, Any]:
    """Thin ``path_cells`` to waypoints, estimate the flight and write every file in ``paths``.

    Parameters
    ----------
    checker
        The plan's validity checker (the map, the clearance margin every
        straight leg must keep, the corner rule); a map means its checker
        without clearance.
    path_cells
        ``(N, 2)`` final (smoothed) path, cell coordinates, start to goal.
    paths
        Files to write; the format follows the extension (see
        :mod:`forestnav.export.formats`). May be empty: the summary is still computed.
    options
        :class:`ExportOptions` (``None``: defaults), validated once on construction.
    metrics
        Path metrics, copied into the GeoJSON properties.
    out
        Stage the files into this :class:`~forestnav.fileio.OutputSet` (the
        caller commits it with its other outputs) instead of writing them here.

    Returns
    -------
    dict
        JSON-able summary: ``waypoints`` (count), ``mission_items``,
        ``worst_leg_clearance_m`` (:func:`~forestnav.export.waypoints.leg_clearances`),
        ``max_deviation_m`` (measured), the bounds used, ``legs_within_margin``,
        ``forced_legs``, ``georeference``, ``altitude`` (the mode line, frame,
        band, margin, datum, home altitude, ``legs_split_for_ground`` and
        ``waypoints_added_for_ground``, and the verified lowest and highest
        height above ground along the legs),
        ``files`` (in order) and ``flight``
        (:func:`~forestnav.export.flight.flight_summary`, with the climb).

    Raises
    ------
    ForestnavError
        Bad targets (nothing written); a path whose straight legs would touch an
        obstacle of the map; an altitude outside the map's flight band; ground
        without data under the path, or legs that cannot keep the band (each
        naming where; nothing written).
    ResourceLimitError
        A mission of more than :data:`MAX_MISSION_ITEMS` items (checked from the
        spacing before any waypoint is made, and again after thinning), or a
        densified curve beyond the memory limit; nothing written.
    """
    ch = as_checker(checker)
    opts = ExportOptions() if options is None else options
    georef, mode = prepare_export(ch.grid, paths, opts)
    mission = build_mission(ch, path_cells, opts, georeference=georef, metrics=metrics, mode=mode)
    written = write_exports(paths, mission.data, out)
    summary = dict(mission.summary)
    summary["files"] = [os.fspath(p) for p in written]
    result: dict[str, Any] = jsonable(summary)
    return result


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
    _refuse_crossing(wp)
    cells, split, added = split_for_ground(checker, mode, wp.cells)
    items = check_item_total(cells.shape[0], opts)
    wp = waypoints3d(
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
        corner_ok3d(checker, data.mode, cells),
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
    summary["warnings"] = (
        margin_warnings(checker.margin_to_raw_m, opts.uav_radius_m, opts.vertical_margin_m)
        + corners.warnings()
    )
    summary["safety"] = _safety3d(checker, wp, profile, opts)
    summary["altitude"] = _altitude_summary3d(data, wp, profile)
    return _finished(wp, data, summary, opts)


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
    data = assemble_mission_data(
        np.ascontiguousarray(pts[:, :2]), world, heights, mode, opts, georeference=georeference,
        crs=vmap.crs, properties=properties, heights_m=heights,
    )  # fmt: skip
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


def _altitude_summary3d(data: MissionData, wp: Waypoints, p: FlownProfile) -> dict[str, Any]:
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
