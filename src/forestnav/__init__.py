"""forestnav: LiDAR forest maps to short, smooth, collision-free quadrotor paths."""

__version__ = "0.1.0"

from forestnav.maps import GridMap, load_map, save_map
from forestnav.planning import PlanningProblem, PlanResult, SearchStats, Status
from forestnav.planning.registry import REGISTRY, plan

__all__ = [
    "REGISTRY",
    "GridMap",
    "PlanResult",
    "PlanningProblem",
    "SearchStats",
    "Status",
    "__version__",
    "load_map",
    "plan",
    "save_map",
]
