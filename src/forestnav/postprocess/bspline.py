"""Quasi-uniform cubic B-spline smoothing (the paper's section 2.2.4, Eq. 7), after any planner.

The smoothed curve is sampled and every segment between samples is checked by
the problem's validity checker (:class:`~forestnav.collision.GridChecker`);
where it collides, the corners that shape the colliding spans are tightened,
and when no valid curve is found the input polyline is returned with
``fallback=True``. A colliding curve is never returned.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray

from forestnav.collision.checker import GridChecker, as_checker
from forestnav.errors import InvalidParameterError
from forestnav.geometry import dedupe, resample
from forestnav.maps.grid import GridMap
from forestnav.postprocess.pruning import corner_points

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


@nb.njit(cache=True)
def _de_boor(
    ctrl: NDArray[np.float64],
    knots: NDArray[np.float64],
    j: int,
    u: float,
    out: NDArray[np.float64],
) -> None:
    """Point of the cubic B-spline at ``u`` in span ``j`` (control points j..j+3), de Boor."""
    dx = np.empty(4)
    dy = np.empty(4)
    for r in range(4):
        dx[r] = ctrl[j + r, 0]
        dy[r] = ctrl[j + r, 1]
    for r in range(1, 4):
        for s in range(3, r - 1, -1):
            lo = knots[s + j]
            hi = knots[s + 1 + j + 3 - r]
            a = 0.0 if hi == lo else (u - lo) / (hi - lo)
            dx[s] = (1.0 - a) * dx[s - 1] + a * dx[s]
            dy[s] = (1.0 - a) * dy[s - 1] + a * dy[s]
    out[0] = dx[3]
    out[1] = dy[3]


@nb.njit(cache=True)
def _span_points(
    ctrl: NDArray[np.float64], knots: NDArray[np.float64], j: int, us: NDArray[np.float64]
) -> NDArray[np.float64]:
    out = np.empty((us.shape[0], 2))
    for i in range(us.shape[0]):
        _de_boor(ctrl, knots, j, us[i], out[i])
    return out


@nb.njit(cache=True)
def _heading_steps(p: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Chord lengths and unsigned heading changes (rad) along a sampled polyline."""
    n = p.shape[0]
    ds = np.zeros(max(n - 1, 0))
    turn = np.zeros(max(n - 1, 0))
    prev = np.nan
    for i in range(n - 1):
        vx = p[i + 1, 0] - p[i, 0]
        vy = p[i + 1, 1] - p[i, 1]
        ds[i] = math.hypot(vx, vy)
        if ds[i] > 1e-12:
            h = math.atan2(vy, vx)
            if prev == prev:
                d = abs(h - prev)
                turn[i] = min(d, 2.0 * math.pi - d)
            prev = h
    return ds, turn


@nb.njit(cache=True)
def _sample_kernel(
    ctrl: NDArray[np.float64],
    knots: NDArray[np.float64],
    spacing: float,
    max_turn: float,
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Samples of a clamped cubic B-spline, spaced <= ``spacing`` with turns <= ``max_turn``.

    Per span: a fine evaluation gives cumulative arc length and turning; the
    samples are placed evenly in ``length / spacing + turning / max_turn`` (at 90%
    of both limits) and the span is re-evaluated more finely until both limits hold.
    """
    n_spans = ctrl.shape[0] - 3
    chunks = []
    spans = []
    for j in range(n_spans):
        u0 = knots[j + 3]
        u1 = knots[j + 4]
        bound = 0.0
        for r in range(3):
            bound += math.hypot(
                ctrl[j + r + 1, 0] - ctrl[j + r, 0], ctrl[j + r + 1, 1] - ctrl[j + r, 1]
            )
        m = max(16, int(math.ceil(0.5 * bound / spacing)) + 1)
        while True:
            fine = np.linspace(u0, u1, m)
            fp = _span_points(ctrl, knots, j, fine)
            ds, turn = _heading_steps(fp)
            w = np.zeros(m)
            for i in range(m - 1):
                w[i + 1] = w[i] + ds[i] / (0.9 * spacing) + turn[i] / (0.9 * max_turn)
            k = max(2, int(math.ceil(w[m - 1])) + 1)
            us = np.interp(np.linspace(0.0, w[m - 1], k), w, fine)
            pts = _span_points(ctrl, knots, j, us)
            ds2, turn2 = _heading_steps(pts)
            ok = True
            for i in range(ds2.shape[0]):
                if ds2[i] > spacing or turn2[i] > max_turn:
                    ok = False
                    break
            if ok or m > 200_000:
                break
            m *= 4
        chunks.append(pts[:-1])
        spans.append(np.full(pts.shape[0] - 1, j, np.int64))
    total = 1
    for c in chunks:
        total += c.shape[0]
    out = np.empty((total, 2))
    span_all = np.empty(total, np.int64)
    pos = 0
    for i in range(len(chunks)):
        c = chunks[i]
        out[pos : pos + c.shape[0]] = c
        span_all[pos : pos + c.shape[0]] = spans[i]
        pos += c.shape[0]
    out[total - 1, 0] = ctrl[ctrl.shape[0] - 1, 0]
    out[total - 1, 1] = ctrl[ctrl.shape[0] - 1, 1]
    span_all[total - 1] = n_spans - 1
    out[0, 0] = ctrl[0, 0]
    out[0, 1] = ctrl[0, 1]
    return out, span_all


def _sample(
    ctrl: NDArray[np.float64], spacing: float
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Sample the clamped cubic B-spline at <= ``spacing`` cells; also return each sample's span."""
    if ctrl.shape[0] < 4:
        # fewer than four control points: the (lower-degree) curve is the straight polyline
        out = resample(ctrl, spacing)
        return out, np.zeros(out.shape[0], np.int64)
    knots = _clamped_knots(ctrl.shape[0], 3)
    return _sample_kernel(
        np.ascontiguousarray(ctrl, dtype=np.float64), knots, float(spacing), MAX_SAMPLE_TURN
    )


def _span_corners(ctrl_owner: NDArray[np.int64], span: int, degree: int) -> NDArray[np.int64]:
    """Corner indices (into the polyline's interior) whose control points shape a span."""
    owners = ctrl_owner[span : span + degree + 1]
    return np.unique(owners[owners >= 0])


def smooth_bspline(
    path: ArrayLike,
    checker: GridChecker | GridMap,
    *,
    radius: float = 0.6,
    spacing: float = 0.1,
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

    The curve is sampled at <= ``spacing`` cells and every segment between
    samples is checked by ``checker`` (the planner's validity checker: its
    clearance and corner rule; a map means its checker without clearance).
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
    if radius < 0 or spacing <= 0 or max_radius < 0:
        raise InvalidParameterError("radius and max_radius must be >= 0 and spacing > 0 (cells)")
    ch = as_checker(checker)
    # drop repeated points, then collinear vertices (they are not corners)
    p = dedupe(path)
    if p.shape[0] >= 3:
        p = p[corner_points(p)]
    n = p.shape[0]
    if n < 3:
        pts, _ = _sample(p, spacing) if n == 2 else (p.copy(), None)
        return SmoothResult(pts, p.copy(), np.zeros(0))
    seg = np.hypot(*np.diff(p, axis=0).T)
    cap = 0.45 * np.minimum(seg[:-1], seg[1:])
    if adaptive:
        grid = ch.grid
        df = grid.with_occupancy(ch.occupancy).distance_field() / grid.resolution
        iy = np.clip(np.rint(p[1:-1, 1]).astype(int), 0, grid.height - 1)
        ix = np.clip(np.rint(p[1:-1, 0]).astype(int), 0, grid.width - 1)
        start_r = np.maximum(radius, np.minimum(max_radius, df[iy, ix] - 0.5))
    else:
        start_r = np.full(n - 2, float(radius))
    radii = np.minimum(start_r, cap)
    # owner corner of each control point (-1 for the endpoints and the corner vertices)
    for it in range(max_iterations + 1):
        ctrl = _control_polygon(p, radii)
        owner = []
        owner.append(-1)
        for i in range(n - 2):
            owner.extend([i, i, i])
        owner.append(-1)
        own = np.asarray(owner, np.int64)
        pts, span = _sample(ctrl, spacing)
        ok = ch.segments_are_free(pts[:-1], pts[1:])
        if ok.all():
            return SmoothResult(pts, ctrl, radii.copy(), iterations=it)
        bad_spans = np.unique(np.concatenate([span[:-1][~ok], span[1:][~ok]]))
        degree = 3
        hit = np.unique(np.concatenate([_span_corners(own, int(s), degree) for s in bad_spans]))
        if hit.size == 0 or np.all(radii[hit] == 0):
            break
        radii[hit] = np.where(radii[hit] / 2 < 1e-3, 0.0, radii[hit] / 2)
    return SmoothResult(
        p.copy(),
        p.copy(),
        radii.copy(),
        iterations=max_iterations,
        fallback=True,
        notes=["no collision-free B-spline found; returned the pruned polyline"],
    )
