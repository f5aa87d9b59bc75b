"""The nearest free cell that a blocked endpoint's message suggests."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from forestnav import GridMap, PlanningProblem
from forestnav.planning.problem import nearest_free


def brute(occ: np.ndarray, cell: tuple[int, ...]) -> tuple[int, ...] | None:
    free = np.argwhere(~occ)
    if not len(free):
        return None
    d2 = ((free - np.array(cell[::-1])) ** 2).sum(axis=1)
    return tuple(int(v) for v in free[int(np.argmin(d2))][::-1])


@settings(max_examples=150, deadline=None)
@given(
    dims=st.sampled_from([2, 3]),
    size=st.integers(1, 40),
    fill=st.floats(0.5, 1.0),
    seed=st.integers(0, 2**31 - 1),
)
def test_nearest_free_is_the_brute_force_nearest(dims, size, fill, seed):
    rng = np.random.default_rng(seed)
    shape = (size, size) if dims == 2 else (max(1, size // 4), size, size)
    occ = rng.random(shape) < fill
    cell = tuple(int(rng.integers(0, n)) for n in shape[::-1])
    assert nearest_free(occ, cell) == brute(occ, cell)


def test_far_free_cell_beyond_the_first_windows():
    occ = np.ones((300, 300), bool)
    occ[299, 0] = False
    assert nearest_free(occ, (299, 0)) == (0, 299)


def test_blocked_goal_message_names_the_nearest_free_cell():
    occ = np.zeros((10, 10), bool)
    occ[2:8, 2:8] = True
    grid = GridMap(occ, resolution=0.5)
    p = PlanningProblem(grid, (0, 0), (4, 4))
    msg = p.describe_failure(p.check())
    assert msg.endswith("(the nearest free one is 4,1, 1.50 m away)") and "\n" not in msg
