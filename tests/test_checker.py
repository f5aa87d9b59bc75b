"""The validity checker: one rule and one margin for every stage, margins that never stack."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from forestnav import GridChecker, GridMap, Status, load_map, plan, save_map
from forestnav.collision import CellState
from forestnav.export import export_mission
from forestnav.metrics import path_metrics

from conftest import dense_path_free, inflated_oracle

CUTTERS = ["astar", "dijkstra", "weighted_astar", "improved_astar", "improved"]


@pytest.mark.parametrize("planner", CUTTERS)
def test_corner_cutting_paths_pass_the_same_rule_downstream(planner: str, tmp_path: Path) -> None:
    # .@ / @. : the only way from (0, 0) to (1, 1) squeezes between two obstacle corners
    grid = GridMap(np.array([[False, True], [True, False]]))
    assert plan(grid, (0, 0), (1, 1), planner).status is Status.NO_PATH
    r = plan(grid, (0, 0), (1, 1), planner, corner_cutting=True)
    assert r.ok and r.params["corner_cutting"] is True
    checker = GridChecker.for_map(grid, corner_cutting=True)
    assert checker.path_is_free(r.path)
    assert not GridChecker.for_map(grid).path_is_free(r.path)  # the strict rule says no
    if planner == "improved":
        assert not r.flags["smoothing_fallback"]
    # the exporter judges the path by the plan's rule, so it writes the mission
    out = export_mission(checker, r.path, [tmp_path / "m.csv"])
    assert out["files"] == [str(tmp_path / "m.csv")] and out["legs_within_margin"]


def test_start_in_the_margin_has_its_own_status() -> None:
    occ = np.zeros((9, 9), bool)
    occ[4, 4] = True
    grid = GridMap(occ, resolution=0.1)
    r = plan(grid, (4, 2), (8, 8), "astar", clearance_m=0.3)
    assert r.status is Status.START_IN_MARGIN and r.status.bad_input
    assert r.message.startswith("start 4,2 is 0.2 m from an obstacle, closer than clearance_m=0.3")
    assert plan(grid, (4, 4), (8, 8), clearance_m=0.3).status is Status.START_BLOCKED
    assert plan(grid, (8, 8), (4, 3), clearance_m=0.3).status is Status.GOAL_IN_MARGIN
    assert plan(grid, (4, 2), (8, 8), clearance_m=0.15).ok


def _ingested_like(tmp_path: Path, inflation_m: float) -> GridMap:
    """A map as `forestnav ingest --inflate` writes it: inflated, with its raw obstacles."""
    occ = np.zeros((40, 40), bool)
    occ[20, 20] = occ[10, 30] = True
    raw = GridMap(occ, resolution=0.1)
    save_map(raw.inflate(inflation_m), tmp_path / "m.yaml")
    return load_map(tmp_path / "m.yaml")


def test_map_inflation_and_clearance_do_not_stack(tmp_path: Path) -> None:
    grid = _ingested_like(tmp_path, 0.2)
    assert grid.inflation_m == pytest.approx(0.2) and grid.obstacles is not None
    raw = grid.raw_occupancy
    for clearance, expect_m in ((0.0, 0.2), (0.1, 0.2), (0.2, 0.2), (0.35, 0.35)):
        ch = GridChecker(grid, clearance)
        want = inflated_oracle(raw, expect_m / grid.resolution)
        assert (ch.occupancy == want).all(), clearance  # never 0.2 + clearance
        assert ch.added_m == pytest.approx(max(0.0, clearance - 0.2))
    # a cell blocked only by the map's own inflation is "in the margin", not an obstacle
    assert GridChecker(grid).cell_state((20, 22)) is CellState.IN_MARGIN
    assert GridChecker(grid).cell_state((20, 20)) is CellState.BLOCKED
    r = plan(grid, (20, 22), (0, 0))
    assert r.status is Status.START_IN_MARGIN and "map's own inflation of 0.2 m" in r.message


def test_reported_clearance_is_to_the_raw_obstacles(tmp_path: Path) -> None:
    grid = _ingested_like(tmp_path, 0.2)
    r = plan(grid, (0, 20), (39, 20), "astar", clearance_m=0.3)
    assert r.ok and dense_path_free(grid, r.path, 0.3)
    m = path_metrics(grid, r.path, r)
    # measured to the trunk cells, not to the inflated disks: at least the 0.3 m margin
    d = np.hypot(r.path[:, 0] - 20, r.path[:, 1] - 20).min() * grid.resolution
    assert m["min_clearance_m"] == pytest.approx(min(d, m["min_clearance_m"]), abs=1e-9)
    assert m["min_clearance_m"] > 0.3


def test_checkers_are_shared_per_map_and_setting() -> None:
    grid = GridMap(np.zeros((5, 5), bool))
    a = GridChecker.for_map(grid, 0.5)
    assert GridChecker.for_map(grid, 0.5) is a
    assert GridChecker.for_map(grid, 0.5, corner_cutting=True) is not a
    assert a.padded_g() is a.padded_g() and not a.padded_g().flags.writeable


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 10**6),
    density=st.sampled_from([0.0, 0.002, 0.05, 0.4]),
    shape=st.sampled_from([(1, 1), (7, 30), (40, 40)]),
)
def test_clearances_equal_a_brute_force_search(seed, density, shape):
    """The local ring search is exact: the distance to every obstacle centre, minimised."""
    rng = np.random.default_rng(seed)
    occ = rng.random(shape) < density
    grid = GridMap(occ, resolution=0.25)
    ch = GridChecker(grid)
    h, w = shape
    pts = np.column_stack([rng.uniform(-0.5, w - 0.5, 40), rng.uniform(-0.5, h - 0.5, 40)])
    ys, xs = np.nonzero(occ)
    if xs.size:
        d = np.hypot(pts[:, None, 0] - xs[None], pts[:, None, 1] - ys[None]).min(axis=1) * 0.25
    else:
        d = np.full(len(pts), np.inf)
    np.testing.assert_allclose(ch.clearance_at(pts), d, rtol=0, atol=1e-12)
    # and the minimum along a path, with its shortcuts, equals the minimum over its samples
    path = np.cumsum(rng.uniform(-3, 3, (12, 2)), axis=0) % [w - 0.5, h - 0.5] if w > 1 else pts[:2]
    from forestnav.geometry import resample

    samples = resample(path, 0.1)
    expect = ch.clearance_at(samples).min()
    assert ch.min_clearance(path) == pytest.approx(expect, abs=1e-12) or expect == ch.min_clearance(
        path
    )


def test_an_inflated_map_without_its_raw_obstacles_grows_by_what_is_missing() -> None:
    """A map that records 0.2 m of inflation but not the obstacles before it (a
    hand-edited YAML): a clearance of 0.5 m grows the inflated map by 0.3 m."""
    occ = np.zeros((21, 21), bool)
    occ[10, 10] = True
    raw = GridMap(occ, resolution=0.1)
    inflated = raw.inflate(0.2)
    blind = GridMap(inflated.occupancy, resolution=0.1, inflation_m=0.2)  # no obstacles
    assert blind.obstacles is None
    got = GridChecker(blind, 0.5).occupancy
    # the inflated disk (0.2 m) grown by the 0.3 m still missing
    want = inflated.occupancy | inflated_oracle(inflated.occupancy, 0.3 / 0.1)
    assert np.array_equal(got, want)
    assert got.sum() > inflated.occupancy.sum()  # the margin was added, not assumed
