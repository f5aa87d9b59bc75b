"""The command line: JSON contract, exit codes, one-line errors, no partial files."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from forestnav.cli import main
from forestnav.maps import random_map, save_map

from conftest import FIXTURES, grid_from, require_data


@pytest.fixture
def map_file(tmp_path):
    p = tmp_path / "m.map"
    save_map(random_map(30, ratio=0.3, seed=1).grid, p)
    return p


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.mark.parametrize("planner", ["astar", "improved", "theta_star", "rrt"])
def test_plan_json_contract(capsys, map_file, tmp_path, planner):
    png = tmp_path / "p.png"
    code, out, err = run(
        capsys,
        "plan",
        map_file,
        "--start",
        "0,0",
        "--goal",
        "29,29",
        "--planner",
        planner,
        "--json",
        "--plot",
        png,
    )
    assert code == 0, err
    doc = json.loads(out)
    assert doc["status"] == "success" and doc["planner"] == planner
    assert doc["path"][0] == [0, 0] and doc["path"][-1] == [29, 29]
    assert len(doc["path_world"]) == len(doc["path"])
    assert {
        "length",
        "length_m",
        "turning_points",
        "total_turning_angle_deg",
        "nodes_expanded",
        "nodes_generated",
        "time_s",
        "min_clearance_m",
    } <= set(doc["metrics"])
    assert doc["map"] == {
        "width": 30,
        "height": 30,
        "resolution": 1.0,
        "origin": [0.0, 0.0],
        "crs": None,
        "inflation_m": 0.0,
    }
    assert png.read_bytes()[:4] == b"\x89PNG"
    # loading the compiled code is timed apart from the search
    assert doc["compiled_code_load_s"] >= 0.0


def test_plan_times_the_search_apart_from_loading_the_compiled_code(capsys, map_file):
    code, out, err = run(capsys, "plan", map_file, "--start", "0,0", "--goal", "29,29")
    assert code == 0, err
    line = next(t for t in out.splitlines() if t.startswith("search "))
    assert re.search(r"generated, [0-9.]+ ms \(compiled code loaded first: [0-9]+ ms\)$", line)


def test_plan_set_parameters(capsys, map_file):
    code, out, _ = run(
        capsys,
        "plan",
        map_file,
        "--start",
        "0,0",
        "--goal",
        "29,29",
        "--planner",
        "improved",
        "--set",
        "prune=optimal",
        "--set",
        "smooth=false",
        "--set",
        "a=2",
        "--json",
    )
    doc = json.loads(out)
    assert code == 0 and doc["params"]["prune"] == "optimal" and doc["params"]["smooth"] is False
    assert set(doc["stages"]) == {"raw", "pruned"}


@pytest.mark.parametrize(
    ("args", "msg"),
    [
        (["--start", "0,0", "--goal", "99,0"], "off the"),
        (["--start", "0,0", "--goal", "1,x"], "two numbers"),
        (["--start", "0,0", "--goal", "1.5,2"], "integer"),
        (["--start", "0,0", "--goal", "nan,2"], "finite"),
        (["--start", "0,0", "--goal", "2,2", "--planner", "nope"], "unknown planner"),
        (
            ["--start", "0,0", "--goal", "2,2", "--planner", "improvd"],
            "unknown planner 'improvd' (did you mean improved?)",
        ),
        (["--start", "0,0", "--goal", "2,2", "--set", "w"], "KEY=VALUE"),
        (["--start", "0,0", "--goal", "2,2", "--set", "corner_cutting=perhaps"], "true or false"),
    ],
)
def test_plan_bad_input(capsys, map_file, tmp_path, args, msg):
    png = tmp_path / "x.png"
    code, _out, err = run(capsys, "plan", map_file, *args, "--plot", png)
    assert code == 2
    assert msg in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not png.exists()


def test_plan_blocked_and_no_path(capsys, tmp_path):
    p = tmp_path / "u.map"
    save_map(grid_from(FIXTURES["unreachable"]), p)
    code, _, err = run(capsys, "plan", p, "--start", "3,0", "--goal", "6,0")
    assert code == 2 and "inside an obstacle" in err
    png = tmp_path / "np.png"
    code, out, err = run(
        capsys, "plan", p, "--start", "0,0", "--goal", "6,0", "--json", "--plot", png
    )
    assert code == 1 and json.loads(out)["status"] == "no_path" and "no_path" in err
    assert not png.exists()


@pytest.mark.parametrize("content", [b"", b"type octile\nheight 3\n", b"\x00\x01garbage"])
def test_malformed_map_files(capsys, tmp_path, content):
    p = tmp_path / "bad.map"
    p.write_bytes(content)
    code, _, err = run(capsys, "plan", p, "--start", "0,0", "--goal", "1,1")
    assert code == 2 and len(err.strip().splitlines()) == 1


def test_world_coordinates(capsys, tmp_path):
    g = grid_from(FIXTURES["empty"], resolution=0.5)
    p = tmp_path / "w.yaml"
    save_map(g, p)
    code, out, _ = run(
        capsys, "plan", p, "--world", "--start", "0.25,1.75", "--goal", "2.75,0.25", "--json"
    )
    doc = json.loads(out)
    assert code == 0 and doc["path"][0] == [0, 0] and doc["path"][-1] == [5, 3]
    assert np.allclose(doc["path_world"][0], [0.25, 1.75])


def test_world_point_off_the_map_is_answered_in_metres(capsys, tmp_path):
    g = grid_from(FIXTURES["empty"], resolution=0.5)
    p = tmp_path / "w.yaml"
    save_map(g, p)
    code, _, err = run(capsys, "plan", p, "--world", "--start", "9,1", "--goal", "1,1")
    assert code == 2
    assert "--start 9,1 m lies off the map, which spans X 0.00..3.00, Y 0.00..2.00 m" in err


def test_latlon_endpoints_through_the_geo_origin(capsys, tmp_path):
    from forestnav.export.geo import Georeference

    g = grid_from(FIXTURES["empty"], resolution=0.5)
    p = tmp_path / "w.yaml"
    save_map(g, p)
    geo = Georeference.from_origin(47.5, 8.25, 30.0, origin_world=g.origin)
    (lon0, lat0), (lon1, lat1) = geo.to_lonlat(g.cell_to_world(np.array([[0, 0], [5, 3]])))
    code, out, err = run(
        capsys, "plan", p, "--latlon", "--geo-origin", "47.5,8.25,30",
        "--start", f"{float(lat0)!r},{float(lon0)!r}",
        "--goal", f"{float(lat1)!r},{float(lon1)!r}", "--json",
    )  # fmt: skip
    assert code == 0, err
    doc = json.loads(out)
    assert doc["path"][0] == [0, 0] and doc["path"][-1] == [5, 3]
    # a map without a CRS needs the geo origin; a point off the map is answered in degrees
    code, _, err = run(capsys, "plan", p, "--latlon", "--start", "47.5,8.25", "--goal", "1,1")
    assert code == 2 and "the map has no CRS: give --geo-origin" in err
    code, _, err = run(
        capsys, "plan", p, "--latlon", "--geo-origin", "47.5,8.25,30",
        "--start", "47.6,8.25", "--goal", f"{float(lat1)!r},{float(lon1)!r}",
    )  # fmt: skip
    assert code == 2 and "--start 47.6,8.25 lies off the map, which spans lat 47.49998" in err
    assert len(err.strip().splitlines()) == 1


def test_scen_command(capsys, tmp_path):
    g = grid_from(FIXTURES["wall_gap"])
    save_map(g, tmp_path / "w.map")
    (tmp_path / "w.map.scen").write_text(
        "version 1\n0\tw.map\t7\t5\t0\t2\t6\t2\t7.65685425\n"
        "0\tw.map\t7\t5\t0\t0\t6\t0\t6.00000000\n"
    )
    code, out, _ = run(capsys, "scen", tmp_path / "w.map.scen", "--json")
    doc = json.loads(out)
    assert code == 0 and doc["scenarios"] == 2 and doc["solved"] == 2 and doc["mismatches"] == 0


def test_scen_on_movingai(capsys):
    scen = require_data("movingai", "scenarios", "cities", "Berlin_0_256.map.scen")
    code, out, _ = run(capsys, "scen", scen, "--limit", "40", "--json")
    doc = json.loads(out)
    assert code == 0 and doc["scenarios"] == 40 and doc["mismatches"] == 0
    assert doc["max_abs_error"] <= 0.01


def test_planners_listing(capsys):
    code, out, _ = run(capsys, "planners", "--json")
    doc = json.loads(out)
    assert code == 0 and {"astar", "improved", "rrt", "apf", "theta_star"} <= set(doc)
    assert doc["improved"]["parameters"]["prune"]["default"] == "paper"


def test_planners_listing_of_voxel_maps(capsys):
    code, out, _ = run(capsys, "planners", "--3d", "--json")
    doc = json.loads(out)
    # the 3D registry: no APF, a climb limit and height limits, the presets' own defaults
    assert code == 0 and "apf" not in doc and {"astar", "improved", "rrt", "theta_star"} <= set(doc)
    imp = doc["improved"]["parameters"]
    assert imp["max_climb_deg"]["default"] == 30.0 and imp["prune"]["default"] == "paper"
    assert doc["astar"]["parameters"]["max_climb_deg"]["default"] == 90.0
    assert doc["improved_bounded"]["parameters"]["min_weight"]["default"] == 1.0
    assert {"min_height_m", "max_height_m", "connectivity"} <= set(doc["astar"]["parameters"])
    assert doc["improved_bounded"]["recommended"] and not doc["improved"]["recommended"]
    code, out, _ = run(capsys, "planners", "--3d")
    first, _, rest = out.partition("\n\n")
    assert code == 0 and first.startswith("recommended: improved_bounded: the paper's pipeline")
    assert rest.startswith("astar: traditional A* on voxels")


def test_console_script_no_traceback(tmp_path):
    code = subprocess.run(
        [
            sys.executable,
            "-m",
            "forestnav.cli",
            "plan",
            str(tmp_path / "missing.map"),
            "--start",
            "0,0",
            "--goal",
            "1,1",
        ],
        capture_output=True,
        text=True,
    )
    assert code.returncode == 2 and "Traceback" not in code.stderr
    assert code.stderr.strip().startswith("forestnav plan: error:")


def test_start_in_margin_is_bad_input_with_its_distance(capsys, tmp_path):
    occ = np.zeros((9, 9), bool)
    occ[4, 4] = True
    from forestnav import GridMap

    save_map(GridMap(occ, resolution=0.1), tmp_path / "m.yaml")
    code, _, err = run(capsys, "plan", tmp_path / "m.yaml", "--start", "4,2", "--goal", "8,8",
                       "--set", "clearance_m=0.3")  # fmt: skip
    assert code == 2 and err.count("\n") == 1
    want = "start 4,2: its cell comes within 0.1 m of an obstacle, closer than clearance_m=0.3"
    assert want in err


def test_negative_values_in_both_spellings(capsys, tmp_path):
    from forestnav import GridMap

    save_map(GridMap(np.zeros((10, 10), bool), 1.0, origin=(-5.0, -5.0)), tmp_path / "m.yaml")
    for start in (["--start", "-4.5,-4.5"], ["--start=-4.5,-4.5"]):
        code, out, err = run(capsys, "plan", tmp_path / "m.yaml", *start, "--goal", "4,4",
                             "--world", "--json")  # fmt: skip
        assert code == 0, err
        assert json.loads(out)["path"][0] == [0.0, 9.0]


def test_failed_plan_writes_none_of_its_outputs(capsys, tmp_path):
    grid = grid_from(FIXTURES["unreachable"])
    save_map(grid, tmp_path / "u.map")
    keep = tmp_path / "old.png"
    keep.write_bytes(b"an earlier figure")
    code, _, _ = run(capsys, "plan", tmp_path / "u.map", "--start", "0,0", "--goal", "6,0",
                     "--plot", keep, "--export", tmp_path / "m.csv")  # fmt: skip
    assert code == 1
    assert keep.read_bytes() == b"an earlier figure"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old.png", "u.map"]


def test_a_2d_plan_imports_no_plotting_no_image_filters_and_no_cluster(tmp_path):
    """Start-up: matplotlib, scipy.ndimage, pyproj, Dask and the web server load only where used."""
    np.save(tmp_path / "m.npy", np.zeros((8, 8), bool))
    code = (
        "import sys\n"
        "from forestnav.cli import main\n"
        f"assert main(['plan', {str(tmp_path / 'm.npy')!r}, '--start', '0,0', '--goal', '7,7',"
        " '--planner', 'improved']) == 0\n"
        "heavy = ('matplotlib', 'scipy.ndimage', 'pyproj', 'dask', 'distributed', 'starlette',"
        " 'uvicorn')\n"
        "print([m for m in sys.modules if m.startswith(heavy)])\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == "[]"


@pytest.mark.parametrize("wrapped", [None, RuntimeError, SystemError])
def test_ctrl_c_in_a_command_is_one_line_and_other_errors_are_not_hidden(
    monkeypatch, capsys, tmp_path, wrapped
) -> None:
    """A Ctrl-C while the command runs (as such; as the RuntimeError Python before 3.12
    makes of one raised in a class's creation; as the SystemError compiled code makes of
    one, "returned a result with an exception set") is one line and exit 130; a
    RuntimeError of another cause is not taken for one."""
    import forestnav.cli.plan as plan_cli

    def interrupted(args: Any) -> int:
        if wrapped is None:
            raise KeyboardInterrupt
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt:
            raise wrapped("returned a result with an exception set")  # noqa: B904 (as numba)

    grid = tmp_path / "m.npy"
    np.save(grid, np.zeros((8, 8), bool))
    argv = ["plan", str(grid), "--start", "0,0", "--goal", "7,7"]
    monkeypatch.setattr(plan_cli, "run", interrupted)
    assert main(argv) == 130
    assert capsys.readouterr().err == "forestnav plan: interrupted\n"

    def broken(args: Any) -> int:
        raise RuntimeError("a bug")

    monkeypatch.setattr(plan_cli, "run", broken)
    with pytest.raises(RuntimeError, match="a bug"):
        main(argv)


def test_ctrl_c_while_the_command_loads_is_one_line(tmp_path):
    """Ctrl-C while the package and numba load (about the first half second) ends in one
    line and exit 130, as later in the command, not in the console script's traceback."""
    script = Path(sys.executable).parent / "forestnav"
    if not script.is_file():
        pytest.skip(f"no installed console script beside {sys.executable}")
    # deterministic: the interrupt lands inside the package's import (numba's)
    code = (
        "import builtins, sys, forestnav_cli\n"
        "real = builtins.__import__\n"
        "def hook(name, *a, **k):\n"
        "    if name == 'numba':\n"
        "        raise KeyboardInterrupt\n"
        "    return real(name, *a, **k)\n"
        "builtins.__import__ = hook\n"
        "sys.exit(forestnav_cli.main())\n"
    )
    got = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert (got.returncode, got.stderr) == (130, "forestnav: interrupted\n")
    # the interrupt inside a class's creation (a dataclass field's __set_name__), which
    # Python before 3.12 hands on as a RuntimeError caused by it
    in_class = code.replace(
        "        raise KeyboardInterrupt\n",
        "        class D:\n"
        "            def __set_name__(self, owner, name):\n"
        "                raise KeyboardInterrupt\n"
        "        type('C', (), {'x': D()})\n",
    )
    got = subprocess.run([sys.executable, "-c", in_class], capture_output=True, text=True)
    assert (got.returncode, got.stderr) == (130, "forestnav: interrupted\n")
    # and with real signals, at delays that land while it loads and after
    grid = tmp_path / "m.npy"
    np.save(grid, np.zeros((64, 64), bool))
    cmd = [str(script), "plan", str(grid), "--start", "0,0", "--goal", "63,63"]
    one_line = 0
    for delay in (0.3, 0.45, 0.6, 0.8, 1.0):
        proc = subprocess.Popen(
            cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, stdin=subprocess.DEVNULL,
            start_new_session=True, text=True,
        )  # fmt: skip
        time.sleep(delay)
        os.killpg(proc.pid, signal.SIGINT)  # what Ctrl-C does: the foreground group
        _, err = proc.communicate(timeout=60)
        if proc.returncode == 0 or (proc.returncode == -signal.SIGINT and err == ""):
            continue  # it had finished (or was finalising: killed by the signal, silent)
        if "Traceback" in err:
            # only before the launcher runs (a loaded machine's slow interpreter start):
            # the wrapper pip generates, at its one import line
            assert err.rstrip().endswith("from forestnav_cli import main\nKeyboardInterrupt"), err
            continue
        assert proc.returncode == 130, (delay, proc.returncode, err)
        assert err in ("forestnav: interrupted\n", "forestnav plan: interrupted\n"), err
        one_line += 1
    assert one_line >= 2


def test_a_reader_that_goes_away_is_not_an_error():
    """``forestnav planners | head``: the pipe closes before the listing is written; the
    command ends quietly (exit 141, as a shell reports SIGPIPE), not with an error."""
    proc = subprocess.Popen(
        [sys.executable, "-c", "import sys; from forestnav.cli import main; sys.exit(main())",
         "planners"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    assert proc.stdout is not None and proc.stderr is not None
    proc.stdout.close()  # the reader is gone before the first line
    with proc.stderr:
        err = proc.stderr.read()
    proc.wait(timeout=60)
    assert (proc.returncode, err) == (141, ""), err


def test_plan_tells_the_figure_it_wrote(capsys, map_file, tmp_path):
    png = tmp_path / "p.png"
    code, out, err = run(capsys, "plan", map_file, "--start", "0,0", "--goal", "29,29",
                         "--plot", png)  # fmt: skip
    assert code == 0, err
    assert out.splitlines()[-1] == f"wrote     {png}" and png.read_bytes()[:4] == b"\x89PNG"
