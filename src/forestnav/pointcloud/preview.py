"""Preview image of an ingest: the band's points seen from above, the grid overlaid.

Drawn with matplotlib's object API on an Agg canvas (no pyplot state, no display);
imported on demand, so the pipeline itself never needs matplotlib.
"""

from __future__ import annotations

import io
import os

import numpy as np
from scipy import ndimage

from forestnav.fileio import atomic_write
from forestnav.pointcloud.ingest import IngestResult

__all__ = ["preview_png", "save_preview"]

# RGBA overlay colours: obstacles, inflation margin, unknown.
_OBSTACLE = (0.85, 0.10, 0.10, 0.60)
_INFLATED = (1.00, 0.60, 0.00, 0.35)
_UNKNOWN = (0.55, 0.55, 0.55, 0.45)


def preview_png(
    result: IngestResult, *, max_points: int = 400_000, dpi: int = 150, title: str | None = None
) -> bytes:
    """Render the preview as PNG bytes.

    The band's points (x, y; coloured by height above ground) are drawn under the
    grid: obstacle cells red, cells blocked only by the inflation orange, unknown
    cells grey, free cells clear. Axes are world metres in the cloud's frame.

    Parameters
    ----------
    result
        An :func:`~forestnav.pointcloud.ingest.ingest` result.
    max_points
        At most this many band points are drawn (an even, deterministic subsample).
    dpi
        Image resolution in dots per inch (the figure is about 9 inches wide).
    title
        Figure title (default: source, band, grid size and cell size).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    grid = result.grid
    h, w = grid.shape
    res = grid.resolution
    ox, oy = grid.origin
    extent = (ox, ox + w * res, oy, oy + h * res)

    overlay = np.zeros((h, w, 4), dtype=np.float64)
    inflated_only = grid.occupancy & ~result.obstacles & ~result.unknown
    overlay[inflated_only] = _INFLATED
    overlay[result.unknown] = _UNKNOWN
    overlay[result.obstacles] = _OBSTACLE

    width_in = 9.0
    aspect = (h * res) / (w * res)
    fig = Figure(figsize=(width_in, max(3.0, width_in * aspect * 0.92 + 0.9)), dpi=dpi)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    pts = result.band_xyz
    step = max(1, int(np.ceil(len(pts) / max(1, int(max_points)))))
    sub = pts[::step]
    lo, hi = result.config.band_m
    sc = ax.scatter(
        sub[:, 0], sub[:, 1], c=sub[:, 2], s=0.3, cmap="viridis", vmin=lo, vmax=hi,
        linewidths=0, rasterized=True,
    )  # fmt: skip
    ax.imshow(overlay, extent=extent, origin="upper", interpolation="nearest", zorder=2)
    ax.set_xlim(extent[0], extent[1])
    ax.set_ylim(extent[2], extent[3])
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]" + (f"  ({grid.crs})" if grid.crs else ""))
    ax.set_ylabel("y [m]")
    ax.ticklabel_format(useOffset=False, style="plain")
    _, n_obst = ndimage.label(result.obstacles, structure=np.ones((3, 3), bool))
    if title is None:
        name = os.path.basename(result.source) if result.source else "cloud"
        title = (
            f"{name}: band {lo:g}-{hi:g} m above ground, {w}x{h} cells of {res:.3g} m, "
            f"{n_obst} obstacles"
        )
    ax.set_title(title, fontsize=9)
    handles = [Patch(color=_OBSTACLE, label="obstacle")]
    if inflated_only.any():
        handles.append(Patch(color=_INFLATED, label=f"inflation {result.config.inflate_m:g} m"))
    if result.unknown.any():
        handles.append(Patch(color=_UNKNOWN, label="unknown (blocked)"))
    ax.legend(handles=handles, loc="upper right", fontsize=7, framealpha=0.8)
    cbar = fig.colorbar(sc, ax=ax, fraction=0.03, pad=0.01)
    cbar.set_label("height above ground [m]", fontsize=8)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()


def save_preview(
    result: IngestResult, path: str | os.PathLike[str], *, max_points: int = 400_000, dpi: int = 150
) -> None:
    """Write :func:`preview_png` to ``path`` atomically (no half-written file on failure)."""
    data = preview_png(result, max_points=max_points, dpi=dpi)
    with atomic_write(path, "wb") as fh:
        fh.write(data)
