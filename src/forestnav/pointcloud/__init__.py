"""Point clouds to flight-height occupancy grids (the paper's section 2.4).

Layout
------
* :mod:`~forestnav.pointcloud.cloud`: the :class:`PointCloud` type.
* :mod:`~forestnav.pointcloud.formats`: one module per file format (LAS/LAZ, PLY,
  PCD, XYZ/CSV, OctoMap ``.bt``) and :func:`read_cloud`, which picks the reader.
* :mod:`~forestnav.pointcloud.ground`: heights above ground (a DTM).
* :mod:`~forestnav.pointcloud.filters`: pass-through and outlier filters.
* :mod:`~forestnav.pointcloud.voxel`: voxelisation.
* :mod:`~forestnav.pointcloud.raster`: voxels to a 2D grid, coverage, morphology.
* :mod:`~forestnav.pointcloud.ingest`: the chain as a list of named stages;
  :func:`ingest` runs it and :func:`build_forest_grid` is the paper's TLS setting.
* :mod:`~forestnav.pointcloud.info`: what a cloud holds and the cell and band it
  suggests (:func:`cloud_info`, ``forestnav info``).
* :mod:`~forestnav.pointcloud.preview`: preview images (imported on demand: it
  needs matplotlib).
"""

from forestnav.pointcloud.cloud import PointCloud
from forestnav.pointcloud.filters import (
    band_mask,
    bounds_mask,
    radius_outlier_mask,
    statistical_outlier_mask,
)
from forestnav.pointcloud.formats import (
    CLOUD_EXTENSIONS,
    octomap_available,
    read_cloud,
    read_las,
    read_octomap,
    read_pcd,
    read_ply,
    read_xyz,
    write_las,
    write_octomap,
    write_pcd,
    write_ply,
    write_xyz,
)
from forestnav.pointcloud.ground import (
    GroundModel,
    estimate_ground,
    ground_from_classified,
    ground_model,
    height_above_ground,
)
from forestnav.pointcloud.info import CloudInfo, cloud_info, suggest_cell
from forestnav.pointcloud.ingest import (
    IngestConfig,
    IngestResult,
    StageReport,
    build_forest_grid,
    format_report,
    ingest,
    save_ingest,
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
    "CLOUD_EXTENSIONS",
    "CloudInfo",
    "GridFrame",
    "GroundModel",
    "IngestConfig",
    "IngestResult",
    "PointCloud",
    "StageReport",
    "VoxelGrid",
    "band_mask",
    "bounds_mask",
    "build_forest_grid",
    "close_obstacles",
    "cloud_info",
    "coverage_mask",
    "estimate_ground",
    "fill_enclosed_holes",
    "fit_frame",
    "format_report",
    "ground_from_classified",
    "ground_model",
    "height_above_ground",
    "ingest",
    "octomap_available",
    "project_voxels",
    "radius_outlier_mask",
    "read_cloud",
    "read_las",
    "read_octomap",
    "read_pcd",
    "read_ply",
    "read_xyz",
    "rerasterize",
    "save_ingest",
    "statistical_outlier_mask",
    "suggest_cell",
    "voxelize",
    "write_las",
    "write_octomap",
    "write_pcd",
    "write_ply",
    "write_xyz",
]
