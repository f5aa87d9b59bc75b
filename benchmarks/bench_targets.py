"""The performance targets of the paper's method against A*, each printed with its measured ratio.

Every target runs its planners on the same queries in the same process, their timed
repeats interleaved, and reports medians and ratios (time of the method / time of the
baseline; below 1 means faster):

1. ``improved`` (the paper's pipeline: search, Fig. 2b pruning, B-spline) against
   ``astar`` on the 246 x 200 maps built from the real clouds of Table 3 (the plantation
   plot and the TLS pine plot): Table 3's pairs and random pairs > 100 cells apart.
2. ``improved_bounded`` (the same pipeline, heuristic weight kept >= A*'s) against
   ``astar`` on 512^2 to 4096^2 maps: the Moving AI 512^2 maps (random, rooms, mazes;
   their longest scenarios), generated random 10% and 40% maps, DFS mazes, room grids
   and Moving AI game maps scaled up by whole cells; the final path must be no longer
   than A*'s octile path and collision-free.
3. Table 2 (``forestnav reproduce table2``, 50 maps per size): opt1+2+3 against
   traditional A* (nodes, total turning angle, length, collisions) and the search time
   of opt1 against A* at 40 x 40 and 50 x 50.
4. forestnav A* with corner cutting against pyastar2d on 512^2 and 1024^2 maps of every
   family (``bench_astar.py``'s maps and the Moving AI 512^2 maps).
5. The post-processing cost (pruning + smoothing) against the raw path length: the
   log-log slope from 1024^2 to 4096^2 per family of target 2.
6. Start-up: a warm ``forestnav plan`` on a small map end to end (median of 7 processes),
   and whether the first plan in a fresh process compiles anything.
7. Many queries on one map: ``plan_many`` against a Python loop over ``plan()`` and a loop
   over pyastar2d, in queries per second (Moving AI ``random512-10-0`` scenarios).

Run ``.venv/bin/python benchmarks/bench_targets.py [--quick] [--only 1,2,...] [--json FILE]``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import environment, fmt, geomean, markdown_table, maze_map, room_map, write_json
from forestnav import PlanningProblem
from forestnav.fileio import data_path
from forestnav.geometry import path_length
from forestnav.maps import GridMap, random_map
from forestnav.registry import run_planner

Verdict = dict[str, Any]


def verdict(name: str, measured: float, target: str, ok: bool, note: str = "") -> Verdict:
    return {"target": name, "measured": measured, "goal": target, "met": bool(ok), "note": note}


#: the configurations the targets time: a registered planner, or one with parameters;
#: ``flyable`` is A* followed by the paper's pruning and B-spline (the fair
#: baseline for a path to fly)
CONFIGS: dict[str, tuple[str, dict[str, Any]]] = {
    "flyable": ("astar", {"prune": "paper", "smooth": True}),
}


def _config(name: str) -> tuple[str, dict[str, Any]]:
    return CONFIGS.get(name, (name, {}))


def timed(problem: PlanningProblem, planner: str, repeats: int) -> tuple[list[float], Any]:
    """Wall times of ``repeats`` calls of ``run_planner`` (whole pipeline) and the last result."""
    out = []
    r = None
    name, params = _config(planner)
    for _ in range(repeats):
        t0 = time.perf_counter()
        r = run_planner(problem, name, **params)
        out.append(time.perf_counter() - t0)
    return out, r


def compare(
    problem: PlanningProblem, planners: list[str], repeats: int
) -> dict[str, dict[str, Any]]:
    """Interleaved repeats of each planner on one problem: medians, stages, the last result."""
    for p in planners:  # warm-up (kernels loaded, workspace made)
        timed(problem, p, 1)
    times: dict[str, list[float]] = {p: [] for p in planners}
    stages: dict[str, list[dict[str, float]]] = {p: [] for p in planners}
    last: dict[str, Any] = {}
    for _ in range(repeats):
        for p in planners:
            t, r = timed(problem, p, 1)
            times[p] += t
            stages[p].append(dict(r.stats.stage_times))
            last[p] = r
    out = {}
    for p in planners:
        r = last[p]
        st = {k: statistics.median(s.get(k, 0.0) for s in stages[p]) for k in stages[p][0]}
        out[p] = {
            "median_s": statistics.median(times[p]),
            "stages": st,
            "expanded": r.stats.expanded,
            "ok": r.ok,
            "length": path_length(r.path) if r.ok else math.nan,
            "cost": r.stats.cost,
            "free": bool(r.ok and problem.checker.path_is_free(r.path)),
            "raw_points": len(r.stages.get("raw", r.path)) if r.ok else 0,
        }
    return out


# ------------------------------------------------------------------ target 1
def target_real_clouds(quick: bool, log: Callable[[str], None]) -> tuple[str, list[Verdict]]:
    from forestnav.batch.spec import build_map
    from forestnav.planning.grid_search import AStarConfig, expanded_cells, plan_astar
    from forestnav.reproduce import table3

    rows, ratios, bounded, fly_b, fly_i, post = [], [], [], [], [], []
    total = distinct = 0
    for site, spec in table3.sites(None):
        if spec.kind != "cloud":
            log(f"  target 1: {site.key}: cloud missing, skipped")
            continue
        grid = build_map(spec).grid
        placed = [(tuple(p["start"]), tuple(p["goal"])) for p in table3.pairs(grid, site.pairs)]
        free = np.argwhere(~grid.occupancy)
        rng = np.random.default_rng(0)
        n_random = 4 if quick else 16
        while len(placed) < len(site.pairs) + n_random:
            a, b = free[rng.integers(len(free), size=2)]
            if math.dist(a, b) > 100:
                problem = PlanningProblem(grid, (int(a[1]), int(a[0])), (int(b[1]), int(b[0])))
                if run_planner(problem, "astar").ok:
                    placed.append((problem.start, problem.goal))
        for i, (s, g) in enumerate(placed):
            problem = PlanningProblem(grid, s, g)
            res = compare(
                problem, ["astar", "flyable", "improved", "improved_bounded"], 3 if quick else 15
            )
            a, fl, im, ib = (res[k] for k in ("astar", "flyable", "improved", "improved_bounded"))
            ratios.append(im["median_s"] / a["median_s"])
            bounded.append(ib["median_s"] / a["median_s"])
            fly_b.append(ib["median_s"] / fl["median_s"])
            fly_i.append(im["median_s"] / fl["median_s"])
            st = fl["stages"]
            post.append((st.get("prune", 0.0) + st.get("smooth", 0.0)) / st["search"])
            _, cells = expanded_cells(problem, plan_astar, AStarConfig())
            total += len(cells)
            distinct += len(np.unique(cells, axis=0))
            rows.append(
                [
                    site.key,
                    f"{'pair' if i < len(site.pairs) else 'random'} {s}->{g}",
                    fmt(a["median_s"] * 1e3),
                    fmt(fl["median_s"] * 1e3),
                    fmt(im["median_s"] * 1e3),
                    fmt(ib["median_s"] * 1e3),
                    fmt(post[-1], 2),
                    f"{a['expanded']}/{im['expanded']}/{ib['expanded']}",
                    "/".join(
                        fmt(im["stages"].get(k, 0.0) * 1e3) for k in ("search", "prune", "smooth")
                    ),
                ]
            )
    table = markdown_table(
        [
            "site",
            "query",
            "astar ms",
            "A* + pruning + B-spline ms",
            "improved ms",
            "improved_bounded ms",
            "post / search (A* + ...)",
            "expanded A*/impr./bounded",
            "improved search/prune/smooth ms",
        ],
        rows,
    )
    gm = geomean(ratios)
    out = [
        verdict(
            "1. improved <= 1.0x astar, real-cloud 246x200 maps",
            gm,
            "geo-mean <= 1.0",
            gm <= 1.0,
            f"{sum(r <= 1 for r in ratios)}/{len(ratios)} queries <= 1; "
            f"max {max(ratios, default=math.nan):.2f}x; "
            f"improved_bounded geo-mean {geomean(bounded):.2f}x",
        ),
        verdict(
            "1. pruning + B-spline <= 0.3x the A* search they follow",
            statistics.median(post) if post else math.nan,
            "median <= 0.3",
            bool(post) and statistics.median(post) <= 0.3,
            f"{min(post, default=math.nan):.2f}-{max(post, default=math.nan):.2f} per query",
        ),
        verdict(
            "1. improved_bounded <= 0.67x A* + the same pruning and B-spline",
            geomean(fly_b),
            "geo-mean <= 0.67 (the paper's -33.53%)",
            geomean(fly_b) <= 0.67,
            f"the literal improved: geo-mean {geomean(fly_i):.2f}x "
            f"({min(fly_i, default=math.nan):.2f}-{max(fly_i, default=math.nan):.2f})",
        ),
        verdict(
            "1. A* expands each node once",
            total - distinct,
            "0 re-expansions",
            total == distinct,
            f"{total} expansions of {distinct} distinct cells",
        ),
    ]
    return table, out


# ------------------------------------------------------------------ target 2
def _movingai(
    name: str, family: str, n_queries: int, scale: int = 1
) -> list[tuple[str, str, GridMap, list[tuple[tuple[int, int], tuple[int, int]]]]]:
    from forestnav.maps.io import read_movingai, read_scen

    path = data_path("movingai", "maps", family, name)
    scen = data_path("movingai", "scenarios", family, name + ".scen")
    if not path.is_file() or not scen.is_file():
        return []
    grid = read_movingai(path)
    entries = sorted(read_scen(scen), key=lambda e: -e.optimal_length)[:n_queries]
    occ = grid.occupancy
    if scale > 1:
        occ = np.kron(occ, np.ones((scale, scale), bool))
    off = scale // 2
    qs = [
        (
            (e.start[0] * scale + off, e.start[1] * scale + off),
            (e.goal[0] * scale + off, e.goal[1] * scale + off),
        )
        for e in entries
    ]
    h, w = occ.shape
    label = f"{name.removesuffix('.map')}" + (f" x{scale}" if scale > 1 else "")
    return [(label, f"{w}x{h}", GridMap(occ), qs)]


def large_cases(quick: bool) -> list[tuple[str, str, str, GridMap, list[Any]]]:
    """(family, name, size, grid, queries) of target 2."""
    cases: list[tuple[str, str, str, GridMap, list[Any]]] = []
    nq = 1 if quick else 3
    for fam, name, kind in (
        ("random", "random512-10-0.map", "random 10%"),
        ("random", "random512-40-0.map", "random 40%"),
        ("rooms", "8room_000.map", "rooms"),
        ("mazes", "maze512-8-0.map", "maze w8"),
        ("mazes", "maze512-1-0.map", "maze w1"),
    ):
        for label, size, grid, qs in _movingai(name, fam, nq):
            cases.append((kind, label, size, grid, qs))
    sizes = [1024] if quick else [1024, 2048, 4096]
    for n in sizes:
        rm = random_map(n, ratio=0.1, seed=0, start=(0, 0), goal=(n - 1, n - 1))
        cases.append(("random 10%", f"random{n}-10", f"{n}x{n}", rm.grid, [(rm.start, rm.goal)]))
        if n <= 2048:
            rm = random_map(n, ratio=0.4, seed=0, start=(0, 0), goal=(n - 1, n - 1))
            cases.append(
                ("random 40%", f"random{n}-40", f"{n}x{n}", rm.grid, [(rm.start, rm.goal)])
            )
        for corridor in (8, 1) if n <= 1024 else (8,):
            c = maze_map(n, corridor, 0)
            cases.append((f"maze w{corridor}", c.name, c.size, GridMap(c.occ), [(c.start, c.goal)]))
        c = room_map(n, seed=0)
        cases.append(("rooms", c.name, c.size, GridMap(c.occ), [(c.start, c.goal)]))
    for name, fam, scale in (
        ("Berlin_0_256.map", "cities", 4),
        ("lak303d.map", "dao", 8),
        ("ht_chantry.map", "da2", 8),
        ("Berlin_0_256.map", "cities", 16),
    ):
        if quick and scale > 8:
            continue
        for label, size, grid, qs in _movingai(name, fam, 1 if quick else 2, scale):
            cases.append(("game", label, size, grid, qs))
    return cases


def target_large_maps(
    quick: bool, log: Callable[[str], None]
) -> tuple[str, list[Verdict], list[dict[str, Any]]]:
    rows, data = [], []
    for fam, name, size, grid, queries in large_cases(quick):
        n = max(grid.shape)
        repeats = 1 if quick else (5 if n <= 1024 else 3 if n <= 2048 else 2)
        for s, g in queries:
            t0 = time.perf_counter()
            res = compare(PlanningProblem(grid, s, g), ["astar", "improved_bounded"], repeats)
            a, b = res["astar"], res["improved_bounded"]
            ratio = b["median_s"] / a["median_s"]
            d = {
                "family": fam,
                "map": name,
                "size": size,
                "n": n,
                "start": s,
                "goal": g,
                "astar_s": a["median_s"],
                "bounded_s": b["median_s"],
                "ratio": ratio,
                "astar_expanded": a["expanded"],
                "bounded_expanded": b["expanded"],
                "astar_cost": a["cost"],
                "final_length": b["length"],
                "shorter": b["length"] <= a["cost"] + 1e-9,
                "free": b["free"],
                "stages": b["stages"],
                "raw_points": b["raw_points"],
            }
            data.append(d)
            rows.append(
                [
                    fam,
                    name,
                    size,
                    fmt(a["median_s"] * 1e3, 2),
                    fmt(b["median_s"] * 1e3, 2),
                    fmt(ratio, 2),
                    f"{a['expanded']}/{b['expanded']}",
                    "/".join(
                        fmt(b["stages"].get(k, 0.0) * 1e3, 2) for k in ("search", "prune", "smooth")
                    ),
                    fmt(b["length"] / a["cost"], 4),
                    "yes" if b["free"] else "NO",
                ]
            )
            log(f"  target 2: {name} {s}->{g}: {ratio:.2f}x ({time.perf_counter() - t0:.1f} s)")
    table = markdown_table(
        [
            "family",
            "map",
            "size",
            "astar ms",
            "bounded ms",
            "bounded / astar",
            "expanded A*/bounded",
            "bounded search/prune/smooth ms",
            "final / A* length",
            "free",
        ],
        rows,
    )
    ratios = [d["ratio"] for d in data]
    worst = max(data, key=lambda d: d["ratio"]) if data else None
    fams = sorted({d["family"] for d in data})
    per_fam = ", ".join(
        f"{f} {geomean([d['ratio'] for d in data if d['family'] == f]):.2f}x" for f in fams
    )
    out = [
        verdict(
            "2. improved_bounded <= 1.0x astar, 512^2-4096^2 maps (every query)",
            max(ratios, default=math.nan),
            "max <= 1.0",
            bool(ratios) and max(ratios) <= 1.0,
            f"{sum(r <= 1 for r in ratios)}/{len(ratios)} queries <= 1; geo-mean "
            f"{geomean(ratios):.2f}x; per family {per_fam}; worst {worst['map'] if worst else '-'}",
        ),
        verdict(
            "2. ... final path no longer than A*'s octile path, collision-free",
            sum(d["shorter"] and d["free"] for d in data),
            f"{len(data)}/{len(data)} queries",
            all(d["shorter"] and d["free"] for d in data),
        ),
    ]
    return table, out, data


# ------------------------------------------------------------------ target 3
def target_table2(quick: bool, log: Callable[[str], None]) -> tuple[str, list[Verdict]]:
    from forestnav.reproduce import reproduce

    with tempfile.TemporaryDirectory() as tmp:
        doc = reproduce(
            "table2",
            Path(tmp),
            quick=quick,
            repeats=3 if quick else 7,
            progress=False,
            log=lambda m: None,
        )["table2"]
    red = doc["reduction_pct"]["opt1+2+3"]
    ps = doc["per_size"]
    out = [
        verdict(
            "3. Table 2 opt1+2+3: nodes >= 45% fewer", red["nodes"], ">= 45", red["nodes"] >= 45
        ),
        verdict(
            "3. ... total turning angle >= 50% less",
            red["total_turning_angle"],
            ">= 50",
            red["total_turning_angle"] >= 50,
        ),
        verdict("3. ... length >= 6% shorter", red["length"], ">= 6", red["length"] >= 6),
        verdict("3. ... collisions", doc["collisions"], "0", doc["collisions"] == 0),
    ]
    for size in ("40", "50"):
        o, t = ps[size]["opt1"]["search_time"], ps[size]["traditional"]["search_time"]
        out.append(
            verdict(f"3. ... opt1 search time / A*'s at {size}x{size}", o / t, "<= 1.0", o <= t)
        )
    rows = []
    for stage, r in doc["reduction_pct"].items():
        rows.append(
            [
                stage,
                *(
                    fmt(r[k], 2)
                    for k in ("nodes", "search_time", "time", "length", "total_turning_angle")
                ),
            ]
        )
    table = markdown_table(
        ["stage (vs traditional A*, %)", "nodes", "search time", "time", "length", "turning angle"],
        rows,
    )
    return table, out


# ------------------------------------------------------------------ target 4
def target_pyastar2d(quick: bool, log: Callable[[str], None]) -> tuple[str, list[Verdict]]:
    import bench_astar as BA
    from common import Case

    peers = [p for p in BA.make_peers() if p.label in ("pyastar2d", "forestnav A* (cc)")]
    if not peers[0].installed():
        return "pyastar2d is not installed", [
            verdict("4. A* (cc) <= 1.0x pyastar2d", math.nan, "<= 1.0", False, "not run")
        ]
    cases = BA.make_cases(512, [0] if quick else [0, 1, 2], [1, 8])
    if not quick:
        cases += BA.make_cases(1024, [0, 1], [1, 8])
    for fam, name in (
        ("random", "random512-40-1.map"),
        ("rooms", "8room_000.map"),
        ("mazes", "maze512-1-0.map"),
        ("mazes", "maze512-8-0.map"),
    ):
        for label, _, grid, qs in _movingai(name, fam, 1):
            cases.append(Case(f"movingai {label}", f"movingai {label}", grid.occupancy, *qs[0]))
    rows = BA.bench(cases, peers, 3 if quick else 9, 1, False, log=lambda m: None)
    fams: dict[str, list[float]] = {}
    for r in rows:
        if r.library == "forestnav A* (cc)" and math.isfinite(r.ratio):
            fams.setdefault(f"{r.family} {r.size}", []).append(r.ratio)
    body = [[f, fmt(geomean(v), 2), fmt(max(v), 2), str(len(v))] for f, v in sorted(fams.items())]
    table = markdown_table(["family", "A* (cc) / pyastar2d, geo-mean", "max", "maps"], body)
    worst = max((max(v) for v in fams.values()), default=math.nan)
    return table, [
        verdict(
            "4. A* (cc) <= 1.0x pyastar2d on every 512^2/1024^2 family",
            worst,
            "max over maps <= 1.0",
            worst <= 1.0,
        )
    ]


# ------------------------------------------------------------------ target 5
def target_slope(data: list[dict[str, Any]]) -> tuple[str, list[Verdict]]:
    rows, slopes = [], []
    for fam in sorted({d["family"] for d in data}):
        pts = [d for d in data if d["family"] == fam and d["n"] >= 1024 and d["raw_points"] > 1]
        if len({d["n"] for d in pts}) < 2:
            continue
        x = np.log([d["raw_points"] for d in pts])
        post = [d["stages"].get("prune", 0) + d["stages"].get("smooth", 0) for d in pts]
        y = np.log(post)
        slope = float(np.polyfit(x, y, 1)[0]) if np.ptp(x) > 0 else math.nan
        slopes.append(slope)
        rows.append(
            [
                fam,
                ", ".join(
                    f"{d['raw_points']}:{t * 1e3:.2f}ms" for d, t in zip(pts, post, strict=True)
                ),
                fmt(slope, 2),
            ]
        )
    table = markdown_table(["family", "raw path points : prune+smooth", "log-log slope"], rows)
    worst = max(slopes, default=math.nan)
    return table, [
        verdict(
            "5. post-processing log-log slope in path length, 1024^2-4096^2",
            worst,
            "<= 1.2",
            worst <= 1.2,
            f"{len(slopes)} families",
        )
    ]


# ------------------------------------------------------------------ target 7
def small_queries_ms(rounds: int) -> dict[str, float]:
    """Milliseconds of one 2-cell query on a random 20% 2048^2 map, per planner (best of
    ``rounds`` rounds of 20): a search on the checker's workspace touches what it reaches,
    so this stays far below anything proportional to the map's 4 M cells."""
    from forestnav import GridChecker, plan

    m = random_map(2048, ratio=0.2, seed=0)
    ch = GridChecker(m.grid)
    free = np.argwhere(~m.grid.occupancy[:, :-1] & ~m.grid.occupancy[:, 1:])
    y, x = (int(v) for v in free[len(free) // 2])
    out = {}
    for planner in ("astar", "theta_star"):
        plan(ch, (x, y), (x + 1, y), planner)
        best = math.inf
        for _ in range(rounds):
            t0 = time.perf_counter()
            for _ in range(20):
                plan(ch, (x, y), (x + 1, y), planner)
            best = min(best, (time.perf_counter() - t0) / 20)
        out[planner] = best * 1e3
    return out


def plan_overhead_us(rounds: int) -> tuple[float, float]:
    """Microseconds of ``plan()`` over its compiled search call, and the call's own.

    A 2-cell A* query on an 8x8 map through a cached checker, against the same
    compiled entry called with the arguments ``plan()`` builds (its workspace
    taken once): the best of ``rounds`` rounds of 2,000 calls each, interleaved.
    """
    from forestnav import GridChecker, GridMap, plan
    from forestnav.planning import grid_search as gs
    from forestnav.planning.budget import time_budget
    from forestnav.planning.workspace import workspace

    ch = GridChecker(GridMap(np.zeros((8, 8), bool)))
    plan(ch, (0, 0), (1, 1), "astar")
    fr, setup, _, search, moves, _, _ = gs.prepared(ch, gs.AStarConfig(), gs.setup_astar)
    n = 2000
    best_plan = best_call = math.inf
    with workspace(ch) as ws, time_budget(None) as stop:
        args = (ws.g, fr.sy, fr.sz, fr.node((0, 0)), fr.node((1, 1)), *moves,
                ch.corner_cutting, setup.pp, False, 0, stop, gs._NO_RECORD)  # fmt: skip
        for _ in range(rounds):
            t0 = time.perf_counter()
            for _ in range(n):
                search(*args)
            best_call = min(best_call, (time.perf_counter() - t0) / n)
            t0 = time.perf_counter()
            for _ in range(n):
                plan(ch, (0, 0), (1, 1), "astar")
            best_plan = min(best_plan, (time.perf_counter() - t0) / n)
    return (best_plan - best_call) * 1e6, best_call * 1e6


def target_batch(quick: bool, log: Callable[[str], None]) -> tuple[str, list[Verdict]]:
    """Queries per second: plan_many against a loop over plan() and a loop over pyastar2d."""
    import importlib.util

    from forestnav import plan, plan_many
    from forestnav.maps.io import read_movingai, read_scen

    path = data_path("movingai", "maps", "random", "random512-10-0.map")
    scen = data_path("movingai", "scenarios", "random", "random512-10-0.map.scen")
    if not path.is_file() or not scen.is_file():
        return "Moving AI random512-10-0 missing", []
    grid = read_movingai(path)
    entries = read_scen(scen)[: 200 if quick else 2000]
    starts = np.array([e.start for e in entries])
    goals = np.array([e.goal for e in entries])
    n = len(entries)
    rows, out = [], []
    have_pa = importlib.util.find_spec("pyastar2d") is not None
    for planner in ("astar", "improved_bounded"):
        plan_many(grid, starts[:5], goals[:5], planner)  # warm-up
        t_batch, t_loop, t_pa = [], [], []
        for _ in range(2 if quick else 3):
            t0 = time.perf_counter()
            rs = plan_many(grid, starts, goals, planner)
            t_batch.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            for s, g in zip(starts, goals, strict=True):
                plan(grid, (int(s[0]), int(s[1])), (int(g[0]), int(g[1])), planner)
            t_loop.append(time.perf_counter() - t0)
            if have_pa and planner == "astar":
                import pyastar2d

                w = np.where(grid.occupancy, np.inf, 1.0).astype(np.float32)
                t0 = time.perf_counter()
                for s, g in zip(starts, goals, strict=True):
                    pyastar2d.astar_path(
                        w, (int(s[1]), int(s[0])), (int(g[1]), int(g[0])), allow_diagonal=True
                    )
                t_pa.append(time.perf_counter() - t0)
        ok = sum(r.ok for r in rs)
        qb, ql = n / statistics.median(t_batch), n / statistics.median(t_loop)
        qp = n / statistics.median(t_pa) if t_pa else math.nan
        rows.append(
            [
                planner,
                str(n),
                str(ok),
                fmt(qb, 0),
                fmt(ql, 0),
                fmt(qb / ql, 2),
                fmt(qp, 0),
                fmt(qb / qp, 2) if t_pa else "-",
            ]
        )
        if planner == "astar":
            out.append(
                verdict(
                    "7. plan_many queries/s over a loop of plan() (astar)",
                    qb / ql,
                    "> 1 (reported)",
                    qb > ql,
                )
            )
            if t_pa:
                out.append(
                    verdict(
                        "7. plan_many queries/s over a loop of pyastar2d (astar)",
                        qb / qp,
                        "reported",
                        True,
                        "pyastar2d cuts corners; forestnav does not",
                    )
                )
    small = small_queries_ms(5 if quick else 15)
    out.append(
        verdict(
            "7. a 2-cell query on a 2048^2 map costs what it reaches (ms: astar, theta_star)",
            max(small.values()),
            "reported",
            True,
            ", ".join(f"{k} {v:.3f} ms" for k, v in small.items()),
        )
    )
    over, kernel_us = plan_overhead_us(5 if quick else 15)
    out.append(
        verdict(
            "7. plan() overhead over the compiled call (astar, cached checker)",
            over,
            "<= 15 us",
            over <= 15.0,
            f"the compiled call itself {kernel_us:.1f} us (2-cell query on an 8x8 map)",
        )
    )
    table = markdown_table(
        [
            "planner",
            "queries",
            "solved",
            "plan_many q/s",
            "loop of plan() q/s",
            "ratio",
            "loop of pyastar2d q/s",
            "plan_many / pyastar2d",
        ],
        rows,
    )
    return f"Moving AI random512-10-0, its first {n} scenarios\n\n" + table, out


# ------------------------------------------------------------------ target 6
PROBE = """
import json, time
t0 = time.perf_counter()
import forestnav
from forestnav import plan
from forestnav.maps import random_map
from forestnav.planning import _kernel as K
from forestnav.postprocess import bspline, pruning
m = random_map(64, ratio=0.3, seed=0)
for p in ("astar", "improved", "improved_bounded"):
    plan(m.grid, m.start, m.goal, p)
misses = 0
for mod in (K, bspline, pruning):
    for v in vars(mod).values():
        st = getattr(v, "stats", None)
        if st is not None and hasattr(st, "cache_misses"):
            misses += sum(st.cache_misses.values())
for f in K._ENTRIES.values():
    misses += sum(f.stats.cache_misses.values())
print(json.dumps({"seconds": time.perf_counter() - t0, "compiled": misses}))
"""


#: the peer's whole job on the start-up map: load it, plan corner to corner, print
PEER_SCRIPT = """
import sys
import numpy as np
import pyastar2d
occ = np.load(sys.argv[1])
w = np.where(occ, np.inf, 1.0).astype(np.float32)
path = pyastar2d.astar_path(w, (0, 0), (occ.shape[0] - 1, occ.shape[1] - 1), allow_diagonal=True)
print(len(path))
"""


def target_startup(quick: bool, log: Callable[[str], None]) -> tuple[str, list[Verdict]]:
    exe = Path(sys.executable).with_name("forestnav")
    with tempfile.TemporaryDirectory() as tmp:
        mp = Path(tmp) / "small.npy"
        np.save(mp, random_map(64, ratio=0.3, seed=0).grid.occupancy)
        cmd = [
            str(exe),
            "plan",
            str(mp),
            "--start",
            "0,0",
            "--goal",
            "63,63",
            "--planner",
            "improved",
        ]
        peer = Path(tmp) / "peer.py"
        peer.write_text(PEER_SCRIPT)
        peer_cmd = [sys.executable, str(peer), str(mp)]
        # as on a user's machine: Python keeps the bytecode it compiles (an environment
        # that forbids it would time the compiling of every changed module)
        env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
        has_peer = subprocess.run(peer_cmd, capture_output=True, env=env).returncode == 0
        subprocess.run(cmd, check=True, capture_output=True, env=env)  # warm the OS caches
        times, peer_times = [], []
        for _ in range(3 if quick else 7):  # paired, interleaved whole-process runs
            t0 = time.perf_counter()
            subprocess.run(cmd, check=True, capture_output=True, env=env)
            times.append(time.perf_counter() - t0)
            if has_peer:
                t0 = time.perf_counter()
                subprocess.run(peer_cmd, check=True, capture_output=True, env=env)
                peer_times.append(time.perf_counter() - t0)
    probe = json.loads(
        subprocess.run(
            [sys.executable, "-c", PROBE], check=True, capture_output=True, text=True
        ).stdout
    )
    med = statistics.median(times)
    ratio = (
        statistics.median(t / u for t, u in zip(times, peer_times, strict=True))
        if peer_times
        else math.nan
    )
    table = markdown_table(
        ["measure", "value"],
        [
            ["warm `forestnav plan` (improved, 64x64 .npy), median s", fmt(med, 3)],
            [
                "a pyastar2d script doing the same job (load, plan, print), median s",
                fmt(statistics.median(peer_times), 3) if peer_times else "pyastar2d missing",
            ],
            ["paired ratio forestnav / pyastar2d script, median", fmt(ratio, 2)],
            ["first plans in a fresh process (import + 3 planners), s", fmt(probe["seconds"], 3)],
            ["kernels compiled in that process", str(probe["compiled"])],
        ],
    )
    return table, [
        verdict("6. warm forestnav plan on a small map", med, "<= 0.6 s", med <= 0.6),
        verdict(
            "6. warm forestnav plan <= 2x a pyastar2d script doing the same job",
            ratio,
            "paired median <= 2.0",
            ratio <= 2.0,
            "whole processes, interleaved",
        ),
        verdict(
            "6. first plan compiles nothing (cache built by make)",
            probe["compiled"],
            "0",
            probe["compiled"] == 0,
        ),
    ]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer maps, sizes and repeats")
    ap.add_argument("--only", default="1,2,3,4,5,6,7", help="targets to run (default all)")
    ap.add_argument("--json", help="write every number to this JSON file")
    args = ap.parse_args()
    only = {int(x) for x in args.only.split(",")}
    env = environment(["numpy", "numba", "pyastar2d"])
    print(f"# forestnav targets: Python {env['python']}, {env['cpu']}, {env['cpu_count']} CPUs")
    log = lambda m: print(m, file=sys.stderr, flush=True)  # noqa: E731
    verdicts: list[Verdict] = []
    doc: dict[str, Any] = {"environment": env}
    sections = []
    large: list[dict[str, Any]] = []
    t_all = time.perf_counter()
    if 1 in only:
        t, v = target_real_clouds(args.quick, log)
        sections.append(("1. improved vs astar on real-cloud maps (ms, medians)", t))
        verdicts += v
    if 2 in only or 5 in only:
        t, v, large = target_large_maps(args.quick, log)
        doc["large"] = large
        if 2 in only:
            sections.append(("2. improved_bounded vs astar on large maps (ms, medians)", t))
            verdicts += v
    if 3 in only:
        t, v = target_table2(args.quick, log)
        sections.append(("3. Table 2 reductions", t))
        verdicts += v
    if 4 in only:
        t, v = target_pyastar2d(args.quick, log)
        sections.append(("4. A* (cc) vs pyastar2d", t))
        verdicts += v
    if 5 in only:
        t, v = target_slope(large)
        sections.append(("5. post-processing against path length", t))
        verdicts += v
    if 6 in only:
        t, v = target_startup(args.quick, log)
        sections.append(("6. start-up", t))
        verdicts += v
    if 7 in only:
        t, v = target_batch(args.quick, log)
        sections.append(("7. many queries on one map", t))
        verdicts += v
    for title, table in sections:
        print(f"\n## {title}\n\n{table}")
    print("\n## Targets\n")
    print(
        markdown_table(
            ["target", "measured", "goal", "met", "note"],
            [
                [
                    v["target"],
                    fmt(float(v["measured"]), 3),
                    v["goal"],
                    "yes" if v["met"] else "**no**",
                    v["note"],
                ]
                for v in verdicts
            ],
        )
    )
    print(f"\n(total {time.perf_counter() - t_all:.0f} s)")
    if args.json:
        write_json(args.json, {**doc, "targets": verdicts})
    os.sys.stdout.flush()


if __name__ == "__main__":
    main()
