"""A* speed benchmark: forestnav against peer grid-search libraries on the same queries.

Maps (regenerated from seeds in every run): random ``N x N`` maps with 40% obstacles
(connected corner to corner under corner cutting, and a second set connected without
it) and perfect DFS mazes with corridors of width 1 and 8. Every query goes from the
top-left to the bottom-right corner. All peers run on the same queries in the same
process, their timed repeats interleaved round-robin so that drift hits all alike.

Timed: one library call on a map already in the library's own format (conversion and
graph building are untimed and reported as ``setup``). Reported per map and library:
median wall time, the ratio to pyastar2d, the octile cost of the returned path and its
ratio to the corner-cutting optimum (scipy's Dijkstra), and the expansions when the
library reports them. numba compile time of forestnav is measured separately in fresh
processes (empty cache vs warm cache).

Run ``python benchmarks/bench_astar.py --help``; see benchmarks/README.md.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import (
    SQRT2,
    Case,
    environment,
    fmt,
    geomean,
    markdown_table,
    maze_map,
    median,
    octile_cost,
    path_problem,
    time_once,
    write_json,
)

PACKAGES = [
    "forestnav",
    "numpy",
    "numba",
    "scipy",
    "pyastar2d",
    "scikit-image",
    "networkx",
    "pathfinding",
    "python-motion-planning",
]
CC = "cc"  # corner cutting allowed: a diagonal step needs only its target cell free
NOCC = "no-cc"  # no corner cutting: both orthogonal neighbours must be free too
REFERENCE = "pyastar2d"
#: Map side on which the speed target (<= 1.0x pyastar2d) is set.
TARGET_SIZE = 1024


# ------------------------------------------------------------------- peers
@dataclass
class Outcome:
    """What one library call returned: a path of cells (x, y) or None, and its counters."""

    path: NDArray[np.int64] | None
    expanded: int | None = None
    reported_cost: float | None = None
    status: str = "ok"


@dataclass
class Peer:
    """A library wrapped for the benchmark.

    ``setup(case)`` converts the map to the library's format (timed once, reported as
    setup, not part of the median); ``run(state)`` is the timed call; ``reset(state)``
    (untimed) restores state a library mutates between calls. ``slow`` peers (pure
    Python) get ``--slow-repeats``; maps wider than ``max_side`` are skipped for them
    unless ``--slow-full`` is given.
    """

    label: str
    module: str
    rule: str
    setup: Callable[[Case], Any]
    run: Callable[[Any], Outcome]
    reset: Callable[[Any], None] | None = None
    slow: bool = False
    max_side: int | None = None
    needs_optimum: bool = False

    def installed(self) -> bool:
        try:
            return importlib.util.find_spec(self.module) is not None
        except (ImportError, ValueError):
            return False


def _xy(rows_cols: Any) -> NDArray[np.int64]:
    """(row, col) pairs to (x, y) cells."""
    return np.asarray(rows_cols, dtype=np.int64).reshape(-1, 2)[:, ::-1].copy()


def _forestnav(corner_cutting: bool) -> tuple[Callable[[Case], Any], Callable[[Any], Outcome]]:
    def setup(case: Case) -> Any:
        from forestnav.maps import GridMap
        from forestnav.planning.grid_search import AStarConfig, plan_astar
        from forestnav.planning.problem import PlanningProblem

        problem = PlanningProblem(
            GridMap(case.occ), case.start, case.goal, corner_cutting=corner_cutting
        )
        return plan_astar, problem, AStarConfig()

    def run(state: Any) -> Outcome:
        plan, problem, cfg = state
        r = plan(problem, cfg)
        if not r.ok:
            return Outcome(None, r.stats.expanded, None, r.status.value)
        return Outcome(r.path.astype(np.int64), r.stats.expanded, r.stats.cost)

    return setup, run


def _pyastar2d_setup(case: Case) -> Any:
    import pyastar2d

    weights = np.where(case.occ, np.inf, 1.0).astype(np.float32)
    return pyastar2d.astar_path, weights, case.start[::-1], case.goal[::-1]


def _pyastar2d_run(state: Any) -> Outcome:
    astar_path, weights, start, goal = state
    path = astar_path(weights, start, goal, allow_diagonal=True)
    return Outcome(None if path is None else _xy(path))


def grid_edges(occ: NDArray[np.bool_], corner_cutting: bool = True) -> tuple[NDArray[Any], ...]:
    """Directed 8-connected edges ``(src, dst, cost)`` between free cells, node ``y * W + x``."""
    h, w = occ.shape
    free = ~occ
    idx = np.arange(h * w, dtype=np.int64).reshape(h, w)
    src, dst, cost = [], [], []
    for dx in (-1, 0, 1):
        for dy in (-1, 0, 1):
            if dx == dy == 0:
                continue
            ys = slice(max(0, -dy), h - max(0, dy))
            xs = slice(max(0, -dx), w - max(0, dx))
            yt = slice(max(0, dy), h - max(0, -dy))
            xt = slice(max(0, dx), w - max(0, -dx))
            ok = free[ys, xs] & free[yt, xt]
            if dx and dy and not corner_cutting:
                ok &= free[ys, xt] & free[yt, xs]
            src.append(idx[ys, xs][ok])
            dst.append(idx[yt, xt][ok])
            cost.append(np.full(int(ok.sum()), SQRT2 if dx and dy else 1.0))
    return np.concatenate(src), np.concatenate(dst), np.concatenate(cost)


def _scipy_setup(case: Case) -> Any:
    from scipy.sparse import csr_array
    from scipy.sparse.csgraph import dijkstra

    n = case.occ.size
    src, dst, cost = grid_edges(case.occ, corner_cutting=True)
    graph = csr_array((cost, (src, dst)), shape=(n, n))
    w = case.occ.shape[1]
    return dijkstra, graph, case.start[1] * w + case.start[0], case.goal[1] * w + case.goal[0], w


def _trace_pred(pred: NDArray[np.int32], s: int, t: int, w: int) -> NDArray[np.int64] | None:
    if t != s and pred[t] < 0:
        return None
    out = [t]
    while out[-1] != s:
        out.append(int(pred[out[-1]]))
    nodes = np.asarray(out[::-1], dtype=np.int64)
    return np.stack([nodes % w, nodes // w], axis=1)


def _scipy_run(state: Any, limit: float = np.inf) -> Outcome:
    dijkstra, graph, s, t, w = state
    dist, pred, _ = dijkstra(
        graph, directed=True, indices=s, return_predecessors=True, min_only=True, limit=limit
    )
    return Outcome(_trace_pred(pred, s, t, w), int(np.isfinite(dist).sum()), float(dist[t]))


def _scipy_limit_run(state: Any) -> Outcome:
    # the oracle bound: limit = the optimal cost, known beforehand (a best case for scipy)
    # relative slack: scipy sums the edge costs in another order than the reference path
    return _scipy_run(state[:-1], limit=state[-1] * (1.0 + 1e-9) + 1e-9)


def _skimage_setup(case: Case) -> Any:
    from skimage.graph import route_through_array

    # infinite costs are impassable for MCP ("will simply be ignored")
    costs = np.where(case.occ, np.inf, 1.0)
    return route_through_array, costs, case.start[::-1], case.goal[::-1]


def _skimage_run(state: Any) -> Outcome:
    route, costs, start, goal = state
    path, cost = route(costs, start, goal, fully_connected=True, geometric=True)
    if not math.isfinite(cost):
        return Outcome(None, status="no_path")
    return Outcome(_xy(path), reported_cost=float(cost))


def _networkx_setup(case: Case) -> Any:
    import networkx as nx

    src, dst, cost = grid_edges(case.occ, corner_cutting=True)
    keep = src < dst  # undirected graph: one edge per pair
    g = nx.Graph()
    g.add_nodes_from(np.flatnonzero(~case.occ.ravel()).tolist())
    g.add_weighted_edges_from(
        zip(src[keep].tolist(), dst[keep].tolist(), cost[keep].tolist(), strict=True)
    )
    w = case.occ.shape[1]
    s = case.start[1] * w + case.start[0]
    t = case.goal[1] * w + case.goal[0]
    return nx, g, s, t, w


def _networkx_run(state: Any) -> Outcome:
    nx, g, s, t, w = state

    def octile(a: int, b: int) -> float:
        ay, ax = divmod(a, w)
        by, bx = divmod(b, w)
        dx, dy = abs(ax - bx), abs(ay - by)
        return dx + dy + (SQRT2 - 2.0) * min(dx, dy)

    try:
        nodes = nx.astar_path(g, s, t, heuristic=octile, weight="weight")
    except nx.NetworkXNoPath:
        return Outcome(None, status="no_path")
    a = np.asarray(nodes, dtype=np.int64)
    return Outcome(np.stack([a % w, a // w], axis=1))


def _pathfinding_setup(case: Case) -> Any:
    from pathfinding.core.diagonal_movement import DiagonalMovement
    from pathfinding.core.grid import Grid
    from pathfinding.finder.a_star import AStarFinder

    grid = Grid(matrix=(~case.occ).astype(int).tolist())
    # DiagonalMovement.always: a diagonal step needs only its target walkable (corner cutting)
    finder = AStarFinder(diagonal_movement=DiagonalMovement.always)
    return finder, grid, case.start, case.goal


def _pathfinding_reset(state: Any) -> None:
    _, grid, _, _ = state
    grid.cleanup()
    grid.dirty = False


def _pathfinding_run(state: Any) -> Outcome:
    finder, grid, (sx, sy), (gx, gy) = state
    path, runs = finder.find_path(grid.node(sx, sy), grid.node(gx, gy), grid)
    if not path:
        return Outcome(None, runs, status="no_path")
    return Outcome(np.array([(p.x, p.y) for p in path], dtype=np.int64), runs)


def _pmp_setup(case: Case) -> Any:
    from python_motion_planning.common import TYPES, Grid
    from python_motion_planning.path_planner.graph_search.a_star import AStar

    h, w = case.occ.shape
    # pmp indexes its type map [x, y]; strict_collision=False allows corner cutting
    type_map = np.where(case.occ.T, TYPES.OBSTACLE, TYPES.FREE).astype(np.int8)
    grid = Grid(bounds=[[0, w], [0, h]], resolution=1.0, type_map=type_map, strict_collision=False)
    return AStar(map_=grid, start=tuple(case.start), goal=tuple(case.goal))


def _pmp_run(planner: Any) -> Outcome:
    path, info = planner.plan()
    if not info.get("success"):
        return Outcome(None, len(info.get("expand", {})), status="no_path")
    return Outcome(np.asarray(path, dtype=np.int64), len(info["expand"]))


def make_peers() -> list[Peer]:
    fn_cc = _forestnav(True)
    fn_nocc = _forestnav(False)
    return [
        Peer("pyastar2d", "pyastar2d", CC, _pyastar2d_setup, _pyastar2d_run),
        Peer("forestnav A* (cc)", "forestnav", CC, *fn_cc),
        Peer("forestnav A* (no-cc, default)", "forestnav", NOCC, *fn_nocc),
        Peer("scipy csgraph dijkstra", "scipy", CC, _scipy_setup, _scipy_run),
        Peer(
            "scipy dijkstra limit=opt*",
            "scipy",
            CC,
            _scipy_setup,
            _scipy_limit_run,
            needs_optimum=True,
        ),
        Peer("skimage route_through_array", "skimage", CC, _skimage_setup, _skimage_run),
        Peer("networkx astar_path", "networkx", CC, _networkx_setup, _networkx_run, slow=True),
        Peer(
            "pathfinding AStarFinder",
            "pathfinding",
            CC,
            _pathfinding_setup,
            _pathfinding_run,
            _pathfinding_reset,
            slow=True,
        ),
        # ~5 min per call on a 1024x1024 random map in a trial run: small maps only by default
        Peer(
            "python-motion-planning AStar",
            "python_motion_planning",
            CC,
            _pmp_setup,
            _pmp_run,
            slow=True,
            max_side=256,
        ),
    ]


# -------------------------------------------------------------------- maps
def make_cases(size: int, seeds: list[int], maze_widths: list[int]) -> list[Case]:
    from forestnav.maps import random_map

    cases: list[Case] = []
    for cc, tag, fam in (
        (True, "cc", "random 40% cc-conn"),
        (False, "nc", "random 40% no-cc-conn"),
    ):
        for s in seeds:
            m = random_map(size, ratio=0.4, seed=s, corner_cutting=cc)
            cases.append(
                Case(
                    f"random{size}-40-{tag}-s{s}",
                    fam,
                    m.grid.occupancy,
                    m.start,
                    m.goal,
                    {"seed": s, "attempt": m.attempt, "connected_rule": "cc" if cc else "no-cc"},
                )
            )
    for width in maze_widths:
        for s in seeds:
            cases.append(maze_map(size, width, s))
    return cases


# ------------------------------------------------------------------ runner
@dataclass
class Row:
    map: str
    family: str
    size: str
    library: str
    rule: str
    status: str = "ok"
    times_s: list[float] = field(default_factory=list)
    setup_s: float | None = None
    cost: float | None = None
    expanded: int | None = None
    path_ok: str = ""
    note: str = ""
    median_ms: float = math.nan
    ratio: float = math.nan
    cost_ratio: float = math.nan


def _err(exc: BaseException) -> str:
    text = f"{type(exc).__name__}: {exc}".replace("\n", " ").replace("|", "/")
    return "error: " + (text[:70] + "..." if len(text) > 73 else text)


def _start(peer: Peer, case: Case, row: Row, optimum: float) -> Any:
    """Set up ``peer`` on ``case`` and make the warm-up call; fill ``row``. None on error."""
    try:
        t_setup, state = time_once(lambda: peer.setup(case))
        if peer.needs_optimum:
            state = (*state, optimum)
        row.setup_s = t_setup
        if peer.reset:
            peer.reset(state)
        # warm-up call: compiles numba code, fills caches, gives the path we check
        _, out = time_once(lambda: peer.run(state))
    except Exception as exc:  # one failing peer must not stop the others
        row.status = _err(exc)
        return None
    row.status = "no_path" if out.path is None and out.status == "ok" else out.status
    row.expanded = out.expanded
    if out.path is not None:
        row.cost = octile_cost(out.path)
        problem = path_problem(
            case.occ, out.path, case.start, case.goal, corner_cutting=peer.rule == CC
        )
        row.path_ok = problem or "valid"
        if out.reported_cost is not None and abs(out.reported_cost - row.cost) > 1e-6:
            row.note = f"reported cost {out.reported_cost:.3f} != path cost"
    return state


def _repeat(group: list[tuple[Peer, Any, Row]], repeats: int) -> None:
    """Timed calls, interleaved round-robin over the group so that drift hits all alike."""
    for _ in range(repeats):
        for peer, state, row in group:
            if row.status.startswith("error"):
                continue
            try:
                if peer.reset:
                    peer.reset(state)
                dt, _ = time_once(lambda p=peer, s=state: p.run(s))
                row.times_s.append(dt)
            except Exception as exc:
                row.status = _err(exc)


def bench(
    cases: list[Case],
    peers: list[Peer],
    repeats: int,
    slow_repeats: int,
    run_slow: bool,
    log: Callable[[str], None],
) -> list[Row]:
    """Run every peer on every case; compiled peers first and interleaved, then the slow ones.

    The pure-Python peers run one at a time after the compiled ones, and their state
    (graphs of millions of Python objects) is freed before the next, so it cannot
    disturb the timing of the others.
    """
    rows: list[Row] = []
    for case in cases:
        t_case = time.perf_counter()
        case_rows: list[Row] = []
        runnable: list[tuple[Peer, Row]] = []
        for peer in peers:
            row = Row(case.name, case.family, case.size, peer.label, peer.rule)
            case_rows.append(row)
            if not peer.installed():
                row.status = "not installed"
            elif peer.max_side and max(case.occ.shape) > peer.max_side and not run_slow:
                row.status = (
                    f"not run above {peer.max_side}x{peer.max_side} (pure Python, "
                    "minutes per call; --slow-full runs it)"
                )
            else:
                runnable.append((peer, row))
        optimum = math.nan
        group: list[tuple[Peer, Any, Row]] = []
        for peer, row in runnable:
            if peer.slow:
                continue
            if peer.needs_optimum and not math.isfinite(optimum):
                row.status = "skipped (no optimum known)"
                continue
            state = _start(peer, case, row, optimum)
            if state is None:
                continue
            if peer.label.startswith("scipy csgraph") and row.path_ok == "valid" and row.cost:
                optimum = row.cost
            group.append((peer, state, row))
        _repeat(group, repeats)
        del group
        for peer, row in runnable:
            if peer.slow:
                state = _start(peer, case, row, optimum)
                if state is not None:
                    _repeat([(peer, state, row)], slow_repeats)
                del state
        if not math.isfinite(optimum):  # no scipy: fall back on forestnav's optimal A*
            optimum = next(
                (
                    r.cost
                    for r in case_rows
                    if r.library == "forestnav A* (cc)" and r.cost is not None
                ),
                math.nan,
            )
        ref = next((r for r in case_rows if r.library == REFERENCE and r.times_s), None)
        for row in case_rows:
            row.median_ms = median(row.times_s) * 1e3
            if ref is not None and row.times_s:
                row.ratio = row.median_ms / ref.median_ms
            if row.cost is not None and math.isfinite(optimum):
                row.cost_ratio = row.cost / optimum
        rows.extend(case_rows)
        log(f"  {case.name}: {time.perf_counter() - t_case:.1f} s")
    return rows


HEADERS = [
    "map",
    "library",
    "rule",
    "median ms",
    "n",
    "vs pyastar2d",
    "setup ms",
    "path cost",
    "cost/opt",
    "expanded",
    "status",
]


def table(rows: list[Row]) -> str:
    body = []
    for r in rows:
        status = r.status
        if r.path_ok and r.path_ok != "valid":
            status += f"; INVALID PATH ({r.path_ok})"
        if r.note:
            status += f"; {r.note}"
        body.append(
            [
                r.map,
                r.library,
                r.rule,
                fmt(r.median_ms, 1),
                len(r.times_s) or "-",
                fmt(r.ratio, 2),
                fmt(None if r.setup_s is None else r.setup_s * 1e3, 1),
                fmt(r.cost, 2),
                fmt(r.cost_ratio, 4),
                fmt(r.expanded),
                status,
            ]
        )
    return markdown_table(HEADERS, body)


def summary(rows: list[Row]) -> tuple[str, dict[str, dict[str, float]]]:
    """Geometric mean over the seeds of each map family of the time ratio to pyastar2d."""
    families = list(dict.fromkeys(r.family for r in rows))
    libs = list(dict.fromkeys(r.library for r in rows))
    data: dict[str, dict[str, float]] = {}
    body = []
    for lib in libs:
        vals = {}
        for fam in families:
            sel = [
                r.ratio for r in rows if r.library == lib and r.family == fam and r.status == "ok"
            ]
            vals[fam] = geomean(sel)
        data[lib] = vals
        body.append([lib, *(fmt(vals[f], 2) for f in families)])
    return markdown_table(["library (time / pyastar2d, geo-mean)", *families], body), data


# ------------------------------------------------------------ compile time
_COMPILE_PROBE = r"""
import json, time
t0 = time.perf_counter()
import numpy as np
from forestnav.maps import GridMap
from forestnav.planning.grid_search import AStarConfig, plan_astar
from forestnav.planning.problem import PlanningProblem
out = {"import_s": time.perf_counter() - t0}
occ = np.zeros((64, 64), dtype=bool)
occ[8:56, 32] = True
grid = GridMap(occ)
problem = PlanningProblem(grid, (0, 0), (63, 63))
for key, cc in (("first_call_s", False), ("first_call_cc_s", True)):
    t = time.perf_counter()
    assert plan_astar(PlanningProblem(grid, (0, 0), (63, 63), corner_cutting=cc), AStarConfig()).ok
    out[key] = time.perf_counter() - t
t = time.perf_counter()
plan_astar(problem, AStarConfig())
out["later_call_s"] = time.perf_counter() - t
from forestnav.planning import _kernel as K
# the compiled entry that A* runs (octile policy, consistent, no reopening)
entry = K.search_entry(K.P_OCTILE, consistent=True, reopen=False)
out["kernel_cache_hits"] = sum(entry.stats.cache_hits.values())
out["kernel_cache_misses"] = sum(entry.stats.cache_misses.values())
print(json.dumps(out))
"""


def compile_times() -> list[dict[str, Any]]:
    """First-call times of forestnav A* in fresh processes: empty numba cache, then warm.

    ``NUMBA_CACHE_DIR`` points at a new temporary folder, so the first process compiles
    every kernel and writes the cache; the next two load it.
    """
    results = []
    with tempfile.TemporaryDirectory(prefix="forestnav-numba-cache-") as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        for label in ("empty cache (compile)", "warm cache (load) #1", "warm cache (load) #2"):
            proc = subprocess.run(
                [sys.executable, "-c", _COMPILE_PROBE],
                env=env,
                capture_output=True,
                text=True,
                check=False,
            )
            if proc.returncode != 0:
                tail = (proc.stderr.strip().splitlines() or ["?"])[-1]
                results.append({"cache": label, "error": tail})
                continue
            results.append({"cache": label, **json.loads(proc.stdout.strip().splitlines()[-1])})
    return results


def compile_table(results: list[dict[str, Any]]) -> str:
    body = []
    for r in results:
        if "error" in r:
            body.append([r["cache"], "-", "-", "-", "-", r["error"]])
            continue
        hits, misses = r["kernel_cache_hits"], r["kernel_cache_misses"]
        source = "loaded from cache" if hits and not misses else "compiled"
        body.append(
            [
                r["cache"],
                fmt(r["import_s"], 2),
                fmt(r["first_call_s"], 2),
                fmt(r["first_call_cc_s"] * 1e3, 1),
                fmt(r["later_call_s"] * 1e3, 2),
                f"ok (kernel {source})",
            ]
        )
    return markdown_table(
        ["numba cache", "import s", "first call s", "next call ms (cc)", "later call ms", "status"],
        body,
    )


# --------------------------------------------------------------------- CLI
def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.ArgumentDefaultsHelpFormatter
    )
    ap.add_argument("--size", type=int, default=1024, help="side of the main maps (cells)")
    ap.add_argument(
        "--small-size",
        type=int,
        default=256,
        help="side of the small maps where every peer runs (0 = skip)",
    )
    ap.add_argument("--repeats", type=int, default=7, help="timed repeats per peer and map")
    ap.add_argument(
        "--slow-repeats", type=int, default=3, help="timed repeats of the pure-Python peers"
    )
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2], help="map seeds")
    ap.add_argument(
        "--maze-widths", type=int, nargs="+", default=[1, 8], help="maze corridor widths (cells)"
    )
    ap.add_argument(
        "--slow-full",
        action="store_true",
        help="run python-motion-planning on maps above 256x256 too (minutes per call at 1024x1024)",
    )
    ap.add_argument("--no-compile", action="store_true", help="skip the numba compile probe")
    ap.add_argument(
        "--quick",
        action="store_true",
        help="smoke run in seconds: 128 and 64 cell maps, seed 0, 3 repeats, no compile probe",
    )
    ap.add_argument("--json", metavar="FILE", help="write all rows and settings as JSON")
    args = ap.parse_args(argv)
    if args.quick:
        args.size, args.small_size, args.repeats, args.slow_repeats = 128, 64, 3, 1
        args.seeds, args.no_compile = [0], True
    if args.size < 16 or args.repeats < 1 or args.slow_repeats < 1:
        ap.error("--size must be >= 16 and the repeat counts >= 1")
    if args.small_size and args.small_size < 16:
        ap.error("--small-size must be 0 or >= 16")
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)

    def log(msg: str) -> None:
        print(msg, file=sys.stderr, flush=True)

    peers = make_peers()
    env = environment(PACKAGES)
    missing = [p.label for p in peers if not p.installed()]
    print("# forestnav A* speed benchmark\n")
    print(
        f"Python {env['python']}, {env['cpu']} ({env['cpu_count']} CPUs); "
        + ", ".join(f"{k} {v or 'not installed'}" for k, v in env["packages"].items())
    )
    print(
        f"Queries: top-left -> bottom-right corner; seeds {args.seeds}; maze corridor widths "
        f"{args.maze_widths}; {args.repeats} timed repeats after one warm-up call "
        f"({args.slow_repeats} for pure-Python peers)."
    )
    if missing:
        print("Not installed: " + ", ".join(missing))
    out: dict[str, Any] = {"args": vars(args), "environment": env, "tables": {}}

    if not args.no_compile:
        log("numba compile probe (fresh processes)...")
        comp = compile_times()
        out["compile"] = comp
        print("\n## forestnav numba compile time (fresh process, first call)\n")
        print(compile_table(comp))

    sizes = [("main", args.size, args.slow_full)]
    if args.small_size:
        sizes.append(("small", args.small_size, args.slow_full))
    for key, size, run_slow in sizes:
        log(f"generating {size}x{size} maps...")
        cases = make_cases(size, args.seeds, args.maze_widths)
        log(f"benchmarking {len(cases)} maps at {size}x{size}...")
        rows = bench(cases, peers, args.repeats, args.slow_repeats, run_slow, log)
        text, summ = summary(rows)
        print(f"\n## {size}x{size} maps: median times\n")
        print(table(rows))
        print(f"\n## {size}x{size} maps: time ratio to pyastar2d (geometric mean over seeds)\n")
        print(text)
        target = [r for r in rows if r.library == "forestnav A* (cc)" and math.isfinite(r.ratio)]
        if target:
            worst = max(target, key=lambda r: r.ratio)
            if size == TARGET_SIZE:
                verdict = "met" if worst.ratio <= 1.0 else "NOT met"
                print(
                    f"\nSpeed target (forestnav A* cc <= 1.0x pyastar2d on every "
                    f"{TARGET_SIZE}x{TARGET_SIZE} map): {verdict}; "
                    f"worst {worst.ratio:.2f}x on {worst.map}."
                )
            else:
                print(
                    f"\nforestnav A* cc, worst ratio at {size}x{size}: {worst.ratio:.2f}x on "
                    f"{worst.map} (the speed target is set on {TARGET_SIZE}x{TARGET_SIZE} maps; "
                    "small maps are dominated by per-call overhead)."
                )
        out["tables"][key] = {
            "size": size,
            "maps": [
                {
                    "name": c.name,
                    "family": c.family,
                    "start": c.start,
                    "goal": c.goal,
                    "blocked": float(c.occ.mean()),
                    **c.meta,
                }
                for c in cases
            ],
            "rows": [vars(r) for r in rows],
            "summary": summ,
        }
    print(
        "\nrule: cc = diagonal step needs only its target cell free (pyastar2d's rule); "
        "no-cc = both orthogonal neighbours free too (forestnav's default, Moving AI's). "
        "cost/opt is relative to the cc optimum (scipy Dijkstra), so no-cc rows exceed 1 "
        "by design. limit=opt* gives scipy the optimal cost as its search radius (an oracle "
        "best case). setup = conversion / graph build, untimed in the median."
    )
    if args.json:
        write_json(args.json, out)
        log(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
