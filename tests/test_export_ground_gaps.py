"""Exports over uncertain ground: the gap-widened margin, the largest gap, the planner's
blocked cells, height-normalised maps, terrain models and --flat-ground."""

from __future__ import annotations

import csv
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray
from scipy import ndimage

from forestnav.cli import main
from forestnav.collision import GridChecker
from forestnav.errors import ForestnavError, InvalidParameterError
from forestnav.export.altitude import (
    DEFAULT_MAX_GROUND_GAP_M,
    GAP_ERROR_PER_M,
    GAP_FREE_M,
    altitude_mode,
    gap_margin,
    vertical_profile,
)
from forestnav.export.mission import build_mission, ground_usable_map
from forestnav.export.options import ExportOptions
from forestnav.export.vehicle import DEFAULT_UAV_RADIUS_M, mission_clearance
from forestnav.maps import GridMap, load_map, save_ros_yaml
from forestnav.maps.terrain import GroundRaster, prj_text, write_esri_ascii

from conftest import require_data

RES = 0.5
H, W = 40, 100  # 20 x 50 m
X0, Y0 = 500_000.0, 4_000_000.0
UTM = "EPSG:32610"
BAND = (1.0, 3.0)
Field = Callable[[NDArray[np.float64], NDArray[np.float64]], NDArray[np.float64]]


def slope(x: NDArray[np.float64], y: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.asarray(300.0 + 0.05 * (x - X0) + 0.0 * y)


def ground_of(f: Field, gap: Field | None, *, normalised: bool = False) -> GroundRaster:
    """``f`` and the gaps ``gap`` at the centres of 1 m cells, one cell beyond the map."""
    rows, cols = int(H * RES) + 2, int(W * RES) + 2
    xs = X0 - 1.0 + np.arange(cols) + 0.5
    ys = Y0 - 1.0 + rows - 0.5 - np.arange(rows)
    gx, gy = np.meshgrid(xs, ys)
    g = None if gap is None else gap(gx, gy)
    return GroundRaster(f(gx, gy), 1.0, (X0 - 1.0, Y0 - 1.0), UTM, method="classified", gap=g,
                        normalised=normalised)  # fmt: skip


def grid_on(ground: GroundRaster | None, band: tuple[float, float] | None = BAND) -> GridMap:
    meta: dict[str, Any] = {} if band is None else {"band_m": band}
    return GridMap(np.zeros((H, W), bool), RES, (X0, Y0), UTM, meta=meta, ground=ground)


def uniform(value: float) -> Field:
    return lambda x, y: np.full(np.shape(x), value)


def save(grid: GridMap, path: Path) -> Path:
    band = grid.meta.get("band_m")
    save_ros_yaml(grid, path, extra=None if band is None else {"height_band_m": list(band)})
    return path


def plan(capsys: pytest.CaptureFixture[str], *argv: object) -> tuple[int, str, str]:
    code = main(["plan", *(str(a) for a in argv)])
    out, err = capsys.readouterr()
    return code, out, err


# ------------------------------------------------------ the widened margin
def ridge(height: float) -> Field:
    """The slope with a ridge ``height`` m high across it, 4 m wide, at 24.5 m.

    Its bends lie on lines through the ground cells' centres, so the bilinear ground
    is this ridge exactly.
    """
    return lambda x, y: slope(x, y) + height * np.clip(1.0 - np.abs(x - X0 - 24.5) / 2.0, 0, None)


def test_usable_gap_is_where_the_widened_margin_closes_the_band() -> None:
    mode = altitude_mode(grid_on(ground_of(slope, uniform(0.0))), ExportOptions())
    assert mode.usable_gap_m == pytest.approx(GAP_FREE_M + 0.5 / GAP_ERROR_PER_M)
    assert float(gap_margin(0.5, mode.usable_gap_m)) == pytest.approx(1.0)
    wide = altitude_mode(grid_on(ground_of(slope, uniform(0.0)), band=(1.0, 30.0)),
                         ExportOptions(altitude_m=15.0))  # fmt: skip
    assert wide.usable_gap_m == DEFAULT_MAX_GROUND_GAP_M


def test_the_verification_widens_the_margin_with_the_gap() -> None:
    # a 0.35 m ridge under a straight leg 2 m above the band's floor of 1 m: it fits the
    # 0.5 m margin, not the 0.85 m one of a 1.5 m gap
    leg = [[X0 + 10.25, Y0 + 9.75], [X0 + 40.25, Y0 + 9.75]]
    dense = grid_on(ground_of(ridge(0.35), uniform(0.5)))
    p = vertical_profile(altitude_mode(dense, ExportOptions()), leg)
    assert p.margin_m is not None and np.allclose(p.margin_m, 0.5)
    assert p.height_m.min() == pytest.approx(2.0 - 0.35, abs=1e-9)
    sparse = grid_on(ground_of(ridge(0.35), uniform(1.5)))
    with pytest.raises(
        ForestnavError, match=r"widened from 0\.5 m for a ground gap of 1\.5 m"
    ) as e:
        vertical_profile(altitude_mode(sparse, ExportOptions()), leg)
    assert "\n" not in str(e.value) and "0.85 m margin" in str(e.value)


def test_the_leg_splitting_keeps_the_widened_margin_and_the_mission_passes() -> None:
    sparse = grid_on(ground_of(ridge(0.35), uniform(1.5)))
    cells = np.column_stack([np.linspace(20, 80, 61), np.full(61, 20.0)])
    mission = build_mission(sparse, cells, ExportOptions(uav_radius_m=0))
    alt = mission.summary["altitude"]
    assert alt["legs_split_for_ground"] >= 1
    assert alt["max_ground_gap_along_m"] == pytest.approx(1.5)
    assert alt["max_vertical_margin_m"] == pytest.approx(0.85)
    # an independent look at the flight: the straight lines between the waypoints'
    # altitudes, every 2 cm, over the analytic ground
    world = mission.data.world
    rel = mission.data.relative_altitude_m
    home = float(ridge(0.35)(world[:1, 0], world[:1, 1])[0])
    for a, b, za, zb in zip(world[:-1], world[1:], rel[:-1], rel[1:], strict=True):
        t = np.linspace(0, 1, max(2, int(np.hypot(*(b - a)) / 0.02)))
        pts = a + t[:, None] * (b - a)
        h = home + za + t * (zb - za) - ridge(0.35)(pts[:, 0], pts[:, 1])
        assert h.min() >= BAND[0] + 0.85 - 1e-6 and h.max() <= BAND[1] - 0.85 + 1e-6


# ------------------------------------------------------------ the largest gap
def far_gap(value: float) -> Field:
    """Gap 0.5 m, but ``value`` over 20..30 m of x (NaN value: extrapolated ground)."""
    return lambda x, y: np.where(np.abs(x - X0 - 25.0) <= 5.0, value, 0.5)


def test_ground_beyond_the_largest_gap_is_refused_naming_where() -> None:
    leg = [[X0 + 5.25, Y0 + 9.75], [X0 + 45.25, Y0 + 9.75]]
    grid = grid_on(ground_of(slope, far_gap(12.0)), band=(0.0, 30.0))
    opts = {"altitude_m": 15.0, "vertical_margin_m": 0.0}  # the widened margin fits the band
    with pytest.raises(ForestnavError, match="more than max_ground_gap_m 10 m") as e:
        vertical_profile(altitude_mode(grid, ExportOptions(**opts)), leg)
    assert e.value.field == "max_ground_gap_m" and "near (500019." in str(e.value)
    ok = vertical_profile(altitude_mode(grid, ExportOptions(max_ground_gap_m=15.0, **opts)), leg)
    assert ok.gap_m is not None and float(ok.gap_m.max()) == 12.0
    assert float(np.max(ok.margin_m)) == pytest.approx(GAP_ERROR_PER_M * (12.0 - GAP_FREE_M))
    # extrapolated ground (no gap) is never flown over, whatever the largest gap
    extrapolated = grid_on(ground_of(slope, far_gap(np.nan)), band=(0.0, 30.0))
    with pytest.raises(ForestnavError, match="extrapolated past the last ground returns"):
        vertical_profile(altitude_mode(extrapolated, ExportOptions(max_ground_gap_m=99.0, **opts)),
                         leg)  # fmt: skip


def test_max_ground_gap_is_checked_and_excludes_nothing_else() -> None:
    for bad in (0.0, -1.0, 150.0, float("nan")):
        with pytest.raises(InvalidParameterError) as e:
            ExportOptions(max_ground_gap_m=bad)
        assert e.value.field == "max_ground_gap_m"
    with pytest.raises(InvalidParameterError, match="exclude each other"):
        ExportOptions(ground_model="dtm.tif", flat_ground=True)


# ---------------------------------------------------- the planner's blocked cells
def wall_of_gap(x: NDArray[np.float64], y: NDArray[np.float64]) -> NDArray[np.float64]:
    """Gap 3 m over 20..30 m of x below 14 m of y; 0.5 m elsewhere (a way round at the top)."""
    return np.asarray(np.where((np.abs(x - X0 - 25.0) <= 5.0) & (y - Y0 < 14.0), 3.0, 0.5))


def test_plan_export_plans_round_the_ground_it_cannot_use(capsys, tmp_path: Path) -> None:
    yaml_path = save(grid_on(ground_of(slope, wall_of_gap)), tmp_path / "m.yaml")
    code, out, err = plan(capsys, yaml_path, "--start", "6,30", "--goal", "94,30", "--json",
                          "--export", tmp_path / "m.csv")  # fmt: skip
    assert code == 0, err
    doc = json.loads(out)
    assert doc["ground_blocked"]["cells"] > 0
    alt = doc["export"]["altitude"]
    assert alt["max_ground_gap_along_m"] <= 0.5 + 1e-9  # went round, over dense ground
    path = np.asarray(doc["path_world"])
    assert (path[:, 1] - Y0).max() > 14.0
    # without --export nothing is blocked: the plan goes straight through
    code, out, _ = plan(capsys, yaml_path, "--start", "6,30", "--goal", "94,30", "--json")
    assert code == 0 and "ground_blocked" not in json.loads(out)


def test_the_pages_mission_goes_round_the_ground_as_plan_export_does(capsys, tmp_path) -> None:
    """The page's mission (preview and download) is planned on the mission's checker, as
    ``plan --export`` is: round the ground it cannot use, the same path; a start over such
    ground is the same refusal, before any search."""
    from forestnav.serve.session import MapSession

    grid = grid_on(ground_of(slope, wall_of_gap))
    yaml_path = save(grid, tmp_path / "m.yaml")
    code, out, err = plan(capsys, yaml_path, "--start", "6,30", "--goal", "94,30", "--json",
                          "--planner", "astar", "--export", tmp_path / "m.csv")  # fmt: skip
    assert code == 0, err
    cli = json.loads(out)
    session = MapSession(load_map(yaml_path), name="m")
    body = {"start": [6, 30], "goal": [94, 30], "planner": "astar", "options": {}}
    preview = session.mission_preview(body)
    assert preview["summary"]["altitude"]["max_ground_gap_along_m"] <= 0.5 + 1e-9
    world = np.array([w["world"] for w in preview["waypoints"]])
    assert (world[:, 1] - Y0).max() > 14.0  # went round, over dense ground
    assert preview["summary"]["waypoints"] == cli["export"]["waypoints"]
    # the page is told the mission's route and what it went round, as plan --json tells
    assert preview["route"] == cli["path"] and preview["ground_blocked"] == cli["ground_blocked"]
    margin = {"clearance_m": mission_clearance(None, DEFAULT_UAV_RADIUS_M)}  # the page's
    shown = session.plan({**{k: body[k] for k in ("start", "goal", "planner")}, "params": margin})
    assert shown["path"] != preview["route"]  # the plan shown goes straight through
    assert (np.array(shown["path_world"])[:, 1] - Y0).max() < 14.0
    data, _, _ = session.mission({**body, "format": "csv"})
    assert data == (tmp_path / "m.csv").read_bytes()  # the very file plan --export wrote
    with pytest.raises(InvalidParameterError, match="start 50,35 lies over ground the export"):
        session.mission_preview({**body, "start": [50, 35]})


def test_a_start_over_unusable_ground_is_a_one_line_error(capsys, tmp_path: Path) -> None:
    yaml_path = save(grid_on(ground_of(slope, wall_of_gap)), tmp_path / "m.yaml")
    code, out, err = plan(capsys, yaml_path, "--start", "50,35", "--goal", "94,30",
                          "--export", tmp_path / "m.csv")  # fmt: skip
    assert code == 2 and out == "" and not (tmp_path / "m.csv").exists()
    line = err.strip()
    assert "\n" not in line and "--start 50,35 lies over ground the export cannot use" in line
    assert "3.0 m away" in line and "--ground-model" in line


def test_an_old_map_without_gaps_is_taken_at_the_largest_gap(capsys, tmp_path: Path) -> None:
    yaml_path = save(grid_on(ground_of(slope, None)), tmp_path / "m.yaml")
    ground = load_map(yaml_path).ground
    assert ground is not None and ground.gap is None
    argv = ["--start", "6,30", "--goal", "94,30", "--export", tmp_path / "m.csv"]
    code, _, err = plan(capsys, yaml_path, *argv)
    assert code == 2 and "no gap grid" in err and "--max-ground-gap" in err
    code, out, err = plan(capsys, yaml_path, *argv, "--max-ground-gap", "1.5", "--json")
    assert code == 0, err
    alt = json.loads(out)["export"]["altitude"]
    assert alt["ground_gaps_known"] is False and alt["max_vertical_margin_m"] == pytest.approx(
        float(gap_margin(0.5, 1.5))
    )


# ------------------------------------------------------ height-normalised maps
def _write_dtms(folder: Path, f: Field) -> tuple[Path, Path]:
    """The same DTM as a GeoTIFF (EPSG GeoKeys) and an ESRI ASCII grid with its .prj."""
    tifffile = pytest.importorskip("tifffile")
    rows, cols, cell = 30, 60, 1.0
    left, top = X0 - 4.0, Y0 + 24.0
    xs = left + (np.arange(cols) + 0.5) * cell
    ys = top - (np.arange(rows) + 0.5) * cell
    gx, gy = np.meshgrid(xs, ys)
    e = np.asarray(f(gx, gy), np.float32)
    keys = [1, 1, 0, 3, 1024, 0, 1, 1, 1025, 0, 1, 1, 3072, 0, 1, 32610]
    tif = folder / "dtm.tif"
    tifffile.imwrite(tif, e, extratags=[
        (33550, "d", 3, (cell, cell, 0.0), False),
        (33922, "d", 6, (0.0, 0.0, 0.0, left, top, 0.0), False),
        (34735, "H", len(keys), keys, False),
    ])  # fmt: skip
    asc = folder / "dtm.asc"
    with asc.open("w") as fh:
        write_esri_ascii(GroundRaster(e.astype(np.float64), cell, (left, top - rows)), fh)
    asc.with_suffix(".prj").write_text(str(prj_text(UTM)))
    return tif, asc


def _csv(path: Path) -> list[dict[str, str]]:
    return list(csv.DictReader(path.read_text().splitlines()))


@pytest.mark.parametrize("ground", ["normalised", "none"])
def test_a_normalised_map_refuses_unless_given_the_terrain_or_flat_ground(
    capsys, tmp_path: Path, ground: str
) -> None:
    flat = ground_of(uniform(0.02), uniform(0.3), normalised=True) if ground != "none" else None
    yaml_path = save(grid_on(flat), tmp_path / "n.yaml")
    wpl = tmp_path / "m.waypoints"
    argv = ["--start", "6,30", "--goal", "94,10", "--export", tmp_path / "m.csv",
            "--export", wpl]  # fmt: skip

    def verify(*more: object) -> tuple[int, str]:
        code = main(["verify", str(wpl), "--map", str(yaml_path), *(str(m) for m in more)])
        return code, capsys.readouterr().err

    code, out, err = plan(capsys, yaml_path, *argv)
    assert code == 2 and out == "" and not (tmp_path / "m.csv").exists()
    line = err.strip()
    assert "\n" not in line and "--ground-model DTM.tif|DTM.asc" in line
    assert "--flat-ground" in line and "fly flat over the real terrain" in line
    # the user's word that the site is flat: M above take-off, and the summary says so
    code, out, err = plan(capsys, yaml_path, *argv, "--flat-ground", "--json")
    assert code == 0, err
    alt = json.loads(out)["export"]["altitude"]
    assert alt["flat_ground"] is True and alt["height_normalised_map"] is True
    assert alt["mode"].startswith("constant altitude above take-off: the site is flat")
    assert {float(r["alt_m"]) for r in _csv(tmp_path / "m.csv")} == {2.0}
    # verify judges it as the export did, given the same word; without it, it cannot
    code, err = verify()
    assert code == 2 and err.count("\n") == 1 and "cannot be judged over it" in err
    assert "--ground-model DTM.tif|DTM.asc" in err and "--flat-ground" in err
    assert verify("--flat-ground") == (0, "")
    # a terrain model: the altitudes follow it; GeoTIFF and ESRI grid alike
    tif, asc = _write_dtms(tmp_path, slope)
    alts = []
    for dtm in (tif, asc):
        code, out, err = plan(capsys, yaml_path, *argv, "--ground-model", dtm, "--json")
        assert code == 0, err
        alt = json.loads(out)["export"]["altitude"]
        assert alt["follows_ground"] and alt["ground_source"] == str(dtm)
        assert alt["flat_ground"] is False and f"terrain model {dtm}" in alt["mode"]
        rows = _csv(tmp_path / "m.csv")
        world = np.array([[float(r["world_x"]), float(r["world_y"])] for r in rows])
        rel = np.array([float(r["alt_m"]) for r in rows])
        want = 2.0 + slope(world[:, 0], world[:, 1]) - slope(world[:1, 0], world[:1, 1])
        np.testing.assert_allclose(rel, want, atol=2e-3)
        assert np.ptp(rel) > 1.5  # 0.05 x 40 m: the terrain, not the flat ground
        alts.append(rel)
        assert verify("--ground-model", dtm) == (0, "")
        assert verify("--flat-ground")[0] == 1  # over the slope, flown as if level: refused
    np.testing.assert_allclose(alts[0], alts[1], atol=1e-4)


def test_flat_ground_is_refused_for_a_map_of_real_terrain(capsys, tmp_path: Path) -> None:
    yaml_path = save(grid_on(ground_of(slope, uniform(0.5))), tmp_path / "m.yaml")
    code, _, err = plan(capsys, yaml_path, "--start", "6,30", "--goal", "94,30", "--flat-ground",
                        "--export", tmp_path / "m.csv")  # fmt: skip
    assert code == 2 and "drop --flat-ground" in err and not (tmp_path / "m.csv").exists()
    code, _, _ = plan(capsys, yaml_path, "--start", "6,30", "--goal", "94,30",
                      "--export", tmp_path / "m.waypoints")  # fmt: skip
    assert code == 0
    assert main(["verify", str(tmp_path / "m.waypoints"), "--map", str(yaml_path)]) == 0
    capsys.readouterr()
    assert main(["verify", str(tmp_path / "m.waypoints"), "--map", str(yaml_path),
                 "--flat-ground"]) == 2  # fmt: skip
    assert "drop --flat-ground" in capsys.readouterr().err
    with pytest.raises(SystemExit):  # argparse: the two exclude each other
        main(["plan", str(yaml_path), "--start", "6,30", "--goal", "94,30", "--flat-ground",
              "--ground-model", "x.tif"])  # fmt: skip
    capsys.readouterr()


def test_a_missing_terrain_model_is_a_one_line_error(capsys, tmp_path: Path) -> None:
    yaml_path = save(grid_on(ground_of(uniform(0.0), uniform(0.3), normalised=True)),
                     tmp_path / "n.yaml")  # fmt: skip
    code, _, err = plan(capsys, yaml_path, "--start", "6,30", "--goal", "94,30", "--ground-model",
                        tmp_path / "none.tif", "--export", tmp_path / "m.csv")  # fmt: skip
    assert code == 2 and "--ground-model file not found" in err and err.count("\n") == 1


# --------------------------------------------------------- a real sparse ALS plot
@pytest.mark.slow
@pytest.mark.parametrize("cell", ["0.5", "1"])
def test_sparse_als_plans_never_fail_for_lack_of_ground(capsys, tmp_path: Path, cell: str) -> None:
    """``lidR_Topography.laz``, about 0.1 ground returns per m2: seeded pairs of free cells in
    the largest stretch the export can fly, each planned and exported."""
    cloud = require_data("forest", "lidR_Topography.laz")
    yaml_path = tmp_path / "topo.yaml"
    assert main(["ingest", str(cloud), "--out", str(yaml_path), "--band", "1:3", "--cell", cell,
                 "--quiet"]) == 0  # fmt: skip
    grid = load_map(yaml_path)
    planning, usable = ground_usable_map(grid, ExportOptions())
    assert usable is not None and 0.2 < usable[~grid.occupancy].mean() < 0.95
    # the components of the mission's own checker (the default 0.55 m clearance)
    labels, _ = ndimage.label(~GridChecker.for_map(planning, 0.55).occupancy)
    largest = np.argmax(np.bincount(labels.ravel())[1:]) + 1
    ys, xs = np.nonzero(labels == largest)
    rng = np.random.default_rng(2024)
    for _ in range(6):
        i, j = rng.choice(len(xs), 2, replace=False)
        ends = ["--start", f"{xs[i]},{ys[i]}", "--goal", f"{xs[j]},{ys[j]}"]
        code, out, err = plan(capsys, yaml_path, *ends, "--json", "--export", tmp_path / "m.csv")
        assert code == 0, err
        alt = json.loads(out)["export"]["altitude"]
        assert alt["max_ground_gap_along_m"] <= altitude_mode(grid, ExportOptions()).usable_gap_m


# -------------------------------------------------------------- voxel maps
def test_a_voxel_map_of_a_normalised_cloud_is_refused_unless_flat_ground(tmp_path: Path) -> None:
    import forestnav.export.mission as m3
    from forestnav.collision.voxel import VoxelChecker
    from forestnav.maps.voxel import VoxelMap

    nz, ny, nx, res = 8, 10, 40, 0.5
    rows, cols = ny + 2, nx + 2
    flat = GroundRaster(np.zeros((rows, cols)), res, (X0 - res, Y0 - res), UTM,
                        gap=np.zeros((rows, cols)), normalised=True)  # fmt: skip
    vm = VoxelMap(np.zeros((nz, ny, nx), bool), res, (X0, Y0, 0.5), UTM,
                  {"height_band_m": (0.5, 4.5)}, ground=flat)  # fmt: skip
    path = np.array([[2, 5, 1], [37, 5, 6]], float)
    with pytest.raises(InvalidParameterError, match="height-normalised") as e:
        m3.build_mission(VoxelChecker.for_map(vm, 0.55), path)
    assert e.value.field == "ground_model" and e.value.also == ("flat_ground",)
    mission = m3.build_mission(
        VoxelChecker.for_map(vm, 0.55), path, ExportOptions(flat_ground=True)
    )
    alt = mission.summary["altitude"]
    assert alt["flat_ground"] is True and mission.data.ground_m is None
    assert alt["mode"].startswith("heights above take-off: the site is flat on the user's word")
    # a terrain model replaces the flat ground: the heights follow it
    tif, _ = _write_dtms(tmp_path, slope)
    mission = m3.build_mission(
        VoxelChecker.for_map(vm, 0.55), path, ExportOptions(ground_model=str(tif))
    )
    world = mission.data.world
    want = (
        mission.data.heights_m + slope(world[:, 0], world[:, 1]) - slope(world[:1, 0], world[:1, 1])
    )
    np.testing.assert_allclose(mission.data.altitude_m, want, atol=2e-3)
