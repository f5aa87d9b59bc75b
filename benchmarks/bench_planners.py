"""Every registered planner on the paper's random grids, and the pipeline's per-query time.

Part 1: on seeded random N x N maps with 40% obstacles (N = 20, 30, 40, 50; start
top-left, goal bottom-right), the mean nodes expanded, time (median of repeats per
query, then the mean), turning points, length and total turning angle of each
planner, with the success rate.

Part 2: the ``improved`` pipeline (search + pruning + smoothing) per query on a
246 x 200 forest-like map (``forest_map``, 0.2 m cells): median time over random
start/goal pairs, with and without a 0.3 m clearance margin, and the split by stage.

Run: ``.venv/bin/python benchmarks/bench_planners.py [--maps 30] [--repeats 5] [--quick]``.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import environment, fmt, markdown_table, write_json
from forestnav import PlanningProblem
from forestnav.collision import path_is_free
from forestnav.maps import forest_map, random_map
from forestnav.metrics import path_metrics
from forestnav.registry import run_planner

PLANNERS = ["astar", "weighted_astar", "improved_astar", "improved", "theta_star", "rrt", "apf"]


def part1(maps: int, repeats: int) -> tuple[list[list[str]], dict]:
    rows = []
    data: dict = {}
    for size in (20, 30, 40, 50):
        for planner in PLANNERS:
            acc: dict[str, list[float]] = {
                k: [] for k in ("nodes", "time", "tp", "length", "angle")
            }
            ok = collisions = 0
            for seed in range(maps):
                rm = random_map(size, ratio=0.4, seed=seed)
                prob = PlanningProblem(rm.grid, rm.start, rm.goal)
                times = []
                for _ in range(repeats):
                    r = run_planner(prob, planner, **({"seed": seed} if planner == "rrt" else {}))
                    times.append(r.stats.time_s)
                if not r.ok:
                    continue
                ok += 1
                collisions += not path_is_free(rm.grid, r.path)
                m = path_metrics(rm.grid, r.path, r)
                acc["nodes"].append(r.stats.expanded)
                acc["time"].append(statistics.median(times))
                acc["tp"].append(m["turning_points"])
                acc["length"].append(m["length"])
                acc["angle"].append(m["total_turning_angle_deg"])
            mean = {k: statistics.fmean(v) if v else math.nan for k, v in acc.items()}
            data[f"{size}/{planner}"] = {**mean, "success": ok / maps, "collisions": collisions}
            rows.append(
                [
                    f"{size}x{size}",
                    planner,
                    f"{ok}/{maps}",
                    fmt(mean["nodes"], 1),
                    fmt(mean["time"] * 1e3, 3),
                    fmt(mean["tp"], 1),
                    fmt(mean["length"], 2),
                    fmt(mean["angle"], 1),
                    str(collisions),
                ]
            )
    return rows, data


def part2(queries: int, repeats: int) -> tuple[list[list[str]], dict]:
    grid = forest_map(seed=0)
    free = np.argwhere(~grid.inflate(0.3).occupancy)
    rng = np.random.default_rng(0)
    pairs = []
    while len(pairs) < queries:
        a, b = free[rng.integers(len(free), size=2)]
        if math.dist(a, b) > 100:
            pairs.append(((int(a[1]), int(a[0])), (int(b[1]), int(b[0]))))
    rows = []
    data = {}
    run_planner(PlanningProblem(grid, *pairs[0]), "improved")  # load the compiled kernels
    for clearance in (0.0, 0.3):
        tot, st = [], {"search": [], "prune": [], "smooth": []}
        for s, g in pairs:
            prob = PlanningProblem(grid, s, g)
            best = math.inf
            stages = {}
            for _ in range(repeats):
                t0 = time.perf_counter()
                r = run_planner(prob, "improved", clearance_m=clearance)
                t = time.perf_counter() - t0
                if t < best:
                    best, stages = t, dict(r.stats.stage_times)
            tot.append(best)
            for k in st:
                st[k].append(stages.get(k, 0.0))
        med = statistics.median(tot)
        data[f"clearance_{clearance}"] = {
            "median_s": med,
            **{k: statistics.median(v) for k, v in st.items()},
        }
        rows.append(
            [
                f"{clearance:g} m",
                str(queries),
                fmt(med * 1e3, 3),
                *(fmt(statistics.median(v) * 1e3, 3) for v in st.values()),
                "yes" if med < 2e-3 else "no",
            ]
        )
    return rows, data


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--maps", type=int, default=30, help="maps per size (default 30)")
    ap.add_argument("--queries", type=int, default=50, help="forest-map queries (default 50)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="3 maps, 10 queries")
    ap.add_argument("--json", help="write the numbers to this JSON file")
    args = ap.parse_args()
    maps, queries = (3, 10) if args.quick else (args.maps, args.queries)
    env = environment(["numpy", "numba"])
    print(f"# forestnav planners: {env['python']}, {env['cpu']}")
    rows1, d1 = part1(maps, args.repeats)
    print(
        f"\n## Random 40% maps, {maps} seeds per size (means; time = median of "
        f"{args.repeats} repeats per query)\n"
    )
    print(
        markdown_table(
            [
                "map",
                "planner",
                "success",
                "nodes",
                "time (ms)",
                "turning pts",
                "length",
                "turning (deg)",
                "collisions",
            ],
            rows1,
        )
    )
    rows2, d2 = part2(queries, args.repeats)
    print(
        f"\n## improved pipeline per query on a 246x200 forest-like map "
        f"({queries} random pairs > 100 cells apart; best of {args.repeats} per query, "
        "then the median)\n"
    )
    print(
        markdown_table(
            ["clearance", "queries", "median (ms)", "search", "prune", "smooth", "< 2 ms"], rows2
        )
    )
    if args.json:
        write_json(args.json, {"environment": env, "random": d1, "forest": d2})


if __name__ == "__main__":
    main()
