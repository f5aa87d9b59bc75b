"""Figures: a map with its planned path(s). Plotting only reads results; it never plans.

matplotlib's non-interactive Agg backend is used, so figures render without a
screen. Files are written atomically (temp file + rename).
"""

from __future__ import annotations

import io
import os
from collections.abc import Mapping, Sequence
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from numpy.typing import ArrayLike

from forestnav.fileio import atomic_write
from forestnav.maps.grid import GridMap

__all__ = [
    "STAGE_STYLE",
    "draw_map",
    "draw_paths",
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
}


def draw_map(ax: Any, grid: GridMap, *, unknown: np.ndarray | None = None) -> None:
    """Obstacles black on white in cell coordinates (x right, y down, row 0 at the top)."""
    img = np.where(grid.occupancy, 0.0, 1.0)
    if unknown is not None:
        img = np.where(unknown, 0.75, img)
    ax.imshow(
        img,
        cmap="gray",
        vmin=0,
        vmax=1,
        origin="upper",
        interpolation="nearest",
        extent=(-0.5, grid.width - 0.5, grid.height - 0.5, -0.5),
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


def save_figure(fig: Any, path: str | os.PathLike[str], dpi: int = 130) -> None:
    """Save a figure as PNG atomically and close it."""
    with atomic_write(path, "wb") as fh:
        fh.write(figure_png(fig, dpi))


def figure_png(fig: Any, dpi: int = 130) -> bytes:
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


def render_plan_png(grid: GridMap, result: Any, *, title: str | None = None) -> bytes:
    """:func:`plot_plan` as PNG bytes, for callers that write several files together."""
    h, w = grid.shape
    scale = 7.0 / max(h, w)
    fig, ax = plt.subplots(figsize=(max(4.0, w * scale + 1.5), max(4.0, h * scale + 0.8)))
    draw_map(ax, grid, unknown=grid.meta.get("unknown"))
    paths = dict(result.stages) if result.stages else {"path": result.path}
    start = result.path[0] if len(result.path) else None
    goal = result.path[-1] if len(result.path) else None
    if start is not None and goal is not None:
        draw_paths(ax, paths, start, goal)
    ax.set_title(title or f"{result.planner}: {result.status.value}")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    return figure_png(fig)
