"""Planning: problems, results, configs, the compiled search kernel and its planners.

* :mod:`~forestnav.planning.problem`: :class:`PlanningProblem` (a validity
  checker, a start and a goal) and :class:`Status`;
* :mod:`~forestnav.planning.result`: :class:`PlanResult`, :class:`SearchStats`;
* :mod:`~forestnav.planning.config`: parameters with units, ranges and docs;
  the validity and post-processing configs every plan has;
* :mod:`~forestnav.planning.grid_search`: A*, Dijkstra, weighted A*, the
  paper's improved A* and Theta*, policies of one compiled kernel
  (:mod:`~forestnav.planning._kernel`, :mod:`~forestnav.planning._heap`);
* :mod:`~forestnav.planning.rrt`, :mod:`~forestnav.planning.apf`: the paper's
  sampling and potential-field baselines.
"""

from forestnav.planning.grid_search import (
    AStarConfig,
    DijkstraConfig,
    ImprovedAStarConfig,
    ThetaStarConfig,
    WeightedAStarConfig,
    plan_astar,
    plan_dijkstra,
    plan_improved_astar,
    plan_theta_star,
    plan_weighted_astar,
)
from forestnav.planning.problem import PlanningProblem, Status
from forestnav.planning.result import PlanResult, SearchStats

__all__ = [
    "AStarConfig",
    "DijkstraConfig",
    "ImprovedAStarConfig",
    "PlanResult",
    "PlanningProblem",
    "SearchStats",
    "Status",
    "ThetaStarConfig",
    "WeightedAStarConfig",
    "plan_astar",
    "plan_dijkstra",
    "plan_improved_astar",
    "plan_theta_star",
    "plan_weighted_astar",
]
