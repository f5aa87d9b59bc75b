"""``forestnav.job``: the one flow of ``forestnav plan`` for a grid and a voxel map."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import forestnav.job as job_mod
from forestnav.cli import main
from forestnav.errors import ForestnavError, InvalidParameterError, ProblemError
from forestnav.export.options import ExportOptions
from forestnav.job import PlanJob, run_plan_job
from forestnav.maps import GridMap, VoxelMap, save_map, save_voxel_map


def _grid(tmp_path: Path) -> Path:
    occ = np.zeros((40, 40), bool)
    occ[8:32, 20] = True
    save_map(GridMap(occ, resolution=0.1), tmp_path / "g.yaml")
    return tmp_path / "g.yaml"


def _voxels(tmp_path: Path) -> Path:
    occ = np.zeros((6, 30, 30), bool)
    occ[:, 5:25, 15] = True
    save_voxel_map(VoxelMap(occ, resolution=0.2), tmp_path / "v.yaml")
    return tmp_path / "v.yaml"


def _no_search(*a: Any, **k: Any) -> Any:
    raise AssertionError("the search ran")


def test_a_job_plans_a_grid_and_a_voxel_map_the_way_the_cli_does(tmp_path, capsys) -> None:
    """The library's job and ``forestnav plan --json`` give the same document (times
    apart), on a grid and on a voxel map."""
    for path, start, goal in (
        (_grid(tmp_path), (2, 20), (38, 20)),
        (_voxels(tmp_path), (2, 15, 2), (28, 15, 2)),
    ):
        out = run_plan_job(PlanJob(path, start, goal, "improved_bounded"))
        assert out.result.ok and out.margin_m is None and out.figure_error is None
        assert out.result.path.shape[1] == len(start)
        q = ",".join(str(v) for v in start), ",".join(str(v) for v in goal)
        code = main(["plan", str(path), "--start", q[0], "--goal", q[1], "--planner",
                     "improved_bounded", "--json"])  # fmt: skip
        doc = json.loads(capsys.readouterr().out)
        assert code == 0
        for d in (doc, out.doc):
            for key in ("compiled_code_load_s", "stage_times"):
                d.pop(key)
            d["metrics"].pop("time_s")
        assert json.loads(json.dumps(out.doc)) == doc


def test_an_export_under_the_vehicles_radius_is_refused_before_the_search(
    tmp_path, monkeypatch
) -> None:
    """A clearance below the vehicle's radius stops the job before any search, on a grid
    and on a voxel map, and writes nothing."""
    monkeypatch.setattr(job_mod, "run_planner", _no_search)
    for path, start, goal in (
        (_grid(tmp_path), (2, 20), (38, 20)),
        (_voxels(tmp_path), (2, 15, 2), (28, 15, 2)),
    ):
        job = PlanJob(
            path, start, goal, "astar", {"clearance_m": "0.1"},
            files=(tmp_path / "m.csv",), options=ExportOptions(uav_radius_m=0.5),
        )  # fmt: skip
        with pytest.raises(InvalidParameterError, match="less than the vehicle's radius"):
            run_plan_job(job)
        assert not (tmp_path / "m.csv").exists()


def test_an_export_gets_the_vehicles_margin_when_none_is_given(tmp_path) -> None:
    """Without ``clearance_m`` an export plans with the vehicle's radius plus the safety
    margin, and says so; the path keeps it from the raw obstacles."""
    out = run_plan_job(PlanJob(_grid(tmp_path), (2, 20), (38, 20), "astar",
                               files=(tmp_path / "m.csv",),
                               options=ExportOptions(uav_radius_m=0.2)))  # fmt: skip
    assert out.margin_m is not None and float(out.margin_m) > 0.2
    assert out.metrics["min_clearance_m"] >= float(out.margin_m) - 1e-9
    assert (tmp_path / "m.csv").is_file() and out.doc["export"]["files"]


@pytest.mark.parametrize(
    ("start", "frame", "error", "needle"),
    [
        ((2.5, 20), "cells", ProblemError, "integer cell coordinates"),
        ((99.0, 2.0), "world", ProblemError, "lies off the map"),
        ((1e300, 2.0), "world", ProblemError, "far off the map"),
        ((47.0, 8.0), "latlon", ProblemError, "has no CRS"),
        ((2, 20), "polar", InvalidParameterError, "frame must be one of"),
    ],
)
def test_a_bad_query_is_one_error_before_the_search(
    tmp_path, monkeypatch, start, frame, error, needle
) -> None:
    monkeypatch.setattr(job_mod, "run_planner", _no_search)
    with pytest.raises(error, match=needle):
        run_plan_job(PlanJob(_grid(tmp_path), start, (38, 20), "astar", frame=frame))


def test_the_kind_told_by_the_caller_is_used_and_a_bad_one_refused(tmp_path, monkeypatch) -> None:
    path = _grid(tmp_path)
    told = run_plan_job(PlanJob(path, (2, 20), (38, 20), "astar", kind="grid"))
    found = run_plan_job(PlanJob(path, (2, 20), (38, 20), "astar"))
    assert np.array_equal(told.result.path, found.result.path)
    assert {**told.metrics, "time_s": 0} == {**found.metrics, "time_s": 0}
    # the file is not read again to tell its kind
    monkeypatch.setattr(job_mod, "is_voxel_map_file", _no_search)
    assert run_plan_job(PlanJob(path, (2, 20), (38, 20), "astar", kind="grid")).result.ok
    monkeypatch.setattr(job_mod, "run_planner", _no_search)
    with pytest.raises(InvalidParameterError, match="kind must be one of grid, voxel"):
        run_plan_job(PlanJob(path, (2, 20), (38, 20), "astar", kind="3d"))


def test_a_figure_not_named_png_is_refused_before_the_search(tmp_path, monkeypatch, capsys) -> None:
    monkeypatch.setattr(job_mod, "run_planner", _no_search)
    with pytest.raises(InvalidParameterError, match=r"plot must name a \.png file") as e:
        run_plan_job(PlanJob(_grid(tmp_path), (2, 20), (38, 20), "astar", plot=tmp_path / "p.jpg"))
    assert e.value.field == "plot"
    code = main(["plan", str(_grid(tmp_path)), "--start", "2,20", "--goal", "38,20", "--plot",
                 str(tmp_path / "p.jpg")])  # fmt: skip
    assert code == 2 and "--plot must name a .png file" in capsys.readouterr().err
    assert not (tmp_path / "p.jpg").exists()


def test_a_voxel_height_outside_the_layers_is_refused(tmp_path, monkeypatch) -> None:
    monkeypatch.setattr(job_mod, "run_planner", _no_search)
    with pytest.raises(ForestnavError, match="outside the map's layers"):
        run_plan_job(PlanJob(_voxels(tmp_path), (0.5, 0.5, 9.0), (5.0, 3.0, 0.5), "astar",
                             frame="world"))  # fmt: skip


def test_a_failed_search_is_an_outcome_and_writes_nothing(tmp_path) -> None:
    occ = np.zeros((20, 20), bool)
    occ[:, 10] = True
    save_map(GridMap(occ), tmp_path / "wall.yaml")
    out = run_plan_job(PlanJob(tmp_path / "wall.yaml", (2, 2), (18, 2), "astar",
                               plot=tmp_path / "p.png"))  # fmt: skip
    assert not out.result.ok and "export" not in out.doc
    assert not (tmp_path / "p.png").exists()


def test_a_voxel_height_off_its_layers_centre_is_a_note_not_a_print(tmp_path, capsys) -> None:
    """The job tells the height it moved to a layer's centre in the outcome's notes (it
    prints nothing); the CLI prints the note on stderr; a centre's height needs none."""
    path = _voxels(tmp_path)
    out = run_plan_job(PlanJob(path, (0.5, 3.0, 0.45), (5.5, 3.0, 0.45), "astar", frame="world"))
    assert capsys.readouterr().err == ""
    vm = out.map
    layer = int((0.45 - vm.origin[2]) // vm.resolution)
    centre = vm.origin[2] + (layer + 0.5) * vm.resolution
    assert out.result.ok and abs(centre - 0.45) > 1e-6
    told = f"height 0.45 m is in layer {layer}, planned at its centre {centre:g} m above ground"
    assert out.notes == (f"start {told}", f"goal {told}")
    code = main(["plan", str(path), "--start", "0.5,3,0.45", "--goal", "5.5,3,0.45", "--world",
                 "--planner", "astar"])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 0 and err.count("note      --start height 0.45 m is in layer") == 1
    out = run_plan_job(PlanJob(path, (0.5, 3.0, centre), (5.5, 3.0, centre), "astar",
                               frame="world"))  # fmt: skip
    assert out.result.ok and out.notes == ()
