"""Compile and cache every compiled kernel once: ``python -m forestnav._warmup``.

numba compiles a kernel the first time it is called and caches the machine
code beside the source, so the first plan in a new installation would pay
several seconds per kernel. ``make`` runs this module right after installing,
so that the first ``forestnav plan`` loads cached code instead. It plans tiny
problems with every planner, the batch loop and the post-processing stages,
and reports how long it took.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable

import numpy as np

from forestnav import GridChecker, GridMap, plan, plan_many
from forestnav.maps.voxel import VoxelMap
from forestnav.registry import REGISTRY, planner_names


def _steps() -> list[tuple[str, Callable[[], object]]]:
    """The warm-up in order: what ``make demo`` (``reproduce all``) uses first."""
    occ = np.zeros((12, 12), bool)
    occ[2:10, 6] = True
    grid = GridMap(occ)
    vox = np.zeros((4, 8, 8), bool)
    vox[:, 3:6, 4] = True
    voxels = VoxelMap(vox)
    steps: list[tuple[str, Callable[[], object]]] = []
    for corner_cutting in (False, True):
        rule = "corner cutting" if corner_cutting else "strict corners"
        checker = GridChecker(grid, 0.0, corner_cutting=corner_cutting)

        def one(name: str, ch: GridChecker = checker) -> Callable[[], object]:
            return lambda: plan(ch, (1, 6), (10, 6), name)

        def many(ch: GridChecker = checker) -> None:
            for name in ("astar", "improved", "improved_bounded", "weighted_astar", "dijkstra"):
                plan_many(ch, [(1, 6), (1, 1)], [(10, 6), (10, 10)], name)

        def heuristics(ch: GridChecker = checker) -> None:
            for h in ("octile", "euclidean", "manhattan", "chebyshev", "zero"):
                plan(ch, (1, 6), (10, 6), "astar", heuristic=h)
            plan(ch, (1, 6), (10, 6), "improved_astar", reopen=True)
            ch.min_clearance([[0, 0], [5, 5]])

        # the paper's pipeline and its baselines first: the demo's Tables 1-3 use them
        first = ["improved", "astar", "weighted_astar", "rrt", "apf", "theta_star"]
        for name in first + [n for n in REGISTRY if n not in first]:
            steps.append((f"{name} ({rule})", one(name)))
        steps.append((f"plan_many ({rule})", many))
        steps.append((f"heuristics and clearance ({rule})", heuristics))

    def voxel(name: str) -> Callable[[], object]:
        return lambda: plan(voxels, (1, 4, 1), (6, 4, 2), name)

    for name in planner_names("voxel"):  # the planners of voxel maps (Table 4)
        steps.append((f"{name} (voxel maps)", voxel(name)))
    return steps


def warm(log: Callable[[str], None] | None = None) -> float:
    """Call every kernel once, saying what it compiles; returns the seconds it took."""
    t0 = time.perf_counter()
    steps = _steps()
    for i, (label, step) in enumerate(steps, 1):
        t = time.perf_counter()
        step()
        if log is not None:
            log(f"  [{i}/{len(steps)}] {label}: {time.perf_counter() - t:.1f} s")
    return time.perf_counter() - t0


def main() -> int:
    """Warm the cache, step by step on stderr, and say how long it took."""

    def log(line: str) -> None:
        print(line, file=sys.stderr, flush=True)

    log(
        "forestnav: compiling the planners' machine code once (numba; several minutes on a "
        "2-core machine, later runs load it in well under a second)"
    )
    seconds = warm(log)
    log(f"forestnav: compiled kernels ready ({seconds:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
