"""Validity in 3D: the voxel walker, clearances, and :class:`VoxelChecker`.

The 3D twin of :mod:`forestnav.collision.segment` and
:class:`~forestnav.collision.GridChecker`, behind the same interface
(:meth:`~VoxelChecker.is_free`, :meth:`~VoxelChecker.cell_state`,
:meth:`~VoxelChecker.segment_is_free`, :meth:`~VoxelChecker.segments_are_free`,
:meth:`~VoxelChecker.path_is_free`, :meth:`~VoxelChecker.clearance_at`,
:meth:`~VoxelChecker.min_clearance`,
:meth:`~VoxelChecker.for_map`). Every 3D stage (the searches, Theta*'s line of
sight, RRT edges, pruning, B-spline verification, the metrics) calls
:func:`segment_blocker3` through a checker: there is no second 3D walker.

The walker's rule
-----------------
Voxels are unit cubes centred on integer voxel coordinates (the
:class:`~forestnav.maps.voxel.VoxelMap` frame); voxels outside the map are
blocked. Blocked voxels are *closed* cubes and a segment is free when it shares
no point with any of them: the 3D form of the 2D strict rule. Spelled out, a
segment touches

* every voxel whose interior it passes through (an Amanatides-Woo traversal, so
  no voxel is skipped however shallow the angle);
* where it crosses an edge of the lattice (two coordinates cross a boundary at
  once), the voxels beside that edge; where it crosses a vertex (all three), the
  eight voxels around it: the **corner rule**, so a diagonal move is blocked by
  any voxel of its bounding box (the no-corner-cutting rule in 3D);
* the voxels on both sides of a face (or the four around an edge) it runs along;
* both endpoints, with every voxel whose closed cube holds them.

"At once" and "on a boundary" mean within ``1e-9`` voxel. Implementation: the
touched set is the union of the voxels that hold the segment's *event points*
(its two ends and every point where it crosses a boundary plane), because a
closed cube that holds a piece of the segment between two events holds the
events at its ends; the walk visits the events in order and looks only at the
voxels each event adds.

Motions are also limited in slope: a checker with ``max_climb_deg`` below 90
refuses every segment that climbs or descends more steeply (the climb angle of
a motion ``(dx, dy, dz)`` is ``atan(|dz| / hypot(dx, dy))``; voxels are cubes).
So the checker's "free" means collision-free *and* within the climb limit,
and pruning and smoothing cannot make a path steeper than the search did.

Clearance
---------
An obstacle is the whole of its voxel: the clearance of a point is the distance
in metres to the nearest point of the nearest raw obstacle voxel's closed cube
(blocked before any inflation, unknown included; 0 inside one), and the margin
``clearance_m`` blocks every voxel whose cube comes closer than that to an
obstacle voxel's cube (:func:`~forestnav.maps.morphology.grow`), so every
point of every accepted motion keeps ``clearance_m`` from every point of every
obstacle voxel (as in 2D, :mod:`forestnav.collision.checker`); voxels outside
the map do not count. It is exact: a shell search around the point
(:func:`nearest_obstacle`), bounded from both sides by a 3D Euclidean distance
transform of the raw obstacles' centres (built once per checker, 4 bytes per
voxel): the distance ``D(c)`` from the nearest voxel centre ``c`` gives
``D(c) - |p - c| - sqrt(3)/2 <= clearance(p) <= D(c) + |p - c|`` (every point
of a cube lies within ``sqrt(3)/2`` of its centre), so the search stops at the
upper bound, and along a path a sample whose lower bound cannot lower the
minimum is not searched at all.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray

from forestnav.collision.checker import CLEARANCE_SPACING, CellState, kept_checkers
from forestnav.errors import InvalidParameterError
from forestnav.geometry import resample
from forestnav.limits import check_allocation
from forestnav.maps.morphology import grow
from forestnav.maps.voxel import EDT_BYTES_PER_VOXEL, VoxelMap

__all__ = [
    "VoxelChecker",
    "climb_ok",
    "min_clearance_along3",
    "nearest_obstacle",
    "segment_blocker3",
    "segment_free3",
    "segment_valid3",
]

_EPS = 1e-9
#: half the diagonal of a unit cube: the farthest a point of a voxel lies from its centre
_HALF_DIAGONAL3 = 0.5 * math.sqrt(3.0)


# ==================================================================== walker
@nb.njit(cache=True, inline="always")
def _blocked3(occ: NDArray[np.bool_], i: int, j: int, k: int) -> bool:
    nz, ny, nx = occ.shape
    if i < 0 or j < 0 or k < 0 or i >= nx or j >= ny or k >= nz:
        return True
    return bool(occ[k, j, i])


@nb.njit(cache=True)
def _point_blocker3(
    occ: NDArray[np.bool_], u: float, v: float, w: float
) -> tuple[bool, int, int, int]:
    """Every voxel whose closed cube holds the point (shifted coordinates: voxel i is [i, i+1])."""
    i0 = int(math.floor(u - _EPS))
    i1 = int(math.floor(u + _EPS))
    j0 = int(math.floor(v - _EPS))
    j1 = int(math.floor(v + _EPS))
    k0 = int(math.floor(w - _EPS))
    k1 = int(math.floor(w + _EPS))
    for k in range(k0, k1 + 1):
        for j in range(j0, j1 + 1):
            for i in range(i0, i1 + 1):
                if _blocked3(occ, i, j, k):
                    return False, i, j, k
    return True, 0, 0, 0


@nb.njit(cache=True, inline="always")
def _axis_start(c0: float, d: float) -> tuple[int, int, float, float, int, int]:
    """Per axis: ``(cell, step, t of the next boundary, t between boundaries, lo, hi)``.

    A moving axis starts in the cell the segment enters when it leaves its start
    (``lo = hi = cell``); a constant axis has no boundary ahead (``t = inf``) and
    holds one cell, or the two beside a boundary it runs along (``lo..hi``).
    """
    if abs(d) < _EPS:
        lo = int(math.floor(c0 - _EPS))
        hi = int(math.floor(c0 + _EPS))
        return lo, 0, math.inf, math.inf, lo, hi
    if d > 0:
        cell = int(math.floor(c0))
        return cell, 1, (cell + 1.0 - c0) / d, 1.0 / d, cell, cell
    cell = int(math.ceil(c0)) - 1
    return cell, -1, (cell - c0) / d, -1.0 / d, cell, cell


@nb.njit(cache=True)
def segment_blocker3(
    occ: NDArray[np.bool_],
    ax: float,
    ay: float,
    az: float,
    bx: float,
    by: float,
    bz: float,
) -> tuple[bool, int, int, int]:
    """The walker: ``(free, x, y, z)`` for the segment a-b in voxel coordinates.

    ``occ`` is indexed ``[z, y, x]``. ``free`` is the verdict of the closed-cube
    rule (module docstring); when the segment is not free, ``(x, y, z)`` is a
    blocked voxel it touches (possibly outside the map), the first met from ``a``
    (the ends are looked at first). A non-finite endpoint gives ``(False, 0, 0, 0)``.
    """
    if not (
        math.isfinite(ax)
        and math.isfinite(ay)
        and math.isfinite(az)
        and math.isfinite(bx)
        and math.isfinite(by)
        and math.isfinite(bz)
    ):
        return False, 0, 0, 0
    u0 = ax + 0.5
    v0 = ay + 0.5
    w0 = az + 0.5
    u1 = bx + 0.5
    v1 = by + 0.5
    w1 = bz + 0.5
    r = _point_blocker3(occ, u0, v0, w0)
    if not r[0]:
        return r
    r = _point_blocker3(occ, u1, v1, w1)
    if not r[0]:
        return r
    ci, si, ti, di, ilo, ihi = _axis_start(u0, u1 - u0)
    cj, sj, tj, dj, jlo, jhi = _axis_start(v0, v1 - v0)
    ck, sk, tk, dk, klo, khi = _axis_start(w0, w1 - w0)
    # every event moves at least one axis one cell on: a bound on the events
    guard = int(abs(u1 - u0) + abs(v1 - v0) + abs(w1 - w0)) + 8
    for _ in range(guard):
        t = min(ti, tj, tk)
        if t >= 1.0 - _EPS:
            break
        xi = abs(ti - t) < _EPS
        xj = abs(tj - t) < _EPS
        xk = abs(tk - t) < _EPS
        # the voxels around this event point: both sides of every crossing axis
        ia = min(ci, ci + si) if xi else ilo
        ib = max(ci, ci + si) if xi else ihi
        ja = min(cj, cj + sj) if xj else jlo
        jb = max(cj, cj + sj) if xj else jhi
        ka = min(ck, ck + sk) if xk else klo
        kb = max(ck, ck + sk) if xk else khi
        for k in range(ka, kb + 1):
            for j in range(ja, jb + 1):
                for i in range(ia, ib + 1):
                    # the voxels with every crossing axis still at its cell were seen before
                    if (not xi or i == ci) and (not xj or j == cj) and (not xk or k == ck):
                        continue
                    if _blocked3(occ, i, j, k):
                        return False, i, j, k
        if xi:
            ci += si
            ti += di
            ilo = ihi = ci
        if xj:
            cj += sj
            tj += dj
            jlo = jhi = cj
        if xk:
            ck += sk
            tk += dk
            klo = khi = ck
    return True, 0, 0, 0


@nb.njit(cache=True, inline="always")
def segment_free3(
    occ: NDArray[np.bool_], ax: float, ay: float, az: float, bx: float, by: float, bz: float
) -> bool:
    """True when the segment a-b is collision-free (the verdict of :func:`segment_blocker3`)."""
    return segment_blocker3(occ, ax, ay, az, bx, by, bz)[0]


@nb.njit(cache=True, inline="always")
def climb_ok(dx: float, dy: float, dz: float, climb_tan: float) -> bool:
    """True when a motion ``(dx, dy, dz)`` (voxels) climbs at most ``atan(climb_tan)``.

    ``climb_tan = inf`` means no limit; a motion without horizontal extent climbs
    at 90 degrees (a point, ``dz = 0`` too, climbs at 0).
    """
    if climb_tan == math.inf:
        return True
    adz = abs(dz)
    return adz <= climb_tan * math.sqrt(dx * dx + dy * dy) + 1e-9 * (1.0 + adz)


@nb.njit(cache=True, inline="always")
def segment_valid3(
    occ: NDArray[np.bool_],
    climb_tan: float,
    ax: float,
    ay: float,
    az: float,
    bx: float,
    by: float,
    bz: float,
) -> bool:
    """The checker's motion rule: within the climb limit and collision-free."""
    if not climb_ok(bx - ax, by - ay, bz - az, climb_tan):
        return False
    return segment_blocker3(occ, ax, ay, az, bx, by, bz)[0]


@nb.njit(cache=True)
def _segments_valid3(
    occ: NDArray[np.bool_], climb_tan: float, a: NDArray[np.float64], b: NDArray[np.float64]
) -> NDArray[np.bool_]:
    out = np.empty(a.shape[0], dtype=np.bool_)
    for n in range(a.shape[0]):
        out[n] = segment_valid3(
            occ, climb_tan, a[n, 0], a[n, 1], a[n, 2], b[n, 0], b[n, 1], b[n, 2]
        )
    return out


# ================================================================= clearance
@nb.njit(cache=True)
def nearest_obstacle(
    raw: NDArray[np.bool_],
    px: float,
    py: float,
    pz: float,
    best: float,
    cap: float,
    half: float = 0.0,
) -> float:
    """Distance (voxels) from ``p`` to the nearest ``True`` voxel's cube, searched up to ``cap``.

    Scans cubic shells of voxels around the voxel ``c`` nearest to ``p``: the cube
    of a voxel of shell ``r`` (Chebyshev distance ``r`` from ``c``) lies at least
    ``r - 1`` from ``p``, so the scan stops at the first shell that cannot beat
    ``min(best, cap)``. Returns the distance found when it is below that, else ``best``.
    With ``half = 0.5`` the distance from the cube of the voxel centred at ``p``.
    """
    nz, ny, nx = raw.shape
    cx = int(math.floor(px + 0.5))
    cy = int(math.floor(py + 0.5))
    cz = int(math.floor(pz + 0.5))
    reach = max(cx, nx - 1 - cx, cy, ny - 1 - cy, cz, nz - 1 - cz) + 1
    limit = min(best, cap)
    r = 0
    while r <= reach and r - 1.0 - half < limit:
        for z in range(max(cz - r, 0), min(cz + r, nz - 1) + 1):
            zface = z == cz - r or z == cz + r
            for y in range(max(cy - r, 0), min(cy + r, ny - 1) + 1):
                face = zface or y == cy - r or y == cy + r
                x = cx - r
                while x <= cx + r:
                    if 0 <= x < nx and raw[z, y, x]:
                        gx = max(abs(x - px) - 0.5 - half, 0.0)
                        gy = max(abs(y - py) - 0.5 - half, 0.0)
                        gz = max(abs(z - pz) - 0.5 - half, 0.0)
                        d = math.sqrt(gx * gx + gy * gy + gz * gz)
                        if d < best:
                            best = d
                            limit = min(best, cap)
                    # inside the shell's faces only its two end voxels of a row
                    x = x + 1 if face or r == 0 else x + 2 * r
        r += 1
    return best


@nb.njit(cache=True, inline="always")
def _edt_bounds(edt: NDArray[np.float32], px: float, py: float, pz: float) -> tuple[float, float]:
    """Lower and upper bound of the clearance of ``p`` from the distance transform (voxels).

    The transform holds centre-to-centre distances; the cube of the nearest
    obstacle is up to ``sqrt(3)/2`` nearer than its centre.
    """
    nz, ny, nx = edt.shape
    cx = min(max(int(math.floor(px + 0.5)), 0), nx - 1)
    cy = min(max(int(math.floor(py + 0.5)), 0), ny - 1)
    cz = min(max(int(math.floor(pz + 0.5)), 0), nz - 1)
    off = math.sqrt((px - cx) ** 2 + (py - cy) ** 2 + (pz - cz) ** 2)
    d = float(edt[cz, cy, cx])
    # float32 distances: widen by a relative 1e-6 so the bounds stay bounds
    return d * (1.0 - 1e-6) - off - _HALF_DIAGONAL3 - 1e-6, d * (1.0 + 1e-6) + off + 1e-6


@nb.njit(cache=True)
def clearance_kernel3(
    raw: NDArray[np.bool_], edt: NDArray[np.float32], pts: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Exact clearance (voxels) of every point; ``inf`` when the map has no raw obstacle."""
    out = np.empty(pts.shape[0])
    for n in range(pts.shape[0]):
        lo, hi = _edt_bounds(edt, pts[n, 0], pts[n, 1], pts[n, 2])
        if lo == np.inf:  # no raw obstacle anywhere
            out[n] = np.inf
            continue
        out[n] = nearest_obstacle(raw, pts[n, 0], pts[n, 1], pts[n, 2], np.inf, hi + 1.0)
    return out


@nb.njit(cache=True)
def min_clearance_along3(
    raw: NDArray[np.bool_], edt: NDArray[np.float32], pts: NDArray[np.float64]
) -> float:
    """Exact minimum clearance (voxels) over the points ``pts`` (see the module docstring).

    A point is searched only when its lower bound (the larger of the distance
    transform's and the one carried from the last searched point less the
    distance walked since) is below the minimum so far.
    """
    best = np.inf
    carried = -np.inf
    for n in range(pts.shape[0]):
        if n > 0:
            carried -= math.sqrt(
                (pts[n, 0] - pts[n - 1, 0]) ** 2
                + (pts[n, 1] - pts[n - 1, 1]) ** 2
                + (pts[n, 2] - pts[n - 1, 2]) ** 2
            )
        lo, hi = _edt_bounds(edt, pts[n, 0], pts[n, 1], pts[n, 2])
        if lo == np.inf:  # no raw obstacle anywhere
            return np.inf
        if max(lo, carried) >= best:
            continue
        d = nearest_obstacle(raw, pts[n, 0], pts[n, 1], pts[n, 2], np.inf, min(best, hi + 1.0))
        carried = d if d < np.inf else min(best, hi + 1.0)
        if d < best:
            best = d
    return best


# =================================================================== checker
class VoxelChecker:
    """State and motion validity on one voxel map for one clearance, height band and climb limit.

    Parameters
    ----------
    vmap
        The map, used as given (never modified).
    clearance_m
        Total margin in metres from the raw obstacles; the map's own
        ``inflation_m`` counts towards it (as in :class:`~forestnav.collision.GridChecker`).
    corner_cutting
        Must be ``False``: voxel maps have the strict rule only.
    min_height_m, max_height_m
        Vertical limits, metres above ground: voxels whose centre lies outside
        ``[min_height_m, max_height_m]`` are blocked (``None``: the map's layers).
    max_climb_deg
        Steepest climb or descent of a motion, degrees in ``(0, 90]`` (90: none).

    Examples
    --------
    >>> occ = np.zeros((3, 5, 5), bool); occ[1, 2, 2] = True
    >>> ch = VoxelChecker(VoxelMap(occ), clearance_m=1.0)
    >>> [ch.cell_state(v).name for v in [(2, 2, 1), (2, 2, 0), (0, 0, 0), (5, 0, 0)]]
    ['BLOCKED', 'IN_MARGIN', 'FREE', 'OUT_OF_BOUNDS']
    >>> ch.segment_is_free((0, 0, 0), (4, 0, 0)), ch.segment_is_free((0, 2, 1), (4, 2, 1))
    (True, False)
    >>> VoxelChecker(VoxelMap(occ), max_climb_deg=30).segment_is_free((0, 0, 0), (1, 0, 1))
    False
    >>> ch.clearance_at([[0, 2, 1]]).tolist()  # to the cube's face at x = 1.5
    [1.5]
    """

    dim = 3

    def __init__(
        self,
        vmap: VoxelMap,
        clearance_m: float = 0.0,
        *,
        corner_cutting: bool = False,
        min_height_m: float | None = None,
        max_height_m: float | None = None,
        max_climb_deg: float = 90.0,
    ) -> None:
        if not isinstance(vmap, VoxelMap):
            raise InvalidParameterError(f"vmap must be a VoxelMap, got {type(vmap).__name__}")
        c = float(clearance_m)
        if not math.isfinite(c) or c < 0:
            raise InvalidParameterError(
                f"clearance_m must be a finite number >= 0 metres, got {clearance_m!r}"
            )
        if corner_cutting:
            raise InvalidParameterError(
                "corner_cutting is not available on voxel maps: 3D motions use the strict rule "
                "(every voxel of a move's bounding box must be free)",
                field="corner_cutting",
            )
        climb = float(max_climb_deg)
        if not (0.0 < climb <= 90.0):
            raise InvalidParameterError(
                f"max_climb_deg must be in (0, 90] degrees, got {max_climb_deg!r}",
                field="max_climb_deg",
            )
        for name, v in (("min_height_m", min_height_m), ("max_height_m", max_height_m)):
            if v is not None and not math.isfinite(float(v)):
                raise InvalidParameterError(f"{name} must be finite metres, got {v!r}", field=name)
        if min_height_m is not None and max_height_m is not None and min_height_m > max_height_m:
            raise InvalidParameterError(
                f"min_height_m {min_height_m:g} is above max_height_m {max_height_m:g}",
                field="min_height_m",
            )
        self.grid = vmap
        self.clearance_m = c
        self.corner_cutting = False
        self.closed = True
        self.min_height_m = None if min_height_m is None else float(min_height_m)
        self.max_height_m = None if max_height_m is None else float(max_height_m)
        self.max_climb_deg = climb
        #: tangent of the climb limit (``inf``: none), as the compiled code takes it
        self.climb_tan = math.inf if climb >= 90.0 else math.tan(math.radians(climb))
        self.added_m = max(0.0, c - vmap.inflation_m)
        self.height_ok = self._height_mask(vmap)
        self.occupancy = self._effective(vmap, c, self.height_ok)
        self._edt: NDArray[np.float32] | None = None
        self._labels: NDArray[np.int32] | None = None

    # ------------------------------------------------------------ construction
    def _height_mask(self, vmap: VoxelMap) -> NDArray[np.bool_]:
        h = vmap.layer_heights()
        ok = np.ones(vmap.nz, bool)
        if self.min_height_m is not None:
            ok &= h >= self.min_height_m - 1e-9
        if self.max_height_m is not None:
            ok &= h <= self.max_height_m + 1e-9
        return ok

    @staticmethod
    def _effective(vmap: VoxelMap, c: float, height_ok: NDArray[np.bool_]) -> NDArray[np.bool_]:
        # the rule of the 2D checker (forestnav.collision.checker): the margin from the
        # raw obstacles' cubes, at least the map's own inflation
        res = vmap.resolution
        what = f"the clearance margin of {c:g} m on {vmap.occupancy.size:,} voxels"
        if vmap.obstacles is not None or vmap.inflation_m == 0:
            need = max(c, vmap.inflation_m)
            occ = vmap.occupancy
            if need > 0:
                occ = occ | grow(vmap.raw_occupancy, need / res, what=what)
        elif c > vmap.inflation_m + 1e-12:  # inflated, raw obstacles unknown
            occ = vmap.occupancy | grow(vmap.occupancy, (c - vmap.inflation_m) / res, what=what)
        else:
            occ = vmap.occupancy
        if not height_ok.all():
            occ = occ | ~height_ok[:, None, None]
        out = np.ascontiguousarray(occ, dtype=np.bool_)
        out.setflags(write=False)
        return out

    @classmethod
    def for_map(
        cls,
        vmap: VoxelMap,
        clearance_m: float = 0.0,
        *,
        corner_cutting: bool = False,
        min_height_m: float | None = None,
        max_height_m: float | None = None,
        max_climb_deg: float = 90.0,
    ) -> VoxelChecker:
        """The checker of ``vmap`` for these settings, built on first use and kept per map."""
        per_map = kept_checkers(vmap)
        key = (
            float(clearance_m),
            bool(corner_cutting),
            min_height_m,
            max_height_m,
            float(max_climb_deg),
        )
        checker = per_map.get(key)
        if checker is None:
            checker = cls(
                vmap,
                clearance_m,
                corner_cutting=corner_cutting,
                min_height_m=min_height_m,
                max_height_m=max_height_m,
                max_climb_deg=max_climb_deg,
            )
            per_map[key] = checker
            if len(per_map) > 8:
                per_map.pop(next(iter(per_map)))
        return checker

    @property
    def margin_to_raw_m(self) -> float:
        """The distance every accepted motion keeps from the raw obstacle voxels, metres.

        As :attr:`forestnav.collision.GridChecker.margin_to_raw_m`.
        """
        g = self.grid
        if g.obstacles is None and g.inflation_m > 0:
            return max(0.0, self.clearance_m - g.inflation_m)
        return max(self.clearance_m, g.inflation_m)

    # ----------------------------------------------------------------- voxels
    @property
    def shape(self) -> tuple[int, int, int]:
        """``(nz, ny, nx)`` of the map."""
        return self.grid.shape

    @staticmethod
    def _voxel(cell: ArrayLike) -> tuple[int, int, int]:
        if isinstance(cell, tuple) and len(cell) == 3 and all(type(v) is int for v in cell):
            return cell
        x, y, z = (int(v) for v in np.asarray(cell).ravel()[:3])
        return x, y, z

    def in_bounds(self, cell: ArrayLike) -> bool:
        """True when integer voxel ``(x, y, z)`` lies on the map."""
        x, y, z = self._voxel(cell)
        g = self.grid
        return 0 <= x < g.nx and 0 <= y < g.ny and 0 <= z < g.nz

    def is_free(self, cell: ArrayLike) -> bool:
        """True when voxel ``(x, y, z)`` is on the map, keeps the clearance and the heights."""
        x, y, z = self._voxel(cell)
        return self.in_bounds((x, y, z)) and not bool(self.occupancy[z, y, x])

    def cell_state(self, cell: ArrayLike) -> CellState:
        """Free, off the map (or outside the height limits), blocked, or inside the margin."""
        x, y, z = self._voxel(cell)
        nz, ny, nx = self.occupancy.shape
        if not (0 <= x < nx and 0 <= y < ny and 0 <= z < nz) or not self.height_ok[z]:
            return CellState.OUT_OF_BOUNDS
        if not self.occupancy[z, y, x]:
            return CellState.FREE
        if self.grid.raw_occupancy[z, y, x]:
            return CellState.BLOCKED
        return CellState.IN_MARGIN

    def outside_heights(self, cell: ArrayLike) -> bool:
        """True when voxel ``(x, y, z)`` is on the map but outside the height limits."""
        x, y, z = self._voxel(cell)
        return self.in_bounds((x, y, z)) and not bool(self.height_ok[z])

    # ---------------------------------------------------------------- motions
    def segment_is_free(self, a: ArrayLike, b: ArrayLike) -> bool:
        """True when the straight motion a-b (continuous voxels) is free and not too steep."""
        ax, ay, az = (float(v) for v in np.asarray(a, dtype=np.float64).ravel()[:3])
        bx, by, bz = (float(v) for v in np.asarray(b, dtype=np.float64).ravel()[:3])
        return bool(segment_valid3(self.occupancy, self.climb_tan, ax, ay, az, bx, by, bz))

    def segment_is_collision_free(self, a: ArrayLike, b: ArrayLike) -> bool:
        """True when the motion a-b touches no blocked voxel (the climb limit not applied)."""
        ax, ay, az = (float(v) for v in np.asarray(a, dtype=np.float64).ravel()[:3])
        bx, by, bz = (float(v) for v in np.asarray(b, dtype=np.float64).ravel()[:3])
        return bool(segment_free3(self.occupancy, ax, ay, az, bx, by, bz))

    def segments_are_free(self, a: ArrayLike, b: ArrayLike) -> NDArray[np.bool_]:
        """Batched :meth:`segment_is_free` for ``(N, 3)`` start and end points."""
        aa = np.ascontiguousarray(np.asarray(a, dtype=np.float64).reshape(-1, 3))
        bb = np.ascontiguousarray(np.asarray(b, dtype=np.float64).reshape(-1, 3))
        if aa.shape != bb.shape:
            raise InvalidParameterError(
                f"start and end arrays differ in shape: {aa.shape} vs {bb.shape}"
            )
        return _segments_valid3(self.occupancy, self.climb_tan, aa, bb)

    def path_is_free(self, points: ArrayLike) -> bool:
        """True when every segment of the polyline ``points`` (``(N, 3)``) is valid."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        if pts.shape[0] == 0:
            return False
        if pts.shape[0] == 1:
            return self.segment_is_free(pts[0], pts[0])
        return bool(self.segments_are_free(pts[:-1], pts[1:]).all())

    # -------------------------------------------------------------- clearance
    def distance_transform(self) -> NDArray[np.float32]:
        """Distance (voxels) from every voxel centre to the nearest raw obstacle centre (cached).

        ``inf`` everywhere on a map without raw obstacles. 4 bytes per voxel kept;
        the transform's peak (about 22 bytes per voxel) is checked first.
        """
        if self._edt is None:
            raw = self.grid.raw_occupancy
            if not raw.any():
                edt = np.full(raw.shape, np.inf, np.float32)
            else:
                check_allocation(
                    raw.size * EDT_BYTES_PER_VOXEL,
                    f"the clearance field of {raw.size:,} voxels (a distance transform)",
                    hint="use a coarser voxel map",
                )
                from scipy import ndimage

                edt = np.asarray(ndimage.distance_transform_edt(~raw), dtype=np.float32)
            edt.setflags(write=False)
            self._edt = edt
        return self._edt

    def clearance_at(self, points: ArrayLike) -> NDArray[np.float64]:
        """Distance in metres from each point to the nearest raw obstacle voxel (its cube).

        Voxels outside the map do not count; a map without obstacles gives ``inf``.
        """
        pts = np.ascontiguousarray(np.asarray(points, dtype=np.float64).reshape(-1, 3))
        d = clearance_kernel3(self.grid.raw_occupancy, self.distance_transform(), pts)
        return np.asarray(d * self.grid.resolution, dtype=np.float64)

    def cell_clearance(self, cells: ArrayLike) -> NDArray[np.float64]:
        """Distance in metres from the whole cube of each voxel ``(x, y, z)`` to the obstacles."""
        c = np.asarray(cells, dtype=np.float64).reshape(-1, 3)
        raw = self.grid.raw_occupancy
        inf = np.inf
        out = np.array([nearest_obstacle(raw, x, y, z, inf, inf, 0.5) for x, y, z in c.tolist()])
        return np.asarray(out * self.grid.resolution, dtype=np.float64)

    def min_clearance(self, path: ArrayLike, spacing: float = CLEARANCE_SPACING) -> float:
        """Smallest :meth:`clearance_at` over points every <= ``spacing`` voxels along ``path``."""
        p = np.asarray(path, dtype=np.float64).reshape(-1, 3)
        if p.shape[0] == 0:
            return math.nan
        pts = np.ascontiguousarray(resample(p, spacing))
        best = min_clearance_along3(self.grid.raw_occupancy, self.distance_transform(), pts)
        return float(best) * self.grid.resolution

    def components(self) -> NDArray[np.int32]:
        """Face-connected components of the voxels this checker leaves free (cached)."""
        if self._labels is None:
            self._labels = self.grid.with_occupancy(self.occupancy).components()
        return self._labels

    def connected(self, a: ArrayLike, b: ArrayLike) -> bool:
        """False when no collision-free motion can join voxels ``a`` and ``b``.

        Exact without a climb limit; with one it is a necessary condition only
        (the components ignore the slope of the motions).
        """
        if not (self.is_free(a) and self.is_free(b)):
            return False
        lab = self.components()
        (ax, ay, az), (bx, by, bz) = self._voxel(a), self._voxel(b)
        return bool(lab[az, ay, ax] == lab[bz, by, bx] != 0)

    def __repr__(self) -> str:
        g = self.grid
        return (
            f"VoxelChecker({g.nx}x{g.ny}x{g.nz} voxels of {g.resolution:g} m, "
            f"clearance_m={self.clearance_m:g}, max_climb_deg={self.max_climb_deg:g})"
        )
