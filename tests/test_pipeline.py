"""The `improved` pipeline (Optimizations 1+2+3) and the registry contract."""

from __future__ import annotations

import numpy as np
import pytest

from forestnav import REGISTRY, GridMap, Status, plan
from forestnav.maps import forest_map, random_map
from forestnav.metrics import path_length, turning_points

from conftest import dense_path_free


def test_stages_and_flags():
    rm = random_map(40, ratio=0.4, seed=2)
    r = plan(rm.grid, rm.start, rm.goal, "improved")
    assert r.ok and r.flags["curve"] and not r.flags["smoothing_fallback"]
    assert set(r.stages) == {"raw", "pruned", "smoothed"}
    assert np.array_equal(r.path, r.stages["smoothed"])
    assert path_length(r.stages["pruned"]) <= path_length(r.stages["raw"]) + 1e-9
    assert turning_points(r.path, curve=True) == 0
    assert set(r.stats.stage_times) == {"search", "prune", "smooth"}
    assert r.path_world.shape == r.path.shape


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
