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
from dataclasses import dataclass

import numba as nb
import numpy as np
from numpy.typing import NDArray

from forestnav.collision.segment import segment_free_rule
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
def _bucket_of(px: float, py: float, bsize: float, nbx: int, nby: int) -> tuple[int, int]:
    bi = min(max(int(px / bsize), 0), nbx - 1)
    bj = min(max(int(py / bsize), 0), nby - 1)
    return bi, bj


@nb.njit(cache=True)
def _nearest(
    px: float,
    py: float,
    xs: NDArray[np.float64],
    ys: NDArray[np.float64],
    n: int,
    head: NDArray[np.int64],
    nxt: NDArray[np.int64],
    bsize: float,
    nbx: int,
    nby: int,
) -> int:
    """Index of the tree node nearest to ``(px, py)`` (ties: the lowest index)."""
    best = 0
    best_d2 = math.inf
    if n <= _BRUTE_FORCE_NODES:
        for k in range(n):
            d2 = (xs[k] - px) ** 2 + (ys[k] - py) ** 2
            if d2 < best_d2:
                best_d2 = d2
                best = k
        return best
    # ring scan of the bucket grid: a point in a bucket more than r rings from the
    # query's bucket is farther than r * bsize, so stop once the best beats that
    bi, bj = _bucket_of(px, py, bsize, nbx, nby)
    for r in range(max(nbx, nby) + 1):
        for j in range(bj - r, bj + r + 1):
            if j < 0 or j >= nby:
                continue
            edge_row = abs(j - bj) == r
            i = bi - r
            while i <= bi + r:
                if 0 <= i < nbx:
                    k = head[j * nbx + i]
                    while k >= 0:
                        d2 = (xs[k] - px) ** 2 + (ys[k] - py) ** 2
                        if d2 < best_d2 or (d2 == best_d2 and k < best):
                            best_d2 = d2
                            best = k
                        k = nxt[k]
                # inner rows of the ring: only its two end buckets
                i = i + 1 if edge_row or r == 0 else i + 2 * r
        if best_d2 <= (r * bsize) ** 2:
            break
    return best


@nb.njit(cache=True, nogil=True)
def _rrt_kernel(
    occ: NDArray[np.bool_],
    closed: bool,
    sx: float,
    sy: float,
    gx: float,
    gy: float,
    step: float,
    goal_bias: float,
    tol: float,
    max_iter: int,
    rng: np.random.Generator,
    stop: NDArray[np.uint8],
) -> tuple[int, NDArray[np.float64], NDArray[np.float64], NDArray[np.int64], int, int, int]:
    """Grow the tree. Returns (code, xs, ys, parent, n_nodes, goal_node, iterations)."""
    h, w = occ.shape
    cap = max_iter + 2
    xs = np.empty(cap, np.float64)
    ys = np.empty(cap, np.float64)
    parent = np.empty(cap, np.int64)
    nxt = np.empty(cap, np.int64)
    bsize = max(step, 1.0)
    nbx = int((w - 1) / bsize) + 1
    nby = int((h - 1) / bsize) + 1
    head = np.full(nbx * nby, -1, np.int64)

    xs[0] = sx
    ys[0] = sy
    parent[0] = -1
    bi, bj = _bucket_of(sx, sy, bsize, nbx, nby)
    nxt[0] = head[bj * nbx + bi]
    head[bj * nbx + bi] = 0
    n = 1
    if sx == gx and sy == gy:
        return _SUCCESS, xs, ys, parent, 1, 0, 0
    tol2 = tol * tol
    if (sx - gx) ** 2 + (sy - gy) ** 2 <= tol2 and segment_free_rule(occ, sx, sy, gx, gy, closed):
        xs[1] = gx
        ys[1] = gy
        parent[1] = 0
        return _SUCCESS, xs, ys, parent, 2, 1, 0
    span_x = float(w - 1)
    span_y = float(h - 1)
    for it in range(max_iter):
        if (it & 255) == 0 and stop[0] != 0:  # the time budget ran out
            return _TIME, xs, ys, parent, n, -1, it
        # sample: the goal with probability goal_bias, else uniform over the
        # rectangle of cell centres [0, W-1] x [0, H-1]
        if rng.random() < goal_bias:
            qx = gx
            qy = gy
        else:
            qx = rng.random() * span_x
            qy = rng.random() * span_y
        k = _nearest(qx, qy, xs, ys, n, head, nxt, bsize, nbx, nby)
        dx = qx - xs[k]
        dy = qy - ys[k]
        d = math.sqrt(dx * dx + dy * dy)
        if d < 1e-12:
            continue
        # steer: at most one step from the nearest node towards the sample
        if d > step:
            nx = xs[k] + dx * (step / d)
            ny = ys[k] + dy * (step / d)
        else:
            nx = qx
            ny = qy
        if not segment_free_rule(occ, xs[k], ys[k], nx, ny, closed):
            continue
        xs[n] = nx
        ys[n] = ny
        parent[n] = k
        bi, bj = _bucket_of(nx, ny, bsize, nbx, nby)
        nxt[n] = head[bj * nbx + bi]
        head[bj * nbx + bi] = n
        n += 1
        if nx == gx and ny == gy:
            return _SUCCESS, xs, ys, parent, n, n - 1, it + 1
        if (nx - gx) ** 2 + (ny - gy) ** 2 <= tol2 and segment_free_rule(
            occ, nx, ny, gx, gy, closed
        ):
            xs[n] = gx
            ys[n] = gy
            parent[n] = n - 1
            return _SUCCESS, xs, ys, parent, n + 1, n, it + 1
    return _LIMIT, xs, ys, parent, n, -1, max_iter


def _branch(
    xs: NDArray[np.float64], ys: NDArray[np.float64], parent: NDArray[np.int64], node: int
) -> NDArray[np.float64]:
    """The tree branch from the root to ``node`` as an ``(N, 2)`` array."""
    idx: list[int] = []
    k = node
    while k >= 0:
        idx.append(k)
        k = int(parent[k])
    order = np.asarray(idx[::-1], dtype=np.int64)
    return np.stack([xs[order], ys[order]], axis=1)


def plan_rrt(problem: PlanningProblem, config: RRTConfig | None = None) -> PlanResult:
    """Plan with classic RRT (LaValle 1998) on the clearance-inflated map.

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
    (sx, sy), (gx, gy) = problem.start, problem.goal
    # four float64/int64 arrays of max_iterations + 2 tree nodes, and the buckets
    check_allocation(
        32.0 * (cfg.max_iterations + 2) + 8.0 * problem.grid.width * problem.grid.height,
        f"rrt with max_iterations={cfg.max_iterations}",
        hint="lower max_iterations",
    )
    rng = np.random.default_rng(cfg.seed)
    with time_budget(cfg.max_time_s) as stop:
        code, xs, ys, parent, n_nodes, goal_node, iters = _rrt_kernel(
            ch.occupancy,
            ch.closed,
            float(sx),
            float(sy),
            float(gx),
            float(gy),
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
    path = _branch(xs, ys, parent, int(goal_node))
    cost = float(np.hypot(*np.diff(path, axis=0).T).sum())
    t = time.perf_counter() - t0
    stats = SearchStats(int(iters), int(n_nodes) - 1, int(iters), t, cost, {"search": t})
    return PlanResult.success(problem, name, path, stats, params)
