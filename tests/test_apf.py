"""Tests of the artificial-potential-field baseline (forestnav.planning.apf)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from forestnav import GridMap, PlanningProblem, Status
from forestnav.errors import InvalidParameterError
from forestnav.maps import random_map
from forestnav.planning.apf import APFConfig, plan_apf, potential

from conftest import dense_path_free, empty_grid, wall_with_gap_grid


# ------------------------------------------------------------------ fixtures
def u_trap_grid() -> GridMap:
    """A cup open to the left (arms at y = 5 and 15, bottom at x = 14)."""
    occ = np.zeros((20, 30), bool)
    occ[5:16, 14] = True
    occ[5, 4:15] = True
    occ[15, 4:15] = True
    return GridMap(occ)


U_START, U_GOAL = (8, 10), (27, 10)


def assert_valid(result, problem: PlanningProblem, clearance_m: float = 0.0) -> None:
    assert result.status is Status.SUCCESS
    path = result.path
    assert path[0].tolist() == [float(problem.start[0]), float(problem.start[1])]
    assert path[-1].tolist() == [float(problem.goal[0]), float(problem.goal[1])]
    assert dense_path_free(problem.grid, path, clearance_m)
    steps = np.abs(np.diff(path, axis=0))
    assert np.all(steps.max(axis=1) == 1.0)  # 8-neighbour moves
    cells = {tuple(p) for p in path.tolist()}
    assert len(cells) == len(path)  # loops removed
    assert result.stats.cost == pytest.approx(float(np.hypot(*np.diff(path, axis=0).T).sum()))


# ------------------------------------------------------------------- success
def test_empty_map_straight_path() -> None:
    problem = PlanningProblem(empty_grid(), (2, 10), (17, 10))
    result = plan_apf(problem)
    assert_valid(result, problem)
    assert result.path[:, 1].tolist() == [10.0] * 16
    assert result.stats.cost == 15.0
    assert result.stats.expanded == 15
    assert result.flags["escapes"] == 0


def test_empty_map_diagonal() -> None:
    problem = PlanningProblem(empty_grid(), (3, 3), (16, 16))
    result = plan_apf(problem)
    assert_valid(result, problem)
    assert len(result.path) == 14
    assert result.stats.cost == pytest.approx(13 * np.sqrt(2))


def test_wall_with_gap() -> None:
    problem = PlanningProblem(wall_with_gap_grid(), (2, 2), (17, 2))
    result = plan_apf(problem)
    assert_valid(result, problem)
    assert [10.0, 17.0] in result.path.tolist()


def test_goal_equals_start() -> None:
    problem = PlanningProblem(empty_grid(), (4, 4), (4, 4))
    result = plan_apf(problem)
    assert result.ok and result.path.tolist() == [[4.0, 4.0]] and result.stats.cost == 0.0


def test_clearance_plans_on_inflated_map() -> None:
    occ = np.zeros((30, 30), bool)
    occ[0:20, 15] = True
    grid = GridMap(occ, resolution=0.5)
    problem = PlanningProblem(grid, (3, 5), (27, 5))
    result = plan_apf(
        PlanningProblem(problem.grid, problem.start, problem.goal, clearance_m=1.0), APFConfig()
    )
    assert_valid(result, problem, clearance_m=1.0)
    assert result.path[:, 1].max() >= 22.0


# ------------------------------------------------------------ local minima
def test_u_trap_pure_descent_is_local_minimum() -> None:
    problem = PlanningProblem(u_trap_grid(), U_START, U_GOAL)
    result = plan_apf(problem, APFConfig(max_escapes=0))
    assert result.status is Status.LOCAL_MINIMUM
    assert result.flags["escapes"] == 0
    assert result.path.shape == (0, 2)


def test_u_trap_virtual_obstacle_escapes() -> None:
    problem = PlanningProblem(u_trap_grid(), U_START, U_GOAL)
    result = plan_apf(problem)
    assert_valid(result, problem)
    assert result.flags["escapes"] > 0


def test_u_trap_escape_cap() -> None:
    problem = PlanningProblem(u_trap_grid(), U_START, U_GOAL)
    result = plan_apf(problem, APFConfig(max_escapes=5))
    assert result.status is Status.LOCAL_MINIMUM
    assert result.flags["escapes"] == 5


def test_u_trap_random_walk_is_seeded() -> None:
    problem = PlanningProblem(u_trap_grid(), U_START, U_GOAL)
    paths = []
    successes = 0
    for seed in range(6):
        cfg = APFConfig(escape="random_walk", max_escapes=500, walk_steps=30, seed=seed)
        result = plan_apf(problem, cfg)
        again = plan_apf(problem, cfg)
        assert again.status is result.status and np.array_equal(again.path, result.path)
        assert result.params["seed"] == seed
        if result.ok:
            assert_valid(result, problem)
            successes += 1
            paths.append(result.path.tobytes())
    assert successes >= 3
    assert len(set(paths)) == len(paths)


def test_max_steps_is_iteration_limit() -> None:
    problem = PlanningProblem(empty_grid(), (2, 10), (17, 10))
    result = plan_apf(problem, APFConfig(max_steps=5))
    assert result.status is Status.ITERATION_LIMIT
    assert result.stats.expanded == 5


def test_walled_in_start_is_no_path() -> None:
    occ = np.zeros((7, 7), bool)
    occ[2:5, 2:5] = True
    occ[3, 3] = False
    problem = PlanningProblem(GridMap(occ), (3, 3), (6, 6))
    assert plan_apf(problem).status is Status.NO_PATH


def test_unreachable_goal_fails_honestly() -> None:
    occ = np.zeros((20, 20), bool)
    occ[:, 10] = True
    problem = PlanningProblem(GridMap(occ), (2, 2), (17, 2))
    result = plan_apf(problem, APFConfig(max_escapes=2000))
    assert result.status in (Status.LOCAL_MINIMUM, Status.ITERATION_LIMIT)


def test_blocked_endpoints() -> None:
    occ = np.zeros((10, 10), bool)
    occ[2, 2] = True
    grid = GridMap(occ)
    assert plan_apf(PlanningProblem(grid, (2, 2), (8, 8))).status is Status.START_BLOCKED
    assert plan_apf(PlanningProblem(grid, (8, 8), (2, 2))).status is Status.GOAL_BLOCKED
    assert plan_apf(PlanningProblem(grid, (-1, 0), (8, 8))).status is Status.OUT_OF_BOUNDS
    inflated = plan_apf(PlanningProblem(grid, (3, 2), (8, 8), clearance_m=1.0), APFConfig())
    assert inflated.status is Status.START_IN_MARGIN
    assert "its cell comes within 0 m of an obstacle, closer than clearance_m=1" in inflated.message


# ----------------------------------------------------------------- potential
def test_potential_formulas() -> None:
    occ = np.zeros((1, 40), bool)
    occ[0, 39] = True
    grid = GridMap(occ)
    cfg = APFConfig(k_att=2.0, conic_distance=10.0, k_rep=8.0, rho0=4.0)
    u = potential(grid, (0, 0), cfg)
    assert u[0, 5] == pytest.approx(0.5 * 2.0 * 25 + 0.5 * 8.0 * (1 / 1 - 1 / 4) ** 2)
    assert u[0, 20] == pytest.approx(2.0 * 10.0 * (20 - 5.0) + 0.5 * 8.0 * (1 - 0.25) ** 2)
    # every cell of the one-row map is 1 cell from the map's edge (counted as obstacle)
    assert u[0, 37] == pytest.approx(2.0 * 10.0 * (37 - 5.0) + 0.5 * 8.0 * 0.75**2)
    assert np.isinf(u[0, 39])
    quad = potential(grid, (0, 0), APFConfig(conic_distance=0.0, k_rep=0.0))
    assert quad[0, 20] == pytest.approx(0.5 * 400)


def test_repulsion_keeps_distance_from_obstacles() -> None:
    occ = np.zeros((21, 40), bool)
    occ[10, 15:25] = True
    grid = GridMap(occ)
    problem = PlanningProblem(grid, (2, 10), (37, 10))
    near = plan_apf(problem, APFConfig(k_rep=0.0))
    far = plan_apf(problem, APFConfig(k_rep=2000.0))
    assert near.ok and far.ok
    rho = grid.distance_field()

    def min_rho(p):
        return min(rho[int(y), int(x)] for x, y in p)

    assert min_rho(far.path) > min_rho(near.path)


# --------------------------------------------------------------- random maps
def test_seeded_success_rate_on_random_maps() -> None:
    successes = 0
    for seed in range(10):
        m = random_map(30, ratio=0.4, seed=seed)
        problem = PlanningProblem(m.grid, m.start, m.goal)
        result = plan_apf(problem)
        if result.ok:
            assert_valid(result, problem)
            successes += 1
    assert successes >= 9


@settings(max_examples=30, deadline=None, database=None)
@given(
    width=st.integers(3, 16),
    ratio=st.sampled_from([0.0, 0.1, 0.25, 0.4]),
    map_seed=st.integers(0, 10_000),
)
def test_property_random_maps(width: int, ratio: float, map_seed: int) -> None:
    m = random_map(width, ratio=ratio, seed=map_seed)
    problem = PlanningProblem(m.grid, m.start, m.goal)
    result = plan_apf(problem)
    assert result.status in (Status.SUCCESS, Status.LOCAL_MINIMUM, Status.ITERATION_LIMIT)
    if result.ok:
        assert_valid(result, problem)
    again = plan_apf(problem)
    assert again.status is result.status and np.array_equal(again.path, result.path)


# --------------------------------------------------------------- validation
@pytest.mark.parametrize(
    "kwargs",
    [
        {"k_att": 0.0},
        {"k_rep": -1.0},
        {"rho0": 0.0},
        {"conic_distance": -1.0},
        {"max_steps": 0},
        {"max_escapes": -1},
        {"escape": "teleport"},
        {"escape_radius": 0.0},
        {"escape_height": 0.0},
        {"walk_steps": 0},
        {"seed": -3},
        {"k_rep": float("inf")},
    ],
)
def test_invalid_config(kwargs) -> None:
    with pytest.raises(InvalidParameterError):
        APFConfig(**kwargs)


def test_the_distance_field_is_computed_once_per_checker() -> None:
    """Queries on one checker share its distance field and answer as on fresh checkers
    (with a clearance: the field is the inflated map's)."""
    from forestnav import GridChecker, plan
    from forestnav.planning import apf

    rm = random_map(40, ratio=0.25, seed=3)
    ch = GridChecker(rm.grid, clearance_m=0.5)
    free = np.argwhere(~ch.occupancy)
    rng = np.random.default_rng(2)
    for _ in range(8):
        (sy, sx), (gy, gx) = free[rng.choice(len(free), 2)]
        s, g = (int(sx), int(sy)), (int(gx), int(gy))
        a = plan(GridChecker(rm.grid, clearance_m=0.5), s, g, "apf")
        b = plan(ch, s, g, "apf")
        assert a.status == b.status and np.array_equal(a.path, b.path)
    rho = apf._DISTANCES[ch]
    assert rho is apf._distances(ch) and not rho.flags.writeable
    assert np.array_equal(rho, apf.centre_distances(ch.occupancy))
