"""``forestnav ingest`` end to end: maps that load back, one-line errors, no stray files."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pytest
import yaml

from forestnav.cli.ingest import add_ingest_parser, run_ingest
from forestnav.maps import load_map
from forestnav.pointcloud import PointCloud, write_las, write_ply, write_xyz
from test_pointcloud_pipeline import TRUNKS, synthetic_forest

OFFSET = np.array([481000.0, 3812000.0, 0.0])


def run(argv: list[str]) -> int:
    """The subcommand behind a local parser, as the main ``forestnav`` CLI mounts it."""
    ap = argparse.ArgumentParser(prog="forestnav")
    sub = ap.add_subparsers(dest="command", required=True)
    add_ingest_parser(sub)
    return run_ingest(ap.parse_args(["ingest", *argv]))


@pytest.fixture(scope="module")
def utm_laz(tmp_path_factory: pytest.TempPathFactory) -> Path:
    cloud, _ = synthetic_forest()
    utm = PointCloud(cloud.xyz + OFFSET, cloud.classification, crs="EPSG:32610")
    path = tmp_path_factory.mktemp("clouds") / "plot.laz"
    write_las(utm, path)
    return path


def test_end_to_end_map_loads_with_origin_resolution_and_crs(
    utm_laz: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "forest.yaml"
    png = tmp_path / "preview.png"
    rc = run([str(utm_laz), "--out", str(out), "--band", "1.0:1.6", "--cell", "0.1",
              "--voxel", "0.05", "--outlier-radius", "0.1", "--outlier-min", "4",
              "--inflate", "0.2", "--preview", str(png)])  # fmt: skip
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    assert "rasterise" in captured.out and "radius outliers" in captured.out
    assert captured.err == ""
    doc = yaml.safe_load(out.read_text())
    assert doc["crs"] == "EPSG:32610" and doc["height_band_m"] == [1.0, 1.6]
    assert doc["inflation_m"] == 0.2
    m = load_map(out)
    assert m.crs == "EPSG:32610"
    assert m.resolution == pytest.approx(0.1)
    # the inflation is recorded, and the obstacles before it come back from raw_image
    assert doc["raw_image"] == "forest.raw.pgm"
    assert m.inflation_m == 0.2
    assert m.obstacles is not None
    assert m.obstacles.sum() < m.occupancy.sum()
    assert (m.inflate(0.0).occupancy == m.occupancy).all()
    # the grid covers the whole scan (all returns, not only the band's trunks): it
    # starts at the cloud's lower-left corner snapped down to the 5 cm voxel lattice
    # and reaches its upper-right corner
    xyz = synthetic_forest()[0].xyz[:, :2] + OFFSET[:2]
    lo, hi = xyz.min(axis=0), xyz.max(axis=0)
    assert lo[0] - 0.05 <= m.origin[0] <= lo[0] and lo[1] - 0.05 <= m.origin[1] <= lo[1]
    top = np.asarray(m.origin) + m.resolution * np.array([m.width, m.height])
    assert (top >= hi).all() and (top < hi + 0.1 + 0.05).all()
    for x, y, _ in TRUNKS:
        cx, cy = m.world_to_index([[x + OFFSET[0], y + OFFSET[1]]])[0]
        assert m.occupancy[cy, cx]
    assert png.read_bytes()[:4] == b"\x89PNG"
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "forest.ground.asc",
        "forest.ground.gap.asc",
        "forest.ground.prj",
        "forest.pgm",
        "forest.raw.pgm",
        "forest.yaml",
        "preview.png",
    ]
    assert m.ground is not None and m.ground.crs == "EPSG:32610"
    assert "wrote ground model forest.ground.asc + forest.ground.prj" in captured.out
    # every file written is named (moving the map without its raw PGM breaks it), and
    # the report gives the map's extent in metres
    assert f"wrote {out} + forest.pgm + forest.raw.pgm: " in captured.out
    for p in tmp_path.iterdir():
        assert p.name in captured.out, p.name
    w, h = m.width * m.resolution, m.height * m.resolution
    assert f"({w:.1f} x {h:.1f} m)" in captured.out
    assert "over the scan's 12.0 x 8.0 m (the band's returns span" in captured.out


def test_grid_shape_and_quiet(
    utm_laz: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "g.yaml"
    rc = run([str(utm_laz), "--out", str(out), "--band", "1.0:1.6", "--grid", "120x40", "--quiet",
              "--ground", "classified", "--closing", "1"])  # fmt: skip
    assert rc == 0
    assert capsys.readouterr().out == ""
    m = load_map(out)
    assert m.shape == (40, 120)
    unknown = m.meta["unknown"]
    assert unknown.any() and m.occupancy[unknown].all()  # cells beyond the scan are blocked


def test_ply_and_text_clouds_are_accepted(tmp_path: Path) -> None:
    cloud, _ = synthetic_forest(outliers=0)
    for name, writer in (("c.ply", write_ply), ("c.xyz", write_xyz)):
        src = tmp_path / name
        writer(PointCloud(cloud.xyz), src)  # type: ignore[operator]
        out = tmp_path / f"{name}.yaml"
        assert (
            run([str(src), "--out", str(out), "--band", "1:1.6", "--cell", "0.1", "--quiet"]) == 0
        )
        assert load_map(out).crs is None


def expect_error(
    argv: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str], match: str
) -> None:
    before = set(tmp_path.iterdir())
    rc = run(argv)
    err = capsys.readouterr().err
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("forestnav ingest: error: "), err
    assert match in lines[0], lines[0]
    assert "Traceback" not in err
    assert set(tmp_path.iterdir()) == before  # no output left behind


def test_bad_inputs_are_one_line_errors(
    utm_laz: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = str(tmp_path / "m.yaml")
    empty = tmp_path / "empty.laz"
    empty.write_bytes(b"")
    nan = tmp_path / "nan.xyz"
    nan.write_text("0 0 0\n1 1 nan\n2 2 2\n")
    trunc = tmp_path / "trunc.laz"
    trunc.write_bytes(utm_laz.read_bytes()[:5000])
    cases = [
        ([str(empty), "--out", out], "empty"),
        ([str(nan), "--out", out], "NaN"),
        ([str(trunc), "--out", out], "trunc.laz"),
        ([str(tmp_path / "missing.laz"), "--out", out], "not found"),
        ([str(utm_laz), "--out", out, "--band", "40:50"], "no points between 40 and 50 m"),
        ([str(utm_laz), "--out", out, "--band", "1.6:1.0"], "LO < HI"),
        ([str(utm_laz), "--out", out, "--band", "abc"], "--band must be"),
        ([str(utm_laz), "--out", out, "--grid", "246by200"], "--grid must be WxH"),
        ([str(utm_laz), "--out", out, "--voxel", "-1"], "voxel size"),
        ([str(utm_laz), "--out", out, "--outlier-min", "3"], "--outlier-radius"),
        ([str(utm_laz), "--out", str(tmp_path / "m.png")], "--out must end in .yaml"),
        ([str(utm_laz), "--out", str(tmp_path / "no" / "m.yaml")], "does not exist"),
        (
            [str(utm_laz), "--out", out, "--preview", str(tmp_path / "no" / "p.png")],
            "does not exist",
        ),
        ([str(utm_laz), "--out", out, "--statistical", "x"], "--statistical"),
    ]
    for argv, match in cases:
        expect_error(argv, tmp_path, capsys, match)


def test_octomap_export_reads_back_with_the_recorded_offset(
    utm_laz: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from forestnav.pointcloud import read_octomap

    out, bt = tmp_path / "m.yaml", tmp_path / "m.bt"
    assert run([str(utm_laz), "--out", str(out), "--band", "1:1.6", "--cell", "0.1",
                "--octomap", str(bt)]) == 0  # fmt: skip
    assert "wrote " + str(bt) in capsys.readouterr().out
    offset = yaml.safe_load(out.read_text())["octomap_offset_m"]
    voxels = read_octomap(bt, offset=tuple(offset)).xyz
    # the band's voxels: x, y inside the cloud's extent, heights in the 1-1.6 m band
    assert len(voxels) > 0
    assert voxels[:, 0].min() >= OFFSET[0] - 1 and voxels[:, 1].min() >= OFFSET[1] - 1
    assert 0.9 <= voxels[:, 2].min() and voxels[:, 2].max() <= 1.7


def test_main_cli_dispatches_to_ingest(utm_laz: Path, tmp_path: Path) -> None:
    cli = pytest.importorskip("forestnav.cli")
    out = tmp_path / "main.yaml"
    rc = cli.main(["ingest", str(utm_laz), "--out", str(out), "--band", "1:1.6", "--cell", "0.1",
                   "--quiet"])  # fmt: skip
    assert rc == 0 and load_map(out).crs == "EPSG:32610"


def test_progress_bars_follow_the_stages(capsys: pytest.CaptureFixture[str]) -> None:
    from forestnav.cli.ingest import _ProgressBars

    bars = _ProgressBars()
    for stage, done, total in [
        ("read", 500, 1500),
        ("read", 1500, 1500),
        ("radius outliers", 7, 9),
    ]:
        bars(stage, done, total)
    bars.close()
    err = capsys.readouterr().err
    assert "read" in err and "radius outliers" in err


def test_help_lists_the_options(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as stop:
        run(["--help"])
    assert stop.value.code == 0
    text = capsys.readouterr().out
    for option in ("--band", "--cell", "--grid", "--voxel", "--outlier-radius", "--outlier-min",
                   "--ground", "--inflate", "--preview", "--closing", "--quiet"):  # fmt: skip
        assert option in text
