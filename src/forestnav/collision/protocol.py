"""What every validity checker offers: the one protocol of the grid and the voxel checker.

:class:`~forestnav.collision.GridChecker` (cells ``(x, y)`` on a
:class:`~forestnav.maps.GridMap`) and
:class:`~forestnav.collision.voxel.VoxelChecker` (voxels ``(x, y, z)`` on a
:class:`~forestnav.maps.voxel.VoxelMap`) both implement it, so the problem, the
searches, the post-processing stages and the metrics take either: points are
``(N, dim)`` arrays in cell (voxel) units, distances are metres.
"""

from __future__ import annotations

import math
from typing import Any, Protocol

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray

from forestnav.collision.checker import CellState, GridChecker
from forestnav.collision.segment import segment_free_rule
from forestnav.collision.voxel import VoxelChecker, segment_valid3
from forestnav.errors import InvalidParameterError
from forestnav.maps.grid import GridMap
from forestnav.maps.voxel import VoxelMap

__all__ = ["Checker", "MotionRule", "checker_of", "motion_ok", "motion_rule"]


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


#: a checker's motion rule as the compiled stages take it: ``(occupancy of a grid,
#: occupancy of a voxel map, closed, climb_tan)``; the other dimension's occupancy
#: is a one-cell placeholder and ``climb_tan`` is ``inf`` on a grid
MotionRule = tuple[NDArray[np.bool_], NDArray[np.bool_], bool, float]
NO_OCC2 = np.zeros((1, 1), np.bool_)
NO_OCC3 = np.zeros((1, 1, 1), np.bool_)


def motion_rule(checker: Checker) -> MotionRule:
    """The checker's motion rule for :func:`motion_ok` (pruning, smoothing and RRT use it)."""
    if checker.dim == 2:
        return (checker.occupancy, NO_OCC3, bool(checker.closed), math.inf)
    climb = float(getattr(checker, "climb_tan", math.inf))
    return (NO_OCC2, checker.occupancy, bool(checker.closed), climb)


@nb.njit(cache=True, inline="always")
def motion_ok(rule, ndim, ax, ay, az, bx, by, bz):
    """The checker's verdict on the motion ``a -> b`` in ``ndim`` dimensions (``z`` unused
    in 2D): the 2D walker under the corner rule, or the 3D rule (collision-free and
    within the climb limit)."""
    occ2, occ3, closed, climb_tan = rule
    if ndim == 2:
        ok = segment_free_rule(occ2, ax, ay, bx, by, closed)
    else:
        ok = segment_valid3(occ3, climb_tan, ax, ay, az, bx, by, bz)
    return ok
