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
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from forestnav.errors import InvalidParameterError, MapFormatError, PointCloudError
from forestnav.fileio import atomic_write
from forestnav.maps.formats._read import _read_bytes
from forestnav.maps.formats.octomap import (
    DEPTH,
    HEADER,
    KEY_OFFSET,
    decode_bt,
    decode_bt_leaves,
    encode_bt,
)
from forestnav.pointcloud.cloud import PointCloud
from forestnav.pointcloud.voxel import VoxelGrid

__all__ = [
    "DEPTH",
    "HEADER",
    "KEY_OFFSET",
    "OctoTree",
    "decode_bt",
    "encode_bt",
    "is_octomap_file",
    "octomap_available",
    "octomap_bytes",
    "read_octomap",
    "read_octomap_tree",
    "write_octomap",
]


@dataclass(frozen=True, eq=False)
class OctoTree:
    """An OctoMap's leaves at its finest level, for ingest on the tree's own voxels.

    Attributes
    ----------
    occupied, free
        ``(M, 3)`` and ``(F, 3)`` keys of the occupied and free finest voxels
        (pruned blocks expanded): voxel ``k`` spans ``[(k - KEY_OFFSET) res,
        (k - KEY_OFFSET + 1) res)`` on each axis, in the tree's frame.
    resolution
        The leaf edge, metres.
    source
        The file.
    """

    occupied: NDArray[np.int64]
    free: NDArray[np.int64]
    resolution: float
    source: str

    def centres(self, keys: NDArray[np.int64]) -> NDArray[np.float64]:
        """``(N, 3)`` centres in metres of voxels given by their keys."""
        return np.asarray((keys - KEY_OFFSET + 0.5) * self.resolution, dtype=np.float64)

    def cloud(self) -> PointCloud:
        """The centres of the occupied voxels as a point cloud (one point per voxel)."""
        return PointCloud(self.centres(self.occupied), source=self.source)

    def extent(self) -> tuple[float, float, float, float]:
        """``(xmin, ymin, xmax, ymax)`` of every leaf's faces, occupied or free, metres."""
        keys = np.vstack([self.occupied, self.free])
        lo = (keys[:, :2].min(axis=0) - KEY_OFFSET) * self.resolution
        hi = (keys[:, :2].max(axis=0) - KEY_OFFSET + 1) * self.resolution
        return (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))


def is_octomap_file(path: str | os.PathLike[str]) -> bool:
    """True for a ``.bt`` name, or a file that starts with OctoMap's binary header."""
    p = Path(path)
    if p.suffix.lower() == ".bt":
        return True
    try:
        with p.open("rb") as fh:
            return fh.read(len(HEADER)) == HEADER.encode("ascii")
    except OSError:
        return False


def read_octomap_tree(path: str | os.PathLike[str]) -> OctoTree:
    """Read an OctoMap ``.bt`` file's occupied and free leaves (see :class:`OctoTree`)."""
    p = Path(path)
    try:
        data = _read_bytes(p, what="OctoMap file")
        occupied, free, res = decode_bt_leaves(data, p)
    except MapFormatError as exc:
        raise PointCloudError(str(exc)) from None
    if len(occupied) == 0:
        raise PointCloudError(f"{p}: the OctoMap has no occupied voxels")
    return OctoTree(occupied, free, float(res), str(p))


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
