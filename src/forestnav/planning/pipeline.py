"""The paper's full algorithm as one planner: improved A* -> turning-point removal -> B-spline.

Optimization 1 (the segmented, dynamically weighted evaluation with the
steering heuristic, :func:`~forestnav.planning.astar.plan_improved_astar`),
Optimization 2 (redundant turning-point removal,
:func:`~forestnav.postprocess.prune_turning_points`) and Optimization 3
(quasi-uniform cubic B-spline, :func:`~forestnav.postprocess.smooth_bspline`).
Each stage is a field of :class:`ImprovedConfig`, so every row of the paper's
Table 2 is one configuration:

=============  ==========================================
Table 2 row    configuration
=============  ==========================================
traditional    planner ``astar``
opt1           ``improved`` with ``prune=none, smooth=false``
opt1+2         ``improved`` with ``smooth=false``
opt1+2+3       ``improved`` (defaults)
=============  ==========================================
"""

from __future__ import annotations

import dataclasses
import functools
import time
from dataclasses import dataclass

import numpy as np

from forestnav.errors import InvalidParameterError
from forestnav.planning.astar import ImprovedAStarConfig, plan_improved_astar
from forestnav.planning.problem import PlanningProblem, PlanResult
from forestnav.postprocess import PruneMethod, prune_turning_points, smooth_bspline

__all__ = ["ImprovedConfig", "plan_improved"]

_SEARCH_FIELDS = {f.name for f in dataclasses.fields(ImprovedAStarConfig)}


@dataclass(frozen=True)
class ImprovedConfig(ImprovedAStarConfig):
    """The improved A* search fields plus the post-processing stages.

    Attributes
    ----------
    prune
        Turning-point removal: ``paper`` (Fig. 2b, default), ``classic``
        (Fig. 2a), ``optimal`` (shortest polyline over the path's nodes) or ``none``.
    smooth
        Quasi-uniform cubic B-spline smoothing (Optimization 3).
    radius
        Control-point radius ``R`` in cells (Eq. 7: ``R <= 0.6 r``; default 0.6).
    adaptive_radius
        Beyond the paper: grow each corner's radius up to ``max_radius`` cells
        where the distance field allows it.
    max_radius
        Upper bound of the adaptive radius, cells.
    """

    prune: PruneMethod = "paper"
    smooth: bool = True
    radius: float = 0.6
    adaptive_radius: bool = False
    max_radius: float = 3.0

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.prune not in ("none", "classic", "paper", "optimal"):
            raise InvalidParameterError(
                f"prune must be none, classic, paper or optimal, got {self.prune!r}"
            )
        if self.radius < 0 or self.max_radius < 0:
            raise InvalidParameterError("radius and max_radius must be >= 0 cells")

    def search_config(self) -> ImprovedAStarConfig:
        """The search part of this configuration."""
        return _search_config(self)


@functools.lru_cache(maxsize=256)
def _search_config(cfg: ImprovedConfig) -> ImprovedAStarConfig:
    return ImprovedAStarConfig(**{k: v for k, v in cfg.as_dict().items() if k in _SEARCH_FIELDS})


def plan_improved(problem: PlanningProblem, config: ImprovedConfig | None = None) -> PlanResult:
    """The paper's improved A* (Optimizations 1+2+3); ``result.path`` is the final path.

    ``result.stages`` holds ``raw`` (the grid path of the search), ``pruned`` and,
    when smoothing is on, ``smoothed`` (the sampled curve). ``result.flags``:
    ``curve`` (True when the final path is a sampled smooth curve),
    ``smoothing_fallback`` (True when no free curve was found and the pruned
    polyline is returned), ``sharp_corners`` (corners whose radius had to drop to 0).
    ``stats.time_s`` covers the three stages; ``stats.stage_times`` splits it.

    Examples
    --------
    >>> import numpy as np
    >>> from forestnav import GridMap
    >>> occ = np.zeros((10, 10), bool); occ[2:8, 5] = True
    >>> r = plan_improved(PlanningProblem(GridMap(occ), (0, 5), (9, 5)))
    >>> r.status.name, r.flags["curve"], r.path[0].tolist(), r.path[-1].tolist()
    ('SUCCESS', True, [0.0, 5.0], [9.0, 5.0])
    """
    cfg = config or ImprovedConfig()
    t0 = time.perf_counter()
    res = plan_improved_astar(problem, cfg.search_config())
    res.planner = "improved"
    res.params = {"planner": "improved", **cfg.as_dict()}
    if not res.ok:
        return res
    grid = problem.grid
    raw = res.path
    t1 = time.perf_counter()
    pruned = prune_turning_points(raw, grid, cfg.prune, clearance_m=cfg.clearance_m)
    t2 = time.perf_counter()
    res.stages = {"raw": raw, "pruned": pruned}
    final = pruned
    res.flags = {"curve": False, "smoothing_fallback": False, "sharp_corners": 0}
    if cfg.smooth:
        sm = smooth_bspline(
            pruned,
            grid,
            radius=cfg.radius,
            clearance_m=cfg.clearance_m,
            adaptive=cfg.adaptive_radius,
            max_radius=cfg.max_radius,
        )
        final = sm.curve
        res.stages["smoothed"] = sm.curve
        res.flags.update(
            curve=not sm.fallback,
            smoothing_fallback=sm.fallback,
            sharp_corners=int((sm.radii == 0).sum()),
            smoothing_iterations=sm.iterations,
        )
    t3 = time.perf_counter()
    res.path = np.asarray(final, dtype=np.float64)
    res.path_world = grid.cell_to_world(res.path)
    res.stats.stage_times = {"search": t1 - t0, "prune": t2 - t1, "smooth": t3 - t2}
    res.stats.time_s = t3 - t0
    return res
