"""Redundant turning-point removal (the paper's section 2.2.3, Fig. 2), after any planner.

Every segment a pruned path keeps is checked by the problem's validity checker
(:class:`~forestnav.collision.GridChecker`, or on a voxel map
:class:`~forestnav.collision.voxel.VoxelChecker`: collision-free under the strict
rule and within its climb limit), the same rule and clearance the planner used,
so a pruned path is valid whenever its input was and never steeper than the
checker allows. Paths are ``(N, 2)`` arrays of continuous cell points ``(x, y)``
or ``(N, 3)`` voxel points ``(x, y, z)``.

The 2D sweeps skip candidates hidden in the shadow of a blocked cell (a cone in
the plane); that geometry has no cheap exact 3D counterpart, so on voxels the
sweeps walk every candidate's segment, which keeps exactly the nodes the plain
2D scan keeps (its ``skip=False``).
"""

from __future__ import annotations

import math
import threading
from typing import Any, cast

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray

from forestnav.collision.protocol import Checker, MotionRule, checker_of, motion_ok, motion_rule
from forestnav.collision.segment import segment_blocker, segment_free_rule
from forestnav.errors import InvalidParameterError
from forestnav.geometry import TURN_EPS, _corners, corner_indices
from forestnav.maps.grid import GridMap
from forestnav.maps.voxel import VoxelMap
from forestnav.planning.config import PruneMethod

__all__ = ["TURN_EPS", "corner_points", "prune_turning_points"]


def corner_points(path: ArrayLike) -> NDArray[np.int64]:
    """Indices of the endpoints and turning points of a polyline (heading change > ``TURN_EPS``)."""
    return corner_indices(path, TURN_EPS)


# ------------------------------------------------------------------ kernels
@nb.njit(cache=True)
def _free(rule: MotionRule, p: NDArray[np.float64], i: int, j: int) -> bool:
    """The checker's rule for the segment ``p[i] -> p[j]`` (:func:`motion_ok`): the 2D
    walker for ``(N, 2)`` points, the 3D motion rule for ``(N, 3)`` ones."""
    if p.shape[1] == 2:
        ok = motion_ok(rule, 2, p[i, 0], p[i, 1], 0.0, p[j, 0], p[j, 1], 0.0)
    else:
        ok = motion_ok(rule, 3, p[i, 0], p[i, 1], p[i, 2], p[j, 0], p[j, 1], p[j, 2])
    return ok


@nb.njit(cache=True)
def _prune_classic(
    rule: MotionRule,
    p: NDArray[np.float64],
) -> NDArray[np.int64]:
    """Fig. 2a: from anchor P_i try P_{i+2}, P_{i+3}, ...; keep the last node before a collision."""
    n = p.shape[0]
    keep = np.empty(n, np.int64)
    k = 0
    keep[k] = 0
    k += 1
    anchor = 0
    last = 1
    while last < n - 1:
        nxt = last + 1
        if _free(rule, p, anchor, nxt):
            last = nxt  # drop the node in between
        else:
            keep[k] = last
            k += 1
            anchor = last
            last = last + 1
    if n > 1:
        keep[k] = n - 1
        k += 1
    return keep[:k]


# The Fig. 2b sweeps scan, from the current end node, every candidate node in
# turn until one is visible. A failed visibility check names a blocked cell
# (:func:`~forestnav.collision.segment_blocker`). Seen from the current node,
# that cell's square (shrunk by 1e-7 cell) hides a cone: every point inside the
# cone and farther than the square's farthest corner sees the current node only
# through the square, so it is invisible under both corner rules, whatever the
# walker's 1e-9 tolerance. A candidate found inside such a shadow, at distance D
# from its edge, is skipped together with every following candidate less than D
# away from it along the path (they cannot have left the shadow), found by a
# binary search of the cumulative path length, without walking a single segment.
# The sweep thus keeps exactly the nodes of the plain scan (``skip=False``), with
# a few segment walks per kept node instead of one per candidate (the plain scan
# is quadratic in the path length).
_SHRINK = 1e-7
_MEMORY = 8  # shadows remembered per scan


@nb.njit(cache=True)
def _shadow_of(
    ox: float, oy: float, cx: float, cy: float, out: NDArray[np.float64], slot: int
) -> None:
    """The shadow of cell (cx, cy)'s shrunk square seen from (ox, oy): two edge rays and a range.

    Stores the unit directions of the cone's two edges (counter-clockwise
    order) and the distance of the square's farthest corner. A viewpoint on or
    inside the square stores an empty shadow.
    """
    h = 0.5 - _SHRINK
    # corners ordered by their angle from the centre's direction, in (-pi, pi], through a
    # pseudo-angle strictly monotone in it (no trigonometry): the extremes are the same
    rx, ry = cx - ox, cy - oy
    lo = np.inf
    hi = -np.inf
    far = 0.0
    lx = ly = hx = hy = 0.0
    for kx in (-1.0, 1.0):
        for ky in (-1.0, 1.0):
            vx = cx + kx * h - ox
            vy = cy + ky * h - oy
            r = math.sqrt(vx * vx + vy * vy)
            far = max(far, r)
            s = rx * vy - ry * vx  # |ref| |v| sin(angle)
            c = rx * vx + ry * vy  # |ref| |v| cos(angle)
            t = abs(s) + abs(c)
            d = 0.0 if t == 0.0 else s / t  # in [-1, 1] for |angle| <= pi / 2
            if c < 0.0:
                d = (2.0 - d) if s >= 0.0 else (-2.0 - d)
            if d < lo:
                lo = d
                lx, ly = vx / r, vy / r
            if d > hi:
                hi = d
                hx, hy = vx / r, vy / r
    inside = abs(cx - ox) <= h and abs(cy - oy) <= h
    out[slot, 0] = lx
    out[slot, 1] = ly
    out[slot, 2] = hx
    out[slot, 3] = hy
    out[slot, 4] = far
    # a cone of pi or more (the viewpoint on the square's edge) shadows nothing
    wide = lx * hy - ly * hx <= 0.0 and hi > lo
    out[slot, 5] = -1.0 if inside or wide else 1.0


@nb.njit(cache=True, inline="always")
def _shadow_margin(
    ox: float, oy: float, qx: float, qy: float, memo: NDArray[np.float64], count: int
) -> float:
    """Largest distance by which (qx, qy) lies inside a remembered shadow (<= 0: in none)."""
    best = 0.0
    vx = qx - ox
    vy = qy - oy
    dist = math.sqrt(vx * vx + vy * vy)
    for m in range(min(count, _MEMORY)):
        if memo[m, 5] < 0.0:
            continue
        # inside the cone: left of the low edge and right of the high edge
        a = memo[m, 0] * vy - memo[m, 1] * vx
        b = memo[m, 3] * vx - memo[m, 2] * vy
        margin = min(a, b, dist - memo[m, 4])
        if margin > best:
            best = margin
    return best


@nb.njit(cache=True, inline="always")
def _first_at_least(arc: NDArray[np.float64], value: float, lo: int, hi: int) -> int:
    """Smallest index in [lo, hi] with ``arc[i] >= value`` (``hi`` when none), arc sorted."""
    while lo < hi:
        mid = (lo + hi) >> 1
        if arc[mid] < value:
            lo = mid + 1
        else:
            hi = mid
    return lo


@nb.njit(cache=True, inline="always")
def _last_at_most(arc: NDArray[np.float64], value: float, lo: int, hi: int) -> int:
    """Largest index in [lo, hi] with ``arc[i] <= value`` (``lo`` when none), arc sorted."""
    while lo < hi:
        mid = (lo + hi + 1) >> 1
        if arc[mid] > value:
            hi = mid - 1
        else:
            lo = mid
    return lo


@nb.njit(cache=True)
def _arc(p: NDArray[np.float64]) -> NDArray[np.float64]:
    """Cumulative path length at each node."""
    out = np.empty(p.shape[0])
    out[0] = 0.0
    for i in range(p.shape[0] - 1):
        out[i + 1] = out[i] + math.hypot(p[i + 1, 0] - p[i, 0], p[i + 1, 1] - p[i, 1])
    return out


# Candidates from the monotone region. Between integer endpoints (cell centres)
# the walker's cells form a chain that is monotone in x and in y: each step moves
# one cell along x or along y, or (through a grid vertex) along both, and under the
# strict rule the two cells beside such a diagonal step are touched too, so there
# is a 4-connected monotone chain of free cells; under the touching rule the chain
# is 8-connected. Every path node that a free segment from the current node
# reaches therefore lies in the union, over the four quadrants, of the free cells
# reachable from the current node by monotone steps of that quadrant. In corridors
# (mazes, rooms, dense stands) that region is small: it is grown breadth-first up
# to a budget of cells, and the path nodes in it are the only candidates to walk,
# in the scan's order, so the sweep keeps the very nodes of the plain scan. A
# region over its budget (open ground) falls back to the shadow scan; the budget
# starts small and grows where the scans turn out costly, and after a region that
# failed at its budget the next 1, 2, 4, ... 64 nodes scan without one
# (:func:`_adapt`).
_REGION_BUDGET = 4096  # largest region grown, cells
_REGION_FIRST = 128  # the first regions' budget
_REGION_BACKOFF = 64
_REGION_COSTLY = 32  # segment walks of a scan that make a larger region worth trying


@nb.njit(cache=True, inline="always")
def _adapt(
    walks: int, failed: bool, budget: int, wait: int, backoff: int, most: int
) -> tuple[int, int, int]:
    """The region budget and wait after a shadow scan of ``walks`` segment walks.

    Called after a scan that a region did not replace: ``failed`` when this
    node's region was over its budget (otherwise the node waited). A failed
    region after a costly scan is retried at the next node with four times the
    budget, up to the largest; any other failure waits 1, 2, 4, ... 64 nodes
    before the next try. Waiting nodes keep waiting.
    """
    if not failed:
        return budget, wait, backoff
    if walks > _REGION_COSTLY and budget < most:
        return min(4 * budget, most), 0, backoff
    backoff = min(2 * backoff, _REGION_BACKOFF)
    return budget, backoff, backoff


@nb.njit(cache=True, inline="always")
def _slot(key: int, mask: int) -> int:
    k = (key ^ (key >> 32)) & 0xFFFFFFFF
    return ((k * 1327217885) >> 7) & mask


@nb.njit(cache=True)
def _index_path(p: NDArray[np.float64], w: int, h: int) -> tuple[NDArray[np.int64], bool]:
    """A hash table cell -> path index of ``p`` (keys then values, linear probing).

    The second value is False when the nodes are not distinct integer cells of
    the map (then the region candidates do not apply).
    """
    n = p.shape[0]
    cap = 1
    while cap < 2 * n:
        cap *= 2
    table = np.full(2 * cap, -1, np.int64)
    mask = cap - 1
    for i in range(n):
        x = p[i, 0]
        y = p[i, 1]
        if x != math.floor(x) or y != math.floor(y) or not (0 <= x < w and 0 <= y < h):
            return table, False
        key = int(y) * w + int(x)
        s = _slot(key, mask)
        while table[s] >= 0:
            if table[s] == key:
                return table, False  # a cell visited twice
            s = (s + 1) & mask
        table[s] = key
        table[cap + s] = i
    return table, True


@nb.njit(cache=True)
def _region_candidates(
    occ: NDArray[np.bool_],
    closed: bool,
    ox: int,
    oy: int,
    path_table: NDArray[np.int64],
    seen: NDArray[np.int64],
    tick: int,
    queue: NDArray[np.int64],
    budget: int,
    out: NDArray[np.int64],
    lo: int,
    hi: int,
) -> int:
    """Path indices in ``[lo, hi]`` of the nodes in the monotone region of ``(ox, oy)``.

    Writes them to ``out`` (unsorted, possibly repeated) and returns how many,
    or ``-1`` when the region has more than ``budget`` cells (at most the size of
    ``queue``). ``seen`` is
    a hash set of ``(cell, stamp)`` pairs whose stale stamps count as empty, so
    it is never cleared; it has at least twice the slots of ``queue``.
    """
    h, w = occ.shape
    pcap = path_table.shape[0] // 2
    pmask = pcap - 1
    scap = seen.shape[0] // 2
    smask = scap - 1
    m = 0
    used = 0
    for quad in range(4):
        sx = 1 if quad & 1 else -1
        sy = 1 if quad & 2 else -1
        t = 4 * tick + quad
        head = 0
        tail = 0
        c0 = oy * w + ox
        s = _slot(c0, smask)
        while seen[scap + s] == t:
            s = (s + 1) & smask
        seen[s] = c0
        seen[scap + s] = t
        queue[tail] = c0
        tail += 1
        while head < tail:
            c = queue[head]
            head += 1
            s = _slot(c, pmask)
            while path_table[s] >= 0:
                if path_table[s] == c:
                    v = path_table[pcap + s]
                    if lo <= v <= hi:
                        out[m] = v
                        m += 1
                    break
                s = (s + 1) & pmask
            cy = c // w
            cx = c - cy * w
            for step in range(3):
                if step == 2 and closed:
                    break
                nx = cx + (sx if step != 1 else 0)
                ny = cy + (sy if step != 0 else 0)
                if nx < 0 or ny < 0 or nx >= w or ny >= h or occ[ny, nx]:
                    continue
                nc = ny * w + nx
                s = _slot(nc, smask)
                found = False
                while seen[scap + s] == t:
                    if seen[s] == nc:
                        found = True
                        break
                    s = (s + 1) & smask
                if found:
                    continue
                if used + tail >= budget:
                    return -1
                seen[s] = nc
                seen[scap + s] = t
                queue[tail] = nc
                tail += 1
        used += tail
    return m


@nb.njit(cache=True, inline="always")
def _region_pick(
    occ: NDArray[np.bool_],
    closed: bool,
    p: NDArray[np.float64],
    cur: int,
    path_table: NDArray[np.int64],
    seen: NDArray[np.int64],
    tick: int,
    queue: NDArray[np.int64],
    budget: int,
    cand: NDArray[np.int64],
    backward: bool,
) -> int:
    """The node a sweep keeps after ``cur``, found among its monotone region's nodes.

    The backward sweep takes the first node from the start that ``cur`` sees
    (``cur - 1`` when none does), the forward sweep the last one towards the
    goal (``cur + 1``); each walks its segments in the plain scan's direction.
    Returns ``-1`` when the region is over ``budget`` (then the shadow scan runs).
    """
    n = p.shape[0]
    lo, hi = (0, cur - 2) if backward else (cur + 2, n - 1)
    m = _region_candidates(
        occ, closed, int(p[cur, 0]), int(p[cur, 1]), path_table, seen, tick, queue, budget,
        cand, lo, hi,
    )  # fmt: skip
    if m < 0:
        return -1
    c = np.sort(cand[:m])
    ox, oy = p[cur, 0], p[cur, 1]
    if backward:
        for t in range(m):
            i = c[t]
            if segment_free_rule(occ, p[i, 0], p[i, 1], ox, oy, closed):
                return i
        return cur - 1
    for t in range(m - 1, -1, -1):
        i = c[t]
        if segment_free_rule(occ, ox, oy, p[i, 0], p[i, 1], closed):
            return i
    return cur + 1


@nb.njit(cache=True, inline="always")
def _sweep(
    rule: MotionRule,
    p: NDArray[np.float64],
    skip: bool,
    path_table: NDArray[np.int64],
    seen: NDArray[np.int64],
    queue: NDArray[np.int64],
    tick0: int,
    backward: bool,
) -> tuple[NDArray[np.int64], int]:
    """Fig. 2b, one sweep. ``backward``: from P_g find the first node from the start that it
    sees, and repeat from there; else the mirror: from P_s the last node towards the goal.

    Each candidate's segment is walked in the plain scan's direction (from the candidate
    to the current node backward, from the current node forward). With a non-empty
    ``queue`` (integer, distinct path cells indexed by ``path_table``) the candidates
    come from the monotone region first (:func:`_region_candidates`). Returns the kept
    indices, in path order, and the next free region tick.
    """
    occ, _, closed, _ = rule  # the 2D walker's (the sweeps skip only in 2D)
    n = p.shape[0]
    out = np.empty(n, np.int64)
    memo = np.empty((_MEMORY, 6), np.float64)
    arc = _arc(p)
    cand = np.empty(queue.shape[0] + 1, np.int64)
    tick = tick0
    wait = 0
    backoff = 1
    budget = min(_REGION_FIRST, queue.shape[0])
    step = 1 if backward else -1  # the scan's direction along the path
    last = 0 if backward else n - 1  # the node the sweep ends at
    cur = n - 1 - last
    out[0] = cur
    k = 1
    while cur != last:
        ox, oy = p[cur, 0], p[cur, 1]
        wait -= 1
        failed = False
        if queue.shape[0] > 0 and abs(cur - last) > 1 and wait <= 0:
            j = _region_pick(
                occ, closed, p, cur, path_table, seen, tick, queue, budget, cand, backward
            )
            tick += 1
            failed = j < 0
            if not failed:
                backoff = 1
                cur = j
                out[k] = cur
                k += 1
                continue
        j = last
        stop = cur - step  # the neighbour of cur, always visible
        count = 0
        walks = 0
        while j != stop:
            if skip and count > 0:
                margin = _shadow_margin(ox, oy, p[j, 0], p[j, 1], memo, count)
                if margin > 1e-9:  # every node nearer than the margin along the path is hidden
                    if backward:
                        j = _first_at_least(arc, arc[j] + margin - 1e-9, j + 1, stop)
                    else:
                        j = _last_at_most(arc, arc[j] - margin + 1e-9, stop, j - 1)
                    continue
            a, b = (j, cur) if backward else (cur, j)
            if not skip:
                if _free(rule, p, a, b):
                    break
                j += step
                walks += 1
                continue
            free, bx, by = segment_blocker(occ, p[a, 0], p[a, 1], p[b, 0], p[b, 1], closed)
            if free:
                break
            _shadow_of(ox, oy, float(bx), float(by), memo, count % _MEMORY)
            count += 1
            if backward:
                # and the blocked cell nearest the current node, whose shadow is widest
                _, bx, by = segment_blocker(occ, ox, oy, p[j, 0], p[j, 1], closed)
                _shadow_of(ox, oy, float(bx), float(by), memo, count % _MEMORY)
                count += 1
            j += step
            walks += 1
        budget, wait, backoff = _adapt(walks, failed, budget, wait, backoff, queue.shape[0])
        cur = j
        out[k] = cur
        k += 1
    if not backward:
        return out[:k], tick
    rev = np.empty(k, np.int64)
    for i in range(k):
        rev[i] = out[k - 1 - i]
    return rev, tick


def _make_sweep(backward: bool) -> Any:
    """:func:`_sweep` compiled with its direction a constant (the body is inlined, so the
    direction's branches fold away in each)."""

    @nb.njit(cache=True)
    def sweep(rule, p, skip, table, seen, queue, tick0):
        return _sweep(rule, p, skip, table, seen, queue, tick0, backward)

    return sweep


_sweep_backward = _make_sweep(True)
_sweep_forward = _make_sweep(False)


@nb.njit(cache=True, inline="always")
def _dist(p: NDArray[np.float64], i: int, j: int) -> float:
    if p.shape[1] == 2:
        d = math.hypot(p[j, 0] - p[i, 0], p[j, 1] - p[i, 1])
    else:
        d = math.sqrt(
            (p[j, 0] - p[i, 0]) ** 2 + (p[j, 1] - p[i, 1]) ** 2 + (p[j, 2] - p[i, 2]) ** 2
        )
    return d


@nb.njit(cache=True)
def chain_of(prev: NDArray[np.int64]) -> NDArray[np.int64]:
    """Indices ``0 ... n-1`` of the chain that ``prev`` (each node's predecessor) ends with."""
    n = prev.shape[0]
    count = 1
    v = n - 1
    while v != 0:
        v = prev[v]
        count += 1
    out = np.empty(count, np.int64)
    v = n - 1
    for i in range(count - 1, -1, -1):
        out[i] = v
        v = prev[v]
    return out


@nb.njit(cache=True)
def _prune_optimal(
    rule: MotionRule,
    p: NDArray[np.float64],
) -> NDArray[np.int64]:
    """Shortest polyline through the path's own nodes in their visibility graph (DP)."""
    n = p.shape[0]
    dist = np.full(n, np.inf)
    prev = np.full(n, -1, np.int64)
    dist[0] = 0.0
    for j in range(1, n):
        # the consecutive edge is always free (the input is a valid path)
        dist[j] = dist[j - 1] + _dist(p, j - 1, j)
        prev[j] = j - 1
        for i in range(j - 2, -1, -1):
            dij = _dist(p, i, j)
            # prune: a lower bound no better than the best known needs no segment check
            if dist[i] + dij >= dist[j] - 1e-12:
                continue
            if _free(rule, p, i, j):
                dist[j] = dist[i] + dij
                prev[j] = i
    return chain_of(prev)


def prune_turning_points(
    path: ArrayLike,
    checker: GridMap | VoxelMap | Checker,
    method: PruneMethod = "paper",
    *,
    max_iterations: int = 20,
    skip: bool = True,
) -> NDArray[np.float64]:
    """Remove redundant turning points (the paper's section 2.2.3, Fig. 2).

    Parameters
    ----------
    path
        ``(N, 2)`` cell points (``(N, 3)`` voxel points on a voxel map) of a
        valid path (each consecutive segment free).
    checker
        The validity checker every kept segment must pass (a map means its
        checker without clearance).
    method
        * ``"classic"`` (Fig. 2a): the usual forward strategy over the turning
          points: connect the anchor to the next-but-one turning point; while
          the segment is free, drop the one in between and try the next; when it
          collides, keep the last one that was reached and make it the anchor.
        * ``"paper"`` (Fig. 2b): the global strategy over *all* path nodes:
          connect the goal ``P_g`` to the start ``P_s``; if the segment collides,
          to the start's next path node, and so on until a free segment
          ``P_g P_n``; drop the nodes between; repeat from ``P_n`` until the start
          is reached. The paper says that "multiple iterations" may be needed and
          calls the strategy forward-backward: we read this as alternating the
          backward sweep with its mirror (from the start, the farthest node it
          sees) over the kept nodes until the node list no longer changes
          (at most ``max_iterations`` sweeps).
        * ``"optimal"`` (beyond the paper): the shortest polyline whose vertices
          are path nodes and whose segments are free (dynamic programming over
          the visibility graph of the nodes, pruned by length bounds). It is never
          longer than ``"paper"``.
        * ``"none"``: the path unchanged.
    max_iterations
        Most sweeps of ``"paper"``.
    skip
        Skip, without walking their segments, the candidates that provably
        cannot be seen: those a blocked cell met by an earlier check of the same
        scan hides, and, for paths of distinct integer cells (every grid
        search's), those outside the current node's monotone region (in
        corridors the region is small and its nodes are the only ones walked).
        Exact: the kept nodes are those of the plain scan, ``skip=False``, which
        the tests check on random maps and mazes under both corner rules. On
        voxel maps the plain scan runs.

    Returns
    -------
    The kept points, a sub-sequence of the input (first and last always kept).
    Every segment passes the checker, and the result is never longer than the input.

    Examples
    --------
    >>> import numpy as np
    >>> from forestnav import GridMap
    >>> staircase = np.array([[0, 0], [1, 0], [1, 1], [2, 1], [2, 2]], float)
    >>> prune_turning_points(staircase, GridMap(np.zeros((3, 3), bool))).tolist()
    [[0.0, 0.0], [2.0, 2.0]]
    >>> from forestnav.maps.voxel import VoxelMap
    >>> stairs = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [1, 1, 1], [2, 1, 1]], float)
    >>> prune_turning_points(stairs, VoxelMap(np.zeros((2, 2, 3), bool))).tolist()
    [[0.0, 0.0, 0.0], [2.0, 1.0, 1.0]]
    """
    ch = checker_of(checker)
    p = np.ascontiguousarray(np.asarray(path, dtype=np.float64).reshape(-1, ch.dim))
    if method not in ("none", "classic", "paper", "optimal"):
        raise InvalidParameterError(
            f"unknown pruning method {method!r}; use none, classic, paper or optimal",
            field="prune",
        )
    if p.shape[0] <= 2 or method == "none":
        return p.copy()
    rule = motion_rule(ch)
    if ch.dim == 3:
        skip = False
    if method == "classic":
        c = np.ascontiguousarray(p[corner_points(p)])
        return c[_prune_classic(rule, c)]
    if method == "optimal":
        q = p[_prune_optimal(rule, p)]
        return q[corner_points(q)]  # equal-length chains may keep collinear nodes
    state = _seen_state()
    keep, state[1] = _prune_paper(rule, p, skip, state[0], state[1], int(max_iterations), TURN_EPS)
    return p[keep]


@nb.njit(cache=True)
def _prune_paper(
    rule: MotionRule,
    p: NDArray[np.float64],
    skip: bool,
    seen: NDArray[np.int64],
    tick: int,
    max_iterations: int,
    eps: float,
) -> tuple[NDArray[np.int64], int]:
    """Fig. 2b in one compiled pass: the backward sweep, then forward and backward
    sweeps over the kept nodes until the list no longer changes (at most
    ``max_iterations`` sweeps), then the turning points of the result. Returns the
    kept indices of ``p`` and the next region tick."""
    queue = np.empty(_REGION_BUDGET if skip else 0, np.int64)
    none = np.full(2, -1, np.int64)  # no region: a table and a seen list of one slot
    idx = np.arange(p.shape[0])
    q = p
    for it in range(max_iterations):
        table, sn, qq = none, none, queue[:0]
        # a few nodes are walked faster than regions are grown or shadows cast
        fast = skip and q.shape[0] > _FEW
        if fast:
            t, ok = _index_path(q, rule[0].shape[1], rule[0].shape[0])
            if ok:
                table, sn, qq = t, seen, queue
        sweep_args = (rule, q, fast, table, sn, qq, tick)
        if it % 2 == 0:
            keep, tick = _sweep_backward(*sweep_args)
        else:
            keep, tick = _sweep_forward(*sweep_args)
        changed = keep.shape[0] != q.shape[0]
        idx = idx[keep]
        q = np.ascontiguousarray(q[keep])
        if it > 0 and not changed:
            break
    return idx[_corners(q, eps)], tick


#: paths of at most this many nodes are swept plainly (each candidate walked)
_FEW = 12
_LOCAL = threading.local()


def _seen_state() -> list[Any]:
    """This thread's region table and its next tick: ``[seen, tick]``.

    The table's entries are stamped with the tick of the scan that wrote them
    and the ticks only grow (each sweep returns the next one, stored at once),
    so one table serves every call of the thread without being cleared (a fresh
    one was 128 KiB filled per call) and an entry is never mistaken for a later
    scan's. One table per thread: concurrent plans never share one.
    """
    state = getattr(_LOCAL, "seen", None)
    if state is None:
        state = _LOCAL.seen = [np.full(4 * _REGION_BUDGET, -1, np.int64), 0]
    return cast(list[Any], state)
