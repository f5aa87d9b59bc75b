"""Quasi-uniform cubic B-spline smoothing (the paper's section 2.2.4, Eq. 7), after any planner.

The smoothed curve is sampled and every segment between samples is checked by
the problem's validity checker (:class:`~forestnav.collision.GridChecker`, or on
a voxel map :class:`~forestnav.collision.voxel.VoxelChecker`: collision-free
and within its climb limit); the same construction and sampler in both
dimensions (``(N, 2)`` cells, ``(N, 3)`` voxels);
where it collides, the corners that shape the colliding spans are tightened,
and when no valid curve is found the input polyline is returned with
``fallback=True``. A colliding curve is never returned.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray

from forestnav.collision.protocol import (
    NO_OCC2,
    NO_OCC3,
    Checker,
    checker_of,
    motion_ok,
    motion_rule,
)
from forestnav.collision.voxel import nearest_obstacle
from forestnav.errors import InvalidParameterError
from forestnav.geometry import (
    REPEAT_TOL,
    TURN_EPS,
    _corners,
    _dedupe,
    point_segment_distance,
)
from forestnav.maps.grid import GridMap
from forestnav.maps.voxel import VoxelMap

__all__ = ["MAX_SAMPLE_TURN", "SmoothResult", "smooth_bspline"]

#: largest heading change between consecutive samples of a smoothed curve (rad)
MAX_SAMPLE_TURN = math.radians(10.0)


@dataclass
class SmoothResult:
    """Outcome of :func:`smooth_bspline`.

    ``curve``: the sampled curve (``(M, 2)`` cells), or the input polyline when
    ``fallback`` is True. ``control_points``: the final control polygon.
    ``radii``: the corner radius used at each interior vertex, in cells.
    ``iterations``: tightening rounds needed. ``fallback``: True when no free
    curve was found and the polyline is returned instead.
    """

    curve: NDArray[np.float64]
    control_points: NDArray[np.float64]
    radii: NDArray[np.float64]
    iterations: int = 0
    fallback: bool = False
    notes: list[str] = field(default_factory=list)


def _control_polygon(p: NDArray[np.float64], radii: NDArray[np.float64]) -> NDArray[np.float64]:
    """Vertices with one control point inserted on each side of every corner at distance R_i.

    With ``R_i = 0`` the corner becomes a triple control point, which the cubic
    curve interpolates, so it follows the polyline there.
    """
    pts = [p[0]]
    n = p.shape[0]
    for i in range(1, n - 1):
        r = radii[i - 1]
        u_in = p[i] - p[i - 1]
        u_out = p[i + 1] - p[i]
        u_in = u_in / np.hypot(*u_in)
        u_out = u_out / np.hypot(*u_out)
        pts.extend([p[i] - r * u_in, p[i], p[i] + r * u_out])
    pts.append(p[-1])
    return np.asarray(pts)


def _clamped_knots(n_ctrl: int, degree: int) -> NDArray[np.float64]:
    """Quasi-uniform knot vector: end knots of multiplicity degree+1, interior knots uniform."""
    inner = n_ctrl - degree - 1
    return np.concatenate([np.zeros(degree), np.linspace(0.0, 1.0, inner + 2), np.ones(degree)])


@nb.njit(cache=True, inline="always")
def _mix(t: NDArray[np.float64], lo: int, hi: int, u: float) -> float:
    a = t[lo]
    b = t[hi]
    return 0.0 if b == a else (u - a) / (b - a)


# Points are scalars (x, y, z) in the compiled code; in 2D ``z`` is 0 and never
# read from the arrays (``ndim``, a constant of each generated kernel, folds the
# reads away), and the lengths and angles that 2D measures with ``hypot`` keep
# their 2D formula, so a 2D curve is the very one the 2D-only kernel drew.


@nb.njit(cache=True, inline="always")
def _z(ndim: int, a: NDArray[np.float64], i: int) -> float:
    return a[i, 2] if ndim == 3 else 0.0


@nb.njit(cache=True, inline="always")
def _norm(ndim: int, x: float, y: float, z: float) -> float:
    return math.hypot(x, y) if ndim == 2 else math.sqrt(x * x + y * y + z * z)


@nb.njit(cache=True, inline="always")
def _last_level(ndim, ctrl, t, j, u):
    """The two points of the last level of de Boor's triangle at ``u`` in span ``j``.

    The curve's point lies between them (:func:`_point_at`) and the curve's
    tangent points from the first to the second. The triangle is unrolled on
    scalars: level ``r`` blends ``d_{s-1}`` and ``d_s`` for ``s = 3 .. r`` with
    weight ``(u - t[s + j]) / (t[s + j + 4 - r] - t[s + j])``.
    """
    x0, y0, z0 = ctrl[j, 0], ctrl[j, 1], _z(ndim, ctrl, j)
    x1, y1, z1 = ctrl[j + 1, 0], ctrl[j + 1, 1], _z(ndim, ctrl, j + 1)
    x2, y2, z2 = ctrl[j + 2, 0], ctrl[j + 2, 1], _z(ndim, ctrl, j + 2)
    x3, y3, z3 = ctrl[j + 3, 0], ctrl[j + 3, 1], _z(ndim, ctrl, j + 3)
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
    return x2, y2, z2, x3, y3, z3


@nb.njit(cache=True, inline="always")
def _point_at(ndim, ctrl, t, j, u):
    """Point of the cubic B-spline at ``u`` in span ``j`` (control points j..j+3), de Boor."""
    x2, y2, z2, x3, y3, z3 = _last_level(ndim, ctrl, t, j, u)
    a3 = _mix(t, j + 3, j + 4, u)
    return (1 - a3) * x2 + a3 * x3, (1 - a3) * y2 + a3 * y3, (1 - a3) * z2 + a3 * z3


@nb.njit(cache=True)
def _de_boor(
    ctrl: NDArray[np.float64],
    knots: NDArray[np.float64],
    j: int,
    u: float,
    out: NDArray[np.float64],
) -> None:
    """Point of the 2D cubic B-spline at ``u`` in span ``j`` into ``out`` (:func:`_point_at`)."""
    out[0], out[1], _ = _point_at(2, ctrl, knots, j, u)


@nb.njit(cache=True)
def _span_points(
    ctrl: NDArray[np.float64], knots: NDArray[np.float64], j: int, us: NDArray[np.float64]
) -> NDArray[np.float64]:
    out = np.empty((us.shape[0], 2))
    for i in range(us.shape[0]):
        _de_boor(ctrl, knots, j, us[i], out[i])
    return out


@nb.njit(cache=True, inline="always")
def _ctrl_polygon(ndim, p, radii, out):
    """Compiled :func:`_control_polygon` into ``out`` (``3 (n - 2) + 2`` rows)."""
    n = p.shape[0]
    for d in range(ndim):
        out[0, d] = p[0, d]
        out[out.shape[0] - 1, d] = p[n - 1, d]
    for i in range(1, n - 1):
        r = radii[i - 1]
        li = _norm(
            ndim, p[i, 0] - p[i - 1, 0], p[i, 1] - p[i - 1, 1], _z(ndim, p, i) - _z(ndim, p, i - 1)
        )
        lo = _norm(
            ndim, p[i + 1, 0] - p[i, 0], p[i + 1, 1] - p[i, 1], _z(ndim, p, i + 1) - _z(ndim, p, i)
        )
        c = 3 * (i - 1) + 1
        for d in range(ndim):
            out[c, d] = p[i, d] - r * (p[i, d] - p[i - 1, d]) / li
            out[c + 1, d] = p[i, d]
            out[c + 2, d] = p[i, d] + r * (p[i + 1, d] - p[i, d]) / lo


@nb.njit(cache=True, inline="always")
def _straight(ndim: int, ctrl: NDArray[np.float64], j: int) -> bool:
    """True when control points j..j+3 lie on one line (the span is a straight segment)."""
    ax = ctrl[j + 3, 0] - ctrl[j, 0]
    ay = ctrl[j + 3, 1] - ctrl[j, 1]
    az = _z(ndim, ctrl, j + 3) - _z(ndim, ctrl, j)
    scale = abs(ax) + abs(ay) + 1e-300 if ndim == 2 else abs(ax) + abs(ay) + abs(az) + 1e-300
    straight = True
    for r in (1, 2):
        bx = ctrl[j + r, 0] - ctrl[j, 0]
        by = ctrl[j + r, 1] - ctrl[j, 1]
        bz = _z(ndim, ctrl, j + r) - _z(ndim, ctrl, j)
        if ndim == 2:
            off = abs(ax * by - ay * bx)
        else:
            off = abs(ay * bz - az * by) + abs(az * bx - ax * bz) + abs(ax * by - ay * bx)
        if off > 1e-12 * scale * scale:
            straight = False
    return straight


#: chords shorter than this (cells) carry no direction for the turn bound: near the
#: tip of an almost reversing corner the curve turns fast over a vanishing length
_MIN_CHORD = 1e-4
#: most parameter steps per span (a cusp-like tip cannot meet the turn bound at all)
_MAX_STEPS = 2048


@nb.njit(cache=True, inline="always")
def _turns_more(ax, ay, az, bx, by, bz, cos_max):
    """True when chord b turns from chord a by more than ``acos(cos_max)`` (no trigonometry).

    Chords shorter than ``_MIN_CHORD`` have no direction and never turn.
    """
    aa = ax * ax + ay * ay + az * az
    bb = bx * bx + by * by + bz * bz
    if aa < _MIN_CHORD * _MIN_CHORD or bb < _MIN_CHORD * _MIN_CHORD:
        return False
    return ax * bx + ay * by + az * bz < cos_max * math.sqrt(aa * bb)


@nb.njit(cache=True, inline="always")
def _turn(ndim, ax, ay, az, bx, by, bz):
    """Unsigned angle between two chord vectors (0 when either is too short to have one)."""
    if _norm(ndim, ax, ay, az) < _MIN_CHORD or _norm(ndim, bx, by, bz) < _MIN_CHORD:
        return 0.0
    if ndim == 2:
        return abs(math.atan2(ax * by - ay * bx, ax * bx + ay * by))
    cx = ay * bz - az * by
    cy = az * bx - ax * bz
    cz = ax * by - ay * bx
    return math.atan2(math.sqrt(cx * cx + cy * cy + cz * cz), ax * bx + ay * by + az * bz)


@nb.njit(cache=True, inline="always")
def _stray(ndim, mx, my, mz, qx, qy, qz, cx, cy, cz):
    """Distance from the curve's point ``m`` to the chord ``q -> c``."""
    if ndim == 2:
        return point_segment_distance(mx, my, qx, qy, cx, cy)
    dx, dy, dz = cx - qx, cy - qy, cz - qz
    ll = dx * dx + dy * dy + dz * dz
    t = 0.0
    if ll > 0.0:
        t = min(max(((mx - qx) * dx + (my - qy) * dy + (mz - qz) * dz) / ll, 0.0), 1.0)
    ex, ey, ez = qx + t * dx - mx, qy + t * dy - my, qz + t * dz - mz
    return math.sqrt(ex * ex + ey * ey + ez * ez)


@nb.njit(cache=True, inline="always")
def _smooth(ndim, p, radii, rule, spacing, max_turn, max_iterations, tolerance):
    """Control polygon, sampling and collision check of the smoothed curve, in one pass.

    Returns ``(curve, control_points, radii, iterations, fallback)``; see
    :func:`smooth_bspline` for the construction. Per span of the clamped cubic
    B-spline: a straight span (four collinear control points) is one chord; a
    curved span is sampled at ``m`` parameter values, placed evenly in a measure
    of the samples the span needs (by length, turning and deviation, from a
    coarse evaluation), ``m`` doubled until every chord is at most ``spacing``
    long, strays at most ``tolerance`` from the curve (the curve's point at the
    chord's middle parameter against the chord) and turns by at most
    ``max_turn`` from the one before it (the chord before the span included;
    chords shorter than 1e-4 cell count as having no direction; at most 2048
    steps a span, for the tip of an almost reversing corner, where the turn
    bound cannot hold). Every chord is checked with the dimension's walker as it
    is made; the corners shaping a span with a colliding chord have their radii
    halved (below 1e-3 cell: 0) and the curve is rebuilt, at most
    ``max_iterations`` times.
    """
    n = p.shape[0]
    n_ctrl = 3 * (n - 2) + 2
    n_spans = n_ctrl - 3
    ctrl = np.empty((n_ctrl, ndim))
    knots = np.empty(n_ctrl + 4)
    for i in range(4):
        knots[i] = 0.0
        knots[n_ctrl + i] = 1.0
    for i in range(1, n_spans):
        knots[3 + i] = i / n_spans
    rad = radii.copy()
    spacing2 = spacing * spacing
    cos_max = math.cos(max_turn)
    cos_half = math.cos(0.5 * max_turn)
    out = np.empty((64, ndim))
    buf = np.empty((64, ndim))  # the points of one span
    wsum = np.empty(9)  # cumulative sample need along a span's fine evaluation
    hit = np.zeros(n - 2, np.bool_)
    for it in range(max_iterations + 1):
        _ctrl_polygon(ndim, p, rad, ctrl)
        for d in range(ndim):
            out[0, d] = ctrl[0, d]
        m_out = 1
        any_hit = False
        hit[:] = False
        px = py = pz = 0.0  # the previous chord (for the turn bound at span joins)
        for j in range(n_spans):
            u0 = knots[j + 3]
            u1 = knots[j + 4]
            if j == n_spans - 1:
                ex, ey, ez = ctrl[n_ctrl - 1, 0], ctrl[n_ctrl - 1, 1], _z(ndim, ctrl, n_ctrl - 1)
            else:
                ex, ey, ez = _point_at(ndim, ctrl, knots, j, u1)
            sx, sy, sz = out[m_out - 1, 0], out[m_out - 1, 1], _z(ndim, out, m_out - 1)
            if _straight(ndim, ctrl, j):
                m = 1
                buf[0, 0] = ex
                buf[0, 1] = ey
                if ndim == 3:
                    buf[0, 2] = ez
            else:
                # a fine evaluation gives the span's cumulative "need" of samples, by length
                # and by turning (each at 90% of its bound); the samples are placed evenly
                # in that measure (as parameter values interpolated between fine points)
                fine = 8
                while True:
                    qx, qy, qz = sx, sy, sz
                    lx, ly, lz = px, py, pz
                    wsum[0] = 0.0
                    for k in range(1, fine + 1):
                        uk = u0 + (u1 - u0) * k / fine
                        if k == fine:
                            cx, cy, cz = ex, ey, ez
                        else:
                            cx, cy, cz = _point_at(ndim, ctrl, knots, j, uk)
                        dx, dy, dz = cx - qx, cy - qy, cz - qz
                        ds = _norm(ndim, dx, dy, dz)
                        dth = _turn(ndim, lx, ly, lz, dx, dy, dz)
                        wsum[k] = (
                            wsum[k - 1] + ds / (0.9 * spacing) + dth / (0.9 * max_turn)
                            + math.sqrt(dth * ds / (8.0 * tolerance)) / 0.9
                        )  # fmt: skip
                        if ds >= _MIN_CHORD:
                            lx, ly, lz = dx, dy, dz
                        qx, qy, qz = cx, cy, cz
                    if wsum[fine] <= 2.0 * fine or fine >= 512:
                        break
                    fine *= 4
                    if fine + 1 > wsum.shape[0]:
                        wsum = np.empty(fine + 1)
                # a tenth of the measure is spread evenly in the parameter, so that
                # doubling ``m`` refines every part of the span, also where the coarse
                # evaluation saw no need
                total = wsum[fine]
                for k in range(1, fine + 1):
                    wsum[k] = 0.9 * wsum[k] + 0.1 * total * k / fine
                m = max(2, int(math.ceil(wsum[fine])) + 1)
                while True:  # refine until both bounds hold
                    if m > buf.shape[0]:
                        buf = np.empty((2 * m, ndim))
                    ok = True
                    lx, ly, lz = px, py, pz
                    qx, qy, qz = sx, sy, sz
                    f = 0
                    u_prev = u0
                    for k in range(1, m + 1):
                        if k == m:
                            cx, cy, cz = ex, ey, ez
                            uk = u1
                        else:
                            target = wsum[fine] * k / m
                            while f < fine - 1 and wsum[f + 1] < target:
                                f += 1
                            span_w = wsum[f + 1] - wsum[f]
                            frac = 0.0 if span_w <= 0.0 else (target - wsum[f]) / span_w
                            uk = u0 + (u1 - u0) * (f + frac) / fine
                            cx, cy, cz = _point_at(ndim, ctrl, knots, j, uk)
                        buf[k - 1, 0] = cx
                        buf[k - 1, 1] = cy
                        if ndim == 3:
                            buf[k - 1, 2] = cz
                        dx, dy, dz = cx - qx, cy - qy, cz - qz
                        d2 = dx * dx + dy * dy + dz * dz
                        bad = d2 > spacing2 or _turns_more(lx, ly, lz, dx, dy, dz, cos_max)
                        if not bad:
                            mx, my, mz = _point_at(ndim, ctrl, knots, j, 0.5 * (u_prev + uk))
                            bad = _stray(ndim, mx, my, mz, qx, qy, qz, cx, cy, cz) > tolerance
                        if not bad and k == m:
                            # the last chord keeps within half the bound of the curve's
                            # tangent at the span's end, so that the next span's first
                            # chord (which refining brings to that tangent) can meet it
                            ax, ay, az, bx, by, bz = _last_level(ndim, ctrl, knots, j, u1)
                            bad = _turns_more(dx, dy, dz, bx - ax, by - ay, bz - az, cos_half)
                        if ok and bad:
                            ok = False
                            if m < _MAX_STEPS:
                                break
                        u_prev = uk
                        if d2 >= _MIN_CHORD * _MIN_CHORD:
                            lx, ly, lz = dx, dy, dz
                        qx, qy, qz = cx, cy, cz
                    if ok or m >= _MAX_STEPS:
                        break
                    m = min(_MAX_STEPS, 2 * m)
            if m_out + m >= out.shape[0]:
                bigger = np.empty((2 * (m_out + m) + 64, ndim))
                bigger[:m_out] = out[:m_out]
                out = bigger
            qx, qy, qz = sx, sy, sz
            for k in range(m):
                cx, cy, cz = buf[k, 0], buf[k, 1], _z(ndim, buf, k)
                if not motion_ok(rule, ndim, qx, qy, qz, cx, cy, cz):
                    any_hit = True
                    for c in range(j, j + 4):  # the corners whose control points shape span j
                        if 1 <= c <= n_ctrl - 2:
                            hit[(c - 1) // 3] = True
                for d in range(ndim):
                    out[m_out, d] = buf[k, d]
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


@nb.njit(cache=True)
def _polyline(path: NDArray[np.float64], repeat_tol: float, turn_eps: float) -> NDArray[np.float64]:
    """The corners the smoother builds on: repeated points (``repeat_tol``), then
    collinear vertices (``turn_eps``) dropped."""
    p = _dedupe(path, repeat_tol) if path.shape[0] >= 2 else path.copy()
    if p.shape[0] >= 3:
        p = p[_corners(p, turn_eps)]
    return p


@nb.njit(cache=True, inline="always")
def _from_path(ndim, path, radius, start_r, rule, spacing, max_turn, max_iterations, tolerance,
               repeat_tol, turn_eps):  # fmt: skip
    """:func:`_smooth` of a raw path, with the preparation compiled in: its
    :func:`_polyline`, and each corner's radius ``min(start_r[i] or radius, 0.45 x its
    shorter segment)`` (``start_r`` empty: ``radius`` everywhere). Returns ``(curve,
    control_points, radii, iterations, fallback)``."""
    p = _polyline(path, repeat_tol, turn_eps)
    n = p.shape[0]
    if n < 3:  # no corner: the curve is the straight segment (or the point)
        return p, p.copy(), np.zeros(0), 0, False
    radii = np.empty(n - 2)
    for i in range(n - 2):
        a = _norm(ndim, p[i + 1, 0] - p[i, 0], p[i + 1, 1] - p[i, 1],
                  _z(ndim, p, i + 1) - _z(ndim, p, i))  # fmt: skip
        b = _norm(ndim, p[i + 2, 0] - p[i + 1, 0], p[i + 2, 1] - p[i + 1, 1],
                  _z(ndim, p, i + 2) - _z(ndim, p, i + 1))  # fmt: skip
        r = start_r[i] if start_r.shape[0] == n - 2 else radius
        radii[i] = min(r, 0.45 * min(a, b))
    return _smooth(ndim, p, radii, rule, spacing, max_turn, max_iterations, tolerance)


def _make_kernels(ndim: int) -> tuple[Callable[..., Any], Callable[..., Any]]:
    @nb.njit(cache=True)
    def kernel(p, radii, rule, spacing, max_turn, max_iterations, tolerance):
        return _smooth(ndim, p, radii, rule, spacing, max_turn, max_iterations, tolerance)

    @nb.njit(cache=True)
    def from_path(path, radius, start_r, rule, spacing, max_turn, max_iterations, tolerance,
                  repeat_tol, turn_eps):  # fmt: skip
        return _from_path(ndim, path, radius, start_r, rule, spacing, max_turn, max_iterations,
                          tolerance, repeat_tol, turn_eps)  # fmt: skip

    return kernel, from_path


#: the compiled smoother of each dimension: of a corner polyline and of a raw path
_KERNELS: dict[int, tuple[Callable[..., Any], Callable[..., Any]]] = {
    2: _make_kernels(2),
    3: _make_kernels(3),
}
_NO_RADII = np.zeros(0)


def _smooth_kernel(
    p: NDArray[np.float64],
    radii: NDArray[np.float64],
    occ: NDArray[np.bool_],
    closed: bool,
    spacing: float,
    max_turn: float,
    max_iterations: int,
    tolerance: float = 0.01,
    climb_tan: float = math.inf,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], int, bool]:
    """The compiled smoother of ``p``'s dimension (``occ`` the grid's or the voxels' occupancy).

    Returns ``(curve, control_points, radii, iterations, fallback)`` (see :func:`_smooth`).
    """
    two = p.shape[1] == 2
    rule = (occ, NO_OCC3, closed, climb_tan) if two else (NO_OCC2, occ, closed, climb_tan)
    out: tuple[Any, Any, Any, int, bool] = _KERNELS[p.shape[1]][0](
        p, radii, rule, spacing, max_turn, max_iterations, tolerance
    )
    return out


def smooth_bspline(
    path: ArrayLike,
    checker: GridMap | VoxelMap | Checker,
    *,
    radius: float = 0.6,
    spacing: float = math.inf,
    tolerance: float = 0.01,
    adaptive: bool = False,
    max_radius: float = 3.0,
    max_iterations: int = 12,
) -> SmoothResult:
    """Quasi-uniform cubic B-spline through the pruned path's corners (section 2.2.4, Eq. 7).

    Construction (our reading of Eq. 7, ``R <= 0.6 r``): the control polygon is
    the polyline with, at every interior vertex ``P_i``, one extra control point
    on each adjacent segment at distance ``R_i`` from ``P_i``
    (``P_i - R_i u_in, P_i, P_i + R_i u_out``); the knot vector is clamped
    (end knots of multiplicity 4, interior knots uniform), so the curve starts at
    the start and ends at the goal. Every span of a cubic B-spline lies in the
    convex hull of its four control points, and each such hull lies within
    ``R_i`` of the polyline, so the curve stays within ``R`` of the pruned
    path (the paper's "search radius of the control points"); along the middle
    of long segments four collinear control points make the curve straight.
    ``radius`` is ``R / r`` in cells (default 0.6, the paper's bound); ``R_i``
    is also capped at 0.45 of each adjacent segment so control points keep their
    order.

    The curve is sampled in one compiled pass (:func:`_smooth_kernel`): a
    straight span is one chord, a curved span is sampled so that chords stray
    at most ``tolerance`` cells from the curve, turn by at most 10 degrees
    (:data:`MAX_SAMPLE_TURN`) from one to the next and, if ``spacing`` is
    finite, are at most ``spacing`` cells long (the default bounds the shape,
    not the length: exporters place waypoints themselves), so that the polyline
    that is returned, checked and flown follows the spline within
    ``tolerance``; and every chord is checked
    by ``checker`` (the planner's validity checker: its clearance and corner
    rule; a map means its checker without clearance) as it is made. The result
    is exactly the polyline that was checked.
    Where samples collide, the radii of the corners that shape
    the colliding spans are halved and the curve is rebuilt (at most
    ``max_iterations`` rounds; a radius below 1e-3 cells becomes 0: the three
    control points coincide and the curve follows the polyline through that
    vertex exactly). If no free curve is found, the
    polyline is returned with ``fallback=True``; a colliding curve is never
    returned.

    ``adaptive=True`` (beyond the paper) starts each corner from the largest
    radius that the distance field allows: ``min(max_radius, c_i)`` where
    ``c_i`` is the distance in cells from the corner vertex to the nearest
    cell the checker blocks, less half a cell, for smoother, lower-curvature
    curves; the same verification applies.

    Examples
    --------
    >>> import numpy as np
    >>> from forestnav import GridMap
    >>> grid = GridMap(np.zeros((5, 5), bool))
    >>> res = smooth_bspline([[0, 0], [4, 0], [4, 4]], grid)
    >>> res.fallback, res.curve[0].tolist(), res.curve[-1].tolist()
    (False, [0.0, 0.0], [4.0, 4.0])
    """
    if radius < 0 or spacing <= 0 or max_radius < 0 or not tolerance > 0:
        raise InvalidParameterError(
            "radius and max_radius must be >= 0, spacing and tolerance > 0 (cells)"
        )
    ch = checker_of(checker)
    raw = np.asarray(path, dtype=np.float64).reshape(-1, ch.dim)
    if not raw.flags.c_contiguous:
        raw = np.ascontiguousarray(raw)
    start_r = _NO_RADII
    if adaptive:
        p = _polyline(raw, REPEAT_TOL, TURN_EPS)
        if p.shape[0] >= 3:
            start_r = np.maximum(radius, np.minimum(max_radius, _room(ch, p[1:-1], max_radius)))
    curve, ctrl, used, iterations, fallback = _KERNELS[ch.dim][1](
        raw, float(radius), start_r, motion_rule(ch), float(spacing), MAX_SAMPLE_TURN,
        int(max_iterations), float(tolerance), REPEAT_TOL, TURN_EPS,
    )  # fmt: skip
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


def _room(ch: Checker, corners: NDArray[np.float64], max_radius: float) -> NDArray[np.float64]:
    """Distance (cells) from each corner to the nearest cell the checker blocks, less half."""
    if ch.dim == 2:
        grid = ch.grid
        df = grid.with_occupancy(ch.occupancy).distance_field() / grid.resolution
        iy = np.clip(np.rint(corners[:, 1]).astype(int), 0, grid.height - 1)
        ix = np.clip(np.rint(corners[:, 0]).astype(int), 0, grid.width - 1)
        return np.asarray(df[iy, ix] - 0.5, dtype=np.float64)
    occ = ch.occupancy
    cap = max_radius + 1.0
    rooms = [
        float(nearest_obstacle(occ, float(v[0]), float(v[1]), float(v[2]), np.inf, cap)) - 0.5
        for v in corners
    ]
    return np.array(rooms, dtype=np.float64)
