"""Clamped cubic B-spline smoothing of 3D paths (the paper's section 2.2.4, Eq. 7), verified.

The construction, sampling and verification of
:func:`forestnav.postprocess.smooth_bspline`, in 3D: the control polygon puts one
control point on each side of every corner at distance ``R_i <= 0.6`` voxel (Eq.
7), the knot vector is clamped (the curve starts at the start and ends at the
goal), straight spans are one chord and curved spans are sampled so that chords
are at most ``spacing`` voxels long and turn by at most 10 degrees, and every
chord is checked by the problem's :class:`~forestnav.collision.voxel.VoxelChecker`
as it is made: collision-free under the strict rule *and within the climb
limit*. Where a chord fails, the radii of the corners that shape its span are
halved (below 1e-3 voxel: 0, where the curve follows the polyline), at most
``max_iterations`` rounds; when no valid curve is found the input polyline is
returned with ``fallback=True`` (the 2D fallback rules). A failing curve is never
returned, and the result is exactly the polyline that was checked.

Why a 3D twin of the 2D kernel: the 2D ``_smooth_kernel`` is unrolled on scalar
``x, y`` (de Boor's triangle, the turn bound through a 2D cross product) for
speed and is being tuned; this one is the same algorithm unrolled on ``x, y, z``,
with the 3D turn angle ``atan2(|a x b|, a . b)`` and the climb check added.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray

from forestnav.collision.voxel import (
    VoxelChecker,
    as_voxel_checker,
    nearest_obstacle,
    segment_valid3,
)
from forestnav.errors import InvalidParameterError
from forestnav.geometry import TURN_EPS, corner_indices, dedupe
from forestnav.maps.voxel import VoxelMap
from forestnav.postprocess.bspline import MAX_SAMPLE_TURN, SmoothResult

__all__ = ["smooth_bspline3"]

_MIN_CHORD = 1e-4
_MAX_STEPS = 2048


@nb.njit(cache=True, inline="always")
def _mix(t: NDArray[np.float64], lo: int, hi: int, u: float) -> float:
    a = t[lo]
    b = t[hi]
    return 0.0 if b == a else (u - a) / (b - a)


@nb.njit(cache=True, inline="always")
def _point_at3(ctrl, t, j, u):
    """Point of the cubic B-spline at ``u`` in span ``j`` (control points j..j+3), de Boor."""
    x0, y0, z0 = ctrl[j, 0], ctrl[j, 1], ctrl[j, 2]
    x1, y1, z1 = ctrl[j + 1, 0], ctrl[j + 1, 1], ctrl[j + 1, 2]
    x2, y2, z2 = ctrl[j + 2, 0], ctrl[j + 2, 1], ctrl[j + 2, 2]
    x3, y3, z3 = ctrl[j + 3, 0], ctrl[j + 3, 1], ctrl[j + 3, 2]
    a3 = _mix(t, j + 3, j + 6, u)
    a2 = _mix(t, j + 2, j + 5, u)
    a1 = _mix(t, j + 1, j + 4, u)
    x3, y3, z3 = (1 - a3) * x2 + a3 * x3, (1 - a3) * y2 + a3 * y3, (1 - a3) * z2 + a3 * z3
    x2, y2, z2 = (1 - a2) * x1 + a2 * x2, (1 - a2) * y1 + a2 * y2, (1 - a2) * z1 + a2 * z2
    x1, y1, z1 = (1 - a1) * x0 + a1 * x1, (1 - a1) * y0 + a1 * y1, (1 - a1) * z0 + a1 * z1
    a3 = _mix(t, j + 3, j + 5, u)
    a2 = _mix(t, j + 2, j + 4, u)
    x3, y3, z3 = (1 - a3) * x2 + a3 * x3, (1 - a3) * y2 + a3 * y3, (1 - a3) * z2 + a3 * z3
    x2, y2, z2 = (1 - a2) * x1 + a2 * x2, (1 - a2) * y1 + a2 * y2, (1 - a2) * z1 + a2 * z2
    a3 = _mix(t, j + 3, j + 4, u)
    return (1 - a3) * x2 + a3 * x3, (1 - a3) * y2 + a3 * y3, (1 - a3) * z2 + a3 * z3


@nb.njit(cache=True)
def _ctrl_polygon3(p, radii, out):
    """The control polygon: ``P_i - R_i u_in, P_i, P_i + R_i u_out`` at every corner."""
    n = p.shape[0]
    for d in range(3):
        out[0, d] = p[0, d]
        out[out.shape[0] - 1, d] = p[n - 1, d]
    for i in range(1, n - 1):
        r = radii[i - 1]
        li = math.sqrt(
            (p[i, 0] - p[i - 1, 0]) ** 2
            + (p[i, 1] - p[i - 1, 1]) ** 2
            + (p[i, 2] - p[i - 1, 2]) ** 2
        )
        lo = math.sqrt(
            (p[i + 1, 0] - p[i, 0]) ** 2
            + (p[i + 1, 1] - p[i, 1]) ** 2
            + (p[i + 1, 2] - p[i, 2]) ** 2
        )
        c = 3 * (i - 1) + 1
        for d in range(3):
            out[c, d] = p[i, d] - r * (p[i, d] - p[i - 1, d]) / li
            out[c + 1, d] = p[i, d]
            out[c + 2, d] = p[i, d] + r * (p[i + 1, d] - p[i, d]) / lo


@nb.njit(cache=True, inline="always")
def _straight3(ctrl, j):
    """True when control points j..j+3 lie on one line."""
    ax = ctrl[j + 3, 0] - ctrl[j, 0]
    ay = ctrl[j + 3, 1] - ctrl[j, 1]
    az = ctrl[j + 3, 2] - ctrl[j, 2]
    scale = abs(ax) + abs(ay) + abs(az) + 1e-300
    for r in (1, 2):
        bx = ctrl[j + r, 0] - ctrl[j, 0]
        by = ctrl[j + r, 1] - ctrl[j, 1]
        bz = ctrl[j + r, 2] - ctrl[j, 2]
        cx = ay * bz - az * by
        cy = az * bx - ax * bz
        cz = ax * by - ay * bx
        if abs(cx) + abs(cy) + abs(cz) > 1e-12 * scale * scale:
            return False
    return True


@nb.njit(cache=True, inline="always")
def _turn3(ax, ay, az, bx, by, bz):
    """Unsigned angle between two chords (0 when either is too short to have a direction)."""
    na = math.sqrt(ax * ax + ay * ay + az * az)
    nb_ = math.sqrt(bx * bx + by * by + bz * bz)
    if na < _MIN_CHORD or nb_ < _MIN_CHORD:
        return 0.0
    cx = ay * bz - az * by
    cy = az * bx - ax * bz
    cz = ax * by - ay * bx
    return math.atan2(math.sqrt(cx * cx + cy * cy + cz * cz), ax * bx + ay * by + az * bz)


@nb.njit(cache=True)
def _smooth_kernel3(p, radii, occ, climb_tan, spacing, max_turn, max_iterations):
    """Control polygon, sampling and check of the 3D curve in one pass (see the module doc).

    Returns ``(curve, control_points, radii, iterations, fallback)``.
    """
    n = p.shape[0]
    n_ctrl = 3 * (n - 2) + 2
    n_spans = n_ctrl - 3
    ctrl = np.empty((n_ctrl, 3))
    knots = np.empty(n_ctrl + 4)
    for i in range(4):
        knots[i] = 0.0
        knots[n_ctrl + i] = 1.0
    for i in range(1, n_spans):
        knots[3 + i] = i / n_spans
    rad = radii.copy()
    spacing2 = spacing * spacing
    out = np.empty((64, 3))
    buf = np.empty((64, 3))
    wsum = np.empty(9)
    hit = np.zeros(n - 2, np.bool_)
    for it in range(max_iterations + 1):
        _ctrl_polygon3(p, rad, ctrl)
        for d in range(3):
            out[0, d] = ctrl[0, d]
        m_out = 1
        any_hit = False
        hit[:] = False
        px = py = pz = 0.0  # the previous chord (the turn bound across span joins)
        for j in range(n_spans):
            u0 = knots[j + 3]
            u1 = knots[j + 4]
            if j == n_spans - 1:
                ex, ey, ez = ctrl[n_ctrl - 1, 0], ctrl[n_ctrl - 1, 1], ctrl[n_ctrl - 1, 2]
            else:
                ex, ey, ez = _point_at3(ctrl, knots, j, u1)
            sx, sy, sz = out[m_out - 1, 0], out[m_out - 1, 1], out[m_out - 1, 2]
            if _straight3(ctrl, j):
                m = 1
                buf[0, 0] = ex
                buf[0, 1] = ey
                buf[0, 2] = ez
            else:
                # the span's cumulative need of samples by length and turning, from a fine
                # evaluation; samples are then placed evenly in that measure
                fine = 8
                while True:
                    qx, qy, qz = sx, sy, sz
                    lx = ly = lz = 0.0
                    wsum[0] = 0.0
                    for k in range(1, fine + 1):
                        uk = u0 + (u1 - u0) * k / fine
                        if k == fine:
                            cx, cy, cz = ex, ey, ez
                        else:
                            cx, cy, cz = _point_at3(ctrl, knots, j, uk)
                        dx, dy, dz = cx - qx, cy - qy, cz - qz
                        turn = _turn3(lx, ly, lz, dx, dy, dz) if k > 1 else 0.0
                        wsum[k] = (
                            wsum[k - 1]
                            + math.sqrt(dx * dx + dy * dy + dz * dz) / (0.9 * spacing)
                            + turn / (0.9 * max_turn)
                        )
                        lx, ly, lz = dx, dy, dz
                        qx, qy, qz = cx, cy, cz
                    if wsum[fine] <= 2.0 * fine or fine >= 512:
                        break
                    fine *= 4
                    if fine + 1 > wsum.shape[0]:
                        wsum = np.empty(fine + 1)
                m = max(2, int(math.ceil(wsum[fine])) + 1)
                while True:
                    if m > buf.shape[0]:
                        buf = np.empty((2 * m, 3))
                    ok = True
                    lx, ly, lz = px, py, pz
                    qx, qy, qz = sx, sy, sz
                    f = 0
                    for k in range(1, m + 1):
                        if k == m:
                            cx, cy, cz = ex, ey, ez
                        else:
                            target = wsum[fine] * k / m
                            while f < fine - 1 and wsum[f + 1] < target:
                                f += 1
                            span_w = wsum[f + 1] - wsum[f]
                            frac = 0.0 if span_w <= 0.0 else (target - wsum[f]) / span_w
                            uk = u0 + (u1 - u0) * (f + frac) / fine
                            cx, cy, cz = _point_at3(ctrl, knots, j, uk)
                        buf[k - 1, 0] = cx
                        buf[k - 1, 1] = cy
                        buf[k - 1, 2] = cz
                        dx, dy, dz = cx - qx, cy - qy, cz - qz
                        d2 = dx * dx + dy * dy + dz * dz
                        if ok and (d2 > spacing2 or _turn3(lx, ly, lz, dx, dy, dz) > max_turn):
                            ok = False
                            if m < _MAX_STEPS:
                                break
                        if d2 >= _MIN_CHORD * _MIN_CHORD:
                            lx, ly, lz = dx, dy, dz
                        qx, qy, qz = cx, cy, cz
                    if ok or m >= _MAX_STEPS:
                        break
                    m = min(_MAX_STEPS, 2 * m)
            if m_out + m >= out.shape[0]:
                bigger = np.empty((2 * (m_out + m) + 64, 3))
                bigger[:m_out] = out[:m_out]
                out = bigger
            qx, qy, qz = sx, sy, sz
            for k in range(m):
                cx, cy, cz = buf[k, 0], buf[k, 1], buf[k, 2]
                if not segment_valid3(occ, climb_tan, qx, qy, qz, cx, cy, cz):
                    any_hit = True
                    for c in range(j, j + 4):  # the corners whose control points shape span j
                        if 1 <= c <= n_ctrl - 2:
                            hit[(c - 1) // 3] = True
                out[m_out, 0] = cx
                out[m_out, 1] = cy
                out[m_out, 2] = cz
                m_out += 1
                if (cx - qx) ** 2 + (cy - qy) ** 2 + (cz - qz) ** 2 >= _MIN_CHORD * _MIN_CHORD:
                    px, py, pz = cx - qx, cy - qy, cz - qz
                qx, qy, qz = cx, cy, cz
        if not any_hit:
            return out[:m_out].copy(), ctrl.copy(), rad, it, False
        shrunk = False
        for c in range(n - 2):
            if hit[c] and rad[c] > 0.0:
                rad[c] = 0.0 if rad[c] / 2.0 < 1e-3 else rad[c] / 2.0
                shrunk = True
        if not shrunk:
            break
    return p.copy(), p.copy(), rad, max_iterations, True


def _room(occ: NDArray[np.bool_], x: float, y: float, z: float, max_radius: float) -> float:
    """Distance (voxels) from a corner to the nearest blocked voxel, less half a voxel."""
    return float(nearest_obstacle(occ, x, y, z, np.inf, max_radius + 1.0)) - 0.5


def smooth_bspline3(
    path: ArrayLike,
    checker: VoxelChecker | VoxelMap,
    *,
    radius: float = 0.6,
    spacing: float = 0.1,
    adaptive: bool = False,
    max_radius: float = 3.0,
    max_iterations: int = 12,
) -> SmoothResult:
    """Clamped cubic B-spline through a pruned 3D path's corners, checked (Eq. 7).

    Parameters as :func:`forestnav.postprocess.smooth_bspline`, in voxels:
    ``radius`` is ``R`` (default 0.6, the paper's bound), capped at 0.45 of each
    adjacent segment; ``adaptive=True`` starts each corner from
    ``min(max_radius, c_i - 1/2)`` where ``c_i`` is the distance from the corner to
    the nearest voxel the checker blocks. The curve stays within ``R_i`` of the
    polyline (convex hulls of the spans), every chord passes the checker (including
    its climb limit), and ``fallback=True`` returns the input polyline when no
    valid curve was found.

    Examples
    --------
    >>> vm = VoxelMap(np.zeros((5, 5, 5), bool))
    >>> res = smooth_bspline3([[0, 0, 0], [4, 0, 0], [4, 4, 4]], vm)
    >>> res.fallback, res.curve[0].tolist(), res.curve[-1].tolist()
    (False, [0.0, 0.0, 0.0], [4.0, 4.0, 4.0])
    """
    if radius < 0 or spacing <= 0 or max_radius < 0:
        raise InvalidParameterError("radius and max_radius must be >= 0 and spacing > 0 (voxels)")
    ch = as_voxel_checker(checker)
    p = dedupe(np.asarray(path, dtype=np.float64).reshape(-1, 3))
    if p.shape[0] >= 3:
        p = p[corner_indices(p, TURN_EPS)]
    n = p.shape[0]
    if n < 3:
        return SmoothResult(p.copy(), p.copy(), np.zeros(0))
    seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
    cap = 0.45 * np.minimum(seg[:-1], seg[1:])
    if adaptive:
        occ = ch.occupancy
        start_r = np.array(
            [
                max(
                    radius,
                    min(max_radius, _room(occ, float(v[0]), float(v[1]), float(v[2]), max_radius)),
                )
                for v in p[1:-1]
            ]
        )
    else:
        start_r = np.full(n - 2, float(radius))
    radii = np.ascontiguousarray(np.minimum(start_r, cap))
    curve, ctrl, used, iterations, fallback = _smooth_kernel3(
        np.ascontiguousarray(p),
        radii,
        ch.occupancy,
        ch.climb_tan,
        float(spacing),
        MAX_SAMPLE_TURN,
        int(max_iterations),
    )
    if not fallback:
        return SmoothResult(curve, ctrl, used, iterations=iterations)
    return SmoothResult(
        curve,
        ctrl,
        used,
        iterations=iterations,
        fallback=True,
        notes=["no valid B-spline found (collision or climb limit); returned the pruned polyline"],
    )
