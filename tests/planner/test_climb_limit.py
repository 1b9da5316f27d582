"""The scenario's optional climb and descent limits: validation, files, and the path check."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from planner import Obstacle, Origin, Plan, Scenario, ScenarioError, VerificationError
from planner.geojson import geojson_document, scenario_from_geojson
from planner.io import load_scenario, save_scenario
from planner.verify import SLOPE_TOL_DEG, check_segments, check_slopes, verify_path

BOX = [[40.0, -10.0], [60.0, -10.0], [60.0, 10.0], [40.0, 10.0]]


def base_dict(**changes) -> dict:
    d = {"name": "slopes", "start": [0.0, 0.0, 20.0], "target": [100.0, 0.0, 20.0],
         "clearance": 2.0, "min_alt": 5.0, "max_alt": 300.0,
         "obstacles": [{"id": 9, "footprint": BOX, "base": 0.0, "top": 10.0}]}
    d.update(changes)
    return d


def path_scenario(path, **limits) -> Scenario:
    """A scenario from the path's first to its last point, among no obstacles."""
    w = np.asarray(path, dtype=float)
    return Scenario(start=w[0], target=w[-1], min_alt=0.0, **limits)


def bend(first_leg, slope_deg, *, z0=50.0):
    """A level first leg along x, then a second one 50 m across horizontally (towards
    (30, 40)) at ``slope_deg`` above the horizontal (negative: below)."""
    dz = 50.0 * math.tan(math.radians(slope_deg))
    return [[0.0, 0.0, z0], [first_leg, 0.0, z0], [first_leg + 30.0, 40.0, z0 + dz]]


# -- validation ---------------------------------------------------------------------------------

BAD = [0, 0.0, -5, 91, 90.0001, "x", float("nan"), float("inf"), True, [30], 10**400]


@pytest.mark.parametrize("key", ["max_climb_deg", "max_descent_deg"])
@pytest.mark.parametrize("value", BAD, ids=repr)
def test_a_bad_limit_is_one_scenario_error_naming_the_field_and_the_value(key, value):
    with pytest.raises(ScenarioError) as info:
        Scenario(start=[0, 0, 20], target=[100, 0, 20], **{key: value})
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(key)
    if isinstance(value, (int, float)) and not isinstance(value, bool) and abs(value) < 1e9:
        assert f"{value:g}" in message
    elif isinstance(value, (str, bool)):
        assert repr(value) in message


@pytest.mark.parametrize("key", ["max_climb_deg", "max_descent_deg"])
def test_the_limits_of_the_limit_are_named(key):
    with pytest.raises(ScenarioError, match=rf"^{key} 91 degrees .*above 0 up to 90 degrees"):
        Scenario(start=[0, 0, 20], target=[100, 0, 20], **{key: 91})
    with pytest.raises(ScenarioError, match=rf"^{key}: expected a number, got True"):
        Scenario(start=[0, 0, 20], target=[100, 0, 20], **{key: True})
    with pytest.raises(ScenarioError, match=rf"^{key}: must be finite, got nan"):
        Scenario(start=[0, 0, 20], target=[100, 0, 20], **{key: float("nan")})


def test_a_bad_limit_in_a_file_names_the_file_and_the_field(tmp_path):
    path = tmp_path / "s.json"
    path.write_text(json.dumps(base_dict(max_descent_deg=-5)))
    with pytest.raises(ScenarioError, match=r"s\.json: max_descent_deg -5 degrees"):
        load_scenario(path)


@pytest.mark.parametrize("climb, descent", [(1e-9, None), (90, None), (None, 90), (45, 12.5),
                                            (np.float32(30.0), np.int64(20))])
def test_good_limits_are_kept_as_floats(climb, descent):
    s = Scenario(start=[0, 0, 20], target=[100, 0, 20], max_climb_deg=climb,
                 max_descent_deg=descent)
    for got, given in ((s.max_climb_deg, climb), (s.max_descent_deg, descent)):
        if given is None:
            assert got is None
        else:
            assert type(got) is float and got == float(given)


def test_unset_limits_are_none():
    s = Scenario(start=[0, 0, 20], target=[100, 0, 20])
    assert s.max_climb_deg is None and s.max_descent_deg is None


def test_endpoints_that_no_path_within_the_limit_joins_are_not_an_input_error():
    # 180 m up over 1 m across: no path climbs that at 10 degrees, but that is the planner's
    # answer (no path), not a fault of the scenario
    s = Scenario(start=[0, 0, 20], target=[1, 0, 200], max_climb_deg=10, max_descent_deg=10)
    assert s.max_climb_deg == 10.0


# -- dict, JSON and GeoJSON ---------------------------------------------------------------------

def test_without_the_limits_to_dict_has_no_new_keys():
    d = base_dict()
    s = Scenario.from_dict(d)
    assert s.to_dict() == d
    bare = Scenario(start=[0, 0, 20], target=[100, 0, 20]).to_dict()
    assert set(bare) == {"name", "start", "target", "clearance", "min_alt", "obstacles"}


@pytest.mark.parametrize("limits", [{"max_climb_deg": 30.0},
                                    {"max_descent_deg": 12.5},
                                    {"max_climb_deg": 30.0, "max_descent_deg": 12.5}])
def test_dict_round_trip_writes_only_the_limits_set(limits):
    d = base_dict(**limits)
    s = Scenario.from_dict(d)
    out = s.to_dict()
    assert {k: out[k] for k in ("max_climb_deg", "max_descent_deg") if k in out} == limits
    assert set(out) == set(d)
    assert Scenario.from_dict(out) == s
    assert Scenario.from_dict(json.loads(json.dumps(out))) == s


def test_null_limits_in_a_file_are_no_limits():
    s = Scenario.from_dict(base_dict(max_climb_deg=None, max_descent_deg=None))
    assert s.max_climb_deg is None and s.max_descent_deg is None
    assert "max_climb_deg" not in s.to_dict()


def test_equality_sees_the_limits():
    s = Scenario.from_dict(base_dict())
    assert s.replace(max_climb_deg=30) != s
    assert s.replace(max_climb_deg=30) == s.replace(max_climb_deg=30.0)
    assert s.replace(max_climb_deg=30) != s.replace(max_climb_deg=30, max_descent_deg=30)


def test_replace_keeps_and_changes_the_limits():
    s = Scenario.from_dict(base_dict(max_climb_deg=30.0, max_descent_deg=12.5))
    kept = s.replace(clearance=3.0)
    assert (kept.max_climb_deg, kept.max_descent_deg) == (30.0, 12.5)
    dropped = s.replace(max_climb_deg=None)
    assert (dropped.max_climb_deg, dropped.max_descent_deg) == (None, 12.5)
    with pytest.raises(ScenarioError, match="max_climb_deg 0 degrees"):
        s.replace(max_climb_deg=0)


@pytest.mark.parametrize("limits", [{}, {"max_climb_deg": 30.0},
                                    {"max_climb_deg": 30.0, "max_descent_deg": 12.5}])
def test_save_and_load_round_trip(limits, tmp_path):
    s = Scenario.from_dict(base_dict(**limits))
    path = tmp_path / "s.json"
    save_scenario(s, path)
    back = load_scenario(path)
    assert back == s
    assert (back.max_climb_deg, back.max_descent_deg) == (s.max_climb_deg, s.max_descent_deg)
    written = json.loads(path.read_text())
    assert {k for k in ("max_climb_deg", "max_descent_deg") if k in written} == set(limits)


def test_geojson_carries_the_limits():
    origin = Origin(lat_deg=47.397742, lon_deg=8.545594, alt_m=488.0)
    s = Scenario(start=[0, 0, 20], target=[300, 10, 40], origin=origin, max_climb_deg=30,
                 max_descent_deg=12.5,
                 obstacles=[Obstacle(id=1, footprint=BOX, base=0.0, top=10.0)])
    doc = geojson_document(Plan(waypoints=[s.start, s.target], planner="x", origin=origin),
                           scenario=s)
    assert doc["properties"]["max_climb_deg"] == 30.0
    assert doc["properties"]["max_descent_deg"] == 12.5
    back = scenario_from_geojson(json.loads(json.dumps(doc)))
    assert (back.max_climb_deg, back.max_descent_deg) == (30.0, 12.5)
    plain = geojson_document(Plan(waypoints=[s.start, s.target], planner="x", origin=origin),
                             scenario=s.replace(max_climb_deg=None, max_descent_deg=None))
    assert "max_climb_deg" not in plain["properties"]
    assert "max_descent_deg" not in plain["properties"]


# -- the path check -----------------------------------------------------------------------------

def test_a_30_degree_climb_passes_a_45_degree_limit_and_is_reported():
    path = bend(100.0, 30.0)
    report = verify_path(path_scenario(path, max_climb_deg=45), path)
    assert report.max_climb_deg_seen == pytest.approx(30.0, abs=1e-9)
    assert report.max_descent_deg_seen == 0.0


def test_a_30_degree_climb_fails_a_20_degree_limit_at_segment_1():
    path = bend(100.0, 30.0)
    with pytest.raises(VerificationError) as info:
        verify_path(path_scenario(path, max_climb_deg=20), path)
    message = str(info.value)
    assert message.startswith("segment 1 [100.0, 0.0, 50.0] -> [130.0, 40.0, 78.868] climbs at "
                              "30.0000 degrees")
    assert "max_climb_deg 20 degrees" in message


def test_a_30_degree_descent_passes_45_and_fails_20_at_segment_1():
    path = bend(100.0, -30.0)
    report = verify_path(path_scenario(path, max_descent_deg=45), path)
    assert report.max_descent_deg_seen == pytest.approx(30.0, abs=1e-9)
    assert report.max_climb_deg_seen == 0.0
    with pytest.raises(VerificationError) as info:
        verify_path(path_scenario(path, max_descent_deg=20), path)
    message = str(info.value)
    assert message.startswith("segment 1 [100.0, 0.0, 50.0] -> [130.0, 40.0, 21.132] descends at "
                              "30.0000 degrees")
    assert "max_descent_deg 20 degrees" in message


def test_each_limit_applies_only_to_its_direction():
    up, down = bend(100.0, 60.0), bend(100.0, -60.0, z0=150.0)
    verify_path(path_scenario(up, max_descent_deg=10), up)  # no climb limit
    verify_path(path_scenario(down, max_climb_deg=10), down)  # no descent limit
    with pytest.raises(VerificationError, match="segment 1 .* descends"):
        verify_path(path_scenario(down, max_climb_deg=70, max_descent_deg=50), down)


def test_the_first_segment_beyond_a_limit_is_named():
    path = [[0, 0, 50], [10, 0, 50], [20, 0, 40], [30, 0, 60], [40, 0, 30], [50, 0, 30]]
    s = path_scenario(path, max_climb_deg=30, max_descent_deg=30)
    with pytest.raises(VerificationError, match=r"^segment 1 \[10\.0, 0\.0, 50\.0\] -> "
                                                r"\[20\.0, 0\.0, 40\.0\] descends at 45\.0000"):
        verify_path(s, path)
    s = path_scenario(path, max_climb_deg=30, max_descent_deg=50)
    with pytest.raises(VerificationError, match=r"^segment 2 .* climbs at 63\.4349"):
        verify_path(s, path)
    s = path_scenario(path, max_climb_deg=70, max_descent_deg=50)
    with pytest.raises(VerificationError, match=r"^segment 3 .* descends at 71\.5651 degrees, "
                                                r"steeper than max_descent_deg 50 degrees"):
        verify_path(s, path)
    report = verify_path(path_scenario(path, max_climb_deg=70, max_descent_deg=80), path)
    assert report.max_climb_deg_seen == pytest.approx(math.degrees(math.atan2(20, 10)))
    assert report.max_descent_deg_seen == pytest.approx(math.degrees(math.atan2(30, 10)))


def test_exactly_at_the_limit_passes_and_just_beyond_fails():
    path = [[0.0, 0.0, 20.0], [10.0, 0.0, 30.0]]
    verify_path(path_scenario(path, max_climb_deg=45), path)
    verify_path(path_scenario(path, max_climb_deg=45 - 0.5 * SLOPE_TOL_DEG), path)
    with pytest.raises(VerificationError, match="segment 0"):
        verify_path(path_scenario(path, max_climb_deg=45 - 1e-4), path)


@pytest.mark.parametrize("dz", [40.0, -40.0])
def test_a_vertical_segment_is_90_degrees(dz):
    path = [[0.0, 0.0, 50.0], [0.0, 0.0, 50.0 + dz], [100.0, 0.0, 50.0 + dz]]
    key = "max_climb_deg" if dz > 0 else "max_descent_deg"
    verb = "climbs" if dz > 0 else "descends"
    for limit in (89.9, 45, 1):
        with pytest.raises(VerificationError,
                           match=rf"^segment 0 .* {verb} at 90\.0000 degrees, steeper than "
                                 rf"{key} {limit:g} degrees"):
            verify_path(path_scenario(path, **{key: limit}), path)
    report = verify_path(path_scenario(path, **{key: 90}), path)
    seen = report.max_climb_deg_seen if dz > 0 else report.max_descent_deg_seen
    assert seen == 90.0


def test_level_segments_and_repeated_points_pass_any_limit():
    path = [[0.0, 0.0, 20.0], [50.0, 0.0, 20.0], [50.0, 0.0, 20.0], [100.0, 0.0, 20.0]]
    report = verify_path(path_scenario(path, max_climb_deg=1e-3, max_descent_deg=1e-3), path)
    assert (report.max_climb_deg_seen, report.max_descent_deg_seen) == (0.0, 0.0)


def test_without_limits_the_steepest_angles_are_still_measured():
    path = [[0, 0, 50], [10, 0, 50], [20, 0, 40], [30, 0, 60], [40, 0, 30], [50, 0, 30]]
    report = verify_path(path_scenario(path), path)
    assert report.max_climb_deg_seen == pytest.approx(math.degrees(math.atan2(20, 10)))
    assert report.max_descent_deg_seen == pytest.approx(math.degrees(math.atan2(30, 10)))
    measured = check_segments(np.asarray(path, dtype=float), (), 0.0)
    assert measured.max_climb_deg_seen == report.max_climb_deg_seen
    assert measured.max_descent_deg_seen == report.max_descent_deg_seen


def test_the_slope_check_runs_with_obstacles_too():
    s = Scenario.from_dict(base_dict(max_climb_deg=20))
    # over the 10 m box with 2 m clearance: up 20 m over 20 m (45 degrees) fails the limit
    steep = [[0, 0, 20], [20, 0, 40], [100, 0, 20]]
    with pytest.raises(VerificationError, match="segment 0 .* climbs at 45.0000"):
        verify_path(s, steep)
    gentle = [[0, 0, 20], [30, 0, 12.5], [70, 0, 12.5], [100, 0, 20]]  # 2.5 m over the box
    report = verify_path(s, gentle)
    assert report.closest_obstacle == 9
    assert report.min_distance_m == pytest.approx(2.5)
    assert report.max_climb_deg_seen == pytest.approx(math.degrees(math.atan2(7.5, 30)))


# -- check_slopes on its own ---------------------------------------------------------------------

def test_check_slopes_returns_the_steepest_angles():
    climb, descent = check_slopes([[0, 0, 0], [10, 0, 10], [20, 0, 5]], 60, 30)
    assert climb == pytest.approx(45.0)
    assert descent == pytest.approx(math.degrees(math.atan2(5, 10)))
    assert check_slopes([[0, 0, 0], [10, 0, 0]]) == (0.0, 0.0)


@pytest.mark.parametrize("limit", [0, -1, 91, "x", float("nan"), True])
def test_check_slopes_refuses_a_bad_limit(limit):
    with pytest.raises(VerificationError, match="max_climb_deg"):
        check_slopes([[0, 0, 0], [10, 0, 0]], limit, None)
    with pytest.raises(VerificationError, match="max_descent_deg"):
        check_slopes([[0, 0, 0], [10, 0, 0]], None, limit)


def test_check_slopes_refuses_what_it_cannot_measure():
    with pytest.raises(VerificationError, match="non-finite"):
        check_slopes([[0, 0, 0], [10, 0, float("nan")]], 30, 30)
    with pytest.raises(VerificationError, match="N >= 2"):
        check_slopes([[0, 0, 0]], 30, 30)
