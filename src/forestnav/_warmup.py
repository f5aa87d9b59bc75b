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

import numpy as np

from forestnav import GridChecker, GridMap, plan, plan_many
from forestnav.maps.voxel import VoxelMap
from forestnav.registry import REGISTRY, planner_names


def warm() -> float:
    """Call every kernel once; returns the seconds it took."""

    t0 = time.perf_counter()
    occ = np.zeros((12, 12), bool)
    occ[2:10, 6] = True
    grid = GridMap(occ)
    for corner_cutting in (False, True):
        checker = GridChecker(grid, 0.0, corner_cutting=corner_cutting)
        for name in REGISTRY:
            plan(checker, (1, 6), (10, 6), name)
        for name in ("astar", "improved", "improved_bounded", "weighted_astar", "dijkstra"):
            plan_many(checker, [(1, 6), (1, 1)], [(10, 6), (10, 10)], name)
        for heuristic in ("octile", "euclidean", "manhattan", "chebyshev", "zero"):
            plan(checker, (1, 6), (10, 6), "astar", heuristic=heuristic)
        plan(checker, (1, 6), (10, 6), "improved_astar", reopen=True)
        checker.min_clearance([[0, 0], [5, 5]])

    vox = np.zeros((4, 8, 8), bool)
    vox[:, 3:6, 4] = True
    voxels = VoxelMap(vox)
    for name in planner_names("voxel"):  # the planners of voxel maps
        plan(voxels, (1, 4, 1), (6, 4, 2), name)
    return time.perf_counter() - t0


def main() -> int:
    """Warm the cache and say how long it took (on stderr)."""
    seconds = warm()
    print(f"forestnav: compiled kernels ready ({seconds:.1f} s)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
