"""`forestnav reproduce --quick`: files, summary shape, determinism, the generated fallback."""

from __future__ import annotations

import json

import pytest

from forestnav.cli import main
from forestnav.reproduce import reproduce
from forestnav.reproduce.common import read_rows
from forestnav.reproduce.paper import cell_to_paper, paper_to_cell

TIME_COLUMNS = {"time_s", "search_time_s"}


def _strip(rows):
    return [{k: v for k, v in r.items() if k not in TIME_COLUMNS} for r in rows]


def test_table1_and_table2_quick(tmp_path):
    doc = reproduce(
        ["table1", "table2"], tmp_path, quick=True, repeats=1, progress=False, log=lambda m: None
    )
    assert set(doc["table1"]["selected"]) >= {"a", "b", "k"}
    # the whole-pipeline k sweep: both pipelines at every k, no collision, a k selected
    pipe = doc["table1"]["pipeline"]
    assert {(r["planner"], r["k"]) for r in pipe} == {
        (p, k) for p in ("improved", "improved_bounded") for k in (0.0, 0.25, 2.0)
    }
    assert all(r["collisions"] == 0 and r["success"] == r["maps"] for r in pipe)
    assert set(doc["table1"]["pipeline_selected"]) == {"improved", "improved_bounded"}
    assert {"opt1+2+3-k2", "bounded"} <= set(doc["table2"]["stages"])
    t2 = doc["table2"]
    assert t2["maps_per_size"] == 5 and t2["collisions"] == 0
    assert set(t2["stages"]) >= {"traditional", "opt1", "opt1+2", "opt1+2+3"}
    assert set(t2["reduction_pct"]["opt1+2+3"]) >= {
        "nodes",
        "time",
        "turning_points",
        "length",
        "total_turning_angle",
    }
    # the smoothed curve has no turning point, and pruning shortens the path
    assert t2["stages"]["opt1+2+3"]["turning_points"] == 0
    assert t2["stages"]["opt1+2"]["length"] < t2["stages"]["opt1"]["length"]
    # the paper's pipeline judged against every baseline, the flyable A* among them
    assert set(t2["versus_pct"]) == {"traditional", "traditional-euclidean", "traditional+2+3"}
    assert set(t2["versus_pct"]["traditional+2+3"]) == {"opt1+2+3", "bounded"}
    # the flyable baseline is pruned and smoothed like opt1+2+3: no turning point either
    assert t2["stages"]["traditional+2+3"]["turning_points"] == 0
    for name in (
        "table1.csv",
        "table2.csv",
        "report.md",
        "summary.json",
        "table2_fig7_20.png",
        "table1_fig5_heatmaps.png",
        "table1_k_tradeoff.png",
    ):
        assert (tmp_path / name).stat().st_size > 0
    report = (tmp_path / "report.md").read_text()
    assert "64.87%" in report and "Table 1" in report
    saved = json.loads((tmp_path / "summary.json").read_text())
    assert saved["table2"]["maps_per_size"] == 5
    # same seeds, same CSV except the times
    first = _strip(read_rows(tmp_path / "table2.csv"))
    reproduce("table2", tmp_path, quick=True, repeats=1, progress=False, log=lambda m: None)
    assert _strip(read_rows(tmp_path / "table2.csv")) == first
    # the table1 summary survives a later table2-only run
    assert "table1" in json.loads((tmp_path / "summary.json").read_text())


def test_table3_generated_fallback(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("FORESTNAV_DATA", str(tmp_path / "no-data"))
    code = main(
        [
            "reproduce",
            "table3",
            "--quick",
            "--out",
            str(tmp_path),
            "--no-progress",
            "--repeats",
            "1",
        ]
    )
    assert code == 0
    assert "GENERATED" in capsys.readouterr().err
    s = json.loads((tmp_path / "summary.json").read_text())["table3"]
    assert s["map"]["source"] == "generated" and (s["map"]["width"], s["map"]["height"]) == (
        246,
        200,
    )
    assert len(s["pairs"]) == 4 and s["collisions"] == 0
    for p in s["pairs"]:
        assert {
            "astar",
            "weighted_astar",
            "rrt",
            "apf",
            "improved",
            "theta_star",
            "astar_euclidean",
            "astar_flyable",
            "improved_bounded",
        } <= set(p["results"])
        # Euclidean A* expands at least the octile A*'s nodes (a weaker heuristic)
        assert p["results"]["astar_euclidean"]["nodes"] >= p["results"]["astar"]["nodes"]
        assert p["results"]["improved"]["success"]
    text = (tmp_path / "report.md").read_text()
    assert "GENERATED" in text
    assert "against A* + pruning + B-spline (beyond the paper): time " in text
    assert [site["key"] for site in s["sites"]] == ["plantation", "tls"]
    for key in ("plantation", "tls"):
        assert (tmp_path / f"table3_{key}_fig8_pair1.png").exists()
        assert (tmp_path / f"table3_{key}_map.yaml").exists()


def test_paper_coordinates():
    assert paper_to_cell((1, 200), 200) == (0, 0)
    assert paper_to_cell((246, 1), 200) == (245, 199)
    assert cell_to_paper(paper_to_cell((38, 35), 200), 200) == (38, 35)


def test_unknown_experiment(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["reproduce", "table9"])
    assert exc.value.code == 2 and "invalid choice" in capsys.readouterr().err


@pytest.mark.parametrize("repeats", ["0", "1001"])
def test_bad_repeats(tmp_path, capsys, repeats):
    code = main(["reproduce", "table1", "--repeats", repeats, "--out", str(tmp_path)])
    assert code == 2 and "--repeats must be in [1, 1000]" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("cloud", ["missing.laz"])
def test_missing_cloud(tmp_path, capsys, cloud):
    code = main(
        [
            "reproduce",
            "table3",
            "--quick",
            "--cloud",
            str(tmp_path / cloud),
            "--out",
            str(tmp_path),
            "--no-progress",
        ]
    )
    assert code == 2 and "cloud not found" in capsys.readouterr().err


def test_pipeline_k_rule_takes_the_fewest_nodes_within_half_a_percent():
    from forestnav.reproduce.table1 import select_k

    def row(k, nodes, rel):
        return {"planner": "improved", "k": k, "nodes": nodes, "rel_length": rel}

    agg = [row(0.0, 120, 0.910), row(0.5, 90, 0.9140), row(2.0, 70, 0.9150), row(4.0, 60, 0.95)]
    # best 0.910: within 0.5% means <= 0.91455; k = 2 (0.915) is just outside
    assert select_k(agg)["improved"]["k"] == 0.5
    agg[2]["rel_length"] = 0.9145
    assert select_k(agg)["improved"]["k"] == 2.0
