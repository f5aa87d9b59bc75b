"""The fast constructor of a search's result builds what the frozen classes build."""

from __future__ import annotations

import dataclasses

import numpy as np

from forestnav.planning.problem import Status
from forestnav.planning.result import PlanResult, SearchStats, searched


def test_searched_is_the_dataclasses_own_result_field_for_field():
    path = np.array([[0.0, 0.0], [1.0, 1.0]])
    world = path * 0.1
    fast = searched("astar", path, world, 4, 9, 0.25, 1.5, {"planner": "astar"})
    slow = PlanResult(
        Status.SUCCESS, "astar", path, world, SearchStats(4, 9, 4, 0.25, 1.5, {"search": 0.25}),
        {"planner": "astar"},
    )  # fmt: skip
    # every field set, and to the same value (a field added to either class fails here)
    assert set(fast.__dict__) == {f.name for f in dataclasses.fields(PlanResult)}
    assert set(fast.stats.__dict__) == {f.name for f in dataclasses.fields(SearchStats)}
    assert fast.stats == slow.stats
    for f in dataclasses.fields(PlanResult):
        a, b = getattr(fast, f.name), getattr(slow, f.name)
        assert (a == b).all() if isinstance(a, np.ndarray) else a == b, f.name
    assert fast.ok and dataclasses.replace(fast, planner="x").path is path
    # still frozen, and its dicts its own
    try:
        fast.planner = "y"  # type: ignore[misc]
    except dataclasses.FrozenInstanceError:
        pass
    else:
        raise AssertionError("the fast result is not frozen")
    other = searched("astar", path, world, 4, 9, 0.25, 1.5, {})
    assert other.stages is not fast.stages and other.flags is not fast.flags
