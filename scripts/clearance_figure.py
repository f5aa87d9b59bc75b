"""Draw the README's figure of the clearance convention: docs/clearance.png.

An obstacle cell (a LiDAR return may lie anywhere in it), the cells its
clearance margin blocks (every cell whose square comes closer than the
clearance to the obstacle's square), the old centre rule beside it, a motion
through free cells and its closest approach, and a corner triangle.

Run: ``python scripts/clearance_figure.py [--out docs/clearance.png]``.
"""

from __future__ import annotations

import argparse
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Polygon, Rectangle

from forestnav.maps.morphology import dilate, grow


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/clearance.png")
    args = ap.parse_args(argv)
    n = 11
    occ = np.zeros((n, n), bool)
    occ[5, 5] = True
    r = 1.6  # the clearance, in cells
    fig, axes = plt.subplots(1, 2, figsize=(9.6, 4.9))
    panels = (
        (axes[0], dilate(occ, r), "before: cell centres within the clearance"),
        (axes[1], grow(occ, r), "now: every point of every free cell keeps it"),
    )
    for ax, blocked, title in panels:
        for y in range(n):
            for x in range(n):
                fc = "black" if occ[y, x] else ("#f4a3a3" if blocked[y, x] else "white")
                ax.add_patch(Rectangle((x - 0.5, y - 0.5), 1, 1, fc=fc, ec="#bbbbbb", lw=0.6))
        # the points closer than the clearance to the obstacle's square: a rounded square
        gx, gy = np.meshgrid(np.linspace(-0.5, n - 0.5, 441), np.linspace(-0.5, n - 0.5, 441))
        d = np.hypot(np.maximum(np.abs(gx - 5) - 0.5, 0), np.maximum(np.abs(gy - 5) - 0.5, 0))
        ax.contour(gx, gy, d, levels=[r], colors="tab:red", linewidths=1.4)
        ax.set_xlim(-0.5, n - 0.5)
        ax.set_ylim(n - 0.5, -0.5)
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title(title, fontsize=10)
    ax = axes[0]
    # a motion through cells the centre rule leaves free, closer than the clearance
    ax.plot([0, 10], [7.0, 7.0], color="tab:blue", lw=2)
    ax.annotate("", xy=(5.5, 5.5), xytext=(5.5, 7.0),
                arrowprops={"arrowstyle": "<->", "color": "tab:blue"})  # fmt: skip
    ax.text(5.9, 6.45, "1.5 < 1.6", color="tab:blue", fontsize=9)
    ax = axes[1]
    ax.plot([0, 10], [8.0, 8.0], color="tab:blue", lw=2)
    ax.annotate("", xy=(5.5, 5.5), xytext=(5.5, 8.0),
                arrowprops={"arrowstyle": "<->", "color": "tab:blue"})  # fmt: skip
    ax.text(5.9, 6.9, "2.5 >= 1.6", color="tab:blue", fontsize=9)
    # a corner triangle: where the vehicle may fly once inside the acceptance radius
    w = np.array([9.0, 8.0])
    tri = np.array([w, w + np.array([-1.2, 0.0]), w + np.array([0.0, -1.2])])
    ax.plot([9, 9], [8, 1], color="tab:blue", lw=2)
    ax.add_patch(Polygon(tri, closed=True, fc="tab:orange", ec="tab:orange", alpha=0.6))
    ax.text(7.2, 9.2, "corner triangle", color="tab:orange", fontsize=9)
    fig.suptitle(
        "clearance 1.6 cells around one obstacle cell (black): blocked cells pink, "
        "points closer than the clearance inside the red outline",
        fontsize=9,
    )
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
