"""Check forestnav A* against every Moving AI scenario in the shared data folder.

The Moving AI rule: 8-connected moves, straight step 1, diagonal sqrt(2), no corner
cutting (forestnav's default). Each scenario's ``stats.cost`` must equal its
``optimal_length`` within ``--tol`` (0.01). Prints the number of scenarios, mismatches,
the largest absolute error and the total time; exits 1 on any mismatch or failed run,
2 when no scenario is found.

Data: ``$FORESTNAV_DATA/movingai`` (default ``../shared/data/movingai``), laid out as
``maps/<set>/*.map`` and ``scenarios/<set>/*.map.scen``. A scenario's map field is
resolved relative to the data folder, then the scen file's folder, then by file name in
``maps/<set>/`` of the scen's set (the city scens give only the bare name).

Usage: ``python scripts/check_movingai.py [--root DIR] [--tol 0.01] [--limit N] [--json FILE]``
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any, TypeVar

from forestnav.fileio import data_path
from forestnav.maps import GridMap, read_movingai, read_scen
from forestnav.planning.grid_search import AStarConfig, plan_astar
from forestnav.planning.problem import PlanningProblem

T = TypeVar("T")


def _progress(items: Iterable[T], total: int, desc: str) -> Iterator[T]:
    """tqdm progress on stderr when it is installed, the plain iterable otherwise."""
    try:
        from tqdm import tqdm
    except ImportError:
        yield from items
        return
    yield from tqdm(
        items, total=total, desc=desc, unit="scen", file=sys.stderr, leave=False, disable=None
    )


def resolve_map(root: Path, scen_file: Path, field: str) -> Path:
    """The ``.map`` file a scenario's map field names (see the module docstring)."""
    p = Path(field)
    candidates = [p] if p.is_absolute() else [root / p, scen_file.parent / p]
    candidates.append(root / "maps" / scen_file.parent.name / p.name)
    for c in candidates:
        if c.is_file():
            return c
    raise FileNotFoundError(
        f"{scen_file}: map {field!r} not found (tried "
        + ", ".join(str(c) for c in candidates)
        + ")"
    )


def check(root: Path, tol: float, limit: int) -> dict[str, Any]:
    scen_files = sorted((root / "scenarios").glob("*/*.scen"))
    jobs: list[tuple[Path, Any]] = []
    for sf in scen_files:
        scens = read_scen(sf)
        jobs.extend((sf, s) for s in (scens[:limit] if limit > 0 else scens))
    maps: dict[Path, GridMap] = {}
    per_file: dict[str, dict[str, Any]] = {}
    cfg = AStarConfig()  # 8-connected, octile, no corner cutting: the Moving AI rule
    assert cfg.connectivity == 8 and cfg.heuristic == "octile"
    n = mismatches = failures = expanded = 0
    max_err = 0.0
    worst: dict[str, Any] | None = None
    t0 = time.perf_counter()
    search_s = 0.0
    for sf, sc in _progress(jobs, len(jobs), "Moving AI"):
        mp = resolve_map(root, sf, sc.map)
        if mp not in maps:
            maps[mp] = read_movingai(mp)
        grid = maps[mp]
        r = plan_astar(PlanningProblem(grid, sc.start, sc.goal), cfg)
        n += 1
        search_s += r.stats.time_s
        expanded += r.stats.expanded
        key = str(sf.relative_to(root))
        f = per_file.setdefault(key, {"scenarios": 0, "mismatches": 0, "max_abs_error": 0.0})
        f["scenarios"] += 1
        err = abs(r.stats.cost - sc.optimal_length) if r.ok else math.inf
        if not r.ok:
            failures += 1
        if err > tol:
            mismatches += 1
            f["mismatches"] += 1
        f["max_abs_error"] = max(f["max_abs_error"], err)
        if worst is None or err > max_err:
            max_err = max(max_err, err)
            worst = {
                "scen": key,
                "start": sc.start,
                "goal": sc.goal,
                "status": r.status.value,
                "cost": r.stats.cost,
                "optimal_length": sc.optimal_length,
            }
    total_s = time.perf_counter() - t0
    return {
        "root": str(root),
        "scen_files": len(scen_files),
        "maps": len(maps),
        "scenarios": n,
        "mismatches": mismatches,
        "failed_runs": failures,
        "max_abs_error": max_err,
        "tolerance": tol,
        "expanded": expanded,
        "search_time_s": search_s,
        "total_time_s": total_s,
        "worst": worst,
        "per_file": per_file,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--root",
        type=Path,
        default=None,
        help="Moving AI folder (default: forestnav.fileio.data_path('movingai'))",
    )
    ap.add_argument("--tol", type=float, default=0.01, help="allowed |cost - optimal_length|")
    ap.add_argument(
        "--limit",
        type=int,
        default=0,
        help="first N scenarios per scen file (0 = all, the default)",
    )
    ap.add_argument("--json", metavar="FILE", type=Path, help="also write the report as JSON")
    args = ap.parse_args(argv)
    root = (args.root or data_path("movingai")).resolve()
    if not (root / "scenarios").is_dir():
        print(f"no Moving AI scenarios under {root} (set FORESTNAV_DATA)", file=sys.stderr)
        return 2
    rep = check(root, args.tol, args.limit)
    if rep["scenarios"] == 0:
        print(f"no scenario lines found under {root / 'scenarios'}", file=sys.stderr)
        return 2
    width = max(len(k) for k in rep["per_file"])
    for key, f in rep["per_file"].items():
        print(
            f"{key:<{width}}  {f['scenarios']:6d} scenarios  {f['mismatches']:4d} mismatches  "
            f"max abs error {f['max_abs_error']:.2e}"
        )
    print(f"scenarios: {rep['scenarios']} ({rep['scen_files']} scen files, {rep['maps']} maps)")
    print(
        f"mismatches: {rep['mismatches']} (|cost - optimal_length| > {args.tol}; "
        f"{rep['failed_runs']} without a path)"
    )
    print(f"max abs error: {rep['max_abs_error']:.3e}")
    print(
        f"total time: {rep['total_time_s']:.2f} s (search {rep['search_time_s']:.2f} s, "
        f"{rep['expanded']} nodes expanded)"
    )
    if rep["mismatches"] and rep["worst"]:
        print("worst: " + json.dumps(rep["worst"]))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(rep, indent=2) + "\n", encoding="utf-8")
    return 1 if rep["mismatches"] else 0


if __name__ == "__main__":
    raise SystemExit(main())
