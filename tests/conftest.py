"""Shared fixtures: small named grids and access to the shared benchmark data."""

from __future__ import annotations

import itertools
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


def inflated_oracle3(occ: np.ndarray, radius_cells: float) -> np.ndarray:
    """Voxels whose centre lies within ``radius_cells`` of an obstacle centre (brute force)."""
    occ = np.asarray(occ, bool)
    if radius_cells <= 0 or not occ.any():
        return occ.copy()
    from scipy.spatial import cKDTree

    zz, yy, xx = np.nonzero(occ)
    tree = cKDTree(np.column_stack([xx, yy, zz]).astype(float))
    gz, gy, gx = np.mgrid[0 : occ.shape[0], 0 : occ.shape[1], 0 : occ.shape[2]]
    d, _ = tree.query(np.column_stack([gx.ravel(), gy.ravel(), gz.ravel()]).astype(float))
    return (d.reshape(occ.shape) <= radius_cells + 1e-9) | occ


def dense_path_free3(
    vmap, path: np.ndarray, clearance_m: float = 0.0, *, step: float = 0.02, blocked=None
) -> bool:
    """Independent dense re-check of a 3D path: every sample lies in free voxels.

    Samples every ``step`` voxels (both ends included); a sample must not lie in,
    or on the boundary of (within 1e-9), a blocked voxel of the map inflated by
    ``clearance_m`` (brute-force inflation of the raw obstacles), nor off the map.
    ``blocked`` adds voxels to refuse (height limits). It can miss a touch between
    samples, never invent one.
    """
    p = np.asarray(path, dtype=np.float64).reshape(-1, 3)
    if p.shape[0] == 0:
        return False
    occ = inflated_oracle3(vmap.raw_occupancy, clearance_m / vmap.resolution) | vmap.occupancy
    if blocked is not None:
        occ = occ | blocked
    pts = [p[:1]]
    for a, b in zip(p[:-1], p[1:], strict=True):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / step)))
        t = np.arange(1, n + 1)[:, None] / n
        pts.append(a + t * (b - a))
    q = np.concatenate(pts)
    nz, ny, nx = occ.shape
    for e in itertools.product((-1e-9, 1e-9), repeat=3):
        c = np.floor(q + 0.5 + np.asarray(e)).astype(int)
        if (c < 0).any() or (c[:, 0] >= nx).any() or (c[:, 1] >= ny).any() or (c[:, 2] >= nz).any():
            return False
        if occ[c[:, 2], c[:, 1], c[:, 0]].any():
            return False
    return True


def max_climb_deg(path: np.ndarray) -> float:
    """Steepest segment of a 3D path, degrees (brute force, for the tests)."""
    d = np.diff(np.asarray(path, float).reshape(-1, 3), axis=0)
    d = d[np.abs(d).sum(axis=1) > 1e-12]
    if len(d) == 0:
        return 0.0
    return float(np.degrees(np.arctan2(np.abs(d[:, 2]), np.hypot(d[:, 0], d[:, 1]))).max())
