"""Ingest benchmark: point cloud -> occupancy grid, stage by stage, on the real forest clouds.

Clouds (the shared data folder, see ``forestnav.fileio``):

* ``treeiso_LPine1_demo.laz``: TLS, 1.5 M points; the paper's setting
  (:func:`forestnav.pointcloud.build_forest_grid`: band 1.0-1.6 m, 2 cm voxels,
  radius outliers, 246 x 200 cells);
* ``lidR_MixedConifer.laz``: ALS, crown band 10-20 m, 0.5 m cells, closing 1;
* ``lidR_Topography.laz``: ALS on hilly ground, band 2-10 m, 1 m cells.

Every repeat runs the whole pipeline from the file (read included) in this process;
the first, untimed run warms the imports and caches. Reported: the median over the
repeats of every stage's wall time, of the pipeline total, and of the end-to-end
time including writing the ROS YAML + PGM. Missing clouds are skipped.

Run ``.venv/bin/python benchmarks/bench_ingest.py [--repeats N] [--json FILE]``.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import environment, fmt, markdown_table, median, write_json
from forestnav.fileio import data_path
from forestnav.pointcloud import (
    IngestConfig,
    IngestResult,
    build_forest_grid,
    ingest,
    save_ingest,
)

_ALS_CROWNS = IngestConfig(band_m=(10.0, 20.0), cell_m=0.5, voxel_m=0.5, closing_cells=1)

CASES: dict[str, tuple[str, Callable[[Path], IngestResult]]] = {
    "TLS LPine1": (
        "treeiso_LPine1_demo.laz",
        lambda p: build_forest_grid(p),
    ),
    "ALS MixedConifer": (
        "lidR_MixedConifer.laz",
        lambda p: ingest(p, _ALS_CROWNS),
    ),
    "ALS Topography": (
        "lidR_Topography.laz",
        lambda p: ingest(p, IngestConfig(band_m=(2.0, 10.0), cell_m=1.0, voxel_m=1.0)),
    ),
}


def bench_case(path: Path, run: Callable[[Path], IngestResult], repeats: int) -> dict[str, Any]:
    """Median stage times of ``repeats`` runs (after one warm-up run)."""
    run(path)
    stages: dict[str, list[float]] = {}
    totals: list[float] = []
    end_to_end: list[float] = []
    result = None
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(repeats):
            t0 = time.perf_counter()
            result = run(path)
            save_ingest(result, Path(tmp) / "map.yaml")
            end_to_end.append(time.perf_counter() - t0)
            totals.append(result.seconds)
            for s in result.report:
                stages.setdefault(s.name, []).append(s.seconds)
    assert result is not None
    g = result.grid
    return {
        "points": next(s.points_out for s in result.report if s.name == "read"),
        "band_points": next(s.points_out for s in result.report if s.name == "band"),
        "grid": f"{g.width}x{g.height} @ {g.resolution:.4g} m",
        "obstacles": float(result.obstacles.mean()),
        "stages": {k: median(v) for k, v in stages.items()},
        "pipeline_s": median(totals),
        "end_to_end_s": median(end_to_end),
        "runs": repeats,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5, help="timed runs per cloud (default 5)")
    ap.add_argument("--json", type=Path, help="also write the results as JSON")
    args = ap.parse_args(argv)
    results: dict[str, dict[str, Any]] = {}
    for name, (file, run) in CASES.items():
        path = data_path("forest", file)
        if not path.is_file():
            print(f"skipping {name}: {path} not found", file=sys.stderr)
            continue
        results[name] = bench_case(path, run, args.repeats)
    if not results:
        print("no cloud found; set FORESTNAV_DATA to the shared data folder", file=sys.stderr)
        return 2
    names = list(results)
    stage_names: list[str] = []
    for r in results.values():
        stage_names += [s for s in r["stages"] if s not in stage_names]
    rows: list[list[Any]] = [
        ["points", *(f"{results[n]['points']:,}" for n in names)],
        ["band points", *(f"{results[n]['band_points']:,}" for n in names)],
        ["grid", *(results[n]["grid"] for n in names)],
        ["obstacle cells", *(f"{100 * results[n]['obstacles']:.2f}%" for n in names)],
    ]
    for s in stage_names:
        rows.append([f"{s} [s]", *(fmt(results[n]["stages"].get(s), 4) for n in names)])
    rows.append(["pipeline [s]", *(fmt(results[n]["pipeline_s"], 3) for n in names)])
    rows.append(["+ write YAML/PGM [s]", *(fmt(results[n]["end_to_end_s"], 3) for n in names)])
    print(f"median of {args.repeats} runs per cloud (after one warm-up run)\n")
    print(markdown_table(["", *names], rows))
    if args.json:
        env = environment(["numpy", "scipy", "laspy", "lazrs"])
        write_json(args.json, {"environment": env, "results": results})
    return 0


if __name__ == "__main__":
    sys.exit(main())
