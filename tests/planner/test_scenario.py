"""Scenario model: loading, saving, GeoJSON, and one clear error for each kind of bad input."""

from __future__ import annotations

import json
import math

import numpy as np
import pymap3d
import pytest

from planner import Obstacle, Origin, Scenario, ScenarioError, load_scenario, save_scenario
from planner.geojson import scenario_from_geojson
from planner.scenario import point_prism_distance

BOX = [[40.0, -10.0], [60.0, -10.0], [60.0, 10.0], [40.0, 10.0]]


def base_dict(**changes):
    d = {
        "name": "t",
        "start": [0.0, 0.0, 20.0],
        "target": [100.0, 0.0, 20.0],
        "clearance": 2.0,
        "min_alt": 5.0,
        "max_alt": 300.0,
        "obstacles": [{"id": 1, "footprint": BOX, "base": 0.0, "top": 50.0}],
    }
    d.update(changes)
    return d


def obstacle(**changes):
    o = {"id": 7, "footprint": BOX, "base": 0.0, "top": 50.0}
    o.update(changes)
    return base_dict(obstacles=[o])


def test_load_and_save_round_trip(tmp_path):
    d = base_dict(origin={"lat": 47.39, "lon": 8.54, "alt": 488.0})
    s = Scenario.from_dict(d)
    path = tmp_path / "s.json"
    save_scenario(s, path)
    again = load_scenario(path)
    assert again == s
    assert again.origin == Origin(lat_deg=47.39, lon_deg=8.54, alt_m=488.0)
    assert again.obstacles[0].footprint.shape == (4, 2)


def test_footprints_are_stored_counter_clockwise_unclosed_and_read_only():
    cw_closed = [[40, 10], [60, 10], [60, -10], [40, -10], [40, 10]]
    s = Scenario.from_dict(obstacle(footprint=cw_closed))
    fp = s.obstacles[0].footprint
    assert len(fp) == 4
    x, y = fp[:, 0], fp[:, 1]
    assert 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) > 0
    with pytest.raises(ValueError):
        fp[0, 0] = 1.0


def test_non_convex_and_overlapping_obstacles_are_valid():
    ell = [[0, 0], [30, 0], [30, 10], [10, 10], [10, 30], [0, 30]]
    d = base_dict(start=[-20.0, -20.0, 20.0], target=[80.0, 80.0, 20.0], obstacles=[
        {"id": "L", "footprint": ell, "base": 0, "top": 40},
        {"id": "over", "footprint": [[5, 5], [20, 5], [20, 20], [5, 20]], "base": 0, "top": 60},
    ])
    s = Scenario.from_dict(d)
    assert [o.id for o in s.obstacles] == ["L", "over"]


def test_missing_optional_fields_take_defaults():
    d = base_dict()
    for key in ("clearance", "min_alt", "max_alt", "name"):
        del d[key]
    s = Scenario.from_dict(d)
    assert (s.clearance, s.min_alt, s.max_alt) == (0.0, 0.0, None)


@pytest.mark.parametrize("d, words", [
    (base_dict(start=None) | {}, ["start"]),
    ({k: v for k, v in base_dict().items() if k != "target"}, ["missing field 'target'"]),
    ({k: v for k, v in base_dict().items() if k != "obstacles"}, ["missing field 'obstacles'"]),
    (obstacle(footprint=[[0, 0], [1, 0]]), ["obstacle 7", "at least 3", "2"]),
    (obstacle(footprint=[[0, 0], [10, 10], [10, 0], [0, 10]]),
     ["obstacle 7", "not a simple polygon", "Self-intersection"]),
    (obstacle(footprint=[[0, 0], [10, 0], [20, 0]]), ["obstacle 7", "zero area"]),
    (obstacle(top=float("nan")), ["obstacle 7", "top", "nan"]),
    (obstacle(top=float("inf")), ["obstacle 7", "top", "inf"]),
    (obstacle(footprint=[[0, 0], [float("nan"), 0], [0, 1]]), ["obstacle 7", "vertex 1", "nan"]),
    (obstacle(top=0.0), ["obstacle 7", "top 0", "base 0"]),
    (obstacle(top=-5.0), ["obstacle 7", "top -5"]),
    (obstacle(top="high"), ["obstacle 7", "'high'"]),
    (obstacle(id=None), ["id must be"]),
    (base_dict(start=[50.0, 0.0, 20.0]), ["start", "inside obstacle 1"]),
    (base_dict(target=[61.0, 0.0, 20.0]), ["target", "1.00 m from obstacle 1", "clearance 2"]),
    (base_dict(start=[0.0, 0.0, 2.0]), ["start", "altitude 2", "[min_alt, max_alt] = [5, 300]"]),
    (base_dict(target=[100.0, 0.0, 400.0]), ["target", "altitude 400"]),
    (base_dict(start=[0.0, float("inf"), 20.0]), ["start[1]", "inf"]),
    (base_dict(start=[0.0, 0.0]), ["start", "[x, y, z]"]),
    (base_dict(clearance=-1.0), ["clearance", "-1"]),
    (base_dict(min_alt=100.0, max_alt=50.0), ["max_alt", "50", "min_alt 100"]),
    (base_dict(obstacles=[{"id": 3, "footprint": BOX, "top": 50},
                          {"id": 3, "footprint": [[200, 0], [210, 0], [210, 10]], "top": 9}]),
     ["obstacle 3", "duplicate id"]),
    (base_dict(obstacles=[{"id": 4, "footprint": BOX}]), ["obstacle 4", "missing field 'top'"]),
    (base_dict(origin={"lat": 95.0, "lon": 8.0}), ["origin.lat", "95"]),
    (base_dict(obstacles="none"), ["obstacles", "list"]),
])
def test_bad_input_names_the_field_and_value(d, words):
    with pytest.raises(ScenarioError) as err:
        Scenario.from_dict(d)
    msg = str(err.value)
    for w in words:
        assert w in msg, (w, msg)
    assert "\n" not in msg


def test_malformed_json_file(tmp_path):
    p = tmp_path / "bad.json"
    p.write_text('{"start": [0, 0, 20], "target": ')
    with pytest.raises(ScenarioError, match=r"bad.json: not valid JSON .* line 1 column"):
        load_scenario(p)


def test_missing_file(tmp_path):
    with pytest.raises(ScenarioError, match="no such file"):
        load_scenario(tmp_path / "nope.json")


def test_zero_clearance_allows_a_start_on_a_face_but_not_inside():
    d = base_dict(clearance=0.0, start=[40.0, 0.0, 20.0])
    assert Scenario.from_dict(d).start[0] == 40.0
    with pytest.raises(ScenarioError, match="inside obstacle 1"):
        Scenario.from_dict(base_dict(clearance=0.0, start=[41.0, 0.0, 20.0]))


def test_point_prism_distance_is_the_product_distance():
    o = Obstacle(id=1, footprint=BOX, base=10.0, top=50.0)
    pts = np.array([[50, 0, 30], [70, 0, 30], [50, 0, 54], [63, 14, 5], [30, 0, 60]], float)
    d = point_prism_distance(pts, [o])[:, 0]
    expected = [0.0, 10.0, 4.0, math.sqrt(3**2 + 4**2 + 5**2), math.hypot(10, 10)]
    np.testing.assert_allclose(d, expected, atol=1e-12)


def _geojson(origin=(47.397742, 8.545594, 488.0)):
    lat0, lon0, h0 = origin

    def ll(e, n, u=0.0):
        # the project's convention (planner.geodesy): a point's latitude and longitude are
        # those of its ENU point, up included
        lat, lon, _ = pymap3d.enu2geodetic(e, n, u, lat0, lon0, h0)
        return [lon, lat]

    ring = [ll(x, y) for x, y in BOX] + [ll(*BOX[0])]
    ell = [ll(x, y) for x, y in [[150, 0], [190, 0], [190, 10], [160, 10], [160, 40], [150, 40]]]
    return {
        "type": "FeatureCollection",
        "properties": {"name": "geo", "clearance": 2.0, "min_alt": 5.0, "max_alt": 300.0,
                       "origin": {"lat": lat0, "lon": lon0, "alt": h0}},
        "features": [
            {"type": "Feature", "properties": {"id": 1, "height": 50.0},
             "geometry": {"type": "Polygon", "coordinates": [ring]}},
            {"type": "Feature", "properties": {"id": "ell", "top": "30.5", "base": 2.0},
             "geometry": {"type": "MultiPolygon", "coordinates": [[ell + [ell[0]]]]}},
            {"type": "Feature", "properties": {"role": "start"},
             "geometry": {"type": "Point", "coordinates": ll(0.0, 0.0, 20.0) + [20.0]}},
            {"type": "Feature", "properties": {"role": "target"},
             "geometry": {"type": "Point", "coordinates": ll(100.0, 0.0, 20.0) + [20.0]}},
        ],
    }


def test_geojson_to_scenario_to_json_round_trip(tmp_path):
    gj = _geojson()
    p = tmp_path / "city.geojson"
    p.write_text(json.dumps(gj))
    s = load_scenario(p)
    assert [o.id for o in s.obstacles] == [1, "ell"]
    np.testing.assert_allclose(s.obstacles[0].footprint, BOX, atol=1e-6)
    assert s.obstacles[1].top == 30.5 and s.obstacles[1].base == 2.0
    np.testing.assert_allclose(s.start, [0, 0, 20], atol=1e-6)
    np.testing.assert_allclose(s.target, [100, 0, 20], atol=1e-6)
    out = tmp_path / "city.json"
    save_scenario(s, out)
    assert load_scenario(out) == s


def test_geojson_path_lines_are_skipped():
    gj = _geojson()
    gj["features"].append({"type": "Feature", "properties": {"name": "path"},
                           "geometry": {"type": "LineString",
                                        "coordinates": [gj["features"][2]["geometry"]["coordinates"],
                                                        gj["features"][3]["geometry"]["coordinates"]]}})
    assert [o.id for o in scenario_from_geojson(gj).obstacles] == [1, "ell"]


def test_geojson_without_origin_uses_the_vertex_mean():
    gj = _geojson()
    del gj["properties"]["origin"]
    s = scenario_from_geojson(gj)
    assert s.origin is not None
    centre = np.concatenate([o.footprint for o in s.obstacles]).mean(axis=0)
    np.testing.assert_allclose(centre, [0, 0], atol=1e-3)


@pytest.mark.parametrize("mutate, words", [
    (lambda g: g["features"][0]["properties"].pop("height"), ["obstacle 1", "height"]),
    (lambda g: g["features"].pop(2), ["missing start"]),
    (lambda g: g["features"][0]["geometry"].update(type="GeometryCollection"),
     ["obstacle 1", "GeometryCollection"]),
    (lambda g: g.update(type="Feature"), ["FeatureCollection"]),
])
def test_bad_geojson(mutate, words):
    gj = _geojson()
    mutate(gj)
    with pytest.raises(ScenarioError) as err:
        scenario_from_geojson(gj)
    for w in words:
        assert w in str(err.value)
