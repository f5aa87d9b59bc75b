"""The one compiled best-first grid search of forestnav.

Traditional A*, Dijkstra, fixed-weight A* and the paper's improved A* are
*policies* of one best-first search (:func:`search_entry`): the evaluation
function and heuristic are chosen by a policy id, and their parameters travel
as one :class:`PolicyParams` named tuple, not as copies of the loop. One body
(``_best_first``) is inlined into compiled entry points that
:func:`_make_entry` generates, one per policy and search kind, so each policy
gets its own machine code and numba caches it
(the policy id is a constant of the entry's closure, which numba's cache key
includes). Theta* (:func:`theta_star_kernel`) reuses the same padded grid,
neighbour tables and heap functions, and the project's one line walker for
line of sight.

Grid layout: the search works on a flat cost-to-come array ``g`` over the
occupancy padded by one blocked cell on every side (row-major, padded width
``wp = W + 2``), so a neighbour is ``node + offset`` with no bounds test. Node
``(x, y)`` has index ``(y + 1) * wp + (x + 1)``. Blocked cells hold ``g = -inf``,
so the occupancy itself is read only once, to build ``g`` (:func:`padded_g`).

Neighbour order: E, W, S, N, SE, SW, NE, NW (y grows downwards). The first
four are the 4-connected moves. A diagonal move needs both orthogonal
neighbours free unless ``corner_cutting`` is set, in which case only the target
cell must be free (the rule of pyastar2d and many game-grid libraries).

Deterministic tie-breaking: the open list pops the smallest ``f + 2**-30 h``
(ties in f go to the node nearer the goal); exact ties in that key go by the
heap's fixed sift order, so a search is repeatable (see
:mod:`forestnav.planning._heap`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, NamedTuple

import numba as nb
import numpy as np
from numpy.typing import NDArray

from forestnav.collision.segment import segment_free_rule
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

CLOSED = -2  # ``pos`` of an expanded node

ST_SUCCESS = 0
ST_NO_PATH = 1
ST_LIMIT = 2
ST_TIME = 3  # the time budget's flag was set (forestnav.planning.budget)

SQRT2 = math.sqrt(2.0)
DXT = (1, -1, 0, 0, 1, -1, 1, -1)
DYT = (0, 0, 1, -1, 1, 1, -1, -1)
#: the direction of each move, atan2(dy, dx) (for the steering angle of Eq. 4)
ANGT = tuple(math.atan2(dy, dx) for dx, dy in zip(DXT, DYT, strict=True))
_DX = np.array(DXT, dtype=np.int64)
_DY = np.array(DYT, dtype=np.int64)
_COST = np.array([1.0, 1.0, 1.0, 1.0, SQRT2, SQRT2, SQRT2, SQRT2])
# the orthogonal neighbours (E/W, then S/N) beside each diagonal move SE, SW, NE, NW
DIAG_A = np.array([0, 1, 0, 1], dtype=np.int64)
DIAG_B = np.array([2, 2, 3, 3], dtype=np.int64)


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
def padded_g(occ: NDArray[np.bool_]) -> NDArray[np.float64]:
    """Cost-to-come array on the padded grid: +inf on free cells, -inf on blocked ones.

    Built straight from the ``H x W`` occupancy, with the one-cell border blocked.
    With ``-inf`` on obstacles the relaxation test ``g_new >= g[nb]`` rejects a
    blocked neighbour without reading the occupancy, and ``g[q] != +inf`` tells
    whether node ``q`` has been generated.
    """
    h, w = occ.shape
    wp = w + 2
    g = np.empty((h + 2) * wp, np.float64)
    for x in range(wp):
        g[x] = -np.inf
        g[(h + 1) * wp + x] = -np.inf
    for y in range(h):
        row = (y + 1) * wp
        g[row] = -np.inf
        g[row + wp - 1] = -np.inf
        for x in range(w):
            g[row + 1 + x] = -np.inf if occ[y, x] else np.inf
    return g


# ----------------------------------------------------------------- policies
# A policy maps a generated neighbour to its (f, h): f orders the open list, h
# breaks ties. The kernel receives the policy as an integer id and dispatches
# with :func:`evaluate` (a function-typed argument would specialise the kernel
# too, but numba cannot cache such a specialisation across processes). ``pp``
# holds the policy's parameters.


class PolicyParams(NamedTuple):
    """Parameters of the search policies, by name (the fields a policy does not use are ignored).

    ``w``: heuristic weight of the plain policies (1 = A*). The rest belong to
    the improved policy (the paper's Eq. 3-6; see
    :class:`~forestnav.planning.grid_search.ImprovedAStarConfig`): ``a``, ``b``
    the weights of the far segment; ``threshold`` the segment threshold in
    cells (``segment_fraction * L``); ``segment_on_d`` compares the distance
    ``d`` instead of ``h`` with it; ``segmented``, ``dynamic``, ``steering`` the
    ablation switches; ``k`` the steering weight; ``big_l`` the start-goal
    distance ``L`` in cells; ``h_kind`` the distance heuristic ``h_d`` (an
    ``H_*`` id); ``min_weight`` and ``max_weight`` bound the weight of ``h``
    relative to that of ``g`` in both segments (0 and inf: the paper's literal
    Eq. 3).
    """

    w: float = 1.0
    a: float = 1.0
    b: float = 0.0
    threshold: float = 0.0
    segment_on_d: bool = False
    segmented: bool = False
    dynamic: bool = False
    steering: bool = False
    k: float = 0.0
    big_l: float = 0.0
    h_kind: int = H_EUCLIDEAN
    min_weight: float = 0.0
    max_weight: float = np.inf


@nb.njit(cache=True, inline="always")
def _pol_octile(pp, ng, cost, cx, cy, dxi, dyi, gx, gy, ang, ga):
    dx = float(abs(cx + dxi - gx))
    dy = float(abs(cy + dyi - gy))
    h = pp.w * (dx + dy + (1.4142135623730951 - 2.0) * min(dx, dy))
    return ng + h, h


@nb.njit(cache=True, inline="always")
def _pol_euclidean(pp, ng, cost, cx, cy, dxi, dyi, gx, gy, ang, ga):
    dx = float(cx + dxi - gx)
    dy = float(cy + dyi - gy)
    h = pp.w * math.sqrt(dx * dx + dy * dy)
    return ng + h, h


@nb.njit(cache=True, inline="always")
def _pol_manhattan(pp, ng, cost, cx, cy, dxi, dyi, gx, gy, ang, ga):
    h = pp.w * float(abs(cx + dxi - gx) + abs(cy + dyi - gy))
    return ng + h, h


@nb.njit(cache=True, inline="always")
def _pol_chebyshev(pp, ng, cost, cx, cy, dxi, dyi, gx, gy, ang, ga):
    h = pp.w * float(max(abs(cx + dxi - gx), abs(cy + dyi - gy)))
    return ng + h, h


@nb.njit(cache=True, inline="always")
def _pol_zero(pp, ng, cost, cx, cy, dxi, dyi, gx, gy, ang, ga):
    return ng, 0.0


@nb.njit(cache=True, inline="always")
def _pol_improved(pp, ng, cost, cx, cy, dxi, dyi, gx, gy, ang, ga):
    """The paper's Eq. (3)-(6); see ``ImprovedAStarConfig`` for the reading.

    ``ang`` is the direction of the move, ``ga`` that from the expanded node to
    the goal (:func:`prepare`, once per expansion); the steering angle ``beta``
    of Eq. (4) is the unsigned difference, in ``[0, pi]``.
    """
    ddx = float(abs(cx + dxi - gx))
    ddy = float(abs(cy + dyi - gy))
    hd = hdist(pp.h_kind, ddx, ddy)
    h = hd
    if pp.steering and ga == ga:
        beta = abs(ga - ang)
        if beta > math.pi:
            beta = 2.0 * math.pi - beta
        h = (1.0 + pp.k * beta) * hd  # Eq. (6), beta from Eq. (4)
    d = hd if pp.h_kind == H_EUCLIDEAN else math.sqrt(ddx * ddx + ddy * ddy)
    rho = d / pp.big_l if (pp.dynamic and pp.big_l > 0.0) else 1.0
    test = d if pp.segment_on_d else h
    if pp.segmented and test >= pp.threshold:  # Eq. (3), far segment
        w = min(max(pp.b + rho, pp.a * pp.min_weight), pp.a * pp.max_weight)
        return pp.a * ng + w * h, h
    return ng + min(max(rho, pp.min_weight), pp.max_weight) * h, h  # Eq. (3), near segment


# policy ids (the entries and the tables that name them are below the kernel)
P_ZERO, P_OCTILE, P_EUCLIDEAN, P_MANHATTAN, P_CHEBYSHEV, P_IMPROVED = range(6)


@nb.njit(cache=True, inline="always")
def prepare(policy, pp, cx, cy, gx, gy):
    """What a policy computes once per expanded node ``(cx, cy)``: the improved
    policy's direction to the goal (NaN at the goal or without steering); 0 otherwise."""
    if policy == P_IMPROVED and pp.steering and (cx != gx or cy != gy):
        return math.atan2(float(gy - cy), float(gx - cx))
    if policy == P_IMPROVED:
        return np.nan
    return 0.0


@nb.njit(cache=True, inline="always")
def evaluate(policy, pp, ng, cost, cx, cy, dxi, dyi, gx, gy, ang, ga):
    """Dispatch to a policy by its id (an integer, so that the compiled kernel is cached).

    The branch taken is the same for a whole search, so it is perfectly predicted.
    """
    if policy == P_OCTILE:
        return _pol_octile(pp, ng, cost, cx, cy, dxi, dyi, gx, gy, ang, ga)
    if policy == P_IMPROVED:
        return _pol_improved(pp, ng, cost, cx, cy, dxi, dyi, gx, gy, ang, ga)
    if policy == P_EUCLIDEAN:
        return _pol_euclidean(pp, ng, cost, cx, cy, dxi, dyi, gx, gy, ang, ga)
    if policy == P_MANHATTAN:
        return _pol_manhattan(pp, ng, cost, cx, cy, dxi, dyi, gx, gy, ang, ga)
    if policy == P_CHEBYSHEV:
        return _pol_chebyshev(pp, ng, cost, cx, cy, dxi, dyi, gx, gy, ang, ga)
    return _pol_zero(pp, ng, cost, cx, cy, dxi, dyi, gx, gy, ang, ga)


@nb.njit(cache=True, error_model="numpy", inline="always")
def _best_first(
    g,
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
    stop,
    closed_out,
):
    """Best-first search on a reusable cost array.

    Returns ``(status, path as padded node indices, cost, expanded, generated)``.
    The first ``len(closed_out)`` expanded nodes are written to ``closed_out`` in
    the order of expansion (an empty array records nothing; the figures of the
    search use it).

    ``g`` (a :class:`~forestnav.planning.workspace.SearchWorkspace`'s) is the
    padded cost-to-come array, ``+inf`` on every free cell and ``-inf`` on
    blocked ones when the search starts (the checker's template); the search
    writes it and, before it returns, resets every cell it wrote back to
    ``+inf`` from its list of touched cells, so the next query starts clean at a
    cost of what this one generated, not of the map's size. The other arrays
    (heap, heap positions, touched list, parents) are allocated here without
    being filled, so they cost only the pages the search touches; being fresh,
    they also cannot alias ``g``, which keeps the inner loop as tight as a
    search on private arrays. ``wp`` is the padded width; ``start``, ``goal`` and the path are node
    indices on the padded grid (see the module docstring). ``policy`` is a policy
    id (``P_*``); ``prepare(policy, pp, cx, cy, gx, gy) -> ga`` runs once per
    expanded node ``(cx, cy)`` and ``evaluate(policy, pp, g_new, step_cost, cx,
    cy, dx, dy, gx, gy, ang, ga) -> (f, h)`` evaluates its neighbour
    ``(cx + dx, cy + dy)`` (``ang``: the move's direction).

    ``consistent`` declares that the policy's heuristic is consistent (A* with
    an admissible metric and weight 1): a closed node can then be improved only
    at the level of rounding and tie order, so the search does not test for it
    (such a node is simply opened again). Otherwise closed nodes are skipped
    (``reopen=False``) or reopened when a cheaper path reaches them.

    Open-list order: smallest ``f + TIE * h`` first, in an indexed binary heap
    (:mod:`._heap`): a node whose g improves while it is open is re-keyed in
    place, so the heap holds each node at most once and never pops a stale entry.
    After a node is expanded, the best neighbour it improved that was not open is
    kept out of the heap and expanded next when its key is no larger than the
    heap's top, which is exactly what popping would do, without the push and pop.
    ``generated`` counts every improved neighbour, bypassed ones included.
    """
    n = g.shape[0]
    # The path is recovered afterwards by descending g (:func:`_descend`); only
    # reopening keeps parents, to return exactly the path the search built.
    parent = np.empty(n if reopen else 1, dtype=np.int32)
    # indexed heap (decrease-key): at most one entry per node, so n entries and
    # the sentinel after the last one suffice
    hh = np.empty(2 * n + 2, np.float64)
    hi = hh.view(np.int64)
    hh[0] = np.inf
    pos = np.empty(n, dtype=np.int32)
    touched = np.empty(n, dtype=np.int32)  # each cell at most once: when first written
    gy = goal // wp
    gx = goal - gy * wp
    g[start] = 0.0
    touched[0] = start
    nt = 1
    if reopen:
        parent[start] = start
    size = 0
    generated = 1
    expanded = 0
    status = ST_NO_PATH
    skip_closed = not consistent and not reopen
    cur = start
    while True:
        if cur < 0:
            if size == 0:
                break
            cur = hi[1]
            size -= 1
            last_key = hh[2 * size]
            last_node = hi[2 * size + 1]
            hh[2 * size] = np.inf  # the sentinel moves down with the end of the heap
            if size > 0:
                sift_down(hh, hi, pos, 0, size, last_key, last_node)
        pos[cur] = CLOSED
        if expanded < closed_out.shape[0]:
            closed_out[expanded] = cur
        expanded += 1
        if cur == goal:
            status = ST_SUCCESS
            break
        if max_expansions > 0 and expanded >= max_expansions:
            status = ST_LIMIT
            break
        if (expanded & 255) == 0 and stop[0] != 0:  # the time budget ran out
            status = ST_TIME
            break
        cy = cur // wp
        cx = cur - cy * wp
        gc = g[cur]
        ga = prepare(policy, pp, cx, cy, gx, gy)
        best_key = np.inf
        best = -1
        for i in range(8):
            nb_ = cur + offs[i]
            ng = gc + costs[i]
            og = g[nb_]
            if ng >= og:
                continue  # blocked (g = -inf) or no improvement
            if i >= 4 and not corner_cutting:
                if (
                    g[cur + offs[DIAG_A[i - 4]]] == -np.inf
                    or g[cur + offs[DIAG_B[i - 4]]] == -np.inf
                ):
                    continue
            p = -1
            if og != np.inf:  # generated before: open (p >= 0) or closed
                p = pos[nb_]
                if p == CLOSED and skip_closed:
                    continue
            else:
                touched[nt] = nb_  # first written now: reset after the search
                nt += 1
            g[nb_] = ng
            if reopen:
                parent[nb_] = cur
            f, h = evaluate(policy, pp, ng, costs[i], cx, cy, DXT[i], DYT[i], gx, gy, ANGT[i], ga)
            key = f + TIE * h
            generated += 1
            if p >= 0:
                # already open: move the entry to its new key (no duplicate)
                if key <= hh[2 * p]:
                    sift_up(hh, hi, pos, p, key, nb_)
                else:
                    sift_down(hh, hi, pos, p, size, key, nb_)
                continue
            # new, or closed and opened again
            if key < best_key:
                if best < 0:
                    best_key = key
                    best = nb_
                    continue
                key, best_key = best_key, key
                nb_, best = best, nb_
            sift_up(hh, hi, pos, size, key, nb_)
            size += 1
            hh[2 * size] = np.inf
        if best >= 0 and best_key <= hh[0]:  # hh[0] is the sentinel when the heap is empty
            cur = best
        else:
            if best >= 0:
                sift_up(hh, hi, pos, size, best_key, best)
                size += 1
                hh[2 * size] = np.inf
            cur = -1
    cost = g[goal] if status == ST_SUCCESS else np.inf
    if status != ST_SUCCESS:
        path = np.empty(0, dtype=np.int32)
    elif reopen:
        path = _trace(parent, start, goal)
    else:
        path = _descend(g, pos, start, goal, offs, costs, corner_cutting)
    for k in range(nt):  # leave the workspace as the template
        g[touched[k]] = np.inf
    return status, path, cost, expanded, generated


# Compiled entry points, generated: the shared body is inlined into each with the
# policy id as a constant of the entry's closure, so the dispatch in ``evaluate``
# folds away. Two kinds:
#
# * ``consistent=False``: any mode (``reopen`` as given), one inline; used by the
#   weighted and improved searches.
# * ``consistent=True``: the consistent searches (A*, Dijkstra), which run on large
#   maps. Their mode is a constant and the body is inlined twice, once per corner
#   rule, so neither the mode nor the corner test is decided in the inner loop
#   (about 8% faster on 1024x1024 mazes, for about 2 s more of one-time compile).
#
# numba compiles each entry on its first call and caches it (its cache key holds
# the closure's constants, so the entries of one ``def`` do not collide), so a
# process pays only for the entries it uses.
PLAIN_POLICIES = {
    "zero": P_ZERO,
    "octile": P_OCTILE,
    "euclidean": P_EUCLIDEAN,
    "manhattan": P_MANHATTAN,
    "chebyshev": P_CHEBYSHEV,
}
IMPROVED_POLICY = P_IMPROVED


def _make_entry(policy: int, consistent: bool) -> Callable[..., Any]:
    """The compiled entry of one policy and search kind (see the comment above)."""
    if consistent:

        @nb.njit(cache=True, error_model="numpy", nogil=True)
        def consistent_entry(
            g, wp, start, goal, offs, costs, corner_cutting, pp, reopen, max_exp, stop, rec
        ):
            if corner_cutting:
                return _best_first(
                    g, wp, start, goal, offs, costs, True, policy, pp, False, True, max_exp, stop,
                    rec,
                )  # fmt: skip
            return _best_first(
                g, wp, start, goal, offs, costs, False, policy, pp, False, True, max_exp, stop,
                rec,
            )  # fmt: skip

        return consistent_entry

    @nb.njit(cache=True, error_model="numpy", nogil=True)
    def general_entry(
        g, wp, start, goal, offs, costs, corner_cutting, pp, reopen, max_exp, stop, rec
    ):
        return _best_first(
            g, wp, start, goal, offs, costs, corner_cutting, policy, pp, reopen, False, max_exp,
            stop, rec,
        )  # fmt: skip

    return general_entry


_ENTRIES = {
    (p, c): _make_entry(p, c)
    for p in (P_ZERO, P_OCTILE, P_EUCLIDEAN, P_MANHATTAN, P_CHEBYSHEV, P_IMPROVED)
    for c in (False, True)
    if not (c and p == P_IMPROVED)
}


def _make_batch_entry(policy: int, consistent: bool) -> Callable[..., Any]:
    """A compiled loop over many queries of one policy on one workspace (``plan_many``).

    The body of one query is :func:`_best_first` inlined; the improved policy's
    per-query parameters (``L`` and the segment threshold) come in as arrays.
    Returns per-query status codes, costs, expansions and generations, and the
    paths as one flat array of padded node indices with ``offsets``.
    """

    @nb.njit(cache=True, error_model="numpy", nogil=True)
    def batch_entry(g, wp, starts, goals, offs, costs, cc, pp, big_l, thr, reopen, max_exp, stop):
        nq = starts.shape[0]
        codes = np.empty(nq, np.int64)
        cost_out = np.empty(nq, np.float64)
        exp_out = np.empty(nq, np.int64)
        gen_out = np.empty(nq, np.int64)
        offsets = np.zeros(nq + 1, np.int64)
        flat = np.empty(1024, np.int32)
        no_rec = np.empty(0, np.int32)  # the batch records no expansions
        for q in range(nq):
            p = PolicyParams(
                pp.w, pp.a, pp.b, thr[q], pp.segment_on_d, pp.segmented, pp.dynamic,
                pp.steering, pp.k, big_l[q], pp.h_kind, pp.min_weight, pp.max_weight,
            )  # fmt: skip
            if consistent:
                if cc:
                    st, path, c, e, n = _best_first(
                        g, wp, starts[q], goals[q], offs, costs, True, policy, p, False, True,
                        max_exp, stop, no_rec,
                    )  # fmt: skip
                else:
                    st, path, c, e, n = _best_first(
                        g, wp, starts[q], goals[q], offs, costs, False, policy, p, False, True,
                        max_exp, stop, no_rec,
                    )  # fmt: skip
            else:
                st, path, c, e, n = _best_first(
                    g, wp, starts[q], goals[q], offs, costs, cc, policy, p, reopen, False,
                    max_exp, stop, no_rec,
                )  # fmt: skip
            codes[q] = st
            cost_out[q] = c
            exp_out[q] = e
            gen_out[q] = n
            need = offsets[q] + path.shape[0]
            if need > flat.shape[0]:
                bigger = np.empty(max(2 * flat.shape[0], need), np.int32)
                bigger[: offsets[q]] = flat[: offsets[q]]
                flat = bigger
            flat[offsets[q] : need] = path
            offsets[q + 1] = need
        return codes, cost_out, exp_out, gen_out, flat[: offsets[nq]].copy(), offsets

    return batch_entry


_BATCH: dict[tuple[int, bool], Callable[..., Any]] = {}


def batch_entry(policy: int, *, consistent: bool, reopen: bool) -> Callable[..., Any]:
    """The compiled many-query loop of a policy and mode (made on first use)."""
    key = (policy, bool(consistent and not reopen and policy != P_IMPROVED))
    if key not in _BATCH:
        _BATCH[key] = _make_batch_entry(*key)
    return _BATCH[key]


def search_entry(policy: int, *, consistent: bool, reopen: bool) -> Callable[..., Any]:
    """The compiled search of policy ``policy`` (a ``P_*`` id) for this mode.

    A consistent search without reopening gets the specialised entry. Every
    entry takes ``(g, wp, start, goal, offs, costs, corner_cutting, pp, reopen,
    max_expansions, stop)`` (``g`` from a
    :class:`~forestnav.planning.workspace.SearchWorkspace`) and returns what
    :func:`_best_first` returns.
    """
    return _ENTRIES[(policy, bool(consistent and not reopen and policy != P_IMPROVED))]


@nb.njit(cache=True)
def _descend(
    g: NDArray[np.float64],
    pos: NDArray[np.int32],
    start: int,
    goal: int,
    offs: NDArray[np.int64],
    costs: NDArray[np.float64],
    corner_cutting: bool,
) -> NDArray[np.int32]:
    """The path from ``start`` to ``goal`` recovered from the g values of a search.

    Without reopening, a closed node's g never changes (the ``skip`` mode), so
    the node ``w`` that last lowered ``g[v]`` still satisfies ``g[w] + cost ==
    g[v]`` exactly: from ``v = goal`` the walk steps to the first closed
    neighbour (in the neighbour order, by a legal move: the corner rule applies)
    with that equality, which retraces the search's own path. A consistent search
    may lower a closed node's g afterwards (by rounding or tie order, at the
    ulp level); where no exact predecessor is left, the walk takes the first
    generated neighbour with ``g[u] + cost <= g[v]``, which always exists because
    g values only decrease. Either way every step lowers g by at least its own
    cost, so the walk ends at the start (the only node with ``g = 0``) and the
    path costs at most ``g[goal]``. ``pos`` tells closed nodes (``CLOSED``) and is
    read only where g is finite.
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
        fallback = -1
        for i in range(8):
            u = v + offs[i]
            gu = g[u]
            if gu < 0.0:
                continue  # blocked (-inf)
            d = gu + costs[i]
            if d > gv:
                continue  # not a predecessor (or never generated: g = +inf)
            if i >= 4 and not corner_cutting:
                if g[v + offs[DIAG_A[i - 4]]] == -np.inf or g[v + offs[DIAG_B[i - 4]]] == -np.inf:
                    continue
            if d == gv and pos[u] == CLOSED:
                nxt = u
                break  # the exact parent relation, the usual case
            if fallback < 0:
                fallback = u
        if nxt < 0:
            nxt = fallback
        if nxt < 0:  # cannot happen for a finished search; guard against a broken invariant
            return np.empty(0, dtype=np.int32)
        v = nxt
    out = np.empty(count, dtype=np.int32)
    for i in range(count):
        out[i] = rev[count - 1 - i]
    return out


@nb.njit(cache=True)
def node_cells(
    nodes: NDArray[np.int32],
    wp: int,
    origin_x: float = 0.0,
    origin_y: float = 0.0,
    resolution: float = 1.0,
    height: int = 0,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Padded node indices to ``N x 2`` cells ``(x, y)`` and world metres ``(X, Y)``.

    The world conversion is :meth:`forestnav.maps.GridMap.cell_to_world` (origin at
    the map's lower-left corner, ``height`` rows), done in the same pass.
    """
    cells = np.empty((nodes.shape[0], 2), np.float64)
    world = np.empty((nodes.shape[0], 2), np.float64)
    for i in range(nodes.shape[0]):
        q = nodes[i]
        y = q // wp
        cx = float(q - y * wp - 1)
        cy = float(y - 1)
        cells[i, 0] = cx
        cells[i, 1] = cy
        world[i, 0] = origin_x + (cx + 0.5) * resolution
        world[i, 1] = origin_y + (height - 0.5 - cy) * resolution
    return cells, world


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


@nb.njit(cache=True, error_model="numpy", nogil=True)
def theta_star_kernel(
    occ: NDArray[np.bool_],
    g: NDArray[np.float64],
    start: int,
    goal: int,
    offs: NDArray[np.int64],
    dxs: NDArray[np.int64],
    dys: NDArray[np.int64],
    costs: NDArray[np.float64],
    w: float,
    corner_cutting: bool,
    max_expansions: int,
    stop: NDArray[np.uint8],
) -> tuple[int, NDArray[np.int32], float, int, int]:
    """Basic Theta* (Nash et al. 2007) on the 8-connected grid, Euclidean heuristic.

    When the parent of the expanded node sees the neighbour (the project's
    :func:`~forestnav.collision.segment_free_rule`, strict unless
    ``corner_cutting``), the neighbour is linked to that parent with the
    straight-line cost; otherwise to the expanded node by a grid move, under
    the same corner rule. Same padded layout (``g`` a fresh copy of the
    template), heap and key as :func:`best_first`.
    """
    wp = occ.shape[1] + 2
    n = g.shape[0]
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
        if (expanded & 255) == 0 and stop[0] != 0:
            status = ST_TIME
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
            if i >= 4 and not corner_cutting:
                if (
                    g[cur + offs[DIAG_A[i - 4]]] == -np.inf
                    or g[cur + offs[DIAG_B[i - 4]]] == -np.inf
                ):
                    continue
            nx = cx + dxs[i]
            ny = cy + dys[i]
            if par != cur and segment_free_rule(
                occ, float(px - 1), float(py - 1), float(nx - 1), float(ny - 1), not corner_cutting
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
