"""Planning in 3D voxel maps: optimality, speed against 2D, the large map, and the peers.

Four parts, one run:

1. **Optimality.** forestnav's 3D A* and Dijkstra against scipy's csgraph
   Dijkstra on the same graph (the move set of the climb limit, each move allowed
   only with its box free), built here by array shifts, independently of the
   kernel: seeded random maps (sizes 6-16, 10-40% blocked, climb limits 90, 40
   and 30 degrees) and queries on the real TreeLS plantation map.
2. **Time per expanded node, 2D versus 3D.** A* and Dijkstra on a 1024 x 1024
   grid and a 128 x 128 x 64 voxel map (both about 1M cells, same density, a
   query across each), the runs interleaved round-robin; medians of the repeats.
3. **The 256 x 256 x 64 map.** A seeded synthetic forest
   (:func:`forestnav.maps.generate3d.forest_voxel_map`, 0.1 m voxels), the
   ``improved_bounded`` pipeline from one corner to the other: in a fresh process
   (compiled code loaded from numba's cache, the checker built, the plan) and warm
   (median of repeats), with the memory per voxel.
4. **Peers on the same voxel maps.** The three shared clouds ingested in 3D
   (``ingest --3d`` at 0.2 m, inflated by 0.2 m) and a synthetic forest; per
   query forestnav's A*, ``improved_bounded`` and Theta*, python-motion-planning's
   3D A* (its ``strict_collision`` rule is the bounding-box rule, so it searches
   the same graph) and OMPL's RRT* (1 s budget, states valid when their nearest
   voxel is free, motions checked every half voxel). Every path is re-checked
   with forestnav's exact walker: ``collisions`` counts the segments it refuses.

Run: ``.venv/bin/python benchmarks/bench_3d.py [--quick] [--json out.json]``.
"""

from __future__ import annotations

import argparse
import math
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import environment, fmt, markdown_table, write_json
from forestnav import GridMap, plan
from forestnav.collision.checker import GridChecker
from forestnav.collision.voxel import VoxelChecker
from forestnav.fileio import data_path
from forestnav.geometry import path_length
from forestnav.maps.generate3d import forest_voxel_map, free_voxel_near
from forestnav.maps.voxel import VoxelMap
from forestnav.planning import _kernel as K3
from forestnav.planning.grid_search import plan_astar, plan_dijkstra
from forestnav.planning.grid_search import plan_astar as plan_astar3d
from forestnav.planning.grid_search import plan_dijkstra as plan_dijkstra3d
from forestnav.planning.problem import PlanningProblem
from forestnav.planning.problem import PlanningProblem as VoxelProblem
from forestnav.planning.workspace import held_bytes
from forestnav.pointcloud.ingest import IngestConfig
from forestnav.pointcloud.voxelmap import ingest_voxels

CLOUDS = ("treeiso_LPine1_demo.laz", "TreeLS_square.laz", "spanner_MLSSparseCloud.laz")


# ------------------------------------------------------------------ oracle
def graph_of(blocked: np.ndarray, table: K3.MoveTable) -> Any:
    """CSR graph of a move set on a ``[z, y, x]`` map, by array shifts (no loop over voxels)."""
    nz, ny, nx = blocked.shape
    p = K3.PAD
    free = np.pad(~blocked, p, constant_values=False)
    idx = np.arange(blocked.size).reshape(blocked.shape)
    core = (slice(p, p + nz), slice(p, p + ny), slice(p, p + nx))

    def shifted(dx: int, dy: int, dz: int) -> np.ndarray:
        return free[p + dz : p + dz + nz, p + dy : p + dy + ny, p + dx : p + dx + nx]

    rows, cols, w = [], [], []
    for i in range(table.size):
        dx, dy, dz = int(table.dx[i]), int(table.dy[i]), int(table.dz[i])
        ok = free[core] & shifted(dx, dy, dz)
        for q in range(table.box_start[i], table.box_start[i + 1]):
            ok &= shifted(int(table.box_dx[q]), int(table.box_dy[q]), int(table.box_dz[q]))
        src = idx[ok]
        zz, yy, xx = np.nonzero(ok)
        rows.append(src)
        cols.append(((zz + dz) * ny + yy + dy) * nx + xx + dx)
        w.append(np.full(src.size, table.cost[i]))
    n = blocked.size
    return coo_matrix(
        (np.concatenate(w), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)
    ).tocsr()


def optimality(quick: bool) -> tuple[list[list[str]], dict[str, Any]]:
    rng = np.random.default_rng(2024)
    counts: dict[str, dict[str, int]] = {}
    n_maps = 12 if quick else 60
    for limit in (90.0, 40.0, 30.0):
        c = counts.setdefault(
            f"random, climb <= {limit:g} deg",
            {"queries": 0, "equal": 0, "no path both": 0, "mismatch": 0},
        )
        table = K3.move_table(26, limit)
        for m in range(n_maps):
            n = int(rng.integers(6, 17))
            occ = rng.random((max(3, n // 2), n, n)) < [0.1, 0.25, 0.4][m % 3]
            free = np.argwhere(~occ)
            if len(free) < 2:
                continue
            ch = VoxelChecker(VoxelMap(occ), max_climb_deg=limit)
            graph = graph_of(ch.occupancy, table)
            for _ in range(3):
                a, b = free[rng.choice(len(free), 2, replace=False)]
                s, g = (int(a[2]), int(a[1]), int(a[0])), (int(b[2]), int(b[1]), int(b[0]))
                want = float(
                    dijkstra(
                        graph, indices=int((a[0] * occ.shape[1] + a[1]) * occ.shape[2] + a[2])
                    )[(b[0] * occ.shape[1] + b[1]) * occ.shape[2] + b[2]]
                )
                for fn in (plan_astar3d, plan_dijkstra3d):
                    r = fn(VoxelProblem(ch, s, g))
                    c["queries"] += 1
                    if math.isinf(want) and not r.ok:
                        c["no path both"] += 1
                    elif r.ok and abs(r.stats.cost - want) <= 1e-9 * max(1.0, want):
                        c["equal"] += 1
                    else:
                        c["mismatch"] += 1
    real = data_path("forest", "TreeLS_square.laz")
    if real.is_file():
        vm = ingest_voxels(real, IngestConfig(band_m=(0.5, 6.0), cell_m=0.2, inflate_m=0.2)).vmap
        c = counts.setdefault(
            f"TreeLS_square 3D {vm.nx}x{vm.ny}x{vm.nz}",
            {"queries": 0, "equal": 0, "no path both": 0, "mismatch": 0},
        )
        ch = VoxelChecker(vm)
        graph = graph_of(ch.occupancy, K3.move_table(26, 90.0))
        free = np.argwhere(~ch.occupancy)
        for _ in range(2 if quick else 6):
            a, b = free[rng.choice(len(free), 2, replace=False)]
            s, g = (int(a[2]), int(a[1]), int(a[0])), (int(b[2]), int(b[1]), int(b[0]))
            dist = dijkstra(graph, indices=int((a[0] * vm.ny + a[1]) * vm.nx + a[2]))
            want = float(dist[(b[0] * vm.ny + b[1]) * vm.nx + b[2]])
            r = plan_astar3d(VoxelProblem(ch, s, g))
            c["queries"] += 1
            if math.isinf(want) and not r.ok:
                c["no path both"] += 1
            elif r.ok and abs(r.stats.cost - want) <= 1e-9 * max(1.0, want):
                c["equal"] += 1
            else:
                c["mismatch"] += 1
    rows = [
        [k, v["queries"], v["equal"], v["no path both"], v["mismatch"]] for k, v in counts.items()
    ]
    return rows, counts


# ------------------------------------------------------------ per node
def per_node(quick: bool, repeats: int) -> tuple[list[list[str]], dict[str, Any]]:
    rng = np.random.default_rng(7)
    rows, data = [], {}
    sizes = [(512, (64, 64, 64))] if quick else [(512, (64, 64, 64)), (1024, (64, 128, 128))]
    for (n2, n3), density in ((s, d) for s in sizes for d in (0.1, 0.2)):
        occ2 = rng.random((n2, n2)) < density
        occ3 = rng.random(n3) < density
        ch2 = GridChecker(GridMap(occ2))
        ch3 = VoxelChecker(VoxelMap(occ3))
        # a query across each map, inside its largest free region
        lab2 = ch2.components()
        big2 = np.argmax(np.bincount(lab2.ravel())[1:]) + 1
        f2 = np.argwhere(lab2 == big2)
        s2 = tuple(int(v) for v in f2[np.argmin(f2.sum(axis=1))][::-1])
        g2 = tuple(int(v) for v in f2[np.argmax(f2.sum(axis=1))][::-1])
        lab3 = ch3.components()
        big3 = np.argmax(np.bincount(lab3.ravel())[1:]) + 1
        s3 = free_voxel_near(lab3 == big3, (0, 0, 0))
        g3 = free_voxel_near(lab3 == big3, (n3[2] - 1, n3[1] - 1, n3[0] - 1))
        p2, p3 = PlanningProblem(ch2, s2, g2), VoxelProblem(ch3, s3, g3)
        runs = {
            "A* 2D": (plan_astar, p2),
            "A* 3D": (plan_astar3d, p3),
            "Dijkstra 2D": (plan_dijkstra, p2),
            "Dijkstra 3D": (plan_dijkstra3d, p3),
        }
        for f, p in runs.values():
            f(p)
        ns: dict[str, list[float]] = {k: [] for k in runs}
        expanded = {}
        for _ in range(repeats):
            for k, (f, p) in runs.items():
                r = f(p)
                ns[k].append(1e9 * r.stats.time_s / r.stats.expanded)
                expanded[k] = r.stats.expanded
        med = {k: statistics.median(v) for k, v in ns.items()}
        for algo in ("A*", "Dijkstra"):
            a, b = med[f"{algo} 2D"], med[f"{algo} 3D"]
            rows.append([
                f"{n2}x{n2} / {n3[2]}x{n3[1]}x{n3[0]}", f"{density:.0%}", algo,
                expanded[f"{algo} 2D"], fmt(a, 1),
                expanded[f"{algo} 3D"], fmt(b, 1), fmt(b / a, 2),
            ])  # fmt: skip
            data[f"{algo} {n2} {density}"] = {
                "ns_2d": a,
                "ns_3d": b,
                "ratio": b / a,
                "expanded": expanded,
            }
    return rows, data


# -------------------------------------------------------------- big map
_COLD = """
import json, time
t0 = time.perf_counter()
from forestnav import plan
from forestnav.maps.generate3d import forest_voxel_map, free_voxel_near
vm = forest_voxel_map((256, 256, 64), resolution=0.1, seed=0)
free = ~vm.occupancy
s, g = free_voxel_near(free, (0, 0, 0)), free_voxel_near(free, (255, 255, 63))
t1 = time.perf_counter()
r = plan(vm, s, g, "improved_bounded")
t2 = time.perf_counter()
print(json.dumps({"import_and_map_s": t1 - t0, "plan_s": t2 - t1, "status": r.status.value}))
"""


def rss_bytes() -> int:
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * resource.getpagesize()


def big_map(repeats: int) -> tuple[list[list[str]], dict[str, Any]]:
    import json

    cold = json.loads(
        subprocess.run(
            [sys.executable, "-c", _COLD], capture_output=True, text=True, check=True
        ).stdout
    )
    vm = forest_voxel_map((256, 256, 64), resolution=0.1, seed=0)
    free = ~vm.occupancy
    s, g = free_voxel_near(free, (0, 0, 0)), free_voxel_near(free, (255, 255, 63))
    before = rss_bytes()
    ch = VoxelChecker.for_map(vm, max_climb_deg=30.0)
    first = plan(vm, s, g, "improved_bounded")
    after_first = rss_bytes()
    times = [plan(vm, s, g, "improved_bounded").stats.time_s for _ in range(repeats)]
    r = plan(vm, s, g, "improved_bounded")
    n = vm.occupancy.size
    persistent = vm.occupancy.nbytes + ch.occupancy.nbytes * (ch.occupancy is not vm.occupancy)
    persistent += held_bytes(ch)
    astar = plan(vm, s, g, "astar")
    data = {
        "cold_process": cold,
        "first_call_s": first.stats.time_s,
        "warm_median_s": statistics.median(times),
        "stage_times": r.stats.stage_times,
        "expanded": r.stats.expanded,
        "length_voxels": path_length(r.path),
        "astar_cost": astar.stats.cost,
        "astar_expanded": astar.stats.expanded,
        "obstacle_fraction": vm.obstacle_ratio,
        "persistent_bytes_per_voxel": persistent / n,
        "rss_growth_bytes_per_voxel": (after_first - before) / n,
        "start": s,
        "goal": g,
    }
    rows = [
        [
            "fresh process (numba cache loaded, map built, checker, plan)",
            fmt(cold["plan_s"] * 1e3, 1),
        ],
        [
            "first call in a warm process (checker + workspace built)",
            fmt(first.stats.time_s * 1e3, 1),
        ],
        [f"warm, median of {repeats}", fmt(data["warm_median_s"] * 1e3, 2)],
    ]
    return rows, data


# ---------------------------------------------------------------- peers
def _pmp_run(ch: VoxelChecker, s: tuple[int, int, int], g: tuple[int, int, int]) -> dict[str, Any]:
    from python_motion_planning.common import TYPES, Grid
    from python_motion_planning.path_planner.graph_search.a_star import AStar

    nz, ny, nx = ch.occupancy.shape
    tm = np.where(np.transpose(ch.occupancy, (2, 1, 0)), TYPES.OBSTACLE, TYPES.FREE).astype(np.int8)
    grid = Grid(
        bounds=[[0, nx], [0, ny], [0, nz]], resolution=1.0, type_map=tm, strict_collision=True
    )
    planner = AStar(map_=grid, start=s, goal=g)
    t0 = time.perf_counter()
    path, info = planner.plan()
    t = time.perf_counter() - t0
    if not info.get("success"):
        return {"time_s": t, "ok": False}
    return {
        "time_s": t,
        "ok": True,
        "path": np.asarray(path, float),
        "expanded": len(info["expand"]),
    }


def _ompl_run(
    ch: VoxelChecker, s: tuple[int, int, int], g: tuple[int, int, int], budget: float, seed: int
) -> dict[str, Any]:
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    ou.setLogLevel(ou.LOG_NONE)
    ou.RNG.setSeed(seed)
    occ = ch.occupancy
    nz, ny, nx = occ.shape
    space = ob.RealVectorStateSpace(3)
    bounds = ob.RealVectorBounds(3)
    for i, hi in enumerate((nx - 1, ny - 1, nz - 1)):
        bounds.setLow(i, 0.0)
        bounds.setHigh(i, float(hi))
    space.setBounds(bounds)
    ss = og.SimpleSetup(space)

    def valid(state: Any) -> bool:
        x, y, z = int(state[0] + 0.5), int(state[1] + 0.5), int(state[2] + 0.5)
        return not occ[z, y, x]

    ss.setStateValidityChecker(valid)
    a, b = space.allocState(), space.allocState()
    for i in range(3):
        a[i], b[i] = float(s[i]), float(g[i])
    ss.setStartAndGoalStates(a, b)
    si = ss.getSpaceInformation()
    si.setStateValidityCheckingResolution(0.5 / space.getMaximumExtent())
    ss.setPlanner(og.RRTstar(si))
    ss.getProblemDefinition().setOptimizationObjective(ob.PathLengthOptimizationObjective(si))
    t0 = time.perf_counter()
    solved = ss.solve(budget)
    t = time.perf_counter() - t0
    if not ss.haveExactSolutionPath():
        return {"time_s": t, "ok": False, "status": str(solved)}
    path = ss.getSolutionPath()
    pts = np.array([[path.getState(i)[j] for j in range(3)] for i in range(path.getStateCount())])
    return {"time_s": t, "ok": True, "path": pts}


def peer_maps(quick: bool) -> list[tuple[str, VoxelMap]]:
    out = []
    for name in CLOUDS[:1] if quick else CLOUDS:
        p = data_path("forest", name)
        if p.is_file():
            cfg = IngestConfig(band_m=(0.5, 6.0), cell_m=0.2, inflate_m=0.2)
            out.append((name.removesuffix(".laz"), ingest_voxels(p, cfg).vmap))
    out.append(
        ("synthetic forest 96x96x32", forest_voxel_map((96, 96, 32), resolution=0.2, seed=3))
    )
    return out


def peers(quick: bool, budget: float) -> tuple[list[list[str]], dict[str, Any]]:
    rows, data = [], {}
    for name, vm in peer_maps(quick):
        ch = VoxelChecker(vm)
        lab = ch.components()
        big = lab == np.argmax(np.bincount(lab.ravel())[1:]) + 1
        r = vm.resolution
        z1 = min(vm.nz - 1, vm.layer_of(1.0))
        z3 = min(vm.nz - 1, vm.layer_of(3.0))
        queries = [
            (free_voxel_near(big, (0, 0, z1)), free_voxel_near(big, (vm.nx - 1, vm.ny - 1, z3))),
            (free_voxel_near(big, (vm.nx - 1, 0, z3)), free_voxel_near(big, (0, vm.ny - 1, z1))),
        ]
        for qi, (s, g) in enumerate(queries[:1] if quick else queries):
            results: dict[str, dict[str, Any]] = {}
            for planner in ("astar", "improved_bounded", "theta_star"):
                plan(ch, s, g, planner)  # warm-up
                ts = []
                for _ in range(3):
                    res = plan(ch, s, g, planner)
                    ts.append(res.stats.time_s)
                results[f"forestnav {planner}"] = {
                    "time_s": statistics.median(ts), "ok": res.ok, "path": res.path,
                    "expanded": res.stats.expanded,
                }  # fmt: skip
            results["python-motion-planning AStar (3D)"] = _pmp_run(ch, s, g)
            try:
                results[f"OMPL RRT* ({budget:g} s)"] = _ompl_run(ch, s, g, budget, seed=qi + 1)
            except ImportError:
                pass
            ref = results["forestnav astar"]
            for peer, res in results.items():
                if not res.get("ok"):
                    rows.append(
                        [name, qi, peer, fmt(res["time_s"] * 1e3, 1), "-", "-", "-", "failed"]
                    )
                    continue
                p = res["path"]
                bad = int((~ch.segments_are_free(p[:-1], p[1:])).sum()) if len(p) > 1 else 0
                length = path_length(p)
                rows.append([
                    name, qi, peer, fmt(res["time_s"] * 1e3, 1),
                    fmt(res["time_s"] / ref["time_s"], 1), fmt(length * r, 2),
                    fmt(length / path_length(ref["path"]), 3), bad,
                ])  # fmt: skip
                data[f"{name}/{qi}/{peer}"] = {
                    "time_s": res["time_s"], "length_m": length * r, "collisions": bad,
                    "expanded": res.get("expanded"),
                }  # fmt: skip
    return rows, data


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="smaller maps, fewer repeats")
    ap.add_argument("--repeats", type=int, default=7, help="timed repeats (medians)")
    ap.add_argument("--budget", type=float, default=1.0, help="OMPL RRT* time budget, seconds")
    ap.add_argument("--json", metavar="FILE", help="also write every number as JSON")
    args = ap.parse_args(argv)
    repeats = 3 if args.quick else args.repeats
    out: dict[str, Any] = {
        "environment": environment(
            ["forestnav", "numpy", "numba", "scipy", "python-motion-planning", "ompl"]
        )
    }
    t0 = time.perf_counter()
    rows, out["optimality"] = optimality(args.quick)
    print("## Optimality: 3D A* and Dijkstra against scipy csgraph Dijkstra on the same graph\n")
    print(markdown_table(["maps", "queries", "equal cost", "no path (both)", "mismatch"], rows))
    rows, out["per_node"] = per_node(args.quick, repeats)
    print("\n## Time per expanded node, 2D grid versus 3D voxel map (medians, interleaved)\n")
    print(
        markdown_table(
            [
                "2D / 3D map",
                "blocked",
                "search",
                "2D expanded",
                "2D ns/node",
                "3D expanded",
                "3D ns/node",
                "3D / 2D",
            ],
            rows,
        )
    )
    rows, out["big"] = big_map(repeats)
    b = out["big"]
    print("\n## 256 x 256 x 64 synthetic forest, corner to corner, improved_bounded\n")
    print(markdown_table(["run", "ms"], rows))
    print(
        f"\n{b['expanded']} nodes expanded (A*: {b['astar_expanded']}), "
        f"{100 * b['obstacle_fraction']:.1f}% blocked; memory per voxel: "
        f"{b['persistent_bytes_per_voxel']:.1f} bytes kept (map, checker, padded cost "
        f"template and one workspace), resident growth of the first call "
        f"{b['rss_growth_bytes_per_voxel']:.1f} bytes per voxel"
    )
    rows, out["peers"] = peers(args.quick, args.budget)
    print("\n## Peers on the same voxel maps (paths re-checked with forestnav's exact walker)\n")
    print(
        markdown_table(
            ["map", "query", "planner", "ms", "vs A*", "length (m)", "length / A*", "collisions"],
            rows,
        )
    )
    print(f"\ntotal {time.perf_counter() - t0:.0f} s")
    if args.json:
        write_json(args.json, out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
