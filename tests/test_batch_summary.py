"""What forestnav batch reads back: per-map summaries, per-map figures, the HTML page."""

from __future__ import annotations

import json
import math
import os
import struct
import textwrap
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

from forestnav import GridMap
from forestnav.batch import Store, summarize
from forestnav.batch.report import MAX_POINTS, metric_svg, summary_html
from forestnav.batch.summary import METRICS, by_map, figure_paths, format_summary
from forestnav.cli import main
from forestnav.maps.io import save_map


def run(map_, config, start, goal, status="success", length=None, **kw):
    """A store row as the tasks write it (only the columns the summary reads)."""
    ok = status == "success"
    return {
        "key": f"{map_}|{config}|{start}|{goal}|{kw.get('tag', '')}",
        "map": map_,
        "map_digest": kw.get("digest", "d" + map_),
        "planner": config.split()[0],
        "config": config,
        "start_x": start,
        "start_y": 0,
        "goal_x": goal,
        "goal_y": 0,
        "status": status,
        "success": int(ok),
        "length_m": length if ok else None,
        "total_turning_angle_deg": kw.get("turn", 10.0) if ok else None,
        "min_clearance_m": kw.get("clear", 0.5) if ok else None,
        "time_s": kw.get("time", 0.001),
        "expanded": kw.get("nodes", 100),
        "collision": 0 if ok else None,
    }


def rows_two_maps() -> list[dict]:
    a = [
        run("A.map", "p1", 0, 1, length=10.0, clear=0.4, time=0.002),
        run("A.map", "p1", 0, 2, length=20.0, clear=0.6, time=0.004),
        run("A.map", "p1", 0, 3, status="no_path", time=0.010),
        run("A.map", "p2 k=1", 0, 1, length=12.0, turn=30.0, time=0.001),
        run("A.map", "p2 k=1", 0, 2, length=18.0, turn=50.0, time=0.003),
        run("A.map", "p2 k=1", 0, 3, length=30.0, turn=70.0, time=0.005),
    ]
    b = [run("B.map", "p1", 5, 6, length=100.0, time=0.5)]
    # the same file name with other content: another map, never pooled with A.map
    a2 = [run("A.map", "p1", 0, 1, length=99.0, digest="ffff0000aaaa")]
    return a + b + a2


def test_summary_is_per_map_with_a_paired_length_comparison():
    s = {(x["map"], x["config"]): x for x in summarize(rows_two_maps())}
    assert list(s) == [  # maps and configurations in name order
        ("A.map [dA.map]", "p1"),
        ("A.map [dA.map]", "p2 k=1"),
        ("A.map [ffff0000]", "p1"),
        ("B.map", "p1"),
    ]
    p1, p2 = s["A.map [dA.map]", "p1"], s["A.map [dA.map]", "p2 k=1"]
    assert (p1["runs"], p1["success_rate"], p1["failures"]) == (3, 2 / 3, {"no_path": 1})
    assert p1["mean_length_m"] == 15.0 and p2["mean_length_m"] == 20.0
    assert p1["min_clearance_m"] == 0.4 and math.isclose(p1["mean_clearance_m"], 0.5)
    assert p2["mean_turning_deg"] == 50.0
    assert p1["median_time_s"] == 0.004  # every run that returned, the failed one too
    # queries 1 and 2 are solved by both: shortest 10 and 18
    assert p1["common"] == p2["common"] == 2
    assert math.isclose(p1["length_vs_best"], (10 / 10 + 20 / 18) / 2)
    assert math.isclose(p2["length_vs_best"], (12 / 10 + 18 / 18) / 2)
    # one configuration: nothing to compare with
    assert s["B.map", "p1"]["length_vs_best"] is None and s["B.map", "p1"]["common"] is None
    assert s["B.map", "p1"]["mean_length_m"] == 100.0
    assert s["A.map [ffff0000]", "p1"]["mean_length_m"] == 99.0


def test_text_table_per_map_marks_the_best_and_lists_failures():
    text = format_summary(summarize(rows_two_maps()))
    blocks = text.split("\n\n")
    assert len(blocks) == 3
    head, cols, p1, p2, failed, why = blocks[0].splitlines()
    assert head == (
        "map A.map [dA.map]: 6 runs, 2 planner configurations, 2 queries solved by every "
        "configuration (length/best)"
    )
    assert cols.split() == [
        "planner", "runs", "success", "time", "ms", "length", "m", "turning", "deg",
        "clearance", "m", "length/best", "nodes", "collisions", "errors",
    ]  # fmt: skip
    # p1 solved two queries, p2 three: their mean lengths average different queries and
    # are not ranked; length/best (over the two both solved) is
    assert p1.split()[:6] == ["p1", "3", "66.7%", "4", "15.00", "10.0"]
    assert p2.split()[:7] == ["p2", "k=1", "3", "100.0%*", "3*", "20.00", "50.0"]
    assert "1.0556*" in p1 and "1.1000" in p2
    assert (failed, why) == ("failed runs:", "  p1: no_path 1")
    assert "length/best" not in blocks[1].splitlines()[1]  # one configuration on B.map
    # the same solved queries: the means are ranked too (equal lengths are not)
    same = [r for r in rows_two_maps()[:6] if r["goal_x"] != 3]
    _, _, p1, p2 = format_summary(summarize(same)).splitlines()
    assert p1.split()[:6] == ["p1", "2", "100.0%", "3", "15.00", "10.0*"]
    assert p2.split()[:7] == ["p2", "k=1", "2", "100.0%", "2*", "15.00", "40.0"]


def _png_size(data: bytes) -> tuple[int, int]:
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", data[16:24])


@pytest.fixture(scope="module")
def two_map_store(tmp_path_factory):
    folder = tmp_path_factory.mktemp("two")
    occ = np.zeros((20, 30), bool)
    occ[3:17, 12] = True
    save_map(GridMap(occ, resolution=0.1), folder / "wall.yaml")
    occ2 = occ.copy()
    occ2[10, 3:9] = True
    save_map(GridMap(occ2, resolution=0.1), folder / "walls.yaml")
    spec = folder / "spec.yaml"
    spec.write_text(
        textwrap.dedent(
            """
            runs:
              - {map: wall.yaml, random: {count: 12, seed: 1, min_distance: 8}}
              - {map: walls.yaml, random: {count: 12, seed: 2, min_distance: 8}}
            planners:
              - {name: astar}
              - {name: theta_star, params: {clearance_m: 0.1}}
              - {name: rrt, params: {seed: 1, max_iterations: 40}}
            """
        )
    )
    store = folder / "runs.sqlite"
    assert main(["batch", str(spec), "--store", str(store), "--workers", "0", "--json"]) == 0
    return store


def test_plot_draws_one_readable_figure_per_map(two_map_store, tmp_path, capsys):
    capsys.readouterr()
    out = tmp_path / "dist.png"
    assert main(["batch", "--plot", str(two_map_store), str(out)]) == 0
    files = [tmp_path / "dist-wall.png", tmp_path / "dist-walls.png"]
    assert capsys.readouterr().out == "".join(f"wrote {f}\n" for f in files)
    assert sorted(tmp_path.iterdir()) == files
    for f in files:
        w, h = _png_size(f.read_bytes())
        # three configurations: a figure of a screen's size, not a strip
        assert 1000 <= w <= 2400 and 400 <= h <= 1200, (f.name, w, h)
    # one map picked: that file name itself
    one = tmp_path / "one.png"
    assert main(["batch", "--plot", str(two_map_store), str(one), "--map", "walls.yaml"]) == 0
    assert capsys.readouterr().out == f"wrote {one}\n" and one.is_file()
    # a PDF: one page per map
    pdf = tmp_path / "all.pdf"
    assert main(["batch", "--plot", str(two_map_store), str(pdf), "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == {"wrote": [str(pdf)]}
    data = pdf.read_bytes()
    assert data[:5] == b"%PDF-" and data.count(b"/Type /Page\n") + data.count(b"/Type /Page ") == 2


def test_summary_of_a_store_is_per_map_and_picks_maps(two_map_store, capsys):
    capsys.readouterr()
    assert main(["batch", "--summary", str(two_map_store), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert [(s["map"], s["config"]) for s in summary] == [
        (m, c)
        for m in ("wall.yaml", "walls.yaml")
        for c in ("astar", "rrt max_iterations=40 seed=1", "theta_star clearance_m=0.1")
    ]
    assert all(s["runs"] == 12 for s in summary)
    astar = [s for s in summary if s["config"] == "astar"]
    assert all(s["success_rate"] == 1.0 and s["length_vs_best"] >= 1.0 for s in astar)
    # RRT with 40 iterations fails some: its failures are counted by status
    rrt = [s for s in summary if s["planner"] == "rrt"]
    assert all(sum(s["failures"].values()) == round(12 * (1 - s["success_rate"])) for s in rrt)
    assert main(["batch", "--summary", str(two_map_store), "--map", "walls.yaml"]) == 0
    text = capsys.readouterr().out
    assert text.startswith("map walls.yaml: 36 runs") and "wall.yaml:" not in text


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--map", "nope.map"], "the store holds no map 'nope.map'; its maps: wall.yaml, walls"),
        (["--plot-to", "x.jpg"], ".png or .pdf"),
    ],
)
def test_reading_bad_options_are_one_line(two_map_store, tmp_path, argv, message, capsys):
    if argv[0] == "--plot-to":
        argv = ["--plot", str(two_map_store), str(tmp_path / argv[1])]
    else:
        argv = ["--plot", str(two_map_store), str(tmp_path / "x.png"), *argv]
    assert main(["batch", *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert list(tmp_path.iterdir()) == []


def test_figure_paths_keep_maps_apart():
    maps = by_map(rows_two_maps())
    names = [p.name for p in figure_paths("f.png", maps)]
    assert names == ["f-A-dA.map.png", "f-A-ffff0000.png", "f-B.png"]


# --------------------------------------------------------------------- the page
class _Page(HTMLParser):
    """The parts of the page the tests check: sections, tables, plots, points, references."""

    def __init__(self) -> None:
        super().__init__()
        self.sections: list[dict] = []
        self.refs: list[tuple[str, str, str]] = []
        self.tags: set[str] = set()
        self._metric: str | None = None
        self._inside = False

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        self.tags.add(tag)
        for k in ("src", "href", "action", "xlink:href"):
            if k in a:
                self.refs.append((tag, k, a[k] or ""))
        if tag == "section":
            self.sections.append({"rows": 0, "plots": {}, "points": {}, "outcome": {}})
            self._inside = True
        if not self._inside:
            return
        sec = self.sections[-1]
        if tag == "tr" and self._metric is None:
            sec["rows"] += 1
        if tag == "div" and "data-metric" in a:
            self._metric = a["data-metric"]
            sec["plots"][self._metric] = 0
        if tag == "circle" and self._metric:
            sec["points"][self._metric] = sec["points"].get(self._metric, 0) + 1
        if tag == "rect" and a.get("class") == "outcome":
            st = a["data-status"]
            sec["outcome"][st] = sec["outcome"].get(st, 0) + 1
        if tag == "svg" and self._metric:
            sec["plots"][self._metric] += 1

    def handle_endtag(self, tag):
        if tag == "section":
            self._inside = False
        if tag == "div" and self._metric:  # a plot's <div> holds no other <div>
            self._metric = None


def _page(path) -> _Page:
    p = _Page()
    p.feed(path.read_text())
    return p


def test_html_page_is_one_offline_file_with_a_plot_per_metric_and_map(
    two_map_store, tmp_path, capsys
):
    out = tmp_path / "arena.html"
    csv_path = tmp_path / "s.csv"
    argv = ["batch", "--summary", str(two_map_store), "--html", str(out), "--csv", str(csv_path)]
    assert main(argv) == 0
    assert capsys.readouterr().out.startswith("map wall.yaml: 36 runs")
    page = _page(out)
    # nothing outside the file: no script, style sheet, image or link but the page's anchors
    assert not page.tags & {"script", "link", "img", "iframe", "object", "embed"}
    assert page.refs and all(v.startswith("#") for _, _, v in page.refs), page.refs
    assert "http" not in out.read_text()
    with Store(two_map_store, create=False) as s:
        groups = by_map(s.iter_rows())
    assert len(page.sections) == len(groups) == 2
    for sec, mp in zip(page.sections, groups, strict=True):
        assert sec["rows"] == 1 + len(mp.configs)  # the table: a heading and a row each
        drawn = {m.key for m in METRICS if any(mp.values(m, c) for c in mp.configs)}
        assert set(sec["plots"]) == {"outcome"} | drawn
        assert {"time", "length", "turning", "clearance", "vs_best", "nodes"} <= drawn
        assert all(n == 1 for n in sec["plots"].values())
        for key in drawn:  # one point per value, every configuration
            assert sec["points"][key] == sum(len(mp.values(key, c)) for c in mp.configs), key
        # one bar piece per configuration and status
        assert sum(sec["outcome"].values()) == sum(len(mp.statuses(c)) for c in mp.configs)


def test_html_points_are_capped_and_say_so():
    rows = [run("big.map", "p", 0, i, length=1.0 + i % 17) for i in range(1000)]
    (mp,) = by_map(rows)
    svg, drawn = metric_svg(mp, METRICS[1])  # path length
    assert drawn == MAX_POINTS == svg.count("<circle")
    assert f"n=1000, {MAX_POINTS} drawn" in svg
    text = summary_html([mp])
    assert text.count("<section") == 1 and "no values" not in text


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--html", "page.txt"], "--html writes an .html file"),
        (["--csv", "missing/s.csv", "--html", "page.html"], "missing"),
    ],
)
def test_html_bad_output_is_one_line_and_writes_nothing(
    two_map_store, tmp_path, monkeypatch, argv, message, capsys
):
    monkeypatch.chdir(tmp_path)
    assert main(["batch", "--summary", str(two_map_store), *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert list(tmp_path.iterdir()) == []  # not the page either: both files or neither
    assert main(["batch", "--html", "page.html"]) == 2
    assert "--html goes with --summary" in capsys.readouterr().err


CHROMIUM = Path(os.environ.get("FORESTNAV_CHROMIUM", "/usr/bin/chromium"))


def test_html_page_renders_offline_in_a_browser(two_map_store, tmp_path):
    sync_playwright = pytest.importorskip("playwright.sync_api").sync_playwright
    if not CHROMIUM.exists():
        pytest.skip(f"{CHROMIUM} not found (apt-get install chromium)")
    out = tmp_path / "page.html"
    assert main(["batch", "--summary", str(two_map_store), "--html", str(out), "--json"]) == 0
    requested: list[str] = []
    errors: list[str] = []
    with sync_playwright() as p:
        browser = p.chromium.launch(
            executable_path=str(CHROMIUM), headless=True, args=["--no-sandbox", "--disable-gpu"]
        )
        try:
            page = browser.new_page(viewport={"width": 1400, "height": 900})
            page.on("request", lambda r: requested.append(r.url))
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto(out.as_uri(), timeout=30_000)
            boxes = page.eval_on_selector_all(
                "div.plot svg",
                "els => els.map(e => { const r = e.getBoundingClientRect(); "
                "return [r.width, r.height]; })",
            )
            points = page.eval_on_selector_all("circle.run", "els => els.length")
            tables = page.eval_on_selector_all("table.summary tr", "els => els.length")
            png = page.screenshot(full_page=True)
        finally:
            browser.close()
    assert requested == [out.as_uri()] and errors == []
    assert len(boxes) >= 2 * 7 and all(w > 300 and h > 60 for w, h in boxes)
    assert points > 200 and tables == 2 * 4
    w, h = _png_size(png)
    assert w == 1400 and h > 2000


def test_a_configuration_that_solves_nothing_marks_no_best_effort() -> None:
    """Failing at once takes the least time and nodes: that is no best. Success is still
    compared among all, and the rest among the configurations that solved something."""
    from forestnav.batch.summary import best_cells

    rows = [
        {"config": "a", "success_rate": 1.0, "median_time_s": 0.5, "mean_expanded": 90.0},
        {"config": "b", "success_rate": 0.5, "median_time_s": 0.2, "mean_expanded": 50.0},
        {"config": "c", "success_rate": 0.0, "median_time_s": 0.0, "mean_expanded": 0.0},
    ]
    rules = {"success_rate": "max", "median_time_s": "min", "mean_expanded": "min"}
    assert best_cells(rows, rules, set()) == [
        {"success_rate"},
        {"median_time_s", "mean_expanded"},
        set(),
    ]
    # when nothing solved anything, the failures are compared among themselves
    none = [{**r, "success_rate": 0.0} for r in rows]
    assert best_cells(none, rules, set())[2] == {"median_time_s", "mean_expanded"}
    assert best_cells(rows[:1], rules, set()) == [set()]
