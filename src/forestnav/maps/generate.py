"""Map generators for the experiments and demos.

* :func:`random_map`: the paper's random grids (section 2.3): an ``N x N`` (or
  ``W x H``) map with exactly ``round(ratio * W * H)`` obstacle cells drawn
  uniformly among the cells other than start and goal, re-drawn with a derived
  seed until start and goal are connected.
* :func:`forest_map`: a forest-like map parameterised in metres: trunks as discs
  in jittered rows (``layout="plantation"``) or scattered as a hard-core Poisson
  process (``layout="natural"``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from forestnav.errors import InvalidParameterError
from forestnav.maps.grid import GridMap

__all__ = ["RandomMap", "forest_map", "random_map"]


@dataclass(frozen=True)
class RandomMap:
    """A generated random map and how it was drawn.

    ``seed`` is the seed asked for; ``attempt`` the number of re-draws needed to
    connect start and goal (0 = first draw); the map was drawn from
    ``numpy.random.default_rng([seed, attempt])``.
    """

    grid: GridMap
    seed: int
    attempt: int
    start: tuple[int, int]
    goal: tuple[int, int]


def random_map(
    width: int,
    height: int | None = None,
    *,
    ratio: float = 0.4,
    seed: int = 0,
    start: tuple[int, int] | None = None,
    goal: tuple[int, int] | None = None,
    corner_cutting: bool = False,
    max_attempts: int = 10_000,
    resolution: float = 1.0,
) -> RandomMap:
    """Draw a random obstacle map whose start and goal are connected.

    Parameters
    ----------
    width, height
        Map size in cells (``height`` defaults to ``width``).
    ratio
        Obstacle ratio; exactly ``round(ratio * width * height)`` cells are blocked.
    seed
        Base seed. Draw ``i`` uses ``default_rng([seed, i])``.
    start, goal
        Cells ``(x, y)`` kept free; default top-left ``(0, 0)`` and bottom-right
        ``(W-1, H-1)``, the paper's (1, N) and (N, 1) in its bottom-up 1-based frame.
    corner_cutting
        Reachability rule used for the connectivity guarantee.

    Examples
    --------
    >>> m = random_map(20, ratio=0.4, seed=3)
    >>> int(m.grid.occupancy.sum()), m.grid.connected(m.start, m.goal)
    (160, True)
    """
    h = width if height is None else height
    if width < 1 or h < 1:
        raise InvalidParameterError(f"map size must be positive, got {width}x{h}")
    if not 0.0 <= ratio < 1.0:
        raise InvalidParameterError(f"obstacle ratio must be in [0, 1), got {ratio}")
    s = (0, 0) if start is None else (int(start[0]), int(start[1]))
    g = (width - 1, h - 1) if goal is None else (int(goal[0]), int(goal[1]))
    for name, c in (("start", s), ("goal", g)):
        if not (0 <= c[0] < width and 0 <= c[1] < h):
            raise InvalidParameterError(f"{name} {c} lies outside the {width}x{h} map")
    n_cells = width * h
    keep = {s[1] * width + s[0], g[1] * width + g[0]}
    n_obs = round(ratio * n_cells)
    candidates = np.array([i for i in range(n_cells) if i not in keep], dtype=np.int64)
    if n_obs > candidates.size:
        raise InvalidParameterError(f"ratio {ratio} leaves no room for start and goal")
    for attempt in range(max_attempts):
        rng = np.random.default_rng([seed, attempt])
        chosen = rng.choice(candidates, size=n_obs, replace=False)
        occ = np.zeros(n_cells, dtype=bool)
        occ[chosen] = True
        grid = GridMap(
            occ.reshape(h, width),
            resolution,
            meta={"generator": "random", "seed": seed, "attempt": attempt, "ratio": ratio},
        )
        if grid.connected(s, g, corner_cutting=corner_cutting):
            return RandomMap(grid, seed, attempt, s, g)
    raise InvalidParameterError(
        f"no connected {width}x{h} map at ratio {ratio} in {max_attempts} draws; lower the ratio"
    )


def _hard_core(
    rng: np.random.Generator,
    width_m: float,
    height_m: float,
    density_per_ha: float,
    min_spacing_m: float,
) -> list[tuple[float, float]]:
    """Stems of a hard-core Poisson process: uniform draws, each kept when no kept stem
    is closer than ``min_spacing_m`` (up to 50 draws per stem of the Poisson target).

    The accepted stems are binned in square buckets of the spacing, so a draw is
    compared with the stems of the 3 x 3 buckets around it only: every stem closer
    than the spacing lies in one of them, and the comparison is the one of the
    plain all-pairs test, so the stems are the same draw for draw (linear instead
    of quadratic in the stem count).
    """
    n_target = rng.poisson(density_per_ha * width_m * height_m / 10_000.0)
    pts: list[tuple[float, float]] = []
    s2 = min_spacing_m**2
    size = abs(min_spacing_m)
    buckets: dict[tuple[int, int], list[tuple[float, float]]] = {}
    tries = 0
    while len(pts) < n_target and tries < 50 * max(n_target, 1):
        tries += 1
        px, py = rng.uniform(0, width_m), rng.uniform(0, height_m)
        if size > 0:
            bx, by = int(px // size), int(py // size)
            near = (
                q
                for i in (bx - 1, bx, bx + 1)
                for j in (by - 1, by, by + 1)
                for q in buckets.get((i, j), ())
            )
            if not all((px - qx) ** 2 + (py - qy) ** 2 >= s2 for qx, qy in near):
                continue
            buckets.setdefault((bx, by), []).append((px, py))
        pts.append((px, py))
    return pts


def forest_map(
    width_m: float = 49.2,
    height_m: float = 40.0,
    *,
    resolution: float = 0.2,
    layout: str = "plantation",
    row_spacing_m: float = 4.0,
    tree_spacing_m: float = 3.0,
    jitter_m: float = 0.4,
    density_per_ha: float = 600.0,
    min_spacing_m: float = 1.5,
    trunk_diameter_m: float = 0.35,
    trunk_diameter_sd_m: float = 0.08,
    row_angle_deg: float = 0.0,
    seed: int = 0,
    keep_free: tuple[tuple[float, float], ...] = (),
    keep_free_radius_m: float = 1.0,
) -> GridMap:
    """A forest-like map: tree trunks as discs, parameterised in metres.

    Parameters
    ----------
    width_m, height_m
        Extent in metres (default 49.2 x 40 m = 246 x 200 cells at 0.2 m, the
        size of the paper's re-rasterised plantation map).
    resolution
        Cell size in metres.
    layout
        ``"plantation"``: trees on rows ``row_spacing_m`` apart, ``tree_spacing_m``
        apart along a row, each moved by a uniform jitter of up to ``jitter_m``;
        rows turned by ``row_angle_deg``. ``"natural"``: a hard-core Poisson
        process of ``density_per_ha`` stems per hectare with no two stems closer
        than ``min_spacing_m``.
    trunk_diameter_m, trunk_diameter_sd_m
        Trunk diameter at flight height: normal, clipped to >= one cell.
    keep_free
        World points (metres from the lower-left corner) kept clear of trunks
        within ``keep_free_radius_m`` (e.g. take-off and landing spots).
    seed
        Seed of the random layout (recorded in ``meta``).
    """
    if width_m <= 0 or height_m <= 0 or resolution <= 0:
        raise InvalidParameterError("forest extent and resolution must be positive")
    if layout not in {"plantation", "natural"}:
        raise InvalidParameterError(f"layout must be 'plantation' or 'natural', got {layout!r}")
    rng = np.random.default_rng(seed)
    w = round(width_m / resolution)
    h = round(height_m / resolution)
    if layout == "plantation":
        diag = float(np.hypot(width_m, height_m))
        us = np.arange(-diag, diag + tree_spacing_m, tree_spacing_m)
        vs = np.arange(-diag, diag + row_spacing_m, row_spacing_m)
        uu, vv = np.meshgrid(us, vs)
        th = np.deg2rad(row_angle_deg)
        cx, cy = width_m / 2, height_m / 2
        xs = cx + uu.ravel() * np.cos(th) - vv.ravel() * np.sin(th)
        ys = cy + uu.ravel() * np.sin(th) + vv.ravel() * np.cos(th)
        xs = xs + rng.uniform(-jitter_m, jitter_m, xs.size)
        ys = ys + rng.uniform(-jitter_m, jitter_m, ys.size)
        inside = (xs > -1) & (xs < width_m + 1) & (ys > -1) & (ys < height_m + 1)
        xs, ys = xs[inside], ys[inside]
    else:
        pts = _hard_core(rng, width_m, height_m, density_per_ha, min_spacing_m)
        xs = np.array([q[0] for q in pts])
        ys = np.array([q[1] for q in pts])
    diam = np.clip(rng.normal(trunk_diameter_m, trunk_diameter_sd_m, xs.size), resolution, None)
    # cell centres in metres from the lower-left corner
    cxs = (np.arange(w) + 0.5) * resolution
    cys = (h - 0.5 - np.arange(h)) * resolution
    occ = np.zeros((h, w), dtype=bool)
    for tx, ty, d in zip(xs, ys, diam, strict=True):
        if any(
            (tx - fx) ** 2 + (ty - fy) ** 2 < (keep_free_radius_m + d / 2) ** 2
            for fx, fy in keep_free
        ):
            continue
        r = d / 2
        c0 = max(int(np.floor((tx - r) / resolution)), 0)
        c1 = min(int(np.ceil((tx + r) / resolution)) + 1, w)
        r0 = max(int(h - 1 - np.floor((ty + r) / resolution)), 0)
        r1 = min(int(h - 1 - np.floor((ty - r) / resolution)) + 1, h)
        if c1 <= c0 or r1 <= r0:
            continue
        sub_x = cxs[c0:c1][None, :]
        sub_y = cys[r0:r1][:, None]
        # a cell is blocked when the disc covers its centre; the cell holding the
        # trunk's centre is always blocked, so thin trunks never vanish
        occ[r0:r1, c0:c1] |= (sub_x - tx) ** 2 + (sub_y - ty) ** 2 <= r * r
        ix, iy = int(tx // resolution), int(h - 1 - ty // resolution)
        if 0 <= ix < w and 0 <= iy < h:
            occ[iy, ix] = True
    meta = {"generator": "forest", "layout": layout, "seed": seed, "trees": int(xs.size)}
    return GridMap(occ, resolution, (0.0, 0.0), meta=meta)
