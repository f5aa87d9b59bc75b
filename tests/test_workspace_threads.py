"""Searches on one checker from many threads share its workspace pool safely."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np

from forestnav import GridChecker, plan
from forestnav.maps import random_map
from forestnav.planning import workspace as W


def test_threads_planning_on_one_checker_get_the_serial_answers():
    grid = random_map(96, ratio=0.25, seed=3).grid
    ch = GridChecker(grid)
    free = np.argwhere(~ch.occupancy)[:, ::-1]
    rng = np.random.default_rng(0)
    pairs = [(tuple(map(int, free[i])), tuple(map(int, free[j])))
             for i, j in rng.integers(0, len(free), (400, 2))]  # fmt: skip
    serial = [plan(ch, a, b, "astar") for a, b in pairs]
    with ThreadPoolExecutor(8) as pool:  # the kernels release the GIL: searches overlap
        threaded = list(pool.map(lambda ab: plan(ch, ab[0], ab[1], "astar"), pairs))
    for s, t in zip(serial, threaded, strict=True):
        assert s.status == t.status and s.stats.expanded == t.stats.expanded
        assert s.path.shape == t.path.shape and (s.path == t.path).all()
    # every workspace came back to the pool, none was handed out twice at once
    pool = W._POOLS[ch]
    assert 1 <= len(pool) <= 8 and len({id(w) for w in pool}) == len(pool)
    # and each is reset: a fresh search sees the template's values
    template = W.template(ch)
    assert all(np.array_equal(w.g, template) for w in pool)
