"""The ``forestnav`` command line: a thin layer over the library.

Exit codes: 0 success, 1 no path found (the planner ran and failed), 2 bad
input or usage. Errors are one line on stderr (``forestnav <cmd>: error: ...``),
never a traceback.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from forestnav import __version__
from forestnav.errors import ForestnavError, InvalidParameterError
from forestnav.maps.grid import GridMap
from forestnav.maps.io import load_map, read_scen
from forestnav.metrics import path_metrics
from forestnav.planning.problem import PlanningProblem, PlanResult, Status
from forestnav.planning.registry import REGISTRY, get_planner, run_planner
from forestnav.serialize import jsonable, result_json

EXIT_OK, EXIT_NO_PATH, EXIT_BAD_INPUT = 0, 1, 2

# statuses that mean the input was wrong (exit 2) rather than the search failing (exit 1)
_BAD_INPUT = {Status.START_BLOCKED, Status.GOAL_BLOCKED, Status.OUT_OF_BOUNDS}


class UsageError(ForestnavError):
    """A malformed command-line value."""


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors and exit code 2."""

    def error(self, message: str) -> Any:
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message}\n")


def parse_xy(text: str, what: str) -> tuple[float, float]:
    """Parse ``X,Y`` (two numbers) with a one-line error."""
    parts = text.replace(" ", "").split(",")
    try:
        if len(parts) != 2:
            raise ValueError
        x, y = float(parts[0]), float(parts[1])
    except ValueError:
        raise UsageError(f"{what} must be X,Y (two numbers), got {text!r}") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise UsageError(f"{what} must be finite numbers, got {text!r}")
    return x, y


def parse_sets(items: Sequence[str] | None) -> dict[str, str]:
    """``KEY=VALUE`` strings to a dict (values parsed later by the planner's config)."""
    out: dict[str, str] = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise UsageError(f"--set expects KEY=VALUE, got {item!r}")
        out[key.strip()] = value.strip()
    return out


def _cell(grid: GridMap, xy: tuple[float, float], what: str, world: bool) -> tuple[int, int]:
    if world:
        c = grid.world_to_index(np.array([xy]))[0]
        return int(c[0]), int(c[1])
    if not (float(xy[0]).is_integer() and float(xy[1]).is_integer()):
        raise UsageError(f"{what} must be integer cell coordinates X,Y, got {xy[0]:g},{xy[1]:g}")
    return int(xy[0]), int(xy[1])


# ------------------------------------------------------------------ plan
def _add_plan(sub: Any) -> None:
    from forestnav.cli_export import add_export_arguments

    p = sub.add_parser(
        "plan",
        help="plan a path on a map",
        description="Plan a path on a grid map (YAML+PGM, .map, image, .npy).",
    )
    p.add_argument("map", help="map file")
    p.add_argument("--start", required=True, help="start X,Y (cells: column,row from the top)")
    p.add_argument("--goal", required=True, help="goal X,Y")
    p.add_argument(
        "--world",
        action="store_true",
        help="read --start/--goal as world metres in the map's frame",
    )
    p.add_argument(
        "--planner",
        default="astar",
        help="planner name (see `forestnav planners`; default astar; the paper's "
        "full algorithm is `improved`)",
    )
    p.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="planner parameter, repeatable (e.g. --set corner_cutting=true)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("--plot", metavar="FILE.png", help="draw the map, path, start and goal")
    add_export_arguments(p)


def cmd_plan(args: argparse.Namespace) -> int:
    from forestnav.cli_export import run_exports, validate_export_args

    spec = get_planner(args.planner)
    params = parse_sets(args.set)
    grid = load_map(args.map)
    start = _cell(grid, parse_xy(args.start, "--start"), "--start", args.world)
    goal = _cell(grid, parse_xy(args.goal, "--goal"), "--goal", args.world)
    problem = PlanningProblem(grid, start, goal)
    validate_export_args(args, grid)
    result = run_planner(problem, spec.name, **params)
    if result.status in _BAD_INPUT:
        raise InvalidParameterError(result.message)
    metrics = (
        path_metrics(grid, result.path, result)
        if result.ok
        else {
            "nodes_expanded": result.stats.expanded,
            "nodes_generated": result.stats.generated,
            "time_s": result.stats.time_s,
        }
    )
    doc = result_json(grid, result, metrics)
    if result.ok:
        if args.plot:
            from forestnav.plotting import plot_plan

            plot_plan(grid, result, args.plot)
        if args.export:
            clearance = float(result.params.get("clearance_m", 0.0))
            doc["export"] = jsonable(run_exports(args, grid, result.path, metrics, clearance))
    if args.json:
        print(json.dumps(doc))
    else:
        _print_plan(grid, result, metrics, doc)
    if not result.ok:
        print(f"forestnav plan: {result.status.value}: {result.message}", file=sys.stderr)
        return EXIT_NO_PATH
    return EXIT_OK


def _print_plan(grid: GridMap, result: PlanResult, m: dict[str, Any], doc: dict[str, Any]) -> None:
    print(f"planner   {result.planner}   status {result.status.value}")
    print(f"map       {grid.width}x{grid.height} cells of {grid.resolution:g} m")
    if not result.ok:
        return
    print(f"length    {m['length']:.3f} cells = {m['length_m']:.3f} m   ({m['waypoints']} points)")
    print(
        f"turns     {m['turning_points']} turning points, "
        f"total turning angle {m['total_turning_angle_deg']:.2f} deg"
    )
    print(f"clearance {m['min_clearance_m']:.3f} m (minimum)")
    print(
        f"search    {m['nodes_expanded']} nodes expanded, {m['nodes_generated']} generated, "
        f"{m['time_s'] * 1e3:.2f} ms"
    )
    if "export" in doc:
        for f in doc["export"].get("files", []):
            print(f"wrote     {f}")


# ------------------------------------------------------------------ scen
def _add_scen(sub: Any) -> None:
    p = sub.add_parser(
        "scen",
        help="run a Moving AI scenario file",
        description="Solve every line of a Moving AI .scen file and compare "
        "the cost with its optimal_length.",
    )
    p.add_argument("scen", help=".scen file")
    p.add_argument("--map", help="map file (default: the scen's map field, resolved near it)")
    p.add_argument("--planner", default="astar", help="planner (default astar)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="planner parameter")
    p.add_argument("--limit", type=int, default=0, help="first N scenarios only (0 = all)")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def resolve_scen_map(scen_path: Path, map_field: str) -> Path:
    """Find the map a scen names: beside it, or in the ``maps/<set>/`` tree of a benchmark."""
    name = Path(map_field)
    here = scen_path.resolve().parent
    candidates = [here / name, here / name.name]
    for parent in [here, *here.parents][:4]:
        candidates += [
            parent / name,
            parent / "maps" / here.name / name.name,
            parent / "maps" / name.name,
        ]
    for c in candidates:
        if c.is_file():
            return c
    raise InvalidParameterError(
        f"{scen_path}: cannot find its map {map_field!r} near the scen file; pass --map MAP_FILE"
    )


def cmd_scen(args: argparse.Namespace) -> int:
    scen_path = Path(args.scen)
    spec = get_planner(args.planner)
    params = parse_sets(args.set)
    scens = read_scen(scen_path)
    if args.limit < 0:
        raise UsageError(f"--limit must be >= 0, got {args.limit}")
    if args.limit:
        scens = scens[: args.limit]
    if not scens:
        raise InvalidParameterError(f"{scen_path}: no scenarios in the file")
    grid = load_map(args.map) if args.map else load_map(resolve_scen_map(scen_path, scens[0].map))
    solved = mismatches = expanded = 0
    max_err = 0.0
    t0 = time.perf_counter()
    for sc in scens:
        if (sc.width, sc.height) != (grid.width, grid.height):
            raise InvalidParameterError(
                f"{scen_path}: scenario map is {sc.width}x{sc.height} but the map is "
                f"{grid.width}x{grid.height}; pass the right --map"
            )
        r = run_planner(PlanningProblem(grid, sc.start, sc.goal), spec.name, **params)
        expanded += r.stats.expanded
        if r.ok:
            solved += 1
            err = abs(r.stats.cost - sc.optimal_length)
        else:
            err = math.inf
        max_err = max(max_err, err)
        if err > 0.01:
            mismatches += 1
    doc = {
        "scen": str(scen_path),
        "planner": spec.name,
        "scenarios": len(scens),
        "solved": solved,
        "mismatches": mismatches,
        "max_abs_error": max_err,
        "expanded": expanded,
        "time_s": time.perf_counter() - t0,
    }
    if args.json:
        print(json.dumps(jsonable(doc)))
    else:
        for k, v in doc.items():
            print(f"{k:14s}{v:.6g}" if isinstance(v, float) else f"{k:14s}{v}")
    return EXIT_OK if solved == len(scens) else EXIT_NO_PATH


# ------------------------------------------------------------------ planners
def cmd_planners(args: argparse.Namespace) -> int:
    if args.json:
        doc = {
            name: {
                "summary": s.summary,
                "stochastic": s.stochastic,
                "parameters": {n: {"type": t, "default": d} for n, t, d in s.parameters()},
            }
            for name, s in REGISTRY.items()
        }
        print(json.dumps(jsonable(doc), indent=1))
        return EXIT_OK
    for name, s in REGISTRY.items():
        print(f"{name}: {s.summary}")
        for n, t, d in s.parameters():
            print(f"    {n} ({t}) = {d!r}")
    return EXIT_OK


# ------------------------------------------------------------------ main
def build_parser() -> argparse.ArgumentParser:
    from forestnav.cli_ingest import add_ingest_parser

    ap = _Parser(prog="forestnav", description=__doc__.splitlines()[0])
    ap.add_argument("--version", action="version", version=f"forestnav {__version__}")
    sub = ap.add_subparsers(dest="command", required=True, parser_class=_Parser)
    _add_plan(sub)
    _add_scen(sub)
    pl = sub.add_parser("planners", help="list the planners and their parameters")
    pl.add_argument("--json", action="store_true")
    add_ingest_parser(sub)
    from forestnav.reproduce.cli import add_reproduce_parser

    add_reproduce_parser(sub)
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    handlers = {"plan": cmd_plan, "scen": cmd_scen, "planners": cmd_planners}
    try:
        if args.command == "ingest":
            from forestnav.cli_ingest import run_ingest

            return int(run_ingest(args))
        if args.command == "reproduce":
            from forestnav.reproduce.cli import run_reproduce

            return int(run_reproduce(args))
        return handlers[args.command](args)
    except ForestnavError as exc:
        print(f"forestnav {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except OSError as exc:
        print(
            f"forestnav {args.command}: error: {exc.strerror or exc}: {exc.filename or ''}".rstrip(
                ": "
            ),
            file=sys.stderr,
        )
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print(f"forestnav {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
