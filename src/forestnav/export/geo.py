"""Georeferencing: from the map's world frame (metres) to WGS84 latitude and longitude.

Two ways to put a :class:`~forestnav.maps.GridMap` on the globe:

* **Map CRS** (``grid.crs`` set, e.g. ``"EPSG:32610"``, written by the ingest
  pipeline from the LAS header): world ``(X, Y)`` *are* easting and northing in
  that projected CRS, and pyproj transforms them to EPSG:4326.
* **Geo origin** (``--geo-origin LAT,LON[,HEADING]`` for a map without a CRS):
  the map's ``origin`` -- the world point of its lower-left corner, as stored in
  ``GridMap.origin`` -- is placed at ``(LAT, LON)`` on the WGS84 ellipsoid.
  ``HEADING`` is the direction of the map's ``+Y`` axis (up in the image, towards
  row 0) in degrees clockwise from true north (default 0: ``+Y`` north, ``+X``
  east; 90: ``+Y`` east, ``+X`` south). Offsets from the origin are rotated into
  local east/north metres::

      dX, dY = X - origin_x, Y - origin_y
      east   =  dX cos(h) + dY sin(h)
      north  = -dX sin(h) + dY cos(h)

  and mapped to the globe with the ellipsoidal azimuthal equidistant projection
  centred on the origin (PROJ ``aeqd``, Karney's geodesics): the distance and
  azimuth of every point from the origin are exact geodesic ones, which is the
  local tangent plane of the map without a small-angle approximation.

Both directions are provided (:meth:`Georeference.to_lonlat`,
:meth:`Georeference.to_world`) so exported coordinates can be projected back.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from types import ModuleType
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from forestnav.errors import InvalidParameterError
from forestnav.maps.grid import GridMap

if TYPE_CHECKING:
    import pyproj


def pyproj_module() -> ModuleType:
    """pyproj, imported on the first transform: 45 ms a plan without georeferencing never pays."""
    import pyproj
    import pyproj.enums
    import pyproj.exceptions

    return pyproj


def _proj_errors() -> tuple[type[Exception], ...]:
    p = pyproj_module()
    return (p.exceptions.CRSError, p.exceptions.ProjError)


__all__ = ["Georeference", "georeference_for", "parse_geo_origin", "split_anchor"]

_WGS84 = "EPSG:4326"
_METRE_NAMES = frozenset({"metre", "meter", "metres", "meters", "m"})


def split_anchor(text: str) -> tuple[str, tuple[float, float] | None]:
    """``"LAT,LON[,HEADING][@X,Y]"`` -> ``("LAT,LON[,HEADING]", (X, Y) or None)``.

    ``@X,Y`` names the point of the map's own frame (metres, as in the cloud) that
    lies at ``LAT,LON``: a surveyed point of the scan, for instance, instead of the
    map's lower-left corner.

    >>> split_anchor("47.5,8.25,90@512.0,-3"), split_anchor("47.5,8.25")
    (('47.5,8.25,90', (512.0, -3.0)), ('47.5,8.25', None))
    """
    head, sep, tail = str(text).partition("@")
    if not sep:
        return head, None
    usage = "geo_origin's anchor must be @X,Y in the map's metres, e.g. 47.5,8.25@512.3,88.1"
    parts = [p.strip() for p in tail.split(",")]
    try:
        x, y = (float(p) for p in parts)
    except ValueError:
        raise InvalidParameterError(f"{usage}; got {text!r}", field="geo_origin") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise InvalidParameterError(f"{usage}; got {text!r}", field="geo_origin")
    return head, (x, y)


def parse_geo_origin(text: str) -> tuple[float, float, float]:
    """Parse ``"LAT,LON[,HEADING][@X,Y]"`` (degrees) into ``(lat, lon, heading)``
    (the anchor, :func:`split_anchor`, is checked and left out).

    Raises
    ------
    InvalidParameterError
        When the text is not two or three finite numbers, or latitude is outside
        ``(-90, 90)`` or longitude outside ``[-180, 180]``.

    Examples
    --------
    >>> parse_geo_origin("47.5, 8.25")
    (47.5, 8.25, 0.0)
    >>> parse_geo_origin("47.5,8.25,90")
    (47.5, 8.25, 90.0)
    """
    head, _ = split_anchor(text)
    parts = [p.strip() for p in head.split(",")]
    usage = "geo_origin must be LAT,LON[,HEADING] in degrees, e.g. 47.5,8.25 or 47.5,8.25,90"
    f = "geo_origin"
    if len(parts) not in (2, 3):
        raise InvalidParameterError(f"{usage}; got {text!r}", field=f)
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise InvalidParameterError(f"{usage}; got {text!r}", field=f) from None
    if not all(math.isfinite(v) for v in values):
        raise InvalidParameterError(f"{usage}; got non-finite values in {text!r}", field=f)
    lat, lon = values[0], values[1]
    heading = values[2] if len(values) == 3 else 0.0
    if not -90.0 < lat < 90.0:
        raise InvalidParameterError(
            f"geo_origin latitude must be within (-90, 90), got {lat}", field=f
        )
    if not -180.0 <= lon <= 180.0:
        raise InvalidParameterError(
            f"geo_origin longitude must be within [-180, 180], got {lon}", field=f
        )
    return (lat, lon, heading)


@dataclass(frozen=True)
class Georeference:
    """A transform between map world metres ``(X, Y)`` and WGS84 ``(lon, lat)`` degrees.

    Build it with :meth:`from_crs`, :meth:`from_origin` or :func:`georeference_for`.

    Attributes
    ----------
    kind
        ``"crs"`` (the map's own projected CRS) or ``"geo-origin"`` (local tangent plane).
    map_crs
        The map CRS as given (``"crs"``), or the PROJ string of the tangent plane.
    description
        One line naming the georeference, for file properties and reports.
    transformer
        pyproj transformer from the map's (or tangent plane's) metres to EPSG:4326, ``always_xy``.
    origin_world
        World point placed at the geo origin (``"geo-origin"``; ``(0, 0)`` for ``"crs"``).
    heading_deg
        Direction of the map's ``+Y`` axis, degrees clockwise from true north (0 for ``"crs"``).

    Examples
    --------
    >>> geo = Georeference.from_origin(47.0, 8.0, origin_world=(0.0, 0.0))
    >>> lonlat = geo.to_lonlat([[0.0, 1000.0]])
    >>> round(float(lonlat[0, 1]), 4), round(float(lonlat[0, 0]), 6)
    (47.009, 8.0)
    >>> np.allclose(geo.to_world(lonlat), [[0.0, 1000.0]], atol=1e-6)
    True
    """

    kind: str
    map_crs: str
    description: str
    transformer: pyproj.Transformer = field(repr=False, compare=False)
    origin_world: tuple[float, float] = (0.0, 0.0)
    heading_deg: float = 0.0

    # ---------------------------------------------------------------- builders
    @classmethod
    def from_crs(cls, crs: str) -> Georeference:
        """Georeference for world coordinates in the projected, metric CRS ``crs``.

        Raises
        ------
        InvalidParameterError
            When pyproj cannot parse ``crs``, it is geographic, its unit is not the
            metre, or it cannot be transformed to WGS84.
        """
        text = str(crs).strip()
        pyproj = pyproj_module()
        unparsable: tuple[type[Exception], ...] = (*_proj_errors(), TypeError, ValueError)
        try:
            parsed = pyproj.CRS.from_user_input(text)
        except unparsable:
            raise InvalidParameterError(
                f"map CRS {text!r} is not understood by pyproj; "
                "fix 'crs' in the map YAML (e.g. EPSG:32610)"
            ) from None
        horizontal = parsed.to_2d()
        if horizontal.is_geographic:
            raise InvalidParameterError(
                f"map CRS {text!r} is geographic (degrees); a map frame needs a projected CRS in "
                "metres, e.g. the UTM zone of the site"
            )
        units = {ax.unit_name.lower() for ax in horizontal.axis_info[:2]}
        if not units or not units <= _METRE_NAMES:
            raise InvalidParameterError(
                f"map CRS {text!r} uses {', '.join(sorted(units)) or 'no'} units; forestnav maps "
                "are in metres, so reproject the cloud to a metric CRS"
            )
        try:
            tr = pyproj.Transformer.from_crs(horizontal, _WGS84, always_xy=True)
        except _proj_errors():
            raise InvalidParameterError(
                f"map CRS {text!r} cannot be transformed to WGS84 (EPSG:4326)"
            ) from None
        name = horizontal.name
        epsg = horizontal.to_epsg()
        label = f"EPSG:{epsg}" if epsg else name
        return cls("crs", text, f"map CRS {label} ({name})", tr)

    @classmethod
    def from_origin(
        cls,
        lat_deg: float,
        lon_deg: float,
        heading_deg: float = 0.0,
        *,
        origin_world: tuple[float, float] = (0.0, 0.0),
    ) -> Georeference:
        """Local tangent plane that puts world point ``origin_world`` at ``(lat, lon)``.

        Parameters
        ----------
        lat_deg, lon_deg
            WGS84 position of ``origin_world`` in degrees.
        heading_deg
            Direction of the map's ``+Y`` axis in degrees clockwise from true north.
        origin_world
            World point (metres) placed at ``(lat, lon)``; :func:`georeference_for`
            passes ``grid.origin``, the map's lower-left corner.
        """
        lat, lon, heading = parse_geo_origin(f"{lat_deg!r},{lon_deg!r},{heading_deg!r}")
        ox, oy = (float(v) for v in origin_world)
        if not (math.isfinite(ox) and math.isfinite(oy)):
            raise InvalidParameterError(
                f"geo origin world point must be finite, got {origin_world}"
            )
        proj = f"+proj=aeqd +lat_0={lat!r} +lon_0={lon!r} +x_0=0 +y_0=0 +datum=WGS84 +units=m"
        pyproj = pyproj_module()
        tr = pyproj.Transformer.from_crs(pyproj.CRS.from_proj4(proj), _WGS84, always_xy=True)
        desc = (
            f"local tangent plane (azimuthal equidistant, WGS84): map origin ({ox:g}, {oy:g}) m "
            f"at lat {lat:.9f}, lon {lon:.9f}, +Y heading {heading:g} deg from true north"
        )
        return cls("geo-origin", proj, desc, tr, (ox, oy), heading)

    # ------------------------------------------------------------- transforms
    def _rotation(self) -> tuple[float, float]:
        h = math.radians(self.heading_deg)
        return math.cos(h), math.sin(h)

    def to_lonlat(self, world: ArrayLike) -> NDArray[np.float64]:
        """World metres ``(N, 2)`` ``(X, Y)`` -> WGS84 degrees ``(N, 2)`` ``(lon, lat)``.

        Raises
        ------
        InvalidParameterError
            When a point cannot be transformed (outside the CRS's domain).
        """
        w = np.asarray(world, dtype=np.float64).reshape(-1, 2)
        if self.kind == "geo-origin":
            c, s = self._rotation()
            dx = w[:, 0] - self.origin_world[0]
            dy = w[:, 1] - self.origin_world[1]
            x_in, y_in = dx * c + dy * s, -dx * s + dy * c
        else:
            x_in, y_in = w[:, 0], w[:, 1]
        lon, lat = self.transformer.transform(x_in, y_in)
        out = np.column_stack([np.asarray(lon, np.float64), np.asarray(lat, np.float64)])
        if not np.isfinite(out).all():
            raise InvalidParameterError(
                f"some path points cannot be transformed to WGS84 with {self.description}; "
                "check the map CRS and origin"
            )
        return out

    def to_world(self, lonlat: ArrayLike) -> NDArray[np.float64]:
        """WGS84 degrees ``(N, 2)`` ``(lon, lat)`` -> world metres ``(N, 2)`` ``(X, Y)``."""
        ll = np.asarray(lonlat, dtype=np.float64).reshape(-1, 2)
        x, y = self.transformer.transform(
            ll[:, 0], ll[:, 1], direction=pyproj_module().enums.TransformDirection.INVERSE
        )
        x = np.asarray(x, np.float64)
        y = np.asarray(y, np.float64)
        if self.kind == "geo-origin":
            c, s = self._rotation()
            # inverse rotation of (east, north) back to map offsets
            dx, dy = x * c - y * s, x * s + y * c
            return np.column_stack([dx + self.origin_world[0], dy + self.origin_world[1]])
        return np.column_stack([x, y])


def georeference_for(grid: GridMap, geo_origin: str | None = None) -> Georeference | None:
    """The georeference of ``grid``: its CRS, else ``geo_origin``, else ``None``.

    Parameters
    ----------
    grid
        The map; ``grid.crs`` is used when set.
    geo_origin
        ``"LAT,LON[,HEADING]"`` placing ``grid.origin`` (the lower-left corner) on
        the globe; only for maps without a CRS.

    Raises
    ------
    InvalidParameterError
        Unparseable CRS or geo origin, or both a map CRS and a geo origin given.
    """
    if grid.crs is not None and str(grid.crs).strip():
        if geo_origin is not None:
            crs = str(grid.crs)
            name = crs if len(crs) <= 60 else crs[:57] + "..."  # a WKT is pages long
            raise InvalidParameterError(
                f"the map already has CRS {name}; drop geo_origin (it is only for maps "
                "without a CRS)",
                field="geo_origin",
            )
        geo = Georeference.from_crs(str(grid.crs))
        # fail now, not while writing, if the map's own corner cannot be transformed
        geo.to_lonlat([grid.origin])
        return geo
    if geo_origin is None:
        return None
    lat, lon, heading = parse_geo_origin(geo_origin)
    _, anchor = split_anchor(geo_origin)
    origin = anchor if anchor is not None else (float(grid.origin[0]), float(grid.origin[1]))
    return Georeference.from_origin(lat, lon, heading, origin_world=origin)
