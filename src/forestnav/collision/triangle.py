"""Whether a triangle is free: the area an autopilot may cut across at a waypoint.

A multicopter does not fly through its waypoints: it switches to the next leg
once it is inside the waypoint's acceptance radius and turns across the inside
of the corner (:mod:`forestnav.export.corners`). The region it may fly there is
the triangle between the waypoint and the points at the acceptance radius
along its two legs, and every cell that triangle touches must be free, as the
cells a straight motion touches must be for the line walker
(:mod:`forestnav.collision.segment`, :mod:`forestnav.collision.voxel`).

The test is exact for closed cells (squares in 2D, cubes in 3D): a cell is
touched when it shares a point with the closed triangle, decided by the
separating axis theorem (2D: the two cell axes and the three edge normals; 3D:
the three cell axes, the triangle's normal and the nine cross products of the
cell axes with the triangle's edges, Akenine-Moeller's test). Only the cells of
the triangle's bounding box are looked at; cells outside the map are blocked.
``closed=False`` is the touching rule of ``corner_cutting``: a cell must share
an interior point with the triangle (overlaps thinner than ``1e-9`` cell do not
count). A degenerate triangle (a straight corner, or ``R = 0``) is the segment
or point it spans, with the same answer as the walker on it.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np
from numpy.typing import NDArray

__all__ = ["triangle_free", "triangle_free3"]

_EPS = 1e-9


@nb.njit(cache=True, inline="always")
def _separated(lo_a: float, hi_a: float, lo_b: float, hi_b: float, slack: float) -> bool:
    """True when the intervals are apart (closed: ``slack > 0``; open: ``slack < 0``)."""
    return lo_a > hi_b + slack or lo_b > hi_a + slack


@nb.njit(cache=True, inline="always")
def _cell_hits2(
    cx: float,
    cy: float,
    ax: float,
    ay: float,
    bx: float,
    by: float,
    qx: float,
    qy: float,
    slack: float,
) -> bool:
    """True when the unit square centred at ``(cx, cy)`` meets the triangle a b q."""
    # the square's axes
    if _separated(min(ax, bx, qx), max(ax, bx, qx), cx - 0.5, cx + 0.5, slack):
        return False
    if _separated(min(ay, by, qy), max(ay, by, qy), cy - 0.5, cy + 0.5, slack):
        return False
    # the three edge normals
    for k in range(3):
        if k == 0:
            ex, ey, ox, oy = bx - ax, by - ay, qx, qy
            px, py = ax, ay
        elif k == 1:
            ex, ey, ox, oy = qx - bx, qy - by, ax, ay
            px, py = bx, by
        else:
            ex, ey, ox, oy = ax - qx, ay - qy, bx, by
            px, py = qx, qy
        nx, ny = -ey, ex
        length = math.sqrt(nx * nx + ny * ny)
        if length < 1e-12:
            continue  # a degenerate edge has no normal
        nx /= length
        ny /= length
        t0 = nx * px + ny * py  # both ends of the edge
        t1 = nx * ox + ny * oy  # the opposite vertex
        c = nx * cx + ny * cy
        r = 0.5 * (abs(nx) + abs(ny))
        if _separated(min(t0, t1), max(t0, t1), c - r, c + r, slack):
            return False
    return True


@nb.njit(cache=True)
def triangle_free(
    occ: NDArray[np.bool_],
    ax: float,
    ay: float,
    bx: float,
    by: float,
    qx: float,
    qy: float,
    closed: bool,
) -> bool:
    """True when no blocked (or off-map) cell of ``occ`` meets the triangle a b q (cells).

    ``occ`` is indexed ``[y, x]``; cell ``(x, y)`` is the square
    ``[x - 0.5, x + 0.5] x [y - 0.5, y + 0.5]``. A non-finite vertex is not free.
    """
    if not (
        math.isfinite(ax)
        and math.isfinite(ay)
        and math.isfinite(bx)
        and math.isfinite(by)
        and math.isfinite(qx)
        and math.isfinite(qy)
    ):
        return False
    slack = _EPS if closed else -_EPS
    h, w = occ.shape
    x0 = int(math.floor(min(ax, bx, qx) + 0.5 - slack))
    x1 = int(math.floor(max(ax, bx, qx) + 0.5 + slack))
    y0 = int(math.floor(min(ay, by, qy) + 0.5 - slack))
    y1 = int(math.floor(max(ay, by, qy) + 0.5 + slack))
    for y in range(y0, y1 + 1):
        for x in range(x0, x1 + 1):
            inside = 0 <= x < w and 0 <= y < h
            if inside and not occ[y, x]:
                continue
            if _cell_hits2(float(x), float(y), ax, ay, bx, by, qx, qy, slack):
                return False
    return True


@nb.njit(cache=True, inline="always")
def _axis_test3(
    n0: float,
    n1: float,
    n2: float,
    v: NDArray[np.float64],
    c0: float,
    c1: float,
    c2: float,
    slack: float,
) -> bool:
    """True when the axis ``n`` separates the triangle ``v`` (3 x 3) from the cube at ``c``."""
    length = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
    if length < 1e-12:
        return False  # a degenerate axis separates nothing
    n0 /= length
    n1 /= length
    n2 /= length
    lo = math.inf
    hi = -math.inf
    for i in range(3):
        t = n0 * v[i, 0] + n1 * v[i, 1] + n2 * v[i, 2]
        lo = min(lo, t)
        hi = max(hi, t)
    c = n0 * c0 + n1 * c1 + n2 * c2
    r = 0.5 * (abs(n0) + abs(n1) + abs(n2))
    return _separated(lo, hi, c - r, c + r, slack)


@nb.njit(cache=True)
def _cell_hits3(v: NDArray[np.float64], c0: float, c1: float, c2: float, slack: float) -> bool:
    """True when the unit cube centred at ``c`` meets the triangle ``v`` (separating axes)."""
    for a in range(3):  # the cube's face normals
        lo = min(v[0, a], v[1, a], v[2, a])
        hi = max(v[0, a], v[1, a], v[2, a])
        c = c0 if a == 0 else (c1 if a == 1 else c2)
        if _separated(lo, hi, c - 0.5, c + 0.5, slack):
            return False
    e = np.empty((3, 3))
    for i in range(3):
        for a in range(3):
            e[i, a] = v[(i + 1) % 3, a] - v[i, a]
    # the triangle's normal
    n0 = e[0, 1] * e[1, 2] - e[0, 2] * e[1, 1]
    n1 = e[0, 2] * e[1, 0] - e[0, 0] * e[1, 2]
    n2 = e[0, 0] * e[1, 1] - e[0, 1] * e[1, 0]
    if _axis_test3(n0, n1, n2, v, c0, c1, c2, slack):
        return False
    # the cube's axes crossed with the edges
    for i in range(3):
        ex, ey, ez = e[i, 0], e[i, 1], e[i, 2]
        if _axis_test3(0.0, -ez, ey, v, c0, c1, c2, slack):  # x cross e
            return False
        if _axis_test3(ez, 0.0, -ex, v, c0, c1, c2, slack):  # y cross e
            return False
        if _axis_test3(-ey, ex, 0.0, v, c0, c1, c2, slack):  # z cross e
            return False
    return True


@nb.njit(cache=True)
def triangle_free3(occ: NDArray[np.bool_], v: NDArray[np.float64]) -> bool:
    """True when no blocked (or off-map) voxel of ``occ`` meets the triangle ``v`` (3 x 3 voxels).

    ``occ`` is indexed ``[z, y, x]``; voxel ``(x, y, z)`` is the closed unit cube
    centred there (the strict rule of the 3D walker). A non-finite vertex is not free.
    """
    for i in range(3):
        for a in range(3):
            if not math.isfinite(v[i, a]):
                return False
    slack = _EPS
    nz, ny, nx = occ.shape
    lo = np.empty(3, np.int64)
    hi = np.empty(3, np.int64)
    for a in range(3):
        lo[a] = int(math.floor(min(v[0, a], v[1, a], v[2, a]) + 0.5 - slack))
        hi[a] = int(math.floor(max(v[0, a], v[1, a], v[2, a]) + 0.5 + slack))
    for z in range(lo[2], hi[2] + 1):
        for y in range(lo[1], hi[1] + 1):
            for x in range(lo[0], hi[0] + 1):
                inside = 0 <= x < nx and 0 <= y < ny and 0 <= z < nz
                if inside and not occ[z, y, x]:
                    continue
                if _cell_hits3(v, float(x), float(y), float(z), slack):
                    return False
    return True
