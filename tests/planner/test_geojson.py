"""GeoJSON round trips: a scenario read from GeoJSON, planned and written out as GeoJSON, reads
back to the same positions within a millimetre; what the project writes, it reads back as the
same obstacles, at any distance the limits allow."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from planner import (
    Obstacle,
    Origin,
    Plan,
    PlanFileError,
    PlannerConfig,
    Scenario,
    ScenarioError,
    limits,
    load_scenario,
    plan,
)
from planner.geodesy import enu_to_wgs84, wgs84_to_enu
from planner.geojson import geojson_document, path_from_geojson, scenario_from_geojson

MM = 1e-3
ORIGIN = Origin(lat_deg=47.397742, lon_deg=8.545594, alt_m=488.0)
# degrees of latitude and longitude at ORIGIN per metre
DEG_PER_M_LAT = 1.0 / 111_200.0
DEG_PER_M_LON = DEG_PER_M_LAT / np.cos(np.radians(ORIGIN.lat_deg))


def _lonlat_box(lon: float, lat: float, half_m: float) -> list[list[float]]:
    """A closed counter-clockwise square ring of ``half_m`` around (lon, lat), in degrees."""
    dx, dy = half_m * DEG_PER_M_LON, half_m * DEG_PER_M_LAT
    ring = [[lon - dx, lat - dy], [lon + dx, lat - dy], [lon + dx, lat + dy], [lon - dx, lat + dy]]
    return [*ring, ring[0]]


def _city_geojson() -> dict:
    """Buildings given in longitude and latitude over 5 km, a start at 20 m and a target at
    150 m above the origin: far and high enough that a conversion at the origin's ellipsoidal
    height would be off by centimetres."""
    lon0, lat0 = ORIGIN.lon_deg, ORIGIN.lat_deg
    feats = []
    for k, (east, north, top) in enumerate([(800, 300, 120), (1600, 900, 200), (2400, 1500, 90),
                                            (3200, 2000, 260), (4000, 2600, 140)]):
        feats.append({"type": "Feature", "properties": {"id": k + 1, "height": top,
                                                        "min_height": 0},
                      "geometry": {"type": "Polygon", "coordinates": [_lonlat_box(
                          lon0 + east * DEG_PER_M_LON, lat0 + north * DEG_PER_M_LAT, 120.0)]}})
    for role, (east, north, alt) in (("start", (0, 0, 20.0)), ("target", (4800, 3100, 150.0))):
        feats.append({"type": "Feature", "properties": {"role": role},
                      "geometry": {"type": "Point", "coordinates": [
                          lon0 + east * DEG_PER_M_LON, lat0 + north * DEG_PER_M_LAT, alt]}})
    return {"type": "FeatureCollection", "features": feats,
            "properties": {"name": "city", "clearance": 5.0, "min_alt": 10.0, "max_alt": 400.0,
                           "origin": ORIGIN.to_dict()}}


def _assert_same_scenario(a: Scenario, b: Scenario, atol: float = MM) -> None:
    assert (a.name, a.origin, a.clearance, a.min_alt, a.max_alt) == \
        (b.name, b.origin, b.clearance, b.min_alt, b.max_alt)
    np.testing.assert_allclose(b.start, a.start, atol=atol, rtol=0)
    np.testing.assert_allclose(b.target, a.target, atol=atol, rtol=0)
    assert len(a.obstacles) == len(b.obstacles)
    for p, q in zip(a.obstacles, b.obstacles):
        assert (p.id, p.base, p.top) == (q.id, q.base, q.top)
        assert p.footprint.shape == q.footprint.shape
        np.testing.assert_allclose(q.footprint, p.footprint, atol=atol, rtol=0)


@pytest.fixture(scope="module")
def city_round_trip(tmp_path_factory):
    folder = tmp_path_factory.mktemp("geojson")
    src = folder / "city.geojson"
    src.write_text(json.dumps(_city_geojson()))
    scenario = load_scenario(src)
    p = plan(scenario, PlannerConfig())
    out = folder / "plan.geojson"
    out.write_text(json.dumps(geojson_document(p, scenario=scenario), allow_nan=False))
    return scenario, p, json.loads(out.read_text()), load_scenario(out)


def test_scenario_geojson_in_plan_geojson_out_reads_back_within_a_millimetre(city_round_trip):
    scenario, p, doc, back = city_round_trip
    _assert_same_scenario(scenario, back)
    path = wgs84_to_enu(path_from_geojson(doc), back.origin)
    assert path.shape == p.waypoints.shape
    np.testing.assert_allclose(path, p.waypoints, atol=MM, rtol=0)
    # the path's first and last waypoints are the start and target read in
    np.testing.assert_allclose(path[[0, -1]], [scenario.start, scenario.target], atol=MM, rtol=0)


def test_the_positions_written_are_the_positions_read_in(city_round_trip):
    """Back in degrees: every vertex and point of the file written is where the input had it,
    within a millimetre (the input's rings are counter-clockwise, so they keep their order)."""
    _, _, doc, _ = city_round_trip
    src = _city_geojson()
    polygons = [f for f in doc["features"] if f["geometry"]["type"] == "Polygon"]
    for f_in, f_out in zip([f for f in src["features"] if f["geometry"]["type"] == "Polygon"],
                           polygons, strict=True):
        a = np.array(f_in["geometry"]["coordinates"][0])
        b = np.array(f_out["geometry"]["coordinates"][0])
        assert a.shape == b.shape
        assert np.all(np.abs(b - a) < [MM * DEG_PER_M_LON, MM * DEG_PER_M_LAT])
    points = {f["properties"]["role"]: f["geometry"]["coordinates"] for f in doc["features"]
              if f["geometry"]["type"] == "Point"}
    for f in src["features"]:
        if f["geometry"]["type"] == "Point":
            a, b = np.array(f["geometry"]["coordinates"]), np.array(points[f["properties"]["role"]])
            assert np.all(np.abs(b - a) < [MM * DEG_PER_M_LON, MM * DEG_PER_M_LAT, 1e-9])


def test_a_high_point_far_away_reads_back_where_it_was_written():
    """The start 5 km out at 150 m: read as the point of that latitude, longitude and up. (Read
    at the origin's ellipsoidal height, as before the readers were one, it moved 12 cm: the
    ellipsoid's normal there leans 0.045 degrees from the origin's up.)"""
    s = Scenario(start=[5000.0, 0.0, 150.0], target=[0.0, 0.0, 20.0], origin=ORIGIN)
    p = Plan(waypoints=[s.start, s.target], planner="x", origin=ORIGIN)
    back = scenario_from_geojson(geojson_document(p, scenario=s))
    np.testing.assert_allclose(back.start, s.start, atol=1e-6, rtol=0)


def test_the_path_reader_names_what_is_wrong():
    doc = {"type": "FeatureCollection", "features": [
        {"type": "Feature", "geometry": {"type": "LineString", "coordinates": [[8.5, 47.3]]}}]}
    with pytest.raises(PlanFileError, match=r"f.geojson: feature 0 position 0: expected "
                                            r"\[lon, lat, alt\]"):
        path_from_geojson(doc, where="f.geojson")
    with pytest.raises(PlanFileError, match="geojson: no LineString path feature"):
        path_from_geojson({"type": "FeatureCollection", "features": []})
    with pytest.raises(PlanFileError, match="geojson: features: expected a list"):
        path_from_geojson({"type": "FeatureCollection"})


def test_a_plan_without_origin_has_no_geojson():
    with pytest.raises(PlanFileError, match="no geographic origin"):
        geojson_document(Plan(waypoints=[[0, 0, 10], [10, 0, 10]], planner="x"))


# -- anything written is read back, anywhere within the limits ---------------------------------

_far = limits.MAX_OFFSET_M - 1000.0  # room for the squares' half sides
origins = st.builds(lambda lat, lon, alt: Origin(lat_deg=lat, lon_deg=lon, alt_m=alt),
                    st.floats(-89.0, 89.0), st.floats(*limits.LON_RANGE_DEG),
                    st.floats(limits.MIN_ALT_M, limits.MAX_ALT_M))
offsets = st.floats(-_far, _far)
altitudes = st.floats(limits.MIN_ALT_M, limits.MAX_ALT_M)


@st.composite
def scenarios(draw) -> Scenario:
    origin = draw(origins)
    obstacles = []
    for k in range(draw(st.integers(0, 4))):
        cx, cy = draw(offsets), draw(offsets)
        half = draw(st.floats(1.0, 500.0))
        turn = draw(st.floats(0.0, np.pi / 2))
        c, s = np.cos(turn), np.sin(turn)
        square = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * half
        base = draw(st.floats(limits.MIN_ALT_M, limits.MAX_ALT_M - 1.0))
        top = draw(st.floats(base + 0.5, limits.MAX_ALT_M))
        obstacles.append(Obstacle(id=draw(st.sampled_from([k, f"b{k}"])),
                                  footprint=square @ [[c, s], [-s, c]] + [cx, cy],
                                  base=base, top=top))
    ids = [o.id for o in obstacles]
    assume(len(set(ids)) == len(ids))
    try:
        return Scenario(start=[draw(offsets), draw(offsets), draw(altitudes)],
                        target=[draw(offsets), draw(offsets), draw(altitudes)],
                        obstacles=obstacles, min_alt=limits.MIN_ALT_M, origin=origin,
                        name="random")
    except ScenarioError:  # the start or target inside an obstacle
        assume(False)
        raise


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(s=scenarios(), middle=st.lists(st.tuples(offsets, offsets, altitudes), max_size=5))
def test_what_the_project_writes_it_reads_back_as_the_same_obstacles(s, middle):
    p = Plan(waypoints=[s.start, *middle, s.target], planner="x", origin=s.origin)
    doc = json.loads(json.dumps(geojson_document(p, scenario=s), allow_nan=False))
    _assert_same_scenario(s, scenario_from_geojson(doc))
    np.testing.assert_allclose(wgs84_to_enu(path_from_geojson(doc), s.origin), p.waypoints,
                               atol=MM, rtol=0)


def test_the_plans_wgs84_waypoints_are_the_geodesy_modules():
    w = np.array([[0.0, 0.0, 20.0], [90_000.0, -40_000.0, 15_000.0]])
    p = Plan(waypoints=w, planner="x", origin=ORIGIN)
    assert np.array_equal(p.waypoints_wgs84(), enu_to_wgs84(w, ORIGIN))
    assert np.array_equal(p.to_dict()["waypoints_wgs84"], enu_to_wgs84(w, ORIGIN).tolist())
