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
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from forestnav.errors import InvalidParameterError, MapFormatError
from forestnav.limits import check_allocation
from forestnav.maps.morphology import ball, dilate, grow
from forestnav.maps.terrain import GroundRaster

__all__ = ["GridMap", "dilate", "disk", "grow"]


class _Lattice:
    """What a :class:`GridMap` and a :class:`~forestnav.maps.voxel.VoxelMap` share:
    the checks of their fields, the raw obstacles, derived maps and the world
    frame of the first two axes (``y`` counted from the top). ``_DIM`` is the
    number of axes; ``occupancy`` is indexed ``[(z,) y, x]``."""

    _DIM = 2
    _SHAPE_DOC = "a non-empty 2D array"
    occupancy: NDArray[np.bool_]
    resolution: float
    origin: tuple[float, ...]
    crs: str | None
    meta: dict[str, Any]
    inflation_m: float
    obstacles: NDArray[np.bool_] | None
    ground: GroundRaster | None

    def __getstate__(self) -> dict[str, Any]:
        """The fields, without the checkers kept for the map (a cache, rebuilt where it is
        needed: a map sent to a worker or copied must not carry them along)."""
        state = dict(self.__dict__)
        state.pop("_checkers", None)
        return state

    def __post_init__(self) -> None:
        occ = np.asarray(self.occupancy)
        if occ.ndim != self._DIM or min(occ.shape, default=0) < 1:
            raise MapFormatError(f"occupancy must be {self._SHAPE_DOC}, got shape {occ.shape}")
        occ = np.array(occ, dtype=bool, copy=True, order="C")
        occ.setflags(write=False)
        res = float(self.resolution)
        if not math.isfinite(res) or res <= 0:
            raise MapFormatError(f"resolution must be a positive number of metres, got {res}")
        axes = "X, Y, Z"[: 3 * self._DIM - 2]
        try:
            o = tuple(float(v) for v in self.origin)
        except (TypeError, ValueError):
            raise MapFormatError(f"origin must be numbers {axes}, got {self.origin}") from None
        if len(o) != self._DIM or not all(math.isfinite(v) for v in o):
            raise MapFormatError(
                f"origin must be {self._DIM} finite numbers {axes}, got {self.origin}"
            )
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
        object.__setattr__(self, "origin", o)
        object.__setattr__(self, "inflation_m", infl)
        object.__setattr__(self, "obstacles", raw)

    @property
    def obstacle_ratio(self) -> float:
        """Fraction of blocked cells (voxels)."""
        return float(self.occupancy.mean())

    @property
    def raw_occupancy(self) -> NDArray[np.bool_]:
        """The blocked cells before any inflation (:attr:`obstacles`, else :attr:`occupancy`)."""
        return self.occupancy if self.obstacles is None else self.obstacles

    def _derived(
        self, occupancy: NDArray[np.bool_], inflation_m: float, obstacles: NDArray[np.bool_] | None
    ) -> Any:
        return type(self)(
            occupancy,  # type: ignore[call-arg]
            self.resolution,
            self.origin,
            self.crs,
            dict(self.meta),
            inflation_m=inflation_m,
            obstacles=obstacles,
            ground=self.ground,
        )

    def _with_occupancy(self, occupancy: ArrayLike) -> Any:
        occ = np.asarray(occupancy, dtype=bool)
        shape = tuple(self.occupancy.shape)
        if occ.shape != shape:
            raise MapFormatError(f"occupancy shape {occ.shape} != map shape {shape}")
        return self._derived(occ, 0.0, None)

    def _inflate(self, radius_m: float) -> Any:
        r = float(radius_m)
        if not math.isfinite(r) or r < 0:
            raise InvalidParameterError(f"inflation radius must be >= 0 metres, got {radius_m}")
        if r == 0:
            return self
        grown = grow(self.occupancy, r / self.resolution)
        return self._derived(grown, self.inflation_m + r, self.raw_occupancy)

    def _to_world(self, points: ArrayLike) -> NDArray[np.float64]:
        c = np.asarray(points, dtype=np.float64).reshape(-1, self._DIM)
        r, ny, o = self.resolution, self.occupancy.shape[-2], self.origin
        out = np.empty_like(c)
        out[:, 0] = o[0] + (c[:, 0] + 0.5) * r
        out[:, 1] = o[1] + (ny - 0.5 - c[:, 1]) * r
        if self._DIM == 3:
            out[:, 2] = o[2] + (c[:, 2] + 0.5) * r
        return out

    def _from_world(self, world: ArrayLike) -> NDArray[np.float64]:
        w = np.asarray(world, dtype=np.float64).reshape(-1, self._DIM)
        r, ny, o = self.resolution, self.occupancy.shape[-2], self.origin
        out = np.empty_like(w)
        out[:, 0] = (w[:, 0] - o[0]) / r - 0.5
        out[:, 1] = ny - 0.5 - (w[:, 1] - o[1]) / r
        if self._DIM == 3:
            out[:, 2] = (w[:, 2] - o[2]) / r - 0.5
        return out

    def world_to_index(self, world: ArrayLike) -> NDArray[np.int64]:
        """Convert world metres to integer cell (voxel) indices, the nearest one."""
        return np.floor(self._from_world(world) + 0.5).astype(np.int64)


@dataclass(frozen=True, eq=False)
class GridMap(_Lattice):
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

    def in_bounds(self, x: float, y: float) -> bool:
        """True when the continuous cell point ``(x, y)`` lies inside the map."""
        return bool(-0.5 <= x <= self.width - 0.5 and -0.5 <= y <= self.height - 0.5)

    def is_free(self, x: int, y: int) -> bool:
        """True when cell ``(x, y)`` is inside the map and not an obstacle."""
        return 0 <= x < self.width and 0 <= y < self.height and not bool(self.occupancy[y, x])

    def with_occupancy(self, occupancy: ArrayLike) -> GridMap:
        """Return a map with the same frame and a new occupancy array (no inflation recorded)."""
        return self._with_occupancy(occupancy)

    # ------------------------------------------------------------ conversions
    def cell_to_world(self, cells: ArrayLike) -> NDArray[np.float64]:
        """Convert ``(N, 2)`` cell points ``(x, y)`` to world metres ``(X, Y)``."""
        return self._to_world(cells)

    def world_to_cell(self, world: ArrayLike) -> NDArray[np.float64]:
        """Convert ``(N, 2)`` world metres ``(X, Y)`` to continuous cell points ``(x, y)``."""
        return self._from_world(world)

    # ---------------------------------------------------------- derived maps
    def inflate(self, radius_m: float) -> GridMap:
        """Return a new map whose obstacles are grown by ``radius_m`` metres.

        A free cell becomes blocked when its square comes closer than
        ``radius_m`` to the square of a blocked cell (:func:`~forestnav.maps.morphology.grow`:
        every point of a free cell then keeps ``radius_m`` from every point of
        every blocked cell). The new map records the grown margin
        (``inflation_m`` adds ``radius_m``) and keeps the cells blocked before it
        in :attr:`obstacles`. ``radius_m = 0`` returns the same map.

        Examples
        --------
        >>> occ = np.zeros((5, 5), bool); occ[2, 2] = True
        >>> g = GridMap(occ).inflate(1.0)
        >>> int(g.occupancy.sum()), g.inflation_m, int(g.raw_occupancy.sum())
        (9, 1.0, 1)
        """
        return self._inflate(radius_m)

    def distance_field(self, *, edge: bool = True) -> NDArray[np.float64]:
        """Distance in metres from each cell centre to the nearest obstacle cell (its square).

        The clearance of the project (:mod:`forestnav.collision.clearance`) at
        every cell centre: 0 on obstacle cells, ``resolution / 2`` beside one.
        With ``edge`` (the default), outside the map counts as obstacle (a
        potential field's walls), so a cell on the border of an empty map is
        ``resolution / 2`` from it; without, it does not count, as for the
        checker's clearances (``inf`` on a map without obstacles).
        Exact: a Euclidean distance transform on the lattice of half cells,
        where the nearest point of a square to a cell centre is a lattice point.
        """
        from scipy import ndimage  # imported here: scipy.ndimage takes ~0.4 s to import

        h, w = self.shape
        # lattice point (i, j) is at cell coordinates (j / 2 - 1.5, i / 2 - 1.5): the map
        # and a ring of outside cells, each cell's closed square 3 x 3 points
        check_allocation(
            (2.0 * h + 5) * (2.0 * w + 5) * 17.0,
            f"the distance field of the {w}x{h} map",
            hint="use a coarser map",
        )
        blocked = np.pad(self.occupancy, 1, constant_values=edge)
        if not blocked.any():
            return np.full(self.shape, np.inf)
        lattice = np.zeros((2 * h + 5, 2 * w + 5), bool)
        ys, xs = np.nonzero(blocked)
        for dy in range(3):
            for dx in range(3):
                lattice[2 * ys + dy, 2 * xs + dx] = True
        edt = ndimage.distance_transform_edt(~lattice)
        centres = np.asarray(edt, dtype=np.float64)[3 : 2 * h + 2 : 2, 3 : 2 * w + 2 : 2]
        return centres * (0.5 * self.resolution)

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


def occupancy_digest(occ: NDArray[np.bool_]) -> bytes:
    """A content hash of a boolean array (for caches of derived maps)."""
    return hashlib.blake2b(np.packbits(occ).tobytes(), digest_size=16).digest()


def disk(radius_cells: float) -> NDArray[np.bool_]:
    """Disk structuring element: offsets whose length is at most ``radius_cells``."""
    return ball(radius_cells, 2)
