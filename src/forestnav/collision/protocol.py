"""What every validity checker offers: the one protocol of the grid and the voxel checker.

:class:`~forestnav.collision.GridChecker` (cells ``(x, y)`` on a
:class:`~forestnav.maps.GridMap`) and
:class:`~forestnav.collision.voxel.VoxelChecker` (voxels ``(x, y, z)`` on a
:class:`~forestnav.maps.voxel.VoxelMap`) both implement it, so the problem, the
searches, the post-processing stages and the metrics take either: points are
``(N, dim)`` arrays in cell (voxel) units, distances are metres.
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from forestnav.collision.checker import CellState, GridChecker
from forestnav.collision.voxel import VoxelChecker
from forestnav.errors import InvalidParameterError
from forestnav.maps.grid import GridMap
from forestnav.maps.voxel import VoxelMap

__all__ = ["Checker", "checker_of"]


class Checker(Protocol):
    """State and motion validity on one map for one clearance (and, in 3D, heights and climb)."""

    #: 2 on a grid, 3 on a voxel map
    dim: int
    #: the map as given
    grid: Any
    #: cells blocked for a planner: obstacles, unknown space and the clearance margin
    occupancy: NDArray[np.bool_]
    clearance_m: float
    corner_cutting: bool
    #: the walker's rule: obstacles are closed squares (cubes) unless corners may be cut
    closed: bool

    def in_bounds(self, cell: ArrayLike) -> bool:
        """True when the cell lies on the map."""

    def cell_state(self, cell: ArrayLike) -> CellState:
        """What the cell is to the checker."""

    def segments_are_free(self, a: ArrayLike, b: ArrayLike) -> NDArray[np.bool_]:
        """The motion rule's verdict for each segment ``a[n] -> b[n]``."""

    def segment_is_free(self, a: ArrayLike, b: ArrayLike) -> bool:
        """The motion rule's verdict for one segment."""

    def path_is_free(self, points: ArrayLike) -> bool:
        """True when every leg of the polyline passes the motion rule."""

    def clearance_at(self, points: ArrayLike) -> NDArray[np.float64]:
        """Metres from each point to the nearest raw obstacle (cell or voxel faces)."""

    def cell_clearance(self, cells: ArrayLike) -> NDArray[np.float64]:
        """Metres from each cell's whole square (cube) to the nearest raw obstacle."""

    def min_clearance(self, path: ArrayLike, spacing: float = ...) -> float:
        """The smallest clearance along a polyline, sampled ``spacing`` cells apart."""

    def components(self) -> NDArray[np.int32]:
        """Labels of the connected free regions (0 on blocked cells)."""

    def connected(self, a: ArrayLike, b: ArrayLike) -> bool:
        """True when the two cells lie in one free region."""


def checker_of(obj: Any) -> Checker:
    """``obj`` itself when it is a checker, or the shared checker of a map without clearance."""
    if isinstance(obj, GridChecker | VoxelChecker):
        return obj
    if isinstance(obj, GridMap):
        return GridChecker.for_map(obj)
    if isinstance(obj, VoxelMap):
        return VoxelChecker.for_map(obj)
    raise InvalidParameterError(
        f"expected a map (GridMap, VoxelMap) or its checker, got {type(obj).__name__}"
    )
