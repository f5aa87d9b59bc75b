"""Grid maps: the :class:`GridMap` type, the ground under it, readers and writers, generators."""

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

__all__ = [
    "GridMap",
    "GroundRaster",
    "RandomMap",
    "Scenario",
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
    "save_image",
    "save_map",
    "save_movingai",
    "save_npy",
    "save_ros_yaml",
]
