"""Voxelisation of a point cloud.

A :class:`VoxelGrid` holds the occupied voxels of a regular lattice of cubes of
``size`` metres: voxel ``(i, j, k)`` covers
``[origin + (i, j, k) * size, origin + (i + 1, j + 1, k + 1) * size)``. The default
origin ``(0, 0, 0)`` aligns the lattice with multiples of ``size`` in the cloud's
frame, which is also OctoMap's lattice, so an exported voxel is exactly one OctoMap
leaf.

The OctoMap ``.bt`` export of a voxel grid is
:mod:`forestnav.pointcloud.formats.octomap`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from forestnav.errors import InvalidParameterError

__all__ = ["VoxelGrid", "voxelize"]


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
    rel_f = (p - np.asarray(o)) / size
    span = np.abs(rel_f).max(axis=0)
    if not np.isfinite(span).all() or float(span.max()) >= 2.0**52:
        raise InvalidParameterError(
            f"voxel size {size:g} m is too small for the cloud's extent (voxel indices past "
            "2**52); use larger voxels"
        )
    idx = np.floor(rel_f).astype(np.int64)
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
