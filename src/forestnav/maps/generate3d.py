"""A seeded synthetic forest as a :class:`~forestnav.maps.voxel.VoxelMap`, for tests and benchmarks.

:func:`forest_voxel_map` plants trunks on a jittered planting grid, gives each
tree a crown (an ellipsoid whose base lies between ``crown_base_m`` and the top
of the map) and a few branches (short horizontal cylinders from the trunk),
and scatters undergrowth (flattened ellipsoids below ``undergrowth_m``): a
quadrotor crossing it must thread between stems, duck under crowns and climb
over shrubs. Heights are above ground (layer 0 at ``origin_z``).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from forestnav.errors import InvalidParameterError
from forestnav.limits import check_allocation
from forestnav.maps.voxel import VoxelMap

__all__ = ["forest_voxel_map", "free_voxel_near"]


def _ellipsoid(occ, cx, cy, cz, rx, ry, rz, r, origin_z):
    """Block the voxels whose centre lies in an ellipsoid (metres; centre above ground)."""
    nz, ny, nx = occ.shape
    x0, x1 = max(0, int((cx - rx) / r)), min(nx, int((cx + rx) / r) + 2)
    y0, y1 = max(0, int((cy - ry) / r)), min(ny, int((cy + ry) / r) + 2)
    z0 = max(0, int((cz - rz - origin_z) / r))
    z1 = min(nz, int((cz + rz - origin_z) / r) + 2)
    if x0 >= x1 or y0 >= y1 or z0 >= z1:
        return
    zz, yy, xx = np.mgrid[z0:z1, y0:y1, x0:x1]
    wx = (xx + 0.5) * r
    wy = (yy + 0.5) * r
    wz = origin_z + (zz + 0.5) * r
    inside = ((wx - cx) / rx) ** 2 + ((wy - cy) / ry) ** 2 + ((wz - cz) / rz) ** 2 <= 1.0
    # rows from the top: world y grows northwards, row 0 is the north edge
    occ[z0:z1, ny - y1 : ny - y0, x0:x1] |= inside[:, ::-1, :]


def forest_voxel_map(
    size: tuple[int, int, int] = (256, 256, 64),
    *,
    resolution: float = 0.1,
    origin_z: float = 0.0,
    spacing_m: float = 3.0,
    trunk_radius_m: tuple[float, float] = (0.12, 0.3),
    crown_base_m: tuple[float, float] = (3.0, 5.0),
    undergrowth_m: float = 1.4,
    undergrowth: float = 0.25,
    branches: int = 3,
    seed: int = 0,
) -> VoxelMap:
    """A synthetic forest of ``size = (nx, ny, nz)`` voxels of ``resolution`` metres.

    Parameters
    ----------
    size
        Voxels along x, y and z.
    resolution
        Voxel edge, metres.
    origin_z
        Height above ground of the bottom of layer 0, metres.
    spacing_m
        Planting grid; each trunk is moved by up to a third of it.
    trunk_radius_m
        Range of the trunk radii.
    crown_base_m
        Range of the heights above ground where crowns begin.
    undergrowth_m
        Top of the undergrowth, metres above ground.
    undergrowth
        Shrub density: about ``undergrowth * spacing_m ** 2 / 2`` shrubs around each tree.
    branches
        Branches per tree (horizontal, 0.5-1.5 m long, between 1.5 m and the crown).
    seed
        Seed of ``numpy.random.default_rng``.

    Examples
    --------
    >>> vm = forest_voxel_map((40, 30, 20), resolution=0.2, seed=1)
    >>> vm.shape, 0.02 < vm.obstacle_ratio < 0.4
    ((20, 30, 40), True)
    """
    nx, ny, nz = (int(v) for v in size)
    if min(nx, ny, nz) < 1:
        raise InvalidParameterError(f"size must be three positive voxel counts, got {size}")
    r = float(resolution)
    if not math.isfinite(r) or r <= 0:
        raise InvalidParameterError(f"resolution must be > 0 metres, got {resolution}")
    check_allocation(float(nx) * ny * nz * 2.0, f"a {nx}x{ny}x{nz} synthetic forest")
    rng = np.random.default_rng(seed)
    occ = np.zeros((nz, ny, nx), bool)
    w, h, top = nx * r, ny * r, origin_z + nz * r
    trees = []
    for gx in np.arange(spacing_m / 2, w, spacing_m):
        for gy in np.arange(spacing_m / 2, h, spacing_m):
            jx, jy = rng.uniform(-spacing_m / 3, spacing_m / 3, 2)
            trees.append((gx + jx, gy + jy, rng.uniform(*trunk_radius_m)))
    for tx, ty, tr in trees:
        _ellipsoid(occ, tx, ty, (origin_z + top) / 2, tr, tr, 1e9, r, origin_z)  # the trunk
        base = rng.uniform(*crown_base_m)
        crx = rng.uniform(0.8, 1.8)
        crz = max(0.5, (top - base) * rng.uniform(0.5, 0.9))
        _ellipsoid(occ, tx, ty, base + crz, crx, crx * rng.uniform(0.7, 1.3), crz, r, origin_z)
        for _ in range(branches):
            a = rng.uniform(0, 2 * math.pi)
            length = rng.uniform(0.5, 1.5)
            bz = rng.uniform(1.5, max(1.6, base))
            for t in np.linspace(0.0, length, max(2, int(length / r) + 1)):
                _ellipsoid(
                    occ,
                    tx + t * math.cos(a),
                    ty + t * math.sin(a),
                    bz,
                    0.06,
                    0.06,
                    0.06,
                    r,
                    origin_z,
                )
        for _ in range(rng.poisson(undergrowth * spacing_m * spacing_m / 2)):
            sx, sy = (
                tx + rng.uniform(-spacing_m, spacing_m),
                ty + rng.uniform(-spacing_m, spacing_m),
            )
            sr = rng.uniform(0.3, 0.8)
            _ellipsoid(occ, sx, sy, 0.0, sr, sr * rng.uniform(0.6, 1.4), undergrowth_m, r, origin_z)
    meta = {"source": f"forest_voxel_map(seed={seed})", "height_band_m": (origin_z, top)}
    return VoxelMap(occ, r, (0.0, 0.0, origin_z), meta=meta)


def free_voxel_near(free: NDArray[np.bool_], voxel: tuple[int, int, int]) -> tuple[int, int, int]:
    """The free voxel nearest to ``voxel`` (x, y, z) in a ``[z, y, x]`` mask (ties: first)."""
    zz, yy, xx = np.nonzero(free)
    if len(xx) == 0:
        raise InvalidParameterError("the map has no free voxel")
    d = (xx - voxel[0]) ** 2 + (yy - voxel[1]) ** 2 + (zz - voxel[2]) ** 2
    k = int(np.argmin(d))
    return int(xx[k]), int(yy[k]), int(zz[k])
