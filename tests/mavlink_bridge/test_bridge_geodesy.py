"""Geodesy: ENU <-> WGS84 round trips to the millimetre, and degE7 rounding."""

from __future__ import annotations

import math

import numpy as np
import pymap3d
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mavlink_bridge.geodesy import deg_to_e7, e7_to_deg, enu_to_wgs84, wgs84_to_enu
from planner import Origin

ORIGINS = [
    Origin(lat_deg=47.397742, lon_deg=8.545594, alt_m=488.0),   # Zurich
    Origin(lat_deg=-35.363261, lon_deg=149.165230, alt_m=584.0),  # Canberra
    Origin(lat_deg=69.65, lon_deg=18.96, alt_m=10.0),              # Tromso, high latitude
    Origin(lat_deg=0.0, lon_deg=-179.999, alt_m=0.0),              # next to the antimeridian
]


@settings(max_examples=60, deadline=None)
@given(origin=st.sampled_from(ORIGINS),
       e=st.floats(-10_000, 10_000), n=st.floats(-10_000, 10_000), u=st.floats(-100, 3000))
def test_enu_wgs84_round_trip_to_the_millimetre(origin, e, n, u):
    lla = enu_to_wgs84([[e, n, u]], origin)
    back = wgs84_to_enu(lla, origin)[0]
    assert np.allclose(back, [e, n, u], atol=1e-3, rtol=0)


def test_altitude_is_the_up_coordinate_not_the_ellipsoidal_height():
    o = ORIGINS[0]
    lla = enu_to_wgs84([[5000.0, 0.0, 50.0]], o)[0]
    assert lla[2] == 50.0
    # The tangent plane rises above the ellipsoid: pymap3d's h exceeds origin + up by ~2 m.
    _, _, h = pymap3d.enu2geodetic(5000.0, 0.0, 50.0, o.lat_deg, o.lon_deg, o.alt_m)
    assert 1.5 < h - (o.alt_m + 50.0) < 2.5


def test_latitude_longitude_are_pymap3ds():
    o = ORIGINS[1]
    pts = np.array([[100.0, -250.0, 20.0], [-3000.0, 1200.0, 80.0]])
    lla = enu_to_wgs84(pts, o)
    lat, lon, _ = pymap3d.enu2geodetic(pts[:, 0], pts[:, 1], pts[:, 2], o.lat_deg, o.lon_deg,
                                       o.alt_m)
    assert np.array_equal(lla[:, 0], lat) and np.array_equal(lla[:, 1], lon)


def test_inputs_are_not_modified():
    pts = np.array([[1.0, 2.0, 3.0]])
    copy = pts.copy()
    wgs84_to_enu(enu_to_wgs84(pts, ORIGINS[0]), ORIGINS[0])
    assert np.array_equal(pts, copy)


@pytest.mark.parametrize("deg, e7", [
    (1.23456789, 12345679),      # truncation would give 12345678
    (-1.23456789, -12345679),    # truncation would give -12345678
    (47.39774204, 473977420),
    (0.0, 0),
    (179.99999999, 1800000000),
    (-90.0, -900000000),
])
def test_deg_to_e7_rounds_to_nearest(deg, e7):
    assert deg_to_e7(deg) == e7


def test_deg_to_e7_rejects_non_finite():
    with pytest.raises(ValueError, match="not finite"):
        deg_to_e7(math.nan)


@settings(max_examples=60, deadline=None)
@given(e=st.floats(-5000, 5000), n=st.floats(-5000, 5000))
def test_degE7_quantisation_moves_a_point_by_less_than_a_centimetre(e, n):
    o = ORIGINS[0]
    lat, lon, up = enu_to_wgs84([[e, n, 30.0]], o)[0]
    q = [[e7_to_deg(deg_to_e7(lat)), e7_to_deg(deg_to_e7(lon)), up]]
    back = wgs84_to_enu(q, o)[0]
    # Half a degE7 step: 5.6 mm of latitude, less of longitude.
    assert np.hypot(back[0] - e, back[1] - n) < 0.0075
