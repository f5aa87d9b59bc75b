"""JSON forms of forestnav's values: maps, plan results, anything numpy.

The one place where results become JSON: the CLI (``plan --json``), the
experiments, the exporters and any web front end use these functions, so every
consumer sees the same keys.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from enum import Enum
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from forestnav.maps.grid import GridMap
    from forestnav.maps.voxel import VoxelMap
    from forestnav.planning.result import PlanResult

__all__ = ["jsonable", "map_json", "registry_json", "result_json", "voxel_map_json"]


def jsonable(obj: Any) -> Any:
    """Convert ``obj`` to plain JSON types; non-finite floats become ``None``.

    NumPy scalars and arrays, tuples, sets, paths and enums are converted;
    anything else unknown becomes its ``str``.

    Examples
    --------
    >>> jsonable({"a": np.float64(1.5), "b": (1, float("inf")), "c": np.arange(2)})
    {'a': 1.5, 'b': [1, None], 'c': [0, 1]}
    """
    if obj is None or isinstance(obj, bool | str):
        return obj
    if isinstance(obj, Enum):
        return jsonable(obj.value if isinstance(obj.value, int | float | str) else obj.name)
    if isinstance(obj, np.generic):
        return jsonable(obj.item())
    if isinstance(obj, int):
        return int(obj)
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, np.ndarray):
        # whole numeric arrays in one C pass (paths have 10^5 points); the slow
        # element walk only where a NaN or an infinity must become None
        if obj.dtype.kind in "biu" or (obj.dtype.kind == "f" and np.isfinite(obj).all()):
            return obj.tolist()
        return jsonable(obj.tolist())
    if isinstance(obj, Mapping):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple | set | frozenset):
        return [jsonable(v) for v in obj]
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    return str(obj)


def map_json(grid: GridMap) -> dict[str, Any]:
    """The frame of a map: ``width``, ``height``, ``resolution``, ``origin``, ``crs``.

    Examples
    --------
    >>> from forestnav import GridMap
    >>> doc = map_json(GridMap(np.zeros((2, 3), bool), 0.5))
    >>> doc["width"], doc["height"], doc["resolution"], doc["origin"], doc["inflation_m"]
    (3, 2, 0.5, [0.0, 0.0], 0.0)
    """
    return {
        "width": grid.width,
        "height": grid.height,
        "resolution": grid.resolution,
        "origin": list(grid.origin),
        "crs": grid.crs,
        "inflation_m": grid.inflation_m,
    }


def voxel_map_json(vmap: VoxelMap) -> dict[str, Any]:
    """The frame of a voxel map: ``size`` (``[nx, ny, nz]``), ``resolution``, ``origin``.

    Also ``nx``, ``ny``, ``nz``, ``crs``, ``inflation_m``, ``height_band_m`` (the
    heights above ground of the layers' bottom and top faces) and ``z_frame``.

    Examples
    --------
    >>> from forestnav.maps.voxel import VoxelMap
    >>> doc = voxel_map_json(VoxelMap(np.zeros((2, 3, 4), bool), 0.5, (0.0, 0.0, 1.0)))
    >>> doc["size"], doc["origin"], doc["height_band_m"]
    ([4, 3, 2], [0.0, 0.0, 1.0], [1.0, 2.0])
    """
    return {
        "dim": 3,
        "size": [vmap.nx, vmap.ny, vmap.nz],
        "nx": vmap.nx,
        "ny": vmap.ny,
        "nz": vmap.nz,
        "resolution": vmap.resolution,
        "origin": list(vmap.origin),
        "crs": vmap.crs,
        "inflation_m": vmap.inflation_m,
        "height_band_m": list(vmap.band_m),
        "z_frame": vmap.meta.get("z_frame", "height_above_ground"),
    }


def result_json(
    grid: GridMap | VoxelMap, result: PlanResult, metrics: Mapping[str, Any] | None = None
) -> dict[str, Any]:
    """The JSON object of one plan (what ``forestnav plan --json`` prints).

    Keys: ``status`` (lowercase status name), ``planner``, ``params`` (the
    resolved configuration), ``path`` and ``path_world`` (``(N, 2)`` lists),
    ``metrics``, ``map`` (:func:`map_json`, :func:`voxel_map_json` for a voxel
    map, whose paths are ``(N, 3)``), ``flags``, ``stage_times``,
    ``stages`` for pipelines, and ``message`` when the plan failed.
    """
    from forestnav.maps.voxel import VoxelMap

    frame = voxel_map_json(grid) if isinstance(grid, VoxelMap) else map_json(grid)
    doc: dict[str, Any] = {
        "status": result.status.value,
        "planner": result.planner,
        "params": result.params,
        "path": result.path.tolist(),
        "path_world": result.path_world.tolist(),
        "metrics": dict(metrics or {}),
        "map": frame,
        "flags": result.flags,
        "stage_times": result.stats.stage_times,
    }
    if result.stages:
        doc["stages"] = {k: v.tolist() for k, v in result.stages.items()}
    if not result.ok:
        doc["message"] = result.message
    out: dict[str, Any] = jsonable(doc)
    return out


def registry_json(voxel: bool = False) -> dict[str, Any]:
    """The planner registry: per planner its summary and every parameter's metadata.

    ``{name: {"summary", "stochastic", "preset_of", "records_expanded", "parameters":
    {param: {"type", "default", "unit", "min", "max", "min_open", "max_open",
    "choices", "doc"}}}}``;
    with ``voxel`` the planners of voxel maps (:data:`forestnav.registry3d.REGISTRY3D`).
    """
    from forestnav.planning.grid_search import SETUPS
    from forestnav.registry import REGISTRY
    from forestnav.registry3d import REGISTRY3D

    out: dict[str, Any] = {}
    specs: dict[str, Any] = dict(REGISTRY3D if voxel else REGISTRY)
    for name, spec in specs.items():
        out[name] = {
            "summary": spec.summary,
            "stochastic": spec.stochastic,
            "preset_of": spec.preset_of,
            # its search can record the cells it expands (grid_search.expanded_cells)
            "records_expanded": not voxel and spec.func in SETUPS,
            "parameters": {
                p.name: {
                    "type": p.type,
                    "default": p.default,
                    "unit": p.unit,
                    "min": p.min,
                    "max": p.max,
                    "min_open": p.min_open,
                    "max_open": p.max_open,
                    "choices": None if p.choices is None else list(p.choices),
                    "doc": p.doc,
                }
                for p in spec.parameters()
            },
        }
    doc: dict[str, Any] = jsonable(out)
    return doc
