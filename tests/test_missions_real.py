"""Random missions on the shared clouds, flown as the autopilot flies them, against the scan.

For each cloud (TLS, MLS, drone and sparse ALS at 0.5 and 1 m cells), seeded
random pairs in the largest stretch the export can fly are planned and exported
by the command line as a user would, read back by pymavlink and flown under the
flight model (straight legs, the corner triangles of each waypoint's
``param2``), independently of the package:

* the ground is the cloud's own, not the project's: a Delaunay TIN of the
  class-2 returns, or for the TLS plot (not classified) of the ground that
  a cloth-simulation filter (``cloth-simulation-filter``) finds among the
  returns below 1 m;
* the returns that count are those whose height above that ground lies in the
  band less the vertical margin (1.5..2.5 m: the heights the vehicle flies at);
  every leg and every corner must keep the clearance from each of them, exactly
  (point-to-segment and point-to-triangle distances);
* the flight (its altitude linear along each leg and over each corner) must
  stay in the band (1..3 m) above that ground: the vertical margin absorbs the
  two grounds' disagreement;
* no pair is refused for lack of ground.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pyproj
import pytest
from pymavlink import mavwp
from scipy.interpolate import LinearNDInterpolator
from scipy.spatial import cKDTree

from forestnav import GridChecker, load_map
from forestnav.cli import main
from forestnav.export.mission import ground_usable_map
from forestnav.export.options import ExportOptions

from conftest import require_data

BAND = (1.0, 3.0)
WINDOW = (1.5, 2.5)  # the band less the default 0.5 m vertical margin
CLEARANCE = 0.55  # the default mission clearance: the vehicle's 0.25 m + 0.3 m
ORIGIN = (47.0, 8.0)
PAIRS = 3

CASES: dict[str, dict[str, Any]] = {
    "tls": {"cloud": "treeiso_LPine1_demo.laz", "ingest": ["--cell", "0.1"], "ground": "csf"},
    "mls": {
        "cloud": "spanner_MLSSparseCloud.laz",
        "ingest": ["--cell", "0.1"],
        "ground": "class2",
        "plan": ["--flat-ground"],
    },
    "uas": {"cloud": "spanner_UAS_Clip.laz", "ingest": ["--cell", "0.1"], "ground": "class2"},
    "als-0.5": {
        "cloud": "lidR_Topography.laz",
        "ingest": ["--cell", "0.5", "--closing", "1"],
        "ground": "class2",
    },
    "als-1": {
        "cloud": "lidR_Topography.laz",
        "ingest": ["--cell", "1", "--closing", "1"],
        "ground": "class2",
    },
}


def _independent_ground(xyz: np.ndarray, classes: np.ndarray | None, how: str) -> Any:
    if how == "class2":
        assert classes is not None
        g = xyz[classes == 2]
    else:
        csf_mod = pytest.importorskip("CSF")
        low = xyz[xyz[:, 2] < np.percentile(xyz[:, 2], 1) + 1.0]
        csf = csf_mod.CSF()
        csf.params.bSloopSmooth = False
        csf.params.cloth_resolution = 0.5
        csf.params.rigidness = 3
        csf.setPointCloud(low)
        ground, rest = csf_mod.VecInt(), csf_mod.VecInt()
        csf.do_filtering(ground, rest, exportCloth=False)
        g = low[np.asarray(ground)]
    return LinearNDInterpolator(g[:, :2], g[:, 2])


def _to_world(grid, items) -> np.ndarray:
    lonlat = np.array([[w.y, w.x] for w in items])
    if grid.crs:
        tr = pyproj.Transformer.from_crs("EPSG:4326", grid.crs, always_xy=True)
        x, y = tr.transform(lonlat[:, 0], lonlat[:, 1])
        return np.column_stack([x, y])
    # the local tangent plane at --geo-origin, which places the map's lower-left corner
    aeqd = pyproj.CRS.from_proj4(
        f"+proj=aeqd +lat_0={ORIGIN[0]} +lon_0={ORIGIN[1]} +x_0=0 +y_0=0 +datum=WGS84 +units=m"
    )
    tr = pyproj.Transformer.from_crs("EPSG:4326", aeqd, always_xy=True)
    x, y = tr.transform(lonlat[:, 0], lonlat[:, 1])
    return np.column_stack([x, y]) + np.asarray(grid.origin)


def _point_segment(q: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    ll = float(ab @ ab)
    t = np.clip(((q - a) @ ab) / ll, 0, 1) if ll > 0 else np.zeros(len(q))
    return np.hypot(*(a + t[:, None] * ab - q).T)


def _point_triangle(q: np.ndarray, tri: np.ndarray) -> np.ndarray:
    a, b, c = tri
    d = np.minimum.reduce(
        [_point_segment(q, a, b), _point_segment(q, b, c), _point_segment(q, c, a)]
    )

    def side(u, v):
        return (v[0] - u[0]) * (q[:, 1] - u[1]) - (v[1] - u[1]) * (q[:, 0] - u[0])

    s1, s2, s3 = side(a, b), side(b, c), side(c, a)
    inside = ((s1 >= 0) & (s2 >= 0) & (s3 >= 0)) | ((s1 <= 0) & (s2 <= 0) & (s3 <= 0))
    return np.where(inside, 0.0, d)


@pytest.mark.slow
@pytest.mark.parametrize("case", sorted(CASES))
def test_random_missions_keep_the_clearance_and_the_band_over_the_scan(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], case: str
) -> None:
    laspy = pytest.importorskip("laspy")
    spec = CASES[case]
    cloud = require_data("forest", spec["cloud"])
    yaml_path = tmp_path / "map.yaml"
    band = f"{BAND[0]:g}:{BAND[1]:g}"
    assert main(["ingest", str(cloud), "--out", str(yaml_path), "--band", band, "--quiet",
                 *spec["ingest"]]) == 0  # fmt: skip
    grid = load_map(yaml_path)
    las = laspy.read(cloud)
    xyz = np.column_stack([np.asarray(las.x), np.asarray(las.y), np.asarray(las.z)])
    names = set(las.point_format.dimension_names)
    classes = np.asarray(las.classification) if "classification" in names else None
    ground = _independent_ground(xyz, classes, spec["ground"])
    height = xyz[:, 2] - ground(xyz[:, :2])
    flown = (height >= WINDOW[0]) & (height <= WINDOW[1])
    returns = xyz[flown, :2]
    tree = cKDTree(returns)
    # seeded pairs in the largest stretch of the mission's planning map
    opts = ExportOptions(flat_ground="--flat-ground" in spec.get("plan", []))
    planning, _ = ground_usable_map(grid, opts)
    labels = GridChecker.for_map(planning, CLEARANCE).components()
    largest = np.argmax(np.bincount(labels.ravel())[1:]) + 1
    ys, xs = np.nonzero(labels == largest)
    rng = np.random.default_rng(7)
    geo = [] if grid.crs else ["--geo-origin", f"{ORIGIN[0]},{ORIGIN[1]}"]
    for n in range(PAIRS):
        # far apart: a tenth of the stretch's extent at least
        for _ in range(100):
            i, j = rng.choice(len(xs), 2, replace=False)
            if np.hypot(xs[i] - xs[j], ys[i] - ys[j]) > 0.1 * (np.ptp(xs) + np.ptp(ys)):
                break
        wpl = tmp_path / f"m{n}.waypoints"
        ends = ["--start", f"{xs[i]},{ys[i]}", "--goal", f"{xs[j]},{ys[j]}"]
        argv = ["plan", str(yaml_path), *ends, "--planner", "improved", "--export", str(wpl),
                *geo, *spec.get("plan", [])]  # fmt: skip
        code = main(argv)
        err = capsys.readouterr().err
        assert code == 0, (case, n, err)
        loader = mavwp.MAVWPLoader()
        count = loader.load(str(wpl))
        items = [loader.wp(k) for k in range(1, count) if loader.wp(k).command == 16]
        home = loader.wp(0)
        world = _to_world(grid, items)
        alt = np.array([w.z for w in items])  # above home, which stands on the ground
        home_xy = _to_world(grid, [home])[0]
        home_ground = float(ground(home_xy[None])[0])
        # legs: clearance to the returns, and the height over the independent ground
        for a, b, za, zb in zip(world[:-1], world[1:], alt[:-1], alt[1:], strict=True):
            near = tree.query_ball_point((a + b) / 2, np.hypot(*(b - a)) / 2 + CLEARANCE)
            if near:
                d = _point_segment(returns[near], a, b).min()
                assert d >= CLEARANCE - 1e-6, (case, n, "leg", d)
            t = np.linspace(0, 1, max(2, int(np.hypot(*(b - a)) / 0.1)))
            pts = a + t[:, None] * (b - a)
            h = home_ground + za + t * (zb - za) - ground(pts)
            h = h[np.isfinite(h)]
            assert h.size == 0 or (h.min() >= BAND[0] and h.max() <= BAND[1]), (case, n, h.min())
        # corners: the triangle of each waypoint's acceptance radius
        for k in range(1, len(world) - 1):
            w, pa, pb = world[k], world[k - 1], world[k + 1]
            r = min(items[k].param2, np.hypot(*(pa - w)) / 2, np.hypot(*(pb - w)) / 2)
            tri = np.stack([w, w + (pa - w) * r / np.hypot(*(pa - w)),
                            w + (pb - w) * r / np.hypot(*(pb - w))])  # fmt: skip
            near = tree.query_ball_point(w, r + CLEARANCE)
            if near:
                d = _point_triangle(returns[near], tri).min()
                assert d >= CLEARANCE - 1e-6, (case, n, "corner", k, d)
            # the altitude linear over the triangle, the flight in the band above the ground
            la, lb = np.hypot(*(pa - w)), np.hypot(*(pb - w))
            f = home_ground + np.array([alt[k], alt[k] + r / la * (alt[k - 1] - alt[k]),
                                        alt[k] + r / lb * (alt[k + 1] - alt[k])])  # fmt: skip
            u, v = np.meshgrid(np.linspace(0, 1, 11), np.linspace(0, 1, 11))
            inside = (u + v) <= 1
            u, v = u[inside], v[inside]
            pts = tri[0] + u[:, None] * (tri[1] - tri[0]) + v[:, None] * (tri[2] - tri[0])
            h = f[0] + u * (f[1] - f[0]) + v * (f[2] - f[0]) - ground(pts)
            h = h[np.isfinite(h)]
            assert h.size == 0 or (h.min() >= BAND[0] and h.max() <= BAND[1]), (case, n, k)
