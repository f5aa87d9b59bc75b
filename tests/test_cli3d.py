"""The command line on voxel maps: plan with X,Y,Z, JSON, --world, one-line errors, figures."""

from __future__ import annotations

import json

import numpy as np
import pytest

from forestnav.cli import main
from forestnav.maps import VoxelMap, save_voxel_map

from conftest import dense_path_free3


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.fixture
def voxel_file(tmp_path):
    """A 12 x 10 x 6 map: a wall across x = 6 open only above layer 3."""
    occ = np.zeros((6, 10, 12), bool)
    occ[:4, :, 6] = True
    vm = VoxelMap(occ, 0.5, (100.0, 200.0, 0.5), meta={"height_band_m": (0.5, 3.5)})
    save_voxel_map(vm, tmp_path / "v.yaml")
    return tmp_path / "v.yaml", vm


@pytest.mark.parametrize("planner", ["astar", "improved", "improved_bounded", "theta_star", "rrt"])
def test_plan_json_on_a_voxel_map(capsys, voxel_file, tmp_path, planner):
    path, vm = voxel_file
    png = tmp_path / "p.png"
    code, out, err = run(
        capsys, "plan", path, "--start", "0,5,0", "--goal", "11,5,0", "--planner", planner,
        "--json", "--plot", png,
    )  # fmt: skip
    assert code == 0, err
    doc = json.loads(out)
    assert doc["status"] == "success" and doc["planner"] == planner
    p = np.asarray(doc["path"])
    assert p.shape[1] == 3 and p[0].tolist() == [0, 5, 0] and p[-1].tolist() == [11, 5, 0]
    assert np.allclose(doc["path_world"], vm.voxel_to_world(p))
    assert p[:, 2].max() >= 4  # over the wall
    assert dense_path_free3(vm, p)
    assert doc["map"]["size"] == [12, 10, 6] and doc["map"]["origin"] == [100.0, 200.0, 0.5]
    m = doc["metrics"]
    assert {"length", "length_m", "max_climb_deg", "total_ascent_m", "min_clearance_m"} <= set(m)
    assert m["max_climb_deg"] <= doc["params"]["max_climb_deg"] + 1e-7
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_plan_world_coordinates_and_settings(capsys, voxel_file):
    path, vm = voxel_file
    s = vm.voxel_to_world([[0, 5, 0]])[0]
    g = vm.voxel_to_world([[11, 5, 1]])[0]
    code, out, err = run(
        capsys, "plan", path, "--world", "--start", ",".join(map(str, s)),
        "--goal", ",".join(map(str, g)), "--set", "max_climb_deg=45", "--set", "clearance_m=0.5",
        "--json",
    )  # fmt: skip
    assert code == 0, err
    doc = json.loads(out)
    assert doc["path"][0] == [0, 5, 0] and doc["path"][-1] == [11, 5, 1]
    assert doc["params"]["max_climb_deg"] == 45 and doc["params"]["clearance_m"] == 0.5
    code, out, err = run(capsys, "plan", path, "--start", "0,5,0", "--goal", "11,5,0")
    assert code == 0 and "climb" in out and "voxels" in out


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["--start", "0,5", "--goal", "11,5,0"], "X,Y,Z"),
        (["--start", "0,5,0.5", "--goal", "11,5,0"], "integer voxel"),
        (["--start", "0,5,0", "--goal", "11,5,9"], "off the 12x10x6"),
        (["--start", "6,5,0", "--goal", "11,5,0"], "obstacle"),
        (["--start", "0,5,0", "--goal", "11,5,0", "--planner", "apf"], "voxel maps"),
        (["--start", "0,5,0", "--goal", "11,5,0", "--set", "max_climb_deg=0"], "max_climb_deg"),
        (["--start", "0,5,0", "--goal", "11,5,0", "--set", "max_height_m=0.6"], "height limits"),
        (["--start", "0,5,0", "--goal", "11,5,0", "--export", "x.plan"], "latitude/longitude"),
        (["--start", "0,5,0", "--goal", "11,5,0", "--altitude", "2"], "--altitude"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(capsys, voxel_file, tmp_path, argv, needle):
    path, _ = voxel_file
    code, _out, err = run(capsys, "plan", path, *argv)
    assert code == 2 and needle in err and err.count("\n") == 1, err
    assert "Traceback" not in err and not (tmp_path / "x.plan").exists()


def test_no_path_is_exit_1(capsys, tmp_path):
    occ = np.zeros((3, 5, 5), bool)
    occ[:, :, 2] = True
    save_voxel_map(VoxelMap(occ), tmp_path / "w.yaml")
    code, out, err = run(
        capsys, "plan", tmp_path / "w.yaml", "--start", "0,0,0", "--goal", "4,4,2", "--json"
    )
    assert code == 1 and json.loads(out)["status"] == "no_path" and "no_path" in err
