"""Height above ground: a ground elevation raster (DTM) and point heights over it.

The DTM is a regular raster of ground elevations at the centres of square cells of
``cell_m`` metres laid over the cloud's x/y extent. It is built from *seeds*
(scattered ground samples) by linear interpolation over their Delaunay
triangulation (a TIN, as lidR's ``tin()`` and PDAL's ``filters.hag_delaunay``),
continued by local planes outside their convex hull. Point heights are then
``z - DTM(x, y)`` with bilinear interpolation between cell centres.

Seeds come either from ground-classified points (ASPRS classes 2 ground and 9
water, the classes lidR normalises against) or, for unclassified clouds, from a
low percentile of z per cell that survives a morphological check (see
:func:`estimate_ground`), so that clouds whose ground was mostly removed, or that
lie on slopes, still give heights above ground rather than elevations.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage
from scipy.spatial import ConvexHull, Delaunay, QhullError, cKDTree

from forestnav.errors import InvalidParameterError, PointCloudError
from forestnav.limits import check_allocation, memory_limit
from forestnav.maps.terrain import GroundRaster, NormalisedCheck, looks_normalised, split_crs
from forestnav.pointcloud.cloud import PointCloud

__all__ = [
    "GROUND_CLASSES",
    "NOISE_CLASSES",
    "GroundMethod",
    "GroundModel",
    "NormalisedCheck",
    "estimate_ground",
    "ground_from_classified",
    "ground_model",
    "ground_raster",
    "has_ground_class",
    "height_above_ground",
    "looks_normalised",
    "normalised_check",
    "smooth_plane_preserving",
]

#: ASPRS classes taken as the ground surface: 2 (ground) and 9 (water).
GROUND_CLASSES = (2, 9)

#: ASPRS noise classes, never used as ground: 7 (low noise) and 18 (high noise).
NOISE_CLASSES = (7, 18)

#: ``auto``: classified when the cloud has ground points, else estimated;
#: ``classified``: classes 2/9 only; ``estimate``: ignore classes; ``none``: z is
#: already height above ground.
GroundMethod = Literal["auto", "classified", "estimate", "none"]


@dataclass(frozen=True, eq=False)
class GroundModel:
    """A ground elevation raster.

    Attributes
    ----------
    elevation
        ``(ny, nx)`` ground elevation in metres at cell centres; index ``[j, i]``
        is the cell ``i`` along x and ``j`` along y, with ``j`` growing northwards
        (the opposite of :class:`~forestnav.maps.GridMap` rows).
    origin
        World ``(x, y)`` in metres of the centre of cell ``[0, 0]``.
    cell_m
        Cell size in metres.
    method
        ``"classified"`` or ``"estimated"``.
    seeds
        Number of ground samples the raster was interpolated from.
    seeds_xy
        ``(seeds, 2)`` world x/y of those samples (where the ground was seen), or
        ``None`` when not kept. For classified ground a sample is the centroid of
        the ground returns of one DTM cell; for estimated ground, the accepted
        low point of one cell.
    seeds_z
        ``(seeds,)`` their elevations in the cloud's vertical unit, or ``None``.
    """

    elevation: NDArray[np.float64]
    origin: tuple[float, float]
    cell_m: float
    method: str
    seeds: int
    seeds_xy: NDArray[np.float64] | None = None
    seeds_z: NDArray[np.float64] | None = None

    @functools.cached_property
    def hull(self) -> NDArray[np.float64] | None:
        """``(K, 2)`` vertices of the seeds' convex hull, counter-clockwise; ``None`` if flat.

        The TIN covers exactly this polygon; outside it the DTM is extrapolated.
        ``None`` with fewer than 3 seeds or seeds on a line (no TIN at all).
        """
        if self.seeds_xy is None or len(self.seeds_xy) < 3:
            return None
        try:
            h = ConvexHull(self.seeds_xy)
        except QhullError:
            return None
        return np.asarray(self.seeds_xy[h.vertices], dtype=np.float64)

    def support_distance(self, xy: ArrayLike) -> NDArray[np.float64]:
        """Distance from world points ``(N, 2)`` to the nearest ground sample (``inf``: none)."""
        pts = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        if self.seeds_xy is None or len(self.seeds_xy) == 0:
            return np.full(len(pts), np.inf)
        d, _ = cKDTree(self.seeds_xy).query(pts, k=1)
        return np.asarray(d, dtype=np.float64)

    def elevation_at(self, xy: ArrayLike) -> NDArray[np.float64]:
        """Ground elevation in metres at world points ``(N, 2)``.

        Bilinear between cell centres; within the outer half cells (between the
        outermost centres and the raster's edge) the edge cells' gradient is
        extrapolated, so a plane stays exact up to the edge; beyond the raster the
        edge value holds.
        """
        pts = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        ny, nx = self.elevation.shape
        fx = np.clip((pts[:, 0] - self.origin[0]) / self.cell_m, -0.5, nx - 0.5)
        fy = np.clip((pts[:, 1] - self.origin[1]) / self.cell_m, -0.5, ny - 0.5)
        i0 = np.clip(np.floor(fx).astype(np.int64), 0, max(nx - 2, 0))
        j0 = np.clip(np.floor(fy).astype(np.int64), 0, max(ny - 2, 0))
        tx = fx - i0
        ty = fy - j0
        i1 = np.minimum(i0 + 1, nx - 1)
        j1 = np.minimum(j0 + 1, ny - 1)
        e = self.elevation
        bottom = e[j0, i0] * (1.0 - tx) + e[j0, i1] * tx
        top = e[j1, i0] * (1.0 - tx) + e[j1, i1] * tx
        return np.asarray(bottom * (1.0 - ty) + top * ty, dtype=np.float64)

    def height_of(self, xyz: ArrayLike) -> NDArray[np.float64]:
        """Height above ground in metres of points ``(N, 3)``: ``z - elevation_at(x, y)``."""
        p = np.asarray(xyz, dtype=np.float64).reshape(-1, 3)
        return np.asarray(p[:, 2] - self.elevation_at(p[:, :2]), dtype=np.float64)


def _check_cell(cell_m: float) -> float:
    c = float(cell_m)
    if not np.isfinite(c) or c <= 0:
        raise InvalidParameterError(f"ground cell size must be > 0 metres, got {cell_m}")
    return c


#: Peak bytes per DTM cell (elevation, low points, openings, TIN batches, smoothing).
DTM_BYTES_PER_CELL = 64.0


def _lattice(xy: NDArray[np.float64], cell: float) -> tuple[float, float, int, int]:
    """Origin (first cell centre) and size of a raster covering ``xy``.

    Refuses (:class:`~forestnav.errors.ResourceLimitError`) a raster that would not
    fit the memory limit, before it is allocated.
    """

    # Column by column: a reduction along axis 0 of a strided (N, 2) view is slow.
    x, y = xy[:, 0], xy[:, 1]
    x0, y0 = float(x.min()), float(y.min())
    wx, wy = float(x.max()) - x0, float(y.max()) - y0
    cells = (math.floor(wx / cell) + 1.0) * (math.floor(wy / cell) + 1.0)
    fit = math.sqrt(max(wx * wy, cell * cell) * DTM_BYTES_PER_CELL / memory_limit())
    check_allocation(
        cells * DTM_BYTES_PER_CELL,
        f"a ground model of {cells:.3g} cells of {cell:g} m over the cloud's {wx:.6g} x {wy:.6g} m",
        hint=f"crop the cloud with --bounds, or use ground cells of {fit:.3g} m or larger",
    )
    nx = int(np.floor(wx / cell)) + 1
    ny = int(np.floor(wy / cell)) + 1
    return x0 + 0.5 * cell, y0 + 0.5 * cell, nx, ny


#: Candidate (triangle, cell) pairs evaluated per vectorised batch in :func:`_tin_raster`.
_TIN_BATCH = 4_000_000


def _tin_raster(
    xy: NDArray[np.float64],
    z: NDArray[np.float64],
    simplices: NDArray[np.int32],
    nx: int,
    ny: int,
    cell: float,
) -> NDArray[np.float64]:
    """Rasterise a TIN: linear interpolation at the cell centres ``(i, j) * cell``.

    Every triangle is tested against the cell centres of its bounding box with
    barycentric coordinates (vectorised over all triangle/cell pairs, in batches);
    centres outside every triangle stay NaN.
    """
    out = np.full(ny * nx, np.nan)
    a, b, c = xy[simplices[:, 0]], xy[simplices[:, 1]], xy[simplices[:, 2]]
    lo = np.minimum(np.minimum(a, b), c) / cell
    hi = np.maximum(np.maximum(a, b), c) / cell
    i0 = np.clip(np.ceil(lo[:, 0] - 1e-9), 0, nx).astype(np.int64)
    i1 = np.clip(np.floor(hi[:, 0] + 1e-9), -1, nx - 1).astype(np.int64)
    j0 = np.clip(np.ceil(lo[:, 1] - 1e-9), 0, ny).astype(np.int64)
    j1 = np.clip(np.floor(hi[:, 1] + 1e-9), -1, ny - 1).astype(np.int64)
    wi = np.maximum(i1 - i0 + 1, 0)
    count = wi * np.maximum(j1 - j0 + 1, 0)
    ends = np.cumsum(count)
    start_tri = 0
    while start_tri < len(simplices):
        base = ends[start_tri - 1] if start_tri else 0
        stop_tri = max(start_tri + 1, int(np.searchsorted(ends, base + _TIN_BATCH, "right")))
        tids = np.arange(start_tri, stop_tri)
        cnt = count[tids]
        tri = np.repeat(tids, cnt)
        local = np.arange(int(cnt.sum())) - np.repeat(np.cumsum(cnt) - cnt, cnt)
        i = i0[tri] + local % np.maximum(wi[tri], 1)
        j = j0[tri] + local // np.maximum(wi[tri], 1)
        px = i * cell - a[tri, 0]
        py = j * cell - a[tri, 1]
        v0 = b[tri] - a[tri]
        v1 = c[tri] - a[tri]
        den = v0[:, 0] * v1[:, 1] - v1[:, 0] * v0[:, 1]
        ok = den != 0
        den = np.where(ok, den, 1.0)
        l1 = (px * v1[:, 1] - v1[:, 0] * py) / den
        l2 = (v0[:, 0] * py - px * v0[:, 1]) / den
        l0 = 1.0 - l1 - l2
        inside = ok & (l0 >= -1e-9) & (l1 >= -1e-9) & (l2 >= -1e-9)
        s0, s1, s2 = simplices[tri[inside], 0], simplices[tri[inside], 1], simplices[tri[inside], 2]
        out[j[inside] * nx + i[inside]] = (
            l0[inside] * z[s0] + l1[inside] * z[s1] + l2[inside] * z[s2]
        )
        start_tri = stop_tri
    return out


def _interpolate(
    seeds: NDArray[np.float64], origin: tuple[float, float], shape: tuple[int, int], cell: float
) -> NDArray[np.float64]:
    """TIN-interpolate seeds ``(M, 3)`` at the raster's cell centres.

    Linear interpolation over the seeds' Delaunay triangulation (see
    :func:`_tin_raster`); cells outside the seeds' convex hull are extrapolated by
    :func:`_extrapolate`. Coordinates are taken relative to the raster origin, which
    keeps the triangulation well conditioned for projected (UTM) coordinates.
    """
    ny, nx = shape
    xy = seeds[:, :2] - np.asarray(origin, dtype=np.float64)
    out = np.full(ny * nx, np.nan)
    if len(seeds) >= 3:
        try:
            tri = Delaunay(xy)
        except QhullError:  # collinear or coincident seeds: nearest only
            pass
        else:
            out = _tin_raster(xy, seeds[:, 2], tri.simplices, nx, ny, cell)
    missing = np.flatnonzero(~np.isfinite(out))
    if len(missing):
        q = np.column_stack([(missing % nx) * cell, (missing // nx) * cell])
        out[missing] = _extrapolate(xy, seeds[:, 2], q)
    return np.asarray(out.reshape(ny, nx), dtype=np.float64)


#: Seeds used by :func:`_extrapolate` for each local plane.
_EXTRAPOLATION_SEEDS = 12

#: Steepest ground slope (rise over run) :func:`_extrapolate` carries beyond the seeds.
_MAX_SLOPE = 1.0


def _extrapolate(
    xy: NDArray[np.float64], z: NDArray[np.float64], q: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Elevations at ``q`` outside the seeds' hull from a local plane through the nearest seeds.

    A least-squares plane through the ``_EXTRAPOLATION_SEEDS`` nearest seeds of each
    query point, its gradient limited to ``_MAX_SLOPE``, continues a slope past the
    last seeds (a constant, nearest-seed value would put a sloped edge too low or
    too high by the slope times the distance). With fewer than 3 seeds, or seeds on
    a line, the nearest seed's elevation is used.
    """
    k = min(_EXTRAPOLATION_SEEDS, len(xy))
    _, idx = cKDTree(xy).query(q, k=k)
    idx = np.asarray(idx).reshape(len(q), k)
    nearest = z[idx[:, 0]]
    if k < 3:
        return np.asarray(nearest, dtype=np.float64)
    d = xy[idx] - q[:, None, :]  # (m, k, 2) offsets of the seeds from each query point
    zz = z[idx]
    a = np.concatenate([np.ones((len(q), k, 1)), d], axis=2)  # z = c0 + gx dx + gy dy
    ata = np.einsum("mki,mkj->mij", a, a)
    atz = np.einsum("mki,mk->mi", a, zz)
    det = np.linalg.det(ata)
    ok = np.abs(det) > 1e-9 * np.maximum(np.einsum("mii->m", ata), 1.0) ** 3
    out = np.asarray(nearest, dtype=np.float64).copy()
    if ok.any():
        coef = np.linalg.solve(ata[ok], atz[ok][:, :, None])[:, :, 0]
        grad = coef[:, 1:]
        norm = np.hypot(grad[:, 0], grad[:, 1])
        grad *= np.minimum(1.0, _MAX_SLOPE / np.maximum(norm, 1e-12))[:, None]
        # intercept at the query point for the (possibly limited) gradient
        c0 = (zz[ok] - np.einsum("mkj,mj->mk", d[ok], grad)).mean(axis=1)
        out[ok] = c0
    return out


def has_ground_class(cloud: PointCloud, *, min_points: int = 3) -> bool:
    """True when at least ``min_points`` points are classified ground or water (2 or 9)."""
    if cloud.classification is None:
        return False
    return int(np.isin(cloud.classification, GROUND_CLASSES).sum()) >= min_points


def ground_from_classified(cloud: PointCloud, *, cell_m: float) -> GroundModel:
    """DTM from the points classified ground (2) or water (9).

    Parameters
    ----------
    cloud
        A cloud with ``classification``.
    cell_m
        DTM cell size in metres. The ground points of each cell are reduced to
        their centroid (exact on planar ground), and the centroids are the TIN seeds.

    Examples
    --------
    >>> import numpy as np
    >>> xy = np.random.default_rng(0).uniform(0, 10, (500, 2))
    >>> c = PointCloud(np.column_stack([xy, 0.2 * xy[:, 0]]), np.full(500, 2))
    >>> g = ground_from_classified(c, cell_m=1.0)
    >>> round(float(g.elevation_at([[5.0, 5.0]])[0]), 3)
    1.0
    """
    cell = _check_cell(cell_m)
    if cloud.classification is None:
        raise PointCloudError("the cloud has no classification; use ground 'auto' or 'estimate'")
    gmask = np.isin(cloud.classification, GROUND_CLASSES)
    if gmask.sum() < 3:
        raise PointCloudError(
            f"the cloud has {int(gmask.sum())} ground points (class 2 or 9), at least 3 are needed;"
            " use ground 'estimate' or 'none'"
        )
    ox, oy, nx, ny = _lattice(cloud.xyz[:, :2], cell)
    g = cloud.xyz[gmask]
    ix = np.floor((g[:, 0] - ox) / cell + 0.5).astype(np.int64)
    iy = np.floor((g[:, 1] - oy) / cell + 0.5).astype(np.int64)
    cid = iy * nx + ix
    uniq, inv, cnt = np.unique(cid, return_inverse=True, return_counts=True)
    seeds = np.column_stack([np.bincount(inv, weights=g[:, k]) / cnt for k in range(3)])
    elev = _interpolate(seeds, (ox, oy), (ny, nx), cell)
    return GroundModel(
        elev, (ox, oy), cell, "classified", len(uniq), seeds[:, :2].copy(), seeds[:, 2].copy()
    )


def _low_points(
    xyz: NDArray[np.float64], cid: NDArray[np.int64], *, percentile: float, rank: int
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Per occupied cell, the index of its low point; returns ``(cells, point_index)``.

    The low point of a cell holding ``n`` points is its ``min(rank, 1 + floor(p (n - 1)))``-th
    lowest point (``p = percentile / 100``): the lower of the ``rank``-th lowest point and the
    ``percentile``-th percentile, so that up to ``rank - 1`` stray points below the ground are
    skipped in dense cells while sparse cells still use their lowest returns.
    """
    z = xyz[:, 2]
    zmin = float(z.min())
    zspan = float(z.max()) - zmin + 1.0
    # One argsort on a combined key sorts by cell, then by z within the cell; the
    # key stays exact in float64 as long as cells * span is far below 2**52.
    if float(cid.max()) * zspan < 2.0**40:
        order = np.argsort(cid * zspan + (z - zmin))
    else:
        order = np.lexsort((z, cid))
    sorted_cid = cid[order]
    starts = np.flatnonzero(np.r_[True, sorted_cid[1:] != sorted_cid[:-1]])
    counts = np.diff(np.r_[starts, len(order)])
    offset = np.minimum(np.floor(percentile / 100.0 * (counts - 1)).astype(np.int64), rank - 1)
    return sorted_cid[starts], order[starts + offset]


def _opening(img: NDArray[np.float64], window: int) -> NDArray[np.float64]:
    """Grey opening (erosion then dilation) of an image whose empty cells are ``+inf``."""
    eroded = ndimage.minimum_filter(img, size=window, mode="nearest")
    eroded = np.where(np.isfinite(eroded), eroded, -np.inf)
    return np.asarray(ndimage.maximum_filter(eroded, size=window, mode="nearest"))


def _odd_window(metres: float, cell: float) -> int:
    w = max(1, round(metres / cell))
    return w + 1 - w % 2


def smooth_plane_preserving(elev: NDArray[np.float64]) -> NDArray[np.float64]:
    """3 x 3 mean filter that leaves planes unchanged, also at the raster's edges.

    The raster is padded by point reflection (``2 e[0] - e[1]``), so a sloped plane
    continues linearly past the border instead of flattening there.
    """
    if min(elev.shape) < 2:
        return elev.copy()
    padded = np.pad(elev, 1, mode="reflect", reflect_type="odd")
    return np.asarray(ndimage.uniform_filter(padded, size=3)[1:-1, 1:-1], dtype=np.float64)


def estimate_ground(
    cloud: PointCloud,
    *,
    cell_m: float,
    percentile: float,
    rank: int,
    window_m: float,
    tolerance_m: float,
    wide_tolerance_m: float,
    smooth: bool = True,
) -> GroundModel:
    """Estimate a DTM from an unclassified cloud.

    1. Per cell of ``cell_m``, the low point is the lower of the ``rank``-th lowest
       point and the ``percentile``-th percentile of z (robust to a few stray points
       below the ground, and independent of how many crown points lie above).
       Points classified as noise (ASPRS 7 and 18) are ignored.
    2. The low points form an image whose morphological opening with a square
       window of ``window_m`` metres removes bumps narrower than the window (cells
       that only hold crowns or trunks) while keeping planes and slopes. A cell is
       ground when its low point lies at most ``tolerance_m`` above that opening and
       at most ``wide_tolerance_m`` above the opening with a window twice as wide
       (which catches crowns at the edge of the cloud, where the first window
       holds no ground return).
    3. The accepted low points are TIN-interpolated over all cells (nearest outside
       their hull), which fills the cells without ground and, with ``smooth``,
       averaged over 3 x 3 cells with :func:`smooth_plane_preserving`.

    Parameters
    ----------
    cloud
        Points in metres, z up.
    cell_m
        Cell size in metres (about the spacing of ground returns, or of trunks in a
        TLS cloud whose ground was removed).
    percentile
        Percentile of z per cell, in [0, 100], see step 1.
    rank
        Rank (>= 1) of the low point in a dense cell, see step 1.
    window_m
        Opening window in metres: wider than the widest patch without ground
        returns (a crown, a cluster of trunks); on hilly ground, small enough that
        the terrain is about planar across it.
    tolerance_m
        Metres a low point may lie above the opened surface and still count as ground.
    wide_tolerance_m
        Metres a low point may lie above the opening with the doubled window.
    smooth
        Apply the plane-preserving 3 x 3 mean filter to the interpolated raster.

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(1)
    >>> xy = rng.uniform(0, 20, (4000, 2))
    >>> z = 0.3 * xy[:, 1] + np.where(rng.random(4000) < 0.5, 0.0, rng.uniform(2, 10, 4000))
    >>> g = estimate_ground(PointCloud(np.column_stack([xy, z])), cell_m=1.0, percentile=5.0,
    ...                     rank=3, window_m=8.0, tolerance_m=0.5, wide_tolerance_m=3.0)
    >>> abs(float(g.elevation_at([[10.0, 10.0]])[0]) - 3.0) < 0.2
    True
    """
    cell = _check_cell(cell_m)
    if not 0.0 <= float(percentile) <= 100.0:
        raise InvalidParameterError(f"ground percentile must be within 0..100, got {percentile}")
    if int(rank) < 1:
        raise InvalidParameterError(f"ground rank must be >= 1, got {rank}")
    if not np.isfinite(window_m) or window_m < cell:
        raise InvalidParameterError(
            f"ground window must be >= the ground cell ({cell} m), got {window_m} m"
        )
    for name, tol in (("tolerance", tolerance_m), ("wide tolerance", wide_tolerance_m)):
        if not np.isfinite(tol) or tol < 0:
            raise InvalidParameterError(f"ground {name} must be >= 0 metres, got {tol}")
    xyz = cloud.xyz
    if cloud.classification is not None:
        xyz = xyz[~np.isin(cloud.classification, NOISE_CLASSES)]
    if len(xyz) == 0:
        raise PointCloudError("cannot estimate the ground of an empty cloud")
    ox, oy, nx, ny = _lattice(cloud.xyz[:, :2], cell)
    ix = np.floor((xyz[:, 0] - ox) / cell + 0.5).astype(np.int64)
    iy = np.floor((xyz[:, 1] - oy) / cell + 0.5).astype(np.int64)
    cells, pick = _low_points(xyz, iy * nx + ix, percentile=float(percentile), rank=int(rank))
    low = np.full(ny * nx, np.inf)
    low[cells] = xyz[pick, 2]
    low_img = low.reshape(ny, nx)
    w = _odd_window(float(window_m), cell)
    accepted = np.isfinite(low_img)
    accepted &= low_img - _opening(low_img, w) <= float(tolerance_m)
    accepted &= low_img - _opening(low_img, 2 * w + 1) <= float(wide_tolerance_m)
    pick_of_cell = np.full(ny * nx, -1, dtype=np.int64)
    pick_of_cell[cells] = pick
    seeds = xyz[pick_of_cell[np.flatnonzero(accepted.ravel())]]
    elev = _interpolate(seeds, (ox, oy), (ny, nx), cell)
    if smooth:
        elev = smooth_plane_preserving(elev)
    return GroundModel(
        np.asarray(elev, np.float64),
        (ox, oy),
        cell,
        "estimated",
        len(seeds),
        seeds[:, :2].copy(),
        seeds[:, 2].copy(),
    )


def ground_model(
    cloud: PointCloud, *, method: GroundMethod, cell_m: float, **estimate: Any
) -> GroundModel | None:
    """The DTM that ``method`` asks for (``None`` for ``"none"``).

    Parameters
    ----------
    cloud
        Points in metres, z up.
    method
        ``"auto"``: :func:`ground_from_classified` when the cloud has at least 3
        points of class 2 or 9, else :func:`estimate_ground`; ``"classified"`` and
        ``"estimate"`` force one of them; ``"none"``: z already is the height
        above ground (a normalised cloud) and no DTM is built.
    cell_m
        The DTM's cell, metres.
    estimate
        The other keyword parameters of :func:`estimate_ground` (``percentile``,
        ``rank``, ``window_m``, ``tolerance_m``, ``wide_tolerance_m``; classified
        ground uses none of them).
    """
    if method == "none":
        return None
    if method == "classified" or (method == "auto" and has_ground_class(cloud)):
        return ground_from_classified(cloud, cell_m=cell_m)
    if method in ("auto", "estimate"):
        return estimate_ground(cloud, cell_m=cell_m, **estimate)
    raise InvalidParameterError(
        f"ground method must be auto, classified, estimate or none, got {method!r}"
    )


def height_above_ground(
    cloud: PointCloud, *, method: GroundMethod, **dtm: Any
) -> tuple[NDArray[np.float64], GroundModel | None]:
    """Height above ground in metres for every point, and the DTM it came from.

    ``method`` and the keyword parameters ``dtm`` are those of :func:`ground_model`.

    Returns
    -------
    heights, ground
        ``(N,)`` heights in metres and the :class:`GroundModel` (``None`` for ``"none"``).

    Examples
    --------
    >>> import numpy as np
    >>> xy = np.random.default_rng(2).uniform(0, 30, (3000, 2))
    >>> slope = np.column_stack([xy, 0.5 * xy[:, 0]])      # a 50 % slope, all ground
    >>> tree = np.array([[15.0, 15.0, 7.5 + 1.3]])          # a point 1.3 m above it
    >>> h, g = height_above_ground(PointCloud(np.vstack([slope, tree])), method="auto",
    ...     cell_m=1.0, percentile=5.0, rank=3, window_m=8.0, tolerance_m=0.5,
    ...     wide_tolerance_m=3.0)
    >>> round(float(h[-1]), 1), g.method
    (1.3, 'estimated')
    """
    ground = ground_model(cloud, method=method, **dtm)
    if ground is None:
        return np.array(cloud.xyz[:, 2], dtype=np.float64), None
    return ground.height_of(cloud.xyz), ground


#: Peak bytes per cell of :func:`ground_raster` (centres, elevations, distances).
RASTER_BYTES_PER_CELL = 64.0


def ground_raster(
    ground: GroundModel,
    extent: tuple[float, float, float, float],
    *,
    crs: str | None,
    support_m: float,
    cell_m: float | None = None,
    normalised: bool = False,
) -> GroundRaster:
    """The DTM as a :class:`~forestnav.maps.terrain.GroundRaster` over a map's extent.

    The raster has cells of ``cell_m`` (default: the DTM's cell), its lower-left
    corner one cell below and left of the extent's, and reaches at least one cell
    beyond its upper-right corner, so that every point of the extent lies between
    four cell centres. Each cell holds the DTM's elevation at its centre
    (:meth:`GroundModel.elevation_at`) and its *gap*, the distance from its
    centre to the nearest ground sample (:meth:`GroundModel.support_distance`).

    Inside the samples' convex hull (:attr:`GroundModel.hull`) every cell has an
    elevation, however far the nearest sample: the TIN spans the gap there, as
    lidR's ``rasterize_terrain(tin())`` and PDAL do, and the gap says how far it
    reached. Outside the hull the DTM is only extrapolated (local planes), so a
    cell is ``NaN`` when its centre is farther than ``support_m`` from every
    sample, or more than one DTM cell outside the DTM's own raster (a slope
    would otherwise be carried on as flat ground); an extrapolated cell keeps
    its elevation (heights of the points there, a figure) but has no gap
    (``NaN``): the error of extrapolated ground was measured to exceed the
    export's gap-widened margin (*Ground gaps* in
    :mod:`forestnav.export.altitude`), so no mission flies over it.

    The horizontal CRS, vertical datum and unit come from ``crs``
    (:func:`forestnav.maps.terrain.split_crs`; a cloud in a local frame gets metres
    and no datum); ``normalised`` marks the ground of a height-normalised cloud
    (:func:`normalised_check`).

    Examples
    --------
    >>> import numpy as np
    >>> xy = np.random.default_rng(0).uniform(0, 10, (800, 2))
    >>> c = PointCloud(np.column_stack([xy, 100 + 0.1 * xy[:, 0]]), np.full(800, 2))
    >>> r = ground_raster(ground_from_classified(c, cell_m=1.0), (0, 0, 10, 10),
    ...                   crs=None, support_m=3.0)
    >>> r.shape, round(float(r.elevation_at([[5.0, 5.0]])[0]), 3)
    ((12, 12), 100.5)
    >>> bool(np.nanmax(r.gap) < 3.0)
    True
    """

    cell = _check_cell(ground.cell_m if cell_m is None else cell_m)
    xmin, ymin, xmax, ymax = (float(v) for v in extent)
    cols_f = float(np.ceil((xmax - xmin) / cell - 1e-9)) + 2.0
    rows_f = float(np.ceil((ymax - ymin) / cell - 1e-9)) + 2.0
    check_allocation(
        cols_f * rows_f * RASTER_BYTES_PER_CELL,
        f"a ground raster of {cols_f:.6g} x {rows_f:.6g} cells of {cell:g} over the grid's "
        f"{xmax - xmin:.6g} x {ymax - ymin:.6g} (set by --cell or --grid)",
        hint="use a smaller grid (--cell, --grid or --bounds)",
    )
    cols, rows = max(int(cols_f), 1), max(int(rows_f), 1)
    ox, oy = xmin - cell, ymin - cell
    xs = ox + (np.arange(cols) + 0.5) * cell
    ys = oy + (rows - 0.5 - np.arange(rows)) * cell
    gx, gy = np.meshgrid(xs, ys)
    centres = np.column_stack([gx.ravel(), gy.ravel()])
    elev = ground.elevation_at(centres)
    gap = ground.support_distance(centres)
    inside = _inside_convex(ground.hull, xs, ys).ravel()
    elev[~inside & (gap > float(support_m))] = np.nan
    ny, nx = ground.elevation.shape
    lo = np.asarray(ground.origin) - 1.5 * ground.cell_m  # one DTM cell beyond its edge
    hi = np.asarray(ground.origin) + (np.array([nx, ny]) + 0.5) * ground.cell_m
    elev[((centres < lo) | (centres > hi)).any(axis=1)] = np.nan
    horizontal, datum, unit, factor = split_crs(crs)
    return GroundRaster(
        elev.reshape(rows, cols),
        cell,
        (ox, oy),
        crs=horizontal,
        vertical_datum=datum,
        vertical_unit=unit or "metre",
        to_metres=factor or 1.0,
        method=ground.method,
        # extrapolated ground has no gap: the TIN did not reach it (see the docstring)
        gap=np.where(inside & np.isfinite(gap), gap, np.nan).reshape(rows, cols),
        normalised=normalised,
    )


def _inside_convex(
    hull: NDArray[np.float64] | None, xs: NDArray[np.float64], ys: NDArray[np.float64]
) -> NDArray[np.bool_]:
    """``(len(ys), len(xs))``: which points of the lattice ``xs`` x ``ys`` lie in a convex polygon.

    A horizontal line crosses a convex polygon in one interval; it is found for
    every row from the polygon's edges (one vectorised pass per edge), and a
    point is inside when its x lies in its row's interval (boundary included,
    within a micrometre).
    """
    if hull is None:
        return np.zeros((len(ys), len(xs)), dtype=np.bool_)
    eps = 1e-6
    lo = np.full(len(ys), np.inf)
    hi = np.full(len(ys), -np.inf)
    for p, q in zip(hull, np.roll(hull, -1, axis=0), strict=True):
        y0, y1 = min(p[1], q[1]), max(p[1], q[1])
        rows = (ys >= y0 - eps) & (ys <= y1 + eps)
        if not rows.any():
            continue
        if q[1] == p[1]:
            x_lo, x_hi = min(p[0], q[0]), max(p[0], q[0])
            lo[rows] = np.minimum(lo[rows], x_lo)
            hi[rows] = np.maximum(hi[rows], x_hi)
            continue
        t = np.clip((ys[rows] - p[1]) / (q[1] - p[1]), 0.0, 1.0)
        x = p[0] + t * (q[0] - p[0])
        lo[rows] = np.minimum(lo[rows], x)
        hi[rows] = np.maximum(hi[rows], x)
    return np.asarray(
        (xs[None, :] >= lo[:, None] - eps) & (xs[None, :] <= hi[:, None] + eps), dtype=np.bool_
    )


def normalised_check(ground: GroundModel, *, to_metres: float = 1.0) -> NormalisedCheck:
    """Does a DTM's ground look like the flat zero of a height-normalised cloud?

    A cloud normalised against a DTM (lidR's ``normalize_height``, PDAL's
    ``filters.hag_*``) has its ground returns at that DTM's residuals: within a
    few decimetres of z = 0, and no relief. Real elevations lie far from 0
    (above a datum), and a scanner's local frame puts the ground below the
    scanner and with its relief. The test, on the z of the ground samples the
    DTM was built from (``seeds_z``, in metres with ``to_metres``): the 1st
    percentile at or above :data:`NORMALISED_LOW_M`, the 99th at or below
    :data:`NORMALISED_HIGH_M`, and the 99th minus the 1st at most
    :data:`NORMALISED_SPREAD_M`.

    On the shared clouds (1st / 99th percentile of the seeds, metres, with the
    default ground options): ``lidR_MixedConifer.laz`` 0.00 / 0.22,
    ``TreeLS_square.laz`` (estimated ground) 0.00 / 0.23,
    ``spanner_MLSSparseCloud.laz`` 0.18 / 0.49 (its normalising DTM was not its
    own class 2): normalised; ``lidR_Topography.laz`` 792.3 / 813.3,
    ``spanner_UAS_Clip.laz`` 2279.1 / 2286.2 and the TLS plot
    ``treeiso_LPine1_demo.laz`` (unclassified, estimated ground in the scanner's
    frame over 14 x 8 m) -1.08 / -0.13, a relief of 0.95 m: not. A real
    site this flat at z = 0 is taken as normalised too; that is safe, it only
    asks for a terrain model or ``--flat-ground`` at export.

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> xyz = np.column_stack([rng.uniform(0, 30, (2000, 2)), np.abs(rng.normal(0, 0.03, 2000))])
    >>> flat = PointCloud(xyz, np.full(2000, 2))
    >>> normalised_check(ground_from_classified(flat, cell_m=1.0)).normalised
    True
    """
    z = np.zeros(0) if ground.seeds_z is None else np.asarray(ground.seeds_z) * float(to_metres)
    return looks_normalised(z)
