"""The `improved` pipeline (Optimizations 1+2+3) and the registry contract."""

from __future__ import annotations

import numpy as np
import pytest

from forestnav import REGISTRY, GridChecker, GridMap, Status, plan
from forestnav.maps import forest_map, random_map
from forestnav.metrics import path_length, turning_points
from forestnav.postprocess import prune_turning_points

from conftest import dense_path_free


def test_stages_and_flags():
    rm = random_map(40, ratio=0.4, seed=2)
    r = plan(rm.grid, rm.start, rm.goal, "improved")
    assert r.ok and r.flags["curve"] and not r.flags["smoothing_fallback"]
    assert set(r.stages) == {"raw", "pruned", "smoothed"}
    assert np.array_equal(r.path, r.stages["smoothed"])
    assert path_length(r.stages["pruned"]) <= path_length(r.stages["raw"]) + 1e-9
    # the stage is the paper's pruning of the raw path, on the planner's checker
    ch = GridChecker.for_map(rm.grid, r.params["clearance_m"], corner_cutting=False)
    expect = prune_turning_points(r.stages["raw"], ch, "paper")
    assert len(expect) < len(r.stages["raw"]) and np.array_equal(r.stages["pruned"], expect)
    assert turning_points(r.path, curve=True) == 0
    assert set(r.stats.stage_times) == {"search", "prune", "smooth"}
    # the stages are parts of the call: the search's own time, then each stage's
    assert sum(r.stats.stage_times.values()) <= r.stats.time_s
    assert r.path_world.shape == r.path.shape
    np.testing.assert_allclose(r.path_world, rm.grid.cell_to_world(r.path))


def test_a_preset_without_stages_returns_the_search_path_in_both_frames():
    rm = random_map(30, ratio=0.3, seed=4)
    search = plan(rm.grid, rm.start, rm.goal, "improved_astar")
    r = plan(rm.grid, rm.start, rm.goal, "improved", prune="none", smooth=False)
    assert r.ok and r.planner == "improved" and r.params["planner"] == "improved"
    assert np.array_equal(r.path, search.path) and np.array_equal(r.stages["raw"], r.path)
    np.testing.assert_allclose(r.path_world, rm.grid.cell_to_world(r.path))
    assert r.stats.expanded == search.stats.expanded and r.stats.cost == search.stats.cost


@pytest.mark.parametrize(
    ("params", "stages"),
    [
        ({"prune": "none", "smooth": False}, {"raw", "pruned"}),
        ({"smooth": "false"}, {"raw", "pruned"}),
        ({"prune": "optimal"}, {"raw", "pruned", "smoothed"}),
    ],
)
def test_table2_configurations(params, stages):
    rm = random_map(30, ratio=0.4, seed=5)
    r = plan(rm.grid, rm.start, rm.goal, "improved", **params)
    assert r.ok and set(r.stages) == stages
    assert dense_path_free(rm.grid, r.path)
    if params.get("prune") == "none":
        assert np.array_equal(r.path, r.stages["raw"])


def test_forest_map_with_clearance():
    g = forest_map(seed=3)
    start, goal = (5, 100), (240, 100)
    r = plan(g, start, goal, "improved", clearance_m=0.4)
    assert r.ok
    assert dense_path_free(g, r.path, 0.4)


def test_every_planner_on_a_fixture():
    occ = np.zeros((12, 12), bool)
    occ[2:10, 6] = True
    g = GridMap(occ)
    for name in REGISTRY:
        r = plan(g, (1, 6), (10, 6), name)
        assert r.status is Status.SUCCESS, name
        assert r.path[0].tolist() == [1, 6] and r.path[-1].tolist() == [10, 6]
        assert dense_path_free(g, r.path), name
        assert r.params["planner"] == name


@pytest.mark.parametrize(
    ("planner", "params"),
    [
        ("astar", {}),
        ("astar", {"corner_cutting": True}),
        ("dijkstra", {"connectivity": 4}),
        ("weighted_astar", {"w": 2.0}),
        ("improved_astar", {"reopen": True}),
        ("improved", {"clearance_m": 0.5}),
        ("improved_bounded", {}),
        ("theta_star", {"prune": "paper"}),
        ("rrt", {"seed": 3}),
    ],
)
def test_plan_many_equals_plan_query_by_query(planner, params):
    from forestnav import plan_many

    rm = random_map(48, ratio=0.3, seed=7)
    rng = np.random.default_rng(1)
    free = np.argwhere(~rm.grid.occupancy)[:, ::-1]
    blocked = np.argwhere(rm.grid.occupancy)[:, ::-1]
    starts = free[rng.choice(len(free), 24)]
    goals = free[rng.choice(len(free), 24)]
    starts[1] = blocked[0]  # a blocked start
    goals[2] = (48, 3)  # off the map
    goals[3] = starts[3]  # start == goal
    many = plan_many(rm.grid, starts, goals, planner, **params)
    assert len(many) == len(starts)
    for a, start, goal in zip(many, starts.tolist(), goals.tolist(), strict=True):
        one = plan(rm.grid, tuple(start), tuple(goal), planner, **params)
        assert a.status is one.status and a.message == one.message
        assert a.stats.expanded == one.stats.expanded
        assert np.array_equal(a.path, one.path) and np.array_equal(a.path_world, one.path_world)
        assert a.params == one.params and a.flags == one.flags
        if a.ok:
            clearance = float(params.get("clearance_m", 0.0))
            closed = not params.get("corner_cutting", False)
            assert a.stats.cost == one.stats.cost
            assert dense_path_free(rm.grid, a.path, clearance, closed=closed)
    assert many[1].status is Status.START_BLOCKED and many[2].status is Status.OUT_OF_BOUNDS


def test_plan_many_rejects_mismatched_queries():
    from forestnav import plan_many
    from forestnav.errors import InvalidParameterError

    g = GridMap(np.zeros((5, 5), bool))
    with pytest.raises(InvalidParameterError, match="differ in number"):
        plan_many(g, [(0, 0), (1, 1)], [(4, 4)])
    with pytest.raises(InvalidParameterError, match="integer cells"):
        plan_many(g, [(0.5, 0)], [(4, 4)])
