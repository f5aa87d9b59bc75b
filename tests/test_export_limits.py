"""Hostile export requests: absurd numbers, item counts beyond MAVLink's, huge maps to plot."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from forestnav import GridMap
from forestnav.errors import ForestnavError, InvalidParameterError
from forestnav.export import ExportOptions, export_mission
from forestnav.export.mission import LIMITS


def _line_map() -> tuple[GridMap, np.ndarray]:
    grid = GridMap(np.zeros((20, 400), bool), resolution=0.25)
    return grid, np.array([[2.0, 10.0], [397.0, 10.0]])


# ------------------------------------------------------------------ ranges
@pytest.mark.parametrize("name", sorted(LIMITS))
@pytest.mark.parametrize("value", [1e308, -1.0, float("inf"), float("nan")])
def test_every_export_number_is_bounded(name: str, value: float) -> None:
    with pytest.raises(InvalidParameterError) as info:
        ExportOptions(**{name: value})
    assert info.value.field == name and name in str(info.value)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("name", sorted(LIMITS))
def test_the_bounds_themselves_are_accepted(name: str) -> None:
    lo, hi, _ = LIMITS[name]
    assert getattr(ExportOptions(**{name: hi}), name) == hi
    if name in ("waypoint_spacing_m", "max_deviation_m"):
        assert getattr(ExportOptions(**{name: lo}), name) == lo
    else:
        with pytest.raises(InvalidParameterError):
            ExportOptions(**{name: lo})


def test_a_huge_altitude_is_not_written(tmp_path: Path) -> None:
    grid, path = _line_map()
    with pytest.raises(ForestnavError, match="altitude_m"):
        export_mission(grid, path, [tmp_path / "a.csv"], ExportOptions(altitude_m=1e308))
    assert list(tmp_path.iterdir()) == []
