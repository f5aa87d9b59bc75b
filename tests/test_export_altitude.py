"""Missions that keep their height above ground: analytic ground, ridges, gaps, bands, units."""

from __future__ import annotations

import csv
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray
from pymavlink import mavwp

from forestnav import GridMap
from forestnav.errors import ForestnavError, InvalidParameterError, MapFormatError
from forestnav.export import ExportOptions, build_mission, export_mission, mission_data
from forestnav.export.altitude import altitude_mode, flight_band
from forestnav.export.waypoints import thin_waypoints
from forestnav.maps.terrain import GroundRaster

from qgc import load_plan

UTM = "EPSG:32610"
X0, Y0 = 552340.0, 4182110.0
RES = 0.25
SHAPE = (60, 200)  # 50 x 15 m
BAND = (1.0, 3.0)
FILES = ("m.waypoints", "m.plan", "m.geojson", "m.csv")


def plane(x: NDArray[np.float64], y: NDArray[np.float64]) -> NDArray[np.float64]:
    """A tilted plane: 12 % up along +X, 5 % down along +Y."""
    return np.asarray(1000.0 + 0.12 * (x - X0) - 0.05 * (y - Y0))


def tent(height: float, at: float = 25.5, half: float = 3.0) -> Callable[..., Any]:
    """Level ground with a ridge across X (height < 0: a ditch), linear between cell centres."""

    def f(x: NDArray[np.float64], y: NDArray[np.float64]) -> NDArray[np.float64]:
        u = np.abs(np.asarray(x) - X0 - at)
        return np.asarray(500.0 + height * np.clip(1.0 - u / half, 0.0, None) + 0.0 * y)

    return f


def raster_of(
    f: Callable[..., Any], *, datum: str | None = "EPSG:5703", unit: str = "metre", k: float = 1.0
) -> GroundRaster:
    """The ground ``f`` sampled at the centres of 1 m cells, one cell beyond the map.

    Every cell is measured (gap 0): these tests are about the shape of the ground.
    """
    w, h = SHAPE[1] * RES, SHAPE[0] * RES
    cols, rows = int(w) + 2, int(h) + 2
    xs = X0 - 1.0 + np.arange(cols) + 0.5
    ys = Y0 - 1.0 + rows - 0.5 - np.arange(rows)
    gx, gy = np.meshgrid(xs, ys)
    return GroundRaster(
        f(gx, gy), 1.0, (X0 - 1.0, Y0 - 1.0), UTM, datum, unit, k, method="classified",
        gap=np.zeros((rows, cols)),
    )  # fmt: skip


def grid_on(ground: GroundRaster | None, band: tuple[float, float] | None = BAND) -> GridMap:
    meta: dict[str, Any] = {} if band is None else {"band_m": band}
    return GridMap(np.zeros(SHAPE, bool), RES, (X0, Y0), UTM, meta=meta, ground=ground)


def curve() -> NDArray[np.float64]:
    """Across the map along +X with a bend, in cells."""
    t = np.linspace(0.0, 1.0, 400)
    return np.column_stack([4 + 190 * t, 30 + 12 * np.sin(2 * np.pi * t)])


def straight() -> NDArray[np.float64]:
    return np.array([[4.0, 30.0], [195.0, 30.0]])


def export(grid: GridMap, path: NDArray[np.float64], folder: Path, **opts: Any) -> dict[str, Any]:
    # a point vehicle: these tests are about altitudes, not the airframe's margin
    return export_mission(
        grid, path, [folder / n for n in FILES], ExportOptions(**{"uav_radius_m": 0.0, **opts})
    )


def csv_rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def _world(rows: list[dict[str, str]]) -> NDArray[np.float64]:
    return np.array([[float(r["world_x"]), float(r["world_y"])] for r in rows])


def dense_heights(
    f: Callable[..., Any], world: NDArray[np.float64], alt: NDArray[np.float64], step: float
) -> NDArray[np.float64]:
    """Height above the analytic ground of the straight 3D legs, every ``step`` metres."""
    out = []
    for a, b, za, zb in zip(world[:-1], world[1:], alt[:-1], alt[1:], strict=True):
        n = max(1, int(np.ceil(np.hypot(*(b - a)) / step)))
        t = np.linspace(0.0, 1.0, n + 1)
        p = a + t[:, None] * (b - a)
        out.append(za + t * (zb - za) - f(p[:, 0], p[:, 1]))
    return np.concatenate(out)


# ----------------------------------------------------------- a tilted plane
def test_altitudes_on_a_tilted_plane_are_exact(tmp_path: Path) -> None:
    grid = grid_on(raster_of(plane))
    summary = export(grid, curve(), tmp_path, altitude_m=2.0)
    rows = csv_rows(tmp_path / "m.csv")
    world = _world(rows)
    g = plane(world[:, 0], world[:, 1])
    expected = 2.0 + g - g[0]
    # CSV: the relative altitude, the ground and the height above it, at full precision
    np.testing.assert_allclose([float(r["alt_m"]) for r in rows], expected, rtol=0, atol=1e-9)
    np.testing.assert_allclose([float(r["ground_m"]) for r in rows], g, rtol=0, atol=1e-9)
    assert all(float(r["agl_m"]) == 2.0 for r in rows)
    # WPL through pymavlink: home at the ground AMSL, take-off to 2 m, then the waypoints
    loader = mavwp.MAVWPLoader()
    n = loader.load(str(tmp_path / "m.waypoints"))
    assert n == len(rows) + 2
    home, takeoff = loader.wp(0), loader.wp(1)
    assert (home.frame, home.z) == (0, pytest.approx(g[0], abs=1e-6))
    assert (takeoff.command, takeoff.frame, takeoff.z) == (22, 3, 2.0)
    got = np.array([loader.wp(k).z for k in range(2, n)])
    assert {loader.wp(k).frame for k in range(2, n)} == {3}
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-6)  # 6 decimals in the file
    # .plan: QGroundControl's loader, home AMSL, exact altitudes
    plan = load_plan(json.loads((tmp_path / "m.plan").read_text()))
    assert plan["home"][2] == pytest.approx(g[0], abs=1e-9)
    assert plan["global_altitude_mode"] == 1
    alts = np.array([p[6] for cmd, _, p, _, _ in plan["items"] if cmd == 16])
    np.testing.assert_allclose(alts, expected, rtol=0, atol=1e-9)
    assert all(mode == 1 and frame == 3 for _, frame, _, mode, _ in plan["items"])
    # GeoJSON: the AMSL altitude as the third value
    coords = np.array(json.loads((tmp_path / "m.geojson").read_text())["geometry"]["coordinates"])
    np.testing.assert_allclose(coords[:, 2], g + 2.0, rtol=0, atol=1e-9)
    # a plane lies on every chord: no leg split, and the climb is the plane's
    alt = summary["altitude"]
    assert alt["legs_split_for_ground"] == 0 and alt["follows_ground"]
    assert alt["min_height_above_ground_m"] == pytest.approx(2.0, abs=1e-9)
    assert alt["max_height_above_ground_m"] == pytest.approx(2.0, abs=1e-9)
    assert alt["home_amsl_m"] == pytest.approx(g[0]) and alt["vertical_datum"] == "EPSG:5703"
    lateral = thin_waypoints(grid, curve())
    assert summary["waypoints"] == lateral.count
    dz = np.diff(expected)
    assert summary["flight"]["ascent_m"] == pytest.approx(dz[dz > 0].sum(), abs=1e-9)
    assert summary["flight"]["descent_m"] == pytest.approx(-dz[dz < 0].sum(), abs=1e-9)


def test_without_a_datum_home_stays_at_zero(tmp_path: Path) -> None:
    grid = grid_on(raster_of(plane, datum=None))
    summary = export(grid, curve(), tmp_path)
    loader = mavwp.MAVWPLoader()
    loader.load(str(tmp_path / "m.waypoints"))
    assert loader.wp(0).z == 0.0
    assert load_plan(json.loads((tmp_path / "m.plan").read_text()))["home"][2] == 0.0
    coords = json.loads((tmp_path / "m.geojson").read_text())["geometry"]["coordinates"]
    assert {len(c) for c in coords} == {2}  # no AMSL altitude to give
    # the relative altitudes still follow the ground
    assert loader.wp(loader.count() - 1).z > 2.0 + 0.12 * 40
    assert summary["altitude"]["home_amsl_m"] is None
    assert "unknown vertical datum" in summary["altitude"]["mode"]


def test_a_ground_model_in_feet_is_flown_in_metres(tmp_path: Path) -> None:
    ft = 1200.0 / 3937.0  # metres per US survey foot
    grid = grid_on(
        raster_of(lambda x, y: plane(x, y) / ft, datum="EPSG:6360", unit="US survey foot", k=ft),
        band=(3.0, 9.0),  # ingest slices in the cloud's unit: 0.91..2.74 m
    )
    mode = altitude_mode(grid, ExportOptions(altitude_m=2.0, vertical_margin_m=0.3))
    assert mode.band_m == pytest.approx((3.0 * ft, 9.0 * ft))
    assert "US survey foot as m" in mode.describe() and "NAVD88" in mode.describe()
    summary = export(grid, curve(), tmp_path, altitude_m=2.0, vertical_margin_m=0.3)
    rows = csv_rows(tmp_path / "m.csv")
    world = _world(rows)
    g = plane(world[:, 0], world[:, 1])  # metres
    np.testing.assert_allclose([float(r["alt_m"]) for r in rows], 2.0 + g - g[0], atol=1e-9)
    np.testing.assert_allclose([float(r["ground_m"]) for r in rows], g, atol=1e-9)
    assert summary["altitude"]["home_amsl_m"] == pytest.approx(g[0], abs=1e-9)
    # 2.5 m is above the band of 3..9 ft (2.74 m) less 0.5 m, though below 9 "m"
    with pytest.raises(InvalidParameterError, match=r"band 0\.914402\.\.2\.74321 m"):
        altitude_mode(grid, ExportOptions(altitude_m=2.5))


# ------------------------------------------------------------ a ridge, a ditch
@pytest.mark.parametrize("height", [1.2, -1.2])
def test_a_leg_over_a_ridge_or_a_ditch_is_split(tmp_path: Path, height: float) -> None:
    f = tent(height)
    grid = grid_on(raster_of(f))
    # laterally the straight path is one leg: start and goal
    assert thin_waypoints(grid, straight()).count == 2
    summary = export(grid, straight(), tmp_path, altitude_m=2.0)
    assert summary["waypoints"] > 2
    assert summary["altitude"]["legs_split_for_ground"] >= 1
    rows = csv_rows(tmp_path / "m.csv")
    world = _world(rows)
    rel = np.array([float(r["alt_m"]) for r in rows])
    # the analytic ground (not the raster): every leg keeps 2 +- 0.5 m above it
    h = dense_heights(f, world, rel + f(world[:1, 0], world[:1, 1])[0], step=0.01)
    assert h.min() >= 1.5 - 1e-6 and h.max() <= 2.5 + 1e-6
    # the waypoints that split it stand near the ridge
    assert np.any(np.abs(world[1:-1, 0] - X0 - 25.5) < 4.0)


def test_the_terrain_frame_holds_the_height_and_needs_no_split(tmp_path: Path) -> None:
    grid = grid_on(raster_of(tent(1.2)))
    summary = export(grid, straight(), tmp_path, altitude_m=2.0, altitude_frame="terrain")
    assert summary["waypoints"] == 2 and summary["altitude"]["mav_frame"] == 10
    loader = mavwp.MAVWPLoader()
    n = loader.load(str(tmp_path / "m.waypoints"))
    assert [loader.wp(k).frame for k in range(1, n)] == [10] * (n - 1)
    assert [loader.wp(k).z for k in range(1, n)] == [2.0] * (n - 1)
    plan = load_plan(json.loads((tmp_path / "m.plan").read_text()))
    assert plan["global_altitude_mode"] == 4
    assert all((frame, mode, p[6]) == (10, 4, 2.0) for _, frame, p, mode, _ in plan["items"])
    rows = csv_rows(tmp_path / "m.csv")
    assert [(r["alt_m"], r["agl_m"]) for r in rows] == [("2.0", "2.0")] * 2
    assert "MAV_FRAME_GLOBAL_TERRAIN_ALT" in summary["altitude"]["mode"]


def test_waypoints_across_a_ridge_are_refused_when_given_as_they_are(tmp_path: Path) -> None:
    grid = grid_on(raster_of(tent(1.2)))
    with pytest.raises(ForestnavError) as info:
        mission_data(grid, straight(), ExportOptions(altitude_m=2.0))
    msg = str(info.value)
    assert "cannot keep the flight band" in msg and "\n" not in msg
    x = float(msg.split("near (")[1].split(",")[0])
    assert abs(x - X0 - 25.5) < 3.0  # named where the ridge is


def test_the_thinning_bound_itself_keeps_the_band() -> None:
    grid = grid_on(raster_of(tent(1.2)))
    mode = altitude_mode(grid, ExportOptions(altitude_m=2.0))
    bound = mode.vertical_bound(grid)
    assert bound is not None and (bound.up_m, bound.down_m) == (0.5, 0.5)
    wp = thin_waypoints(grid, straight(), vertical=bound)
    assert wp.vertical_forced == 0 and wp.vertical_splits == 1
    assert wp.vertical_added == wp.count - 2
    world = grid.cell_to_world(wp.cells)
    g = tent(1.2)(world[:, 0], world[:, 1])
    h = dense_heights(tent(1.2), world, 2.0 + g, step=0.01)
    assert h.min() >= 1.5 - 1e-6 and h.max() <= 2.5 + 1e-6


def test_the_check_after_the_cuts_splits_what_they_missed(monkeypatch: pytest.MonkeyPatch) -> None:
    import forestnav.export.altitude as altitude

    # cuts that cut nothing: the re-check of every part must do all the splitting
    monkeypatch.setattr(altitude, "_reach", lambda s, z, up, down: np.array([0, len(s) - 1]))
    f = tent(1.2)
    grid = grid_on(raster_of(f))
    bound = altitude_mode(grid, ExportOptions(altitude_m=2.0)).vertical_bound(grid)
    wp = thin_waypoints(grid, straight(), vertical=bound)
    assert wp.vertical_added >= 2 and wp.vertical_forced == 0
    world = grid.cell_to_world(wp.cells)
    g = f(world[:, 0], world[:, 1])
    h = dense_heights(f, world, 2.0 + g, step=0.01)
    assert h.min() >= 1.5 - 1e-6 and h.max() <= 2.5 + 1e-6


def test_the_split_keeps_the_horizontal_track() -> None:
    grid = grid_on(raster_of(lambda x, y: 500.0 + 1.5 * np.sin((x - X0) / 2.0) + 0.0 * y))
    lateral = thin_waypoints(grid, curve())
    bound = altitude_mode(grid, ExportOptions()).vertical_bound(grid)
    wp = thin_waypoints(grid, curve(), vertical=bound)
    assert wp.vertical_added >= 3 and wp.count == lateral.count + wp.vertical_added
    # every waypoint lies on a leg of the lateral thinning, in order along it
    legs = lateral.cells
    k = 0
    for p in wp.cells:
        while True:
            a, b = legs[k], legs[min(k + 1, len(legs) - 1)]
            ab = b - a
            t = float(np.dot(p - a, ab) / max(np.dot(ab, ab), 1e-300))
            cross = ab[0] * (p - a)[1] - ab[1] * (p - a)[0]
            off = abs(cross) / max(float(np.hypot(*ab)), 1e-300)
            if -1e-9 <= t <= 1 + 1e-9 and off < 1e-9:
                break
            k += 1
    assert k == len(legs) - 2
    # so the clearance checks of the legs still hold
    assert wp.legs_free and wp.worst_leg_clearance_m == pytest.approx(lateral.worst_leg_clearance_m)


def _brute_cuts(
    s: NDArray[np.float64], z: NDArray[np.float64], up: float, down: float
) -> list[int]:
    """Farthest reach by checking every candidate against every sample between."""
    cuts, i = [0], 0
    while i < len(s) - 1:
        best = i + 1
        for j in range(i + 1, len(s)):
            line = z[i] + (z[j] - z[i]) * (s[i + 1 : j] - s[i]) / (s[j] - s[i])
            d = z[i + 1 : j] - line
            if np.all(d <= up + 1e-12) and np.all(-d <= down + 1e-12):
                best = j
        cuts.append(best)
        i = best
    return cuts


@pytest.mark.parametrize("seed", range(8))
def test_reach_is_the_farthest_reach_of_brute_force(seed: int) -> None:
    from forestnav.export.altitude import _reach

    rng = np.random.default_rng(seed)
    n = 60
    s = np.cumsum(rng.uniform(0.05, 0.3, n)) - 0.05
    z = np.cumsum(rng.normal(0, 0.25, n))
    up, down = rng.uniform(0.1, 0.6, 2)
    assert _reach(s, z, up, down).tolist() == _brute_cuts(s, z, up, down)


# ---------------------------------------------------------------- no data
def _holed(col_lo: int, col_hi: int) -> GroundRaster:
    g = raster_of(plane)
    e = g.elevation.copy()
    e[:, col_lo:col_hi] = np.nan
    return GroundRaster(
        e, g.resolution, g.origin, g.crs, g.vertical_datum, method="classified", gap=g.gap
    )


def test_ground_without_data_under_the_path_is_refused_naming_where(tmp_path: Path) -> None:
    grid = grid_on(_holed(20, 23))  # no ground from X0 + 19 to X0 + 22 m
    with pytest.raises(ForestnavError) as info:
        export(grid, curve(), tmp_path)
    msg = str(info.value)
    assert "no data under the path" in msg and "\n" not in msg
    x = float(msg.split("near (")[1].split(",")[0])
    assert 18.0 <= x - X0 <= 23.0
    assert list(tmp_path.iterdir()) == []
    # the thinning keeps the samples there and says so
    bound = altitude_mode(grid, ExportOptions()).vertical_bound(grid)
    assert thin_waypoints(grid, curve(), vertical=bound).vertical_forced > 0


def test_no_data_under_home_is_refused(tmp_path: Path) -> None:
    grid = grid_on(_holed(0, 3))
    with pytest.raises(ForestnavError, match="no data under the path"):
        export(grid, curve(), tmp_path)
    assert list(tmp_path.iterdir()) == []


def test_the_terrain_frame_flies_over_ground_without_data(tmp_path: Path) -> None:
    # the vehicle measures the ground itself: a gap in the model is no reason to refuse
    grid = grid_on(_holed(20, 23))
    mission = build_mission(grid, curve(), ExportOptions(altitude_frame="terrain", uav_radius_m=0))
    assert mission.data.profile is not None and np.isnan(mission.data.profile.ground_m).any()
    assert mission.summary["flight"]["ascent_m"] == 0.0  # unknown climb: not estimated
    export(grid, curve(), tmp_path, altitude_frame="terrain")
    doc = json.loads((tmp_path / "m.geojson").read_text())
    assert {len(c) for c in doc["geometry"]["coordinates"]} == {2}


# ------------------------------------------------------------------ bands
def test_the_altitude_must_lie_in_the_band_less_the_margin() -> None:
    grid = grid_on(raster_of(plane))
    for alt in (1.4, 2.6):
        with pytest.raises(InvalidParameterError) as info:
            altitude_mode(grid, ExportOptions(altitude_m=alt))
        assert info.value.field == "altitude_m" and "1..3 m" in str(info.value)
        assert "between 1.5 and 2.5 m" in str(info.value)
    assert altitude_mode(grid, ExportOptions(altitude_m=2.5)).window_m == (1.5, 2.5)
    assert altitude_mode(grid, ExportOptions(altitude_m=2.9, vertical_margin_m=0.1))
    with pytest.raises(InvalidParameterError) as info:
        altitude_mode(grid, ExportOptions(vertical_margin_m=1.2))
    assert info.value.field == "vertical_margin_m"


def test_a_map_with_a_band_but_no_ground_needs_flat_ground_and_checks_its_band() -> None:
    # a band without a ground model: a cloud ingested with --ground none (heights above
    # ground), whose terrain nothing records
    grid = grid_on(None, band=(1.0, 1.6))
    with pytest.raises(InvalidParameterError, match="no ground model") as info:
        altitude_mode(grid, ExportOptions(altitude_m=1.3, vertical_margin_m=0.2))
    assert info.value.field == "ground_model" and info.value.also == ("flat_ground",)
    flat = {"flat_ground": True, "vertical_margin_m": 0.2}
    with pytest.raises(InvalidParameterError, match=r"band 1\.\.1\.6 m"):
        altitude_mode(grid, ExportOptions(altitude_m=2.0, **flat))
    mode = altitude_mode(grid, ExportOptions(altitude_m=1.3, **flat))
    assert mode.flat_ground and mode.ground is None
    assert mode.describe().startswith("constant altitude above take-off: the site is flat")
    # the terrain frame needs no ground of the map
    terrain = ExportOptions(altitude_m=1.3, vertical_margin_m=0.2, altitude_frame="terrain")
    assert not altitude_mode(grid, terrain).flat_ground
    # a map without a band (a Moving AI map, an image) flies above take-off as before
    plain = altitude_mode(grid_on(None, band=None), ExportOptions(altitude_m=40.0))
    assert plain.band_m is None and plain.describe().startswith(
        "constant altitude above take-off: the map has no ground model"
    )


def test_a_ground_model_needs_a_band() -> None:
    grid = grid_on(raster_of(plane), band=None)
    with pytest.raises(InvalidParameterError) as info:
        altitude_mode(grid, ExportOptions())
    assert info.value.field == "height_band_m" and "records no flight band" in str(info.value)
    assert altitude_mode(grid, ExportOptions(height_band_m=(1.0, 3.0))).band_m == (1.0, 3.0)
    # a band that differs from the map's own is refused
    with pytest.raises(InvalidParameterError, match="differs"):
        altitude_mode(grid_on(raster_of(plane)), ExportOptions(height_band_m=(0.5, 4.0)))


@pytest.mark.parametrize(
    ("value", "match"),
    [((3.0, 1.0), "LO < HI"), ((1.0,), "two numbers"), ((-1.0, 2.0), "within 0")],
)
def test_a_bad_band_option_names_it(value: Any, match: str) -> None:
    with pytest.raises(InvalidParameterError, match=match) as info:
        ExportOptions(height_band_m=value)
    assert info.value.field == "height_band_m"


def test_a_malformed_band_in_the_map_is_a_map_error() -> None:
    grid = GridMap(np.zeros((2, 2), bool), meta={"yaml": {"height_band_m": "high"}})
    with pytest.raises(MapFormatError, match="height_band_m"):
        flight_band(grid)


def test_a_bad_frame_is_refused() -> None:
    with pytest.raises(InvalidParameterError, match="relative, terrain") as info:
        ExportOptions(altitude_frame="amsl")
    assert info.value.field == "altitude_frame"


# ------------------------------------------------------- the mission object
def test_the_mission_profile_is_what_was_verified() -> None:
    grid = grid_on(raster_of(tent(1.2)))
    mission = build_mission(grid, straight(), ExportOptions(altitude_m=2.0, uav_radius_m=0))
    p = mission.data.profile
    assert p is not None and p.window_m == (1.5, 2.5)
    assert np.diff(p.distance_m).max() <= 0.25 + 1e-9  # a quarter of a 1 m ground cell
    assert p.height_m.min() >= 1.5 - 1e-6 and p.height_m.max() <= 2.5 + 1e-6
    np.testing.assert_allclose(p.waypoint_ground_m, mission.data.ground_m)
    assert mission.summary["altitude"]["ground_samples"] == p.distance_m.size


# -------------------------------------------------------- through the CLI
def _saved(tmp_path: Path, ground: GroundRaster | None, band: Any = BAND) -> Path:
    from forestnav.maps import save_ros_yaml

    grid = GridMap(np.zeros(SHAPE, bool), RES, (X0, Y0), UTM, ground=ground)
    extra = None if band is None else {"height_band_m": list(band)}
    out = tmp_path / "map" / "m.yaml"
    out.parent.mkdir()
    save_ros_yaml(grid, out, extra=extra)
    return out


def _plan(yaml: Path, *extra: str) -> list[str]:
    return ["plan", str(yaml), "--start", "4,30", "--goal", "195,30", *extra]


def test_cli_says_which_altitudes_a_mission_flies(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from forestnav.cli import main

    ground = _saved(tmp_path, raster_of(tent(1.2)))
    assert main(_plan(ground, "--export", str(tmp_path / "a.csv"))) == 0
    out = capsys.readouterr().out
    assert "altitude  altitudes follow the ground model (NAVD88, m): 2 m above ground" in out
    assert "legs split for the ground" in out and "wrote" in out
    flat = tmp_path / "flat"
    flat.mkdir()
    plain = _saved(flat, None, band=None)
    assert main(_plan(plain, "--export", str(tmp_path / "b.csv"))) == 0
    assert "constant altitude above take-off: the map has no ground model" in (
        capsys.readouterr().out
    )
    assert main(_plan(ground, "--export", str(tmp_path / "c.csv"), "--json")) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["export"]["altitude"]["follows_ground"] is True
    assert doc["export"]["altitude"]["legs_split_for_ground"] >= 1
    flight = doc["export"]["flight"]
    # up the ridge (cutting its top by at most the margin) and down to the same level
    assert 1.2 - 0.5 - 1e-9 <= flight["ascent_m"] <= 1.2 + 1e-9
    assert flight["descent_m"] == pytest.approx(flight["ascent_m"], abs=1e-9)
    assert 0.0 < flight["max_climb_gradient"] <= 0.4 + 1e-9  # never steeper than the ridge
    assert flight["climb_energy_j"] > 0


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        (["--altitude", "2.8"], "--altitude 2.8 m is outside the map's flight band 1..3 m"),
        (["--vertical-margin", "1.5"], "lower --vertical-margin"),
        (["--altitude-frame", "amsl"], "invalid choice"),
        (["--height-band", "0.5:4"], "--height-band 0.5:4 differs"),
        (["--height-band", "x"], "--height-band must be LO:HI"),
        (["--altitude", "1e308"], "--altitude must be in (0, 500] m, got 1e+308"),
    ],
)
def test_cli_refuses_altitudes_the_map_cannot_take(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], extra: list[str], needle: str
) -> None:
    from forestnav.cli import main

    yaml = _saved(tmp_path, raster_of(plane))
    target = tmp_path / "a.waypoints"
    with pytest.raises(SystemExit) if "invalid choice" in needle else _nothing():
        code = main(_plan(yaml, "--export", str(target), "--plot", str(tmp_path / "a.png"), *extra))
        assert code == 2
    err = capsys.readouterr().err
    assert needle in err and err.count("\n") == 1 and "Traceback" not in err
    assert not target.exists() and not (tmp_path / "a.png").exists()


def _nothing() -> Any:
    import contextlib

    return contextlib.nullcontext()


def test_cli_height_band_for_a_map_that_records_none(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from forestnav.cli import main

    yaml = _saved(tmp_path, raster_of(plane), band=None)
    target = tmp_path / "a.csv"
    assert main(_plan(yaml, "--export", str(target))) == 2
    assert "records no flight band (--height-band)" in capsys.readouterr().err
    assert not target.exists()
    assert main(_plan(yaml, "--export", str(target), "--height-band", "1:3")) == 0
    assert target.is_file()


def test_cli_terrain_frame_and_profile_plot(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from PIL import Image

    from forestnav.cli import main

    yaml = _saved(tmp_path, raster_of(tent(1.2)))
    wpl, png = tmp_path / "t.waypoints", tmp_path / "t.png"
    assert main(_plan(yaml, "--export", str(wpl), "--altitude-frame", "terrain")) == 0
    loader = mavwp.MAVWPLoader()
    n = loader.load(str(wpl))
    assert {loader.wp(k).frame for k in range(1, n)} == {10}
    assert "MAV_FRAME_GLOBAL_TERRAIN_ALT" in capsys.readouterr().out
    # a plot over ground gains the profile panels, even without --export
    assert main(_plan(yaml, "--plot", str(png))) == 0
    flat = tmp_path / "flat"
    flat.mkdir()
    assert main(_plan(_saved(flat, None, band=None), "--plot", str(flat / "t.png"))) == 0
    with Image.open(png) as a, Image.open(flat / "t.png") as b:
        assert a.size[1] > b.size[1] + 300  # taller by the profile and the height panels


def test_cli_plot_alone_draws_the_plan_when_no_mission_can_be_made(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from forestnav.cli import main

    yaml = _saved(tmp_path, raster_of(plane))
    png = tmp_path / "p.png"
    # 2.8 m is outside the band: no mission, but the figure of the plan is still made
    assert main(_plan(yaml, "--plot", str(png), "--altitude", "2.8")) == 0
    captured = capsys.readouterr()
    assert png.is_file() and "altitude " not in captured.out
    assert "note: the figure has no profile panel: --altitude 2.8 m is outside" in captured.err
    # with a file to write, the same altitude is an error, and nothing is written
    assert main(_plan(yaml, "--plot", str(png), "--export", str(tmp_path / "a.csv"),
                      "--altitude", "2.8")) == 2  # fmt: skip
    assert not (tmp_path / "a.csv").exists()


def test_a_bound_no_leg_can_keep_is_refused_rather_than_split_forever() -> None:
    from forestnav.export.altitude import VerticalBound

    grid = grid_on(raster_of(tent(1.2)))
    with pytest.raises(InvalidParameterError, match="up_m, down_m >= 0"):
        VerticalBound(grid, raster_of(tent(1.2)), 0.5, -0.3, 0.25)
