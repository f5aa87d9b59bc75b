"""LAS / LAZ (ASPRS 1.0-1.4) through laspy with the lazrs backend.

Read in chunks so that large files never need a second full-size copy. The CRS of
the header (GeoTIFF keys or WKT VLR) is kept as ``"EPSG:n"`` when it has an EPSG
code, else as WKT; classification, intensity, the return number and number of
returns are kept, and GPS time and RGB when the point format has them. The
writer writes all of them back (LAS 1.4, point format 6, or 7 with RGB).
"""

from __future__ import annotations

import io
import math
import os
import struct
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from forestnav.errors import PointCloudError
from forestnav.fileio import atomic_write
from forestnav.limits import check_allocation
from forestnav.pointcloud.cloud import PointCloud
from forestnav.pointcloud.formats._common import _check_file, _no_points, _open_error

__all__ = ["check_las_header", "las_returns", "read_las", "write_las"]


def _crs_string(header: Any) -> str | None:
    try:
        crs = header.parse_crs()
    except Exception:  # a malformed GeoTIFF/WKT VLR must not stop the read
        return None
    if crs is None:
        return None
    epsg = crs.to_epsg()
    return f"EPSG:{epsg}" if epsg else str(crs.to_wkt())


#: Fixed sizes of the LAS format: the smallest public header (1.0-1.2), a VLR
#: header and an EVLR header, in bytes.
_MIN_HEADER, _VLR_HEADER, _EVLR_HEADER = 227, 54, 60


def _check_chunk_table(data: bytes, offset: int, file_size: int, n: int, p: Path) -> int:
    """Bound the chunk count of a LAZ chunk table by the file's size.

    The point data of a LAZ file starts with the offset of its chunk table, whose
    header holds a version and the number of chunks. lazrs allocates that many
    entries before reading them, and aborts the process when the allocation
    fails, so the count is checked first: every chunk holds at least one point
    and at least one byte.
    """
    (table,) = struct.unpack_from("<q", data, offset)
    if table <= 0:
        return 0  # no table written (a file being streamed): lazrs reads chunk by chunk
    if table + 8 > file_size:
        raise PointCloudError(
            f"{p}: the LAZ chunk table lies at byte {table}, past the end of the "
            f"{file_size}-byte file; the file is truncated or corrupt"
        )
    if table + 8 <= len(data):
        (chunks,) = struct.unpack_from("<I", data, table + 4)
    else:
        with p.open("rb") as fh:
            fh.seek(table + 4)
            raw = fh.read(4)
        if len(raw) < 4:
            raise PointCloudError(f"{p}: the LAZ chunk table is truncated")
        (chunks,) = struct.unpack_from("<I", raw)
    if chunks > min(max(n, 1), file_size):
        raise PointCloudError(
            f"{p}: the LAZ chunk table declares {chunks} chunks, more than the file's "
            f"{n} points or {file_size} bytes can hold; the file is corrupt"
        )
    return int(table)


#: Layers per item of the layered (LAZ 1.4, point formats 6-10) compression:
#: POINT14, RGB14, RGBNIR14, WAVEPACKET14; BYTE14 has one layer per byte.
_LAYERS = {10: 9, 11: 1, 12: 2, 13: 1}
_BYTE14 = 14


def _layers_per_point(laszip: bytes | None) -> tuple[int, int] | None:
    """``(raw bytes of a first point, layer count)`` of a layered LAZ, else ``None``."""
    if laszip is None or len(laszip) < 34:
        return None
    (n_items,) = struct.unpack_from("<H", laszip, 32)
    if len(laszip) < 34 + 6 * n_items:
        return None
    raw, layers = 0, 0
    for k in range(n_items):
        kind, size, _ = struct.unpack_from("<HHH", laszip, 34 + 6 * k)
        if kind == _BYTE14:
            layers += size
        elif kind in _LAYERS:
            layers += _LAYERS[kind]
        else:
            return None  # point-wise (LAZ 1.0-1.3) compression: no layer sizes
        raw += size
    return raw, layers


def _check_layered_chunks(
    p: Path, start: int, end: int, file_size: int, n: int, layout: tuple[int, int]
) -> None:
    """Walk the chunks of a layered LAZ and bound every layer size by the file.

    A layered chunk holds the first point raw, its point count (u32), one u32 size
    per layer and then the layers; lazrs allocates (and zeroes) each layer's
    declared size before reading it, so a corrupt size of 4 GB costs seconds and
    a few of them abort the process. The chunks follow each other up to the
    chunk table, so all of them are checked by their headers alone.
    """
    raw, layers = layout
    head = raw + 4 + 4 * layers
    pos, points = start, 0
    with p.open("rb") as fh:
        while pos < end and points < n:
            fh.seek(pos)
            block = fh.read(head)
            if len(block) < head:
                return  # a truncated chunk: lazrs reports it
            (count,) = struct.unpack_from("<I", block, raw)
            sizes = struct.unpack_from(f"<{layers}I", block, raw + 4)
            body = sum(sizes)
            if count == 0 or count > n or pos + head + body > end:
                raise PointCloudError(
                    f"{p}: a LAZ chunk at byte {pos} declares {count} points in {body} bytes of "
                    f"layers, beyond the {end - pos} bytes left before its end; the file is corrupt"
                )
            points += count
            pos += head + body


def check_las_header(data: bytes, file_size: int, p: Path) -> int:
    """Bound every count the LAS header declares by the file's size; returns the point count.

    ``data`` is the start of the file (at least its public header and VLRs, when the
    file has them). Refuses, with a one-line error, a header whose size, offset to
    the points, VLR or EVLR count or point count cannot fit in ``file_size`` bytes,
    and scales or offsets that are not finite, before laspy reads anything (a
    header claiming 2**31 VLRs in a 247-byte file would otherwise keep it busy for
    minutes).
    """
    if len(data) < _MIN_HEADER or not data.startswith(b"LASF"):
        what = "not a LAS file" if not data.startswith(b"LASF") else "header is truncated"
        raise PointCloudError(f"{p}: {what} ({file_size} bytes; a LAS header needs 227)")
    major, minor = data[24], data[25]
    (header_size,) = struct.unpack_from("<H", data, 94)
    offset, n_vlrs = struct.unpack_from("<II", data, 96)
    fmt_id, record_len, legacy_count = struct.unpack_from("<BHI", data, 104)
    scales = struct.unpack_from("<3d", data, 131)
    offsets = struct.unpack_from("<3d", data, 155)
    if major != 1 or minor > 4:
        raise PointCloudError(f"{p}: unsupported LAS version {major}.{minor} (1.0 to 1.4)")
    if not _MIN_HEADER <= header_size <= min(offset, file_size, len(data) + 65536):
        raise PointCloudError(
            f"{p}: LAS header size {header_size} is not between 227 and the offset to the "
            f"points ({offset}) within the {file_size}-byte file; the file is corrupt"
        )
    if offset > file_size:
        raise PointCloudError(
            f"{p}: LAS points start at byte {offset}, past the end of the {file_size}-byte file;"
            " the file is truncated or corrupt"
        )
    if n_vlrs * _VLR_HEADER > offset - header_size:
        raise PointCloudError(
            f"{p}: the LAS header declares {n_vlrs} VLRs, more than fit in the "
            f"{offset - header_size} bytes before the points; the file is corrupt"
        )
    if not all(math.isfinite(v) and v != 0 for v in scales) or not all(
        math.isfinite(v) for v in offsets
    ):
        raise PointCloudError(
            f"{p}: LAS scales {scales} / offsets {offsets} must be finite (scales non-zero);"
            " the header is corrupt"
        )
    # walk the VLR headers: each must end before the points
    pos = header_size
    laszip: bytes | None = None
    for _ in range(n_vlrs):
        if pos + _VLR_HEADER > min(offset, len(data)):
            if pos + _VLR_HEADER > offset:
                raise PointCloudError(
                    f"{p}: a LAS VLR runs into the point data; the file is corrupt"
                )
            break  # not read that far: laspy checks the rest
        (length,) = struct.unpack_from("<H", data, pos + 20)
        if data[pos + 2 : pos + 16] == b"laszip encoded":
            laszip = data[pos + _VLR_HEADER : pos + _VLR_HEADER + length]
        pos += _VLR_HEADER + length
        if pos > offset:
            raise PointCloudError(f"{p}: a LAS VLR runs into the point data; the file is corrupt")
    n = legacy_count
    if major == 1 and minor >= 4 and header_size >= 375 and len(data) >= 375:
        evlr_start, n_evlrs = struct.unpack_from("<QI", data, 235)
        (n64,) = struct.unpack_from("<Q", data, 247)
        n = n64 or legacy_count
        if n_evlrs and (evlr_start > file_size or n_evlrs * _EVLR_HEADER > file_size - evlr_start):
            raise PointCloudError(
                f"{p}: the LAS header declares {n_evlrs} EVLRs at byte {evlr_start}, more than "
                f"fit in the {file_size}-byte file; the file is corrupt"
            )
    compressed = bool(fmt_id & 0xC0)  # LAZ marks the point format with bit 7 (or 6)
    if compressed and len(data) >= offset + 8:
        table = _check_chunk_table(data, offset, file_size, n, p)
        layers = _layers_per_point(laszip)
        if layers is not None:
            _check_layered_chunks(p, offset + 8, table or file_size, file_size, n, layers)
    if not compressed and n * record_len > file_size - offset:
        raise PointCloudError(
            f"{p}: the LAS header promises {n} points of {record_len} bytes, more than the "
            f"{file_size - offset} bytes of point data; the file is truncated or corrupt"
        )
    return int(n)


def read_las(
    path: str | os.PathLike[str],
    *,
    chunk_size: int = 500_000,
    progress: Callable[[int, int], None] | None = None,
) -> PointCloud:
    """Read a LAS or LAZ file with laspy (lazrs backend for LAZ).

    Parameters
    ----------
    path
        ``.las`` or ``.laz`` file.
    chunk_size
        Points decoded per chunk; the coordinates are scaled straight into one
        preallocated ``(N, 3)`` array.
    progress
        Called as ``progress(done, total)`` with the points decoded so far after
        every chunk.

    Returns
    -------
    PointCloud
        Scaled coordinates in metres in the file's CRS (``crs`` from the header,
        ``None`` when it has none), classification and intensity.
    """
    import laspy

    p = Path(path)
    _check_file(p)
    if chunk_size < 1:
        raise PointCloudError(f"chunk_size must be >= 1 point, got {chunk_size}")
    try:
        file_size = p.stat().st_size
        with p.open("rb") as fh:
            start = fh.read(1 << 16)
    except OSError as exc:
        raise _open_error(p, exc) from None
    declared = check_las_header(start, file_size, p)

    (record_len,) = struct.unpack_from("<H", start, 105)
    fmt = start[104] & 0x3F  # bits 6-7 mark a LAZ file
    has_gps, has_rgb = fmt in _GPS_FORMATS, fmt in _RGB_FORMATS
    check_allocation(
        float(min(declared, chunk_size)) * record_len * 2.0,
        f"decoding chunks of {min(declared, chunk_size)} points of {record_len} bytes of {p.name}",
        hint="use a smaller chunk_size",
    )
    # xyz 24, classification 1, intensity 2, the two return counts 2, GPS time 8, RGB 6
    per_point = 29.0 + 8.0 * has_gps + 6.0 * has_rgb
    check_allocation(
        float(declared) * per_point,
        f"the {declared} points declared by {p.name}",
        hint="crop or thin the cloud first (e.g. with PDAL or lastools)",
    )
    backends = [
        b for b in (laspy.LazBackend.LazrsParallel, laspy.LazBackend.Lazrs) if b.is_available()
    ]
    try:
        with laspy.open(p, laz_backend=backends or None) as reader:
            header = reader.header
            n = int(header.point_count)
            if n == 0:
                raise _no_points(p)
            xyz = np.empty((n, 3), dtype=np.float64)
            cls = np.empty(n, dtype=np.uint8)
            inten = np.empty(n, dtype=np.uint16)
            ret = np.empty(n, dtype=np.uint8)
            nret = np.empty(n, dtype=np.uint8)
            gps = np.empty(n, dtype=np.float64) if has_gps else None
            rgb = np.empty((n, 3), dtype=np.uint16) if has_rgb else None
            i = 0
            for chunk in reader.chunk_iterator(chunk_size):
                m = len(chunk)
                if i + m > n:
                    raise PointCloudError(
                        f"{p}: more points than the header's {n}; the file is corrupt"
                    )
                xyz[i : i + m, 0] = chunk.x
                xyz[i : i + m, 1] = chunk.y
                xyz[i : i + m, 2] = chunk.z
                cls[i : i + m] = chunk.classification
                inten[i : i + m] = chunk.intensity
                ret[i : i + m] = chunk.return_number
                nret[i : i + m] = chunk.number_of_returns
                if gps is not None:
                    gps[i : i + m] = chunk.gps_time
                if rgb is not None:
                    rgb[i : i + m, 0] = chunk.red
                    rgb[i : i + m, 1] = chunk.green
                    rgb[i : i + m, 2] = chunk.blue
                i += m
                if progress is not None:
                    progress(i, n)
            crs = _crs_string(header)
    except PointCloudError:
        raise
    except OSError as exc:
        raise _open_error(p, exc) from None
    except Exception as exc:  # laspy / lazrs raise LaspyException, LazrsError, ValueError
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise PointCloudError(
            f"cannot read {p} as LAS/LAZ (truncated or corrupt?): {msg}"
        ) from None
    except BaseException as exc:
        # a panic inside lazrs reaches Python as pyo3's PanicException, which derives
        # from BaseException; anything else (KeyboardInterrupt, SystemExit) goes on
        if type(exc).__name__ != "PanicException":
            raise
        raise PointCloudError(
            f"cannot read {p} as LAZ: the decompressor failed ({_first_line(exc)}); the file"
            " is corrupt"
        ) from None
    if i != n:
        raise PointCloudError(
            f"{p}: header promises {n} points but only {i} could be read; the file is truncated"
        )
    return PointCloud(
        xyz,
        cls,
        inten,
        crs,
        str(p),
        return_number=ret,
        number_of_returns=nret,
        gps_time=gps,
        rgb=rgb,
    )


#: LAS point formats with a GPS time, and with RGB (ASPRS LAS 1.4 R15, section 2.6).
_GPS_FORMATS = frozenset({1, 3, 4, 5, 6, 7, 8, 9, 10})
_RGB_FORMATS = frozenset({2, 3, 5, 7, 8, 10})

#: The largest return number and number of returns of LAS 1.4's point formats 6-10.
_MAX_RETURNS = 15


def _first_line(exc: BaseException) -> str:
    text = str(exc).splitlines()
    return text[0] if text else type(exc).__name__


def _add_wkt1_crs(header: Any, crs: str) -> None:
    """Put ``crs`` in the header as the OGC WKT (WKT1) VLR that LAS 1.4 R15 cites.

    laspy's ``add_crs`` writes WKT2; readers that follow the specification (LAStools,
    older PDAL and GDAL) expect WKT1. A CRS that WKT1 cannot express is written as
    WKT2 rather than not at all.
    """
    import pyproj
    from laspy.vlrs.known import WktCoordinateSystemVlr

    c = pyproj.CRS.from_user_input(crs)
    try:
        wkt = c.to_wkt("WKT1_GDAL")
    except Exception:  # pyproj raises CRSError for a CRS outside WKT1
        wkt = None
    header.vlrs.append(WktCoordinateSystemVlr(wkt or c.to_wkt()))
    header.global_encoding.wkt = True


def las_returns(cloud: PointCloud) -> tuple[NDArray[np.uint8], NDArray[np.uint8]]:
    """The return number and number of returns that :func:`write_las` writes, each 1-15.

    LAS 1.4 (point formats 6-10) numbers a pulse's returns from 1 to 15, and a
    return's number is at most its pulse's count. A cloud without returns
    (PLY, PCD, XYZ) is one return per pulse (1 of 1); a 0, which older files
    hold for "not recorded", becomes 1; counts above 15 are 15; a count below
    its return's number is raised to that number.
    """
    n = len(cloud)
    ret = np.ones(n, np.uint8) if cloud.return_number is None else np.array(cloud.return_number)
    cnt = (
        np.ones(n, np.uint8)
        if cloud.number_of_returns is None
        else np.array(cloud.number_of_returns)
    )
    ret = np.clip(ret, 1, _MAX_RETURNS).astype(np.uint8)
    cnt = np.maximum(np.clip(cnt, 1, _MAX_RETURNS), ret).astype(np.uint8)
    return ret, cnt


def write_las(cloud: PointCloud, path: str | os.PathLike[str], *, scale: float = 0.001) -> None:
    """Write a LAS 1.4 file (point format 6, or 7 when the cloud has RGB), LAZ for ``.laz``.

    ``scale`` is the coordinate quantum in metres; offsets are the cloud's minimum.
    A ``crs`` is written as an OGC WKT (WKT1) VLR, as LAS 1.4 R15 specifies.
    Classification, intensity, GPS time and RGB are written when the cloud has
    them (GPS time 0 otherwise, as format 6 always holds one); the return number
    and number of returns as :func:`las_returns` gives them (1-15).
    """
    import laspy

    p = Path(path)
    if len(cloud) == 0:
        raise PointCloudError("cannot write an empty point cloud")
    header = laspy.LasHeader(point_format=6 if cloud.rgb is None else 7, version="1.4")
    header.scales = np.array([scale, scale, scale])
    header.offsets = np.floor(cloud.xyz.min(axis=0))
    if cloud.crs:
        _add_wkt1_crs(header, cloud.crs)
    las = laspy.LasData(header)
    las.x = cloud.xyz[:, 0]
    las.y = cloud.xyz[:, 1]
    las.z = cloud.xyz[:, 2]
    ret, cnt = las_returns(cloud)
    las.return_number = ret
    las.number_of_returns = cnt
    if cloud.classification is not None:
        las.classification = cloud.classification
    if cloud.intensity is not None:
        las.intensity = np.asarray(cloud.intensity).astype(np.uint16)
    if cloud.gps_time is not None:
        las.gps_time = cloud.gps_time
    if cloud.rgb is not None:
        las.red, las.green, las.blue = (cloud.rgb[:, i] for i in range(3))
    buf = io.BytesIO()
    las.write(buf, do_compress=p.suffix.lower() == ".laz")
    with atomic_write(p, "wb") as fh:
        fh.write(buf.getvalue())
