"""The one line walker of forestnav: exact segment traversal on the grid.

Every motion check in the project (the Theta* line of sight, RRT edges,
turning-point pruning, B-spline verification, export legs) calls
:func:`segment_blocker` (or its verdict, :func:`segment_free_rule`),
usually through a :class:`~forestnav.collision.GridChecker`. There is no second
line walker.

Rules
-----
Cells are unit squares centred on integer cell coordinates (``GridMap`` frame:
cell ``(x, y)`` covers ``[x-0.5, x+0.5] x [y-0.5, y+0.5]``); cells outside the
map are obstacles. Two rules, matching the two move rules of the grid search:

* **strict** (``closed=True``, the default move rule, no corner cutting):
  obstacles are *closed* squares, and a segment is free when it shares no
  point with any of them;
* **touching** (``closed=False``, for ``corner_cutting=True``): obstacles are
  *open* squares, and a segment is free when it enters no obstacle's interior.
  It may touch an obstacle's edge or corner, so a diagonal move between two
  obstacles that meet at a corner (which the corner-cutting search allows) is
  free, and so is a segment that runs exactly along an obstacle's edge.

The strict rule, spelled out (each item is "touches a closed square"):

* every cell whose interior the segment passes through (a supercover traversal in
  the Amanatides-Woo style, so no cell is skipped however shallow the angle);
* **corner rule**: where the segment passes exactly through a grid vertex, the two
  cells beside the diagonal step are touched too, so the segment is blocked if
  either is an obstacle. This is the same rule as "no corner cutting" for a
  diagonal move of the search;
* a segment that runs exactly along a cell boundary touches the cells on both sides;
* segments are closed: an endpoint that lies exactly on a cell boundary (or
  vertex) touches every cell whose closed square contains it.

"Exactly" means within ``1e-9`` in the segment parameter / cell units.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray

from forestnav.maps.grid import GridMap

__all__ = [
    "path_is_free",
    "segment_blocker",
    "segment_free_core",
    "segment_free_rule",
    "segment_is_free",
    "segments_are_free",
]

_EPS = 1e-9


@nb.njit(cache=True, inline="always")
def _blocked(occ: NDArray[np.bool_], i: int, j: int) -> bool:
    h, w = occ.shape
    if i < 0 or j < 0 or i >= w or j >= h:
        return True
    return bool(occ[j, i])


@nb.njit(cache=True)
def _axis_run(
    occ: NDArray[np.bool_], a0: float, b0: float, c: float, along_x: bool, closed: bool
) -> tuple[bool, int, int]:
    """Free test of an axis-parallel segment from a0 to b0 at constant coordinate c.

    Coordinates are shifted (cell i covers [i, i+1), so shifted index i is cell
    column i). Returns ``(free, x, y)`` with a blocked cell ``(x, y)`` when not free.
    """
    lo = min(a0, b0)
    hi = max(a0, b0)
    cf = math.floor(c)
    on_line = abs(c - round(c)) < _EPS
    if closed:
        # closed squares: an end exactly on a boundary touches the cell beyond it too,
        # and a run along a boundary touches the cells on both sides
        i0 = int(math.floor(lo - _EPS))
        i1 = int(math.floor(hi + _EPS))
        j0 = int(round(c)) - 1 if on_line else int(cf)
        j1 = int(round(c)) if on_line else int(cf)
    else:
        # open squares: only cells whose interior the run enters
        if on_line:
            return True, 0, 0
        i0 = int(math.floor(lo + _EPS))
        i1 = int(math.ceil(hi - _EPS)) - 1
        j0 = int(cf)
        j1 = int(cf)
    for i in range(i0, i1 + 1):
        for j in range(j0, j1 + 1):
            if along_x:
                if _blocked(occ, i, j):
                    return False, i, j
            elif _blocked(occ, j, i):
                return False, j, i
    return True, 0, 0


@nb.njit(cache=True)
def _point_free(occ: NDArray[np.bool_], u: float, v: float) -> tuple[bool, int, int]:
    """Free test of a point (shifted coordinates): every cell whose closed square holds it."""
    i1 = int(math.floor(u + _EPS))
    j1 = int(math.floor(v + _EPS))
    i0 = int(math.floor(u - _EPS))
    j0 = int(math.floor(v - _EPS))
    for i in range(i0, i1 + 1):
        for j in range(j0, j1 + 1):
            if _blocked(occ, i, j):
                return False, i, j
    return True, 0, 0


@nb.njit(cache=True)
def segment_blocker(
    occ: NDArray[np.bool_], ax: float, ay: float, bx: float, by: float, closed: bool
) -> tuple[bool, int, int]:
    """The walker: ``(free, x, y)`` for the segment (ax, ay)-(bx, by) in cell coordinates.

    ``free`` is the rule's verdict (``closed=True`` the strict rule,
    ``closed=False`` the touching rule; see the module docstring). When the
    segment is not free, ``(x, y)`` is a blocked cell it touches (possibly
    outside the map), the first one met walking from ``a`` through the interior
    cells; a non-finite endpoint gives ``(False, 0, 0)``.
    """
    if not (math.isfinite(ax) and math.isfinite(ay) and math.isfinite(bx) and math.isfinite(by)):
        return False, 0, 0
    # shift so that cell i covers [i, i+1)
    u0 = ax + 0.5
    v0 = ay + 0.5
    u1 = bx + 0.5
    v1 = by + 0.5
    du = u1 - u0
    dv = v1 - v0
    if abs(du) < _EPS and abs(dv) < _EPS:
        if closed:
            return _point_free(occ, u0, v0)
        return _axis_run(occ, u0, u0, v0, True, False)
    if abs(dv) < _EPS:
        return _axis_run(occ, u0, u1, v0, True, closed)
    if abs(du) < _EPS:
        return _axis_run(occ, v0, v1, u0, False, closed)
    if closed:
        r = _point_free(occ, u0, v0)
        if not r[0]:
            return r
        r = _point_free(occ, u1, v1)
        if not r[0]:
            return r
    step_i = 1 if du > 0 else -1
    step_j = 1 if dv > 0 else -1
    # first cell: the one the segment enters when leaving its start point
    i = int(math.floor(u0)) if du > 0 else int(math.ceil(u0)) - 1
    j = int(math.floor(v0)) if dv > 0 else int(math.ceil(v0)) - 1
    i_end = int(math.ceil(u1)) - 1 if du > 0 else int(math.floor(u1))
    j_end = int(math.ceil(v1)) - 1 if dv > 0 else int(math.floor(v1))
    t_delta_i = abs(1.0 / du)
    t_delta_j = abs(1.0 / dv)
    next_u = (i + 1.0) if du > 0 else float(i)
    next_v = (j + 1.0) if dv > 0 else float(j)
    t_max_i = (next_u - u0) / du
    t_max_j = (next_v - v0) / dv
    n_steps = abs(i_end - i) + abs(j_end - j) + 2
    for _ in range(n_steps):
        if _blocked(occ, i, j):
            return False, i, j
        if i == i_end and j == j_end:
            return True, 0, 0
        if abs(t_max_i - t_max_j) < _EPS:
            if t_max_i >= 1.0 - _EPS:
                return True, 0, 0
            # through a vertex: the two side cells are touched (corner rule)
            if closed:
                if _blocked(occ, i + step_i, j):
                    return False, i + step_i, j
                if _blocked(occ, i, j + step_j):
                    return False, i, j + step_j
            i += step_i
            j += step_j
            t_max_i += t_delta_i
            t_max_j += t_delta_j
        elif t_max_i < t_max_j:
            if t_max_i >= 1.0 - _EPS:
                return True, 0, 0
            i += step_i
            t_max_i += t_delta_i
        else:
            if t_max_j >= 1.0 - _EPS:
                return True, 0, 0
            j += step_j
            t_max_j += t_delta_j
    return True, 0, 0


@nb.njit(cache=True, inline="always")
def segment_free_rule(
    occ: NDArray[np.bool_], ax: float, ay: float, bx: float, by: float, closed: bool
) -> bool:
    """True when the segment (ax, ay)-(bx, by) (cells) is free under the rule.

    ``closed=True`` is the strict rule, ``closed=False`` the touching rule (see
    the module docstring); the verdict of :func:`segment_blocker`.
    """
    return segment_blocker(occ, ax, ay, bx, by, closed)[0]


@nb.njit(cache=True, inline="always")
def segment_free_core(occ: NDArray[np.bool_], ax: float, ay: float, bx: float, by: float) -> bool:
    """The strict rule (:func:`segment_free_rule` with ``closed=True``)."""
    return segment_free_rule(occ, ax, ay, bx, by, True)


@nb.njit(cache=True)
def segments_free_kernel(
    occ: NDArray[np.bool_], a: NDArray[np.float64], b: NDArray[np.float64], closed: bool
) -> NDArray[np.bool_]:
    """Compiled batch: the rule's verdict for each segment ``a[n] -> b[n]``."""
    out = np.empty(a.shape[0], dtype=np.bool_)
    for n in range(a.shape[0]):
        out[n] = segment_free_rule(occ, a[n, 0], a[n, 1], b[n, 0], b[n, 1], closed)
    return out


def _occ(grid: GridMap | NDArray[np.bool_]) -> NDArray[np.bool_]:
    occ = grid.occupancy if isinstance(grid, GridMap) else np.asarray(grid, dtype=bool)
    return np.ascontiguousarray(occ)


def segment_is_free(
    grid: GridMap | NDArray[np.bool_], a: ArrayLike, b: ArrayLike, *, closed: bool = True
) -> bool:
    """True when the straight segment from ``a`` to ``b`` (cell coordinates) is free.

    Parameters
    ----------
    grid
        A :class:`GridMap` or a boolean ``(H, W)`` occupancy array, used as given
        (no clearance: see :class:`~forestnav.collision.GridChecker` for that).
    a, b
        Continuous points ``(x, y)`` in cell coordinates.
    closed
        The strict rule (default) or, with ``False``, the touching rule of
        corner-cutting moves (module docstring).

    Examples
    --------
    >>> import numpy as np
    >>> occ = np.zeros((3, 3), bool); occ[0, 1] = True
    >>> segment_is_free(occ, (0, 0), (0, 2)), segment_is_free(occ, (0, 1), (1, 0))
    (True, False)
    """
    ax, ay = (float(v) for v in np.asarray(a, dtype=np.float64).ravel()[:2])
    bx, by = (float(v) for v in np.asarray(b, dtype=np.float64).ravel()[:2])
    return bool(segment_free_rule(_occ(grid), ax, ay, bx, by, closed))


def segments_are_free(
    grid: GridMap | NDArray[np.bool_], a: ArrayLike, b: ArrayLike, *, closed: bool = True
) -> NDArray[np.bool_]:
    """Batched :func:`segment_is_free` for ``(N, 2)`` arrays of start and end points."""
    aa = np.ascontiguousarray(np.asarray(a, dtype=np.float64).reshape(-1, 2))
    bb = np.ascontiguousarray(np.asarray(b, dtype=np.float64).reshape(-1, 2))
    if aa.shape != bb.shape:
        raise ValueError(f"start and end arrays differ in shape: {aa.shape} vs {bb.shape}")
    return segments_free_kernel(_occ(grid), aa, bb, closed)


def path_is_free(
    grid: GridMap | NDArray[np.bool_], points: ArrayLike, *, closed: bool = True
) -> bool:
    """True when every segment of the polyline ``points`` (N x 2 cells) is free.

    A single point is free when the cells it touches are; an empty path is not free.
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if pts.shape[0] == 0:
        return False
    if pts.shape[0] == 1:
        return segment_is_free(grid, pts[0], pts[0], closed=closed)
    return bool(segments_are_free(grid, pts[:-1], pts[1:], closed=closed).all())
