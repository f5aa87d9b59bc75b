"""3D searches: optimal against scipy's Dijkstra on the same graph, the move sets, the policies."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from forestnav.collision.voxel import VoxelChecker
from forestnav.maps.voxel import VoxelMap
from forestnav.planning import _kernel
from forestnav.planning.grid_search import (
    AStar3DConfig,
    ImprovedAStar3DConfig,
    plan_astar,
    plan_dijkstra,
    plan_improved_astar,
    plan_theta_star,
    plan_weighted_astar,
)
from forestnav.planning.problem import PlanningProblem, Status
from forestnav.planning.workspace import template, workspace

from conftest import dense_path_free3, max_climb_deg


def graph_distance(occ: np.ndarray, start, goal, table) -> float:
    """Independent oracle: scipy's Dijkstra on the move set's graph (target and box free)."""
    nz, ny, nx = occ.shape
    free = ~occ

    def ok(x, y, z):
        return 0 <= x < nx and 0 <= y < ny and 0 <= z < nz and free[z, y, x]

    rows, cols, w = [], [], []
    for z, y, x in zip(*np.nonzero(free), strict=True):
        for i in range(table.size):
            tx, ty, tz = x + table.dx[i], y + table.dy[i], z + table.dz[i]
            box = range(table.box_start[i], table.box_start[i + 1])
            box_free = all(
                ok(x + table.box_dx[q], y + table.box_dy[q], z + table.box_dz[q]) for q in box
            )
            if box_free and ok(tx, ty, tz):
                rows.append((z * ny + y) * nx + x)
                cols.append((tz * ny + ty) * nx + tx)
                w.append(table.cost[i])
    n = occ.size
    graph = coo_matrix((w, (rows, cols)), shape=(n, n)).tocsr()
    s = (start[2] * ny + start[1]) * nx + start[0]
    g = (goal[2] * ny + goal[1]) * nx + goal[0]
    return float(dijkstra(graph, indices=s)[g])


def random_query(rng, occ):
    free = np.argwhere(~occ)
    a, b = free[rng.choice(len(free), 2, replace=False)]
    return (int(a[2]), int(a[1]), int(a[0])), (int(b[2]), int(b[1]), int(b[0]))


def test_unit_move_boxes_are_bounding_boxes():
    t = _kernel.move_table(26, 90)
    for i in range(t.size):
        m = np.array([t.dx[i], t.dy[i], t.dz[i]])
        box = {
            (t.box_dx[q], t.box_dy[q], t.box_dz[q])
            for q in range(t.box_start[i], t.box_start[i + 1])
        }
        ranges = [range(min(0, v), max(0, v) + 1) for v in m]
        bbox = {(a, b, c) for a in ranges[0] for b in ranges[1] for c in ranges[2]}
        assert box == bbox - {(0, 0, 0), tuple(m.tolist())}
        assert t.cost[i] == pytest.approx(float(np.linalg.norm(m)))


@pytest.mark.parametrize(
    "limit, count, climbing",
    [(90, 26, 18), (89.9, 24, 16), (45, 24, 16), (44.9, 16, 8), (35.3, 16, 8), (35.2, 40, 32),
     (30, 40, 32), (26.6, 40, 32), (26.5, 32, 24), (24.1, 32, 24), (24.0, 16, 8), (19.5, 16, 8),
     (19.4, 8, 0)],
)  # fmt: skip
def test_moves_that_remain_under_a_climb_limit(limit, count, climbing):
    """The move set per climb limit, as move_table's docstring states it (cubic voxels)."""
    t = _kernel.move_table(26, limit)
    assert t.size == count
    assert int((t.dz != 0).sum()) == climbing
    angles = [
        math.degrees(math.atan2(abs(t.dz[i]), math.hypot(t.dx[i], t.dy[i]))) for i in range(t.size)
    ]
    assert max(angles) <= limit + 1e-9
    assert t.long == (0 < climbing and limit < 35.26)
    # the set is symmetric: every move has its reverse
    moves = set(zip(t.dx.tolist(), t.dy.tolist(), t.dz.tolist(), strict=True))
    assert all((-a, -b, -c) in moves for a, b, c in moves)
    assert _kernel.move_table(6, 90).size == 6 and _kernel.move_table(6, 60).size == 4


@pytest.mark.parametrize("limit", [90.0, 40.0, 30.0])
def test_astar_and_dijkstra_equal_scipy_on_random_maps(limit):
    """Optimal: the cost equals scipy's Dijkstra on the same graph, path checked move by move."""
    rng = np.random.default_rng(int(limit))
    table = _kernel.move_table(26, limit)
    agree = 0
    for trial in range(12):
        occ = rng.random((5, 7, 8)) < [0.15, 0.3, 0.45][trial % 3]
        if (~occ).sum() < 2:
            continue
        vm = VoxelMap(occ)
        ch = VoxelChecker(vm, max_climb_deg=limit)
        s, g = random_query(rng, occ)
        want = graph_distance(occ, s, g, table)
        for plan in (plan_astar, plan_dijkstra):
            r = plan(PlanningProblem(ch, s, g))
            if math.isinf(want):
                assert r.status is Status.NO_PATH
                continue
            assert r.ok and r.stats.cost == pytest.approx(want, abs=1e-9)
            steps = np.diff(r.path, axis=0).astype(int)
            moves = set(zip(table.dx.tolist(), table.dy.tolist(), table.dz.tolist(), strict=True))
            assert all(tuple(d) in moves for d in steps.tolist())
            assert float(np.linalg.norm(steps, axis=1).sum()) == pytest.approx(r.stats.cost)
            assert ch.path_is_free(r.path) and dense_path_free3(vm, r.path)
            assert max_climb_deg(r.path) <= limit + 1e-9
        agree += 1
    assert agree >= 10


def test_exact_expansions_on_an_empty_map():
    vm = VoxelMap(np.zeros((5, 5, 5), bool))
    r = plan_astar(PlanningProblem(vm, (0, 0, 0), (4, 4, 4)))
    assert (r.stats.cost, r.stats.expanded) == (pytest.approx(4 * math.sqrt(3)), 5)
    r = plan_astar(PlanningProblem(vm, (0, 0, 0), (4, 2, 0)))
    assert (r.stats.cost, r.stats.expanded) == (pytest.approx(2 + 2 * math.sqrt(2)), 5)


def test_workspace_is_left_as_the_template_and_queries_repeat():
    rng = np.random.default_rng(3)
    occ = rng.random((6, 9, 9)) < 0.25
    ch = VoxelChecker(VoxelMap(occ))
    s, g = random_query(rng, occ)
    a = plan_astar(PlanningProblem(ch, s, g))
    b = plan_improved_astar(PlanningProblem(ch, s, g))
    c = plan_astar(PlanningProblem(ch, s, g))
    assert a.stats.cost == c.stats.cost and a.stats.expanded == c.stats.expanded
    assert np.array_equal(a.path, c.path) and b.status is a.status
    with workspace(ch) as ws:  # type: ignore[arg-type]
        assert np.array_equal(ws.g, template(ch))


@pytest.mark.parametrize("h_kind", sorted(_kernel.HEURISTICS.values()))
def test_improved_policy_is_the_2d_formula_on_planar_moves(h_kind):
    """The 3D policy reduces to the 2D one when nothing moves in z."""
    rng = np.random.default_rng(h_kind)
    for _ in range(200):
        pp = _kernel.PolicyParams(
            a=float(rng.uniform(0.5, 3)), b=float(rng.uniform(0, 2)),
            threshold=float(rng.uniform(0, 20)), segment_on_d=bool(rng.random() < 0.5),
            segmented=bool(rng.random() < 0.7), dynamic=bool(rng.random() < 0.7),
            steering=bool(rng.random() < 0.7), k=float(rng.uniform(0, 1)),
            big_l=float(rng.uniform(1, 40)), h_kind=h_kind,
            min_weight=float(rng.choice([0.0, 1.0])), max_weight=float(rng.choice([np.inf, 2.0])),
        )  # fmt: skip
        i = int(rng.integers(0, 8))
        dx, dy = _kernel.DXT[i], _kernel.DYT[i]
        cost = math.hypot(dx, dy)
        cx, cy, gx, gy = (int(v) for v in rng.integers(0, 30, 4))
        ng = float(rng.uniform(0, 50))
        if h_kind == _kernel.H_OCTILE:
            continue  # 2D octile and 3D octile are different distances (equal only at dz = 0)
        ang = math.atan2(dy, dx)  # the 2D kernel's move and goal directions
        ga = math.atan2(gy - cy, gx - cx) if (cx, cy) != (gx, gy) else math.nan
        want = _kernel.evaluate(_kernel.P_IMPROVED, pp, ng, cost, cx, cy, dx, dy, gx, gy, ang, ga)
        nv = _kernel.prepare3(_kernel.P_IMPROVED, pp, cx, cy, 5, gx, gy, 5)
        p = _kernel.P_IMPROVED
        got = _kernel.evaluate3(p, pp, ng, cost, cx, cy, 5, dx, dy, 0, gx, gy, 5, nv)
        assert got == pytest.approx(want, rel=1e-7)  # acos (3D) against atan2 (2D) of beta


def test_improved_without_its_three_parts_is_astar():
    rng = np.random.default_rng(11)
    occ = rng.random((6, 12, 12)) < 0.3
    ch = VoxelChecker(VoxelMap(occ))
    for _ in range(5):
        s, g = random_query(rng, occ)
        off = ImprovedAStar3DConfig(segmented=False, dynamic=False, steering=False)
        r = plan_improved_astar(PlanningProblem(ch, s, g), off)
        a = plan_astar(PlanningProblem(ch, s, g), AStar3DConfig(heuristic="euclidean"))
        assert r.status is a.status
        if a.ok:
            assert r.stats.cost == pytest.approx(a.stats.cost)


def test_every_search_returns_valid_paths_and_statuses():
    rng = np.random.default_rng(5)
    occ = rng.random((8, 16, 16)) < 0.25
    occ[0, 0, 0] = occ[7, 15, 15] = False
    vm = VoxelMap(occ, resolution=0.5)
    for limit in (90.0, 30.0):
        ch = VoxelChecker(vm, clearance_m=0.0, max_climb_deg=limit)
        best = plan_astar(PlanningProblem(ch, (0, 0, 0), (15, 15, 7)))
        for plan in (plan_weighted_astar, plan_improved_astar, plan_theta_star):
            r = plan(PlanningProblem(ch, (0, 0, 0), (15, 15, 7)))
            assert r.status is best.status
            if not r.ok:
                continue
            assert r.path[0].tolist() == [0, 0, 0] and r.path[-1].tolist() == [15, 15, 7]
            assert ch.path_is_free(r.path) and dense_path_free3(vm, r.path)
            assert max_climb_deg(r.path) <= limit + 1e-9
            assert np.allclose(r.path_world, vm.voxel_to_world(r.path))
            if plan is plan_theta_star:
                assert r.stats.cost <= best.stats.cost + 1e-9
    ch = VoxelChecker(vm, clearance_m=0.6)
    occ2 = occ.copy()
    occ2[1, 1, 1] = True
    vm2 = VoxelMap(occ2)
    assert plan_astar(PlanningProblem(vm2, (1, 1, 1), (0, 0, 0))).status is Status.START_BLOCKED
    assert plan_astar(PlanningProblem(vm2, (0, 0, 0), (16, 0, 0))).status is Status.OUT_OF_BOUNDS
    walled = np.zeros((3, 5, 5), bool)
    walled[:, :, 2] = True
    r = plan_astar(PlanningProblem(VoxelMap(walled), (0, 0, 0), (4, 4, 2)))
    assert r.status is Status.NO_PATH and r.path.shape == (0, 3)
    r = plan_astar(PlanningProblem(VoxelMap(walled), (0, 0, 0), (1, 0, 2), min_height_m=0.0))
    assert r.ok
    r = plan_astar(PlanningProblem(VoxelMap(walled), (0, 0, 0), (1, 0, 2), max_height_m=1.0))
    assert r.status is Status.OUT_OF_BOUNDS and "height limits" in r.message


def test_endpoints_inside_an_obstacle_or_its_margin_have_their_statuses():
    from forestnav import plan

    occ = np.zeros((5, 9, 9), bool)
    occ[2, 4, 4] = True  # one blocked voxel, 0.1 m voxels
    vmap = VoxelMap(occ, 0.1)
    far = (8, 8, 4)
    assert plan(vmap, (4, 4, 2), far).status is Status.START_BLOCKED
    assert plan(vmap, far, (4, 4, 2)).status is Status.GOAL_BLOCKED
    # its voxel's cube 0.1 m from the obstacle's, closer than 0.3 m: free, but in the margin
    r = plan(vmap, (4, 2, 2), far, clearance_m=0.3)
    assert r.status is Status.START_IN_MARGIN and r.status.bad_input
    assert "its voxel comes within 0.1 m of an obstacle" in r.message
    assert plan(vmap, far, (4, 2, 2), clearance_m=0.3).status is Status.GOAL_IN_MARGIN
    assert plan(vmap, (4, 2, 2), far, clearance_m=0.15).status is Status.START_IN_MARGIN
    assert plan(vmap, (4, 2, 2), far, clearance_m=0.1).ok
    assert plan(vmap, (9, 0, 0), far).status is Status.OUT_OF_BOUNDS


@pytest.mark.parametrize("planner", ["astar", "dijkstra", "weighted_astar", "improved"])
def test_plan_many_on_voxels_is_plan_per_query(planner: str) -> None:
    """The compiled many-query loop in 3D: every query as plan() returns it."""
    from forestnav import plan, plan_many
    from forestnav.planning.grid_search import ImprovedAStar3DConfig as Cfg
    from forestnav.planning.grid_search import expanded_cells, plan_improved_astar

    rng = np.random.default_rng(5)
    occ = rng.random((6, 14, 14)) < 0.2
    vm = VoxelMap(occ)
    free = np.argwhere(~occ)[:, ::-1]  # (x, y, z)
    pick = rng.choice(len(free), size=(12, 2))
    starts, goals = free[pick[:, 0]], free[pick[:, 1]]
    goals[1] = (14, 0, 0)  # off the map: a failure status, no search
    many = plan_many(vm, starts, goals, planner)
    assert len(many) == len(starts)
    for a, b, r in zip(starts, goals, many, strict=True):
        one = plan(vm, a, b, planner)
        assert r.status is one.status and r.stats.expanded == one.stats.expanded
        assert np.array_equal(r.path, one.path) and r.path.shape[1] == 3
    # the expanded voxels of one search, in order, as many as it counts
    problem = PlanningProblem(vm, tuple(starts[2]), tuple(goals[2]))
    res, cells = expanded_cells(problem, plan_improved_astar, Cfg())
    assert cells.shape == (res.stats.expanded, 3)
    assert (
        tuple(cells[0]) == tuple(starts[2]) and not occ[cells[:, 2], cells[:, 1], cells[:, 0]].any()
    )
