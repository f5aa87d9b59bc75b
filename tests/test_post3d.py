"""3D pruning and smoothing keep paths valid (checker and an independent dense re-check),
honour the climb limit, and the registry plans every 3D planner through forestnav.plan."""

from __future__ import annotations

import math

import numpy as np
import pytest

from forestnav import plan, plan_many
from forestnav.collision.voxel import VoxelChecker
from forestnav.errors import ForestnavError, InvalidParameterError
from forestnav.geometry import path_length
from forestnav.maps.voxel import VoxelMap
from forestnav.planning.grid_search import plan_astar
from forestnav.planning.problem import PlanningProblem, Status
from forestnav.postprocess.bspline import smooth_bspline as smooth_bspline3
from forestnav.postprocess.pruning import prune_turning_points as prune_turning_points3
from forestnav.registry import planner_names

from conftest import dense_path_free3, max_climb_deg


def forest(seed: int, shape=(8, 18, 18), density=0.12) -> VoxelMap:
    """Random trunks (full columns) and floating blobs: something to climb over and duck under."""
    rng = np.random.default_rng(seed)
    occ = rng.random(shape) < density * 0.4
    for x, y in rng.integers(2, shape[2] - 2, (6, 2)):
        occ[:, y, x] = True
    return VoxelMap(occ, resolution=0.25)


def polyline_distance(p: np.ndarray, poly: np.ndarray) -> float:
    """Largest distance from a point of ``p`` to the polyline ``poly`` (brute force)."""
    best = np.full(len(p), np.inf)
    for a, b in zip(poly[:-1], poly[1:], strict=True):
        d = b - a
        t = np.clip(((p - a) @ d) / max(d @ d, 1e-300), 0, 1)
        best = np.minimum(best, np.linalg.norm(a + t[:, None] * d - p, axis=1))
    return float(best.max())


@pytest.mark.parametrize("limit", [90.0, 30.0])
@pytest.mark.parametrize("seed", range(4))
def test_pruning_and_smoothing_keep_paths_valid(seed, limit):
    vm = forest(seed)
    ch = VoxelChecker(vm, clearance_m=0.25, max_climb_deg=limit)
    free = np.argwhere(~ch.occupancy)
    rng = np.random.default_rng(seed)
    for _ in range(3):
        a, b = free[rng.choice(len(free), 2, replace=False)]
        r = plan_astar(PlanningProblem(ch, a[::-1], b[::-1]))
        if not r.ok:
            continue
        for method in ("paper", "classic", "optimal"):
            q = prune_turning_points3(r.path, ch, method)
            assert q[0].tolist() == r.path[0].tolist() and q[-1].tolist() == r.path[-1].tolist()
            assert path_length(q) <= path_length(r.path) + 1e-9
            assert ch.path_is_free(q) and dense_path_free3(vm, q, 0.25)
            assert max_climb_deg(q) <= limit + 1e-7
            rows = {tuple(v) for v in r.path.tolist()}
            assert all(tuple(v) in rows for v in q.tolist())  # a sub-sequence of the nodes
        paper = prune_turning_points3(r.path, ch, "paper")
        assert (
            path_length(prune_turning_points3(r.path, ch, "optimal")) <= path_length(paper) + 1e-9
        )
        sm = smooth_bspline3(paper, ch)
        assert ch.path_is_free(sm.curve) and dense_path_free3(vm, sm.curve, 0.25, step=0.01)
        assert max_climb_deg(sm.curve) <= limit + 1e-7
        assert (
            sm.curve[0].tolist() == paper[0].tolist()
            and sm.curve[-1].tolist() == paper[-1].tolist()
        )
        if not sm.fallback:  # within R of the polyline (the convex hulls of the spans)
            assert polyline_distance(sm.curve, paper) <= 0.6 + 1e-9


def test_smoothing_checks_the_climb_limit():
    """A hairpin while climbing at the limit: a rounded corner would be too steep."""
    t = math.tan(math.radians(30))
    poly = np.array([[0.0, 2.0, 0.0], [6.0, 2.0, 6 * t], [0.0, 3.0, 12 * t]])
    vm = VoxelMap(np.zeros((8, 5, 8), bool))
    ch = VoxelChecker(vm, max_climb_deg=30)
    assert ch.path_is_free(poly)
    loose = smooth_bspline3(poly, VoxelChecker(vm))  # no limit: the round corner is kept
    assert max_climb_deg(loose.curve) > 31
    sm = smooth_bspline3(poly, ch)
    assert max_climb_deg(sm.curve) <= 30 + 1e-7 and ch.path_is_free(sm.curve)
    assert (sm.radii < 0.6).all()  # the corner had to be tightened


def test_smoothing_falls_back_to_an_invalid_input_and_says_so():
    occ = np.zeros((3, 5, 5), bool)
    occ[1, 2, 2] = True
    sm = smooth_bspline3([[0, 2, 1], [2, 0, 1], [4, 2, 1], [2, 4, 1]], VoxelMap(occ))
    assert not sm.fallback  # the corners bend around the obstacle
    bad = np.array([[0, 2, 1], [4, 2, 1], [4, 4, 1]], float)  # straight through it
    sm = smooth_bspline3(bad, VoxelMap(occ))
    assert sm.fallback and np.array_equal(sm.curve, bad) and sm.notes


@pytest.mark.parametrize("planner", sorted(planner_names("voxel")))
def test_every_3d_planner_through_plan(planner):
    # sparser blobs: the 0.25 m margin blocks the 26 voxels around each of them
    vm = forest(7, shape=(8, 20, 20), density=0.04)
    ch = VoxelChecker(vm, 0.25)
    free = np.argwhere(~ch.occupancy)
    start = tuple(int(v) for v in free[0][::-1])
    goal = tuple(int(v) for v in free[-1][::-1])
    r = plan(vm, start, goal, planner=planner, clearance_m=0.25)
    assert r.status is Status.SUCCESS, r.message
    assert r.path.shape[1] == 3 and r.path_world.shape == r.path.shape
    assert r.path[0].tolist() == list(start) and r.path[-1].tolist() == list(goal)
    assert np.allclose(r.path_world, vm.voxel_to_world(r.path))
    assert dense_path_free3(vm, r.path, 0.25, step=0.01)
    limit = r.params["max_climb_deg"]
    assert limit == (30.0 if planner in ("improved", "improved_bounded") else 90.0)
    assert max_climb_deg(r.path) <= limit + 1e-7
    if planner in ("improved", "improved_bounded"):
        assert r.flags["curve"] and set(r.stages) == {"raw", "pruned", "smoothed"}
        assert r.params["prune"] == "paper" and r.params["smooth"] is True
    if planner in ("astar", "dijkstra"):
        steps = np.abs(np.diff(r.path, axis=0))
        assert steps.max() <= 1 and r.stats.cost == pytest.approx(path_length(r.path))


def test_registry_errors_and_many_queries():
    vm = forest(2)
    with pytest.raises(InvalidParameterError, match="apf") as exc:
        plan(vm, (0, 0, 0), (1, 1, 1), planner="apf")
    assert "\n" not in str(exc.value)
    with pytest.raises(ForestnavError, match="corner_cutting"):
        plan(vm, (0, 0, 0), (1, 1, 1), corner_cutting=True)
    with pytest.raises(InvalidParameterError, match="max_climb_deg"):
        plan(vm, (0, 0, 0), (1, 1, 1), max_climb_deg=120)
    with pytest.raises(ForestnavError, match="three numbers"):
        plan(vm, (0, 0), (1, 1, 1))
    ch = VoxelChecker(vm)
    free = np.argwhere(~ch.occupancy)[:, ::-1]
    rs = plan_many(vm, free[:3], free[-3:], "astar")
    assert [r.stats.cost for r in rs] == [
        plan(vm, a, b).stats.cost for a, b in zip(free[:3], free[-3:], strict=True)
    ]
    r = plan(ch, free[0], free[1], "improved")  # a checker is used as it is
    assert r.params["max_climb_deg"] == 90.0


def test_rrt3d_is_seeded_valid_and_knows_apart_regions():
    from forestnav.planning.rrt import RRTConfig
    from forestnav.planning.rrt import plan_rrt as plan_rrt3d

    vm = forest(4)
    ch = VoxelChecker(vm, max_climb_deg=40)
    free = np.argwhere(~ch.occupancy)[:, ::-1]
    s, g = tuple(free[0]), tuple(free[-1])
    runs = [plan_rrt3d(PlanningProblem(ch, s, g), RRTConfig(seed=k, step=2.0)) for k in (3, 3, 4)]
    assert np.array_equal(runs[0].path, runs[1].path) and runs[0].params["seed"] == 3
    successes = 0
    for r in runs:
        if r.ok:
            successes += 1
            assert ch.path_is_free(r.path) and dense_path_free3(vm, r.path)
            assert max_climb_deg(r.path) <= 40 + 1e-7
    assert successes >= 2
    walled = np.zeros((3, 6, 6), bool)
    walled[:, :, 3] = True
    r = plan_rrt3d(PlanningProblem(VoxelMap(walled), (0, 0, 0), (5, 5, 2)))
    assert r.status is Status.NO_PATH and r.stats.expanded == 0
    r = plan_rrt3d(
        PlanningProblem(VoxelMap(walled), (0, 0, 0), (5, 5, 2)),
        RRTConfig(check_connectivity=False, max_iterations=200),
    )
    assert r.status is Status.ITERATION_LIMIT
