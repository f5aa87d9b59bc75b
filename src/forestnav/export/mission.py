"""One call from a planned path to mission files: thin, check, estimate, write.

:func:`export_mission` is what ``forestnav plan --export`` runs (through
:mod:`forestnav.cli.export`); :func:`build_mission` is the same without the
files (the mission, its checks and its summary, for a figure or a web page);
:func:`check_export_request` is the part that can run before planning, so bad
options fail fast and nothing is written. The altitudes are those of
:mod:`forestnav.export.altitude`.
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
from forestnav.errors import ForestnavError, InvalidParameterError, ResourceLimitError
from forestnav.export.altitude import (
    AltitudeMode,
    altitude_mode,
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
from forestnav.export.formats import MissionData, check_export_paths, mission_data, write_exports
from forestnav.export.geo import Georeference, georeference_for
from forestnav.export.options import LIMITS, ExportOptions
from forestnav.export.vehicle import (
    DEFAULT_SAFETY_MARGIN_M,
    margin_warnings,
)
from forestnav.export.verify import flight_of, raise_if_failed, verify_flight
from forestnav.export.waypoints import Waypoints, thin_waypoints
from forestnav.fileio import OutputSet, jsonable
from forestnav.geometry import REPEAT_TOL, as_points, dedupe, segment_lengths
from forestnav.maps.grid import GridMap

__all__ = [
    "LIMITS",
    "MAX_MISSION_ITEMS",
    "ExportOptions",
    "Mission",
    "build_mission",
    "check_export_request",
    "check_item_total",
    "check_spacing_items",
    "export_mission",
    "ground_usable_map",
    "mission_item_count",
]

#: Most items a MAVLink mission holds, home included: ``MISSION_COUNT.count`` and
#: ``MISSION_ITEM_INT.seq`` are 16-bit.
MAX_MISSION_ITEMS = 65_535


def check_vehicle_margin(clearance_m: float, opts: ExportOptions) -> None:
    """Refuse a mission whose clearance is below the vehicle's radius (one line)."""
    if clearance_m < opts.uav_radius_m - 1e-12:
        raise InvalidParameterError(
            f"the plan keeps {clearance_m:g} m from the obstacles, less than the vehicle's "
            f"radius of {opts.uav_radius_m:g} m (uav_radius_m): the airframe would touch what "
            "the mission is said to clear; nothing was written (plan with clearance_m at least "
            f"{opts.uav_radius_m + DEFAULT_SAFETY_MARGIN_M:g}, or give the real uav_radius_m)",
            field="clearance_m",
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


def check_export_request(
    grid: GridMap, paths: Sequence[str | os.PathLike[str]], options: ExportOptions
) -> Georeference | None:
    """Validate export targets, georeferencing and altitudes before planning.

    Returns the georeference (``None`` without one).

    Raises
    ------
    InvalidParameterError
        Unknown extension, missing folder, a lat/lon format without a georeference,
        a CRS pyproj cannot parse, a map CRS together with ``geo_origin``, or (with
        ``paths``) an altitude outside the map's flight band
        (:func:`~forestnav.export.altitude.altitude_mode`).
    """
    georef = None
    if paths or options.geo_origin is not None:
        georef = georeference_for(grid, options.geo_origin)
    check_export_paths(paths, georef is not None)
    if paths:
        altitude_mode(grid, options)
    return georef


def ground_usable_map(
    grid: GridMap, options: ExportOptions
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
    """
    mode = altitude_mode(grid, options)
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
    checker: GridChecker | GridMap,
    path_cells: ArrayLike,
    options: ExportOptions | None = None,
    *,
    georeference: Georeference | None = None,
    metrics: Mapping[str, Any] | None = None,
) -> Mission:
    """Thin ``path_cells`` to waypoints, set and verify their altitudes, estimate the flight.

    :func:`export_mission` without writing; the parameters are its own.
    ``georeference`` comes from :func:`check_export_request` (``None``: none).

    Raises
    ------
    ForestnavError
        As :func:`export_mission`.
    """
    ch = as_checker(checker)
    grid = ch.grid
    opts = ExportOptions() if options is None else options
    check_vehicle_margin(ch.margin_to_raw_m, opts)
    mode = altitude_mode(grid, opts)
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
    if not wp.legs_free:
        raise ForestnavError(
            "the path to export crosses an obstacle of the map, so its mission legs would too; "
            "nothing was written (export a collision-free path)"
        )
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
    summary["warnings"] = margin_warnings(
        ch.margin_to_raw_m, opts.uav_radius_m, mode.margin_m if mode.follows_ground else 1.0
    )
    summary["altitude"] = _altitude_summary(data, wp, grid)
    # the options were validated once, when ExportOptions was built
    summary["flight"] = summary_of(
        dedupe(data.world),
        opts.speed_mps,
        opts.max_lateral_accel_mps2,
        opts.max_accel_mps2,
        opts.power_model,
        _climb_altitudes(data),
    )
    summary = jsonable(summary)
    # the GeoJSON properties carry the whole summary, flight estimate included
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
    """Altitudes for the flight estimate: above home, known at every (de-duplicated) waypoint."""
    if data.ground_m is None:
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
    georef = check_export_request(ch.grid, paths, opts)
    mission = build_mission(ch, path_cells, opts, georeference=georef, metrics=metrics)
    written = write_exports(paths, mission.data, out)
    summary = dict(mission.summary)
    summary["files"] = [os.fspath(p) for p in written]
    result: dict[str, Any] = jsonable(summary)
    return result
