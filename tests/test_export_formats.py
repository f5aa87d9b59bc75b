"""Mission and GIS writers: round trips through pymavlink, JSON and geojson; bad input."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any

import geojson
import numpy as np
import pyproj
import pytest
from numpy.typing import NDArray
from pymavlink import mavwp

from forestnav import GridMap
from forestnav.collision import GridChecker, segments_are_free
from forestnav.errors import ForestnavError, InvalidParameterError
from forestnav.export import ExportOptions, export_mission
from forestnav.export.formats import export_format, mission_data, render_csv, write_exports
from forestnav.export.geo import Georeference
from forestnav.export.waypoints import thin_waypoints

Exported = tuple[GridMap, dict[str, Any], Path]

UTM = "EPSG:32610"
UTM_ORIGIN = (552340.0, 4182110.0)
CLEARANCE = 0.5


def _disc_grid(crs: str | None = UTM, origin: tuple[float, float] = UTM_ORIGIN) -> GridMap:
    yy, xx = np.mgrid[0:60, 0:80]
    occ = (xx - 40) ** 2 + (yy - 30) ** 2 <= 36
    return GridMap(occ, resolution=0.25, origin=origin, crs=crs)


def _curve() -> NDArray[np.float64]:
    """A smooth path that bends over the disc obstacle, clear of it by > 0.5 m."""
    t = np.linspace(math.pi, 0.0, 300)
    arc = np.column_stack([40 + 13 * np.cos(t), 30 - 13 * np.sin(t)])
    lead = np.column_stack([np.linspace(5, 27, 60, endpoint=False), np.full(60, 30.0)])
    tail = np.column_stack([np.linspace(53, 75, 60)[1:], np.full(59, 30.0)])
    return np.vstack([lead, arc, tail])


def _listing(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


def _one_line(exc: BaseException) -> None:
    assert str(exc) and "\n" not in str(exc)


@pytest.fixture()
def exported(tmp_path: Path) -> Exported:
    grid = _disc_grid()
    paths = [tmp_path / n for n in ("m.waypoints", "m.plan", "m.geojson", "m.csv", "m2.txt")]
    opts = ExportOptions(altitude_m=3.5, speed_mps=1.5, acceptance_radius_m=0.4)
    summary = export_mission(
        GridChecker(grid, CLEARANCE), _curve(), paths, opts, metrics={"length_m": 12.5}
    )
    return grid, summary, tmp_path


def _expected_cells(grid: GridMap) -> NDArray[np.float64]:
    return thin_waypoints(GridChecker(grid, CLEARANCE), _curve()).cells


def _nav_waypoints(loader: mavwp.MAVWPLoader) -> list[Any]:
    """The NAV_WAYPOINT items of a loaded mission (home, take-off and landing left out)."""
    return [loader.wp(k) for k in range(1, loader.count()) if loader.wp(k).command == 16]


# ----------------------------------------------------------------- WPL
def test_wpl_loads_in_pymavlink(exported: Exported) -> None:
    grid, summary, folder = exported
    cells = _expected_cells(grid)
    assert summary["waypoints"] == len(cells)
    geo = Georeference.from_crs(UTM)
    lonlat = geo.to_lonlat(grid.cell_to_world(cells))
    for name in ("m.waypoints", "m2.txt"):
        loader = mavwp.MAVWPLoader()
        n = loader.load(str(folder / name))
        # home, take-off, the waypoints
        assert n == len(cells) + 2 == loader.count()
        home = loader.wp(0)
        assert home.current == 1
        assert (home.x, home.y) == pytest.approx((lonlat[0, 1], lonlat[0, 0]), abs=1e-11)
        takeoff = loader.wp(1)
        assert (takeoff.seq, takeoff.command, takeoff.frame, takeoff.current) == (1, 22, 3, 0)
        assert (takeoff.x, takeoff.y, takeoff.z) == (home.x, home.y, 3.5)
        for k in range(2, n):
            w = loader.wp(k)
            assert (w.seq, w.command, w.frame, w.autocontinue, w.current) == (k, 16, 3, 1, 0)
            assert w.x == pytest.approx(lonlat[k - 2, 1], abs=1e-11)
            assert w.y == pytest.approx(lonlat[k - 2, 0], abs=1e-11)
            assert w.z == 3.5
            # each waypoint's own acceptance radius: at most the one asked for
            assert (w.param1, w.param3) == (0.0, 0.0) and 0.0 < w.param2 <= 0.4
            assert 0.0 <= w.param4 < 360.0
    text = (folder / "m.waypoints").read_text()
    assert text.startswith("QGC WPL 110\n")
    lat_field = text.splitlines()[1].split("\t")[8]
    assert len(lat_field.split(".")[1]) >= 8


def test_yaw_faces_along_the_leg(exported: Exported) -> None:
    _, _, folder = exported
    loader = mavwp.MAVWPLoader()
    loader.load(str(folder / "m.waypoints"))
    # the path starts along +X of a UTM map: heading roughly east (grid convergence is small)
    assert loader.wp(2).param4 == pytest.approx(90.0, abs=2.0)
    assert loader.wp(1).param4 == loader.wp(2).param4  # the take-off faces the first leg
    # ... and ends along +X again
    assert loader.wp(loader.count() - 1).param4 == pytest.approx(90.0, abs=2.0)


# ---------------------------------------------------------------- .plan
def test_plan_json_fields(exported: Exported) -> None:
    grid, _, folder = exported
    cells = _expected_cells(grid)
    doc = json.loads((folder / "m.plan").read_text())
    assert doc["fileType"] == "Plan" and doc["version"] == 1
    assert doc["groundStation"] == "QGroundControl"
    assert doc["geoFence"]["version"] == 2 and doc["rallyPoints"]["version"] == 2
    mission = doc["mission"]
    assert mission["version"] == 2 and mission["vehicleType"] == 2
    assert mission["cruiseSpeed"] == 1.5 and mission["hoverSpeed"] == 1.5
    assert isinstance(mission["firmwareType"], int)
    items = mission["items"]
    assert len(items) == len(cells) + 1
    takeoff, items = items[0], items[1:]
    assert (takeoff["command"], takeoff["frame"], takeoff["doJumpId"]) == (22, 3, 1)
    assert takeoff["params"][4:] == items[0]["params"][4:]
    for k, item in enumerate(items, start=2):
        assert item["type"] == "SimpleItem"
        assert (item["command"], item["frame"], item["doJumpId"]) == (16, 3, k)
        assert item["autoContinue"] is True
        assert item["AMSLAltAboveTerrain"] is None
        assert (item["Altitude"], item["AltitudeMode"]) == (3.5, 1)
        hold, acc, pass_r, yaw, lat, lon, alt = item["params"]
        assert (hold, pass_r, alt) == (0.0, 0.0, 3.5) and 0.0 < acc <= 0.4
        assert -90 < lat < 90 and -180 < lon < 180 and 0 <= yaw < 360
    home = mission["plannedHomePosition"]
    assert home[:2] == items[0]["params"][4:6] and len(home) == 3


# -------------------------------------------------------------- GeoJSON
def test_geojson_is_valid_wgs84(exported: Exported) -> None:
    _, summary, folder = exported
    text = (folder / "m.geojson").read_text()
    obj = geojson.loads(text)
    assert obj.is_valid, obj.errors()
    doc = json.loads(text)
    assert doc["type"] == "Feature" and doc["geometry"]["type"] == "LineString"
    coords = np.array(doc["geometry"]["coordinates"])
    assert coords.shape == (summary["waypoints"], 2)
    lon, lat = coords[:, 0], coords[:, 1]
    assert np.all((-123 < lon) & (lon < -122) & (37 < lat) & (lat < 38))  # UTM 10N near 37.8 N
    props = doc["properties"]
    assert props["map_crs"] == UTM
    assert props["metrics"] == {"length_m": 12.5}
    assert props["export"]["waypoints"] == summary["waypoints"]
    assert props["export"]["flight"]["time_s"] == pytest.approx(summary["flight"]["time_s"])
    # a map without ground: every waypoint 3.5 m above take-off
    assert props["altitude_m_above_takeoff"] == [3.5] * summary["waypoints"]
    assert props["height_above_ground_m"] == 3.5 and props["altitude"] is None
    assert props["altitude_mode"].startswith("constant altitude above take-off")


# ------------------------------------------------------------------ CSV
def test_csv_rows_are_the_waypoints(exported: Exported) -> None:
    grid, _, folder = exported
    cells = _expected_cells(grid)
    with open(folder / "m.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == [
        "cell_x", "cell_y", "world_x", "world_y", "lat", "lon", "alt_m", "ground_m", "agl_m"
    ]  # fmt: skip
    assert all(r["ground_m"] == "" and r["agl_m"] == "" for r in rows)  # no ground model
    got = np.array([[float(r["cell_x"]), float(r["cell_y"])] for r in rows])
    np.testing.assert_array_equal(got, cells)
    world = np.array([[float(r["world_x"]), float(r["world_y"])] for r in rows])
    np.testing.assert_array_equal(world, grid.cell_to_world(cells))
    assert all(float(r["alt_m"]) == 3.5 and r["lat"] and r["lon"] for r in rows)


def test_csv_without_georeference_leaves_lat_lon_empty(tmp_path: Path) -> None:
    grid = _disc_grid(crs=None, origin=(0.0, 0.0))
    summary = export_mission(GridChecker(grid, CLEARANCE), _curve(), [tmp_path / "p.csv"])
    assert summary["georeference"] is None
    with open(tmp_path / "p.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == summary["waypoints"]
    assert all(r["lat"] == "" and r["lon"] == "" for r in rows)


# ------------------------------------------------------- back-projection
def test_back_projection_lands_on_the_waypoints(exported: Exported) -> None:
    grid, _, folder = exported
    cells = _expected_cells(grid)
    to_utm = pyproj.Transformer.from_crs("EPSG:4326", UTM, always_xy=True)
    loader = mavwp.MAVWPLoader()
    loader.load(str(folder / "m.waypoints"))
    lat = np.array([w.x for w in _nav_waypoints(loader)])
    lon = np.array([w.y for w in _nav_waypoints(loader)])
    plan = json.loads((folder / "m.plan").read_text())["mission"]["items"]
    plan_ll = np.array([[it["params"][5], it["params"][4]] for it in plan if it["command"] == 16])
    gj = np.array(json.loads((folder / "m.geojson").read_text())["geometry"]["coordinates"])
    for lonlat in (np.column_stack([lon, lat]), plan_ll, gj):
        x, y = to_utm.transform(lonlat[:, 0], lonlat[:, 1])
        back = grid.world_to_cell(np.column_stack([x, y]))
        err_m = np.hypot(*(back - cells).T) * grid.resolution
        assert err_m.max() < 1e-6
        # every exported leg is collision-free with the margin on the grid
        assert segments_are_free(grid.inflate(CLEARANCE), back[:-1], back[1:]).all()
        assert segments_are_free(grid, back[:-1], back[1:]).all()


def test_back_projection_with_geo_origin(tmp_path: Path) -> None:
    grid = _disc_grid(crs=None, origin=(-10.0, -7.5))
    opts = ExportOptions(geo_origin="46.95,7.45,25")
    export_mission(GridChecker(grid, CLEARANCE), _curve(), [tmp_path / "g.waypoints"], opts)
    loader = mavwp.MAVWPLoader()
    loader.load(str(tmp_path / "g.waypoints"))
    lonlat = np.array([[w.y, w.x] for w in _nav_waypoints(loader)])
    # independent inverse: an aeqd CRS at the origin, then the heading rotation by hand
    aeqd = pyproj.CRS.from_proj4("+proj=aeqd +lat_0=46.95 +lon_0=7.45 +datum=WGS84 +units=m")
    east, north = pyproj.Transformer.from_crs("EPSG:4326", aeqd, always_xy=True).transform(
        lonlat[:, 0], lonlat[:, 1]
    )
    h = math.radians(25.0)
    dx = east * math.cos(h) - north * math.sin(h)
    dy = east * math.sin(h) + north * math.cos(h)
    back = grid.world_to_cell(np.column_stack([dx - 10.0, dy - 7.5]))
    cells = _expected_cells(grid)
    assert (np.hypot(*(back - cells).T) * grid.resolution).max() < 1e-6


# ------------------------------------------------------------ bad input
def test_unknown_extension(tmp_path: Path) -> None:
    with pytest.raises(InvalidParameterError) as info:
        export_mission(_disc_grid(), _curve(), [tmp_path / "a.csv", tmp_path / "a.kml"])
    _one_line(info.value)
    for ext in (".waypoints", ".plan", ".geojson", ".csv"):
        assert ext in str(info.value)
    assert _listing(tmp_path) == []
    assert export_format("x.GeoJSON") == "geojson"


@pytest.mark.parametrize("name", ["a.waypoints", "a.txt", "a.plan", "a.geojson"])
def test_no_georeference_refuses_geo_formats(tmp_path: Path, name: str) -> None:
    grid = _disc_grid(crs=None, origin=(0.0, 0.0))
    with pytest.raises(InvalidParameterError) as info:
        export_mission(
            GridChecker(grid, CLEARANCE), _curve(), [tmp_path / "first.csv", tmp_path / name]
        )
    _one_line(info.value)
    assert "--geo-origin" in str(info.value) and "CRS" in str(info.value)
    assert _listing(tmp_path) == []  # not even the CSV named first


def test_bad_crs(tmp_path: Path) -> None:
    grid = _disc_grid(crs="EPSG:123456789")
    with pytest.raises(InvalidParameterError) as info:
        export_mission(grid, _curve(), [tmp_path / "a.plan"])
    _one_line(info.value)
    assert _listing(tmp_path) == []


@pytest.mark.parametrize("alt", [0.0, -2.0, float("nan"), float("inf")])
def test_bad_altitude(tmp_path: Path, alt: float) -> None:
    with pytest.raises(InvalidParameterError) as info:
        export_mission(
            _disc_grid(), _curve(), [tmp_path / "a.waypoints"], ExportOptions(altitude_m=alt)
        )
    _one_line(info.value)
    assert "altitude_m" in str(info.value) and info.value.field == "altitude_m"
    assert _listing(tmp_path) == []


def test_missing_folder_and_duplicates(tmp_path: Path) -> None:
    with pytest.raises(InvalidParameterError, match="does not exist"):
        export_mission(_disc_grid(), _curve(), [tmp_path / "no" / "a.csv"])
    with pytest.raises(InvalidParameterError, match="twice"):
        export_mission(_disc_grid(), _curve(), [tmp_path / "a.csv", tmp_path / "a.csv"])
    assert _listing(tmp_path) == []


def test_path_through_an_obstacle_is_refused(tmp_path: Path) -> None:
    straight = np.column_stack([np.linspace(5, 75, 200), np.full(200, 30.0)])
    with pytest.raises(ForestnavError) as info:
        export_mission(_disc_grid(), straight, [tmp_path / "a.plan"])
    _one_line(info.value)
    assert _listing(tmp_path) == []


def test_existing_file_is_replaced_whole(tmp_path: Path) -> None:
    target = tmp_path / "a.csv"
    target.write_text("old\n")
    grid = _disc_grid()
    data = mission_data(grid, _expected_cells(grid), ExportOptions(altitude_m=2.0))
    write_exports([target], data)
    assert target.read_text() == render_csv(data)
    assert _listing(tmp_path) == ["a.csv"]


def test_a_path_that_leaves_the_margin_is_refused(tmp_path: Path) -> None:
    grid = _disc_grid()
    with pytest.raises(ForestnavError, match="closer than the clearance margin of 2 m"):
        export_mission(GridChecker(grid, 2.0), _curve(), [tmp_path / "a.csv"])
    assert not (tmp_path / "a.csv").exists()


def test_single_waypoint_geojson_is_valid(tmp_path: Path) -> None:
    grid = _disc_grid()
    point = ExportOptions(uav_radius_m=0)
    export_mission(grid, [[5.0, 5.0]], [tmp_path / "p.geojson", tmp_path / "p.waypoints"], point)
    assert geojson.loads((tmp_path / "p.geojson").read_text()).is_valid
    loader = mavwp.MAVWPLoader()
    assert loader.load(str(tmp_path / "p.waypoints")) == 3  # home, take-off, the waypoint


def test_mission_without_takeoff_and_with_landing(tmp_path: Path) -> None:
    grid = _disc_grid()
    cells = _expected_cells(grid)
    opts = ExportOptions(takeoff=False, land=True, uav_radius_m=0)
    summary = export_mission(grid, _curve(), [tmp_path / "l.waypoints", tmp_path / "l.plan"], opts)
    assert (summary["takeoff"], summary["land"]) == (False, True)
    loader = mavwp.MAVWPLoader()
    n = loader.load(str(tmp_path / "l.waypoints"))
    assert n == len(cells) + 2  # home, the waypoints, the landing
    assert [loader.wp(k).command for k in range(1, n)] == [16] * len(cells) + [21]
    land, last = loader.wp(n - 1), loader.wp(n - 2)
    assert (land.x, land.y, land.z, land.frame) == (last.x, last.y, 0.0, 3)
    items = json.loads((tmp_path / "l.plan").read_text())["mission"]["items"]
    assert [it["command"] for it in items] == [16] * len(cells) + [21]
    assert [it["doJumpId"] for it in items] == list(range(1, len(cells) + 2))


def test_a_grid_path_through_an_obstacle_is_refused_and_writes_nothing(tmp_path: Path) -> None:
    """A 2D path whose leg crosses a wall makes no mission: the refusal names the crossing
    (as a 3D path's does), and no file is written."""
    occ = np.zeros((20, 40), bool)
    occ[2:18, 20] = True
    checker = GridChecker(GridMap(occ, resolution=0.2))
    with pytest.raises(ForestnavError, match="crosses an obstacle of the map"):
        export_mission(checker, np.array([[2.0, 10.0], [37.0, 10.0]]), [tmp_path / "m.csv"],
                       ExportOptions(flat_ground=True, uav_radius_m=0.0))  # fmt: skip
    assert not (tmp_path / "m.csv").exists()
