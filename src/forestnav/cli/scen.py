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
from forestnav.maps.formats.movingai import Scenario
from forestnav.maps.io import load_grid, read_scen
from forestnav.planning.problem import PlanningProblem
from forestnav.registry import get_planner, run_planner

__all__ = ["add_parser", "resolve_scen_map", "run", "scen_maps"]


def add_parser(sub: Any) -> None:
    """Add ``scen`` to an argparse ``add_subparsers()`` object."""
    p = sub.add_parser(
        "scen",
        help="run a Moving AI scenario file",
        description="Solve every line of a Moving AI .scen file and compare "
        "the cost with its optimal_length.",
    )
    p.add_argument("scen", help=".scen file")
    p.add_argument(
        "--map",
        action="append",
        metavar="MAP",
        help="a map the scen names, matched by file name (repeat for several; one map for a "
        "scen that names one map serves all its lines); default: each map the scen names, "
        "found beside it or in its benchmark's maps/ folder",
    )
    p.add_argument("--planner", default="astar", help="planner (default astar)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="planner parameter")
    p.add_argument("--limit", type=int, default=0, help="first N scenarios only (0 = all)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    add_max_memory(p)


def resolve_scen_map(scen_path: Path, map_field: str) -> Path:
    """Find the map a scen names: beside it, or in the ``maps/<set>/`` tree of a benchmark.

    The name is taken relative to the scen's folder (and its parents' ``maps/``
    folders, as the benchmark lays them out); an absolute name or one that climbs
    with ``..`` is looked up by its file name only.
    """
    name = Path(map_field)
    if name.is_absolute() or ".." in name.parts:
        name = Path(name.name)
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


def scen_maps(
    scen_path: Path, scens: list[Scenario], given: list[str] | None
) -> list[tuple[Path, list[Scenario]]]:
    """The scen's lines grouped by the map they name, each with the map file that serves them.

    Groups come in the order of their first line. A map given (``given``, the
    ``--map`` files) serves the lines whose map field has its file name; a scen
    that names one map takes a single given map whatever its name. Any other
    map is found near the scen (:func:`resolve_scen_map`); a map neither given
    nor found refuses the run, naming it and its lines.
    """
    groups: dict[str, list[Scenario]] = {}
    for sc in scens:
        groups.setdefault(sc.map, []).append(sc)
    files = [Path(m) for m in given or []]
    by_name = {f.name: f for f in files}
    if len(by_name) != len(files):
        raise UsageError("--map names two files of the same name; give each map once")
    if len(files) == 1 and len(groups) == 1:
        return [(files[0], next(iter(groups.values())))]
    named = {Path(m).name for m in groups}
    unused = sorted(set(by_name) - named)
    if unused:
        raise UsageError(
            f"--map {unused[0]} is none of the maps {scen_path.name} names "
            f"({', '.join(sorted(named))})"
        )
    out = []
    for field, lines in groups.items():
        f = by_name.get(Path(field).name)
        if f is None:
            try:
                f = resolve_scen_map(scen_path, field)
            except InvalidParameterError:
                raise InvalidParameterError(
                    f"{scen_path}: {len(lines)} line(s) name the map {field!r}, found neither "
                    "beside the scen nor in its benchmark's maps/ folder; pass it with --map"
                ) from None
        out.append((f, lines))
    return out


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
    groups = scen_maps(scen_path, scens, args.map)
    solved = mismatches = expanded = 0
    max_err = 0.0
    t0 = time.perf_counter()
    for map_path, lines in groups:
        grid = load_grid(map_path)
        for sc in lines:  # every line's size against its own map, before any search
            if (sc.width, sc.height) != (grid.width, grid.height):
                raise InvalidParameterError(
                    f"{scen_path}: a scenario of map {sc.map!r} is {sc.width}x{sc.height} but "
                    f"{map_path} is {grid.width}x{grid.height}; pass the right --map"
                )
        checker = GridChecker.for_map(
            grid, validity.clearance_m, corner_cutting=validity.corner_cutting
        )
        for sc in lines:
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
        "maps": [str(m) for m, _ in groups],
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
            if isinstance(v, list):
                v = ", ".join(v)
            print(f"{k:14s}{v:.6g}" if isinstance(v, float) else f"{k:14s}{v}")
    return EXIT_OK if solved == len(scens) else EXIT_NO_PATH
