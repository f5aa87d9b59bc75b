"""Planner memory is estimated before it is allocated: a one-line error above the limit."""

from __future__ import annotations

import numpy as np
import pytest

from forestnav import GridMap, plan, plan_many
from forestnav.errors import ResourceLimitError
from forestnav.limits import set_memory_limit
from forestnav.registry import REGISTRY


@pytest.fixture
def small_limit():
    set_memory_limit(1 << 20)
    yield
    set_memory_limit(None)


@pytest.mark.parametrize("planner", sorted(REGISTRY))
def test_every_planner_refuses_a_map_beyond_the_limit(planner, small_limit):
    grid = GridMap(np.zeros((400, 400), bool))  # 160k cells: > 1 MiB for every planner
    with pytest.raises(ResourceLimitError, match=r"400x400 map|max_iterations") as exc:
        plan(grid, (0, 0), (399, 399), planner)
    assert "\n" not in str(exc.value) and "--max-memory" in str(exc.value)


def test_the_same_map_plans_within_the_limit():
    grid = GridMap(np.zeros((400, 400), bool))
    for planner in sorted(REGISTRY):
        assert plan(grid, (0, 0), (399, 399), planner).ok


def test_batch_and_rrt_budget(small_limit):
    grid = GridMap(np.zeros((400, 400), bool))
    with pytest.raises(ResourceLimitError):
        plan_many(grid, [(0, 0)], [(9, 9)], "astar")
    set_memory_limit(None)
    with pytest.raises(ResourceLimitError, match="max_iterations"):
        plan(GridMap(np.zeros((8, 8), bool)), (0, 0), (7, 7), "rrt", max_iterations=2**31 - 1)


def test_inflation_by_a_large_clearance_is_estimated(small_limit):
    occ = np.zeros((300, 300), bool)
    occ[150, 150] = True
    with pytest.raises(ResourceLimitError, match="clearance margin of 20 m"):
        plan(GridMap(occ, resolution=0.2), (0, 0), (5, 5), "astar", clearance_m=20)


def test_cli_plan_max_memory(tmp_path, capsys):
    from forestnav.cli import main

    np.save(tmp_path / "m.npy", np.zeros((400, 400), bool))
    code = main(["plan", str(tmp_path / "m.npy"), "--start", "0,0", "--goal", "399,399",
                 "--max-memory", "1M"])  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "--max-memory" in err[0]
    set_memory_limit(None)
