"""Fuzzing ``plan()``: random grids, endpoints, planners and parameters, hostile values too.

Contract: every call returns a :class:`PlanResult` with a status, or raises a
one-line :class:`ForestnavError` (a bad parameter or endpoint); never another
exception, never a hang. Every successful path starts at the start, ends at the
goal, passes the planner's own checker and a dense re-check against the map
inflated by the clearance (points every 0.02 cell along each segment, none in a
blocked cell); a path reported as a pruned or smoothed one is no longer than the
raw search path it came from.

``FORESTNAV_FUZZ_EXAMPLES`` sets the examples per test (default 300);
``FORESTNAV_FUZZ_RANDOM=1`` draws new examples each run (``scripts/fuzz_maps.py
-k plan`` runs it long that way, with the map readers' suite).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from hypothesis import event, given
from hypothesis import strategies as st

from forestnav import GridChecker, GridMap, plan
from forestnav.errors import ForestnavError
from forestnav.geometry import path_length
from forestnav.registry import REGISTRY
from test_fuzz_maps import FUZZ, _no_hang

_HOSTILE: list[Any] = [
    -1,
    0,
    -0.5,
    math.nan,
    math.inf,
    -math.inf,
    1e308,
    2**63,
    2**64 + 1,
    "",
    "abc",
    "1e400",
    None,
    True,
    [1, 2],
]


@st.composite
def grids(draw: st.DrawFn) -> GridMap:
    h = draw(st.integers(1, 40))
    w = draw(st.integers(1, 40))
    density = draw(st.sampled_from([0.0, 0.1, 0.2, 0.3, 0.4, 0.6]))
    seed = draw(st.integers(0, 2**31))
    occ = np.random.default_rng(seed).random((h, w)) < density
    res = draw(st.sampled_from([1.0, 0.2, 0.05]))
    return GridMap(occ, resolution=res)


def _value(draw: st.DrawFn, info: Any) -> Any:
    """A plausible value of a parameter, or (one time in five) a hostile one."""
    if draw(st.integers(0, 9)) == 0:
        return draw(st.sampled_from(_HOSTILE))
    if info.choices is not None:
        return draw(st.sampled_from(list(info.choices)))
    d = info.default
    if isinstance(d, bool):
        return draw(st.booleans())
    if isinstance(d, int):
        lo = int(info.min) if info.min is not None else 0
        return draw(st.integers(lo, max(lo, min(2 * max(d, 1), 5000))))
    if isinstance(d, float) or d is None:
        lo = float(info.min) if info.min is not None else 0.0
        hi = float(info.max) if info.max is not None else max(4.0 * abs(d or 1.0), lo + 1.0)
        return draw(st.floats(lo, min(hi, 1e3), allow_nan=False))
    return d


@st.composite
def queries(draw: st.DrawFn) -> tuple[GridMap, Any, Any, str, dict[str, Any]]:
    grid = draw(grids())
    planner = draw(st.sampled_from(sorted(REGISTRY)))

    free = np.argwhere(~grid.occupancy)

    def endpoint() -> Any:
        kind = draw(st.integers(0, 19))
        if kind == 0:
            return draw(st.sampled_from([(math.nan, 0), (0.5, 1), (-1, 0), (10**12, 0), (1,),
                                         "0,0", (0, 0, 0)]))  # fmt: skip
        if kind <= 3 or not len(free):
            return (draw(st.integers(-2, grid.width + 1)), draw(st.integers(-2, grid.height + 1)))
        y, x = free[draw(st.integers(0, len(free) - 1))]
        return (int(x), int(y))

    start, goal = endpoint(), endpoint()
    infos = {p.name: p for p in REGISTRY[planner].parameters()}
    names = draw(st.lists(st.sampled_from(sorted(infos)), max_size=3, unique=True))
    params = {n: _value(draw, infos[n]) for n in names}
    if "clearance_m" in params and isinstance(params["clearance_m"], float):
        params["clearance_m"] = min(params["clearance_m"], 3 * grid.resolution)
    for cap in ("max_iterations", "max_steps", "max_expansions"):  # keep examples quick
        if isinstance(params.get(cap), int) and params[cap] > 20_000:
            params[cap] = 20_000
    if planner == "rrt":
        params.setdefault("max_iterations", 3000)
    return grid, start, goal, planner, params


def _dense_free(occ: np.ndarray, path: np.ndarray) -> bool:
    """No point of the polyline, every 0.02 cell, is off the map or inside a blocked cell.

    Inside means in the open square: a point on a cell's edge or corner touches
    the cell without entering it (the corner-cutting rule allows that; the strict
    rule's walker refuses it, so this is a necessary condition for both rules).
    """
    h, w = occ.shape
    for a, b in zip(path[:-1], path[1:], strict=True):
        n = max(2, int(math.ceil(math.hypot(*(b - a)) / 0.02)) + 1)
        t = np.linspace(0.0, 1.0, n)[:, None]
        pts = a + t * (b - a)
        q = np.floor(pts + 0.5).astype(np.int64)
        if (pts < -0.5).any() or (pts[:, 0] > w - 0.5).any() or (pts[:, 1] > h - 0.5).any():
            return False
        q = np.clip(q, 0, [w - 1, h - 1])
        inside = (np.abs(pts - q) < 0.5 - 1e-9).all(axis=1)
        if (occ[q[:, 1], q[:, 0]] & inside).any():
            return False
    return True


@FUZZ
@given(queries())
def test_fuzz_plan(q: tuple[GridMap, Any, Any, str, dict[str, Any]]) -> None:
    grid, start, goal, planner, params = q
    with _no_hang():
        try:
            r = plan(grid, start, goal, planner, **params)
        except ForestnavError as exc:
            msg = str(exc)
            assert msg.strip() and "\n" not in msg, repr(msg)
            event(f"refused: {type(exc).__name__}")
            return
    event(f"{planner}: {r.status.value}")
    assert r.message == "" or "\n" not in r.message
    if not r.ok:
        assert len(r.path) == 0
        return
    path = np.asarray(r.path, float)
    assert path.ndim == 2 and path.shape[1] == 2 and np.isfinite(path).all()
    np.testing.assert_allclose(path[0], np.asarray(start, float), atol=1e-9)
    np.testing.assert_allclose(path[-1], np.asarray(goal, float), atol=1e-9)
    clearance = float(r.params.get("clearance_m", 0.0))
    cc = bool(r.params.get("corner_cutting", False))
    checker = GridChecker.for_map(grid, clearance, corner_cutting=cc)
    assert checker.path_is_free(path)
    assert _dense_free(checker.occupancy, path)
    raw = r.stages.get("raw")
    if raw is not None and len(raw):
        assert path_length(r.stages["pruned"]) <= path_length(raw) + 1e-9
