"""planner.limits: every model refuses values beyond the limits, naming the field, the value and
the limit, in one line; values at the limits are accepted."""

from __future__ import annotations

import numpy as np
import pytest

from planner import Obstacle, Origin, Plan, PlanFileError, Scenario, ScenarioError, limits
from planner.geojson import scenario_from_geojson

BOX = [[40.0, -10.0], [60.0, -10.0], [60.0, 10.0], [40.0, 10.0]]
HUGE_INT = 10**400  # too large for a float


def scenario_dict(**changes):
    d = {"start": [0.0, 0.0, 20.0], "target": [100.0, 0.0, 20.0], "clearance": 2.0,
         "min_alt": 5.0, "max_alt": 300.0,
         "obstacles": [{"id": 3, "footprint": BOX, "base": 0.0, "top": 50.0}]}
    d.update(changes)
    return d


def obstacle_dict(**changes):
    o = {"id": 3, "footprint": BOX, "base": 0.0, "top": 50.0}
    o.update(changes)
    return scenario_dict(obstacles=[o])


def fp_with(vertex, value, axis=0):
    fp = [list(p) for p in BOX]
    fp[vertex][axis] = value
    return fp


OFFSET = "(planner.limits.MAX_OFFSET_M)"
ALT = "(planner.limits.MIN_ALT_M, planner.limits.MAX_ALT_M)"


def one_line_error(build, d, error=ScenarioError):
    with pytest.raises(error) as err:
        build(d)
    msg = str(err.value)
    assert "\n" not in msg and len(msg) < 400, msg
    return msg


@pytest.mark.parametrize("d, words", [
    (obstacle_dict(footprint=fp_with(2, 1e9)),
     ["obstacle 3: footprint vertex 2 x 1e+09 m is beyond the limit of 100 km from the origin "
      + OFFSET]),
    (obstacle_dict(footprint=fp_with(1, -100_000.5, axis=1)),
     ["obstacle 3: footprint vertex 1 y", "-100000", OFFSET]),
    (obstacle_dict(footprint=fp_with(0, 1e308)), ["vertex 0 x", "1e+308", OFFSET]),
    (obstacle_dict(footprint=fp_with(0, HUGE_INT)),
     ["vertex 0 x", "an integer of about 401 digits", "too large for a float"]),
    (obstacle_dict(base=-1e308, top=1e308), ["obstacle 3: base -1e+308 m", ALT]),
    (obstacle_dict(top=1e30), ["obstacle 3: top 1e+30 m", ALT]),
    (obstacle_dict(base=-1000.5), ["obstacle 3: base -1000.5 m", ALT]),
    (obstacle_dict(top=HUGE_INT), ["obstacle 3: top", "about 401 digits"]),
    (scenario_dict(target=[1e9, 0.0, 20.0]), ["target[0] 1e+09 m", OFFSET]),
    (scenario_dict(start=[0.0, 1e200, 20.0]), ["start[1] 1e+200 m", OFFSET]),
    (scenario_dict(start=[0.0, 0.0, -500.0], min_alt=-2000.0), ["min_alt -2000 m", ALT]),
    (scenario_dict(target=[100.0, 0.0, 1e30], max_alt=None), ["target[2] 1e+30 m", ALT]),
    (scenario_dict(max_alt=25_000.0), ["max_alt 25000 m", ALT]),
    (scenario_dict(clearance=1e4), ["clearance 10000 m", "0 to 1000 m",
                                    "(planner.limits.MAX_CLEARANCE_M)"]),
    (scenario_dict(clearance=float("inf")), ["clearance", "inf"]),
    (scenario_dict(clearance=float("nan")), ["clearance", "nan"]),
    (scenario_dict(clearance=HUGE_INT), ["clearance", "about 401 digits"]),
    (scenario_dict(origin={"lat": 95.0, "lon": 8.0}),
     ["origin.lat 95 degrees", "-90 to 90", "(planner.limits.LAT_RANGE_DEG)"]),
    (scenario_dict(origin={"lat": 47.0, "lon": 200.0}),
     ["origin.lon 200 degrees", "-180 to 180", "(planner.limits.LON_RANGE_DEG)"]),
    (scenario_dict(origin={"lat": 47.0, "lon": 8.0, "alt": 1e30}), ["origin.alt 1e+30 m", ALT]),
    (scenario_dict(origin={"lat": HUGE_INT, "lon": 8.0}), ["origin.lat", "about 401 digits"]),
])
def test_scenario_values_beyond_the_limits_are_refused(d, words):
    msg = one_line_error(Scenario.from_dict, d)
    for w in words:
        assert w in msg, (w, msg)


def test_values_at_the_limits_are_accepted():
    m = limits.MAX_OFFSET_M
    far = [[m - 10, m - 10], [m, m - 10], [m, m], [m - 10, m]]
    s = Scenario.from_dict(scenario_dict(
        start=[-m, -m, limits.MIN_ALT_M], target=[m - 50, m - 50, limits.MAX_ALT_M],
        min_alt=limits.MIN_ALT_M, max_alt=limits.MAX_ALT_M, clearance=limits.MAX_CLEARANCE_M,
        origin={"lat": 90.0, "lon": -180.0, "alt": limits.MAX_ALT_M},
        obstacles=[{"id": 1, "footprint": far, "base": limits.MIN_ALT_M, "top": 0.0}]))
    assert s.clearance == limits.MAX_CLEARANCE_M
    assert s.obstacles[0].footprint.max() == m


def test_too_many_obstacles_are_refused_before_any_is_built():
    # the entries are not even obstacles: the count is checked first
    d = scenario_dict(obstacles=[None] * (limits.MAX_OBSTACLES + 1))
    msg = one_line_error(Scenario.from_dict, d)
    assert "100001 obstacles are more than the limit of 100000" in msg
    assert "(planner.limits.MAX_OBSTACLES)" in msg


def test_too_many_footprint_vertices_are_refused_before_they_are_read():
    n = limits.MAX_FOOTPRINT_VERTICES + 2
    d = obstacle_dict(footprint=[None] * n)
    msg = one_line_error(Scenario.from_dict, d)
    assert f"obstacle 3: {n} footprint vertices are more than the limit of 10000" in msg
    assert "(planner.limits.MAX_FOOTPRINT_VERTICES)" in msg


def test_a_footprint_of_the_largest_size_closed_is_accepted():
    n = limits.MAX_FOOTPRINT_VERTICES
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    ring = np.column_stack([500 * np.cos(t), 500 * np.sin(t)]).tolist()
    o = Obstacle(id=1, footprint=ring + [ring[0]], base=0, top=10)
    assert len(o.footprint) == n


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf"), HUGE_INT, "12",
                                 None, True, [1.0]])
@pytest.mark.parametrize("field", ["lat_deg", "lon_deg", "alt_m"])
def test_origin_needs_finite_numbers(field, bad):
    kw = {"lat_deg": 47.0, "lon_deg": 8.0, "alt_m": 400.0, field: bad}
    with pytest.raises(ScenarioError, match=r"origin\.(lat|lon|alt)") as err:
        Origin(**kw)
    assert "\n" not in str(err.value)


@pytest.mark.parametrize("waypoints, words", [
    ([[0, 0, 20], [1e9, 0, 20]], ["plan: waypoint 1 x 1e+09 m", OFFSET]),
    ([[0, 0, 20], [0, 0, -1500]], ["waypoint 1 z -1500 m", ALT]),
    ([[0, 0, 20], [0, 0, 1e30]], ["waypoint 1 z 1e+30 m", ALT]),
    ([[0, 0, 20], [0, float("nan"), 20]], ["waypoint 1 y", "nan"]),
    ([[0, 0, 20], [HUGE_INT, 0, 20]], ["waypoint 1 x", "about 401 digits"]),
    ([[0, 0, 20], ["1", "2", "3"]], ["waypoint 1 x", "expected a number", "'1'"]),
    ([[0, 0, 20], [1, 2]], ["waypoint 1 must be [x, y, z]", "[1, 2]"]),
    ({"a": [0, 0, 0]}, ["expected a list of waypoints"]),
    ("abc", ["expected a list of waypoints", "'abc'"]),
    ([[0, 0, 20]], ["at least 2", "got 1"]),
])
def test_plan_waypoints_are_checked(waypoints, words):
    msg = one_line_error(lambda w: Plan(waypoints=w, planner="x"), waypoints, PlanFileError)
    for w in words:
        assert w in msg, (w, msg)


def test_too_many_waypoints_are_refused():
    w = np.zeros((limits.MAX_WAYPOINTS + 1, 3))
    msg = one_line_error(lambda w: Plan(waypoints=w, planner="x"), w, PlanFileError)
    assert "(planner.limits.MAX_WAYPOINTS)" in msg


def geojson(*, ring=None, start=None):
    ring = ring or [[8.0, 47.0], [8.001, 47.0], [8.001, 47.001], [8.0, 47.001], [8.0, 47.0]]
    return {"type": "FeatureCollection",
            "properties": {"origin": {"lat": 46.9995, "lon": 7.9995, "alt": 400.0}},
            "features": [
                {"type": "Feature", "properties": {"id": 5, "height": 30},
                 "geometry": {"type": "Polygon", "coordinates": [ring]}},
                {"type": "Feature", "properties": {"role": "start"},
                 "geometry": {"type": "Point", "coordinates": start or [7.9996, 46.9996, 20]}},
                {"type": "Feature", "properties": {"role": "target"},
                 "geometry": {"type": "Point", "coordinates": [8.002, 47.002, 20]}}]}


def test_valid_geojson_loads():
    s = scenario_from_geojson(geojson())
    assert [o.id for o in s.obstacles] == [5]


@pytest.mark.parametrize("gj, words", [
    (geojson(ring=[[200.0, 47.0], [8.001, 47.0], [8.001, 47.001]]),
     ["obstacle 5: position 0 lon 200 degrees", "(planner.limits.LON_RANGE_DEG)"]),
    (geojson(ring=[[8.0, 95.0], [8.001, 47.0], [8.001, 47.001]]),
     ["obstacle 5: position 0 lat 95 degrees", "(planner.limits.LAT_RANGE_DEG)"]),
    (geojson(ring=[[8.0, 47.0], ["8.001", "47.0"], [8.001, 47.001]]),
     ["obstacle 5: position 1 lon", "expected a number", "'8.001'"]),
    (geojson(ring=[[8.0, 47.0], {"lon": 8}, [8.001, 47.001]]),
     ["obstacle 5: position 1 must be [lon, lat]"]),
    (geojson(start=["7.9996", "46.9996", "20"]), ["geojson: start lon", "expected a number"]),
    (geojson(start=[7.9996, 46.9996, 1e30]), ["geojson: start alt 1e+30 m", ALT]),
    (geojson(start=[7.9996, 95.0, 20]), ["geojson: start lat 95 degrees"]),
    # a ring 1000 km from the origin: beyond 100 km in ENU metres
    (geojson(ring=[[18.0, 47.0], [18.001, 47.0], [18.001, 47.001]]),
     ["obstacle 5: footprint vertex 0 x", OFFSET]),
])
def test_geojson_positions_are_checked_before_geodesy(gj, words):
    msg = one_line_error(scenario_from_geojson, gj)
    for w in words:
        assert w in msg, (w, msg)


@pytest.mark.parametrize("mutate, words", [
    (lambda g: g.update(properties="a string"), ["'properties' must be an object", "'a string'"]),
    (lambda g: g.update(properties=[1, 2]), ["'properties' must be an object", "[1, 2]"]),
    (lambda g: g["features"][0].update(properties="x"), ["feature 0: 'properties' must be"]),
    (lambda g: g["features"][0].update(properties=[["id", 1]]), ["feature 0: 'properties'"]),
    (lambda g: g["features"][0]["properties"].update(id=[1]), ["feature 0: id must be"]),
    (lambda g: g["features"][0]["geometry"].update(type=["Polygon"]),
     ["unsupported geometry type ['Polygon']"]),
    (lambda g: g["features"][1]["properties"].update(role=["start"]), ["missing start"]),
])
def test_geojson_members_of_the_wrong_type_are_refused(mutate, words):
    gj = geojson()
    mutate(gj)
    msg = one_line_error(scenario_from_geojson, gj)
    for w in words:
        assert w in msg, (w, msg)


def test_too_many_geojson_polygons_are_refused_while_counting():
    parts = [[[[8.0, 47.0], [8.001, 47.0], [8.001, 47.001]]]] * (limits.MAX_OBSTACLES + 1)
    gj = geojson()
    gj["features"][0]["geometry"] = {"type": "MultiPolygon", "coordinates": parts}
    msg = one_line_error(scenario_from_geojson, gj)
    assert "(planner.limits.MAX_OBSTACLES)" in msg


@pytest.mark.parametrize("value, shown", [
    (10**5000, "an integer of about 5001 digits"),
    ([[[[[[[[1]]]]]]]], "[[[...]]]"),
    ("line\nbreak", "'line\\nbreak'"),
    ("x" * 10_000, "..."),
], ids=["int-5001-digits", "nested", "newline", "long-string"])
def test_values_in_messages_are_short_and_on_one_line(value, shown):
    msg = one_line_error(Scenario.from_dict, scenario_dict(start=value))
    assert msg.startswith("start: expected [x, y, z]")
    assert shown in msg


def test_a_deeply_nested_value_is_described_without_recursing():
    deep: list = []
    for _ in range(100_000):
        deep = [deep]
    msg = one_line_error(Scenario.from_dict, scenario_dict(start=deep))
    assert msg.startswith("start: expected [x, y, z]")
