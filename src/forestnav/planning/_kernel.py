"""The one compiled best-first search of forestnav, on grids and on voxel maps.

Traditional A*, Dijkstra, fixed-weight A* and the paper's improved A* are
*policies* of one best-first search (:func:`search_entry`): the evaluation
function and heuristic are chosen by a policy id, and their parameters travel
as one :class:`PolicyParams` named tuple, not as copies of the loop. One body
(``_best_first``) serves both dimensions. What depends on the dimension is a
handful of inline pieces (how a node index decodes into coordinates, the
corner rule of a move, the heuristics and the steering angle), each written
once per dimension and chosen while the body is compiled: the entry passes the
dimension as a constant, each piece branches on it, and the branch of the other
dimension folds away in the entry's machine code (Theta*'s line-of-sight
walkers take occupancy arrays of their own rank, so it gets both, one a
placeholder). :func:`_make_entry` generates the compiled entry points, one per
dimension, policy and search kind; numba caches each (the dimension and the
policy id are constants of the entry's closure, which its cache key includes).
The many-query loop (:func:`batch_entry`) and Theta* (:func:`theta_star_entry`)
are built the same way.

Layout. The search works on a flat cost-to-come array ``g`` over the occupancy
padded with blocked cells (row-major; strides ``sy`` and ``sz``), so a
neighbour is ``node + offset`` with no bounds test. In 2D the pad is one cell,
``sy = W + 2``, and cell ``(x, y)`` is node ``(y + 1) sy + x + 1``; in 3D it is
:data:`PAD` voxels (room for the two-voxel climbing moves), ``sy = nx + 4``,
``sz = sy (ny + 4)``, and voxel ``(x, y, z)`` is node ``(z + 2) sz + (y + 2) sy +
x + 2``. Blocked cells hold ``g = -inf``, free ones ``+inf``
(:func:`padded_g`), so the occupancy is read only once, to build ``g``.

Moves. In 2D the eight neighbours in the order E, W, S, N, SE, SW, NE, NW (y
grows downwards; the first four are the 4-connected moves); a diagonal move
needs both orthogonal neighbours free unless ``corner_cutting`` is set (then
only the target; the rule of pyastar2d and many game-grid libraries). In 3D a
:class:`MoveTable` (:func:`move_table`): per move its offset, its Euclidean cost
and its *box*, the voxels besides its ends that a straight motion along it
touches under the strict rule; a move is allowed only when its target and its
whole box are free.

Deterministic tie-breaking: the open list pops the smallest ``f + 2**-30 h``
(ties in f go to the node nearer the goal); exact ties in that key go by the
heap's fixed sift order, so a search is repeatable (see
:mod:`forestnav.planning._heap`).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from typing import Any, NamedTuple

import numba as nb
import numpy as np
from numpy.typing import NDArray

from forestnav.collision.segment import segment_free_rule
from forestnav.collision.voxel import segment_blocker3, segment_valid3
from forestnav.errors import InvalidParameterError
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
#: blocked border of the padded voxel grid: room for the longest move (two voxels)
PAD = 2

# ------------------------------------------------------------------ 2D moves
DXT = (1, -1, 0, 0, 1, -1, 1, -1)
DYT = (0, 0, 1, -1, 1, 1, -1, -1)
#: the direction of each move, atan2(dy, dx) (for the steering angle of Eq. 4)
ANGT = tuple(math.atan2(dy, dx) for dx, dy in zip(DXT, DYT, strict=True))
#: the direction to the goal, ``atan2(dy, dx)``, of every integer offset within
#: ``ATAN_REACH`` cells in x and in y, row ``dy + ATAN_REACH``, column ``dx + ATAN_REACH``:
#: the 2D improved policy reads it instead of calling atan2 once per expanded node
#: (about a third of its cost per node on the paper's 40x40 maps); the same
#: values (``tests/test_astar.py`` checks them against the compiled ``math.atan2``)
ATAN_REACH = 64
_dy, _dx = np.mgrid[-ATAN_REACH : ATAN_REACH + 1, -ATAN_REACH : ATAN_REACH + 1]
ATAN_TABLE = np.ascontiguousarray(np.arctan2(_dy.astype(np.float64), _dx.astype(np.float64)))
del _dy, _dx
#: the Euclidean length of every integer offset within ``ATAN_REACH`` cells, row ``|dy|``,
#: column ``|dx|`` (correctly rounded, as ``math.sqrt`` of the exact sum of squares)
_iy, _ix = np.mgrid[0 : ATAN_REACH + 1, 0 : ATAN_REACH + 1]
EUCLID_TABLE = np.ascontiguousarray(np.sqrt((_ix * _ix + _iy * _iy).astype(np.float64)))
del _iy, _ix
_DX = np.array(DXT, dtype=np.int64)
_DY = np.array(DYT, dtype=np.int64)
_DZ = np.zeros(8, dtype=np.int64)
_COST = np.array([1.0, 1.0, 1.0, 1.0, SQRT2, SQRT2, SQRT2, SQRT2])
# the orthogonal neighbours (E/W, then S/N) beside each diagonal move SE, SW, NE, NW
DIAG_A = np.array([0, 1, 0, 1], dtype=np.int64)
DIAG_B = np.array([2, 2, 3, 3], dtype=np.int64)
#: the box arguments of a 2D search (its corner rule needs none)
NO_BOX = np.zeros(9, dtype=np.int64)


def neighbour_offsets(wp: int) -> NDArray[np.int64]:
    """Flat offsets of the eight 2D neighbours for padded width ``wp``, in the documented order."""
    return _DY * wp + _DX


# ----------------------------------------------------------------- 3D moves
class MoveTable(NamedTuple):
    """A 3D move set: offsets, costs and the box of voxels each move must find free.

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


# ------------------------------------------------------------------- layout
@nb.njit(cache=True, error_model="numpy")
def _padded(occ: NDArray[np.bool_], pz: int, pad: int) -> NDArray[np.float64]:
    nz, ny, nx = occ.shape
    sy = nx + 2 * pad
    sz = sy * (ny + 2 * pad)
    g = np.full(sz * (nz + 2 * pz), -np.inf)
    for z in range(nz):
        for y in range(ny):
            row = (z + pz) * sz + (y + pad) * sy + pad
            for x in range(nx):
                if not occ[z, y, x]:
                    g[row + x] = np.inf
    return g


def padded_g(occ: NDArray[np.bool_]) -> NDArray[np.float64]:
    """Cost-to-come array on the padded grid: ``+inf`` on free cells, ``-inf`` elsewhere.

    ``occ`` is ``(H, W)`` (pad 1) or ``(nz, ny, nx)`` (pad :data:`PAD`). With
    ``-inf`` on obstacles the relaxation test ``g_new >= g[nb]`` rejects a
    blocked neighbour without reading the occupancy, and ``g[q] != +inf`` tells
    whether node ``q`` has been generated.
    """
    occ = np.ascontiguousarray(occ, dtype=np.bool_)
    if occ.ndim == 2:
        return _padded(occ.reshape(1, *occ.shape), 0, 1)
    return _padded(occ, PAD, PAD)


# -------------------------------------------------------- dimension pieces
# Each piece branches on ``ndim``, a constant of the entry that inlines it, so
# the branch of the other dimension folds away when the entry is compiled.


@nb.njit(cache=True, inline="always")
def decode(ndim: int, q: int, sy: int, sz: int) -> tuple[int, int, int]:
    """Padded coordinates ``(x, y, z)`` of node ``q`` (``z = 0`` in 2D)."""
    if ndim == 2:
        y = q // sy
        return q - y * sy, y, 0
    z = q // sz
    rem = q - z * sz
    y = rem // sy
    return rem - y * sy, y, z


@nb.njit(cache=True, inline="always")
def move_ok(ndim, g, cur, offs, i, cc, box_start, box_off):
    """The corner rule of move ``i`` from ``cur`` (the target's own ``g`` is tested apart).

    2D: a diagonal move needs both orthogonal neighbours free unless ``cc``
    (corner cutting); 3D: every voxel of the move's box must be free.
    """
    # one expression and one return per dimension: early returns from an inlined
    # piece cost the 2D inner loop 13-15% (measured)
    if ndim == 2:
        return (
            i < 4
            or cc
            or (g[cur + offs[DIAG_A[i - 4]]] != -np.inf and g[cur + offs[DIAG_B[i - 4]]] != -np.inf)
        )
    ok = True
    for q in range(box_start[i], box_start[i + 1]):
        if g[cur + box_off[q]] == -np.inf:
            ok = False
            break
    return ok


# --------------------------------------------------------------- heuristics
@nb.njit(cache=True, inline="always")
def hdist(kind: int, dx: float, dy: float) -> float:
    """Distance-based heuristic for absolute 2D offsets ``dx, dy`` (cells)."""
    if kind == 1:
        return dx + dy + (1.4142135623730951 - 2.0) * min(dx, dy)
    if kind == 2:
        return math.sqrt(dx * dx + dy * dy)
    if kind == 3:
        return dx + dy
    if kind == 4:
        return max(dx, dy)
    return 0.0


@nb.njit(cache=True, inline="always")
def hdist3(kind: int, dx: float, dy: float, dz: float) -> float:
    """Distance-based heuristic for absolute 3D offsets (voxels); octile is the 26-connected one.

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


# policy ids
P_ZERO, P_OCTILE, P_EUCLIDEAN, P_MANHATTAN, P_CHEBYSHEV, P_IMPROVED = range(6)
PLAIN_POLICIES = {
    "zero": P_ZERO,
    "octile": P_OCTILE,
    "euclidean": P_EUCLIDEAN,
    "manhattan": P_MANHATTAN,
    "chebyshev": P_CHEBYSHEV,
}
IMPROVED_POLICY = P_IMPROVED
#: the heuristic of each plain policy
_POLICY_H = (H_ZERO, H_OCTILE, H_EUCLIDEAN, H_MANHATTAN, H_CHEBYSHEV)


@nb.njit(cache=True, inline="always")
def improved_weighting(pp: Any, ng: float, h: float, d: float) -> tuple[float, float]:
    """The paper's Eq. (3) from ``g``, ``h`` and the distance ``d`` to the goal: ``(f, h)``.

    Far segment (``h >= threshold``, or ``d`` with ``segment_on_d``):
    ``f = a g + (b + d/L) h``; near segment: ``f = g + (d/L) h``; ``d/L`` is 1
    without the dynamic weight, and the weight of ``h`` relative to that of ``g``
    is clamped to ``[min_weight, max_weight]`` in both (see
    :class:`~forestnav.planning.grid_search.ImprovedAStarConfig`). Nothing here
    depends on the dimension.
    """
    rho = d / pp.big_l if (pp.dynamic and pp.big_l > 0.0) else 1.0
    test = d if pp.segment_on_d else h
    if pp.segmented and test >= pp.threshold:  # Eq. (3), far segment
        w = min(max(pp.b + rho, pp.a * pp.min_weight), pp.a * pp.max_weight)
        return pp.a * ng + w * h, h
    return ng + min(max(rho, pp.min_weight), pp.max_weight) * h, h  # Eq. (3), near segment


@nb.njit(cache=True, inline="always")
def prepare(policy, pp, cx, cy, gx, gy):
    """What the 2D improved policy computes once per expanded node ``(cx, cy)``: the
    direction to the goal (NaN at the goal or without steering); 0 for the others."""
    if policy == P_IMPROVED and pp.steering and (cx != gx or cy != gy):
        dx = gx - cx
        dy = gy - cy
        if abs(dx) <= ATAN_REACH and abs(dy) <= ATAN_REACH:
            return ATAN_TABLE[dy + ATAN_REACH, dx + ATAN_REACH]
        return math.atan2(float(dy), float(dx))
    if policy == P_IMPROVED:
        return np.nan
    return 0.0


@nb.njit(cache=True, inline="always")
def evaluate(policy, pp, ng, cost, cx, cy, dxi, dyi, gx, gy, ang, ga):
    """``(f, h)`` of the 2D neighbour ``(cx + dxi, cy + dyi)`` under policy ``policy``.

    ``ang`` is the direction of the move, ``ga`` that from the expanded node to
    the goal (:func:`prepare`); the steering angle ``beta`` of Eq. (4) is the
    unsigned difference, in ``[0, pi]``. The branch taken is the same for a
    whole search, so it is perfectly predicted (and folds away in an entry).
    """
    iax = abs(cx + dxi - gx)
    iay = abs(cy + dyi - gy)
    ax = float(iax)
    ay = float(iay)
    if policy == P_IMPROVED:
        near = iax <= ATAN_REACH and iay <= ATAN_REACH
        d = EUCLID_TABLE[iay, iax] if near else math.sqrt(ax * ax + ay * ay)
        hd = d if pp.h_kind == H_EUCLIDEAN else hdist(pp.h_kind, ax, ay)
        h = hd
        if pp.steering and ga == ga:
            beta = abs(ga - ang)
            if beta > math.pi:
                beta = 2.0 * math.pi - beta
            h = (1.0 + pp.k * beta) * hd  # Eq. (6), beta from Eq. (4)
        return improved_weighting(pp, ng, h, d)
    if policy == P_ZERO:
        return ng, 0.0
    h = pp.w * hdist(_POLICY_H[policy], ax, ay)
    return ng + h, h


@nb.njit(cache=True, inline="always")
def prepare3(policy, pp, cx, cy, cz, gx, gy, gz):
    """What the 3D improved policy computes once per expanded node: the length of the
    vector to the goal (0 at the goal); 0 for the other policies."""
    if policy == P_IMPROVED and pp.steering:
        vx = float(gx - cx)
        vy = float(gy - cy)
        vz = float(gz - cz)
        return math.sqrt(vx * vx + vy * vy + vz * vz)
    return 0.0


@nb.njit(cache=True, inline="always")
def evaluate3(policy, pp, ng, cost, cx, cy, cz, dxi, dyi, dzi, gx, gy, gz, nv):
    """``(f, h)`` of the 3D neighbour ``c + d``: Eq. (4)-(6) with beta between 3D vectors."""
    ax = float(abs(cx + dxi - gx))
    ay = float(abs(cy + dyi - gy))
    az = float(abs(cz + dzi - gz))
    if policy == P_IMPROVED:
        hd = hdist3(pp.h_kind, ax, ay, az)
        h = hd
        if pp.steering and nv > 0.0:
            dot = dxi * float(gx - cx) + dyi * float(gy - cy) + dzi * float(gz - cz)
            cb = min(1.0, max(-1.0, dot / (nv * cost)))
            h = (1.0 + pp.k * math.acos(cb)) * hd  # Eq. (6), beta from Eq. (4)
        return improved_weighting(pp, ng, h, math.sqrt(ax * ax + ay * ay + az * az))
    if policy == P_ZERO:
        return ng, 0.0
    h = pp.w * hdist3(_POLICY_H[policy], ax, ay, az)
    return ng + h, h


@nb.njit(cache=True, inline="always")
def prepare_node(ndim, policy, pp, cx, cy, cz, gx, gy, gz):
    """The per-expansion part of a policy in ``ndim`` dimensions."""
    if ndim == 2:
        return prepare(policy, pp, cx, cy, gx, gy)
    return prepare3(policy, pp, cx, cy, cz, gx, gy, gz)


@nb.njit(cache=True, inline="always")
def evaluate_move(ndim, policy, pp, ng, cost, cx, cy, cz, i, mdx, mdy, mdz, gx, gy, gz, ga):
    """``(f, h)`` of move ``i`` in ``ndim`` dimensions."""
    if ndim == 2:
        return evaluate(policy, pp, ng, cost, cx, cy, DXT[i], DYT[i], gx, gy, ANGT[i], ga)
    return evaluate3(policy, pp, ng, cost, cx, cy, cz, mdx[i], mdy[i], mdz[i], gx, gy, gz, ga)


# ------------------------------------------------------------------- search
@nb.njit(cache=True, error_model="numpy", inline="always")
def _best_first(
    ndim, g, sy, sz, start, goal, offs, costs, mdx, mdy, mdz, box_start, box_off,
    corner_cutting, policy, pp, reopen, consistent, max_expansions, stop, closed_out,
):  # fmt: skip
    """Best-first search on a reusable cost array, in ``ndim`` (a constant) dimensions.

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
    search on private arrays. ``start``, ``goal`` and the path are node indices
    on the padded grid (see the module docstring); ``offs``/``costs`` the moves
    (in 3D with their offsets ``mdx, mdy, mdz`` and boxes ``box_start, box_off``;
    in 2D those are unused and ``corner_cutting`` picks the corner rule).
    ``policy`` is a policy id (``P_*``), evaluated by :func:`evaluate` (2D) or
    :func:`evaluate3` (3D), with its per-expansion part computed once per
    expanded node.

    ``consistent`` declares that the policy's heuristic is consistent (A* with
    an admissible metric and weight 1): a closed node can then be "improved"
    only at the level of rounding (two orders of the same moves sum to costs
    one ulp apart, ``1 + sqrt2 + 1`` against ``1 + 1 + sqrt2``), so closed nodes
    are skipped and each node is expanded once; reopening them on such an
    improvement re-expanded 12-62% of the nodes of octile A* on the real-cloud
    246 x 200 maps. Otherwise closed nodes are skipped (``reopen=False``) or
    reopened when a cheaper path reaches them.

    Open-list order: smallest ``f + TIE * h`` first, in an indexed binary heap
    (:mod:`._heap`): a node whose g improves while it is open is re-keyed in
    place, so the heap holds each node at most once and never pops a stale entry.
    After a node is expanded, the best neighbour it improved that was not open is
    kept out of the heap and expanded next when its key is no larger than the
    heap's top, which is exactly what popping would do, without the push and pop.
    ``generated`` counts every improved neighbour, bypassed ones included.
    """
    n = g.shape[0]
    m = 8 if ndim == 2 else offs.shape[0]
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
    gx, gy, gz = decode(ndim, goal, sy, sz)
    g[start] = 0.0
    touched[0] = start
    nt = 1
    if reopen:
        parent[start] = start
    size = 0
    generated = 1
    expanded = 0
    status = ST_NO_PATH
    skip_closed = consistent or not reopen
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
        cx, cy, cz = decode(ndim, cur, sy, sz)
        gc = g[cur]
        ga = prepare_node(ndim, policy, pp, cx, cy, cz, gx, gy, gz)
        best_key = np.inf
        best = -1
        for i in range(m):
            nb_ = cur + offs[i]
            ng = gc + costs[i]
            og = g[nb_]
            if ng >= og:
                continue  # blocked (g = -inf) or no improvement
            if not move_ok(ndim, g, cur, offs, i, corner_cutting, box_start, box_off):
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
            f, h = evaluate_move(
                ndim, policy, pp, ng, costs[i], cx, cy, cz, i, mdx, mdy, mdz, gx, gy, gz, ga
            )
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
        path = _descend(ndim, g, pos, start, goal, offs, costs, corner_cutting, box_start, box_off)
    for k in range(nt):  # leave the workspace as the template
        g[touched[k]] = np.inf
    return status, path, cost, expanded, generated


@nb.njit(cache=True, inline="always")
def _descend(ndim, g, pos, start, goal, offs, costs, corner_cutting, box_start, box_off):
    """The path from ``start`` to ``goal`` recovered from the g values of a search.

    Without reopening, a closed node's g never changes (the ``skip`` mode), so
    the node ``w`` that last lowered ``g[v]`` still satisfies ``g[w] + cost ==
    g[v]`` exactly: from ``v = goal`` the walk steps to the first closed
    neighbour (in the move order, by a legal move: the corner rule applies; the
    move set is symmetric and a motion touches the same cells both ways) with
    that equality, which retraces the search's own path. A consistent search
    may lower a closed node's g afterwards (by rounding or tie order, at the
    ulp level); where no exact predecessor is left, the walk takes the first
    generated neighbour with ``g[u] + cost <= g[v]``, which always exists because
    g values only decrease. Either way every step lowers g by at least its own
    cost, so the walk ends at the start (the only node with ``g = 0``) and the
    path costs at most ``g[goal]``. ``pos`` tells closed nodes (``CLOSED``) and is
    read only where g is finite.
    """
    m = 8 if ndim == 2 else offs.shape[0]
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
        for i in range(m):
            u = v + offs[i]
            gu = g[u]
            if gu < 0.0:
                continue  # blocked (-inf)
            d = gu + costs[i]
            if d > gv:
                continue  # not a predecessor (or never generated: g = +inf)
            if not move_ok(ndim, g, v, offs, i, corner_cutting, box_start, box_off):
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
def descend2(g, pos, start, goal, offs, costs, corner_cutting):
    """The 2D path recovery of a search's g values (:func:`_descend`), compiled on its own."""
    return _descend(2, g, pos, start, goal, offs, costs, corner_cutting, NO_BOX, NO_BOX)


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


# Compiled entry points, generated: the shared body is inlined into each with the
# dimension and the policy id as constants of the entry's closure, so the pieces
# of the dimension are chosen at compile time and the policy dispatch folds away.
# Two kinds:
#
# * ``consistent=False``: any mode (``reopen`` as given), one inline; used by the
#   weighted and improved searches.
# * ``consistent=True``: the consistent searches (A*, Dijkstra), which run on large
#   maps. Their mode is a constant and in 2D the body is inlined twice, once per
#   corner rule, so neither the mode nor the corner test is decided in the inner
#   loop (about 8% faster on 1024x1024 mazes, for about 2 s more of one-time
#   compile); the 3D rule is the box, with no choice.
#
# numba compiles each entry on its first call and caches it (its cache key holds
# the closure's constants, so the entries of one ``def`` do not collide), so a
# process pays only for the entries it uses. Every entry takes ``(g, sy, sz,
# start, goal, offs, costs, mdx, mdy, mdz, box_start, box_off, corner_cutting,
# pp, reopen, max_expansions, stop, record)``.


def _make_entry(ndim: int, policy: int, consistent: bool) -> Callable[..., Any]:
    """The compiled entry of one dimension, policy and search kind (see the comment above)."""
    if consistent and ndim == 2:

        @nb.njit(cache=True, error_model="numpy", nogil=True)
        def consistent_entry(
            g, sy, sz, start, goal, offs, costs, mdx, mdy, mdz, bs, bo, cc, pp, reopen, max_exp,
            stop, rec,
        ):  # fmt: skip
            if cc:
                return _best_first(
                    ndim, g, sy, sz, start, goal, offs, costs, mdx, mdy, mdz, bs, bo, True,
                    policy, pp, False, True, max_exp, stop, rec,
                )  # fmt: skip
            return _best_first(
                ndim, g, sy, sz, start, goal, offs, costs, mdx, mdy, mdz, bs, bo, False,
                policy, pp, False, True, max_exp, stop, rec,
            )  # fmt: skip

        return consistent_entry

    @nb.njit(cache=True, error_model="numpy", nogil=True)
    def general_entry(
        g, sy, sz, start, goal, offs, costs, mdx, mdy, mdz, bs, bo, cc, pp, reopen, max_exp,
        stop, rec,
    ):  # fmt: skip
        return _best_first(
            ndim, g, sy, sz, start, goal, offs, costs, mdx, mdy, mdz, bs, bo, cc,
            policy, pp, reopen and not consistent, consistent, max_exp, stop, rec,
        )  # fmt: skip

    return general_entry


def _kind(policy: int, consistent: bool, reopen: bool) -> bool:
    return bool(consistent and not reopen and policy != P_IMPROVED)


_ENTRIES: dict[tuple[int, int, bool], Callable[..., Any]] = {}


def search_entry(
    policy: int, *, consistent: bool, reopen: bool, ndim: int = 2
) -> Callable[..., Any]:
    """The compiled search of policy ``policy`` (a ``P_*`` id) in ``ndim`` dimensions.

    A consistent search without reopening gets the specialised entry (made on
    first use). The arguments are listed in the comment above
    :func:`_make_entry`; it returns what :func:`_best_first` returns.
    """
    key = (ndim, policy, _kind(policy, consistent, reopen))
    if key not in _ENTRIES:
        _ENTRIES[key] = _make_entry(*key)
    return _ENTRIES[key]


def _make_batch_entry(ndim: int, policy: int, consistent: bool) -> Callable[..., Any]:
    """A compiled loop over many queries of one policy on one workspace (``plan_many``).

    The body of one query is :func:`_best_first` inlined; the improved policy's
    per-query parameters (``L`` and the segment threshold) come in as arrays.
    Returns per-query status codes, costs, expansions and generations, and the
    paths as one flat array of padded node indices with ``offsets``.
    """

    @nb.njit(cache=True, error_model="numpy", nogil=True)
    def batch(
        g, sy, sz, starts, goals, offs, costs, mdx, mdy, mdz, bs, bo, cc, pp, big_l, thr,
        reopen, max_exp, stop,
    ):  # fmt: skip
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
            if consistent and ndim == 2 and cc:
                st, path, c, e, n = _best_first(
                    ndim, g, sy, sz, starts[q], goals[q], offs, costs, mdx, mdy, mdz, bs, bo,
                    True, policy, p, False, True, max_exp, stop, no_rec,
                )  # fmt: skip
            elif consistent:
                st, path, c, e, n = _best_first(
                    ndim, g, sy, sz, starts[q], goals[q], offs, costs, mdx, mdy, mdz, bs, bo,
                    False, policy, p, False, True, max_exp, stop, no_rec,
                )  # fmt: skip
            else:
                st, path, c, e, n = _best_first(
                    ndim, g, sy, sz, starts[q], goals[q], offs, costs, mdx, mdy, mdz, bs, bo,
                    cc, policy, p, reopen, False, max_exp, stop, no_rec,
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

    return batch


_BATCH: dict[tuple[int, int, bool], Callable[..., Any]] = {}


def batch_entry(
    policy: int, *, consistent: bool, reopen: bool, ndim: int = 2
) -> Callable[..., Any]:
    """The compiled many-query loop of a policy and mode in ``ndim`` dimensions (made on first use).

    It takes the arguments of :func:`search_entry`'s entries with ``starts``,
    ``goals`` (node arrays) for ``start``, ``goal``, and ``big_l``, ``thr`` (per
    query) after ``pp``, and no record.
    """
    key = (ndim, policy, _kind(policy, consistent, reopen))
    if key not in _BATCH:
        _BATCH[key] = _make_batch_entry(*key)
    return _BATCH[key]


# -------------------------------------------------------------- node output
@nb.njit(cache=True)
def node_cells(
    nodes: NDArray[np.int32],
    wp: int,
    origin_x: float = 0.0,
    origin_y: float = 0.0,
    resolution: float = 1.0,
    height: int = 0,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Padded 2D node indices to ``N x 2`` cells ``(x, y)`` and world metres ``(X, Y)``.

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
def node_voxels(nodes: NDArray[np.int32], sy: int, sz: int) -> NDArray[np.float64]:
    """Padded 3D node indices to ``(N, 3)`` voxels ``(x, y, z)``."""
    out = np.empty((nodes.shape[0], 3), np.float64)
    for i in range(nodes.shape[0]):
        x, y, z = decode(3, nodes[i], sy, sz)
        out[i, 0] = float(x - PAD)
        out[i, 1] = float(y - PAD)
        out[i, 2] = float(z - PAD)
    return out


# ------------------------------------------------------------------ Theta*
@nb.njit(cache=True, inline="always")
def sees(ndim, occ2, occ3, climb_tan, strict, px, py, pz, nx, ny, nz):
    """Line of sight between two padded cells: the walker of the dimension.

    2D: :func:`~forestnav.collision.segment_free_rule` on ``occ2`` (strict
    unless corners may be cut); 3D: the checker's motion rule on ``occ3``
    (:func:`~forestnav.collision.voxel.segment_valid3`: collision-free and within
    the climb limit). The occupancy of the other dimension is a placeholder.
    """
    if ndim == 2:
        seen = segment_free_rule(
            occ2, float(px - 1), float(py - 1), float(nx - 1), float(ny - 1), strict
        )
    else:
        seen = _valid3(occ3, climb_tan, px, py, pz, nx, ny, nz)
    return seen


@nb.njit(cache=True)
def _valid3(occ, climb_tan, px, py, pz, nx, ny, nz):
    # a call, not inlined: the 3D walker inlined beside the 2D one slows 2D Theta* 2x
    return segment_valid3(
        occ, climb_tan,
        float(px - PAD), float(py - PAD), float(pz - PAD),
        float(nx - PAD), float(ny - PAD), float(nz - PAD),
    )  # fmt: skip


@nb.njit(cache=True, inline="always")
def euclid(ndim, dx, dy, dz):
    """The Euclidean heuristic of the dimension."""
    if ndim == 2:
        return hdist(H_EUCLIDEAN, dx, dy)
    return hdist3(H_EUCLIDEAN, dx, dy, dz)


@nb.njit(cache=True, error_model="numpy", inline="always")
def _theta_star(
    ndim, occ2, occ3, climb_tan, g, sy, sz, start, goal, offs, costs, mdx, mdy, mdz, box_start,
    box_off, w, corner_cutting, max_expansions, stop, lazy,
):  # fmt: skip
    """Theta* (Nash et al. 2007; ``lazy``: Lazy Theta*, Nash, Koenig & Tovey 2010),
    Euclidean heuristic, in ``ndim`` dimensions.

    ``lazy``: a neighbour is linked to the expanded node's parent without a
    line-of-sight check; the link is checked once, when the neighbour is expanded,
    and where the parent does not see it the neighbour takes its best closed
    neighbour instead (by a legal move; one always exists, the node that
    generated it). One line-of-sight walk per expanded node instead of one per
    generated node; every link of the returned path was checked.

    When the parent of the expanded node sees the neighbour (2D: the project's
    :func:`~forestnav.collision.segment_free_rule`, strict unless
    ``corner_cutting``; 3D: the checker's motion rule,
    :func:`~forestnav.collision.voxel.segment_valid3`, collision-free and within
    the climb limit ``climb_tan``), the neighbour is linked to that parent with
    the straight-line cost; otherwise to the expanded node by a move, under the
    same corner rule. Same padded layout and key as :func:`_best_first`, with the
    lazy-deletion heap; like it, the search runs on a workspace's ``g`` (the
    template) and puts every cell it wrote back before it returns, and its other
    arrays are allocated without being filled: ``closed`` is read only where
    ``g`` is finite, and set when a cell is first written.
    """
    n = g.shape[0]
    m = 8 if ndim == 2 else offs.shape[0]
    parent = np.empty(n, dtype=np.int32)
    closed = np.empty(n, dtype=np.uint8)  # defined where g is finite (see above)
    touched = np.empty(n, dtype=np.int32)  # each cell at most once: when first written
    hk = np.empty(4096, np.float64)
    hn = np.empty(4096, np.int32)
    gx, gy, gz = decode(ndim, goal, sy, sz)
    g[start] = 0.0
    closed[start] = 0
    touched[0] = start
    nt = 1
    parent[start] = start
    hk[0] = 0.0
    hn[0] = start
    size = 1
    generated = 1
    expanded = 0
    status = ST_NO_PATH
    strict = not corner_cutting
    while size > 0:
        cur = pop(hk, hn, size)
        size -= 1
        if closed[cur]:
            continue
        if lazy and parent[cur] != cur:
            cx, cy, cz = decode(ndim, cur, sy, sz)
            px, py, pz = decode(ndim, parent[cur], sy, sz)
            if not sees(ndim, occ2, occ3, climb_tan, strict, px, py, pz, cx, cy, cz):
                best_g = np.inf
                best = -1
                for i in range(m):  # the best closed neighbour (moves are symmetric)
                    nb_ = cur + offs[i]
                    if not math.isfinite(g[nb_]) or not closed[nb_]:
                        continue
                    if not move_ok(ndim, g, cur, offs, i, corner_cutting, box_start, box_off):
                        continue
                    cand = g[nb_] + costs[i]
                    if cand < best_g:
                        best_g = cand
                        best = nb_
                if best >= 0:  # always: the node that generated it is closed and beside it
                    parent[cur] = best
                    g[cur] = best_g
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
        cx, cy, cz = decode(ndim, cur, sy, sz)
        par = parent[cur]
        px, py, pz = decode(ndim, par, sy, sz)
        for i in range(m):
            nb_ = cur + offs[i]
            og = g[nb_]
            if og == -np.inf or (og != np.inf and closed[nb_]):
                continue
            if not move_ok(ndim, g, cur, offs, i, corner_cutting, box_start, box_off):
                continue
            nx = cx + mdx[i]
            ny = cy + mdy[i]
            nz = cz + mdz[i]
            if par != cur and (
                lazy or sees(ndim, occ2, occ3, climb_tan, strict, px, py, pz, nx, ny, nz)
            ):
                ng = g[par] + math.sqrt(float((nx - px) ** 2 + (ny - py) ** 2 + (nz - pz) ** 2))
                via = par
            else:
                ng = g[cur] + costs[i]
                via = cur
            if ng >= og:
                continue
            if og == np.inf:  # first written now: open, and reset after the search
                closed[nb_] = 0
                touched[nt] = nb_
                nt += 1
            g[nb_] = ng
            parent[nb_] = via
            h = w * euclid(ndim, float(abs(nx - gx)), float(abs(ny - gy)), float(abs(nz - gz)))
            if size >= hk.shape[0]:
                hk, hn = grow(hk, hn)
            push(hk, hn, size, ng + h + TIE * h, nb_)
            size += 1
            generated += 1
    cost = g[goal] if status == ST_SUCCESS else np.inf
    path = _trace(parent, start, goal) if status == ST_SUCCESS else np.empty(0, dtype=np.int32)
    for k in range(nt):  # leave the workspace as the template
        g[touched[k]] = np.inf
    return status, path, cost, expanded, generated


def _make_theta(ndim: int) -> Callable[..., Any]:
    @nb.njit(cache=True, error_model="numpy", nogil=True)
    def theta(
        occ2, occ3, climb_tan, g, sy, sz, start, goal, offs, costs, mdx, mdy, mdz, bs, bo, w, cc,
        max_exp, stop, lazy,
    ):  # fmt: skip
        return _theta_star(
            ndim, occ2, occ3, climb_tan, g, sy, sz, start, goal, offs, costs, mdx, mdy, mdz, bs, bo,
            w, cc, max_exp, stop, lazy,
        )  # fmt: skip

    return theta


_THETA: dict[int, Callable[..., Any]] = {}


def theta_star_entry(ndim: int = 2) -> Callable[..., Any]:
    """The compiled Theta* of a dimension: ``(occ2, occ3, climb_tan, g, sy, sz, start, goal,
    offs, costs, mdx, mdy, mdz, box_start, box_off, w, corner_cutting, max_expansions,
    stop, lazy)``; ``occ2`` the 2D occupancy, ``occ3`` the 3D one (the other a placeholder)."""
    if ndim not in _THETA:
        _THETA[ndim] = _make_theta(ndim)
    return _THETA[ndim]
