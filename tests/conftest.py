"""Shared fixtures: small named grids and access to the shared benchmark data."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from forestnav import GridMap
from forestnav.fileio import data_dir


def empty_grid() -> GridMap:
    """A free 20x20 map."""
    return GridMap(np.zeros((20, 20), bool))


def wall_with_gap_grid() -> GridMap:
    """A vertical wall at x = 10 with a one-cell gap at y = 17."""
    occ = np.zeros((20, 20), bool)
    occ[:, 10] = True
    occ[17, 10] = False
    return GridMap(occ)


def grid_from(rows: list[str], resolution: float = 1.0) -> GridMap:
    """A map from strings: '#' obstacle, anything else free (row 0 at the top)."""
    return GridMap(np.array([[c == "#" for c in r] for r in rows]), resolution)


FIXTURES = {
    "empty": ["......", "......", "......", "......"],
    "wall_gap": [
        ".......",
        "...#...",
        "...#...",
        "...#...",
        ".......",
    ],
    "maze": [
        "........",
        ".######.",
        ".#....#.",
        ".#.##.#.",
        ".#..#...",
        ".####.#.",
        "......#.",
    ],
    "unreachable": [
        "...#...",
        "...#...",
        "...#...",
    ],
    "diagonal_gap": [
        "....",
        ".#..",
        "..#.",
        "....",
    ],
}


@pytest.fixture(params=sorted(FIXTURES))
def fixture_grid(request: pytest.FixtureRequest) -> tuple[str, GridMap]:
    return request.param, grid_from(FIXTURES[request.param])


def require_data(*parts: str) -> Path:
    """Path inside the shared data folder, or skip the test with the reason."""
    p = data_dir().joinpath(*parts)
    if not p.exists():
        pytest.skip(f"shared data not found: {p} (set FORESTNAV_DATA to the data folder)")
    return p
