"""Export options of ``forestnav plan``: ``--export FILE`` and friends.

``forestnav plan`` (:mod:`forestnav.cli.plan`) calls, in this order:

1. :func:`add_export_arguments` while building its parser;
2. :func:`export_options` and :func:`check_exports` after loading the map and
   before planning, so bad options fail with a one-line
   :class:`~forestnav.errors.ForestnavError` (exit 2) before any work and
   before any file is written;
3. :func:`forestnav.export.export_mission` with the final path, into the
   command's one :class:`~forestnav.fileio.OutputSet`.

All logic lives in :mod:`forestnav.export`; this module only maps options.
Defaults are those of :class:`forestnav.export.ExportOptions`; :data:`FLAGS`
maps its fields to the options, so library errors (which name fields) are
printed with the option's spelling.
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Sequence

from forestnav.export.formats import FORMATS
from forestnav.export.mission import ExportOptions, check_export_request
from forestnav.maps.grid import GridMap

__all__ = ["FLAGS", "add_export_arguments", "check_exports", "export_options"]

_DEFAULTS = ExportOptions()

#: ExportOptions fields -> their ``forestnav plan`` option
FLAGS = {
    "altitude_m": "--altitude",
    "speed_mps": "--speed",
    "acceptance_radius_m": "--acceptance-radius",
    "geo_origin": "--geo-origin",
    "waypoint_spacing_m": "--waypoint-spacing",
    "max_deviation_m": "--max-deviation",
    "max_lateral_accel_mps2": "--max-lateral-accel",
    "max_accel_mps2": "--max-accel",
    "export": "--export",
}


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


def check_exports(
    grid: GridMap, files: Sequence[str | os.PathLike[str]], options: ExportOptions
) -> None:
    """Raise :class:`~forestnav.errors.ForestnavError` (one line) when export targets are bad.

    Checks the file extensions and folders, and that lat/lon formats have a
    georeference (map CRS or ``--geo-origin``); writes nothing.
    """
    check_export_request(grid, list(files), options)
