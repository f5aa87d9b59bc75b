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

__all__ = ["cell_clearance_kernel", "clearance_kernel", "min_clearance_along"]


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
