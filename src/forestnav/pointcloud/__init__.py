"""Point clouds to flight-height occupancy grids (the paper's section 2.4).

Read LAS/LAZ, PLY, PCD and XYZ/CSV clouds (:mod:`~forestnav.pointcloud.io`), give
every point a height above ground (:mod:`~forestnav.pointcloud.ground`), filter
(:mod:`~forestnav.pointcloud.filters`), voxelise (:mod:`~forestnav.pointcloud.voxel`)
and rasterise (:mod:`~forestnav.pointcloud.raster`); :func:`ingest` runs the chain
and :func:`build_forest_grid` is the paper's TLS setting. Previews are drawn by
:mod:`forestnav.pointcloud.preview` (imported on demand: it needs matplotlib).
"""

from forestnav.pointcloud.filters import (
    band_mask,
    bounds_mask,
    radius_outlier_mask,
    statistical_outlier_mask,
)
from forestnav.pointcloud.ground import (
    GroundModel,
    estimate_ground,
    ground_from_classified,
    ground_model,
    height_above_ground,
)
from forestnav.pointcloud.io import (
    CLOUD_EXTENSIONS,
    PointCloud,
    read_cloud,
    read_las,
    read_pcd,
    read_ply,
    read_xyz,
    write_las,
    write_pcd,
    write_ply,
    write_xyz,
)
from forestnav.pointcloud.pipeline import (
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
from forestnav.pointcloud.voxel import (
    VoxelGrid,
    octomap_available,
    read_octomap,
    voxelize,
    write_octomap,
)

__all__ = [
    "CLOUD_EXTENSIONS",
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
    "voxelize",
    "write_las",
    "write_octomap",
    "write_pcd",
    "write_ply",
    "write_xyz",
]
