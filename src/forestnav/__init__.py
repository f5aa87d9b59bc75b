"""forestnav: LiDAR forest maps to short, smooth, collision-free quadrotor paths."""

__version__ = "0.1.0"

# first: numba without its scipy.linalg BLAS probe (0.15-0.3 s of start-up)
import forestnav._numba_start  # noqa: F401  (isort: skip)
from forestnav.collision import GridChecker
from forestnav.collision.voxel import VoxelChecker
from forestnav.maps import GridMap, load_map, save_map
from forestnav.maps.voxel import VoxelMap
from forestnav.planning import PlanningProblem, PlanResult, SearchStats, Status
from forestnav.registry import REGISTRY, plan, plan_many

__all__ = [
    "REGISTRY",
    "GridChecker",
    "GridMap",
    "PlanResult",
    "PlanningProblem",
    "SearchStats",
    "Status",
    "VoxelChecker",
    "VoxelMap",
    "__version__",
    "load_map",
    "plan",
    "plan_many",
    "save_map",
]
