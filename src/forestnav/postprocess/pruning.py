"""Redundant turning-point removal (the paper's section 2.2.3, Fig. 2), after any planner.

Every segment a pruned path keeps is checked by the problem's validity checker
(:class:`~forestnav.collision.GridChecker`), the same rule and clearance the
planner used, so a pruned path is valid whenever its input was. Paths are
``(N, 2)`` arrays of continuous cell points ``(x, y)``.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray

from forestnav.collision.checker import GridChecker, as_checker
from forestnav.collision.segment import segment_free_rule
from forestnav.errors import InvalidParameterError
from forestnav.geometry import TURN_EPS, corner_indices
from forestnav.maps.grid import GridMap
from forestnav.planning.config import PruneMethod

__all__ = ["TURN_EPS", "corner_points", "prune_turning_points"]


def corner_points(path: ArrayLike) -> NDArray[np.int64]:
    """Indices of the endpoints and turning points of a polyline (heading change > ``TURN_EPS``)."""
    return corner_indices(path, TURN_EPS)


# ------------------------------------------------------------------ kernels
@nb.njit(cache=True)
def _free(occ: NDArray[np.bool_], closed: bool, p: NDArray[np.float64], i: int, j: int) -> bool:
    return segment_free_rule(occ, p[i, 0], p[i, 1], p[j, 0], p[j, 1], closed)


@nb.njit(cache=True)
def _prune_classic(
    occ: NDArray[np.bool_], closed: bool, p: NDArray[np.float64]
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
        if _free(occ, closed, p, anchor, nxt):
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


@nb.njit(cache=True)
def _sweep_backward(
    occ: NDArray[np.bool_], closed: bool, p: NDArray[np.float64]
) -> NDArray[np.int64]:
    """Fig. 2b, one sweep: from P_g find the first node from the start that it sees, and repeat."""
    n = p.shape[0]
    rev = np.empty(n, np.int64)
    k = 0
    cur = n - 1
    rev[k] = cur
    k += 1
    while cur > 0:
        j = 0
        while j < cur - 1 and not _free(occ, closed, p, j, cur):
            j += 1
        cur = j
        rev[k] = cur
        k += 1
    out = np.empty(k, np.int64)
    for i in range(k):
        out[i] = rev[k - 1 - i]
    return out


@nb.njit(cache=True)
def _sweep_forward(
    occ: NDArray[np.bool_], closed: bool, p: NDArray[np.float64]
) -> NDArray[np.int64]:
    """The mirrored sweep: from P_s find the last node towards the goal that it sees."""
    n = p.shape[0]
    out = np.empty(n, np.int64)
    k = 0
    cur = 0
    out[k] = cur
    k += 1
    while cur < n - 1:
        j = n - 1
        while j > cur + 1 and not _free(occ, closed, p, cur, j):
            j -= 1
        cur = j
        out[k] = cur
        k += 1
    return out[:k]


@nb.njit(cache=True)
def _prune_optimal(
    occ: NDArray[np.bool_], closed: bool, p: NDArray[np.float64]
) -> NDArray[np.int64]:
    """Shortest polyline through the path's own nodes in their visibility graph (DP)."""
    n = p.shape[0]
    dist = np.full(n, np.inf)
    prev = np.full(n, -1, np.int64)
    dist[0] = 0.0
    for j in range(1, n):
        # the consecutive edge is always free (the input is a valid path)
        dist[j] = dist[j - 1] + math.hypot(p[j, 0] - p[j - 1, 0], p[j, 1] - p[j - 1, 1])
        prev[j] = j - 1
        for i in range(j - 2, -1, -1):
            dij = math.hypot(p[j, 0] - p[i, 0], p[j, 1] - p[i, 1])
            # prune: a lower bound no better than the best known needs no segment check
            if dist[i] + dij >= dist[j] - 1e-12:
                continue
            if _free(occ, closed, p, i, j):
                dist[j] = dist[i] + dij
                prev[j] = i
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


def prune_turning_points(
    path: ArrayLike,
    checker: GridChecker | GridMap,
    method: PruneMethod = "paper",
    *,
    max_iterations: int = 20,
) -> NDArray[np.float64]:
    """Remove redundant turning points (the paper's section 2.2.3, Fig. 2).

    Parameters
    ----------
    path
        ``(N, 2)`` cell points of a valid path (each consecutive segment free).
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
    """
    p = np.ascontiguousarray(np.asarray(path, dtype=np.float64).reshape(-1, 2))
    if method not in ("none", "classic", "paper", "optimal"):
        raise InvalidParameterError(
            f"unknown pruning method {method!r}; use none, classic, paper or optimal",
            field="prune",
        )
    if p.shape[0] <= 2 or method == "none":
        return p.copy()
    ch = as_checker(checker)
    occ, closed = ch.occupancy, ch.closed
    if method == "classic":
        c = p[corner_points(p)]
        return c[_prune_classic(occ, closed, c)]
    if method == "optimal":
        q = p[_prune_optimal(occ, closed, p)]
        return q[corner_points(q)]  # equal-length chains may keep collinear nodes
    q = p[_sweep_backward(occ, closed, p)]
    for it in range(max_iterations - 1):
        sweep = _sweep_forward if it % 2 == 0 else _sweep_backward
        r = q[sweep(occ, closed, q)]
        if r.shape[0] == q.shape[0]:
            break
        q = r
    return q[corner_points(q)]
