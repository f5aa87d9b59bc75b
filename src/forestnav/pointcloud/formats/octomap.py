"""OctoMap ``.bt`` files of point clouds: voxels written as a tree, a tree read as points.

The format and its codec are :mod:`forestnav.maps.formats.octomap`'s (the map
reader of ``.bt`` files); here the ingest's voxels are written as occupied
leaves, and a tree's occupied leaves are read as a cloud of their centres.

OctoMap addresses voxels with 16-bit keys, so a tree spans only
``+-32768 * size`` metres around its origin: clouds in projected coordinates
(UTM) are exported relative to an ``offset`` that the caller keeps (``.bt``
files cannot store it).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from forestnav.errors import InvalidParameterError, MapFormatError, PointCloudError
from forestnav.fileio import atomic_write
from forestnav.maps.formats.octomap import DEPTH, HEADER, KEY_OFFSET, decode_bt, encode_bt
from forestnav.pointcloud.cloud import PointCloud
from forestnav.pointcloud.voxel import VoxelGrid

__all__ = [
    "DEPTH",
    "HEADER",
    "KEY_OFFSET",
    "decode_bt",
    "encode_bt",
    "octomap_available",
    "octomap_bytes",
    "read_octomap",
    "write_octomap",
]


def octomap_available() -> bool:
    """True: OctoMap ``.bt`` files are written and read natively (kept for compatibility)."""
    return True


def octomap_bytes(
    voxels: VoxelGrid, *, offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
) -> bytes:
    """The ``.bt`` bytes of :func:`write_octomap` (for a caller that writes them itself)."""
    centres = voxels.centers() - np.asarray(offset, dtype=np.float64)
    span = KEY_OFFSET * voxels.size  # half the span of the 16-bit keys
    if len(centres) and float(np.abs(centres).max()) >= span:
        raise InvalidParameterError(
            f"voxels reach {float(np.abs(centres).max()):.0f} m from the OctoMap origin, beyond "
            f"its +-{span:.0f} m key range at {voxels.size} m voxels; pass an offset near the cloud"
        )
    keys = np.floor(centres / voxels.size).astype(np.int64) + KEY_OFFSET
    return encode_bt(keys, float(voxels.size))


def write_octomap(
    voxels: VoxelGrid,
    path: str | os.PathLike[str],
    *,
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> None:
    """Write the occupied voxels as an OctoMap binary tree (``.bt``) at the voxel size.

    Parameters
    ----------
    voxels
        The voxels to mark occupied (every voxel becomes one occupied leaf; eight
        occupied siblings are pruned into their parent, as OctoMap does).
    path
        Target ``.bt`` file; written to a temporary file beside it and renamed, so a
        failed write leaves no partial file.
    offset
        Metres subtracted from the voxel centres; use a multiple of the voxel size so
        voxels stay aligned with OctoMap's lattice, and keep it to place the tree back
        in the cloud's frame.
    """
    target = Path(path)
    if not target.parent.exists():
        raise PointCloudError(f"cannot write {target}: folder {target.parent} does not exist")
    data = octomap_bytes(voxels, offset=offset)
    with atomic_write(target, "wb") as fh:
        fh.write(data)


def read_octomap(
    path: str | os.PathLike[str], *, offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
) -> PointCloud:
    """Read an OctoMap ``.bt`` file as the centres of its occupied voxels.

    An occupied leaf above the finest level (OctoMap prunes eight occupied
    siblings into one) gives the centres of all the finest voxels it covers.

    Parameters
    ----------
    path
        A binary OctoMap file.
    offset
        Metres added to the centres (the ``offset`` given to :func:`write_octomap`).
    """
    p = Path(path)
    if not p.is_file():
        raise PointCloudError(f"OctoMap file not found: {p}")
    try:
        keys, res = decode_bt(p.read_bytes(), p)
    except MapFormatError as exc:
        raise PointCloudError(str(exc)) from None
    xyz = np.asarray((keys - KEY_OFFSET + 0.5) * res + np.asarray(offset), dtype=np.float64)
    if len(xyz) == 0:
        raise PointCloudError(f"{p}: the OctoMap has no occupied voxels")
    return PointCloud(xyz, source=str(p))
