"""From voxels to a 2D occupancy grid: projection, re-rasterisation, coverage, morphology.

The chain of the paper's section 2.4 (Fig. 4b-d): the band's occupied voxels are
projected onto the ground plane at the voxel size (:func:`project_voxels`, the
fine grid), then re-rasterised onto the target grid (:func:`rerasterize`) so that
no obstacle is lost: a target cell is occupied when *any* occupied fine cell
overlaps it. :func:`fit_frame` chooses the target grid (a cell size, or a shape
``W x H`` with the smallest square cell that fits the extent), and
:func:`coverage_mask` tells which of its cells were scanned at all; the others are
*unknown* and are treated as blocked.

All grids follow :class:`~forestnav.maps.GridMap`: row 0 is the top (north) row and
``origin`` is the world position of the lower-left corner, in metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage

from forestnav.errors import InvalidParameterError
from forestnav.limits import check_allocation, memory_limit
from forestnav.maps.grid import GridMap, dilate
from forestnav.pointcloud.voxel import VoxelGrid

__all__ = [
    "GridFrame",
    "close_obstacles",
    "coverage_mask",
    "fill_enclosed_holes",
    "fit_frame",
    "project_voxels",
    "rerasterize",
]

#: Tolerance, in target cells, below which a fine cell only touching a target cell
#: along an edge does not count as overlapping it.
_EDGE_EPS = 1e-6


@dataclass(frozen=True)
class GridFrame:
    """Where a grid lies: lower-left corner ``origin`` (m), square cells of ``resolution`` m.

    ``width`` columns by ``height`` rows, row 0 at the top, as in
    :class:`~forestnav.maps.GridMap`.
    """

    origin: tuple[float, float]
    resolution: float
    width: int
    height: int

    @property
    def shape(self) -> tuple[int, int]:
        """``(H, W)``."""
        return (self.height, self.width)

    def cell_centres(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """World x of every column ``(W,)`` and world y of every row ``(H,)``, in metres."""
        r = self.resolution
        xs = self.origin[0] + (np.arange(self.width, dtype=np.float64) + 0.5) * r
        ys = self.origin[1] + (self.height - 0.5 - np.arange(self.height, dtype=np.float64)) * r
        return np.asarray(xs, dtype=np.float64), np.asarray(ys, dtype=np.float64)


def fit_frame(
    extent: tuple[float, float, float, float],
    *,
    cell_m: float | None = None,
    shape: tuple[int, int] | None = None,
    align_m: float | None = None,
) -> GridFrame:
    """The grid over ``extent``, at a cell size or with a shape.

    Parameters
    ----------
    extent
        ``(xmin, ymin, xmax, ymax)`` in metres.
    cell_m
        Cell size in metres: the grid starts at the extent's lower-left corner
        (snapped down to a multiple of ``align_m`` when given) and has as many cells
        as it takes to cover the extent.
    shape
        ``(W, H)`` cells: square cells of the smallest size that fits the extent into
        ``W x H``, the grid centred on the extent; along the other axis the grid
        reaches beyond the extent.
    align_m
        With ``cell_m``: snap the origin to this lattice (the voxel size), so that
        fine cells nest exactly in target cells whose size is a multiple of it.

    Exactly one of ``cell_m`` and ``shape`` is given.

    Examples
    --------
    >>> f = fit_frame((0.0, 0.0, 17.0, 11.0), shape=(246, 200))
    >>> round(f.resolution, 4), f.width, f.height, round(f.origin[1], 3)
    (0.0691, 246, 200, -1.411)
    >>> fit_frame((0.13, 0.0, 2.0, 1.0), cell_m=0.5, align_m=0.25)
    GridFrame(origin=(0.0, 0.0), resolution=0.5, width=4, height=2)
    """
    if (cell_m is None) == (shape is None):
        raise InvalidParameterError("give either a cell size or a grid shape W x H, not both")
    xmin, ymin, xmax, ymax = (float(v) for v in extent)
    if shape is not None:
        w, h = (int(v) for v in shape)
        if w < 1 or h < 1:
            raise InvalidParameterError(f"grid shape must be at least 1x1 cells, got {w}x{h}")
        res = max(max(xmax - xmin, 0.0) / w, max(ymax - ymin, 0.0) / h)
        if res <= 0:
            raise InvalidParameterError(
                "the band's points span no area (a single x/y position); give a cell size"
            )
        ox = 0.5 * (xmin + xmax) - 0.5 * w * res
        oy = 0.5 * (ymin + ymax) - 0.5 * h * res
        return GridFrame((ox, oy), res, w, h)
    res = math.nan if cell_m is None else float(cell_m)
    if not math.isfinite(res) or res <= 0:
        raise InvalidParameterError(f"cell size must be > 0 metres, got {cell_m}")
    ox, oy = xmin, ymin
    if align_m is not None:
        ox = math.floor(xmin / align_m) * align_m
        oy = math.floor(ymin / align_m) * align_m
    w = max(1, math.ceil((xmax - ox) / res - 1e-9))
    h = max(1, math.ceil((ymax - oy) / res - 1e-9))
    return GridFrame((ox, oy), res, w, h)


def project_voxels(voxels: VoxelGrid, *, crs: str | None = None) -> GridMap:
    """Project occupied voxels onto the ground plane at the voxel size (the fine grid).

    A cell is occupied when any voxel of its column is. The grid covers the voxels'
    x/y extent; its cells coincide with the voxel columns.

    Parameters
    ----------
    voxels
        Occupied voxels (at least one).
    crs
        CRS of the x/y frame, stored in the returned map.
    """
    if len(voxels) == 0:
        raise InvalidParameterError("cannot project an empty voxel set")
    ij = voxels.indices[:, :2]
    lo = ij.min(axis=0)
    hi = ij.max(axis=0)
    w, h = (int(v) for v in hi - lo + 1)
    occ = np.zeros((h, w), dtype=bool)
    occ[h - 1 - (ij[:, 1] - lo[1]), ij[:, 0] - lo[0]] = True
    s = voxels.size
    origin = (voxels.origin[0] + int(lo[0]) * s, voxels.origin[1] + int(lo[1]) * s)
    return GridMap(occ, s, origin, crs)


def rerasterize(fine: GridMap, frame: GridFrame) -> NDArray[np.bool_]:
    """Re-rasterise ``fine`` onto ``frame`` without losing an obstacle.

    Every occupied fine cell marks every target cell its square overlaps (touching
    along an edge does not count), so each point of an obstacle of the fine grid
    lies in an occupied target cell: obstacles keep their position and can only
    grow, by less than one target cell per side. Fine cells outside the frame are
    dropped.

    Parameters
    ----------
    fine
        The source grid (any resolution and origin).
    frame
        The target grid.

    Returns
    -------
    numpy.ndarray
        ``(H, W)`` boolean occupancy of the target grid.

    Examples
    --------
    >>> import numpy as np
    >>> fine = GridMap(np.eye(4, dtype=bool)[::-1], 0.25, (0.0, 0.0))
    >>> rerasterize(fine, GridFrame((0.0, 0.0), 0.5, 2, 2)).astype(int).tolist()
    [[0, 1], [1, 0]]
    """
    rows, cols = np.nonzero(fine.occupancy)
    out = np.zeros(frame.shape, dtype=bool)
    if len(rows) == 0:
        return out
    f = fine.resolution
    r = frame.resolution
    x0 = fine.origin[0] + cols * f
    y0 = fine.origin[1] + (fine.height - 1 - rows) * f
    c0 = np.floor((x0 - frame.origin[0]) / r + _EDGE_EPS).astype(np.int64)
    c1 = np.ceil((x0 + f - frame.origin[0]) / r - _EDGE_EPS).astype(np.int64) - 1
    b0 = np.floor((y0 - frame.origin[1]) / r + _EDGE_EPS).astype(np.int64)
    b1 = np.ceil((y0 + f - frame.origin[1]) / r - _EDGE_EPS).astype(np.int64) - 1
    c0 = np.maximum(c0, 0)
    b0 = np.maximum(b0, 0)
    c1 = np.minimum(c1, frame.width - 1)
    b1 = np.minimum(b1, frame.height - 1)
    inside = (c0 <= c1) & (b0 <= b1)
    c0, c1, b0, b1 = c0[inside], c1[inside], b0[inside], b1[inside]
    if len(c0) == 0:
        return out
    # A fine cell spans at most ceil(f / r) + 1 target cells per axis: paint the
    # spans by offset, one vectorised assignment per offset pair.
    for dx in range(int((c1 - c0).max()) + 1):
        for dy in range(int((b1 - b0).max()) + 1):
            sel = (c0 + dx <= c1) & (b0 + dy <= b1)
            out[frame.height - 1 - (b0[sel] + dy), c0[sel] + dx] = True
    return out


def coverage_mask(xy: ArrayLike, frame: GridFrame, *, cell_m: float) -> NDArray[np.bool_]:
    """Which cells of ``frame`` lie inside the scanned footprint of a cloud.

    The footprint is the set of square coverage cells of ``cell_m`` metres (laid from
    the frame's origin) that hold at least one point, with enclosed gaps filled (a
    lake or an occlusion shadow inside the plot is scanned ground). A frame cell is
    scanned when its centre lies in the footprint. Coverage cells are never
    smaller than the frame's cells (a frame of 2 m cells is covered at 2 m), so
    the footprint never needs more cells than the frame.

    Parameters
    ----------
    xy
        ``(N, 2)`` or ``(N, 3)`` coordinates in metres of all the cloud's points.
    frame
        The grid to mark.
    cell_m
        Coverage cell size in metres (> 0): about the largest gap between
        neighbouring returns that should still count as scanned.

    Returns
    -------
    numpy.ndarray
        ``(H, W)`` boolean, ``True`` where scanned.
    """
    c = float(cell_m)
    if not math.isfinite(c) or c <= 0:
        raise InvalidParameterError(f"coverage cell size must be > 0 metres, got {cell_m}")
    c = max(c, frame.resolution)
    p = np.asarray(xy, dtype=np.float64)
    nx = max(1, math.ceil(frame.width * frame.resolution / c))
    ny = max(1, math.ceil(frame.height * frame.resolution / c))
    fx = (p[:, 0] - frame.origin[0]) / c
    fy = (p[:, 1] - frame.origin[1]) / c
    ok = (fx >= 0) & (fx < nx) & (fy >= 0) & (fy < ny)
    ix = np.floor(fx[ok]).astype(np.int64)
    iy = np.floor(fy[ok]).astype(np.int64)
    hit = np.zeros(ny * nx, dtype=bool)
    hit[iy * nx + ix] = True
    covered = ndimage.binary_fill_holes(hit.reshape(ny, nx))
    xs, ys = frame.cell_centres()
    jx = np.clip(np.floor((xs - frame.origin[0]) / c).astype(np.int64), 0, nx - 1)
    jy = np.clip(np.floor((ys - frame.origin[1]) / c).astype(np.int64), 0, ny - 1)
    return np.asarray(covered[jy[:, None], jx[None, :]], dtype=bool)


def close_obstacles(occupancy: ArrayLike, radius_cells: int) -> NDArray[np.bool_]:
    """Morphological closing (dilation then erosion) with a disk of ``radius_cells + 0.5``.

    Joins obstacle fragments up to ``2 * radius_cells`` cells apart (the sparse
    returns of an ALS crown, the gaps in a TLS trunk ring) without growing obstacles
    elsewhere. The disk of radius ``n + 0.5`` cells is the ``3 x 3`` square for
    ``n = 1`` and round for larger ``n``. The map is padded with free cells first, so
    obstacles at the border are not eroded.

    Parameters
    ----------
    occupancy
        ``(H, W)`` boolean obstacles.
    radius_cells
        Closing radius ``n`` in cells (>= 0; 0 returns a copy).

    Examples
    --------
    >>> import numpy as np
    >>> dotted = np.zeros((3, 7), bool)
    >>> dotted[1, ::2] = True
    >>> close_obstacles(dotted, 1)[1].astype(int).tolist()
    [1, 1, 1, 1, 1, 1, 1]
    """
    occ = np.asarray(occupancy, dtype=bool)
    n = int(radius_cells)
    if n < 0:
        raise InvalidParameterError(f"closing radius must be >= 0 cells, got {radius_cells}")
    if n == 0:
        return occ.copy()

    h, w = occ.shape
    padded_cells = (h + 2.0 * (n + 1)) * (w + 2.0 * (n + 1))
    check_allocation(
        padded_cells * CLOSING_BYTES_PER_CELL,
        f"a closing of {n} cells on a {w}x{h} grid (--closing {n}), padded by the radius",
        hint=f"use --closing {_largest_closing(h, w)} or less",
    )
    padded = np.pad(occ, n + 1, constant_values=False)
    # dilation then erosion (the dilation of the complement) with the same disk;
    # :func:`~forestnav.maps.grid.dilate` switches to a distance transform for large
    # radii, so the cost does not grow with the radius
    grown = dilate(padded, n + 0.5)
    closed = ~dilate(~grown, n + 0.5)
    return np.asarray(closed[n + 1 : -(n + 1), n + 1 : -(n + 1)] | occ)


#: Peak bytes per cell of the padded grid in :func:`close_obstacles` (two
#: distance transforms: float64 distances, int32 feature indices, temporaries).
CLOSING_BYTES_PER_CELL = 48.0


def _largest_closing(h: int, w: int) -> int:
    """The largest closing radius whose padded grid fits the memory limit."""

    cells = memory_limit() / CLOSING_BYTES_PER_CELL
    # (h + 2n + 2)(w + 2n + 2) <= cells, solved for n
    a, b, c = 4.0, 2.0 * (h + w + 4), (h + 2.0) * (w + 2.0) - cells
    if c > 0:
        return 0
    return max(0, int((-b + math.sqrt(b * b - 4 * a * c)) / (2 * a)))


def fill_enclosed_holes(
    occupancy: ArrayLike, max_area_cells: int, *, blocked: ArrayLike | None = None
) -> NDArray[np.bool_]:
    """Fill free pockets of at most ``max_area_cells`` cells enclosed by obstacles.

    A TLS scan sees a trunk as a ring of returns; the ring's inside is trunk, not
    free space. A pocket is a 4-connected component of free cells that does not
    touch the map border; ``blocked`` cells (unknown) count as enclosing, not free.

    Parameters
    ----------
    occupancy
        ``(H, W)`` boolean obstacles.
    max_area_cells
        Largest pocket, in cells, that is filled (0 returns a copy).
    blocked
        Optional ``(H, W)`` boolean cells that are neither free nor filled.
    """
    occ = np.asarray(occupancy, dtype=bool)
    limit = int(max_area_cells)
    if limit <= 0:
        return occ.copy()
    wall = occ if blocked is None else occ | np.asarray(blocked, dtype=bool)
    labels, n = ndimage.label(~wall)
    if n == 0:
        return occ.copy()
    area = np.bincount(labels.ravel(), minlength=n + 1)
    border = np.unique(np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]]))
    small = area <= limit
    small[0] = False
    small[border] = False
    return np.asarray(occ | small[labels])
