"""Hostile export requests: absurd numbers, item counts beyond MAVLink's, huge maps to plot."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from forestnav import GridMap
from forestnav.errors import ForestnavError, InvalidParameterError, ResourceLimitError
from forestnav.export import ExportOptions, export_mission
from forestnav.export.mission import LIMITS, MAX_MISSION_ITEMS, mission_item_count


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
    if name in ("waypoint_spacing_m", "max_deviation_m", "vertical_margin_m", "uav_radius_m"):
        assert getattr(ExportOptions(**{name: lo}), name) == lo
    else:
        with pytest.raises(InvalidParameterError):
            ExportOptions(**{name: lo})


def test_a_huge_altitude_is_not_written(tmp_path: Path) -> None:
    grid, path = _line_map()
    with pytest.raises(ForestnavError, match="altitude_m"):
        export_mission(grid, path, [tmp_path / "a.csv"], ExportOptions(altitude_m=1e308))
    assert list(tmp_path.iterdir()) == []


# --------------------------------------------------------------- item count
@pytest.mark.parametrize("spacing", [5e-4, 1e-5, 1e-9])
def test_a_tiny_spacing_is_refused_by_its_range(tmp_path: Path, spacing: float) -> None:
    grid, path = _line_map()
    with pytest.raises(InvalidParameterError, match="waypoint_spacing_m") as info:
        export_mission(grid, path, [tmp_path / "a.csv"], ExportOptions(waypoint_spacing_m=spacing))
    assert info.value.field == "waypoint_spacing_m"
    assert list(tmp_path.iterdir()) == []


def test_more_items_than_mavlink_counts_are_refused_before_densifying(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # 7.4 km of path every 0.1 m: 74,000 waypoints, more than a 16-bit count
    grid = GridMap(np.zeros((3, 74_002), bool), resolution=0.1)
    path = np.array([[0.0, 1.0], [74_001.0, 1.0]])
    import forestnav.export.waypoints as waypoints

    def no_densify(*args: object, **kwargs: object) -> None:
        raise AssertionError("densified before the item count was checked")

    monkeypatch.setattr(waypoints, "densify", no_densify)
    with pytest.raises(ResourceLimitError) as info:
        export_mission(
            grid, path, [tmp_path / "a.csv"], ExportOptions(waypoint_spacing_m=0.1, uav_radius_m=0)
        )
    msg = str(info.value)
    assert "65,535" in msg and "74,004" in msg and "\n" not in msg
    assert info.value.field == "waypoint_spacing_m"
    assert list(tmp_path.iterdir()) == []


def test_item_count_includes_home_takeoff_and_landing() -> None:
    assert mission_item_count(5, ExportOptions()) == 7
    assert mission_item_count(5, ExportOptions(takeoff=False)) == 6
    assert mission_item_count(5, ExportOptions(land=True)) == 8
    assert MAX_MISSION_ITEMS == 2**16 - 1


def test_a_thinned_mission_beyond_the_count_is_refused(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import forestnav.export.mission as mission

    grid, path = _line_map()  # a straight line: two waypoints, four items
    monkeypatch.setattr(mission, "MAX_MISSION_ITEMS", 4)
    point = ExportOptions(uav_radius_m=0)
    export_mission(grid, path, [tmp_path / "ok.csv"], point)
    monkeypatch.setattr(mission, "MAX_MISSION_ITEMS", 3)
    with pytest.raises(ResourceLimitError, match="4 items"):
        export_mission(grid, path, [tmp_path / "a.csv"], point)
    assert [p.name for p in tmp_path.iterdir()] == ["ok.csv"]


def test_the_densified_curve_is_checked_against_the_memory_limit() -> None:
    from forestnav.export.waypoints import thin_waypoints
    from forestnav.limits import set_memory_limit

    grid, path = _line_map()
    set_memory_limit(1 << 16)
    try:
        with pytest.raises(ResourceLimitError, match="waypoint_spacing_m"):
            thin_waypoints(grid, path, waypoint_spacing_m=0.01)
    finally:
        set_memory_limit(None)
