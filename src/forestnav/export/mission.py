"""One call from a planned path to mission files: thin, check, estimate, write.

:func:`export_mission` is what ``forestnav plan --export`` runs (through
:mod:`forestnav.cli.export`); :func:`check_export_request` is the part that can
run before planning, so bad options fail fast and nothing is written.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from numpy.typing import ArrayLike

from forestnav.collision.checker import GridChecker, as_checker
from forestnav.errors import ForestnavError, ResourceLimitError
from forestnav.export._checks import bounded
from forestnav.export.flight import (
    DEFAULT_ACCEL_MPS2,
    DEFAULT_LATERAL_ACCEL_MPS2,
    DEFAULT_SPEED_MPS,
    QuadrotorPowerModel,
    summary_of,
)
from forestnav.export.formats import check_export_paths, mission_data_of, write_exports
from forestnav.export.geo import Georeference, georeference_for, parse_geo_origin
from forestnav.export.waypoints import thin_waypoints
from forestnav.fileio import OutputSet
from forestnav.geometry import as_points, dedupe, segment_lengths
from forestnav.maps.grid import GridMap
from forestnav.serialize import jsonable

__all__ = [
    "LIMITS",
    "MAX_MISSION_ITEMS",
    "ExportOptions",
    "check_export_request",
    "export_mission",
    "mission_item_count",
]

#: Most items a MAVLink mission holds, home included: ``MISSION_COUNT.count`` and
#: ``MISSION_ITEM_INT.seq`` are 16-bit.
MAX_MISSION_ITEMS = 65_535

#: Sane range ``(low, high, unit)`` of every number of :class:`ExportOptions`; a
#: value outside it is refused with a one-line error naming the option. The lower
#: bounds are open (``> low``) except for ``waypoint_spacing_m`` and
#: ``max_deviation_m``, whose lower bounds are the smallest useful values.
#:
#: * altitude: 500 m, far above any forest mission (regulations stop at 120 m);
#: * speed: 30 m/s, above the horizontal speed limits of ArduPilot and PX4 (20 m/s);
#: * acceptance radius: 100 m;
#: * accelerations: 50 m/s^2 (5 g);
#: * waypoint spacing: 0.1 m (below GNSS accuracy) to 100 km;
#: * deviation: 1 mm to 100 m.
LIMITS: dict[str, tuple[float, float, str]] = {
    "altitude_m": (0.0, 500.0, "metres"),
    "speed_mps": (0.0, 30.0, "m/s"),
    "acceptance_radius_m": (0.0, 100.0, "metres"),
    "waypoint_spacing_m": (0.1, 100_000.0, "metres"),
    "max_deviation_m": (0.001, 100.0, "metres"),
    "max_lateral_accel_mps2": (0.0, 50.0, "m/s^2"),
    "max_accel_mps2": (0.0, 50.0, "m/s^2"),
}
_CLOSED_BELOW = frozenset({"waypoint_spacing_m", "max_deviation_m"})


@dataclass(frozen=True)
class ExportOptions:
    """Options of a mission export; validated on construction (ranges: :data:`LIMITS`).

    Parameters
    ----------
    altitude_m
        Flight altitude, metres above take-off (``--altitude``).
    speed_mps
        Cruise speed, m/s (``--speed``), written to ``.plan`` and used by the estimate.
    acceptance_radius_m
        Waypoint acceptance radius, metres (``--acceptance-radius``).
    geo_origin
        ``"LAT,LON[,HEADING]"`` placing the map's origin (lower-left corner) on
        the globe, for maps without a CRS (``--geo-origin``; see :mod:`forestnav.export.geo`).
    waypoint_spacing_m
        Longest leg, metres (``--waypoint-spacing``); ``None``: no bound.
    max_deviation_m
        Largest leg-to-curve distance, metres (``--max-deviation``); ``None``: a
        quarter cell (:data:`~forestnav.export.waypoints.DEFAULT_DEVIATION_CELLS`).
    max_lateral_accel_mps2, max_accel_mps2
        Acceleration limits of the flight estimate, m/s^2.
    power_model
        Energy model of the estimate; ``None`` skips energy.
    takeoff
        Begin the mission with a take-off to ``altitude_m`` at the start
        (``--no-takeoff`` turns it off, for a vehicle that is already airborne).
    land
        End the mission with a landing at the goal (``--land``); otherwise the
        vehicle holds at the last waypoint.
    """

    altitude_m: float = 2.0
    speed_mps: float = DEFAULT_SPEED_MPS
    acceptance_radius_m: float = 0.5
    geo_origin: str | None = None
    waypoint_spacing_m: float | None = None
    max_deviation_m: float | None = None
    max_lateral_accel_mps2: float = DEFAULT_LATERAL_ACCEL_MPS2
    max_accel_mps2: float = DEFAULT_ACCEL_MPS2
    power_model: QuadrotorPowerModel | None = field(default_factory=QuadrotorPowerModel)
    takeoff: bool = True
    land: bool = False

    def __post_init__(self) -> None:
        for name, (lo, hi, unit) in LIMITS.items():
            value = getattr(self, name)
            if value is not None:
                v = bounded(name, value, lo, hi, unit, lo_open=name not in _CLOSED_BELOW)
                object.__setattr__(self, name, v)
        if self.geo_origin is not None:
            parse_geo_origin(self.geo_origin)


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
    if opts.waypoint_spacing_m is None:
        return
    length = float(segment_lengths(as_points(path_cells, 2)).sum()) * grid.resolution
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


def check_export_request(
    grid: GridMap, paths: Sequence[str | os.PathLike[str]], options: ExportOptions
) -> Georeference | None:
    """Validate export targets and georeferencing before planning; return the georeference.

    Raises
    ------
    InvalidParameterError
        Unknown extension, missing folder, a lat/lon format without a georeference,
        a CRS pyproj cannot parse, or a map CRS together with ``geo_origin``.
    """
    georef = None
    if paths or options.geo_origin is not None:
        georef = georeference_for(grid, options.geo_origin)
    check_export_paths(paths, georef is not None)
    return georef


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
        JSON-able summary: ``waypoints`` (count), ``worst_leg_clearance_m``
        (:func:`~forestnav.export.waypoints.leg_clearances`), ``max_deviation_m`` (measured),
        the bounds used, ``legs_within_margin``, ``forced_legs``,
        ``georeference``, ``files`` (in order) and ``flight``
        (:func:`~forestnav.export.flight.flight_summary`).

    Raises
    ------
    ForestnavError
        Bad targets (nothing written), or a path whose straight legs would
        touch an obstacle of the map (nothing written).
    ResourceLimitError
        A mission of more than :data:`MAX_MISSION_ITEMS` items (checked from the
        spacing before any waypoint is made, and again after thinning), or a
        densified curve beyond the memory limit; nothing written.
    """
    ch = as_checker(checker)
    grid = ch.grid
    opts = ExportOptions() if options is None else options
    georef = check_export_request(grid, paths, opts)
    _check_item_count(path_cells, grid, opts)
    wp = thin_waypoints(
        ch,
        path_cells,
        max_deviation_m=opts.max_deviation_m,
        waypoint_spacing_m=opts.waypoint_spacing_m,
    )
    items = mission_item_count(wp.count, opts)
    if items > MAX_MISSION_ITEMS:
        raise ResourceLimitError(
            f"the mission would have {items:,} items, more than the {MAX_MISSION_ITEMS:,} a "
            f"MAVLink mission holds (16-bit count); nothing was written (use a larger "
            f"max_deviation_m or waypoint_spacing_m, or split the path)"
        )
    if not wp.legs_free:
        raise ForestnavError(
            "the path to export crosses an obstacle of the map, so its mission legs would too; "
            "nothing was written (export a collision-free path)"
        )
    # the options were validated once, when ExportOptions was built
    flight = summary_of(
        dedupe(grid.cell_to_world(wp.cells)),
        opts.speed_mps,
        opts.max_lateral_accel_mps2,
        opts.max_accel_mps2,
        opts.power_model,
    )
    summary: dict[str, Any] = {
        "waypoints": wp.count,
        "worst_leg_clearance_m": wp.worst_leg_clearance_m,
        "clearance_margin_m": wp.clearance_m,
        "legs_within_margin": wp.legs_within_margin,
        "forced_legs": wp.forced_legs,
        "max_deviation_m": wp.max_deviation_m,
        "deviation_tolerance_m": wp.tolerance_m,
        "waypoint_spacing_m": wp.spacing_m,
        "altitude_m": opts.altitude_m,
        "acceptance_radius_m": opts.acceptance_radius_m,
        "takeoff": opts.takeoff,
        "land": opts.land,
        "map_crs": grid.crs,
        "georeference": None if georef is None else georef.description,
        "flight": flight,
    }
    data = mission_data_of(
        grid,
        wp.cells,
        georeference=georef,
        altitude_m=opts.altitude_m,
        acceptance_radius_m=opts.acceptance_radius_m,
        speed_mps=opts.speed_mps,
        properties={"metrics": dict(metrics or {}), "export": summary},
        takeoff=opts.takeoff,
        land=opts.land,
    )
    written = write_exports(paths, data, out)
    summary["files"] = [os.fspath(p) for p in written]
    result: dict[str, Any] = jsonable(summary)
    return result
