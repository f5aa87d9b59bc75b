"""The planning page in real headless Chromium (Debian's package, driven by Playwright).

The server runs on 127.0.0.1 on a free port for this module and is stopped
afterwards. Outside CI the tests skip when Chromium or Playwright is missing;
in CI (``CI`` set) they fail instead, so they always run there.
"""

from __future__ import annotations

import json
import os
import shutil
import urllib.request
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("starlette")

from forestnav import GridMap
from forestnav.geometry import resample
from forestnav.maps import forest_map
from forestnav.registry import RECOMMENDED
from forestnav.serve import MapSession, create_app
from forestnav.serve.app import BackgroundServer

CHROMIUM = Path(os.environ.get("FORESTNAV_CHROMIUM", "/usr/bin/chromium"))
ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
#: bounded waits, milliseconds (the first plan may compile the kernels)
WAIT_MS = 30_000
START, GOAL = (8, 30), (230, 175)


def _playwright() -> Any:
    missing = []
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        missing.append("the playwright package (pip install playwright)")
    if not CHROMIUM.exists():
        missing.append(f"{CHROMIUM} (apt-get install chromium)")
    if missing:
        reason = "browser tests need " + " and ".join(missing)
        if os.environ.get("CI"):
            pytest.fail(reason + "; .ci/run installs chromium, so CI must have it")
        pytest.skip(reason)
    return sync_playwright


def _grid() -> GridMap:
    """The plantation map with an unknown strip along its right edge."""
    g = forest_map(seed=3)
    unknown = np.zeros(g.shape, bool)
    unknown[:, 238:] = True
    unknown &= ~g.occupancy
    return GridMap(g.occupancy | unknown, g.resolution, g.origin, meta={"unknown": unknown})


@pytest.fixture(scope="module")
def grid() -> GridMap:
    return _grid()


@pytest.fixture(scope="module")
def server(grid: GridMap) -> Iterator[BackgroundServer]:
    with BackgroundServer(create_app(MapSession(grid, name="plantation"))) as s:
        yield s


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    sync_playwright = _playwright()
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(CHROMIUM), headless=True, args=ARGS)
        yield b
        b.close()


class Page:
    """A fresh page on the server; records script errors and console errors."""

    def __init__(self, browser: Any, url: str, grid: GridMap) -> None:
        self.page = browser.new_page(viewport={"width": 1280, "height": 760})
        self.errors: list[str] = []
        self.page.on("pageerror", lambda e: self.errors.append(f"pageerror: {e}"))
        self.page.on(
            "console",
            lambda m: self.errors.append(f"console: {m.text}") if m.type == "error" else None,
        )
        self.url, self.grid = url, grid
        self.page.goto(url + "/", timeout=WAIT_MS)
        self.page.wait_for_selector("body[data-ready='1']", timeout=WAIT_MS)

    def point(self, x: float, y: float) -> tuple[float, float]:
        """Viewport position of cell (x, y)'s centre: the contract's uniform scale."""
        box = self.page.locator("#map").bounding_box()
        w, h = self.grid.width, self.grid.height
        return box["x"] + (x + 0.5) / w * box["width"], box["y"] + (y + 0.5) / h * box["height"]

    def click_cell(self, cell: tuple[int, int]) -> None:
        self.page.mouse.click(*self.point(*cell))

    def seq(self) -> int:
        return int(self.page.locator("#metrics").get_attribute("data-seq") or 0)

    def wait_answer(self, after: int) -> dict[str, str | None]:
        self.page.wait_for_function(
            f"Number(document.querySelector('#metrics').dataset.seq || 0) > {after}",
            timeout=WAIT_MS,
        )
        m = self.page.locator("#metrics")
        return {k: m.get_attribute(f"data-{k}") for k in ("status", "length", "planner")}

    def pixel(self, cell: tuple[float, float]) -> list[int]:
        """RGBA of the canvas at the centre of ``cell``."""
        rgba: list[int] = self.page.evaluate(
            """([x, y, w, h]) => {
                const c = document.getElementById('map');
                const px = Math.floor((x + 0.5) / w * c.width);
                const py = Math.floor((y + 0.5) / h * c.height);
                return Array.from(c.getContext('2d').getImageData(px, py, 1, 1).data);
            }""",
            [cell[0], cell[1], self.grid.width, self.grid.height],
        )
        return rgba


@pytest.fixture
def page(browser: Any, server: BackgroundServer, grid: GridMap) -> Iterator[Page]:
    p = Page(browser, server.url, grid)
    yield p
    p.page.close()
    assert p.errors == []


def page_params() -> dict[str, Any]:
    """What the page sends before the user changes a field: the margin a mission keeps."""
    from forestnav.export.vehicle import DEFAULT_UAV_RADIUS_M, mission_clearance

    return {"clearance_m": mission_clearance(None, DEFAULT_UAV_RADIUS_M)}


def api_plan(server: BackgroundServer, planner: str, params: dict[str, Any] | None = None) -> Any:
    params = page_params() if params is None else params
    body = {"start": list(START), "goal": list(GOAL), "planner": planner, "params": params}
    req = urllib.request.Request(server.url + "/api/plan", json.dumps(body).encode(), method="POST")
    with urllib.request.urlopen(req, timeout=60) as r:
        return json.loads(r.read())


def test_two_clicks_plan_and_match_the_api(page, server, tmp_path):
    assert page.page.locator("#planner").input_value() == RECOMMENDED
    box = page.page.locator("#map").bounding_box()  # one scale for x and y (to layout rounding)
    assert abs(box["width"] / page.grid.width * page.grid.height - box["height"]) < 0.5
    assert box["width"] > 400
    seq = page.seq()
    page.click_cell(START)
    page.click_cell(GOAL)
    shown = page.wait_answer(seq)
    expected = api_plan(server, RECOMMENDED)
    assert shown["status"] == expected["status"] == "success"
    assert shown["planner"] == RECOMMENDED
    assert float(shown["length"] or "nan") == expected["metrics"]["length"]
    # the path is drawn where its cells are: where no compared baseline runs close to
    # it (they are drawn too), its pixels are the planner's red
    dense = resample(expected["path"], 0.25)
    others = [resample(api_plan(server, n)["path"], 0.25) for n in ("astar", "theta_star")]
    away = [min(np.hypot(*(o - q).T).min() for o in others) for q in dense]
    mid = dense[int(np.argmax(away))]
    page.page.uncheck("#layer-mission")  # the mission's legs are drawn over the path
    r, g, b, _ = page.pixel(mid)
    assert r > 150 and g < 110 and b < 110, (r, g, b)
    table = page.page.locator("#metrics table").inner_text()
    for name in (RECOMMENDED, "astar", "theta_star"):  # the compared baselines
        assert name in table
    shot = tmp_path / "serve.png"
    page.page.screenshot(path=str(shot))
    assert shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    keep = os.environ.get("FORESTNAV_SCREENSHOTS")
    if keep:
        shutil.copy(shot, Path(keep) / "serve_test.png")


def test_switching_planners_replans(page, server):
    page.click_cell(START)
    seq = page.seq()
    page.click_cell(GOAL)
    page.wait_answer(seq)
    for planner in ("astar", "theta_star"):
        seq = page.seq()
        page.page.select_option("#planner", planner)
        shown = page.wait_answer(seq)
        expected = api_plan(server, planner)
        assert shown["planner"] == planner
        assert float(shown["length"] or "nan") == expected["metrics"]["length"]


def test_layers_toggle_on_the_canvas(page, grid):
    occ = grid.occupancy & ~grid.meta["unknown"]
    ys, xs = np.nonzero(occ[:, :230])
    obstacle = (int(xs[len(xs) // 2]), int(ys[len(ys) // 2]))
    free = (120, 100)
    assert not grid.occupancy[free[1], free[0]]
    unknown = (243, 60)
    assert page.pixel(obstacle)[:3] == [31, 42, 36]
    assert page.pixel(free)[:3] == [255, 255, 255]
    assert page.pixel(unknown)[:3] == [178, 184, 198]
    page.page.uncheck("#layer-obstacles")
    assert page.pixel(obstacle)[:3] == [255, 255, 255]
    page.page.uncheck("#layer-unknown")
    assert page.pixel(unknown)[:3] == [255, 255, 255]
    page.page.check("#layer-distance")
    page.page.wait_for_function(
        "([x, y]) => { const c = document.getElementById('map');"
        " return c.getContext('2d').getImageData(x, y, 1, 1).data[0] < 250; }",
        arg=[0, 0],
        timeout=WAIT_MS,
    )
    assert page.pixel(free)[:3] != [255, 255, 255]


def test_expanded_nodes_layer_shows_the_search(page, server, grid):
    from forestnav.serve.session import unpack_mask

    seq = page.seq()
    page.click_cell(START)
    page.click_cell(GOAL)
    page.wait_answer(seq)
    body = {"start": list(START), "goal": list(GOAL), "planner": RECOMMENDED}
    body["params"] = page_params()
    req = urllib.request.Request(
        server.url + "/api/expanded", json.dumps(body).encode(), method="POST"
    )
    with urllib.request.urlopen(req, timeout=60) as r:
        doc = json.loads(r.read())
    mask = unpack_mask(doc["mask"], grid.width, grid.height)
    # an expanded cell away from every drawn path
    shown_paths = (RECOMMENDED, "astar", "theta_star")
    paths = [resample(api_plan(server, n)["path"], 0.25) for n in shown_paths]
    ys, xs = np.nonzero(mask)
    far = [min(np.hypot(*(p - (x, y)).T).min() for p in paths) for x, y in zip(xs, ys, strict=True)]
    k = int(np.argmax(far))
    cell = (int(xs[k]), int(ys[k]))
    before = page.pixel(cell)[:3]
    page.page.check("#layer-expanded")
    page.page.wait_for_function(
        "document.querySelector('#metrics').dataset.expanded > 0", timeout=WAIT_MS
    )
    shown = page.page.locator("#metrics").get_attribute("data-expanded")
    assert (
        int(shown or 0)
        == doc["expanded"]
        == api_plan(server, RECOMMENDED)["metrics"]["nodes_expanded"]
    )
    r, g, b = page.pixel(cell)[:3]
    assert (r, g, b) != tuple(before) and r > 200 and b < 160, (before, (r, g, b))
    page.page.uncheck("#layer-expanded")
    assert page.pixel(cell)[:3] == before
    # a planner without a record says so, and nothing is requested (no console error)
    seq = page.seq()
    page.page.check("#layer-expanded")
    page.page.select_option("#planner", "rrt")
    page.wait_answer(seq)
    page.page.wait_for_function(
        "document.querySelector('#hint').textContent.includes('records no expanded cells')",
        timeout=WAIT_MS,
    )


def test_bad_parameter_shows_the_server_error(page):
    page.click_cell(START)
    page.click_cell(GOAL)
    page.wait_answer(0)
    page.page.click("#params-box summary")
    seq = page.seq()
    page.page.fill("#clearance_m-input", "-1")
    page.page.dispatch_event("#clearance_m-input", "change")
    shown = page.wait_answer(seq)
    assert shown["status"] is None
    assert "clearance_m must be in [0, inf) m" in page.page.locator("#error").inner_text()
    assert "invalid" in (page.page.locator("#clearance_m-input").get_attribute("class") or "")
    # the same line beside the field it names
    beside = page.page.locator("#params .field-error")
    assert beside.count() == 1 and "clearance_m must be in [0, inf) m" in beside.inner_text()
    assert beside.is_visible()
    # the browser logs the 400s; they are the expected answers, not script errors
    page.errors = [e for e in page.errors if "status of 400" not in e]


def test_mission_options_have_plain_labels_units_and_choices(page):
    """Each export option reads as words with its unit beside it; the library name
    (what ``--set`` and the Python API take) is shown small under the label."""
    label = page.page.locator('#mission-options label[data-name="altitude_m"]')
    assert label.count() == 1
    text = label.text_content() or ""
    assert text.startswith("Altitude") and "altitude_m" in text
    unit = (
        page.page.locator(
            '#mission-options .row:has(label[data-name="altitude_m"]) .unit'
        ).text_content()
        or ""
    )
    assert unit.strip().startswith("m")
    accel = page.page.locator('#mission-options label[data-name="max_lateral_accel_mps2"]')
    assert (accel.text_content() or "").startswith("Max lateral accel")
    frame = page.page.locator("#altitude_frame-input")
    assert frame.evaluate("e => e.tagName") == "SELECT"
    assert frame.evaluate("e => Array.from(e.options).map(o => o.text)") == ["relative", "terrain"]


def test_pointer_and_mission_download(page, server):
    page.page.mouse.move(*page.point(40, 25))
    assert page.page.locator("#pointer").inner_text().startswith("cell 40, 25")
    page.click_cell(START)
    page.click_cell(GOAL)
    page.wait_answer(0)
    with page.page.expect_download(timeout=WAIT_MS) as info:
        page.page.click("#downloads button[data-format='.csv']")
    got = Path(info.value.path()).read_bytes()
    body = {"start": list(START), "goal": list(GOAL), "planner": RECOMMENDED, "format": ".csv"}
    req = urllib.request.Request(
        server.url + "/api/mission", json.dumps(body).encode(), method="POST"
    )
    with urllib.request.urlopen(req, timeout=60) as r:
        assert got == r.read()
    assert info.value.suggested_filename == f"plantation_{RECOMMENDED}.csv"


def test_the_mission_of_the_path_is_shown(page, server, tmp_path):
    """The page shows the planned path's mission: the summary with its flight time, the
    waypoint list with altitudes and radii, and the altitude profile, as the API makes it."""
    page.click_cell(START)
    page.click_cell(GOAL)
    page.wait_answer(0)
    page.page.wait_for_function(
        "Number(document.querySelector('#mission-preview').dataset.waypoints || 0) > 0",
        timeout=WAIT_MS,
    )
    body = {"start": list(START), "goal": list(GOAL), "planner": RECOMMENDED}
    req = urllib.request.Request(
        server.url + "/api/mission/preview", json.dumps(body).encode(), method="POST"
    )
    with urllib.request.urlopen(req, timeout=60) as r:
        doc = json.loads(r.read())
    box = page.page.locator("#mission-preview")
    assert int(box.get_attribute("data-waypoints") or 0) == len(doc["waypoints"]) >= 2
    assert float(box.get_attribute("data-time-s") or 0) == doc["summary"]["flight"]["time_s"]
    text = box.inner_text()
    assert f"{doc['summary']['waypoints']} waypoints" in text and " Wh" in text
    assert "safety: every leg and corner keeps 0.55 m" in text
    assert box.get_attribute("data-route-differs") == "0" and "route:" not in text
    assert doc["route"] == api_plan(server, RECOMMENDED)["path"] and "ground_blocked" not in doc
    rows = page.page.locator("#waypoints tbody tr")
    assert rows.count() == len(doc["waypoints"])
    last = rows.nth(rows.count() - 1).locator("td").all_inner_texts()
    w = doc["waypoints"][-1]
    assert last[3] == f"{w['altitude_m']:.2f}" and last[4] == f"{w['acceptance_radius_m']:.2f}"
    # the profile is drawn: the flight line in the chosen planner's colour
    red = page.page.evaluate(
        """() => {
            const c = document.getElementById('profile');
            const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
            let n = 0;
            for (let i = 0; i < d.length; i += 4) {
                if (d[i] > 180 && d[i + 1] < 80 && d[i + 3] > 0) n++;
            }
            return n;
        }"""
    )
    assert red > 50
    page.page.screenshot(path=str(tmp_path / "mission.png"), full_page=True)
    if os.environ.get("FORESTNAV_KEEP_SCREENSHOTS"):  # to look at it
        Path(os.environ["FORESTNAV_KEEP_SCREENSHOTS"]).write_bytes(
            (tmp_path / "mission.png").read_bytes()
        )


def test_a_390_px_phone_gets_the_map_at_its_width_and_plans(browser, server, grid, tmp_path):
    """From 390 px up the map spans the screen's width (the controls below it), the two
    clicks plan, and the mission panel shows the mission."""
    p = Page(browser, server.url, grid)
    try:
        p.page.set_viewport_size({"width": 390, "height": 844})
        p.page.wait_for_timeout(200)  # the resize handler lays the map out again
        box = p.page.locator("#map").bounding_box()
        assert box["width"] >= 370 and box["x"] >= 0 and box["x"] + box["width"] <= 390
        aside = p.page.locator("aside").bounding_box()
        assert aside["y"] >= box["y"] + box["height"] - 1  # below the map, not beside it
        p.click_cell(START)
        p.click_cell(GOAL)
        shown = p.wait_answer(0)
        assert shown["status"] == "success"
        p.page.wait_for_function(
            "Number(document.querySelector('#mission-preview').dataset.waypoints || 0) > 0",
            timeout=WAIT_MS,
        )
        keep = os.environ.get("FORESTNAV_KEEP_SCREENSHOTS")
        p.page.screenshot(path=(keep + ".390.png") if keep else str(tmp_path / "390.png"))
        assert p.errors == []
    finally:
        p.page.close()


def test_typed_coordinates_and_dragging_the_goal(page, server, grid):
    """Start and goal typed in cells or in map metres plan as clicks do; dragging the goal
    marker moves the goal and plans again; a malformed value is answered beside its field."""
    seq = page.seq()
    page.page.fill("#start-input", f"{START[0]},{START[1]}")
    page.page.fill("#goal-input", f"{GOAL[0]},{GOAL[1]}")
    page.page.click("#query button[type=submit]")
    shown = page.wait_answer(seq)
    expected = api_plan(server, RECOMMENDED)
    assert (
        shown["status"] == "success"
        and float(shown["length"] or 0) == expected["metrics"]["length"]
    )
    # the same query in map metres: the cells' centres
    page.page.select_option("#query-units", "metres")
    assert page.page.input_value("#start-input") == ",".join(
        f"{v:.2f}" for v in grid.cell_to_world(np.array([START]))[0]
    )
    seq = page.seq()
    page.page.click("#query button[type=submit]")
    again = page.wait_answer(seq)
    assert again["length"] == shown["length"]
    # drag the goal ten cells left: the goal moves and the plan follows
    page.page.select_option("#query-units", "cells")
    seq = page.seq()
    page.page.mouse.move(*page.point(*GOAL))
    page.page.mouse.down()
    page.page.mouse.move(*page.point(GOAL[0] - 10, GOAL[1]), steps=5)
    page.page.mouse.up()
    moved = page.wait_answer(seq)
    assert page.page.input_value("#goal-input") == f"{GOAL[0] - 10},{GOAL[1]}"
    assert moved["status"] == "success" and moved["length"] != shown["length"]
    # a malformed value: one line beside the form, the field marked, no plan
    seq = page.seq()
    page.page.fill("#goal-input", "here")
    page.page.click("#query button[type=submit]")
    assert "goal must be two numbers" in page.page.locator("#error").inner_text()
    assert "invalid" in (page.page.locator("#goal-input").get_attribute("class") or "")
    assert page.seq() == seq
    page.page.fill("#goal-input", "999,5")
    page.page.click("#query button[type=submit]")
    assert "goal 999,5 lies off the map (cells)" in page.page.locator("#error").inner_text()


def test_wheel_zoom_and_pan_keep_clicks_on_their_cells(page, grid):
    """The wheel zooms about the pointer (the cell under it stays under it), a click on the
    zoomed map sets the cell under the pointer, a drag pans, and 'whole map' resets."""
    c = (60, 80)
    page.page.mouse.move(*page.point(*c))
    for _ in range(4):
        page.page.mouse.wheel(0, -100)
    page.page.wait_for_function(
        "Number(document.querySelector('#map').dataset.zoom) > 2", timeout=WAIT_MS
    )
    z = float(page.page.locator("#map").get_attribute("data-zoom") or 1)
    page.page.mouse.move(*page.point(*c))
    assert page.page.locator("#pointer").inner_text().startswith(f"cell {c[0]}, {c[1]}")
    # 40 screen pixels right are 40 / (z * cell size) cells at this zoom
    box = page.page.locator("#map").bounding_box()
    px_per_cell = box["width"] / grid.width * z
    x, y = page.point(*c)
    page.page.mouse.move(x + 40, y)
    want = int((c[0] + 0.5) + 40 / px_per_cell)
    got = page.page.locator("#pointer").inner_text().split(",")[0].removeprefix("cell ")
    assert abs(int(got) - want) <= 1
    # a click sets the cell under the pointer, not the unzoomed one
    page.page.mouse.click(x, y)
    assert page.page.input_value("#start-input") == f"{c[0]},{c[1]}"
    # a drag pans (the cell under the pointer changes) and is not a click
    page.page.mouse.move(x, y)
    page.page.mouse.down()
    page.page.mouse.move(x - 60, y, steps=6)
    page.page.mouse.up()
    page.page.mouse.move(x, y)
    panned = page.page.locator("#pointer").inner_text().split(",")[0].removeprefix("cell ")
    assert int(panned) > c[0] + 2
    assert page.page.input_value("#goal-input") == ""  # the drag set no goal
    page.page.click("#zoom-reset")
    assert page.page.locator("#map").get_attribute("data-zoom") == "1"


def test_typed_latlon_on_a_georeferenced_map(browser):
    """On a map with a projected CRS the start and goal can be typed as lat, lon; they land
    on the cells whose centres those coordinates name (through the page's georeference)."""
    import pyproj

    g = forest_map(seed=3)
    utm = GridMap(g.occupancy, g.resolution, (512000.0, 5260000.0), "EPSG:32632")
    to_ll = pyproj.Transformer.from_crs("EPSG:32632", "EPSG:4326", always_xy=True)

    def latlon(cell: tuple[int, int]) -> str:
        x, y = utm.cell_to_world(np.array([cell]))[0]
        lon, lat = to_ll.transform(x, y)
        return f"{lat:.8f},{lon:.8f}"

    with BackgroundServer(create_app(MapSession(utm, name="utm"))) as srv:
        p = Page(browser, srv.url, utm)
        try:
            p.page.select_option("#query-units", "latlon")
            seq = p.seq()
            p.page.fill("#start-input", latlon(START))
            p.page.fill("#goal-input", latlon(GOAL))
            p.page.click("#query button[type=submit]")
            assert p.wait_answer(seq)["status"] == "success"
            p.page.select_option("#query-units", "cells")
            assert p.page.input_value("#start-input") == f"{START[0]},{START[1]}"
            assert p.page.input_value("#goal-input") == f"{GOAL[0]},{GOAL[1]}"
            assert p.errors == []
        finally:
            p.page.close()


@pytest.fixture(scope="module")
def gaps() -> Iterator[tuple[GridMap, BackgroundServer]]:
    """A map over sloped ground whose straight plan crosses ground the export cannot use
    (the ground-gap tests' wall of 3 m gaps), served on 127.0.0.1."""
    from test_export_ground_gaps import grid_on, ground_of, slope, wall_of_gap

    g = grid_on(ground_of(slope, wall_of_gap))
    with BackgroundServer(create_app(MapSession(g, name="gaps"))) as srv:
        yield g, srv


MAGENTA = [0xD0, 0x00, 0xD0]  # the page's colour of a mission's legs and waypoints


def _preview_shown(p: Page, after: int = 0) -> None:
    p.page.wait_for_function(
        "Number(document.querySelector('#mission-preview').dataset.waypoints || 0) > 0 && "
        f"Number(document.querySelector('#mission-preview').dataset.seq || 0) > {after}",
        timeout=WAIT_MS,
    )


def _api_preview(srv: BackgroundServer, start: tuple[int, int], goal: tuple[int, int]) -> Any:
    body = {"start": list(start), "goal": list(goal), "planner": RECOMMENDED,
            "params": page_params(), "options": {}}  # fmt: skip
    req = urllib.request.Request(
        srv.url + "/api/mission/preview", json.dumps(body).encode(), method="POST"
    )
    with urllib.request.urlopen(req, timeout=60) as r:
        return json.loads(r.read())


def test_a_mission_round_unusable_ground_shows_the_legs_it_flies(browser, gaps, tmp_path):
    """Where the plan crosses ground the export cannot use, the mission goes round it: the
    preview says so (with the count of cells) and the map draws the mission's legs, magenta
    dashes with waypoint squares, where it flies; the layer switches off."""
    g, srv = gaps
    start, goal = (6, 30), (94, 30)
    p = Page(browser, srv.url, g)
    try:
        p.click_cell(start)
        p.click_cell(goal)
        assert p.wait_answer(0)["status"] == "success"
        _preview_shown(p)
        doc = _api_preview(srv, start, goal)
        box = p.page.locator("#mission-preview")
        assert box.get_attribute("data-route-differs") == "1"
        blocked = doc["ground_blocked"]["cells"]
        assert blocked > 0
        assert f"route: the mission goes round {blocked} cells over ground" in box.inner_text()
        inner = [w["cell"] for w in doc["waypoints"][1:-1]]
        assert inner, "the mission round the wall has turning waypoints"
        for cell in inner:
            assert p.pixel(cell)[:3] == MAGENTA, cell
        p.page.screenshot(path=str(tmp_path / "gaps.png"), full_page=True)
        if os.environ.get("FORESTNAV_KEEP_SCREENSHOTS"):  # to look at it
            Path(os.environ["FORESTNAV_KEEP_SCREENSHOTS"]).write_bytes(
                (tmp_path / "gaps.png").read_bytes()
            )
        p.page.uncheck("#layer-mission")
        assert all(p.pixel(cell)[:3] != MAGENTA for cell in inner)
        assert p.errors == []
    finally:
        p.page.close()


def test_the_legs_of_an_earlier_query_are_never_drawn(browser, gaps):
    """A new query's plan arrives before its mission's preview: until that preview comes,
    the map draws no legs (the earlier query's mission is not the one that would fly)."""
    g, srv = gaps
    start, goal, other = (6, 30), (94, 30), (6, 4)
    p = Page(browser, srv.url, g)
    held: list[Any] = []
    try:
        p.click_cell(start)
        p.click_cell(goal)
        p.wait_answer(0)
        _preview_shown(p)
        inner = [w["cell"] for w in _api_preview(srv, start, goal)["waypoints"][1:-1]]
        assert all(p.pixel(cell)[:3] == MAGENTA for cell in inner)
        # hold the next previews; plan a new goal
        p.page.route("**/api/mission/preview", lambda route: held.append(route))
        seq = p.seq()
        p.page.fill("#goal-input", f"{other[0]},{other[1]}")
        p.page.click("#query button[type=submit]")
        assert p.wait_answer(seq)["status"] == "success"
        # the plan is drawn before the page counts its answer: no legs now
        assert all(p.pixel(cell)[:3] != MAGENTA for cell in inner)
        # the held preview comes: the new mission's legs are drawn
        for _ in range(200):  # bounded: up to 10 s for the page's request
            if held:
                break
            p.page.wait_for_timeout(50)
        assert held, "the page asked for the new query's mission"
        assert all(p.pixel(cell)[:3] != MAGENTA for cell in inner)
        for route in held:
            route.continue_()
        p.page.unroute("**/api/mission/preview")
        _preview_shown(p, seq)
        now = _api_preview(srv, start, other)["waypoints"]
        mid = np.mean([now[0]["cell"], now[1]["cell"]], axis=0)  # on the first leg
        assert p.pixel(tuple(mid))[:3] == MAGENTA
        assert p.errors == []
    finally:
        p.page.close()
