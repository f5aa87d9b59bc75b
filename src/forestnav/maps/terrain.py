"""The ground under a map: :class:`GroundRaster`, a terrain elevation raster in the map's frame.

A map built from a point cloud is planned in a band of heights *above ground*;
flying it needs the ground elevation along the path, so that the altitude
follows the terrain instead of a constant height above take-off.
:class:`GroundRaster` carries that elevation beside the
:class:`~forestnav.maps.grid.GridMap` (``GridMap.ground``).

Frame
-----
The raster follows :class:`~forestnav.maps.grid.GridMap`: ``elevation[0]`` is the
top (north) row, ``origin`` is the world ``(X, Y)`` of the raster's lower-left
corner, cells are squares of ``resolution``, all in the map's horizontal units
(the units of its CRS: metres, or feet for a CRS in feet). Cell ``(row, col)``
has its centre at::

    X = origin_x + (col + 0.5) * resolution
    Y = origin_y + (rows - 0.5 - row) * resolution

Elevations are in ``vertical_unit`` (``to_metres`` converts them) above the
``vertical_datum`` when it is known (the vertical part of a compound CRS, such as
``EPSG:5703`` NAVD88 height); ``NaN`` marks cells without ground support.

Gap
---
Beside the elevations a raster built from a cloud keeps ``gap``: for every cell,
the distance in the map's horizontal units from its centre to the nearest
ground sample the DTM was interpolated from (:mod:`forestnav.pointcloud.ground`).
The ground at a point is the bilinear blend of the four cell centres around it,
so the gap *at a point* is the largest gap of the cells that blend carries
weight on (:meth:`GroundRaster.gap_at`): the farthest any of those elevations is
from a measurement. The export widens its vertical margin with it and refuses
ground whose gap is too large (:mod:`forestnav.export.altitude`);
:meth:`GroundRaster.usable_cells` tells a planner which map cells it may fly.
A raster without ``gap`` (a map written before gaps were recorded) has unknown
gaps.

File format
-----------
An ESRI ASCII grid (``.asc``: ``ncols``, ``nrows``, ``xllcorner``,
``yllcorner``, ``cellsize``, ``NODATA_value`` and the rows from north to south)
with the horizontal CRS as WKT in a ``.prj`` file of the same stem. It was chosen
over a binary ``.npy`` because GDAL, QGIS, ArcGIS and rasterio read it as they
are, it needs no dependency to write, and it is readable text beside a ROS map
that is text too. Its header cannot hold the vertical datum and unit, so the map
YAML's ``ground_model`` key names the file and keeps them (see
:func:`ground_yaml`). Values are written with 4 decimals (0.1 mm in metres),
no-data as ``-9999``. The gap is a second grid of the same shape,
``<stem>.ground.gap.asc``, named by the entry's ``gap_file``.

DTM files
---------
:func:`read_dtm` reads a terrain model made elsewhere (an ESRI ASCII grid with
its ``.prj``, or a GeoTIFF with its GeoKeys) and :func:`dtm_on_map` resamples it
onto a map's frame, reprojecting with pyproj when its CRS differs from the
map's, so that it can stand in for the map's own ground
(``forestnav plan --ground-model``).
"""

from __future__ import annotations

import functools
import hashlib
import io
import math
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any, Protocol

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray

from forestnav.errors import InvalidParameterError, MapFormatError
from forestnav.fileio import OutputSet
from forestnav.limits import check_allocation
from forestnav.maps.formats._read import _beside, _read_bytes, _short

__all__ = [
    "NODATA",
    "READER_MIN_WEIGHT",
    "GroundRaster",
    "bilinear",
    "dtm_on_map",
    "elevations",
    "ground_files",
    "ground_from_yaml",
    "ground_yaml",
    "horizontal_unit",
    "read_dtm",
    "read_esri_ascii",
    "split_crs",
    "stage_ground",
    "stencil_max",
    "stencil_maxima",
    "write_esri_ascii",
]

#: No-data value of the ESRI ASCII grids written here.
NODATA = -9999.0

#: Decimals of the elevations written to an ESRI ASCII grid.
_DECIMALS = 4


#: The blend weight at or below which a reader of a mission lets a ground cell not
#: count (:attr:`GroundRaster.min_weight`, ``forestnav verify``): a point on a centre
#: line, where the writer counted only the cells of one side, comes back from a file
#: a rounding away from it, where the other side's cells weigh about 1e-7.
READER_MIN_WEIGHT = 1e-3


@nb.njit(cache=True, inline="always")
def _stencil(e: NDArray[np.float64], fx: float, fy: float, take_max: bool, min_w: float) -> float:
    """The four cell centres around ``(fx, fy)``: their bilinear blend, or (``take_max``)
    the largest of those that count (see :func:`bilinear`). A corner counts when its
    weight is above ``min_w``; a ``NaN`` corner lighter than that is left out of the
    blend, the others' weights scaled to 1."""
    rows, cols = e.shape
    if not (-0.5 <= fx <= cols - 0.5 and -0.5 <= fy <= rows - 0.5):  # NaN fails too
        return math.nan
    fx = min(max(fx, 0.0), cols - 1.0)
    fy = min(max(fy, 0.0), rows - 1.0)
    i0 = min(int(math.floor(fx)), max(cols - 2, 0))
    j0 = min(int(math.floor(fy)), max(rows - 2, 0))
    tx = fx - i0
    ty = fy - j0
    i1 = min(i0 + 1, cols - 1)
    j1 = min(j0 + 1, rows - 1)
    out = -math.inf if take_max else 0.0
    total = 0.0
    skipped = False
    for v, w in (
        (e[j0, i0], (1 - tx) * (1 - ty)),
        (e[j0, i1], tx * (1 - ty)),
        (e[j1, i0], (1 - tx) * ty),
        (e[j1, i1], tx * ty),
    ):
        # a NaN corner with zero weight (a point on a centre line) does not count
        if w > 0:
            if math.isnan(v):
                if w > min_w:
                    return math.nan
                skipped = True
            elif take_max:
                if w > min_w:
                    out = max(out, v)
            else:
                out += v * w
                total += w
    if skipped and not take_max:
        out /= total
    return out


@nb.njit(cache=True)
def bilinear(e: NDArray[np.float64], fx: float, fy: float) -> float:
    """The one interpolation of the ground: ``e`` (row 0 at the bottom) at ``(fx, fy)``.

    ``fx``, ``fy`` are the continuous column and row of the point, 0 at the first
    cell centre (:meth:`GroundRaster.lattice`). Bilinear between the four centres
    around the point; within the outer half cell the coordinate is clamped to
    the outermost centres. ``NaN`` outside ``[-0.5, n - 0.5]`` and wherever a
    corner with a weight above 0 is ``NaN``. Compiled, so that the waypoint
    thinning reads the ground exactly as :meth:`GroundRaster.elevation_at` does.
    """
    return _stencil(e, fx, fy, False, 0.0)


@nb.njit(cache=True)
def stencil_max(g: NDArray[np.float64], fx: float, fy: float) -> float:
    """The largest ``g`` among the cells :func:`bilinear` weighs at ``(fx, fy)``.

    The same stencil as :func:`bilinear` (the four centres around the point, a
    corner counted only when its weight is above 0, the outer half cell clamped);
    ``NaN`` where :func:`bilinear` of an array with the same ``NaN`` cells is.
    """
    return _stencil(g, fx, fy, True, 0.0)


_F64 = NDArray[np.float64]


@nb.njit(cache=True)
def _at_every(e: _F64, fx: _F64, fy: _F64, take_max: bool, min_w: float) -> _F64:
    out = np.empty(fx.shape[0])
    for k in range(fx.shape[0]):
        out[k] = _stencil(e, fx[k], fy[k], take_max, min_w)
    return out


def elevations(e: _F64, fx: _F64, fy: _F64, min_weight: float = 0.0) -> _F64:
    """:func:`bilinear` at every ``(fx[k], fy[k])`` (``min_weight``: see :func:`_stencil`)."""
    return _at_every(e, fx, fy, False, float(min_weight))


def stencil_maxima(g: _F64, fx: _F64, fy: _F64, min_weight: float = 0.0) -> _F64:
    """:func:`stencil_max` at every ``(fx[k], fy[k])`` (``min_weight``: see :func:`_stencil`)."""
    return _at_every(g, fx, fy, True, float(min_weight))


class _Frame(Protocol):
    """The frame of a map (a :class:`~forestnav.maps.grid.GridMap`; the ground sits below it)."""

    @property
    def shape(self) -> tuple[int, int]: ...
    @property
    def width(self) -> int: ...
    @property
    def height(self) -> int: ...
    @property
    def resolution(self) -> float: ...
    @property
    def origin(self) -> tuple[float, float]: ...
    @property
    def crs(self) -> str | None: ...
    def cell_to_world(self, cells: ArrayLike) -> NDArray[np.float64]: ...


@dataclass(frozen=True, eq=False)
class GroundRaster:
    """Ground elevation on a regular raster, aligned with a map's frame.

    Parameters
    ----------
    elevation
        ``(rows, cols)`` float64 ground elevation in ``vertical_unit``; row 0 is the
        north (top) row, as in :class:`~forestnav.maps.grid.GridMap`; ``NaN`` where
        there is no data. Stored as a read-only copy.
    resolution
        Cell size in the map's horizontal units (those of ``GridMap.resolution``).
    origin
        World ``(X, Y)`` of the raster's lower-left corner, in the map's frame.
    crs
        Horizontal CRS of ``origin`` (as ``GridMap.crs``), or ``None`` for a local frame.
    vertical_datum
        The vertical reference of the elevations (``"EPSG:5703"``, or a vertical
        CRS's name), or ``None`` when unknown (heights above an ellipsoid, a local
        datum or a scanner's frame).
    vertical_unit
        Unit of ``elevation`` (``"metre"``, ``"US survey foot"``, ...).
    to_metres
        Metres per ``vertical_unit`` (1.0 for metres, 1200/3937 for US survey feet).
    method
        How the ground was obtained (``"classified"``, ``"estimated"``, ``"dtm"``),
        for reports.
    gap
        ``(rows, cols)`` distance from every cell centre to the nearest ground
        sample, in the map's horizontal units (``NaN``: unknown for that cell), or
        ``None`` when the gaps are not known at all (see the module docstring).
        Stored as a read-only copy.
    normalised
        True when the ground is flat only because the cloud was height-normalised
        (its z were heights above ground): the raster then says nothing of the
        terrain (:func:`forestnav.pointcloud.ground.normalised_check`).
    min_weight
        The blend weight at or below which a cell does not count for
        :meth:`elevation_at`'s no-data test and for :meth:`gap_at` (0: every cell
        with a weight above 0, as a mission's writer judges it). ``forestnav
        verify``, a reader of mission files, takes :data:`READER_MIN_WEIGHT`, so
        that a point a rounding away from a cells' centre line counts the cells
        the writer counted on the line; the writer's check is thus never the
        more lenient one.

    Examples
    --------
    >>> import numpy as np
    >>> g = GroundRaster(np.array([[2.0, 3.0], [0.0, 1.0]]), resolution=1.0, origin=(0.0, 0.0))
    >>> g.elevation_at([[1.0, 1.0], [0.5, 0.5], [5.0, 5.0]]).tolist()
    [1.5, 0.0, nan]
    """

    elevation: NDArray[np.float64]
    resolution: float
    origin: tuple[float, float]
    crs: str | None = None
    vertical_datum: str | None = None
    vertical_unit: str = "metre"
    to_metres: float = 1.0
    method: str = ""
    gap: NDArray[np.float64] | None = None
    normalised: bool = False
    min_weight: float = 0.0

    def __post_init__(self) -> None:
        e = np.array(self.elevation, dtype=np.float64, copy=True, order="C")
        if e.ndim != 2 or e.shape[0] < 1 or e.shape[1] < 1:
            raise MapFormatError(f"ground elevation must be a non-empty 2D array, got {e.shape}")
        if np.isinf(e).any():
            raise MapFormatError("ground elevation must be finite or NaN (no data), not infinite")
        e.setflags(write=False)
        if self.gap is not None:
            gap = np.array(self.gap, dtype=np.float64, copy=True, order="C")
            if gap.shape != e.shape:
                raise MapFormatError(
                    f"ground gap raster shape {gap.shape} differs from the elevation's {e.shape}"
                )
            if np.isinf(gap).any() or (gap < 0).any():
                raise MapFormatError("ground gaps must be finite distances >= 0 or NaN (unknown)")
            gap.setflags(write=False)
            object.__setattr__(self, "gap", gap)
        object.__setattr__(self, "normalised", bool(self.normalised))
        w = float(self.min_weight)
        if not 0.0 <= w < 0.25:  # each point has a corner of weight >= 1/4; NaN fails too
            raise MapFormatError(f"ground min_weight must be in [0, 0.25), got {self.min_weight}")
        object.__setattr__(self, "min_weight", w)
        res = float(self.resolution)
        if not math.isfinite(res) or res <= 0:
            raise MapFormatError(f"ground resolution must be > 0, got {self.resolution}")
        ox, oy = (float(v) for v in self.origin)
        if not (math.isfinite(ox) and math.isfinite(oy)):
            raise MapFormatError(f"ground origin must be finite, got {self.origin}")
        f = float(self.to_metres)
        if not math.isfinite(f) or f <= 0:
            raise MapFormatError(f"ground to_metres must be > 0, got {self.to_metres}")
        object.__setattr__(self, "elevation", e)
        object.__setattr__(self, "resolution", res)
        object.__setattr__(self, "origin", (ox, oy))
        object.__setattr__(self, "to_metres", f)

    # ------------------------------------------------------------------ shape
    @property
    def shape(self) -> tuple[int, int]:
        """``(rows, cols)``."""
        return (int(self.elevation.shape[0]), int(self.elevation.shape[1]))

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """``(xmin, ymin, xmax, ymax)`` of the raster in the map's frame."""
        rows, cols = self.shape
        ox, oy = self.origin
        return (ox, oy, ox + cols * self.resolution, oy + rows * self.resolution)

    @property
    def coverage(self) -> float:
        """Fraction of cells with data."""
        return float(np.isfinite(self.elevation).mean())

    def cell_centres(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """World X of every column ``(cols,)`` and world Y of every row ``(rows,)``."""
        rows, cols = self.shape
        r = self.resolution
        xs = self.origin[0] + (np.arange(cols) + 0.5) * r
        ys = self.origin[1] + (rows - 0.5 - np.arange(rows)) * r
        return np.asarray(xs, np.float64), np.asarray(ys, np.float64)

    # --------------------------------------------------------------- queries
    def elevation_at(self, xy_world: ArrayLike) -> NDArray[np.float64]:
        """Ground elevation (in ``vertical_unit``) at world points ``(N, 2)``.

        Bilinear interpolation between the four cell centres around each point.
        Within the outer half cell of the raster (between the outermost centres
        and its edge) the coordinate is clamped to the outermost centres, so the
        edge values hold there. ``NaN`` outside the raster, and wherever a cell
        that the interpolation weighs is ``NaN`` (no data near the point: no
        value is invented across a gap).

        Parameters
        ----------
        xy_world
            ``(N, 2)`` (or ``(2,)``) world coordinates in the map's frame.

        Returns
        -------
        numpy.ndarray
            ``(N,)`` elevations.
        """
        pts = np.asarray(xy_world, dtype=np.float64).reshape(-1, 2)
        fx, fy = self.lattice(pts)
        return elevations(self.bottom_up, fx, fy, self.min_weight)

    def lattice(self, xy_world: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Continuous ``(column, row from the bottom)`` of world points, 0 at the first centre.

        The coordinates :func:`bilinear` reads :attr:`bottom_up` at.
        """
        pts = np.asarray(xy_world, dtype=np.float64).reshape(-1, 2)
        r = self.resolution
        fx = (pts[:, 0] - self.origin[0]) / r - 0.5
        fy = (pts[:, 1] - self.origin[1]) / r - 0.5
        return np.asarray(fx, np.float64), np.asarray(fy, np.float64)

    def __getstate__(self) -> dict[str, Any]:
        """The fields, without the arrays cached from them (rebuilt on first use: a
        map sent to a worker need not carry two more copies of its ground)."""
        state = dict(self.__dict__)
        for cached in ("bottom_up", "_gap_bottom_up"):
            state.pop(cached, None)
        return state

    @functools.cached_property
    def bottom_up(self) -> NDArray[np.float64]:
        """``elevation`` with row 0 at the bottom (south), C-contiguous, read-only."""
        e = np.ascontiguousarray(self.elevation[::-1])
        e.setflags(write=False)
        return e

    @functools.cached_property
    def _gap_bottom_up(self) -> NDArray[np.float64]:
        """The gap where there is ground (``inf`` where unknown), ``NaN`` where there is none."""
        finite = np.isfinite(self.elevation)
        if self.gap is None:
            g = np.where(finite, np.inf, np.nan)
        else:
            g = np.where(finite, np.where(np.isnan(self.gap), np.inf, self.gap), np.nan)
        out = np.ascontiguousarray(g[::-1], dtype=np.float64)
        out.setflags(write=False)
        return out

    def gap_at(self, xy_world: ArrayLike) -> NDArray[np.float64]:
        """The gap at world points ``(N, 2)``: the largest of the cells the ground there blends.

        :meth:`elevation_at` at a point is a blend of up to four cell centres;
        this is the largest gap among the cells with a weight above 0
        (:func:`stencil_max`), in the map's horizontal units. ``NaN`` exactly
        where :meth:`elevation_at` is ``NaN``; ``inf`` where the gap is not
        known (no ``gap`` raster, or a ``NaN`` cell in it).

        Examples
        --------
        >>> import numpy as np
        >>> g = GroundRaster(np.zeros((2, 2)), 1.0, (0.0, 0.0),
        ...                  gap=np.array([[0.0, 3.0], [1.0, 2.0]]))
        >>> g.gap_at([[0.5, 0.5], [1.0, 1.0], [1.5, 1.0]]).tolist()
        [1.0, 3.0, 3.0]
        """
        pts = np.asarray(xy_world, dtype=np.float64).reshape(-1, 2)
        fx, fy = self.lattice(pts)
        return stencil_maxima(self._gap_bottom_up, fx, fy, self.min_weight)

    def usable(self, max_gap: float) -> NDArray[np.bool_]:
        """``(rows, cols)``: cells with an elevation and a gap of at most ``max_gap``.

        With unknown gaps (``gap`` is ``None``) every cell with an elevation
        counts; a ``NaN`` cell of ``gap`` never does.
        """
        ok = np.isfinite(self.elevation)
        if self.gap is not None:
            ok &= self.gap <= float(max_gap)  # NaN (unknown) compares False
        return np.asarray(ok, dtype=np.bool_)

    def usable_cells(self, grid: _Frame, max_gap: float) -> NDArray[np.bool_]:
        """``(H, W)`` cells of ``grid`` over whose whole square the ground is usable.

        A map cell is usable when :meth:`elevation_at` has a value and
        :meth:`gap_at` is at most ``max_gap`` at *every* point of its closed
        square. The ground at a point blends the four raster centres around it
        (those with a weight above 0), so over the square's lattice interval
        ``[a, b]`` (:meth:`lattice` of its edges, clamped to the outer centres as
        :func:`bilinear` clamps) the raster columns ``floor(a) .. ceil(b)`` are
        blended somewhere, and likewise the rows; the cell is usable exactly
        when every raster cell of that rectangle is :meth:`usable` and the
        square lies on the raster. Counted with a summed-area table, so the
        cost is one pass over each grid.

        Parameters
        ----------
        grid
            A map in the raster's frame (its ``GridMap.ground``): anything with
            ``shape``, ``resolution`` and ``origin``.
        max_gap
            Largest usable gap, in the map's horizontal units.

        Examples
        --------
        >>> import numpy as np
        >>> e = np.zeros((4, 4)); e[0, 3] = np.nan              # one raster cell without data
        >>> g = GroundRaster(e, 1.0, (-1.0, -1.0), gap=np.zeros((4, 4)))
        >>> from forestnav.maps.grid import GridMap
        >>> g.usable_cells(GridMap(np.zeros((2, 2), bool)), max_gap=1.0).astype(int).tolist()
        [[1, 0], [1, 1]]
        """
        rows, cols = self.shape
        ok = self.usable(max_gap)[::-1]  # row 0 at the bottom, as the lattice counts rows
        bad = np.zeros((rows + 1, cols + 1), dtype=np.int64)
        bad[1:, 1:] = np.cumsum(np.cumsum(~ok, axis=0), axis=1)
        h, w = grid.shape
        xs = grid.origin[0] + np.arange(w + 1, dtype=np.float64) * grid.resolution
        ys = grid.origin[1] + np.arange(h + 1, dtype=np.float64) * grid.resolution
        fx, _ = self.lattice(np.column_stack([xs, np.full(w + 1, self.origin[1])]))
        _, fy = self.lattice(np.column_stack([np.full(h + 1, self.origin[0]), ys]))
        c0, c1, col_on = _blended(fx[:-1], fx[1:], cols)
        r0, r1, row_on = _blended(fy[:-1], fy[1:], rows)
        # grid row y (from the top) spans the lattice rows of world band h - 1 - y
        r0, r1, row_on = r0[::-1], r1[::-1], row_on[::-1]
        count = (
            bad[r1[:, None] + 1, c1[None, :] + 1]
            - bad[r0[:, None], c1[None, :] + 1]
            - bad[r1[:, None] + 1, c0[None, :]]
            + bad[r0[:, None], c0[None, :]]
        )
        return np.asarray((count == 0) & row_on[:, None] & col_on[None, :], dtype=np.bool_)

    def sample_along(
        self, segment_world: ArrayLike, spacing: float, *, breaks: bool = False
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """The ground along a polyline, sampled at most ``spacing`` apart.

        Every vertex is a sample, and each leg gets ``ceil(length / spacing) - 1``
        evenly spaced samples between its ends, so no stretch of a leg longer than
        ``spacing`` goes unchecked. Use a spacing of at most ``resolution`` to see
        every ground cell a leg crosses.

        With ``breaks``, every point where a leg crosses a line through the cell
        centres (a column's or a row's) is a sample too. The bilinear surface
        can bend only there: between two consecutive samples it is then one
        smooth quadratic along the leg (linear along a leg parallel to an axis),
        so the samples see its ridges and valleys wherever they lie.

        Parameters
        ----------
        segment_world
            ``(K, 2)`` world points (``K >= 1``; two for one leg).
        spacing
            Largest distance between samples, in the map's horizontal units (> 0).
        breaks
            Also sample where the legs cross the lines through the cell centres.

        Returns
        -------
        distance, xy, elevation
            ``(S,)`` distance of each sample along the polyline from its first
            point, ``(S, 2)`` sample positions and ``(S,)`` elevations
            (:meth:`elevation_at`, ``NaN`` without data).

        Examples
        --------
        >>> import numpy as np
        >>> g = GroundRaster(np.tile(np.arange(4.0), (2, 1)), 1.0, (0.0, 0.0))
        >>> d, xy, z = g.sample_along([[0.5, 1.0], [3.5, 1.0]], spacing=1.0)
        >>> d.tolist(), z.tolist()
        ([0.0, 1.0, 2.0, 3.0], [0.0, 1.0, 2.0, 3.0])
        """
        pts = np.asarray(segment_world, dtype=np.float64).reshape(-1, 2)
        step = float(spacing)
        if not math.isfinite(step) or step <= 0:
            raise InvalidParameterError(f"sample spacing must be > 0, got {spacing}")
        if len(pts) == 0:
            raise InvalidParameterError("a polyline needs at least one point")
        if not np.isfinite(pts).all():
            raise InvalidParameterError("polyline points must be finite")
        legs = np.hypot(*np.diff(pts, axis=0).T) if len(pts) > 1 else np.zeros(0)
        parts = np.maximum(np.ceil(legs / step - 1e-9), 1).astype(np.int64)
        fx, fy = self.lattice(pts)
        lines = np.zeros(len(legs))
        if breaks and len(legs):
            lines = np.abs(np.diff(fx)) + np.abs(np.diff(fy)) + 2

        check_allocation(
            float(parts.sum() + lines.sum() + 1) * 48.0,
            f"sampling {float(legs.sum()):.6g} units of path every {step:g}",
            hint="use a larger spacing",
        )
        xy = [pts[:1]]
        dist = [np.zeros(1)]
        start = 0.0
        for k in range(len(legs)):
            t = np.arange(1, parts[k] + 1, dtype=np.float64) / parts[k]
            if breaks:
                t = np.union1d(t, _crossings(fx[k], fx[k + 1], fy[k], fy[k + 1]))
                t = t[np.r_[True, np.diff(t) > 1e-12]]  # a crossing on an even sample
            xy.append(pts[k] + t[:, None] * (pts[k + 1] - pts[k]))
            dist.append(start + t * legs[k])
            start += float(legs[k])
        sxy = np.concatenate(xy)
        return np.concatenate(dist), sxy, self.elevation_at(sxy)

    def max_along(self, segment_world: ArrayLike, spacing: float | None = None) -> float:
        """Highest ground (``vertical_unit``) along a polyline; ``NaN`` if any sample has no data.

        ``spacing`` defaults to half a cell. A leg over cells without data cannot be
        cleared, so the answer is ``NaN`` rather than the maximum of the rest.
        """
        step = 0.5 * self.resolution if spacing is None else spacing
        _, _, z = self.sample_along(segment_world, step)
        return float("nan") if np.isnan(z).any() else float(z.max())

    def in_metres(self) -> NDArray[np.float64]:
        """``elevation * to_metres``: the raster in metres."""
        return np.asarray(self.elevation * self.to_metres, dtype=np.float64)


def _blended(
    a: NDArray[np.float64], b: NDArray[np.float64], n: int
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.bool_]]:
    """Raster indices ``lo..hi`` that :func:`bilinear` weighs over lattice intervals ``[a, b]``.

    Also whether each interval lies on the raster (``[-0.5, n - 0.5]``).
    """
    on = (a >= -0.5) & (b <= n - 0.5)
    lo = np.floor(np.clip(a, 0.0, n - 1.0)).astype(np.int64)
    hi = np.ceil(np.clip(b, 0.0, n - 1.0)).astype(np.int64)
    return np.minimum(lo, n - 1), np.minimum(hi, n - 1), on


def _crossings(x0: float, x1: float, y0: float, y1: float) -> NDArray[np.float64]:
    """Fractions ``t`` in ``(0, 1)`` of a leg where its lattice coordinates pass an integer."""
    out = []
    for a, b in ((x0, x1), (y0, y1)):
        if b != a:
            lo, hi = sorted((a, b))
            k = np.arange(math.floor(lo) + 1, math.ceil(hi), dtype=np.float64)
            out.append((k - a) / (b - a))
    t = np.concatenate(out) if out else np.zeros(0)
    return np.asarray(t[(t > 0) & (t < 1)], dtype=np.float64)


# ------------------------------------------------------------------- CRS
def split_crs(crs: str | None) -> tuple[str | None, str | None, str | None, float | None]:
    """``(horizontal, vertical_datum, vertical_unit, to_metres)`` of a CRS string.

    A compound CRS (``NAD83(2011) / UTM 12N + NAVD88 height``) splits into its
    horizontal part and its vertical CRS (``"EPSG:n"`` when it has a code, else
    its name) with that CRS's unit. A plain horizontal CRS gives no vertical
    datum and its own linear unit (z is usually in the horizontal unit);
    ``None`` or an unparseable string gives ``(crs, None, None, None)``.

    Examples
    --------
    >>> split_crs("EPSG:6341+5703")
    ('EPSG:6341', 'EPSG:5703', 'metre', 1.0)
    >>> split_crs("EPSG:2227")[2:]
    ('US survey foot', 0.30480060960121924)
    """
    if not crs:
        return crs, None, None, None
    try:
        import pyproj

        c = pyproj.CRS.from_user_input(crs)
    except Exception:  # an unknown CRS string: keep it as it is
        return crs, None, None, None
    horizontal = c
    vertical = None
    if c.is_compound:
        subs = c.sub_crs_list
        horizontal = next((s for s in subs if not s.is_vertical), subs[0])
        vertical = next((s for s in subs if s.is_vertical), None)
    elif c.is_vertical:
        return None, _crs_name(c), *_unit(c)
    h = _crs_name(horizontal) if c.is_compound else crs
    if vertical is not None:
        return h, _crs_name(vertical), *_unit(vertical)
    unit, factor = _unit(horizontal)
    return h, None, unit, factor


def horizontal_unit(crs: str | None) -> str:
    """The unit of a CRS's horizontal axes (``"m"`` for metres or a local frame).

    >>> horizontal_unit("EPSG:2227"), horizontal_unit(None)
    ('US survey foot', 'm')
    """
    h = split_crs(crs)[0]
    if not h:
        return "m"
    try:
        import pyproj

        unit = _unit(pyproj.CRS.from_user_input(h))[0]
    except Exception:
        return "m"
    return "m" if unit in {None, "metre"} else str(unit)


def _crs_name(c: Any) -> str:
    epsg = c.to_epsg()
    return f"EPSG:{epsg}" if epsg else str(c.name)


def _unit(c: Any) -> tuple[str | None, float | None]:
    for axis in c.axis_info:
        if axis.unit_name and axis.unit_conversion_factor:
            name = str(axis.unit_name)
            return ("metre" if name in {"metre", "meter"} else name), float(
                axis.unit_conversion_factor
            )
    return None, None


# ---------------------------------------------------------- ESRI ASCII grid
def write_esri_ascii(
    raster: GroundRaster, fh: IO[Any], values: NDArray[np.float64] | None = None
) -> None:
    """Write ``raster`` as an ESRI ASCII grid to the text file ``fh`` (no-data ``-9999``).

    ``values`` (the raster's shape) are written instead of its elevations: the
    gap grid is written this way, on the same lattice.
    """
    rows, cols = raster.shape
    data = raster.elevation if values is None else np.asarray(values, dtype=np.float64)
    if data.shape != (rows, cols):
        raise InvalidParameterError(f"values of shape {data.shape} for a raster of {(rows, cols)}")
    fh.write(
        f"ncols {cols}\nnrows {rows}\nxllcorner {raster.origin[0]!r}\n"
        f"yllcorner {raster.origin[1]!r}\ncellsize {raster.resolution!r}\n"
        f"NODATA_value {NODATA:g}\n"
    )
    e = np.round(data, _DECIMALS)
    e = np.where(np.isnan(e), NODATA, e)
    if np.any(e[np.isfinite(data)] == NODATA):
        raise InvalidParameterError(
            f"a ground value equals the no-data value {NODATA:g}; cannot write it as .asc"
        )
    buf = io.StringIO()
    np.savetxt(buf, e, fmt=f"%.{_DECIMALS}f")
    fh.write(re.sub(r"-9999\.0+\b", "-9999", buf.getvalue()))


def prj_text(crs: str | None) -> str | None:
    """The WKT of a ``.prj`` file for a horizontal CRS (WKT1 as GDAL writes it, else WKT2)."""
    if not crs:
        return None
    try:
        import pyproj

        c = pyproj.CRS.from_user_input(crs)
    except Exception:
        return None
    for version in ("WKT1_GDAL", "WKT2_2019"):
        try:
            text = c.to_wkt(version)
        except Exception:  # a CRS that WKT1 cannot express
            continue
        if text:
            return str(text)
    return None


_HEADER_KEYS = ("ncols", "nrows", "xllcorner", "yllcorner", "cellsize")


def read_esri_ascii(path: str | os.PathLike[str], **fields: Any) -> GroundRaster:
    """Read an ESRI ASCII grid as a :class:`GroundRaster`; ``fields`` fill the other attributes.

    ``xllcenter`` / ``yllcenter`` headers are accepted (shifted by half a cell);
    the CRS is read from a ``.prj`` of the same stem when ``crs`` is not given.
    """
    p = Path(path)
    return _parse_esri_ascii(_read_bytes(p, what="ground model file"), p, fields)


def _parse_esri_ascii(data: bytes, p: Path, fields: dict[str, Any]) -> GroundRaster:
    """:func:`read_esri_ascii` of the bytes ``data`` read from ``p``."""
    fields = dict(fields)
    text = data.decode("latin-1")
    lines = text.splitlines()
    head: dict[str, float] = {}
    i = 0
    while i < len(lines) and i < 8:
        tok = lines[i].split()
        if len(tok) != 2 or not re.match(r"[A-Za-z_]", tok[0]):
            break
        try:
            head[tok[0].lower()] = float(tok[1])
        except ValueError:
            raise MapFormatError(f"{p}: bad ESRI ASCII header line {lines[i]!r}") from None
        i += 1
    corner = "xllcorner" in head and "yllcorner" in head
    centre = "xllcenter" in head and "yllcenter" in head
    if not {"ncols", "nrows", "cellsize"} <= set(head) or not (corner or centre):
        raise MapFormatError(
            f"{p}: not an ESRI ASCII grid (needs ncols, nrows, xllcorner, yllcorner, cellsize)"
        )
    cols, rows, cell = head["ncols"], head["nrows"], head["cellsize"]
    if cols != int(cols) or rows != int(rows) or cols < 1 or rows < 1:
        raise MapFormatError(f"{p}: ncols and nrows must be positive integers")
    if not math.isfinite(cell) or cell <= 0:
        raise MapFormatError(f"{p}: cellsize must be > 0, got {cell:g}")
    ncols, nrows = int(cols), int(rows)

    check_allocation(
        float(ncols) * nrows * 24.0,
        f"the {ncols}x{nrows} ground raster of {p.name}",
        hint="use a coarser ground model",
    )
    if ncols * nrows > max(len(text), 1):  # every value takes at least one byte
        raise MapFormatError(f"{p}: the grid promises {ncols}x{nrows} values; the file is shorter")
    try:
        values = np.array(" ".join(lines[i:]).split(), dtype=np.float64)
    except ValueError:
        raise MapFormatError(f"{p}: malformed value in the ESRI ASCII grid") from None
    if values.size != ncols * nrows:
        raise MapFormatError(
            f"{p}: the grid holds {values.size} values, its header needs {ncols}x{nrows}"
        )
    nodata = head.get("nodata_value")
    e = values.reshape(nrows, ncols)
    if nodata is not None:
        e[e == nodata] = np.nan
    ox = head["xllcorner"] if corner else head["xllcenter"] - 0.5 * cell
    oy = head["yllcorner"] if corner else head["yllcenter"] - 0.5 * cell
    if "crs" not in fields:
        fields["crs"] = _read_prj(p.with_suffix(".prj"))
    return GroundRaster(e, cell, (ox, oy), **fields)


def _read_prj(path: Path, data: bytes | None = None) -> str | None:
    """The CRS of a ``.prj`` file (``data``: its bytes, already read); ``None`` without one."""
    if data is None:
        if not os.path.lexists(path):
            return None
        data = _read_bytes(path, what="ground model CRS file (.prj)")
    text = data.decode("utf-8", errors="replace").strip()
    if not text:
        return None
    try:
        import pyproj

        c = pyproj.CRS.from_wkt(text)
    except Exception:
        return text
    epsg = c.to_epsg()
    return f"EPSG:{epsg}" if epsg else text


# -------------------------------------------------------------- map YAML key
def ground_files(raster: GroundRaster, yaml_path: str | os.PathLike[str]) -> list[Path]:
    """The files :func:`stage_ground` writes beside the map YAML ``yaml_path``.

    ``<stem>.ground.asc``, ``<stem>.ground.gap.asc`` when the gaps are known,
    and ``<stem>.ground.prj`` when the raster has a CRS that has a WKT.
    """
    yml = Path(yaml_path)
    out = [yml.with_suffix(".ground.asc")]
    if raster.gap is not None:
        out.append(yml.with_suffix(".ground.gap.asc"))
    if prj_text(raster.crs) is not None:
        out.append(yml.with_suffix(".ground.prj"))
    return out


def stage_ground(
    raster: GroundRaster, yaml_path: str | os.PathLike[str], out: OutputSet
) -> dict[str, Any]:
    """Stage the ground files of a map YAML in ``out``; returns its ``ground_model`` entry."""
    yml = Path(yaml_path)
    asc = yml.with_suffix(".ground.asc")
    gap = yml.with_suffix(".ground.gap.asc") if raster.gap is not None else None
    digests: dict[str, str] = {}

    def stage(target: Path, text: str, role: str) -> None:
        data = text.encode("ascii", errors="replace") if role != "prj" else text.encode()
        digests[role] = hashlib.sha256(data).hexdigest()
        out.write_bytes(target, data)

    buf = io.StringIO()
    write_esri_ascii(raster, buf)
    stage(asc, buf.getvalue(), "file")
    if gap is not None:
        buf = io.StringIO()
        write_esri_ascii(raster, buf, raster.gap)
        stage(gap, buf.getvalue(), "gap_file")
    prj = prj_text(raster.crs)
    if prj is not None:
        stage(yml.with_suffix(".ground.prj"), prj + "\n", "prj")
    entry = ground_yaml(raster, asc.name, None if gap is None else gap.name)
    entry["sha256"] = digests
    return entry


def ground_yaml(
    raster: GroundRaster, file_name: str, gap_file: str | None = None
) -> dict[str, Any]:
    """The ``ground_model`` entry of a ROS map YAML for ``raster`` stored in ``file_name``.

    It names the file and keeps what the ``.asc`` cannot hold: the vertical
    datum, the vertical unit and its factor to metres, the method, the file of
    the gap grid (``gap_file``, in the map's horizontal units; absent when the
    gaps are unknown) and ``normalised`` (the ground is flat because the cloud
    was height-normalised).

    Examples
    --------
    >>> import numpy as np
    >>> g = GroundRaster(np.zeros((1, 1)), 1.0, (0.0, 0.0), vertical_datum="EPSG:5703")
    >>> ground_yaml(g, "map.ground.asc")["vertical_datum"]
    'EPSG:5703'
    """
    entry: dict[str, Any] = {
        "file": file_name,
        "format": "esri_ascii",
        "vertical_datum": raster.vertical_datum,
        "vertical_unit": raster.vertical_unit,
        "to_metres": float(raster.to_metres),
        "method": raster.method or None,
    }
    if gap_file is not None:
        entry["gap_file"] = gap_file
    entry["normalised"] = bool(raster.normalised)
    return entry


def _digests(entry: dict[str, Any], yaml_path: Path) -> dict[str, str]:
    """The ``sha256`` of a ``ground_model`` entry: role (file, gap_file, prj) -> hex digest."""
    d = entry.get("sha256")
    if d is None:
        return {}  # a map written before the digests were recorded
    ok = isinstance(d, dict) and all(
        k in ("file", "gap_file", "prj") and isinstance(v, str) and re.fullmatch("[0-9a-f]{64}", v)
        for k, v in d.items()
    )
    if not ok:
        raise MapFormatError(
            f"{yaml_path}: ground_model sha256 must map file, gap_file and prj to SHA-256 hex "
            f"digests, got {_short(d)}"
        )
    return dict(d)


def _checked(yaml_path: Path, path: Path, digest: str | None) -> bytes:
    """The bytes of a ground file, refused when they differ from the digest its map recorded."""
    data = _read_bytes(path, what="ground model file")
    if digest is not None and hashlib.sha256(data).hexdigest() != digest:
        raise MapFormatError(
            f"{yaml_path}: the ground model file {path.name} is not the one this map was written "
            "with (its SHA-256 differs from the map's record): it was edited or damaged; restore "
            "it, or write the map again with forestnav ingest"
        )
    return data


def ground_from_yaml(entry: Any, yaml_path: Path, crs: str | None) -> GroundRaster:
    """Read the raster named by a map YAML's ``ground_model`` entry (relative to the YAML).

    The gap grid named by ``gap_file`` is read too and must have the elevation
    grid's lattice; an entry without it (a map written before gaps were
    recorded) gives a raster whose gaps are unknown (``gap`` is ``None``). An
    entry without ``normalised`` (written before the flag) is taken as
    normalised when its elevations themselves pass
    :func:`looks_normalised` (a flat ground at
    z = 0: a height-normalised cloud's), so an old map of such a cloud is not
    taken for the terrain.
    """
    if isinstance(entry, str):
        entry = {"file": entry}
    if not isinstance(entry, dict) or not isinstance(entry.get("file"), str):
        raise MapFormatError(
            f"{yaml_path}: 'ground_model' must be a mapping with a 'file' name, got {_short(entry)}"
        )
    digests = _digests(entry, yaml_path)
    path = _beside(yaml_path, entry["file"], "ground_model file")
    fmt = str(entry.get("format", "esri_ascii"))
    if fmt != "esri_ascii":
        raise MapFormatError(f"{yaml_path}: ground_model format {fmt!r} is not esri_ascii")
    try:
        factor = float(entry.get("to_metres", 1.0))
    except (TypeError, ValueError):
        raise MapFormatError(f"{yaml_path}: ground_model to_metres must be a number") from None
    normalised = entry.get("normalised")
    if normalised is not None and not isinstance(normalised, bool):
        raise MapFormatError(
            f"{yaml_path}: ground_model normalised must be true or false, got {normalised!r}"
        )
    datum = entry.get("vertical_datum")
    fields: dict[str, Any] = {
        "vertical_datum": None if datum is None else str(datum),
        "vertical_unit": str(entry.get("vertical_unit") or "metre"),
        "to_metres": factor,
        "method": str(entry.get("method") or ""),
    }
    fields["normalised"] = bool(normalised)
    prj = path.with_suffix(".prj")
    prj_crs = None
    if "prj" in digests or os.path.lexists(prj):
        prj = _beside(yaml_path, os.path.relpath(prj, yaml_path.parent), "ground_model .prj")
        prj_crs = _read_prj(prj, _checked(yaml_path, prj, digests.get("prj")))
    data = _checked(yaml_path, path, digests.get("file"))
    raster = _parse_esri_ascii(data, path, {**fields, "crs": prj_crs})
    if normalised is None:
        # a map written before the flag: the raster itself tells (a flat ground at z = 0)
        fields["normalised"] = looks_normalised(raster.elevation * factor).normalised
    gap_name = entry.get("gap_file")
    if gap_name is not None:
        if not isinstance(gap_name, str):
            raise MapFormatError(f"{yaml_path}: ground_model gap_file must be a file name")
        g = _beside(yaml_path, gap_name, "ground_model gap_file")
        gap = _parse_esri_ascii(_checked(yaml_path, g, digests.get("gap_file")), g, {"crs": None})
        same = (
            gap.shape == raster.shape
            and math.isclose(gap.resolution, raster.resolution, rel_tol=1e-9)
            and np.allclose(gap.origin, raster.origin, rtol=0, atol=1e-6 * raster.resolution)
        )
        if not same:
            raise MapFormatError(
                f"{yaml_path}: the gap grid {g.name} does not share the ground grid's cells "
                f"({gap.shape[1]}x{gap.shape[0]} vs {raster.shape[1]}x{raster.shape[0]}); "
                "write both from one map"
            )
        fields["gap"] = gap.elevation
    h = raster.crs
    if h is None and crs is not None:
        h = split_crs(crs)[0]
    return GroundRaster(raster.elevation, raster.resolution, raster.origin, h, **fields)


# ------------------------------------------------------------------ DTM files
#: File endings :func:`read_dtm` reads.
DTM_SUFFIXES = (".asc", ".tif", ".tiff")

# GeoTIFF (OGC 19-008r4) tags and keys
_PIXEL_SCALE, _TIEPOINT, _TRANSFORMATION, _GEOKEYS, _GDAL_NODATA = 33550, 33922, 34264, 34735, 42113
_GT_RASTER_TYPE, _GEOGRAPHIC_TYPE, _PROJECTED_TYPE, _VERTICAL_TYPE = 1025, 2048, 3072, 4096
_PIXEL_IS_POINT = 2
_USER_DEFINED = 32767


def read_dtm(path: str | os.PathLike[str]) -> GroundRaster:
    """A terrain model file as a :class:`GroundRaster` in its own CRS and lattice.

    * ``.asc``: an ESRI ASCII grid, its CRS from the ``.prj`` of the same stem;
    * ``.tif`` / ``.tiff``: a single-band GeoTIFF, its lattice from the
      ``ModelPixelScale`` and ``ModelTiepoint`` tags (north-up; a rotated
      ``ModelTransformation`` is refused), its CRS from the GeoKeys (the EPSG code
      of ``ProjectedCSTypeGeoKey`` or ``GeographicTypeGeoKey``, with
      ``VerticalCSTypeGeoKey`` as the vertical datum), no-data from
      ``GDAL_NODATA`` or ``NaN``. ``PixelIsPoint`` rasters are shifted by half a
      pixel, as GDAL does.

    The elevations' unit is that of the vertical CRS when one is given, else
    the horizontal CRS's (metres for a raster without a CRS). Every cell with
    an elevation has gap 0: the file is taken as a measured terrain model.

    Raises
    ------
    MapFormatError
        An unknown ending, a missing or malformed file, a GeoTIFF without its
        georeferencing tags; one line naming the file.
    """
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix not in DTM_SUFFIXES:
        raise MapFormatError(
            f"a ground model file must be an ESRI ASCII grid (.asc) or a GeoTIFF (.tif), "
            f"got {p.name}"
        )
    if suffix == ".asc":
        raster = read_esri_ascii(p, method="dtm")
        crs = raster.crs
        elevation, cell, origin = raster.elevation, raster.resolution, raster.origin
    else:
        elevation, cell, origin, crs = _read_geotiff(p)
    horizontal, datum, unit, factor = split_crs(crs)
    return GroundRaster(
        elevation,
        cell,
        origin,
        horizontal,
        vertical_datum=datum,
        vertical_unit=unit or "metre",
        to_metres=factor or 1.0,
        method="dtm",
        gap=np.where(np.isfinite(elevation), 0.0, np.nan),
    )


def _read_geotiff(p: Path) -> tuple[NDArray[np.float64], float, tuple[float, float], str | None]:
    """Elevations (row 0 north), cell size, lower-left corner and CRS of a GeoTIFF DTM."""
    try:
        import tifffile
    except ImportError:  # pragma: no cover - a declared dependency
        raise MapFormatError("reading a GeoTIFF ground model needs the tifffile package") from None
    try:
        with tifffile.TiffFile(p) as tif:
            page = tif.pages.first
            tags = {t.code: t.value for t in page.tags.values()}
            data = np.asarray(page.asarray(), dtype=np.float64)
    except FileNotFoundError:
        raise MapFormatError(f"ground model file not found: {p}") from None
    except Exception as exc:  # tifffile raises many kinds for a file that is not a TIFF
        raise MapFormatError(f"{p}: not a readable GeoTIFF ({exc})") from None
    if data.ndim == 3 and 1 in (data.shape[0], data.shape[-1]):
        data = data.reshape(data.shape[1:] if data.shape[0] == 1 else data.shape[:2])
    if data.ndim != 2:
        raise MapFormatError(f"{p}: a ground model GeoTIFF must have one band, got {data.shape}")
    if _TRANSFORMATION in tags and (_PIXEL_SCALE not in tags or _TIEPOINT not in tags):
        m = np.asarray(tags[_TRANSFORMATION], dtype=np.float64).reshape(4, 4)
        if m[0, 1] != 0 or m[1, 0] != 0 or m[0, 0] <= 0 or m[1, 1] >= 0:
            raise MapFormatError(f"{p}: a rotated GeoTIFF is not supported; warp it north-up")
        scale = [float(m[0, 0]), float(-m[1, 1])]
        tie = [0.0, 0.0, 0.0, float(m[0, 3]), float(m[1, 3]), 0.0]
    elif _PIXEL_SCALE in tags and _TIEPOINT in tags:
        scale = [float(v) for v in tags[_PIXEL_SCALE][:2]]
        tie = [float(v) for v in tags[_TIEPOINT][:6]]
    else:
        raise MapFormatError(
            f"{p}: a GeoTIFF needs ModelPixelScale and ModelTiepoint tags to place it"
        )
    sx, sy = scale
    if not (math.isfinite(sx) and sx > 0 and math.isfinite(sy) and sy > 0):
        raise MapFormatError(f"{p}: bad GeoTIFF pixel scale {sx:g}, {sy:g}")
    if not math.isclose(sx, sy, rel_tol=1e-6):
        raise MapFormatError(
            f"{p}: the GeoTIFF's pixels are {sx:g} x {sy:g}; a ground model needs square cells"
        )
    keys = _geokeys(tags.get(_GEOKEYS))
    i, j, _, x, y, _ = tie
    left = x - i * sx
    top = y + j * sy
    if keys.get(_GT_RASTER_TYPE) == _PIXEL_IS_POINT:  # the tiepoint is a pixel's centre
        left -= 0.5 * sx
        top += 0.5 * sy
    nodata = tags.get(_GDAL_NODATA)
    if nodata is not None:
        try:
            value = float(str(nodata).strip().strip("\x00"))
        except ValueError:
            raise MapFormatError(f"{p}: bad GDAL_NODATA value {nodata!r}") from None
        data[data == value] = np.nan
    data[~np.isfinite(data)] = np.nan
    rows = data.shape[0]
    return data, sx, (left, top - rows * sy), _geokey_crs(keys)


def _geokeys(directory: Any) -> dict[int, Any]:
    """The short (SHORT-valued) GeoKeys of a GeoKeyDirectory tag, by key id."""
    if directory is None:
        return {}
    d = [int(v) for v in directory]
    out: dict[int, Any] = {}
    for k in range(4, 4 + 4 * d[3], 4):
        key, location, _, value = d[k : k + 4]
        if location == 0:  # stored in the directory itself
            out[key] = value
    return out


def _geokey_crs(keys: dict[int, Any]) -> str | None:
    """``"EPSG:h"`` or ``"EPSG:h+v"`` from the GeoKeys (``None`` without a code)."""
    h = keys.get(_PROJECTED_TYPE) or keys.get(_GEOGRAPHIC_TYPE)
    if not h or h == _USER_DEFINED:
        return None
    v = keys.get(_VERTICAL_TYPE)
    return f"EPSG:{h}+{v}" if v and v != _USER_DEFINED else f"EPSG:{h}"


def dtm_on_map(dtm: GroundRaster, grid: _Frame) -> GroundRaster:
    """The DTM resampled onto ``grid``'s frame, to stand in for its ground model.

    The result covers the grid and one cell more on every side. When the DTM's
    horizontal CRS is the map's (or either is unknown: a DTM without a CRS is
    taken to be in the map's frame), the result keeps the DTM's own cells,
    shifted by whole cells, so every elevation is the file's. Otherwise its cells
    are about the DTM's size in the map's units, and each centre is projected
    into the DTM's CRS with pyproj and read there (:meth:`GroundRaster.elevation_at`).
    Gaps are 0 where there is an elevation; the vertical datum and unit are the
    DTM's.

    Raises
    ------
    MapFormatError
        A map in a local frame with a DTM in a CRS (nothing places one on the
        other), a CRS pyproj cannot relate, or a DTM that covers no part of the map.
    """

    map_crs = split_crs(grid.crs)[0] if grid.crs else None
    w, h = grid.width * grid.resolution, grid.height * grid.resolution
    x0, y0 = grid.origin
    transform = None
    if map_crs is None and dtm.crs is not None:
        raise MapFormatError(
            f"the ground model is in {dtm.crs} but the map has no CRS (a local frame): nothing "
            "places one on the other; give a DTM in the map's frame, without a .prj"
        )
    if map_crs is not None and dtm.crs is not None and not _same_crs(map_crs, dtm.crs):
        import pyproj

        try:
            transform = pyproj.Transformer.from_crs(map_crs, dtm.crs, always_xy=True)
        except Exception as exc:
            raise MapFormatError(f"cannot relate {dtm.crs} to the map's {map_crs}: {exc}") from None
    if transform is None:
        cell = dtm.resolution
        ox = dtm.origin[0] + math.floor((x0 - cell - dtm.origin[0]) / cell) * cell
        oy = dtm.origin[1] + math.floor((y0 - cell - dtm.origin[1]) / cell) * cell
    else:
        mid = np.array([[x0 + 0.5 * w, y0 + 0.5 * h]])
        step = max(grid.resolution, 1e-3)
        a = np.column_stack(transform.transform(mid[:, 0], mid[:, 1]))
        b = np.column_stack(transform.transform(mid[:, 0] + step, mid[:, 1]))
        per_unit = float(np.hypot(*(b - a)[0])) / step  # DTM units per map unit
        if not math.isfinite(per_unit) or per_unit <= 0:
            raise MapFormatError(f"cannot project the map's {map_crs} into {dtm.crs}")
        cell = dtm.resolution / per_unit
        ox, oy = x0 - cell, y0 - cell
    cols = int(math.ceil((x0 + w + cell - ox) / cell - 1e-9))
    rows = int(math.ceil((y0 + h + cell - oy) / cell - 1e-9))
    check_allocation(
        float(cols) * rows * 48.0,
        f"the ground model resampled onto the map: {cols}x{rows} cells of {cell:.4g}",
        hint="use a coarser DTM",
    )
    if transform is None:
        # whole-cell shifts of the DTM's own lattice: its values, as they are
        dr, dc = dtm.shape
        c0 = round((ox - dtm.origin[0]) / cell)
        r0 = round((dtm.origin[1] + dr * cell - (oy + rows * cell)) / cell)  # rows from the top
        elev = np.full((rows, cols), np.nan)
        rs, re_ = max(r0, 0), min(r0 + rows, dr)
        cs, ce = max(c0, 0), min(c0 + cols, dc)
        if rs < re_ and cs < ce:
            elev[rs - r0 : re_ - r0, cs - c0 : ce - c0] = dtm.elevation[rs:re_, cs:ce]
    else:
        xs = ox + (np.arange(cols) + 0.5) * cell
        ys = oy + (rows - 0.5 - np.arange(rows)) * cell
        gx, gy = np.meshgrid(xs, ys)
        px, py = transform.transform(gx.ravel(), gy.ravel())
        elev = dtm.elevation_at(np.column_stack([px, py])).reshape(rows, cols)
    out = GroundRaster(
        elev,
        cell,
        (ox, oy),
        map_crs,
        vertical_datum=dtm.vertical_datum,
        vertical_unit=dtm.vertical_unit,
        to_metres=dtm.to_metres,
        method="dtm",
        gap=np.where(np.isfinite(elev), 0.0, np.nan),
    )
    inner = out.elevation_at(grid.cell_to_world(_corners_and_centre(grid)))
    if not np.isfinite(inner).any():
        e = dtm.extent
        raise MapFormatError(
            f"the ground model covers {e[0]:.6g}..{e[2]:.6g} x {e[1]:.6g}..{e[3]:.6g} "
            f"({dtm.crs or 'no CRS'}), no part of the map; give a DTM of the map's area"
        )
    return out


def _corners_and_centre(grid: _Frame) -> NDArray[np.float64]:
    """Cell centres of a sparse lattice over the grid (every 1/16 of each side)."""
    xs = np.linspace(0, grid.width - 1, 17)
    ys = np.linspace(0, grid.height - 1, 17)
    gx, gy = np.meshgrid(xs, ys)
    return np.column_stack([gx.ravel(), gy.ravel()])


def _same_crs(a: str, b: str) -> bool:
    if a == b:
        return True
    try:
        import pyproj

        return bool(pyproj.CRS.from_user_input(a).equals(pyproj.CRS.from_user_input(b)))
    except Exception:
        return False


# ------------------------------------------------------------ normalised clouds
#: A height-normalised cloud's ground lies within these heights, metres (1st and
#: 99th percentile of the ground samples; see :func:`normalised_check`).
NORMALISED_LOW_M = -0.5


NORMALISED_HIGH_M = 1.0


#: ... and spreads over at most this much (99th minus 1st percentile), metres.
NORMALISED_SPREAD_M = 0.5


@dataclass(frozen=True)
class NormalisedCheck:
    """Whether a cloud's z look like heights above ground, and why.

    Attributes
    ----------
    normalised
        The verdict of :func:`normalised_check`.
    low_m, median_m, high_m
        1st, 50th and 99th percentile of the ground samples' z, metres (``NaN``
        when there were none).
    samples
        How many ground samples were looked at.
    declared
        True when the user said so (``ground="none"``) rather than the data.
    """

    normalised: bool
    low_m: float
    median_m: float
    high_m: float
    samples: int
    declared: bool = False

    def describe(self) -> str:
        """One line for the ingest report."""
        if self.declared:
            return "height-normalised: declared (--ground none takes z as height above ground)"
        span = f"ground samples at {self.low_m:.2f}..{self.high_m:.2f} m (1st-99th percentile)"
        if self.normalised:
            return (
                f"height-normalised: detected, {span}: z is height above ground, the ground "
                "model is flat and says nothing of the terrain"
            )
        return f"not height-normalised: {span}"


def looks_normalised(z_m: ArrayLike) -> NormalisedCheck:
    """The test of :func:`normalised_check` on ground elevations ``z_m`` in metres (NaN ignored).

    >>> looks_normalised([0.0, 0.1, 0.05, float("nan")]).normalised
    True
    """
    z = np.asarray(z_m, dtype=np.float64).ravel()
    z = z[np.isfinite(z)]
    if len(z) == 0:
        return NormalisedCheck(False, math.nan, math.nan, math.nan, 0)
    low, median, high = (float(v) for v in np.percentile(z, [1.0, 50.0, 99.0]))
    verdict = (
        low >= NORMALISED_LOW_M and high <= NORMALISED_HIGH_M and high - low <= NORMALISED_SPREAD_M
    )
    return NormalisedCheck(bool(verdict), low, median, high, len(z))
