"""Voxelisation of a point cloud, and the optional OctoMap ``.bt`` export.

A :class:`VoxelGrid` holds the occupied voxels of a regular lattice of cubes of
``size`` metres: voxel ``(i, j, k)`` covers
``[origin + (i, j, k) * size, origin + (i + 1, j + 1, k + 1) * size)``. The default
origin ``(0, 0, 0)`` aligns the lattice with multiples of ``size`` in the cloud's
frame, which is also OctoMap's lattice, so an exported voxel is exactly one OctoMap
leaf.

OctoMap (the paper's 3D map, section 2.4) is written and read natively
(:mod:`forestnav.pointcloud._octomap`, OctoMap's binary ``.bt`` format), with no
dependency on liboctomap. OctoMap addresses voxels with 16-bit keys, so a tree
spans only ``+-32768 * size`` metres around its origin: clouds in projected
coordinates (UTM) are exported relative to an ``offset`` that the caller keeps
(``.bt`` files cannot store it).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from forestnav.errors import InvalidParameterError, PointCloudError
from forestnav.pointcloud.io import PointCloud

__all__ = [
    "VoxelGrid",
    "octomap_available",
    "read_octomap",
    "voxelize",
    "write_octomap",
]


@dataclass(frozen=True, eq=False)
class VoxelGrid:
    """Occupied voxels of a regular lattice.

    Attributes
    ----------
    indices
        ``(M, 3)`` integer voxel indices ``(i, j, k)`` along x, y and z, unique rows.
    counts
        ``(M,)`` number of points in each voxel.
    size
        Voxel edge in metres.
    origin
        World position in metres of the corner of voxel ``(0, 0, 0)``.
    points_in, points_kept
        Points voxelised, and points in the voxels that reached the minimum count.
    """

    indices: NDArray[np.int64]
    counts: NDArray[np.int64]
    size: float
    origin: tuple[float, float, float]
    points_in: int
    points_kept: int

    def __len__(self) -> int:
        return int(self.indices.shape[0])

    def centers(self) -> NDArray[np.float64]:
        """``(M, 3)`` voxel centres in metres."""
        o = np.asarray(self.origin, dtype=np.float64)
        return np.asarray(o + (self.indices + 0.5) * self.size, dtype=np.float64)


def voxelize(
    xyz: ArrayLike,
    *,
    size_m: float,
    min_points: int,
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> VoxelGrid:
    """Bin points into cubes of ``size_m`` and keep the cubes with ``min_points`` or more.

    Parameters
    ----------
    xyz
        ``(N, 3)`` coordinates in metres (for the flight band: x, y and height above
        ground, so that the voxel layers follow the terrain).
    size_m
        Voxel edge in metres (> 0).
    min_points
        Minimum number of points (>= 1) for a voxel to count as occupied; isolated
        returns (dust, rain, a stray beam) then leave no voxel.
    origin
        Corner of voxel ``(0, 0, 0)`` in metres.

    Examples
    --------
    >>> v = voxelize([[0.01, 0.01, 0.0], [0.02, 0.03, 0.01], [0.5, 0.5, 0.5]],
    ...              size_m=0.1, min_points=2)
    >>> v.indices.tolist(), v.counts.tolist(), v.points_kept
    ([[0, 0, 0]], [2], 2)
    """
    p = np.asarray(xyz, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise InvalidParameterError(f"points must have shape (N, 3), got {p.shape}")
    size = float(size_m)
    if not math.isfinite(size) or size <= 0:
        raise InvalidParameterError(f"voxel size must be > 0 metres, got {size_m}")
    m = int(min_points)
    if m < 1:
        raise InvalidParameterError(f"voxel minimum point count must be >= 1, got {min_points}")
    o = tuple(float(v) for v in origin)
    if len(p) == 0:
        empty = np.zeros((0, 3), dtype=np.int64)
        return VoxelGrid(empty, np.zeros(0, np.int64), size, (o[0], o[1], o[2]), 0, 0)
    idx = np.floor((p - np.asarray(o)) / size).astype(np.int64)
    lo = idx.min(axis=0)
    rel = idx - lo
    dims = rel.max(axis=0) + 1
    if float(dims[0]) * float(dims[1]) * float(dims[2]) < 2.0**62:
        key = (rel[:, 0] * dims[1] + rel[:, 1]) * dims[2] + rel[:, 2]
        _, first, counts = np.unique(key, return_index=True, return_counts=True)
        uniq = idx[first]
    else:  # a vast extent at a tiny voxel size: rank the index triples instead
        uniq, counts = np.unique(idx, axis=0, return_counts=True)
    keep = counts >= m
    return VoxelGrid(
        np.ascontiguousarray(uniq[keep], dtype=np.int64),
        np.asarray(counts[keep], dtype=np.int64),
        size,
        (o[0], o[1], o[2]),
        len(p),
        int(counts[keep].sum()),
    )


# --------------------------------------------------------------------- OctoMap
def octomap_available() -> bool:
    """True: OctoMap ``.bt`` files are written and read natively (kept for compatibility)."""
    return True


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
    from forestnav.fileio import atomic_write
    from forestnav.pointcloud._octomap import KEY_OFFSET, encode_bt

    target = Path(path)
    if not target.parent.exists():
        raise PointCloudError(f"cannot write {target}: folder {target.parent} does not exist")
    centres = voxels.centers() - np.asarray(offset, dtype=np.float64)
    span = KEY_OFFSET * voxels.size  # half the span of the 16-bit keys
    if len(centres) and float(np.abs(centres).max()) >= span:
        raise InvalidParameterError(
            f"voxels reach {float(np.abs(centres).max()):.0f} m from the OctoMap origin, beyond "
            f"its +-{span:.0f} m key range at {voxels.size} m voxels; pass an offset near the cloud"
        )
    keys = np.floor(centres / voxels.size).astype(np.int64) + KEY_OFFSET
    data = encode_bt(keys, float(voxels.size))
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
    from forestnav.pointcloud._octomap import KEY_OFFSET, decode_bt

    p = Path(path)
    if not p.is_file():
        raise PointCloudError(f"OctoMap file not found: {p}")
    keys, res = decode_bt(p.read_bytes(), p)
    xyz = np.asarray((keys - KEY_OFFSET + 0.5) * res + np.asarray(offset), dtype=np.float64)
    if len(xyz) == 0:
        raise PointCloudError(f"{p}: the OctoMap has no occupied voxels")
    return PointCloud(xyz, source=str(p))
