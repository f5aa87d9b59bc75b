"""The compiled best-first search in 3D: the policies of the 2D kernel on a voxel map.

A 3D twin of :mod:`forestnav.planning._kernel`, kept apart because the 2D body is
specialised for its eight neighbours (unrolled corner test, two-axis node
arithmetic, neighbour order baked into its entries) and is being tuned on its
own; a dimension-generic body would slow the 2D inner loop. What does not depend
on the dimension is shared: the indexed heap and its tie rule
(:mod:`forestnav.planning._heap`), the policy parameters
(:class:`~forestnav.planning._kernel.PolicyParams`), the policy ids and the
paper's segmented weighting, Eq. (3), written once here without any coordinate
(:func:`improved_weighting`; a test checks that the 3D policy equals the 2D one
on planar moves).

Grid layout: a flat cost-to-come array ``g`` over the occupancy padded by
:data:`PAD` blocked voxels on every side, strides ``sy = nx + 2 PAD`` and ``sz =
sy (ny + 2 PAD)``; voxel ``(x, y, z)`` is node ``(z + PAD) sz + (y + PAD) sy + x +
PAD``. Blocked voxels hold ``g = -inf``, free ones ``+inf`` (:func:`padded_g3`).

Moves
-----
A move set is a :class:`MoveTable`: per move its offset ``(dx, dy, dz)``, its
Euclidean cost and the *box*: the voxels besides its source and target that a
straight motion along it touches under the strict rule
(:func:`~forestnav.collision.voxel.segment_blocker3`, computed by the walker
itself). A move is allowed only when its target and its whole box are free. For
the 26 unit moves the box and the two ends make up the move's bounding box (2
voxels for a face move, 4 for an edge move, 8 for a corner move): the 3D
no-corner-cutting rule. :func:`move_table` builds the set for a connectivity and
a climb limit; see its docstring for which moves remain.

Deterministic tie-breaking as in 2D: the open list pops the smallest
``f + 2**-30 h``; exact ties go by the heap's fixed sift order.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from typing import Any, NamedTuple

import numba as nb
import numpy as np
from numpy.typing import NDArray

from forestnav.collision.voxel import segment_blocker3, segment_valid3
from forestnav.errors import InvalidParameterError
from forestnav.planning._heap import TIE, grow, pop, push, sift_down, sift_up
from forestnav.planning._kernel import (
    CLOSED,
    H_CHEBYSHEV,
    H_EUCLIDEAN,
    H_MANHATTAN,
    H_OCTILE,
    HEURISTICS,
    P_EUCLIDEAN,
    P_IMPROVED,
    P_MANHATTAN,
    P_OCTILE,
    P_ZERO,
    PLAIN_POLICIES,
    ST_LIMIT,
    ST_NO_PATH,
    ST_SUCCESS,
    ST_TIME,
    PolicyParams,
)

__all__ = [
    "HEURISTICS",
    "PAD",
    "PLAIN_POLICIES",
    "MoveTable",
    "PolicyParams",
    "climb_angle_deg",
    "hdist3",
    "improved_weighting",
    "move_table",
    "node_voxels",
    "padded_g3",
    "search_entry3",
    "theta_star_kernel3",
]

#: blocked border of the padded grid: room for the longest move (two voxels)
PAD = 2

SQRT2 = math.sqrt(2.0)
SQRT3 = math.sqrt(3.0)


@nb.njit(cache=True, error_model="numpy")
def padded_g3(occ: NDArray[np.bool_]) -> NDArray[np.float64]:
    """Cost-to-come array on the padded grid: ``+inf`` on free voxels, ``-inf`` elsewhere."""
    nz, ny, nx = occ.shape
    sy = nx + 2 * PAD
    sz = sy * (ny + 2 * PAD)
    g = np.full(sz * (nz + 2 * PAD), -np.inf)
    for z in range(nz):
        for y in range(ny):
            row = (z + PAD) * sz + (y + PAD) * sy + PAD
            for x in range(nx):
                if not occ[z, y, x]:
                    g[row + x] = np.inf
    return g


# ------------------------------------------------------------------- moves
class MoveTable(NamedTuple):
    """A move set: offsets, costs and the box of voxels each move must find free.

    ``dx, dy, dz``: ``(M,)`` offsets in voxels (y grows southwards, z upwards);
    ``cost``: ``(M,)`` Euclidean lengths; the box of move ``i`` is
    ``box_dx/dy/dz[box_start[i]:box_start[i + 1]]`` (offsets from the source; the
    source and the target are left out: the search reads the target's own ``g``,
    ``-inf`` when blocked); ``long``: True when the set has moves longer than one
    voxel along an axis (then the 26-connected octile distance is no lower bound).
    """

    dx: NDArray[np.int64]
    dy: NDArray[np.int64]
    dz: NDArray[np.int64]
    cost: NDArray[np.float64]
    box_start: NDArray[np.int64]
    box_dx: NDArray[np.int64]
    box_dy: NDArray[np.int64]
    box_dz: NDArray[np.int64]
    long: bool

    @property
    def size(self) -> int:
        """Number of moves."""
        return int(self.dx.shape[0])

    def offsets(self, sy: int, sz: int) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """Flat node offsets of the moves and of their boxes for padded strides ``sy, sz``."""
        return (
            np.ascontiguousarray(self.dz * sz + self.dy * sy + self.dx),
            np.ascontiguousarray(self.box_dz * sz + self.box_dy * sy + self.box_dx),
        )


def climb_angle_deg(dx: float, dy: float, dz: float) -> float:
    """Climb angle of a move on cubic voxels, ``atan(|dz| / hypot(dx, dy))`` in degrees.

    >>> [round(climb_angle_deg(*m), 2) for m in [(1, 0, 0), (1, 1, 1), (1, 0, 1), (0, 0, 1)]]
    [0.0, 35.26, 45.0, 90.0]
    """
    return math.degrees(math.atan2(abs(dz), math.hypot(dx, dy)))


def _box(dx: int, dy: int, dz: int) -> list[tuple[int, int, int]]:
    """The voxels that the motion 0 -> (dx, dy, dz) touches besides its source and target.

    Found by the walker itself: a voxel is in the box when the motion is blocked on a
    map where only that voxel is.
    """
    span = 2 * PAD + 1
    out = []
    for oz in range(-PAD, PAD + 1):
        for oy in range(-PAD, PAD + 1):
            for ox in range(-PAD, PAD + 1):
                if (ox, oy, oz) in ((0, 0, 0), (dx, dy, dz)):
                    continue
                occ = np.zeros((span, span, span), bool)
                occ[oz + PAD, oy + PAD, ox + PAD] = True
                free, *_ = segment_blocker3(occ, PAD, PAD, PAD, PAD + dx, PAD + dy, PAD + dz)
                if not free:
                    out.append((ox, oy, oz))
    return out


@functools.lru_cache(maxsize=32)
def move_table(connectivity: int = 26, max_climb_deg: float = 90.0) -> MoveTable:
    """The moves of a 3D search for a neighbourhood and a climb limit.

    Parameters
    ----------
    connectivity
        26 (faces, edges and corners of the voxel: costs 1, sqrt 2, sqrt 3) or 6
        (faces only).
    max_climb_deg
        Moves climbing or descending more steeply are left out (90: none is).

    Which moves remain. On cubic voxels a move ``(dx, dy, dz)`` climbs at
    ``atan(|dz| / hypot(dx, dy))``: the 8 level moves at 0 degrees, the 8 corner
    moves ``(+-1, +-1, +-1)`` at 35.26, the 8 edge moves that climb (``(+-1, 0,
    +-1)``, ``(0, +-1, +-1)``) at 45 and the 2 vertical moves at 90. So a limit
    below 35.26 degrees keeps 8 of the 26, from 35.26 below 45 keeps 16, from 45
    below 90 keeps 24, and 90 keeps all 26 (6-connectivity: 4 below 90, 6 at 90).
    A set without any climbing move would confine the search to its start
    layer, so below 35.26 degrees (26-connectivity) the climbing moves of the
    next ring are added: ``(dx, dy, +-1)`` with ``max(|dx|, |dy|) = 2`` that keep
    the limit: ``(+-2, +-2, +-1)`` (19.47 degrees, 8 moves) from 19.47 degrees,
    ``(+-2, +-1, +-1)`` and ``(+-1, +-2, +-1)`` (24.09, 16 moves) from 24.09, and
    ``(+-2, 0, +-1)``, ``(0, +-2, +-1)`` (26.57, 8 moves) from 26.57; at the
    default flight limit of 30 degrees that is 8 + 32 = 40 moves. Their box is the
    voxels the straight motion touches (not their whole bounding box). Below
    19.47 degrees nothing climbs: the search stays in its layer.

    Order: by cost, then by ``(dz, dy, dx)``.

    Examples
    --------
    >>> [move_table(26, a).size for a in (90, 60, 40, 30, 20, 10)]
    [26, 24, 16, 40, 16, 8]
    >>> t = move_table(26, 90)
    >>> sorted({int(t.box_start[i + 1] - t.box_start[i]) for i in range(t.size)})
    [0, 2, 6]
    """
    if connectivity not in (6, 26):
        raise InvalidParameterError(
            f"connectivity of a voxel search must be 6 or 26, got {connectivity}",
            field="connectivity",
        )
    limit = float(max_climb_deg)
    tol = 1e-9
    moves = []
    for dz in (-1, 0, 1):
        for dy in (-1, 0, 1):
            for dx in (-1, 0, 1):
                if (dx, dy, dz) == (0, 0, 0):
                    continue
                if connectivity == 6 and abs(dx) + abs(dy) + abs(dz) > 1:
                    continue
                if climb_angle_deg(dx, dy, dz) <= limit + tol:
                    moves.append((dx, dy, dz))
    long = False
    if connectivity == 26 and not any(m[2] for m in moves):
        for dz in (-1, 1):
            for dy in range(-2, 3):
                for dx in range(-2, 3):
                    if max(abs(dx), abs(dy)) == 2 and climb_angle_deg(dx, dy, dz) <= limit + tol:
                        moves.append((dx, dy, dz))
                        long = True
    moves.sort(key=lambda m: (m[0] ** 2 + m[1] ** 2 + m[2] ** 2, m[2], m[1], m[0]))
    boxes = [_box(*m) for m in moves]
    starts = np.zeros(len(moves) + 1, np.int64)
    starts[1:] = np.cumsum([len(b) for b in boxes])
    flat = [v for b in boxes for v in b]
    arr = np.asarray(moves, dtype=np.int64).reshape(-1, 3)
    bx = np.asarray(flat, dtype=np.int64).reshape(-1, 3)
    return MoveTable(
        np.ascontiguousarray(arr[:, 0]),
        np.ascontiguousarray(arr[:, 1]),
        np.ascontiguousarray(arr[:, 2]),
        np.sqrt((arr * arr).sum(axis=1)).astype(np.float64),
        starts,
        np.ascontiguousarray(bx[:, 0]),
        np.ascontiguousarray(bx[:, 1]),
        np.ascontiguousarray(bx[:, 2]),
        long,
    )


# -------------------------------------------------------------- heuristics
@nb.njit(cache=True, inline="always")
def hdist3(kind: int, dx: float, dy: float, dz: float) -> float:
    """Distance-based heuristic for absolute offsets (voxels); octile is the 26-connected one.

    Octile: with ``a >= b >= c`` the sorted offsets, ``a + (sqrt 2 - 1) b +
    (sqrt 3 - sqrt 2) c``, the exact cost on an empty 26-connected map.
    """
    if kind == H_OCTILE:
        a = max(dx, dy, dz)
        c = min(dx, dy, dz)
        b = dx + dy + dz - a - c
        return a + (1.4142135623730951 - 1.0) * b + (1.7320508075688772 - 1.4142135623730951) * c
    if kind == H_EUCLIDEAN:
        return math.sqrt(dx * dx + dy * dy + dz * dz)
    if kind == H_MANHATTAN:
        return dx + dy + dz
    if kind == H_CHEBYSHEV:
        return max(dx, dy, dz)
    return 0.0


@nb.njit(cache=True, inline="always")
def improved_weighting(pp: Any, ng: float, h: float, d: float) -> tuple[float, float]:
    """The paper's Eq. (3) from ``g``, ``h`` and the distance ``d`` to the goal: ``(f, h)``.

    Far segment (``h >= threshold``, or ``d`` with ``segment_on_d``):
    ``f = a g + (b + d/L) h``; near segment: ``f = g + (d/L) h``; ``d/L`` is 1
    without the dynamic weight, and the weight of ``h`` relative to that of ``g``
    is clamped to ``[min_weight, max_weight]`` in both (see
    :class:`~forestnav.planning.grid_search.ImprovedAStarConfig`). Nothing here
    depends on the dimension; the 2D kernel's ``_pol_improved`` ends with the same
    lines.
    """
    rho = d / pp.big_l if (pp.dynamic and pp.big_l > 0.0) else 1.0
    test = d if pp.segment_on_d else h
    if pp.segmented and test >= pp.threshold:  # Eq. (3), far segment
        w = min(max(pp.b + rho, pp.a * pp.min_weight), pp.a * pp.max_weight)
        return pp.a * ng + w * h, h
    return ng + min(max(rho, pp.min_weight), pp.max_weight) * h, h  # Eq. (3), near segment


@nb.njit(cache=True)
def _pol_improved3(pp, ng, cost, cx, cy, cz, dxi, dyi, dzi, gx, gy, gz):
    """The improved policy in 3D: Eq. (4)-(6) with beta measured between 3D vectors."""
    ddx = float(abs(cx + dxi - gx))
    ddy = float(abs(cy + dyi - gy))
    ddz = float(abs(cz + dzi - gz))
    hd = hdist3(pp.h_kind, ddx, ddy, ddz)
    h = hd
    if pp.steering:
        vx = float(gx - cx)
        vy = float(gy - cy)
        vz = float(gz - cz)
        nv = math.sqrt(vx * vx + vy * vy + vz * vz)
        if nv > 0.0:
            cb = (dxi * vx + dyi * vy + dzi * vz) / (nv * cost)
            cb = min(1.0, max(-1.0, cb))
            h = (1.0 + pp.k * math.acos(cb)) * hd  # Eq. (6), beta from Eq. (4)
    d = math.sqrt(ddx * ddx + ddy * ddy + ddz * ddz)
    return improved_weighting(pp, ng, h, d)


@nb.njit(cache=True, inline="always")
def evaluate3(policy, pp, ng, cost, cx, cy, cz, dxi, dyi, dzi, gx, gy, gz):
    """``(f, h)`` of the neighbour ``c + d`` under policy ``policy`` (a ``P_*`` id)."""
    if policy == P_IMPROVED:
        return _pol_improved3(pp, ng, cost, cx, cy, cz, dxi, dyi, dzi, gx, gy, gz)
    if policy == P_ZERO:
        return ng, 0.0
    ax = float(abs(cx + dxi - gx))
    ay = float(abs(cy + dyi - gy))
    az = float(abs(cz + dzi - gz))
    if policy == P_OCTILE:
        h = pp.w * hdist3(H_OCTILE, ax, ay, az)
    elif policy == P_EUCLIDEAN:
        h = pp.w * hdist3(H_EUCLIDEAN, ax, ay, az)
    elif policy == P_MANHATTAN:
        h = pp.w * hdist3(H_MANHATTAN, ax, ay, az)
    else:
        h = pp.w * hdist3(H_CHEBYSHEV, ax, ay, az)
    return ng + h, h


# ----------------------------------------------------------------- search
@nb.njit(cache=True, inline="always")
def _box_free(g, cur, box_off, b0, b1):
    for q in range(b0, b1):
        if g[cur + box_off[q]] == -np.inf:
            return False
    return True


@nb.njit(cache=True, error_model="numpy", inline="always")
def _best_first3(
    g, sy, sz, start, goal, offs, costs, mdx, mdy, mdz, box_start, box_off,
    policy, pp, reopen, consistent, max_expansions, stop,
):  # fmt: skip
    """Best-first search on a reusable padded cost array: the 2D ``_best_first`` in 3D.

    Returns ``(status, path as padded node indices, cost, expanded, generated)``.
    ``g`` is a workspace's copy of the checker's template and is left as the
    template (every written node reset from the touched list). A move ``i`` to a
    neighbour that improves is taken only when every voxel of its box is free.
    Open list, bypass of the best new neighbour, reopening and the consistent
    mode are those of the 2D body (see its docstring).
    """
    n = g.shape[0]
    m = offs.shape[0]
    parent = np.empty(n if reopen else 1, dtype=np.int32)
    hh = np.empty(2 * n + 2, np.float64)
    hi = hh.view(np.int64)
    hh[0] = np.inf
    pos = np.empty(n, dtype=np.int32)
    touched = np.empty(n, dtype=np.int32)
    gz_ = goal // sz
    rem = goal - gz_ * sz
    gy_ = rem // sy
    gx_ = rem - gy_ * sy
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
            hh[2 * size] = np.inf
            if size > 0:
                sift_down(hh, hi, pos, 0, size, last_key, last_node)
        pos[cur] = CLOSED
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
        cz = cur // sz
        rem = cur - cz * sz
        cy = rem // sy
        cx = rem - cy * sy
        gc = g[cur]
        best_key = np.inf
        best = -1
        for i in range(m):
            nb_ = cur + offs[i]
            ng = gc + costs[i]
            og = g[nb_]
            if ng >= og:
                continue  # blocked (g = -inf) or no improvement
            if not _box_free(g, cur, box_off, box_start[i], box_start[i + 1]):
                continue
            p = -1
            if og != np.inf:
                p = pos[nb_]
                if p == CLOSED and skip_closed:
                    continue
            else:
                touched[nt] = nb_
                nt += 1
            g[nb_] = ng
            if reopen:
                parent[nb_] = cur
            f, h = evaluate3(
                policy, pp, ng, costs[i], cx, cy, cz, mdx[i], mdy[i], mdz[i], gx_, gy_, gz_
            )
            key = f + TIE * h
            generated += 1
            if p >= 0:
                if key <= hh[2 * p]:
                    sift_up(hh, hi, pos, p, key, nb_)
                else:
                    sift_down(hh, hi, pos, p, size, key, nb_)
                continue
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
        if best >= 0 and best_key <= hh[0]:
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
        path = _trace3(parent, start, goal)
    else:
        path = _descend3(g, pos, start, goal, offs, costs, box_start, box_off)
    for k in range(nt):
        g[touched[k]] = np.inf
    return status, path, cost, expanded, generated


def _make_entry3(policy: int, consistent: bool) -> Callable[..., Any]:
    """The compiled entry of one policy and search kind (the policy id a closure constant).

    The consistent kind (A*, Dijkstra) passes its mode as literals, so that the
    tests of the mode fold away from the inner loop.
    """
    if consistent:

        @nb.njit(cache=True, error_model="numpy", nogil=True)
        def consistent3(
            g, sy, sz, start, goal, offs, costs, mdx, mdy, mdz, bs, bo, pp, reopen, max_exp, stop
        ):
            return _best_first3(
                g, sy, sz, start, goal, offs, costs, mdx, mdy, mdz, bs, bo,
                policy, pp, False, True, max_exp, stop,
            )  # fmt: skip

        return consistent3

    @nb.njit(cache=True, error_model="numpy", nogil=True)
    def general3(
        g, sy, sz, start, goal, offs, costs, mdx, mdy, mdz, bs, bo, pp, reopen, max_exp, stop
    ):
        return _best_first3(
            g, sy, sz, start, goal, offs, costs, mdx, mdy, mdz, bs, bo,
            policy, pp, reopen, False, max_exp, stop,
        )  # fmt: skip

    return general3


_ENTRIES: dict[tuple[int, bool], Callable[..., Any]] = {}


def search_entry3(policy: int, *, consistent: bool, reopen: bool) -> Callable[..., Any]:
    """The compiled 3D search of policy ``policy`` (made on first use).

    Every entry takes ``(g, sy, sz, start, goal, offs, costs, dx, dy, dz,
    box_start, box_off, pp, reopen, max_expansions, stop)`` (``stop``: the time
    budget's flag, :mod:`forestnav.planning.budget`).
    """
    key = (policy, bool(consistent and not reopen and policy != P_IMPROVED))
    if key not in _ENTRIES:
        _ENTRIES[key] = _make_entry3(*key)
    return _ENTRIES[key]


@nb.njit(cache=True)
def _descend3(g, pos, start, goal, offs, costs, box_start, box_off):
    """The path recovered from the g values of a search (the 2D ``_descend`` in 3D).

    From ``v = goal`` step to the first closed neighbour ``u = v + offs[i]`` (a
    legal move: its box, seen from ``v``, is free; the move set is symmetric and a
    motion touches the same voxels both ways) with ``g[u] + cost == g[v]``, else
    to the first generated one with ``g[u] + cost <= g[v]``.
    """
    rev = np.empty(64, np.int32)
    count = 0
    v = goal
    m = offs.shape[0]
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
        for i in range(m):
            u = v + offs[i]
            gu = g[u]
            if gu < 0.0:
                continue
            d = gu + costs[i]
            if d > gv:
                continue
            if not _box_free(g, v, box_off, box_start[i], box_start[i + 1]):
                continue
            if d == gv and pos[u] == CLOSED:
                nxt = u
                break
            if fallback < 0:
                fallback = u
        if nxt < 0:
            nxt = fallback
        if nxt < 0:
            return np.empty(0, dtype=np.int32)
        v = nxt
    out = np.empty(count, dtype=np.int32)
    for i in range(count):
        out[i] = rev[count - 1 - i]
    return out


@nb.njit(cache=True)
def _trace3(parent: NDArray[np.int32], start: int, goal: int) -> NDArray[np.int32]:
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
def node_voxels(nodes: NDArray[np.int32], sy: int, sz: int) -> NDArray[np.float64]:
    """Padded node indices to ``(N, 3)`` voxels ``(x, y, z)``."""
    out = np.empty((nodes.shape[0], 3), np.float64)
    for i in range(nodes.shape[0]):
        q = nodes[i]
        z = q // sz
        rem = q - z * sz
        y = rem // sy
        out[i, 0] = float(rem - y * sy - PAD)
        out[i, 1] = float(y - PAD)
        out[i, 2] = float(z - PAD)
    return out


# ----------------------------------------------------------------- Theta*
@nb.njit(cache=True, error_model="numpy", nogil=True)
def theta_star_kernel3(
    occ, climb_tan, g, sy, sz, start, goal, offs, costs, mdx, mdy, mdz,
    box_start, box_off, w, max_expansions, stop,
):  # fmt: skip
    """Basic Theta* (Nash et al. 2007) in 3D, Euclidean heuristic.

    When the parent of the expanded node sees the neighbour (the checker's motion
    rule, :func:`~forestnav.collision.voxel.segment_valid3`: collision-free and
    within the climb limit), the neighbour is linked to that parent with the
    straight-line cost; otherwise to the expanded node by a move of the move set.
    ``g`` is a fresh copy of the template; heap and key as the 2D Theta*.
    """
    n = g.shape[0]
    m = offs.shape[0]
    parent = np.empty(n, dtype=np.int32)
    closed = np.zeros(n, dtype=np.uint8)
    hk = np.empty(4096, np.float64)
    hn = np.empty(4096, np.int32)
    gz_ = goal // sz
    rem = goal - gz_ * sz
    gy_ = rem // sy
    gx_ = rem - gy_ * sy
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
        cz = cur // sz
        rem = cur - cz * sz
        cy = rem // sy
        cx = rem - cy * sy
        par = parent[cur]
        pz = par // sz
        rem = par - pz * sz
        py = rem // sy
        px = rem - py * sy
        for i in range(m):
            nb_ = cur + offs[i]
            if g[nb_] == -np.inf or closed[nb_]:
                continue
            if not _box_free(g, cur, box_off, box_start[i], box_start[i + 1]):
                continue
            nx = cx + mdx[i]
            ny = cy + mdy[i]
            nz = cz + mdz[i]
            if par != cur and segment_valid3(
                occ, climb_tan,
                float(px - PAD), float(py - PAD), float(pz - PAD),
                float(nx - PAD), float(ny - PAD), float(nz - PAD),
            ):  # fmt: skip
                ng = g[par] + math.sqrt(float((nx - px) ** 2 + (ny - py) ** 2 + (nz - pz) ** 2))
                via = par
            else:
                ng = g[cur] + costs[i]
                via = cur
            if ng >= g[nb_]:
                continue
            g[nb_] = ng
            parent[nb_] = via
            h = w * hdist3(
                H_EUCLIDEAN, float(abs(nx - gx_)), float(abs(ny - gy_)), float(abs(nz - gz_))
            )
            if size >= hk.shape[0]:
                hk, hn = grow(hk, hn)
            push(hk, hn, size, ng + h + TIE * h, nb_)
            size += 1
            generated += 1
    if status != ST_SUCCESS:
        return status, np.empty(0, dtype=np.int32), np.inf, expanded, generated
    return status, _trace3(parent, start, goal), g[goal], expanded, generated
