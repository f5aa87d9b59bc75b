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
no-data as ``-9999``.
"""

from __future__ import annotations

import functools
import io
import math
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray

from forestnav.errors import InvalidParameterError, MapFormatError

__all__ = [
    "NODATA",
    "GroundRaster",
    "bilinear",
    "elevations",
    "ground_from_yaml",
    "ground_yaml",
    "horizontal_unit",
    "read_esri_ascii",
    "split_crs",
    "write_esri_ascii",
]

#: No-data value of the ESRI ASCII grids written here.
NODATA = -9999.0

#: Decimals of the elevations written to an ESRI ASCII grid.
_DECIMALS = 4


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
    out = 0.0
    for v, w in (
        (e[j0, i0], (1 - tx) * (1 - ty)),
        (e[j0, i1], tx * (1 - ty)),
        (e[j1, i0], (1 - tx) * ty),
        (e[j1, i1], tx * ty),
    ):
        # a NaN corner with zero weight (a point on a centre line) does not count
        if w > 0:
            if math.isnan(v):
                return math.nan
            out += v * w
    return out


@nb.njit(cache=True)
def elevations(
    e: NDArray[np.float64], fx: NDArray[np.float64], fy: NDArray[np.float64]
) -> NDArray[np.float64]:
    """:func:`bilinear` at every ``(fx[k], fy[k])``."""
    out = np.empty(fx.shape[0])
    for k in range(fx.shape[0]):
        out[k] = bilinear(e, fx[k], fy[k])
    return out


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
        How the ground was obtained (``"classified"``, ``"estimated"``), for reports.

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

    def __post_init__(self) -> None:
        e = np.array(self.elevation, dtype=np.float64, copy=True, order="C")
        if e.ndim != 2 or e.shape[0] < 1 or e.shape[1] < 1:
            raise MapFormatError(f"ground elevation must be a non-empty 2D array, got {e.shape}")
        if np.isinf(e).any():
            raise MapFormatError("ground elevation must be finite or NaN (no data), not infinite")
        e.setflags(write=False)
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
        return elevations(self.bottom_up, fx, fy)

    def lattice(self, xy_world: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Continuous ``(column, row from the bottom)`` of world points, 0 at the first centre.

        The coordinates :func:`bilinear` reads :attr:`bottom_up` at.
        """
        pts = np.asarray(xy_world, dtype=np.float64).reshape(-1, 2)
        r = self.resolution
        fx = (pts[:, 0] - self.origin[0]) / r - 0.5
        fy = (pts[:, 1] - self.origin[1]) / r - 0.5
        return np.asarray(fx, np.float64), np.asarray(fy, np.float64)

    @functools.cached_property
    def bottom_up(self) -> NDArray[np.float64]:
        """``elevation`` with row 0 at the bottom (south), C-contiguous, read-only."""
        e = np.ascontiguousarray(self.elevation[::-1])
        e.setflags(write=False)
        return e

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
        from forestnav.limits import check_allocation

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
def write_esri_ascii(raster: GroundRaster, fh: IO[Any]) -> None:
    """Write ``raster`` as an ESRI ASCII grid to the text file ``fh`` (no-data ``-9999``)."""
    rows, cols = raster.shape
    fh.write(
        f"ncols {cols}\nnrows {rows}\nxllcorner {raster.origin[0]!r}\n"
        f"yllcorner {raster.origin[1]!r}\ncellsize {raster.resolution!r}\n"
        f"NODATA_value {NODATA:g}\n"
    )
    e = np.round(raster.elevation, _DECIMALS)
    e = np.where(np.isnan(e), NODATA, e)
    if np.any(e[np.isfinite(raster.elevation)] == NODATA):
        raise InvalidParameterError(
            f"a ground elevation equals the no-data value {NODATA:g}; cannot write it as .asc"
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
    try:
        text = p.read_text(encoding="latin-1")
    except FileNotFoundError:
        raise MapFormatError(f"ground model file not found: {p}") from None
    except OSError as exc:
        raise MapFormatError(f"cannot read ground model {p}: {exc.strerror or exc}") from None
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
    from forestnav.limits import check_allocation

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


def _read_prj(path: Path) -> str | None:
    if not path.is_file():
        return None
    try:
        text = path.read_text(encoding="utf-8", errors="replace").strip()
    except OSError:
        return None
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
def ground_yaml(raster: GroundRaster, file_name: str) -> dict[str, Any]:
    """The ``ground_model`` entry of a ROS map YAML for ``raster`` stored in ``file_name``.

    It names the file and keeps what the ``.asc`` cannot hold: the vertical
    datum, the vertical unit and its factor to metres, and the method.

    Examples
    --------
    >>> import numpy as np
    >>> g = GroundRaster(np.zeros((1, 1)), 1.0, (0.0, 0.0), vertical_datum="EPSG:5703")
    >>> ground_yaml(g, "map.ground.asc")["vertical_datum"]
    'EPSG:5703'
    """
    return {
        "file": file_name,
        "format": "esri_ascii",
        "vertical_datum": raster.vertical_datum,
        "vertical_unit": raster.vertical_unit,
        "to_metres": float(raster.to_metres),
        "method": raster.method or None,
    }


def ground_from_yaml(entry: Any, yaml_path: Path, crs: str | None) -> GroundRaster:
    """Read the raster named by a map YAML's ``ground_model`` entry (relative to the YAML)."""
    if isinstance(entry, str):
        entry = {"file": entry}
    if not isinstance(entry, dict) or not isinstance(entry.get("file"), str):
        raise MapFormatError(
            f"{yaml_path}: 'ground_model' must be a mapping with a 'file' name, got {entry!r}"
        )
    f = Path(entry["file"])
    path = f if f.is_absolute() else yaml_path.parent / f
    fmt = str(entry.get("format", "esri_ascii"))
    if fmt != "esri_ascii":
        raise MapFormatError(f"{yaml_path}: ground_model format {fmt!r} is not esri_ascii")
    try:
        factor = float(entry.get("to_metres", 1.0))
    except (TypeError, ValueError):
        raise MapFormatError(f"{yaml_path}: ground_model to_metres must be a number") from None
    datum = entry.get("vertical_datum")
    fields: dict[str, Any] = {
        "vertical_datum": None if datum is None else str(datum),
        "vertical_unit": str(entry.get("vertical_unit") or "metre"),
        "to_metres": factor,
        "method": str(entry.get("method") or ""),
    }
    raster = read_esri_ascii(path, **fields)
    if raster.crs is None and crs is not None:
        h = split_crs(crs)[0]
        raster = GroundRaster(raster.elevation, raster.resolution, raster.origin, h, **fields)
    return raster
