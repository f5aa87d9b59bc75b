"""The compiled best-first kernel: A*, Dijkstra, weighted and improved policies, Theta*."""

from __future__ import annotations

import math

import numba as nb
import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from forestnav import GridChecker, GridMap, PlanningProblem, Status, VoxelChecker, plan
from forestnav.collision import segment_is_free
from forestnav.maps import forest_map, random_map
from forestnav.maps.generate3d import forest_voxel_map
from forestnav.planning import _kernel as K
from forestnav.planning.grid_search import (
    AStar3DConfig,
    AStarConfig,
    DijkstraConfig,
    ImprovedAStarConfig,
    expanded_cells,
    plan_astar,
    plan_dijkstra,
    plan_improved_astar,
)

from conftest import FIXTURES, grid_from

SQ2 = math.sqrt(2.0)


def csgraph_cost(
    occ: np.ndarray,
    start: tuple[int, int],
    goal: tuple[int, int],
    corner_cutting: bool = False,
    connectivity: int = 8,
) -> float:
    """Independent oracle: scipy Dijkstra on the explicit 8-connected grid graph."""
    h, w = occ.shape
    idx = np.arange(h * w).reshape(h, w)
    rows, cols, vals = [], [], []
    moves = [(1, 0, 1.0), (0, 1, 1.0), (-1, 0, 1.0), (0, -1, 1.0)]
    if connectivity == 8:
        moves += [(1, 1, SQ2), (1, -1, SQ2), (-1, 1, SQ2), (-1, -1, SQ2)]
    for dx, dy, c in moves:
        for y in range(h):
            for x in range(w):
                nx, ny = x + dx, y + dy
                if not (0 <= nx < w and 0 <= ny < h) or occ[y, x] or occ[ny, nx]:
                    continue
                if dx and dy and not corner_cutting and (occ[y, nx] or occ[ny, x]):
                    continue
                rows.append(idx[y, x])
                cols.append(idx[ny, nx])
                vals.append(c)
    g = coo_matrix((vals, (rows, cols)), shape=(h * w, h * w)).tocsr()
    d = dijkstra(g, indices=idx[start[1], start[0]])
    return float(d[idx[goal[1], goal[0]]])


def check_grid_path(grid: GridMap, path: np.ndarray, start, goal, corner_cutting=False) -> None:
    """Dense re-check: endpoints, unit moves, free cells, corner rule."""
    assert path[0].tolist() == list(start) and path[-1].tolist() == list(goal)
    steps = np.diff(path, axis=0)
    assert np.all(np.abs(steps) <= 1) and np.all(np.abs(steps).sum(axis=1) >= 1)
    for x, y in path.astype(int):
        assert not grid.occupancy[y, x]
    if not corner_cutting:
        for a, b in zip(path[:-1], path[1:], strict=True):
            assert segment_is_free(grid, a, b)


@settings(max_examples=60, deadline=None)
@given(
    w=st.integers(2, 14),
    h=st.integers(2, 14),
    ratio=st.floats(0.0, 0.45),
    seed=st.integers(0, 10_000),
    cc=st.booleans(),
    conn=st.sampled_from([4, 8]),
    heuristic=st.sampled_from(["octile", "euclidean", "chebyshev", "zero"]),
)
def test_cost_matches_csgraph(w, h, ratio, seed, cc, conn, heuristic):
    rng = np.random.default_rng(seed)
    occ = rng.random((h, w)) < ratio
    free = np.argwhere(~occ)
    if len(free) < 2:
        return
    (sy, sx), (gy, gx) = free[rng.choice(len(free), 2, replace=False)]
    grid = GridMap(occ)
    want = csgraph_cost(occ, (sx, sy), (gx, gy), cc, conn)
    r = plan(
        grid, (sx, sy), (gx, gy), "astar", corner_cutting=cc, connectivity=conn, heuristic=heuristic
    )
    if math.isinf(want):
        assert r.status is Status.NO_PATH
        return
    assert r.ok
    assert r.stats.cost == pytest.approx(want, abs=1e-9)
    check_grid_path(grid, r.path, (sx, sy), (gx, gy), cc)
    if conn == 4:
        assert np.all(np.abs(np.diff(r.path, axis=0)).sum(axis=1) == 1)
    d = plan(grid, (sx, sy), (gx, gy), "dijkstra", corner_cutting=cc, connectivity=conn)
    assert d.stats.cost == pytest.approx(want, abs=1e-9)


def test_random_maps_against_oracle_and_connectivity():
    # (40, 0.3, 0) once re-lowered a closed node's g by an ulp, which broke the
    # path recovery by g descent; it stays as a regression case
    cases = [(30, 0.4, s) for s in range(8)] + [(40, 0.3, 0)]
    for n, ratio, seed in cases:
        rm = random_map(n, ratio=ratio, seed=seed)
        r = plan(rm.grid, rm.start, rm.goal, "astar")
        assert r.ok, "random_map guarantees a connected start and goal"
        assert r.stats.cost == pytest.approx(csgraph_cost(rm.grid.occupancy, rm.start, rm.goal))
        check_grid_path(rm.grid, r.path, rm.start, rm.goal)


@pytest.mark.parametrize(
    ("name", "start", "goal", "cost", "expanded", "generated"),
    [
        ("empty", (0, 0), (5, 3), 3 * SQ2 + 2, 6, 18),
        ("wall_gap", (0, 2), (6, 2), 4 * SQ2 + 2, 14, 31),
        ("maze", (2, 2), (0, 0), 18.0, 28, 30),
        ("diagonal_gap", (0, 3), (3, 0), 6.0, 10, 13),
    ],
)
def test_pinned_expansions(name, start, goal, cost, expanded, generated):
    grid = grid_from(FIXTURES[name])
    r = plan_astar(PlanningProblem(grid, start, goal))
    assert r.ok
    assert r.stats.cost == pytest.approx(cost)
    assert r.stats.cost == pytest.approx(csgraph_cost(grid.occupancy, start, goal))
    assert (r.stats.expanded, r.stats.generated) == (expanded, generated)
    # deterministic: the same run twice gives the same path
    r2 = plan_astar(PlanningProblem(grid, start, goal))
    assert np.array_equal(r.path, r2.path)


def test_path_descent_exact_and_after_a_lowered_g():
    """g descent retraces exact predecessors, and still reaches the start when a
    closed node's g was lowered after it had set its successor's g."""
    occ = np.zeros((2, 3), dtype=bool)
    wp = 5
    offs = K.neighbour_offsets(wp)

    def node(x: int, y: int) -> int:
        return (y + 1) * wp + x + 1

    g = K.padded_g(occ)
    pos = np.full(g.shape[0], K.CLOSED, dtype=np.int32)
    g[node(0, 0)] = 0.0
    g[node(1, 0)] = 1.0
    g[node(0, 1)] = 1.0
    g[node(2, 0)] = 2.0
    # (1, 1) first reached from (1, 0) with g = 2, which set (2, 1) to 3; then
    # lowered to sqrt(2) from the start, so no exact predecessor of (2, 1) is left
    g[node(1, 1)] = SQ2
    g[node(2, 1)] = 3.0
    g[node(2, 0)] = np.inf  # not generated: (2, 1) cannot descend through it
    for cc in (False, True):
        path = K.descend2(g, pos, node(0, 0), node(2, 1), offs, K._COST, cc)
        cells = K.node_cells(path, wp)[0]
        assert cells[0].tolist() == [0.0, 0.0] and cells[-1].tolist() == [2.0, 1.0]
        steps = np.abs(np.diff(cells, axis=0))
        assert np.all(steps.max(axis=1) == 1)
        cost = float(np.sum(np.where(steps.sum(axis=1) == 2, SQ2, 1.0)))
        assert cost <= 3.0
    # the exact relation is preferred: (2, 0) -> (1, 0) -> (0, 0) costs exactly g = 2
    g[node(2, 0)] = 2.0
    path = K.descend2(g, pos, node(0, 0), node(2, 0), offs, K._COST, False)
    assert K.node_cells(path, wp)[0].tolist() == [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]


def test_world_path_is_the_grid_conversion():
    # (with a clearance, the sparser map: the margin blocks whole cells of 0.37 m)
    for ratio, planner, kw in ((0.3, "astar", {}), (0.05, "astar", {"clearance_m": 0.2}),
                               (0.3, "theta_star", {})):  # fmt: skip
        rm = random_map(30, ratio=ratio, seed=3)
        grid = GridMap(rm.grid.occupancy, resolution=0.37, origin=(512.25, -81.5))
        r = plan(grid, rm.start, rm.goal, planner, **kw)
        assert r.ok
        assert np.array_equal(r.path_world, grid.cell_to_world(r.path))


def test_corner_rule():
    grid = grid_from(FIXTURES["diagonal_gap"])
    # (1,2) -> (2,1) squeezes between the two diagonal obstacles: forbidden by default
    blocked = plan(grid, (0, 2), (2, 0), "astar")
    cut = plan(grid, (0, 2), (2, 0), "astar", corner_cutting=True)
    assert cut.stats.cost < blocked.stats.cost


def test_statuses():
    grid = grid_from(FIXTURES["unreachable"])
    assert plan(grid, (0, 0), (6, 0)).status is Status.NO_PATH
    assert plan(grid, (3, 0), (6, 0)).status is Status.START_BLOCKED
    assert plan(grid, (0, 0), (3, 1)).status is Status.GOAL_BLOCKED
    assert plan(grid, (0, 0), (9, 0)).status is Status.OUT_OF_BOUNDS
    r = plan(grid_from(FIXTURES["empty"]), (0, 0), (5, 3), max_expansions=2)
    assert r.status is Status.ITERATION_LIMIT and r.stats.expanded == 2
    assert "inside an obstacle" in plan(grid, (3, 0), (6, 0)).message


def test_improved_all_off_equals_astar():
    for seed in range(6):
        rm = random_map(40, ratio=0.4, seed=seed)
        pr = PlanningProblem(rm.grid, rm.start, rm.goal)
        off = plan_improved_astar(
            pr, ImprovedAStarConfig(segmented=False, dynamic=False, steering=False)
        )
        ref = plan_astar(pr, AStarConfig(heuristic="euclidean"))
        assert off.stats.expanded == ref.stats.expanded
        assert off.stats.cost == ref.stats.cost
        assert np.array_equal(off.path, ref.path)


def test_improved_expands_fewer_on_random_maps():
    fewer = 0
    for seed in range(10):
        rm = random_map(30, ratio=0.4, seed=seed)
        a = plan(rm.grid, rm.start, rm.goal, "astar")
        b = plan(rm.grid, rm.start, rm.goal, "improved_astar")
        assert b.ok and b.stats.cost >= a.stats.cost - 1e-9
        check_grid_path(rm.grid, b.path, rm.start, rm.goal)
        fewer += b.stats.expanded < a.stats.expanded
    assert fewer >= 8


def test_weighted_bound_and_reopen():
    for seed in range(6):
        rm = random_map(40, ratio=0.35, seed=seed)
        opt = plan(rm.grid, rm.start, rm.goal, "astar").stats.cost
        w = plan(rm.grid, rm.start, rm.goal, "weighted_astar", w=1.5)
        assert opt - 1e-9 <= w.stats.cost <= 1.5 * opt + 1e-9
        ro = plan(rm.grid, rm.start, rm.goal, "improved_astar", reopen=True)
        assert ro.ok
        check_grid_path(rm.grid, ro.path, rm.start, rm.goal)


def test_theta_star_any_angle():
    grid = grid_from(FIXTURES["wall_gap"])
    r = plan(grid, (0, 2), (6, 2), "theta_star")
    a = plan(grid, (0, 2), (6, 2), "astar")
    assert r.ok and r.stats.cost <= a.stats.cost + 1e-9
    for p, q in zip(r.path[:-1], r.path[1:], strict=True):
        assert segment_is_free(grid, p, q)
    open_grid = grid_from(FIXTURES["empty"])
    s = plan(open_grid, (0, 0), (5, 3), "theta_star")
    assert s.path.shape[0] == 2 and s.stats.cost == pytest.approx(math.hypot(5, 3))


def test_clearance_margin_inflates():
    occ = np.zeros((11, 11), bool)
    occ[5, 5] = True
    grid = GridMap(occ, resolution=0.5)
    r = plan(grid, (0, 5), (10, 5), "astar", clearance_m=1.0)
    assert r.ok
    d = np.hypot(r.path[:, 0] - 5, r.path[:, 1] - 5) * 0.5
    assert d.min() > 1.0


def test_bad_parameters():
    from forestnav.errors import InvalidParameterError

    grid = grid_from(FIXTURES["empty"])
    with pytest.raises(InvalidParameterError, match="unknown parameter"):
        plan(grid, (0, 0), (1, 1), "astar", bogus=1)
    with pytest.raises(InvalidParameterError, match="unknown planner"):
        plan(grid, (0, 0), (1, 1), "nope")
    with pytest.raises(InvalidParameterError, match="connectivity"):
        plan(grid, (0, 0), (1, 1), "astar", connectivity=6)
    with pytest.raises(InvalidParameterError, match="true or false"):
        plan(grid, (0, 0), (1, 1), "astar", corner_cutting="maybe")
    with pytest.raises(InvalidParameterError, match="finite"):
        plan(grid, (0, 0), (1, 1), "weighted_astar", w="nan")
    # an integer beyond the compiled counters names the cap it broke, not "[0, inf)"
    with pytest.raises(InvalidParameterError, match=r"\[0, 4611686018427387904\] \(2\^62\)"):
        plan(grid, (0, 0), (1, 1), "astar", max_expansions=2**64)


@pytest.mark.parametrize(
    ("name", "start", "goal", "planner", "expanded", "generated", "cost"),
    [
        ("wall_gap", (0, 2), (6, 2), "dijkstra", 32, 32, 4 * SQ2 + 2),
        ("wall_gap", (0, 2), (6, 2), "weighted_astar", 12, 29, 4 * SQ2 + 2),
        ("wall_gap", (0, 2), (6, 2), "improved_astar", 14, 32, 4 * SQ2 + 2),
        ("wall_gap", (0, 2), (6, 2), "theta_star", 14, 25, 2 * math.hypot(3, 2)),
        ("wall_gap", (0, 2), (6, 2), "apf", 9, 9, 3 * SQ2 + 4),
        ("maze", (2, 2), (0, 0), "dijkstra", 36, 36, 18.0),
        ("maze", (2, 2), (0, 0), "weighted_astar", 26, 28, 18.0),
        ("maze", (2, 2), (0, 0), "improved_astar", 23, 24, 18.0),
        ("maze", (2, 2), (0, 0), "theta_star", 28, 30, 18.0),
        ("maze", (2, 2), (0, 0), "apf", 44, 22, 18.0),
    ],
)
def test_pinned_counts_of_deterministic_planners(
    name, start, goal, planner, expanded, generated, cost
):
    r = plan(grid_from(FIXTURES[name]), start, goal, planner)
    assert r.ok
    assert (r.stats.expanded, r.stats.generated) == (expanded, generated)
    assert r.stats.cost == pytest.approx(cost)


def test_basic_theta_star_is_still_there():
    """``lazy=False``: Theta* with a line-of-sight check per generated node (the pinned
    counts of the basic algorithm), the same any-angle cost as the lazy default."""
    grid = grid_from(FIXTURES["wall_gap"])
    basic = plan(grid, (0, 2), (6, 2), "theta_star", lazy=False)
    lazy = plan(grid, (0, 2), (6, 2), "theta_star")
    assert (basic.stats.expanded, basic.stats.generated) == (16, 27)
    assert basic.stats.cost == pytest.approx(lazy.stats.cost) == pytest.approx(2 * math.hypot(3, 2))
    assert lazy.params["lazy"] is True and basic.params["lazy"] is False


def test_workspace_is_left_as_the_template_after_every_query():
    """A reused workspace gives the same answers in any order, and is clean after each
    (the best-first searches and Theta*, lazy and basic)."""
    from forestnav.collision import GridChecker
    from forestnav.planning.workspace import template, workspace

    rm = random_map(40, ratio=0.3, seed=4)
    ch = GridChecker(rm.grid)
    rng = np.random.default_rng(0)
    free = np.argwhere(~rm.grid.occupancy)
    queries = [tuple(map(tuple, free[rng.choice(len(free), 2)][:, ::-1])) for _ in range(30)]
    for name, kw in (("astar", {}), ("theta_star", {}), ("theta_star", {"lazy": False})):
        fresh = [plan(GridChecker(rm.grid), s, g, name, **kw) for s, g in queries]
        shared = [plan(ch, s, g, name, **kw) for (s, g) in queries]
        for a, b in zip(fresh, shared, strict=True):
            assert a.status == b.status and a.stats.expanded == b.stats.expanded
            assert np.array_equal(a.path, b.path)
        with workspace(ch) as ws:
            assert np.array_equal(ws.g, template(ch)), name
    # improved and limited searches in between leave no trace either
    plan(ch, queries[0][0], queries[0][1], "improved_astar", reopen=True)
    plan(ch, queries[1][0], queries[1][1], "astar", max_expansions=3)
    with workspace(ch) as ws:
        assert np.array_equal(ws.g, template(ch))


@nb.njit
def _improved_key(pp, ng, i, cx, cy, gx, gy):
    """The compiled policy's (f, h) of move ``i`` from ``(cx, cy)``, as the kernel calls it."""
    ga = K.prepare(K.P_IMPROVED, pp, cx, cy, gx, gy)
    return K.evaluate(
        K.P_IMPROVED, pp, ng, K._COST[i], cx, cy, K.DXT[i], K.DYT[i], gx, gy, K.ANGT[i], ga
    )


def _improved_reference(cfg, big_l, ng, i, cx, cy, gx, gy):
    """Eq. (3)-(6) written out directly: beta the angle between the move and the goal
    direction (Eq. 4), as atan2(|cross|, dot): acos of the cosine would lose half the
    digits near beta = pi (acos(-1 + e) = pi - sqrt(2 e))."""
    dx, dy = K.DXT[i], K.DYT[i]
    nx, ny = cx + dx, cy + dy
    hd = math.hypot(nx - gx, ny - gy)
    h = hd
    vx, vy = gx - cx, gy - cy
    if cfg.steering and (vx or vy):
        beta = math.atan2(abs(dx * vy - dy * vx), dx * vx + dy * vy)
        h = (1 + cfg.k * beta) * hd
    rho = hd / big_l if cfg.dynamic else 1.0
    if cfg.segmented and h >= cfg.segment_fraction * big_l:
        w = min(max(cfg.b + rho, cfg.a * cfg.min_weight), cfg.a * (cfg.max_weight or math.inf))
        return cfg.a * ng + w * h, h
    return ng + min(max(rho, cfg.min_weight), cfg.max_weight or math.inf) * h, h


@settings(max_examples=300, deadline=None)
@example(cx=0, cy=1, gx=1, gy=0, i=5, ng=0.0, k=2.0, min_weight=0.0, steering=True)  # beta = pi
@given(
    cx=st.integers(0, 60),
    cy=st.integers(0, 60),
    gx=st.integers(0, 60),
    gy=st.integers(0, 60),
    i=st.integers(0, 7),
    ng=st.floats(0, 200),
    k=st.sampled_from([0.0, 0.25, 2.0]),
    min_weight=st.sampled_from([0.0, 1.0]),
    steering=st.booleans(),
)
def test_improved_policy_is_the_papers_equations(cx, cy, gx, gy, i, ng, k, min_weight, steering):
    """The kernel's improved policy (beta as a difference of directions, computed once per
    expanded node) against Eq. (3)-(6) written out with acos per move."""
    from forestnav.planning.grid_search import improved_params

    cfg = ImprovedAStarConfig(k=k, min_weight=min_weight, steering=steering)
    start = (0, 0) if (gx, gy) != (0, 0) else (60, 60)
    big_l = math.hypot(gx - start[0], gy - start[1])
    pp = improved_params(cfg, start, (gx, gy))
    f, h = _improved_key(pp, ng, i, cx, cy, gx, gy)
    rf, rh = _improved_reference(cfg, big_l, ng, i, cx, cy, gx, gy)
    assert h == pytest.approx(rh, rel=1e-12, abs=1e-12)
    assert f == pytest.approx(rf, rel=1e-12, abs=1e-12)


# ------------------------------------------------- each node expanded once
def _queries(occ: np.ndarray, n: int, seed: int) -> list[tuple[tuple[int, ...], tuple[int, ...]]]:
    free = np.argwhere(~occ)
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        a, b = free[rng.integers(len(free), size=2)]
        out.append((tuple(int(v) for v in a[::-1]), tuple(int(v) for v in b[::-1])))
    return out


@pytest.mark.parametrize("corner_cutting", [False, True])
@pytest.mark.parametrize(
    ("func", "config"),
    [
        (plan_astar, AStarConfig()),
        (plan_astar, AStarConfig(heuristic="chebyshev")),
        (plan_astar, AStarConfig(heuristic="euclidean")),
        (plan_dijkstra, DijkstraConfig()),
    ],
    ids=["octile", "chebyshev", "euclidean", "dijkstra"],
)
def test_consistent_searches_expand_each_node_once(func, config, corner_cutting):
    """On forest maps with a clearance margin (where octile sums of one route in two
    orders differ by an ulp) no node of a consistent search is expanded twice, and
    the cost stays the csgraph optimum."""

    total = distinct = 0
    for seed in range(2):
        checker = GridChecker(forest_map(seed=seed), clearance_m=0.3, corner_cutting=corner_cutting)
        for start, goal in _queries(checker.occupancy, 4, seed):
            problem = PlanningProblem(checker, start, goal)
            res, cells = expanded_cells(problem, func, config)
            assert len(cells) == res.stats.expanded
            total += len(cells)
            distinct += len(np.unique(cells, axis=0))
            if res.ok:
                best = plan(checker, start, goal, "dijkstra")
                assert res.stats.cost == pytest.approx(best.stats.cost, rel=1e-9)
    assert total > 500  # the queries search
    assert distinct == total


def test_consistent_3d_search_expands_each_voxel_once():

    vmap = forest_voxel_map((48, 48, 12), resolution=0.25, seed=1)
    checker = VoxelChecker(vmap, clearance_m=0.25)
    free = np.argwhere(~checker.occupancy)  # [z, y, x]
    rng = np.random.default_rng(0)
    total = distinct = 0
    for _ in range(4):
        a, b = free[rng.integers(len(free), size=2)]
        problem = PlanningProblem(
            checker, tuple(int(v) for v in a[::-1]), tuple(int(v) for v in b[::-1])
        )
        _, cells = expanded_cells(problem, plan_astar, AStar3DConfig())
        total += len(cells)
        distinct += len(np.unique(cells, axis=0))
    assert total > 200
    assert distinct == total


def test_a_search_is_prepared_once_per_checker_and_config():
    """The frame, setup, parameters and entry are built on the first query of a checker
    and config and reused; another config gets its own; they go with the checker."""
    import gc

    from forestnav.planning import grid_search as gs

    ch = GridChecker(GridMap(np.zeros((12, 12), bool)))
    a8 = plan(ch, (0, 0), (11, 5), "astar")
    first = gs.prepared(ch, gs.AStarConfig(), gs.setup_astar)
    assert gs.prepared(ch, gs.AStarConfig(), gs.setup_astar) is first
    a4 = plan(ch, (0, 0), (11, 5), "astar", connectivity=4)
    assert len(gs._PREPARED[ch]) == 2
    assert a8.stats.cost == pytest.approx(6 + 5 * math.sqrt(2)) and a4.stats.cost == 16
    assert a8.params["connectivity"] == 8 and a4.params["connectivity"] == 4
    a8.params["clearance_m"] = 99.0  # a result's params are its own
    assert plan(ch, (0, 0), (11, 5), "astar").params["clearance_m"] == 0.0
    n = len(gs._PREPARED)
    del ch, first
    gc.collect()
    assert len(gs._PREPARED) == n - 1


def test_theta_star_in_3d_reuses_a_clean_workspace():
    """Theta* on a voxel map: the same answers on a shared checker as on fresh ones,
    and the workspace left as the template."""
    from forestnav.planning.workspace import template, workspace

    vm = forest_voxel_map(seed=2)
    ch = VoxelChecker(vm)
    free = np.argwhere(~ch.occupancy)  # (z, y, x)
    rng = np.random.default_rng(1)
    queries = [tuple(map(tuple, free[rng.choice(len(free), 2)][:, ::-1])) for _ in range(6)]
    for s, g in queries:
        a = plan(VoxelChecker(vm), s, g, "theta_star")
        b = plan(ch, s, g, "theta_star")
        assert a.status == b.status and a.stats.expanded == b.stats.expanded
        assert np.array_equal(a.path, b.path)
    with workspace(ch) as ws:
        assert np.array_equal(ws.g, template(ch))


@nb.njit(cache=False)
def _compiled_atan_and_sqrt(reach: int) -> tuple[np.ndarray, np.ndarray]:
    side = 2 * reach + 1
    at = np.empty((side, side))
    eu = np.empty((reach + 1, reach + 1))
    for dy in range(-reach, reach + 1):
        for dx in range(-reach, reach + 1):
            at[dy + reach, dx + reach] = math.atan2(float(dy), float(dx))
            if dx >= 0 and dy >= 0:
                fx, fy = float(dx), float(dy)
                eu[dy, dx] = math.sqrt(fx * fx + fy * fy)
    return at, eu


def test_the_improved_policys_tables_hold_the_compiled_atan2_and_sqrt_exactly():
    """The direction and distance tables of the 2D improved policy give the very values
    the kernel would compute, so the search (its nodes and paths) is unchanged by them."""
    at, eu = _compiled_atan_and_sqrt(K.ATAN_REACH)
    assert np.array_equal(K.ATAN_TABLE, at)
    assert np.array_equal(K.EUCLID_TABLE, eu)


@pytest.mark.parametrize(
    ("size", "ratio", "seed", "heuristic", "expanded", "generated", "cost"),
    [
        (40, 0.4, 0, "euclidean", 324, 387, 84.14213562373094),
        (40, 0.4, 1, "octile", 248, 327, 72.97056274847712),
        (160, 0.25, 0, "euclidean", 2344, 3157, 274.30865786510185),
        (160, 0.25, 1, "octile", 1838, 2548, 266.45079348883274),
        (300, 0.2, 2, "euclidean", 8180, 11087, 487.87214972614333),
    ],
)
def test_improved_search_counts_pinned_from_the_formula_without_tables(
    size, ratio, seed, heuristic, expanded, generated, cost
):
    """The counts of the improved search as it was with atan2 and sqrt computed for every
    node (pinned before the tables came): near the goal it reads the tables, beyond
    their reach (the larger maps) it computes, and its nodes and path are the same."""
    rm = random_map(size, ratio=ratio, seed=seed)
    r = plan(rm.grid, rm.start, rm.goal, "improved_astar", heuristic=heuristic,
             steering=True, dynamic=True, segmented=True, a=2.0, b=1.0, k=0.25)  # fmt: skip
    assert r.ok and (r.stats.expanded, r.stats.generated) == (expanded, generated)
    assert r.stats.cost == cost
