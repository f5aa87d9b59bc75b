"""Redundant turning-point removal on voxel maps (the paper's Fig. 2, with 3D segment checks).

The strategies of :func:`forestnav.postprocess.prune_turning_points` (``classic``,
``paper``, ``optimal``, ``none``), over ``(N, 3)`` voxel paths, with every kept
segment checked by the problem's :class:`~forestnav.collision.voxel.VoxelChecker`
(collision-free under the strict rule and within its climb limit), so a pruned
path is valid whenever its input was and never steeper than the checker allows.

The 2D sweeps skip candidates hidden in the shadow of a blocked cell (a cone in
the plane); that geometry has no cheap exact 3D counterpart, so the 3D sweeps
walk every candidate's segment, which keeps exactly the nodes the plain 2D scan
keeps (its ``skip=False``). A 3D twin of the 2D kernels for that reason: they
are the 2D scans with the 3D walker.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray

from forestnav.collision.voxel import VoxelChecker, as_voxel_checker, segment_valid3
from forestnav.errors import InvalidParameterError
from forestnav.geometry import TURN_EPS, corner_indices
from forestnav.maps.voxel import VoxelMap
from forestnav.planning.config import PruneMethod
from forestnav.postprocess.pruning import chain_of

__all__ = ["prune_turning_points3"]


@nb.njit(cache=True, inline="always")
def _free(occ, climb_tan, p, i, j):
    return segment_valid3(occ, climb_tan, p[i, 0], p[i, 1], p[i, 2], p[j, 0], p[j, 1], p[j, 2])


@nb.njit(cache=True)
def _prune_classic3(occ, climb_tan, p):
    """Fig. 2a: from anchor P_i try P_{i+2}, P_{i+3}, ...; keep the last node before a failure."""
    n = p.shape[0]
    keep = np.empty(n, np.int64)
    keep[0] = 0
    k = 1
    anchor = 0
    last = 1
    while last < n - 1:
        nxt = last + 1
        if _free(occ, climb_tan, p, anchor, nxt):
            last = nxt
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
def _sweep_backward3(occ, climb_tan, p):
    """Fig. 2b, one sweep: from P_g find the first node from the start that it sees, and repeat."""
    n = p.shape[0]
    rev = np.empty(n, np.int64)
    k = 0
    cur = n - 1
    rev[k] = cur
    k += 1
    while cur > 0:
        j = 0
        while j < cur - 1:
            if _free(occ, climb_tan, p, j, cur):
                break
            j += 1
        cur = j
        rev[k] = cur
        k += 1
    out = np.empty(k, np.int64)
    for i in range(k):
        out[i] = rev[k - 1 - i]
    return out


@nb.njit(cache=True)
def _sweep_forward3(occ, climb_tan, p):
    """The mirrored sweep: from P_s find the last node towards the goal that it sees."""
    n = p.shape[0]
    out = np.empty(n, np.int64)
    k = 0
    cur = 0
    out[k] = cur
    k += 1
    while cur < n - 1:
        j = n - 1
        while j > cur + 1:
            if _free(occ, climb_tan, p, cur, j):
                break
            j -= 1
        cur = j
        out[k] = cur
        k += 1
    return out[:k]


@nb.njit(cache=True)
def _prune_optimal3(occ, climb_tan, p):
    """Shortest polyline through the path's own nodes in their visibility graph (DP)."""
    n = p.shape[0]
    dist = np.full(n, np.inf)
    prev = np.full(n, -1, np.int64)
    dist[0] = 0.0
    for j in range(1, n):
        dist[j] = dist[j - 1] + math.sqrt(
            (p[j, 0] - p[j - 1, 0]) ** 2
            + (p[j, 1] - p[j - 1, 1]) ** 2
            + (p[j, 2] - p[j - 1, 2]) ** 2
        )
        prev[j] = j - 1
        for i in range(j - 2, -1, -1):
            dij = math.sqrt(
                (p[j, 0] - p[i, 0]) ** 2 + (p[j, 1] - p[i, 1]) ** 2 + (p[j, 2] - p[i, 2]) ** 2
            )
            if dist[i] + dij >= dist[j] - 1e-12:
                continue
            if _free(occ, climb_tan, p, i, j):
                dist[j] = dist[i] + dij
                prev[j] = i
    return chain_of(prev)


def prune_turning_points3(
    path: ArrayLike,
    checker: VoxelChecker | VoxelMap,
    method: PruneMethod = "paper",
    *,
    max_iterations: int = 20,
) -> NDArray[np.float64]:
    """Remove redundant turning points of a 3D path (section 2.2.3, Fig. 2).

    Parameters
    ----------
    path
        ``(N, 3)`` voxel points of a valid path (each consecutive segment valid).
    checker
        The checker every kept segment must pass (a map means its checker
        without clearance or limits).
    method
        As :func:`forestnav.postprocess.prune_turning_points`: ``"paper"``
        (Fig. 2b, backward and forward sweeps alternated until the kept nodes no
        longer change, at most ``max_iterations`` sweeps), ``"classic"`` (Fig. 2a),
        ``"optimal"`` (the shortest polyline over the path's nodes) or ``"none"``.

    Returns
    -------
    The kept points, a sub-sequence of the input with its first and last point;
    every segment passes the checker and the result is never longer than the input.

    Examples
    --------
    >>> stairs = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [1, 1, 1], [2, 1, 1]], float)
    >>> prune_turning_points3(stairs, VoxelMap(np.zeros((2, 2, 3), bool))).tolist()
    [[0.0, 0.0, 0.0], [2.0, 1.0, 1.0]]
    """
    p = np.ascontiguousarray(np.asarray(path, dtype=np.float64).reshape(-1, 3))
    if method not in ("none", "classic", "paper", "optimal"):
        raise InvalidParameterError(
            f"unknown pruning method {method!r}; use none, classic, paper or optimal",
            field="prune",
        )
    if p.shape[0] <= 2 or method == "none":
        return p.copy()
    ch = as_voxel_checker(checker)
    occ, climb = ch.occupancy, ch.climb_tan
    if method == "classic":
        c = np.ascontiguousarray(p[corner_indices(p, TURN_EPS)])
        return c[_prune_classic3(occ, climb, c)]
    if method == "optimal":
        q = p[_prune_optimal3(occ, climb, p)]
        return q[corner_indices(q, TURN_EPS)]
    q = np.ascontiguousarray(p[_sweep_backward3(occ, climb, p)])
    for it in range(max_iterations - 1):
        sweep = _sweep_forward3 if it % 2 == 0 else _sweep_backward3
        r = np.ascontiguousarray(q[sweep(occ, climb, q)])
        if r.shape[0] == q.shape[0]:
            break
        q = r
    return q[corner_indices(q, TURN_EPS)]
