"""A map that was planned on is freed once the caller lets go of it (no cache keeps it)."""

from __future__ import annotations

import gc
import weakref

import numpy as np
import pytest

from forestnav import GridMap, VoxelMap, plan, plan_many
from forestnav.collision import GridChecker
from forestnav.metrics import path_metrics


def _planned_2d() -> weakref.ref:
    occ = np.zeros((30, 30), bool)
    occ[5:25, 15] = True
    g = GridMap(occ, resolution=0.1)
    for planner in ("astar", "improved", "improved_bounded", "theta_star", "rrt", "apf"):
        r = plan(g, (2, 2), (27, 27), planner, clearance_m=0.1)
        assert r.ok, planner
    plan_many(g, np.array([[2, 2], [3, 3]]), np.array([[27, 27], [26, 26]]), "astar")
    ch = GridChecker.for_map(g, 0.1)
    path_metrics(ch, r.path)
    return weakref.ref(g)


def _planned_3d() -> weakref.ref:
    occ = np.zeros((4, 12, 12), bool)
    occ[:3, :, 6] = True
    v = VoxelMap(occ)
    for planner in ("astar", "improved", "theta_star"):
        assert plan(v, (0, 2, 0), (11, 2, 0), planner).ok, planner
    return weakref.ref(v)


@pytest.mark.parametrize("planned", [_planned_2d, _planned_3d], ids=["grid", "voxel"])
def test_a_map_planned_on_is_freed(planned):
    ref = planned()
    gc.collect()
    assert ref() is None, [type(r).__name__ for r in gc.get_referrers(ref())][:8]


def test_a_map_sent_or_copied_carries_no_checkers():
    """The checkers a map keeps are a cache: pickling (a map sent to a Dask worker) and
    copying leave them behind, and the copy gets checkers of its own."""
    import copy
    import pickle

    g = GridMap(np.zeros((200, 200), bool))
    bare = len(pickle.dumps(g))
    ch = GridChecker.for_map(g, 0.3)
    ch.components()
    plan(g, (0, 0), (10, 10))
    assert len(pickle.dumps(g)) == bare
    for other in (pickle.loads(pickle.dumps(g)), copy.copy(g), copy.deepcopy(g)):
        assert (other.occupancy == g.occupancy).all()
        assert GridChecker.for_map(other, 0.3) is not ch
        assert plan(other, (0, 0), (10, 10)).ok
    v = VoxelMap(np.zeros((3, 8, 8), bool))
    bare = len(pickle.dumps(v))
    plan(v, (0, 0, 0), (7, 7, 2))
    assert len(pickle.dumps(v)) == bare


def test_a_ground_raster_pickles_without_its_cached_arrays():
    import pickle

    from forestnav.maps.terrain import GroundRaster

    g = GroundRaster(np.arange(400.0).reshape(20, 20), 1.0, (0.0, 0.0))
    bare = len(pickle.dumps(g))
    assert g.bottom_up[0, 0] == 380.0 and g._gap_bottom_up.shape == (20, 20)
    assert len(pickle.dumps(g)) == bare
    back = pickle.loads(pickle.dumps(g))
    assert (back.bottom_up == g.bottom_up).all() and (back.elevation == g.elevation).all()
