"""Mission files: round trips of .plan, .waypoints, JSON and GeoJSON, and another project's
parser (pymavlink's mavwp) reading what we write. MAVSDK's .plan import is in
test_bridge_mavsdk.py, since it needs a connected system."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from mavlink_bridge.errors import BridgeInputError, MissionFileError
from mavlink_bridge.files import (
    MissionFile,
    format_of,
    read_geojson_path,
    read_items_json,
    read_mission_file,
    read_plan,
    read_waypoints,
    write_geojson,
    write_items_json,
    write_mission_file,
    write_plan,
    write_waypoints,
)
from mavlink_bridge.mission import (
    FenceOptions,
    MissionOptions,
    fence_items,
    rally_items,
    to_mission_items,
)
from mavlink_bridge.protocol import Cmd
from planner import Obstacle, Origin, Plan, Scenario, scenario_from_geojson

ORIGIN = Origin(lat_deg=47.397742, lon_deg=8.545594, alt_m=488.0)
HOME = (ORIGIN.lat_deg, ORIGIN.lon_deg, ORIGIN.alt_m)
OBSTACLES = (
    Obstacle(id=1, footprint=[[100, 100], [140, 100], [140, 130], [100, 130]], base=0, top=50),
    Obstacle(id="tower", footprint=[[300, -50], [330, -60], [340, -20], [310, 0], [290, -30]],
             base=10, top=120),
)


def sample_plan(n=12, seed=0):
    rng = np.random.default_rng(seed)
    w = np.column_stack([rng.uniform(-900, 900, n), rng.uniform(-900, 900, n),
                         rng.uniform(10, 200, n)])
    w[0] = [0.0, 0.0, 20.0]
    return Plan(waypoints=w, planner="test", origin=ORIGIN, scenario_name="files")


def sample_file(flavour):
    plan = sample_plan()
    items = to_mission_items(plan, options=MissionOptions(flavour=flavour, speed_m_s=6.5,
                                                          final="land"))
    fence = fence_items(OBSTACLES, ORIGIN, path_enu=plan.waypoints,
                        options=FenceOptions(inclusion_margin_m=50.0, skip_crossed=False)).items
    rally = rally_items([[47.3981, 8.5461, 25.5], [47.3970, 8.5440, 30.0]])
    return MissionFile.from_items(items, flavour=flavour, fence=fence, rally=rally, home=HOME)


@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
@pytest.mark.parametrize("write, read", [(write_plan, read_plan),
                                         (write_items_json, read_items_json)])
def test_round_trip_keeps_every_item(tmp_path, flavour, write, read):
    mf = sample_file(flavour)
    path = tmp_path / ("m.plan" if write is write_plan else "m.json")
    write(path, mf)
    back = read(path)
    assert back.flavour == flavour and back.home == pytest.approx(HOME)
    assert back.mission == mf.mission
    assert back.fence == mf.fence
    assert back.rally == mf.rally
    assert back.mission_items() == mf.mission_items()


@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
def test_waypoints_round_trip(tmp_path, flavour):
    mf = sample_file(flavour)
    path = tmp_path / "m.waypoints"
    write_waypoints(path, mf)
    text = path.read_text()
    assert text.startswith("QGC WPL 110\n0\t0\t0\t16\t")  # home on line 0
    back = read_waypoints(path, flavour=flavour)
    assert back.mission == mf.mission and back.home == pytest.approx(HOME, abs=1e-7)
    assert back.mission_items() == mf.mission_items()


def test_plan_file_is_what_qgroundcontrol_writes(tmp_path):
    mf = sample_file("ardupilot")
    write_plan(tmp_path / "m.plan", mf)
    doc = json.loads((tmp_path / "m.plan").read_text())
    assert (doc["fileType"], doc["version"], doc["mission"]["version"]) == ("Plan", 1, 2)
    assert doc["mission"]["firmwareType"] == 3
    assert doc["mission"]["plannedHomePosition"] == list(HOME)
    first = doc["mission"]["items"][0]
    assert first["type"] == "SimpleItem" and first["command"] == Cmd.NAV_TAKEOFF
    assert first["params"][3] is None  # NaN yaw is null
    assert len(first["params"]) == 7 and first["doJumpId"] == 1
    polys = doc["geoFence"]["polygons"]
    assert [p["inclusion"] for p in polys] == [True, False, False]
    assert len(polys[2]["polygon"]) == 5
    assert doc["rallyPoints"]["points"][0] == [47.3981, 8.5461, 25.5]


def test_mavwp_loads_our_waypoints(tmp_path):
    from pymavlink import mavwp

    mf = sample_file("ardupilot")
    path = tmp_path / "m.waypoints"
    write_waypoints(path, mf)
    loader = mavwp.MAVWPLoader()
    assert loader.load(str(path)) == 1 + len(mf.mission)
    items = mf.mission_items()
    for k, it in enumerate(items):
        w = loader.wp(k)
        assert (w.seq, w.frame, w.command, w.autocontinue) == (k, it.frame, it.command,
                                                               it.autocontinue)
        assert round(w.x * 1e7) == it.x and round(w.y * 1e7) == it.y
        assert w.z == pytest.approx(it.z)
        for n in range(1, 5):
            a, b = getattr(w, f"param{n}"), getattr(it, f"param{n}")
            assert (math.isnan(a) and math.isnan(b)) or a == pytest.approx(b)


def test_geojson_path_and_obstacles_read_back(tmp_path):
    plan = sample_plan()
    scenario = Scenario(start=plan.waypoints[0], target=plan.waypoints[-1],
                        obstacles=OBSTACLES, clearance=2.0, name="files", origin=ORIGIN)
    path = tmp_path / "p.geojson"
    write_geojson(path, plan, scenario=scenario)
    lla = read_geojson_path(path)
    assert np.allclose(lla, plan.waypoints_wgs84(), atol=1e-12)
    doc = json.loads(path.read_text())
    ring = doc["features"][3]["geometry"]["coordinates"][0]
    assert ring[0] == ring[-1]  # closed
    # The shoelace sum in lon/lat is positive: counter-clockwise, as RFC 7946 asks.
    xy = np.array(ring)
    assert np.sum(xy[:-1, 0] * xy[1:, 1] - xy[1:, 0] * xy[:-1, 1]) > 0
    # The planner's reader takes polygons and points; the path line is ours to read.
    doc["features"] = [f for f in doc["features"] if f["geometry"]["type"] != "LineString"]
    back = scenario_from_geojson(doc)
    assert back.origin == ORIGIN and back.clearance == 2.0
    assert np.allclose(back.start, plan.waypoints[0], atol=1e-3)
    assert np.allclose(back.target, plan.waypoints[-1], atol=1e-3)
    for a, b in zip(OBSTACLES, back.obstacles):
        assert (a.id, a.base, a.top) == (b.id, b.base, b.top)
        assert np.allclose(a.footprint, b.footprint, atol=1e-3)


def test_write_by_name_and_atomicity(tmp_path):
    mf = sample_file("px4")
    for name in ("a.plan", "a.waypoints", "a.json"):
        kind = write_mission_file(tmp_path / name, mf)
        assert kind == format_of(name)
        assert read_mission_file(tmp_path / name, flavour="px4").mission == mf.mission
    with pytest.raises(BridgeInputError, match="'.kml'"):
        format_of("x.kml")
    # a failed write leaves nothing behind
    bad = MissionFile(fence=(mf.fence[0],), flavour="px4")  # a polygon cut short
    with pytest.raises(MissionFileError, match="4 vertices"):
        write_plan(tmp_path / "bad.plan", bad)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.json", "a.plan", "a.waypoints"]


@pytest.mark.parametrize("content, match", [
    ("not json", "not valid JSON"),
    ('{"fileType": "Plan", "version": 2}', "version 2"),
    (('{"fileType": "Plan", "version": 1, "mission": {"version": 2, "items": '
     '[{"type": "ComplexItem"}]}}'), "ComplexItem"),
    (('{"fileType": "Plan", "version": 1, "mission": {"version": 2, "items": '
     '[{"type": "SimpleItem", "command": 16, "frame": 3, "params": [0, 0, 0, 0, 95, 8, 10], '
     '"autoContinue": true}]}}'), "not a latitude"),
    (('{"fileType": "Plan", "version": 1, "mission": {"version": 2, "items": '
     '[{"type": "SimpleItem", "command": 16, "frame": 3, "params": [0, 0], '
     '"autoContinue": true}]}}'), "7 values"),
])
def test_bad_plan_files_name_the_problem(tmp_path, content, match):
    path = tmp_path / "bad.plan"
    path.write_text(content)
    with pytest.raises(MissionFileError, match=match):
        read_plan(path)


@pytest.mark.parametrize("content, match", [
    ("QGC WPL 100\n", "expected 'QGC WPL 110'"),
    ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t47\t8\t400\n", "12 fields"),
    ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t47\t8\t400\t1\n5\t0\t3\t16\t0\t0\t0\t0\t47\t8\t4\t1\n",
     "index 5"),
    ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\tx\t47\t8\t400\t1\n", "not numbers"),
])
def test_bad_waypoints_files_name_the_line(tmp_path, content, match):
    path = tmp_path / "bad.waypoints"
    path.write_text(content)
    with pytest.raises(MissionFileError, match=match):
        read_waypoints(path)
