"""The independent path check: distances, crossings, altitude bounds, endpoints."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner import Obstacle, Scenario, VerificationError
from planner.verify import segment_segment_distance, verify_path

BOX = [[40.0, -10.0], [60.0, -10.0], [60.0, 10.0], [40.0, 10.0]]


def scen(clearance=2.0, **kw):
    o = Obstacle(id=9, footprint=BOX, base=0.0, top=50.0)
    d = {"start": [0.0, 0.0, 20.0], "target": [100.0, 0.0, 20.0], "obstacles": (o,),
         "clearance": clearance, "min_alt": 5.0, "max_alt": 300.0}
    d.update(kw)
    return Scenario(**d)


def test_straight_through_the_box_fails_and_names_it():
    with pytest.raises(VerificationError, match="obstacle 9"):
        verify_path(scen(), [[0, 0, 20], [100, 0, 20]])


def test_crossing_with_zero_clearance_fails_but_touching_passes():
    s = scen(clearance=0.0)
    with pytest.raises(VerificationError, match="passes through obstacle 9"):
        verify_path(s, [[0, 0, 20], [50, 0, 20], [100, 0, 20]])
    # along the wall y = -10, and over the roof at exactly 50 m
    verify_path(s, [[0, 0, 20], [40, -10, 20], [60, -10, 20], [100, 0, 20]])
    verify_path(s, [[0, 0, 20], [40, 0, 50], [60, 0, 50], [100, 0, 20]])


def test_too_close_fails_with_the_distance():
    path = [[0, 0, 20], [0, -11, 20], [100, -11, 20], [100, 0, 20]]
    with pytest.raises(VerificationError, match=r"1\.0000 m from obstacle 9, closer than the "
                                                r"clearance 2 m"):
        verify_path(scen(), path)
    rep = verify_path(scen(clearance=1.0), path)
    assert rep.min_distance_m == pytest.approx(1.0)
    assert rep.closest_obstacle == 9


def test_over_a_corner_edge_uses_the_edge_distance():
    # a segment passing above the roof edge x = 60 diagonally: nearest to the top ring edge
    path = [[0, 0, 20], [0, 0, 53], [100, 0, 53], [100, 0, 20]]
    rep = verify_path(scen(clearance=2.0), path)
    assert rep.min_distance_m == pytest.approx(3.0)


def test_altitude_bounds_and_endpoints():
    s = scen()
    with pytest.raises(VerificationError, match="below min_alt 5"):
        verify_path(s, [[0, 0, 20], [0, -30, 4], [100, 0, 20]])
    with pytest.raises(VerificationError, match="above max_alt 300"):
        verify_path(s, [[0, 0, 20], [50, 0, 301], [100, 0, 20]])
    with pytest.raises(VerificationError, match="not at the start"):
        verify_path(s, [[0, 1e-3, 20], [0, -30, 20], [100, -30, 20], [100, 0, 20]])
    with pytest.raises(VerificationError, match="not at the target"):
        verify_path(s, [[0, 0, 20], [0, -30, 20], [100, -30, 20]])


seg = st.tuples(*[st.floats(-10, 10, allow_nan=False)] * 6)


@settings(max_examples=100, deadline=None)
@given(seg, seg)
def test_segment_distance_against_sampling(s1, s2):
    p1, q1 = np.array(s1[:3]), np.array(s1[3:])
    p2, q2 = np.array(s2[:3]), np.array(s2[3:])
    d = segment_segment_distance(p1[None], q1[None], p2[None], q2[None])[0]
    t = np.linspace(0, 1, 401)
    a = p1 + t[:, None] * (q1 - p1)
    b = p2 + t[:, None] * (q2 - p2)
    sampled = np.min(np.linalg.norm(a[:, None] - b[None], axis=2))
    step = max(np.linalg.norm(q1 - p1), np.linalg.norm(q2 - p2)) / 400
    assert d <= sampled + 1e-9
    assert d >= sampled - step - 1e-9
    assert math.isfinite(d)
