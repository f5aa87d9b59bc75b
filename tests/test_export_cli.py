"""The ``forestnav plan`` export glue, and a real georeferenced cloud end to end."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np
import pyproj
import pytest
from numpy.typing import NDArray
from pymavlink import mavwp

from forestnav import GridMap
from forestnav.cli.export import FLAGS, add_export_arguments, export_options
from forestnav.collision import GridChecker, segments_are_free
from forestnav.errors import ForestnavError
from forestnav.export import export_mission
from forestnav.export.mission import prepare_export
from forestnav.fileio import data_path
from forestnav.maps import forest_map
from forestnav.planning import PlanningProblem, plan_astar


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="forestnav plan")
    p.add_argument("map")
    add_export_arguments(p)
    return p


def _args(*argv: str) -> argparse.Namespace:
    return _parser().parse_args(["m.yaml", *argv])


def validate_export_args(args: argparse.Namespace, grid: GridMap) -> None:
    """What ``forestnav plan`` checks before planning."""
    prepare_export(grid, list(args.export or []), export_options(args))


def _forest() -> tuple[GridMap, NDArray[np.float64]]:
    grid = forest_map(20.0, 16.0, resolution=0.2, seed=1, keep_free=((1.0, 1.0), (19.0, 15.0)))
    start = tuple(int(v) for v in grid.world_to_index([[1.0, 1.0]])[0])
    goal = tuple(int(v) for v in grid.world_to_index([[19.0, 15.0]])[0])
    result = plan_astar(PlanningProblem(grid, start, goal))
    assert result.ok
    return grid, result.path


def test_defaults() -> None:
    a = _args()
    assert a.export is None
    # --altitude is None unless given (a voxel map refuses it), 2 m once made options
    assert (a.altitude, a.speed, a.acceptance_radius) == (None, 2.0, 0.5)
    assert export_options(a).altitude_m == 2.0
    assert export_options(_args("--altitude", "2.5")).altitude_m == 2.5
    assert a.geo_origin is None and a.waypoint_spacing is None and a.max_deviation is None
    assert (a.max_lateral_accel, a.max_accel) == (1.0, 1.0)
    b = _args("--export", "a.csv", "--export", "b.plan", "--geo-origin", "47,8,10")
    assert b.export == ["a.csv", "b.plan"] and b.geo_origin == "47,8,10"
    assert (export_options(a).takeoff, export_options(a).land) == (True, False)
    c = export_options(_args("--no-takeoff", "--land"))
    assert (c.takeoff, c.land) == (False, True)


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--export", "{d}/a.kml"], "unknown extension"),
        (["--export", "{d}/a.waypoints"], "geo origin"),
        (["--export", "{d}/a.csv", "--altitude", "nan"], "altitude_m"),
        (["--export", "{d}/a.csv", "--altitude", "0"], "altitude_m"),
        (["--export", "{d}/a.csv", "--speed", "-1"], "speed_mps"),
        (["--export", "{d}/a.csv", "--acceptance-radius", "0"], "acceptance_radius_m"),
        (["--export", "{d}/a.csv", "--waypoint-spacing", "0"], "waypoint_spacing_m"),
        (["--export", "{d}/a.csv", "--max-deviation", "inf"], "max_deviation_m"),
        (["--export", "{d}/a.csv", "--max-accel", "0"], "max_accel_mps2"),
        (["--export", "{d}/a.plan", "--geo-origin", "95,8"], "latitude"),
        (["--export", "{d}/a.plan", "--geo-origin", "47"], "LAT,LON"),
    ],
)
def test_validate_rejects_before_any_work(tmp_path: Path, argv: list[str], needle: str) -> None:
    grid, _ = _forest()
    args = _args(*[s.format(d=tmp_path) for s in argv])
    with pytest.raises(ForestnavError) as info:
        validate_export_args(args, grid)
    # the library names the field; the CLI knows the option's spelling of it
    assert needle in str(info.value) and "\n" not in str(info.value)
    if info.value.field is not None:
        assert info.value.field in FLAGS
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    ("argv", "flag"),
    [
        (["--altitude", "nan"], "--altitude must be"),
        (["--speed", "-1"], "--speed must be"),
        (["--geo-origin", "95,8"], "--geo-origin latitude"),
        (["--waypoint-spacing", "0"], "--waypoint-spacing must be"),
    ],
)
def test_cli_errors_name_the_option(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], argv: list[str], flag: str
) -> None:
    from forestnav.cli import main
    from forestnav.maps import save_map

    grid, _ = _forest()
    save_map(grid, tmp_path / "f.yaml")
    base = ["plan", str(tmp_path / "f.yaml"), "--start", "1,1", "--goal", "19,15", "--world"]
    assert main([*base, "--export", str(tmp_path / "a.csv"), *argv]) == 2
    err = capsys.readouterr().err
    assert flag in err and err.count("\n") == 1 and "_m " not in err


def test_validate_crs_conflict_and_bad_crs(tmp_path: Path) -> None:
    occ = np.zeros((10, 10), bool)
    utm = GridMap(occ, 0.5, (500000.0, 4100000.0), "EPSG:32610")
    with pytest.raises(ForestnavError, match="drop geo_origin"):
        validate_export_args(_args("--export", str(tmp_path / "a.csv"), "--geo-origin", "1,2"), utm)
    bad = GridMap(occ, 0.5, (0.0, 0.0), "+proj=nonsense")
    with pytest.raises(ForestnavError, match="not understood"):
        validate_export_args(_args("--export", str(tmp_path / "a.csv")), bad)
    # no export requested: a bad CRS does not stop planning
    validate_export_args(_args(), bad)


def test_run_exports_end_to_end(tmp_path: Path) -> None:
    grid, path = _forest()
    files = [tmp_path / n for n in ("f.waypoints", "f.plan", "f.geojson", "f.csv")]
    argv = [x for f in files for x in ("--export", str(f))]
    args = _args(
        *argv, "--geo-origin", "47.3769,8.5417,15", "--waypoint-spacing", "4", "--altitude", "3",
        "--uav-radius", "0",
    )  # fmt: skip
    validate_export_args(args, grid)
    out = export_mission(grid, path, args.export, export_options(args), metrics={"length_m": 1.0})
    json.dumps(out, allow_nan=False)
    assert out["files"] == [str(f) for f in files]
    assert all(f.is_file() for f in files)
    assert 2 <= out["waypoints"] < len(path)
    assert out["worst_leg_clearance_m"] > 0
    assert out["flight"]["time_s"] > out["flight"]["distance_m"] / 2.0
    assert out["flight"]["energy_j"] > 0
    assert "local tangent plane" in out["georeference"]
    loader = mavwp.MAVWPLoader()
    assert loader.load(str(files[0])) == out["waypoints"] + 2  # home and take-off
    assert loader.wp(1).command == 22 and out["takeoff"] is True


# ------------------------------------------------------------ real data
def _cloud_grid() -> tuple[GridMap, Any]:
    laspy = pytest.importorskip("laspy")
    p = data_path("forest", "lidR_MixedConifer.laz")
    if not p.is_file():
        pytest.skip(f"shared data not found: {p} (set FORESTNAV_DATA to the data folder)")
    las = laspy.read(p)
    crs = las.header.parse_crs()
    assert crs is not None, "lidR_MixedConifer.laz carries a CRS in its header"
    mins, maxs = las.header.mins, las.header.maxs
    res = 0.5
    w = int(np.ceil((maxs[0] - mins[0]) / res))
    h = int(np.ceil((maxs[1] - mins[1]) / res))
    x, y, z = np.asarray(las.x), np.asarray(las.y), np.asarray(las.z)
    # the cloud is height-normalised: stems and low branches at flight height are obstacles
    sel = (z > 1.0) & (z < 4.0)
    col = np.clip(((x[sel] - mins[0]) / res).astype(int), 0, w - 1)
    row = np.clip(h - 1 - ((y[sel] - mins[1]) / res).astype(int), 0, h - 1)
    occ = np.zeros((h, w), bool)
    occ[row, col] = True
    epsg = crs.to_epsg()
    grid = GridMap(
        occ, res, (float(mins[0]), float(mins[1])), f"EPSG:{epsg}" if epsg else crs.to_wkt()
    )
    return grid, (mins, maxs)


def test_real_cloud_with_crs(tmp_path: Path) -> None:
    grid, (mins, maxs) = _cloud_grid()
    labels = grid.inflate(0.5).components()
    ids, counts = np.unique(labels[labels > 0], return_counts=True)
    ys, xs = np.nonzero(labels == ids[np.argmax(counts)])
    start = (int(xs[np.argmin(xs + ys)]), int(ys[np.argmin(xs + ys)]))
    goal = (int(xs[np.argmax(xs + ys)]), int(ys[np.argmax(xs + ys)]))
    checker = GridChecker(grid, 0.5)
    result = plan_astar(PlanningProblem(checker, start, goal))
    assert result.ok
    files = [tmp_path / "r.waypoints", tmp_path / "r.geojson"]
    args = _args("--export", str(files[0]), "--export", str(files[1]))
    validate_export_args(args, grid)
    out = export_mission(checker, result.path, args.export, export_options(args))
    assert out["map_crs"] == grid.crs and out["legs_within_margin"]

    loader = mavwp.MAVWPLoader()
    n = loader.load(str(files[0]))
    lat = np.array([loader.wp(k).x for k in range(2, n)])  # after home and take-off
    lon = np.array([loader.wp(k).y for k in range(2, n)])
    west, south, east, north = pyproj.Transformer.from_crs(
        grid.crs, "EPSG:4326", always_xy=True
    ).transform_bounds(mins[0], mins[1], maxs[0], maxs[1], densify_pts=50)
    assert np.all((west <= lon) & (lon <= east) & (south <= lat) & (lat <= north))
    # back in the cloud's CRS: inside its bounds, legs free with the margin
    x, y = pyproj.Transformer.from_crs("EPSG:4326", grid.crs, always_xy=True).transform(lon, lat)
    assert np.all((mins[0] <= x) & (x <= maxs[0]) & (mins[1] <= y) & (y <= maxs[1]))
    cells = grid.world_to_cell(np.column_stack([x, y]))
    assert segments_are_free(grid.inflate(0.5), cells[:-1], cells[1:]).all()
    gj = json.loads(files[1].read_text())
    assert gj["properties"]["map_crs"] == grid.crs


# ------------------------------------------------- through `forestnav plan`
def test_forestnav_plan_exit_codes(tmp_path: Path) -> None:
    try:
        from forestnav.cli import build_parser, main

        build_parser()
    except ImportError as exc:  # the plan command is assembled from several modules
        pytest.skip(f"forestnav CLI not importable yet: {exc}")
    from forestnav.maps import save_map

    grid, _ = _forest()
    save_map(grid, tmp_path / "f.yaml")
    base = ["plan", str(tmp_path / "f.yaml"), "--start", "1,1", "--goal", "19,15", "--world"]
    before = sorted(p.name for p in tmp_path.iterdir())
    for extra in (
        ["--export", str(tmp_path / "x.kml")],
        ["--export", str(tmp_path / "x.plan")],
        ["--export", str(tmp_path / "x.csv"), "--altitude", "nan"],
    ):
        assert main([*base, *extra]) == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == before
    assert main([*base, "--export", str(tmp_path / "ok.plan"), "--geo-origin", "47,8"]) == 0
    assert (tmp_path / "ok.plan").is_file()


def test_a_cli_export_builds_its_altitude_mode_once(tmp_path: Path, monkeypatch) -> None:
    """The export's altitude mode is built once (validation) and handed on to the ground
    check, the mission and its data (it was built four times), with a .plan written."""
    import forestnav.export.altitude as altitude
    import forestnav.export.formats as formats
    import forestnav.export.mission as mission
    from forestnav.cli.main import main
    from forestnav.maps import save_map

    save_map(forest_map(seed=2), tmp_path / "m.yaml")
    calls = []
    real = altitude.altitude_mode

    def counted(*a: Any, **k: Any) -> Any:
        calls.append(1)
        return real(*a, **k)

    for module in (mission, formats):
        monkeypatch.setattr(module, "altitude_mode", counted)
    code = main(
        ["plan", str(tmp_path / "m.yaml"), "--start", "5,20", "--goal", "240,181",
         "--geo-origin", "47.5,8.25", "--export", str(tmp_path / "m.plan")]
    )  # fmt: skip
    assert code == 0 and (tmp_path / "m.plan").stat().st_size > 0
    assert len(calls) == 1
