"""How A* and the improved_bounded pipeline scale with the map, from 256^2 to 8192^2 cells.

Per map side N and family, one child process builds the map, plans corner to corner
(one warm-up call, then ``--repeats`` timed calls) and reports the median wall time,
the expanded nodes, the time per expanded node of the search, the pipeline's stages
(search, pruning, smoothing) and the peak resident memory of the process (RSS after
building the map, and its peak after planning). Families:

* ``random 10%``: ``random_map(N, ratio=0.1, seed=0)``, start (0, 0), goal (N-1, N-1);
* ``plantation``: ``forest_map`` of N x N cells of 0.2 m, trees in rows turned by 20
  degrees (start and goal inset by 2% of the side, moved to the nearest free cell).

Run ``.venv/bin/python benchmarks/bench_scaling.py [--sizes 256 512 ...] [--plot FILE.png]``.
"""

from __future__ import annotations

import argparse
import json
import math
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import environment, fmt, markdown_table, write_json

PLANNERS = ["astar", "improved_bounded"]
FAMILIES = ["random 10%", "plantation"]


def _rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def child(family: str, n: int, planner: str, repeats: int) -> dict[str, Any]:
    """Runs in its own process: build, plan, measure."""
    import numpy as np

    from forestnav import PlanningProblem
    from forestnav.maps import forest_map, random_map
    from forestnav.registry import run_planner

    t0 = time.perf_counter()
    if family == "random 10%":
        rm = random_map(n, ratio=0.1, seed=0, start=(0, 0), goal=(n - 1, n - 1))
        grid, start, goal = rm.grid, rm.start, rm.goal
    else:
        grid = forest_map(
            width_m=n * 0.2, height_m=n * 0.2, layout="plantation", row_angle_deg=20.0, seed=0
        )
        free = np.argwhere(~grid.occupancy)
        inset = max(1, n // 50)

        def near(x: int, y: int) -> tuple[int, int]:
            i = int(np.argmin((free[:, 1] - x) ** 2 + (free[:, 0] - y) ** 2))
            return int(free[i, 1]), int(free[i, 0])

        start, goal = near(inset, inset), near(n - 1 - inset, n - 1 - inset)
    build_s = time.perf_counter() - t0
    problem = PlanningProblem(grid, start, goal)
    problem.checker  # noqa: B018 (built before the memory baseline)
    rss_map = _rss_mb()
    r = run_planner(problem, planner)  # warm-up: kernels loaded, workspace made
    times, stages = [], []
    for _ in range(repeats):
        t = time.perf_counter()
        r = run_planner(problem, planner)
        times.append(time.perf_counter() - t)
        stages.append(dict(r.stats.stage_times))
    st = {k: statistics.median(s.get(k, 0.0) for s in stages) for k in stages[0]}
    search = st.get("search", statistics.median(times))
    return {
        "family": family,
        "n": n,
        "planner": planner,
        "ok": r.ok,
        "build_s": build_s,
        "median_s": statistics.median(times),
        "stages": st,
        "expanded": r.stats.expanded,
        "ns_per_expanded": 1e9 * search / max(1, r.stats.expanded),
        "raw_points": len(r.stages.get("raw", r.path)),
        "rss_map_mb": rss_map,
        "rss_peak_mb": _rss_mb(),
    }


def run_child(family: str, n: int, planner: str, repeats: int) -> dict[str, Any]:
    cmd = [sys.executable, __file__, "--child", family, str(n), planner, str(repeats)]
    out = subprocess.run(cmd, capture_output=True, text=True)
    if out.returncode != 0:
        return {
            "family": family,
            "n": n,
            "planner": planner,
            "ok": False,
            "error": (out.stderr.strip().splitlines() or ["?"])[-1],
        }
    return json.loads(out.stdout)


def plot(rows: list[dict[str, Any]], path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    for fam, ls in zip(FAMILIES, ("-", "--"), strict=True):
        for planner, marker in zip(PLANNERS, ("o", "s"), strict=True):
            rs = sorted(
                [r for r in rows if r["family"] == fam and r["planner"] == planner and r.get("ok")],
                key=lambda r: r["n"],
            )
            if not rs:
                continue
            ns = [r["n"] for r in rs]
            label = f"{planner}, {fam}"
            axes[0].loglog(ns, [r["median_s"] * 1e3 for r in rs], marker=marker, ls=ls, label=label)
            axes[1].semilogx(
                ns, [r["ns_per_expanded"] for r in rs], marker=marker, ls=ls, label=label
            )
            axes[2].loglog(ns, [r["rss_peak_mb"] for r in rs], marker=marker, ls=ls, label=label)
    axes[0].set_ylabel("median time per query (ms)")
    axes[1].set_ylabel("search time per expanded node (ns)")
    axes[2].set_ylabel("peak RSS of the process (MB)")
    sizes = sorted({r["n"] for r in rows if r.get("ok")})
    for ax in axes:
        ax.set_xlabel("map side N (cells)")
        ax.set_xscale("log", base=2)
        ax.set_xticks(sizes, [str(v) for v in sizes])
        ax.minorticks_off()
        ax.grid(alpha=0.3, which="major")
    axes[0].legend(fontsize=7)
    fig.suptitle("forestnav scaling, corner-to-corner queries (one process per point)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main() -> None:
    if len(sys.argv) > 1 and sys.argv[1] == "--child":
        fam, n, planner, repeats = sys.argv[2], int(sys.argv[3]), sys.argv[4], int(sys.argv[5])
        print(json.dumps(child(fam, n, planner, repeats)))
        return
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[256, 512, 1024, 2048, 4096, 8192])
    ap.add_argument("--repeats", type=int, default=5, help="timed calls per point (default 5)")
    ap.add_argument("--quick", action="store_true", help="sizes 256 512 1024, 3 repeats")
    ap.add_argument("--plot", help="write the figure to this PNG file")
    ap.add_argument("--json", help="write the rows to this JSON file")
    args = ap.parse_args()
    sizes = [256, 512, 1024] if args.quick else args.sizes
    repeats = 3 if args.quick else args.repeats
    env = environment(["numpy", "numba"])
    print(f"# forestnav scaling: Python {env['python']}, {env['cpu']}, {env['cpu_count']} CPUs")
    rows = []
    for fam in FAMILIES:
        for n in sizes:
            for planner in PLANNERS:
                t0 = time.perf_counter()
                r = run_child(fam, n, planner, repeats if n <= 2048 else max(1, repeats // 2))
                rows.append(r)
                print(f"  {fam} {n} {planner}: {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    body = []
    for r in rows:
        if not r.get("ok"):
            body.append(
                [r["family"], str(r["n"]), r["planner"], *["-"] * 9, r.get("error", "no path")]
            )
            continue
        st = r["stages"]
        body.append(
            [
                r["family"],
                str(r["n"]),
                r["planner"],
                fmt(r["median_s"] * 1e3, 2),
                str(r["expanded"]),
                fmt(r["ns_per_expanded"], 1),
                fmt(st.get("search", r["median_s"]) * 1e3, 2),
                fmt(st.get("prune", math.nan) * 1e3, 2),
                fmt(st.get("smooth", math.nan) * 1e3, 2),
                str(r["raw_points"]),
                fmt(r["rss_map_mb"], 0),
                fmt(r["rss_peak_mb"], 0),
                "",
            ]
        )
    print()
    print(
        markdown_table(
            [
                "family",
                "N",
                "planner",
                "median ms",
                "expanded",
                "ns / expanded",
                "search ms",
                "prune ms",
                "smooth ms",
                "raw points",
                "RSS map MB",
                "RSS peak MB",
                "note",
            ],
            body,
        )
    )
    for fam in FAMILIES:
        a = {
            r["n"]: r
            for r in rows
            if r["family"] == fam and r["planner"] == "astar" and r.get("ok")
        }
        b = {
            r["n"]: r
            for r in rows
            if r["family"] == fam and r["planner"] == "improved_bounded" and r.get("ok")
        }
        ratios = [f"{n}: {b[n]['median_s'] / a[n]['median_s']:.2f}x" for n in sorted(a) if n in b]
        print(f"\nimproved_bounded / astar, {fam}: " + ", ".join(ratios))
    if args.plot:
        plot(rows, args.plot)
        print(f"\nplot: {args.plot}")
    if args.json:
        write_json(args.json, {"environment": env, "rows": rows})


if __name__ == "__main__":
    main()
