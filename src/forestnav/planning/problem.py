"""Problems, results and statuses shared by every planner."""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from forestnav.errors import ProblemError
from forestnav.maps.grid import GridMap

__all__ = ["PlanResult", "PlanningProblem", "SearchStats", "Status"]


class Status(enum.Enum):
    """Outcome of a planner run. Expected failures are statuses, not exceptions."""

    SUCCESS = "success"
    START_BLOCKED = "start_blocked"
    GOAL_BLOCKED = "goal_blocked"
    OUT_OF_BOUNDS = "out_of_bounds"
    NO_PATH = "no_path"
    ITERATION_LIMIT = "iteration_limit"
    LOCAL_MINIMUM = "local_minimum"

    @property
    def ok(self) -> bool:
        """True for :attr:`SUCCESS`."""
        return self is Status.SUCCESS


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
    return (int(arr[0]), int(arr[1]))


@dataclass(frozen=True)
class PlanningProblem:
    """A grid, a start cell and a goal cell ``(x, y)`` (x = column, y = row from the top).

    The grid is never modified by a planner. :meth:`check` returns the status that
    the problem fails with before any search (``None`` when it is well posed).
    """

    grid: GridMap
    start: tuple[int, int]
    goal: tuple[int, int]

    def __init__(self, grid: GridMap, start: ArrayLike, goal: ArrayLike) -> None:
        if not isinstance(grid, GridMap):
            raise ProblemError(f"grid must be a GridMap, got {type(grid).__name__}")
        object.__setattr__(self, "grid", grid)
        object.__setattr__(self, "start", _cell(start, "start"))
        object.__setattr__(self, "goal", _cell(goal, "goal"))

    def check(self) -> Status | None:
        g = self.grid
        for c in (self.start, self.goal):
            if not (0 <= c[0] < g.width and 0 <= c[1] < g.height):
                return Status.OUT_OF_BOUNDS
        if g.occupancy[self.start[1], self.start[0]]:
            return Status.START_BLOCKED
        if g.occupancy[self.goal[1], self.goal[0]]:
            return Status.GOAL_BLOCKED
        return None

    def describe_failure(self, status: Status) -> str:
        """A one-line explanation of a pre-search failure status."""
        g = self.grid
        if status is Status.OUT_OF_BOUNDS:
            bad = "start" if not g.in_bounds(*self.start) else "goal"
            c = self.start if bad == "start" else self.goal
            return (
                f"{bad} {c[0]},{c[1]} is off the {g.width}x{g.height} map "
                f"(x must be 0..{g.width - 1}, y 0..{g.height - 1})"
            )
        if status is Status.START_BLOCKED:
            return (
                f"start {self.start[0]},{self.start[1]} is inside an obstacle: choose a free cell"
            )
        if status is Status.GOAL_BLOCKED:
            return f"goal {self.goal[0]},{self.goal[1]} is inside an obstacle: choose a free cell"
        if status is Status.NO_PATH:
            return "no collision-free path joins start and goal"
        if status is Status.ITERATION_LIMIT:
            return (
                "the planner stopped at its iteration or expansion limit before reaching the goal"
            )
        if status is Status.LOCAL_MINIMUM:
            return "the potential field got stuck in a local minimum"
        return status.value


@dataclass
class SearchStats:
    """Search statistics.

    ``expanded``: nodes closed (popped from the open list and expanded; for RRT
    and APF the number of iterations / steps). ``generated``: nodes pushed onto
    the open list (RRT: nodes added to the tree). ``time_s``: wall time of the
    planner call in seconds (search plus any post-processing of a pipeline).
    ``cost``: cost of the returned grid path (octile cost for the A* family,
    Euclidean length for any-angle planners), ``inf`` without a path.
    """

    expanded: int = 0
    generated: int = 0
    iterations: int = 0
    time_s: float = 0.0
    cost: float = math.inf
    stage_times: dict[str, float] = field(default_factory=dict)


@dataclass
class PlanResult:
    """The outcome of one planner call.

    ``path`` is the final path as an ``(N, 2)`` float array of cell points (x, y);
    ``path_world`` the same in world metres. For pipelines, ``stages`` holds the
    intermediate paths (``"raw"``, ``"pruned"``, ``"smoothed"``); ``flags`` holds
    notes such as ``"smoothing_fallback"``. ``params`` records the configuration
    (including the seed of stochastic planners).
    """

    status: Status
    planner: str
    path: NDArray[np.float64]
    path_world: NDArray[np.float64]
    stats: SearchStats
    params: dict[str, Any] = field(default_factory=dict)
    stages: dict[str, NDArray[np.float64]] = field(default_factory=dict)
    flags: dict[str, Any] = field(default_factory=dict)
    message: str = ""

    @property
    def ok(self) -> bool:
        return self.status is Status.SUCCESS

    @classmethod
    def failure(
        cls,
        problem: PlanningProblem,
        planner: str,
        status: Status,
        stats: SearchStats | None = None,
        params: dict[str, Any] | None = None,
    ) -> PlanResult:
        empty = np.zeros((0, 2), dtype=np.float64)
        return cls(
            status,
            planner,
            empty,
            empty.copy(),
            stats or SearchStats(),
            dict(params or {}),
            message=problem.describe_failure(status),
        )

    @classmethod
    def success(
        cls,
        problem: PlanningProblem,
        planner: str,
        path: ArrayLike,
        stats: SearchStats,
        params: dict[str, Any] | None = None,
    ) -> PlanResult:
        p = np.asarray(path, dtype=np.float64).reshape(-1, 2)
        return cls(
            Status.SUCCESS, planner, p, problem.grid.cell_to_world(p), stats, dict(params or {})
        )
