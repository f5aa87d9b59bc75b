"""Ingest: a point cloud to a flight-height occupancy grid (the paper's section 2.4).

Ingest is a list of :class:`Stage` objects (:data:`STAGES`), each a named
function ``run(state) -> (state, note)`` over an explicit :class:`IngestState`
that holds what the stages before it built; :func:`run_stages` runs the enabled
stages in order and times each one into a :class:`StageReport`. The stages:

1. **read** the cloud (:func:`~forestnav.pointcloud.formats.read_cloud`);
2. **bounds**: optional pass-through on x/y;
3. **ground**: a DTM for heights above ground
   (:func:`~forestnav.pointcloud.ground.height_above_ground`);
4. **band**: pass-through on height above ground, the flight band ``[lo, hi]`` m;
5. **radius outliers** / **statistical outliers**: optional PCL-style filters
   (:mod:`~forestnav.pointcloud.filters`). The radius search also sees the points
   within ``outlier_radius_m`` above and below the band, so points at the band's
   edges are not starved of neighbours;
6. **voxelise** the band at ``voxel_m`` with a minimum point count per voxel, in
   (x, y, height above ground);
7. **project** the voxels onto the ground plane at the voxel size (fine grid);
8. **rasterise** onto the target grid without losing an obstacle. The grid
   covers the cloud's whole x/y extent (all its returns, not only the band's:
   a plot whose band is empty along one side keeps that side), or ``bounds``
   when given, at a cell size or with ``W x H`` cells fitted to it; cells
   outside the scanned footprint are *unknown* and treated as blocked;
9. **closing** (optional) and **fill holes** (TLS trunk rings);
10. **inflate** by the UAV radius plus a safety margin;
11. **ground raster**: the DTM resampled over the grid's extent
    (:func:`~forestnav.pointcloud.ground.ground_raster`) and kept in the map as
    ``grid.ground`` (:class:`~forestnav.maps.terrain.GroundRaster`), so that an
    exported flight can follow the terrain. Inside the ground samples' convex
    hull every cell has an elevation (the TIN spans the gaps); outside it, cells
    farther than ``ground_window_m`` from every ground sample hold no data (NaN).
    Every cell keeps its gap, the distance to the nearest ground sample.

An OctoMap ``.bt`` is ingested on the tree's own voxels: its occupied leaves are
the voxels (``voxel_m`` becomes the tree's resolution and ``voxel_min_points``
1, so the voxel and map cells are the tree's columns, their faces on its lattice;
the default cell is the tree's resolution), the map covers every leaf, occupied
or free, and a cell is known where every voxel of the band in its column is a
leaf of the tree, free or occupied (:func:`tree_known_columns`); elsewhere it is
unknown. The tree's z is taken as any cloud's (heights above the ground stage's
ground; ``ground="none"`` for a tree whose z already is height above ground, as
``forestnav ingest --octomap`` writes it).

The ground stage also tells whether the cloud was already height-normalised
(:func:`~forestnav.pointcloud.ground.normalised_check`; ``ground="none"`` says so
by itself): its ground model is then flat whatever the terrain, which the map
records (``height_normalised`` in its YAML, ``GroundRaster.normalised``) so that
an export does not take it for the terrain.

:func:`ingest` runs them and returns an :class:`IngestResult`; it does no file
output (see :func:`save_ingest` and :mod:`forestnav.pointcloud.preview`). A stage
that finds nothing to keep raises :class:`~forestnav.errors.PointCloudError`.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from forestnav.errors import InvalidParameterError, PointCloudError, ResourceLimitError
from forestnav.fileio import OutputSet
from forestnav.limits import check_allocation, memory_limit
from forestnav.maps.grid import GridMap
from forestnav.maps.io import ros_yaml_targets, stage_ros_yaml
from forestnav.maps.terrain import horizontal_unit, split_crs
from forestnav.pointcloud.cloud import MAX_COORDINATE, PointCloud
from forestnav.pointcloud.filters import (
    band_mask,
    bounds_mask,
    radius_outlier_mask,
    statistical_outlier_mask,
)
from forestnav.pointcloud.formats import read_cloud
from forestnav.pointcloud.formats.octomap import (
    KEY_OFFSET,
    OctoTree,
    is_octomap_file,
    read_octomap_tree,
)
from forestnav.pointcloud.ground import (
    GroundMethod,
    GroundModel,
    NormalisedCheck,
    ground_model,
    ground_raster,
    normalised_check,
)
from forestnav.pointcloud.raster import (
    GridFrame,
    close_obstacles,
    coverage_mask,
    fill_enclosed_holes,
    fit_frame,
    project_voxels,
    rerasterize,
)
from forestnav.pointcloud.voxel import VoxelGrid, voxelize

__all__ = [
    "STAGES",
    "IngestConfig",
    "IngestResult",
    "IngestState",
    "ProgressCallback",
    "Stage",
    "StageNote",
    "StageReport",
    "TimedStages",
    "build_forest_grid",
    "cloud_extent",
    "format_report",
    "ingest",
    "ingest_targets",
    "run_stages",
    "save_ingest",
    "stage_ingest",
    "tree_known_columns",
]

#: ``progress(stage, done, total)``: called during the long stages (read, radius outliers).
ProgressCallback = Callable[[str, int, int], None]

_GROUND_METHODS = ("auto", "classified", "estimate", "none")


def _finite_positive(name: str, value: float, *, allow_zero: bool = False) -> None:
    v = float(value)
    if not math.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise InvalidParameterError(f"{name} must be {bound}, got {value}")


@dataclass(frozen=True)
class IngestConfig:
    """Parameters of :func:`ingest`; lengths in metres. Validated on construction.

    Attributes
    ----------
    band_m
        Flight band ``(lo, hi)``, metres above ground, ``lo < hi``.
    bounds
        Optional x/y pass-through ``(xmin, ymin, xmax, ymax)`` in the cloud's frame;
        when given it is also the extent of the grid.
    ground
        ``"auto"`` (class 2/9 points when present, else estimated), ``"classified"``,
        ``"estimate"`` or ``"none"`` (z already is height above ground).
    ground_cell_m, ground_percentile, ground_rank, ground_window_m, ground_tolerance_m, \
ground_wide_tolerance_m
        DTM parameters, see :func:`~forestnav.pointcloud.ground.estimate_ground`.
    outlier_radius_m
        Radius outlier removal search radius (``None``: no radius filter).
    outlier_min_neighbors
        Neighbours within ``outlier_radius_m`` a band point needs to be kept.
    statistical_k
        Statistical outlier removal neighbours (``None``: no statistical filter).
    statistical_std_ratio
        Statistical outlier removal threshold in standard deviations.
    voxel_m
        Voxel edge, also the cell size of the fine (projected) grid.
    voxel_min_points
        Points a voxel needs to be occupied.
    cell_m
        Target cell size; ``None`` with ``grid_shape`` also ``None`` means ``voxel_m``.
    grid_shape
        Target shape ``(W, H)`` in cells (exclusive with ``cell_m``): square cells of
        the smallest size that fits the cloud's x/y extent (or ``bounds``).
    coverage_m
        Cells of the scanned-footprint test (:func:`~forestnav.pointcloud.raster.coverage_mask`).
    closing_cells
        Radius in target cells of a morphological closing (0: none).
    max_hole_m2
        Enclosed free pockets up to this area in m² become obstacles (0: none).
    inflate_m
        Obstacle inflation, the UAV radius plus a safety margin (0: none); unknown
        cells grow too, as they are blocked.
    """

    band_m: tuple[float, float] = (1.0, 3.0)
    bounds: tuple[float, float, float, float] | None = None
    ground: GroundMethod = "auto"
    ground_cell_m: float = 1.0
    ground_percentile: float = 5.0
    ground_rank: int = 3
    ground_window_m: float = 8.0
    ground_tolerance_m: float = 0.5
    ground_wide_tolerance_m: float = 3.0
    outlier_radius_m: float | None = None
    outlier_min_neighbors: int = 5
    statistical_k: int | None = None
    statistical_std_ratio: float = 2.0
    voxel_m: float = 0.05
    voxel_min_points: int = 1
    cell_m: float | None = None
    grid_shape: tuple[int, int] | None = None
    coverage_m: float = 1.0
    closing_cells: int = 0
    max_hole_m2: float = 0.25
    inflate_m: float = 0.0

    def __post_init__(self) -> None:
        band_mask(np.zeros(0), self.band_m)  # validates LO < HI, finite
        if self.bounds is not None:
            bounds_mask(np.zeros((0, 2)), self.bounds)
            if max(abs(float(v)) for v in self.bounds) > MAX_COORDINATE:
                raise InvalidParameterError(
                    f"bounds must lie within +-{MAX_COORDINATE:g} (no cloud reaches beyond), "
                    f"got {':'.join(f'{float(v):g}' for v in self.bounds)}"
                )
        if self.ground not in _GROUND_METHODS:
            raise InvalidParameterError(
                f"ground must be one of {', '.join(_GROUND_METHODS)}, got {self.ground!r}"
            )
        _finite_positive("ground cell size", self.ground_cell_m)
        _finite_positive("voxel size", self.voxel_m)
        _finite_positive("coverage cell size", self.coverage_m)
        _finite_positive("hole area", self.max_hole_m2, allow_zero=True)
        _finite_positive("inflation", self.inflate_m, allow_zero=True)
        if self.outlier_radius_m is not None:
            _finite_positive("outlier radius", self.outlier_radius_m)
        if int(self.outlier_min_neighbors) < 1:
            raise InvalidParameterError(
                f"outlier min neighbours must be >= 1, got {self.outlier_min_neighbors}"
            )
        if self.statistical_k is not None and int(self.statistical_k) < 1:
            raise InvalidParameterError(f"statistical k must be >= 1, got {self.statistical_k}")
        _finite_positive("statistical std ratio", self.statistical_std_ratio)
        if int(self.voxel_min_points) < 1:
            raise InvalidParameterError(
                f"voxel minimum point count must be >= 1, got {self.voxel_min_points}"
            )
        if self.cell_m is not None and self.grid_shape is not None:
            raise InvalidParameterError("give either a cell size or a grid shape W x H, not both")
        if self.cell_m is not None:
            _finite_positive("cell size", self.cell_m)
        if self.grid_shape is not None:
            w, h = self.grid_shape
            if int(w) < 1 or int(h) < 1:
                raise InvalidParameterError(f"grid shape must be at least 1x1, got {w}x{h}")
        if int(self.closing_cells) < 0:
            raise InvalidParameterError(f"closing must be >= 0 cells, got {self.closing_cells}")

    def ground_options(self) -> dict[str, Any]:
        """The DTM parameters as :func:`~forestnav.pointcloud.ground.ground_model` takes them."""
        return {
            "cell_m": self.ground_cell_m,
            "percentile": self.ground_percentile,
            "rank": self.ground_rank,
            "window_m": self.ground_window_m,
            "tolerance_m": self.ground_tolerance_m,
            "wide_tolerance_m": self.ground_wide_tolerance_m,
        }


@dataclass(frozen=True)
class StageReport:
    """What one stage kept and how long it took.

    ``points_in`` / ``points_out`` are ``None`` for grid stages, and
    ``occupied_fraction`` (obstacle cells / all cells of the stage's grid) is ``None``
    for point stages.
    """

    name: str
    seconds: float
    points_in: int | None = None
    points_out: int | None = None
    occupied_fraction: float | None = None
    detail: str = ""


class TimedStages:
    """The total time of an ingest's stages (its ``report``), for the 2D and the 3D result."""

    report: list[StageReport]

    @property
    def seconds(self) -> float:
        """Total time of all stages in seconds."""
        return float(sum(s.seconds for s in self.report))


@dataclass(frozen=True, eq=False)
class IngestResult(TimedStages):
    """Output of :func:`ingest`.

    Attributes
    ----------
    grid
        The map to plan on: inflated obstacles plus unknown cells, all blocked;
        ``grid.meta["unknown"]`` holds the unknown mask, ``grid.crs`` the cloud's
        CRS and ``grid.ground`` the ground raster (``None`` without a DTM).
    unknown
        ``(H, W)`` cells outside the scanned footprint.
    obstacles
        ``(H, W)`` obstacles of the band after closing and hole filling, before
        inflation, without the unknown cells (raw and inflated kept apart).
    fine
        The band's voxel columns at the voxel size, before re-rasterisation.
    voxels
        The band's occupied voxels in (x, y, height above ground).
    band_xyz
        ``(M, 3)`` x, y and height above ground of the band points that passed the
        filters, in metres.
    ground
        The DTM (``None`` for ``ground="none"``).
    report
        One :class:`StageReport` per stage, in order.
    config
        The configuration used.
    source
        The cloud's file path (or its ``source``).
    normalised
        Whether the cloud's z were already heights above ground
        (:func:`~forestnav.pointcloud.ground.normalised_check`).
    """

    grid: GridMap
    unknown: NDArray[np.bool_]
    obstacles: NDArray[np.bool_]
    fine: GridMap
    voxels: VoxelGrid
    band_xyz: NDArray[np.float64]
    ground: GroundModel | None
    report: list[StageReport]
    config: IngestConfig
    source: str | None = None
    normalised: NormalisedCheck | None = None


@dataclass(frozen=True, eq=False)
class IngestState:
    """What the stages have built so far; every stage returns a new state.

    A stage reads the fields of the stages before it and fills its own; fields of
    later stages are ``None``.

    Attributes
    ----------
    config
        The configuration of the run.
    input
        What :func:`ingest` was given: a cloud file or a :class:`PointCloud`.
    progress
        Optional ``progress(stage, done, total)``.
    cloud
        The cloud (after the optional x/y pass-through).
    ground
        The DTM (``None`` for ``ground="none"``).
    normalised
        Whether the cloud's z were already heights above ground (the ground stage).
    tree
        The OctoMap read, when the input is a ``.bt`` (its leaves; ``cloud`` is
        the occupied leaves' centres).
    candidates, heights
        Indices into ``cloud`` of the points near the band, and their heights above
        ground in metres (the band plus the outlier search margin).
    keep
        Mask over ``candidates`` of the band points kept so far.
    band_xyz
        ``(M, 3)`` x, y and height above ground of the kept band points.
    voxels, fine, frame, obstacles, unknown, grid
        Products of the voxel, projection, raster, morphology and inflation stages.
    """

    config: IngestConfig
    input: str | os.PathLike[str] | PointCloud
    progress: ProgressCallback | None = None
    cloud: PointCloud | None = None
    ground: GroundModel | None = None
    normalised: NormalisedCheck | None = None
    tree: OctoTree | None = None
    candidates: NDArray[np.int64] | None = None
    heights: NDArray[np.float64] | None = None
    keep: NDArray[np.bool_] | None = None
    band_xyz: NDArray[np.float64] | None = None
    voxels: VoxelGrid | None = None
    fine: GridMap | None = None
    frame: GridFrame | None = None
    obstacles: NDArray[np.bool_] | None = None
    unknown: NDArray[np.bool_] | None = None
    grid: GridMap | None = None

    def need(self, name: str) -> Any:
        """The field ``name``, which an earlier stage must have set."""
        value = getattr(self, name)
        if value is None:  # a stage list in the wrong order: a programming error
            raise RuntimeError(f"ingest stage needs {name!r}, which no earlier stage produced")
        return value

    def kept_band_points(self) -> NDArray[np.float64]:
        """``(N, 3)`` the kept band points as x, y and height above ground."""
        cloud: PointCloud = self.need("cloud")
        keep: NDArray[np.bool_] = self.need("keep")
        idx = self.need("candidates")[keep]
        return np.column_stack([cloud.xyz[idx, 0], cloud.xyz[idx, 1], self.need("heights")[keep]])


@dataclass(frozen=True)
class StageNote:
    """What a stage reports besides its time (see :class:`StageReport`).

    ``name`` overrides the stage's name in the report (the read stage reports
    ``"input"`` for an in-memory cloud).
    """

    points_in: int | None = None
    points_out: int | None = None
    occupied_fraction: float | None = None
    detail: str = ""
    name: str | None = None


@dataclass(frozen=True)
class Stage:
    """One named step of :func:`ingest`.

    Attributes
    ----------
    name
        The name in the report.
    run
        ``run(state) -> (new_state, note)``.
    enabled
        ``enabled(config)``: whether the stage runs for a configuration (optional
        filters and morphology run only when asked for).
    """

    name: str
    run: Callable[[IngestState], tuple[IngestState, StageNote]]
    enabled: Callable[[IngestConfig], bool] = field(default=lambda cfg: True)


def _where(cloud: PointCloud) -> str:
    return f" of {cloud.source}" if cloud.source else ""


def _band_candidates(
    cloud: PointCloud, ground: GroundModel | None, lo: float, hi: float
) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """Indices and heights of the points whose height above ground lies in ``[lo, hi]``.

    Only points whose raw z can reach the band over the DTM's elevation range get a
    height computed, which spares the bilinear lookup for most of a tall cloud.
    """
    z = cloud.xyz[:, 2]
    if ground is None:
        idx = np.flatnonzero((z >= lo) & (z <= hi))
        return idx, np.asarray(z[idx], dtype=np.float64)
    emin = float(ground.elevation.min())
    emax = float(ground.elevation.max())
    idx = np.flatnonzero((z >= lo + emin) & (z <= hi + emax))
    h = ground.height_of(cloud.xyz[idx])
    sel = (h >= lo) & (h <= hi)
    return idx[sel], h[sel]


def _empty_band_error(
    cloud: PointCloud, ground: GroundModel | None, band: tuple[float, float]
) -> PointCloudError:
    h = cloud.xyz[:, 2] if ground is None else ground.height_of(cloud.xyz)
    return PointCloudError(
        f"no points between {band[0]:g} and {band[1]:g} m above ground{_where(cloud)} "
        f"(its heights span {float(h.min()):.2f} to {float(h.max()):.2f} m); choose another band"
    )


# -------------------------------------------------------------------- stages
def _read(state: IngestState) -> tuple[IngestState, StageNote]:
    """The cloud from a file (or the one given)."""
    source = state.input
    if isinstance(source, PointCloud):
        cloud = source
        note = StageNote(points_out=len(cloud), detail="in-memory cloud", name="input")
    elif is_octomap_file(source):
        tree = read_octomap_tree(source)
        cloud = tree.cloud()
        r = tree.resolution
        note = StageNote(
            points_out=len(cloud),
            detail=(
                f"{Path(source).name}: OctoMap of {r:g} m leaves, {len(tree.occupied):,} occupied "
                f"and {len(tree.free):,} free voxels; its leaves are the voxels"
            ),
        )
        # the tree's leaves are the voxels: one point each, on the tree's lattice
        config = replace(state.config, voxel_m=r, voxel_min_points=1)
        return replace(state, cloud=cloud, tree=tree, config=config), note
    else:
        progress = state.progress
        cb = None if progress is None else (lambda d, t: progress("read", d, t))
        cloud = read_cloud(source, progress=cb)
        note = StageNote(points_out=len(cloud), detail=Path(source).name)
    if len(cloud) == 0:
        raise PointCloudError(f"the point cloud{_where(cloud)} has no points")
    return replace(state, cloud=cloud), note


def _bounds(state: IngestState) -> tuple[IngestState, StageNote]:
    """x/y pass-through on ``config.bounds``."""
    cloud: PointCloud = state.need("cloud")
    bounds = state.need("config").bounds
    n0 = len(cloud)
    cloud = cloud.subset(bounds_mask(cloud.xyz, bounds))
    if len(cloud) == 0:
        b = ":".join(f"{v:g}" for v in bounds)
        raise PointCloudError(f"no points inside the bounds {b}{_where(cloud)}")
    return replace(state, cloud=cloud), StageNote(points_in=n0, points_out=len(cloud))


def _ground(state: IngestState) -> tuple[IngestState, StageNote]:
    """The DTM of ``config.ground``."""
    cfg = state.config
    cloud: PointCloud = state.need("cloud")
    ground = ground_model(cloud, method=cfg.ground, **cfg.ground_options())
    if ground is None:
        check = NormalisedCheck(True, math.nan, math.nan, math.nan, 0, declared=True)
        detail = "none: z is height above ground"
    else:
        check = normalised_check(ground, to_metres=split_crs(cloud.crs)[3] or 1.0)
        detail = (
            f"{ground.method} DTM, {ground.elevation.shape[1]}x{ground.elevation.shape[0]} "
            f"cells of {ground.cell_m:g} m from {ground.seeds} seeds, "
            f"elevation {float(ground.elevation.min()):.2f}..{float(ground.elevation.max()):.2f} m"
            f"; {check.describe()}"
        )
    note = StageNote(points_in=len(cloud), points_out=len(cloud), detail=detail)
    return replace(state, ground=ground, normalised=check), note


def _band(state: IngestState) -> tuple[IngestState, StageNote]:
    """Points in the flight band, plus those within the outlier radius of it."""
    cfg = state.config
    cloud: PointCloud = state.need("cloud")
    lo, hi = (float(v) for v in cfg.band_m)
    margin = float(cfg.outlier_radius_m or 0.0)
    idx, h = _band_candidates(cloud, state.ground, lo - margin, hi + margin)
    in_band = (h >= lo) & (h <= hi)
    n_band = int(in_band.sum())
    if n_band == 0:
        raise _empty_band_error(cloud, state.ground, (lo, hi))
    detail = f"{lo:g}..{hi:g} m above ground"
    if margin:
        detail += f" (+{len(idx) - n_band} points within {margin:g} m for the outlier search)"
    note = StageNote(points_in=len(cloud), points_out=n_band, detail=detail)
    return replace(state, candidates=idx, heights=h, keep=in_band), note


def _radius_outliers(state: IngestState) -> tuple[IngestState, StageNote]:
    """Radius outlier removal; the search also sees the points of the margin."""
    cfg = state.config
    cloud: PointCloud = state.need("cloud")
    idx: NDArray[np.int64] = state.need("candidates")
    in_band: NDArray[np.bool_] = state.need("keep")
    radius = float(state.need("config").outlier_radius_m)
    progress = state.progress
    cb = None if progress is None else (lambda d, t: progress("radius outliers", d, t))
    ror = radius_outlier_mask(
        cloud.xyz[idx], radius_m=radius, min_neighbors=cfg.outlier_min_neighbors, progress=cb
    )
    n_band = int(in_band.sum())
    keep = in_band & ror
    n_keep = int(keep.sum())
    if n_keep == 0:
        raise PointCloudError(
            f"radius outlier removal ({cfg.outlier_min_neighbors} neighbours within "
            f"{radius:g} m) removed all {n_band} band points; "
            "raise the radius or lower the neighbour count"
        )
    note = StageNote(
        points_in=n_band,
        points_out=n_keep,
        detail=f">= {cfg.outlier_min_neighbors} neighbours within {radius:g} m",
    )
    return replace(state, keep=keep), note


def _statistical_outliers(state: IngestState) -> tuple[IngestState, StageNote]:
    """Statistical outlier removal among the kept band points."""
    cfg = state.config
    cloud: PointCloud = state.need("cloud")
    keep: NDArray[np.bool_] = state.need("keep")
    idx = state.need("candidates")[keep]
    h = state.need("heights")[keep]
    k = int(state.need("config").statistical_k)
    sor = statistical_outlier_mask(cloud.xyz[idx], k=k, std_ratio=cfg.statistical_std_ratio)
    if not sor.any():
        raise PointCloudError(
            f"statistical outlier removal removed all {len(idx)} band points; raise the std ratio"
        )
    note = StageNote(
        points_in=len(idx),
        points_out=int(sor.sum()),
        detail=f"k = {k}, {cfg.statistical_std_ratio:g} std",
    )
    return replace(
        state, candidates=idx[sor], heights=h[sor], keep=np.ones(int(sor.sum()), bool)
    ), note


def _voxelise(state: IngestState) -> tuple[IngestState, StageNote]:
    """Voxels of the kept band points in (x, y, height above ground)."""
    cfg = state.config
    band_xyz = state.kept_band_points()
    _check_fine_grid(band_xyz, cfg.voxel_m)
    voxels = voxelize(band_xyz, size_m=cfg.voxel_m, min_points=cfg.voxel_min_points)
    if len(voxels) == 0:
        raise PointCloudError(
            f"no {cfg.voxel_m:g} m voxel of the band holds {cfg.voxel_min_points} points; "
            "lower the minimum point count or enlarge the voxels"
        )
    note = StageNote(
        points_in=len(band_xyz),
        points_out=voxels.points_kept,
        detail=f"{len(voxels)} voxels of {cfg.voxel_m:g} m with >= {cfg.voxel_min_points} points",
    )
    return replace(state, band_xyz=band_xyz, voxels=voxels), note


def _project(state: IngestState) -> tuple[IngestState, StageNote]:
    """The voxel columns on the ground plane at the voxel size (the fine grid)."""
    cloud: PointCloud = state.need("cloud")
    fine = project_voxels(state.need("voxels"), crs=cloud.crs)
    note = StageNote(
        occupied_fraction=fine.obstacle_ratio,
        detail=f"{fine.width}x{fine.height} cells of {fine.resolution:g} m",
    )
    return replace(state, fine=fine), note


#: Peak bytes per cell of the target grid through rasterise, fill holes (int32
#: labels), the map and image copies; measured 15 (4.9 GB peak RSS) on an
#: 18000 x 18000 grid (lidR_MixedConifer at --cell 0.005).
GRID_BYTES_PER_CELL = 24.0

#: Extra bytes per cell of an inflation by a distance transform (above 8 cells:
#: float64 distances and their squares, int32 feature indices).
EDT_BYTES_PER_CELL = 32.0

#: Bytes per cell of the fine (voxel-size) grid of :func:`project_voxels`.
FINE_BYTES_PER_CELL = 2.0


def _far_points_note(xy: NDArray[np.float64]) -> str:
    """A hint when a few points lie far from the rest (they, not the plot, set the extent)."""
    if len(xy) < 100:
        return ""
    lo = np.percentile(xy, 0.5, axis=0)
    hi = np.percentile(xy, 99.5, axis=0)
    core = float(np.max(hi - lo))
    full = float(np.max(xy.max(axis=0) - xy.min(axis=0)))
    if full <= 10 * max(core, 1e-9):
        return ""
    far = int((((xy < lo - core) | (xy > hi + core)).any(axis=1)).sum())
    return (
        f"; {far} point(s) lie far from the others and stretch the map to {full:.6g} m"
        f" (99% of it spans {core:.6g} m): crop them with --bounds"
    )


def _check_fine_grid(band_xyz: NDArray[np.float64], voxel_m: float) -> None:
    """Refuse a fine (voxel-size) grid that would not fit, naming --voxel and what fits."""
    x, y = band_xyz[:, 0], band_xyz[:, 1]
    wx, wy = float(x.max() - x.min()), float(y.max() - y.min())
    cells = (math.floor(wx / voxel_m) + 1.0) * (math.floor(wy / voxel_m) + 1.0)
    fit = math.sqrt(max(wx * wy, 1e-12) * FINE_BYTES_PER_CELL / memory_limit())
    check_allocation(
        cells * FINE_BYTES_PER_CELL,
        f"the voxel columns of the {wx:.6g} x {wy:.6g} m band at {voxel_m:g} m voxels "
        f"({cells:.3g} cells, --voxel)",
        hint=f"use --voxel {max(fit, voxel_m * 1.0001):.3g} or larger"
        + _far_points_note(band_xyz[:, :2]),
    )


def _check_frame(
    cfg: IngestConfig, extent: tuple[float, float, float, float], note: str = ""
) -> None:
    """Refuse a target grid that would not fit, naming the option that sets its size."""
    wx, wy = float(extent[2] - extent[0]), float(extent[3] - extent[1])
    if cfg.grid_shape is not None:
        w, h = (float(v) for v in cfg.grid_shape)
        res = max(wx / w, wy / h)
    else:
        res = cfg.cell_m if cfg.cell_m is not None else cfg.voxel_m
        w = float(np.ceil(wx / res)) + 1.0
        h = float(np.ceil(wy / res)) + 1.0
    per_cell = GRID_BYTES_PER_CELL
    if cfg.inflate_m > 8 * res:
        per_cell += EDT_BYTES_PER_CELL
    limit_cells = memory_limit() / per_cell
    if cfg.grid_shape is not None:
        scale = math.sqrt(limit_cells / (w * h))
        fh = max(1, min(int(h), int(h * scale)))
        fw = max(1, min(int(w), int(limit_cells // fh)))
        what = f"a {cfg.grid_shape[0]}x{cfg.grid_shape[1]} grid (--grid)"
        hint = f"use at most {limit_cells:.3g} cells, e.g. --grid {fw}x{fh}"
    else:
        option = "--cell" if cfg.cell_m is not None else "--voxel, the default cell size"
        source = "--bounds" if cfg.bounds is not None else "the cloud"
        what = f"a grid of {w:.3g} x {h:.3g} cells of {res:g} m over {source} ({option})"
        fit = math.sqrt(wx * wy / limit_cells) if math.isfinite(wx * wy) else math.inf
        hint = (
            f"use --cell {max(fit, res * 1.0001):.3g} or larger, or crop with --bounds"
            if math.isfinite(fit)
            else "crop with --bounds"
        ) + note
    check_allocation(w * h * per_cell, what, hint=hint)


def cloud_extent(cloud: PointCloud) -> tuple[float, float, float, float]:
    """``(xmin, ymin, xmax, ymax)`` of all the cloud's returns, in metres: the map's extent."""
    xmin, ymin, _, xmax, ymax, _ = cloud.bounds
    return (xmin, ymin, xmax, ymax)


def _extent(state: IngestState) -> tuple[float, float, float, float]:
    """The x/y extent of the grid: the bounds when given, else all the cloud's returns.

    Not the band's returns: cells beyond them but inside the scan are known free
    or unknown by the coverage test, as everywhere else.
    """
    cfg = state.config
    if cfg.bounds is not None:
        return cfg.bounds
    if state.tree is not None:
        return state.tree.extent()
    return cloud_extent(state.need("cloud"))


def _extent_note(extent: tuple[float, float, float, float], band_xy: NDArray[np.float64]) -> str:
    """The report's words on the grid's extent and the part the band's returns span."""
    wx, wy = extent[2] - extent[0], extent[3] - extent[1]
    bx = float(band_xy[:, 0].max() - band_xy[:, 0].min())
    by = float(band_xy[:, 1].max() - band_xy[:, 1].min())
    return f"over the scan's {wx:.1f} x {wy:.1f} m (the band's returns span {bx:.1f} x {by:.1f} m)"


def _rasterise(state: IngestState) -> tuple[IngestState, StageNote]:
    """The fine grid onto the target grid; cells outside the scan are unknown."""
    cfg = state.config
    cloud: PointCloud = state.need("cloud")
    extent = _extent(state)
    far = "" if cfg.bounds is not None else _far_points_note(cloud.xyz[:, :2])
    _check_frame(cfg, extent, far)
    if cfg.grid_shape is not None:
        frame = fit_frame(extent, shape=cfg.grid_shape)
    else:
        frame = fit_frame(
            extent,
            cell_m=cfg.cell_m if cfg.cell_m is not None else cfg.voxel_m,
            align_m=None if cfg.bounds is not None else cfg.voxel_m,
        )
    obstacles = rerasterize(state.need("fine"), frame)
    if state.tree is not None:
        known = tree_known_columns(state.tree, state.ground, cfg.band_m)
        unknown = rerasterize(_unknown_columns(known, state.tree.resolution, frame), frame)
    else:
        unknown = ~coverage_mask(cloud.xyz, frame, cell_m=cfg.coverage_m)
    unknown &= ~obstacles  # a cell that shows an obstacle of the band is known
    where = (
        "over --bounds"
        if cfg.bounds is not None
        else "over the tree's leaves"
        if state.tree is not None
        else _extent_note(extent, state.need("band_xyz")[:, :2])
    )
    outside = (
        "no leaf of the tree for some voxel of the band"
        if state.tree is not None
        else "outside the scan"
    )
    note = StageNote(
        occupied_fraction=float(obstacles.mean()),
        detail=(
            f"{frame.width}x{frame.height} cells of {frame.resolution:.4g} m {where}, origin "
            f"({frame.origin[0]:.3f}, {frame.origin[1]:.3f}); "
            f"{100 * float(unknown.mean()):.1f}% unknown ({outside})"
        ),
    )
    return replace(state, frame=frame, obstacles=obstacles, unknown=unknown), note


def tree_known_columns(
    tree: OctoTree, ground: GroundModel | None, band_m: tuple[float, float]
) -> NDArray[np.int64]:
    """``(K, 2)`` x/y keys of the tree's columns in which every voxel of the band is a leaf.

    A voxel is in the band when its centre's height above ``ground`` (its z
    without one) lies in ``band_m``, as the band stage takes the occupied
    voxels' centres. A column is known when the tree holds a leaf, free or
    occupied, for every such voxel of it; a column with a voxel of the band
    that the tree never observed is not.
    """
    lo, hi = (float(v) for v in band_m)
    res = tree.resolution
    keys = np.vstack([tree.occupied, tree.free])
    centres = tree.centres(keys)
    h = centres[:, 2] if ground is None else ground.height_of(centres)
    inb = (h >= lo) & (h <= hi)
    cols, counts = np.unique(keys[inb, :2], axis=0, return_counts=True)
    if len(cols) == 0:
        return np.zeros((0, 2), np.int64)
    xy = (cols - KEY_OFFSET + 0.5) * res
    g = np.zeros(len(cols)) if ground is None else ground.elevation_at(xy)
    expected = _band_layers(g, res, lo, hi)
    return np.asarray(cols[(counts >= expected) & (expected > 0)], dtype=np.int64)


def _band_layers(g: NDArray[np.float64], res: float, lo: float, hi: float) -> NDArray[np.float64]:
    """How many voxel layers ``j`` (centre ``(j + 0.5) res``) lie in the band over ground ``g``.

    The first and last layer come from the band's edges, each settled with the
    same arithmetic as the leaves' heights (``(j + 0.5) res - g`` against ``lo``
    and ``hi``), so a centre on an edge counts exactly when the band stage keeps it.
    """

    def inside(j: NDArray[np.float64]) -> NDArray[np.bool_]:
        hz = (j + 0.5) * res - g
        return np.asarray((hz >= lo) & (hz <= hi), dtype=bool)

    with np.errstate(invalid="ignore", over="ignore"):
        a = np.ceil((lo + g) / res - 0.5)
        b = np.floor((hi + g) / res - 0.5)
        a = np.where(inside(a - 1), a - 1, np.where(inside(a), a, a + 1))
        b = np.where(inside(b + 1), b + 1, np.where(inside(b), b, b - 1))
    n = b - a + 1
    return np.asarray(np.where(np.isfinite(n), np.maximum(n, 0.0), 0.0), dtype=np.float64)


def _unknown_columns(known: NDArray[np.int64], res: float, frame: GridFrame) -> GridMap:
    """The tree's columns over ``frame`` at its resolution, ``True`` where not known."""
    kx0 = math.floor(frame.origin[0] / res) + KEY_OFFSET
    ky0 = math.floor(frame.origin[1] / res) + KEY_OFFSET
    w = math.ceil((frame.origin[0] + frame.width * frame.resolution) / res) + KEY_OFFSET - kx0
    h = math.ceil((frame.origin[1] + frame.height * frame.resolution) / res) + KEY_OFFSET - ky0
    check_allocation(  # the mask, and rerasterize's indices of its unknown cells
        float(w) * h * 40.0,
        f"the tree's {w}x{h} columns of {res:g} m under the map",
        hint="use --bounds",
    )
    unknown = np.ones((h, w), dtype=bool)
    i, j = known[:, 0] - kx0, known[:, 1] - ky0
    ok = (i >= 0) & (i < w) & (j >= 0) & (j < h)
    unknown[h - 1 - j[ok], i[ok]] = False
    origin = ((kx0 - KEY_OFFSET) * res, (ky0 - KEY_OFFSET) * res)
    return GridMap(unknown, res, origin)


def _closing(state: IngestState) -> tuple[IngestState, StageNote]:
    """Morphological closing of the obstacles (never into unknown cells)."""
    n = state.config.closing_cells
    obstacles: NDArray[np.bool_] = state.need("obstacles")
    unknown: NDArray[np.bool_] = state.need("unknown")
    obstacles = close_obstacles(obstacles, n) & ~unknown | obstacles
    note = StageNote(occupied_fraction=float(obstacles.mean()), detail=f"radius {n} cells")
    return replace(state, obstacles=obstacles), note


def _fill_holes(state: IngestState) -> tuple[IngestState, StageNote]:
    """Small enclosed free pockets (the insides of trunk rings) become obstacles."""
    cfg = state.config
    frame: GridFrame = state.need("frame")
    cells = math.floor(cfg.max_hole_m2 / frame.resolution / frame.resolution)  # no overflow
    obstacles = fill_enclosed_holes(state.need("obstacles"), cells, blocked=state.need("unknown"))
    note = StageNote(
        occupied_fraction=float(obstacles.mean()),
        detail=f"enclosed free pockets <= {cfg.max_hole_m2:g} m2 ({cells} cells)",
    )
    return replace(state, obstacles=obstacles), note


def _inflate(state: IngestState) -> tuple[IngestState, StageNote]:
    """The map to plan on: obstacles and unknown cells, grown by ``inflate_m``."""
    cfg = state.config
    cloud: PointCloud = state.need("cloud")
    frame: GridFrame = state.need("frame")
    obstacles: NDArray[np.bool_] = state.need("obstacles")
    unknown: NDArray[np.bool_] = state.need("unknown")
    meta: dict[str, Any] = {
        "unknown": unknown,
        "source": cloud.source,
        "format": "ingest",
        "band_m": tuple(float(v) for v in cfg.band_m),
        "inflation_m": float(cfg.inflate_m),
    }
    obstacles.setflags(write=False)
    unknown.setflags(write=False)
    blocked = GridMap(obstacles | unknown, frame.resolution, frame.origin, cloud.crs, meta)
    grid = blocked.inflate(cfg.inflate_m) if cfg.inflate_m > 0 else blocked
    detail = (
        f"{cfg.inflate_m:g} m, blocked incl. unknown"
        if cfg.inflate_m > 0
        else "none; blocked incl. unknown"
    )
    return replace(state, grid=grid), StageNote(
        occupied_fraction=grid.obstacle_ratio, detail=detail
    )


def _ground_raster(state: IngestState) -> tuple[IngestState, StageNote]:
    """The DTM as a :class:`~forestnav.maps.terrain.GroundRaster` over the grid, kept in it."""
    cfg = state.config
    grid: GridMap = state.need("grid")
    ground = state.ground
    if ground is None:
        return state, StageNote(detail="none: ground 'none', z is already height above ground")
    cloud: PointCloud = state.need("cloud")
    w, h = grid.width * grid.resolution, grid.height * grid.resolution
    extent = (grid.origin[0], grid.origin[1], grid.origin[0] + w, grid.origin[1] + h)
    check = state.normalised
    raster = ground_raster(
        ground,
        extent,
        crs=cloud.crs,
        support_m=cfg.ground_window_m,
        normalised=bool(check is not None and check.normalised),
    )
    rows, cols = raster.shape
    finite = raster.elevation[np.isfinite(raster.elevation)]
    span = f", elevation {finite.min():.2f}..{finite.max():.2f}" if len(finite) else ""
    datum = raster.vertical_datum or "unknown vertical datum"
    unit = horizontal_unit(raster.crs)
    detail = (
        f"{cols}x{rows} cells of {raster.resolution:g} {unit} over the grid, "
        f"{100 * raster.coverage:.1f}% with ground (TIN inside the ground's hull, "
        f"{cfg.ground_window_m:g} {unit} beyond it){span} {raster.vertical_unit} ({datum}); "
        f"{_gap_note(raster)}"
    )
    return replace(state, grid=replace(grid, ground=raster)), StageNote(detail=detail)


def _gap_note(raster: Any) -> str:
    """The distribution of the gaps over the cells with ground, for the report."""
    gap = raster.gap[np.isfinite(raster.elevation)] if raster.gap is not None else np.zeros(0)
    known = gap[np.isfinite(gap)]  # NaN: no gap known there (extrapolated cells)
    if known.size == 0:
        return "no gaps"
    p50, p90, top = np.percentile(known, [50.0, 90.0, 100.0])
    note = f"gap to the nearest ground sample {p50:.2f} (median), {p90:.2f} (90%), {top:.2f} (max)"
    if known.size < gap.size:
        note += f", unknown for {gap.size - known.size:,} extrapolated cells"
    return note


#: The stages of :func:`ingest`, in order (see the module docstring).
STAGES: tuple[Stage, ...] = (
    Stage("read", _read),
    Stage("bounds", _bounds, lambda cfg: cfg.bounds is not None),
    Stage("ground", _ground),
    Stage("band", _band),
    Stage("radius outliers", _radius_outliers, lambda cfg: cfg.outlier_radius_m is not None),
    Stage("statistical outliers", _statistical_outliers, lambda cfg: cfg.statistical_k is not None),
    Stage("voxelise", _voxelise),
    Stage("project", _project),
    Stage("rasterise", _rasterise),
    Stage("closing", _closing, lambda cfg: cfg.closing_cells > 0),
    Stage("fill holes", _fill_holes, lambda cfg: cfg.max_hole_m2 > 0),
    Stage("inflate", _inflate),
    Stage("ground raster", _ground_raster),
)


#: What to change when a stage runs out of memory (it names the real cause).
_MEMORY_HINTS = {
    "read": "the cloud is too large for this machine; crop or thin it first",
    "bounds": "the cloud is too large for this machine; crop or thin it first",
    "ground": "crop the cloud with --bounds",
    "band": "narrow --band or crop the cloud with --bounds",
    "radius outliers": "use a smaller --outlier-radius, narrow --band or crop with --bounds",
    "statistical outliers": "use a smaller K in --statistical or crop with --bounds",
    "voxelise": "use a larger --voxel or crop with --bounds",
    "project": "use a larger --voxel or crop with --bounds",
    "rasterise": "use a larger --cell or a smaller --grid",
    "closing": "use a smaller --closing",
    "fill holes": "use a smaller --max-hole or a larger --cell",
    "inflate": "use a smaller --inflate or a larger --cell",
    "ground raster": "use a larger --cell or a smaller --grid",
}


def run_stages(
    state: IngestState, stages: Sequence[Stage] = STAGES
) -> tuple[IngestState, list[StageReport]]:
    """Run the enabled ``stages`` on ``state`` in order, timing each one.

    Returns the final state and one :class:`StageReport` per stage that ran.
    """
    reports: list[StageReport] = []
    for stage in stages:
        if not stage.enabled(state.config):
            continue
        t0 = time.perf_counter()
        try:
            state, note = stage.run(state)
        except MemoryError:
            cause = _MEMORY_HINTS.get(stage.name, "use a smaller cloud or grid")
            raise ResourceLimitError(
                f"out of memory in the ingest stage {stage.name!r}: {cause}, or lower "
                "--max-memory so that the size is refused before it is allocated"
            ) from None
        reports.append(
            StageReport(
                note.name or stage.name,
                time.perf_counter() - t0,
                points_in=note.points_in,
                points_out=note.points_out,
                occupied_fraction=note.occupied_fraction,
                detail=note.detail,
            )
        )
    return state, reports


def ingest(
    source: str | os.PathLike[str] | PointCloud,
    config: IngestConfig | None = None,
    *,
    progress: ProgressCallback | None = None,
) -> IngestResult:
    """Build a flight-height occupancy grid from a point cloud.

    Parameters
    ----------
    source
        A cloud file (LAS/LAZ, PLY, PCD, XYZ/CSV, OctoMap .bt) or a :class:`PointCloud`.
    config
        Pipeline parameters (defaults: :class:`IngestConfig`).
    progress
        Optional ``progress(stage, done, total)`` for progress bars.

    Returns
    -------
    IngestResult
        The grid (origin and resolution in the cloud's frame and CRS), the unknown
        mask, the intermediate products and the stage reports.

    Raises
    ------
    PointCloudError
        Unreadable, empty or non-finite cloud, or a stage that keeps no point.
    InvalidParameterError
        A parameter out of range.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.linspace(0, 2 * np.pi, 60, endpoint=False)
    >>> z = np.repeat(np.linspace(0.0, 3.0, 31), 60)
    >>> trunk = np.column_stack([2 + 0.15 * np.cos(np.tile(t, 31)),
    ...                          2 + 0.15 * np.sin(np.tile(t, 31)), z])
    >>> ground = np.column_stack([np.random.default_rng(0).uniform(0, 4, (2000, 2)),
    ...                           np.zeros(2000)])
    >>> cloud = PointCloud(np.vstack([trunk, ground]))
    >>> r = ingest(cloud, IngestConfig(band_m=(1.0, 1.6), cell_m=0.1))
    >>> [s.name for s in r.report][:4]
    ['input', 'ground', 'band', 'voxelise']
    >>> (col, row), = r.grid.world_to_index([[2.0, 2.0]])  # the trunk's axis
    >>> bool(r.grid.occupancy[row, col])
    True
    """
    cfg = config or IngestConfig()
    state, reports = run_stages(IngestState(cfg, source, progress))
    cloud: PointCloud = state.need("cloud")
    return IngestResult(
        grid=state.need("grid"),
        unknown=state.need("unknown"),
        obstacles=state.need("obstacles"),
        fine=state.need("fine"),
        voxels=state.need("voxels"),
        band_xyz=state.need("band_xyz"),
        ground=state.ground,
        report=reports,
        config=state.config,
        source=cloud.source,
        normalised=state.normalised,
    )


def build_forest_grid(
    cloud_path: str | os.PathLike[str] | PointCloud,
    *,
    band: tuple[float, float] = (1.0, 1.6),
    grid: tuple[int, int] | None = (246, 200),
    voxel_m: float = 0.02,
    voxel_min_points: int = 2,
    outlier_radius_m: float | None = 0.1,
    outlier_min_neighbors: int = 5,
    ground: GroundMethod = "auto",
    closing_cells: int = 1,
    inflate_m: float = 0.0,
    progress: ProgressCallback | None = None,
    **options: Any,
) -> IngestResult:
    """The paper's real-forest map (section 2.4): a TLS plot to a ``246 x 200`` grid.

    The defaults suit a terrestrial scan of a plantation: the trunks at breast
    height (1.0-1.6 m above ground), 2 cm voxels with at least 2 returns, radius
    outlier removal of returns with fewer than 5 neighbours within 10 cm, and a
    closing of 1 cell that seals the gaps of the trunk rings (whose insides are then
    filled, see ``max_hole_m2``).

    Parameters
    ----------
    cloud_path
        The cloud file (or a :class:`PointCloud`).
    band
        Flight band ``(lo, hi)`` in metres above ground.
    grid
        Target shape ``(W, H)`` in cells (``None``: give ``cell_m`` in ``options``).
    voxel_m, voxel_min_points, outlier_radius_m, outlier_min_neighbors, ground, \
closing_cells, inflate_m
        See :class:`IngestConfig`.
    progress
        Optional ``progress(stage, done, total)``.
    options
        Any other :class:`IngestConfig` field.

    Examples
    --------
    >>> from forestnav.fileio import data_path
    >>> r = build_forest_grid(data_path("forest", "treeiso_LPine1_demo.laz"))  # doctest: +SKIP
    >>> r.grid.shape  # doctest: +SKIP
    (200, 246)
    """
    cfg = IngestConfig(
        band_m=band,
        grid_shape=grid,
        voxel_m=voxel_m,
        voxel_min_points=voxel_min_points,
        outlier_radius_m=outlier_radius_m,
        outlier_min_neighbors=outlier_min_neighbors,
        ground=ground,
        closing_cells=closing_cells,
        inflate_m=inflate_m,
        **options,
    )
    return ingest(cloud_path, cfg, progress=progress)


def _map_keys(result: IngestResult, extra: dict[str, Any] | None) -> dict[str, Any]:
    lo, hi = result.config.band_m
    check = result.normalised
    return {
        "source": result.source,
        "height_band_m": [float(lo), float(hi)],
        "ground": "none" if result.ground is None else result.ground.method,
        "height_normalised": bool(check is not None and check.normalised),
        "inflation_m": float(result.config.inflate_m),
        **(extra or {}),
    }


def _check_map_path(path: str | os.PathLike[str]) -> Path:
    p = Path(path)
    if p.suffix.lower() not in {".yaml", ".yml"}:
        raise InvalidParameterError(f"the map must be a ROS .yaml file, got {p.name}")
    return p


def ingest_targets(config: IngestConfig, path: str | os.PathLike[str]) -> list[Path]:
    """The files :func:`save_ingest` may write for ``config`` at ``path``, known before the run.

    The PGM, the raw PGM when ``inflate_m > 0``, the ground raster and its gaps
    (``.ground.asc``, ``.ground.gap.asc``) unless ``ground == "none"``, and the
    YAML. The ground raster's ``.prj`` is written only for a cloud with a CRS,
    which is known after reading it.
    """
    p = _check_map_path(path)
    out = [p.with_suffix(".pgm")]
    if config.inflate_m > 0:
        out.append(p.with_suffix(".raw.pgm"))
    if config.ground != "none":
        out.extend([p.with_suffix(".ground.asc"), p.with_suffix(".ground.gap.asc")])
    out.append(p)
    return out


def stage_ingest(
    result: IngestResult,
    path: str | os.PathLike[str],
    out: OutputSet,
    *,
    extra: dict[str, Any] | None = None,
) -> Path:
    """Stage the files of :func:`save_ingest` in ``out``; the caller commits. Returns the PGM."""
    p = _check_map_path(path)
    keys = _map_keys(result, extra)
    return stage_ros_yaml(result.grid, p, out, unknown=result.unknown, extra=keys)


def save_ingest(
    result: IngestResult, path: str | os.PathLike[str], *, extra: dict[str, Any] | None = None
) -> Path:
    """Write the result's grid as a ROS map_server YAML + PGM pair; returns the PGM path.

    The YAML's ``origin`` and ``resolution`` place the map in the cloud's frame; the
    CRS (when known) is the extra key ``crs``, beside ``source``, ``height_band_m``,
    ``ground``, ``height_normalised`` (the cloud's z were heights above ground,
    detected or declared by ``ground="none"``), ``inflation_m`` and any ``extra``
    keys. Unknown cells are grey (205), which ROS and :func:`forestnav.maps.load_map`
    read as unknown and treat as blocked. With an inflation the obstacles before it
    are ``<stem>.raw.pgm``; with a ground model the ground raster is
    ``<stem>.ground.asc`` (+ ``.prj``) and its gaps ``<stem>.ground.gap.asc``, named
    by the key ``ground_model`` (:mod:`forestnav.maps.terrain`). All files are
    written together or not at all.
    """
    p = _check_map_path(path)
    with OutputSet(ros_yaml_targets(result.grid, p)) as out:
        img = stage_ingest(result, p, out, extra=extra)
        out.commit()
    return img


def format_report(report: list[StageReport]) -> str:
    """The stage reports as a fixed-width text table (one line per stage)."""

    def num(v: int | None) -> str:
        return "-" if v is None else f"{v:,}"

    rows = [("stage", "points in", "points out", "occupied", "time", "detail")]
    for s in report:
        occ = "-" if s.occupied_fraction is None else f"{100 * s.occupied_fraction:.2f}%"
        rows.append(
            (s.name, num(s.points_in), num(s.points_out), occ, f"{s.seconds:.3f} s", s.detail)
        )
    rows.append(("total", "", "", "", f"{sum(s.seconds for s in report):.3f} s", ""))
    widths = [max(len(r[i]) for r in rows) for i in range(5)]
    lines = []
    for r in rows:
        cells = [r[0].ljust(widths[0])] + [r[i].rjust(widths[i]) for i in range(1, 5)]
        lines.append("  ".join([*cells, r[5]]).rstrip())
    return "\n".join(lines)
