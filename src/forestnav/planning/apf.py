"""Artificial potential field (APF), the paper's local-planner baseline.

Khatib's (1986) potential field, descended cell by cell on the map inflated by
``clearance_m``. All distances are in cells.

Potential of cell ``c`` (:func:`potential`)::

    U(c) = U_att(c) + U_rep(c)
    U_att = 0.5 k_att d^2                       if d <= d*   (d = |c - goal|)
          = k_att d* (d - d*/2)                 otherwise    (conic, same slope at d*)
    U_rep = 0.5 k_rep (1/rho - 1/rho0)^2        if rho < rho0, else 0

``d*`` is ``conic_distance`` (0 keeps the quadratic bowl everywhere). The conic
tail keeps the attractive slope at ``k_att d*`` per cell however far the goal
is, so one ``k_rep`` balances attraction everywhere on a 246x200 map. ``rho``
is the distance in cells from the cell's centre to the nearest obstacle
cell's *centre* on the inflated map, the map's outside counting as obstacle
(:func:`centre_distances`: the potential's own measure, one cell beside an
obstacle; the path's clearance is the checker's, to the whole cells);
``rho0`` is the influence distance in cells.

The paper (section 3.3, Table 3) gives no gains; it reports that APF paths are
short (about 1.6% longer than the improved A*) but that APF is the slowest
method, runs close to obstacle edges, and "its lack of global perception led to
an increased probability of falling into a local optimum", with sizeable total
turning angles (400-1000 degrees).
"""

from __future__ import annotations

import dataclasses
import math
import time
import weakref
from dataclasses import dataclass
from typing import Any, Literal

import numba as nb
import numpy as np
from numpy.typing import NDArray

from forestnav.collision.segment import segment_free_rule
from forestnav.config import param
from forestnav.limits import check_planner_memory
from forestnav.maps.grid import GridMap
from forestnav.planning.budget import time_budget
from forestnav.planning.config import PlannerConfig
from forestnav.planning.problem import PlanningProblem, Status
from forestnav.planning.result import PlanResult, SearchStats, precheck

__all__ = ["APFConfig", "plan_apf", "potential"]

_SUCCESS = 0
_LOCAL_MINIMUM = 1
_LIMIT = 2
_WALLED_IN = 3
_TIME = 4
_STATUS = {
    _SUCCESS: Status.SUCCESS,
    _LOCAL_MINIMUM: Status.LOCAL_MINIMUM,
    _LIMIT: Status.ITERATION_LIMIT,
    _WALLED_IN: Status.NO_PATH,
    _TIME: Status.TIME_LIMIT,
}
_ESCAPE_VIRTUAL = 0
_ESCAPE_WALK = 1
# the eight moves: E, W, S, N, SE, SW, NE, NW (y grows downwards)
_DX = np.array([1, -1, 0, 0, 1, -1, 1, -1], dtype=np.int64)
_DY = np.array([0, 0, 1, -1, 1, 1, -1, -1], dtype=np.int64)


@dataclass(frozen=True)
class APFConfig(PlannerConfig):
    """Parameters of :func:`plan_apf` (distances in cells, potentials unitless).

    Attributes
    ----------
    k_att
        Attractive gain (> 0).
    conic_distance
        ``d*`` in cells (>= 0): the attractive potential is quadratic within
        ``d*`` of the goal and conic beyond; 0 makes it quadratic everywhere.
    k_rep
        Repulsive gain (>= 0; 0 switches repulsion off).
    rho0
        Influence distance of the obstacles in cells (> 0). Free cells are at
        least 1 cell from an obstacle centre, so ``rho0 <= 1`` has no effect.
    max_steps
        Cap on moves (>= 1), random-walk moves included; reaching it gives
        ``ITERATION_LIMIT``.
    max_escapes
        Cap on local-minimum escapes (>= 0). At a local minimum after this
        many escapes the result is ``LOCAL_MINIMUM``; 0 is pure descent.
    escape
        ``"virtual_obstacle"`` (default; deterministic): raise a bump at the
        minimum cell ``m`` and carry on descending. The bump adds
        ``A max(0, 1 - |c - m| / escape_radius)`` to every free cell ``c``,
        where ``A`` is ``escape_height`` more than the least height that makes
        some allowed neighbour lower than ``m``. Bumps accumulate, so a basin fills until the
        walk spills out of it. ``"random_walk"`` (Barraquand & Latombe):
        take ``walk_steps`` uniformly random allowed moves (seeded), then
        descend again.
    escape_radius
        Bump radius in cells (> 0); up to 1 only the minimum cell is raised.
    escape_height
        Extra height of a bump above the least one that escapes (> 0), in
        potential units. The default, 10, is one cell of the conic attractive
        slope ``k_att * conic_distance`` with the default gains. On 20 seeded
        50x50 maps at 40% obstacles (escape radius 1 to 2.5, default cap)
        a height of 0.1 solved 11-17, 1 solved 19-20, and 10 all 20 with the
        fewest escapes; smaller heights give slightly shorter paths.
    walk_steps
        Length of one random-walk escape in moves (>= 1).
    seed
        Seed of ``numpy.random.default_rng`` for the random walk (>= 0);
        recorded in ``result.params``. The virtual-obstacle escape draws no
        random numbers.
    """

    k_att: float = param(1.0, "attractive gain", min=0, min_open=True)
    conic_distance: float = param(10.0, "quadratic-to-conic distance d*", unit="cells", min=0)
    k_rep: float = param(100.0, "repulsive gain (0 = off)", min=0)
    rho0: float = param(5.0, "influence distance of obstacles", unit="cells", min=0, min_open=True)
    max_steps: int = param(200_000, "cap on moves", min=1, max=1 << 31)
    max_escapes: int = param(20_000, "cap on local-minimum escapes", min=0, max=1 << 31)
    escape: Literal["virtual_obstacle", "random_walk"] = param(
        "virtual_obstacle", "how to leave a local minimum"
    )
    escape_radius: float = param(2.0, "bump radius", unit="cells", min=0, min_open=True)
    escape_height: float = param(10.0, "extra height of a bump", min=0, min_open=True)
    walk_steps: int = param(20, "moves of one random-walk escape", min=1, max=1 << 31)
    seed: int = param(0, "seed of the random walk", min=0, max=2**63 - 1)


def potential(grid: GridMap, goal: tuple[int, int], config: APFConfig) -> NDArray[np.float64]:
    """Total potential ``U_att + U_rep`` of every cell, ``(H, W)``; ``inf`` on obstacles.

    ``grid`` is used as given (:func:`plan_apf` passes the inflated map); see
    the module docstring for the formulas.

    Examples
    --------
    >>> import numpy as np
    >>> u = potential(GridMap(np.zeros((1, 30), bool)), (0, 0), APFConfig(k_rep=0))
    >>> float(u[0, 0]), float(u[0, 10]), float(u[0, 20])
    (0.0, 50.0, 150.0)
    """
    return potential_from(grid.occupancy, centre_distances(grid.occupancy), goal, config)


def potential_from(
    occupancy: NDArray[np.bool_],
    rho: NDArray[np.float64],
    goal: tuple[int, int],
    config: APFConfig,
) -> NDArray[np.float64]:
    """:func:`potential` from the map's :func:`centre_distances` ``rho`` (computed once)."""
    return _potential_core(
        np.ascontiguousarray(occupancy),
        rho,
        int(goal[0]),
        int(goal[1]),
        float(config.k_att),
        float(config.conic_distance),
        float(config.k_rep),
        float(config.rho0),
    )


#: each checker's :func:`centre_distances` (three quarters of a query's time on a
#: 246 x 200 map), kept while the checker lives
_DISTANCES: weakref.WeakKeyDictionary[Any, NDArray[np.float64]] = weakref.WeakKeyDictionary()


def _distances(checker: Any) -> NDArray[np.float64]:
    rho = _DISTANCES.get(checker)
    if rho is None:
        rho = centre_distances(checker.occupancy)
        rho.setflags(write=False)
        rho = _DISTANCES.setdefault(checker, rho)
    return rho


def centre_distances(occupancy: NDArray[np.bool_]) -> NDArray[np.float64]:
    """Distance in cells from each cell centre to the nearest blocked cell's centre.

    Outside the map counts as blocked, so a border cell of an empty map is 1
    from it; blocked cells are 0.
    """
    from scipy import ndimage  # scipy.ndimage takes ~0.4 s to import: only when used

    padded = np.pad(~np.asarray(occupancy, bool), 1, constant_values=False)
    edt = ndimage.distance_transform_edt(padded)
    return np.asarray(edt, dtype=np.float64)[1:-1, 1:-1]


@nb.njit(cache=True)
def _potential_core(
    occ: NDArray[np.bool_],
    rho: NDArray[np.float64],
    gx: int,
    gy: int,
    k_att: float,
    ds: float,
    k_rep: float,
    rho0: float,
) -> NDArray[np.float64]:
    h, w = occ.shape
    u = np.empty((h, w), np.float64)
    for y in range(h):
        for x in range(w):
            if occ[y, x]:
                u[y, x] = np.inf
                continue
            d = math.hypot(x - gx, y - gy)
            if ds > 0.0 and d > ds:
                ua = k_att * ds * (d - 0.5 * ds)
            else:
                ua = 0.5 * k_att * d * d
            r = rho[y, x]
            ur = 0.0
            if r < rho0:
                q = 1.0 / r - 1.0 / rho0
                ur = 0.5 * k_rep * q * q
            u[y, x] = ua + ur
    return u


# --------------------------------------------------------------- compiled core
@nb.njit(cache=True, nogil=True)
def _descend(
    occ: NDArray[np.bool_],
    closed: bool,
    u: NDArray[np.float64],
    sx: int,
    sy: int,
    gx: int,
    gy: int,
    max_steps: int,
    max_escapes: int,
    mode: int,
    radius: float,
    height: float,
    walk_steps: int,
    rng: np.random.Generator,
    stop: NDArray[np.uint8],
) -> tuple[int, NDArray[np.int64], int, int, int]:
    """Descend from the start. Returns (code, loop-free path cells, steps, escapes, visited)."""
    h, w = occ.shape
    v = u.copy()  # the potential with the escape bumps added
    pos = np.full(h * w, -1, np.int64)  # index of a cell in the loop-free path, -1 if absent
    seen = np.zeros(h * w, np.bool_)
    path = np.empty(h * w, np.int64)
    cx = sx
    cy = sy
    path[0] = cy * w + cx
    pos[cy * w + cx] = 0
    seen[cy * w + cx] = True
    n_path = 1
    n_seen = 1
    steps = 0
    escapes = 0
    walk_left = 0
    r_cells = math.ceil(radius)
    allowed = np.zeros(8, np.bool_)
    code = _SUCCESS
    while True:
        if cx == gx and cy == gy:
            code = _SUCCESS
            break
        if steps >= max_steps:
            code = _LIMIT
            break
        if (steps & 255) == 0 and stop[0] != 0:  # the time budget ran out
            code = _TIME
            break
        n_allowed = 0
        best = -1
        goal_move = -1
        best_u = math.inf
        for k in range(8):
            nx = cx + _DX[k]
            ny = cy + _DY[k]
            # the move between cell centres must pass the one segment check
            # (corner rule: a diagonal needs both orthogonal neighbours free)
            ok = segment_free_rule(occ, float(cx), float(cy), float(nx), float(ny), closed)
            allowed[k] = ok
            if ok:
                n_allowed += 1
                if v[ny, nx] < best_u:
                    best_u = v[ny, nx]
                    best = k
                if nx == gx and ny == gy:
                    goal_move = k
        if n_allowed == 0:
            code = _WALLED_IN
            break
        if goal_move >= 0:
            # goal capture: repulsion can lift the goal above a neighbour
            best = goal_move
        elif walk_left > 0:
            pick = int(rng.random() * n_allowed)
            for k in range(8):
                if allowed[k]:
                    if pick == 0:
                        best = k
                        break
                    pick -= 1
            walk_left -= 1
        elif not best_u < v[cy, cx]:
            # local minimum (or plateau): nothing lower around the current cell
            if escapes >= max_escapes:
                code = _LOCAL_MINIMUM
                break
            escapes += 1
            if mode == _ESCAPE_WALK:
                walk_left = walk_steps
                continue
            # least bump height A so that some allowed neighbour n ends lower:
            # v[c] + A > v[n] + A w(n)  <=>  A > (v[n] - v[c]) / (1 - w(n))
            a = math.inf
            for k in range(8):
                if allowed[k]:
                    nx = cx + _DX[k]
                    ny = cy + _DY[k]
                    one_minus_w = min(1.0, math.hypot(_DX[k], _DY[k]) / radius)
                    a = min(a, (v[ny, nx] - v[cy, cx]) / one_minus_w)
            a += height
            for j in range(max(cy - r_cells, 0), min(cy + r_cells, h - 1) + 1):
                for i in range(max(cx - r_cells, 0), min(cx + r_cells, w - 1) + 1):
                    wgt = 1.0 - math.hypot(i - cx, j - cy) / radius
                    if wgt > 0.0 and not occ[j, i]:
                        v[j, i] += a * wgt
            continue
        cx += _DX[best]
        cy += _DY[best]
        steps += 1
        c = cy * w + cx
        if not seen[c]:
            seen[c] = True
            n_seen += 1
        if pos[c] >= 0:
            # a revisit closes a loop: cut it out of the path
            for q in range(pos[c] + 1, n_path):
                pos[path[q]] = -1
            n_path = pos[c] + 1
        else:
            path[n_path] = c
            pos[c] = n_path
            n_path += 1
    return code, path[:n_path].copy(), steps, escapes, n_seen


def plan_apf(problem: PlanningProblem, config: APFConfig | None = None) -> PlanResult:
    """Plan by discrete descent of an artificial potential field (Khatib 1986).

    From the current cell the walk moves to the allowed 8-neighbour of lowest
    potential (:func:`potential`; a move is allowed when the segment between
    the two cell centres passes the checker, so diagonals cut corners only
    under the corner-cutting rule), and stops
    at the goal. When the goal itself is an allowed move it is taken whatever
    the potentials (goal capture: near an obstacle or the map edge the
    repulsive term can lift the goal above a neighbour, the "goal non-reachable
    with obstacles nearby" flaw of the plain field). When no neighbour is
    strictly lower the walk is at a local minimum and escapes as
    ``config.escape`` says, at most ``max_escapes`` times.

    The path is the walk with its loops removed: when the walk re-enters a
    cell already on the path, the cells after that cell are dropped. Every
    consecutive pair of the result is therefore a move the walk made.

    Parameters
    ----------
    problem
        Grid, start and goal cells.
    config
        :class:`APFConfig`; defaults when omitted.

    Returns
    -------
    PlanResult
        ``path``: ``(N, 2)`` float cell centres from start to goal. ``status``:
        ``SUCCESS``; a start or goal status of :meth:`PlanningProblem.check`;
        ``LOCAL_MINIMUM`` when stuck with the escapes used
        up; ``ITERATION_LIMIT`` at ``max_steps``; ``NO_PATH`` when the walk
        reaches a cell with no allowed move at all (the start walled in).
        ``stats.expanded`` (and ``iterations``): moves made; ``stats.generated``:
        distinct cells visited; ``stats.cost``: Euclidean length of the
        loop-free path in cells. ``flags["escapes"]``: escapes used.

    Examples
    --------
    >>> import numpy as np
    >>> from forestnav import GridMap, PlanningProblem
    >>> r = plan_apf(PlanningProblem(GridMap(np.zeros((9, 12), bool)), (2, 4), (9, 4)))
    >>> r.status.name, len(r.path), r.stats.cost
    ('SUCCESS', 8, 7.0)
    """
    cfg = config or APFConfig()
    name = "apf"
    t0 = time.perf_counter()
    params, failed = precheck(name, cfg, problem)
    if failed is not None:
        return failed
    ch = problem.checker
    # the distance field, the potential and its copy (8 B each), the walk's index arrays
    # (8 B each for the path and the positions), the seen flags, temporaries
    check_planner_memory(64.0 * ch.grid.width * ch.grid.height, name, ch.grid.shape)
    u = potential_from(ch.occupancy, _distances(ch), (problem.goal[0], problem.goal[1]), cfg)
    t_field = time.perf_counter() - t0
    (sx, sy), (gx, gy) = problem.start, problem.goal
    mode = _ESCAPE_WALK if cfg.escape == "random_walk" else _ESCAPE_VIRTUAL
    with time_budget(cfg.max_time_s) as stop:
        code, cells, steps, escapes, n_seen = _descend(
            ch.occupancy,
            ch.closed,
            u,
            sx,
            sy,
            gx,
            gy,
            int(cfg.max_steps),
            int(cfg.max_escapes),
            mode,
            float(cfg.escape_radius),
            float(cfg.escape_height),
            int(cfg.walk_steps),
            np.random.default_rng(cfg.seed),
            stop,
        )
    status = _STATUS[int(code)]
    t = time.perf_counter() - t0
    times = {"field": t_field, "search": t - t_field}
    flags = {"escapes": int(escapes)}
    if status is not Status.SUCCESS:
        stats = SearchStats(int(steps), int(n_seen), int(steps), t, stage_times=times)
        result = PlanResult.failure(problem, name, status, stats, params)
    else:
        w = ch.grid.width
        path = np.stack([cells % w, cells // w], axis=1).astype(np.float64)
        cost = float(np.hypot(*np.diff(path, axis=0).T).sum()) if len(path) > 1 else 0.0
        stats = SearchStats(int(steps), int(n_seen), int(steps), t, cost, times)
        result = PlanResult.success(problem, name, path, stats, params)
    return dataclasses.replace(result, flags=flags)
