"""Planning problems and the statuses every planner returns."""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from forestnav.collision.checker import CellState, GridChecker
from forestnav.errors import ProblemError
from forestnav.maps.grid import GridMap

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


def _cell(value: ArrayLike, name: str) -> tuple[int, int]:
    if (
        isinstance(value, tuple | list)
        and len(value) == 2
        and isinstance(value[0], int | np.integer)
        and isinstance(value[1], int | np.integer)
    ):
        return (int(value[0]), int(value[1]))  # the common case, without numpy
    try:
        arr = np.asarray(value, dtype=np.float64).ravel()
    except (TypeError, ValueError):
        raise ProblemError(f"{name} must be two numbers x,y, got {value!r}") from None
    if arr.size != 2:
        raise ProblemError(f"{name} must be two numbers x,y, got {value!r}")
    if not np.isfinite(arr).all():
        raise ProblemError(f"{name} must be finite, got {tuple(arr.tolist())}")
    if not np.all(arr == np.round(arr)):
        raise ProblemError(
            f"{name} must be integer cell coordinates x,y, got {tuple(arr.tolist())}"
        )
    if np.abs(arr).max() > 2**62:
        raise ProblemError(f"{name} is far off any map, got {tuple(arr.tolist())}")
    return (int(arr[0]), int(arr[1]))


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
    """A validity checker, a start cell and a goal cell ``(x, y)`` (x = column, y = row).

    Built from a :class:`~forestnav.collision.GridChecker`, or from a map and
    the checker's settings (``clearance_m``, ``corner_cutting``), in which case
    the map's shared checker is used (:meth:`GridChecker.for_map`). The map is
    never modified by a planner. :meth:`check` returns the status that the
    problem fails with before any search (``None`` when it is well posed).

    Examples
    --------
    >>> occ = np.zeros((3, 4), bool); occ[1, 1] = True
    >>> p = PlanningProblem(GridMap(occ), (0, 0), (1, 1))
    >>> p.check().name, p.describe_failure(p.check())
    ('GOAL_BLOCKED', 'goal 1,1 is inside an obstacle or unknown space: choose a free cell')
    >>> p = PlanningProblem(GridMap(occ), (1, 0), (3, 2), clearance_m=1.0)
    >>> print(p.describe_failure(p.check()).replace(": ", ":\\n"))
    start 1,0:
    its cell comes within 0 m of an obstacle, closer than clearance_m=1:
    choose a cell farther from the obstacles or lower clearance_m
    """

    checker: GridChecker
    start: tuple[int, int]
    goal: tuple[int, int]

    def __init__(
        self,
        grid: GridMap | GridChecker,
        start: ArrayLike,
        goal: ArrayLike,
        *,
        clearance_m: float = 0.0,
        corner_cutting: bool = False,
    ) -> None:
        if isinstance(grid, GridChecker):
            checker = grid
        elif isinstance(grid, GridMap):
            checker = GridChecker.for_map(grid, clearance_m, corner_cutting=corner_cutting)
        else:
            raise ProblemError(f"grid must be a GridMap, got {type(grid).__name__}")
        object.__setattr__(self, "checker", checker)
        object.__setattr__(self, "start", _cell(start, "start"))
        object.__setattr__(self, "goal", _cell(goal, "goal"))

    @property
    def grid(self) -> GridMap:
        """The map as given (the checker knows the clearance-inflated one)."""
        return self.checker.grid

    def check(self) -> Status | None:
        """The status the problem fails with before any search, or ``None``."""
        ch = self.checker
        return endpoint_status(ch.cell_state(self.start), ch.cell_state(self.goal))

    def _margin_text(self, which: str, cell: tuple[int, int]) -> str:
        ch = self.checker
        d = float(ch.cell_clearance([cell])[0])
        inflation = ch.grid.inflation_m
        if ch.clearance_m <= inflation:
            why = f"the map's own inflation of {inflation:g} m"
        elif inflation > 0:
            why = f"clearance_m={ch.clearance_m:g} (the map is inflated by {inflation:g} m of it)"
        else:
            why = f"clearance_m={ch.clearance_m:g}"
        return (
            f"{which} {cell[0]},{cell[1]}: its cell comes within {d:.3g} m of an obstacle, "
            f"closer than {why}: choose a cell farther from the obstacles or lower clearance_m"
        )

    def describe_failure(self, status: Status) -> str:
        """A one-line explanation of a failure status."""
        g = self.grid
        if status is Status.OUT_OF_BOUNDS:
            bad = "start" if not g.in_bounds(*self.start) else "goal"
            c = self.start if bad == "start" else self.goal
            return (
                f"{bad} {c[0]},{c[1]} is off the {g.width}x{g.height} map "
                f"(x must be 0..{g.width - 1}, y 0..{g.height - 1})"
            )
        if status in (Status.START_BLOCKED, Status.GOAL_BLOCKED):
            which, c = (
                ("start", self.start) if status is Status.START_BLOCKED else ("goal", self.goal)
            )
            return (
                f"{which} {c[0]},{c[1]} is inside an obstacle or unknown space: choose a free cell"
            )
        if status is Status.START_IN_MARGIN:
            return self._margin_text("start", self.start)
        if status is Status.GOAL_IN_MARGIN:
            return self._margin_text("goal", self.goal)
        if status is Status.NO_PATH:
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
