"""Missions from 3D paths: altitudes from the planned heights and the ground, the flight verified.

Oracles independent of the code under test: analytic grounds (a tilted plane,
a tent-shaped ridge whose kinks sit on the ground cells' centres, so the
bilinear model is exact), the files read back by pymavlink and by the
QGroundControl loader's checks (``qgc.py``), positions projected back by pyproj.
"""

from __future__ import annotations

import csv
import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pyproj
import pytest
from numpy.typing import NDArray
from pymavlink import mavwp

import forestnav.export.mission as m3
import forestnav.export.verify as verify
import forestnav.export.waypoints as waypoints
from forestnav.cli import main
from forestnav.collision.voxel import VoxelChecker
from forestnav.errors import ForestnavError, ResourceLimitError
from forestnav.export.formats import write_exports
from forestnav.export.geo import Georeference
from forestnav.export.options import ExportOptions
from forestnav.maps import VoxelMap, save_voxel_map
from forestnav.maps.terrain import GroundRaster, read_esri_ascii

from conftest import point_box_distance, require_data
from qgc import load_plan

UTM = "EPSG:32617"
OX, OY = 500_000.0, 4_500_000.0
RES = 0.5
NZ, NY, NX = 8, 10, 40  # layers 0.5..4.5 m above ground
#: a point vehicle and no vertical margin: these tests are about the altitudes and the
#: voxel checks; the margins have their own tests (test_corners_verify.py)
POINT = {"uav_radius_m": 0.0, "vertical_margin_m": 0.0}
POINT_FLAGS = ("--uav-radius", "0", "--vertical-margin", "0")

Ground = Callable[[NDArray[np.float64], NDArray[np.float64]], NDArray[np.float64]]


def plane(x: NDArray[np.float64], y: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.asarray(100.0 + 0.1 * (x - OX) + 0.05 * (y - OY))


def ridge(x: NDArray[np.float64], y: NDArray[np.float64]) -> NDArray[np.float64]:
    """Flat at 50 m with a 2.5 m tent across X = OX + 10.25 (kinks on cell centres)."""
    return np.asarray(50.0 + np.maximum(0.0, 2.5 - 2.5 * np.abs(x - (OX + 10.25))) + 0 * y)


def narrow_ridge(x: NDArray[np.float64], y: NDArray[np.float64]) -> NDArray[np.float64]:
    """Flat at 50 m with a 2.5 m tent one cell wide on each side of X = OX + 10.25."""
    return np.asarray(50.0 + np.maximum(0.0, 2.5 - 5.0 * np.abs(x - (OX + 10.25))) + 0 * y)


def valley(x: NDArray[np.float64], y: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.asarray(2 * 50.0 - ridge(x, y))


def vmap_with(
    ground: Ground | None, occ: NDArray[np.bool_] | None = None, crs: str | None = UTM
) -> VoxelMap:
    """A 40 x 10 x 8 map of 0.5 m voxels over ``ground`` (a raster one cell wider each side)."""
    occ = np.zeros((NZ, NY, NX), bool) if occ is None else occ
    raster = None
    if ground is not None:
        rows, cols = NY + 2, NX + 2
        xs = OX - RES + (np.arange(cols) + 0.5) * RES
        ys = OY - RES + (rows - 0.5 - np.arange(rows)) * RES
        gx, gy = np.meshgrid(xs, ys)
        raster = GroundRaster(
            ground(gx, gy), RES, (OX - RES, OY - RES), crs=crs, vertical_datum="EPSG:5703"
        )
    return VoxelMap(occ, RES, (OX, OY, 0.5), crs, {"height_band_m": (0.5, 4.5)}, ground=raster)


def hag(z: NDArray[np.float64] | float) -> NDArray[np.float64]:
    """Height above ground of the centre of layer ``z``."""
    return np.asarray(0.5 + (np.asarray(z, dtype=np.float64) + 0.5) * RES)


def flown_heights(
    ground: Ground, world: NDArray[np.float64], alt: NDArray[np.float64], n: int = 400
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Height above the analytic ground along the straight altitude lines of a mission."""
    g0 = float(ground(world[:1, 0], world[:1, 1])[0])
    xy_all, h_all = [], []
    for k in range(len(world) - 1):
        t = np.linspace(0.0, 1.0, n)
        xy = world[k] + t[:, None] * (world[k + 1] - world[k])
        a = alt[k] + t * (alt[k + 1] - alt[k])
        xy_all.append(xy)
        h_all.append(a + g0 - ground(xy[:, 0], xy[:, 1]))
    return np.concatenate(xy_all), np.concatenate(h_all)


# ------------------------------------------------------------ altitudes
def test_altitudes_on_a_tilted_plane_are_exact(tmp_path: Path) -> None:
    vm = vmap_with(plane)
    ch = VoxelChecker.for_map(vm)
    path = np.array([[2, 5, 2], [20, 5, 4], [37, 3, 3]], float)
    geo = Georeference.from_crs(UTM)
    mission = m3.build_mission(ch, path, ExportOptions(**POINT), georeference=geo)
    data = mission.data
    assert mission.summary["waypoints"] == 3  # the corners: straight legs are the path
    np.testing.assert_allclose(data.heights_m, hag(path[:, 2]), atol=1e-12)
    g = plane(data.world[:, 0], data.world[:, 1])
    np.testing.assert_allclose(data.altitude_m, hag(path[:, 2]) + g - g[0], atol=1e-9)
    assert data.frame == 3 and data.home_amsl_m == pytest.approx(g[0], abs=1e-9)
    # over a plane the ground is its own chord: the flight is the planned legs
    alt = mission.summary["altitude"]
    assert alt["legs_split_for_ground"] == 0
    assert alt["min_height_above_ground_m"] == pytest.approx(hag(2), abs=1e-9)
    assert alt["max_height_above_ground_m"] == pytest.approx(hag(4), abs=1e-9)
    rises = np.diff(data.altitude_m)
    assert mission.summary["flight"]["ascent_m"] == pytest.approx(rises[rises > 0].sum())

    files = [tmp_path / n for n in ("m.waypoints", "m.plan", "m.geojson", "m.csv")]
    write_exports(files, data)
    to_world = pyproj.Transformer.from_crs("EPSG:4326", UTM, always_xy=True)
    loader = mavwp.MAVWPLoader()
    assert loader.load(str(files[0])) == 1 + 1 + 3  # home, take-off, waypoints
    home = loader.wp(0)
    assert home.frame == 0 and home.z == pytest.approx(g[0], abs=1e-6)
    takeoff = loader.wp(1)
    assert (takeoff.command, takeoff.frame, takeoff.z) == (22, 3, pytest.approx(hag(2)))
    wps = [loader.wp(k) for k in range(2, loader.count())]
    xy = np.array([to_world.transform(w.y, w.x) for w in wps])
    np.testing.assert_allclose(xy, data.world, atol=1e-4)
    g_back = plane(xy[:, 0], xy[:, 1])
    np.testing.assert_allclose([w.z for w in wps], hag(path[:, 2]) + g_back - g_back[0], atol=1e-4)
    plan = load_plan(json.loads(files[1].read_text()))
    assert plan["home"][2] == pytest.approx(g[0], abs=1e-9)
    nav = [it for it in plan["items"] if it[0] == 16]
    assert [it[1] for it in nav] == [3, 3, 3] and [it[3] for it in nav] == [1, 1, 1]
    np.testing.assert_allclose([it[4] for it in nav], data.altitude_m, atol=1e-9)
    gj = json.loads(files[2].read_text())
    z3 = [c[2] for c in gj["geometry"]["coordinates"]]
    np.testing.assert_allclose(z3, g + hag(path[:, 2]), atol=1e-9)  # AMSL: ground + height
    rows = list(csv.DictReader(files[3].read_text().splitlines()))
    np.testing.assert_allclose([float(r["agl_m"]) for r in rows], hag(path[:, 2]))
    np.testing.assert_allclose([float(r["ground_m"]) for r in rows], g, atol=1e-9)
    np.testing.assert_allclose([float(r["alt_m"]) for r in rows], data.altitude_m)


def test_terrain_frame_writes_the_planned_heights(tmp_path: Path) -> None:
    vm = vmap_with(ridge)
    path = np.array([[2, 5, 3], [37, 5, 5]], float)
    opts = ExportOptions(altitude_frame="terrain", **POINT)
    mission = m3.build_mission(
        VoxelChecker.for_map(vm), path, opts, georeference=Georeference.from_crs(UTM)
    )
    # the vehicle holds its height above the terrain: nothing to split for the ridge
    assert mission.summary["altitude"]["legs_split_for_ground"] == 0
    write_exports([tmp_path / "t.plan"], mission.data)
    nav = [it for it in load_plan(json.loads((tmp_path / "t.plan").read_text()))["items"]]
    assert [(it[1], it[3]) for it in nav] == [(10, 4)] * 3  # take-off + 2 waypoints
    np.testing.assert_allclose([it[4] for it in nav[1:]], hag(path[:, 2]))


def test_without_a_ground_model_heights_are_above_take_off() -> None:
    vm = vmap_with(None, crs=None)
    path = np.array([[2, 5, 1], [37, 5, 6]], float)
    mission = m3.build_mission(VoxelChecker.for_map(vm), path, ExportOptions(**POINT))
    np.testing.assert_allclose(mission.data.altitude_m, hag(path[:, 2]))
    assert mission.data.ground_m is None
    alt = mission.summary["altitude"]
    assert alt["flat_ground_assumed"] and "no ground model" in alt["mode"]
    assert mission.summary["flight"]["ascent_m"] == pytest.approx(hag(6) - hag(1))


# ------------------------------------------------------------- the ridge
def test_a_ridge_splits_the_leg_and_the_flight_is_verified() -> None:
    vm = vmap_with(ridge)
    path = np.array([[2, 5, 3], [37, 5, 3]], float)  # 2.25 m above ground; the ridge is 2.5 m
    mission = m3.build_mission(VoxelChecker.for_map(vm), path, ExportOptions(**POINT))
    alt = mission.summary["altitude"]
    assert alt["legs_split_for_ground"] == 1 and alt["waypoints_added_for_ground"] >= 2
    data = mission.data
    # every waypoint lies on the planned leg, at its planned height
    np.testing.assert_allclose(data.cells[:, 1], 5.0)
    np.testing.assert_allclose(data.heights_m, hag(3))
    # the flight over the analytic ground, sampled every few centimetres
    _, h = flown_heights(ridge, data.world, data.altitude_m)
    tol = verify.GROUND_TOLERANCE_VOXELS * RES
    assert h.min() >= hag(3) - tol - 1e-9 and h.max() <= hag(3) + tol + 1e-9
    assert alt["min_height_above_ground_m"] >= hag(3) - tol - 1e-9


def test_without_the_split_the_verification_refuses_the_ridge(monkeypatch) -> None:
    vm = vmap_with(ridge)
    path = np.array([[2, 5, 3], [37, 5, 3]], float)
    monkeypatch.setattr(m3, "split_for_ground", lambda checker, mode, w: (w, 0, 0))
    with pytest.raises(ForestnavError, match=r"leg 1 would go outside the map's layers 0\.5\.\.4"):
        m3.build_mission(VoxelChecker.for_map(vm), path, ExportOptions(**POINT))
    # ... and the one leg really flies below the band: 2.25 - 2.5 m at the crest
    world = vm.voxel_to_world(path)
    _, h = flown_heights(ridge, world[:, :2], world[:, 2], n=4001)
    assert h.min() == pytest.approx(2.25 - 2.5, abs=0.02)


def test_a_valley_under_a_high_leg_is_split_too() -> None:
    vm = vmap_with(valley)
    path = np.array([[2, 5, 6], [37, 5, 6]], float)  # 3.75 m; over the valley 6.25 m unsplit
    mission = m3.build_mission(VoxelChecker.for_map(vm), path, ExportOptions(**POINT))
    _, h = flown_heights(valley, mission.data.world, mission.data.altitude_m)
    assert h.max() <= 4.5 and mission.summary["altitude"]["legs_split_for_ground"] == 1


# ----------------------------------------- what only the verification catches
def _wall_map() -> VoxelMap:
    occ = np.zeros((NZ, NY, NX), bool)
    occ[3, :, 20] = True  # one layer of obstacles across the map at x = 20
    return vmap_with(plane, occ)


@pytest.mark.parametrize(
    "ground, waypoints, needle",
    [
        # straight through the obstacle layer (flat path, tilted ground: no split helps)
        (None, [[2, 5, 3], [37, 5, 3]], "into an obstacle"),
        # across the ridge, too low: the flight leaves the layers below
        (ridge, [[2, 5, 3], [37, 5, 3]], "outside the map's layers"),
        # across the valley, at the top layer: the flight leaves the layers above
        (valley, [[2, 5, 7], [37, 5, 7]], "outside the map's layers"),
        # a crest half-way between two even samples (0.0625 m from each): 2.75 - 2.5 m
        # there, 0.56 m at the samples, so only the sample at the crest (a break of the
        # bilinear ground) sees the flight leave the layers
        (narrow_ridge, [[2.125, 5, 4], [37.125, 5, 4]], "outside the map's layers"),
    ],
)
def test_waypoints_handed_in_are_verified(monkeypatch, ground, waypoints, needle) -> None:
    vm = _wall_map() if ground is None else vmap_with(ground)
    ch = VoxelChecker.for_map(vm)
    wps = np.array(waypoints, float)
    with pytest.raises(ForestnavError, match=needle):
        m3.mission_data3d(ch, wps)
    # the verification is the only check on this route: accepting everything lets it through
    monkeypatch.setattr(verify, "_first_blocked", lambda occ, pts: (-1, 0, 0, 0))
    data, _ = m3.mission_data3d(ch, wps)
    assert data.count == 2


def test_clearance_margin_is_part_of_the_verification() -> None:
    occ = np.zeros((NZ, NY, NX), bool)
    occ[5, 5, 20] = True  # one voxel two layers above the leg
    vm = vmap_with(plane, occ)
    wps = np.array([[2, 5, 3], [37, 5, 3]], float)
    m3.mission_data3d(VoxelChecker.for_map(vm), wps)  # free without a margin
    with pytest.raises(ForestnavError, match="clearance margin"):
        m3.mission_data3d(VoxelChecker.for_map(vm, 1.0), wps)


# ----------------------------------------------------- thinning and limits
def test_thinning_keeps_spacing_deviation_and_the_obstacles() -> None:
    occ = np.zeros((NZ, NY, NX), bool)
    occ[:5, 3:8, 18:22] = True  # a block the path climbs over
    vm = vmap_with(plane, occ)
    ch = VoxelChecker.for_map(vm, 0.5)
    path = np.array([[2, 5, 1], [13, 5, 1], [15, 5, 7], [25, 5, 7], [27, 5, 1], [37, 5, 1]], float)
    assert ch.path_is_free(path)
    wp = waypoints.thin_waypoints3d(ch, path, waypoint_spacing_m=2.0, max_deviation_m=0.1)
    legs = np.diff(wp.cells, axis=0)
    assert np.linalg.norm(legs, axis=1).max() * RES <= 2.0 + 1e-9
    assert ch.path_is_free(wp.cells) and wp.legs_free and wp.forced_legs == 0
    assert wp.max_deviation_m <= 0.1 + 1e-9
    mission = m3.build_mission(ch, path, ExportOptions(waypoint_spacing_m=2.0, **POINT))
    assert mission.summary["waypoint_spacing_m"] == 2.0
    # 10 km at the smallest spacing: more items than MAVLink counts, refused before thinning
    far = np.array([[2, 5, 1], [20_002, 5, 1]], float)
    with pytest.raises(ResourceLimitError, match="65,535"):
        m3.build_mission(ch, far, ExportOptions(waypoint_spacing_m=0.1, **POINT))


def test_a_path_through_an_obstacle_is_refused() -> None:
    with pytest.raises(ForestnavError, match="crosses an obstacle"):
        m3.build_mission(
            VoxelChecker.for_map(_wall_map()),
            np.array([[2, 5, 3], [37, 5, 3]]),
            ExportOptions(**POINT),
        )


# ------------------------------------------------------------------- CLI
def _run(capsys, *argv: object) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_cli_refuses_altitude_and_a_failing_flight(capsys, tmp_path: Path, monkeypatch) -> None:
    save_voxel_map(vmap_with(ridge), tmp_path / "r.yaml")
    files = [tmp_path / n for n in ("m.waypoints", "m.plan", "m.geojson", "m.csv")]
    exports = [x for f in files for x in ("--export", f)]
    base = ["plan", tmp_path / "r.yaml", "--start", "2,5,3", "--goal", "37,5,3", *exports,
            *POINT_FLAGS]  # fmt: skip
    code, out, err = _run(capsys, *base, "--altitude", "2")
    assert code == 2 and "--altitude" in err and err.count("\n") == 1, err
    assert not any(f.exists() for f in files)
    monkeypatch.setattr(m3, "split_for_ground", lambda checker, mode, w: (w, 0, 0))
    code, out, err = _run(capsys, *base)
    assert code == 2 and "outside the map's layers" in err and err.count("\n") == 1, err
    assert "Traceback" not in err and not any(f.exists() for f in files)
    monkeypatch.undo()
    code, out, err = _run(capsys, *base)
    assert code == 0 and all(f.exists() for f in files), err
    assert "legs split for the ground" in out and "each waypoint at its planned height" in out


def test_cli_without_ground_says_so(capsys, tmp_path: Path) -> None:
    save_voxel_map(vmap_with(None, crs=None), tmp_path / "f.yaml")
    code, out, err = _run(
        capsys, "plan", tmp_path / "f.yaml", "--start", "2,5,1", "--goal", "37,5,6",
        "--export", tmp_path / "m.csv", *POINT_FLAGS,
    )  # fmt: skip
    assert code == 0, err
    assert "heights above take-off: the map has no ground model (flat ground assumed" in out
    rows = list(csv.DictReader((tmp_path / "m.csv").read_text().splitlines()))
    assert rows[0]["ground_m"] == "" and float(rows[0]["alt_m"]) == pytest.approx(hag(1))


def test_cli_real_cloud_end_to_end(capsys, tmp_path: Path) -> None:
    cloud = require_data("forest", "lidR_Topography.laz")
    yaml = tmp_path / "topo.yaml"
    assert main(["ingest", str(cloud), "--3d", "--cell", "1", "--band", "1:6", "--quiet",
                 "--out", str(yaml)]) == 0  # fmt: skip
    files = [tmp_path / n for n in ("m.waypoints", "m.plan", "m.geojson", "m.csv")]
    code, out, err = _run(
        capsys, "plan", yaml, "--start", "102,219,1", "--goal", "150,160,2", "--json",
        "--set", "clearance_m=1", *(x for f in files for x in ("--export", f)),
    )  # fmt: skip
    assert code == 0, err
    doc = json.loads(out)
    export = doc["export"]
    for key in ("waypoints", "mission_items", "altitude", "flight", "files"):
        assert key in export
    for key in ("ascent_m", "descent_m", "max_climb_gradient"):
        assert key in export["flight"]
    assert export["altitude"]["follows_ground"] and export["altitude"]["band_m"] == [1.0, 6.0]
    assert all(f.exists() for f in files)

    # the waypoints read back, their heights recomputed from the ground model
    ground = read_esri_ascii(tmp_path / "topo.ground.asc")
    loader = mavwp.MAVWPLoader()
    n = loader.load(str(files[0]))
    assert n == export["mission_items"]
    wps = [loader.wp(k) for k in range(2, n)]
    assert len(wps) == export["waypoints"] and {w.frame for w in wps} == {3}
    to_world = pyproj.Transformer.from_crs("EPSG:4326", "EPSG:2949", always_xy=True)
    xy = np.array([to_world.transform(w.y, w.x) for w in wps])
    g = ground.elevation_at(xy)
    heights = np.array([w.z for w in wps]) - (g - g[0])
    rows = list(csv.DictReader(files[3].read_text().splitlines()))
    np.testing.assert_allclose(heights, [float(r["agl_m"]) for r in rows], atol=1e-4)
    # the 1..6 m layers less the 0.5 m vertical margin: voxels between 2 and 5 m
    assert heights.min() >= 2.0 and heights.max() <= 5.0
    # each waypoint lies on the planned 3D path (within the deviation bound), at its height
    from forestnav.maps.io import load_map

    vmap = load_map(yaml)
    assert isinstance(vmap, VoxelMap)
    path = vmap.voxel_to_world(np.array(doc["path"], float))
    pts = np.column_stack([xy, heights])
    a, b = path[:-1], path[1:]
    ab = b - a
    t = np.clip(np.einsum("mij,ij->mi", pts[:, None] - a, ab) / (ab * ab).sum(1), 0, 1)
    dist = np.linalg.norm(pts[:, None] - (a + t[..., None] * ab), axis=2).min(axis=1)
    assert dist.max() <= export["deviation_tolerance_m"] + 1e-3
    plan = load_plan(json.loads(files[1].read_text()))
    np.testing.assert_allclose([it[4] for it in plan["items"][1:]], [w.z for w in wps], atol=1e-5)


def test_an_octomap_in_its_own_frame_makes_no_mission(capsys, tmp_path: Path) -> None:
    """An OctoMap's z is its builder's frame: flying it above take-off could hit the ground."""
    from forestnav.pointcloud import voxelize, write_octomap

    # a few occupied voxels, in a frame whose z starts at 100 m
    pts = np.array([[0.0, 0.0, 100.0], [9.5, 4.5, 103.5], [5.0, 2.0, 101.0]])
    write_octomap(voxelize(pts, size_m=0.5, min_points=1), tmp_path / "o.bt")
    code, _, err = _run(
        capsys, "plan", tmp_path / "o.bt", "--start", "1,1,1", "--goal", "15,6,1",
        "--export", tmp_path / "m.csv",
    )  # fmt: skip
    assert code == 2 and "not heights above ground" in err and "\n" not in err.strip()
    assert not (tmp_path / "m.csv").exists()
    # planning on it still works, only the mission is refused
    code, out, err = _run(capsys, "plan", tmp_path / "o.bt", "--start", "1,1,1", "--goal", "15,6,1")
    assert "status success" in out
    assert code == 0, err


# ------------------------------------------- the vehicle, the vertical margin, corners
def test_a_3d_mission_keeps_the_vertical_margin_and_the_vehicle(monkeypatch) -> None:
    vm = vmap_with(plane)  # layers 0.5..4.5 m: centres 0.75..4.25 m
    ch = VoxelChecker.for_map(vm, 0.55)
    low = np.array([[2, 5, 0], [37, 5, 0]], float)  # layer 0: its voxels reach 0.5 m
    legs: list[int] = []
    samples = verify._leg_samples

    def counted(*args):
        legs.append(1)
        return samples(*args)

    monkeypatch.setattr(verify, "_leg_samples", counted)
    with pytest.raises(ForestnavError, match="vertical margin"):
        m3.build_mission(ch, low, ExportOptions())
    # a leg whose plan itself leaves the band is not cut (no cut can clear it): refused
    # at once, not after the item budget's worth of cuts (41k sampled pieces, 14 s)
    assert len(legs) <= 4, len(legs)
    mid = np.array([[2, 5, 3], [20, 5, 4], [37, 3, 3]], float)
    mission = m3.build_mission(ch, mid, ExportOptions())
    assert mission.summary["corners"]["autopilot"] == "px4"
    # the export's checker: layers whose voxels lie within 0.5 + 0.5 .. 4.5 - 0.5 m
    kept = m3.export_checker3d(ch, ExportOptions()).height_ok
    assert kept.tolist() == [False, True, True, True, True, True, True, False]
    with pytest.raises(ForestnavError, match="less than the vehicle's radius"):
        m3.build_mission(VoxelChecker.for_map(vm), mid, ExportOptions())


def test_a_3d_corner_gets_a_radius_whose_flown_cut_is_free() -> None:
    occ = np.zeros((NZ, NY, NX), bool)
    occ[:, 5, 27] = True  # a trunk inside the corner (27, 5): 2 voxels from each leg
    vm = vmap_with(None, occ)
    ch = VoxelChecker.for_map(vm, 0.3)
    path = np.array([[2, 8, 3], [30, 8, 3], [30, 1, 3]], float)
    assert ch.path_is_free(path)
    opts = ExportOptions(acceptance_radius_m=3.0, uav_radius_m=0.2)
    mission = m3.build_mission(ch, path, opts)
    c = mission.data.corners
    assert c is not None
    k = int(np.argmax(c.cut_m))  # the corner at (30, 8)
    r = c.acceptance_m[k] / RES
    wps = mission.waypoints.cells
    assert 0.05 / RES <= r < 3.0 / RES and c.reduced >= 1
    a, w, b = wps[k - 1], wps[k], wps[k + 1]
    ua, ub = (a - w) / np.linalg.norm(a - w), (b - w) / np.linalg.norm(b - w)
    tri = np.stack([w, w + ua * r, w + ub * r])
    # dense samples of the flown triangle (flat ground: at the waypoints' height)
    u, v = np.meshgrid(np.linspace(0, 1, 121), np.linspace(0, 1, 121))
    keep = u + v <= 1
    pts = tri[0] + u[keep, None] * (tri[1] - tri[0]) + v[keep, None] * (tri[2] - tri[0])
    d = point_box_distance(pts, np.argwhere(occ)[:, ::-1].astype(float)).min() * RES
    assert d >= 0.3 - 0.01 * RES
