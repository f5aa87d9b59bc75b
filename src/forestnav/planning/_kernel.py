"""The one compiled best-first grid search of forestnav.

Traditional A*, Dijkstra, fixed-weight A* and the paper's improved A* are
*policies* of :func:`best_first` (the evaluation function and heuristic are
chosen by arguments), not copies of the loop. Theta* (:func:`theta_star_kernel`)
reuses the same padded grid, neighbour tables and heap, and the project's one
line walker for line of sight.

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
from forestnav.planning._heap import grow, pop, push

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

MODE_PLAIN = 0
MODE_IMPROVED = 1

ST_SUCCESS = 0
ST_NO_PATH = 1
ST_LIMIT = 2

SQRT2 = math.sqrt(2.0)
_DX = np.array([1, -1, 0, 0, 1, -1, 1, -1], dtype=np.int64)
_DY = np.array([0, 0, 1, -1, 1, 1, -1, -1], dtype=np.int64)
_COST = np.array([1.0, 1.0, 1.0, 1.0, SQRT2, SQRT2, SQRT2, SQRT2])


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
        if dx > dy:
            return (dx - dy) + 1.4142135623730951 * dy
        return (dy - dx) + 1.4142135623730951 * dx
    if kind == 2:
        return math.sqrt(dx * dx + dy * dy)
    if kind == 3:
        return dx + dy
    if kind == 4:
        return max(dx, dy)
    return 0.0


@nb.njit(cache=True)
def best_first(
    free: NDArray[np.uint8], wp: int, start: int, goal: int, n_nbrs: int,
    offs: NDArray[np.int64], dxs: NDArray[np.int64], dys: NDArray[np.int64],
    costs: NDArray[np.float64], corner_cutting: bool, hkind: int, w: float,
    mode: int, a: float, b: float, seg_frac: float, seg_on_d: bool,
    segmented: bool, dynamic: bool, steering: bool, k: float,
    reopen: bool, max_expansions: int,
) -> tuple[int, NDArray[np.int32], float, int, int]:
    """Best-first search; returns (status, path as padded node indices, cost, expanded, generated).

    ``mode == MODE_PLAIN``: ``f = g + w * h_d`` (A*: w = 1; Dijkstra: h = 0).
    ``mode == MODE_IMPROVED``: the paper's Eq. (3)-(6), see
    :class:`forestnav.planning.astar.ImprovedAStarConfig` for the reading.
    """
    n = free.shape[0]
    g = np.full(n, np.inf)
    parent = np.full(n, -1, dtype=np.int32)
    closed = np.zeros(n, dtype=np.uint8)
    cap = 4096
    hf = np.empty(cap, np.float64)
    hh = np.empty(cap, np.float64)
    hn = np.empty(cap, np.int32)
    gx = goal % wp
    gy = goal // wp
    sx = start % wp
    sy = start // wp
    big_l = math.sqrt(float((gx - sx) ** 2 + (gy - sy) ** 2))
    seg_thr = seg_frac * big_l
    g[start] = 0.0
    h0 = hdist(hkind, float(abs(sx - gx)), float(abs(sy - gy)))
    push(hf, hh, hn, 0, 0.0, h0, start)
    size = 1
    generated = 1
    expanded = 0
    status = ST_NO_PATH
    diag_a = np.array([0, 1, 0, 1])  # E/W orthogonal of SE, SW, NE, NW
    diag_b = np.array([2, 2, 3, 3])  # S/N orthogonal
    while size > 0:
        cur = pop(hf, hh, hn, size)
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
        cx = cur % wp
        cy = cur // wp
        gc = g[cur]
        for i in range(n_nbrs):
            nb_ = cur + offs[i]
            if free[nb_] == 0:
                continue
            if i >= 4 and not corner_cutting:
                if free[cur + offs[diag_a[i - 4]]] == 0 or free[cur + offs[diag_b[i - 4]]] == 0:
                    continue
            if closed[nb_] and not reopen:
                continue
            ng = gc + costs[i]
            if ng >= g[nb_]:
                continue
            g[nb_] = ng
            parent[nb_] = cur
            closed[nb_] = 0
            ddx = float(abs(cx + dxs[i] - gx))
            ddy = float(abs(cy + dys[i] - gy))
            hd = hdist(hkind, ddx, ddy)
            if mode == 0:
                h = hd
                f = ng + w * hd
            else:
                h = hd
                if steering:
                    vx = float(gx - cx)
                    vy = float(gy - cy)
                    nv = math.sqrt(vx * vx + vy * vy)
                    if nv > 0.0:
                        cb = (dxs[i] * vx + dys[i] * vy) / (nv * costs[i])
                        cb = min(1.0, max(-1.0, cb))
                        h = (1.0 + k * math.acos(cb)) * hd
                rho = 1.0
                if dynamic and big_l > 0.0:
                    rho = math.sqrt(ddx * ddx + ddy * ddy) / big_l
                test = math.sqrt(ddx * ddx + ddy * ddy) if seg_on_d else h
                if segmented and test >= seg_thr:
                    f = a * ng + (b + rho) * h
                else:
                    f = ng + rho * h
            if size >= hf.shape[0]:
                hf, hh, hn = grow(hf, hh, hn)
            push(hf, hh, hn, size, f, h, nb_)
            size += 1
            generated += 1
    if status != ST_SUCCESS:
        return status, np.empty(0, dtype=np.int32), np.inf, expanded, generated
    return status, _trace(parent, start, goal), g[goal], expanded, generated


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


@nb.njit(cache=True)
def theta_star_kernel(
    free: NDArray[np.uint8], occ: NDArray[np.bool_], wp: int, start: int, goal: int,
    offs: NDArray[np.int64], dxs: NDArray[np.int64], dys: NDArray[np.int64],
    costs: NDArray[np.float64], w: float, max_expansions: int,
) -> tuple[int, NDArray[np.int32], float, int, int]:
    """Basic Theta* (Nash et al. 2007) on the 8-connected grid, Euclidean heuristic.

    When the parent of the expanded node sees the neighbour (the project's
    :func:`~forestnav.collision.segment_free_core`), the neighbour is linked to
    that parent with the straight-line cost; otherwise to the expanded node.
    Diagonal grid moves never cut corners.
    """
    n = free.shape[0]
    g = np.full(n, np.inf)
    parent = np.full(n, -1, dtype=np.int32)
    closed = np.zeros(n, dtype=np.uint8)
    cap = 4096
    hf = np.empty(cap, np.float64)
    hh = np.empty(cap, np.float64)
    hn = np.empty(cap, np.int32)
    gx = goal % wp
    gy = goal // wp
    g[start] = 0.0
    parent[start] = start
    h0 = hdist(2, float(abs(start % wp - gx)), float(abs(start // wp - gy)))
    push(hf, hh, hn, 0, w * h0, h0, start)
    size = 1
    generated = 1
    expanded = 0
    status = ST_NO_PATH
    diag_a = np.array([0, 1, 0, 1])
    diag_b = np.array([2, 2, 3, 3])
    while size > 0:
        cur = pop(hf, hh, hn, size)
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
        cx = cur % wp
        cy = cur // wp
        par = parent[cur]
        px = par % wp
        py = par // wp
        for i in range(8):
            nb_ = cur + offs[i]
            if free[nb_] == 0 or closed[nb_]:
                continue
            if i >= 4:
                if free[cur + offs[diag_a[i - 4]]] == 0 or free[cur + offs[diag_b[i - 4]]] == 0:
                    continue
            nx = cx + dxs[i]
            ny = cy + dys[i]
            if par != cur and segment_free_core(occ, float(px - 1), float(py - 1), float(nx - 1), float(ny - 1)):
                ng = g[par] + math.sqrt(float((nx - px) ** 2 + (ny - py) ** 2))
                via = par
            else:
                ng = g[cur] + costs[i]
                via = cur
            if ng >= g[nb_]:
                continue
            g[nb_] = ng
            parent[nb_] = via
            h = hdist(2, float(abs(nx - gx)), float(abs(ny - gy)))
            if size >= hf.shape[0]:
                hf, hh, hn = grow(hf, hh, hn)
            push(hf, hh, hn, size, ng + w * h, h, nb_)
            size += 1
            generated += 1
    if status != ST_SUCCESS:
        return status, np.empty(0, dtype=np.int32), np.inf, expanded, generated
    parent[start] = -1
    return status, _trace(parent, start, goal), g[goal], expanded, generated
