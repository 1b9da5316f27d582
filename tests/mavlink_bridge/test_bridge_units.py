"""MAVLink's units: degE7 rounding, and what the quantisation costs in metres."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mavlink_bridge.units import amsl_m, deg_to_e7, e7_to_deg
from planner import Origin
from planner.geodesy import enu_to_wgs84, wgs84_to_enu

ORIGIN = Origin(lat_deg=47.397742, lon_deg=8.545594, alt_m=488.0)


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


def test_amsl_is_the_origin_altitude_plus_the_relative_altitude():
    assert amsl_m(20.0, ORIGIN) == 508.0


@settings(max_examples=60, deadline=None)
@given(e=st.floats(-5000, 5000), n=st.floats(-5000, 5000))
def test_degE7_quantisation_moves_a_point_by_less_than_a_centimetre(e, n):
    lat, lon, up = enu_to_wgs84([[e, n, 30.0]], ORIGIN)[0]
    q = [[e7_to_deg(deg_to_e7(lat)), e7_to_deg(deg_to_e7(lon)), up]]
    back = wgs84_to_enu(q, ORIGIN)[0]
    # Half a degE7 step: 5.6 mm of latitude, less of longitude.
    assert np.hypot(back[0] - e, back[1] - n) < 0.0075
