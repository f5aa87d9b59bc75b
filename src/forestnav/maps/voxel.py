"""The 3D map of forestnav: :class:`VoxelMap`, and its files (a YAML beside an ``.npz``).

Frames
------
*Voxel coordinates* ``(x, y, z)``: ``x`` is the column, ``y`` the row counted
from the top (north), as in :class:`~forestnav.maps.grid.GridMap`, and ``z`` the
layer counted from the bottom. ``occupancy`` is indexed ``[z, y, x]``. Voxel
``(x, y, z)`` covers ``[x - 0.5, x + 0.5] x [y - 0.5, y + 0.5] x [z - 0.5, z +
0.5]``, so the continuous point ``(3.0, 4.0, 1.0)`` is the centre of column 3,
row 4, layer 1. Voxels are cubes of ``resolution`` metres.

*World coordinates* ``(X, Y, Z)`` in metres: ``origin`` is the world position of
the outer corner of column 0, the bottom row (``ny - 1``) and layer 0; ``Z`` is a
height above ground (the map is built from a terrain-normalised cloud, so a
layer is a band of heights above ground, not of elevations)::

    X = origin_x + (x + 0.5) * resolution
    Y = origin_y + (ny - 0.5 - y) * resolution
    Z = origin_z + (z + 0.5) * resolution

:meth:`VoxelMap.voxel_to_world` and :meth:`VoxelMap.world_to_voxel` are the only
conversions between the two frames. The x/y frame is the 2D grid's, so
:meth:`VoxelMap.layer` (one layer) and :meth:`VoxelMap.project` (a band of layers)
are :class:`GridMap` s on the same cells.

Files
-----
A voxel map is a YAML file (``format: forestnav-voxels``) whose keys describe an
``.npz`` archive beside it: ``voxels`` (the archive's name), ``resolution``,
``origin`` ``[X, Y, Z]``, ``size`` ``[nx, ny, nz]``, ``crs``, ``height_band_m``,
``z_frame`` (``height_above_ground``), ``inflation_m`` and ``ground_model`` (the
ESRI ASCII ground raster of :mod:`forestnav.maps.terrain`, as the 2D maps have it).
The archive holds boolean ``(nz, ny, nx)`` arrays: ``occupancy`` (blocked:
occupied, unknown or inflated), and when known ``obstacles`` (blocked before
inflation) and ``unknown``. ``.npz`` was chosen over OctoMap ``.bt`` because a
``.bt`` tree cannot hold the three masks, the frame or the ground model, and over
one ``.npy`` for the same reason; numpy reads it as it is, and the ``.bt`` export
stays available (``forestnav ingest --octomap``). :func:`read_voxel_octomap` reads
a bare OctoMap as a voxel map too.
"""

from __future__ import annotations

import math
import os
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import yaml
from numpy.typing import ArrayLike, NDArray

from forestnav.errors import InvalidParameterError, MapFormatError
from forestnav.fileio import OutputSet
from forestnav.limits import check_allocation, format_bytes
from forestnav.maps.grid import GridMap
from forestnav.maps.morphology import grow

if TYPE_CHECKING:
    from forestnav.maps.terrain import GroundRaster

__all__ = [
    "VOXEL_FORMAT",
    "VoxelMap",
    "is_voxel_yaml",
    "read_voxel_octomap",
    "read_voxel_yaml",
    "save_voxel_map",
    "stage_voxel_map",
    "voxel_map_targets",
]

#: the ``format`` key of a voxel map YAML
VOXEL_FORMAT = "forestnav-voxels"
#: z frame of a map built from a terrain-normalised cloud
Z_ABOVE_GROUND = "height_above_ground"

#: bytes per voxel of a map in memory: occupancy, raw obstacles, unknown (one byte each)
MAP_BYTES_PER_VOXEL = 3.0


@dataclass(frozen=True, eq=False)
class VoxelMap:
    """A 3D occupancy map of cubic voxels.

    Parameters
    ----------
    occupancy
        Boolean array of shape ``(nz, ny, nx)`` indexed ``[z, y, x]``; ``True`` is
        blocked (occupied or unknown); row 0 is the top (north) row, layer 0 the
        bottom. Stored as a read-only copy.
    resolution
        Voxel edge in metres (> 0).
    origin
        World ``(X, Y, Z)`` in metres of the outer corner of column 0, the bottom
        row and layer 0 (``Z``: height above ground of the band's bottom).
    crs
        Optional coordinate reference system of ``X, Y``.
    meta
        Reader notes (``source``, ``unknown`` mask, ``height_band_m``, ``z_frame``);
        not compared.
    inflation_m
        The margin, in metres, by which ``occupancy`` already grows the obstacles.
    obstacles
        The blocked voxels before that inflation (occupied or unknown), when
        known; clearances are measured to these. ``None`` means ``occupancy``.
    ground
        The ground elevation under the map (a
        :class:`~forestnav.maps.terrain.GroundRaster` in the x/y frame), or ``None``.

    Examples
    --------
    >>> vm = VoxelMap(np.zeros((2, 3, 4), bool), resolution=0.5, origin=(10.0, 20.0, 1.0))
    >>> vm.shape, (vm.nx, vm.ny, vm.nz)
    ((2, 3, 4), (4, 3, 2))
    >>> vm.voxel_to_world([[0, 2, 0]]).tolist()
    [[10.25, 20.25, 1.25]]
    >>> vm.world_to_voxel([[10.25, 20.25, 1.25]]).tolist()
    [[0.0, 2.0, 0.0]]
    """

    occupancy: NDArray[np.bool_]
    resolution: float = 1.0
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
    crs: str | None = None
    meta: dict[str, Any] = field(default_factory=dict, compare=False)
    inflation_m: float = 0.0
    obstacles: NDArray[np.bool_] | None = None
    ground: GroundRaster | None = None

    dim = 3

    def __post_init__(self) -> None:
        occ = np.asarray(self.occupancy)
        if occ.ndim != 3 or min(occ.shape) < 1:
            raise MapFormatError(
                f"voxel occupancy must be a non-empty 3D array (nz, ny, nx), got shape {occ.shape}"
            )
        occ = np.array(occ, dtype=bool, copy=True, order="C")
        occ.setflags(write=False)
        res = float(self.resolution)
        if not math.isfinite(res) or res <= 0:
            raise MapFormatError(f"resolution must be a positive number of metres, got {res}")
        try:
            o = tuple(float(v) for v in self.origin)
        except (TypeError, ValueError):
            raise MapFormatError(
                f"origin must be three numbers X, Y, Z, got {self.origin}"
            ) from None
        if len(o) != 3 or not all(math.isfinite(v) for v in o):
            raise MapFormatError(f"origin must be three finite numbers X, Y, Z, got {self.origin}")
        infl = float(self.inflation_m)
        if not math.isfinite(infl) or infl < 0:
            raise MapFormatError(f"inflation_m must be a finite number >= 0, got {infl}")
        raw = None
        if self.obstacles is not None:
            raw = np.array(self.obstacles, dtype=bool, copy=True, order="C")
            if raw.shape != occ.shape:
                raise MapFormatError(
                    f"obstacles shape {raw.shape} differs from occupancy shape {occ.shape}"
                )
            if (raw & ~occ).any():
                raise MapFormatError("obstacles must be blocked in the occupancy too")
            raw.setflags(write=False)
        object.__setattr__(self, "occupancy", occ)
        object.__setattr__(self, "resolution", res)
        object.__setattr__(self, "origin", (o[0], o[1], o[2]))
        object.__setattr__(self, "inflation_m", infl)
        object.__setattr__(self, "obstacles", raw)

    # ------------------------------------------------------------------ shape
    @property
    def nx(self) -> int:
        """Columns."""
        return int(self.occupancy.shape[2])

    @property
    def ny(self) -> int:
        """Rows."""
        return int(self.occupancy.shape[1])

    @property
    def nz(self) -> int:
        """Layers."""
        return int(self.occupancy.shape[0])

    @property
    def shape(self) -> tuple[int, int, int]:
        """``(nz, ny, nx)``, the shape of :attr:`occupancy`."""
        return (self.nz, self.ny, self.nx)

    @property
    def size(self) -> tuple[int, int, int]:
        """``(nx, ny, nz)``: the extent in voxels along x, y and z."""
        return (self.nx, self.ny, self.nz)

    @property
    def obstacle_ratio(self) -> float:
        """Fraction of blocked voxels."""
        return float(self.occupancy.mean())

    @property
    def raw_occupancy(self) -> NDArray[np.bool_]:
        """The blocked voxels before any inflation (:attr:`obstacles`, else :attr:`occupancy`)."""
        return self.occupancy if self.obstacles is None else self.obstacles

    @property
    def band_m(self) -> tuple[float, float]:
        """Heights (metres above ground) of the bottom and top faces of the layers."""
        oz = self.origin[2]
        return (oz, oz + self.nz * self.resolution)

    def in_bounds(self, x: float, y: float, z: float) -> bool:
        """True when the continuous voxel point ``(x, y, z)`` lies inside the map."""
        return bool(
            -0.5 <= x <= self.nx - 0.5 and -0.5 <= y <= self.ny - 0.5 and -0.5 <= z <= self.nz - 0.5
        )

    def is_free(self, x: int, y: int, z: int) -> bool:
        """True when voxel ``(x, y, z)`` is inside the map and not blocked."""
        return (
            0 <= x < self.nx
            and 0 <= y < self.ny
            and 0 <= z < self.nz
            and not bool(self.occupancy[z, y, x])
        )

    def layer_heights(self) -> NDArray[np.float64]:
        """Height above ground (metres) of the centre of every layer, ``(nz,)``."""
        return np.asarray(
            self.origin[2] + (np.arange(self.nz) + 0.5) * self.resolution, dtype=np.float64
        )

    def layer_of(self, height_m: float) -> int:
        """The layer that holds ``height_m`` metres above ground (the upper one on a boundary)."""
        z = math.floor((float(height_m) - self.origin[2]) / self.resolution)
        if not 0 <= z < self.nz:
            lo, hi = self.band_m
            raise InvalidParameterError(
                f"height {height_m:g} m lies outside the map's layers ({lo:g} to {hi:g} m)"
            )
        return int(z)

    # ------------------------------------------------------------ conversions
    def voxel_to_world(self, voxels: ArrayLike) -> NDArray[np.float64]:
        """Convert ``(N, 3)`` voxel points ``(x, y, z)`` to world metres ``(X, Y, Z)``."""
        c = np.asarray(voxels, dtype=np.float64).reshape(-1, 3)
        r = self.resolution
        out = np.empty_like(c)
        out[:, 0] = self.origin[0] + (c[:, 0] + 0.5) * r
        out[:, 1] = self.origin[1] + (self.ny - 0.5 - c[:, 1]) * r
        out[:, 2] = self.origin[2] + (c[:, 2] + 0.5) * r
        return out

    def world_to_voxel(self, world: ArrayLike) -> NDArray[np.float64]:
        """Convert ``(N, 3)`` world metres ``(X, Y, Z)`` to continuous voxel points."""
        w = np.asarray(world, dtype=np.float64).reshape(-1, 3)
        r = self.resolution
        out = np.empty_like(w)
        out[:, 0] = (w[:, 0] - self.origin[0]) / r - 0.5
        out[:, 1] = self.ny - 0.5 - (w[:, 1] - self.origin[1]) / r
        out[:, 2] = (w[:, 2] - self.origin[2]) / r - 0.5
        return out

    def world_to_index(self, world: ArrayLike) -> NDArray[np.int64]:
        """Convert world metres to integer voxel indices ``(x, y, z)`` (nearest voxel)."""
        return np.floor(self.world_to_voxel(world) + 0.5).astype(np.int64)

    # ---------------------------------------------------------- derived maps
    def with_occupancy(self, occupancy: ArrayLike) -> VoxelMap:
        """A map with the same frame and ground and a new occupancy (no inflation recorded)."""
        occ = np.asarray(occupancy, dtype=bool)
        if occ.shape != self.shape:
            raise MapFormatError(f"occupancy shape {occ.shape} != map shape {self.shape}")
        return VoxelMap(
            occ, self.resolution, self.origin, self.crs, dict(self.meta), ground=self.ground
        )

    def inflate(self, radius_m: float) -> VoxelMap:
        """A new map whose obstacles are grown by the margin ``radius_m`` metres.

        A free voxel becomes blocked when its cube comes closer than ``radius_m``
        to the cube of a blocked voxel (:func:`~forestnav.maps.morphology.grow`);
        the new map records the margin and keeps the voxels blocked before it in
        :attr:`obstacles`.

        Examples
        --------
        >>> occ = np.zeros((5, 5, 5), bool); occ[2, 2, 2] = True
        >>> vm = VoxelMap(occ).inflate(1.0)
        >>> int(vm.occupancy.sum()), vm.inflation_m, int(vm.raw_occupancy.sum())
        (27, 1.0, 1)
        """
        r = float(radius_m)
        if not math.isfinite(r) or r < 0:
            raise InvalidParameterError(f"inflation radius must be >= 0 metres, got {radius_m}")
        if r == 0:
            return self
        grown = grow(self.occupancy, r / self.resolution)
        return VoxelMap(
            grown,
            self.resolution,
            self.origin,
            self.crs,
            dict(self.meta),
            inflation_m=self.inflation_m + r,
            obstacles=self.raw_occupancy,
            ground=self.ground,
        )

    def layer(self, z: int) -> GridMap:
        """Layer ``z`` as a 2D :class:`GridMap` on the same x/y cells (raw obstacles kept)."""
        return self.project(z, z)

    def project(self, z0: int, z1: int) -> GridMap:
        """Layers ``z0..z1`` (inclusive) projected onto the ground plane: a cell is blocked
        when any voxel of its column in the band is (the paper's 2D map of a height band)."""
        if not 0 <= z0 <= z1 < self.nz:
            raise InvalidParameterError(
                f"layers {z0}..{z1} are not a band of the map's 0..{self.nz - 1}"
            )
        occ = np.asarray(self.occupancy[z0 : z1 + 1].any(axis=0), dtype=bool)
        raw = np.asarray(self.raw_occupancy[z0 : z1 + 1].any(axis=0), dtype=bool)
        lo = self.origin[2] + z0 * self.resolution
        hi = self.origin[2] + (z1 + 1) * self.resolution
        meta = {
            "source": self.meta.get("source"),
            "format": "voxel-projection",
            "height_band_m": (lo, hi),
        }
        return GridMap(
            occ,
            self.resolution,
            (self.origin[0], self.origin[1]),
            self.crs,
            meta,
            inflation_m=self.inflation_m,
            obstacles=raw if self.obstacles is not None else None,
            ground=self.ground,
        )

    def components(self) -> NDArray[np.int32]:
        """Face-connected (6-connected) components of the free voxels (0 = blocked).

        Under the strict corner rule the voxels a free segment touches form a
        face-connected chain, so two free voxels in different components cannot
        be joined by any valid motion.
        """
        from scipy import ndimage  # scipy.ndimage costs 0.2 s to import: only when used

        six = ndimage.generate_binary_structure(3, 1)
        labels, _ = ndimage.label(~self.occupancy, structure=six)
        return np.asarray(labels, dtype=np.int32)


#: peak bytes per voxel of scipy's distance transform (float64 distances, int32 features)
EDT_BYTES_PER_VOXEL = 22.0


# ========================================================================= files
_ARRAYS = ("occupancy", "obstacles", "unknown")


def voxel_map_targets(vmap: VoxelMap, path: str | os.PathLike[str]) -> list[Path]:
    """Every file :func:`save_voxel_map` writes for ``vmap`` at ``path`` (the YAML last)."""
    from forestnav.maps.terrain import ground_files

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
    from forestnav.maps.terrain import stage_ground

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
    from forestnav.maps.io import _YAML_MAX_BYTES, _read_bytes, parse_yaml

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
    from forestnav.maps.io import _number, _short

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
    from forestnav.maps.io import _beside, _number, _short
    from forestnav.maps.terrain import ground_from_yaml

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
    arrays = _read_npz(_beside(p, name), (nz, ny, nx))
    if "occupancy" not in arrays:
        raise MapFormatError(f"{_beside(p, name)}: the archive has no 'occupancy' array")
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
    from forestnav.maps.io import _open_regular, _short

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
    except zipfile.BadZipFile as exc:
        raise MapFormatError(f"{p}: not a valid .npz archive ({exc})") from None
    except (OSError, EOFError, zipfile.LargeZipFile) as exc:
        raise MapFormatError(f"{p}: cannot read the archive ({exc})") from None
    return out


def _read_member(
    p: Path, key: str, fh: Any, shape: tuple[int, int, int], n: int
) -> NDArray[np.bool_]:
    from forestnav.maps.io import _npy_header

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


def read_voxel_octomap(
    path: str | os.PathLike[str],
    *,
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0),
    unknown: str = "auto",
) -> VoxelMap:
    """Read an OctoMap binary tree (``.bt``) as a voxel map over its leaves' bounding box.

    Occupied leaves are blocked. Voxels without a leaf are unknown: with
    ``unknown="blocked"`` they are blocked, with ``"free"`` free; ``"auto"`` (the
    default) blocks them when the tree records free space (free leaves), and
    otherwise frees them, because a tree of occupied leaves only (what
    ``forestnav ingest --octomap`` and most exporters write) cannot tell unknown
    space from free space, and blocking it would leave nothing to plan in
    (``meta["unknown_policy"]`` says which was used). ``offset`` is added to the
    tree's coordinates (the ``octomap_offset_m`` of the ingest YAML). z is the
    tree's z: height above ground for a tree written by ``forestnav ingest``.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from forestnav.pointcloud.formats.octomap import KEY_OFFSET, encode_bt
    >>> f = pathlib.Path(tempfile.mkdtemp()) / "t.bt"
    >>> keys = np.array([[0, 0, 0], [3, 1, 2]]) + KEY_OFFSET
    >>> _ = f.write_bytes(encode_bt(keys, 0.5))
    >>> vm = read_voxel_octomap(f)
    >>> vm.size, vm.origin, int(vm.occupancy.sum()), vm.meta["unknown_policy"]
    ((4, 2, 3), (0.0, 0.0, 0.0), 2, 'free')
    """
    from forestnav.errors import PointCloudError
    from forestnav.maps.io import _read_bytes
    from forestnav.pointcloud.formats.octomap import KEY_OFFSET, decode_bt

    p = Path(path)
    if unknown not in ("auto", "blocked", "free"):
        raise InvalidParameterError(f"unknown must be auto, blocked or free, got {unknown!r}")
    o = tuple(float(v) for v in offset)
    if len(o) != 3 or not all(math.isfinite(v) for v in o):
        raise InvalidParameterError(f"offset must be three finite numbers, got {offset!r}")
    data = _read_bytes(p, what="OctoMap file")
    try:
        occ_keys, res = decode_bt(data, p)
        # the same stream with the free (01) and occupied (10) child codes swapped: its
        # "occupied" leaves are the free ones, walked by the same decoder
        nl = data.find(b"\ndata\n")
        free_keys = np.zeros((0, 3), np.int64)
        if nl >= 0:
            cut = nl + len(b"\ndata\n")
            body = np.frombuffer(data, np.uint8, offset=cut)
            free_keys, _ = decode_bt(data[:cut] + _SWAP[body].tobytes(), p)
    except PointCloudError as exc:
        raise MapFormatError(str(exc)) from None
    if len(occ_keys) == 0 and len(free_keys) == 0:
        raise MapFormatError(f"{p}: the OctoMap has no leaves")
    both = np.vstack([occ_keys, free_keys])
    lo = both.min(axis=0)
    hi = both.max(axis=0)
    nx, ny, nz = (int(v) for v in hi - lo + 1)
    check_allocation(
        float(nx) * ny * nz * (MAP_BYTES_PER_VOXEL + 1.0),
        f"the {nx}x{ny}x{nz} voxels of {p.name}",
        hint="coarsen the OctoMap first",
    )
    policy = unknown if unknown != "auto" else ("blocked" if len(free_keys) else "free")
    fill = policy == "blocked"
    occ = np.full((nz, ny, nx), fill, dtype=bool)
    if len(free_keys):
        k = free_keys - lo
        occ[k[:, 2], ny - 1 - k[:, 1], k[:, 0]] = False
    unknown_mask = occ.copy() if fill else None
    k = occ_keys - lo
    occ[k[:, 2], ny - 1 - k[:, 1], k[:, 0]] = True
    if unknown_mask is not None:
        unknown_mask[k[:, 2], ny - 1 - k[:, 1], k[:, 0]] = False
    origin = tuple(float((lo[i] - KEY_OFFSET) * res + o[i]) for i in range(3))
    meta: dict[str, Any] = {
        "source": str(p),
        "format": "octomap",
        "unknown_policy": policy,
        "z_frame": "octomap",
    }
    if unknown_mask is not None:
        meta["unknown"] = unknown_mask
    return VoxelMap(occ, float(res), (origin[0], origin[1], origin[2]), None, meta)


def _swap_table() -> NDArray[np.uint8]:
    """Byte table swapping the two-bit child codes 01 (free) and 10 (occupied)."""
    table = np.empty(256, np.uint8)
    for b in range(256):
        out = 0
        for i in range(4):
            c = (b >> (2 * i)) & 3
            c = {1: 2, 2: 1}.get(c, c)
            out |= c << (2 * i)
        table[b] = out
    return table


_SWAP = _swap_table()
