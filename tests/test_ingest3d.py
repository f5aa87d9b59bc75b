"""``forestnav ingest --3d``: voxel maps of the band that load back, align with 2D, plan, refuse."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from forestnav.cli import main
from forestnav.cli.ingest import add_ingest_parser, run_ingest
from forestnav.maps import load_map
from forestnav.maps.voxel import VoxelMap
from forestnav.pointcloud import PointCloud, write_las
from test_pointcloud_pipeline import TRUNKS, ground_z, synthetic_forest

from conftest import dense_path_free3, require_data

SLOPE = (0.08, -0.05)


def run(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog="forestnav")
    sub = ap.add_subparsers(dest="command", required=True)
    add_ingest_parser(sub)
    return run_ingest(ap.parse_args(["ingest", *argv]))


@pytest.fixture(scope="module")
def sloped_laz(tmp_path_factory: pytest.TempPathFactory) -> Path:
    cloud, _ = synthetic_forest(slope=SLOPE, outliers=0)
    utm = PointCloud(
        cloud.xyz + np.array([481000.0, 3812000.0, 200.0]), cloud.classification, crs="EPSG:32610"
    )
    path = tmp_path_factory.mktemp("clouds") / "plot.laz"
    write_las(utm, path)
    return path


def test_voxel_map_of_the_band_loads_and_follows_the_terrain(sloped_laz, tmp_path, capsys):
    out = tmp_path / "v.yaml"
    png = tmp_path / "v.png"
    rc = run([str(sloped_laz), "--out", str(out), "--3d", "--band", "0.5:6", "--cell", "0.25",
              "--inflate", "0.2", "--preview", str(png)])  # fmt: skip
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    assert "voxel map" in captured.out and captured.err == ""
    doc = yaml.safe_load(out.read_text())
    assert doc["format"] == "forestnav-voxels" and doc["voxels"] == "v.npz"
    assert doc["crs"] == "EPSG:32610" and doc["height_band_m"] == [0.5, 6.0]
    assert doc["z_frame"] == "height_above_ground" and doc["inflation_m"] == 0.2
    assert doc["ground_model"]["file"] == "v.ground.asc" and doc["resolution"] == 0.25
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "v.ground.asc", "v.ground.gap.asc", "v.ground.prj", "v.npz", "v.png", "v.yaml",
    ]  # fmt: skip
    vm = load_map(out)
    assert isinstance(vm, VoxelMap)
    assert vm.occupancy.shape == (vm.nz, vm.ny, vm.nx) and vm.nz == 22 and vm.origin[2] == 0.5
    assert list(vm.size) == doc["size"]
    # each trunk blocks its voxels at 1 m and 4 m above the sloped ground; the crowns at 5.7 m
    for x, y, _ in TRUNKS:
        for h in (1.0, 4.0):
            ix, iy, iz = vm.world_to_index([[481000 + x, 3812000 + y, h]])[0]
            assert vm.raw_occupancy[iz, iy, ix]
    ix, iy, iz = vm.world_to_index([[481007.5, 3812004.5, 1.0]])[0]  # between trunks
    assert not vm.occupancy[iz, iy, ix]
    # the ground model gives back the terrain's elevation
    e = vm.ground.elevation_at([[481006.0, 3812004.0]])[0]
    assert e == pytest.approx(200 + ground_z(6.0, 4.0, SLOPE), abs=0.1)
    # the x/y frame is the 2D map's at the same cell
    rc = run([str(sloped_laz), "--out", str(tmp_path / "g.yaml"), "--band", "0.5:6",
              "--cell", "0.25", "--quiet"])  # fmt: skip
    g = load_map(tmp_path / "g.yaml")
    assert rc == 0 and g.origin == vm.origin[:2] and g.shape == (vm.ny, vm.nx)
    assert png.read_bytes()[:4] == b"\x89PNG"
    # and the map plans: over or around the trunks, in metres above ground
    code = main(["plan", str(out), "--world", "--start", "481000.6,3812000.6,1.0", "--goal",
                 "481011.4,3812007.4,2.0", "--planner", "improved", "--json"])  # fmt: skip
    doc = json.loads(capsys.readouterr().out)
    assert code == 0 and doc["status"] == "success"
    assert dense_path_free3(vm, np.asarray(doc["path"]), step=0.01)
    assert doc["metrics"]["max_climb_deg"] <= 30 + 1e-7


@pytest.mark.parametrize(
    "extra, needle",
    [
        (["--octomap", "x.bt"], "--octomap"),
        (["--closing", "1"], "--closing"),
        (["--cell", "0.002", "--band", "0.5:6"], "memory limit"),
        (["--band", "6:0.5"], "LO < HI"),
        (["--band", "30:40"], "no points"),
    ],
)
def test_refusals_are_one_line_and_write_nothing(sloped_laz, tmp_path, capsys, extra, needle):
    argv = [str(sloped_laz), "--out", str(tmp_path / "v.yaml"), "--3d", "--cell", "0.25"]
    rc = run([*argv, *[str(tmp_path / e) if e.endswith(".bt") else e for e in extra]])
    err = capsys.readouterr().err
    assert rc == 2 and needle in err and err.count("\n") == 1, err
    assert list(tmp_path.iterdir()) == []


def test_real_plantation_plot_in_3d(tmp_path, capsys):
    cloud = require_data("forest", "TreeLS_square.laz")
    out = tmp_path / "p.yaml"
    rc = run([str(cloud), "--out", str(out), "--3d", "--band", "0.5:6", "--cell", "0.2",
              "--inflate", "0.25", "--quiet"])  # fmt: skip
    assert rc == 0
    vm = load_map(out)
    assert isinstance(vm, VoxelMap) and vm.nz == 28
    for planner in ("improved_bounded", "astar"):
        code = main(["plan", str(out), "--world", "--start", "0.5,0.5,1.5", "--goal",
                     "19.0,19.0,3.0", "--planner", planner, "--json"])  # fmt: skip
        doc = json.loads(capsys.readouterr().out)
        assert code == 0 and doc["status"] == "success", doc.get("message")
        assert dense_path_free3(vm, np.asarray(doc["path"]), step=0.02)


def test_columns_outside_the_scan_are_unknown_and_blocked(sloped_laz, tmp_path):
    out = tmp_path / "b.yaml"
    bounds = "480998:3811998:481014:3812010"  # 2 m beyond the plot on every side
    rc = run([str(sloped_laz), "--out", str(out), "--3d", "--band", "0.5:3", "--cell", "0.25",
              "--bounds", bounds, "--quiet"])  # fmt: skip
    assert rc == 0
    vm = load_map(out)
    unknown = vm.meta["unknown"]
    ix, iy, _ = vm.world_to_index([[480998.5, 3811998.5, 1.0]])[0]  # outside the scan
    assert unknown[:, iy, ix].all() and vm.occupancy[:, iy, ix].all()
    ix, iy, _ = vm.world_to_index([[481007.5, 3812004.5, 1.0]])[0]  # inside, between trunks
    assert not unknown[:, iy, ix].any() and not vm.occupancy[:, iy, ix].all()
    assert vm.origin[:2] == (480998.0, 3811998.0) and vm.size[:2] == (64, 48)
