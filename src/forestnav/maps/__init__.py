"""Maps: the :class:`GridMap` type and the 3D :class:`VoxelMap`, the ground under them,
readers and writers, generators."""

from forestnav.maps.formats.octomap import read_voxel_octomap
from forestnav.maps.formats.voxel import read_voxel_yaml, save_voxel_map, stage_voxel_map
from forestnav.maps.generate import RandomMap, forest_map, random_map
from forestnav.maps.grid import GridMap, disk
from forestnav.maps.io import (
    Scenario,
    load_grid,
    load_map,
    read_image,
    read_movingai,
    read_npy,
    read_ros_yaml,
    read_scen,
    save_image,
    save_map,
    save_movingai,
    save_npy,
    save_ros_yaml,
)
from forestnav.maps.terrain import GroundRaster
from forestnav.maps.voxel import VoxelMap

__all__ = [
    "GridMap",
    "GroundRaster",
    "RandomMap",
    "Scenario",
    "VoxelMap",
    "disk",
    "forest_map",
    "load_grid",
    "load_map",
    "random_map",
    "read_image",
    "read_movingai",
    "read_npy",
    "read_ros_yaml",
    "read_scen",
    "read_voxel_octomap",
    "read_voxel_yaml",
    "save_image",
    "save_map",
    "save_movingai",
    "save_npy",
    "save_ros_yaml",
    "save_voxel_map",
    "stage_voxel_map",
]
