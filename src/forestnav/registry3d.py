"""The planners on voxel maps: one table, and the one-call entry point :func:`plan3d`.

:func:`forestnav.plan` (:mod:`forestnav.registry`) hands a
:class:`~forestnav.maps.voxel.VoxelMap` or a
:class:`~forestnav.collision.voxel.VoxelChecker` to :func:`plan3d`. The names are
those of the 2D registry, so a command or an experiment names a planner the same
way in 2D and 3D: ``astar``, ``dijkstra``, ``weighted_astar``, ``improved_astar``,
``improved`` (the paper's whole pipeline: improved A*, Fig. 2b pruning, B-spline),
``improved_bounded`` (the same with ``h``'s weight kept >= A*'s), ``theta_star``
and ``rrt``. Parameters split as in 2D into search, validity
(:class:`~forestnav.planning.search3d.VoxelValidityConfig`: ``clearance_m``,
``min_height_m``, ``max_height_m``, ``max_climb_deg``) and post-processing
(:class:`~forestnav.planning.config.PostConfig`).

Climb limit defaults. The bare searches default to no limit (``max_climb_deg =
90``): their moves are the 26-connected set, and A* is optimal on that graph. The
flight pipelines ``improved`` and ``improved_bounded``, whose paths are meant to
be flown, default to 30 degrees; on cubic voxels that leaves only the level
moves of the 26, so their search adds two-voxel climbing moves
(:func:`~forestnav.planning._kernel3d.move_table`), and pruning and smoothing
check the limit on every segment.
"""

from __future__ import annotations

import dataclasses
import functools
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from numpy.typing import ArrayLike

from forestnav.collision.voxel import VoxelChecker
from forestnav.config import BaseConfig, ParamInfo, make_config, parameters
from forestnav.errors import InvalidParameterError
from forestnav.maps.voxel import VoxelMap
from forestnav.pipelines import postprocess
from forestnav.planning import grid_search as gs
from forestnav.planning import search3d as s3
from forestnav.planning.config import PostConfig
from forestnav.planning.result import PlanResult
from forestnav.planning.rrt import RRTConfig
from forestnav.planning.rrt3d import plan_rrt3d
from forestnav.postprocess.bspline3d import smooth_bspline3
from forestnav.postprocess.prune3d import prune_turning_points3

__all__ = [
    "REGISTRY3D",
    "VALIDITY3D_FIELDS",
    "PlannerSpec3D",
    "get_planner3d",
    "plan3d",
    "postprocess3d",
    "run_planner3d",
]

VALIDITY3D_FIELDS = frozenset(f.name for f in dataclasses.fields(s3.VoxelValidityConfig))
POST_FIELDS = frozenset(f.name for f in dataclasses.fields(PostConfig))

#: the climb limit of the flight pipelines, degrees
FLIGHT_CLIMB_DEG = 30.0


@dataclass(frozen=True)
class PlannerSpec3D:
    """A planner on voxel maps: function, config class, summary and the entry's defaults."""

    name: str
    func: Callable[[s3.VoxelProblem, Any], PlanResult]
    config: type[BaseConfig]
    summary: str
    stochastic: bool = False
    post: PostConfig = field(default_factory=PostConfig)
    preset_of: str | None = None
    search_defaults: tuple[tuple[str, Any], ...] = ()
    validity_defaults: tuple[tuple[str, Any], ...] = ()

    def parameters(self) -> list[ParamInfo]:
        """Every parameter: search, validity, post-processing (with this entry's defaults)."""
        val = dict(self.validity_defaults)
        search = dict(self.search_defaults)
        return [
            *[
                dataclasses.replace(p, default=search.get(p.name, p.default))
                for p in parameters(self.config)
            ],
            *[
                dataclasses.replace(p, default=val.get(p.name, p.default))
                for p in parameters(s3.VoxelValidityConfig)
            ],
            *[
                dataclasses.replace(p, default=getattr(self.post, p.name))
                for p in parameters(PostConfig)
            ],
        ]

    def configs(
        self, params: dict[str, Any] | None = None
    ) -> tuple[BaseConfig, s3.VoxelValidityConfig, PostConfig]:
        """Split and validate keyword (or string) parameters into the three configs (cached)."""
        params = dict(params or {})
        try:
            key = tuple(sorted(params.items()))
            hash(key)
        except TypeError:
            return self._configs(params)
        return _cached_configs(self, key)

    def _configs(
        self, params: dict[str, Any]
    ) -> tuple[BaseConfig, s3.VoxelValidityConfig, PostConfig]:
        names = {p.name for p in self.parameters()}
        unknown = sorted(set(params) - names)
        if unknown:
            raise InvalidParameterError(
                f"unknown parameter {unknown[0]} for planner {self.name} on a voxel map; "
                f"known: {', '.join(sorted(names))}",
                field=unknown[0],
            )
        validity = make_config(
            s3.VoxelValidityConfig,
            {
                **dict(self.validity_defaults),
                **{k: v for k, v in params.items() if k in VALIDITY3D_FIELDS},
            },
        )
        post = make_config(
            PostConfig,
            {**self.post.as_dict(), **{k: v for k, v in params.items() if k in POST_FIELDS}},
        )
        search = make_config(
            self.config,
            {
                **dict(self.search_defaults),
                **{k: v for k, v in params.items() if k not in VALIDITY3D_FIELDS | POST_FIELDS},
            },
            planner=self.name,
        )
        return search, validity, post


@functools.lru_cache(maxsize=512)
def _cached_configs(
    spec: PlannerSpec3D, key: tuple[tuple[str, Any], ...]
) -> tuple[BaseConfig, s3.VoxelValidityConfig, PostConfig]:
    return spec._configs(dict(key))


def _registry() -> dict[str, PlannerSpec3D]:
    paper_post = PostConfig(prune="paper", smooth=True)
    flight = (("max_climb_deg", FLIGHT_CLIMB_DEG),)
    specs = [
        PlannerSpec3D(
            "astar",
            s3.plan_astar3d,
            s3.AStar3DConfig,
            "traditional A* on voxels, optimal 26-connected path",
        ),
        PlannerSpec3D(
            "dijkstra", s3.plan_dijkstra3d, s3.Dijkstra3DConfig, "uniform-cost search on voxels"
        ),
        PlannerSpec3D(
            "weighted_astar",
            s3.plan_weighted_astar3d,
            s3.WeightedAStar3DConfig,
            "fixed-weight A* on voxels, f = g + w h",
        ),
        PlannerSpec3D(
            "improved_astar",
            s3.plan_improved_astar3d,
            s3.ImprovedAStar3DConfig,
            "the paper's improved search in 3D only (Eq. 3-6, beta in 3D)",
        ),
        PlannerSpec3D(
            "improved",
            s3.plan_improved_astar3d,
            s3.ImprovedAStar3DConfig,
            "the paper's algorithm in 3D: improved A* + pruning + B-spline, 30 deg climb limit",
            post=paper_post,
            preset_of="improved_astar",
            validity_defaults=flight,
        ),
        PlannerSpec3D(
            "improved_bounded",
            s3.plan_improved_astar3d,
            s3.ImprovedAStar3DConfig,
            "the 3D pipeline with h's weight kept >= A*'s: for large maps",
            post=paper_post,
            preset_of="improved_astar",
            search_defaults=(("min_weight", 1.0),),
            validity_defaults=flight,
        ),
        PlannerSpec3D("theta_star", s3.plan_theta_star3d, gs.ThetaStarConfig, "Theta* on voxels"),
        PlannerSpec3D(
            "rrt", plan_rrt3d, RRTConfig, "rapidly-exploring random tree on voxels", stochastic=True
        ),
    ]
    return {s.name: s for s in specs}


REGISTRY3D: dict[str, PlannerSpec3D] = _registry()


def get_planner3d(name: str) -> PlannerSpec3D:
    """The planner ``name`` for voxel maps; a one-line error lists the known names."""
    try:
        return REGISTRY3D[name]
    except (KeyError, TypeError):
        raise InvalidParameterError(
            f"planner {name!r} does not plan on voxel maps; 3D planners: {', '.join(REGISTRY3D)}",
            field="planner",
        ) from None


# --------------------------------------------------------------- pipeline
def postprocess3d(
    problem: s3.VoxelProblem, res: PlanResult, post: PostConfig, *, name: str, search_s: float
) -> PlanResult:
    """Pruning and smoothing of a 3D search result on the problem's checker.

    :func:`forestnav.pipelines.postprocess` with the voxel stages: ``stages``
    holds ``raw``, ``pruned`` and, when smoothing, ``smoothed``; ``flags``
    ``curve``, ``smoothing_fallback``, ``sharp_corners`` and ``smoothing_iterations``.
    """
    return postprocess(
        problem,
        res,
        post,
        name=name,
        search_s=search_s,
        prune=prune_turning_points3,
        smooth=smooth_bspline3,
        to_world=problem.grid.voxel_to_world,
    )


def _execute(
    spec: PlannerSpec3D, problem: s3.VoxelProblem, search: BaseConfig, post: PostConfig
) -> PlanResult:
    t0 = time.perf_counter()
    res = spec.func(problem, search)
    if post.active or spec.preset_of is not None:
        return postprocess3d(problem, res, post, name=spec.name, search_s=time.perf_counter() - t0)
    res.params["planner"] = spec.name
    res.params.update(post.as_dict())
    if res.planner != spec.name:
        res = dataclasses.replace(res, planner=spec.name)
    return res


def _checker_for(vmap: VoxelMap, validity: s3.VoxelValidityConfig) -> VoxelChecker:
    return VoxelChecker.for_map(
        vmap,
        validity.clearance_m,
        corner_cutting=validity.corner_cutting,
        min_height_m=validity.min_height_m,
        max_height_m=validity.max_height_m,
        max_climb_deg=validity.max_climb_deg,
    )


def _same(ch: VoxelChecker, v: s3.VoxelValidityConfig) -> bool:
    return (
        v.clearance_m == ch.clearance_m
        and v.min_height_m == ch.min_height_m
        and v.max_height_m == ch.max_height_m
        and v.max_climb_deg == ch.max_climb_deg
        and not v.corner_cutting
    )


def run_planner3d(problem: s3.VoxelProblem, planner: str = "astar", **params: Any) -> PlanResult:
    """Run a 3D planner on a problem; validity parameters that differ from the problem's
    checker (given explicitly, or the entry's defaults) give it the map's checker for them."""
    spec = get_planner3d(planner)
    search, validity, post = spec.configs(params)
    ch = problem.checker
    if not _same(ch, validity) and (VALIDITY3D_FIELDS & set(params) or spec.validity_defaults):
        problem = s3.VoxelProblem(_checker_for(ch.grid, validity), problem.start, problem.goal)
    return _execute(spec, problem, search, post)


def plan3d(
    grid: VoxelMap | VoxelChecker,
    start: ArrayLike,
    goal: ArrayLike,
    planner: str = "astar",
    **params: Any,
) -> PlanResult:
    """Plan on a voxel map from ``start`` to ``goal`` (``(x, y, z)`` voxels).

    Parameters
    ----------
    grid
        The map, or a :class:`~forestnav.collision.voxel.VoxelChecker` built for it
        (then the validity parameters must not be given; the checker's settings
        are used as they are).
    start, goal
        Integer voxels ``(x, y, z)``: x = column, y = row from the top, z = layer
        from the bottom.
    planner
        A name of :data:`REGISTRY3D`.
    params
        Search, validity (``clearance_m``, ``min_height_m``, ``max_height_m``,
        ``max_climb_deg``) and post-processing (``prune``, ``smooth``, ``radius``,
        ``adaptive_radius``, ``max_radius``) parameters, as values or strings.

    Returns
    -------
    PlanResult
        ``path`` ``(N, 3)`` in voxels, ``path_world`` ``(N, 3)`` in metres (Z above
        ground), ``stats.cost`` in voxels.

    Examples
    --------
    >>> import numpy as np
    >>> occ = np.zeros((4, 6, 6), bool); occ[:3, :, 3] = True  # a wall with a gap on top
    >>> r = plan3d(VoxelMap(occ), (0, 2, 0), (5, 2, 0), "astar")
    >>> r.status.name, r.path.shape[1], int(r.path[:, 2].max()), round(r.stats.cost, 3)
    ('SUCCESS', 3, 3, 9.243)
    >>> r = plan3d(VoxelMap(occ), (0, 2, 0), (5, 2, 0), "improved")
    >>> r.status.name, r.flags["curve"], r.params["max_climb_deg"]
    ('SUCCESS', True, 30.0)
    """
    spec = get_planner3d(planner)
    if isinstance(grid, VoxelChecker):
        if VALIDITY3D_FIELDS & set(params):
            raise InvalidParameterError(
                "give the validity parameters either to the checker or to plan(), not both",
                field="clearance_m",
            )
        search, _, post = spec.configs(params)
        return _execute(spec, s3.VoxelProblem(grid, start, goal), search, post)
    if not isinstance(grid, VoxelMap):
        raise InvalidParameterError(
            f"expected a VoxelMap or a VoxelChecker, got {type(grid).__name__}"
        )
    search, validity, post = spec.configs(params)
    problem = s3.VoxelProblem(_checker_for(grid, validity), start, goal)
    return _execute(spec, problem, search, post)
