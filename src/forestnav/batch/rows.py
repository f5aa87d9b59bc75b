"""The rows of the experiments: one run -> one typed CSV row (:func:`run_row`), CSV in and out.

Every CSV of the experiments has the columns of :data:`COLUMNS`, in that order.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import statistics
from collections.abc import Callable, Iterable
from typing import Any

from forestnav.collision import GridChecker
from forestnav.fileio import atomic_write, jsonable
from forestnav.maps.grid import GridMap
from forestnav.metrics import path_metrics
from forestnav.planning.problem import PlanningProblem
from forestnav.planning.result import PlanResult
from forestnav.registry import run_planner

__all__ = ["COLUMNS", "OUTCOME", "format_row", "read_rows", "run_row", "timed", "write_rows"]

#: the columns of a run's outcome, in every experiment's CSV (2D and 3D), in this order
OUTCOME: dict[str, type] = {
    "run_seed": int,
    "status": str,
    "success": bool,
    "time_s": float,
    "search_time_s": float,
    "nodes": int,
    "generated": int,
}
# column -> type; every CSV of the experiments has these columns, in this order
COLUMNS: dict[str, type] = {
    "experiment": str,
    "map": str,
    "size": int,
    "seed": int,
    "attempt": int,
    "pair": int,
    "start_x": int,
    "start_y": int,
    "goal_x": int,
    "goal_y": int,
    "planner": str,
    "stage": str,
    "a": float,
    "b": float,
    "k": float,
    **OUTCOME,
    "turning_points": int,
    "length": float,
    "length_m": float,
    "total_turning_angle_deg": float,
    "min_clearance_m": float,
    "max_curvature_per_m": float,
    "cost": float,
    "optimal_cost": float,
    "rel_length": float,
    "collision": bool,
    "smoothing_fallback": bool,
    "params": str,
}


def _fmt(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "" if math.isnan(v) else repr(v) if math.isfinite(v) else str(v)
    return str(v)


def format_row(row: dict[str, Any], columns: Iterable[str] = COLUMNS) -> list[str]:
    """One row as CSV text fields, in ``columns`` order (unknown keys are an error)."""
    cols = list(columns)
    unknown = set(row) - set(cols)
    if unknown:
        raise KeyError(f"unknown CSV columns {sorted(unknown)}")
    return [_fmt(row.get(c)) for c in cols]


def write_rows(path: str | os.PathLike[str], rows: Iterable[dict[str, Any]]) -> int:
    """Write rows with the fixed :data:`COLUMNS` (atomically); returns the row count."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(COLUMNS)
    n = 0
    for r in rows:
        w.writerow(format_row(r))
        n += 1
    with atomic_write(path, "w") as fh:
        fh.write(buf.getvalue())
    return n


def _parse(typ: type, text: str) -> Any:
    if text == "":
        return None
    if typ is bool:
        return text == "true"
    if typ is int:
        return int(text)
    if typ is float:
        return float(text)
    return text


def read_rows(path: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """Read a CSV written by :func:`write_rows`, with typed values (empty -> None)."""
    with open(path, newline="") as fh:
        return [
            {k: _parse(COLUMNS.get(k, str), v) for k, v in row.items()}
            for row in csv.DictReader(fh)
        ]


def timed(call: Callable[[], PlanResult], repeats: int) -> tuple[PlanResult, float, float]:
    """``call``'s last result and the medians of its total and search times over
    ``repeats`` timed calls, after one untimed call that prepares the search on the
    map's checker and brings the planner's code in (every timed call is warm)."""
    times: list[float] = []
    search: list[float] = []
    result = call()
    for _ in range(max(1, repeats)):
        result = call()
        times.append(result.stats.time_s)
        search.append(result.stats.stage_times.get("search", result.stats.time_s))
    return result, statistics.median(times), statistics.median(search)


def run_row(
    grid: GridMap,
    start: tuple[int, int],
    goal: tuple[int, int],
    planner: str,
    params: dict[str, Any],
    *,
    repeats: int = 1,
    base: dict[str, Any] | None = None,
    optimal_cost: float | None = None,
) -> tuple[dict[str, Any], PlanResult]:
    """Run a planner (``repeats`` timed times after one untimed call; the median time is
    kept) and measure the result.

    Every successful path is re-checked densely against the grid (on the map
    inflated by the planner's ``clearance_m``); a failure of that check is a
    ``collision`` in the row, which the reports count.
    """
    problem = PlanningProblem(grid, start, goal)
    result, time_s, search_s = timed(lambda: run_planner(problem, planner, **params), repeats)
    row: dict[str, Any] = dict(base or {})
    row.update(
        planner=planner,
        start_x=start[0],
        start_y=start[1],
        goal_x=goal[0],
        goal_y=goal[1],
        status=result.status.value,
        success=result.ok,
        time_s=time_s,
        search_time_s=search_s,
        nodes=result.stats.expanded,
        generated=result.stats.generated,
        # the resolved configuration the planner ran with, not just what was passed
        params=json.dumps(jsonable(result.params), sort_keys=True),
    )
    for key in ("a", "b", "k", "run_seed"):
        src = "seed" if key == "run_seed" else key
        if src in result.params:
            row[key] = result.params[src]
    if result.ok:
        m = path_metrics(grid, result.path, result)
        checker = GridChecker.for_map(
            grid,
            float(result.params.get("clearance_m", 0.0)),
            corner_cutting=bool(result.params.get("corner_cutting", False)),
        )
        row.update(
            turning_points=m["turning_points"],
            length=m["length"],
            length_m=m["length_m"],
            total_turning_angle_deg=m["total_turning_angle_deg"],
            min_clearance_m=m["min_clearance_m"],
            max_curvature_per_m=m["max_curvature_per_m"],
            cost=m.get("cost"),
            collision=not checker.path_is_free(result.path),
            smoothing_fallback=bool(result.flags.get("smoothing_fallback", False)),
        )
        if optimal_cost:
            row["optimal_cost"] = optimal_cost
            row["rel_length"] = m["length"] / optimal_cost
    return row, result
