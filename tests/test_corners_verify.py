"""Where the vehicle really flies: corner cuts, the flight verification, the vehicle's margin.

The oracles are independent of the package: exact segment-to-square distances
(``conftest.segment_box_distance``), missions read back by pymavlink, corner
triangles rebuilt from the written ``param2``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pyproj
import pytest
from pymavlink import mavwp

from forestnav import GridChecker, GridMap, plan, save_map
from forestnav.cli import main
from forestnav.collision.triangle import triangle_free
from forestnav.errors import ForestnavError
from forestnav.export import export_mission
from forestnav.export.altitude import altitude_mode
from forestnav.export.corners import plan_corners
from forestnav.export.mission import build_mission, corners_2d
from forestnav.export.options import ExportOptions
from forestnav.maps import forest_map

from conftest import segment_box_distance

ORIGIN = "47.0,8.0"


def triangle_box_distance(tri: np.ndarray, centres: np.ndarray) -> float:
    """Exact smallest distance from a closed triangle to closed unit squares (2D)."""
    a, b, c = tri
    d = min(float(segment_box_distance(p, q, centres).min()) for p, q in ((a, b), (b, c), (c, a)))

    def side(u, v, p):
        return (v[0] - u[0]) * (p[:, 1] - u[1]) - (v[1] - u[1]) * (p[:, 0] - u[0])

    s1, s2, s3 = side(a, b, centres), side(b, c, centres), side(c, a, centres)
    inside = ((s1 >= 0) & (s2 >= 0) & (s3 >= 0)) | ((s1 <= 0) & (s2 <= 0) & (s3 <= 0))
    return 0.0 if inside.any() else d


def corner_triangle(wps: np.ndarray, k: int, r: float) -> np.ndarray:
    a, w, b = wps[k - 1], wps[k], wps[k + 1]
    r = min(r, np.hypot(*(a - w)) / 2, np.hypot(*(b - w)) / 2)
    return np.stack([w, w + (a - w) * r / np.hypot(*(a - w)), w + (b - w) * r / np.hypot(*(b - w))])


def read_back(path: Path, grid: GridMap, geo_origin: str = ORIGIN) -> tuple[np.ndarray, list]:
    """The NAV_WAYPOINT items of a WPL file, their positions in the map's cells."""
    from forestnav.export.geo import georeference_for

    loader = mavwp.MAVWPLoader()
    n = loader.load(str(path))
    items = [loader.wp(k) for k in range(1, n) if loader.wp(k).command == 16]
    geo = georeference_for(grid, None if grid.crs else geo_origin)
    world = geo.to_world([[w.y, w.x] for w in items])
    return grid.world_to_cell(world), items


# --------------------------------------------------------------- the corners
def test_each_corner_gets_the_largest_radius_whose_cut_keeps_the_clearance() -> None:
    # an L around one trunk cell inside the corner, 0.1 m cells
    occ = np.zeros((24, 24), bool)
    occ[15, 15] = True
    grid = GridMap(occ, resolution=0.1)
    ch = GridChecker(grid, 0.1)
    wps = np.array([[2.0, 18.0], [18.0, 18.0], [18.0, 2.0]])  # legs 0.15 m from the trunk
    assert ch.path_is_free(wps)
    mode = altitude_mode(grid, ExportOptions())
    corners = corners_2d(ch, wps, mode, ExportOptions(acceptance_radius_m=1.0))
    r = corners.acceptance_m[1] / grid.resolution
    assert 0.05 / 0.1 <= r < 1.0 / 0.1 and corners.reduced == 1
    trunk = np.array([[15.0, 15.0]])
    # the triangle written keeps the clearance (exactly measured), and a slightly larger
    # one touches a cell of the margin (which keeps whole cells clear)
    assert triangle_box_distance(corner_triangle(wps, 1, r), trunk) * 0.1 >= 0.1 - 1e-9
    bigger = corner_triangle(wps, 1, r * 1.01)
    assert not triangle_free(ch.occupancy, *bigger.ravel(), True)
    # the ends keep the radius asked for (capped at half their leg), with no hold
    assert corners.acceptance_m[0] == pytest.approx(0.8) and not corners.hold_s.any()


def test_a_px4_corner_without_room_is_refused_naming_the_waypoint() -> None:
    wps = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]])
    with pytest.raises(ForestnavError, match=r"corner at waypoint 2 .* 0.05 m"):
        plan_corners(wps, lambda k, r: False, unit_m=1.0, acceptance_radius_m=0.5)
    ok = plan_corners(wps, lambda k, r: r <= 0.3, unit_m=1.0, acceptance_radius_m=0.5)
    assert ok.acceptance_m[1] == pytest.approx(0.3, abs=1e-3) and ok.reduced == 1


def test_a_corner_between_short_legs_is_counted_and_warned_below_the_floor() -> None:
    # legs of 6 cm around waypoint 3: half of a leg, 3 cm, is all its corner can have
    wps = np.array([[0.0, 0.0], [1.0, 0.0], [1.06, 0.0], [1.06, 1.0]])
    c = plan_corners(wps, lambda k, r: True, unit_m=1.0, acceptance_radius_m=0.5)
    assert c.acceptance_m[2] == pytest.approx(0.03) and c.acceptance_m[1] == pytest.approx(0.03)
    assert c.below_floor == 2 and c.summary()["corners_below_floor"] == 2
    (line,) = c.warnings()
    assert line.startswith("2 corners get an acceptance radius below the 0.05 m floor (smallest")
    roomy = plan_corners(wps * 10, lambda k, r: True, unit_m=1.0, acceptance_radius_m=0.5)
    assert roomy.below_floor == 0 and roomy.warnings() == []


def test_ardupilot_stops_where_its_blend_is_not_clear() -> None:
    wps = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [20.0, 10.0]])
    # at 3 m/s and WPNAV_ACCEL 2.5 the blend starts 1.8 m before a corner
    c = plan_corners(
        wps,
        lambda k, r: k == 2 or r <= 1.0,
        unit_m=1.0,
        acceptance_radius_m=0.5,
        autopilot="ardupilot",
        speed_mps=3.0,
    )
    assert c.hold_s.tolist() == [0.0, 1.0, 0.0, 0.0] and c.held == 1
    assert c.cut_m[1] == 0.0 and c.cut_m[2] == pytest.approx(1.8)


@pytest.mark.parametrize("radius", [0.5, 1.0, 2.0])
def test_written_radii_keep_the_clearance_on_the_readme_forest_map(tmp_path, radius) -> None:
    """The README's forest map at clearance 0.3 m: every corner rebuilt from the param2
    that pymavlink reads back keeps 0.3 m from every obstacle cell (the issue found the
    chord 0.204 m from a trunk at 1 m and 0.072 m at 2 m before)."""
    grid = forest_map(seed=3)
    r = plan(grid, (5, 20), (240, 180), "improved", clearance_m=0.3)
    ch = GridChecker.for_map(grid, 0.3)
    opts = ExportOptions(acceptance_radius_m=radius, geo_origin=ORIGIN)
    export_mission(ch, r.path, [tmp_path / "m.waypoints"], opts)
    cells, items = read_back(tmp_path / "m.waypoints", grid)
    obstacles = np.argwhere(grid.raw_occupancy)[:, ::-1].astype(float)
    for a, b in zip(cells[:-1], cells[1:], strict=True):
        assert segment_box_distance(a, b, obstacles).min() * 0.2 >= 0.3 - 1e-6
    for k in range(1, len(cells) - 1):
        tri = corner_triangle(cells, k, items[k].param2 / grid.resolution)
        assert triangle_box_distance(tri, obstacles) * 0.2 >= 0.3 - 1e-6, k
        assert 0.05 - 1e-6 <= items[k].param2 <= radius + 1e-6


# ------------------------------------------------------------ verification
def _flat_map(tmp_path: Path) -> Path:
    occ = np.zeros((60, 80), bool)
    occ[28:32, 38:42] = True  # a trunk 0.4 m across in the middle, 0.1 m cells
    save_map(GridMap(occ, resolution=0.1, crs="EPSG:32632", origin=(500000.0, 5200000.0)),
             tmp_path / "flat.yaml")  # fmt: skip
    return tmp_path / "flat.yaml"


def _wpl(path: Path, points: list[tuple[float, float]], radius: float, alt: float = 2.0) -> None:
    """A QGC WPL mission through world points of EPSG:32632, as a ground station writes it."""
    tr = pyproj.Transformer.from_crs("EPSG:32632", "EPSG:4326", always_xy=True)
    lonlat = [tr.transform(x, y) for x, y in points]
    home = f"{lonlat[0][1]:.10f}\t{lonlat[0][0]:.10f}"
    rows = ["QGC WPL 110", f"0\t1\t0\t16\t0\t0\t0\t0\t{home}\t0\t1"]
    for k, (lon, lat) in enumerate(lonlat, start=1):
        rows.append(f"{k}\t0\t3\t16\t0\t{radius}\t0\t0\t{lat:.10f}\t{lon:.10f}\t{alt}\t1")
    path.write_text("\n".join(rows) + "\n")


def _world(cell: tuple[float, float]) -> tuple[float, float]:
    x, y = cell
    return 500000.0 + (x + 0.5) * 0.1, 5200000.0 + (60 - 0.5 - y) * 0.1


def test_verify_refuses_a_leg_through_a_trunk_and_a_corner_cut(tmp_path, capsys) -> None:
    m = _flat_map(tmp_path)
    mission = tmp_path / "qgc.waypoints"
    # straight through the trunk
    _wpl(mission, [_world((5, 30)), _world((75, 30))], 0.5)
    assert main(["verify", str(mission), "--map", str(m), "--clearance", "0.3"]) == 1
    err = capsys.readouterr().err
    assert "leg 1" in err and "closer than the clearance 0.3 m" in err
    # legs that pass 0.5 m beside it, but a corner whose 2 m cut crosses it
    pts = [_world((5, 45)), _world((45, 45)), _world((45, 5))]
    _wpl(mission, pts, 2.0)
    assert main(["verify", str(mission), "--map", str(m), "--clearance", "0.3"]) == 1
    err = capsys.readouterr().err
    assert "corner at item 2" in err and "leg" not in err.split("corner")[0]
    # the same corner with a radius that keeps it clear passes
    _wpl(mission, pts, 0.2)
    assert main(["verify", str(mission), "--map", str(m), "--clearance", "0.3"]) == 0
    # param2 = 0 means the autopilot's own radius (PX4 multicopter: 2 m)
    _wpl(mission, pts, 0.0)
    assert main(["verify", str(mission), "--map", str(m), "--clearance", "0.3"]) == 1
    capsys.readouterr()
    assert main(["verify", str(mission), "--map", str(m), "--clearance", "0.3",
                 "--default-acceptance-radius", "0.2"]) == 0  # fmt: skip


def test_verify_json_plot_and_returns(tmp_path, capsys) -> None:
    m = _flat_map(tmp_path)
    mission = tmp_path / "m.waypoints"
    _wpl(mission, [_world((5, 45)), _world((75, 45))], 0.5)
    # a cloud whose band holds a return 0.2 m beside the leg that the map does not have
    cloud = tmp_path / "c.xyz"
    x, y = _world((40, 43))
    cloud.write_text(f"{x} {y} 2.0\n{x + 5} {y} 0.2\n")
    argv = ["verify", str(mission), "--map", str(m), "--clearance", "0.3", "--height-band", "1:3"]
    assert main([*argv, "--json", "--plot", str(tmp_path / "v.png")]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["summary"]["ok"] and len(doc["legs"]) == 1
    assert doc["legs"][0]["clearance_cells_m"] == pytest.approx(1.35, abs=1e-4)  # to its square
    assert (tmp_path / "v.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main([*argv, "--cloud", str(cloud)]) == 1
    out, err = capsys.readouterr()
    assert "0.200 m from a return of the cloud in the band" in err
    assert "1 returns of the cloud in the band 1..3 m" in out


def test_verify_refuses_a_mission_that_leaves_the_band(tmp_path, capsys) -> None:
    m = _flat_map(tmp_path)
    mission = tmp_path / "m.waypoints"
    _wpl(mission, [_world((5, 45)), _world((75, 45))], 0.5, alt=2.8)
    argv = ["verify", str(mission), "--map", str(m), "--clearance", "0.3", "--height-band", "1:3"]
    assert main(argv) == 1
    assert "outside 1.5..2.5 m" in capsys.readouterr().err
    assert main([*argv, "--vertical-margin", "0.1"]) == 0


@pytest.mark.parametrize("bad", ["nonsense\n", "QGC WPL 110\n0\t1\t0\n"])
def test_verify_bad_files_are_one_line(tmp_path, capsys, bad) -> None:
    m = _flat_map(tmp_path)
    (tmp_path / "x.waypoints").write_text(bad)
    assert main(["verify", str(tmp_path / "x.waypoints"), "--map", str(m)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("forestnav verify: error:")


def _edited(mission: Path, item: int, field: int, value: str) -> None:
    """``mission`` (a WPL file) with field ``field`` of item ``item`` set to ``value``."""
    rows = [r.split("\t") for r in mission.read_text().splitlines()]
    rows[item + 1][field] = value
    mission.write_text("\n".join("\t".join(r) for r in rows) + "\n")


@pytest.mark.parametrize(
    ("item", "field", "value", "needle"),
    [
        (2, 8, "nan", "item 2 (NAV_WAYPOINT) has no valid latitude and longitude (nan,"),
        (2, 9, "inf", "item 2 (NAV_WAYPOINT) has no valid latitude and longitude"),
        (2, 8, "0", "item 2 (NAV_WAYPOINT) has no valid latitude and longitude (0.0, 0.0)"),
        (2, 8, "91", "item 2 (NAV_WAYPOINT) has no valid latitude and longitude (91.0,"),
        (2, 10, "nan", "item 2 has no altitude (nan)"),
        (0, 8, "nan", "the home position has no valid latitude and longitude"),
    ],
)
def test_verify_refuses_an_item_without_a_position_or_altitude(
    tmp_path, capsys, item, field, value, needle
) -> None:
    """A waypoint's NaN, infinite, out-of-range or (0, 0) position and a NaN altitude are
    refused in one line: dropping the item would verify another flight than the file's."""
    m = _flat_map(tmp_path)
    mission = tmp_path / "m.waypoints"
    _wpl(mission, [_world((5, 45)), _world((40, 45)), _world((75, 45))], 0.5)
    assert main(["verify", str(mission), "--map", str(m), "--clearance", "0.3"]) == 0
    capsys.readouterr()
    if value == "0":
        _edited(mission, item, 9, "0")
    _edited(mission, item, field, value)
    assert main(["verify", str(mission), "--map", str(m), "--clearance", "0.3"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and needle in err, err


@pytest.mark.parametrize(
    ("flag", "value", "needle"),
    [
        ("--clearance", "nan", "--clearance must be a finite number >= 0 metres, got nan"),
        ("--vertical-margin", "nan", "--vertical-margin must be finite, got nan"),
        ("--vertical-margin", "-1", "--vertical-margin must be in [0, 10] m"),
        ("--max-ground-gap", "nan", "--max-ground-gap must be finite, got nan"),
        ("--wpnav-accel", "nan", "--wpnav-accel must be finite, got nan"),
        ("--default-acceptance-radius", "nan", "--default-acceptance-radius must be in (0, 100]"),
        ("--uav-radius", "inf", "--uav-radius must be finite"),
        ("--height-band", "nan:3", "--height-band must be two finite numbers LO < HI, got nan:3"),
    ],
)
def test_verify_refuses_numbers_a_verdict_cannot_use(tmp_path, capsys, flag, value, needle) -> None:
    """A NaN margin, clearance or radius would pass every comparison of the verdict: each
    is a one-line refusal in the command's spelling, before the mission is read."""
    m = _flat_map(tmp_path)
    mission = tmp_path / "m.waypoints"
    _wpl(mission, [_world((5, 45)), _world((75, 45))], 0.5)
    assert main(["verify", str(mission), "--map", str(m), f"{flag}={value}"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and needle in err, err


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("{nonsense", "not a QGroundControl .plan mission: it is not JSON"),
        ('{"a": 1}', 'it has no "mission" with "items"'),
        ("[]", 'it has no "mission" with "items"'),
        ('{"mission": {"items": []}}', "its plannedHomePosition is not [latitude, longitude"),
        (
            '{"mission": {"items": [{"type": "SimpleItem"}], "plannedHomePosition": [47, 8, 0]}}',
            "item 1 is not a simple item with a frame, a command and 7 params",
        ),
        (
            '{"mission": {"items": [{"type": "SimpleItem", "frame": 3, "command": 16, "params": '
            '[0, 0, 0, 0, NaN, 8.0, 2]}], "plannedHomePosition": [47, 8, 0]}}',
            "item 1 (NAV_WAYPOINT) has no valid latitude and longitude (nan, 8.0)",
        ),
    ],
)
def test_verify_bad_plan_files_say_what_is_wrong(tmp_path, capsys, text, needle) -> None:
    m = _flat_map(tmp_path)
    (tmp_path / "x.plan").write_text(text)
    assert main(["verify", str(tmp_path / "x.plan"), "--map", str(m)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and needle in err, err


# --------------------------------------------------------- the vehicle's margin
def test_an_export_without_a_clearance_keeps_the_vehicle_and_its_margin(tmp_path, capsys):
    m = _flat_map(tmp_path)
    argv = ["plan", str(m), "--start", "5,45", "--goal", "75,10", "--planner", "improved",
            "--export", str(tmp_path / "m.waypoints")]  # fmt: skip
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "keeps 0.55 m from the obstacles" in out and "safety    every leg" in out
    assert main(["verify", str(tmp_path / "m.waypoints"), "--map", str(m)]) == 0
    capsys.readouterr()
    assert main([*argv, "--set", "clearance_m=0.1"]) == 2
    err = capsys.readouterr().err
    assert "less than the vehicle's radius of 0.25 m (--uav-radius)" in err
    assert "or give the real --uav-radius" in err and "uav_radius_m" not in err
    assert main([*argv, "--set", "clearance_m=0.2", "--uav-radius", "0.2"]) == 0
    assert "warning   the clearance of 0.2 m leaves no margin" in capsys.readouterr().out


def test_build_mission_refuses_a_clearance_below_the_radius() -> None:
    grid = forest_map(seed=3)
    r = plan(grid, (5, 20), (240, 180), "astar")
    with pytest.raises(ForestnavError, match="less than the vehicle's radius"):
        build_mission(GridChecker.for_map(grid), r.path, ExportOptions())
    # the caller who says the vehicle is a point gets the mission, and a warning
    ok = build_mission(GridChecker.for_map(grid), r.path, ExportOptions(uav_radius_m=0))
    assert ok.summary["warnings"] and math.isfinite(ok.summary["safety"]["min_clearance_cells_m"])


def test_the_export_is_refused_when_its_corners_would_cut_a_trunk(monkeypatch) -> None:
    """The flight verification is the export's last check: corners written wider than their
    triangles allow (a broken corner stage, simulated here) are refused before any file."""
    import forestnav.export.mission as mission
    from forestnav.export.corners import Corners

    grid = forest_map(seed=3)
    r = plan(grid, (5, 20), (240, 180), "improved", clearance_m=0.3)
    ch = GridChecker.for_map(grid, 0.3)

    def too_wide(checker, cells, mode, opts):
        m = len(cells)
        wide = np.full(m, 5.0)
        return Corners(wide, np.zeros(m), wide, 5.0, 0.05, "px4", 0, 0)

    monkeypatch.setattr(mission, "corners_2d", too_wide)
    with pytest.raises(ForestnavError, match=r"flight verification refused .* corner at item"):
        build_mission(ch, r.path, ExportOptions(acceptance_radius_m=5.0))


@pytest.mark.parametrize(
    "bad",
    [
        {"margin_m": math.nan},
        {"clearance_m": math.nan},
        {"max_ground_gap_m": -1.0},
        {"default_acceptance_m": math.inf},
        {"band_m": (math.nan, 3.0)},
    ],
)
def test_verify_flight_refuses_a_bound_that_cannot_be_compared(bad) -> None:
    from forestnav.errors import InvalidParameterError
    from forestnav.export.verify import FlightPlan, verify_flight

    grid = GridMap(np.zeros((10, 10), bool))
    plan = FlightPlan(np.array([[1.0, 1.0], [8.0, 8.0]]), np.array([2.0, 2.0]), "height",
                      np.full(2, 0.5), np.zeros(2), np.array([1, 2]))  # fmt: skip
    assert verify_flight(grid, plan, clearance_m=0.1, band_m=(1.0, 3.0)).ok
    with pytest.raises(InvalidParameterError, match="must be"):
        verify_flight(grid, plan, **{"clearance_m": 0.1, "band_m": (1.0, 3.0), **bad})
