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
def box_gaps(cells: np.ndarray, obstacles: np.ndarray) -> np.ndarray:
    """``(N, M)`` distances between the closed unit squares (cubes) of two sets of cells."""
    gap = np.maximum(np.abs(cells[:, None, :] - obstacles[None]) - 1.0, 0.0)
    return np.sqrt((gap**2).sum(axis=2))


def inflated_oracle(occ: np.ndarray, radius_cells: float) -> np.ndarray:
    """Cells whose closed square comes closer than ``radius_cells`` to an obstacle's (brute force).

    The clearance margin by its definition (every point of a free cell keeps the
    radius from every point of every obstacle cell), by brute force over all
    pairs of cells; independent of the package's morphology.
    """
    occ = np.asarray(occ, bool)
    if radius_cells <= 0 or not occ.any():
        return occ.copy()
    out = occ.copy()
    n = int(np.ceil(radius_cells)) + 1
    for o in np.argwhere(occ):
        lo = np.maximum(o - n, 0)
        hi = np.minimum(o + n + 1, occ.shape)
        window = tuple(slice(a, b) for a, b in zip(lo, hi, strict=True))
        idx = np.argwhere(np.ones([b - a for a, b in zip(lo, hi, strict=True)], bool)) + lo
        near = box_gaps(idx.astype(float), o[None].astype(float))[:, 0] < radius_cells - 1e-9
        out[window] |= near.reshape(out[window].shape)
    return out


inflated_oracle3 = inflated_oracle


def point_box_distance(p: np.ndarray, centres: np.ndarray) -> np.ndarray:
    """Exact distances from points ``(N, D)`` to the closed unit boxes at ``centres`` ``(M, D)``."""
    gap = np.maximum(np.abs(p[:, None, :] - centres[None]) - 0.5, 0.0)
    return np.sqrt((gap**2).sum(axis=2))


def _segment_segment(p0, p1, q0, q1):
    """Distances between segments ``p0 p1`` (one, ``(D,)``) and ``q0 q1`` (many, ``(M, D)``)."""
    d1 = p1 - p0
    d2 = q1 - q0
    r = p0 - q0
    a = float(d1 @ d1)
    e = (d2 * d2).sum(axis=1)
    f = (d2 * r).sum(axis=1)
    c = r @ d1
    b = d2 @ d1
    denom = a * e - b * b
    s = np.where(
        denom > 1e-15, np.clip((b * f - c * e) / np.where(denom > 1e-15, denom, 1), 0, 1), 0
    )
    t = np.where(e > 1e-15, (b * s + f) / np.where(e > 1e-15, e, 1), 0)
    t_c = np.clip(t, 0, 1)
    s = np.where(t < 0, np.clip(-c / a, 0, 1) if a > 0 else 0, s)
    s = np.where(t > 1, np.clip((b - c) / a, 0, 1) if a > 0 else 0, s)
    cp = p0 + s[:, None] * d1
    cq = q0 + t_c[:, None] * d2
    return np.linalg.norm(cp - cq, axis=1)


def _clip_hits(a, b, lo, hi):
    """True for each box ``[lo, hi]`` (``(M, D)``) that the segment a-b meets (Liang-Barsky)."""
    d = b - a
    t0 = np.zeros(lo.shape[0])
    t1 = np.ones(lo.shape[0])
    for i in range(a.shape[0]):
        if abs(d[i]) < 1e-15:
            out = (a[i] < lo[:, i]) | (a[i] > hi[:, i])
            t0 = np.where(out, 2.0, t0)
            continue
        u = (lo[:, i] - a[i]) / d[i]
        v = (hi[:, i] - a[i]) / d[i]
        t0 = np.maximum(t0, np.minimum(u, v))
        t1 = np.minimum(t1, np.maximum(u, v))
    return t0 <= t1


def segment_box_distance(a: np.ndarray, b: np.ndarray, centres: np.ndarray) -> np.ndarray:
    """Exact distance from the segment a-b to each closed unit box (2D squares or 3D cubes).

    0 when they meet; otherwise the minimum over the segment's ends to the box and
    the segment to the box's edges (the closest features of two disjoint convex
    polytopes are a vertex and a feature, or two edges).
    """
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    dim = a.shape[0]
    if centres.shape[0] == 0:
        return np.zeros(0)
    lo = centres - 0.5
    hi = centres + 0.5
    best = np.minimum(
        point_box_distance(a[None], centres)[0], point_box_distance(b[None], centres)[0]
    )
    corners = np.array(list(itertools.product((-0.5, 0.5), repeat=dim)))
    for i, j in itertools.combinations(range(len(corners)), 2):
        if np.count_nonzero(corners[i] != corners[j]) != 1:
            continue  # not an edge of the box
        q0 = centres + corners[i]
        q1 = centres + corners[j]
        best = np.minimum(best, _segment_segment(a, b, q0, q1))
    return np.where(_clip_hits(a, b, lo, hi), 0.0, best)


def path_clearance(path: np.ndarray, blocked: np.ndarray) -> float:
    """Exact smallest distance (cells) from the polyline ``path`` to the boxes of ``blocked``."""
    p = np.asarray(path, dtype=np.float64).reshape(-1, blocked.ndim)
    centres = np.argwhere(blocked)[:, ::-1].astype(float)
    if centres.shape[0] == 0:
        return np.inf
    if p.shape[0] == 1:
        return float(point_box_distance(p, centres).min())
    best = np.inf
    for a, b in zip(p[:-1], p[1:], strict=True):
        # candidates: boxes whose centre is near the segment's bounding box
        reach = min(best, 1e9) + 1.0
        near = np.all(
            (centres >= np.minimum(a, b) - reach) & (centres <= np.maximum(a, b) + reach), axis=1
        )
        if near.any():
            best = min(best, float(segment_box_distance(a, b, centres[near]).min()))
    return best


def dense_path_free(
    grid: GridMap,
    path: np.ndarray,
    clearance_m: float = 0.0,
    *,
    step: float = 0.02,
    closed: bool = True,
) -> bool:
    """Independent exact re-check: the path keeps ``clearance_m`` from every raw obstacle cell.

    Every segment of ``path`` (cells) is measured exactly against the closed
    square of every raw obstacle cell (blocked before inflation, unknown
    included): it must stay at least ``clearance_m`` away (within 1e-9), and
    must not touch (``closed``) or enter (``closed=False``, the touching rule) a
    cell the map itself blocks, nor leave the map. ``step`` is unused (kept for
    the callers of the sampled check it replaces).
    """
    del step
    p = np.asarray(path, dtype=np.float64).reshape(-1, 2)
    if p.shape[0] == 0:
        return False
    hh, ww = grid.shape
    if (p < -0.5).any() or (p[:, 0] > ww - 0.5).any() or (p[:, 1] > hh - 0.5).any():
        return False
    res = grid.resolution
    if clearance_m > 0 and path_clearance(p, grid.raw_occupancy) * res < clearance_m - 1e-9:
        return False
    # the map's own blocked cells: touched (closed) or entered (open)
    d = path_clearance(p, grid.occupancy)
    return d > 1e-9 if closed else d >= 0 and not _enters(p, grid.occupancy)


def _enters(p: np.ndarray, blocked: np.ndarray) -> bool:
    """True when the polyline enters the interior of a blocked cell (the touching rule)."""
    centres = np.argwhere(blocked)[:, ::-1].astype(float)
    if centres.shape[0] == 0:
        return False
    shrink = 1e-7
    for a, b in zip(p[:-1], p[1:], strict=True) if p.shape[0] > 1 else [(p[0], p[0])]:
        if _clip_hits(a, b, centres - 0.5 + shrink, centres + 0.5 - shrink).any():
            return True
    return False


def dense_path_free3(
    vmap, path: np.ndarray, clearance_m: float = 0.0, *, step: float = 0.02, blocked=None
) -> bool:
    """Independent exact re-check of a 3D path (the 3D :func:`dense_path_free`).

    Every segment keeps ``clearance_m`` from every raw obstacle voxel's closed
    cube (exact segment-to-cube distance), touches no voxel the map blocks nor
    ``blocked`` (height limits), and stays on the map.
    """
    del step
    p = np.asarray(path, dtype=np.float64).reshape(-1, 3)
    if p.shape[0] == 0:
        return False
    nz, ny, nx = vmap.occupancy.shape
    if (p < -0.5).any() or (p[:, 0] > nx - 0.5).any() or (p[:, 1] > ny - 0.5).any():
        return False
    if (p[:, 2] > nz - 0.5).any():
        return False
    if clearance_m > 0:
        if path_clearance(p, vmap.raw_occupancy) * vmap.resolution < clearance_m - 1e-9:
            return False
    occ = vmap.occupancy if blocked is None else vmap.occupancy | blocked
    return path_clearance(p, occ) > 1e-9


def max_climb_deg(path: np.ndarray) -> float:
    """Steepest segment of a 3D path, degrees (brute force, for the tests)."""
    d = np.diff(np.asarray(path, float).reshape(-1, 3), axis=0)
    d = d[np.abs(d).sum(axis=1) > 1e-12]
    if len(d) == 0:
        return 0.0
    return float(np.degrees(np.arctan2(np.abs(d[:, 2]), np.hypot(d[:, 0], d[:, 1]))).max())
