"""``forestnav verify MISSION --map MAP [--cloud CLOUD]``: fly a mission file over the scan.

The check a pilot runs on a mission before flying it under the canopy: any
``.plan`` or ``.waypoints`` file (forestnav's own, or one drawn in
QGroundControl or Mission Planner), flown under the flight model of
:mod:`forestnav.export.verify` over the map, its ground model and, with
``--cloud``, the cloud's own returns in the flight band. Exit 0 when the mission
keeps the clearance and the band everywhere, 1 when it does not (each failure one
line), 2 for bad input.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from typing import Any

import numpy as np

from forestnav.cli.common import (
    EXIT_NO_PATH,
    EXIT_OK,
    add_max_memory,
    apply_max_memory,
    check_output,
)
from forestnav.cli.export import add_ground_arguments
from forestnav.errors import InvalidParameterError
from forestnav.export.altitude import (
    DEFAULT_MAX_GROUND_GAP_M,
    export_ground,
    flat_ground_refused,
    flight_band,
    not_terrain,
    parse_band,
    terrain_needed,
)
from forestnav.export.corners import AUTOPILOTS, DEFAULT_WPNAV_ACCEL_MPS2
from forestnav.export.geo import georeference_for
from forestnav.export.options import ExportOptions
from forestnav.export.vehicle import DEFAULT_UAV_RADIUS_M, mission_clearance
from forestnav.export.verify import (
    DEFAULT_ACCEPTANCE_M,
    NO_GROUND_NOTE,
    read_mission,
    verify_flight,
)
from forestnav.fileio import OutputSet, jsonable
from forestnav.maps.io import is_voxel_map_file, load_grid
from forestnav.maps.terrain import READER_MIN_WEIGHT
from forestnav.pointcloud import read_cloud

__all__ = ["add_parser", "run"]

#: the default clearance a mission is held to, metres (the export's default)
_CLEARANCE_HELP = (
    "the clearance the mission must keep from every obstacle cell and return, metres "
    "(default: the vehicle's radius plus the safety margin of a forestnav export, "
    "--uav-radius + 0.3)"
)


def add_parser(sub: Any) -> None:
    """Add ``verify`` to an argparse ``add_subparsers()`` object."""

    p = sub.add_parser(
        "verify",
        help="fly a mission file over a map and its cloud: clearance, band, unknown cells",
        description="Fly a mission (.plan or .waypoints) over a map: per leg and per corner "
        "the clearance to the map's obstacle cells and to the cloud's returns in the band, "
        "the lowest and highest height above ground, the unknown cells crossed. Exit 1 when "
        "the mission leaves the clearance or the band.",
    )
    p.add_argument("mission", help="mission file: QGroundControl .plan or QGC WPL .waypoints")
    p.add_argument("--map", required=True, help="the map the mission flies over (YAML + PGM)")
    p.add_argument(
        "--cloud",
        help="the point cloud the map was made from: its returns in the flight band are "
        "obstacles too (heights above the map's ground model)",
    )
    p.add_argument("--clearance", metavar="M", type=float, default=None, help=_CLEARANCE_HELP)
    add_ground_arguments(
        p,
        follows="the heights above ground are judged over",
        flat="altitudes above home are heights above ground (as plan --export --flat-ground)",
    )
    p.add_argument(
        "--uav-radius",
        metavar="M",
        type=float,
        default=DEFAULT_UAV_RADIUS_M,
        help=f"the vehicle's radius, propellers included, metres (default {DEFAULT_UAV_RADIUS_M})",
    )
    p.add_argument(
        "--vertical-margin",
        metavar="M",
        type=float,
        default=None,
        help="kept inside the flight band on each side, metres (default 0.5, as the export)",
    )
    p.add_argument("--height-band", metavar="LO:HI", default=None, help="the flight band, for a "
                   "map that records none")  # fmt: skip
    p.add_argument(
        "--max-ground-gap",
        metavar="M",
        type=float,
        default=DEFAULT_MAX_GROUND_GAP_M,
        help="largest distance from the ground under the flight to a ground return, metres "
        f"(default {DEFAULT_MAX_GROUND_GAP_M:g}; the margin widens with it as for plan --export)",
    )
    p.add_argument(
        "--autopilot",
        choices=AUTOPILOTS,
        default="px4",
        help="whose corner rule the vehicle flies (default px4)",
    )
    p.add_argument(
        "--default-acceptance-radius",
        metavar="M",
        type=float,
        default=DEFAULT_ACCEPTANCE_M,
        help="the acceptance radius of an item whose param2 is 0 (PX4's NAV_ACC_RAD; default "
        f"{DEFAULT_ACCEPTANCE_M} m for multicopters)",
    )
    p.add_argument(
        "--wpnav-accel",
        metavar="M/S2",
        type=float,
        default=DEFAULT_WPNAV_ACCEL_MPS2,
        help=f"ArduPilot's WPNAV_ACCEL (default {DEFAULT_WPNAV_ACCEL_MPS2})",
    )
    p.add_argument(
        "--geo-origin",
        metavar="LAT,LON[,HEADING][@X,Y]",
        default=None,
        help="for a map without a CRS: the position of its lower-left corner, or with @X,Y "
        "of that map point (as plan --export)",
    )
    p.add_argument("--json", action="store_true", help="print the report as one JSON object")
    p.add_argument("--plot", metavar="FILE.png", help="the flown track coloured by clearance, "
                   "and the profile")  # fmt: skip
    add_max_memory(p)


def _band_returns(cloud_path: str, grid: Any, band: tuple[float, float]) -> Any:
    """World x/y of the cloud's returns whose height above the map's ground is in ``band``."""

    cloud = read_cloud(cloud_path)
    xyz = np.asarray(cloud.xyz, dtype=np.float64)
    g = grid.ground
    if g is None:
        height = xyz[:, 2]
    else:
        height = xyz[:, 2] - g.elevation_at(xyz[:, :2]) * g.to_metres
    keep = np.isfinite(height) & (height >= band[0]) & (height <= band[1])
    return xyz[keep, :2]


def _options(args: argparse.Namespace) -> ExportOptions:
    """The numbers of ``args`` checked as ``plan --export`` checks them (one line each, in
    the command's spelling): a NaN would pass every comparison of the verdict."""
    if args.clearance is not None and not (math.isfinite(args.clearance) and args.clearance >= 0):
        raise InvalidParameterError(
            f"--clearance must be a finite number >= 0 metres, got {args.clearance:g}"
        )
    d = args.default_acceptance_radius
    if not (math.isfinite(d) and 0 < d <= 100):
        raise InvalidParameterError(
            f"--default-acceptance-radius must be in (0, 100] metres, got {d:g}"
        )
    given = {} if args.vertical_margin is None else {"vertical_margin_m": args.vertical_margin}
    return ExportOptions(
        uav_radius_m=args.uav_radius,
        max_ground_gap_m=args.max_ground_gap,
        wpnav_accel_mps2=args.wpnav_accel,
        ground_model=args.ground_model,
        flat_ground=args.flat_ground,
        **given,
    )


def _judged_over(grid: Any, args: argparse.Namespace, options: ExportOptions) -> Any:
    """``grid`` with the ground the heights are judged over, as ``plan --export`` takes it
    (``--ground-model``, ``--flat-ground``: none), read as a reader reads: a point a
    rounding off a centre line counts the cells the writer counted on it."""
    if args.flat_ground and grid.ground is not None and not_terrain(grid) is None:
        raise flat_ground_refused("this map")
    ground, _ = export_ground(grid, options)
    if ground is not None:
        ground = dataclasses.replace(ground, min_weight=READER_MIN_WEIGHT)
    return dataclasses.replace(grid, ground=ground)


def run(args: argparse.Namespace) -> int:
    """Run ``forestnav verify``; returns the exit code."""

    apply_max_memory(args)
    options = _options(args)
    if args.plot is not None:
        check_output(args.plot, (".png",), "--plot")
    if is_voxel_map_file(args.map):
        raise InvalidParameterError(
            "forestnav verify flies missions over 2D maps; give the grid map the mission was "
            "planned on (a voxel map's missions are verified by plan --export)"
        )
    scanned = load_grid(args.map)
    grid = _judged_over(scanned, args, options)
    georef = georeference_for(grid, args.geo_origin)
    if georef is None:
        raise InvalidParameterError(
            "the map has no CRS, so the mission's latitudes and longitudes cannot be placed on "
            "it; give --geo-origin LAT,LON of the map's lower-left corner"
        )
    clearance = mission_clearance(args.clearance, args.uav_radius)
    band = flight_band(grid)
    if args.height_band is not None:
        band = parse_band(str(args.height_band).split(":"), "--height-band", InvalidParameterError)
    margin = options.vertical_margin_m
    plan, notes = read_mission(args.mission, georef, grid)
    why = not_terrain(scanned)
    if plan.relative and why is not None and not (args.flat_ground or args.ground_model):
        raise terrain_needed(why, "the mission's altitudes above home cannot be judged over it")
    returns = None
    if args.cloud:
        if band is None:
            raise InvalidParameterError(
                "--cloud needs the flight band the returns are taken in; the map records none, "
                "so give --height-band LO:HI"
            )
        returns = _band_returns(args.cloud, scanned, band)  # in the cloud's own frame
        notes.append(
            f"{returns.shape[0]:,} returns of the cloud in the band {band[0]:g}..{band[1]:g} m"
        )
    if args.flat_ground:  # said instead of "the map has no ground model"
        notes[:] = [n for n in notes if n != NO_GROUND_NOTE]
        notes.append("the site is flat on the user's word: heights are above take-off")
    elif args.ground_model:
        notes.append(f"heights above ground are taken over the terrain model {args.ground_model}")
    judged = band if grid.ground is not None or plan.reference == "height" else None
    report = verify_flight(
        grid,
        plan,
        clearance_m=clearance,
        band_m=judged,
        margin_m=margin,
        max_ground_gap_m=args.max_ground_gap,
        autopilot=args.autopilot,
        default_acceptance_m=args.default_acceptance_radius,
        wpnav_accel_mps2=args.wpnav_accel,
        returns_xy=returns,
        notes=notes,
    )
    if args.plot:
        # matplotlib: loaded only when a figure is drawn
        from forestnav.plotting import render_verify_png

        with OutputSet([args.plot]) as out:
            out.write_bytes(args.plot, render_verify_png(grid, plan, report))
            out.commit()
    if args.json:
        print(json.dumps(jsonable({"mission": str(args.mission), **report.as_dict()})))
    else:
        _print(report, args)
    for line in report.failures:
        print(f"forestnav verify: {line}", file=sys.stderr)
    return EXIT_OK if report.ok else EXIT_NO_PATH


def _fmt(v: float | None, unit: str = " m") -> str:
    return "-" if v is None else f"{v:.2f}{unit}"


def _print(report: Any, args: argparse.Namespace) -> None:
    s = report.summary()
    print(f"mission   {args.mission}: {len(report.legs)} legs, {len(report.corners)} corners")
    print(
        f"clearance {_fmt(s['min_clearance_cells_m'])} to the map's obstacle cells"
        + (
            f", {_fmt(s['min_clearance_returns_m'])} to the cloud's returns"
            if s["min_clearance_returns_m"] is not None
            else ""
        )
        + f" (asked {report.clearance_m:g} m)"
    )
    if s["min_height_above_ground_m"] is not None:
        window = s["window_m"]
        w = "" if window is None else f" (band less margin {window[0]:g}..{window[1]:g} m)"
        print(
            f"height    {_fmt(s['min_height_above_ground_m'], '')}.."
            f"{_fmt(s['max_height_above_ground_m'])} above ground{w}"
        )
    print(
        f"unknown   {s['unknown_cells_touched']} legs or corners touch unknown cells; nearest "
        f"{_fmt(s['nearest_unknown_m'])}"
    )
    for row in s["closest_legs"]:
        print(f"closest   leg {row['leg']}: {row['clearance_cells_m']:.3f} m")
    for note in s["notes"]:
        print(f"note      {note}")
    print("verdict   " + ("keeps the clearance and the band" if report.ok else "REFUSED"))
