"""How much more a clearance margin blocks when it keeps whole cells clear.

For each shared forest cloud, ingested as the README's recipes do, prints the
fraction of the map's cells a planner may not enter at a given clearance:

* ``centres``: the rule before, a cell blocked when its *centre* lies within the
  clearance of an obstacle cell's *centre* (a vehicle could then pass up to
  ``resolution * sqrt(2)`` closer to a LiDAR return than it was asked to);
* ``cells``: the rule now, a cell blocked when any point of it comes closer than
  the clearance to any point of an obstacle cell
  (:func:`forestnav.maps.morphology.grow`).

Run: ``python scripts/margin_blocking.py`` (data from ``$FORESTNAV_DATA``).
"""

from __future__ import annotations

import argparse
import sys

from forestnav.fileio import data_dir
from forestnav.maps.morphology import dilate, grow
from forestnav.pointcloud import IngestConfig, ingest

#: (cloud, cell size m, closing cells, clearance m): the README's recipes
CASES = [
    ("TreeLS_square.laz", 0.05, 0, 0.3),
    ("treeiso_LPine1_demo.laz", 0.05, 0, 0.3),
    ("spanner_MLSSparseCloud.laz", 0.1, 0, 0.3),
    ("spanner_UAS_Clip.laz", 0.1, 0, 0.3),
    ("lidR_MixedConifer.laz", 0.5, 1, 0.5),
    ("lidR_Topography.laz", 0.5, 1, 0.5),
    ("lidR_Topography.laz", 1.0, 1, 0.5),
]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--band", default="1:3", help="flight band LO:HI (1:3)")
    args = ap.parse_args(argv)
    lo, hi = (float(v) for v in args.band.split(":"))
    print("| cloud | cell | clearance | map blocked | + margin, centres | + margin, cells |")
    print("|---|---|---|---|---|---|")
    for name, cell, closing, clearance in CASES:
        path = data_dir() / "forest" / name
        if not path.exists():
            print(f"| {name} | (not found in {data_dir()}) | | | | |")
            continue
        cfg = IngestConfig(band_m=(lo, hi), cell_m=cell, closing_cells=closing)
        grid = ingest(path, cfg).grid
        raw = grid.raw_occupancy
        r = clearance / grid.resolution
        before = (grid.occupancy | dilate(raw, r)).mean()
        after = (grid.occupancy | grow(raw, r)).mean()
        print(
            f"| {name} | {cell:g} m | {clearance:g} m | {grid.occupancy.mean():.1%} | "
            f"{before:.1%} | {after:.1%} |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
