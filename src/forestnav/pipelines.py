"""Search, then post-processing, for any planner: the paper's Optimizations 1 -> 2 -> 3.

:func:`run_pipeline` runs a planner on a problem, removes redundant turning
points (:func:`~forestnav.postprocess.prune_turning_points`) and smooths the
result with a quasi-uniform cubic B-spline
(:func:`~forestnav.postprocess.smooth_bspline`), every stage on the problem's
validity checker. The paper's full algorithm is the registry's preset
``improved``: the ``improved_astar`` search with ``prune="paper"`` and
``smooth=True``; every row of the paper's Table 2 is one configuration:

=============  ==========================================
Table 2 row    configuration
=============  ==========================================
traditional    planner ``astar``
opt1           ``improved`` with ``prune=none, smooth=false``
opt1+2         ``improved`` with ``smooth=false``
opt1+2+3       ``improved`` (defaults)
=============  ==========================================

``astar``, ``theta_star``, ``rrt`` or any other planner is followed by the same
stages when asked (``plan(grid, s, g, planner="rrt", prune="paper", smooth=True)``).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from typing import Any

from forestnav.config import BaseConfig
from forestnav.planning.config import PostConfig
from forestnav.planning.problem import PlanningProblem
from forestnav.planning.result import PlanResult, SearchStats
from forestnav.postprocess import prune_turning_points, smooth_bspline

__all__ = ["postprocess", "run_pipeline"]


def run_pipeline(
    problem: PlanningProblem,
    search: Callable[[PlanningProblem, Any], PlanResult],
    search_config: BaseConfig,
    post: PostConfig,
    *,
    name: str,
) -> PlanResult:
    """Run ``search`` and then the stages of ``post``; ``result.path`` is the final path.

    ``result.stages`` holds ``raw`` (the planner's path), ``pruned`` and, when
    smoothing is on, ``smoothed`` (the sampled curve). ``result.flags``:
    ``curve`` (True when the final path is a sampled smooth curve),
    ``smoothing_fallback`` (True when no valid curve was found and the pruned
    polyline is returned), ``sharp_corners`` (corners whose radius had to drop
    to 0), ``smoothing_iterations`` (tightening rounds). ``stats.time_s``
    covers the whole call; ``stats.stage_times`` holds ``search`` (the search's
    own time, the measure of a plain search's result), ``prune`` and
    ``smooth``. ``params`` records the planner's and the stages'
    resolved configuration under the name ``name``.

    Examples
    --------
    >>> import numpy as np
    >>> from forestnav import GridMap
    >>> from forestnav.planning.grid_search import ImprovedAStarConfig, plan_improved_astar
    >>> occ = np.zeros((10, 10), bool); occ[2:8, 5] = True
    >>> problem = PlanningProblem(GridMap(occ), (0, 5), (9, 5))
    >>> post = PostConfig(prune="paper", smooth=True)
    >>> r = run_pipeline(problem, plan_improved_astar, ImprovedAStarConfig(), post, name="improved")
    >>> r.status.name, r.flags["curve"], r.path[0].tolist(), r.path[-1].tolist()
    ('SUCCESS', True, [0.0, 5.0], [9.0, 5.0])
    """
    t0 = time.perf_counter()
    res = search(problem, search_config)
    return postprocess(problem, res, post, name=name, search_s=time.perf_counter() - t0)


def postprocess(
    problem: PlanningProblem, res: PlanResult, post: PostConfig, *, name: str, search_s: float
) -> PlanResult:
    """The stages of ``post`` after a search result ``res`` (``search_s``: its seconds).

    The stages run on the problem's checker, in the problem's dimension (cells
    or voxels).
    """
    params = {**res.params, "planner": name, **post.as_dict()}
    if not res.ok:
        return dataclasses.replace(res, planner=name, params=params)
    checker = problem.checker
    raw = res.path
    t1 = time.perf_counter()
    t0 = t1 - search_s
    # the search stage as the search itself timed it (the same measure as a plain
    # search's result); time_s covers the whole call
    searched = res.stats.stage_times.get("search", search_s)
    # "none" keeps the raw path as it is (the result's arrays are never written)
    pruned = raw if post.prune == "none" else prune_turning_points(raw, checker, post.prune)
    t2 = time.perf_counter()
    stages = {"raw": raw, "pruned": pruned}
    final = pruned
    flags: dict[str, Any] = {
        **res.flags,
        "curve": False,
        "smoothing_fallback": False,
        "sharp_corners": 0,
    }
    if post.smooth:
        sm = smooth_bspline(
            pruned,
            checker,
            radius=post.radius,
            adaptive=post.adaptive_radius,
            max_radius=post.max_radius,
        )
        final = sm.curve
        stages["smoothed"] = sm.curve
        flags.update(
            curve=not sm.fallback,
            smoothing_fallback=sm.fallback,
            sharp_corners=int((sm.radii == 0).sum()),
            smoothing_iterations=sm.iterations,
        )
    t3 = time.perf_counter()
    st = res.stats
    stats = SearchStats(
        st.expanded,
        st.generated,
        st.iterations,
        t3 - t0,
        st.cost,
        {**st.stage_times, "search": searched, "prune": t2 - t1, "smooth": t3 - t2},
    )
    world = res.path_world if final is raw else problem.to_world(final)
    return PlanResult(res.status, name, final, world, stats, params, stages, flags, res.message)
