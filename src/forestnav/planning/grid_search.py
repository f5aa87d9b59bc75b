"""The searches of the one compiled kernel, on grids and on voxel maps: A*, Dijkstra,
weighted A*, the paper's improved A*, and Theta*.

Each ``plan_*`` function takes a :class:`~forestnav.planning.problem.PlanningProblem`
of either dimension and returns a :class:`~forestnav.planning.result.PlanResult`
with ``(N, 2)`` cells or ``(N, 3)`` voxels. On a voxel map the search configs
are the 2D ones with the neighbourhood counted in voxels (26 or 6:
:class:`AStar3DConfig` and its siblings); every other field means what it
means in 2D. Moves on voxels are 26-connected with Euclidean costs (1, sqrt 2,
sqrt 3) and allowed only when every voxel of their bounding box is free; a
climb limit below 90 degrees changes the move set
(:func:`~forestnav.planning._kernel.move_table`). ``stats.cost`` is the path's
cost in cells (voxels).

"Nodes traversed" in the paper is read as ``stats.expanded``: the number of
nodes closed (popped from the open list and expanded). ``stats.generated``
counts pushes onto the open list.
"""

from __future__ import annotations

import functools
import math
import time
import weakref
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal, NamedTuple, cast

import numpy as np

import forestnav.planning._kernel as K
from forestnav.collision.protocol import Checker, motion_rule
from forestnav.config import param
from forestnav.errors import InvalidParameterError
from forestnav.limits import check_planner_memory, memory_limit
from forestnav.planning.budget import time_budget
from forestnav.planning.config import PlannerConfig
from forestnav.planning.problem import PlanningProblem, Status
from forestnav.planning.result import (
    PlanResult,
    SearchStats,
    precheck,
    resolved_params_of,
    searched,
)
from forestnav.planning.workspace import workspace

__all__ = [
    "CONFIGS3",
    "SETUPS",
    "AStar3DConfig",
    "AStarConfig",
    "Dijkstra3DConfig",
    "DijkstraConfig",
    "ImprovedAStar3DConfig",
    "ImprovedAStarConfig",
    "ThetaStarConfig",
    "WeightedAStar3DConfig",
    "WeightedAStarConfig",
    "expanded_cells",
    "frame",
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
    lazy
        Lazy Theta* (Nash, Koenig & Tovey 2010, the default): a neighbour is
        linked to the expanded node's parent and the link checked once, when the
        neighbour is expanded; ``False``: basic Theta*, one check per generated node.
    """

    w: float = param(1.0, "heuristic weight (1 = classic Theta*)", min=1.0)
    max_expansions: int = param(0, "stop after this many expansions (0 = no limit)", min=0)
    lazy: bool = param(
        True, "Lazy Theta*: check each parent link once, at expansion (false: basic Theta*)"
    )


@dataclass(frozen=True)
class AStar3DConfig(AStarConfig):
    """Traditional A* on voxels: ``f = g + h``; ``octile`` is the 26-connected octile distance.

    With a climb limit below 35.26 degrees the move set holds two-voxel climbing
    moves, for which the octile distance overestimates; the search then uses the
    Euclidean distance (recorded as ``heuristic_used`` in the result's params).
    """

    # the 2D field's values name the 2D neighbourhoods; here they are 26 or 6
    connectivity: Literal[6, 26] = param(26, "neighbours of a voxel (26 or 6)")  # type: ignore[assignment]


@dataclass(frozen=True)
class Dijkstra3DConfig(DijkstraConfig):
    """Dijkstra's algorithm on voxels."""

    connectivity: Literal[6, 26] = param(26, "neighbours of a voxel (26 or 6)")  # type: ignore[assignment]


@dataclass(frozen=True)
class WeightedAStar3DConfig(WeightedAStarConfig):
    """Fixed-weight A* on voxels, ``f = g + w h``."""

    connectivity: Literal[6, 26] = param(26, "neighbours of a voxel (26 or 6)")  # type: ignore[assignment]


@dataclass(frozen=True)
class ImprovedAStar3DConfig(ImprovedAStarConfig):
    """The paper's improved A* on voxels: Eq. (3)-(6) with ``d``, ``L`` and ``beta`` in 3D.

    ``beta`` (Eq. 4) is the angle between the 3D move and the 3D direction to the
    goal; ``d`` and ``L`` are 3D Euclidean distances in voxels. Every field as in
    :class:`ImprovedAStarConfig`.
    """

    connectivity: Literal[6, 26] = param(26, "neighbours of a voxel (26 or 6)")  # type: ignore[assignment]


#: the config of each search on a voxel map, by its config on a grid
CONFIGS3: dict[type, type] = {
    AStarConfig: AStar3DConfig,
    DijkstraConfig: Dijkstra3DConfig,
    WeightedAStarConfig: WeightedAStar3DConfig,
    ImprovedAStarConfig: ImprovedAStar3DConfig,
    ThetaStarConfig: ThetaStarConfig,
}


# ----------------------------------------------------------------------- glue
_COST4 = K._COST.copy()
_COST4[4:] = np.inf  # 4-connectivity: no diagonal moves
_PLAIN = K.PolicyParams()  # the plain policies' parameters: heuristic weight 1
_NO_RECORD = np.empty(0, np.int32)

_STATUS = {
    K.ST_SUCCESS: Status.SUCCESS,
    K.ST_NO_PATH: Status.NO_PATH,
    K.ST_LIMIT: Status.ITERATION_LIMIT,
    K.ST_TIME: Status.TIME_LIMIT,
}


class Frame(NamedTuple):
    """The kernel's view of a map: padded strides, the moves and the corner rule.

    ``node(cell)`` is the padded node index of a cell (voxel); ``path(nodes)``
    the cells (voxels) and world points of a path of nodes.
    """

    ndim: int
    sy: int
    sz: int
    offs: np.ndarray
    costs: np.ndarray
    mdx: np.ndarray
    mdy: np.ndarray
    mdz: np.ndarray
    box_start: np.ndarray
    box_off: np.ndarray
    long: bool

    def node(self, c: tuple[int, ...]) -> int:
        if self.ndim == 2:
            return (c[1] + 1) * self.sy + c[0] + 1
        return (c[2] + K.PAD) * self.sz + (c[1] + K.PAD) * self.sy + c[0] + K.PAD

    def moves(self) -> tuple[Any, ...]:
        """The move arrays, as every entry takes them after the start and the goal."""
        return self[3:10]


@functools.lru_cache(maxsize=64)
def _frame2(width: int, height: int, connectivity: int) -> Frame:
    wp = width + 2
    offs = K.neighbour_offsets(wp)
    costs = K._COST if connectivity == 8 else _COST4
    return Frame(2, wp, wp * (height + 2), offs, costs, K._DX, K._DY, K._DZ, K.NO_BOX,
                 K.NO_BOX, False)  # fmt: skip


@functools.lru_cache(maxsize=64)
def _frame3(nx: int, ny: int, connectivity: int, max_climb_deg: float) -> Frame:
    table = K.move_table(int(connectivity), max_climb_deg)
    sy = nx + 2 * K.PAD
    sz = sy * (ny + 2 * K.PAD)
    offs, box_off = table.offsets(sy, sz)
    return Frame(3, sy, sz, offs, table.cost, table.dx, table.dy, table.dz, table.box_start,
                 box_off, table.long)  # fmt: skip


def frame(checker: Checker, connectivity: int) -> Frame:
    """The :class:`Frame` of a checker's map for a connectivity (cached per map shape)."""
    g = checker.grid
    if checker.dim == 2:
        if connectivity not in (4, 8):
            raise InvalidParameterError(
                f"connectivity on a grid must be 4 or 8, got {connectivity}", field="connectivity"
            )
        return _frame2(g.width, g.height, int(connectivity))
    return _frame3(g.nx, g.ny, int(connectivity), float(cast(Any, checker).max_climb_deg))


def _padded_nodes(fr: Frame, grid: Any) -> int:
    """Nodes of the padded grid (voxel grid) a search's arrays are sized by."""
    return fr.sz * (1 if fr.ndim == 2 else grid.nz + 2 * K.PAD)


def _memory(problem: PlanningProblem, fr: Frame, per_node: float, what: str) -> None:
    """Refuse a search whose arrays would not fit (``per_node`` bytes per padded node)."""
    g = problem.grid
    check_planner_memory(per_node * _padded_nodes(fr, g), what, g.shape)


def _result(
    problem: PlanningProblem,
    path_of: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]],
    name: str,
    params: dict[str, Any],
    out: tuple[Any, ...],
    t0: float,
) -> PlanResult:
    """The result of a kernel's ``(code, nodes, cost, expanded, generated)`` (``path_of``:
    :func:`_path_of` the search's frame and map)."""
    code, nodes, cost, expanded, generated = out
    status = _STATUS[int(code)]
    if status is not Status.SUCCESS:
        stats = SearchStats(int(expanded), int(generated), int(expanded), time.perf_counter() - t0)
        return PlanResult.failure(problem, name, status, stats, params)
    path, world = path_of(nodes)
    c = float(cost) if math.isfinite(cost) else math.inf
    return searched(name, path, world, int(expanded), int(generated),
                    time.perf_counter() - t0, c, params)  # fmt: skip


@dataclass(frozen=True)
class SearchSetup:
    """How a search runs the kernel: its name, policy, parameters and mode.

    ``improved``: the policy's parameters depend on the query (``L`` and the
    segment threshold, filled in by :func:`improved_params`). ``heuristic_used``:
    the heuristic the search runs with when it is not the configured one (the
    octile distance overestimates the two-voxel climbing moves of a 3D move set
    under a steep climb limit: then the Euclidean one).
    """

    name: str
    policy: int
    pp: K.PolicyParams
    consistent: bool
    reopen: bool = False
    improved: bool = False
    heuristic_used: str = ""


def _used(heuristic: str, fr: Frame) -> str:
    return "euclidean" if heuristic == "octile" and fr.long else heuristic


def _plain(name: str, heuristic: str, w: float, cfg: Any, fr: Frame) -> SearchSetup:
    used = _used(heuristic, fr)
    # octile/euclidean/chebyshev/zero are consistent on every move set; Manhattan
    # only on the 4- and 6-connected ones
    few = 4 if fr.ndim == 2 else 6
    consistent = w == 1.0 and (used != "manhattan" or cfg.connectivity == few)
    pp = _PLAIN if w == 1.0 else K.PolicyParams(w=w)
    return SearchSetup(name, K.PLAIN_POLICIES[used], pp, consistent,
                       heuristic_used=used if used != heuristic else "")  # fmt: skip


def setup_astar(cfg: AStarConfig, fr: Frame) -> SearchSetup:
    """Traditional A*."""
    return _plain("astar", cfg.heuristic, 1.0, cfg, fr)


def setup_dijkstra(cfg: DijkstraConfig, fr: Frame) -> SearchSetup:
    """Dijkstra's algorithm."""
    return SearchSetup("dijkstra", K.PLAIN_POLICIES["zero"], _PLAIN, True)


def setup_weighted_astar(cfg: WeightedAStarConfig, fr: Frame) -> SearchSetup:
    """Fixed-weight A*."""
    return _plain("weighted_astar", cfg.heuristic, cfg.w, cfg, fr)


def setup_improved_astar(cfg: ImprovedAStarConfig, fr: Frame) -> SearchSetup:
    """The paper's improved search (query-independent parameters; see :func:`improved_params`)."""
    used = _used(cfg.heuristic, fr)
    return SearchSetup(
        "improved_astar",
        K.IMPROVED_POLICY,
        _PLAIN,
        False,
        reopen=cfg.reopen,
        improved=True,
        heuristic_used=used if used != cfg.heuristic else "",
    )


def improved_params(
    cfg: ImprovedAStarConfig,
    start: tuple[int, ...],
    goal: tuple[int, ...],
    heuristic: str = "",
) -> K.PolicyParams:
    """The kernel's parameters of the improved policy for one query.

    ``L`` is the Euclidean start-goal distance in cells (voxels), and the
    segment threshold ``segment_fraction * L``; ``heuristic`` overrides the
    configured ``h_d`` (a search's ``heuristic_used``).
    """
    big_l = math.dist(start, goal)
    memo = "_improved_" + heuristic  # kept on the (frozen) config: no hash of it per query
    fixed = cfg.__dict__.get(memo)
    if fixed is None:
        fixed = cfg.__dict__[memo] = _improved_fixed(cfg, heuristic)
    a, b, frac, on_d, segmented, dynamic, steering, k, kind, lo, hi = fixed
    # positional, in the fields' order (w, a, b, threshold, segment_on_d, segmented,
    # dynamic, steering, k, big_l, h_kind, min_weight, max_weight): built per query
    return K.PolicyParams(
        1.0, a, b, frac * big_l, on_d, segmented, dynamic, steering, k, big_l, kind, lo, hi
    )


def _improved_fixed(cfg: ImprovedAStarConfig, heuristic: str) -> tuple[Any, ...]:
    """The query-independent fields of :func:`improved_params` (configs are frozen)."""
    return (
        cfg.a,
        cfg.b,
        cfg.segment_fraction,
        cfg.segment_test == "d",
        cfg.segmented,
        cfg.dynamic,
        cfg.steering,
        cfg.k,
        K.HEURISTICS[heuristic or cfg.heuristic],
        cfg.min_weight,
        math.inf if cfg.max_weight is None else cfg.max_weight,
    )


def _config(problem: PlanningProblem, config: Any, cls: type) -> Any:
    """The given config, or the default of the search on the problem's kind of map."""
    if config is not None:
        return config
    return CONFIGS3[cls]() if problem.dim == 3 else cls()


class Prepared(NamedTuple):
    """What a search on one checker with one config needs before any query: built once.

    The frame and its move arrays, the setup, the resolved parameters (copied
    into each result), the compiled entry, the bytes a search may need, and
    ``path_of``: kernel nodes to the path in cells (voxels) and in world metres
    (:func:`_path_of`).
    """

    fr: Frame
    setup: SearchSetup
    params: dict[str, Any]
    search: Any
    moves: tuple[Any, ...]
    nbytes: int
    path_of: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]


_PREPARED: weakref.WeakKeyDictionary[Any, dict[Any, Prepared]] = weakref.WeakKeyDictionary()


def prepared(checker: Checker, cfg: Any, setup_of: Callable[[Any, Frame], SearchSetup]) -> Prepared:
    """The :class:`Prepared` search of ``setup_of`` with ``cfg`` on ``checker`` (cached
    per checker while it lives; configs are frozen, so they are their own key)."""
    per = _PREPARED.get(checker)
    if per is None:
        per = _PREPARED.setdefault(checker, {})
    key = (setup_of, cfg)  # configs are frozen and hashable (``as_dict`` is cached by them)
    got = per.get(key)
    if got is None:
        got = per[key] = _prepare(checker, cfg, setup_of)
    return got


def _prepare(checker: Checker, cfg: Any, setup_of: Callable[[Any, Frame], SearchSetup]) -> Prepared:
    fr = frame(checker, cfg.connectivity)
    setup = setup_of(cfg, fr)
    params = resolved_params_of(setup.name, cfg, checker)
    if setup.heuristic_used:
        params["heuristic_used"] = setup.heuristic_used
    search = K.search_entry(setup.policy, consistent=setup.consistent, reopen=setup.reopen,
                            ndim=fr.ndim)  # fmt: skip
    # g (8 B), heap (16 B), heap positions and touched cells (4 B each), parents (4 B)
    nbytes = (36 if setup.reopen else 32) * _padded_nodes(fr, checker.grid)
    return Prepared(fr, setup, params, search, fr.moves(), nbytes, _path_of(fr, checker.grid))


def _path_of(fr: Frame, grid: Any) -> Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]:
    """Kernel nodes to the path in cells (voxels) and in world metres, on ``grid`` with
    its frame read once (maps are not changed in place).

    It holds numbers (2D) or a weak reference (3D), not the map: the search's cache
    (per checker, weakly) must not keep the map alive, since the map keeps its checkers.
    """
    if fr.ndim == 3:
        held: Callable[[], Any] = weakref.ref(grid)  # alive while its checker is (and this entry)
        sy, sz = fr.sy, fr.sz

        def voxels(nodes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            vox = K.node_voxels(nodes, sy, sz)
            return vox, held().voxel_to_world(vox)

        return voxels
    sy, o, res, height = fr.sy, grid.origin, float(grid.resolution), grid.height
    ox, oy = float(o[0]), float(o[1])
    cells = K.node_cells
    return lambda nodes: cells(nodes, sy, ox, oy, res, height)


def _run(
    problem: PlanningProblem,
    cfg: Any,
    setup_of: Callable[[Any, Frame], SearchSetup],
    record: np.ndarray = _NO_RECORD,
) -> PlanResult:
    """Run the kernel for one query as the search's setup says and wrap the result.

    ``record`` (int32, padded node indices) receives the first ``len(record)``
    expanded nodes in order (:func:`expanded_cells`).
    """
    t0 = time.perf_counter()
    ch = problem.checker
    fr, setup, base, search, moves, nbytes, path_of = prepared(ch, cfg, setup_of)
    name = setup.name
    status = problem.check()
    if status is not None:
        return PlanResult.failure(problem, name, status, params=dict(base))
    if nbytes > memory_limit():  # (the common case returns here without a call)
        check_planner_memory(nbytes, name, ch.grid.shape)
    pp = setup.pp
    if setup.improved:
        pp = improved_params(cfg, problem.start, problem.goal, setup.heuristic_used)
    with workspace(ch) as ws, time_budget(cfg.max_time_s) as stop:
        out = search(
            ws.g, fr.sy, fr.sz, fr.node(problem.start), fr.node(problem.goal), *moves,
            ch.corner_cutting, pp, setup.reopen, cfg.max_expansions, stop, record,
        )  # fmt: skip
    return _result(problem, path_of, name, dict(base), out, t0)


def plan_astar(problem: PlanningProblem, config: AStarConfig | None = None) -> PlanResult:
    """Traditional A*: an optimal path of the move set (with an admissible heuristic).

    Examples
    --------
    >>> import numpy as np
    >>> from forestnav import GridMap, PlanningProblem
    >>> from forestnav.maps.voxel import VoxelMap
    >>> occ = np.zeros((5, 5), bool); occ[1:4, 2] = True
    >>> r = plan_astar(PlanningProblem(GridMap(occ), (0, 2), (4, 2)))
    >>> r.status.name, round(r.stats.cost, 3)
    ('SUCCESS', 6.828)
    >>> occ = np.zeros((3, 5, 5), bool); occ[:, 1:4, 2] = True
    >>> r = plan_astar(PlanningProblem(VoxelMap(occ), (0, 2, 1), (4, 2, 1)))
    >>> r.status.name, r.path.shape[1], round(r.stats.cost, 3)
    ('SUCCESS', 3, 6.828)
    """
    return _run(problem, _config(problem, config, AStarConfig), setup_astar)


def plan_dijkstra(problem: PlanningProblem, config: DijkstraConfig | None = None) -> PlanResult:
    """Dijkstra's algorithm (uniform-cost search) on the grid or the voxels."""
    return _run(problem, _config(problem, config, DijkstraConfig), setup_dijkstra)


def plan_weighted_astar(
    problem: PlanningProblem, config: WeightedAStarConfig | None = None
) -> PlanResult:
    """Fixed-weight A*, ``f = g + w h`` (the paper's ref. [38]); closed nodes are not reopened."""
    return _run(problem, _config(problem, config, WeightedAStarConfig), setup_weighted_astar)


def plan_improved_astar(
    problem: PlanningProblem, config: ImprovedAStarConfig | None = None
) -> PlanResult:
    """The paper's improved A* search, Eq. (3)-(6); see :class:`ImprovedAStarConfig`."""
    return _run(problem, _config(problem, config, ImprovedAStarConfig), setup_improved_astar)


#: the searches that record their expansions and run many queries in one compiled loop
SETUPS: dict[Any, Any] = {
    plan_astar: setup_astar,
    plan_dijkstra: setup_dijkstra,
    plan_weighted_astar: setup_weighted_astar,
    plan_improved_astar: setup_improved_astar,
}


def expanded_cells(
    problem: PlanningProblem, func: Any, config: Any
) -> tuple[PlanResult, np.ndarray]:
    """The search ``func`` (a search of :data:`SETUPS`) with its expanded cells.

    Returns the search's result, the very one ``func(problem, config)`` returns,
    and the ``(E, dim)`` cells (voxels) it expanded ("nodes traversed"), in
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
    cfg = _config(problem, config, type(config) if config is not None else AStarConfig)
    fr = frame(problem.checker, cfg.connectivity)
    n = fr.sz * (1 if fr.ndim == 2 else problem.grid.nz + 2 * K.PAD)
    check_planner_memory(4.0 * n, "recording the expanded cells", problem.grid.shape)
    record = np.empty(n, np.int32)
    res = _run(problem, cfg, SETUPS[func], record)
    k = min(int(res.stats.expanded), n)
    nodes = record[:k]
    if fr.ndim == 2:
        cells = K.node_cells(nodes, fr.sy)[0]
    else:
        cells = K.node_voxels(nodes, fr.sy, fr.sz)
    return res, cells.astype(np.int64)


def plan_many_searches(
    checker: Checker, starts: np.ndarray, goals: np.ndarray, func: Any, config: Any
) -> list[PlanResult]:
    """Run one search on many queries of one checker in one compiled loop.

    ``starts``, ``goals``: ``(N, dim)`` integer cells (voxels). Equal, query by
    query, to ``func(PlanningProblem(checker, start, goal), config)`` (same
    statuses, paths, costs and expansion counts; ``time_s`` is the loop's time
    shared out evenly). Queries that fail the problem check get their failure
    result without a search.
    """
    n = starts.shape[0]
    fr, setup, params, _, moves, nbytes, path_of = prepared(checker, config, SETUPS[func])
    problems = [
        PlanningProblem(checker, tuple(a), tuple(b)) for a, b in zip(starts, goals, strict=True)
    ]
    results: list[PlanResult | None] = [None] * n
    todo = []
    for i, problem in enumerate(problems):
        status = problem.check()
        if status is None:
            todo.append(i)
        else:
            results[i] = PlanResult.failure(problem, setup.name, status, params=dict(params))
    if todo:
        s_nodes = np.array([fr.node(problems[i].start) for i in todo], dtype=np.int64)
        g_nodes = np.array([fr.node(problems[i].goal) for i in todo], dtype=np.int64)
        if setup.improved:
            pps = [improved_params(config, problems[i].start, problems[i].goal,
                                   setup.heuristic_used) for i in todo]  # fmt: skip
            pp = pps[0]
            big_l = np.array([p.big_l for p in pps], dtype=np.float64)
            thr = np.array([p.threshold for p in pps], dtype=np.float64)
        else:
            pp = setup.pp
            big_l = np.zeros(len(todo))
            thr = np.zeros(len(todo))
        check_planner_memory(nbytes, setup.name, checker.grid.shape)
        entry = K.batch_entry(setup.policy, consistent=setup.consistent, reopen=setup.reopen,
                              ndim=fr.ndim)  # fmt: skip
        t0 = time.perf_counter()
        with workspace(checker) as ws, time_budget(config.max_time_s) as stop:
            codes, costs, expanded, generated, flat, offsets = entry(
                ws.g, fr.sy, fr.sz, s_nodes, g_nodes, *moves, checker.corner_cutting, pp,
                big_l, thr, setup.reopen, config.max_expansions, stop,
            )  # fmt: skip
        share = (time.perf_counter() - t0) / len(todo)
        for k, i in enumerate(todo):
            e, g = int(expanded[k]), int(generated[k])
            status = _STATUS[int(codes[k])]
            if status is not Status.SUCCESS:
                stats = SearchStats(e, g, e, share)
                results[i] = PlanResult.failure(
                    problems[i], setup.name, status, stats, dict(params)
                )
                continue
            path, world = path_of(flat[offsets[k] : offsets[k + 1]])
            results[i] = searched(setup.name, path, world, e, g, share, float(costs[k]),
                                  dict(params))  # fmt: skip
    return [r for r in results if r is not None]


def plan_theta_star(problem: PlanningProblem, config: ThetaStarConfig | None = None) -> PlanResult:
    """Theta*: any-angle paths whose legs pass the problem's checker (2D and 3D)."""
    cfg = config or ThetaStarConfig()
    t0 = time.perf_counter()
    name = "theta_star"
    params, failed = precheck(name, cfg, problem)
    if failed is not None:
        return failed
    ch = problem.checker
    fr = frame(ch, 8 if problem.dim == 2 else 26)
    # g (8 B, the workspace's), parents and touched cells (4 B each), closed flags (1 B),
    # heap entries (12 B, grows with the open list)
    _memory(problem, fr, 29, name)
    occ2, occ3, _, climb_tan = motion_rule(ch)  # its corner rule is the checker's own flag
    with workspace(ch) as ws, time_budget(cfg.max_time_s) as stop:
        out = K.theta_star_entry(fr.ndim)(
            occ2, occ3, climb_tan, ws.g, fr.sy, fr.sz, fr.node(problem.start),
            fr.node(problem.goal), *fr.moves(), float(cfg.w), ch.corner_cutting,
            cfg.max_expansions, stop, bool(cfg.lazy),
        )  # fmt: skip
    return _result(problem, _path_of(fr, ch.grid), name, params, out, t0)
