"""forestnav: LiDAR forest maps to short, smooth, collision-free quadrotor paths."""

from forestnav.maps import GridMap, load_map, save_map
from forestnav.planning import PlanningProblem, PlanResult, SearchStats, Status

__all__ = [
    "GridMap",
    "PlanResult",
    "PlanningProblem",
    "SearchStats",
    "Status",
    "load_map",
    "save_map",
]
__version__ = "0.1.0"
