"""Real clouds with real slopes: every leg's height above the cloud's own ground, in the band.

The oracle is independent of the project's ground model: a Delaunay TIN of the
cloud's class-2 returns read with laspy (scipy's ``LinearNDInterpolator``), and
the mission read back by pymavlink, its positions projected to the cloud's CRS by
pyproj. The flight is the straight 3D line between waypoints, its altitude the
WPL's relative altitude above the ground at home.
"""

from __future__ import annotations

import json
from pathlib import Path

import geojson
import numpy as np
import pyproj
import pytest
from numpy.typing import NDArray
from pymavlink import mavwp

from forestnav.cli import main

from conftest import require_data
from qgc import load_plan

BAND = (1.0, 3.0)
ALTITUDE = 2.0

CASES = {
    # ALS over 26 m of relief, no vertical datum in the header; from the lowest to the
    # highest cell of the second largest stretch whose ground returns are dense enough
    # for the band (0.1 returns per m2: much of the plot is not, and plan --export
    # blocks it), on the map of the whole scan; the largest stretch's pair needs a
    # corner tighter than PX4 cuts
    "lidR_Topography.laz": {
        "ingest": ["--cell", "0.5", "--closing", "1"],
        "start": "227,339",
        "goal": "277,447",
        "clearance": "0.5",
        "crs": "EPSG:2949",
        "datum": False,
    },
    # drone lidar, compound CRS NAD83(2011) / UTM 12N + NAVD88 height, z not normalised
    "spanner_UAS_Clip.laz": {
        "ingest": ["--cell", "0.1"],
        "start": "21,232",
        "goal": "250,32",
        "clearance": "0.3",
        "crs": "EPSG:6341",
        "datum": True,
    },
}


def _class2_tin(cloud: Path) -> object:
    laspy = pytest.importorskip("laspy")
    from scipy.interpolate import LinearNDInterpolator

    las = laspy.read(cloud)
    ground = np.asarray(las.classification) == 2
    xy = np.column_stack([np.asarray(las.x)[ground], np.asarray(las.y)[ground]])
    return LinearNDInterpolator(xy, np.asarray(las.z)[ground])


def _legs(
    world: NDArray[np.float64], alt: NDArray[np.float64], step: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Points every ``step`` metres along the straight legs, and the flight's altitude there."""
    pts, zs = [], []
    for a, b, za, zb in zip(world[:-1], world[1:], alt[:-1], alt[1:], strict=True):
        n = max(1, int(np.ceil(np.hypot(*(b - a)) / step)))
        t = np.linspace(0.0, 1.0, n + 1)
        pts.append(a + t[:, None] * (b - a))
        zs.append(za + t * (zb - za))
    return np.concatenate(pts), np.concatenate(zs)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(CASES))
def test_every_leg_keeps_the_band_over_the_clouds_own_ground(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], name: str
) -> None:
    case = CASES[name]
    cloud = require_data("forest", name)
    yaml = tmp_path / "map.yaml"
    band = f"{BAND[0]:g}:{BAND[1]:g}"
    assert main(["ingest", str(cloud), "--out", str(yaml), "--band", band, "--quiet",
                 *case["ingest"]]) == 0  # fmt: skip
    files = [tmp_path / f"m{ext}" for ext in (".waypoints", ".plan", ".geojson", ".csv")]
    argv = ["plan", str(yaml), "--start", case["start"], "--goal", case["goal"],
            "--planner", "improved", "--set", f"clearance_m={case['clearance']}",
            "--altitude", f"{ALTITUDE:g}"]  # fmt: skip
    assert main([*argv, *(x for f in files for x in ("--export", str(f)))]) == 0
    out = capsys.readouterr().out
    datum = "NAVD88" if case["datum"] else "unknown vertical datum"
    assert f"altitudes follow the ground model ({datum}, m)" in out

    loader = mavwp.MAVWPLoader()
    n = loader.load(str(files[0]))
    items = [loader.wp(k) for k in range(n)]
    waypoints = [w for w in items if w.command == 16 and w.seq > 0]
    assert {w.frame for w in waypoints} == {3}
    lat = np.array([w.x for w in waypoints])
    lon = np.array([w.y for w in waypoints])
    rel = np.array([w.z for w in waypoints])
    to_map = pyproj.Transformer.from_crs("EPSG:4326", case["crs"], always_xy=True)
    world = np.column_stack(to_map.transform(lon, lat))
    assert np.hypot(*(world[-1] - world[0])) > 30.0  # a long query, across the slope

    tin = _class2_tin(cloud)
    home_ground = float(tin(world[:1])[0])  # the vehicle is armed on the ground at home
    assert np.ptp(rel) > 3.0  # the mission climbs or descends with the terrain
    # every waypoint ...
    at_waypoints = home_ground + rel - tin(world)
    # ... and every leg, every 5 cm, above the cloud's own class-2 ground
    pts, flight = _legs(world, home_ground + rel, 0.05)
    height = flight - tin(pts)
    assert np.isfinite(height).all() and np.isfinite(at_waypoints).all()
    assert BAND[0] <= at_waypoints.min() and at_waypoints.max() <= BAND[1]
    assert BAND[0] <= height.min() and height.max() <= BAND[1], (height.min(), height.max())

    # home's altitude: the ground AMSL with a datum (the WPL's item 0, the .plan's home)
    plan = load_plan(json.loads(files[1].read_text()))
    if case["datum"]:
        assert items[0].z == pytest.approx(home_ground, abs=0.3)
        assert plan["home"][2] == pytest.approx(home_ground, abs=0.3)
        coords = np.array(json.loads(files[2].read_text())["geometry"]["coordinates"])
        assert coords.shape[1] == 3
        np.testing.assert_allclose(coords[:, 2] - rel, coords[0, 2] - rel[0], atol=1e-6)
    else:
        assert items[0].z == 0.0 and plan["home"][2] == 0.0
    assert geojson.loads(files[2].read_text()).is_valid
    relative = [p[6] for cmd, _, p, _, _ in plan["items"] if cmd == 16]
    np.testing.assert_allclose(relative, rel, atol=1e-6)
    # and forestnav verify, the mission's reader, passes both files over the cloud
    for f in files[:2]:
        assert main(["verify", str(f), "--map", str(yaml), "--cloud", str(cloud),
                     "--clearance", case["clearance"]]) == 0, capsys.readouterr().err  # fmt: skip


def test_the_readme_topography_mission_passes_verify(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The README's mission over the Topography plot, read back by ``forestnav verify``
    with the cloud: accepted, as the export accepted it. Some of its corners' ground
    samples lie on the ground cells' centre lines, next to cells with wide ground gaps;
    read back from the file they lie a rounding off the lines, where the writer's rule
    (every cell with a weight above 0 counts) would add those gaps and refuse them."""
    cloud = require_data("forest", "lidR_Topography.laz")
    yaml = tmp_path / "topo.yaml"
    assert main(["ingest", str(cloud), "--out", str(yaml), "--band", "1:3", "--cell", "0.5",
                 "--closing", "1", "--quiet"]) == 0  # fmt: skip
    mission = tmp_path / "mission_topo.plan"
    assert main(["plan", str(yaml), "--start", "283,378", "--goal", "450,241", "--planner",
                 "improved", "--set", "clearance_m=0.5", "--altitude", "2", "--export",
                 str(mission)]) == 0  # fmt: skip
    capsys.readouterr()
    argv = ["verify", str(mission), "--map", str(yaml), "--cloud", str(cloud), "--clearance",
            "0.5"]  # fmt: skip
    assert main(argv) == 0, capsys.readouterr().err
    assert "verdict   keeps the clearance and the band" in capsys.readouterr().out
