"""Export options of ``forestnav plan``: ``--export FILE`` and friends.

``forestnav plan`` (:mod:`forestnav.cli.plan`) calls :func:`add_export_arguments`
while building its parser, :func:`export_options` when it reads the command line
into its :class:`~forestnav.job.PlanJob` (so bad options fail with a one-line
:class:`~forestnav.errors.ForestnavError`, exit 2, before any work), and
:func:`print_mission` for the summary. The job checks the targets before
planning (:func:`forestnav.export.mission.check_export_request`) and writes the
mission into the command's one :class:`~forestnav.fileio.OutputSet`.

All logic lives in :mod:`forestnav.export`; this module only maps options.
Defaults are those of :class:`forestnav.export.ExportOptions`; :data:`FLAGS`
maps its fields to the options, so library errors (which name fields) are
printed with the option's spelling.
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping
from typing import Any

from forestnav.errors import InvalidParameterError
from forestnav.export.altitude import ALTITUDE_FRAMES
from forestnav.export.corners import AUTOPILOTS
from forestnav.export.formats import FORMATS
from forestnav.export.options import ExportOptions
from forestnav.export.vehicle import DEFAULT_SAFETY_MARGIN_M

__all__ = [
    "FLAGS",
    "add_export_arguments",
    "add_ground_arguments",
    "export_options",
    "print_mission",
]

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
    "altitude_frame": "--altitude-frame",
    "vertical_margin_m": "--vertical-margin",
    "height_band_m": "--height-band",
    "min_acceptance_radius_m": "--min-acceptance-radius",
    "autopilot": "--autopilot",
    "wpnav_accel_mps2": "--wpnav-accel",
    "uav_radius_m": "--uav-radius",
    "max_ground_gap_m": "--max-ground-gap",
    "ground_model": "--ground-model",
    "flat_ground": "--flat-ground",
    "export": "--export",
}


def add_ground_arguments(p: Any, *, follows: str, flat: str) -> None:
    """``--ground-model DTM`` and ``--flat-ground``, which exclude each other: the ground
    that ``follows`` (``plan --export``'s altitudes, ``verify``'s judged heights)."""
    ground = p.add_mutually_exclusive_group()
    ground.add_argument(
        "--ground-model",
        metavar="DTM",
        default=None,
        help=f"a terrain model (GeoTIFF, or ESRI ASCII .asc with its .prj) whose elevations "
        f"{follows} instead of the map's ground; needed for a map of a height-normalised cloud",
    )
    ground.add_argument(
        "--flat-ground",
        action="store_true",
        help=f"for a map of a height-normalised cloud: the site is flat, {flat}",
    )


def add_export_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the export options to the ``forestnav plan`` parser (an argument group).

    Destinations: ``export`` (list or ``None``), ``altitude``, ``altitude_frame``,
    ``vertical_margin``, ``height_band``, ``max_ground_gap``, ``ground_model``,
    ``flat_ground``, ``speed``, ``acceptance_radius``, ``geo_origin``,
    ``waypoint_spacing``, ``max_deviation``, ``max_lateral_accel``, ``max_accel``,
    ``takeoff``, ``land``.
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
        default=None,
        help="flight height above ground in metres, inside the map's flight band less "
        f"--vertical-margin (default {_DEFAULTS.altitude_m}); with a ground model the "
        "waypoints follow it, without one the mission flies this high above take-off; not "
        "for a voxel map (a 3D path carries its heights)",
    )
    g.add_argument(
        "--altitude-frame",
        choices=sorted(ALTITUDE_FRAMES),
        default=_DEFAULTS.altitude_frame,
        help="relative: MAV_FRAME_GLOBAL_RELATIVE_ALT with altitudes from the ground model "
        "(default); terrain: MAV_FRAME_GLOBAL_TERRAIN_ALT at the constant height, for a "
        "vehicle that follows the terrain itself (a rangefinder; ArduPilot)",
    )
    g.add_argument(
        "--vertical-margin",
        metavar="M",
        type=float,
        default=_DEFAULTS.vertical_margin_m,
        help="kept inside the flight band on each side, metres: the ground model's error "
        f"plus the autopilot's altitude hold (default {_DEFAULTS.vertical_margin_m})",
    )
    g.add_argument(
        "--height-band",
        metavar="LO:HI",
        default=None,
        help="the flight band in metres above ground, for a map with a ground model whose "
        "YAML records none (height_band_m)",
    )
    g.add_argument(
        "--max-ground-gap",
        metavar="M",
        type=float,
        default=_DEFAULTS.max_ground_gap_m,
        help="fly only over ground within M metres of a ground return; the vertical margin "
        f"widens with that gap, and plan --export blocks the cells beyond it "
        f"(default {_DEFAULTS.max_ground_gap_m:g})",
    )
    add_ground_arguments(
        g,
        follows="the altitudes follow",
        flat="fly --altitude above take-off (recorded as flat_ground in the summary)",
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
        help="largest waypoint acceptance radius in metres: each waypoint gets the largest "
        "radius up to it whose corner cut (the triangle the vehicle may fly across once "
        f"inside the radius) keeps the clearance and the band (default "
        f"{_DEFAULTS.acceptance_radius_m})",
    )
    g.add_argument(
        "--uav-radius",
        metavar="M",
        type=float,
        default=_DEFAULTS.uav_radius_m,
        help="the vehicle's radius, propellers included, metres (default "
        f"{_DEFAULTS.uav_radius_m}): a plan made for a mission without --set clearance_m "
        f"keeps this plus {DEFAULT_SAFETY_MARGIN_M} m from the obstacles; a smaller "
        "clearance is refused",
    )
    g.add_argument(
        "--min-acceptance-radius",
        metavar="M",
        type=float,
        default=_DEFAULTS.min_acceptance_radius_m,
        help="smallest acceptance radius a corner may get before the mission is refused, "
        f"metres (default {_DEFAULTS.min_acceptance_radius_m}, PX4's smallest NAV_ACC_RAD)",
    )
    g.add_argument(
        "--autopilot",
        choices=AUTOPILOTS,
        default=_DEFAULTS.autopilot,
        help="whose corner rule to check and write the mission for: px4 (default; the "
        "vehicle switches legs inside each waypoint's acceptance radius) or ardupilot "
        "(Copter ignores the radius and blends the legs over its braking distance; corners "
        "whose blend is not clear get a 1 s hold, where it stops)",
    )
    g.add_argument(
        "--wpnav-accel",
        metavar="M/S2",
        type=float,
        default=_DEFAULTS.wpnav_accel_mps2,
        help="ArduPilot's WPNAV_ACCEL in m/s^2, for --autopilot ardupilot: the blend of two "
        f"legs starts speed^2 / (2 WPNAV_ACCEL) before the corner (default "
        f"{_DEFAULTS.wpnav_accel_mps2})",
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
        metavar="LAT,LON[,HEADING][@X,Y]",
        default=None,
        help="for a map without a CRS: WGS84 position of the map origin (its lower-left corner), "
        "or with @X,Y of that point of the map's frame (the cloud's own metres, e.g. a "
        "surveyed point), and the heading of the map's +Y axis in degrees clockwise from true "
        "north (default 0)",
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


def _band(text: str | None) -> tuple[float, float] | None:
    if text is None:
        return None
    parts = str(text).split(":")
    try:
        lo, hi = (float(v) for v in parts)
    except ValueError:
        raise InvalidParameterError(
            f"height_band_m must be LO:HI in metres above ground, e.g. 1:3; got {text!r}",
            field="height_band_m",
        ) from None
    return (lo, hi)


def export_options(args: argparse.Namespace) -> ExportOptions:
    """Build (and so validate) :class:`ExportOptions` from parsed arguments."""
    return ExportOptions(
        altitude_m=_DEFAULTS.altitude_m if args.altitude is None else args.altitude,
        altitude_frame=args.altitude_frame,
        vertical_margin_m=args.vertical_margin,
        height_band_m=_band(args.height_band),
        max_ground_gap_m=args.max_ground_gap,
        ground_model=args.ground_model,
        flat_ground=args.flat_ground,
        speed_mps=args.speed,
        acceptance_radius_m=args.acceptance_radius,
        geo_origin=args.geo_origin,
        waypoint_spacing_m=args.waypoint_spacing,
        max_deviation_m=args.max_deviation,
        max_lateral_accel_mps2=args.max_lateral_accel,
        max_accel_mps2=args.max_accel,
        takeoff=args.takeoff,
        land=args.land,
        min_acceptance_radius_m=args.min_acceptance_radius,
        autopilot=args.autopilot,
        wpnav_accel_mps2=args.wpnav_accel,
        uav_radius_m=args.uav_radius,
    )


def print_mission(export: Mapping[str, Any]) -> None:
    """The ``mission``, ``safety`` and ``wrote`` lines of a plan's export summary (2D and 3D)."""
    flight = export["flight"]
    print(
        f"mission   {export['waypoints']} waypoints ({export['mission_items']} items), "
        f"{flight['distance_m']:.1f} m in {flight['time_s']:.1f} s"
        + (f", {flight['energy_wh']:.2f} Wh" if "energy_wh" in flight else "")
    )
    corners = export.get("corners")
    if corners:
        smallest = corners.get("smallest_acceptance_radius_m")
        print(
            f"corners   {corners['autopilot']}: acceptance radius up to "
            f"{corners['acceptance_radius_m']:g} m, smallest "
            + ("-" if smallest is None else f"{smallest:.2f} m")
            + f", {corners['corners_reduced']} reduced for the cut"
            + (f", {corners['corners_held']} holds" if corners["autopilot"] == "ardupilot" else "")
        )
    safety = export.get("safety")
    if safety:

        def metres(v: float | None, digits: int) -> str:
            return "no obstacle" if v is None else f"{v:.{digits}f} m"

        closest = ", ".join(
            f"{r['leg']} ({metres(r['clearance_cells_m'], 2)})" for r in safety["closest_legs"]
        )
        print(
            f"safety    every leg and corner keeps {safety['clearance_m']:g} m from the obstacle "
            f"cells (closest {metres(safety['min_clearance_cells_m'], 3)}; vehicle radius "
            f"{safety['uav_radius_m']:g} m); closest legs {closest}"
        )
        lo, hi = safety["min_height_above_ground_m"], safety["max_height_above_ground_m"]
        unknown = safety["nearest_unknown_m"]
        parts = []
        if lo is not None:
            parts.append(f"height above ground {lo:.2f}..{hi:.2f} m")
        if unknown is not None:
            near = unknown < 20.0
            parts.append(
                f"nearest unknown cell {unknown:.2f} m" if near else "no unknown cell within 20 m"
            )
        if parts:
            print("          " + "; ".join(parts))
    for w in export.get("warnings", []):
        print(f"warning   {w}")
    for f in export.get("files", []):
        print(f"wrote     {f}")
