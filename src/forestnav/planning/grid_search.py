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
from typing import Any, Literal

import numpy as np

from forestnav.collision.checker import GridChecker
from forestnav.config import param
from forestnav.errors import InvalidParameterError
from forestnav.limits import check_planner_memory
from forestnav.planning import _kernel as K
from forestnav.planning.budget import time_budget
from forestnav.planning.config import PlannerConfig
from forestnav.planning.problem import PlanningProblem, Status
from forestnav.planning.result import PlanResult, SearchStats, precheck, resolved_params_of
from forestnav.planning.workspace import template, workspace

__all__ = [
    "AStarConfig",
    "DijkstraConfig",
    "ImprovedAStarConfig",
    "ThetaStarConfig",
    "WeightedAStarConfig",
    "expanded_cells",
    "plan_astar",
    "plan_dijkstra",
    "plan_improved_astar",
    "plan_theta_star",
    "plan_weighted_astar",
]

Heuristic = Literal["octile", "euclidean", "manhattan", "chebyshev", "zero"]


@dataclass(frozen=True)
class GridSearchConfig(PlannerConfig):
    """Move set and limits shared by the grid searches.

    The move *rule* (whether diagonal moves may cut corners) and the clearance
    belong to the validity checker of the problem
    (:class:`~forestnav.collision.GridChecker`), shared with every
    post-processing stage.

    Attributes
    ----------
    connectivity
        8 (default) or 4 neighbours. Straight steps cost 1, diagonal steps sqrt(2).
    max_expansions
        Stop with ``ITERATION_LIMIT`` after this many expansions (0 = no limit).
    """

    connectivity: Literal[4, 8] = param(8, "neighbours of a cell (4 or 8)")
    max_expansions: int = param(0, "stop after this many expansions (0 = no limit)", min=0)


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

    heuristic: Heuristic = param("octile", "distance heuristic h")


@dataclass(frozen=True)
class DijkstraConfig(GridSearchConfig):
    """Dijkstra's algorithm: the kernel with ``h = 0``."""


@dataclass(frozen=True)
class WeightedAStarConfig(GridSearchConfig):
    """Fixed-weight A*, the paper's ref. [38] (Cao et al.): ``f = g + w h``.

    The paper does not state the weight that ref. [38] used; the default
    ``w = 1.5`` is a common choice that bounds the cost at 1.5x optimal.
    """

    w: float = param(1.5, "heuristic weight (cost <= w x optimal)", min=1.0)
    heuristic: Heuristic = param("octile", "distance heuristic h")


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
    * "Nodes traversed" is read as the nodes expanded (``stats.expanded``).
    * Beyond the paper, ``min_weight`` and ``max_weight`` bound the weight of
      ``h`` relative to that of ``g`` in both segments (``b + d/L`` against
      ``a`` in the far one, ``d/L`` against 1 in the near one). As written,
      Eq. (3) lets that weight fall to ``d/L < 1/3`` near the goal, where the
      search turns into Dijkstra's; ``min_weight=1`` keeps it at least A*'s
      (the registry's ``improved_bounded``).

    ``k`` (which the paper leaves open) defaults to 0.25, the value that
    ``forestnav reproduce table1`` selects at the paper's ``a = 2, b = 1`` (100
    random 30x30 maps: mean length 1.0046x optimal with 91 nodes traversed, against
    1.0064x and 119 nodes for ``k = 0`` and 1.012x and 84 nodes for ``k = 0.5``).
    Over the whole ``(a, b, k)`` grid the sweep's rule (shortest mean length, then
    fewest nodes within 0.5% of it) picks ``a = 6, b = 2.5, k = 1``: 88.9 nodes
    and 1.0051x against 91.0 nodes and 1.0046x at the defaults, a difference far
    inside the map-to-map spread, so the defaults keep the paper's Eq. (8).
    """

    a: float = param(2.0, "weight of g in the far segment (Eq. 3, 8)", min=0, min_open=True)
    b: float = param(1.0, "added weight of h in the far segment (Eq. 3, 8)", min=0)
    k: float = param(0.25, "steering weight of the heading deviation (Eq. 6)", min=0)
    heuristic: Heuristic = param("euclidean", "distance heuristic h_d (Eq. 6)")
    segment_fraction: float = param(
        1.0 / 3.0, "segment threshold as a fraction of L (the paper's L/3)", min=0
    )
    segment_test: Literal["h", "d"] = param("h", "compare h(n) (as Eq. 3) or d with the threshold")
    segmented: bool = param(True, "use the two-segment evaluation (Eq. 3)")
    dynamic: bool = param(True, "scale h by d/L (the dynamic weight)")
    steering: bool = param(True, "add the steering cost (Eq. 4-6)")
    reopen: bool = param(False, "reopen closed nodes when a cheaper path reaches them")
    min_weight: float = param(
        0.0, "floor of h's weight relative to g's, both segments (0 = Eq. 3 as written)", min=0
    )
    max_weight: float | None = param(
        None, "cap of h's weight relative to g's, both segments (none = Eq. 3 as written)", min=0
    )


@dataclass(frozen=True)
class ThetaStarConfig(PlannerConfig):
    """Theta* (Nash, Daniel, Koenig & Felner 2007): any-angle A* on the grid.

    Attributes
    ----------
    w
        Heuristic weight (1 = the classic algorithm).
    max_expansions
        Expansion cap (0 = none).
    """

    w: float = param(1.0, "heuristic weight (1 = classic Theta*)", min=1.0)
    max_expansions: int = param(0, "stop after this many expansions (0 = no limit)", min=0)


# ----------------------------------------------------------------------- glue
def _node(cell: tuple[int, int], wp: int) -> int:
    """The padded node index of cell ``(x, y)``."""
    return (cell[1] + 1) * wp + cell[0] + 1


def _to_cells(nodes: np.ndarray, problem: PlanningProblem) -> tuple[np.ndarray, np.ndarray]:
    """Kernel nodes to the path in cells and in world metres, in one compiled pass."""
    g = problem.grid
    return K.node_cells(
        nodes, g.width + 2, float(g.origin[0]), float(g.origin[1]), float(g.resolution), g.height
    )


_STATUS = {
    K.ST_SUCCESS: Status.SUCCESS,
    K.ST_NO_PATH: Status.NO_PATH,
    K.ST_LIMIT: Status.ITERATION_LIMIT,
    K.ST_TIME: Status.TIME_LIMIT,
}


_COST4 = K._COST.copy()
_COST4[4:] = np.inf  # 4-connectivity: no diagonal moves
_PLAIN = K.PolicyParams()  # the plain policies' parameters: heuristic weight 1


def _costs(connectivity: int) -> np.ndarray:
    """Step costs in the kernel's neighbour order; 4-connectivity disables diagonals."""
    return K._COST if connectivity == 8 else _COST4


@functools.lru_cache(maxsize=64)
def _offsets(wp: int) -> np.ndarray:
    """Neighbour offsets for a padded width (cached: per-call numpy work shows on small maps)."""
    return K.neighbour_offsets(wp)


_NO_RECORD = np.empty(0, np.int32)


def _run(
    problem: PlanningProblem,
    cfg: Any,
    setup: SearchSetup,
    record: np.ndarray = _NO_RECORD,
) -> PlanResult:
    """Run the kernel for one query as ``setup`` says and wrap the result.

    ``record`` (int32, padded node indices) receives the first ``len(record)``
    expanded nodes in order (:func:`expanded_cells`).
    """
    t0 = time.perf_counter()
    name, policy, reopen, consistent = setup.name, setup.policy, setup.reopen, setup.consistent
    pp = _for_query(setup, cfg, problem.start, problem.goal)
    params, failed = precheck(name, cfg, problem)
    if failed is not None:
        return failed
    ch = problem.checker
    wp = problem.grid.width + 2
    # g (8 B), heap (16 B), heap positions and touched cells (4 B each), parents (4 B)
    check_planner_memory((36 if reopen else 32) * wp * (problem.grid.height + 2), name,
                         problem.grid.shape)  # fmt: skip
    search = K.search_entry(policy, consistent=consistent, reopen=reopen)
    with workspace(ch) as ws, time_budget(cfg.max_time_s) as stop:
        code, nodes, cost, expanded, generated = search(
            ws.g,
            wp,
            _node(problem.start, wp),
            _node(problem.goal, wp),
            _offsets(wp),
            _costs(cfg.connectivity),
            ch.corner_cutting,
            pp,
            reopen,
            cfg.max_expansions,
            stop,
            record,
        )
    status = _STATUS[int(code)]
    if status is not Status.SUCCESS:
        stats = SearchStats(int(expanded), int(generated), int(expanded), time.perf_counter() - t0)
        return PlanResult.failure(problem, name, status, stats, params)
    path, world = _to_cells(nodes, problem)
    t = time.perf_counter() - t0
    stats = SearchStats(int(expanded), int(generated), int(expanded), t, float(cost), {"search": t})
    return PlanResult(Status.SUCCESS, name, path, world, stats, params)


@dataclass(frozen=True)
class SearchSetup:
    """How a grid search runs the kernel: its name, policy, parameters and mode.

    ``improved``: the policy's parameters depend on the query (``L`` and the
    segment threshold, filled in by :func:`improved_params`).
    """

    name: str
    policy: int
    pp: K.PolicyParams
    consistent: bool
    reopen: bool = False
    improved: bool = False


def setup_astar(cfg: AStarConfig) -> SearchSetup:
    """Traditional A*."""
    # octile/euclidean/chebyshev/zero are consistent on both move sets; Manhattan only on 4
    consistent = cfg.heuristic != "manhattan" or cfg.connectivity == 4
    return SearchSetup("astar", K.PLAIN_POLICIES[cfg.heuristic], _PLAIN, consistent)


def setup_dijkstra(cfg: DijkstraConfig) -> SearchSetup:
    """Dijkstra's algorithm."""
    return SearchSetup("dijkstra", K.PLAIN_POLICIES["zero"], _PLAIN, True)


def setup_weighted_astar(cfg: WeightedAStarConfig) -> SearchSetup:
    """Fixed-weight A*."""
    consistent = cfg.w == 1.0 and cfg.heuristic != "manhattan"
    return SearchSetup(
        "weighted_astar", K.PLAIN_POLICIES[cfg.heuristic], K.PolicyParams(w=cfg.w), consistent
    )


def setup_improved_astar(cfg: ImprovedAStarConfig) -> SearchSetup:
    """The paper's improved search (query-independent parameters; see :func:`improved_params`)."""
    return SearchSetup(
        "improved_astar",
        K.IMPROVED_POLICY,
        improved_params(cfg, (0, 0), (0, 0)),
        False,
        reopen=cfg.reopen,
        improved=True,
    )


def _for_query(
    setup: SearchSetup, cfg: Any, start: tuple[int, int], goal: tuple[int, int]
) -> K.PolicyParams:
    return improved_params(cfg, start, goal) if setup.improved else setup.pp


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
    return _run(problem, cfg, setup_astar(cfg))


def plan_dijkstra(problem: PlanningProblem, config: DijkstraConfig | None = None) -> PlanResult:
    """Dijkstra's algorithm (uniform-cost search) on the 8- or 4-connected grid."""
    cfg = config or DijkstraConfig()
    return _run(problem, cfg, setup_dijkstra(cfg))


def plan_weighted_astar(
    problem: PlanningProblem, config: WeightedAStarConfig | None = None
) -> PlanResult:
    """Fixed-weight A*, ``f = g + w h`` (the paper's ref. [38]); closed nodes are not reopened."""
    cfg = config or WeightedAStarConfig()
    return _run(problem, cfg, setup_weighted_astar(cfg))


def improved_params(
    cfg: ImprovedAStarConfig, start: tuple[int, int], goal: tuple[int, int]
) -> K.PolicyParams:
    """The kernel's parameters of the improved policy for one query.

    ``L`` is the Euclidean start-goal distance in cells, and the segment
    threshold ``segment_fraction * L``.
    """
    big_l = math.hypot(goal[0] - start[0], goal[1] - start[1])
    return K.PolicyParams(
        a=cfg.a,
        b=cfg.b,
        threshold=cfg.segment_fraction * big_l,
        segment_on_d=cfg.segment_test == "d",
        segmented=cfg.segmented,
        dynamic=cfg.dynamic,
        steering=cfg.steering,
        k=cfg.k,
        big_l=big_l,
        h_kind=K.HEURISTICS[cfg.heuristic],
        min_weight=cfg.min_weight,
        max_weight=math.inf if cfg.max_weight is None else cfg.max_weight,
    )


def plan_improved_astar(
    problem: PlanningProblem, config: ImprovedAStarConfig | None = None
) -> PlanResult:
    """The paper's improved A* search, Eq. (3)-(6); see :class:`ImprovedAStarConfig`."""
    cfg = config or ImprovedAStarConfig()
    return _run(problem, cfg, setup_improved_astar(cfg))


#: the searches :func:`plan_many_searches` runs in one compiled loop
SETUPS: dict[Any, Any] = {
    plan_astar: setup_astar,
    plan_dijkstra: setup_dijkstra,
    plan_weighted_astar: setup_weighted_astar,
    plan_improved_astar: setup_improved_astar,
}


def expanded_cells(
    problem: PlanningProblem, func: Any, config: Any
) -> tuple[PlanResult, np.ndarray]:
    """The search ``func`` (a grid search of :data:`SETUPS`) with its expanded cells.

    Returns the search's result, the very one ``func(problem, config)`` returns,
    and the ``(E, 2)`` cells ``(x, y)`` it expanded ("nodes traversed"), in
    order of expansion: ``E == result.stats.expanded``. The array costs 4 bytes
    per cell of the map, so it is a separate call, for figures and the page.

    Examples
    --------
    >>> from forestnav import GridMap
    >>> occ = np.zeros((3, 4), bool)
    >>> r, cells = expanded_cells(PlanningProblem(GridMap(occ), (0, 1), (3, 1)), plan_astar,
    ...                           AStarConfig())
    >>> r.stats.expanded, cells.tolist()
    (4, [[0, 1], [1, 1], [2, 1], [3, 1]])
    """
    if func not in SETUPS:
        raise InvalidParameterError(
            "expanded cells are recorded for the A* family only (astar, dijkstra, "
            "weighted_astar, improved_astar and the presets built on them)",
            field="planner",
        )
    grid = problem.grid
    wp = grid.width + 2
    n = wp * (grid.height + 2)
    check_planner_memory(4.0 * n, "recording the expanded cells", grid.shape)
    record = np.empty(n, np.int32)
    res = _run(problem, config, SETUPS[func](config), record)
    k = min(int(res.stats.expanded), n)
    nodes = record[:k].astype(np.int64)
    cells = np.stack([nodes % wp - 1, nodes // wp - 1], axis=1)
    return res, cells


def plan_many_searches(
    checker: GridChecker, starts: np.ndarray, goals: np.ndarray, func: Any, config: Any
) -> list[PlanResult]:
    """Run one grid search on many queries of one checker in one compiled loop.

    ``starts``, ``goals``: ``(N, 2)`` integer cells. Equal, query by query, to
    ``func(PlanningProblem(checker, start, goal), config)`` (same statuses,
    paths, costs and expansion counts; ``time_s`` is the loop's time shared out
    evenly). Queries that fail the problem check get their failure result
    without a search; the check is done for all queries at once.
    """
    setup = SETUPS[func](config)
    n = starts.shape[0]
    grid = checker.grid
    wp = grid.width + 2
    sx, sy, gx, gy = starts[:, 0], starts[:, 1], goals[:, 0], goals[:, 1]
    inside = (
        (sx >= 0) & (sx < grid.width) & (sy >= 0) & (sy < grid.height)
        & (gx >= 0) & (gx < grid.width) & (gy >= 0) & (gy < grid.height)
    )  # fmt: skip
    ok = inside.copy()
    ok[inside] = (
        ~checker.occupancy[sy[inside], sx[inside]] & ~checker.occupancy[gy[inside], gx[inside]]
    )
    params = resolved_params_of(setup.name, config, checker)
    results: list[PlanResult | None] = [None] * n
    for i in np.flatnonzero(~ok).tolist():
        problem = PlanningProblem(checker, tuple(starts[i]), tuple(goals[i]))
        status = problem.check()
        assert status is not None
        results[i] = PlanResult.failure(problem, setup.name, status, params=params)
    todo = np.flatnonzero(ok)
    if todo.size:
        s_nodes = ((sy[todo] + 1) * wp + sx[todo] + 1).astype(np.int64)
        g_nodes = ((gy[todo] + 1) * wp + gx[todo] + 1).astype(np.int64)
        if setup.improved:
            big_l = np.hypot(gx[todo] - sx[todo], gy[todo] - sy[todo]).astype(np.float64)
            thr = config.segment_fraction * big_l
        else:
            big_l = np.zeros(todo.size)
            thr = np.zeros(todo.size)
        check_planner_memory(36 * wp * (grid.height + 2), setup.name, grid.shape)
        entry = K.batch_entry(setup.policy, consistent=setup.consistent, reopen=setup.reopen)
        t0 = time.perf_counter()
        with workspace(checker) as ws, time_budget(config.max_time_s) as stop:
            codes, costs, expanded, generated, flat, offsets = entry(
                ws.g, wp, s_nodes, g_nodes, _offsets(wp), _costs(config.connectivity),
                checker.corner_cutting, setup.pp, big_l, thr, setup.reopen, config.max_expansions,
                stop,
            )  # fmt: skip
        share = (time.perf_counter() - t0) / todo.size
        ox, oy, res, h = (
            float(grid.origin[0]),
            float(grid.origin[1]),
            float(grid.resolution),
            grid.height,
        )
        for k, i in enumerate(todo.tolist()):
            e, g = int(expanded[k]), int(generated[k])
            status = _STATUS[int(codes[k])]
            if status is not Status.SUCCESS:
                problem = PlanningProblem(checker, tuple(starts[i]), tuple(goals[i]))
                stats = SearchStats(e, g, e, share)
                results[i] = PlanResult.failure(problem, setup.name, status, stats, params)
                continue
            path, world = K.node_cells(flat[offsets[k] : offsets[k + 1]], wp, ox, oy, res, h)
            stats = SearchStats(e, g, e, share, float(costs[k]), {"search": share})
            results[i] = PlanResult(Status.SUCCESS, setup.name, path, world, stats, dict(params))
    return [r for r in results if r is not None]


def plan_theta_star(problem: PlanningProblem, config: ThetaStarConfig | None = None) -> PlanResult:
    """Theta*: any-angle paths whose legs pass the problem's checker."""
    cfg = config or ThetaStarConfig()
    t0 = time.perf_counter()
    name = "theta_star"
    params, failed = precheck(name, cfg, problem)
    if failed is not None:
        return failed
    ch = problem.checker
    wp = problem.grid.width + 2
    # g (8 B), parents (4 B), closed flags (1 B), heap entries (12 B, grows with the open list)
    check_planner_memory(25 * wp * (problem.grid.height + 2), name, problem.grid.shape)
    with time_budget(cfg.max_time_s) as stop:
        code, nodes, cost, expanded, generated = K.theta_star_kernel(
            ch.occupancy,
            template(ch).copy(),
            _node(problem.start, wp),
            _node(problem.goal, wp),
            _offsets(wp),
            K._DX,
            K._DY,
            K._COST,
            cfg.w,
            ch.corner_cutting,
            cfg.max_expansions,
            stop,
        )
    status = _STATUS[int(code)]
    if status is not Status.SUCCESS:
        stats = SearchStats(int(expanded), int(generated), int(expanded), time.perf_counter() - t0)
        return PlanResult.failure(problem, name, status, stats, params)
    path, world = _to_cells(nodes, problem)
    t = time.perf_counter() - t0
    c = float(cost) if math.isfinite(cost) else math.inf
    stats = SearchStats(int(expanded), int(generated), int(expanded), t, c, {"search": t})
    return PlanResult(Status.SUCCESS, name, path, world, stats, params)
