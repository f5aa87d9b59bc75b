"""Grid searches built on the one compiled kernel: A*, Dijkstra, weighted A*,
the paper's improved A*, and Theta*.

"Nodes traversed" in the paper is read as ``stats.expanded``: the number of
nodes closed (popped from the open list and expanded). ``stats.generated``
counts pushes onto the open list.
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass
from typing import Literal

import numpy as np

from forestnav.errors import InvalidParameterError
from forestnav.maps.grid import GridMap
from forestnav.planning import _kernel as K
from forestnav.planning.config import BaseConfig
from forestnav.planning.problem import PlanningProblem, PlanResult, SearchStats, Status

__all__ = [
    "AStarConfig",
    "DijkstraConfig",
    "ImprovedAStarConfig",
    "ThetaStarConfig",
    "WeightedAStarConfig",
    "plan_astar",
    "plan_dijkstra",
    "plan_improved_astar",
    "plan_theta_star",
    "plan_weighted_astar",
]

Heuristic = Literal["octile", "euclidean", "manhattan", "chebyshev", "zero"]


@dataclass(frozen=True)
class GridSearchConfig(BaseConfig):
    """Move rule and limits shared by the grid searches.

    Attributes
    ----------
    connectivity
        8 (default) or 4 neighbours. Straight steps cost 1, diagonal steps sqrt(2).
    corner_cutting
        False (default): a diagonal move needs both orthogonal neighbours free,
        the same rule as :func:`~forestnav.collision.segment_is_free`. True: only
        the target cell must be free (pyastar2d's rule).
    max_expansions
        Stop with ``ITERATION_LIMIT`` after this many expansions (0 = no limit).
    """

    connectivity: int = 8
    corner_cutting: bool = False
    max_expansions: int = 0

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.connectivity not in (4, 8):
            raise InvalidParameterError(f"connectivity must be 4 or 8, got {self.connectivity}")
        if self.max_expansions < 0:
            raise InvalidParameterError(f"max_expansions must be >= 0, got {self.max_expansions}")


@dataclass(frozen=True)
class AStarConfig(GridSearchConfig):
    """Traditional A* (Hart et al. 1968; the paper's Eq. 1): ``f = g + h``.

    Attributes
    ----------
    heuristic
        ``octile`` (default; exact on an empty 8-connected grid, so A* is optimal
        and expands few nodes), ``euclidean``, ``manhattan`` (inadmissible with
        diagonal moves), ``chebyshev``, ``zero`` (Dijkstra).
    """

    heuristic: Heuristic = "octile"


@dataclass(frozen=True)
class DijkstraConfig(GridSearchConfig):
    """Dijkstra's algorithm: the kernel with ``h = 0``."""


@dataclass(frozen=True)
class WeightedAStarConfig(GridSearchConfig):
    """Fixed-weight A*, the paper's ref. [38] (Cao et al.): ``f = g + w h``.

    The paper does not state the weight that ref. [38] used; the default
    ``w = 1.5`` is a common choice that bounds the cost at 1.5x optimal.
    """

    w: float = 1.5
    heuristic: Heuristic = "octile"

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.w < 1.0:
            raise InvalidParameterError(f"weight w must be >= 1, got {self.w}")


@dataclass(frozen=True)
class ImprovedAStarConfig(GridSearchConfig):
    """The paper's improved A* search (its Optimization 1 with the steering heuristic).

    Reading of the paper (section 2.2, Eq. 3-6 and 8), each choice a field:

    * **Eq. (3), segmented evaluation**::

          f(n) = a g(n) + (b + d/L) h(n)   if h(n) >= L/3   (far from the goal)
          f(n) =   g(n) +     (d/L) h(n)   otherwise        (near the goal)

      with ``a = 2, b = 1`` (Eq. 8). ``d`` is the Euclidean distance in cells
      from node ``n`` to the goal, ``L`` the Euclidean distance from start to
      goal. The segment threshold is ``segment_fraction * L`` (the paper's L/3);
      ``segment_test = "h"`` compares the full heuristic ``h(n)`` as Eq. (3) is
      written, ``"d"`` compares the distance ``d``.
    * **Eq. (4)-(6), steering cost**: ``h(n) = (1 + k beta) h_d(n)``, where
      ``beta`` in [0, pi] is the angle between the move from the expanded node
      to its neighbour ``n`` and the direction from the expanded node to the goal
      (Eq. 4), and ``h_d`` is the distance heuristic (``heuristic``, default
      Euclidean). ``h`` thus depends on the edge by which ``n`` was reached; it
      is computed when ``n`` is pushed.
    * Switches for the ablation: ``segmented=False`` uses the near-goal formula
      everywhere; ``dynamic=False`` replaces ``d/L`` by 1; ``steering=False``
      sets ``h = h_d``. With all three off, ``f = g + h_d``: traditional A*
      (same cost and same expansions; a test checks it).
    * Closed nodes are not reopened (``reopen=False``), as in the paper's
      implementation; the heuristic is inconsistent, so this can cost
      optimality, which the paper accepts.

    ``k`` (which the paper leaves open) defaults to 0.25, the value that
    ``forestnav reproduce table1`` selects at the paper's ``a = 2, b = 1`` (100
    random 30x30 maps: mean length 1.0046x optimal with 91 nodes traversed, against
    1.0064x and 119 nodes for ``k = 0`` and 1.012x and 84 nodes for ``k = 0.5``).
    Over the whole ``(a, b, k)`` grid the sweep's rule (shortest mean length, then
    fewest nodes within 0.5% of it) picks ``a = 6, b = 2.5, k = 1``: 88.9 nodes
    and 1.0051x against 91.0 nodes and 1.0046x at the defaults, a difference far
    inside the map-to-map spread, so the defaults keep the paper's Eq. (8).
    """

    a: float = 2.0
    b: float = 1.0
    k: float = 0.25
    heuristic: Heuristic = "euclidean"
    segment_fraction: float = 1.0 / 3.0
    segment_test: Literal["h", "d"] = "h"
    segmented: bool = True
    dynamic: bool = True
    steering: bool = True
    reopen: bool = False

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.a <= 0:
            raise InvalidParameterError(f"a must be > 0, got {self.a}")
        if self.b < 0 or self.k < 0 or self.segment_fraction < 0:
            raise InvalidParameterError("b, k and segment_fraction must be >= 0")


@dataclass(frozen=True)
class ThetaStarConfig(BaseConfig):
    """Theta* (Nash, Daniel, Koenig & Felner 2007): any-angle A* on the grid.

    Attributes
    ----------
    w
        Heuristic weight (1 = the classic algorithm).
    max_expansions
        Expansion cap (0 = none).
    """

    w: float = 1.0
    max_expansions: int = 0


# ----------------------------------------------------------------------- glue
@dataclass
class _Prepared:
    grid: GridMap
    occ: np.ndarray
    wp: int
    start: int
    goal: int


def prepare(problem: PlanningProblem, clearance_m: float) -> _Prepared | Status:
    """Inflate if asked, check the endpoints, and index start and goal on the padded grid."""
    if clearance_m > 0:
        grid = problem.grid.inflate(clearance_m)
        problem = PlanningProblem(grid, problem.start, problem.goal)
    grid = problem.grid
    status = problem.check()
    if status is not None:
        return status
    wp = grid.width + 2
    (sx, sy), (gx, gy) = problem.start, problem.goal
    return _Prepared(
        grid,
        np.ascontiguousarray(grid.occupancy, dtype=np.bool_),
        wp,
        (sy + 1) * wp + sx + 1,
        (gy + 1) * wp + gx + 1,
    )


def _to_cells(nodes: np.ndarray, prep: _Prepared) -> tuple[np.ndarray, np.ndarray]:
    """Kernel nodes to the path in cells and in world metres, in one compiled pass."""
    g = prep.grid
    return K.node_cells(
        nodes, prep.wp, float(g.origin[0]), float(g.origin[1]), float(g.resolution), g.height
    )


_STATUS = {
    K.ST_SUCCESS: Status.SUCCESS,
    K.ST_NO_PATH: Status.NO_PATH,
    K.ST_LIMIT: Status.ITERATION_LIMIT,
}


_COST4 = K._COST.copy()
_COST4[4:] = np.inf  # 4-connectivity: no diagonal moves
_PP_ONE = np.ones(1)  # the plain policies' parameter vector: heuristic weight 1


def _costs(connectivity: int) -> np.ndarray:
    """Step costs in the kernel's neighbour order; 4-connectivity disables diagonals."""
    return K._COST if connectivity == 8 else _COST4


@functools.lru_cache(maxsize=64)
def _offsets(wp: int) -> np.ndarray:
    """Neighbour offsets for a padded width (cached: per-call numpy work shows on small maps)."""
    return K.neighbour_offsets(wp)


def _run(
    problem: PlanningProblem,
    cfg: GridSearchConfig,
    name: str,
    policy: int,
    pp: np.ndarray | None = None,
    *,
    reopen: bool = False,
    consistent: bool = False,
    improved: bool = False,
) -> PlanResult:
    """Run :func:`~forestnav.planning._kernel.best_first` with one policy and wrap the result."""
    t0 = time.perf_counter()
    params = {"planner": name, **cfg.as_dict()}
    prep = prepare(problem, cfg.clearance_m)
    if isinstance(prep, Status):
        return PlanResult.failure(problem, name, prep, params=params)
    if improved:
        # L: Euclidean start-goal distance in cells; the segment threshold is a fraction of it
        assert pp is not None
        (sx, sy), (gx, gy) = problem.start, problem.goal
        big_l = math.hypot(gx - sx, gy - sy)
        pp = pp.copy()
        pp[K.IP_L] = big_l
        pp[K.IP_THR] *= big_l
    pp_arr = _PP_ONE if pp is None else np.asarray(pp, dtype=np.float64)
    offs = _offsets(prep.wp)
    costs = _costs(cfg.connectivity)
    code, nodes, cost, expanded, generated = K.best_first(
        prep.occ,
        prep.start,
        prep.goal,
        offs,
        costs,
        cfg.corner_cutting,
        policy,
        pp_arr,
        reopen,
        consistent,
        cfg.max_expansions,
    )
    stats = SearchStats(expanded=int(expanded), generated=int(generated), iterations=int(expanded))
    status = _STATUS[int(code)]
    if status is not Status.SUCCESS:
        stats.time_s = time.perf_counter() - t0
        return PlanResult.failure(problem, name, status, stats, params)
    path, world = _to_cells(nodes, prep)
    stats.cost = float(cost)
    stats.time_s = time.perf_counter() - t0
    stats.stage_times["search"] = stats.time_s
    return PlanResult(Status.SUCCESS, name, path, world, stats, params)


def plan_astar(problem: PlanningProblem, config: AStarConfig | None = None) -> PlanResult:
    """Traditional A*: optimal octile-cost grid path (with an admissible heuristic).

    Examples
    --------
    >>> import numpy as np
    >>> from forestnav import GridMap, PlanningProblem
    >>> occ = np.zeros((5, 5), bool); occ[1:4, 2] = True
    >>> r = plan_astar(PlanningProblem(GridMap(occ), (0, 2), (4, 2)))
    >>> r.status.name, round(r.stats.cost, 3)
    ('SUCCESS', 6.828)
    """
    cfg = config or AStarConfig()
    # octile/euclidean/chebyshev/zero are consistent on both move sets; Manhattan only on 4
    consistent = cfg.heuristic != "manhattan" or cfg.connectivity == 4
    return _run(problem, cfg, "astar", K.PLAIN_POLICIES[cfg.heuristic], consistent=consistent)


def plan_dijkstra(problem: PlanningProblem, config: DijkstraConfig | None = None) -> PlanResult:
    """Dijkstra's algorithm (uniform-cost search) on the 8- or 4-connected grid."""
    cfg = config or DijkstraConfig()
    return _run(problem, cfg, "dijkstra", K.PLAIN_POLICIES["zero"], consistent=True)


def plan_weighted_astar(
    problem: PlanningProblem, config: WeightedAStarConfig | None = None
) -> PlanResult:
    """Fixed-weight A*, ``f = g + w h`` (the paper's ref. [38]); closed nodes are not reopened."""
    cfg = config or WeightedAStarConfig()
    pp = np.array([cfg.w], dtype=np.float64)
    return _run(
        problem,
        cfg,
        "weighted_astar",
        K.PLAIN_POLICIES[cfg.heuristic],
        pp,
        consistent=cfg.w == 1.0 and cfg.heuristic != "manhattan",
    )


def improved_params(cfg: ImprovedAStarConfig) -> np.ndarray:
    """The kernel's parameter vector for the improved policy (``IP_*`` slots)."""
    pp = np.zeros(10, dtype=np.float64)
    pp[K.IP_A] = cfg.a
    pp[K.IP_B] = cfg.b
    pp[K.IP_THR] = cfg.segment_fraction  # scaled by L in _run
    pp[K.IP_SEG_ON_D] = float(cfg.segment_test == "d")
    pp[K.IP_SEGMENTED] = float(cfg.segmented)
    pp[K.IP_DYNAMIC] = float(cfg.dynamic)
    pp[K.IP_STEERING] = float(cfg.steering)
    pp[K.IP_K] = cfg.k
    pp[K.IP_HKIND] = float(K.HEURISTICS[cfg.heuristic])
    return pp


def plan_improved_astar(
    problem: PlanningProblem, config: ImprovedAStarConfig | None = None
) -> PlanResult:
    """The paper's improved A* search, Eq. (3)-(6); see :class:`ImprovedAStarConfig`."""
    cfg = config or ImprovedAStarConfig()
    return _run(
        problem,
        cfg,
        "improved_astar",
        K.IMPROVED_POLICY,
        improved_params(cfg),
        reopen=cfg.reopen,
        improved=True,
    )


def plan_theta_star(problem: PlanningProblem, config: ThetaStarConfig | None = None) -> PlanResult:
    """Theta*: any-angle paths whose legs pass the project's segment check."""
    cfg = config or ThetaStarConfig()
    t0 = time.perf_counter()
    prep = prepare(problem, cfg.clearance_m)
    params = {"planner": "theta_star", **cfg.as_dict()}
    if isinstance(prep, Status):
        return PlanResult.failure(problem, "theta_star", prep, params=params)
    offs = _offsets(prep.wp)
    code, nodes, cost, expanded, generated = K.theta_star_kernel(
        prep.occ,
        prep.start,
        prep.goal,
        offs,
        K._DX,
        K._DY,
        K._COST,
        cfg.w,
        cfg.max_expansions,
    )
    stats = SearchStats(expanded=int(expanded), generated=int(generated), iterations=int(expanded))
    status = _STATUS[int(code)]
    if status is not Status.SUCCESS:
        stats.time_s = time.perf_counter() - t0
        return PlanResult.failure(problem, "theta_star", status, stats, params)
    stats.cost = float(cost) if math.isfinite(cost) else math.inf
    stats.time_s = time.perf_counter() - t0
    path, world = _to_cells(nodes, prep)
    return PlanResult(Status.SUCCESS, "theta_star", path, world, stats, params)
