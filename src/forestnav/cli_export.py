"""Export options of ``forestnav plan``: ``--export FILE`` and friends.

``forestnav plan`` (in :mod:`forestnav.cli`) calls, in this order:

1. :func:`add_export_arguments` while building its parser;
2. :func:`validate_export_args` after loading the map and before planning, so bad
   options fail with a one-line :class:`~forestnav.errors.ForestnavError` (exit 2)
   before any work and before any file is written;
3. :func:`run_exports` with the final smoothed path; it returns a JSON-able dict
   for the command's JSON output.

All logic lives in :mod:`forestnav.export`; this module only maps options.
Defaults are those of :class:`forestnav.export.ExportOptions`.
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping
from typing import Any

from numpy.typing import ArrayLike

from forestnav.export.formats import FORMATS
from forestnav.export.mission import ExportOptions, check_export_request, export_mission
from forestnav.maps.grid import GridMap

__all__ = ["add_export_arguments", "export_options", "run_exports", "validate_export_args"]

_DEFAULTS = ExportOptions()


def add_export_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the export options to the ``forestnav plan`` parser (an argument group).

    Destinations: ``export`` (list or ``None``), ``altitude``, ``speed``,
    ``acceptance_radius``, ``geo_origin``, ``waypoint_spacing``, ``max_deviation``,
    ``max_lateral_accel``, ``max_accel``, ``takeoff``, ``land``.
    """
    g = parser.add_argument_group(
        "export",
        "write the path as a mission or GIS file; straight legs keep the clearance margin",
    )
    g.add_argument(
        "--export",
        metavar="FILE",
        action="append",
        default=None,
        help=f"write the path to FILE; format by extension: {', '.join(FORMATS)} (repeatable)",
    )
    g.add_argument(
        "--altitude",
        metavar="M",
        type=float,
        default=_DEFAULTS.altitude_m,
        help=f"flight altitude in metres above take-off (default {_DEFAULTS.altitude_m})",
    )
    g.add_argument(
        "--speed",
        metavar="M/S",
        type=float,
        default=_DEFAULTS.speed_mps,
        help=f"cruise speed in m/s (default {_DEFAULTS.speed_mps})",
    )
    g.add_argument(
        "--acceptance-radius",
        metavar="M",
        type=float,
        default=_DEFAULTS.acceptance_radius_m,
        help=f"waypoint acceptance radius in metres (default {_DEFAULTS.acceptance_radius_m})",
    )
    g.add_argument(
        "--no-takeoff",
        dest="takeoff",
        action="store_false",
        help="no take-off item at the start of the mission (for a vehicle already in the air; "
        "by default the mission begins with a take-off to --altitude)",
    )
    g.add_argument(
        "--land",
        action="store_true",
        help="end the mission with a landing at the goal (default: hold at the last waypoint)",
    )
    g.add_argument(
        "--geo-origin",
        metavar="LAT,LON[,HEADING]",
        default=None,
        help="for a map without a CRS: WGS84 position of the map origin (its lower-left corner) "
        "and the heading of the map's +Y axis in degrees clockwise from true north (default 0)",
    )
    g.add_argument(
        "--waypoint-spacing",
        metavar="M",
        type=float,
        default=None,
        help="longest straight leg between waypoints in metres (default: no limit)",
    )
    g.add_argument(
        "--max-deviation",
        metavar="M",
        type=float,
        default=None,
        help="largest distance of a leg from the smoothed path in metres (default: 0.25 cell)",
    )
    g.add_argument(
        "--max-lateral-accel",
        metavar="M/S2",
        type=float,
        default=_DEFAULTS.max_lateral_accel_mps2,
        help="lateral acceleration limit of the flight estimate in m/s^2 "
        f"(default {_DEFAULTS.max_lateral_accel_mps2})",
    )
    g.add_argument(
        "--max-accel",
        metavar="M/S2",
        type=float,
        default=_DEFAULTS.max_accel_mps2,
        help="acceleration limit of the flight estimate in m/s^2 "
        f"(default {_DEFAULTS.max_accel_mps2})",
    )


def export_options(args: argparse.Namespace) -> ExportOptions:
    """Build (and so validate) :class:`ExportOptions` from parsed arguments."""
    return ExportOptions(
        altitude_m=args.altitude,
        speed_mps=args.speed,
        acceptance_radius_m=args.acceptance_radius,
        geo_origin=args.geo_origin,
        waypoint_spacing_m=args.waypoint_spacing,
        max_deviation_m=args.max_deviation,
        max_lateral_accel_mps2=args.max_lateral_accel,
        max_accel_mps2=args.max_accel,
        takeoff=args.takeoff,
        land=args.land,
    )


def validate_export_args(args: argparse.Namespace, grid: GridMap) -> None:
    """Raise :class:`~forestnav.errors.ForestnavError` (one line) when export options are bad.

    Checks every value, the file extensions and folders, and that lat/lon formats
    have a georeference (map CRS or ``--geo-origin``); writes nothing.
    """
    check_export_request(grid, list(args.export or []), export_options(args))


def run_exports(
    args: argparse.Namespace,
    grid: GridMap,
    path_cells: ArrayLike,
    metrics: Mapping[str, Any],
    clearance_m: float,
) -> dict[str, Any]:
    """Thin the path, write every ``--export`` file and return the JSON-able summary.

    ``path_cells`` is the final (smoothed) path, ``(N, 2)`` float cells;
    ``clearance_m`` the margin the legs must keep. See
    :func:`forestnav.export.export_mission` for the returned keys.
    """
    return export_mission(
        grid,
        path_cells,
        list(args.export or []),
        export_options(args),
        clearance_m=clearance_m,
        metrics=metrics,
    )
