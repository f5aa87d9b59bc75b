"""``forestnav plan``: one query on one map, with metrics, a figure and mission files.

On a grid (ROS YAML, Moving AI, image, ``.npy``) ``--start``/``--goal`` are
cells ``X,Y``. On a voxel map (a voxel YAML or an OctoMap ``.bt``,
:func:`~forestnav.maps.io.is_voxel_map_file`; :func:`run3d`) they take three
numbers (voxels ``x`` column, ``y`` row from the top, ``z`` layer from the
bottom; with ``--world`` metres ``X, Y`` in the map's frame and ``Z`` above
ground, moved to the nearest voxel), ``--set`` takes the 3D validity
parameters too (``max_climb_deg``, ``min_height_m``, ``max_height_m``) and
``--plot`` draws the perspective view and side profile. The other options are
the same. Every output is checked before planning and written only when all
are ready.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from typing import Any

import numpy as np

from forestnav.cli.common import (
    EXIT_NO_PATH,
    EXIT_OK,
    UsageError,
    add_max_memory,
    apply_max_memory,
    error_text,
    parse_sets,
    parse_xy,
)
from forestnav.cli.export import FLAGS as EXPORT_FLAGS
from forestnav.cli.export import add_export_arguments, check_exports, export_options, print_mission
from forestnav.collision.checker import GridChecker
from forestnav.collision.voxel import VoxelChecker
from forestnav.errors import ForestnavError, InvalidParameterError
from forestnav.export.altitude import altitude_mode, plane_of
from forestnav.export.formats import check_export_paths, write_exports
from forestnav.export.geo import georeference_for
from forestnav.export.mission import (
    build_mission,
    check_vehicle_margin,
    export_checker3d,
    ground_usable_map,
)
from forestnav.export.vehicle import DEFAULT_SAFETY_MARGIN_M, mission_clearance
from forestnav.fileio import OutputSet, jsonable
from forestnav.maps.grid import GridMap
from forestnav.maps.io import is_voxel_map_file, load_grid, load_map
from forestnav.maps.voxel import VoxelMap
from forestnav.metrics import path_metrics
from forestnav.planning.problem import PlanningProblem
from forestnav.planning.result import PlanResult
from forestnav.registry import RECOMMENDED, get_planner, run_planner
from forestnav.serialize import result_json

__all__ = ["FLAGS", "add_parser", "run"]

#: config fields -> their command-line spelling, for error messages
FLAGS: dict[str, str] = {}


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


def _frame(args: argparse.Namespace) -> str:
    """How --start/--goal are read: ``cells``, ``world`` (metres) or ``latlon``."""
    return "latlon" if getattr(args, "latlon", False) else ("world" if args.world else "cells")


def _from_latlon(plane: GridMap, lat: float, lon: float, what: str, geo_origin: Any) -> np.ndarray:
    """``lat, lon`` as world metres of the map's x/y frame (its CRS, else --geo-origin)."""
    geo = georeference_for(plane, geo_origin)
    if geo is None:
        raise UsageError(
            f"{what} {lat:g},{lon:g} is a latitude and longitude, but the map has no CRS: "
            "give --geo-origin LAT,LON of its lower-left corner, or cells without --latlon"
        )
    if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
        raise UsageError(f"{what} must be LAT,LON in degrees (lat -90..90, lon -180..180)")
    return geo.to_world([[lon, lat]])[0]


def _off_map(plane: GridMap, what: str, given: str, frame: str, geo_origin: Any) -> UsageError:
    """The off-map error in the units the point was given in."""
    w, h = plane.width, plane.height
    corners = plane.cell_to_world(np.array([[-0.5, h - 0.5], [w - 0.5, -0.5]]))
    (x0, y0), (x1, y1) = corners
    if frame == "latlon":
        geo = georeference_for(plane, geo_origin)
        assert geo is not None
        ll = geo.to_lonlat(
            plane.cell_to_world(np.array([[-0.5, -0.5], [w - 0.5, -0.5], [-0.5, h - 0.5],
                                          [w - 0.5, h - 0.5]]))
        )  # fmt: skip
        return UsageError(
            f"{what} {given} lies off the map, which spans lat {ll[:, 1].min():.6f}.."
            f"{ll[:, 1].max():.6f}, lon {ll[:, 0].min():.6f}..{ll[:, 0].max():.6f}"
        )
    return UsageError(
        f"{what} {given} m lies off the map, which spans X {x0:.2f}..{x1:.2f}, "
        f"Y {y0:.2f}..{y1:.2f} m"
    )


def query_cell(
    grid: GridMap, xy: tuple[float, ...], what: str, frame: str, geo_origin: Any = None
) -> tuple[int, int]:
    """A ``--start``/``--goal`` value as a cell (metres and lat/lon go to the nearest cell)."""
    if frame in ("world", "latlon"):
        given = f"{xy[0]:g},{xy[1]:g}"
        world = (
            _from_latlon(grid, xy[0], xy[1], what, geo_origin)
            if frame == "latlon"
            else np.array(xy[:2], dtype=np.float64)
        )
        c = grid.world_to_cell(np.array([world]))[0]
        if not np.isfinite(c).all() or np.abs(c).max() > 2**62:
            raise UsageError(f"{what} {given} is far off the map")
        c = np.floor(c + 0.5)
        x, y = int(c[0]), int(c[1])
        if not (0 <= x < grid.width and 0 <= y < grid.height):
            raise _off_map(grid, what, given, frame, geo_origin)
        return x, y
    if not (float(xy[0]).is_integer() and float(xy[1]).is_integer()):
        raise UsageError(f"{what} must be integer cell coordinates X,Y, got {xy[0]:g},{xy[1]:g}")
    return int(xy[0]), int(xy[1])


def _check_ground_under(
    grid: GridMap,
    usable: np.ndarray,
    options: Any,
    what: str,
    cell: tuple[int, int],
    mode: Any = None,
) -> None:
    """A one-line error when a free start or goal lies over ground the export cannot use."""
    x, y = cell
    if not (0 <= x < grid.width and 0 <= y < grid.height) or grid.occupancy[y, x]:
        return  # off the map or blocked: the planner's own status says so
    if usable[y, x]:
        return

    mode = altitude_mode(grid, options) if mode is None else mode
    t = np.linspace(-0.5, 0.5, 9)  # the cell's square, edges included
    square = grid.cell_to_world(np.array([[x + u, y + v] for u in t for v in t]))
    raise InvalidParameterError(
        f"{what} {x},{y} lies over ground the export cannot use: "
        f"{mode.unusable_reason(square)}; choose another "
        f"{what[2:]} (plan --export blocks such cells), or give a terrain model with "
        "ground_model",
        field="ground_model",
        also=("max_ground_gap_m",),
    )


def run(args: argparse.Namespace) -> int:
    """Run ``forestnav plan`` for parsed ``args``; returns the exit code."""

    apply_max_memory(args)
    if is_voxel_map_file(args.map):  # a 3D voxel map: X,Y,Z queries
        return run3d(args)
    spec = get_planner(args.planner)
    params = parse_sets(args.set)
    # every output is checked before planning and written only when all are ready
    options = export_options(args)
    files = list(args.export or [])
    note = margin = None
    if files and "clearance_m" not in params:
        # a mission never flies without a margin: the vehicle's radius plus the safety margin
        params["clearance_m"] = repr(mission_clearance(None, options.uav_radius_m))
        margin = (
            f"margin    the mission keeps {params['clearance_m']} m from the obstacles: the "
            f"vehicle's radius {options.uav_radius_m:g} m (--uav-radius) plus "
            f"{DEFAULT_SAFETY_MARGIN_M:g} m (--set clearance_m=M to choose)"
        )
    _, validity, _ = spec.configs(params)
    grid = load_grid(args.map)
    start = query_cell(grid, parse_xy(args.start, "--start"), "--start", _frame(args),
                       args.geo_origin)  # fmt: skip
    goal = query_cell(grid, parse_xy(args.goal, "--goal"), "--goal", _frame(args), args.geo_origin)
    # a plot over a ground model shows the mission's profile too, when one can be made
    profile_only = not files and bool(args.plot) and grid.ground is not None
    if profile_only:  # a figure, not a flight file: the legs drawn as the plan keeps them
        options = dataclasses.replace(options, uav_radius_m=0.0)
    with OutputSet([*files, *([args.plot] if args.plot else [])]) as out:
        georef, mode = check_exports(grid, files, options)  # the mode, built once
        plan_grid, usable = grid, None
        if files:  # plan only where the export can fly: unusable ground is blocked
            plan_grid, usable = ground_usable_map(grid, options, mode)
            if usable is not None:
                for what, cell in (("--start", start), ("--goal", goal)):
                    _check_ground_under(grid, usable, options, what, cell, mode)
        checker = GridChecker.for_map(
            plan_grid, validity.clearance_m, corner_cutting=validity.corner_cutting
        )
        if files:
            check_vehicle_margin(checker.margin_to_raw_m, options)
        problem = PlanningProblem(checker, start, goal)
        result, metrics, doc = _plan_measured(problem, spec, params, grid, checker)
        blocked = _ground_blocked(grid, usable)
        if blocked is not None:
            doc["ground_blocked"] = blocked
        mission = None
        if result.ok:
            if files or profile_only:
                try:
                    mission = build_mission(
                        checker, result.path, options, georeference=georef, metrics=metrics,
                        mode=mode,
                    )  # fmt: skip
                except ForestnavError as exc:
                    if files:
                        raise
                    # only the figure wanted it: draw the plan, say why there is no profile
                    why = error_text(exc, {**FLAGS, **EXPORT_FLAGS})
                    note = f"the figure has no profile panel: {why}"
            if mission is not None:
                written = write_exports(files, mission.data, out)
                doc["export"] = jsonable({**mission.summary, "files": written})
            if args.plot:
                from forestnav.plotting import render_plan_png  # matplotlib: only for a figure

                out.write_bytes(args.plot, render_plan_png(grid, result, mission=mission))
            out.commit()
    return _report(args, grid, result, metrics, doc, margin, note)


def _report(
    args: argparse.Namespace,
    vmap: GridMap | VoxelMap,
    result: PlanResult,
    metrics: dict[str, Any],
    doc: dict[str, Any],
    margin: str | None,
    note: str | None,
) -> int:
    """Print the plan (its JSON document or its summary), the note and a failure's line;
    the exit code."""
    if args.json:
        print(json.dumps(doc))
    else:
        if margin is not None:
            print(margin)
        _print_plan(vmap, result, metrics, doc)
    if note is not None:
        print(f"forestnav plan: note: {note}", file=sys.stderr)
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


def _ground_blocked(grid: GridMap, usable: np.ndarray | None) -> dict[str, Any] | None:
    """How many free cells of ``grid`` were blocked for lack of usable ground."""
    if usable is None:
        return None
    free = ~grid.occupancy
    cells = int((free & ~usable).sum())
    return {"cells": cells, "fraction": cells / max(int(free.sum()), 1)}


def _plan_measured(
    problem: PlanningProblem, spec: Any, params: dict[str, Any], grid: Any, checker: Any
) -> tuple[PlanResult, dict[str, Any], dict[str, Any]]:
    """Plan ``problem`` (the compiled code loaded first and timed apart) and measure it:
    ``(result, metrics, JSON document)``, for a grid or a voxel map alike."""
    load_s = load_compiled(problem.dim, spec, params)
    result = run_planner(problem, spec, **params)  # resolved once, by the caller
    if result.status.bad_input:
        raise InvalidParameterError(result.message)
    if result.ok:
        measured_on = _checker_of(result, checker) if problem.dim == 3 else checker
        metrics = path_metrics(measured_on, result.path, result)
    else:
        metrics = {
            "nodes_expanded": result.stats.expanded,
            "nodes_generated": result.stats.generated,
            "time_s": result.stats.time_s,
        }
    doc = result_json(grid, result, metrics)
    doc["compiled_code_load_s"] = load_s
    return result, metrics, doc


def _loaded(doc: dict[str, Any]) -> str:
    t = doc.get("compiled_code_load_s")
    return "" if t is None else f" (compiled code loaded first: {t * 1e3:.0f} ms)"


def load_compiled(dim: int, planner: Any, params: dict[str, Any]) -> float:
    """Seconds to load (or compile) the planner's compiled code, apart from the search.

    numba loads a kernel's cached machine code at its first call in a process,
    which costs far more than a search on a small map; so the CLI first runs the
    same planner with the same parameters on a tiny map of the same kind
    (same argument types, so the real search then loads nothing) and reports
    that time beside the search's own. A tiny run that fails says nothing: the
    real one reports its error.
    """
    occ = np.zeros((8, 8) if dim == 2 else (3, 8, 8), bool)
    occ[..., 1:7, 4] = True  # a wall to go round: the path has corners to prune and smooth
    tiny = GridMap(occ) if dim == 2 else VoxelMap(occ)
    start, goal = ((0, 4), (7, 4)) if dim == 2 else ((0, 4, 1), (7, 4, 1))
    # margins and height limits would block the tiny map; they change no compiled code
    keep = {
        k: v for k, v in params.items() if k not in ("clearance_m", "min_height_m", "max_height_m")
    }
    t0 = time.perf_counter()
    try:
        run_planner(PlanningProblem(tiny, start, goal), planner, **keep)
    except ForestnavError:
        pass
    return time.perf_counter() - t0


def query_voxel(
    vmap: VoxelMap, xyz: tuple[float, ...], what: str, frame: str, geo_origin: Any = None
) -> tuple[int, int, int]:
    """A ``--start``/``--goal`` value as a voxel (metres and lat/lon go to the nearest voxel)."""
    if frame in ("world", "latlon"):
        given = f"{xyz[0]:g},{xyz[1]:g},{xyz[2]:g}"
        if frame == "latlon":
            x, y = _from_latlon(plane_of(vmap), xyz[0], xyz[1], what, geo_origin)
            world = np.array([x, y, xyz[2]], dtype=np.float64)
        else:
            world = np.array(xyz[:3], dtype=np.float64)
        c = vmap.world_to_voxel(np.array([world]))[0]
        if not np.isfinite(c).all() or np.abs(c).max() > 2**62:
            raise UsageError(f"{what} {given} is far off the map")
        c = np.floor(c + 0.5)
        v = (int(c[0]), int(c[1]), int(c[2]))
        if not (0 <= v[0] < vmap.nx and 0 <= v[1] < vmap.ny):
            raise _off_map(plane_of(vmap), what, given, frame, geo_origin)
        if not 0 <= v[2] < vmap.nz:
            lo, hi = vmap.band_m
            raise UsageError(
                f"{what} {given}: its height {xyz[2]:g} m lies outside the map's layers "
                f"({lo:g} to {hi:g} m above ground)"
            )
        layer_mid = vmap.origin[2] + (v[2] + 0.5) * vmap.resolution
        if abs(layer_mid - xyz[2]) > 1e-9:
            print(
                f"note      {what} height {xyz[2]:g} m is in layer {v[2]}, planned at its "
                f"centre {layer_mid:g} m above ground",
                file=sys.stderr,
            )
        return v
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
    start = query_voxel(vmap, start_in, "--start", _frame(args), args.geo_origin)
    goal = query_voxel(vmap, goal_in, "--goal", _frame(args), args.geo_origin)
    problem = PlanningProblem(checker, start, goal)
    georef = None
    if files and options is not None:
        plane = plane_of(vmap)
        georef = georeference_for(plane, options.geo_origin)
        check_export_paths(files, georef is not None)
    with OutputSet([*files, *([args.plot] if args.plot else [])]) as out:
        result, metrics, doc = _plan_measured(problem, spec, params, vmap, checker)
        if result.ok:
            if files and options is not None:
                mission = build_mission(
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
    return _report(args, vmap, result, metrics, doc, margin, None)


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
