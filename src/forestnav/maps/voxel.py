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
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from forestnav.errors import InvalidParameterError
from forestnav.maps.grid import GridMap, _Lattice
from forestnav.maps.terrain import GroundRaster

__all__ = ["MAP_BYTES_PER_VOXEL", "VOXEL_FORMAT", "Z_ABOVE_GROUND", "VoxelMap"]

#: the ``format`` key of a voxel map YAML
VOXEL_FORMAT = "forestnav-voxels"
#: z frame of a map built from a terrain-normalised cloud
Z_ABOVE_GROUND = "height_above_ground"

#: bytes per voxel of a map in memory: occupancy, raw obstacles, unknown (one byte each)
MAP_BYTES_PER_VOXEL = 3.0


@dataclass(frozen=True, eq=False)
class VoxelMap(_Lattice):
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
    _DIM = 3
    _SHAPE_DOC = "a non-empty 3D array (nz, ny, nx)"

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
        return self._to_world(voxels)

    def world_to_voxel(self, world: ArrayLike) -> NDArray[np.float64]:
        """Convert ``(N, 3)`` world metres ``(X, Y, Z)`` to continuous voxel points."""
        return self._from_world(world)

    # ---------------------------------------------------------- derived maps
    def with_occupancy(self, occupancy: ArrayLike) -> VoxelMap:
        """A map with the same frame and ground and a new occupancy (no inflation recorded)."""
        return self._with_occupancy(occupancy)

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
        return self._inflate(radius_m)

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
