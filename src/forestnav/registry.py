"""The planner registry: one table that the CLI, experiments, benchmarks and front ends read.

Each :class:`PlannerSpec` names a planner and, per kind of map it plans on
(``grid``: a :class:`~forestnav.maps.GridMap`, ``voxel``: a
:class:`~forestnav.maps.voxel.VoxelMap`), the function, config class and
validity settings of that kind (:class:`MapKind`), plus the post-processing
defaults of the entry (a *preset* such as ``improved`` is a search with
post-processing switched on). A command or an experiment names a planner the
same way on both kinds of map. :func:`plan` is the one-call entry point: it
splits keyword parameters into the three kinds every plan has,

* **validity** (:class:`~forestnav.planning.config.ValidityConfig`:
  ``clearance_m``, ``corner_cutting``; on voxel maps
  :class:`~forestnav.planning.config.VoxelValidityConfig` adds
  ``min_height_m``, ``max_height_m`` and ``max_climb_deg``), which build the
  problem's checker;
* **post-processing** (:class:`~forestnav.planning.config.PostConfig`:
  ``prune``, ``smooth``, ``radius``, ...), available after every planner;
* the planner's own **search** parameters,

and runs the search and the stages on one shared checker.

Climb limit defaults on voxel maps. The bare searches default to no limit
(``max_climb_deg = 90``): their moves are the 26-connected set, and A* is
optimal on that graph. The flight pipelines ``improved`` and
``improved_bounded``, whose paths are meant to be flown, default to
:data:`FLIGHT_CLIMB_DEG`; on cubic voxels that leaves only the level moves of
the 26, so their search adds two-voxel climbing moves
(:func:`~forestnav.planning._kernel.move_table`), and pruning and smoothing
check the limit on every segment.
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

import forestnav.planning.grid_search as gs
from forestnav.collision.checker import GridChecker
from forestnav.collision.protocol import Checker
from forestnav.collision.voxel import VoxelChecker
from forestnav.config import BaseConfig, ParamInfo, make_config, parameters
from forestnav.errors import InvalidParameterError
from forestnav.maps.grid import GridMap
from forestnav.maps.voxel import VoxelMap
from forestnav.pipelines import postprocess, run_pipeline
from forestnav.planning.apf import APFConfig, plan_apf
from forestnav.planning.config import PostConfig, ValidityConfig, VoxelValidityConfig
from forestnav.planning.grid_search import SETUPS, plan_many_searches
from forestnav.planning.problem import PlanningProblem
from forestnav.planning.result import PlanResult
from forestnav.planning.rrt import RRTConfig, plan_rrt
from forestnav.planning.rrt import plan_rrt as plan_rrt3d

__all__ = [
    "FLIGHT_CLIMB_DEG",
    "POST_FIELDS",
    "RECOMMENDED",
    "RECOMMENDED_WHY",
    "REGISTRY",
    "VALIDITY_FIELDS",
    "VOXEL_VALIDITY_FIELDS",
    "MapKind",
    "PlannerSpec",
    "get_planner",
    "kind_of",
    "plan",
    "plan_many",
    "planner_names",
    "run_planner",
]

VALIDITY_FIELDS = frozenset(f.name for f in dataclasses.fields(ValidityConfig))
VOXEL_VALIDITY_FIELDS = frozenset(f.name for f in dataclasses.fields(VoxelValidityConfig))
POST_FIELDS = frozenset(f.name for f in dataclasses.fields(PostConfig))

#: the planner to use when in doubt: the default of ``forestnav plan`` and of the
#: page, the README's quick start (``forestnav scen`` keeps ``astar``: it scores
#: against Moving AI's optimal lengths)
RECOMMENDED = "improved_bounded"
#: why, in one line (``forestnav planners`` prints it)
RECOMMENDED_WHY = (
    "the paper's pipeline (improved A*, Fig. 2b pruning, B-spline) with h's weight kept "
    ">= A*'s: a pruned, smoothed path to fly; on the Table 2 and Table 3 maps as short as "
    "A* followed by the same pruning and B-spline at 1.14x its time, where the literal "
    "`improved` takes 2.7x (README: Which planner?, Performance)"
)

#: the climb limit of the flight pipelines on voxel maps, degrees
FLIGHT_CLIMB_DEG = 30.0


@dataclass(frozen=True)
class MapKind:
    """How an entry plans on one kind of map: function, config class, summary, validity."""

    func: Callable[[PlanningProblem, Any], PlanResult]
    config: type[BaseConfig]
    summary: str
    validity: type[ValidityConfig] = ValidityConfig
    #: validity settings this entry sets differently from the validity config's defaults
    validity_defaults: tuple[tuple[str, Any], ...] = ()


@dataclass(frozen=True, eq=False)
class PlannerSpec:
    """A registered planner: what it does on each kind of map, and its entry's defaults."""

    name: str
    kinds: Mapping[str, MapKind]
    stochastic: bool = False
    post: PostConfig = field(default_factory=PostConfig)
    #: the search this preset runs, when it is a preset of another entry
    preset_of: str | None = None
    #: search parameters this entry sets differently from its config's defaults
    search_defaults: tuple[tuple[str, Any], ...] = ()

    def on(self, kind: str = "grid") -> MapKind:
        """This entry on ``kind`` (``grid`` or ``voxel``); a one-line error where it has none."""
        try:
            return self.kinds[kind]
        except KeyError:
            others = ", ".join(n for n, s in REGISTRY.items() if kind in s.kinds)
            raise InvalidParameterError(
                f"planner {self.name!r} does not plan on {kind} maps; {kind} planners: {others}",
                field="planner",
            ) from None

    @property
    def func(self) -> Callable[[PlanningProblem, Any], PlanResult]:
        """The function on grids."""
        return self.kinds["grid"].func

    @property
    def config(self) -> type[BaseConfig]:
        """The search config on grids."""
        return self.kinds["grid"].config

    @property
    def summary(self) -> str:
        """One line on what the entry does on grids."""
        return self.kinds["grid"].summary

    def parameters(self, kind: str = "grid") -> list[ParamInfo]:
        """Every parameter a plan with this planner takes: search, then validity, then post.

        Each carries this entry's default (its search, validity and post-processing
        defaults).
        """
        k = self.on(kind)

        def with_defaults(cls: type, values: Mapping[str, Any]) -> list[ParamInfo]:
            return [
                dataclasses.replace(p, default=values[p.name]) if p.name in values else p
                for p in parameters(cls)
            ]

        return [
            *with_defaults(k.config, dict(self.search_defaults)),
            *with_defaults(k.validity, dict(k.validity_defaults)),
            *with_defaults(PostConfig, self.post.as_dict()),
        ]

    def parameter_names(self, kind: str = "grid") -> list[str]:
        """Names of :meth:`parameters`."""
        return [p.name for p in self.parameters(kind)]

    def configs(
        self, params: dict[str, Any] | None = None, kind: str = "grid"
    ) -> tuple[BaseConfig, ValidityConfig, PostConfig]:
        """Split and validate keyword (or string) parameters into the three configs.

        Configs are frozen, so the split of hashable parameters is cached.
        """
        if not params:  # the common case: the defaults
            return _cached_configs(self, (), kind)
        params = dict(params)
        try:
            key = tuple(sorted(params.items()))
            hash(key)
        except TypeError:
            return self._configs(params, kind)
        return _cached_configs(self, key, kind)

    def _configs(
        self, params: dict[str, Any], kind: str
    ) -> tuple[BaseConfig, ValidityConfig, PostConfig]:
        k = self.on(kind)
        names = set(self.parameter_names(kind))
        unknown = sorted(set(params) - names)
        if unknown:
            where = " on a voxel map" if kind == "voxel" else ""
            raise InvalidParameterError(
                f"unknown parameter {unknown[0]} for planner {self.name}{where}; "
                f"known: {', '.join(sorted(names))}",
                field=unknown[0],
            )
        vfields = {f.name for f in dataclasses.fields(k.validity)}
        validity = make_config(
            k.validity,
            {**dict(k.validity_defaults), **{n: v for n, v in params.items() if n in vfields}},
        )
        post_in = {n: v for n, v in params.items() if n in POST_FIELDS}
        post = make_config(PostConfig, {**self.post.as_dict(), **post_in})
        rest = {n: v for n, v in params.items() if n not in vfields | POST_FIELDS}
        search = make_config(k.config, {**dict(self.search_defaults), **rest}, planner=self.name)
        return search, validity, post


@functools.lru_cache(maxsize=1024)
def _cached_configs(
    spec: PlannerSpec, key: tuple[tuple[str, Any], ...], kind: str
) -> tuple[BaseConfig, ValidityConfig, PostConfig]:
    return spec._configs(dict(key), kind)


def _registry() -> dict[str, PlannerSpec]:
    paper_post = PostConfig(prune="paper", smooth=True)
    flight = (("max_climb_deg", FLIGHT_CLIMB_DEG),)
    V = VoxelValidityConfig

    def kinds(func: Any, config: type, summary: str, summary3: str, **kw: Any) -> dict[str, Any]:
        return {
            "grid": MapKind(func, config, summary),
            "voxel": MapKind(func, gs.CONFIGS3.get(config, config), summary3, V, **kw),
        }

    improved = (gs.plan_improved_astar, gs.ImprovedAStarConfig)
    specs = [
        PlannerSpec(
            "astar",
            kinds(gs.plan_astar, gs.AStarConfig, "traditional A* (Eq. 1), optimal octile path",
                  "traditional A* on voxels, optimal 26-connected path"),
        ),
        PlannerSpec(
            "dijkstra",
            kinds(gs.plan_dijkstra, gs.DijkstraConfig, "uniform-cost search (A* with h = 0)",
                  "uniform-cost search on voxels"),
        ),
        PlannerSpec(
            "weighted_astar",
            kinds(gs.plan_weighted_astar, gs.WeightedAStarConfig,
                  "fixed-weight A*, f = g + w h (the paper's ref. [38])",
                  "fixed-weight A* on voxels, f = g + w h"),
        ),
        PlannerSpec(
            "improved_astar",
            kinds(*improved, "the paper's improved search only (Eq. 3-6, Optimization 1)",
                  "the paper's improved search in 3D only (Eq. 3-6, beta in 3D)"),
        ),
        PlannerSpec(
            "improved",
            kinds(*improved,
                  "the paper's full algorithm: improved A* + pruning (Fig. 2b) + B-spline (Eq. 7)",
                  "the paper's algorithm in 3D: improved A* + pruning + B-spline, 30 deg climb "
                  "limit", validity_defaults=flight),
            post=paper_post,
            preset_of="improved_astar",
        ),
        PlannerSpec(
            "improved_bounded",
            kinds(*improved, "the paper's algorithm with h's weight kept >= A*'s: for large maps",
                  "the 3D pipeline with h's weight kept >= A*'s: for large maps",
                  validity_defaults=flight),
            post=paper_post,
            preset_of="improved_astar",
            search_defaults=(("min_weight", 1.0),),
        ),
        PlannerSpec(
            "theta_star",
            kinds(gs.plan_theta_star, gs.ThetaStarConfig,
                  "Theta*, any-angle A* (Nash et al. 2007)", "Theta* on voxels"),
        ),
        PlannerSpec(
            "rrt",
            {
                "grid": MapKind(plan_rrt, RRTConfig,
                                "rapidly-exploring random tree (LaValle 1998)"),
                "voxel": MapKind(plan_rrt3d, RRTConfig,
                                 "rapidly-exploring random tree on voxels", V),
            },
            stochastic=True,
        ),
        PlannerSpec(
            "apf",
            {"grid": MapKind(plan_apf, APFConfig, "artificial potential field (Khatib 1986)")},
        ),
    ]  # fmt: skip
    return {s.name: s for s in specs}


REGISTRY: dict[str, PlannerSpec] = _registry()


def planner_names(kind: str | None = None) -> list[str]:
    """Registered planner names, in registry order (with ``kind``: those that plan there)."""
    return [n for n, s in REGISTRY.items() if kind is None or kind in s.kinds]


def get_planner(name: str) -> PlannerSpec:
    """The registered planner ``name``; a one-line error lists the known names (and the closest)."""
    try:
        return REGISTRY[name]
    except (KeyError, TypeError):
        close = difflib.get_close_matches(str(name), REGISTRY, n=1)
        hint = f" (did you mean {close[0]}?)" if close else ""
        raise InvalidParameterError(
            f"unknown planner {name!r}{hint}; known planners: {', '.join(REGISTRY)}",
            field="planner",
        ) from None


def kind_of(grid: Any) -> str:
    """``grid`` or ``voxel``: the kind of a map, a checker or a problem."""
    dim = getattr(grid, "dim", None)
    if dim is None:
        dim = 3 if isinstance(grid, VoxelMap) else 2
    return "voxel" if dim == 3 else "grid"


def _execute(
    spec: PlannerSpec, problem: PlanningProblem, search: BaseConfig, post: PostConfig
) -> PlanResult:
    kind = "voxel" if problem.checker.dim == 3 else "grid"
    func = (spec.kinds.get(kind) or spec.on(kind)).func  # (on: the one-line error)
    if post.active or spec.preset_of is not None:
        return run_pipeline(problem, func, search, post, name=spec.name)
    res = func(problem, search)
    # the result is new and its params dict its own: complete it in place
    res.params["planner"] = spec.name
    res.params.update(post.as_dict())
    if res.planner != spec.name:
        res = dataclasses.replace(res, planner=spec.name)
    return res


def _checker_for(grid: GridMap | VoxelMap, validity: ValidityConfig) -> Checker:
    if isinstance(grid, VoxelMap):
        return VoxelChecker.for_map(grid, **validity.as_dict())
    return GridChecker.for_map(grid, validity.clearance_m, corner_cutting=validity.corner_cutting)


def _same(ch: Checker, validity: ValidityConfig) -> bool:
    return all(getattr(ch, k) == v for k, v in validity.as_dict().items())


def run_planner(
    problem: PlanningProblem, planner: str | PlannerSpec = "astar", **params: Any
) -> PlanResult:
    """Run a registered planner (its name, or its spec already resolved) on a problem
    with keyword (or string) parameters.

    Validity parameters that differ from the problem's checker (given here, or
    the entry's own defaults on that kind of map: the climb limit of the 3D
    flight pipelines) give the problem the map's checker for them.
    """
    spec = planner if isinstance(planner, PlannerSpec) else get_planner(planner)
    kind = kind_of(problem)
    search, validity, post = spec.configs(params, kind)
    ch = problem.checker
    if not _same(ch, validity):
        given = {f.name for f in dataclasses.fields(validity)} & set(params)
        if given or spec.on(kind).validity_defaults:
            problem = PlanningProblem(_checker_for(ch.grid, validity), problem.start, problem.goal)
    return _execute(spec, problem, search, post)


def _problem_of(
    spec: PlannerSpec, grid: Any, start: ArrayLike, goal: ArrayLike, params: dict[str, Any]
) -> tuple[PlanningProblem, BaseConfig, PostConfig]:
    kind = kind_of(grid)
    search, validity, post = spec.configs(params, kind)
    if isinstance(grid, GridChecker | VoxelChecker):
        fields = VOXEL_VALIDITY_FIELDS if kind == "voxel" else VALIDITY_FIELDS
        if params and fields & params.keys():
            raise InvalidParameterError(
                "give the validity parameters either to the checker or to plan(), not both",
                field="clearance_m",
            )
        return PlanningProblem(grid, start, goal), search, post
    if not isinstance(grid, GridMap | VoxelMap):
        raise InvalidParameterError(
            f"expected a GridMap, a VoxelMap or their checker, got {type(grid).__name__}"
        )
    return PlanningProblem(_checker_for(grid, validity), start, goal), search, post


def plan(
    grid: GridMap | VoxelMap | Checker,
    start: ArrayLike,
    goal: ArrayLike,
    planner: str = "astar",
    **params: Any,
) -> PlanResult:
    """Plan on ``grid`` from ``start`` to ``goal`` with a registered planner.

    Parameters
    ----------
    grid
        The map (a :class:`~forestnav.maps.GridMap` or a
        :class:`~forestnav.maps.voxel.VoxelMap`), or its checker
        (:class:`~forestnav.collision.GridChecker`,
        :class:`~forestnav.collision.voxel.VoxelChecker`; then the validity
        parameters must not be given, and the checker's settings are used as
        they are).
    start, goal
        Integer cells ``(x, y)`` (x = column, y = row from the top) or, on a
        voxel map, voxels ``(x, y, z)`` (z = layer from the bottom).
    planner
        A name of :data:`REGISTRY` (``forestnav planners`` lists them).
    params
        Keyword (or string) parameters: the planner's search fields, the
        validity fields (``clearance_m``, ``corner_cutting``; on voxel maps also
        ``min_height_m``, ``max_height_m``, ``max_climb_deg``), and the
        post-processing fields ``prune``, ``smooth``, ``radius``,
        ``adaptive_radius``, ``max_radius`` (any planner can be pruned and
        smoothed). Strings are parsed, so CLI ``--set`` values pass straight
        through.

    Returns
    -------
    PlanResult
        ``path`` ``(N, 2)`` cells or ``(N, 3)`` voxels, ``path_world`` in metres
        (Z above ground on a voxel map), ``stats.cost`` in cells (voxels).

    Expected failures (blocked start, no path, ...) are statuses of the result;
    malformed input raises :class:`~forestnav.errors.ForestnavError` with a
    one-line message.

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
    >>> occ = np.zeros((4, 6, 6), bool); occ[:3, :, 3] = True  # a wall with a gap on top
    >>> r = plan(VoxelMap(occ), (0, 2, 0), (5, 2, 0), "astar")
    >>> r.status.name, r.path.shape[1], int(r.path[:, 2].max()), round(r.stats.cost, 3)
    ('SUCCESS', 3, 3, 9.243)
    >>> r = plan(VoxelMap(occ), (0, 2, 0), (5, 2, 0), "improved")
    >>> r.status.name, r.flags["curve"], r.params["max_climb_deg"]
    ('SUCCESS', True, 30.0)
    """
    spec = get_planner(planner)
    problem, search, post = _problem_of(spec, grid, start, goal, params)
    return _execute(spec, problem, search, post)


def plan_many(
    grid: GridMap | VoxelMap | Checker,
    starts: ArrayLike,
    goals: ArrayLike,
    planner: str = "astar",
    **params: Any,
) -> list[PlanResult]:
    """Plan many queries on one map with one planner; the results of :func:`plan`, faster.

    ``starts`` and ``goals`` are ``(N, 2)`` integer cells (``(N, 3)`` voxels on a
    voxel map). Every query shares the map's checker and search workspace; the
    searches of the A* family (``astar``, ``dijkstra``, ``weighted_astar``,
    ``improved_astar`` and the presets built on them) run all queries in one
    compiled loop, the others one after the other. Each result equals what
    :func:`plan` returns for its query (status, path, cost, expansions;
    ``time_s`` of a compiled loop is shared out evenly).

    Examples
    --------
    >>> import numpy as np
    >>> from forestnav import GridMap
    >>> grid = GridMap(np.zeros((8, 8), bool))
    >>> rs = plan_many(grid, [(0, 0), (1, 1)], [(7, 7), (1, 6)], "astar")
    >>> [round(r.stats.cost, 3) for r in rs]
    [9.899, 5.0]
    """
    spec = get_planner(planner)
    kind = kind_of(grid)
    dim = 3 if kind == "voxel" else 2
    s = np.asarray(starts).reshape(-1, dim)
    g = np.asarray(goals).reshape(-1, dim)
    if s.shape != g.shape:
        raise InvalidParameterError(
            f"starts and goals differ in number: {s.shape[0]} and {g.shape[0]}", field="goals"
        )
    what = "cells (x, y)" if dim == 2 else "voxels (x, y, z)"
    if not all(np.issubdtype(v.dtype, np.integer) or np.all(v == np.round(v)) for v in (s, g)):
        raise InvalidParameterError(f"starts and goals must be integer {what}", field="starts")
    s = s.astype(np.int64)
    g = g.astype(np.int64)
    if s.shape[0] == 0:
        return []
    problem, search, post = _problem_of(spec, grid, s[0], g[0], params)
    checker = problem.checker
    func = spec.on(kind).func
    if func not in SETUPS:
        return [
            _execute(spec, PlanningProblem(checker, tuple(a), tuple(b)), search, post)
            for a, b in zip(s.tolist(), g.tolist(), strict=True)
        ]
    found = plan_many_searches(checker, s, g, func, search)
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
