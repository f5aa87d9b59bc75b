"""Exact clearances by local search: the distance from points to the nearest obstacle cell.

The clearance of a point ``p`` (cell coordinates) is the Euclidean distance to
the nearest point of the nearest blocked cell of a boolean grid, each cell
being its closed unit square (``0`` inside one); cells outside the grid do not
count. This is the distance the clearance margin keeps
(:mod:`forestnav.maps.morphology`). It is found by scanning square rings of
cells around the cell ``c`` nearest to ``p``: a cell of ring ``r``
(``max(|dx|, |dy|) = r`` from ``c``) is at least ``r - 1`` from ``p``, so the
scan stops at the first ring that cannot hold anything nearer than the best
found. The cost is about
the square of the clearance in cells, wherever the point lies on the map, and
nothing is built for the whole map.

Along a path (:func:`min_clearance_along`), consecutive samples are close: the
clearance of a sample is at least the previous one's less the step between
them, so a sample whose bound is no smaller than the smallest clearance found
so far cannot lower it and is not searched at all. Far from obstacles only one
sample in many is searched; near them every one is, with a small search.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np
from numpy.typing import NDArray

__all__ = [
    "cell_clearance_kernel",
    "clearance_kernel",
    "min_clearance_along",
    "polygon_clearance",
]


@nb.njit(cache=True, inline="always")
def _nearest(occ: NDArray[np.bool_], px: float, py: float, best: float, half: float = 0.0) -> float:
    """Distance (cells) from (px, py) to the nearest True cell's square, or ``best``.

    With ``half = 0.5`` the distance from the square of the cell centred at
    ``(px, py)`` instead of from the point.
    """
    h, w = occ.shape
    cx = int(math.floor(px + 0.5))
    cy = int(math.floor(py + 0.5))
    reach = max(cx, w - 1 - cx, cy, h - 1 - cy) + 1  # rings beyond this lie off the grid
    r = 0
    while r <= reach and r - 1.0 - half < best:
        y0 = cy - r
        y1 = cy + r
        for y in range(max(y0, 0), min(y1, h - 1) + 1):
            edge = y == y0 or y == y1
            x = cx - r
            while x <= cx + r:
                if 0 <= x < w and occ[y, x]:
                    gx = max(abs(x - px) - 0.5 - half, 0.0)
                    gy = max(abs(y - py) - 0.5 - half, 0.0)
                    d = math.sqrt(gx * gx + gy * gy)
                    if d < best:
                        best = d
                # inner rows of the ring: only its two end cells
                x = x + 1 if edge or r == 0 else x + 2 * r
        r += 1
    return best


@nb.njit(cache=True)
def clearance_kernel(occ: NDArray[np.bool_], pts: NDArray[np.float64]) -> NDArray[np.float64]:
    """Exact clearance (cells) of every point; ``inf`` where the grid has no True cell."""
    out = np.empty(pts.shape[0])
    for i in range(pts.shape[0]):
        out[i] = _nearest(occ, pts[i, 0], pts[i, 1], np.inf)
    return out


@nb.njit(cache=True)
def cell_clearance_kernel(occ: NDArray[np.bool_], cells: NDArray[np.int64]) -> NDArray[np.float64]:
    """Exact distance (cells) from the square of each cell ``(x, y)`` to the nearest True cell's."""
    out = np.empty(cells.shape[0])
    for i in range(cells.shape[0]):
        out[i] = _nearest(occ, float(cells[i, 0]), float(cells[i, 1]), np.inf, 0.5)
    return out


@nb.njit(cache=True)
def min_clearance_along(occ: NDArray[np.bool_], pts: NDArray[np.float64]) -> float:
    """Exact minimum clearance (cells) over the points ``pts``, in order (see the module doc).

    A point is searched only when the bound carried from the last searched
    point (its clearance less the distance walked since) is below the minimum
    so far, and then only up to a cap a little above that minimum: when
    nothing lies within the cap, the cap itself is the point's new bound.
    """
    best = np.inf
    bound = -np.inf
    for i in range(pts.shape[0]):
        if i > 0:
            bound -= math.hypot(pts[i, 0] - pts[i - 1, 0], pts[i, 1] - pts[i - 1, 1])
        if bound >= best:
            continue
        cap = best + 8.0 + 0.25 * best  # inf until the first search
        d = _nearest(occ, pts[i, 0], pts[i, 1], cap)
        bound = d  # exact when below the cap, else a lower bound
        if d < best:
            best = d
    return best


# ----------------------------------------------------- segments and triangles
@nb.njit(cache=True, inline="always")
def _point_box(px: float, py: float, cx: float, cy: float) -> float:
    gx = max(abs(px - cx) - 0.5, 0.0)
    gy = max(abs(py - cy) - 0.5, 0.0)
    return math.sqrt(gx * gx + gy * gy)


@nb.njit(cache=True, inline="always")
def _point_segment(px: float, py: float, ax: float, ay: float, bx: float, by: float) -> float:
    dx = bx - ax
    dy = by - ay
    ll = dx * dx + dy * dy
    t = 0.0 if ll <= 0.0 else min(max(((px - ax) * dx + (py - ay) * dy) / ll, 0.0), 1.0)
    ex = ax + t * dx - px
    ey = ay + t * dy - py
    return math.sqrt(ex * ex + ey * ey)


@nb.njit(cache=True, inline="always")
def _segment_hits_box(ax: float, ay: float, bx: float, by: float, cx: float, cy: float) -> bool:
    """True when the segment meets the closed unit square at ``(cx, cy)`` (Liang-Barsky)."""
    t0 = 0.0
    t1 = 1.0
    for axis in range(2):
        a = ax if axis == 0 else ay
        d = (bx - ax) if axis == 0 else (by - ay)
        lo = (cx if axis == 0 else cy) - 0.5
        hi = lo + 1.0
        if abs(d) < 1e-15:
            if a < lo or a > hi:
                return False
            continue
        u = (lo - a) / d
        v = (hi - a) / d
        t0 = max(t0, min(u, v))
        t1 = min(t1, max(u, v))
    return t0 <= t1


@nb.njit(cache=True, inline="always")
def _segment_box(ax: float, ay: float, bx: float, by: float, cx: float, cy: float) -> float:
    """Exact distance from the segment a-b to the closed unit square at ``(cx, cy)``."""
    if _segment_hits_box(ax, ay, bx, by, cx, cy):
        return 0.0
    d = min(_point_box(ax, ay, cx, cy), _point_box(bx, by, cx, cy))
    for sx in (-0.5, 0.5):
        for sy in (-0.5, 0.5):
            d = min(d, _point_segment(cx + sx, cy + sy, ax, ay, bx, by))
    return d


@nb.njit(cache=True)
def polygon_clearance(occ: NDArray[np.bool_], poly: NDArray[np.float64], cap: float) -> float:
    """Exact distance (cells) from a segment or triangle to the nearest True cell's square.

    ``poly`` is ``(2, 2)`` (a segment) or ``(3, 2)`` (a triangle, its inside
    included), in cell coordinates; cells outside the grid do not count. Cells
    farther than ``cap`` are not looked at: the result is ``min(distance, cap)``
    (``cap`` when nothing is nearer).
    """
    h, w = occ.shape
    n = poly.shape[0]
    x0 = poly[0, 0]
    x1 = x0
    y0 = poly[0, 1]
    y1 = y0
    for i in range(1, n):
        x0 = min(x0, poly[i, 0])
        x1 = max(x1, poly[i, 0])
        y0 = min(y0, poly[i, 1])
        y1 = max(y1, poly[i, 1])
    reach = cap + 1.0
    i0 = max(int(math.floor(x0 - reach)), 0)
    i1 = min(int(math.ceil(x1 + reach)), w - 1)
    j0 = max(int(math.floor(y0 - reach)), 0)
    j1 = min(int(math.ceil(y1 + reach)), h - 1)
    best = cap
    det = 0.0
    if n == 3:
        det = (poly[1, 0] - poly[0, 0]) * (poly[2, 1] - poly[0, 1]) - (poly[1, 1] - poly[0, 1]) * (
            poly[2, 0] - poly[0, 0]
        )
    for j in range(j0, j1 + 1):
        for i in range(i0, i1 + 1):
            if not occ[j, i]:
                continue
            cx = float(i)
            cy = float(j)
            # a quick lower bound: the square lies within sqrt(2)/2 of its centre
            d = math.inf
            for e in range(n if n == 3 else 1):
                a = e
                b = (e + 1) % n
                d = min(
                    d,
                    _point_segment(cx, cy, poly[a, 0], poly[a, 1], poly[b, 0], poly[b, 1]),
                )
            inside = False
            if n == 3 and abs(det) > 1e-15:
                s1 = (poly[1, 0] - poly[0, 0]) * (cy - poly[0, 1]) - (poly[1, 1] - poly[0, 1]) * (
                    cx - poly[0, 0]
                )
                s2 = (poly[2, 0] - poly[1, 0]) * (cy - poly[1, 1]) - (poly[2, 1] - poly[1, 1]) * (
                    cx - poly[1, 0]
                )
                s3 = (poly[0, 0] - poly[2, 0]) * (cy - poly[2, 1]) - (poly[0, 1] - poly[2, 1]) * (
                    cx - poly[2, 0]
                )
                sg = 1.0 if det > 0 else -1.0
                inside = sg * s1 >= 0.0 and sg * s2 >= 0.0 and sg * s3 >= 0.0
            if inside:
                return 0.0
            if d - 0.7072 >= best:
                continue
            for e in range(n if n == 3 else 1):
                a = e
                b = (e + 1) % n
                best = min(
                    best, _segment_box(poly[a, 0], poly[a, 1], poly[b, 0], poly[b, 1], cx, cy)
                )
    return best
