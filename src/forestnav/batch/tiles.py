"""Tiled ingest: the tiles of a survey read in parallel on the batch engine, one map made.

An airborne survey comes as tiles (one LAS/LAZ file per square). Each tile is
read and decoded in a task of its own (the costly part for LAZ); the client
joins the tiles into one cloud and runs the ingest pipeline on it, so the map
is exactly the single-file ingest of the merged cloud: the pipeline's ground
model, outlier filters, frame, closing, hole filling and inflation all see
across the tile borders as they would in one file.

The pipeline itself runs once, on the client (its stages need the neighbours
across tile borders, a global frame and global statistics); what a split of the
pipeline into per-tile and mosaic steps would need is in the README.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from forestnav.errors import PointCloudError
from forestnav.pointcloud import (
    CLOUD_EXTENSIONS,
    IngestConfig,
    IngestResult,
    PointCloud,
    StageReport,
    read_cloud,
)
from forestnav.pointcloud import ingest as run_ingest

__all__ = ["ingest_tiles", "merge_clouds", "read_tile", "read_tiles", "tile_paths"]


def tile_paths(inputs: Sequence[str | os.PathLike[str]]) -> list[Path]:
    """The cloud files named: files as given, folders as their cloud files in name order.

    Raises :class:`~forestnav.errors.PointCloudError` for a missing path, a folder
    without clouds, or a file named twice.
    """
    out: list[Path] = []
    for item in inputs:
        p = Path(item)
        if p.is_dir():
            found = sorted(
                f for f in p.iterdir() if f.is_file() and f.suffix.lower() in CLOUD_EXTENSIONS
            )
            if not found:
                exts = ", ".join(sorted(CLOUD_EXTENSIONS))
                raise PointCloudError(f"folder {p} holds no point cloud ({exts})")
            out += found
        elif p.exists():
            out.append(p)
        else:
            raise PointCloudError(f"point cloud not found: {p}")
    resolved = [p.resolve() for p in out]
    if len(set(resolved)) != len(resolved):
        dup = next(p for p in out if resolved.count(p.resolve()) > 1)
        raise PointCloudError(f"tile {dup} is named twice")
    return out


def read_tile(path: str | os.PathLike[str]) -> PointCloud:
    """One tile as the pipeline needs it: coordinates, classes and CRS (no intensity)."""
    c = read_cloud(path)
    return PointCloud(c.xyz, c.classification, None, c.crs, c.source)


def merge_clouds(clouds: Sequence[PointCloud], source: str | None = None) -> PointCloud:
    """One cloud of all the tiles' points (in tile order); the tiles must share a CRS.

    Classes are kept when every tile has them (a tile without classes would
    make its ground look unclassified).

    Examples
    --------
    >>> a = PointCloud(np.zeros((2, 3)), np.array([2, 1], np.uint8), crs="EPSG:2949")
    >>> b = PointCloud(np.ones((1, 3)), np.array([2], np.uint8), crs="EPSG:2949")
    >>> m = merge_clouds([a, b])
    >>> len(m), m.classification.tolist(), m.crs
    (3, [2, 1, 2], 'EPSG:2949')
    """
    if not clouds:
        raise PointCloudError("no tiles to merge")
    crs = {c.crs for c in clouds}
    if len(crs) > 1:
        names = ", ".join(sorted(str(x) for x in crs))
        raise PointCloudError(f"the tiles are in different coordinate systems ({names})")
    classes = None
    if all(c.classification is not None for c in clouds):
        classes = np.concatenate([np.asarray(c.classification) for c in clouds])
    xyz = np.concatenate([c.xyz for c in clouds])
    return PointCloud(xyz, classes, None, clouds[0].crs, source)


def read_tiles(paths: Sequence[Path], executor: Any = None) -> list[PointCloud]:
    """Read every tile, in order: as tasks on a :class:`~forestnav.batch.dask_engine.DaskExecutor`,
    or one after another in this process (``executor=None``)."""
    if executor is None:
        return [read_tile(p) for p in paths]
    return list(executor.map_ordered(read_tile, [str(p) for p in paths], key="forestnav-tile"))


def ingest_tiles(
    inputs: Sequence[str | os.PathLike[str]],
    config: IngestConfig | None = None,
    *,
    executor: Any = None,
) -> IngestResult:
    """Ingest the tiles of a survey (files or folders) as one map.

    The result equals :func:`~forestnav.pointcloud.ingest` of the merged cloud;
    the ``read`` stage of its report is the parallel read of the tiles.
    """
    import time

    paths = tile_paths(inputs)
    if executor is not None:
        executor.start()  # the cluster's start-up is not the read's time
    t0 = time.perf_counter()
    clouds = read_tiles(paths, executor)
    seconds = time.perf_counter() - t0
    source = str(paths[0]) if len(paths) == 1 else f"{len(paths)} tiles in {paths[0].parent}"
    merged = merge_clouds(clouds, source)
    result = run_ingest(merged, config)
    from dataclasses import replace

    how = "in parallel" if executor is not None else "one after another"
    read = StageReport(
        "read",
        seconds,
        points_out=len(merged),
        detail=f"{len(paths)} tiles {how} ({', '.join(p.name for p in paths[:4])}"
        + (", ...)" if len(paths) > 4 else ")"),
    )
    return replace(result, report=[read, *result.report[1:]])
