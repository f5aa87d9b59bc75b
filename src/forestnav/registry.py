"""The planner registry: one table that the CLI, experiments, benchmarks and front ends read.

Each :class:`PlannerSpec` names a planner function and its config class, plus
the post-processing defaults of the entry (a *preset* such as ``improved`` is a
search with post-processing switched on). :func:`plan` is the one-call entry
point: it splits keyword parameters into the three kinds every plan has,

* **validity** (:class:`~forestnav.planning.config.ValidityConfig`:
  ``clearance_m``, ``corner_cutting``), which build the problem's checker;
* **post-processing** (:class:`~forestnav.planning.config.PostConfig`:
  ``prune``, ``smooth``, ``radius``, ...), available after every planner;
* the planner's own **search** parameters,

and runs the search and the stages on one shared checker.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from forestnav.collision.checker import GridChecker
from forestnav.collision.voxel import VoxelChecker
from forestnav.config import BaseConfig, ParamInfo, make_config, parameters
from forestnav.errors import InvalidParameterError
from forestnav.maps.grid import GridMap
from forestnav.maps.voxel import VoxelMap
from forestnav.pipelines import postprocess, run_pipeline
from forestnav.planning import grid_search as gs
from forestnav.planning.apf import APFConfig, plan_apf
from forestnav.planning.config import PostConfig, ValidityConfig
from forestnav.planning.grid_search import SETUPS, plan_many_searches
from forestnav.planning.problem import PlanningProblem
from forestnav.planning.result import PlanResult
from forestnav.planning.rrt import RRTConfig, plan_rrt
from forestnav.registry3d import plan3d

__all__ = [
    "POST_FIELDS",
    "REGISTRY",
    "VALIDITY_FIELDS",
    "PlannerSpec",
    "get_planner",
    "plan",
    "plan_many",
    "planner_names",
    "run_planner",
]

VALIDITY_FIELDS = frozenset(f.name for f in dataclasses.fields(ValidityConfig))
POST_FIELDS = frozenset(f.name for f in dataclasses.fields(PostConfig))


@dataclass(frozen=True)
class PlannerSpec:
    """A registered planner: its function, config class, summary and post-processing defaults."""

    name: str
    func: Callable[[PlanningProblem, Any], PlanResult]
    config: type[BaseConfig]
    summary: str
    stochastic: bool = False
    post: PostConfig = field(default_factory=PostConfig)
    #: the search this preset runs, when it is a preset of another entry
    preset_of: str | None = None
    #: search parameters this entry sets differently from its config's defaults
    search_defaults: tuple[tuple[str, Any], ...] = ()

    def parameters(self) -> list[ParamInfo]:
        """Every parameter a plan with this planner takes: search, then validity, then post.

        Post-processing parameters carry this entry's defaults.
        """
        post = [
            dataclasses.replace(p, default=getattr(self.post, p.name))
            for p in parameters(PostConfig)
        ]
        return [*parameters(self.config), *parameters(ValidityConfig), *post]

    def parameter_names(self) -> list[str]:
        """Names of :meth:`parameters`."""
        return [p.name for p in self.parameters()]

    def configs(
        self, params: dict[str, Any] | None = None
    ) -> tuple[BaseConfig, ValidityConfig, PostConfig]:
        """Split and validate keyword (or string) parameters into the three configs.

        Configs are frozen, so the split of hashable parameters is cached.
        """
        params = dict(params or {})
        try:
            key = tuple(sorted(params.items()))
            hash(key)
        except TypeError:
            return self._configs(params)
        return _cached_configs(self, key)

    def _configs(self, params: dict[str, Any]) -> tuple[BaseConfig, ValidityConfig, PostConfig]:
        names = set(self.parameter_names())
        unknown = sorted(set(params) - names)
        if unknown:
            raise InvalidParameterError(
                f"unknown parameter {unknown[0]} for planner {self.name}; "
                f"known: {', '.join(sorted(names))}",
                field=unknown[0],
            )
        validity = make_config(
            ValidityConfig, {k: v for k, v in params.items() if k in VALIDITY_FIELDS}
        )
        post_in = {k: v for k, v in params.items() if k in POST_FIELDS}
        post = make_config(PostConfig, {**self.post.as_dict(), **post_in})
        search = make_config(
            self.config,
            {
                **dict(self.search_defaults),
                **{k: v for k, v in params.items() if k not in VALIDITY_FIELDS | POST_FIELDS},
            },
            planner=self.name,
        )
        return search, validity, post


@functools.lru_cache(maxsize=1024)
def _cached_configs(
    spec: PlannerSpec, key: tuple[tuple[str, Any], ...]
) -> tuple[BaseConfig, ValidityConfig, PostConfig]:
    return spec._configs(dict(key))


def _registry() -> dict[str, PlannerSpec]:
    paper_post = PostConfig(prune="paper", smooth=True)
    specs = [
        PlannerSpec(
            "astar", gs.plan_astar, gs.AStarConfig, "traditional A* (Eq. 1), optimal octile path"
        ),
        PlannerSpec(
            "dijkstra", gs.plan_dijkstra, gs.DijkstraConfig, "uniform-cost search (A* with h = 0)"
        ),
        PlannerSpec(
            "weighted_astar",
            gs.plan_weighted_astar,
            gs.WeightedAStarConfig,
            "fixed-weight A*, f = g + w h (the paper's ref. [38])",
        ),
        PlannerSpec(
            "improved_astar",
            gs.plan_improved_astar,
            gs.ImprovedAStarConfig,
            "the paper's improved search only (Eq. 3-6, Optimization 1)",
        ),
        PlannerSpec(
            "improved",
            gs.plan_improved_astar,
            gs.ImprovedAStarConfig,
            "the paper's full algorithm: improved A* + pruning (Fig. 2b) + B-spline (Eq. 7)",
            post=paper_post,
            preset_of="improved_astar",
        ),
        PlannerSpec(
            "improved_bounded",
            gs.plan_improved_astar,
            gs.ImprovedAStarConfig,
            "the paper's algorithm with h's weight kept >= A*'s: for large maps",
            post=paper_post,
            preset_of="improved_astar",
            search_defaults=(("min_weight", 1.0),),
        ),
        PlannerSpec(
            "theta_star",
            gs.plan_theta_star,
            gs.ThetaStarConfig,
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
    except (KeyError, TypeError):
        raise InvalidParameterError(
            f"unknown planner {name!r}; known planners: {', '.join(REGISTRY)}", field="planner"
        ) from None


def _execute(
    spec: PlannerSpec, problem: PlanningProblem, search: BaseConfig, post: PostConfig
) -> PlanResult:
    if post.active or spec.preset_of is not None:
        return run_pipeline(problem, spec.func, search, post, name=spec.name)
    res = spec.func(problem, search)
    # the result is new and its params dict its own: complete it in place
    res.params["planner"] = spec.name
    res.params.update(post.as_dict())
    if res.planner != spec.name:
        res = dataclasses.replace(res, planner=spec.name)
    return res


def run_planner(problem: PlanningProblem, planner: str = "astar", **params: Any) -> PlanResult:
    """Run a registered planner on a problem with keyword (or string) parameters.

    Validity parameters (``clearance_m``, ``corner_cutting``) that differ from
    the problem's checker give the problem the map's checker for them.
    """
    spec = get_planner(planner)
    search, validity, post = spec.configs(params)
    ch = problem.checker
    if validity.clearance_m != ch.clearance_m or validity.corner_cutting != ch.corner_cutting:
        if VALIDITY_FIELDS & set(params):
            problem = PlanningProblem(
                ch.grid,
                problem.start,
                problem.goal,
                clearance_m=validity.clearance_m,
                corner_cutting=validity.corner_cutting,
            )
    return _execute(spec, problem, search, post)


def plan(
    grid: GridMap | GridChecker | VoxelMap | VoxelChecker,
    start: ArrayLike,
    goal: ArrayLike,
    planner: str = "astar",
    **params: Any,
) -> PlanResult:
    """Plan on ``grid`` from ``start`` to ``goal`` (``(x, y)`` cells) with a registered planner.

    Parameters
    ----------
    grid
        The map, or a :class:`~forestnav.collision.GridChecker` built for it
        (then the validity parameters must not be given).
    start, goal
        Integer cells ``(x, y)``: x = column, y = row from the top.
    planner
        A name of :data:`REGISTRY` (``forestnav planners`` lists them).
    params
        Keyword (or string) parameters: the planner's search fields, the
        validity fields ``clearance_m`` and ``corner_cutting``, and the
        post-processing fields ``prune``, ``smooth``, ``radius``,
        ``adaptive_radius``, ``max_radius`` (any planner can be pruned and
        smoothed). Strings are parsed, so CLI ``--set`` values pass straight
        through.

    Expected failures (blocked start, no path, ...) are statuses of the result;
    malformed input raises :class:`~forestnav.errors.ForestnavError` with a
    one-line message.

    A :class:`~forestnav.maps.voxel.VoxelMap` (or its
    :class:`~forestnav.collision.voxel.VoxelChecker`) plans in 3D:
    :func:`forestnav.registry3d.plan3d`, with ``(x, y, z)`` voxels.

    Examples
    --------
    >>> import numpy as np
    >>> from forestnav import GridMap, plan
    >>> r = plan(GridMap(np.zeros((4, 4), bool)), (0, 0), (3, 3))
    >>> r.status.name, round(r.stats.cost, 4), r.stats.expanded
    ('SUCCESS', 4.2426, 4)
    >>> occ = np.zeros((6, 6), bool); occ[1:5, 2] = True
    >>> r = plan(GridMap(occ), (0, 0), (5, 5), planner="astar", prune="paper")
    >>> r.stages["raw"].shape[0] > r.path.shape[0], r.params["prune"]
    (True, 'paper')
    """
    if isinstance(grid, VoxelMap | VoxelChecker):
        return plan3d(grid, start, goal, planner, **params)
    if isinstance(grid, GridChecker):
        if VALIDITY_FIELDS & set(params):
            raise InvalidParameterError(
                "give clearance_m and corner_cutting either to the checker or to plan(), not both",
                field="clearance_m",
            )
        return run_planner(PlanningProblem(grid, start, goal), planner, **params)
    spec = get_planner(planner)
    search, validity, post = spec.configs(params)
    problem = PlanningProblem(
        grid,
        start,
        goal,
        clearance_m=validity.clearance_m,
        corner_cutting=validity.corner_cutting,
    )
    return _execute(spec, problem, search, post)


def plan_many(
    grid: GridMap | GridChecker | VoxelMap | VoxelChecker,
    starts: ArrayLike,
    goals: ArrayLike,
    planner: str = "astar",
    **params: Any,
) -> list[PlanResult]:
    """Plan many queries on one map with one planner; the results of :func:`plan`, faster.

    ``starts`` and ``goals`` are ``(N, 2)`` integer cells. Every query shares
    the map's checker and search workspace; the grid searches (``astar``,
    ``dijkstra``, ``weighted_astar``, ``improved_astar`` and the presets built
    on them) run all queries in one compiled loop, the others one after the
    other. Each result equals what :func:`plan` returns for its query (status,
    path, cost, expansions; ``time_s`` of a compiled loop is shared out evenly).

    Examples
    --------
    >>> import numpy as np
    >>> from forestnav import GridMap
    >>> grid = GridMap(np.zeros((8, 8), bool))
    >>> rs = plan_many(grid, [(0, 0), (1, 1)], [(7, 7), (1, 6)], "astar")
    >>> [round(r.stats.cost, 3) for r in rs]
    [9.899, 5.0]
    """

    if isinstance(grid, VoxelMap | VoxelChecker):
        s3, g3 = np.asarray(starts).reshape(-1, 3), np.asarray(goals).reshape(-1, 3)
        if s3.shape != g3.shape:
            raise InvalidParameterError(
                f"starts and goals differ in number: {s3.shape[0]} and {g3.shape[0]}", field="goals"
            )
        return [plan3d(grid, a, b, planner, **params) for a, b in zip(s3, g3, strict=True)]
    spec = get_planner(planner)
    search, validity, post = spec.configs(params)
    if isinstance(grid, GridChecker):
        if VALIDITY_FIELDS & set(params):
            raise InvalidParameterError(
                "give clearance_m and corner_cutting either to the checker or to plan_many(), "
                "not both",
                field="clearance_m",
            )
        checker = grid
    else:
        checker = GridChecker.for_map(
            grid, validity.clearance_m, corner_cutting=validity.corner_cutting
        )
    s = np.asarray(starts).reshape(-1, 2)
    g = np.asarray(goals).reshape(-1, 2)
    if s.shape != g.shape:
        raise InvalidParameterError(
            f"starts and goals differ in number: {s.shape[0]} and {g.shape[0]}", field="goals"
        )
    if not all(np.issubdtype(v.dtype, np.integer) or np.all(v == np.round(v)) for v in (s, g)):
        raise InvalidParameterError("starts and goals must be integer cells (x, y)", field="starts")
    s = s.astype(np.int64)
    g = g.astype(np.int64)
    if spec.func not in SETUPS:
        return [
            _execute(spec, PlanningProblem(checker, tuple(a), tuple(b)), search, post)
            for a, b in zip(s.tolist(), g.tolist(), strict=True)
        ]
    found = plan_many_searches(checker, s, g, spec.func, search)
    extra = {"planner": spec.name, **post.as_dict()}
    if not (post.active or spec.preset_of is not None):
        return [
            dataclasses.replace(r, planner=spec.name, params={**r.params, **extra}) for r in found
        ]
    return [
        postprocess(
            PlanningProblem(checker, tuple(a), tuple(b)),
            r,
            post,
            name=spec.name,
            search_s=r.stats.time_s,
        )
        for a, b, r in zip(s.tolist(), g.tolist(), found, strict=True)
    ]
