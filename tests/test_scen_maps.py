"""``forestnav scen`` on a scenario file whose lines name several maps: each on its own map."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from forestnav import save_map
from forestnav.cli import main

from conftest import FIXTURES, grid_from

# the same query on two maps: around the wall's gap (7.657) and straight (6.0)
WALL = "0\t{m}\t7\t5\t0\t2\t6\t2\t7.65685425\n"
OPEN = "0\t{m}\t7\t5\t0\t2\t6\t2\t6.00000000\n"


@pytest.fixture
def two_maps(tmp_path: Path) -> Path:
    save_map(grid_from(FIXTURES["wall_gap"]), tmp_path / "wall.map")
    save_map(grid_from(["." * 7] * 5), tmp_path / "open.map")
    return tmp_path


def _run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, dict | None, str]:  # type: ignore[type-arg]
    code = main(["scen", *argv, "--json"])
    cap = capsys.readouterr()
    return code, (json.loads(cap.out) if cap.out else None), cap.err


def test_every_line_runs_on_the_map_it_names(
    two_maps: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    scen = two_maps / "mixed.scen"
    lines = [WALL.format(m="wall.map"), OPEN.format(m="open.map")] * 3
    scen.write_text("version 1\n" + "".join(lines))
    code, doc, _ = _run(capsys, str(scen))
    assert code == 0 and doc is not None
    assert doc["scenarios"] == doc["solved"] == 6 and doc["mismatches"] == 0
    assert [Path(m).name for m in doc["maps"]] == ["wall.map", "open.map"]
    # a map given by --map serves the lines that name its file name; the other is found
    code, doc, _ = _run(capsys, str(scen), "--map", str(two_maps / "open.map"))
    assert code == 0 and doc is not None and doc["mismatches"] == 0


def test_a_map_that_is_neither_given_nor_found_is_refused(
    two_maps: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    scen = two_maps / "lost.scen"
    scen.write_text("version 1\n" + WALL.format(m="wall.map") + OPEN.format(m="gone.map") * 2)
    code, doc, err = _run(capsys, str(scen))
    assert code == 2 and doc is None and err.count("\n") == 1
    assert "2 line(s) name the map 'gone.map'" in err and "pass it with --map" in err
    # --map naming none of the scen's maps is refused too, not applied to every line
    code, _, err = _run(capsys, str(scen), "--map", str(two_maps / "open.map"))
    assert code == 2 and "--map open.map is none of the maps lost.scen names" in err


def test_one_map_for_a_scen_of_one_map_whatever_its_name(
    two_maps: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    scen = two_maps / "one.scen"
    scen.write_text("version 1\n" + OPEN.format(m="elsewhere/copy.map") * 2)
    code, doc, _ = _run(capsys, str(scen), "--map", str(two_maps / "open.map"))
    assert code == 0 and doc is not None and doc["solved"] == 2 and doc["mismatches"] == 0


def test_an_absolute_or_climbing_map_name_is_looked_up_by_file_name(
    two_maps: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    scen = two_maps / "abs.scen"
    text = WALL.format(m="/etc/wall.map") + OPEN.format(m="../../open.map")
    scen.write_text("version 1\n" + text)
    code, doc, _ = _run(capsys, str(scen))
    assert code == 0 and doc is not None and doc["mismatches"] == 0
    assert sorted(Path(m).parent for m in doc["maps"]) == [two_maps, two_maps]


def test_a_line_whose_size_differs_from_its_map_is_refused(
    two_maps: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    scen = two_maps / "size.scen"
    scen.write_text(
        "version 1\n" + OPEN.format(m="open.map") + "0\twall.map\t9\t5\t0\t2\t6\t2\t1\n"
    )
    code, _, err = _run(capsys, str(scen))
    assert code == 2 and "a scenario of map 'wall.map' is 9x5" in err
