"""Post-processing of grid paths: redundant turning-point removal and B-spline smoothing.

Both steps call only the project's collision primitive
(:func:`~forestnav.collision.segment_free_core`), on the map inflated by the
clearance margin, so a post-processed path is valid whenever its input was:
every pruned segment is checked, and every smoothed curve is sampled and checked
before it is returned (the smoother falls back to the pruned polyline and says
so when it cannot make a free curve).

Paths are ``(N, 2)`` arrays of continuous cell points ``(x, y)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray

from forestnav.collision import segment_free_core, segments_are_free
from forestnav.errors import InvalidParameterError
from forestnav.maps.grid import GridMap
from forestnav.metrics import TURN_EPS

__all__ = [
    "PruneMethod",
    "SmoothResult",
    "corner_points",
    "prune_turning_points",
    "smooth_bspline",
]

PruneMethod = Literal["none", "classic", "paper", "optimal"]

#: largest heading change between consecutive samples of a smoothed curve (rad)
MAX_SAMPLE_TURN = math.radians(10.0)


def _occ(grid: GridMap, clearance_m: float) -> NDArray[np.bool_]:
    g = grid.inflate(clearance_m) if clearance_m > 0 else grid
    return np.ascontiguousarray(g.occupancy)


def corner_points(path: ArrayLike) -> NDArray[np.int64]:
    """Indices of the endpoints and turning points of a polyline (heading change > 1e-6 rad)."""
    p = np.asarray(path, dtype=np.float64).reshape(-1, 2)
    n = p.shape[0]
    if n <= 2:
        return np.arange(n, dtype=np.int64)
    d = np.diff(p, axis=0)
    cross = d[:-1, 0] * d[1:, 1] - d[:-1, 1] * d[1:, 0]
    dot = (d[:-1] * d[1:]).sum(axis=1)
    ang = np.abs(np.arctan2(cross, dot))
    zero = (np.abs(d[:-1]).sum(axis=1) == 0) | (np.abs(d[1:]).sum(axis=1) == 0)
    turn = np.nonzero((ang > TURN_EPS) & ~zero)[0] + 1
    return np.concatenate([[0], turn, [n - 1]]).astype(np.int64)


# ------------------------------------------------------------------ kernels
@nb.njit(cache=True)
def _free(occ: NDArray[np.bool_], p: NDArray[np.float64], i: int, j: int) -> bool:
    return segment_free_core(occ, p[i, 0], p[i, 1], p[j, 0], p[j, 1])


@nb.njit(cache=True)
def _prune_classic(occ: NDArray[np.bool_], p: NDArray[np.float64]) -> NDArray[np.int64]:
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
        if _free(occ, p, anchor, nxt):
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
def _sweep_backward(occ: NDArray[np.bool_], p: NDArray[np.float64]) -> NDArray[np.int64]:
    """Fig. 2b, one sweep: from P_g find the first node from the start that it sees, and repeat."""
    n = p.shape[0]
    rev = np.empty(n, np.int64)
    k = 0
    cur = n - 1
    rev[k] = cur
    k += 1
    while cur > 0:
        j = 0
        while j < cur - 1 and not _free(occ, p, j, cur):
            j += 1
        cur = j
        rev[k] = cur
        k += 1
    out = np.empty(k, np.int64)
    for i in range(k):
        out[i] = rev[k - 1 - i]
    return out


@nb.njit(cache=True)
def _sweep_forward(occ: NDArray[np.bool_], p: NDArray[np.float64]) -> NDArray[np.int64]:
    """The mirrored sweep: from P_s find the last node towards the goal that it sees."""
    n = p.shape[0]
    out = np.empty(n, np.int64)
    k = 0
    cur = 0
    out[k] = cur
    k += 1
    while cur < n - 1:
        j = n - 1
        while j > cur + 1 and not _free(occ, p, cur, j):
            j -= 1
        cur = j
        out[k] = cur
        k += 1
    return out[:k]


@nb.njit(cache=True)
def _prune_optimal(occ: NDArray[np.bool_], p: NDArray[np.float64]) -> NDArray[np.int64]:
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
            if _free(occ, p, i, j):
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
    grid: GridMap,
    method: PruneMethod = "paper",
    *,
    clearance_m: float = 0.0,
    max_iterations: int = 20,
) -> NDArray[np.float64]:
    """Remove redundant turning points (the paper's section 2.2.3, Fig. 2).

    Parameters
    ----------
    path
        ``(N, 2)`` cell points of a valid path (each consecutive segment free).
    grid
        The map; segments are checked on it inflated by ``clearance_m`` metres.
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
    Every segment passes :func:`~forestnav.collision.segment_is_free` on the
    inflated map, and the result is never longer than the input.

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
            f"unknown pruning method {method!r}; use none, classic, paper or optimal"
        )
    if p.shape[0] <= 2 or method == "none":
        return p.copy()
    occ = _occ(grid, clearance_m)
    if method == "classic":
        return p[corner_points(p)][_prune_classic(occ, p[corner_points(p)])]
    if method == "optimal":
        q = p[_prune_optimal(occ, p)]
        return q[corner_points(q)]  # equal-length chains may keep collinear nodes
    q = p[_sweep_backward(occ, p)]
    for it in range(max_iterations - 1):
        sweep = _sweep_forward if it % 2 == 0 else _sweep_backward
        r = q[sweep(occ, q)]
        if r.shape[0] == q.shape[0]:
            break
        q = r
    return q[corner_points(q)]


# ------------------------------------------------------------------ B-spline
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
        pts = [ctrl[:1]]
        for a, b in zip(ctrl[:-1], ctrl[1:], strict=True):
            m = max(1, math.ceil(float(np.hypot(*(b - a))) / spacing))
            pts.append(a + (np.arange(1, m + 1)[:, None] / m) * (b - a))
        out = np.concatenate(pts)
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
    grid: GridMap,
    *,
    radius: float = 0.6,
    clearance_m: float = 0.0,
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
    samples is checked with the collision primitive on the map inflated by
    ``clearance_m``. Where samples collide, the radii of the corners that shape
    the colliding spans are halved and the curve is rebuilt (at most
    ``max_iterations`` rounds; a radius below 1e-3 cells becomes 0: the three
    control points coincide and the curve follows the polyline through that
    vertex exactly). If no free curve is found, the
    polyline is returned with ``fallback=True``; a colliding curve is never
    returned.

    ``adaptive=True`` (beyond the paper) starts each corner from the largest
    radius that the distance field allows: ``min(max_radius, c_i)`` where
    ``c_i`` is the clearance in cells (beyond ``clearance_m``) of the corner
    vertex, for smoother, lower-curvature curves; the same verification applies.

    Examples
    --------
    >>> import numpy as np
    >>> from forestnav import GridMap
    >>> grid = GridMap(np.zeros((5, 5), bool))
    >>> res = smooth_bspline([[0, 0], [4, 0], [4, 4]], grid)
    >>> res.fallback, res.curve[0].tolist(), res.curve[-1].tolist()
    (False, [0.0, 0.0], [4.0, 4.0])
    """
    p = np.asarray(path, dtype=np.float64).reshape(-1, 2)
    if radius < 0 or spacing <= 0 or max_radius < 0:
        raise InvalidParameterError("radius and max_radius must be >= 0 and spacing > 0 (cells)")
    occ = _occ(grid, clearance_m)
    # drop repeated points, then collinear vertices (they are not corners)
    if p.shape[0] >= 2:
        keep = np.ones(p.shape[0], bool)
        keep[1:] = np.any(np.abs(np.diff(p, axis=0)) > 1e-12, axis=1)
        p = p[keep]
    if p.shape[0] >= 3:
        p = p[corner_points(p)]
    n = p.shape[0]
    if n < 3:
        pts, _ = _sample(p, spacing) if n == 2 else (p.copy(), None)
        return SmoothResult(pts, p.copy(), np.zeros(0))
    seg = np.hypot(*np.diff(p, axis=0).T)
    cap = 0.45 * np.minimum(seg[:-1], seg[1:])
    if adaptive:
        g_in = GridMap(occ, grid.resolution)
        df = g_in.distance_field() / grid.resolution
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
        ok = segments_are_free(occ, pts[:-1], pts[1:])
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
