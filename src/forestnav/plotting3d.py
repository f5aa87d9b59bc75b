"""Figures of voxel maps and 3D paths: a perspective view and a side profile. Reads results only.

:func:`draw_voxels3d` draws the raw obstacle voxels as points coloured by height
(a random subset of at most :data:`MAX_POINTS`, seeded, so a figure is
repeatable) on matplotlib's 3D axes, in world metres; :func:`draw_profile`
draws a side view along a path: distance along its horizontal track against
height above ground, over the "curtain" of voxels in the columns the track
crosses (the obstacles a flight at that place climbs over or ducks under).
:func:`render_plan3d_png` puts both side by side for ``forestnav plan --plot``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from numpy.typing import ArrayLike, NDArray

from forestnav.maps.voxel import VoxelMap
from forestnav.plotting import STAGE_STYLE, figure_png

__all__ = [
    "MAX_POINTS",
    "draw_profile",
    "draw_voxels3d",
    "figure3d",
    "render_map3d_png",
    "render_plan3d_png",
]

#: most obstacle voxels drawn in a perspective view
MAX_POINTS = 40_000


def draw_voxels3d(ax: Any, vmap: VoxelMap, *, max_points: int = MAX_POINTS) -> None:
    """The raw obstacle voxels as points in world metres, coloured by height above ground."""
    z, y, x = np.nonzero(vmap.raw_occupancy)
    if len(x) > max_points:
        keep = np.random.default_rng(0).choice(len(x), max_points, replace=False)
        x, y, z = x[keep], y[keep], z[keep]
    w = vmap.voxel_to_world(np.column_stack([x, y, z]))
    size = max(1.0, min(12.0, 4.0e4 / max(len(x), 1)))
    ax.scatter(w[:, 0], w[:, 1], w[:, 2], c=w[:, 2], cmap="viridis", s=size, alpha=0.5, lw=0)
    lo = vmap.voxel_to_world([[-0.5, vmap.ny - 0.5, -0.5]])[0]
    hi = vmap.voxel_to_world([[vmap.nx - 0.5, -0.5, vmap.nz - 0.5]])[0]
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    span = hi - lo
    ax.set_box_aspect((span[0], span[1], max(span[2], 0.3 * max(span[0], span[1]))))
    ax.set_xlabel("X (m)")
    ax.set_ylabel("Y (m)")
    ax.set_zlabel("Z above ground (m)")


def _style(name: str, styles: Mapping[str, Mapping[str, Any]] | None) -> dict[str, Any]:
    st = dict(STAGE_STYLE.get(name, {"lw": 1.5, "label": name}))
    st.update((styles or {}).get(name, {}))
    return st


def draw_paths3d(
    ax: Any,
    vmap: VoxelMap,
    paths: Mapping[str, ArrayLike],
    styles: Mapping[str, Mapping[str, Any]] | None = None,
) -> None:
    """Voxel paths by name on 3D axes (world metres), start (green) and goal (red) of the first."""
    first = None
    for name, p in paths.items():
        arr = np.asarray(p, dtype=np.float64).reshape(-1, 3)
        if arr.shape[0] == 0:
            continue
        w = vmap.voxel_to_world(arr)
        ax.plot(w[:, 0], w[:, 1], w[:, 2], **_style(name, styles))
        first = w if first is None else first
    if first is not None:
        ax.scatter(
            *first[0], color="limegreen", edgecolor="k", s=60, label="start", depthshade=False
        )
        ax.scatter(
            *first[-1],
            color="red",
            marker="*",
            edgecolor="k",
            s=140,
            label="goal",
            depthshade=False,
        )


def _track(path: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Cumulative horizontal distance (voxels) at each point, and points every half voxel."""
    d = np.hypot(*np.diff(path[:, :2], axis=0).T) if len(path) > 1 else np.zeros(0)
    along = np.concatenate([[0.0], np.cumsum(d)])
    if along[-1] <= 0:
        return along, path[:1, :2]
    s = np.linspace(0.0, along[-1], max(2, int(np.ceil(along[-1] / 0.5)) + 1))
    xy = np.column_stack([np.interp(s, along, path[:, 0]), np.interp(s, along, path[:, 1])])
    return along, xy


def draw_profile(
    ax: Any,
    vmap: VoxelMap,
    paths: Mapping[str, ArrayLike],
    styles: Mapping[str, Mapping[str, Any]] | None = None,
    *,
    limits: Sequence[float | None] = (None, None),
) -> None:
    """Side profile along the first path: distance along its track vs height above ground.

    Behind it, the voxels of the columns that track crosses (dark: blocked,
    grey: unknown); every path is drawn against its own distance along track.
    ``limits`` draws the height limits (``min_height_m``, ``max_height_m``).
    """
    items = [(k, np.asarray(v, np.float64).reshape(-1, 3)) for k, v in paths.items()]
    items = [(k, v) for k, v in items if len(v)]
    if not items:
        return
    r = vmap.resolution
    along, xy = _track(items[0][1])
    cols = np.clip(np.rint(xy).astype(int), 0, [vmap.nx - 1, vmap.ny - 1])
    curtain = vmap.raw_occupancy[:, cols[:, 1], cols[:, 0]].astype(float)
    unknown = vmap.meta.get("unknown")
    if unknown is not None:
        curtain = np.where(np.asarray(unknown)[:, cols[:, 1], cols[:, 0]], 0.45, curtain)
    lo, hi = vmap.band_m
    ax.imshow(
        curtain,
        cmap="Greys",
        vmin=0,
        vmax=1.2,
        origin="lower",
        aspect="auto",
        interpolation="nearest",
        extent=(0.0, max(along[-1], 0.5) * r, lo, hi),
    )
    for name, p in items:
        d = np.hypot(*np.diff(p[:, :2], axis=0).T) if len(p) > 1 else np.zeros(0)
        s = np.concatenate([[0.0], np.cumsum(d)]) * r
        h = vmap.origin[2] + (p[:, 2] + 0.5) * r
        ax.plot(s, h, **_style(name, styles))
    for v, what in zip(limits, ("min", "max"), strict=True):
        if v is not None:
            ax.axhline(v, color="tab:purple", ls=":", lw=1, label=f"{what} height")
    ax.set_xlabel("distance along the path's track (m)")
    ax.set_ylabel("height above ground (m)")
    ax.set_ylim(lo, hi)


def figure3d(
    vmap: VoxelMap,
    paths: Mapping[str, ArrayLike],
    *,
    title: str = "",
    styles: Mapping[str, Mapping[str, Any]] | None = None,
    limits: Sequence[float | None] = (None, None),
    elev: float = 28.0,
    azim: float = -60.0,
) -> Any:
    """A figure: the perspective view (left) and the side profile along the first path (right)."""
    fig = plt.figure(figsize=(16, 6.2))
    grid = fig.add_gridspec(1, 2, width_ratios=(1.15, 1.0), wspace=0.22)
    ax3 = fig.add_subplot(grid[0, 0], projection="3d")
    draw_voxels3d(ax3, vmap)
    draw_paths3d(ax3, vmap, paths, styles)
    ax3.view_init(elev=elev, azim=azim)
    ax3.legend(loc="upper left", fontsize=8)
    ax2 = fig.add_subplot(grid[0, 1])
    draw_profile(ax2, vmap, paths, styles, limits=limits)
    ax2.legend(loc="upper right", fontsize=8)
    if title:
        fig.suptitle(title)
    return fig


def render_plan3d_png(vmap: VoxelMap, result: Any, *, title: str | None = None) -> bytes:
    """The map, the result's stages (raw, pruned, smoothed) or its path, as PNG bytes."""
    paths = dict(result.stages) if result.stages else {"path": result.path}
    if "smoothed" in paths:  # the flown curve first: the profile follows it
        paths = {"smoothed": paths.pop("smoothed"), **paths}
    p = result.params
    fig = figure3d(
        vmap,
        paths,
        title=title or f"{result.planner}: {result.status.value}",
        limits=(p.get("min_height_m"), p.get("max_height_m")),
    )
    return figure_png(fig)


def render_map3d_png(vmap: VoxelMap, *, title: str = "") -> bytes:
    """A voxel map alone: perspective view (left) and the highest obstacle per column (right)."""
    fig = plt.figure(figsize=(16, 6.2))
    grid = fig.add_gridspec(1, 2, width_ratios=(1.15, 1.0), wspace=0.22)
    ax3 = fig.add_subplot(grid[0, 0], projection="3d")
    draw_voxels3d(ax3, vmap)
    ax = fig.add_subplot(grid[0, 1])
    raw = vmap.raw_occupancy
    top = np.where(raw.any(axis=0), raw.shape[0] - 1 - np.argmax(raw[::-1], axis=0), -1)
    heights = np.where(top >= 0, vmap.origin[2] + (top + 1) * vmap.resolution, np.nan)
    unknown = vmap.meta.get("unknown")
    x0, y0 = vmap.origin[0], vmap.origin[1]
    extent = (x0, x0 + vmap.nx * vmap.resolution, y0, y0 + vmap.ny * vmap.resolution)
    im = ax.imshow(heights, cmap="viridis", origin="upper", extent=extent, interpolation="nearest")
    if unknown is not None:
        mask = np.asarray(unknown).all(axis=0)
        ax.imshow(
            np.where(mask, 1.0, np.nan), cmap="Greys", vmin=0, vmax=2, origin="upper",
            extent=extent, interpolation="nearest",
        )  # fmt: skip
    fig.colorbar(im, ax=ax, label="top of the highest obstacle voxel (m above ground)")
    ax.set_xlabel("X (m)")
    ax.set_ylabel("Y (m)")
    ax.set_aspect("equal")
    ax.set_title("top view (grey: outside the scan)")
    lo, hi = vmap.band_m
    fig.suptitle(
        f"{title + ': ' if title else ''}{vmap.nx}x{vmap.ny}x{vmap.nz} voxels of "
        f"{vmap.resolution:g} m, {lo:g}..{hi:g} m above ground"
    )
    return figure_png(fig)
