"""The HTTP API of ``forestnav serve``: parity with ``plan --json``, every bad request, threads."""

from __future__ import annotations

import base64
import json
import os
import signal
import subprocess
import sys
import time
import urllib.error
import urllib.request
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("starlette")
pytest.importorskip("uvicorn")
from starlette.testclient import TestClient

from forestnav import GridMap
from forestnav.cli.main import main
from forestnav.collision.checker import GridChecker
from forestnav.export.geo import georeference_for
from forestnav.maps import forest_map
from forestnav.maps.io import load_map, save_map
from forestnav.serialize import registry_json
from forestnav.serve import MapSession, create_app
from forestnav.serve.app import BackgroundServer
from forestnav.serve.session import unpack_mask

from conftest import grid_from, require_data

START, GOAL = [5, 20], [240, 180]


@pytest.fixture(scope="module")
def map_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("serve") / "forest.yaml"
    save_map(forest_map(seed=3), path)
    return path


@pytest.fixture(scope="module")
def session(map_file: Path) -> MapSession:
    return MapSession(load_map(map_file), name="forest")


@pytest.fixture(scope="module")
def client(session: MapSession) -> TestClient:
    return TestClient(create_app(session))


def untimed(doc: dict[str, Any]) -> dict[str, Any]:
    """A plan document without its wall times (the only part two runs may differ in)."""
    out = json.loads(json.dumps(doc))
    out.pop("stage_times", None)
    out.pop("compiled_code_load_s", None)  # the CLI's alone: its process loads the kernels
    out["metrics"].pop("time_s", None)
    return out


def cli_json(capsys: pytest.CaptureFixture[str], *argv: object) -> tuple[int, dict[str, Any]]:
    code = main([str(a) for a in argv])
    return code, json.loads(capsys.readouterr().out)


# ---------------------------------------------------------------- parity with the CLI
@pytest.mark.parametrize(
    ("planner", "params"),
    [
        ("astar", {}),
        ("improved", {"clearance_m": 0.2}),
        ("theta_star", {"prune": "paper", "smooth": True, "corner_cutting": True}),
        ("rrt", {"seed": 4}),
        ("weighted_astar", {"w": 2.0, "connectivity": 4}),
    ],
)
def test_plan_equals_cli_json(capsys, client, map_file, planner, params):
    sets = [a for k, v in params.items() for a in ("--set", f"{k}={str(v).lower()}")]
    code, expected = cli_json(
        capsys, "plan", map_file, "--start", "5,20", "--goal", "240,180",
        "--planner", planner, "--json", *sets,
    )  # fmt: skip
    body = {"start": START, "goal": GOAL, "planner": planner, "params": params}
    r = client.post("/api/plan", json=body)
    assert code == 0 and r.status_code == 200
    doc = r.json()
    assert doc["status"] == "success" and doc["metrics"]["length"] > 0
    assert untimed(doc) == untimed(expected)


def test_no_path_is_a_status_with_cli_parity(capsys, tmp_path):
    path = tmp_path / "split.npy"
    save_map(grid_from(["...#...", "...#...", "...#..."]), path)
    code, expected = cli_json(capsys, "plan", path, "--start", "0,0", "--goal", "6,2", "--json")
    client = TestClient(create_app(MapSession(load_map(path))))
    r = client.post("/api/plan", json={"start": [0, 0], "goal": [6, 2]})
    assert code == 1 and r.status_code == 200
    assert r.json()["status"] == "no_path"
    assert untimed(r.json()) == untimed(expected)


@pytest.mark.parametrize(
    ("start", "params", "status"),
    [
        ([3, 1], {}, "start_blocked"),  # the wall
        ([2, 1], {"clearance_m": 1.0}, "start_in_margin"),
    ],
)
def test_blocked_start_is_a_status(start, params, status):
    client = TestClient(create_app(MapSession(grid_from(["...#...", "...#...", "......."]))))
    r = client.post("/api/plan", json={"start": start, "goal": [6, 0], "params": params})
    assert r.status_code == 200
    doc = r.json()
    assert doc["status"] == status and doc["path"] == []
    assert f"{start[0]},{start[1]}" in doc["message"]


# --------------------------------------------------------------------- bad requests
GOOD = {"start": START, "goal": GOAL, "planner": "astar"}
BAD_PLANS = [
    (b"{bad json", 400, "not valid JSON"),
    (b"", 400, "must be a JSON object"),
    (b"[1, 2]", 400, "must be a JSON object"),
    (b'"astar"', 400, "must be a JSON object"),
    ({"start": START}, 400, "needs start and goal"),
    ({**GOOD, "speed": 3}, 400, "unknown field 'speed'"),
    ({**GOOD, "planner": "nope"}, 400, "unknown planner 'nope'"),
    ({**GOOD, "planner": 3}, 400, "planner must be a name"),
    ({**GOOD, "params": {"zz": 1}}, 400, "unknown parameter zz"),
    ({**GOOD, "params": [1]}, 400, "params must be a JSON object"),
    ({**GOOD, "params": {"clearance_m": -1}}, 400, "clearance_m must be in [0, inf) m"),
    ({**GOOD, "params": {"clearance_m": "far"}}, 400, "clearance_m must be a number"),
    ({**GOOD, "params": {"connectivity": 6}}, 400, "connectivity must be one of 4, 8"),
    ({**GOOD, "params": {"radius": {"r": 1}}}, 400, "radius must be a number"),
    ({**GOOD, "planner": "improved", "params": {"k": 1e999}}, 400, "must be finite"),
    ({**GOOD, "start": [246, 0]}, 400, "start 246,0 is off the 246x200 map"),
    ({**GOOD, "goal": [-1, 5]}, 400, "goal -1,5 is off the 246x200 map"),
    ({**GOOD, "start": [1.5, 2]}, 400, "integer cells"),
    ({**GOOD, "start": [1, 2, 3]}, 400, "start must be [x, y]"),
    ({**GOOD, "start": [True, 2]}, 400, "start must be [x, y]"),
    ({**GOOD, "start": "5,20"}, 400, "start must be [x, y]"),
    (b'{"start": [NaN, 1], "goal": [1, 1]}', 400, "integer cells"),
    (b'{"start": [1e999, 1], "goal": [1, 1]}', 400, "integer cells"),
    (b'{"start": [' + b"9" * 4000 + b', 1], "goal": [1, 1]}', 400, "is off the 246x200 map"),
    (b'{"start": [-' + b"9" * 4000 + b', 1], "goal": [1, 1]}', 400, "is off the 246x200 map"),
    (b'{"start": [' + b"9" * 5000 + b', 1], "goal": [1, 1]}', 400, "not valid JSON"),
    (b'{"start": [1, 1], "goal": [1, 1], "params": {"k": ' + b"9" * 4000 + b"}}", 400, "k"),
    (
        b'{"start": [1, 1], "goal": [3, 3], "params": {"max_expansions": 1' + b"0" * 4000 + b"}}",
        400,
        "max_expansions",
    ),
    (
        b'{"start": [1, 1], "goal": [3, 3], "planner": "rrt", "params": {"seed": 1'
        + b"0" * 4000
        + b"}}",
        400,
        "seed",
    ),
    (b"[" * 100_000 + b"]" * 100_000, 400, "not valid JSON"),
    (b" " * (1 << 20) + b"{}", 413, "request body over"),
]


@pytest.mark.parametrize(("body", "code", "text"), BAD_PLANS)
def test_bad_plan_request(client, body, code, text):
    data = body if isinstance(body, bytes) else json.dumps(body).encode()
    r = client.post("/api/plan", content=data)
    assert r.status_code == code
    err = r.json()["error"]
    assert text in err and "\n" not in err
    assert client.get("/api/planners").status_code == 200  # the server goes on


def test_bad_routes_and_methods(client):
    for method, url, code in [
        ("GET", "/api/plan", 405),
        ("POST", "/api/map", 405),
        ("GET", "/api/nothing", 404),
        ("GET", "/static/nothing.js", 404),
    ]:
        r = client.request(method, url)
        assert r.status_code == code and r.json()["error"]


def test_error_names_the_field(client):
    r = client.post("/api/plan", json={**GOOD, "params": {"clearance_m": -1}})
    assert r.json()["field"] == "clearance_m"


# ------------------------------------------------------------------ map and layers
def test_planners_is_the_registry(client):
    assert client.get("/api/planners").json() == registry_json()


def test_map_masks_keep_unknown_apart(tmp_path):
    occ = np.zeros((7, 9), bool)
    occ[3, 4] = True
    unknown = np.zeros_like(occ)
    unknown[:, 0] = True
    grid = GridMap(occ | unknown, 0.5, (10.0, 20.0), meta={"unknown": unknown}).inflate(0.5)
    doc = TestClient(create_app(MapSession(grid))).get("/api/map").json()
    assert (doc["width"], doc["height"], doc["resolution"], doc["origin"]) == (9, 7, 0.5, [10, 20])
    assert (unpack_mask(doc["unknown"], 9, 7) == unknown).all()
    assert (unpack_mask(doc["occupancy"], 9, 7) == grid.occupancy & ~unknown).all()
    assert (unpack_mask(doc["obstacles"], 9, 7) == (occ & ~unknown)).all()
    assert doc["georef"] is None and doc["crs"] is None


def test_map_without_unknown_or_inflation(client, session):
    doc = client.get("/api/map").json()
    assert doc["unknown"] is None and doc["obstacles"] is None
    assert (unpack_mask(doc["occupancy"], 246, 200) == session.grid.occupancy).all()


def test_margin_is_what_the_clearance_adds(client, session):
    r = client.get("/api/margin", params={"clearance_m": "0.4", "corner_cutting": "true"})
    margin = unpack_mask(r.json()["margin"], 246, 200)
    ch = GridChecker(session.grid, 0.4, corner_cutting=True)
    assert margin.any() and (margin == ch.occupancy & ~session.grid.occupancy).all()
    for query, text in [({"clearance_m": "-2"}, "clearance_m must be in"), ({"k": "1"}, "unknown")]:
        bad = client.get("/api/margin", params=query)
        assert bad.status_code == 400 and text in bad.json()["error"]


def test_distance_field_matches_the_checker(client, session):
    doc = client.get("/api/distance").json()
    q = np.frombuffer(base64.b64decode(doc["data"]), np.uint8).reshape(200, 246)
    cells = np.array([[5, 20], [100, 50], [240, 180], [17, 133]])
    expected = GridChecker(session.grid).clearance_at(cells)
    got = q[cells[:, 1], cells[:, 0]] / 255 * doc["max_m"]
    assert np.abs(got - expected).max() <= doc["max_m"] / 255 / 2 + 1e-9


def test_georef_fit_gives_lat_lon():
    grid = GridMap(np.zeros((50, 80), bool), 0.5, (500000.0, 5200000.0), crs="EPSG:32633")
    g = TestClient(create_app(MapSession(grid))).get("/api/map").json()["georef"]
    world = np.array([[500003.3, 5200001.1], [500039.0, 5200024.0]])
    lonlat = georeference_for(grid).to_lonlat(world)
    lon = g["lon"][0] + world @ np.array(g["lon"][1:])
    lat = g["lat"][0] + world @ np.array(g["lat"][1:])
    assert np.abs(lon - lonlat[:, 0]).max() < 1e-8 and np.abs(lat - lonlat[:, 1]).max() < 1e-8


# ------------------------------------------------------------------------- missions
@pytest.mark.parametrize(
    ("fmt", "options", "flags"),
    [
        (".csv", {}, []),
        (
            ".plan",
            {"geo_origin": "47.3,8.5,30", "altitude_m": 3.5},
            ["--geo-origin", "47.3,8.5,30", "--altitude", "3.5"],
        ),
        (
            ".waypoints",
            {"geo_origin": "47.3,8.5", "land": True},
            ["--geo-origin", "47.3,8.5", "--land"],
        ),
    ],
)
def test_mission_download_equals_cli_export(
    capsys, client, map_file, tmp_path, fmt, options, flags
):
    out = tmp_path / f"m{fmt}"
    code = main(
        ["plan", str(map_file), "--start", "5,20", "--goal", "240,180", "--planner", "improved",
         "--export", str(out), *flags]
    )  # fmt: skip
    capsys.readouterr()
    body = {"start": START, "goal": GOAL, "planner": "improved", "format": fmt, "options": options}
    r = client.post("/api/mission", json=body)
    assert code == 0 and r.status_code == 200
    assert r.content == out.read_bytes()
    assert r.headers["content-disposition"] == f'attachment; filename="forest_improved{fmt}"'


def test_mission_geojson_and_options(client):
    r = client.post(
        "/api/mission",
        json={**GOOD, "format": "geojson", "options": {"geo_origin": "47.3,8.5"}},
    )
    assert r.status_code == 200 and r.headers["content-type"].startswith("application/geo+json")
    assert json.loads(r.content)["geometry"]["type"] == "LineString"
    opts = client.get("/api/mission").json()
    assert opts["formats"] == [".plan", ".waypoints", ".geojson", ".csv"]
    alt = opts["options"]["altitude_m"]
    assert (alt["type"], alt["default"], alt["unit"], alt["min"], alt["max"]) == (
        "float",
        2.0,
        "m",
        0,
        500,
    )
    assert alt["min_open"] and not alt["max_open"] and alt["doc"].startswith("flight height")
    # choices come from the field's type; the page shows them as a list
    assert opts["options"]["autopilot"]["choices"] == ["px4", "ardupilot"]
    assert opts["georeferenced"] is False
    # the page may vouch for a flat site or bound the ground gap, but names no server file
    assert opts["options"]["flat_ground"]["type"] == "bool"
    assert opts["options"]["max_ground_gap_m"]["default"] == 10.0
    assert "ground_model" not in opts["options"]


@pytest.mark.parametrize(
    ("extra", "code", "text"),
    [
        ({"format": ".kml"}, 400, "format must be one of"),
        ({"format": ".plan"}, 400, "needs latitude/longitude but the map has no CRS"),
        ({"format": ".csv", "options": {"altitude": 2}}, 400, "unknown export option altitude"),
        ({"format": ".csv", "options": {"ground_model": "x.tif"}}, 400, "option ground_model"),
        ({"format": ".csv", "options": {"altitude_m": "high"}}, 400, "must be a float"),
        ({"format": ".csv", "options": {"altitude_m": -1}}, 400, "altitude_m"),
        ({"format": ".csv", "options": {"altitude_m": 10**400}}, 400, "must be finite"),
        ({"format": ".csv", "options": {"speed_mps": -(10**400)}}, 400, "speed_mps must be"),
        ({"format": ".csv", "options": [1]}, 400, "options must be a JSON object"),
        ({"format": ".csv", "params": {"zz": 1}}, 400, "unknown parameter zz"),
    ],
)
def test_bad_mission_request(client, extra, code, text):
    r = client.post("/api/mission", json={**GOOD, **extra})
    assert r.status_code == code and text in r.json()["error"]


def test_mission_preview_is_the_downloaded_mission(client):
    """The preview's waypoints are the mission's: the same lat/lon and altitudes as the
    GeoJSON download of the same request, with the summary and the radii."""
    opts = {"geo_origin": "47.3,8.5"}
    r = client.post("/api/mission/preview", json={**GOOD, "options": opts})
    assert r.status_code == 200
    doc = r.json()
    wps = doc["waypoints"]
    assert doc["planner"] == "astar" and doc["summary"]["waypoints"] == len(wps) >= 2
    assert doc["summary"]["flight"]["time_s"] > 0 and doc["summary"]["safety"]["ok"]
    gj = json.loads(
        client.post("/api/mission", json={**GOOD, "format": ".geojson", "options": opts}).content
    )
    coords = np.array(gj["geometry"]["coordinates"])
    np.testing.assert_allclose(coords[:, :2], [[w["lon"], w["lat"]] for w in wps], atol=1e-12)
    assert all(0 < w["acceptance_radius_m"] <= 0.5 for w in wps[1:-1])
    # no ground model: no profile; errors as for the download
    assert doc["profile"] is None
    bad = client.post("/api/mission/preview", json={**GOOD, "format": ".csv"})
    assert bad.status_code == 400 and "unknown field 'format'" in bad.json()["error"]


def test_mission_without_a_path_is_422():
    client = TestClient(create_app(MapSession(grid_from(["...#...", "...#...", "...#..."]))))
    r = client.post("/api/mission", json={"start": [0, 0], "goal": [6, 2], "format": ".csv"})
    assert r.status_code == 422 and r.json()["error"].startswith("no path to export")


# ---------------------------------------------------------------------- concurrency
def _post(url: str, body: Any) -> tuple[int, dict[str, Any]]:
    req = urllib.request.Request(
        url, json.dumps(body).encode(), {"Content-Type": "application/json"}, method="POST"
    )
    try:
        with urllib.request.urlopen(req, timeout=60) as r:
            return r.status, json.loads(r.read())
    except urllib.error.HTTPError as e:
        return e.code, json.loads(e.read())


def test_concurrent_requests_on_a_real_server(map_file):
    """Plans with fresh clearances (checkers built meanwhile) and bad requests, all at once."""
    grid = load_map(map_file)
    queries = [
        {"start": START, "goal": GOAL, "planner": p, "params": {"clearance_m": c}}
        for p in ("astar", "improved", "theta_star")
        for c in (0.0, 0.2, 0.25, 0.3)
    ]
    bad = [{"start": [999, 0], "goal": GOAL}, {"start": START, "goal": GOAL, "planner": "x"}]
    reference = MapSession(grid)
    expected = [untimed(reference.plan(q)) for q in queries]
    with BackgroundServer(create_app(MapSession(grid))) as server:
        with ThreadPoolExecutor(8) as pool:
            bodies = queries + bad * 3
            answers = list(pool.map(lambda b: _post(f"{server.url}/api/plan", b), bodies))
        assert [code for code, _ in answers] == [200] * len(queries) + [400] * len(bad) * 3
        assert [untimed(doc) for _, doc in answers[: len(queries)]] == expected
        with urllib.request.urlopen(f"{server.url}/api/map", timeout=10) as r:
            assert r.status == 200


def test_one_checker_per_setting_under_threads(session):
    with ThreadPoolExecutor(8) as pool:
        checkers = list(pool.map(lambda _: session.checker(0.35, False), range(16)))
    assert all(ch is checkers[0] for ch in checkers)


# ----------------------------------------------------------------------------- CLI
def test_serve_cli_bad_input(capsys, map_file):
    assert main(["serve", "missing.yaml"]) == 2
    assert "not found: missing.yaml" in capsys.readouterr().err
    assert main(["serve", str(map_file), "--band", "1:3"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (
        "forestnav serve: error: --band is an option for point clouds; forest.yaml is a map file"
    )
    assert main(["serve", str(map_file), "--port", "70000"]) == 2


def _serve_process(*args: str) -> tuple[subprocess.Popen[str], str]:
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(
        [sys.executable, "-m", "forestnav", "serve", *args, "--port", "0"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
    )  # fmt: skip
    assert proc.stdout is not None
    line = proc.stdout.readline()  # the URL line (the process ends on failure: EOF)
    if "http://" not in line:
        proc.kill()
        pytest.fail(f"no URL printed: {line!r} {proc.communicate(timeout=10)[1]}")
    return proc, line.split("http://")[1].split()[0].rstrip("/")


def _stop(proc: subprocess.Popen[str]) -> int:
    """Ctrl-C, as a user stops it; the pipes are drained and closed (bounded)."""
    proc.send_signal(signal.SIGINT)
    try:
        proc.communicate(timeout=20)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate(timeout=10)
    return proc.returncode


def test_serve_cli_prints_url_and_serves(map_file):
    proc, host = _serve_process(str(map_file))
    try:
        assert host.startswith("127.0.0.1:")
        deadline = time.monotonic() + 20
        while True:
            try:
                with urllib.request.urlopen(f"http://{host}/api/map", timeout=5) as r:
                    assert json.loads(r.read())["width"] == 246
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.05)
        with urllib.request.urlopen(f"http://{host}/", timeout=5) as r:
            assert b'<canvas id="map"' in r.read()
    finally:
        assert _stop(proc) == 0


def test_serve_cli_point_cloud_with_ingest_options():
    cloud = require_data("forest", "TreeLS_square.laz")
    proc, host = _serve_process(str(cloud), "--band", "1:3", "--cell", "0.1")
    try:
        with urllib.request.urlopen(f"http://{host}/api/map", timeout=10) as r:
            doc = json.loads(r.read())
        assert doc["resolution"] == 0.1 and doc["name"] == "TreeLS_square"
        code, plan = _post(f"http://{host}/api/plan", {"start": [30, 20], "goal": [150, 180]})
        assert code == 200 and plan["status"] == "success"
    finally:
        assert _stop(proc) == 0


# ------------------------------------------------------------- the expanded cells
@pytest.mark.parametrize(
    ("planner", "params"),
    [("astar", {}), ("improved", {"clearance_m": 0.2}), ("improved_bounded", {}),
     ("dijkstra", {"corner_cutting": True})],
)  # fmt: skip
def test_expanded_cells_are_the_plans_nodes(client, session, planner, params):
    body = {"start": START, "goal": GOAL, "planner": planner, "params": params}
    plan = client.post("/api/plan", json=body).json()
    r = client.post("/api/expanded", json=body)
    assert r.status_code == 200, r.text
    doc = r.json()
    grid = session.grid
    mask = unpack_mask(doc["mask"], grid.width, grid.height)
    # the very count of the plan; a cell is counted once however often it was expanded
    assert doc["expanded"] == plan["metrics"]["nodes_expanded"] > 0
    assert 0.95 * doc["expanded"] <= int(mask.sum()) <= doc["expanded"]
    assert mask[START[1], START[0]] and mask[GOAL[1], GOAL[0]]
    ch = GridChecker.for_map(grid, params.get("clearance_m", 0.0))
    assert not (mask & ch.occupancy).any()  # only free cells are expanded
    # the search's own path runs through expanded cells only (its last node excepted)
    raw = np.asarray(plan["stages"]["raw"] if "stages" in plan else plan["path"], int)
    assert mask[raw[:, 1], raw[:, 0]].all()


def test_expanded_cells_of_the_paper_search_outnumber_astar_s(client):
    """The figure the layer exists for: Eq. (3) as written floods the last third."""

    def count(planner: str) -> int:
        body = {"start": START, "goal": GOAL, "planner": planner, "params": {}}
        return int(client.post("/api/expanded", json=body).json()["expanded"])

    assert count("improved") > count("improved_bounded")


@pytest.mark.parametrize("planner", ["rrt", "theta_star", "apf"])
def test_planners_without_an_expansion_record_get_422(client, planner):
    body = {"start": START, "goal": GOAL, "planner": planner}
    r = client.post("/api/expanded", json=body)
    assert r.status_code == 422 and "records no expanded cells" in r.json()["error"]
    assert registry_json()[planner]["records_expanded"] is False
    assert registry_json()["astar"]["records_expanded"] is True


def test_every_planner_gets_its_own_colour_on_the_page():
    """The page colours the chosen planner and each compared one from one palette: it must
    hold a colour per planner, none of them the grid path's or the pruned polyline's."""
    import re

    from forestnav.registry import planner_names

    js = (Path(__file__).resolve().parents[1] / "src/forestnav/serve/static/app.js").read_text()
    palette = re.search(r"const PALETTE = \[(.*?)\];", js, re.S)
    assert palette is not None
    colours = re.findall(r'"(#[0-9a-fA-F]{6})"', palette.group(1))
    reserved = set(re.findall(r'(?:raw|pruned): \{ color: "(#[0-9a-fA-F]{6})"', js))
    assert len(reserved) == 2 and not reserved & set(colours)
    assert len(set(colours)) == len(colours) >= len(planner_names("grid"))


def test_missions_at_many_clearances_stay_in_the_sessions_bounded_cache(map_file) -> None:
    """A mission on ground that blocks nothing is planned on the session's own checker,
    so twelve clearances keep at most the session's bound of checkers (none on the map
    beyond the export's clearance-free one), and each plan equals the page's plan."""
    from forestnav.collision.checker import kept_checkers
    from forestnav.serve.session import _MAX_CHECKERS

    session = MapSession(load_map(map_file), name="forest")
    for k in range(12):
        clearance = 0.3 + 0.01 * k
        body = {**GOOD, "params": {"clearance_m": clearance}, "options": {"uav_radius_m": 0.25}}
        preview = session.mission_preview(body)
        assert preview["summary"]["safety"]["clearance_m"] == pytest.approx(clearance)
    assert len(session._checkers) <= _MAX_CHECKERS
    assert all(key[0] == 0.0 for key in kept_checkers(session.grid))
