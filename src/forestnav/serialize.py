"""JSON forms of forestnav's values: maps, plan results, anything numpy.

The one place where results become JSON: the CLI (``plan --json``), the
experiments, the exporters and any web front end use these functions, so every
consumer sees the same keys.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from forestnav.config import ParamInfo
from forestnav.fileio import jsonable
from forestnav.maps.grid import GridMap
from forestnav.maps.voxel import VoxelMap
from forestnav.planning.grid_search import SETUPS
from forestnav.planning.result import PlanResult
from forestnav.registry import RECOMMENDED, REGISTRY, planner_names

__all__ = ["map_json", "param_json", "registry_json", "result_json", "voxel_map_json"]


def map_json(grid: GridMap) -> dict[str, Any]:
    """The frame of a map: ``width``, ``height``, ``resolution``, ``origin``, ``crs``.

    Examples
    --------
    >>> import numpy as np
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
    >>> import numpy as np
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


def param_json(p: ParamInfo) -> dict[str, Any]:
    """One parameter for a front end: type, default, unit, range, choices and doc."""
    return {
        "type": p.type,
        "default": jsonable(p.default),
        "unit": p.unit,
        "min": p.min,
        "max": p.max,
        "min_open": p.min_open,
        "max_open": p.max_open,
        "choices": None if p.choices is None else list(p.choices),
        "doc": p.doc,
    }


def registry_json(voxel: bool = False) -> dict[str, Any]:
    """The planner registry: per planner its summary and every parameter's metadata.

    ``{name: {"summary", "stochastic", "preset_of", "recommended", "records_expanded", "parameters":
    {param: {"type", "default", "unit", "min", "max", "min_open", "max_open",
    "choices", "doc"}}}}``;
    with ``voxel`` the planners of voxel maps, on them.
    """
    kind = "voxel" if voxel else "grid"
    out: dict[str, Any] = {}
    for name in planner_names(kind):
        spec = REGISTRY[name]
        on = spec.on(kind)
        out[name] = {
            "summary": on.summary,
            "stochastic": spec.stochastic,
            "preset_of": spec.preset_of,
            "recommended": name == RECOMMENDED,
            # its search can record the cells it expands (grid_search.expanded_cells)
            "records_expanded": on.func in SETUPS,
            "parameters": {p.name: param_json(p) for p in spec.parameters(kind)},
        }
    doc: dict[str, Any] = jsonable(out)
    return doc
