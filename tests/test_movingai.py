"""Moving AI benchmark oracle: A* cost equals the published optimal length.

A sample of lines per scenario file (every 25th plus the last, i.e. the longest
bucket) keeps the suite fast; ``scripts/check_movingai.py`` checks every line.
"""

from __future__ import annotations

import pytest

from forestnav import PlanningProblem
from forestnav.cli.scen import resolve_scen_map
from forestnav.fileio import data_dir
from forestnav.maps import load_map, read_scen
from forestnav.planning.grid_search import plan_astar

from conftest import require_data


def _scen_files() -> list:
    root = data_dir() / "movingai" / "scenarios"
    return sorted(root.glob("*/*.scen")) if root.is_dir() else []


@pytest.mark.parametrize("scen", _scen_files() or [None], ids=lambda p: p.stem if p else "none")
def test_sampled_lines_match_optimal(scen):
    if scen is None:
        require_data("movingai", "scenarios")
    lines = read_scen(scen)
    grid = load_map(resolve_scen_map(scen, lines[0].map))
    sample = [*lines[::25], lines[-1]]
    for sc in sample:
        r = plan_astar(PlanningProblem(grid, sc.start, sc.goal))
        assert r.ok, (scen.name, sc)
        assert abs(r.stats.cost - sc.optimal_length) <= 0.01, (scen.name, sc, r.stats.cost)


def test_a_bom_is_no_part_of_the_header_and_a_huge_size_says_so(tmp_path) -> None:
    from forestnav.errors import MapFormatError

    (tmp_path / "bom.map").write_bytes(
        b"\xef\xbb\xbftype octile\nheight 2\nwidth 3\nmap\n...\n.@.\n"
    )
    g = load_map(tmp_path / "bom.map")
    assert g.shape == (2, 3) and g.occupancy.tolist() == [[False] * 3, [False, True, False]]
    (tmp_path / "big.map").write_text("type octile\nheight 4000000000\nwidth 3\nmap\n...\n")
    with pytest.raises(MapFormatError, match="'height' of '4000000000' cells is too large"):
        load_map(tmp_path / "big.map")
