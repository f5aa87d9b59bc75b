"""``forestnav info``: a cloud's description checked against laspy, and its suggested cell.

The real clouds' counts, extents, classes and ground ranges are read again with
laspy (an independent reader); the suggestion is pinned per cloud (sparse ALS:
0.5 m with a closing of 1, the README's recipe; TLS, MLS and plantation: 0.05 m;
drone: 0.25 m) and checked on synthetic clouds whose density is known.
"""

from __future__ import annotations

import json
from pathlib import Path

import laspy
import numpy as np
import pytest

from forestnav.cli import main
from forestnav.pointcloud import PointCloud, write_las
from forestnav.pointcloud.info import (
    ASPRS_CLASSES,
    CELL_LADDER,
    FEW_RETURNS,
    WARN_RATIO,
    CellSuggestion,
    cell_warning,
    cloud_info,
    suggest_cell,
)
from test_pointcloud_pipeline import synthetic_forest

from conftest import require_data

#: cloud -> (suggested cell, closing, looks height-normalised)
REAL = {
    "lidR_MixedConifer.laz": (0.5, 1, True),
    "lidR_Topography.laz": (0.5, 1, False),
    "treeiso_LPine1_demo.laz": (0.05, 0, False),
    "spanner_MLSSparseCloud.laz": (0.05, 0, True),
    "TreeLS_square.laz": (0.05, 0, True),
    "spanner_UAS_Clip.laz": (0.25, 0, False),
}


@pytest.mark.parametrize("name", sorted(REAL))
def test_real_clouds_against_laspy(name: str, capsys: pytest.CaptureFixture[str]) -> None:
    path = require_data("forest", name)
    cell, closing, normalised = REAL[name]
    assert main(["info", str(path), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    las = laspy.read(path)
    x, y, z = (np.asarray(v, dtype=np.float64) for v in (las.x, las.y, las.z))
    assert doc["points"] == las.header.point_count == len(x)
    ext = doc["extent"]
    assert (ext["xmin"], ext["ymin"], ext["xmax"], ext["ymax"]) == pytest.approx(
        (x.min(), y.min(), x.max(), y.max()), abs=1e-9
    )
    assert (doc["z"]["min"], doc["z"]["max"]) == pytest.approx((z.min(), z.max()), abs=1e-9)
    codes, counts = np.unique(np.asarray(las.classification), return_counts=True)
    assert [(c["class"], c["count"]) for c in doc["classes"]] == list(
        zip(codes.tolist(), counts.tolist(), strict=True)
    )
    assert all(c["name"] == ASPRS_CLASSES[c["class"]] for c in doc["classes"])
    ground = np.isin(np.asarray(las.classification), (2, 9))
    if ground.sum() >= 3:
        assert doc["ground"]["method"] == "classified"
        assert (doc["ground"]["min"], doc["ground"]["max"]) == pytest.approx(
            (z[ground].min(), z[ground].max()), abs=1e-9
        )
    else:
        assert doc["ground"]["method"] == "estimated"
        assert z.min() - 1e-9 <= doc["ground"]["min"] <= doc["ground"]["max"] <= z.max()
    # the occupied area lies within the extent and the density is the points over it
    assert (
        0
        < doc["occupied_area"]
        <= (ext["width"] + doc["footprint_cell"]) * (ext["height"] + doc["footprint_cell"])
    )
    assert doc["density"] == pytest.approx(len(x) / doc["occupied_area"])
    assert doc["normalised"]["normalised"] is normalised
    s = doc["suggested"]
    assert (s["cell_m"], s["closing_cells"], s["band_m"]) == (cell, closing, [1.0, 3.0])
    assert s["ingest_args"][:4] == ["--band", "1:3", "--cell", f"{cell:g}"]
    assert s["reason"].startswith("band 1..3 m above ground")


def test_text_report_names_the_suggestion_and_the_command(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cloud, _ = synthetic_forest()
    path = tmp_path / "plot.laz"
    write_las(PointCloud(cloud.xyz, cloud.classification, crs="EPSG:32610"), path)
    assert main(["info", str(path)]) == 0
    out = capsys.readouterr().out
    lines = dict(line.split(None, 1) for line in out.splitlines() if not line.startswith(" "))
    assert lines["points"] == f"{len(cloud):,}"
    assert lines["crs"].startswith("EPSG:32610")
    codes, counts = np.unique(np.asarray(cloud.classification), return_counts=True)
    assert lines["classes"] == "; ".join(
        f"{c} {ASPRS_CLASSES[int(c)]}: {n:,}" for c, n in zip(codes, counts, strict=True)
    )
    assert lines["suggested"].startswith("--band 1:3 --cell 0.05: band 1..3 m above ground")
    assert f"forestnav ingest {path} --out MAP.yaml --band 1:3 --cell 0.05" in out


def test_density_over_the_occupied_area_of_a_known_cloud() -> None:
    rng = np.random.default_rng(3)
    xy = rng.uniform(0, 20, (40000, 2))  # 100 points per m2 over 20 x 20 m
    info = cloud_info(PointCloud(np.column_stack([xy, np.zeros(40000)]), np.full(40000, 2)))
    assert info.footprint_cell == 1.0 and info.occupied_area == 400.0
    assert info.density == 100.0
    # a hole in the middle (a lake without returns) counts as covered; a missing corner not
    keep = ~((np.abs(xy - 10) < 3).all(axis=1) | ((xy[:, 0] < 5) & (xy[:, 1] < 5)))
    holed = cloud_info(PointCloud(np.column_stack([xy[keep], np.zeros(int(keep.sum()))])))
    assert holed.occupied_area == 400.0 - 25.0


def test_dense_and_sparse_synthetic_bands() -> None:
    # TLS-like: trunks sampled every 3 cm of height and 4 degrees: 0.05 m cells
    dense, _ = synthetic_forest(outliers=0)
    assert cloud_info(dense).suggestion.cell_m == CELL_LADDER[0]
    # ALS-like: single band returns 0.5 m apart over a 90 m plot, under a canopy
    rng = np.random.default_rng(0)
    g = rng.uniform(0, 90, (8000, 2))
    stems = rng.uniform(5, 85, (150, 2))
    hits = np.repeat(stems, 4, axis=0) + rng.normal(0, 0.35, (600, 2))
    crowns = np.column_stack([rng.uniform(0, 90, (20000, 2)), rng.uniform(8, 25, 20000)])
    xyz = np.vstack(
        [
            np.column_stack([g, np.zeros(8000)]),
            np.column_stack([hits, rng.uniform(1, 3, 600)]),
            crowns,
        ]
    )
    cls = np.r_[np.full(8000, 2), np.full(20600, 1)]
    s = cloud_info(PointCloud(xyz, cls)).suggestion
    assert (s.cell_m, s.closing_cells) == (0.5, 1)
    assert s.returns == 600 and s.median_per_cell < FEW_RETURNS
    assert "sparse" in s.reason


def test_the_band_is_lowered_to_a_short_clouds_top() -> None:
    rng = np.random.default_rng(1)
    xy = rng.uniform(0, 10, (20000, 2))
    z = np.r_[np.zeros(10000), rng.uniform(0, 2.0, 10000)]  # nothing above 2 m
    info = cloud_info(
        PointCloud(np.column_stack([xy, z]), np.r_[np.full(10000, 2), np.ones(10000)])
    )
    assert info.band_m == (1.0, 1.9)
    assert info.as_dict()["suggested"]["reason"].startswith(
        "band 1..1.9 m: ingest's 1..3 m lowered"
    )
    asked = cloud_info(PointCloud(np.column_stack([xy, z])), band_m=(0.5, 1.0))
    assert asked.band_m == (0.5, 1.0) and asked.band_returns == int(((z >= 0.5) & (z <= 1.0)).sum())


def test_cell_warning_beyond_the_ratio_only() -> None:
    s = CellSuggestion(0.1, 0, "r", 100, 5.0, 0.02)
    assert cell_warning(0.1 * WARN_RATIO, s) is None and cell_warning(0.1 / WARN_RATIO, s) is None
    coarse = cell_warning(0.1 * WARN_RATIO * 1.01, s)
    assert coarse is not None and "3.03x coarser than the 0.1 m" in coarse
    fine = cell_warning(0.01, s)
    assert fine is not None and "10x finer" in fine and "consider --cell 0.1" in fine
    assert cell_warning(5.0, CellSuggestion(0.5, 0, "none", 0, 0.0, float("nan"))) is None
    assert suggest_cell(np.zeros((0, 3))).returns == 0


def test_ingest_warns_once_when_its_cell_is_far_from_the_suggestion(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cloud, _ = synthetic_forest(outliers=0)
    path = tmp_path / "plot.laz"
    write_las(cloud, path)
    base = [str(path), "--band", "1:1.6", "--quiet"]
    assert main(["ingest", *base, "--out", str(tmp_path / "a.yaml"), "--cell", "0.5"]) == 0
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert err.startswith("forestnav ingest: warning: the cell 0.5 m is 10x coarser than the")
    assert "consider --cell 0.05" in err
    assert main(["ingest", *base, "--out", str(tmp_path / "b.yaml"), "--cell", "0.1"]) == 0
    assert capsys.readouterr().err == ""


@pytest.mark.parametrize(
    ("content", "argv", "needle"),
    [
        (b"", [], "is empty"),
        (b"1 2 3\n4 5 nan\n", [], "NaN"),
        (b"1 2 3\n4 5 6\n", ["--band", "3:1"], "--band needs finite LO < HI"),
        (b"1 2 3\n4 5 6\n", ["--band", "x"], "--band must be LO:HI"),
    ],
)
def test_bad_input_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], content: bytes, argv: list[str], needle: str
) -> None:
    path = tmp_path / "c.xyz"
    path.write_bytes(content)
    assert main(["info", str(path), *argv]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err.count("\n") == 1
    assert captured.err.startswith("forestnav info: error: ") and needle in captured.err
    assert main(["info", str(tmp_path / "missing.laz")]) == 2
    assert capsys.readouterr().err.count("\n") == 1
