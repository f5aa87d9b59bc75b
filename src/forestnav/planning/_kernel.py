"""The one compiled best-first grid search of forestnav.

Traditional A*, Dijkstra, fixed-weight A* and the paper's improved A* are
*policies* of :func:`best_first` (the evaluation function and heuristic are
chosen by a policy id and a parameter vector), not copies of the loop: one
body (``_best_first``) is inlined into one small compiled entry point per
policy, so each policy gets its own machine code and numba can cache it.
Theta* (:func:`theta_star_kernel`) reuses the same padded grid, neighbour
tables and heap functions, and the project's one line walker for line of sight.

Grid layout: the occupancy is padded by one blocked cell on every side and
flattened (row-major, padded width ``wp = W + 2``), so a neighbour is
``node + offset`` with no bounds test. Node ``(x, y)`` has index
``(y + 1) * wp + (x + 1)``.

Neighbour order: E, W, S, N, SE, SW, NE, NW (y grows downwards). The first
four are the 4-connected moves. A diagonal move needs both orthogonal
neighbours free unless ``corner_cutting`` is set, in which case only the target
cell must be free (the rule of pyastar2d and many game-grid libraries).

Deterministic tie-breaking: the open list pops the smallest ``(f, h, node)``
(see :mod:`forestnav.planning._heap`).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np
from numpy.typing import NDArray

from forestnav.collision import segment_free_core
from forestnav.planning._heap import TIE, grow, pop, push, sift_down, sift_up

H_ZERO = 0
H_OCTILE = 1
H_EUCLIDEAN = 2
H_MANHATTAN = 3
H_CHEBYSHEV = 4
HEURISTICS = {
    "zero": H_ZERO,
    "octile": H_OCTILE,
    "euclidean": H_EUCLIDEAN,
    "manhattan": H_MANHATTAN,
    "chebyshev": H_CHEBYSHEV,
}

ST_SUCCESS = 0
ST_NO_PATH = 1
ST_LIMIT = 2

SQRT2 = math.sqrt(2.0)
DXT = (1, -1, 0, 0, 1, -1, 1, -1)
DYT = (0, 0, 1, -1, 1, 1, -1, -1)
_DX = np.array(DXT, dtype=np.int64)
_DY = np.array(DYT, dtype=np.int64)
_COST = np.array([1.0, 1.0, 1.0, 1.0, SQRT2, SQRT2, SQRT2, SQRT2])
# the orthogonal neighbours (E/W, then S/N) beside each diagonal move SE, SW, NE, NW
DIAG_A = np.array([0, 1, 0, 1], dtype=np.int64)
DIAG_B = np.array([2, 2, 3, 3], dtype=np.int64)


def padded(occ: NDArray[np.bool_]) -> NDArray[np.uint8]:
    """Flattened free-cell mask (1 = free) with a blocked one-cell border."""
    h, w = occ.shape
    free = np.zeros((h + 2, w + 2), dtype=np.uint8)
    free[1:-1, 1:-1] = ~occ
    return free.ravel()


def neighbour_offsets(wp: int) -> NDArray[np.int64]:
    """Flat offsets of the eight neighbours, in the documented order."""
    return _DY * wp + _DX


@nb.njit(cache=True, inline="always")
def hdist(kind: int, dx: float, dy: float) -> float:
    """Distance-based heuristic for absolute offsets ``dx, dy`` (cells)."""
    if kind == 1:
        return dx + dy + (1.4142135623730951 - 2.0) * min(dx, dy)
    if kind == 2:
        return math.sqrt(dx * dx + dy * dy)
    if kind == 3:
        return dx + dy
    if kind == 4:
        return max(dx, dy)
    return 0.0


@nb.njit(cache=True, error_model="numpy")
def init_g(free: NDArray[np.uint8]) -> NDArray[np.float64]:
    """Cost-to-come array: +inf on free cells, -inf on blocked cells.

    With ``-inf`` on obstacles the relaxation test ``g_new >= g[nb]`` rejects a
    blocked neighbour without reading the occupancy.
    """
    g = np.empty(free.shape[0], np.float64)
    for q in range(free.shape[0]):
        g[q] = np.inf if free[q] else -np.inf
    return g


# ----------------------------------------------------------------- policies
# A policy maps a generated neighbour to its (f, h): f orders the open list, h
# breaks ties. The kernel receives the policy as an integer id and dispatches
# with :func:`evaluate` (a function-typed argument would specialise the kernel
# too, but numba cannot cache such a specialisation across processes). ``pp``
# holds the policy's parameters.


@nb.njit(cache=True, inline="always")
def _pol_octile(pp, ng, cost, cx, cy, dxi, dyi, gx, gy):
    dx = float(abs(cx + dxi - gx))
    dy = float(abs(cy + dyi - gy))
    h = pp[0] * (dx + dy + (1.4142135623730951 - 2.0) * min(dx, dy))
    return ng + h, h


@nb.njit(cache=True, inline="always")
def _pol_euclidean(pp, ng, cost, cx, cy, dxi, dyi, gx, gy):
    dx = float(cx + dxi - gx)
    dy = float(cy + dyi - gy)
    h = pp[0] * math.sqrt(dx * dx + dy * dy)
    return ng + h, h


@nb.njit(cache=True, inline="always")
def _pol_manhattan(pp, ng, cost, cx, cy, dxi, dyi, gx, gy):
    h = pp[0] * float(abs(cx + dxi - gx) + abs(cy + dyi - gy))
    return ng + h, h


@nb.njit(cache=True, inline="always")
def _pol_chebyshev(pp, ng, cost, cx, cy, dxi, dyi, gx, gy):
    h = pp[0] * float(max(abs(cx + dxi - gx), abs(cy + dyi - gy)))
    return ng + h, h


@nb.njit(cache=True, inline="always")
def _pol_zero(pp, ng, cost, cx, cy, dxi, dyi, gx, gy):
    return ng, 0.0


# parameter slots of the improved policy
IP_A, IP_B, IP_THR, IP_SEG_ON_D, IP_SEGMENTED, IP_DYNAMIC, IP_STEERING, IP_K, IP_L, IP_HKIND = (
    range(10)
)


@nb.njit(cache=True)
def _pol_improved(pp, ng, cost, cx, cy, dxi, dyi, gx, gy):
    """The paper's Eq. (3)-(6); see ``ImprovedAStarConfig`` for the reading."""
    ddx = float(abs(cx + dxi - gx))
    ddy = float(abs(cy + dyi - gy))
    hd = hdist(int(pp[IP_HKIND]), ddx, ddy)
    h = hd
    if pp[IP_STEERING] != 0.0:
        vx = float(gx - cx)
        vy = float(gy - cy)
        nv = math.sqrt(vx * vx + vy * vy)
        if nv > 0.0:
            cb = (dxi * vx + dyi * vy) / (nv * cost)
            cb = min(1.0, max(-1.0, cb))
            h = (1.0 + pp[IP_K] * math.acos(cb)) * hd  # Eq. (6), beta from Eq. (4)
    d = math.sqrt(ddx * ddx + ddy * ddy)
    big_l = pp[IP_L]
    rho = d / big_l if (pp[IP_DYNAMIC] != 0.0 and big_l > 0.0) else 1.0
    test = d if pp[IP_SEG_ON_D] != 0.0 else h
    if pp[IP_SEGMENTED] != 0.0 and test >= pp[IP_THR]:
        return pp[IP_A] * ng + (pp[IP_B] + rho) * h, h  # Eq. (3), far segment
    return ng + rho * h, h  # Eq. (3), near segment


P_ZERO, P_OCTILE, P_EUCLIDEAN, P_MANHATTAN, P_CHEBYSHEV, P_IMPROVED = range(6)
PLAIN_POLICIES = {
    "zero": P_ZERO,
    "octile": P_OCTILE,
    "euclidean": P_EUCLIDEAN,
    "manhattan": P_MANHATTAN,
    "chebyshev": P_CHEBYSHEV,
}
IMPROVED_POLICY = P_IMPROVED


@nb.njit(cache=True, inline="always")
def evaluate(policy, pp, ng, cost, cx, cy, dxi, dyi, gx, gy):
    """Dispatch to a policy by its id (an integer, so that the compiled kernel is cached).

    The branch taken is the same for a whole search, so it is perfectly predicted.
    """
    if policy == P_OCTILE:
        return _pol_octile(pp, ng, cost, cx, cy, dxi, dyi, gx, gy)
    if policy == P_IMPROVED:
        return _pol_improved(pp, ng, cost, cx, cy, dxi, dyi, gx, gy)
    if policy == P_EUCLIDEAN:
        return _pol_euclidean(pp, ng, cost, cx, cy, dxi, dyi, gx, gy)
    if policy == P_MANHATTAN:
        return _pol_manhattan(pp, ng, cost, cx, cy, dxi, dyi, gx, gy)
    if policy == P_CHEBYSHEV:
        return _pol_chebyshev(pp, ng, cost, cx, cy, dxi, dyi, gx, gy)
    return _pol_zero(pp, ng, cost, cx, cy, dxi, dyi, gx, gy)


@nb.njit(cache=True, error_model="numpy", inline="always")
def _best_first(
    free,
    wp,
    start,
    goal,
    offs,
    costs,
    corner_cutting,
    policy,
    pp,
    reopen,
    consistent,
    max_expansions,
):
    """Best-first search; returns (status, path as padded node indices, cost, expanded, generated).

    ``policy`` is a policy id (``P_*``); ``evaluate(policy, pp, g_new, step_cost,
    cx, cy, dx, dy, gx, gy) -> (f, h)`` evaluates the neighbour ``(cx + dx, cy + dy)``
    of the expanded node ``(cx, cy)``.

    ``consistent`` declares that the policy's heuristic is consistent (A* with
    an admissible metric and weight 1): a closed node can then never be
    improved, so the per-neighbour closed test is skipped. Otherwise closed
    nodes are skipped (``reopen=False``) or reopened when a cheaper path
    reaches them.

    Open-list order: smallest ``f + TIE * h`` first, in an indexed binary heap
    (:mod:`._heap`): a node whose g improves while it is open is re-keyed in
    place, so the heap holds each node at most once and never pops a stale entry.
    After a node is expanded, the best neighbour it improved that was not open is
    kept out of the heap and expanded next when its key is no larger than the
    heap's top, which is exactly what popping would do, without the push and pop.
    The heap never needs more than one entry per node, so it cannot overflow.
    ``generated`` counts every improved neighbour, bypassed ones included.
    """
    n = free.shape[0]
    g = init_g(free)
    # Without reopening a closed node's g never changes, so the path is recovered
    # afterwards by descending g (:func:`_descend`); only reopening keeps parents.
    parent = np.empty(n if reopen else 1, dtype=np.int32)
    closed = np.zeros(n, dtype=np.uint8)
    # indexed heap (decrease-key): at most one entry per node, so n entries suffice
    hh = np.empty(2 * n + 2, np.float64)
    pos = np.full(n, -1, dtype=np.int32)
    gy = goal // wp
    gx = goal - gy * wp
    g[start] = 0.0
    if reopen:
        parent[start] = start
    size = 0
    generated = 1
    expanded = 0
    status = ST_NO_PATH
    check_closed = not consistent
    cur = start
    while True:
        if cur < 0:
            if size == 0:
                break
            cur = int(hh[1])
            pos[cur] = -1
            size -= 1
            if size > 0:
                sift_down(hh, pos, 0, size, hh[2 * size], int(hh[2 * size + 1]))
        closed[cur] = 1
        expanded += 1
        if cur == goal:
            status = ST_SUCCESS
            break
        if max_expansions > 0 and expanded >= max_expansions:
            status = ST_LIMIT
            break
        cy = cur // wp
        cx = cur - cy * wp
        gc = g[cur]
        best_key = np.inf
        best = -1
        for i in range(8):
            nb_ = cur + offs[i]
            ng = gc + costs[i]
            if ng >= g[nb_]:
                continue  # blocked (g = -inf) or no improvement
            if i >= 4 and not corner_cutting:
                if (
                    g[cur + offs[DIAG_A[i - 4]]] == -np.inf
                    or g[cur + offs[DIAG_B[i - 4]]] == -np.inf
                ):
                    continue
            if check_closed and closed[nb_]:
                if not reopen:
                    continue
                closed[nb_] = 0
            g[nb_] = ng
            if reopen:
                parent[nb_] = cur
            f, h = evaluate(policy, pp, ng, costs[i], cx, cy, DXT[i], DYT[i], gx, gy)
            key = f + TIE * h
            generated += 1
            p = pos[nb_]
            if p >= 0:
                # already open: move the entry to its new key (no duplicate)
                if key <= hh[2 * p]:
                    sift_up(hh, pos, p, key, nb_)
                else:
                    sift_down(hh, pos, p, size, key, nb_)
                continue
            if key < best_key:
                if best < 0:
                    best_key = key
                    best = nb_
                    continue
                key, best_key = best_key, key
                nb_, best = best, nb_
            sift_up(hh, pos, size, key, nb_)
            size += 1
        if best >= 0 and (size == 0 or best_key <= hh[0]):
            cur = best
        else:
            if best >= 0:
                sift_up(hh, pos, size, best_key, best)
                size += 1
            cur = -1
    if status != ST_SUCCESS:
        return status, np.empty(0, dtype=np.int32), np.inf, expanded, generated
    if reopen:
        return status, _trace(parent, start, goal), g[goal], expanded, generated
    path = _descend(g, closed, start, goal, offs, costs, corner_cutting)
    return status, path, g[goal], expanded, generated


# One compiled entry point per policy: the shared body is inlined with the policy
# id as a constant, so the dispatch in ``evaluate`` folds away in each of them.
@nb.njit(cache=True, error_model="numpy")
def _bf_zero(
    free,
    wp,
    start,
    goal,
    offs,
    costs,
    corner_cutting,
    pp,
    reopen,
    consistent,
    max_expansions,
):
    return _best_first(
        free,
        wp,
        start,
        goal,
        offs,
        costs,
        corner_cutting,
        P_ZERO,
        pp,
        reopen,
        consistent,
        max_expansions,
    )


@nb.njit(cache=True, error_model="numpy")
def _bf_octile(
    free,
    wp,
    start,
    goal,
    offs,
    costs,
    corner_cutting,
    pp,
    reopen,
    consistent,
    max_expansions,
):
    return _best_first(
        free,
        wp,
        start,
        goal,
        offs,
        costs,
        corner_cutting,
        P_OCTILE,
        pp,
        reopen,
        consistent,
        max_expansions,
    )


@nb.njit(cache=True, error_model="numpy")
def _bf_euclidean(
    free,
    wp,
    start,
    goal,
    offs,
    costs,
    corner_cutting,
    pp,
    reopen,
    consistent,
    max_expansions,
):
    return _best_first(
        free,
        wp,
        start,
        goal,
        offs,
        costs,
        corner_cutting,
        P_EUCLIDEAN,
        pp,
        reopen,
        consistent,
        max_expansions,
    )


@nb.njit(cache=True, error_model="numpy")
def _bf_manhattan(
    free,
    wp,
    start,
    goal,
    offs,
    costs,
    corner_cutting,
    pp,
    reopen,
    consistent,
    max_expansions,
):
    return _best_first(
        free,
        wp,
        start,
        goal,
        offs,
        costs,
        corner_cutting,
        P_MANHATTAN,
        pp,
        reopen,
        consistent,
        max_expansions,
    )


@nb.njit(cache=True, error_model="numpy")
def _bf_chebyshev(
    free,
    wp,
    start,
    goal,
    offs,
    costs,
    corner_cutting,
    pp,
    reopen,
    consistent,
    max_expansions,
):
    return _best_first(
        free,
        wp,
        start,
        goal,
        offs,
        costs,
        corner_cutting,
        P_CHEBYSHEV,
        pp,
        reopen,
        consistent,
        max_expansions,
    )


@nb.njit(cache=True, error_model="numpy")
def _bf_improved(
    free,
    wp,
    start,
    goal,
    offs,
    costs,
    corner_cutting,
    pp,
    reopen,
    consistent,
    max_expansions,
):
    return _best_first(
        free,
        wp,
        start,
        goal,
        offs,
        costs,
        corner_cutting,
        P_IMPROVED,
        pp,
        reopen,
        consistent,
        max_expansions,
    )


_ENTRIES = {
    P_ZERO: _bf_zero,
    P_OCTILE: _bf_octile,
    P_EUCLIDEAN: _bf_euclidean,
    P_MANHATTAN: _bf_manhattan,
    P_CHEBYSHEV: _bf_chebyshev,
    P_IMPROVED: _bf_improved,
}


def best_first(
    free,
    wp,
    start,
    goal,
    offs,
    costs,
    corner_cutting,
    policy,
    pp,
    reopen,
    consistent,
    max_expansions,
):
    """Run the compiled best-first search with policy ``policy`` (a ``P_*`` id).

    See :func:`_best_first` for the algorithm and the returned tuple.
    """
    return _ENTRIES[policy](
        free,
        wp,
        start,
        goal,
        offs,
        costs,
        corner_cutting,
        pp,
        reopen,
        consistent,
        max_expansions,
    )


@nb.njit(cache=True)
def _descend(
    g: NDArray[np.float64],
    closed: NDArray[np.uint8],
    start: int,
    goal: int,
    offs: NDArray[np.int64],
    costs: NDArray[np.float64],
    corner_cutting: bool,
) -> NDArray[np.int32]:
    """The path from ``start`` to ``goal`` recovered from the g values of a search.

    Without reopening, a node's g was last set by its parent when the parent was
    expanded, and a closed node's g never changes afterwards, so
    ``g[parent] + cost == g[node]`` holds (exactly: the same float operation, or
    within rounding when a consistent search re-lowered a closed node's g by an
    ulp through another summation order). From the goal, step to the closed
    neighbour with a legal move (the corner rule applies) that best satisfies that
    equality, within ``1e-9`` relative; it lies on a path of the same cost.
    """
    rev = np.empty(64, np.int32)
    count = 0
    v = goal
    while True:
        if count >= rev.shape[0]:
            bigger = np.empty(2 * rev.shape[0], np.int32)
            bigger[:count] = rev[:count]
            rev = bigger
        rev[count] = v
        count += 1
        if v == start:
            break
        gv = g[v]
        nxt = -1
        best = np.inf
        for i in range(8):
            u = v + offs[i]
            if not closed[u]:
                continue
            d = abs(g[u] + costs[i] - gv)
            if d >= best:
                continue
            if i >= 4 and not corner_cutting:
                if g[v + offs[DIAG_A[i - 4]]] == -np.inf or g[v + offs[DIAG_B[i - 4]]] == -np.inf:
                    continue
            best = d
            nxt = u
            if d == 0.0:
                break  # the exact parent relation, the usual case
        if best > 1e-9 * (1.0 + abs(gv)):
            nxt = -1
        if nxt < 0:  # cannot happen for a finished search; guard against a broken invariant
            return np.empty(0, dtype=np.int32)
        v = nxt
    out = np.empty(count, dtype=np.int32)
    for i in range(count):
        out[i] = rev[count - 1 - i]
    return out


@nb.njit(cache=True)
def _trace(parent: NDArray[np.int32], start: int, goal: int) -> NDArray[np.int32]:
    count = 1
    v = goal
    while v != start:
        v = parent[v]
        count += 1
    out = np.empty(count, dtype=np.int32)
    v = goal
    for i in range(count - 1, -1, -1):
        out[i] = v
        v = parent[v]
    return out


@nb.njit(cache=True, error_model="numpy")
def theta_star_kernel(
    free: NDArray[np.uint8],
    occ: NDArray[np.bool_],
    wp: int,
    start: int,
    goal: int,
    offs: NDArray[np.int64],
    dxs: NDArray[np.int64],
    dys: NDArray[np.int64],
    costs: NDArray[np.float64],
    w: float,
    max_expansions: int,
) -> tuple[int, NDArray[np.int32], float, int, int]:
    """Basic Theta* (Nash et al. 2007) on the 8-connected grid, Euclidean heuristic.

    When the parent of the expanded node sees the neighbour (the project's
    :func:`~forestnav.collision.segment_free_core`), the neighbour is linked to
    that parent with the straight-line cost; otherwise to the expanded node by
    a grid move. Diagonal grid moves never cut corners. Same padded layout,
    heap and key as :func:`best_first`.
    """
    n = free.shape[0]
    g = init_g(free)
    parent = np.empty(n, dtype=np.int32)
    closed = np.zeros(n, dtype=np.uint8)
    hk = np.empty(4096, np.float64)
    hn = np.empty(4096, np.int32)
    gx = goal % wp
    gy = goal // wp
    g[start] = 0.0
    parent[start] = start
    hk[0] = 0.0
    hn[0] = start
    size = 1
    generated = 1
    expanded = 0
    status = ST_NO_PATH
    while size > 0:
        cur = pop(hk, hn, size)
        size -= 1
        if closed[cur]:
            continue
        closed[cur] = 1
        expanded += 1
        if cur == goal:
            status = ST_SUCCESS
            break
        if max_expansions > 0 and expanded >= max_expansions:
            status = ST_LIMIT
            break
        cy = cur // wp
        cx = cur - cy * wp
        par = parent[cur]
        py = par // wp
        px = par - py * wp
        for i in range(8):
            nb_ = cur + offs[i]
            if g[nb_] == -np.inf or closed[nb_]:
                continue
            if i >= 4:
                if (
                    g[cur + offs[DIAG_A[i - 4]]] == -np.inf
                    or g[cur + offs[DIAG_B[i - 4]]] == -np.inf
                ):
                    continue
            nx = cx + dxs[i]
            ny = cy + dys[i]
            if par != cur and segment_free_core(
                occ, float(px - 1), float(py - 1), float(nx - 1), float(ny - 1)
            ):
                ng = g[par] + math.sqrt(float((nx - px) ** 2 + (ny - py) ** 2))
                via = par
            else:
                ng = g[cur] + costs[i]
                via = cur
            if ng >= g[nb_]:
                continue
            g[nb_] = ng
            parent[nb_] = via
            h = w * hdist(H_EUCLIDEAN, float(abs(nx - gx)), float(abs(ny - gy)))
            if size >= hk.shape[0]:
                hk, hn = grow(hk, hn)
            push(hk, hn, size, ng + h + TIE * h, nb_)
            size += 1
            generated += 1
    if status != ST_SUCCESS:
        return status, np.empty(0, dtype=np.int32), np.inf, expanded, generated
    return status, _trace(parent, start, goal), g[goal], expanded, generated
