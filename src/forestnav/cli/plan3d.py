"""``forestnav plan`` on a voxel map: ``--start X,Y,Z --goal X,Y,Z``, 3D metrics and figure.

:mod:`forestnav.cli.plan` hands a voxel map file (a voxel YAML or an OctoMap
``.bt``, :func:`~forestnav.maps.io.is_voxel_map_file`) to :func:`run3d`. The
options are those of the 2D command; ``--start``/``--goal`` take three numbers
(voxels ``x`` column, ``y`` row from the top, ``z`` layer from the bottom; with
``--world`` metres ``X, Y`` in the map's frame and ``Z`` above ground, moved to
the nearest voxel), ``--set`` takes the 3D validity parameters too
(``max_climb_deg``, ``min_height_m``, ``max_height_m``), ``--plot`` draws the
perspective view and side profile. Every output is checked before planning and
written only when all are ready.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

import numpy as np

from forestnav.cli.common import EXIT_NO_PATH, EXIT_OK, UsageError, parse_sets, parse_xy
from forestnav.cli.export import export_options, print_mission
from forestnav.collision.voxel import VoxelChecker
from forestnav.errors import InvalidParameterError
from forestnav.export.formats import check_export_paths, write_exports
from forestnav.export.geo import georeference_for
from forestnav.export.mission import check_vehicle_margin
from forestnav.export.mission3d import build_mission3d, export_checker3d, plane_of
from forestnav.export.vehicle import DEFAULT_SAFETY_MARGIN_M, mission_clearance
from forestnav.fileio import OutputSet, jsonable
from forestnav.maps.io import load_map
from forestnav.maps.voxel import VoxelMap
from forestnav.metrics import path_metrics
from forestnav.planning.problem import PlanningProblem
from forestnav.planning.result import PlanResult
from forestnav.registry import get_planner, run_planner
from forestnav.serialize import result_json

__all__ = ["query_voxel", "run3d"]


def query_voxel(
    vmap: VoxelMap, xyz: tuple[float, ...], what: str, world: bool
) -> tuple[int, int, int]:
    """A ``--start``/``--goal`` value as a voxel (world metres go to the nearest voxel)."""
    if world:
        c = vmap.world_to_voxel(np.array([xyz]))[0]
        if not np.isfinite(c).all() or np.abs(c).max() > 2**62:
            raise UsageError(f"{what} {xyz[0]:g},{xyz[1]:g},{xyz[2]:g} is far off the map")
        c = np.floor(c + 0.5)
        return int(c[0]), int(c[1]), int(c[2])
    if not all(float(v).is_integer() for v in xyz):
        raise UsageError(
            f"{what} must be integer voxel coordinates X,Y,Z, got "
            f"{xyz[0]:g},{xyz[1]:g},{xyz[2]:g} (or pass --world for metres)"
        )
    return int(xyz[0]), int(xyz[1]), int(xyz[2])


def run3d(args: argparse.Namespace) -> int:
    """Run ``forestnav plan`` on a voxel map for parsed ``args``; returns the exit code."""
    spec = get_planner(args.planner)
    spec.on("voxel")
    params = parse_sets(args.set)
    files = list(getattr(args, "export", None) or [])
    options = export_options(args) if files else None
    margin = None
    if files and options is not None and "clearance_m" not in params:
        # a mission never flies without a margin: the vehicle's radius plus the safety margin

        params["clearance_m"] = repr(mission_clearance(None, options.uav_radius_m))
        margin = (
            f"margin    the mission keeps {params['clearance_m']} m from the obstacles: the "
            f"vehicle's radius {options.uav_radius_m:g} m (--uav-radius) plus "
            f"{DEFAULT_SAFETY_MARGIN_M:g} m (--set clearance_m=M to choose)"
        )
    _, validity, _ = spec.configs(params, "voxel")
    start_in = parse_xy(args.start, "--start", dims=3)
    goal_in = parse_xy(args.goal, "--goal", dims=3)
    if getattr(args, "altitude", None) is not None:
        raise InvalidParameterError(
            "--altitude does not apply to a voxel map: a 3D path carries its heights above "
            "ground and every waypoint flies its own; drop --altitude",
            field="export",
        )
    if getattr(args, "height_band", None) is not None:
        raise InvalidParameterError(
            "--height-band does not apply to a voxel map: its layers are the band; drop it",
            field="export",
        )
    vmap = load_map(args.map)
    if not isinstance(vmap, VoxelMap):  # pragma: no cover - plan.py dispatches voxel files only
        raise InvalidParameterError(f"{args.map} is not a voxel map")
    checker = VoxelChecker.for_map(vmap, **validity.as_dict())
    if files and options is not None:
        # the mission's checker: the vehicle's margin, and the layers the vertical margin leaves

        check_vehicle_margin(checker.margin_to_raw_m, options)
        checker = export_checker3d(checker, options)
        params = {k: v for k, v in params.items() if k not in ("min_height_m", "max_height_m")}
        params["min_height_m"] = repr(checker.min_height_m)
        params["max_height_m"] = repr(checker.max_height_m)
    start = query_voxel(vmap, start_in, "--start", args.world)
    goal = query_voxel(vmap, goal_in, "--goal", args.world)
    problem = PlanningProblem(checker, start, goal)
    georef = None
    if files and options is not None:
        plane = plane_of(vmap)
        georef = georeference_for(plane, options.geo_origin)
        check_export_paths(files, georef is not None)
    with OutputSet([*files, *([args.plot] if args.plot else [])]) as out:
        result = run_planner(problem, spec.name, **params)
        if result.status.bad_input:
            raise InvalidParameterError(result.message)
        metrics = (
            path_metrics(_checker_of(result, checker), result.path, result)
            if result.ok
            else {
                "nodes_expanded": result.stats.expanded,
                "nodes_generated": result.stats.generated,
                "time_s": result.stats.time_s,
            }
        )
        doc = result_json(vmap, result, metrics)
        if result.ok:
            if files and options is not None:
                mission = build_mission3d(
                    _checker_of(result, checker),
                    result.path,
                    options,
                    georeference=georef,
                    metrics=metrics,
                )
                written = write_exports(files, mission.data, out)
                doc["export"] = jsonable({**mission.summary, "files": written})
            if args.plot:
                # matplotlib: loaded only when a figure is drawn
                from forestnav.plotting3d import render_plan3d_png

                out.write_bytes(args.plot, render_plan3d_png(vmap, result))
            out.commit()
    if args.json:
        print(json.dumps(doc))
    else:
        if margin is not None:
            print(margin)
        _print_plan(vmap, result, metrics, doc)
    if not result.ok:
        print(f"forestnav plan: {result.status.value}: {result.message}", file=sys.stderr)
        return EXIT_NO_PATH
    return EXIT_OK


def _checker_of(result: PlanResult, given: VoxelChecker) -> VoxelChecker:
    """The checker the result was planned on (an entry's defaults may differ from ``given``)."""
    p = result.params
    return VoxelChecker.for_map(
        given.grid,
        float(p.get("clearance_m", given.clearance_m)),
        min_height_m=p.get("min_height_m", given.min_height_m),
        max_height_m=p.get("max_height_m", given.max_height_m),
        max_climb_deg=float(p.get("max_climb_deg", given.max_climb_deg)),
    )


def _print_plan(vmap: VoxelMap, result: PlanResult, m: dict[str, Any], doc: dict[str, Any]) -> None:
    print(f"planner   {result.planner}   status {result.status.value}")
    print(f"map       {vmap.nx}x{vmap.ny}x{vmap.nz} voxels of {vmap.resolution:g} m")
    if not result.ok:
        return
    print(f"length    {m['length']:.3f} voxels = {m['length_m']:.3f} m   ({m['waypoints']} points)")
    print(
        f"turns     {m['turning_points']} turning points, "
        f"total turning angle {m['total_turning_angle_deg']:.2f} deg"
    )
    print(
        f"climb     steepest {m['max_climb_deg']:.1f} deg, up {m['total_ascent_m']:.2f} m, "
        f"down {m['total_descent_m']:.2f} m, heights {m['min_height_m']:.2f}.."
        f"{m['max_height_m']:.2f} m above ground"
    )
    print(f"clearance {m['min_clearance_m']:.3f} m (minimum, to the raw obstacles)")
    print(
        f"search    {m['nodes_expanded']} nodes expanded, {m['nodes_generated']} generated, "
        f"{m['time_s'] * 1e3:.2f} ms"
    )
    if result.flags.get("smoothing_fallback"):
        print("smoothing no valid B-spline was found; the path is the pruned polyline")
    if "export" in doc:
        _print_export(doc["export"])


def _print_export(export: dict[str, Any]) -> None:
    alt = export["altitude"]
    flight = export["flight"]
    print(f"altitude  {alt['mode']}")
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
