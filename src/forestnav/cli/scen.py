"""``forestnav scen``: every query of a Moving AI scenario file, checked against its optimum."""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path
from typing import Any

from forestnav.cli.common import (
    EXIT_NO_PATH,
    EXIT_OK,
    UsageError,
    add_max_memory,
    apply_max_memory,
    parse_sets,
)
from forestnav.collision.checker import GridChecker
from forestnav.errors import InvalidParameterError
from forestnav.fileio import jsonable
from forestnav.maps.io import load_grid, read_scen
from forestnav.planning.problem import PlanningProblem
from forestnav.registry import get_planner, run_planner

__all__ = ["add_parser", "resolve_scen_map", "run"]


def add_parser(sub: Any) -> None:
    """Add ``scen`` to an argparse ``add_subparsers()`` object."""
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
    add_max_memory(p)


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


def run(args: argparse.Namespace) -> int:
    """Run ``forestnav scen`` for parsed ``args``; returns the exit code."""
    apply_max_memory(args)
    scen_path = Path(args.scen)
    spec = get_planner(args.planner)
    params = parse_sets(args.set)
    _, validity, _ = spec.configs(params)
    if args.limit < 0:
        raise UsageError(f"--limit must be >= 0, got {args.limit}")
    scens = read_scen(scen_path)
    if args.limit:
        scens = scens[: args.limit]
    if not scens:
        raise InvalidParameterError(f"{scen_path}: no scenarios in the file")
    grid = load_grid(args.map) if args.map else load_grid(resolve_scen_map(scen_path, scens[0].map))
    checker = GridChecker.for_map(
        grid, validity.clearance_m, corner_cutting=validity.corner_cutting
    )
    solved = mismatches = expanded = 0
    max_err = 0.0
    t0 = time.perf_counter()
    for sc in scens:
        if (sc.width, sc.height) != (grid.width, grid.height):
            raise InvalidParameterError(
                f"{scen_path}: scenario map is {sc.width}x{sc.height} but the map is "
                f"{grid.width}x{grid.height}; pass the right --map"
            )
        r = run_planner(PlanningProblem(checker, sc.start, sc.goal), spec.name, **params)
        expanded += r.stats.expanded
        if r.ok:
            solved += 1
            err = abs(r.stats.cost - sc.optimal_length)
        else:
            err = math.inf
        if not err <= 0.01:  # NaN counts as a mismatch
            mismatches += 1
        max_err = max(max_err, err) if not math.isnan(err) else math.inf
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
