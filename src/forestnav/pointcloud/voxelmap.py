"""Ingest in 3D: a point cloud to a :class:`~forestnav.maps.voxel.VoxelMap` of the flight band.

The stages of :func:`forestnav.pointcloud.ingest` up to the band filters (read,
bounds, ground, band, outlier removal) and then one more, **voxel map**
(:func:`voxel_map_stage`):

* the x/y frame of the 2D grid (:func:`~forestnav.pointcloud.raster.fit_frame`:
  the cloud's whole x/y extent or ``bounds``, at ``cell_m`` or fitted to
  ``grid_shape``), so
  a voxel map and the 2D map of the same cloud share their cells;
* layers of the same size from the band's bottom ``lo`` up to its top ``hi``
  (heights above ground: layer ``z`` holds ``[lo + z r, lo + (z + 1) r)``);
* a voxel is occupied when at least ``voxel_min_points`` band points fall in it;
* columns outside the scanned footprint
  (:func:`~forestnav.pointcloud.raster.coverage_mask`) are unknown in every layer,
  and blocked. Inside the footprint a voxel without returns counts as free: a
  cloud does not record the beams that passed, so occlusion shadows are not
  known to be free;
* inflation by ``inflate_m`` (a ball around every blocked voxel, unknown ones
  included), the raw voxels kept;
* the ground model over the frame (:func:`~forestnav.pointcloud.ground.ground_raster`),
  kept in the map as ``ground``, as in 2D.

Memory per voxel while building: about 4 bytes (occupancy, unknown, the union,
the inflated map), plus 22 bytes per voxel for an inflation of more than three
voxels (a distance transform); checked before anything of the map's size is
allocated.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from forestnav.errors import PointCloudError
from forestnav.limits import check_allocation, memory_limit
from forestnav.maps.voxel import EDT_BYTES_PER_VOXEL, VoxelMap
from forestnav.pointcloud.cloud import PointCloud
from forestnav.pointcloud.formats.octomap import is_octomap_file
from forestnav.pointcloud.ground import NormalisedCheck, ground_raster
from forestnav.pointcloud.ingest import (
    STAGES,
    IngestConfig,
    IngestState,
    ProgressCallback,
    Stage,
    StageNote,
    StageReport,
    TimedStages,
    cloud_extent,
    run_stages,
)
from forestnav.pointcloud.raster import GridFrame, coverage_mask, fit_frame
from forestnav.pointcloud.voxel import voxelize

__all__ = ["STAGES_3D", "VoxelIngestResult", "VoxelIngestState", "ingest_voxels"]

#: bytes per voxel of the voxel map stage (occupancy, unknown, union, inflated copy)
VOXEL_STAGE_BYTES = 4.0


@dataclass(frozen=True, eq=False)
class VoxelIngestState(IngestState):
    """:class:`~forestnav.pointcloud.ingest.IngestState` with the voxel map stage's product."""

    vmap: VoxelMap | None = None


@dataclass(frozen=True, eq=False)
class VoxelIngestResult(TimedStages):
    """Output of :func:`ingest_voxels`: the map, the band points, the stage reports."""

    vmap: VoxelMap
    band_xyz: NDArray[np.float64]
    report: list[StageReport]
    config: IngestConfig
    source: str | None = None
    normalised: NormalisedCheck | None = None


def _map_extent(cfg: IngestConfig, cloud: PointCloud) -> tuple[float, float, float, float]:
    """The bounds when given, else the x/y extent of all the cloud's returns (as in 2D)."""
    return cfg.bounds if cfg.bounds is not None else cloud_extent(cloud)


def _frame(cfg: IngestConfig, extent: tuple[float, float, float, float]) -> GridFrame:
    if cfg.grid_shape is not None:
        return fit_frame(extent, shape=cfg.grid_shape)
    cell = cfg.cell_m if cfg.cell_m is not None else cfg.voxel_m
    return fit_frame(extent, cell_m=cell, align_m=None if cfg.bounds is not None else cell)


def _check_size(cfg: IngestConfig, extent: tuple[float, float, float, float]) -> None:
    """Refuse a voxel map that would not fit, before its frame is built."""
    lo, hi = cfg.band_m
    wx, wy = extent[2] - extent[0], extent[3] - extent[1]
    if cfg.grid_shape is not None:
        w, h = (float(v) for v in cfg.grid_shape)
        r = max(wx / w, wy / h, 1e-300)
    else:
        r = cfg.cell_m if cfg.cell_m is not None else cfg.voxel_m
        w, h = math.floor(wx / r) + 2.0, math.floor(wy / r) + 2.0
    nz = math.ceil((hi - lo) / r - 1e-9)
    per = VOXEL_STAGE_BYTES + (EDT_BYTES_PER_VOXEL if cfg.inflate_m > 3 * r else 0.0)
    n = w * h * nz
    fit = (wx * wy * (hi - lo) * per / max(1.0, 0.8 * _limit())) ** (1 / 3)
    check_allocation(
        n * per,
        f"a voxel map of {w:.3g} x {h:.3g} x {nz} voxels of {r:g} m (--cell, --band)",
        hint=f"use --cell {max(fit, r * 1.0001):.3g} or larger, a narrower --band or --bounds",
    )


def _limit() -> float:
    return float(memory_limit())


def voxel_map_stage(state: IngestState) -> tuple[IngestState, StageNote]:
    """The voxel map of the band: occupied voxels, unknown columns, inflation, ground."""
    cfg = state.config
    cloud: PointCloud = state.need("cloud")
    band_xyz = state.kept_band_points()
    extent = _map_extent(cfg, cloud)
    _check_size(cfg, extent)
    frame = _frame(cfg, extent)
    lo, hi = (float(v) for v in cfg.band_m)
    r = frame.resolution
    nz = max(1, math.ceil((hi - lo) / r - 1e-9))
    ny, nx = frame.height, frame.width
    vox = voxelize(
        band_xyz,
        size_m=r,
        min_points=cfg.voxel_min_points,
        origin=(frame.origin[0], frame.origin[1], lo),
    )
    i, j, k = vox.indices[:, 0], vox.indices[:, 1], vox.indices[:, 2]
    inside = (i >= 0) & (i < nx) & (j >= 0) & (j < ny) & (k >= 0) & (k < nz)
    occ = np.zeros((nz, ny, nx), dtype=bool)
    occ[k[inside], ny - 1 - j[inside], i[inside]] = True
    if not occ.any():
        raise PointCloudError(
            f"no {r:g} m voxel of the band {lo:g}..{hi:g} m holds {cfg.voxel_min_points} points; "
            "lower the minimum point count (--voxel-min) or enlarge the voxels (--cell)"
        )
    scanned = coverage_mask(cloud.xyz, frame, cell_m=cfg.coverage_m)
    unknown = np.broadcast_to(~scanned, occ.shape) & ~occ
    unknown = np.ascontiguousarray(unknown)
    unknown.setflags(write=False)
    meta: dict[str, Any] = {
        "source": cloud.source,
        "format": "ingest",
        "unknown": unknown,
        "height_band_m": (lo, hi),
        "z_frame": "height_above_ground",
    }
    vmap = VoxelMap(occ | unknown, r, (frame.origin[0], frame.origin[1], lo), cloud.crs, meta)
    if cfg.inflate_m > 0:
        vmap = vmap.inflate(cfg.inflate_m)
    ground = state.ground
    if ground is not None:
        extent = (
            frame.origin[0],
            frame.origin[1],
            frame.origin[0] + nx * r,
            frame.origin[1] + ny * r,
        )
        check = state.normalised
        raster = ground_raster(
            ground,
            extent,
            crs=cloud.crs,
            support_m=cfg.ground_window_m,
            normalised=bool(check is not None and check.normalised),
        )
        vmap = replace(vmap, ground=raster)
    note = StageNote(
        points_in=len(band_xyz),
        points_out=vox.points_kept,
        occupied_fraction=vmap.obstacle_ratio,
        detail=(
            f"{nx}x{ny}x{nz} voxels of {r:.4g} m over {lo:g}..{lo + nz * r:g} m above ground, "
            f"{100 * float(occ.mean()):.2f}% occupied, {100 * float(unknown.mean()):.1f}% unknown"
            + (f", inflated by {cfg.inflate_m:g} m" if cfg.inflate_m > 0 else "")
        ),
    )
    out = replace(state, band_xyz=band_xyz)
    if isinstance(out, VoxelIngestState):
        out = replace(out, vmap=vmap)
    return out, note


_BEFORE = ("read", "bounds", "ground", "band", "radius outliers", "statistical outliers")

#: The stages of :func:`ingest_voxels`: ingest's point stages, then the voxel map.
STAGES_3D: tuple[Stage, ...] = (
    *(s for s in STAGES if s.name in _BEFORE),
    Stage("voxel map", voxel_map_stage),
)


def ingest_voxels(
    source: str | os.PathLike[str] | PointCloud,
    config: IngestConfig | None = None,
    *,
    progress: ProgressCallback | None = None,
) -> VoxelIngestResult:
    """Build a voxel map of the flight band from a point cloud (see the module docstring).

    ``config`` is an :class:`~forestnav.pointcloud.ingest.IngestConfig`: the band,
    ground, filters, ``cell_m`` (the voxel edge; default ``voxel_m``) or
    ``grid_shape``, ``voxel_min_points``, ``coverage_m`` and ``inflate_m`` apply;
    the 2D morphology (``closing_cells``, ``max_hole_m2``) does not.

    Examples
    --------
    >>> t = np.linspace(0, 2 * np.pi, 60, endpoint=False)
    >>> z = np.repeat(np.linspace(0.0, 3.0, 31), 60)
    >>> trunk = np.column_stack([2 + 0.15 * np.cos(np.tile(t, 31)),
    ...                          2 + 0.15 * np.sin(np.tile(t, 31)), z])
    >>> ground = np.column_stack([np.random.default_rng(0).uniform(0, 4, (2000, 2)),
    ...                           np.zeros(2000)])
    >>> r = ingest_voxels(PointCloud(np.vstack([trunk, ground])),
    ...                   IngestConfig(band_m=(0.5, 2.5), cell_m=0.2))
    >>> r.vmap.nz, r.vmap.origin[2], [s.name for s in r.report][-1]
    (10, 0.5, 'voxel map')
    >>> x, y, z = r.vmap.world_to_index([[2.15, 2.0, 1.0]])[0]
    >>> bool(r.vmap.occupancy[z, y, x])
    True
    """
    cfg = config or IngestConfig()
    if not isinstance(source, PointCloud) and is_octomap_file(source):
        raise PointCloudError(
            f"{source} is an OctoMap, already a voxel map on its own lattice: plan on it as it "
            "is (forestnav plan TREE.bt), or ingest it into a 2D map (without --3d)"
        )
    state, reports = run_stages(VoxelIngestState(cfg, source, progress), STAGES_3D)
    assert isinstance(state, VoxelIngestState)
    cloud: PointCloud = state.need("cloud")
    return VoxelIngestResult(
        vmap=state.need("vmap"),
        band_xyz=state.need("band_xyz"),
        report=reports,
        config=cfg,
        source=cloud.source,
        normalised=state.normalised,
    )
