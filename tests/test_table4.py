"""`forestnav reproduce table4 --quick`: 3D against 2D slices on a shared cloud, re-checked."""

from __future__ import annotations

import json

import numpy as np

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
