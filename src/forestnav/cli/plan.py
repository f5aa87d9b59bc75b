"""``forestnav plan``: one query on one map, with metrics, a figure and mission files.

On a grid (ROS YAML, Moving AI, image, ``.npy``) ``--start``/``--goal`` are
cells ``X,Y``. On a voxel map (a voxel YAML or an OctoMap ``.bt``,
:func:`~forestnav.maps.io.is_voxel_map_file`) they take three numbers (voxels
``x`` column, ``y`` row from the top, ``z`` layer from the bottom; with
``--world`` metres ``X, Y`` in the map's frame and ``Z`` above ground, moved to
the nearest voxel), ``--set`` takes the 3D validity parameters too
(``max_climb_deg``, ``min_height_m``, ``max_height_m``) and ``--plot`` draws the
perspective view and side profile. The other options are the same.

This module reads the command line into a :class:`~forestnav.job.PlanJob`,
runs it (:func:`~forestnav.job.run_plan_job`: every output is checked before
planning and written only when all are ready) and prints the outcome.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from forestnav.cli.common import (
    EXIT_NO_PATH,
    EXIT_OK,
    add_max_memory,
    apply_max_memory,
    error_text,
    parse_sets,
    parse_xy,
)
from forestnav.cli.export import FLAGS as EXPORT_FLAGS
from forestnav.cli.export import add_export_arguments, export_options, print_mission
from forestnav.errors import InvalidParameterError
from forestnav.export.vehicle import DEFAULT_SAFETY_MARGIN_M
from forestnav.job import PlanJob, PlanOutcome, run_plan_job
from forestnav.maps.grid import GridMap
from forestnav.maps.io import is_voxel_map_file
from forestnav.maps.voxel import VoxelMap
from forestnav.planning.result import PlanResult
from forestnav.registry import RECOMMENDED

__all__ = ["FLAGS", "add_parser", "plan_job", "run"]

#: config fields -> their command-line spelling, for error messages
FLAGS: dict[str, str] = {"plot": "--plot"}


def add_parser(sub: Any) -> None:
    """Add ``plan`` to an argparse ``add_subparsers()`` object."""

    p = sub.add_parser(
        "plan",
        help="plan a path on a map",
        description="Plan a path on a grid map (YAML+PGM, .map, image, .npy) or on a voxel "
        "map (a voxel YAML from `forestnav ingest --3d`, or an OctoMap .bt).",
    )
    p.add_argument("map", help="map file")
    p.add_argument(
        "--start",
        required=True,
        help="start X,Y (cells: column,row from the top); X,Y,Z on a voxel map (z: layer "
        "from the bottom)",
    )
    p.add_argument("--goal", required=True, help="goal X,Y (X,Y,Z on a voxel map)")
    frame = p.add_mutually_exclusive_group()
    frame.add_argument(
        "--world",
        action="store_true",
        help="read --start/--goal as world metres in the map's frame (Z: metres above ground)",
    )
    frame.add_argument(
        "--latlon",
        action="store_true",
        help="read --start/--goal as WGS84 LAT,LON degrees (LAT,LON,Z on a voxel map, Z in "
        "metres above ground), through the map's CRS or --geo-origin",
    )
    p.add_argument(
        "--planner",
        default=RECOMMENDED,
        help=f"planner name (see `forestnav planners`; default {RECOMMENDED}, the recommended "
        "one; the paper's literal algorithm is `improved`, bare A* `astar`)",
    )
    p.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="planner parameter, repeatable (e.g. --set clearance_m=0.3, --set prune=paper)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("--plot", metavar="FILE.png", help="draw the map, path, start and goal")
    add_max_memory(p)
    add_export_arguments(p)


def plan_job(args: argparse.Namespace) -> PlanJob:
    """The job of parsed ``args``: every value read, the flags that do not apply to a
    voxel map refused."""
    dims = 3 if is_voxel_map_file(args.map) else 2
    params = parse_sets(args.set)
    start = parse_xy(args.start, "--start", dims=dims)
    goal = parse_xy(args.goal, "--goal", dims=dims)
    if dims == 3:
        if args.altitude is not None:
            raise InvalidParameterError(
                "--altitude does not apply to a voxel map: a 3D path carries its heights "
                "above ground and every waypoint flies its own; drop --altitude",
                field="export",
            )
        if args.height_band is not None:
            raise InvalidParameterError(
                "--height-band does not apply to a voxel map: its layers are the band; drop it",
                field="export",
            )
    return PlanJob(
        args.map, start, goal, args.planner, params,
        frame="latlon" if args.latlon else ("world" if args.world else "cells"),
        files=tuple(args.export or ()), options=export_options(args), plot=args.plot,
        labels=("--start", "--goal"), kind="voxel" if dims == 3 else "grid",
    )  # fmt: skip


def run(args: argparse.Namespace) -> int:
    """Run ``forestnav plan`` for parsed ``args``; returns the exit code."""
    apply_max_memory(args)
    job = plan_job(args)
    return _report(args, job, run_plan_job(job))


def _report(args: argparse.Namespace, job: PlanJob, outcome: PlanOutcome) -> int:
    """Print the plan (its JSON document or its summary), the note and a failure's line;
    the exit code."""
    result, doc = outcome.result, outcome.doc
    for note in outcome.notes:
        print(f"note      {note}", file=sys.stderr)
    if args.json:
        print(json.dumps(doc))
    else:
        if outcome.margin_m is not None:
            # a mission never flies without a margin: the vehicle's radius plus the safety margin
            print(
                f"margin    the mission keeps {outcome.margin_m} m from the obstacles: the "
                f"vehicle's radius {job.options.uav_radius_m:g} m (--uav-radius) plus "
                f"{DEFAULT_SAFETY_MARGIN_M:g} m (--set clearance_m=M to choose)"
            )
        _print_plan(outcome.map, result, outcome.metrics, doc)
        if job.plot is not None and result.ok:  # drawn for a path only
            print(f"wrote     {job.plot}")
    if outcome.figure_error is not None:
        why = error_text(outcome.figure_error, {**FLAGS, **EXPORT_FLAGS})
        print(f"forestnav plan: note: the figure has no profile panel: {why}", file=sys.stderr)
    if result.ok:
        return EXIT_OK
    extra = ""
    blocked = doc.get("ground_blocked")
    if blocked is not None and blocked["cells"]:
        extra = (
            f" ({blocked['cells']} free cells, {100 * blocked['fraction']:.1f}% of them, "
            "are blocked because the export cannot use the ground under them)"
        )
    print(f"forestnav plan: {result.status.value}: {result.message}{extra}", file=sys.stderr)
    return EXIT_NO_PATH


def _loaded(doc: dict[str, Any]) -> str:
    t = doc.get("compiled_code_load_s")
    return "" if t is None else f" (compiled code loaded first: {t * 1e3:.0f} ms)"


def _print_plan(
    vmap: GridMap | VoxelMap, result: PlanResult, m: dict[str, Any], doc: dict[str, Any]
) -> None:
    """The plan's summary lines, on a grid or a voxel map (the climbs and the export's
    heights only where they exist)."""
    print(f"planner   {result.planner}   status {result.status.value}")
    if isinstance(vmap, VoxelMap):
        unit = "voxels"
        print(f"map       {vmap.nx}x{vmap.ny}x{vmap.nz} voxels of {vmap.resolution:g} m")
    else:
        unit = "cells"
        print(f"map       {vmap.width}x{vmap.height} cells of {vmap.resolution:g} m")
    blocked = doc.get("ground_blocked")
    if blocked is not None and blocked["cells"]:
        print(
            f"ground    {blocked['cells']} free cells ({100 * blocked['fraction']:.1f}%) "
            "blocked: the export cannot use the ground under them"
        )
    if not result.ok:
        return
    print(f"length    {m['length']:.3f} {unit} = {m['length_m']:.3f} m   ({m['waypoints']} points)")
    print(
        f"turns     {m['turning_points']} turning points, "
        f"total turning angle {m['total_turning_angle_deg']:.2f} deg"
    )
    if "max_climb_deg" in m:
        print(
            f"climb     steepest {m['max_climb_deg']:.1f} deg, up {m['total_ascent_m']:.2f} m, "
            f"down {m['total_descent_m']:.2f} m, heights {m['min_height_m']:.2f}.."
            f"{m['max_height_m']:.2f} m above ground"
        )
    print(f"clearance {m['min_clearance_m']:.3f} m (minimum, to the raw obstacles)")
    print(
        f"search    {m['nodes_expanded']} nodes expanded, {m['nodes_generated']} generated, "
        f"{m['time_s'] * 1e3:.2f} ms{_loaded(doc)}"
    )
    if result.flags.get("smoothing_fallback"):
        print("smoothing no valid B-spline was found; the path is the pruned polyline")
    if "export" in doc:
        _print_export(doc["export"], voxels=isinstance(vmap, VoxelMap))


def _print_export(export: dict[str, Any], *, voxels: bool) -> None:
    alt = export["altitude"]
    flight = export["flight"]
    print(f"altitude  {alt['mode']}")
    if not voxels:
        if alt["follows_ground"]:
            print(
                f"ground    height above ground {alt['min_height_above_ground_m']:.2f}.."
                f"{alt['max_height_above_ground_m']:.2f} m along every leg, "
                f"ascent {flight['ascent_m']:.2f} m, descent {flight['descent_m']:.2f} m, "
                f"steepest climb {100 * flight['max_climb_gradient']:.1f} %, "
                f"{alt['legs_split_for_ground']} legs split for the ground "
                f"(+{alt['waypoints_added_for_ground']} waypoints)"
            )
        print_mission(export)
        return
    if alt["frame"] == "terrain":
        ground = "held above the terrain"
    elif alt["follows_ground"]:
        ground = "over the ground model"
    else:
        ground = "over flat ground (assumed)"
    print(
        f"flown     height above ground {alt['min_height_above_ground_m']:.2f}.."
        f"{alt['max_height_above_ground_m']:.2f} m {ground}, "
        f"{alt['flight_samples']} samples checked in the voxels, "
        f"{alt['legs_split_for_ground']} legs split for the ground "
        f"(+{alt['waypoints_added_for_ground']} waypoints)"
    )
    print(
        f"profile   ascent {flight['ascent_m']:.2f} m, descent {flight['descent_m']:.2f} m, "
        f"steepest climb {100 * flight['max_climb_gradient']:.1f} % (altitudes above home)"
    )
    print_mission(export)
