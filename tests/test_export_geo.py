"""Georeferencing: map CRS and geo-origin tangent plane, both directions."""

from __future__ import annotations

import math

import numpy as np
import pyproj
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from forestnav import GridMap
from forestnav.errors import ForestnavError, InvalidParameterError
from forestnav.export.geo import Georeference, georeference_for, parse_geo_origin

GEOD = pyproj.Geod(ellps="WGS84")


def _one_line(exc: BaseException) -> None:
    msg = str(exc)
    assert msg and "\n" not in msg


# ------------------------------------------------------------- geo origin
@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("47.5,8.25", (47.5, 8.25, 0.0)),
        (" -33.9 , 151.2 , 45 ", (-33.9, 151.2, 45.0)),
        ("0,0,-90", (0.0, 0.0, -90.0)),
    ],
)
def test_parse_geo_origin(text: str, expected: tuple[float, float, float]) -> None:
    assert parse_geo_origin(text) == expected


@pytest.mark.parametrize(
    "text", ["", "47.5", "47.5,8,1,2", "a,b", "nan,8", "47,inf", "90,8", "-91,8", "10,181"]
)
def test_parse_geo_origin_rejects(text: str) -> None:
    with pytest.raises(InvalidParameterError) as info:
        parse_geo_origin(text)
    _one_line(info.value)
    assert "geo_origin" in str(info.value) and info.value.field == "geo_origin"


def test_origin_lands_on_the_given_lat_lon() -> None:
    geo = Georeference.from_origin(47.3, 8.5, 30.0, origin_world=(12.0, -4.0))
    lon, lat = geo.to_lonlat([[12.0, -4.0]])[0]
    assert lat == pytest.approx(47.3, abs=1e-12)
    assert lon == pytest.approx(8.5, abs=1e-12)


@pytest.mark.parametrize("heading", [0.0, 30.0, 90.0, -135.0, 270.0])
def test_tangent_plane_is_geodesic_distance_and_azimuth(heading: float) -> None:
    """aeqd: distance and azimuth from the origin are exact geodesic ones."""
    geo = Georeference.from_origin(61.0, 24.0, heading)
    offsets = np.array([[0.0, 100.0], [250.0, 0.0], [-80.0, 60.0], [300.0, -400.0]])
    ll = geo.to_lonlat(offsets)
    az, _, dist = GEOD.inv(np.full(4, 24.0), np.full(4, 61.0), ll[:, 0], ll[:, 1])
    np.testing.assert_allclose(dist, np.hypot(offsets[:, 0], offsets[:, 1]), atol=1e-6)
    # +Y points at `heading`, +X at heading + 90 (clockwise from north)
    expected = np.degrees(np.arctan2(offsets[:, 0], offsets[:, 1])) + heading
    diff = (np.asarray(az) - expected + 180.0) % 360.0 - 180.0
    np.testing.assert_allclose(diff, 0.0, atol=1e-7)


def test_heading_90_turns_plus_y_east() -> None:
    geo = Georeference.from_origin(10.0, 20.0, 90.0)
    lon, lat = geo.to_lonlat([[0.0, 500.0]])[0]
    assert lon > 20.0
    assert lat == pytest.approx(10.0, abs=1e-4)


@settings(max_examples=60, deadline=None)
@given(
    lat=st.floats(-80, 80),
    lon=st.floats(-180, 180),
    heading=st.floats(-360, 360),
    x=st.floats(-2000, 2000),
    y=st.floats(-2000, 2000),
)
def test_tangent_plane_round_trip(
    lat: float, lon: float, heading: float, x: float, y: float
) -> None:
    geo = Georeference.from_origin(lat, lon, heading, origin_world=(5.0, 7.0))
    world = np.array([[x, y]])
    back = geo.to_world(geo.to_lonlat(world))
    assert float(np.hypot(*(back - world)[0])) < 1e-6


# -------------------------------------------------------------------- CRS
def test_crs_matches_pyproj() -> None:
    geo = Georeference.from_crs("EPSG:32610")
    pts = np.array([[500000.0, 4100000.0], [512345.6, 4123456.7]])
    ref = pyproj.Transformer.from_crs("EPSG:32610", "EPSG:4326", always_xy=True)
    lon, lat = ref.transform(pts[:, 0], pts[:, 1])
    np.testing.assert_allclose(geo.to_lonlat(pts), np.column_stack([lon, lat]), atol=1e-12)
    np.testing.assert_allclose(geo.to_world(geo.to_lonlat(pts)), pts, atol=1e-6)
    assert "32610" in geo.description


@pytest.mark.parametrize(
    ("crs", "needle"),
    [
        ("EPSG:99999", "not understood"),
        ("not a crs", "not understood"),
        ("EPSG:4326", "geographic"),
        ("EPSG:2227", "foot"),
    ],
)
def test_bad_crs_is_one_line_error(crs: str, needle: str) -> None:
    with pytest.raises(InvalidParameterError) as info:
        Georeference.from_crs(crs)
    _one_line(info.value)
    assert needle in str(info.value)


def test_georeference_for_grid() -> None:
    occ = np.zeros((4, 4), bool)
    assert georeference_for(GridMap(occ)) is None
    plain = georeference_for(GridMap(occ, origin=(3.0, 4.0)), "47,8")
    assert plain is not None and plain.kind == "geo-origin"
    # the map's origin (lower-left corner) is what --geo-origin places
    assert plain.to_lonlat([[3.0, 4.0]])[0] == pytest.approx([8.0, 47.0], abs=1e-12)
    utm = GridMap(occ, origin=(500000.0, 4100000.0), crs="EPSG:32610")
    geo = georeference_for(utm)
    assert geo is not None and geo.kind == "crs"
    with pytest.raises(ForestnavError, match="drop geo_origin") as info:
        georeference_for(utm, "47,8")
    _one_line(info.value)
    assert info.value.field == "geo_origin"  # the page marks its field; the CLI says --geo-origin
    with pytest.raises(InvalidParameterError, match="not understood"):
        georeference_for(GridMap(occ, crs="EPSG:bogus"))


def test_heading_rotation_inverse_is_exact() -> None:
    geo = Georeference.from_origin(0.0, 0.0, 37.0)
    pts = np.array([[math.cos(t) * 100, math.sin(t) * 100] for t in np.linspace(0, 6, 13)])
    np.testing.assert_allclose(geo.to_world(geo.to_lonlat(pts)), pts, atol=1e-7)


def test_geo_origin_at_a_point_of_the_map_frame():
    """``LAT,LON@X,Y`` puts the map point X,Y (the cloud's own metres) at LAT,LON."""
    grid = GridMap(np.zeros((20, 30), bool), 0.5, origin=(100.0, 200.0))
    corner = georeference_for(grid, "47.5,8.25,30")
    same = georeference_for(grid, "47.5,8.25,30@100,200")
    assert corner is not None and same is not None
    pts = [[100.0, 200.0], [112.5, 207.0]]
    np.testing.assert_allclose(same.to_lonlat(pts), corner.to_lonlat(pts), atol=1e-12)
    at = georeference_for(grid, "47.5,8.25,30@110.0,204.0")
    assert at is not None
    np.testing.assert_allclose(at.to_lonlat([[110.0, 204.0]])[0], [8.25, 47.5], atol=1e-12)
    np.testing.assert_allclose(at.to_world(at.to_lonlat(pts)), pts, atol=1e-6)
    for bad in ("47.5,8.25@1", "47.5,8.25@a,b", "47.5,8.25@nan,1"):
        with pytest.raises(InvalidParameterError, match="anchor must be @X,Y"):
            georeference_for(grid, bad)
