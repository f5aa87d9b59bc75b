"""Planning problems (on grids and on voxel maps) and the statuses every planner returns."""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from typing import Any, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from forestnav.collision.checker import CellState, GridChecker
from forestnav.collision.protocol import Checker
from forestnav.collision.voxel import VoxelChecker
from forestnav.errors import ProblemError
from forestnav.maps.grid import GridMap
from forestnav.maps.voxel import VoxelMap

__all__ = ["PlanningProblem", "Status", "endpoint_status"]


class Status(enum.Enum):
    """Outcome of a planner run. Expected failures are statuses, not exceptions."""

    SUCCESS = "success"
    #: the start cell is inside an obstacle or unknown space
    START_BLOCKED = "start_blocked"
    #: the goal cell is inside an obstacle or unknown space
    GOAL_BLOCKED = "goal_blocked"
    #: the start cell is free, but closer to an obstacle than the clearance margin
    START_IN_MARGIN = "start_in_margin"
    #: the goal cell is free, but closer to an obstacle than the clearance margin
    GOAL_IN_MARGIN = "goal_in_margin"
    OUT_OF_BOUNDS = "out_of_bounds"
    NO_PATH = "no_path"
    ITERATION_LIMIT = "iteration_limit"
    #: the planner's time budget (``max_time_s``) ran out before it reached the goal
    TIME_LIMIT = "time_limit"
    LOCAL_MINIMUM = "local_minimum"

    @property
    def ok(self) -> bool:
        """True for :attr:`SUCCESS`."""
        return self is Status.SUCCESS

    @property
    def bad_input(self) -> bool:
        """True for the statuses that mean the query itself is wrong (start/goal unusable)."""
        return self in _BAD_INPUT


_BAD_INPUT = frozenset(
    {
        Status.START_BLOCKED,
        Status.GOAL_BLOCKED,
        Status.START_IN_MARGIN,
        Status.GOAL_IN_MARGIN,
        Status.OUT_OF_BOUNDS,
    }
)


def _cell(value: ArrayLike, name: str, dim: int) -> tuple[int, ...]:
    """An integer cell ``(x, y)`` or voxel ``(x, y, z)``, or a one-line error."""
    if type(value) is tuple and len(value) == dim and type(value[0]) is int is type(value[1]):
        if dim == 2 or type(value[2]) is int:
            return value  # the most common case: a tuple of plain ints
    if (
        isinstance(value, tuple | list)
        and len(value) == dim
        and all(isinstance(v, int | np.integer) and not isinstance(v, bool) for v in value)
    ):
        return tuple(int(v) for v in value)  # the common case, without numpy
    what = "x,y" if dim == 2 else "x,y,z"
    kind = "cell" if dim == 2 else "voxel"
    try:
        arr = np.asarray(value, dtype=np.float64).ravel()
    except (TypeError, ValueError):
        raise ProblemError(f"{name} must be {_COUNT[dim]} numbers {what}, got {value!r}") from None
    if arr.size != dim:
        extra = "" if dim == 2 else " (a voxel)"
        raise ProblemError(f"{name} must be {_COUNT[dim]} numbers {what}{extra}, got {value!r}")
    if not np.isfinite(arr).all():
        raise ProblemError(f"{name} must be finite, got {tuple(arr.tolist())}")
    if not np.all(arr == np.round(arr)):
        raise ProblemError(
            f"{name} must be integer {kind} coordinates {what}, got {tuple(arr.tolist())}"
        )
    if np.abs(arr).max() > 2**62:
        raise ProblemError(f"{name} is far off any map, got {tuple(arr.tolist())}")
    return tuple(int(v) for v in arr)


_COUNT = {2: "two", 3: "three"}

_FREE = CellState.FREE

#: the checker classes themselves (a subclass takes the general path)
_CHECKERS = frozenset({GridChecker, VoxelChecker})


def endpoint_status(start: CellState, goal: CellState) -> Status | None:
    """The status of a query whose start and goal cells (or voxels) are in these states.

    Off the map first, then inside an obstacle or unknown space, then inside the
    clearance margin (start before goal); ``None`` when both are free. The one
    rule of the 2D and the 3D problems.
    """
    if CellState.OUT_OF_BOUNDS in (start, goal):
        return Status.OUT_OF_BOUNDS
    if start is CellState.BLOCKED:
        return Status.START_BLOCKED
    if goal is CellState.BLOCKED:
        return Status.GOAL_BLOCKED
    if start is CellState.IN_MARGIN:
        return Status.START_IN_MARGIN
    if goal is CellState.IN_MARGIN:
        return Status.GOAL_IN_MARGIN
    return None


@dataclass(frozen=True, init=False)
class PlanningProblem:
    """A validity checker, a start and a goal: cells ``(x, y)`` or voxels ``(x, y, z)``.

    Built from a checker (:class:`~forestnav.collision.GridChecker`,
    :class:`~forestnav.collision.voxel.VoxelChecker`), or from a map and the
    checker's settings (``clearance_m``, ``corner_cutting`` and, on a voxel
    map, ``min_height_m``, ``max_height_m``, ``max_climb_deg``), in which case
    the map's shared checker is used (``for_map``). x is the column, y the row
    from the top, z the layer from the bottom. The map is never modified by a
    planner. :meth:`check` returns the status that the problem fails with
    before any search (``None`` when it is well posed).

    Examples
    --------
    >>> occ = np.zeros((3, 4), bool); occ[1, 1] = True
    >>> p = PlanningProblem(GridMap(occ), (0, 0), (1, 1))
    >>> p.check().name, p.describe_failure(p.check())  # doctest: +NORMALIZE_WHITESPACE
    ('GOAL_BLOCKED', 'goal 1,1 is inside an obstacle or unknown space: choose a free cell
    (the nearest free one is 1,0, 1.00 m away)')
    >>> p = PlanningProblem(GridMap(occ), (1, 0), (3, 2), clearance_m=1.0)
    >>> print(p.describe_failure(p.check()).replace(": ", ":\\n"))  # doctest: +NORMALIZE_WHITESPACE
    start 1,0:
    its cell comes within 0 m of an obstacle, closer than clearance_m=1:
    choose a cell farther from the obstacles (the nearest one that keeps it is 3,0,
    2.00 m away) or lower clearance_m
    >>> occ = np.zeros((2, 3, 4), bool); occ[1, 1, 1] = True
    >>> p = PlanningProblem(VoxelMap(occ), (0, 0, 0), (1, 1, 1))
    >>> p.check().name, p.describe_failure(p.check())  # doctest: +NORMALIZE_WHITESPACE
    ('GOAL_BLOCKED', 'goal 1,1,1 is inside an obstacle or unknown space: choose a free voxel
    (the nearest free one is 1,1,0, 1.00 m away)')
    """

    checker: Checker
    start: tuple[int, ...]
    goal: tuple[int, ...]

    def __init__(
        self,
        grid: GridMap | VoxelMap | Checker,
        start: ArrayLike,
        goal: ArrayLike,
        **validity: Any,
    ) -> None:
        checker: Checker
        if not validity and type(grid) in _CHECKERS:  # the common case: plan() on a checker
            d = self.__dict__  # (frozen: the fields are set once, here)
            d["checker"] = grid
            dim = cast(Checker, grid).dim
            d["start"] = _cell(start, "start", dim)
            d["goal"] = _cell(goal, "goal", dim)
            return
        if isinstance(grid, GridChecker | VoxelChecker):
            if any(v for v in validity.values()):
                raise ProblemError("give the validity settings to the checker or here, not both")
            checker = grid
        elif isinstance(grid, GridMap):
            checker = GridChecker.for_map(
                grid,
                validity.pop("clearance_m", 0.0),
                corner_cutting=validity.pop("corner_cutting", False),
            )
            if validity:
                raise ProblemError(f"{sorted(validity)[0]} applies to voxel maps only")
        elif isinstance(grid, VoxelMap):
            checker = VoxelChecker.for_map(grid, **validity)
        else:
            raise ProblemError(f"grid must be a GridMap or a VoxelMap, got {type(grid).__name__}")
        object.__setattr__(self, "checker", checker)
        object.__setattr__(self, "start", _cell(start, "start", checker.dim))
        object.__setattr__(self, "goal", _cell(goal, "goal", checker.dim))

    @property
    def dim(self) -> int:
        """2 on a grid, 3 on a voxel map."""
        return self.checker.dim

    def to_world(self, points: ArrayLike) -> NDArray[np.float64]:
        """Cell (voxel) points to world metres in the map's frame."""
        if self.dim == 2:
            return self.grid.cell_to_world(points)
        return self.grid.voxel_to_world(points)

    @property
    def grid(self) -> Any:
        """The map as given (the checker knows the clearance-inflated one)."""
        return self.checker.grid

    def check(self) -> Status | None:
        """The status the problem fails with before any search, or ``None``."""
        ch = self.checker
        s, g = ch.cell_state(self.start), ch.cell_state(self.goal)
        if s is _FREE and g is _FREE:  # the common case
            return None
        return endpoint_status(s, g)

    def _margin_text(self, which: str, cell: tuple[int, ...]) -> str:
        ch = self.checker
        d = float(ch.cell_clearance([cell])[0])
        inflation = ch.grid.inflation_m
        if self.dim == 3:
            why = f"clearance_m={max(ch.clearance_m, inflation):g}"
        elif ch.clearance_m <= inflation:
            why = f"the map's own inflation of {inflation:g} m"
        elif inflation > 0:
            why = f"clearance_m={ch.clearance_m:g} (the map is inflated by {inflation:g} m of it)"
        else:
            why = f"clearance_m={ch.clearance_m:g}"
        kind = "cell" if self.dim == 2 else "voxel"
        return (
            f"{which} {_text(cell)}: its {kind} comes within {d:.3g} m of an obstacle, "
            f"closer than {why}: choose a {kind} farther from the obstacles"
            f"{self._nearest_text(cell, 'one that keeps it')} or lower clearance_m"
        )

    def _nearest_text(self, cell: tuple[int, ...], what: str) -> str:
        near = nearest_free(self.checker.occupancy, cell)
        if near is None:
            return ""
        d = math.dist(near, cell) * self.grid.resolution
        return f" (the nearest {what} is {_text(near)}, {d:.2f} m away)"

    def _off_map_text(self) -> str:
        ch = self.checker
        out = CellState.OUT_OF_BOUNDS
        bad = "start" if ch.cell_state(self.start) is out else "goal"
        c = self.start if bad == "start" else self.goal
        g = self.grid
        if self.dim == 2:
            return (
                f"{bad} {_text(c)} is off the {g.width}x{g.height} map "
                f"(x must be 0..{g.width - 1}, y 0..{g.height - 1})"
            )
        assert isinstance(ch, VoxelChecker)
        if ch.outside_heights(c):
            h = float(g.layer_heights()[c[2]])
            lo = "-inf" if ch.min_height_m is None else f"{ch.min_height_m:g}"
            hi = "inf" if ch.max_height_m is None else f"{ch.max_height_m:g}"
            return (
                f"{bad} {_text(c)} lies {h:.3g} m above ground, outside the "
                f"height limits {lo}..{hi} m (min_height_m, max_height_m)"
            )
        return (
            f"{bad} {_text(c)} is off the {g.nx}x{g.ny}x{g.nz} voxel map "
            f"(x must be 0..{g.nx - 1}, y 0..{g.ny - 1}, z 0..{g.nz - 1})"
        )

    def describe_failure(self, status: Status) -> str:
        """A one-line explanation of a failure status."""
        kind = "cell" if self.dim == 2 else "voxel"
        if status is Status.OUT_OF_BOUNDS:
            return self._off_map_text()
        if status in (Status.START_BLOCKED, Status.GOAL_BLOCKED):
            which, c = (
                ("start", self.start) if status is Status.START_BLOCKED else ("goal", self.goal)
            )
            return (
                f"{which} {_text(c)} is inside an obstacle or unknown space: choose a free {kind}"
                f"{self._nearest_text(c, 'free one')}"
            )
        if status is Status.START_IN_MARGIN:
            return self._margin_text("start", self.start)
        if status is Status.GOAL_IN_MARGIN:
            return self._margin_text("goal", self.goal)
        if status is Status.NO_PATH:
            climb = getattr(self.checker, "max_climb_deg", 90.0)
            if climb < 90:
                return (
                    "no collision-free path joins start and goal within the climb limit "
                    f"max_climb_deg={climb:g}"
                )
            return "no collision-free path joins start and goal"
        if status is Status.ITERATION_LIMIT:
            return (
                "the planner stopped at its iteration or expansion limit before reaching the goal"
            )
        if status is Status.TIME_LIMIT:
            return (
                "the planner stopped at its time budget (max_time_s) before reaching the goal: "
                "raise max_time_s or leave it unset"
            )
        if status is Status.LOCAL_MINIMUM:
            return "the potential field got stuck in a local minimum"
        return status.value


def nearest_free(occupancy: NDArray[np.bool_], cell: tuple[int, ...]) -> tuple[int, ...] | None:
    """The free cell (voxel) of ``occupancy`` nearest to ``cell`` (Euclidean), or None.

    ``occupancy`` is indexed ``[(z,) y, x]`` and ``cell`` is ``(x, y(, z))``, on the map.
    The search looks in squares (cubes) of growing half-side ``r`` around the cell:
    a free cell found at a distance of at most ``r`` is the nearest of all,
    since every cell outside the window is farther than ``r``. Ties: the first
    in ``[(z,) y, x]`` order.

    >>> occ = np.ones((5, 5), bool); occ[0, 4] = occ[4, 0] = False
    >>> nearest_free(occ, (3, 1)), nearest_free(np.ones((2, 2), bool), (0, 0))
    ((4, 0), None)
    """
    at = np.array(cell[::-1], dtype=np.int64)
    shape = np.array(occupancy.shape, dtype=np.int64)
    r = 8
    while True:
        lo = np.maximum(at - r, 0)
        hi = np.minimum(at + r + 1, shape)
        window = occupancy[tuple(slice(int(a), int(b)) for a, b in zip(lo, hi, strict=True))]
        free = np.argwhere(~window)
        whole = bool((lo == 0).all() and (hi == shape).all())
        if len(free):
            pts = free + lo
            d2 = ((pts - at) ** 2).sum(axis=1)
            k = int(np.argmin(d2))
            if d2[k] <= r * r or whole:
                return tuple(int(v) for v in pts[k][::-1])
        if whole:
            return None
        r *= 2


def _text(cell: tuple[int, ...]) -> str:
    return ",".join(str(v) for v in cell)
