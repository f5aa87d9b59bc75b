"""LAS / LAZ (ASPRS 1.0-1.4) through laspy with the lazrs backend.

Read in chunks so that large files never need a second full-size copy. The CRS of
the header (GeoTIFF keys or WKT VLR) is kept as ``"EPSG:n"`` when it has an EPSG
code, else as WKT; classification and intensity are kept.
"""

from __future__ import annotations

import io
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from forestnav.errors import PointCloudError
from forestnav.fileio import atomic_write
from forestnav.pointcloud.cloud import PointCloud
from forestnav.pointcloud.formats._common import _check_file, _no_points, _open_error

__all__ = ["read_las", "write_las"]


def _crs_string(header: Any) -> str | None:
    try:
        crs = header.parse_crs()
    except Exception:  # a malformed GeoTIFF/WKT VLR must not stop the read
        return None
    if crs is None:
        return None
    epsg = crs.to_epsg()
    return f"EPSG:{epsg}" if epsg else str(crs.to_wkt())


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
    if i != n:
        raise PointCloudError(
            f"{p}: header promises {n} points but only {i} could be read; the file is truncated"
        )
    return PointCloud(xyz, cls, inten, crs, str(p))


def write_las(cloud: PointCloud, path: str | os.PathLike[str], *, scale: float = 0.001) -> None:
    """Write a LAS 1.4 (point format 6) or, for ``.laz``, a LAZ file.

    ``scale`` is the coordinate quantum in metres; offsets are the cloud's minimum.
    A ``crs`` is written as a WKT VLR.
    """
    import laspy

    p = Path(path)
    if len(cloud) == 0:
        raise PointCloudError("cannot write an empty point cloud")
    header = laspy.LasHeader(point_format=6, version="1.4")
    header.scales = np.array([scale, scale, scale])
    header.offsets = np.floor(cloud.xyz.min(axis=0))
    if cloud.crs:
        import pyproj

        header.add_crs(pyproj.CRS.from_user_input(cloud.crs))
    las = laspy.LasData(header)
    las.x = cloud.xyz[:, 0]
    las.y = cloud.xyz[:, 1]
    las.z = cloud.xyz[:, 2]
    if cloud.classification is not None:
        las.classification = cloud.classification
    if cloud.intensity is not None:
        las.intensity = np.asarray(cloud.intensity).astype(np.uint16)
    buf = io.BytesIO()
    las.write(buf, do_compress=p.suffix.lower() == ".laz")
    with atomic_write(p, "wb") as fh:
        fh.write(buf.getvalue())
