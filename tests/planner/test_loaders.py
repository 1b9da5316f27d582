"""Every loader is total: it returns a valid model or raises its input error (ScenarioError, PlanFileError) with one line, never
another exception, whatever the input (hypothesis-generated JSON of any shape, mutated bundled
missions, files that are too large, too deep, not UTF-8, not JSON)."""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import planner.io
from planner import (
    Origin,
    Plan,
    PlanFileError,
    Scenario,
    ScenarioError,
    limits,
    load_plan,
    load_scenario,
)
from planner.geojson import scenario_from_geojson
from planner.io import read_json

MISSIONS = sorted((Path(__file__).resolve().parents[2] / "missions").glob("*.json"))
SETTINGS = settings(max_examples=150, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

KEYS = ["start", "target", "obstacles", "footprint", "base", "top", "id", "clearance", "min_alt",
        "max_alt", "origin", "lat", "lon", "alt", "name", "type", "features", "geometry",
        "coordinates", "properties", "role", "height", "min_height", "waypoints", "planner",
        "stats", "scenario"]
WORDS = ["FeatureCollection", "Feature", "Polygon", "MultiPolygon", "Point", "LineString",
         "start", "target", "blovl3d", "12.5", "nan", "1e400", "", "\n"]
EDGE_NUMBERS = [0, -0.0, 1, -1, 2**53 + 1, 2**63, -(2**64), 10**400, -(10**400), 10**4000,
                1e308, -1e308, 5e-324, 1e-308, float("nan"), float("inf"), -float("inf"),
                100_000, 100_000.001, -1000, -1000.001, 20_000, 20_000.001, 90, 90.0001,
                180.0001, -180.0001, 1000.0001, 1e9, 1e30, -500]

leaves = (st.none() | st.booleans() | st.integers() | st.sampled_from(EDGE_NUMBERS)
          | st.floats(allow_nan=True, allow_infinity=True) | st.floats(-200, 200)
          | st.text(max_size=12) | st.sampled_from(WORDS))
keys = st.sampled_from(KEYS) | st.text(max_size=6)
json_values = st.recursive(
    leaves, lambda kids: st.lists(kids, max_size=5) | st.dictionaries(keys, kids, max_size=6),
    max_leaves=40)


def nested(depth: int, leaf=0):
    v = leaf
    for k in range(depth):
        v = [v] if k % 2 else {"start": v}
    return v


deep_values = st.integers(1, 3000).map(nested)
numbers = st.sampled_from(EDGE_NUMBERS) | st.floats(-2e5, 2e5) | st.integers(-10**6, 10**6)
anything = json_values | deep_values | numbers


def mostly(good, junk=anything, one_in=6):
    """``good`` most of the time, else anything (a flat one_of would pick the many branches of
    ``anything`` far more often than ``good``)."""
    return st.integers(0, one_in - 1).flatmap(lambda k: junk if k == 0 else good)


xy = mostly(st.floats(-300, 300), numbers)
alt = mostly(st.floats(0, 200), numbers)
vertex = mostly(st.tuples(xy, xy).map(list))
obstacle_like = st.fixed_dictionaries(
    {"footprint": mostly(st.lists(vertex, min_size=3, max_size=6)), "top": alt},
    optional={"id": mostly(st.integers(-5, 5) | st.text(max_size=3)), "base": alt})
point3 = mostly(st.tuples(xy, xy, alt).map(list))
origin_like = mostly(st.fixed_dictionaries(
    {"lat": mostly(st.floats(-90, 90), numbers), "lon": mostly(st.floats(-180, 180), numbers)},
    optional={"alt": alt}))
scenario_like = st.fixed_dictionaries(
    {"start": point3, "target": point3,
     "obstacles": mostly(st.lists(obstacle_like, max_size=3))},
    optional={"clearance": mostly(st.floats(0, 20), numbers), "min_alt": alt, "max_alt": alt,
              "name": mostly(st.text(max_size=5)), "origin": origin_like})
lon = mostly(st.floats(7.99, 8.01), numbers)
lat = mostly(st.floats(46.99, 47.01), numbers)
position = mostly(st.tuples(lon, lat).map(list))
ring = mostly(st.lists(position, min_size=3, max_size=6))
geometry = mostly(st.one_of(
    st.fixed_dictionaries({"type": st.just("Polygon"),
                           "coordinates": mostly(st.lists(ring, min_size=1, max_size=2))}),
    st.fixed_dictionaries({"type": st.just("MultiPolygon"), "coordinates": mostly(
        st.lists(mostly(st.lists(ring, min_size=1, max_size=2)), max_size=2))}),
    st.fixed_dictionaries({"type": mostly(st.sampled_from(["Point", "LineString"])),
                           "coordinates": mostly(st.tuples(lon, lat, alt).map(list))})))
feature_like = st.fixed_dictionaries({
    "type": mostly(st.just("Feature")),
    "properties": mostly(st.fixed_dictionaries({}, optional={
        "id": mostly(st.integers(0, 5) | st.text(max_size=3)), "height": alt, "top": alt,
        "base": alt, "min_height": alt, "role": mostly(st.sampled_from(["start", "target"]))})),
    "geometry": geometry})
geojson_like = st.fixed_dictionaries(
    {"type": st.just("FeatureCollection"), "features": mostly(st.lists(feature_like, max_size=5))},
    optional={"properties": mostly(st.fixed_dictionaries({}, optional={
        "origin": origin_like, "clearance": mostly(st.floats(0, 20), numbers), "min_alt": alt,
        "max_alt": alt, "start": point3, "target": point3, "name": anything}))})
plan_like = st.fixed_dictionaries(
    {"waypoints": mostly(st.lists(point3, min_size=2, max_size=4)),
     "planner": mostly(st.just("blovl3d"))},
    optional={"stats": mostly(st.dictionaries(st.text(max_size=4), anything, max_size=3)),
              "scenario": mostly(st.text(max_size=4)), "origin": origin_like})


def within_limits(model) -> None:
    """What every successfully loaded model satisfies."""
    if isinstance(model, Scenario):
        pts = [model.start, model.target] + [np.column_stack(
            [o.footprint, np.zeros(len(o.footprint))]) for o in model.obstacles]
        alts = [model.min_alt] + [] if model.max_alt is None else [model.min_alt, model.max_alt]
        alts += [v for o in model.obstacles for v in (o.base, o.top)]
        assert 0.0 <= model.clearance <= limits.MAX_CLEARANCE_M
        assert len(model.obstacles) <= limits.MAX_OBSTACLES
        assert Scenario.from_dict(json.loads(json.dumps(model.to_dict()))) == model
    else:
        assert isinstance(model, Plan)
        pts = [model.waypoints]
        alts = model.waypoints[:, 2].tolist()
        assert math.isfinite(model.length_m)
    for p in pts:
        p = np.atleast_2d(p)
        assert np.all(np.isfinite(p)) and np.all(np.abs(p[:, :2]) <= limits.MAX_OFFSET_M)
    assert all(limits.MIN_ALT_M <= a <= limits.MAX_ALT_M for a in alts)
    origin = getattr(model, "origin", None)
    if origin is not None:
        assert isinstance(origin, Origin) and -90 <= origin.lat_deg <= 90


def total(load, arg, error=ScenarioError) -> None:
    """``load(arg)`` returns a valid model or raises ``error`` (ScenarioError for scenarios,
    PlanFileError for plans) with one line."""
    try:
        model = load(arg)
    except error as exc:
        msg = str(exc)
        assert msg and "\n" not in msg and len(msg) < 1000, msg
    else:
        within_limits(model)


@SETTINGS
@given(st.one_of(anything, scenario_like))
def test_scenario_from_dict_is_total(doc):
    total(Scenario.from_dict, doc)


@SETTINGS
@given(st.one_of(anything, geojson_like))
def test_scenario_from_geojson_is_total(doc):
    total(scenario_from_geojson, doc)


@SETTINGS
@given(st.one_of(anything, plan_like))
def test_plan_from_dict_is_total(doc):
    total(Plan.from_dict, doc, PlanFileError)


def _text(doc, data) -> str:
    """The JSON of ``doc``, sometimes cut short or with a byte changed."""
    text = json.dumps(doc, allow_nan=True)
    how = data.draw(st.sampled_from(["as is", "cut", "byte"]))
    if how == "cut" and text:
        text = text[:data.draw(st.integers(0, len(text) - 1))]
    elif how == "byte" and text:
        i = data.draw(st.integers(0, len(text) - 1))
        text = text[:i] + data.draw(st.sampled_from(list('[]{}",:0\\x'))) + text[i + 1:]
    return text


@settings(max_examples=100, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(st.one_of(json_values, scenario_like, geojson_like, plan_like), st.data())
def test_file_loaders_are_total(tmp_path_factory, doc, data):
    try:
        text = _text(doc, data)
    except (RecursionError, ValueError):  # json.dumps itself refuses (a 4000-digit int)
        return
    path = tmp_path_factory.getbasetemp() / "doc.json"
    path.write_text(text, encoding="utf-8")
    total(load_scenario, path)
    total(load_plan, path, PlanFileError)
    try:
        read_json(path)
    except ScenarioError as exc:
        assert "\n" not in str(exc)


@settings(max_examples=50, deadline=None)
@given(st.binary(max_size=200))
def test_any_bytes_are_read_or_refused(tmp_path_factory, raw):
    path = tmp_path_factory.getbasetemp() / "bytes.json"
    path.write_bytes(raw)
    total(load_scenario, path)


# -- mutated bundled missions ------------------------------------------------------------------

_MISSION_DOCS = [json.loads(p.read_text()) for p in MISSIONS]


def _locations(doc) -> list:
    """Every (container, key) in ``doc``."""
    out, stack = [], [doc]
    while stack:
        c = stack.pop()
        items = c.items() if isinstance(c, dict) else enumerate(c) if isinstance(c, list) else ()
        for k, v in items:
            out.append((c, k))
            stack.append(v)
    return out


# copies: a sampled list is one object, which a later mutation could change
replacements = numbers | anything | st.sampled_from(
    [[], {}, "", [1, 2], [1, 2, 3, 4], [[0, 0]], [[0, 0], [0, 0], [0, 0]]]).map(copy.deepcopy)


def mutate(doc, data):
    doc = copy.deepcopy(doc)
    for _ in range(data.draw(st.integers(1, 3))):
        where = _locations(doc)
        container, key = where[data.draw(st.integers(0, len(where) - 1))]
        action = data.draw(st.sampled_from(["replace", "replace", "delete", "grow"]))
        if action == "delete":
            del container[key]
        elif action == "grow" and isinstance(container, list):
            container.append(data.draw(replacements))
        else:
            container[key] = data.draw(replacements)
    return doc


def test_the_bundled_missions_are_valid():
    assert len(MISSIONS) >= 5
    for p in MISSIONS:
        within_limits(load_scenario(p))


@settings(max_examples=100, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(st.sampled_from(range(len(_MISSION_DOCS))), st.data())
def test_mutated_missions_load_or_are_refused(tmp_path_factory, which, data):
    doc = mutate(_MISSION_DOCS[which], data)
    total(Scenario.from_dict, doc)
    try:
        text = json.dumps(doc)
    except (RecursionError, ValueError):
        return
    path = tmp_path_factory.getbasetemp() / "mutated.json"
    path.write_text(text)
    total(load_scenario, path)


def _mission_geojson(doc, n=15):
    """A bundled mission with an origin as a GeoJSON FeatureCollection (its first n obstacles)."""
    import pymap3d

    o = doc["origin"]

    def ll(e, n_, h=None):
        lat, lon, _ = pymap3d.enu2geodetic(e, n_, 0.0, o["lat"], o["lon"], o["alt"])
        return [float(lon), float(lat)] + ([] if h is None else [h])

    feats = [{"type": "Feature", "properties": {"id": ob["id"], "height": ob["top"],
                                                "min_height": ob.get("base", 0.0)},
              "geometry": {"type": "Polygon",
                           "coordinates": [[ll(x, y) for x, y in ob["footprint"]]]}}
             for ob in doc["obstacles"][:n]]
    for role in ("start", "target"):
        x, y, z = doc[role]
        feats.append({"type": "Feature", "properties": {"role": role},
                      "geometry": {"type": "Point", "coordinates": ll(x, y, z)}})
    return {"type": "FeatureCollection", "features": feats,
            "properties": {"origin": o, "clearance": doc["clearance"], "name": doc["name"]}}


_GEOJSON_DOCS = [_mission_geojson(d) for d in _MISSION_DOCS if "origin" in d]


def test_the_bundled_missions_as_geojson_are_valid():
    assert _GEOJSON_DOCS
    for g in _GEOJSON_DOCS:
        within_limits(scenario_from_geojson(g))


@settings(max_examples=100, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(st.sampled_from(range(len(_GEOJSON_DOCS))), st.data())
def test_mutated_geojson_loads_or_is_refused(which, data):
    total(scenario_from_geojson, mutate(_GEOJSON_DOCS[which], data))


@pytest.fixture(scope="module")
def plan_doc():
    from planner import plan

    s = Scenario.from_dict({**_MISSION_DOCS[0], "obstacles": _MISSION_DOCS[0]["obstacles"][:20],
                            "origin": {"lat": 47.4, "lon": 8.5, "alt": 400.0}})
    return json.loads(json.dumps(plan(s).to_dict()))


@settings(max_examples=100, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_mutated_plans_load_or_are_refused(plan_doc, data):
    total(Plan.from_dict, mutate(plan_doc, data), PlanFileError)


def test_a_valid_plan_file_round_trips(tmp_path, plan_doc):
    p = tmp_path / "plan.json"
    p.write_text(json.dumps(plan_doc))
    again = load_plan(p)
    assert again.waypoints.tolist() == plan_doc["waypoints"]
    assert again.origin == Origin.from_dict(plan_doc["origin"])


# -- files: size, depth, encoding ------------------------------------------------------------

def test_a_file_over_the_size_limit_is_refused_before_it_is_read(tmp_path, monkeypatch):
    monkeypatch.setattr(planner.io, "MAX_FILE_BYTES", 1000)
    p = tmp_path / "big.json"
    p.write_text(json.dumps({"name": "x" * 2000}))
    with pytest.raises(ScenarioError, match=r"big.json: the file is \d+ bytes, more than the "
                                            r"limit of 1000 \(planner.limits.MAX_FILE_BYTES\)"):
        load_scenario(p)


def test_a_file_just_at_the_size_limit_is_read(tmp_path, monkeypatch):
    p = tmp_path / "edge.json"
    p.write_text(json.dumps(_MISSION_DOCS[0]))
    monkeypatch.setattr(planner.io, "MAX_FILE_BYTES", p.stat().st_size)
    assert load_scenario(p).name == _MISSION_DOCS[0]["name"]


@pytest.mark.skipif(not Path("/dev/zero").exists(), reason="no /dev/zero on this system")
def test_an_endless_input_is_read_only_up_to_the_limit(monkeypatch):
    monkeypatch.setattr(planner.io, "MAX_FILE_BYTES", 4096)
    with pytest.raises(ScenarioError, match="more than the limit of 4096 bytes"):
        read_json("/dev/zero")


def test_the_documented_limits():
    assert limits.MAX_FILE_BYTES == 50 * 1024 * 1024 and limits.MAX_JSON_DEPTH == 64


@pytest.mark.parametrize("depth, ok", [(64, True), (65, False), (10_000, False),
                                       (1_000_000, False)])
def test_nesting_deeper_than_the_limit_is_refused(tmp_path, depth, ok):
    p = tmp_path / "deep.json"
    p.write_text("[" * depth + "]" * depth)
    if ok:
        assert read_json(p) is not None
    else:
        with pytest.raises(ScenarioError, match=r"nested deeper than the limit of 64 levels "
                                                r"\(planner.limits.MAX_JSON_DEPTH\)"):
            load_scenario(p)


@pytest.mark.parametrize("content, words", [
    (b"\xff\xfe{}", "not UTF-8 text"),
    (b'{"start": ', "not valid JSON"),
    (b"1" * 5000, "not valid JSON"),  # more digits than Python converts
    (b"", "not valid JSON"),
    (b'{"start": [0, 0, NaN], "target": [1, 0, 0], "obstacles": []}', "start[2]: must be finite"),
    (b'[1, 2]', "expected a JSON object, got list"),
])
def test_unreadable_content_is_one_line(tmp_path, content, words):
    p = tmp_path / "x.json"
    p.write_bytes(content)
    with pytest.raises(ScenarioError) as err:
        load_scenario(p)
    assert words in str(err.value) and "\n" not in str(err.value)


@pytest.mark.parametrize("path, words", [
    ("missing.json", "no such file"),
    (".", "is a folder"),
    ("nul\0byte.json", "cannot read"),
])
def test_unreadable_paths(tmp_path, monkeypatch, path, words):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ScenarioError, match=words):
        load_scenario(path)


def test_a_path_that_is_not_a_name_is_refused():
    with pytest.raises(ScenarioError, match="expected a file name, got int"):
        read_json(3)
