"""The validity checker: which cells and which motions are allowed, built once per query setup.

A :class:`GridChecker` is built from a map, a clearance margin and a move rule,
and passed to every stage that needs to know what is valid: the search (it
reads :attr:`GridChecker.occupancy` and the padded cost array), RRT and APF,
turning-point pruning, B-spline verification, waypoint thinning of the
exporters and the experiments' dense re-check. OMPL calls these roles the
state validity checker and the motion validator; here they are one object, so
post-processing can never judge a path by a different rule than the planner.

The contract (shared with a 3D voxel checker): :meth:`~GridChecker.is_free`
for a cell, :meth:`~GridChecker.segment_is_free` for a straight motion,
:meth:`~GridChecker.path_is_free` for a polyline and
:meth:`~GridChecker.clearance_at` for the distance of points to the obstacles.

Clearance
---------
``clearance_m`` is the total margin a path must keep from the obstacles, and
an obstacle is the whole of its cell: a LiDAR return may lie anywhere in an
occupied cell's square, so every point of that square may be a trunk. The
margin guarantees that every point of every motion the checker accepts (the
search's moves, RRT's edges, pruned and smoothed segments, mission legs) keeps
``clearance_m`` from every point of every raw obstacle cell: the effective map
blocks each cell whose square comes closer than ``clearance_m`` to an obstacle
cell's square (:func:`~forestnav.maps.morphology.grow`), and the line walker
accepts only motions that touch no blocked cell.

A map may already be inflated (``GridMap.inflation_m``, e.g. by ``forestnav
ingest --inflate``): the two margins never stack. With the obstacles before
inflation known (``GridMap.obstacles``), the effective map is the map's own
blocked cells plus the margin of ``max(clearance_m, inflation_m)`` grown from the
raw obstacles; without them, the inflated map is grown by the difference
(a point outside the inflated cells keeps ``inflation_m`` already).

Clearances are always measured the same way, to the raw obstacles (cells
blocked before any inflation, unknown cells included): the distance in metres
from a point to the nearest point of the nearest such cell's square
(:mod:`forestnav.collision.clearance`), 0 inside one.
"""

from __future__ import annotations

import enum
import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from forestnav.collision.clearance import (
    cell_clearance_kernel,
    clearance_kernel,
    min_clearance_along,
)
from forestnav.collision.segment import segment_free_rule, segments_free_kernel
from forestnav.errors import InvalidParameterError
from forestnav.geometry import resample
from forestnav.maps.grid import GridMap
from forestnav.maps.morphology import grow

__all__ = ["CLEARANCE_SPACING", "CellState", "GridChecker", "as_checker", "kept_checkers"]

#: sample spacing (cells) of :meth:`GridChecker.min_clearance` along a path
CLEARANCE_SPACING = 0.1


class CellState(enum.Enum):
    """What a cell is to the checker."""

    FREE = "free"
    OUT_OF_BOUNDS = "out_of_bounds"
    #: inside an obstacle or unknown space (blocked before any inflation)
    BLOCKED = "blocked"
    #: free space, but closer to an obstacle than the clearance margin
    IN_MARGIN = "in_margin"


class GridChecker:
    """State and motion validity on one grid for one clearance and one move rule.

    Parameters
    ----------
    grid
        The map, used as given (never modified).
    clearance_m
        Total margin in metres from the raw obstacles (see the module docstring).
    corner_cutting
        The move rule: ``False`` (default) judges motions by the strict rule of
        :mod:`forestnav.collision.segment` (obstacles are closed squares, so a
        diagonal move needs both orthogonal neighbours free); ``True`` by the
        touching rule (obstacles are open squares), which is what a
        corner-cutting search allows.

    Use :meth:`for_map` to share one checker between calls on the same map.

    Examples
    --------
    >>> occ = np.zeros((5, 5), bool); occ[2, 2] = True
    >>> ch = GridChecker(GridMap(occ), clearance_m=1.0)
    >>> ch.cell_state((2, 2)).name, ch.cell_state((2, 1)).name, ch.cell_state((0, 0)).name
    ('BLOCKED', 'IN_MARGIN', 'FREE')
    >>> ch.segment_is_free((0, 0), (4, 0)), ch.segment_is_free((0, 1), (4, 1))
    (True, False)
    >>> ch.clearance_at([[0, 0], [2, 0], [2, 1.5], [2, 2]]).round(3).tolist()
    [2.121, 1.5, 0.0, 0.0]
    """

    dim = 2

    def __init__(self, grid: GridMap, clearance_m: float = 0.0, *, corner_cutting: bool = False):
        if not isinstance(grid, GridMap):
            raise InvalidParameterError(f"grid must be a GridMap, got {type(grid).__name__}")
        c = float(clearance_m)
        if not math.isfinite(c) or c < 0:
            raise InvalidParameterError(
                f"clearance_m must be a finite number >= 0 metres, got {clearance_m!r}"
            )
        self.grid = grid
        self.clearance_m = c
        self.corner_cutting = bool(corner_cutting)
        #: the walker's rule: closed obstacle squares unless corners may be cut
        self.closed = not self.corner_cutting
        self.added_m = max(0.0, c - grid.inflation_m)
        self.occupancy = self._effective(grid, c)
        self._labels: NDArray[np.int32] | None = None

    # ------------------------------------------------------------ construction
    @staticmethod
    def _effective(grid: GridMap, c: float) -> NDArray[np.bool_]:
        res = grid.resolution
        if grid.obstacles is not None or grid.inflation_m == 0:
            # the raw obstacles are known: the margin is grown from them, at least the
            # map's own inflation (a map written before the margin kept whole cells
            # clear is then made safe too)
            need = max(c, grid.inflation_m)
            occ = grid.occupancy
            if need > 0:
                occ = occ | grow(grid.raw_occupancy, need / res, what=_what(grid, need))
        elif c > grid.inflation_m + 1e-12:
            # inflated, raw obstacles unknown: grow the inflated map by what is missing
            # (a point outside the inflated cells keeps inflation_m from the raw
            # obstacles, so one more c - inflation_m from those cells makes c)
            extra = c - grid.inflation_m
            occ = grid.occupancy | grow(grid.occupancy, extra / res, what=_what(grid, extra))
        else:
            occ = grid.occupancy
        out = np.ascontiguousarray(occ, dtype=np.bool_)
        out.setflags(write=False)
        return out

    @classmethod
    def for_map(
        cls, grid: GridMap, clearance_m: float = 0.0, *, corner_cutting: bool = False
    ) -> GridChecker:
        """The checker of ``grid`` for this clearance and rule, built on first use and kept.

        Checkers are kept per map object (while the map lives) and per
        ``(clearance_m, corner_cutting)``, so a planner, its post-processing,
        the metrics and the exporter share one.
        """
        per_map = kept_checkers(grid)
        key = (float(clearance_m), bool(corner_cutting))
        checker = per_map.get(key)
        if checker is None:
            checker = cls(grid, clearance_m, corner_cutting=corner_cutting)
            per_map[key] = checker
            if len(per_map) > 8:
                per_map.pop(next(iter(per_map)))
        return checker

    @property
    def margin_to_raw_m(self) -> float:
        """The distance every accepted motion keeps from the map's raw obstacle cells, metres.

        ``max(clearance_m, inflation_m)`` when the raw obstacles are known; for an
        inflated map without them (its raw cells are its inflated ones), what the
        clearance adds beyond the map's own inflation.
        """
        g = self.grid
        if g.obstacles is None and g.inflation_m > 0:
            return max(0.0, self.clearance_m - g.inflation_m)
        return max(self.clearance_m, g.inflation_m)

    # ------------------------------------------------------------------ cells
    @property
    def shape(self) -> tuple[int, int]:
        """``(H, W)`` of the map."""
        return self.grid.shape

    def in_bounds(self, cell: ArrayLike) -> bool:
        """True when integer cell ``(x, y)`` lies on the map."""
        x, y = (int(v) for v in np.asarray(cell).ravel()[:2])
        return 0 <= x < self.grid.width and 0 <= y < self.grid.height

    def is_free(self, cell: ArrayLike) -> bool:
        """True when cell ``(x, y)`` is on the map and keeps the clearance."""
        x, y = (int(v) for v in np.asarray(cell).ravel()[:2])
        return self.in_bounds((x, y)) and not bool(self.occupancy[y, x])

    def cell_state(self, cell: ArrayLike) -> CellState:
        """Whether ``(x, y)`` is free, off the map, blocked, or free but inside the margin."""
        if isinstance(cell, tuple) and len(cell) == 2 and type(cell[0]) is int is type(cell[1]):
            x, y = cell  # the common case, without numpy
        else:
            x, y = (int(v) for v in np.asarray(cell).ravel()[:2])
        h, w = self.occupancy.shape
        if not (0 <= x < w and 0 <= y < h):
            return CellState.OUT_OF_BOUNDS
        if not self.occupancy[y, x]:
            return CellState.FREE
        # (on an inflated map whose raw obstacles are unknown, every blocked cell is BLOCKED)
        if self.grid.raw_occupancy[y, x]:
            return CellState.BLOCKED
        return CellState.IN_MARGIN

    # ---------------------------------------------------------------- motions
    def segment_is_free(self, a: ArrayLike, b: ArrayLike) -> bool:
        """True when the straight motion from ``a`` to ``b`` (continuous cells) is valid."""
        ax, ay = (float(v) for v in np.asarray(a, dtype=np.float64).ravel()[:2])
        bx, by = (float(v) for v in np.asarray(b, dtype=np.float64).ravel()[:2])
        return bool(segment_free_rule(self.occupancy, ax, ay, bx, by, self.closed))

    def segments_are_free(self, a: ArrayLike, b: ArrayLike) -> NDArray[np.bool_]:
        """Batched :meth:`segment_is_free` for ``(N, 2)`` start and end points."""
        aa = np.ascontiguousarray(np.asarray(a, dtype=np.float64).reshape(-1, 2))
        bb = np.ascontiguousarray(np.asarray(b, dtype=np.float64).reshape(-1, 2))
        if aa.shape != bb.shape:
            raise InvalidParameterError(
                f"start and end arrays differ in shape: {aa.shape} vs {bb.shape}"
            )
        return segments_free_kernel(self.occupancy, aa, bb, self.closed)

    def path_is_free(self, points: ArrayLike) -> bool:
        """True when every segment of the polyline ``points`` is valid (an empty path is not)."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        if pts.shape[0] == 0:
            return False
        if pts.shape[0] == 1:
            return self.segment_is_free(pts[0], pts[0])
        return bool(self.segments_are_free(pts[:-1], pts[1:]).all())

    # -------------------------------------------------------------- clearance
    def clearance_at(self, points: ArrayLike) -> NDArray[np.float64]:
        """Distance in metres from each point to the nearest raw obstacle cell (its square).

        Cells outside the map do not count (the planners never leave the map,
        and counting its edge would make every corner start look unsafe); a map
        without obstacles gives ``inf``. Exact, by a local search around each
        point (:mod:`forestnav.collision.clearance`).
        """
        pts = np.ascontiguousarray(np.asarray(points, dtype=np.float64).reshape(-1, 2))
        return clearance_kernel(self.grid.raw_occupancy, pts) * self.grid.resolution

    def cell_clearance(self, cells: ArrayLike) -> NDArray[np.float64]:
        """Distance in metres from the whole square of each cell ``(x, y)`` to the raw obstacles.

        The clearance the margin judges a cell by: a cell is in the margin when
        this is below ``clearance_m`` (0 for an obstacle cell and its neighbours).
        """
        c = np.ascontiguousarray(np.asarray(cells, dtype=np.int64).reshape(-1, 2))
        return cell_clearance_kernel(self.grid.raw_occupancy, c) * self.grid.resolution

    def min_clearance(self, path: ArrayLike, spacing: float = CLEARANCE_SPACING) -> float:
        """Smallest :meth:`clearance_at` over points every <= ``spacing`` cells along ``path``.

        Computed without searching every sample
        (:func:`~forestnav.collision.clearance.min_clearance_along`); the value
        is the exact minimum over the samples.
        """
        p = np.asarray(path, dtype=np.float64).reshape(-1, 2)
        if p.shape[0] == 0:
            return math.nan
        pts = np.ascontiguousarray(resample(p, spacing))
        return float(min_clearance_along(self.grid.raw_occupancy, pts)) * self.grid.resolution

    def components(self) -> NDArray[np.int32]:
        """Connected components of the free cells under the move rule (0 = blocked; cached).

        Without corner cutting the cells a free motion touches form a 4-connected
        chain, so 4-connectivity is exact; with corner cutting diagonal contact
        connects too.
        """
        if self._labels is None:
            self._labels = self.grid.with_occupancy(self.occupancy).components(
                corner_cutting=self.corner_cutting
            )
        return self._labels

    def connected(self, a: ArrayLike, b: ArrayLike) -> bool:
        """True when cells ``a`` and ``b`` are free and some valid path joins them."""
        if not (self.is_free(a) and self.is_free(b)):
            return False
        lab = self.components()
        (ax, ay), (bx, by) = (tuple(int(v) for v in np.asarray(c).ravel()[:2]) for c in (a, b))
        return bool(lab[ay, ax] == lab[by, bx] != 0)

    def __repr__(self) -> str:
        g = self.grid
        return (
            f"GridChecker({g.width}x{g.height} cells of {g.resolution:g} m, "
            f"clearance_m={self.clearance_m:g}, corner_cutting={self.corner_cutting})"
        )


def _what(grid: GridMap, margin_m: float) -> str:
    return (
        f"the clearance margin of {margin_m:g} m on the {grid.width}x{grid.height} map "
        f"({margin_m / grid.resolution:g} cells)"
    )


def kept_checkers(m: Any) -> dict[Any, Any]:
    """The checkers that ``for_map`` keeps for the map ``m`` (2D or 3D): held by the map.

    Not a weak dictionary keyed by the maps: a checker holds its map, so that
    dictionary's values would keep their keys alive, and no map planned on
    through ``for_map`` would ever be freed (a server or a campaign loading map
    after map grows without bound). A map and its checkers form a cycle that the
    garbage collector frees once nothing else holds them.
    """
    d = m.__dict__  # (the maps are frozen dataclasses: this is not one of their fields)
    got = d.get("_checkers")
    if got is None:
        got = d.setdefault("_checkers", {})
    return got


def as_checker(obj: GridChecker | GridMap) -> GridChecker:
    """``obj`` itself, or the shared checker of a map without clearance."""
    if isinstance(obj, GridChecker):
        return obj
    if isinstance(obj, GridMap):
        return GridChecker.for_map(obj)
    raise InvalidParameterError(f"expected a GridChecker or a GridMap, got {type(obj).__name__}")
