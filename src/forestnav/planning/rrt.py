"""Rapidly-exploring random tree (RRT), the paper's sampling-based baseline.

Classic RRT (LaValle 1998) in continuous cell coordinates, on the problem's
validity checker (the clearance-inflated map). Every tree edge, and the final
edge to the goal, is checked with the checker's rule
(:func:`~forestnav.collision.segment_free_rule`, the project's one line
walker), so a returned path is free under the same corner rule as every other
planner.

The paper (section 3.3, Table 3, Fig. 8) compares against RRT on its 246x200
plantation map and reports that, lacking heuristic guidance, RRT produces
paths "with a large number of nodes, which appear more tortuous": the longest
paths (about 30% longer than the improved A*) and by far the largest total
turning angle (3000-4600 degrees against 15-55 for the improved pipeline). The
paper gives neither RRT's step size, goal bias nor iteration budget; they are
the fields of :class:`RRTConfig`, with defaults chosen for that map size. No
smoothing is applied here: the jagged tree branch is the planner's output, as
in the paper's comparison.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, cast

import numba as nb
import numpy as np
from numpy.typing import NDArray

from forestnav.collision.protocol import motion_ok, motion_rule
from forestnav.collision.voxel import VoxelChecker
from forestnav.config import param
from forestnav.limits import check_allocation
from forestnav.planning.budget import time_budget
from forestnav.planning.config import PlannerConfig
from forestnav.planning.problem import PlanningProblem, Status
from forestnav.planning.result import PlanResult, SearchStats, precheck

__all__ = ["RRTConfig", "plan_rrt"]

_SUCCESS = 0
_LIMIT = 1
_TIME = 2
# below this many tree nodes the nearest neighbour is found by brute force;
# beyond it the bucket index pays for its ring scan
_BRUTE_FORCE_NODES = 64


@dataclass(frozen=True)
class RRTConfig(PlannerConfig):
    """Parameters of :func:`plan_rrt`.

    Attributes
    ----------
    step
        Steering step in cells: a new node lies at most this far from its
        nearest tree node, towards the sample (> 0).
    goal_bias
        Probability in [0, 1] that an iteration samples the goal itself
        instead of a uniform point of the map.
    max_iterations
        Sampling budget (>= 1). When it is used up without reaching the goal
        the result is ``ITERATION_LIMIT``. The forest map needs a few hundred
        iterations; the maze-like 50x50 grids at 40% obstacles need a median
        of about 35 000 (20 000 solved 4 of 20 seeded maps), hence 100 000.
    goal_tolerance
        Connection radius in cells (>= 0): after a node is added within this
        distance of the goal, the edge node -> goal is tried, and the goal
        joins the tree when that edge is free. The default equals the default
        ``step``.
    seed
        Seed of ``numpy.random.default_rng`` (>= 0); the same seed gives the
        same tree and path. Recorded in ``result.params``.
    check_connectivity
        True (default): before sampling, label the free space of the inflated
        map; when start and goal lie in different 4-connected components the
        result is ``NO_PATH`` at once. This test is exact for RRT's motions:
        under the corner rule of :mod:`forestnav.collision` the cells a free
        segment touches form a 4-connected chain. False: the classic
        algorithm, which cannot prove that no path exists and reports
        ``ITERATION_LIMIT`` on an unreachable map after spending its budget.
    """

    step: float = param(3.0, "steering step", unit="cells", min=0, min_open=True)
    goal_bias: float = param(0.05, "probability of sampling the goal", min=0, max=1)
    max_iterations: int = param(100_000, "sampling budget", min=1, max=1 << 31)
    goal_tolerance: float = param(3.0, "connection radius to the goal", unit="cells", min=0)
    seed: int = param(0, "seed of the random generator", min=0, max=2**63 - 1)
    check_connectivity: bool = param(True, "answer NO_PATH at once when start and goal are apart")


# --------------------------------------------------------------- compiled core
@nb.njit(cache=True, inline="always")
def _bucket(p: NDArray[np.float64], bsize: float, nb_: NDArray[np.int64]) -> NDArray[np.int64]:
    """The bucket of point ``p`` along each axis (clamped to the grid)."""
    out = np.empty(p.shape[0], np.int64)
    for d in range(p.shape[0]):
        out[d] = min(max(int(p[d] / bsize), 0), nb_[d] - 1)
    return out


@nb.njit(cache=True, inline="always")
def _flat(b: NDArray[np.int64], nb_: NDArray[np.int64]) -> int:
    """Linear index of a bucket (x fastest)."""
    k = 0
    for d in range(b.shape[0] - 1, -1, -1):
        k = k * nb_[d] + b[d]
    return k


@nb.njit(cache=True)
def _nearest(
    q: NDArray[np.float64],
    pts: NDArray[np.float64],
    n: int,
    head: NDArray[np.int64],
    nxt: NDArray[np.int64],
    bsize: float,
    nb_: NDArray[np.int64],
) -> int:
    """Index of the tree node nearest to ``q`` (ties: the lowest index), in 2 or 3 dimensions."""
    dim = q.shape[0]
    best = 0
    best_d2 = math.inf
    if n <= _BRUTE_FORCE_NODES:
        for k in range(n):
            d2 = 0.0
            for d in range(dim):
                d2 += (pts[k, d] - q[d]) ** 2
            if d2 < best_d2:
                best_d2 = d2
                best = k
        return best
    # ring scan of the bucket grid: a point in a bucket more than r rings from the
    # query's bucket is farther than r * bsize, so stop once the best beats that
    # (the order within a ring does not matter: ties go to the lowest index)
    c = _bucket(q, bsize, nb_)
    bz = c[2] if dim == 3 else 0
    nbz = nb_[2] if dim == 3 else 1
    bi, bj, nbx, nby = c[0], c[1], nb_[0], nb_[1]
    for r in range(max(nb_.max(), 1) + 1):
        for kk in range(bz - r, bz + r + 1):
            if kk < 0 or kk >= nbz:
                continue
            for j in range(bj - r, bj + r + 1):
                if j < 0 or j >= nby:
                    continue
                face = abs(kk - bz) == r or abs(j - bj) == r
                i = bi - r
                while i <= bi + r:
                    if 0 <= i < nbx:
                        k = head[(kk * nby + j) * nbx + i]
                        while k >= 0:
                            d2 = 0.0
                            for d in range(dim):
                                d2 += (pts[k, d] - q[d]) ** 2
                            if d2 < best_d2 or (d2 == best_d2 and k < best):
                                best_d2 = d2
                                best = k
                            k = nxt[k]
                    # inner rows of the ring: only its two end buckets
                    i = i + 1 if face or r == 0 else i + 2 * r
        if best_d2 <= (r * bsize) ** 2:
            break
    return best


@nb.njit(cache=True, inline="always")
def _edge_ok(ndim, rule, a, b):
    """The checker's motion rule for the edge ``a -> b`` (:func:`motion_ok`)."""
    if ndim == 2:
        ok = motion_ok(rule, 2, a[0], a[1], 0.0, b[0], b[1], 0.0)
    else:
        ok = motion_ok(rule, 3, a[0], a[1], a[2], b[0], b[1], b[2])
    return ok


@nb.njit(cache=True, inline="always")
def _grow(ndim, rule, start, goal, lo, hi, step, goal_bias, tol, max_iter, rng, stop):
    """Grow the tree. Returns ``(code, nodes (cap, dim), parent, n_nodes, goal_node, iterations)``.

    Samples are the goal with probability ``goal_bias``, else uniform over the
    box ``[lo, hi]`` (one random number per axis, x first).
    """
    dim = start.shape[0]
    cap = max_iter + 2
    pts = np.empty((cap, dim), np.float64)
    parent = np.empty(cap, np.int64)
    nxt = np.empty(cap, np.int64)
    bsize = max(step, 1.0)
    nb_ = np.empty(dim, np.int64)
    for d in range(dim):
        nb_[d] = int(hi[d] / bsize) + 1
    head = np.full(int(np.prod(nb_)), -1, np.int64)
    pts[0] = start
    parent[0] = -1
    b = _flat(_bucket(start, bsize, nb_), nb_)
    nxt[0] = head[b]
    head[b] = 0
    n = 1
    if np.all(start == goal):
        return _SUCCESS, pts, parent, 1, 0, 0
    tol2 = tol * tol
    d2 = 0.0
    for d in range(dim):
        d2 += (start[d] - goal[d]) ** 2
    if d2 <= tol2 and _edge_ok(ndim, rule, start, goal):
        pts[1] = goal
        parent[1] = 0
        return _SUCCESS, pts, parent, 2, 1, 0
    q = np.empty(dim, np.float64)
    p = np.empty(dim, np.float64)
    for it in range(max_iter):
        if (it & 255) == 0 and stop[0] != 0:  # the time budget ran out
            return _TIME, pts, parent, n, -1, it
        if rng.random() < goal_bias:
            q[:] = goal
        else:
            for d in range(dim):
                q[d] = lo[d] + rng.random() * (hi[d] - lo[d])
        k = _nearest(q, pts, n, head, nxt, bsize, nb_)
        dd = 0.0
        for d in range(dim):
            dd += (q[d] - pts[k, d]) ** 2
        dist = math.sqrt(dd)
        if dist < 1e-12:
            continue
        # steer: at most one step from the nearest node towards the sample
        for d in range(dim):
            p[d] = pts[k, d] + (q[d] - pts[k, d]) * (step / dist) if dist > step else q[d]
        if not _edge_ok(ndim, rule, pts[k], p):
            continue
        pts[n] = p
        parent[n] = k
        b = _flat(_bucket(p, bsize, nb_), nb_)
        nxt[n] = head[b]
        head[b] = n
        n += 1
        if np.all(p == goal):
            return _SUCCESS, pts, parent, n, n - 1, it + 1
        d2 = 0.0
        for d in range(dim):
            d2 += (p[d] - goal[d]) ** 2
        if d2 <= tol2 and _edge_ok(ndim, rule, p, goal):
            pts[n] = goal
            parent[n] = n - 1
            return _SUCCESS, pts, parent, n + 1, n, it + 1
    return _LIMIT, pts, parent, n, -1, max_iter


def _make_kernel(ndim: int) -> Callable[..., Any]:
    @nb.njit(cache=True, nogil=True)
    def rrt(rule, start, goal, lo, hi, step, goal_bias, tol, max_iter, rng, stop):
        return _grow(ndim, rule, start, goal, lo, hi, step, goal_bias, tol, max_iter, rng, stop)

    return rrt


#: the compiled tree growth per dimension (made on first use)
_KERNELS: dict[int, Callable[..., Any]] = {}


def plan_rrt(problem: PlanningProblem, config: RRTConfig | None = None) -> PlanResult:
    """Plan with classic RRT (LaValle 1998) on the clearance-inflated map (grid or voxels).

    On a voxel map samples are uniform over the box of voxel centres, restricted
    in z to the layers the height limits allow, and every edge passes the
    voxel checker's motion rule (collision-free and within the climb limit);
    ``check_connectivity`` uses the face-connected components of the free voxels
    (exact without a climb limit; with one, RRT may still spend its budget).

    Algorithm: the tree starts at the start cell centre. Each iteration draws a
    sample (the goal with probability ``goal_bias``, else a uniform point of
    ``[0, W-1] x [0, H-1]`` in cell coordinates), finds the nearest tree node
    (Euclidean; a uniform bucket grid of ``step``-sized buckets), and steers at
    most ``step`` cells towards the sample. The new node is kept when the edge
    from its nearest node is free under the checker's rule.
    A kept node within ``goal_tolerance`` of the goal whose edge to the goal is
    free ends the search; the path is the tree branch from start to goal, not
    smoothed.

    Parameters
    ----------
    problem
        Grid, start and goal cells.
    config
        :class:`RRTConfig`; defaults when omitted.

    Returns
    -------
    PlanResult
        ``path``: ``(N, 2)`` float cell points, first the start and last the goal
        exactly. ``status``: ``SUCCESS``; a start or goal status of
        :meth:`PlanningProblem.check`; ``NO_PATH`` when
        ``check_connectivity`` proves start and goal apart; ``ITERATION_LIMIT``
        when ``max_iterations`` ran out. ``stats.expanded`` (and
        ``iterations``): iterations used; ``stats.generated``: nodes added to the
        tree (the start excluded, the goal included); ``stats.cost``: Euclidean
        path length in cells. ``params`` records the seed.

    Examples
    --------
    >>> import numpy as np
    >>> from forestnav import GridMap, PlanningProblem
    >>> occ = np.zeros((10, 10), bool); occ[0:8, 5] = True
    >>> r = plan_rrt(PlanningProblem(GridMap(occ), (0, 0), (9, 0)), RRTConfig(seed=1))
    >>> r.status.name, r.path[0].tolist(), r.path[-1].tolist()
    ('SUCCESS', [0.0, 0.0], [9.0, 0.0])
    >>> from forestnav.maps.voxel import VoxelMap
    >>> occ = np.zeros((4, 8, 8), bool); occ[:, 0:6, 4] = True
    >>> r = plan_rrt(PlanningProblem(VoxelMap(occ), (0, 0, 0), (7, 0, 3)), RRTConfig(seed=1))
    >>> r.status.name, r.path[0].tolist(), r.path[-1].tolist()
    ('SUCCESS', [0.0, 0.0, 0.0], [7.0, 0.0, 3.0])
    """
    cfg = config or RRTConfig()
    name = "rrt"
    t0 = time.perf_counter()
    params, failed = precheck(name, cfg, problem)
    if failed is not None:
        return failed
    ch = problem.checker
    if cfg.check_connectivity and not ch.connected(problem.start, problem.goal):
        stats = SearchStats(time_s=time.perf_counter() - t0)
        return PlanResult.failure(problem, name, Status.NO_PATH, stats, params)
    # the tree's coordinates and two index arrays per node, and the buckets
    cells = float(np.prod(problem.grid.occupancy.shape))
    check_allocation(
        8.0 * (problem.dim + 2) * (cfg.max_iterations + 2) + 8.0 * cells,
        f"rrt with max_iterations={cfg.max_iterations}",
        hint="lower max_iterations",
    )
    dim = problem.dim
    if dim == 2:
        lo = np.zeros(2)
        hi = np.array([problem.grid.width - 1, problem.grid.height - 1], np.float64)
    else:
        vc = cast(VoxelChecker, ch)
        layers = np.flatnonzero(vc.height_ok)  # z samples within the height limits
        g = problem.grid
        lo = np.array([0.0, 0.0, float(layers.min())])
        hi = np.array([g.nx - 1, g.ny - 1, float(layers.max())], np.float64)
    if dim not in _KERNELS:
        _KERNELS[dim] = _make_kernel(dim)
    rng = np.random.default_rng(cfg.seed)
    with time_budget(cfg.max_time_s) as stop:
        code, pts, parent, n_nodes, goal_node, iters = _KERNELS[dim](
            motion_rule(ch),
            np.asarray(problem.start, np.float64),
            np.asarray(problem.goal, np.float64),
            lo,
            hi,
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
    steps = np.diff(path, axis=0)
    cost = float((np.hypot(*steps.T) if dim == 2 else np.linalg.norm(steps, axis=1)).sum())
    t = time.perf_counter() - t0
    stats = SearchStats(int(iters), int(n_nodes) - 1, int(iters), t, cost, {"search": t})
    return PlanResult.success(problem, name, path, stats, params)
