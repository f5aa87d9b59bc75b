"""The validity checker: one rule and one margin for every stage, margins that never stack."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from forestnav import GridChecker, GridMap, Status, load_map, plan, save_map
from forestnav.collision import CellState
from forestnav.export import ExportOptions, export_mission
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
    out = export_mission(checker, r.path, [tmp_path / "m.csv"], ExportOptions(uav_radius_m=0))
    assert out["files"] == [str(tmp_path / "m.csv")] and out["legs_within_margin"]


def test_start_in_the_margin_has_its_own_status() -> None:
    occ = np.zeros((9, 9), bool)
    occ[4, 4] = True
    grid = GridMap(occ, resolution=0.1)
    r = plan(grid, (4, 2), (8, 8), "astar", clearance_m=0.3)
    assert r.status is Status.START_IN_MARGIN and r.status.bad_input
    assert r.message.startswith(
        "start 4,2: its cell comes within 0.1 m of an obstacle, closer than clearance_m=0.3"
    )
    assert plan(grid, (4, 4), (8, 8), clearance_m=0.3).status is Status.START_BLOCKED
    assert plan(grid, (8, 8), (4, 3), clearance_m=0.3).status is Status.GOAL_IN_MARGIN
    # the start cell's square is 0.1 m from the obstacle's: that much margin fits, no more
    assert plan(grid, (4, 2), (8, 8), clearance_m=0.1).ok
    assert plan(grid, (4, 2), (8, 8), clearance_m=0.11).status is Status.START_IN_MARGIN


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
    from forestnav.planning.workspace import template

    assert template(a) is template(a) and not template(a).flags.writeable


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 10**6),
    density=st.sampled_from([0.0, 0.002, 0.05, 0.4]),
    shape=st.sampled_from([(1, 1), (7, 30), (40, 40)]),
)
def test_clearances_equal_a_brute_force_search(seed, density, shape):
    """The local ring search is exact: the distance to every obstacle cell's square, minimised."""
    rng = np.random.default_rng(seed)
    occ = rng.random(shape) < density
    grid = GridMap(occ, resolution=0.25)
    ch = GridChecker(grid)
    h, w = shape
    pts = np.column_stack([rng.uniform(-0.5, w - 0.5, 40), rng.uniform(-0.5, h - 0.5, 40)])
    ys, xs = np.nonzero(occ)
    if xs.size:
        gx = np.maximum(np.abs(pts[:, None, 0] - xs[None]) - 0.5, 0.0)
        gy = np.maximum(np.abs(pts[:, None, 1] - ys[None]) - 0.5, 0.0)
        d = np.hypot(gx, gy).min(axis=1) * 0.25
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


# ------------------------------------------------- the margin, to the whole cell
@settings(max_examples=80, deadline=None)
@given(
    seed=st.integers(0, 10**6),
    resolution=st.sampled_from([0.05, 0.1, 0.5, 1.0]),
    clearance=st.sampled_from([0.0, 0.07, 0.3, 0.5, 0.71, 1.0]),
    corner_cutting=st.booleans(),
)
def test_no_accepted_segment_comes_closer_than_the_clearance(
    seed, resolution, clearance, corner_cutting
):
    """Every segment the checker accepts keeps ``clearance_m`` from every point of every
    obstacle cell (exact segment-to-square distances), at every cell size."""
    from conftest import segment_box_distance

    rng = np.random.default_rng(seed)
    occ = rng.random((14, 16)) < 0.04
    ch = GridChecker(GridMap(occ, resolution), clearance, corner_cutting=corner_cutting)
    centres = np.argwhere(occ)[:, ::-1].astype(float)
    pts = rng.uniform(-0.5, [15.5, 13.5], (120, 2))
    # segments between random points, and grid moves between cell centres
    a, b = pts[:60], pts[60:]
    cells = rng.integers(0, [16, 14], (60, 2)).astype(float)
    step = rng.integers(-1, 2, (60, 2))
    a = np.vstack([a, cells])
    b = np.vstack([b, np.clip(cells + step, 0, [15, 13])])
    free = ch.segments_are_free(a, b)
    for p, q in zip(a[free], b[free], strict=True):
        if centres.size:
            d = segment_box_distance(p, q, centres).min() * resolution
            assert d >= clearance - 1e-9, (p, q, d)


def test_paths_of_every_stage_keep_the_clearance_to_the_cells() -> None:
    """The planners, pruning and the B-spline: the final path keeps the margin to every
    point of every obstacle cell, measured exactly (not to the cells' centres)."""
    from forestnav.maps import forest_map

    grid = forest_map(seed=3)  # the README's example
    for planner in ("astar", "improved", "theta_star", "rrt", "apf"):
        r = plan(grid, (5, 20), (240, 180), planner, clearance_m=0.3, prune="paper", smooth=True)
        assert r.ok, (planner, r.message)
        assert dense_path_free(grid, r.path, 0.3), planner
        # the reported clearance uses the same definition and keeps the margin too
        assert path_metrics(grid, r.path, r)["min_clearance_m"] >= 0.3 - 1e-9


def test_a_legacy_inflated_map_is_trusted_only_for_what_its_rule_kept(tmp_path: Path) -> None:
    """A map inflated from cell centres by an earlier version, without its raw obstacles:
    it is trusted for ``inflation_m - sqrt(2) * resolution`` only."""
    import yaml

    occ = np.zeros((20, 20), bool)
    occ[10, 10] = True
    save_map(GridMap(occ, resolution=0.1).inflate(0.3), tmp_path / "m.yaml")
    doc = yaml.safe_load((tmp_path / "m.yaml").read_text())
    assert doc["inflation_rule"] == "cells"
    assert load_map(tmp_path / "m.yaml").inflation_m == pytest.approx(0.3)
    del doc["inflation_rule"], doc["raw_image"]
    (tmp_path / "m.yaml").write_text(yaml.safe_dump(doc))
    old = load_map(tmp_path / "m.yaml")
    assert old.obstacles is None and old.inflation_m == pytest.approx(0.3 - 2**0.5 * 0.1)
    # a clearance of 0.3 m is then grown on top of it, not assumed
    assert GridChecker(old, 0.3).occupancy.sum() > old.occupancy.sum()
