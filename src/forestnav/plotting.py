"""Figures: a map with its planned path(s). Plotting only reads results; it never plans.

matplotlib's non-interactive Agg backend is used, so figures render without a
screen. Files are written atomically (temp file + rename).
"""

from __future__ import annotations

import io
import math
import os
from collections.abc import Mapping, Sequence
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from numpy.typing import ArrayLike, NDArray

from forestnav.export.corners import corner_triangles
from forestnav.export.mission import Mission
from forestnav.export.verify import _leg_heights
from forestnav.fileio import atomic_write
from forestnav.maps.grid import GridMap

__all__ = [
    "MAX_DISPLAY_PIXELS",
    "STAGE_STYLE",
    "display_image",
    "draw_map",
    "draw_paths",
    "draw_profile",
    "figure_png",
    "plot_plan",
    "render_plan_png",
    "save_figure",
]

STAGE_STYLE: dict[str, dict[str, Any]] = {
    "raw": {"color": "tab:orange", "lw": 1.2, "ls": "--", "label": "grid path (search)"},
    "pruned": {
        "color": "tab:blue",
        "lw": 1.4,
        "ls": "-",
        "marker": "o",
        "ms": 3,
        "label": "turning points removed",
    },
    "smoothed": {"color": "tab:red", "lw": 2.0, "ls": "-", "label": "B-spline"},
    "path": {"color": "tab:red", "lw": 2.0, "ls": "-", "label": "path"},
    "mission": {
        "color": "tab:purple",
        "lw": 1.0,
        "ls": "-",
        "marker": "s",
        "ms": 3,
        "label": "mission legs",
    },
}


#: Longest side of the map image drawn, pixels; larger maps are max-pooled to it.
MAX_DISPLAY_PIXELS = 2000

_FREE, _UNKNOWN, _OBSTACLE = 1.0, 0.75, 0.0
#: Resolution of saved figures, dots per inch.
_DPI = 130


def _pool_any(mask: NDArray[np.bool_], k: int) -> NDArray[np.bool_]:
    """``True`` per block of ``k`` columns where any cell of the rows is ``True``."""
    rows = np.logical_or.reduce(mask, axis=0) if mask.shape[0] > 1 else mask[0]
    starts = np.arange(0, rows.shape[0], k)
    return np.asarray(np.logical_or.reduceat(rows, starts), dtype=bool)


def display_image(
    grid: GridMap,
    unknown: NDArray[np.bool_] | None = None,
    *,
    max_pixels: int = MAX_DISPLAY_PIXELS,
) -> tuple[NDArray[np.float32], int]:
    """The map as a grey image of at most ``max_pixels`` a side, and its block size ``k``.

    Each pixel shows a block of ``k x k`` cells (``k = 1`` for a map that fits):
    black (0) when any cell of the block is a known obstacle, else grey (0.75)
    when any is unknown, else white (1). Taking the maximum over a block, never
    the mean, keeps every obstacle visible however large the map; the blocks
    are pooled a strip of rows at a time, so no full-size temporary is made.

    Examples
    --------
    >>> occ = np.zeros((5, 5), bool); occ[4, 4] = True
    >>> img, k = display_image(GridMap(occ), max_pixels=2)
    >>> k, img.tolist()
    (3, [[1.0, 1.0], [1.0, 0.0]])
    """
    occ = grid.occupancy
    h, w = occ.shape
    k = max(1, math.ceil(max(h, w) / max_pixels))
    img = np.empty((math.ceil(h / k), math.ceil(w / k)), dtype=np.float32)
    for i, r in enumerate(range(0, h, k)):
        block = occ[r : r + k]
        if unknown is None:
            known, unk = block, None
        else:
            unk = unknown[r : r + k]
            known = block & ~unk
        line = np.full(img.shape[1], _FREE, dtype=np.float32)
        if unk is not None:
            line[_pool_any(unk, k)] = _UNKNOWN
        line[_pool_any(known, k)] = _OBSTACLE
        img[i] = line
    return img, k


def draw_map(
    ax: Any,
    grid: GridMap,
    *,
    unknown: np.ndarray | None = None,
    max_pixels: int = MAX_DISPLAY_PIXELS,
) -> None:
    """Obstacles black on white in cell coordinates (x right, y down, row 0 at the top).

    Unknown cells are grey. A map larger than ``max_pixels`` a side is drawn
    max-pooled (:func:`display_image`); the axes stay in cells, so paths drawn
    over it keep their full precision. Give the pixels the axes will have in
    the saved figure, so that the image is never shrunk when it is rendered
    (which would drop obstacle pixels again).
    """
    img, k = display_image(grid, unknown, max_pixels=max_pixels)
    ax.imshow(
        img,
        cmap="gray",
        vmin=0,
        vmax=1,
        origin="upper",
        interpolation="nearest",
        # a pixel covers k cells; the last block may reach past the map's edge
        extent=(-0.5, img.shape[1] * k - 0.5, img.shape[0] * k - 0.5, -0.5),
    )
    ax.set_xlim(-0.5, grid.width - 0.5)
    ax.set_ylim(grid.height - 0.5, -0.5)
    ax.set_aspect("equal")
    ax.set_xlabel(f"x (cells of {grid.resolution:.4g} m)")
    ax.set_ylabel("y (cells, row 0 at the top)")


def draw_paths(
    ax: Any,
    paths: Mapping[str, ArrayLike],
    start: Sequence[float],
    goal: Sequence[float],
    styles: Mapping[str, Mapping[str, Any]] | None = None,
) -> None:
    """Paths by name (``STAGE_STYLE`` or ``styles``); start (green dot), goal (red star)."""
    styles = styles or {}
    for name, p in paths.items():
        arr = np.asarray(p, dtype=np.float64).reshape(-1, 2)
        if arr.shape[0] == 0:
            continue
        st = dict(STAGE_STYLE.get(name, {"lw": 1.5, "label": name}))
        st.update(styles.get(name, {}))
        ax.plot(arr[:, 0], arr[:, 1], **st)
    ax.plot(*start, "o", color="limegreen", mec="k", ms=9, label="start", zorder=5)
    ax.plot(*goal, "*", color="red", mec="k", ms=14, label="goal", zorder=5)


def save_figure(fig: Any, path: str | os.PathLike[str], dpi: int = _DPI) -> None:
    """Save a figure as PNG atomically and close it."""
    with atomic_write(path, "wb") as fh:
        fh.write(figure_png(fig, dpi))


def figure_png(fig: Any, dpi: int = _DPI) -> bytes:
    """A figure as PNG bytes; the figure is closed."""
    buf = io.BytesIO()
    try:
        fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight")
    finally:
        plt.close(fig)
    return buf.getvalue()


def plot_plan(
    grid: GridMap,
    result: Any,
    path: str | os.PathLike[str],
    *,
    title: str | None = None,
) -> None:
    """Draw the map, the result's stages (raw, pruned, smoothed) or its path, start and goal."""
    png = render_plan_png(grid, result, title=title)
    with atomic_write(path, "wb") as fh:
        fh.write(png)


def _map_pixels(fig: Any, ax: Any, grid: GridMap, dpi: float) -> int:
    """Pixels of the map's long side in the saved figure (aspect equal in the axes box)."""
    box = ax.get_position()
    fw, fh = fig.get_size_inches()
    scale = min(box.width * fw / grid.width, box.height * fh / grid.height)  # inches/cell
    return max(1, int(scale * max(grid.width, grid.height) * dpi))


def render_plan_png(
    grid: GridMap, result: Any, *, title: str | None = None, mission: Mission | None = None
) -> bytes:
    """:func:`plot_plan` as PNG bytes, for callers that write several files together.

    With a ``mission`` (:func:`~forestnav.export.build_mission`) its legs are
    drawn over the map, and when the map has a ground model a profile panel
    below it (:func:`draw_profile`).
    """
    h, w = grid.shape
    scale = 7.0 / max(h, w)
    width, height = max(4.0, w * scale + 1.5), max(4.0, h * scale + 0.8)
    profile = None if mission is None else mission.data.profile
    if profile is None:
        fig, ax = plt.subplots(figsize=(width, height))
    else:
        fig, (ax, pax, hax) = plt.subplots(
            3,
            1,
            figsize=(width, height + 4.6),
            gridspec_kw={"height_ratios": [height, 2.6, 1.4], "hspace": 0.45},
        )
    pixels = min(MAX_DISPLAY_PIXELS, _map_pixels(fig, ax, grid, _DPI))
    draw_map(ax, grid, unknown=grid.meta.get("unknown"), max_pixels=pixels)
    paths = dict(result.stages) if result.stages else {"path": result.path}
    if mission is not None:
        paths["mission"] = mission.waypoints.cells
    start = result.path[0] if len(result.path) else None
    goal = result.path[-1] if len(result.path) else None
    if start is not None and goal is not None:
        draw_paths(ax, paths, start, goal)
    ax.set_title(title or f"{result.planner}: {result.status.value}")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    if mission is not None and profile is not None:
        draw_profile(pax, mission, heights=hax)
    return figure_png(fig)


def draw_profile(ax: Any, mission: Mission, *, heights: Any | None = None) -> None:
    """The vertical profile of a mission: ground, band and flight along the path.

    x is the horizontal distance from the start (metres), y the elevation in
    metres of the ground model's datum. The ground is brown, the flight band
    above it shaded (the band less the vertical margin dashed), the flight a
    blue line through the waypoints (squares): straight between them when the
    altitudes follow the ground, the ground plus the height in the terrain frame.
    With ``heights`` (a second axes), the flight's height above ground is drawn
    there against the band, at the scale of the band.
    """
    data = mission.data
    p = data.profile
    if p is None:
        return
    mode = data.mode
    d = p.distance_m
    ax.plot(d, p.ground_m, color="saddlebrown", lw=1.2, label="ground")
    bottom = float(np.nanmin(p.ground_m)) if np.isfinite(p.ground_m).any() else 0.0
    ax.fill_between(d, bottom - 1.0, p.ground_m, color="peru", alpha=0.35, lw=0)
    if mode.band_m is not None:
        lo, hi = mode.band_m
        ax.fill_between(
            d,
            p.ground_m + lo,
            p.ground_m + hi,
            color="tab:green",
            alpha=0.18,
            lw=0,
            label=f"flight band {lo:g}..{hi:g} m",
        )
    edges = _margin_edges(mission)
    if edges is not None:
        label = f"band less {mode.margin_m:g} m margin"
        if p.margin_m is not None and float(np.max(p.margin_m)) > mode.margin_m + 1e-9:
            label += " (widened for ground gaps)"
        for k, edge in enumerate(edges):
            ax.plot(
                d,
                p.ground_m + edge,
                color="tab:green",
                lw=0.8,
                ls="--",
                label=label if k == 0 else None,
            )
    ax.plot(d, p.flight_m, color="tab:blue", lw=1.6, label=f"flight ({mode.frame} frame)")
    ax.plot(
        p.waypoint_distance_m,
        p.waypoint_ground_m + data.height_m,
        "s",
        color="tab:purple",
        ms=3,
        label="waypoints",
    )
    ground = mode.ground
    datum = (
        "unknown datum"
        if ground is None or not ground.vertical_datum
        else str(ground.vertical_datum)
    )
    ax.set_xlabel("distance along the path (m)")
    ax.set_ylabel(f"elevation (m, {datum})")
    wp = mission.waypoints
    ax.set_title(
        f"profile: {data.height_m:g} m above ground; {wp.vertical_splits} legs split for "
        f"the ground ({wp.vertical_added} waypoints added)",
        fontsize=9,
    )
    ax.set_xlim(float(d[0]), float(d[-1]) if d[-1] > d[0] else float(d[0]) + 1.0)
    top = float(np.nanmax(p.flight_m)) if np.isfinite(p.flight_m).any() else bottom
    if mode.band_m is not None and np.isfinite(p.ground_m).any():
        top = max(top, float(np.nanmax(p.ground_m)) + mode.band_m[1])
    ax.set_ylim(bottom - 1.0, top + 1.0)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    if heights is not None:
        _draw_heights(heights, mission)


def _margin_edges(mission: Mission) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
    """Heights above ground the flight keeps at each profile sample: the band less the margin.

    The margin widens with the ground gap at each sample (the profile's ``margin_m``);
    ``None`` without a band or a margin.
    """
    p = mission.data.profile
    mode = mission.data.mode
    if p is None or mode.band_m is None or mode.margin_m <= 0:
        return None
    lo, hi = mode.band_m
    m = np.full(p.distance_m.shape, mode.margin_m) if p.margin_m is None else p.margin_m
    return np.asarray(lo + m, dtype=np.float64), np.asarray(hi - m, dtype=np.float64)


def _draw_heights(ax: Any, mission: Mission) -> None:
    """Height above ground along the path, with the band and its margin."""
    data = mission.data
    p = data.profile
    if p is None:
        return
    mode = data.mode
    d = p.distance_m
    h = p.height_m
    if mode.band_m is not None:
        lo, hi = mode.band_m
        ax.axhspan(lo, hi, color="tab:green", alpha=0.18, lw=0, label=f"band {lo:g}..{hi:g} m")
        edges = _margin_edges(mission)
        if edges is not None:
            for edge in edges:
                ax.plot(d, edge, color="tab:green", lw=0.8, ls="--")
        ax.set_ylim(lo - 0.5, hi + 0.5)
    ax.plot(d, h, color="tab:blue", lw=1.2, label="height above ground")
    ax.set_xlim(*p.distance_m[[0, -1]] if d[-1] > d[0] else (float(d[0]), float(d[0]) + 1.0))
    ax.set_xlabel("distance along the path (m)")
    ax.set_ylabel("above ground (m)")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)


def render_verify_png(grid: GridMap, plan: Any, report: Any) -> bytes:
    """The verified flight of a mission (``forestnav verify --plot``) as PNG bytes.

    Top: the map, every leg coloured by its clearance to the obstacle cells
    (red at 0, green at twice the clearance asked for and beyond), each corner
    triangle filled in its own colour, failures outlined; bottom: the height
    above ground along the flight against the band less the margin.
    """
    from matplotlib.collections import LineCollection
    from matplotlib.patches import Polygon

    h, w = grid.shape
    scale = 7.0 / max(h, w)
    width, height = max(5.0, w * scale + 2.0), max(4.0, h * scale + 0.8)
    fig, (ax, pax) = plt.subplots(
        2, 1, figsize=(width, height + 2.8), gridspec_kw={"height_ratios": [height, 2.2]}
    )
    pixels = min(MAX_DISPLAY_PIXELS, _map_pixels(fig, ax, grid, _DPI))
    draw_map(ax, grid, unknown=grid.meta.get("unknown"), max_pixels=pixels)
    cells = grid.world_to_cell(plan.xy)
    top = max(2.0 * report.clearance_m, 1e-6)
    cmap = plt.get_cmap("RdYlGn")
    norm = matplotlib.colors.Normalize(vmin=0.0, vmax=top)
    if cells.shape[0] > 1:
        segs = np.stack([cells[:-1], cells[1:]], axis=1)
        values = [min(r["clearance_cells_m"], top) for r in report.legs]
        lc = LineCollection(list(segs), cmap=cmap, norm=norm, linewidths=2.5, zorder=4)
        lc.set_array(np.asarray(values))
        ax.add_collection(lc)
        fig.colorbar(lc, ax=ax, fraction=0.04, pad=0.02, label="clearance to obstacle cells (m)")
    tris = corner_triangles(cells, np.asarray(report.cut_m) / grid.resolution)
    by_wp = {r["waypoint"]: r for r in report.corners}
    for k, row in by_wp.items():
        c = cmap(norm(min(row["clearance_cells_m"], top)))
        ax.add_patch(Polygon(tris[k - 1], closed=True, fc=c, ec="k", lw=0.4, alpha=0.8, zorder=5))
    ax.plot(*cells[0], "o", color="limegreen", mec="k", ms=9, label="take-off", zorder=6)
    ax.plot(*cells[-1], "*", color="red", mec="k", ms=14, label="last waypoint", zorder=6)
    verdict = "keeps the clearance and the band" if report.ok else "REFUSED"
    ax.set_title(f"verify: {len(report.legs)} legs, {len(report.corners)} corners, {verdict}")
    ax.legend(loc="upper left", bbox_to_anchor=(1.15, 1.0), fontsize=8)
    start = 0.0
    for k in range(max(plan.count - 1, 0)):
        hts, xy = _leg_heights(grid, plan, k)
        d = start + np.hypot(*(xy - xy[0]).T)
        pax.plot(d, hts, color="tab:blue", lw=1.4, label="flight" if k == 0 else None)
        start = float(d[-1])
    if report.window_m is not None:
        lo, hi = report.window_m
        pax.axhspan(lo, hi, color="tab:green", alpha=0.15, label="band less margin")
    pax.set_xlabel("distance along the flight (m)")
    pax.set_ylabel("height above ground (m)")
    pax.legend(loc="upper right", fontsize=8)
    pax.grid(alpha=0.3)
    return figure_png(fig)
