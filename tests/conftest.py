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


# ------------------------------------------------------------ independent oracles
def inflated_oracle(occ: np.ndarray, radius_cells: float) -> np.ndarray:
    """Cells whose centre lies within ``radius_cells`` of an obstacle centre (brute force)."""
    occ = np.asarray(occ, bool)
    if radius_cells <= 0 or not occ.any():
        return occ.copy()
    from scipy.spatial import cKDTree

    ys, xs = np.nonzero(occ)
    tree = cKDTree(np.column_stack([xs, ys]).astype(float))
    hh, ww = occ.shape
    gy, gx = np.mgrid[0:hh, 0:ww]
    d, _ = tree.query(np.column_stack([gx.ravel(), gy.ravel()]).astype(float))
    return (d.reshape(hh, ww) <= radius_cells + 1e-9) | occ


def dense_path_free(
    grid: GridMap,
    path: np.ndarray,
    clearance_m: float = 0.0,
    *,
    step: float = 0.02,
    closed: bool = True,
) -> bool:
    """Independent dense re-check: every point sampled along ``path`` lies in free cells.

    Samples every ``step`` cells (both ends included); a sample must not lie in a
    blocked cell of the map inflated by ``clearance_m`` (brute-force inflation), or
    off the map. ``closed`` also blocks samples on the boundary of a blocked cell
    (within 1e-9). It cannot see a touch between samples, so it can only miss
    collisions, never invent them.
    """
    p = np.asarray(path, dtype=np.float64).reshape(-1, 2)
    if p.shape[0] == 0:
        return False
    occ = inflated_oracle(grid.raw_occupancy, clearance_m / grid.resolution) | grid.occupancy
    pts = [p[:1]]
    for a, b in zip(p[:-1], p[1:], strict=True):
        n = max(1, int(np.ceil(np.hypot(*(b - a)) / step)))
        t = np.arange(1, n + 1)[:, None] / n
        pts.append(a + t * (b - a))
    q = np.concatenate(pts)
    hh, ww = occ.shape
    eps = 1e-9 if closed else -1e-9
    for dx in (-eps, eps):
        for dy in (-eps, eps):
            cx = np.floor(q[:, 0] + 0.5 + dx).astype(int)
            cy = np.floor(q[:, 1] + 0.5 + dy).astype(int)
            off = (cx < 0) | (cy < 0) | (cx >= ww) | (cy >= hh)
            if off.any():
                return False
            if occ[cy, cx].any():
                return False
    return True
