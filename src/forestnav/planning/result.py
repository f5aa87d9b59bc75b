"""Results of planners: frozen values with a status, the path and the search statistics."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from forestnav.config import BaseConfig
from forestnav.planning.problem import PlanningProblem, Status

__all__ = [
    "PlanResult",
    "SearchStats",
    "precheck",
    "resolved_params",
    "resolved_params_of",
    "searched",
]


@dataclass(frozen=True)
class SearchStats:
    """Search statistics.

    ``expanded``: nodes closed (popped from the open list and expanded; for RRT
    and APF the number of iterations / steps). This is how the paper's "nodes
    traversed" is read. ``generated``: nodes pushed onto the open list (RRT:
    nodes added to the tree). ``time_s``: wall time of the planner call in
    seconds (search plus any post-processing). ``cost``: cost of the returned
    grid path (octile cost for the A* family, Euclidean length for any-angle
    planners), ``inf`` without a path. ``stage_times``: seconds per stage
    (``search``, ``prune``, ``smooth``).
    """

    expanded: int = 0
    generated: int = 0
    iterations: int = 0
    time_s: float = 0.0
    cost: float = math.inf
    stage_times: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True, eq=False)
class PlanResult:
    """The outcome of one planner call.

    ``path`` is the final path as an ``(N, 2)`` float array of cell points (x, y),
    or ``(N, 3)`` voxel points (x, y, z) on a voxel map; ``path_world`` the same
    in world metres (Z above ground in 3D). After post-processing, ``stages``
    holds the intermediate paths (``"raw"``, ``"pruned"``, ``"smoothed"``) and
    ``flags`` notes such as ``"smoothing_fallback"``. ``params`` records the
    resolved configuration (every search, validity and post-processing field,
    and the seed of stochastic planners). ``message`` explains a failure.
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
        """True for a successful plan."""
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
        """A result without a path (``(0, dim)`` arrays); ``message`` from
        :meth:`PlanningProblem.describe_failure`."""
        empty = np.zeros((0, problem.dim), dtype=np.float64)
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
        """A successful result; ``path_world`` from the map's frame."""
        p = np.asarray(path, dtype=np.float64).reshape(-1, problem.dim)
        return cls(Status.SUCCESS, planner, p, problem.to_world(p), stats, dict(params or {}))


def searched(
    planner: str,
    path: NDArray[np.float64],
    world: NDArray[np.float64],
    expanded: int,
    generated: int,
    time_s: float,
    cost: float,
    params: dict[str, Any],
) -> PlanResult:
    """The successful result of a search, as ``PlanResult(Status.SUCCESS, planner, path,
    world, SearchStats(expanded, generated, expanded, time_s, cost, {"search": time_s}),
    params)`` builds it, without the frozen classes' per-field ``__setattr__`` (a
    search's result is made once per query: this is a fifth of ``plan()``'s Python)."""
    stats = object.__new__(SearchStats)
    stats.__dict__.update(
        expanded=expanded,
        generated=generated,
        iterations=expanded,
        time_s=time_s,
        cost=cost,
        stage_times={"search": time_s},
    )
    res = object.__new__(PlanResult)
    res.__dict__.update(
        status=Status.SUCCESS,
        planner=planner,
        path=path,
        path_world=world,
        stats=stats,
        params=params,
        stages={},
        flags={},
        message="",
    )
    return res


def resolved_params(planner: str, config: BaseConfig, problem: PlanningProblem) -> dict[str, Any]:
    """The configuration a planner ran with: its name, its config and the validity settings."""
    return resolved_params_of(planner, config, problem.checker)


def resolved_params_of(planner: str, config: BaseConfig, ch: Any) -> dict[str, Any]:
    """:func:`resolved_params` from the problem's checker (in 3D with its heights and climb)."""
    out = {
        "planner": planner,
        **config.as_dict(),
        "clearance_m": ch.clearance_m,
        "corner_cutting": ch.corner_cutting,
    }
    if ch.dim == 3:
        out.update(
            min_height_m=ch.min_height_m,
            max_height_m=ch.max_height_m,
            max_climb_deg=ch.max_climb_deg,
        )
    return out


def precheck(
    planner: str, config: BaseConfig, problem: PlanningProblem
) -> tuple[dict[str, Any], PlanResult | None]:
    """What every planner does first: its resolved parameters, and the failure result of a
    problem that fails :meth:`PlanningProblem.check` (``None`` when it is well posed)."""
    params = resolved_params(planner, config, problem)
    status = problem.check()
    if status is None:
        return params, None
    return params, PlanResult.failure(problem, planner, status, params=params)
