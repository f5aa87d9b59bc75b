"""Planner time budgets (``max_time_s``): a status when the budget runs out, never an exception."""

from __future__ import annotations

import numpy as np
import pytest

from forestnav import GridMap, Status, plan, plan_many
from forestnav.planning.budget import CHECK_EVERY, time_budget
from forestnav.registry import REGISTRY

# an open map where every planner needs far more than CHECK_EVERY iterations
SIZE = 400


@pytest.fixture(scope="module")
def open_map():
    occ = np.zeros((SIZE, SIZE), bool)
    occ[SIZE // 2, 1:-1] = True  # a long wall: the goal is behind it
    return GridMap(occ)


@pytest.mark.parametrize("planner", sorted(REGISTRY))
def test_a_spent_budget_stops_every_planner_with_time_limit(open_map, planner):
    """max_time_s=0 sets the stop flag before the search: it stops at its first look."""
    start, goal = (SIZE // 2, 5), (SIZE // 2, SIZE - 5)
    r = plan(open_map, start, goal, planner, max_time_s=0)
    assert r.status is Status.TIME_LIMIT, r.status
    assert not r.ok and len(r.path) == 0
    assert "time budget" in r.message and "max_time_s" in r.message
    assert r.params["max_time_s"] == 0
    if r.stats.expanded:  # the planners that count iterations stop at the first look
        assert r.stats.expanded <= CHECK_EVERY + 1


@pytest.mark.parametrize("planner", ["astar", "improved", "theta_star"])
def test_an_ample_budget_changes_nothing(open_map, planner):
    start, goal = (3, 3), (60, 40)
    a = plan(open_map, start, goal, planner)
    b = plan(open_map, start, goal, planner, max_time_s=600)
    assert a.ok and b.ok
    assert a.stats.expanded == b.stats.expanded
    np.testing.assert_array_equal(a.path, b.path)


def test_a_search_shorter_than_one_look_still_succeeds(open_map):
    r = plan(open_map, (3, 3), (10, 3), "astar", max_time_s=0)
    assert r.ok and r.stats.expanded < CHECK_EVERY


def test_batch_queries_after_the_budget_get_time_limit(open_map):
    starts = [(3, 3), (SIZE // 2, 5)]
    goals = [(8, 3), (SIZE // 2, SIZE - 5)]
    rs = plan_many(open_map, starts, goals, "astar", max_time_s=0)
    assert rs[0].ok  # shorter than one look
    assert rs[1].status is Status.TIME_LIMIT


def test_the_timer_sets_the_flag_and_is_cancelled():
    import time

    with time_budget(0.01) as flag:
        deadline = time.monotonic() + 5.0
        while flag[0] == 0 and time.monotonic() < deadline:  # bounded wait
            time.sleep(0.001)
        assert flag[0] == 1
    with time_budget(30.0) as flag:
        pass
    assert flag[0] == 0


def test_a_negative_budget_is_a_parameter_error(open_map):
    from forestnav.errors import InvalidParameterError

    with pytest.raises(InvalidParameterError, match="max_time_s"):
        plan(open_map, (3, 3), (10, 3), "astar", max_time_s=-1)


def test_cli_time_limit_is_one_line_and_exit_1(tmp_path, capsys):
    from forestnav.cli import main

    occ = np.zeros((SIZE, SIZE), bool)
    occ[SIZE // 2, 1:-1] = True
    np.save(tmp_path / "m.npy", occ)
    out = tmp_path / "p.csv"
    code = main([
        "plan", str(tmp_path / "m.npy"), "--start", f"{SIZE // 2},5", "--goal",
        f"{SIZE // 2},{SIZE - 5}", "--set", "max_time_s=0", "--export", str(out),
    ])  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert code != 0 and len(err) == 1 and "time budget" in err[0]
    assert not out.exists()


def test_a_spent_budget_stops_every_3d_planner():
    from forestnav.maps.voxel import VoxelMap
    from forestnav.registry import planner_names

    occ = np.zeros((6, 60, 60), bool)
    occ[:, 30, 1:-1] = True  # a wall over every layer: the goal is behind it
    vm = VoxelMap(occ)
    for planner in sorted(planner_names("voxel")):
        r = plan(vm, (30, 5, 2), (30, 55, 2), planner, max_time_s=0)
        assert r.status is Status.TIME_LIMIT, (planner, r.status)
