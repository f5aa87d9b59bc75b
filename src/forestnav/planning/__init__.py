"""Planning: problems, results, the compiled search kernel and its policies."""

from forestnav.planning.astar import (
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
from forestnav.planning.problem import PlanningProblem, PlanResult, SearchStats, Status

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
