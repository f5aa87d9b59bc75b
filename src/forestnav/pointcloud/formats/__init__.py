"""Point clouds in the formats forestry and robotics users already have.

One module per format, each with its reader and writer:

* :mod:`~forestnav.pointcloud.formats.las`: LAS / LAZ (ASPRS 1.0-1.4) through
  laspy with the lazrs backend; CRS from the GeoTIFF keys or WKT VLR.
* :mod:`~forestnav.pointcloud.formats.ply`: PLY, ascii and binary (either byte order).
* :mod:`~forestnav.pointcloud.formats.pcd`: PCL's PCD, ``ascii``, ``binary`` and
  ``binary_compressed`` (LZF, :mod:`~forestnav.pointcloud.formats._lzf`).
* :mod:`~forestnav.pointcloud.formats.xyz`: text, one point a row.
* :mod:`~forestnav.pointcloud.formats.octomap`: OctoMap ``.bt`` binary trees
  (read as the centres of the occupied voxels; written from a
  :class:`~forestnav.pointcloud.voxel.VoxelGrid`).

:func:`read_cloud` chooses the reader by extension (:data:`CLOUD_EXTENSIONS`),
else by the first bytes. All coordinates are in the cloud's own frame (projected
CRS or the scanner's local frame); z points up. Every reader returns a
:class:`~forestnav.pointcloud.cloud.PointCloud` or raises
:class:`~forestnav.errors.PointCloudError` with a one-line message. Writers (used
to exchange clouds and by the tests) create a temporary file beside the target
and rename it into place.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

from forestnav.errors import PointCloudError
from forestnav.pointcloud.cloud import PointCloud
from forestnav.pointcloud.formats._common import _check_file, _open_error
from forestnav.pointcloud.formats.las import read_las, write_las
from forestnav.pointcloud.formats.octomap import (
    octomap_available,
    read_octomap,
    write_octomap,
)
from forestnav.pointcloud.formats.pcd import read_pcd, write_pcd
from forestnav.pointcloud.formats.ply import read_ply, write_ply
from forestnav.pointcloud.formats.xyz import read_xyz, write_xyz

__all__ = [
    "CLOUD_EXTENSIONS",
    "octomap_available",
    "read_cloud",
    "read_las",
    "read_octomap",
    "read_pcd",
    "read_ply",
    "read_xyz",
    "write_las",
    "write_octomap",
    "write_pcd",
    "write_ply",
    "write_xyz",
]

#: File extensions :func:`read_cloud` understands (lower case, with the dot).
CLOUD_EXTENSIONS = (".las", ".laz", ".ply", ".pcd", ".xyz", ".txt", ".csv", ".asc", ".pts", ".bt")


def read_cloud(
    path: str | os.PathLike[str], *, progress: Callable[[int, int], None] | None = None
) -> PointCloud:
    """Read a point cloud, choosing the reader by extension, else by the first bytes.

    Parameters
    ----------
    path
        A file with one of :data:`CLOUD_EXTENSIONS`.
    progress
        For LAS/LAZ, called as ``progress(done, total)`` after every decoded chunk.
    """
    p = Path(path)
    _check_file(p)
    ext = p.suffix.lower()
    if ext in {".las", ".laz"}:
        return read_las(p, progress=progress)
    if ext == ".ply":
        return read_ply(p)
    if ext == ".pcd":
        return read_pcd(p)
    if ext == ".bt":
        return read_octomap(p)
    if ext in {".xyz", ".txt", ".csv", ".asc", ".pts"}:
        return read_xyz(p)
    try:
        with p.open("rb") as fh:
            head = fh.read(64)
    except OSError as exc:
        raise _open_error(p, exc) from None
    if head.startswith(b"LASF"):
        return read_las(p, progress=progress)
    if head.startswith(b"ply"):
        return read_ply(p)
    if b"VERSION" in head or b"FIELDS" in head or head.startswith(b"# .PCD"):
        return read_pcd(p)
    raise PointCloudError(
        f"cannot tell the point cloud format of {p}: use .las/.laz, .ply, .pcd, .xyz/.csv or .bt"
    )
