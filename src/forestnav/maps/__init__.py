"""Grid maps: the :class:`GridMap` type, readers and writers, and generators."""

from forestnav.maps.generate import RandomMap, forest_map, random_map
from forestnav.maps.grid import GridMap, disk
from forestnav.maps.io import (
    Scenario,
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

__all__ = [
    "GridMap",
    "RandomMap",
    "Scenario",
    "disk",
    "forest_map",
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
