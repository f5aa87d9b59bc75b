"""Tests of the RRT baseline (forestnav.planning.rrt)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from forestnav import GridMap, PlanningProblem, Status
from forestnav.collision import segment_is_free
from forestnav.config import make_config
from forestnav.errors import InvalidParameterError
from forestnav.maps import random_map
from forestnav.planning.rrt import RRTConfig, plan_rrt

from conftest import dense_path_free, empty_grid, wall_with_gap_grid


# ------------------------------------------------------------------ fixtures
def unreachable_grid() -> GridMap:
    """A full wall at x = 10: left and right halves are apart."""
    occ = np.zeros((20, 20), bool)
    occ[:, 10] = True
    return GridMap(occ)


def assert_valid(result, problem: PlanningProblem, clearance_m: float = 0.0) -> None:
    assert result.status is Status.SUCCESS
    path = result.path
    assert path.ndim == 2 and path.shape[1] == 2
    assert path[0].tolist() == [float(problem.start[0]), float(problem.start[1])]
    assert path[-1].tolist() == [float(problem.goal[0]), float(problem.goal[1])]
    assert dense_path_free(problem.grid, path, clearance_m)
    length = float(np.hypot(*np.diff(path, axis=0).T).sum())
    assert result.stats.cost == pytest.approx(length)


# ------------------------------------------------------------------- success
@pytest.mark.parametrize("grid_fn", [empty_grid, wall_with_gap_grid])
def test_fixture_paths_are_valid(grid_fn) -> None:
    problem = PlanningProblem(grid_fn(), (2, 2), (17, 2))
    result = plan_rrt(problem, RRTConfig(seed=3))
    assert_valid(result, problem)
    assert result.stats.generated >= len(result.path) - 1
    assert result.stats.expanded == result.stats.iterations >= 1


def test_legs_never_exceed_step() -> None:
    problem = PlanningProblem(wall_with_gap_grid(), (2, 2), (17, 2))
    cfg = RRTConfig(seed=5, step=2.0, goal_tolerance=2.0)
    result = plan_rrt(problem, cfg)
    assert_valid(result, problem)
    legs = np.hypot(*np.diff(result.path, axis=0).T)
    assert np.all(legs <= cfg.step + 1e-9)


def test_direct_connection_when_goal_within_tolerance() -> None:
    problem = PlanningProblem(empty_grid(), (4, 4), (6, 5))
    result = plan_rrt(problem)
    assert_valid(result, problem)
    assert result.path.tolist() == [[4.0, 4.0], [6.0, 5.0]]
    assert result.stats.expanded == 0


def test_start_equals_goal() -> None:
    problem = PlanningProblem(empty_grid(), (3, 3), (3, 3))
    result = plan_rrt(problem)
    assert result.ok
    assert result.path.tolist() == [[3.0, 3.0]]
    assert result.stats.cost == 0.0


def test_clearance_plans_on_inflated_map() -> None:
    occ = np.zeros((30, 30), bool)
    occ[5:25, 15] = True
    grid = GridMap(occ, resolution=0.2)
    problem = PlanningProblem(grid, (3, 15), (27, 15))
    result = plan_rrt(
        PlanningProblem(problem.grid, problem.start, problem.goal, clearance_m=0.6),
        RRTConfig(seed=2),
    )
    assert_valid(result, problem, clearance_m=0.6)


# ------------------------------------------------------------- determinism
def test_same_seed_same_path_different_seed_differs() -> None:
    problem = PlanningProblem(wall_with_gap_grid(), (2, 2), (17, 2))
    a = plan_rrt(problem, RRTConfig(seed=11))
    b = plan_rrt(problem, RRTConfig(seed=11))
    assert np.array_equal(a.path, b.path)
    assert a.stats.expanded == b.stats.expanded
    assert a.params["seed"] == 11 and a.params["planner"] == "rrt"
    paths = {plan_rrt(problem, RRTConfig(seed=s)).path.tobytes() for s in range(5)}
    assert len(paths) >= 4


# ----------------------------------------------------------------- failures
def test_tiny_budget_reports_iteration_limit() -> None:
    problem = PlanningProblem(wall_with_gap_grid(), (2, 2), (17, 2))
    result = plan_rrt(problem, RRTConfig(max_iterations=3))
    assert result.status is Status.ITERATION_LIMIT
    assert result.stats.expanded == 3
    assert result.path.shape == (0, 2)


def test_unreachable_is_no_path_with_connectivity_check() -> None:
    problem = PlanningProblem(unreachable_grid(), (2, 2), (17, 2))
    result = plan_rrt(problem)
    assert result.status is Status.NO_PATH
    assert result.stats.expanded == 0


def test_unreachable_classic_spends_budget() -> None:
    problem = PlanningProblem(unreachable_grid(), (2, 2), (17, 2))
    result = plan_rrt(problem, RRTConfig(check_connectivity=False, max_iterations=2000))
    assert result.status is Status.ITERATION_LIMIT
    assert result.stats.expanded == 2000
    assert result.stats.generated > 0


def test_diagonal_gap_is_not_cut() -> None:
    """Two obstacles touching at a corner block the diagonal between them."""
    occ = np.ones((5, 5), bool)
    occ[1:3, 1] = False  # cells (1, 1), (1, 2)
    occ[3, 2:4] = False  # cells (2, 3), (3, 3): (1, 2) and (2, 3) meet at a corner only
    grid = GridMap(occ)
    assert not grid.connected((1, 2), (2, 3))
    problem = PlanningProblem(grid, (1, 1), (3, 3))
    assert plan_rrt(problem).status is Status.NO_PATH
    classic = plan_rrt(problem, RRTConfig(check_connectivity=False, max_iterations=500))
    assert classic.status is Status.ITERATION_LIMIT


def test_blocked_endpoints() -> None:
    occ = np.zeros((10, 10), bool)
    occ[2, 2] = True
    grid = GridMap(occ)
    assert plan_rrt(PlanningProblem(grid, (2, 2), (8, 8))).status is Status.START_BLOCKED
    assert plan_rrt(PlanningProblem(grid, (8, 8), (2, 2))).status is Status.GOAL_BLOCKED
    assert plan_rrt(PlanningProblem(grid, (0, 0), (10, 0))).status is Status.OUT_OF_BOUNDS
    # the start is free on the raw map but inside the clearance margin: its own status
    inflated = plan_rrt(PlanningProblem(grid, (3, 2), (8, 8), clearance_m=1.0), RRTConfig())
    assert inflated.status is Status.START_IN_MARGIN
    assert "its cell comes within 0 m of an obstacle, closer than clearance_m=1" in inflated.message


# --------------------------------------------------------------- random maps
def test_seeded_success_rate_on_random_maps() -> None:
    successes = 0
    for seed in range(10):
        m = random_map(30, ratio=0.4, seed=seed)
        problem = PlanningProblem(m.grid, m.start, m.goal)
        result = plan_rrt(problem, RRTConfig(seed=seed))
        if result.ok:
            assert_valid(result, problem)
            successes += 1
        else:
            assert result.status is Status.ITERATION_LIMIT
    assert successes >= 9


@settings(max_examples=30, deadline=None, database=None)
@given(
    width=st.integers(3, 16),
    ratio=st.sampled_from([0.0, 0.1, 0.25, 0.4]),
    map_seed=st.integers(0, 10_000),
    seed=st.integers(0, 10_000),
)
def test_property_random_maps(width: int, ratio: float, map_seed: int, seed: int) -> None:
    m = random_map(width, ratio=ratio, seed=map_seed)
    problem = PlanningProblem(m.grid, m.start, m.goal)
    cfg = RRTConfig(seed=seed, step=1.5, goal_tolerance=1.5, max_iterations=5000)
    result = plan_rrt(problem, cfg)
    assert result.status in (Status.SUCCESS, Status.ITERATION_LIMIT)
    if result.ok:
        assert_valid(result, problem)
        for a, b in zip(result.path[:-1], result.path[1:], strict=True):
            assert segment_is_free(m.grid, a, b)
    again = plan_rrt(problem, cfg)
    assert again.status is result.status and np.array_equal(again.path, result.path)


# --------------------------------------------------------------- validation
@pytest.mark.parametrize(
    "kwargs",
    [
        {"step": -1.0},
        {"step": 0.0},
        {"goal_bias": -0.1},
        {"goal_bias": 1.5},
        {"max_iterations": 0},
        {"goal_tolerance": -1.0},
        {"seed": -1},
        {"step": float("nan")},
    ],
)
def test_invalid_config(kwargs) -> None:
    with pytest.raises(InvalidParameterError):
        RRTConfig(**kwargs)


def test_make_config_parses_strings() -> None:
    cfg = make_config(RRTConfig, {"step": "2", "seed": "7", "check_connectivity": "false"})
    assert cfg == RRTConfig(step=2.0, seed=7, check_connectivity=False)
    with pytest.raises(InvalidParameterError):
        make_config(RRTConfig, {"goal_bias": "2"})
