"""The point cloud type of forestnav: :class:`PointCloud`.

Every reader of :mod:`forestnav.pointcloud.formats` returns one, and every stage
of :mod:`forestnav.pointcloud.ingest` reads one. Coordinates are metres (or the
horizontal unit of the cloud's projected CRS) in the cloud's own frame; z points
up.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from forestnav.errors import PointCloudError
from forestnav.limits import MAX_COORDINATE

__all__ = ["MAX_COORDINATE", "PointCloud"]


@dataclass(frozen=True, eq=False)
class PointCloud:
    """A 3D point cloud.

    Parameters
    ----------
    xyz
        ``(N, 3)`` coordinates in metres (x east, y north, z up) in the frame named
        by ``crs``. Stored as float64; must be finite and within
        ``+-MAX_COORDINATE``.
    classification
        Optional ``(N,)`` ASPRS class codes (2 = ground, 9 = water).
    intensity
        Optional ``(N,)`` return intensity (sensor units).
    crs
        Coordinate reference system of ``xyz`` as a string pyproj understands
        (``"EPSG:26912"`` or WKT), or ``None`` for a local frame.
    source
        Where the cloud came from (a file path), for messages and map metadata.
    return_number, number_of_returns
        Optional ``(N,)`` pulse returns as LAS records them: this return's number
        and the pulse's count (1-15 in LAS 1.4; older files may hold 0).
    gps_time
        Optional ``(N,)`` GPS time of each return (LAS: seconds of the GPS week,
        or adjusted standard GPS time).
    rgb
        Optional ``(N, 3)`` red, green, blue as 16-bit values (LAS's convention).

    The arrays are exposed read-only; filtering makes new clouds with :meth:`subset`,
    which keeps every per-point attribute.

    Examples
    --------
    >>> import numpy as np
    >>> c = PointCloud(np.array([[0.0, 0.0, 1.0], [2.0, 1.0, 3.0]]))
    >>> len(c), c.bounds
    (2, (0.0, 0.0, 1.0, 2.0, 1.0, 3.0))
    >>> len(c.subset(c.xyz[:, 2] > 2.0))
    1
    """

    xyz: NDArray[np.float64]
    classification: NDArray[np.uint8] | None = None
    intensity: NDArray[Any] | None = None
    crs: str | None = None
    source: str | None = None
    return_number: NDArray[np.uint8] | None = None
    number_of_returns: NDArray[np.uint8] | None = None
    gps_time: NDArray[np.float64] | None = None
    rgb: NDArray[np.uint16] | None = None

    def __post_init__(self) -> None:
        xyz = np.asarray(self.xyz, dtype=np.float64)
        if xyz.ndim != 2 or xyz.shape[1] != 3:
            raise PointCloudError(f"point coordinates must have shape (N, 3), got {xyz.shape}")
        where = f" in {self.source}" if self.source else ""
        bad = ~np.isfinite(xyz).all(axis=1)
        if bad.any():
            raise PointCloudError(
                f"{int(bad.sum())} of {len(xyz)} points{where} have NaN or infinite coordinates;"
                " remove them before ingesting"
            )
        if len(xyz) and float(np.abs(xyz).max()) > MAX_COORDINATE:
            far = int((np.abs(xyz) > MAX_COORDINATE).any(axis=1).sum())
            raise PointCloudError(
                f"{far} of {len(xyz)} points{where} lie beyond +-{MAX_COORDINATE:g} from the"
                " origin, which no cloud in metres or feet reaches; check the file's scale"
                " and offset"
            )
        object.__setattr__(self, "xyz", _readonly(np.ascontiguousarray(xyz)))
        n = len(xyz)
        for name, dtype in _PER_POINT:
            arr = getattr(self, name)
            if arr is None:
                continue
            a = np.asarray(arr) if dtype is None else np.asarray(arr).astype(dtype, copy=False)
            want = (n, 3) if name == "rgb" else (n,)
            if a.shape != want:
                raise PointCloudError(f"{name} must have shape {want}, got {a.shape}")
            object.__setattr__(self, name, _readonly(a))

    def __len__(self) -> int:
        return int(self.xyz.shape[0])

    @property
    def bounds(self) -> tuple[float, float, float, float, float, float]:
        """``(xmin, ymin, zmin, xmax, ymax, zmax)`` in metres; raises on an empty cloud."""
        if len(self) == 0:
            raise PointCloudError(
                f"point cloud {self.source or ''} has no points".replace("  ", " ")
            )
        lo = self.xyz.min(axis=0)
        hi = self.xyz.max(axis=0)
        return (float(lo[0]), float(lo[1]), float(lo[2]), float(hi[0]), float(hi[1]), float(hi[2]))

    def attributes(self) -> dict[str, NDArray[Any]]:
        """The per-point attributes the cloud has (classification, intensity, returns, ...)."""
        return {
            name: getattr(self, name) for name, _ in _PER_POINT if getattr(self, name) is not None
        }

    def subset(self, keep: ArrayLike) -> PointCloud:
        """Return the points selected by a boolean mask or an index array (all attributes)."""
        k = np.asarray(keep)
        picked = {name: a[k] for name, a in self.attributes().items()}
        return PointCloud(self.xyz[k], crs=self.crs, source=self.source, **picked)

    def with_xyz(self, xyz: ArrayLike) -> PointCloud:
        """Return a cloud with the same attributes and new coordinates (same N)."""
        return PointCloud(
            np.asarray(xyz, dtype=np.float64),
            crs=self.crs,
            source=self.source,
            **self.attributes(),
        )


#: The per-point attributes of :class:`PointCloud` and their dtypes (``None``: as given).
_PER_POINT: tuple[tuple[str, Any], ...] = (
    ("classification", np.uint8),
    ("intensity", None),
    ("return_number", np.uint8),
    ("number_of_returns", np.uint8),
    ("gps_time", np.float64),
    ("rgb", np.uint16),
)


def _readonly(a: NDArray[Any]) -> NDArray[Any]:
    # A read-only *view*: the caller's own array keeps its flags.
    v = a.view()
    v.flags.writeable = False
    return v
