"""The kinematic body: straight legs within the limits, landing, wind."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sitl_mock.flight import Body, FlightLimits, Wind
from sitl_mock.geo import LocalFrame

GROUND = 488.0


def airborne(e=0.0, n=0.0, alt=GROUND + 20.0) -> Body:
    return Body(east_m=e, north_m=n, alt_m=alt, ground_alt_m=GROUND, landed=False)


def cross_track(p, a, b) -> float:
    """Distance of point p from the 3D line a-b."""
    ab = [b[i] - a[i] for i in range(3)]
    ap = [p[i] - a[i] for i in range(3)]
    cross = (ab[1] * ap[2] - ab[2] * ap[1], ab[2] * ap[0] - ab[0] * ap[2],
             ab[0] * ap[1] - ab[1] * ap[0])
    return math.sqrt(sum(c * c for c in cross)) / math.sqrt(sum(c * c for c in ab))


@settings(max_examples=60, deadline=None)
@given(st.floats(-300, 300), st.floats(-300, 300), st.floats(-15, 60),
       st.floats(1.0, 15.0), st.floats(0.5, 5.0), st.floats(0.5, 3.0))
def test_calm_legs_are_straight_within_the_limits(de, dn, dalt, speed, climb, descent):
    limits = FlightLimits(speed_m_s=speed, climb_m_s=climb, descent_m_s=descent,
                          land_slow_alt_m=0.0)
    body = airborne(alt=GROUND + 30.0)
    start = (body.east_m, body.north_m, body.alt_m)
    target = (de, dn, GROUND + 30.0 + dalt)
    dt = 0.1
    for _ in range(20000):
        before = (body.east_m, body.north_m, body.alt_m)
        left = body.fly_to(target, dt, limits)
        step_h = math.hypot(body.east_m - before[0], body.north_m - before[1])
        step_v = body.alt_m - before[2]
        assert step_h <= speed * dt + 1e-9
        assert -descent * dt - 1e-9 <= step_v <= climb * dt + 1e-9
        if math.dist(start, target) > 1e-6:
            assert cross_track((body.east_m, body.north_m, body.alt_m), start, target) < 1e-6
        if left < 1e-9:
            break
    assert body.distance_to(target) < 1e-6


def test_it_stops_on_the_ground_and_lands():
    limits = FlightLimits(descent_m_s=2.0, land_speed_m_s=0.5, land_slow_alt_m=5.0)
    body = airborne(alt=GROUND + 12.0)
    slow_steps = []
    for _ in range(1000):
        before = body.alt_m
        body.fly_to((0.0, 0.0, GROUND - 5.0), 0.1, limits)
        if before - GROUND <= 5.0:
            slow_steps.append(before - body.alt_m)
        if body.landed:
            break
    assert body.landed and body.alt_m == GROUND
    assert max(slow_steps) <= 0.5 * 0.1 + 1e-9  # the last metres at the landing speed
    assert body.velocity_m_s == (0.0, 0.0, 0.0)


def test_wind_does_not_move_a_landed_vehicle():
    body = Body(east_m=0.0, north_m=0.0, alt_m=GROUND, ground_alt_m=GROUND)
    for _ in range(100):
        body.fly_to((0.0, 0.0, GROUND), 0.1, FlightLimits(), wind=(8.0, 3.0))
    assert (body.east_m, body.north_m, body.landed) == (0.0, 0.0, True)


@pytest.mark.parametrize("wind_east", [0.0, 3.0])
def test_crosswind_pushes_the_vehicle_off_its_line(wind_east):
    limits = FlightLimits(speed_m_s=5.0)
    wind = Wind(wind_east, 0.0, seed=4)
    body = airborne()
    target = (0.0, 200.0, body.alt_m)
    worst = 0.0
    for _ in range(2000):
        if body.fly_to(target, 0.1, limits, wind=wind.step(0.1)) < 1.0:
            break
        worst = max(worst, abs(body.east_m))
    assert body.distance_to(target) < 1.0  # it still gets there
    if wind_east:
        assert worst > 1.0
    else:
        assert worst < 1e-9


def test_gusts_repeat_with_the_seed_and_differ_without():
    def series(seed):
        w = Wind(3.0, -1.0, seed=seed)
        return [w.step(0.1) for _ in range(50)]
    assert series(7) == series(7)
    assert series(7) != series(8)
    calm = Wind()
    assert calm.calm and calm.step(0.1) == (0.0, 0.0)


def test_a_wind_too_strong_cannot_be_beaten():
    limits = FlightLimits(speed_m_s=5.0, max_air_speed_m_s=6.0)
    body = airborne()
    target = (100.0, 0.0, body.alt_m)  # straight into a 10 m/s wind
    for _ in range(300):
        body.fly_to(target, 0.1, limits, wind=(-10.0, 0.0))
    assert body.east_m < 0.0


def test_bad_limits_are_refused():
    with pytest.raises(ValueError, match="speed_m_s"):
        FlightLimits(speed_m_s=0.0)


@settings(max_examples=50, deadline=None)
@given(st.floats(-5000, 5000), st.floats(-5000, 5000))
def test_local_frame_round_trip(east, north):
    frame = LocalFrame(47.397742, 8.545594, 488.0)
    lat, lon = frame.to_geodetic(east, north)
    e2, n2 = frame.to_local(lat, lon)
    assert abs(e2 - east) < 1e-3 and abs(n2 - north) < 1e-3
