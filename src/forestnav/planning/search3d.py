"""Searches on voxel maps: A*, Dijkstra, weighted A*, the paper's improved A* and Theta* in 3D.

The 3D problem (:class:`VoxelProblem`: a
:class:`~forestnav.collision.voxel.VoxelChecker`, a start and a goal voxel
``(x, y, z)``), its validity settings (:class:`VoxelValidityConfig`) and the
planner functions over the compiled 3D kernel
(:mod:`forestnav.planning._kernel3d`). The search configs are the 2D ones
(:class:`~forestnav.planning.grid_search.AStarConfig` and its siblings) with the
neighbourhood counted in voxels (26 or 6): every other field means what it
means in 2D. Results are :class:`~forestnav.planning.result.PlanResult` values
with ``(N, 3)`` paths in voxels and metres and the same :class:`Status` values.

Moves are 26-connected with Euclidean costs (1, sqrt 2, sqrt 3 voxels) and a
move is allowed only when every voxel of its bounding box is free; a climb
limit below 90 degrees changes the move set (:func:`~forestnav.planning._kernel3d.move_table`).
``stats.cost`` is the path's cost in voxels.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any, Literal, cast

import numpy as np
from numpy.typing import ArrayLike

from forestnav.collision.checker import CellState
from forestnav.collision.voxel import VoxelChecker
from forestnav.config import BaseConfig, param
from forestnav.errors import ProblemError
from forestnav.maps.voxel import VoxelMap
from forestnav.planning import _kernel3d as K3
from forestnav.planning import grid_search as gs
from forestnav.planning.budget import time_budget
from forestnav.planning.config import ValidityConfig
from forestnav.planning.problem import Status, endpoint_status
from forestnav.planning.result import PlanResult, SearchStats
from forestnav.planning.workspace import template, workspace

__all__ = [
    "AStar3DConfig",
    "Dijkstra3DConfig",
    "ImprovedAStar3DConfig",
    "VoxelProblem",
    "VoxelValidityConfig",
    "WeightedAStar3DConfig",
    "plan_astar3d",
    "plan_dijkstra3d",
    "plan_improved_astar3d",
    "plan_theta_star3d",
    "plan_weighted_astar3d",
]

Voxel = tuple[int, int, int]


# ----------------------------------------------------------------- validity
@dataclass(frozen=True)
class VoxelValidityConfig(ValidityConfig):
    """What a valid voxel and a valid motion are on a voxel map.

    Attributes
    ----------
    clearance_m
        Total safety margin from the raw obstacles, metres (a ball around every
        obstacle voxel centre; the map's own inflation counts).
    corner_cutting
        Must stay False: 3D motions use the strict rule.
    min_height_m, max_height_m
        Vertical limits in metres above ground (``None``: the map's layers).
    max_climb_deg
        Steepest climb or descent of any motion, degrees (90: no limit). The
        searches leave out the moves steeper than this, and pruning and smoothing
        check it on every segment they make.
    """

    min_height_m: float | None = param(None, "lowest allowed height above ground", unit="m")
    max_height_m: float | None = param(None, "highest allowed height above ground", unit="m")
    max_climb_deg: float = param(
        90.0, "steepest climb or descent of a motion (90 = no limit)", unit="deg",
        min=0, max=90, min_open=True,
    )  # fmt: skip


# ------------------------------------------------------------------ problem
def _voxel(value: ArrayLike, name: str) -> Voxel:
    if (
        isinstance(value, tuple | list)
        and len(value) == 3
        and all(isinstance(v, int | np.integer) and not isinstance(v, bool) for v in value)
    ):
        return (int(value[0]), int(value[1]), int(value[2]))
    try:
        arr = np.asarray(value, dtype=np.float64).ravel()
    except (TypeError, ValueError):
        raise ProblemError(f"{name} must be three numbers x,y,z, got {value!r}") from None
    if arr.size != 3:
        raise ProblemError(f"{name} must be three numbers x,y,z (a voxel), got {value!r}")
    if not np.isfinite(arr).all():
        raise ProblemError(f"{name} must be finite, got {tuple(arr.tolist())}")
    if not np.all(arr == np.round(arr)):
        raise ProblemError(
            f"{name} must be integer voxel coordinates x,y,z, got {tuple(arr.tolist())}"
        )
    if np.abs(arr).max() > 2**62:
        raise ProblemError(f"{name} is far off any map, got {tuple(arr.tolist())}")
    return (int(arr[0]), int(arr[1]), int(arr[2]))


@dataclass(frozen=True, init=False)
class VoxelProblem:
    """A voxel checker, a start voxel and a goal voxel ``(x, y, z)``.

    Built from a :class:`~forestnav.collision.voxel.VoxelChecker`, or from a
    :class:`~forestnav.maps.voxel.VoxelMap` and the checker's settings (then the
    map's shared checker is used). :meth:`check` returns the status the problem
    fails with before any search (``None`` when it is well posed).

    Examples
    --------
    >>> occ = np.zeros((2, 3, 4), bool); occ[1, 1, 1] = True
    >>> p = VoxelProblem(VoxelMap(occ), (0, 0, 0), (1, 1, 1))
    >>> p.check().name, p.describe_failure(p.check())
    ('GOAL_BLOCKED', 'goal 1,1,1 is inside an obstacle or unknown space: choose a free voxel')
    """

    checker: VoxelChecker
    start: Voxel
    goal: Voxel

    def __init__(
        self, grid: VoxelMap | VoxelChecker, start: ArrayLike, goal: ArrayLike, **validity: Any
    ) -> None:
        if isinstance(grid, VoxelChecker):
            if validity:
                raise ProblemError("give the validity settings to the checker or here, not both")
            checker = grid
        elif isinstance(grid, VoxelMap):
            checker = VoxelChecker.for_map(grid, **validity)
        else:
            raise ProblemError(f"grid must be a VoxelMap, got {type(grid).__name__}")
        object.__setattr__(self, "checker", checker)
        object.__setattr__(self, "start", _voxel(start, "start"))
        object.__setattr__(self, "goal", _voxel(goal, "goal"))

    @property
    def grid(self) -> VoxelMap:
        """The map as given."""
        return self.checker.grid

    def check(self) -> Status | None:
        """The status the problem fails with before any search, or ``None``."""
        ch = self.checker
        return endpoint_status(ch.cell_state(self.start), ch.cell_state(self.goal))

    def describe_failure(self, status: Status) -> str:
        """A one-line explanation of a failure status."""
        g = self.grid
        ch = self.checker
        if status is Status.OUT_OF_BOUNDS:
            bad = "start" if ch.cell_state(self.start) is CellState.OUT_OF_BOUNDS else "goal"
            c = self.start if bad == "start" else self.goal
            if ch.outside_heights(c):
                h = float(g.layer_heights()[c[2]])
                lo = "-inf" if ch.min_height_m is None else f"{ch.min_height_m:g}"
                hi = "inf" if ch.max_height_m is None else f"{ch.max_height_m:g}"
                return (
                    f"{bad} {c[0]},{c[1]},{c[2]} lies {h:.3g} m above ground, outside the "
                    f"height limits {lo}..{hi} m (min_height_m, max_height_m)"
                )
            return (
                f"{bad} {c[0]},{c[1]},{c[2]} is off the {g.nx}x{g.ny}x{g.nz} voxel map "
                f"(x must be 0..{g.nx - 1}, y 0..{g.ny - 1}, z 0..{g.nz - 1})"
            )
        if status in (Status.START_BLOCKED, Status.GOAL_BLOCKED):
            which, c = (
                ("start", self.start) if status is Status.START_BLOCKED else ("goal", self.goal)
            )
            return (
                f"{which} {c[0]},{c[1]},{c[2]} is inside an obstacle or unknown space: "
                "choose a free voxel"
            )
        if status in (Status.START_IN_MARGIN, Status.GOAL_IN_MARGIN):
            which, c = (
                ("start", self.start) if status is Status.START_IN_MARGIN else ("goal", self.goal)
            )
            d = float(ch.cell_clearance([c])[0])
            return (
                f"{which} {c[0]},{c[1]},{c[2]}: its voxel comes within {d:.3g} m of an obstacle, "
                f"closer than clearance_m={max(ch.clearance_m, g.inflation_m):g}: choose a "
                "voxel farther from the obstacles or lower clearance_m"
            )
        if status is Status.NO_PATH:
            if ch.max_climb_deg < 90:
                return (
                    "no collision-free path joins start and goal within the climb limit "
                    f"max_climb_deg={ch.max_climb_deg:g}"
                )
            return "no collision-free path joins start and goal"
        if status is Status.ITERATION_LIMIT:
            return (
                "the planner stopped at its iteration or expansion limit before reaching the goal"
            )
        return status.value


# ------------------------------------------------------------------ configs
@dataclass(frozen=True)
class AStar3DConfig(gs.AStarConfig):
    """Traditional A* on voxels: ``f = g + h``; ``octile`` is the 26-connected octile distance.

    With a climb limit below 35.26 degrees the move set holds two-voxel climbing
    moves, for which the octile distance overestimates; the search then uses the
    Euclidean distance (recorded as ``heuristic_used`` in the result's params).
    """

    # the 2D field's values name the 2D neighbourhoods; here they are 26 or 6
    connectivity: Literal[6, 26] = param(26, "neighbours of a voxel (26 or 6)")  # type: ignore[assignment]


@dataclass(frozen=True)
class Dijkstra3DConfig(gs.DijkstraConfig):
    """Dijkstra's algorithm on voxels."""

    connectivity: Literal[6, 26] = param(26, "neighbours of a voxel (26 or 6)")  # type: ignore[assignment]


@dataclass(frozen=True)
class WeightedAStar3DConfig(gs.WeightedAStarConfig):
    """Fixed-weight A* on voxels, ``f = g + w h``."""

    connectivity: Literal[6, 26] = param(26, "neighbours of a voxel (26 or 6)")  # type: ignore[assignment]


@dataclass(frozen=True)
class ImprovedAStar3DConfig(gs.ImprovedAStarConfig):
    """The paper's improved A* on voxels: Eq. (3)-(6) with ``d``, ``L`` and ``beta`` in 3D.

    ``beta`` (Eq. 4) is the angle between the 3D move and the 3D direction to the
    goal; ``d`` and ``L`` are 3D Euclidean distances in voxels. Every field as in
    :class:`~forestnav.planning.grid_search.ImprovedAStarConfig`.
    """

    connectivity: Literal[6, 26] = param(26, "neighbours of a voxel (26 or 6)")  # type: ignore[assignment]


# --------------------------------------------------------------------- glue
def resolved_params3(planner: str, config: BaseConfig, ch: VoxelChecker) -> dict[str, Any]:
    """The configuration a 3D planner ran with: its name, its config and the validity settings."""
    return {
        "planner": planner,
        **config.as_dict(),
        "clearance_m": ch.clearance_m,
        "corner_cutting": False,
        "min_height_m": ch.min_height_m,
        "max_height_m": ch.max_height_m,
        "max_climb_deg": ch.max_climb_deg,
    }


def failure3(
    problem: VoxelProblem,
    planner: str,
    status: Status,
    stats: SearchStats | None = None,
    params: dict[str, Any] | None = None,
) -> PlanResult:
    """A 3D result without a path (``(0, 3)`` arrays), with the problem's explanation."""
    empty = np.zeros((0, 3), dtype=np.float64)
    return PlanResult(
        status,
        planner,
        empty,
        empty.copy(),
        stats or SearchStats(),
        dict(params or {}),
        message=problem.describe_failure(status),
    )


def success3(
    problem: VoxelProblem,
    planner: str,
    path: ArrayLike,
    stats: SearchStats,
    params: dict[str, Any] | None = None,
) -> PlanResult:
    """A successful 3D result; ``path_world`` from the map's frame."""
    p = np.asarray(path, dtype=np.float64).reshape(-1, 3)
    return PlanResult(
        Status.SUCCESS, planner, p, problem.grid.voxel_to_world(p), stats, dict(params or {})
    )


def precheck3(
    planner: str, config: BaseConfig, problem: VoxelProblem
) -> tuple[dict[str, Any], PlanResult | None]:
    """Resolved parameters, and the failure result of an ill-posed problem (else ``None``)."""
    params = resolved_params3(planner, config, problem.checker)
    status = problem.check()
    if status is None:
        return params, None
    return params, failure3(problem, planner, status, params=params)


def moves_of(checker: VoxelChecker, connectivity: int) -> K3.MoveTable:
    """The move table of a checker's climb limit and a connectivity."""
    return K3.move_table(int(connectivity), checker.max_climb_deg)


def strides(vmap: VoxelMap) -> tuple[int, int]:
    """Padded strides ``(sy, sz)`` of a map's search grid."""
    sy = vmap.nx + 2 * K3.PAD
    return sy, sy * (vmap.ny + 2 * K3.PAD)


def node_of(v: Voxel, sy: int, sz: int) -> int:
    """The padded node index of voxel ``v``."""
    return (v[2] + K3.PAD) * sz + (v[1] + K3.PAD) * sy + v[0] + K3.PAD


_STATUS = {
    K3.ST_SUCCESS: Status.SUCCESS,
    K3.ST_NO_PATH: Status.NO_PATH,
    K3.ST_LIMIT: Status.ITERATION_LIMIT,
    K3.ST_TIME: Status.TIME_LIMIT,
}


@dataclass(frozen=True)
class Setup3:
    """How a 3D search runs the kernel: name, policy, parameters and mode."""

    name: str
    policy: int
    pp: K3.PolicyParams
    consistent: bool
    reopen: bool = False
    improved: bool = False
    heuristic_used: str = ""


def _plain(name: str, heuristic: str, w: float, table: K3.MoveTable, connectivity: int) -> Setup3:
    used = "euclidean" if heuristic == "octile" and table.long else heuristic
    consistent = w == 1.0 and (used != "manhattan" or connectivity == 6)
    pp = K3.PolicyParams(w=w, h_kind=K3.HEURISTICS[used])
    policy = K3.PLAIN_POLICIES[used]
    return Setup3(name, policy, pp, consistent, heuristic_used=used if used != heuristic else "")


def improved_params3(cfg: gs.ImprovedAStarConfig, start: Voxel, goal: Voxel) -> K3.PolicyParams:
    """The kernel's parameters of the improved policy for one query (``L`` in 3D, voxels)."""
    big_l = math.dist(start, goal)
    return K3.PolicyParams(
        a=cfg.a,
        b=cfg.b,
        threshold=cfg.segment_fraction * big_l,
        segment_on_d=cfg.segment_test == "d",
        segmented=cfg.segmented,
        dynamic=cfg.dynamic,
        steering=cfg.steering,
        k=cfg.k,
        big_l=big_l,
        h_kind=K3.HEURISTICS[cfg.heuristic],
        min_weight=cfg.min_weight,
        max_weight=math.inf if cfg.max_weight is None else cfg.max_weight,
    )


def _run3(problem: VoxelProblem, cfg: Any, setup: Setup3) -> PlanResult:
    t0 = time.perf_counter()
    params, failed = precheck3(setup.name, cfg, problem)
    if setup.heuristic_used:
        params["heuristic_used"] = setup.heuristic_used
    if failed is not None:
        return failed
    ch = problem.checker
    table = moves_of(ch, cfg.connectivity)
    sy, sz = strides(problem.grid)
    offs, box_off = table.offsets(sy, sz)
    pp = setup.pp
    if setup.improved:
        pp = improved_params3(cfg, problem.start, problem.goal)
        if setup.heuristic_used:  # octile overestimates the two-voxel climbing moves
            pp = pp._replace(h_kind=K3.HEURISTICS[setup.heuristic_used])
    search = K3.search_entry3(setup.policy, consistent=setup.consistent, reopen=setup.reopen)
    with workspace(cast(Any, ch)) as ws, time_budget(cfg.max_time_s) as stop:
        code, nodes, cost, expanded, generated = search(
            ws.g,
            sy,
            sz,
            node_of(problem.start, sy, sz),
            node_of(problem.goal, sy, sz),
            offs,
            table.cost,
            table.dx,
            table.dy,
            table.dz,
            table.box_start,
            box_off,
            pp,
            setup.reopen,
            cfg.max_expansions,
            stop,
        )
    status = _STATUS[int(code)]
    if status is not Status.SUCCESS:
        t = time.perf_counter() - t0
        stats = SearchStats(int(expanded), int(generated), int(expanded), t)
        return failure3(problem, setup.name, status, stats, params)
    path = K3.node_voxels(nodes, sy, sz)
    t = time.perf_counter() - t0
    stats = SearchStats(int(expanded), int(generated), int(expanded), t, float(cost), {"search": t})
    return success3(problem, setup.name, path, stats, params)


def plan_astar3d(problem: VoxelProblem, config: gs.AStarConfig | None = None) -> PlanResult:
    """Traditional A* on voxels: an optimal path of the move set (admissible heuristic).

    Examples
    --------
    >>> occ = np.zeros((3, 5, 5), bool); occ[:, 1:4, 2] = True
    >>> r = plan_astar3d(VoxelProblem(VoxelMap(occ), (0, 2, 1), (4, 2, 1)))
    >>> r.status.name, r.path.shape[1], round(r.stats.cost, 3)
    ('SUCCESS', 3, 6.828)
    """
    cfg = config or AStar3DConfig()
    table = moves_of(problem.checker, cfg.connectivity)
    return _run3(problem, cfg, _plain("astar", cfg.heuristic, 1.0, table, cfg.connectivity))


def plan_dijkstra3d(problem: VoxelProblem, config: gs.DijkstraConfig | None = None) -> PlanResult:
    """Dijkstra's algorithm on voxels (A* with ``h = 0``)."""
    cfg = config or Dijkstra3DConfig()
    return _run3(
        problem, cfg, Setup3("dijkstra", K3.PLAIN_POLICIES["zero"], K3.PolicyParams(), True)
    )


def plan_weighted_astar3d(
    problem: VoxelProblem, config: gs.WeightedAStarConfig | None = None
) -> PlanResult:
    """Fixed-weight A* on voxels, ``f = g + w h``; closed voxels are not reopened."""
    cfg = config or WeightedAStar3DConfig()
    table = moves_of(problem.checker, cfg.connectivity)
    return _run3(
        problem, cfg, _plain("weighted_astar", cfg.heuristic, cfg.w, table, cfg.connectivity)
    )


def plan_improved_astar3d(
    problem: VoxelProblem, config: gs.ImprovedAStarConfig | None = None
) -> PlanResult:
    """The paper's improved A* search in 3D, Eq. (3)-(6); see :class:`ImprovedAStar3DConfig`."""
    cfg = config or ImprovedAStar3DConfig()
    table = moves_of(problem.checker, cfg.connectivity)
    used = "euclidean" if cfg.heuristic == "octile" and table.long else ""
    setup = Setup3(
        "improved_astar",
        K3.P_IMPROVED,
        K3.PolicyParams(),
        False,
        cfg.reopen,
        improved=True,
        heuristic_used=used,
    )
    return _run3(problem, cfg, setup)


def plan_theta_star3d(
    problem: VoxelProblem, config: gs.ThetaStarConfig | None = None
) -> PlanResult:
    """Theta* on voxels: any-angle paths whose legs pass the problem's checker."""
    cfg = config or gs.ThetaStarConfig()
    t0 = time.perf_counter()
    name = "theta_star"
    params, failed = precheck3(name, cfg, problem)
    if failed is not None:
        return failed
    ch = problem.checker
    table = moves_of(ch, 26)
    sy, sz = strides(problem.grid)
    offs, box_off = table.offsets(sy, sz)
    with time_budget(cfg.max_time_s) as stop:
        code, nodes, cost, expanded, generated = K3.theta_star_kernel3(
            ch.occupancy,
            ch.climb_tan,
            template(ch).copy(),
            sy,
            sz,
            node_of(problem.start, sy, sz),
            node_of(problem.goal, sy, sz),
            offs,
            table.cost,
            table.dx,
            table.dy,
            table.dz,
            table.box_start,
            box_off,
            float(cfg.w),
            cfg.max_expansions,
            stop,
        )
    status = _STATUS[int(code)]
    if status is not Status.SUCCESS:
        t = time.perf_counter() - t0
        stats = SearchStats(int(expanded), int(generated), int(expanded), t)
        return failure3(problem, name, status, stats, params)
    path = K3.node_voxels(nodes, sy, sz)
    t = time.perf_counter() - t0
    stats = SearchStats(int(expanded), int(generated), int(expanded), t, float(cost), {"search": t})
    return success3(problem, name, path, stats, params)
