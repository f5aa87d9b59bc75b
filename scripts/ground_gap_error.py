"""Leave-out experiment: how the ground model's error grows with the gap to the nearest return.

For every shared cloud with ground-classified returns (class 2), some returns
are held out, the ground is built from the rest exactly as ingest builds it
(:func:`~forestnav.pointcloud.ground.ground_from_classified` on 1 m cells, then
:func:`~forestnav.pointcloud.ground.ground_raster` over the cloud), and at every
held-out return the error ``|ground(x, y) - z|`` is set against the gap the
export sees there (:meth:`~forestnav.maps.terrain.GroundRaster.gap_at`: the
largest distance to the nearest kept ground sample among the raster cells that
the ground at that point blends), and against the plain distance to the nearest
kept return. Three ways of holding out, each a run of seeded trials:

* ``thin``: keep a random 50, 25, 10, 5 or 2 % of the returns (the ground of a
  sparser survey);
* ``holes``: remove every return inside random discs of 0.5 to 10 m radius
  covering about 15 % of the plot (the ground hidden under crowns);
* ``edge``: remove a strip of 1 to 8 m along one side of the plot (the ground
  past the last returns, where the raster extrapolates rather than interpolates).

The output is one table per cloud and scheme: inside the kept returns' convex
hull by the export's gap, outside it (where the raster extrapolates and has no
gap) by the distance to the nearest kept return; per bin the count of held-out
returns, the 50th, 95th and 99th percentile of the error, the 99th by the
plain distance, and the share of held-out returns whose error exceeds the
gap-widened margin of :mod:`forestnav.export.altitude`, ``GROUND_SHARE_M +
GAP_ERROR_PER_M * max(0, gap - GAP_FREE_M)``, which must stay at or below 1 %
inside the hull up to ``DEFAULT_MAX_GROUND_GAP_M``; then the smallest rate that
would keep it so.

Run ``.venv/bin/python scripts/ground_gap_error.py [--trials N] [--csv FILE]``
(about a minute; the data folder is ``FORESTNAV_DATA``, see
:func:`forestnav.fileio.data_dir`).
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import Delaunay, cKDTree

from forestnav.export.altitude import (
    DEFAULT_MAX_GROUND_GAP_M,
    GAP_ERROR_PER_M,
    GAP_FREE_M,
    GROUND_SHARE_M,
)
from forestnav.fileio import data_dir
from forestnav.pointcloud.cloud import PointCloud
from forestnav.pointcloud.formats import read_cloud
from forestnav.pointcloud.ground import ground_from_classified, ground_raster

CLOUDS = (
    "lidR_Topography.laz",
    "spanner_UAS_Clip.laz",
    "lidR_MixedConifer.laz",
    "spanner_MLSSparseCloud.laz",
)
SCHEMES = ("thin", "holes", "edge")
BINS = (0.0, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0, 12.0, 15.0, 20.0, 30.0)
#: Fewest held-out returns for a bin's percentiles to be printed and used.
MIN_BIN = 200
_KEEP = (0.5, 0.25, 0.1, 0.05, 0.02)


def _held_out(
    xy: NDArray[np.float64], scheme: str, trial: int, rng: np.random.Generator
) -> NDArray[np.bool_]:
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    if scheme == "thin":
        return np.asarray(rng.random(len(xy)) > _KEEP[trial % len(_KEEP)])
    if scheme == "holes":
        held = np.zeros(len(xy), dtype=bool)
        area = float(np.prod(hi - lo))
        for _ in range(max(1, round(0.15 * area / (math.pi * 5.0**2)))):
            centre = lo + rng.random(2) * (hi - lo)
            held |= np.hypot(*(xy - centre).T) < rng.uniform(0.5, 10.0)
        return held
    width = rng.uniform(1.0, 8.0)
    side = trial % 4
    axis, upper = side % 2, side >= 2
    return np.asarray(xy[:, axis] > hi[axis] - width if upper else xy[:, axis] < lo[axis] + width)


def trial_errors(
    ground: NDArray[np.float64], held: NDArray[np.bool_]
) -> tuple[NDArray[np.float64], ...]:
    """Per held-out return with ground: error, export gap, distance to a kept return, inside."""
    kept, test = ground[~held], ground[held]
    # the held-out returns stay in the cloud, unclassified: the DTM spans the plot, as it
    # spans a real cloud's vegetation, and extrapolates past the last kept returns
    classes = np.where(held, 1, 2).astype(np.uint8)
    model = ground_from_classified(PointCloud(ground, classes), cell_m=1.0)
    xy = ground[:, :2]
    extent = (*xy.min(axis=0), *xy.max(axis=0))
    raster = ground_raster(model, extent, crs=None, support_m=8.0)
    z = raster.elevation_at(test[:, :2])
    gap = raster.gap_at(test[:, :2])
    near, _ = cKDTree(kept[:, :2]).query(test[:, :2])
    assert model.seeds_xy is not None
    inside = Delaunay(model.seeds_xy).find_simplex(test[:, :2]) >= 0
    ok = np.isfinite(z)
    return np.abs(z - test[:, 2])[ok], gap[ok], np.asarray(near)[ok], inside[ok]


def widened(gap: NDArray[np.float64], rate: float) -> NDArray[np.float64]:
    """The ground's share of the margin at ``gap`` for ``rate`` (metres)."""
    return np.asarray(GROUND_SHARE_M + rate * np.maximum(0.0, gap - GAP_FREE_M))


def smallest_rate(err: NDArray[np.float64], gap: NDArray[np.float64]) -> float:
    """The smallest rate (0.01 m/m steps) keeping every bin's exceedance at or below 1 %."""
    use = gap <= DEFAULT_MAX_GROUND_GAP_M
    for rate in np.arange(0.0, 2.0001, 0.01):
        fine = True
        for a, b in zip(BINS[:-1], BINS[1:], strict=True):
            m = use & (gap >= a) & (gap < b)
            if m.sum() >= MIN_BIN and (err[m] > widened(gap[m], rate)).mean() > 0.01:
                fine = False
                break
        if fine:
            return float(rate)
    return math.inf


def _row(
    err: NDArray[np.float64], x: NDArray[np.float64], m: NDArray[np.bool_]
) -> tuple[float, ...]:
    p50, p95, p99 = np.percentile(err[m], [50, 95, 99])
    over = float((err[m] > widened(x[m], GAP_ERROR_PER_M)).mean())
    return float(p50), float(p95), float(p99), over


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--trials", type=int, default=10, help="trials per cloud and scheme (10; edge: 4x)"
    )
    ap.add_argument("--seed", type=int, default=0, help="seed of the first trial (0)")
    ap.add_argument("--csv", type=Path, default=None, help="also write one row per bin")
    args = ap.parse_args(argv)
    rows: list[dict[str, object]] = []
    worst_rate = 0.0
    for name in CLOUDS:
        path = data_dir() / "forest" / name
        if not path.exists():
            print(f"skipping {name}: not found in {path.parent}", file=sys.stderr)
            continue
        cloud = read_cloud(path)
        assert cloud.classification is not None
        ground = cloud.xyz[cloud.classification == 2]
        print(f"\n{name}: {len(ground)} class-2 returns")
        for scheme in SCHEMES:
            parts = []
            for t in range(args.trials * (4 if scheme == "edge" else 1)):
                rng = np.random.default_rng([args.seed + t, SCHEMES.index(scheme)])
                held = _held_out(ground[:, :2], scheme, t, rng)
                if held.sum() == 0 or (~held).sum() < 3:
                    continue
                parts.append(trial_errors(ground, held))
            err, gap, near, inside = (np.concatenate(p) for p in zip(*parts, strict=True))
            print(
                f"  {scheme}: {len(err)} held-out returns with ground, {inside.mean():.0%} inside"
            )
            tables = (
                ("inside the hull, by the export's gap", "inside", inside, gap),
                ("outside the hull (extrapolated), by the distance to the nearest kept return",
                 "outside", ~inside, near),
            )  # fmt: skip
            for title, where, sel, x in tables:
                lines = []
                for a, b in zip(BINS[:-1], BINS[1:], strict=True):
                    m = sel & (x >= a) & (x < b)
                    if m.sum() < MIN_BIN:
                        continue
                    p50, p95, p99, over = _row(err, x, m)
                    d = sel & (near >= a) & (near < b)
                    by_d = np.percentile(err[d], 99) if d.sum() >= MIN_BIN else math.nan
                    lines.append(
                        f"    [{a:4.1f}, {b:4.1f})  {m.sum():6d}  {p50:.3f}  {p95:.3f}  {p99:.3f}"
                        f"   {by_d:.3f}     {100 * over:5.2f}%"
                    )
                    rows.append(
                        {
                            "cloud": name,
                            "scheme": scheme,
                            "where": where,
                            "bin_lo_m": a,
                            "bin_hi_m": b,
                            "n": int(m.sum()),
                            "p50_m": round(p50, 4),
                            "p95_m": round(p95, 4),
                            "p99_m": round(p99, 4),
                            "p99_by_distance_m": round(float(by_d), 4),
                            "above_margin": round(over, 5),
                        }
                    )
                if lines:
                    print(f"   {title}:")
                    print(
                        "    bin (m)          n       p50    p95    p99    p99(dist)  above margin"
                    )
                    print("\n".join(lines))
            rate = smallest_rate(err[inside], gap[inside])
            worst_rate = max(worst_rate, rate)
            print(f"    smallest rate keeping every inside bin <= 1 %: {rate:.2f} m per m of gap")
    print(
        f"\nmargin: {GROUND_SHARE_M:g} m + {GAP_ERROR_PER_M:g} m per m of gap beyond "
        f"{GAP_FREE_M:g} m (max gap {DEFAULT_MAX_GROUND_GAP_M:g} m); the data ask for "
        f"{worst_rate:.2f} m per m"
    )
    if args.csv is not None and rows:
        with args.csv.open("w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
