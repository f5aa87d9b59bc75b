"""The planner registry: one table that the CLI, the experiments and the benchmarks read."""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from numpy.typing import ArrayLike

from forestnav.errors import InvalidParameterError
from forestnav.maps.grid import GridMap
from forestnav.planning import astar
from forestnav.planning.config import BaseConfig, make_config
from forestnav.planning.pipeline import ImprovedConfig, plan_improved
from forestnav.planning.problem import PlanningProblem, PlanResult

__all__ = ["REGISTRY", "PlannerSpec", "get_planner", "plan", "planner_names", "run_planner"]


@dataclass(frozen=True)
class PlannerSpec:
    """A registered planner: its function, its config class and a one-line summary."""

    name: str
    func: Callable[..., PlanResult]
    config: type[BaseConfig]
    summary: str
    stochastic: bool = False

    def parameters(self) -> list[tuple[str, str, Any]]:
        """``(name, type, default)`` of every config field."""
        hints = typing.get_type_hints(self.config)
        out = []
        for f in dataclasses.fields(self.config):
            t = hints[f.name]
            if typing.get_origin(t) is typing.Literal:
                tname = "|".join(str(a) for a in typing.get_args(t))
            else:
                tname = getattr(t, "__name__", None) or str(t).replace("typing.", "")
            out.append((f.name, tname, f.default))
        return out


def _registry() -> dict[str, PlannerSpec]:
    from forestnav.planning.apf import APFConfig, plan_apf
    from forestnav.planning.rrt import RRTConfig, plan_rrt

    specs = [
        PlannerSpec(
            "astar",
            astar.plan_astar,
            astar.AStarConfig,
            "traditional A* (Eq. 1), optimal octile path",
        ),
        PlannerSpec(
            "dijkstra",
            astar.plan_dijkstra,
            astar.DijkstraConfig,
            "uniform-cost search (A* with h = 0)",
        ),
        PlannerSpec(
            "weighted_astar",
            astar.plan_weighted_astar,
            astar.WeightedAStarConfig,
            "fixed-weight A*, f = g + w h (the paper's ref. [38])",
        ),
        PlannerSpec(
            "improved_astar",
            astar.plan_improved_astar,
            astar.ImprovedAStarConfig,
            "the paper's improved search only (Eq. 3-6, Optimization 1)",
        ),
        PlannerSpec(
            "improved",
            plan_improved,
            ImprovedConfig,
            "the paper's full algorithm: improved A* + pruning + B-spline",
        ),
        PlannerSpec(
            "theta_star",
            astar.plan_theta_star,
            astar.ThetaStarConfig,
            "Theta*, any-angle A* (Nash et al. 2007)",
        ),
        PlannerSpec(
            "rrt",
            plan_rrt,
            RRTConfig,
            "rapidly-exploring random tree (LaValle 1998)",
            stochastic=True,
        ),
        PlannerSpec("apf", plan_apf, APFConfig, "artificial potential field (Khatib 1986)"),
    ]
    return {s.name: s for s in specs}


REGISTRY: dict[str, PlannerSpec] = _registry()


def planner_names() -> list[str]:
    """Registered planner names, in registry order."""
    return list(REGISTRY)


def get_planner(name: str) -> PlannerSpec:
    """The registered planner ``name``; a one-line error lists the known names."""
    try:
        return REGISTRY[name]
    except KeyError:
        raise InvalidParameterError(
            f"unknown planner {name!r}; known planners: {', '.join(REGISTRY)}"
        ) from None


def run_planner(problem: PlanningProblem, planner: str = "astar", **params: Any) -> PlanResult:
    """Run a registered planner on a problem with keyword (or string) parameters."""
    spec = get_planner(planner)
    cfg = make_config(spec.config, params, planner=planner)
    return spec.func(problem, cfg)


def plan(
    grid: GridMap, start: ArrayLike, goal: ArrayLike, planner: str = "astar", **params: Any
) -> PlanResult:
    """Plan on ``grid`` from ``start`` to ``goal`` (``(x, y)`` cells) with a registered planner.

    Parameters are the planner's config fields as keyword arguments
    (``corner_cutting=True``, ``a=2``, ``k=...``; strings are parsed, so CLI
    ``--set`` values pass straight through). Expected failures (blocked start,
    no path, ...) are statuses of the result; malformed input raises
    :class:`~forestnav.errors.ForestnavError` with a one-line message.

    Examples
    --------
    >>> import numpy as np
    >>> from forestnav import GridMap, plan
    >>> r = plan(GridMap(np.zeros((4, 4), bool)), (0, 0), (3, 3))
    >>> r.status.name, round(r.stats.cost, 4), r.stats.expanded
    ('SUCCESS', 4.2426, 4)
    """
    return run_planner(PlanningProblem(grid, start, goal), planner, **params)
