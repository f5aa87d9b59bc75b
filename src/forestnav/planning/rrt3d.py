"""RRT on voxel maps: the sampling baseline in 3D.

Classic RRT (LaValle 1998) in continuous voxel coordinates on the problem's
:class:`~forestnav.collision.voxel.VoxelChecker`: every tree edge and the final
edge to the goal pass the checker's motion rule (collision-free under the strict
rule and within the climb limit), so a returned path is valid by the rule every
other 3D planner uses. The configuration is the 2D
:class:`~forestnav.planning.rrt.RRTConfig` (lengths in voxels). A 3D twin of the
2D kernel rather than a generalisation of it: the 2D tree, sampler and bucket
index are unrolled on two coordinates, and that module's defaults are tuned on
its own maps.
"""

from __future__ import annotations

import math
import time
from typing import cast

import numba as nb
import numpy as np
from numpy.typing import NDArray

from forestnav.collision.voxel import VoxelChecker, segment_valid3
from forestnav.planning.budget import time_budget
from forestnav.planning.problem import PlanningProblem, Status
from forestnav.planning.result import PlanResult, SearchStats, precheck
from forestnav.planning.rrt import RRTConfig

__all__ = ["plan_rrt3d"]

_SUCCESS = 0
_LIMIT = 1
_TIME = 2
_BRUTE_FORCE_NODES = 64


@nb.njit(cache=True, inline="always")
def _bucket(p: float, size: float, n: int) -> int:
    return min(max(int(p / size), 0), n - 1)


@nb.njit(cache=True)
def _nearest3(px, py, pz, xs, ys, zs, n, head, nxt, bsize, nbx, nby, nbz):
    """Index of the tree node nearest to ``p`` (ties: the lowest index)."""
    best = 0
    best_d2 = math.inf
    if n <= _BRUTE_FORCE_NODES:
        for k in range(n):
            d2 = (xs[k] - px) ** 2 + (ys[k] - py) ** 2 + (zs[k] - pz) ** 2
            if d2 < best_d2:
                best_d2 = d2
                best = k
        return best
    bi = _bucket(px, bsize, nbx)
    bj = _bucket(py, bsize, nby)
    bk = _bucket(pz, bsize, nbz)
    for r in range(max(nbx, nby, nbz) + 1):
        for kk in range(bk - r, bk + r + 1):
            if kk < 0 or kk >= nbz:
                continue
            for j in range(bj - r, bj + r + 1):
                if j < 0 or j >= nby:
                    continue
                face = abs(kk - bk) == r or abs(j - bj) == r
                i = bi - r
                while i <= bi + r:
                    if 0 <= i < nbx:
                        k = head[(kk * nby + j) * nbx + i]
                        while k >= 0:
                            d2 = (xs[k] - px) ** 2 + (ys[k] - py) ** 2 + (zs[k] - pz) ** 2
                            if d2 < best_d2 or (d2 == best_d2 and k < best):
                                best_d2 = d2
                                best = k
                            k = nxt[k]
                    i = i + 1 if face or r == 0 else i + 2 * r
        if best_d2 <= (r * bsize) ** 2:
            break
    return best


@nb.njit(cache=True, nogil=True)
def _rrt_kernel3(
    occ: NDArray[np.bool_],
    climb_tan: float,
    start: NDArray[np.float64],
    goal: NDArray[np.float64],
    z_lo: float,
    z_hi: float,
    step: float,
    goal_bias: float,
    tol: float,
    max_iter: int,
    rng: np.random.Generator,
    stop: NDArray[np.uint8],
) -> tuple[int, NDArray[np.float64], NDArray[np.int64], int, int, int]:
    """Grow the tree; returns ``(code, nodes (n, 3), parent, n_nodes, goal_node, iterations)``."""
    nz, ny, nx = occ.shape
    cap = max_iter + 2
    pts = np.empty((cap, 3), np.float64)
    parent = np.empty(cap, np.int64)
    nxt = np.empty(cap, np.int64)
    bsize = max(step, 1.0)
    nbx = int((nx - 1) / bsize) + 1
    nby = int((ny - 1) / bsize) + 1
    nbz = int((nz - 1) / bsize) + 1
    head = np.full(nbx * nby * nbz, -1, np.int64)
    xs = pts[:, 0]
    ys = pts[:, 1]
    zs = pts[:, 2]
    sx, sy, sz = start[0], start[1], start[2]
    gx, gy, gz = goal[0], goal[1], goal[2]
    pts[0, 0] = sx
    pts[0, 1] = sy
    pts[0, 2] = sz
    parent[0] = -1
    b = (_bucket(sz, bsize, nbz) * nby + _bucket(sy, bsize, nby)) * nbx + _bucket(sx, bsize, nbx)
    nxt[0] = head[b]
    head[b] = 0
    n = 1
    if sx == gx and sy == gy and sz == gz:
        return _SUCCESS, pts, parent, 1, 0, 0
    tol2 = tol * tol
    if (sx - gx) ** 2 + (sy - gy) ** 2 + (sz - gz) ** 2 <= tol2 and segment_valid3(
        occ, climb_tan, sx, sy, sz, gx, gy, gz
    ):
        pts[1, 0] = gx
        pts[1, 1] = gy
        pts[1, 2] = gz
        parent[1] = 0
        return _SUCCESS, pts, parent, 2, 1, 0
    for it in range(max_iter):
        if (it & 255) == 0 and stop[0] != 0:  # the time budget ran out
            return _TIME, pts, parent, n, -1, it
        if rng.random() < goal_bias:
            qx, qy, qz = gx, gy, gz
        else:
            qx = rng.random() * (nx - 1)
            qy = rng.random() * (ny - 1)
            qz = z_lo + rng.random() * (z_hi - z_lo)
        k = _nearest3(qx, qy, qz, xs, ys, zs, n, head, nxt, bsize, nbx, nby, nbz)
        dx = qx - xs[k]
        dy = qy - ys[k]
        dz = qz - zs[k]
        d = math.sqrt(dx * dx + dy * dy + dz * dz)
        if d < 1e-12:
            continue
        if d > step:
            px = xs[k] + dx * (step / d)
            py = ys[k] + dy * (step / d)
            pz = zs[k] + dz * (step / d)
        else:
            px, py, pz = qx, qy, qz
        if not segment_valid3(occ, climb_tan, xs[k], ys[k], zs[k], px, py, pz):
            continue
        pts[n, 0] = px
        pts[n, 1] = py
        pts[n, 2] = pz
        parent[n] = k
        b = (_bucket(pz, bsize, nbz) * nby + _bucket(py, bsize, nby)) * nbx + _bucket(
            px, bsize, nbx
        )
        nxt[n] = head[b]
        head[b] = n
        n += 1
        if px == gx and py == gy and pz == gz:
            return _SUCCESS, pts, parent, n, n - 1, it + 1
        if (px - gx) ** 2 + (py - gy) ** 2 + (pz - gz) ** 2 <= tol2 and segment_valid3(
            occ, climb_tan, px, py, pz, gx, gy, gz
        ):
            pts[n, 0] = gx
            pts[n, 1] = gy
            pts[n, 2] = gz
            parent[n] = n - 1
            return _SUCCESS, pts, parent, n + 1, n, it + 1
    return _LIMIT, pts, parent, n, -1, max_iter


def plan_rrt3d(problem: PlanningProblem, config: RRTConfig | None = None) -> PlanResult:
    """Plan with classic RRT on a voxel map (the 2D :func:`~forestnav.planning.rrt.plan_rrt` in 3D).

    Samples are uniform over the box of voxel centres, restricted in z to the
    layers the height limits allow; the goal is sampled with probability
    ``goal_bias``. With ``check_connectivity`` the face-connected components of the
    free voxels answer ``NO_PATH`` at once when start and goal lie apart (exact
    without a climb limit; with one, RRT may still spend its budget). ``stats.cost``
    is the Euclidean path length in voxels; the seed is recorded in ``params``.

    Examples
    --------
    >>> from forestnav.maps.voxel import VoxelMap
    >>> occ = np.zeros((4, 8, 8), bool); occ[:, 0:6, 4] = True
    >>> r = plan_rrt3d(PlanningProblem(VoxelMap(occ), (0, 0, 0), (7, 0, 3)), RRTConfig(seed=1))
    >>> r.status.name, r.path[0].tolist(), r.path[-1].tolist()
    ('SUCCESS', [0.0, 0.0, 0.0], [7.0, 0.0, 3.0])
    """
    cfg = config or RRTConfig()
    name = "rrt"
    t0 = time.perf_counter()
    params, failed = precheck(name, cfg, problem)
    if failed is not None:
        return failed
    ch = cast(VoxelChecker, problem.checker)
    if cfg.check_connectivity and not ch.connected(problem.start, problem.goal):
        stats = SearchStats(time_s=time.perf_counter() - t0)
        return PlanResult.failure(problem, name, Status.NO_PATH, stats, params)
    layers = np.flatnonzero(ch.height_ok)
    rng = np.random.default_rng(cfg.seed)
    with time_budget(cfg.max_time_s) as stop:
        code, pts, parent, n_nodes, goal_node, iters = _rrt_kernel3(
            ch.occupancy,
            ch.climb_tan,
            np.asarray(problem.start, np.float64),
            np.asarray(problem.goal, np.float64),
            float(layers.min()),
            float(layers.max()),
            float(cfg.step),
            float(cfg.goal_bias),
            float(cfg.goal_tolerance),
            int(cfg.max_iterations),
            rng,
            stop,
        )
    t = time.perf_counter() - t0
    if code != _SUCCESS:
        stats = SearchStats(int(iters), int(n_nodes) - 1, int(iters), t, stage_times={"search": t})
        status = Status.TIME_LIMIT if code == _TIME else Status.ITERATION_LIMIT
        return PlanResult.failure(problem, name, status, stats, params)
    idx = []
    k = int(goal_node)
    while k >= 0:
        idx.append(k)
        k = int(parent[k])
    path = pts[np.asarray(idx[::-1], dtype=np.int64)]
    cost = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
    t = time.perf_counter() - t0
    stats = SearchStats(int(iters), int(n_nodes) - 1, int(iters), t, cost, {"search": t})
    return PlanResult.success(problem, name, path, stats, params)
