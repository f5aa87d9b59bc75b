"""The one map type of forestnav: :class:`GridMap`.

Frames
------
*Cell coordinates* ``(x, y)``: ``x`` is the column, ``y`` the row counted from the
top, both 0-based. Cell ``(x, y)`` covers ``[x - 0.5, x + 0.5] x [y - 0.5, y + 0.5]``,
so the continuous point ``(3.0, 4.0)`` is the centre of column 3, row 4.

*World coordinates* ``(X, Y)`` in metres: ``origin`` is the world position of the
map's lower-left corner (the outer corner of cell ``(0, H - 1)``), as in ROS
map_server; ``X`` grows with the column, ``Y`` grows upwards (towards row 0)::

    X = origin_x + (x + 0.5) * resolution
    Y = origin_y + (H - 0.5 - y) * resolution

:meth:`GridMap.cell_to_world` and :meth:`GridMap.world_to_cell` are the only
conversions between the two frames in the project.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from forestnav.errors import InvalidParameterError, MapFormatError

if TYPE_CHECKING:
    from forestnav.maps.terrain import GroundRaster

__all__ = ["GridMap", "dilate", "disk"]


@dataclass(frozen=True, eq=False)
class GridMap:
    """A 2D occupancy grid.

    Parameters
    ----------
    occupancy
        Boolean array of shape ``(H, W)``; ``True`` is an obstacle; row 0 is the top.
        Stored as a read-only copy.
    resolution
        Cell size in metres per cell (> 0).
    origin
        World position ``(X, Y)`` in metres of the lower-left corner of the map.
    crs
        Optional coordinate reference system of the world frame (any string
        pyproj understands, e.g. ``"EPSG:26917"``).
    meta
        Reader notes (source file, the unknown mask as ``meta["unknown"]``, ...);
        not compared.
    inflation_m
        The safety margin, in metres, by which ``occupancy`` already grows the
        obstacles (a map written by ``forestnav ingest --inflate``, or the result
        of :meth:`inflate`). A planner's ``clearance_m`` adds only what is missing
        (:class:`~forestnav.collision.GridChecker`).
    obstacles
        The blocked cells *before* that inflation (occupied or unknown), when
        known: clearances are measured to these. ``None`` means ``occupancy``
        itself (always the case when ``inflation_m`` is 0).
    ground
        The ground elevation under the map
        (:class:`~forestnav.maps.terrain.GroundRaster`, in the same frame), when
        the map was built from a cloud with a ground model; ``None`` otherwise.
        Derived maps (:meth:`with_occupancy`, :meth:`inflate`) keep it.

    Examples
    --------
    >>> import numpy as np
    >>> g = GridMap(np.zeros((4, 5), bool), resolution=0.5, origin=(10.0, 20.0))
    >>> g.cell_to_world([[0, 3]]).tolist()
    [[10.25, 20.25]]
    >>> g.world_to_cell([[10.25, 20.25]]).tolist()
    [[0.0, 3.0]]
    """

    occupancy: NDArray[np.bool_]
    resolution: float = 1.0
    origin: tuple[float, float] = (0.0, 0.0)
    crs: str | None = None
    meta: dict[str, Any] = field(default_factory=dict, compare=False)
    inflation_m: float = 0.0
    obstacles: NDArray[np.bool_] | None = None
    ground: GroundRaster | None = None

    def __post_init__(self) -> None:
        occ = np.asarray(self.occupancy)
        if occ.ndim != 2 or occ.shape[0] < 1 or occ.shape[1] < 1:
            raise MapFormatError(f"occupancy must be a non-empty 2D array, got shape {occ.shape}")
        occ = np.array(occ, dtype=bool, copy=True, order="C")
        occ.setflags(write=False)
        res = float(self.resolution)
        if not np.isfinite(res) or res <= 0:
            raise MapFormatError(f"resolution must be a positive number of metres, got {res}")
        ox, oy = (float(v) for v in self.origin)
        if not (np.isfinite(ox) and np.isfinite(oy)):
            raise MapFormatError(f"origin must be finite, got {self.origin}")
        infl = float(self.inflation_m)
        if not np.isfinite(infl) or infl < 0:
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
        object.__setattr__(self, "origin", (ox, oy))
        object.__setattr__(self, "inflation_m", infl)
        object.__setattr__(self, "obstacles", raw)

    # ------------------------------------------------------------------ shape
    @property
    def height(self) -> int:
        """Number of rows ``H``."""
        return int(self.occupancy.shape[0])

    @property
    def width(self) -> int:
        """Number of columns ``W``."""
        return int(self.occupancy.shape[1])

    @property
    def shape(self) -> tuple[int, int]:
        """``(H, W)``."""
        return (self.height, self.width)

    @property
    def obstacle_ratio(self) -> float:
        """Fraction of blocked cells."""
        return float(self.occupancy.mean())

    def in_bounds(self, x: float, y: float) -> bool:
        """True when the continuous cell point ``(x, y)`` lies inside the map."""
        return bool(-0.5 <= x <= self.width - 0.5 and -0.5 <= y <= self.height - 0.5)

    def is_free(self, x: int, y: int) -> bool:
        """True when cell ``(x, y)`` is inside the map and not an obstacle."""
        return 0 <= x < self.width and 0 <= y < self.height and not bool(self.occupancy[y, x])

    @property
    def raw_occupancy(self) -> NDArray[np.bool_]:
        """The blocked cells before any inflation (:attr:`obstacles`, else :attr:`occupancy`)."""
        return self.occupancy if self.obstacles is None else self.obstacles

    def with_occupancy(self, occupancy: ArrayLike) -> GridMap:
        """Return a map with the same frame and a new occupancy array (no inflation recorded)."""
        occ = np.asarray(occupancy, dtype=bool)
        if occ.shape != self.shape:
            raise MapFormatError(f"occupancy shape {occ.shape} != map shape {self.shape}")
        return GridMap(
            occ, self.resolution, self.origin, self.crs, dict(self.meta), ground=self.ground
        )

    # ------------------------------------------------------------ conversions
    def cell_to_world(self, cells: ArrayLike) -> NDArray[np.float64]:
        """Convert ``(N, 2)`` cell points ``(x, y)`` to world metres ``(X, Y)``."""
        c = np.asarray(cells, dtype=np.float64).reshape(-1, 2)
        out = np.empty_like(c)
        out[:, 0] = self.origin[0] + (c[:, 0] + 0.5) * self.resolution
        out[:, 1] = self.origin[1] + (self.height - 0.5 - c[:, 1]) * self.resolution
        return out

    def world_to_cell(self, world: ArrayLike) -> NDArray[np.float64]:
        """Convert ``(N, 2)`` world metres ``(X, Y)`` to continuous cell points ``(x, y)``."""
        w = np.asarray(world, dtype=np.float64).reshape(-1, 2)
        out = np.empty_like(w)
        out[:, 0] = (w[:, 0] - self.origin[0]) / self.resolution - 0.5
        out[:, 1] = self.height - 0.5 - (w[:, 1] - self.origin[1]) / self.resolution
        return out

    def world_to_index(self, world: ArrayLike) -> NDArray[np.int64]:
        """Convert world metres to integer cell indices ``(x, y)`` (nearest cell)."""
        return np.floor(self.world_to_cell(world) + 0.5).astype(np.int64)

    # ---------------------------------------------------------- derived maps
    def inflate(self, radius_m: float) -> GridMap:
        """Return a new map whose obstacles are grown by ``radius_m`` metres.

        A free cell becomes blocked when its centre lies within ``radius_m`` of
        the centre of a blocked cell (:func:`dilate`). The new map records the
        grown margin (``inflation_m`` adds ``radius_m``) and keeps the cells
        blocked before it in :attr:`obstacles`. ``radius_m = 0`` returns the
        same map.

        Examples
        --------
        >>> occ = np.zeros((5, 5), bool); occ[2, 2] = True
        >>> g = GridMap(occ).inflate(1.0)
        >>> int(g.occupancy.sum()), g.inflation_m, int(g.raw_occupancy.sum())
        (5, 1.0, 1)
        """
        r = float(radius_m)
        if not np.isfinite(r) or r < 0:
            raise InvalidParameterError(f"inflation radius must be >= 0 metres, got {radius_m}")
        if r == 0:
            return self
        grown = dilate(self.occupancy, r / self.resolution)
        return GridMap(
            grown,
            self.resolution,
            self.origin,
            self.crs,
            dict(self.meta),
            inflation_m=self.inflation_m + r,
            obstacles=self.raw_occupancy,
            ground=self.ground,
        )

    def distance_field(self) -> NDArray[np.float64]:
        """Euclidean distance in metres from each cell centre to the nearest obstacle centre.

        Obstacle cells are 0. Outside the map counts as obstacle, so a cell on the
        border of an empty map has distance ``1 * resolution`` to the outside.
        A map without obstacles still gets finite distances (to the border).
        """
        padded = np.pad(~self.occupancy, 1, constant_values=False)
        from scipy import ndimage  # imported here: scipy.ndimage takes ~0.4 s to import

        edt = ndimage.distance_transform_edt(padded)
        return np.asarray(edt, dtype=np.float64)[1:-1, 1:-1] * self.resolution

    def components(self, *, corner_cutting: bool = False) -> NDArray[np.int32]:
        """Label the connected components of free space (0 = obstacle).

        Reachability under the planners' 8-connected move rule: without corner
        cutting a diagonal step needs both orthogonal neighbours free, so two
        cells are reachable from each other exactly when they are 4-connected;
        with ``corner_cutting=True`` diagonal contact also connects.
        """
        from scipy import ndimage

        structure = (
            np.ones((3, 3), bool) if corner_cutting else ndimage.generate_binary_structure(2, 1)
        )
        labels, _ = ndimage.label(~self.occupancy, structure=structure)
        return np.asarray(labels, dtype=np.int32)

    def connected(
        self, a: tuple[int, int], b: tuple[int, int], *, corner_cutting: bool = False
    ) -> bool:
        """True when cells ``a`` and ``b`` (x, y) are free and reachable from each other."""
        if not (self.is_free(*a) and self.is_free(*b)):
            return False
        labels = self.components(corner_cutting=corner_cutting)
        return bool(labels[a[1], a[0]] == labels[b[1], b[0]] != 0)


def dilate(occupancy: ArrayLike, radius_cells: float) -> NDArray[np.bool_]:
    """Cells whose centre lies within ``radius_cells`` of the centre of a ``True`` cell.

    The same set as a binary dilation with :func:`disk`; above a radius of a few
    cells it is computed from a Euclidean distance transform, whose cost does
    not grow with the radius. The result is a new read-only array.

    Examples
    --------
    >>> occ = np.zeros((7, 7), bool); occ[3, 3] = True
    >>> from scipy import ndimage
    >>> bool((dilate(occ, 2.5) == ndimage.binary_dilation(occ, structure=disk(2.5))).all())
    True
    """
    from scipy import ndimage

    occ = np.asarray(occupancy, dtype=bool)
    r = float(radius_cells)
    if r < 1.0 or not occ.any():
        out = occ.copy()
    elif r <= _DISK_MAX_CELLS:
        out = ndimage.binary_dilation(occ, structure=disk(r))
    else:
        from forestnav.limits import check_allocation

        # the transform's float64 distances and its int index arrays, about 32 B a cell
        check_allocation(
            32.0 * occ.size,
            f"inflating the {occ.shape[1]}x{occ.shape[0]} map by {r:g} cells",
            hint="use a smaller clearance or a coarser map",
        )
        # squared distance to the nearest True centre is an integer dx^2 + dy^2
        d = ndimage.distance_transform_edt(~occ)
        out = np.rint(np.square(d)) <= r * r + 1e-9
    out = np.ascontiguousarray(out, dtype=bool)
    out.setflags(write=False)
    return out


#: largest radius (cells) dilated with a disk; above it a distance transform is cheaper
_DISK_MAX_CELLS = 8.0


def occupancy_digest(occ: NDArray[np.bool_]) -> bytes:
    """A content hash of a boolean array (for caches of derived maps)."""
    return hashlib.blake2b(np.packbits(occ).tobytes(), digest_size=16).digest()


def disk(radius_cells: float) -> NDArray[np.bool_]:
    """Disk structuring element: offsets whose length is at most ``radius_cells``."""
    r = int(np.floor(radius_cells + 1e-9))
    yy, xx = np.mgrid[-r : r + 1, -r : r + 1]
    return np.asarray(xx * xx + yy * yy <= radius_cells * radius_cells + 1e-9)
