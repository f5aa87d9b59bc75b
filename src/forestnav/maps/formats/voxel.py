"""Voxel maps on disk: a YAML file beside a compressed ``.npz`` of its arrays.

Written by ``forestnav ingest --3d`` (:func:`save_voxel_map`) and read by
:func:`read_voxel_yaml` (``forestnav.maps.load_map`` tells a voxel YAML by its
``voxels`` key, :func:`is_voxel_yaml`). The YAML holds ``format``
(``forestnav-voxels``), ``version``, ``voxels`` (the archive beside it),
``resolution``, ``origin``, ``size`` ``[nx, ny, nz]``, ``z_frame``,
``height_band_m``, ``crs``, ``inflation_m`` and ``inflation_rule``, and
``ground_model``; the archive the boolean arrays ``occupancy``, ``obstacles``
(before the inflation) and ``unknown``, each checked against ``size`` before it
is decompressed.
"""

from __future__ import annotations

import math
import os
import zipfile
import zlib
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import NDArray

from forestnav.errors import ForestnavError, InvalidParameterError, MapFormatError
from forestnav.fileio import OutputSet
from forestnav.limits import check_allocation, format_bytes
from forestnav.maps.formats._read import (
    _YAML_MAX_BYTES,
    _beside,
    _number,
    _open_regular,
    _read_bytes,
    _short,
    parse_yaml,
)
from forestnav.maps.formats.npy import _npy_header
from forestnav.maps.terrain import (
    ground_files,
    ground_from_yaml,
    stage_ground,
)
from forestnav.maps.voxel import MAP_BYTES_PER_VOXEL, VOXEL_FORMAT, Z_ABOVE_GROUND, VoxelMap

__all__ = [
    "is_voxel_yaml",
    "read_voxel_yaml",
    "save_voxel_map",
    "stage_voxel_map",
    "voxel_map_targets",
]


# ========================================================================= files
_ARRAYS = ("occupancy", "obstacles", "unknown")


def voxel_map_targets(vmap: VoxelMap, path: str | os.PathLike[str]) -> list[Path]:
    """Every file :func:`save_voxel_map` writes for ``vmap`` at ``path`` (the YAML last)."""

    yml = _check_yaml_path(path)
    out = [yml.with_suffix(".npz")]
    if vmap.ground is not None:
        out.extend(ground_files(vmap.ground, yml))
    out.append(yml)
    return out


def _check_yaml_path(path: str | os.PathLike[str]) -> Path:
    p = Path(path)
    if p.suffix.lower() not in {".yaml", ".yml"}:
        raise InvalidParameterError(f"a voxel map is written as a .yaml file, got {p.name}")
    return p


def stage_voxel_map(
    vmap: VoxelMap,
    path: str | os.PathLike[str],
    out: OutputSet,
    *,
    extra: dict[str, Any] | None = None,
) -> Path:
    """Stage the files of :func:`save_voxel_map` in ``out`` (committed by the caller).

    Returns the ``.npz`` path.
    """

    yml = _check_yaml_path(path)
    npz = yml.with_suffix(".npz")
    unknown = vmap.meta.get("unknown")
    doc: dict[str, Any] = {
        "format": VOXEL_FORMAT,
        "version": 1,
        "voxels": npz.name,
        "layout": "occupancy[z, y, x]: x column, y row from the top (north), z layer from "
        "the bottom; True = blocked",
        "resolution": float(vmap.resolution),
        "origin": [float(v) for v in vmap.origin],
        "size": [vmap.nx, vmap.ny, vmap.nz],
        "z_frame": str(vmap.meta.get("z_frame", Z_ABOVE_GROUND)),
    }
    band = vmap.meta.get("height_band_m")
    if band is not None:
        doc["height_band_m"] = [float(band[0]), float(band[1])]
    if vmap.crs:
        doc["crs"] = vmap.crs
    if vmap.inflation_m > 0:
        doc["inflation_m"] = float(vmap.inflation_m)
        doc["inflation_rule"] = "cells"  # the margin keeps whole voxels clear
    if extra:
        doc.update(extra)
    arrays: dict[str, NDArray[np.bool_]] = {"occupancy": vmap.occupancy}
    if vmap.obstacles is not None:
        arrays["obstacles"] = vmap.obstacles
    if unknown is not None:
        arrays["unknown"] = np.asarray(unknown, dtype=bool)
    with out.open(npz) as fh:
        np.savez_compressed(fh, **arrays)  # type: ignore[arg-type]
    if vmap.ground is not None:
        doc["ground_model"] = stage_ground(vmap.ground, yml, out)
    with out.open(yml, "w") as fh:
        yaml.safe_dump(doc, fh, sort_keys=False)
    return npz


def save_voxel_map(
    vmap: VoxelMap, path: str | os.PathLike[str], *, extra: dict[str, Any] | None = None
) -> Path:
    """Write a voxel map as a YAML + ``.npz`` pair (+ the ground raster); returns the ``.npz``.

    All files are written together or not at all (:func:`voxel_map_targets` lists them).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> occ = np.zeros((2, 3, 4), bool); occ[1, 0, 3] = True
    >>> _ = save_voxel_map(VoxelMap(occ, 0.5, (1.0, 2.0, 0.5)), d / "v.yaml")
    >>> vm = read_voxel_yaml(d / "v.yaml")
    >>> vm.shape, vm.origin, bool(vm.occupancy[1, 0, 3]), int(vm.occupancy.sum())
    ((2, 3, 4), (1.0, 2.0, 0.5), True, 1)
    """
    with OutputSet(voxel_map_targets(vmap, path)) as out:
        npz = stage_voxel_map(vmap, path, out, extra=extra)
        out.commit()
    return npz


def _load_yaml(p: Path) -> dict[str, Any]:

    raw = _read_bytes(p, what="voxel map YAML")
    if len(raw) > _YAML_MAX_BYTES:
        raise MapFormatError(f"{p}: a map YAML larger than 1 MiB is not a map description")
    doc = parse_yaml(raw, p)
    if not isinstance(doc, dict):
        raise MapFormatError(f"{p}: a map YAML is a mapping of keys, got a {type(doc).__name__}")
    return doc


def is_voxel_yaml(path: str | os.PathLike[str]) -> bool:
    """True when ``path`` is a YAML file that describes a voxel map (it has a ``voxels`` key).

    Unreadable or malformed files are not voxel maps here; their reader says why.
    """
    p = Path(path)
    if p.suffix.lower() not in {".yaml", ".yml"}:
        return False
    try:
        doc = _load_yaml(p)
    except MapFormatError:
        return False
    return "voxels" in doc or doc.get("format") == VOXEL_FORMAT


def _triple(doc: dict[str, Any], key: str, p: Path, *, integer: bool = False) -> tuple[Any, ...]:

    v = doc.get(key)
    if not isinstance(v, list | tuple) or len(v) != 3:
        raise MapFormatError(f"{p}: '{key}' must be a list of three numbers, got {_short(v)}")
    vals = tuple(_number(x, f"'{key}'", p) for x in v)
    if integer:
        if not all(float(x).is_integer() and 1 <= x <= 2**31 for x in vals):
            raise MapFormatError(
                f"{p}: '{key}' must be three positive integers nx, ny, nz, got {_short(v)}"
            )
        return tuple(int(x) for x in vals)
    if max(abs(x) for x in vals) > 1e9:
        raise MapFormatError(f"{p}: '{key}' must lie within +-1e9 m, got {_short(v)}")
    return vals


def read_voxel_yaml(path: str | os.PathLike[str]) -> VoxelMap:
    """Read a voxel map YAML and the ``.npz`` it names (see the module docstring).

    The YAML is checked first (resolution, origin, size, the archive's name); then
    each array's ``.npy`` header inside the archive must declare a boolean array of
    exactly ``size`` (``(nz, ny, nx)`` in the file), and the whole map must fit in
    the memory limit, before any voxel is decompressed. Every problem is one
    :class:`~forestnav.errors.MapFormatError` line naming the file.
    """

    p = Path(path)
    doc = _load_yaml(p)
    if "voxels" not in doc:
        raise MapFormatError(f"{p}: a voxel map YAML needs a 'voxels' key naming its .npz")
    fmt = doc.get("format", VOXEL_FORMAT)
    if fmt != VOXEL_FORMAT:
        raise MapFormatError(f"{p}: 'format' must be {VOXEL_FORMAT}, got {_short(fmt)}")
    if "resolution" not in doc:
        raise MapFormatError(f"{p}: a voxel map YAML is missing the required key 'resolution'")
    res = _number(doc["resolution"], "'resolution'", p)
    if not 1e-9 <= res <= 1e9:
        raise MapFormatError(f"{p}: 'resolution' must be between 1e-09 and 1e9 metres, got {res:g}")
    origin = _triple(doc, "origin", p)
    nx, ny, nz = _triple(doc, "size", p, integer=True)
    if res * max(nx, ny, nz) > 1e9:
        raise MapFormatError(f"{p}: the map spans more than 1e9 m; check 'resolution' and 'size'")
    name = doc["voxels"]
    if not isinstance(name, str) or not name.strip() or "\x00" in name:
        raise MapFormatError(f"{p}: 'voxels' must name the .npz archive, got {_short(name)}")
    crs = doc.get("crs")
    if crs is not None and not isinstance(crs, str):
        raise MapFormatError(f"{p}: 'crs' must be a string such as EPSG:32617, got {_short(crs)}")
    inflation = _number(doc.get("inflation_m", 0.0), "'inflation_m'", p)
    if inflation < 0:
        raise MapFormatError(f"{p}: 'inflation_m' must be >= 0 metres, got {inflation:g}")
    band = doc.get("height_band_m")
    if band is not None:
        if not isinstance(band, list | tuple) or len(band) != 2:
            raise MapFormatError(f"{p}: 'height_band_m' must be [lo, hi], got {_short(band)}")
        band = tuple(_number(v, "'height_band_m'", p) for v in band)
    z_frame = str(doc.get("z_frame", Z_ABOVE_GROUND))
    check_allocation(
        float(nx) * ny * nz * (MAP_BYTES_PER_VOXEL + 1.0),
        f"the {nx}x{ny}x{nz} voxels of {p.name}",
        hint="use a coarser voxel map",
    )
    archive = _beside(p, name, "voxels")
    arrays = _read_npz(archive, (nz, ny, nx))
    if "occupancy" not in arrays:
        raise MapFormatError(f"{archive}: the archive has no 'occupancy' array")
    occ = arrays["occupancy"]
    unknown = arrays.get("unknown")
    raw = arrays.get("obstacles")
    if unknown is not None:
        occ = occ | unknown
    if raw is not None:
        raw = raw & occ
        if inflation == 0:
            raw = None  # without inflation the occupancy is the raw map
    elif inflation > 0 and doc.get("inflation_rule") != "cells":
        # grown from voxel centres by an earlier version: a free voxel's points keep
        # only inflation_m - sqrt(3) * resolution from the obstacles' points
        inflation = max(0.0, inflation - math.sqrt(3.0) * res)
    ground = None
    if doc.get("ground_model") is not None:
        ground = ground_from_yaml(doc["ground_model"], p, crs)
    meta: dict[str, Any] = {"source": str(p), "format": "voxels", "yaml": doc, "z_frame": z_frame}
    if unknown is not None:
        meta["unknown"] = unknown
    if band is not None:
        meta["height_band_m"] = band
    return VoxelMap(
        occ,
        res,
        (origin[0], origin[1], origin[2]),
        crs,
        meta,
        inflation_m=inflation,
        obstacles=raw,
        ground=ground,
    )


def _read_npz(p: Path, shape: tuple[int, int, int]) -> dict[str, NDArray[np.bool_]]:
    """The boolean arrays of a voxel ``.npz``, each checked against ``shape`` before reading."""

    fd, _ = _open_regular(p, "voxel archive")
    os.close(fd)
    n = shape[0] * shape[1] * shape[2]
    out: dict[str, NDArray[np.bool_]] = {}
    try:
        with zipfile.ZipFile(p) as zf:
            infos = zf.infolist()
            if len(infos) > len(_ARRAYS):
                raise MapFormatError(
                    f"{p}: a voxel archive holds at most {', '.join(_ARRAYS)}; it has "
                    f"{len(infos)} members"
                )
            for info in infos:
                key = info.filename.removesuffix(".npy")
                if key not in _ARRAYS or key in out:
                    raise MapFormatError(
                        f"{p}: unexpected member {_short(info.filename)} (the archive holds "
                        f"{', '.join(a + '.npy' for a in _ARRAYS)})"
                    )
                with zf.open(info) as fh:
                    out[key] = _read_member(p, key, fh, shape, n)
    except ForestnavError:  # our own checks of the members (a ValueError too)
        raise
    except zipfile.BadZipFile as exc:
        raise MapFormatError(f"{p}: not a valid .npz archive ({_first(exc)})") from None
    except (OSError, EOFError, zipfile.LargeZipFile) as exc:
        raise MapFormatError(f"{p}: cannot read the archive ({_first(exc)})") from None
    except (zlib.error, NotImplementedError, RuntimeError, ValueError) as exc:
        # a damaged member: its deflate stream, its compression method or flags
        # (encrypted, patched, a zip version from the future), its name
        raise MapFormatError(
            f"{p}: the archive is damaged ({_first(exc)}); write the voxel map again "
            "(forestnav ingest --3d)"
        ) from None
    return out


def _first(exc: BaseException) -> str:
    """The first line of an exception's message, bounded (a zip member name can be long)."""
    text = str(exc).splitlines()
    return _short(text[0]) if text else type(exc).__name__


def _read_member(
    p: Path, key: str, fh: Any, shape: tuple[int, int, int], n: int
) -> NDArray[np.bool_]:

    head = fh.read(128)
    while len(head) < 65536 and b"\n" not in head[10:]:
        more = fh.read(1024)
        if not more:
            break
        head += more
    got, fortran, dtype, offset = _npy_header(p, head)
    if dtype != np.dtype(bool):
        raise MapFormatError(f"{p}: '{key}' must be a boolean array, got dtype {dtype}")
    if got != shape:
        raise MapFormatError(
            f"{p}: '{key}' has shape {got}, but the YAML's size says {shape} (nz, ny, nx)"
        )
    body = head[offset:] + fh.read(n - (len(head) - offset))
    if len(body) < n:
        raise MapFormatError(
            f"{p}: '{key}' holds {format_bytes(len(body))} of its {format_bytes(n)}; truncated"
        )
    arr = np.frombuffer(body[:n], np.uint8).reshape(shape, order="F" if fortran else "C")
    return np.ascontiguousarray(arr != 0)  # any non-zero byte is True (never a bool above 1)
