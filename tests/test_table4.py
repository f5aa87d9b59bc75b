"""`forestnav reproduce table4 --quick`: 3D against 2D slices on a shared cloud, re-checked."""

from __future__ import annotations

import json

import numpy as np

from forestnav.batch import Store
from forestnav.maps import read_voxel_yaml
from forestnav.reproduce import table4
from forestnav.reproduce.runner import reproduce

from conftest import dense_path_free3, require_data


def test_table4_quick_rows_summary_report_and_figure(tmp_path, monkeypatch):
    require_data("forest", "TreeLS_square.laz")
    monkeypatch.setattr(table4, "PLANNERS_3D", {"astar": {}, "improved": {}})
    monkeypatch.setattr(table4, "PLANNERS_2D", {"improved": {}})
    doc = reproduce("table4", tmp_path, quick=True, repeats=1, progress=False, log=lambda m: None)
    rows = table4.read_rows4(tmp_path / "table4.csv")
    assert {(r["variant"], r["planner"]) for r in rows} == {
        ("3d", "astar"), ("3d", "improved"), ("slice", "improved"), ("band", "improved"),
    }  # fmt: skip
    assert all(r["success"] for r in rows) and all(r["map"] == "TreeLS_square" for r in rows)
    for r in rows:
        assert r["height_m"] == 2.0 and r["start_z"] == r["goal_z"]
        assert r["min_clearance_m"] > 0 and r["time_s"] > 0 and r["nodes"] > 0
        if r["variant"] != "3d":
            assert r["max_climb_deg"] == 0.0 and r["total_ascent_m"] == 0.0
        if r["planner"] == "improved" and r["variant"] == "3d":
            assert r["climb_limit_deg"] == 30.0 and r["max_climb_deg"] <= 30.0 + 1e-7
    s = doc["table4"]
    assert s["collisions"]["3d"] == 0 and s["collisions"]["band"] == 0
    assert set(s["maps"]["TreeLS_square"]) == {
        "3d:astar",
        "3d:improved",
        "slice:improved",
        "band:improved",
    }
    # the saved map and paths re-check independently (the 3D paths with the 0.2 m margin)
    meta = json.loads((tmp_path / "table4_paths.json").read_text())
    vm = read_voxel_yaml(tmp_path / meta["maps"]["TreeLS_square"])
    for key, paths in meta["paths"].items():
        for name in ("3d:astar", "3d:improved", "band:improved"):
            assert dense_path_free3(vm, np.asarray(paths[name]), table4.CLEARANCE_M), (key, name)
    md = (tmp_path / "report.md").read_text()
    assert "## Table 4" in md and "table4_TreeLS_square.png" in md
    assert (tmp_path / "table4_TreeLS_square.png").read_bytes()[:4] == b"\x89PNG"


def test_table4_through_the_store_resumes_without_rerunning(tmp_path, monkeypatch):
    require_data("forest", "TreeLS_square.laz")
    monkeypatch.setattr(table4, "PLANNERS_3D", {"astar": {}, "rrt": {"step": 5.0}})
    monkeypatch.setattr(table4, "PLANNERS_2D", {"improved": {}})
    logs: list[str] = []
    kw = {"quick": True, "repeats": 1, "progress": False, "log": logs.append}
    plain = tmp_path / "plain"
    reproduce("table4", plain, **kw)
    stored = tmp_path / "stored"
    reproduce("table4", stored, **kw, workers=0)
    store = stored / "runs.sqlite"
    expect = _strip(table4.read_rows4(plain / "table4.csv"))
    assert _strip(table4.read_rows4(stored / "table4.csv")) == expect  # the same CSV
    with Store(store) as s:
        rows = s.rows()
        first = {r["key"]: r["finished"] for r in rows}
    assert len(rows) == len(expect) == 4
    assert {(r["variant"], r["planner"]) for r in rows} == {
        ("3d", "astar"), ("3d", "rrt"), ("slice", "improved"), ("band", "improved"),
    }  # fmt: skip
    assert {r["start_z"] for r in rows} == {r["start_z"] for r in expect} == {7}
    assert {r["config"] for r in rows} == {
        "3d:astar clearance_m=0.2",
        "3d:rrt clearance_m=0.2 seed=0 step=5.0",
        "slice:improved clearance_m=0.2",
        "band:improved clearance_m=0.2",
    }  # the summary of the store keeps the variants apart
    assert all(r["height_m"] == 2.0 and r["max_climb_deg"] is not None for r in rows)
    paths = json.loads((stored / "table4_paths.json").read_text())
    assert paths == json.loads((plain / "table4_paths.json").read_text())

    # a second run with the same store reruns nothing of table 4
    logs.clear()
    (stored / "table4.csv").unlink()
    reproduce("table4", stored, **kw, workers=0)
    assert "table4: 4 of 4 runs already in the store" in logs
    with Store(store) as s:
        assert {r["key"]: r["finished"] for r in s.rows()} == first
        assert len(s.experiments()) == 1  # the second run started no invocation: nothing ran
    assert _strip(table4.read_rows4(stored / "table4.csv")) == expect
    assert json.loads((stored / "table4_paths.json").read_text()) == paths


TIMES = {"time_s", "search_time_s"}


def _strip(rows):
    return [{k: v for k, v in r.items() if k not in TIMES} for r in rows]
