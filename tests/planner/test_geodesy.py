"""Geodesy: ENU <-> WGS84 round trips to the millimetre over the whole input range, the
altitude convention of MAVLINK.md, shapes and inputs."""

from __future__ import annotations

import numpy as np
import pymap3d
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner import Origin, ScenarioError, limits
from planner.geodesy import enu_to_wgs84, wgs84_to_enu

ORIGINS = [
    Origin(lat_deg=47.397742, lon_deg=8.545594, alt_m=488.0),   # Zurich
    Origin(lat_deg=-35.363261, lon_deg=149.165230, alt_m=584.0),  # Canberra
    Origin(lat_deg=69.65, lon_deg=18.96, alt_m=10.0),              # Tromso, high latitude
    Origin(lat_deg=0.0, lon_deg=-179.999, alt_m=0.0),              # next to the antimeridian
    Origin(lat_deg=89.99, lon_deg=0.0, alt_m=2800.0),              # next to the pole
]

origins = st.builds(
    lambda lat, lon, alt: Origin(lat_deg=lat, lon_deg=lon, alt_m=alt),
    st.floats(*limits.LAT_RANGE_DEG), st.floats(*limits.LON_RANGE_DEG),
    st.floats(limits.MIN_ALT_M, limits.MAX_ALT_M))
offsets = st.floats(-limits.MAX_OFFSET_M, limits.MAX_OFFSET_M)
altitudes = st.floats(limits.MIN_ALT_M, limits.MAX_ALT_M)


@settings(max_examples=300, deadline=None)
@given(origin=st.one_of(st.sampled_from(ORIGINS), origins), e=offsets, n=offsets, u=altitudes)
def test_enu_wgs84_enu_round_trip_to_the_millimetre_within_the_input_limits(origin, e, n, u):
    lla = enu_to_wgs84([[e, n, u]], origin)
    assert lla[0, 2] == u  # the up is the relative altitude, exactly
    back = wgs84_to_enu(lla, origin)[0]
    assert np.allclose(back, [e, n, u], atol=1e-3, rtol=0), back - [e, n, u]


@settings(max_examples=200, deadline=None)
@given(origin=st.sampled_from(ORIGINS), e=offsets, n=offsets, u=altitudes)
def test_the_inverse_is_the_point_of_that_latitude_and_longitude(origin, e, n, u):
    lat, lon, _ = enu_to_wgs84([[e, n, 0.0]], origin)[0]
    p = wgs84_to_enu([[lat, lon, u]], origin)[0]
    assert p[2] == u
    lat2, lon2, _ = pymap3d.enu2geodetic(*p, origin.lat_deg, origin.lon_deg, origin.alt_m)
    # 1e-9 degrees is at most 0.1 mm
    assert abs(lat2 - lat) < 1e-9
    assert abs((lon2 - lon + 180.0) % 360.0 - 180.0) * np.cos(np.radians(lat)) < 1e-9


def test_altitude_is_the_up_coordinate_not_the_ellipsoidal_height():
    o = ORIGINS[0]
    lla = enu_to_wgs84([[5000.0, 0.0, 50.0]], o)[0]
    assert lla[2] == 50.0
    # The tangent plane rises above the ellipsoid: pymap3d's h exceeds origin + up by ~2 m.
    _, _, h = pymap3d.enu2geodetic(5000.0, 0.0, 50.0, o.lat_deg, o.lon_deg, o.alt_m)
    assert 1.5 < h - (o.alt_m + 50.0) < 2.5


def test_a_point_of_the_ellipsoid_far_away_is_below_the_plane():
    """A latitude and longitude at the origin's ellipsoidal height is not up 0: at 100 km the
    ellipsoid is 785 m below the tangent plane, so its up is about -785 m."""
    o = ORIGINS[0]
    lat, lon, _ = enu_to_wgs84([[100_000.0, 0.0, 0.0]], o)[0]
    _, _, u = pymap3d.geodetic2enu(lat, lon, o.alt_m, o.lat_deg, o.lon_deg, o.alt_m)
    assert -800 < u < -770
    assert np.allclose(wgs84_to_enu([[lat, lon, 0.0]], o), [[100_000.0, 0.0, 0.0]], atol=1e-6)


def test_latitude_longitude_are_pymap3ds():
    o = ORIGINS[1]
    pts = np.array([[100.0, -250.0, 20.0], [-3000.0, 1200.0, 80.0]])
    lla = enu_to_wgs84(pts, o)
    lat, lon, _ = pymap3d.enu2geodetic(pts[:, 0], pts[:, 1], pts[:, 2], o.lat_deg, o.lon_deg,
                                       o.alt_m)
    assert np.array_equal(lla[:, 0], lat) and np.array_equal(lla[:, 1], lon)


@pytest.mark.parametrize("func", [enu_to_wgs84, wgs84_to_enu])
@pytest.mark.parametrize("rows, shape", [
    ([1.0, 2.0, 3.0], (1, 3)),
    ([[1.0, 2.0, 3.0]], (1, 3)),
    (np.zeros((4, 3)), (4, 3)),
    (np.zeros((0, 3)), (0, 3)),
])
def test_shapes_and_dtypes(func, rows, shape):
    out = func(rows, ORIGINS[0])
    assert out.shape == shape and out.dtype == np.float64


@pytest.mark.parametrize("func", [enu_to_wgs84, wgs84_to_enu])
def test_inputs_are_not_modified(func):
    pts = np.array([[1.0, 2.0, 3.0]])
    copy = pts.copy()
    out = func(pts, ORIGINS[0])
    out[:] = 0.0
    assert np.array_equal(pts, copy)


@pytest.mark.parametrize("func", [enu_to_wgs84, wgs84_to_enu])
@pytest.mark.parametrize("rows", [[[1.0, 2.0]], [[[1.0, 2.0, 3.0]]], [["a", 1, 2]], "x"])
def test_bad_shapes_are_refused_with_one_line(func, rows):
    with pytest.raises(ScenarioError, match=r"expected \(N, 3\)") as err:
        func(rows, ORIGINS[0])
    assert "\n" not in str(err.value)


@pytest.mark.parametrize("func", [enu_to_wgs84, wgs84_to_enu])
def test_an_origin_without_coordinates_is_refused(func):
    with pytest.raises(ScenarioError, match="origin: expected an Origin"):
        func([[0.0, 0.0, 0.0]], None)
