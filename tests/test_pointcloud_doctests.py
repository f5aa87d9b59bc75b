"""The docstring examples of the point-cloud package and the terrain module run."""

from __future__ import annotations

import doctest
import importlib

import pytest

MODULES = [
    "forestnav.maps.terrain",
    "forestnav.pointcloud.cloud",
    "forestnav.pointcloud.filters",
    "forestnav.pointcloud.formats",
    "forestnav.pointcloud.formats.las",
    "forestnav.pointcloud.formats.octomap",
    "forestnav.pointcloud.formats.pcd",
    "forestnav.pointcloud.formats.ply",
    "forestnav.pointcloud.formats.xyz",
    "forestnav.pointcloud.ground",
    "forestnav.pointcloud.ingest",
    "forestnav.pointcloud.raster",
    "forestnav.pointcloud.voxel",
]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples_run(name: str) -> None:
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0, f"{result.failed} docstring example(s) of {name} failed"
