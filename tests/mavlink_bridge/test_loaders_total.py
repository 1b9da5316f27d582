"""Every mission-file loader is total: any bytes, any JSON, any mutation of a valid file give a
valid MissionFile or the bridge's input error with one line, never another exception."""

from __future__ import annotations

import json
import math

import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from mavlink_bridge.errors import BridgeInputError
from mavlink_bridge.files import MissionFile, read_mission_file, write_mission_file
from mavlink_bridge.mission import MissionOptions, fence_items, to_mission_items
from mavlink_bridge.obstacle_file import ObstacleFileError, parse_extras
from planner import Obstacle, Origin, Plan, Scenario

ORIGIN = Origin(lat_deg=47.397742, lon_deg=8.545594, alt_m=488.0)
SETTINGS = settings(max_examples=150, deadline=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture,
                                           HealthCheck.too_slow])

scalars = st.one_of(
    st.none(), st.booleans(), st.integers(min_value=-(10 ** 40), max_value=10 ** 40),
    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=12),
    st.sampled_from([0, 1, -1, 6, 16, 22, 5002, 1e308, -1e308, 10 ** 400, "1e9", "nan", ""]))
json_values = st.recursive(
    scalars, lambda children: st.one_of(
        st.lists(children, max_size=6),
        st.dictionaries(st.sampled_from(["fileType", "version", "mission", "items", "geoFence",
                                         "polygons", "polygon", "inclusion", "params", "command",
                                         "frame", "type", "plannedHomePosition", "rallyPoints",
                                         "points", "format", "fence", "rally", "home", "seq",
                                         "x", "y", "z", "obstacles", "target", "id",
                                         "footprint", "top", "base", "autoContinue",
                                         "doJumpId"]) | st.text(max_size=6),
                        children, max_size=6)),
    max_leaves=30)


def _valid_files(tmp_path) -> dict[str, bytes]:
    plan = Plan(waypoints=[[0, 0, 20], [120, 40, 35], [300, 100, 50]], planner="t",
                origin=ORIGIN)
    items = to_mission_items(plan, options=MissionOptions(speed_m_s=6, final="rtl"))
    fence = fence_items([Obstacle(id=1, footprint=[[50, 50], [80, 50], [80, 90], [50, 90]],
                                  base=0, top=30)], ORIGIN).items
    mf = MissionFile.from_items(items, flavour="ardupilot", fence=fence)
    out = {}
    for name in ("m.plan", "m.waypoints", "m.json"):
        write_mission_file(tmp_path / name, mf)
        out[name] = (tmp_path / name).read_bytes()
    return out


def _load(path) -> None:
    try:
        read_mission_file(path)
    except BridgeInputError as exc:
        assert "\n" not in str(exc) and str(exc)


PLAN_ITEM = {"type": "SimpleItem", "command": 16, "frame": 3, "autoContinue": True,
             "doJumpId": 1, "params": [0, 0, 0, 0, 47.4, 8.5, 20]}


def _plan_doc(**item) -> dict:
    return {"fileType": "Plan", "version": 1, "groundStation": "x",
            "mission": {"version": 2, "firmwareType": 3, "vehicleType": 2, "cruiseSpeed": 5,
                        "hoverSpeed": 5, "plannedHomePosition": [47.4, 8.5, 488],
                        "items": [{**PLAN_ITEM, **item}]},
            "geoFence": {"version": 2, "polygons": [], "circles": []},
            "rallyPoints": {"version": 2, "points": []}}


@pytest.mark.parametrize("suffix", [".plan", ".json"])
@SETTINGS
@given(doc=json_values)
@example(doc=_plan_doc(params=[0, 0, 0, 0, 10 ** 400, 8.5, 20]))
@example(doc=_plan_doc(frame=1, params=[0, 0, 0, 0, 1e300, 0, 20]))
@example(doc=_plan_doc(frame=1e300))
@example(doc=_plan_doc(command=10 ** 40))
def test_any_json_document_is_read_or_refused_in_one_line(tmp_path, suffix, doc):
    p = tmp_path / f"x{suffix}"
    try:
        text = json.dumps(doc, allow_nan=True)
    except (ValueError, OverflowError):
        return
    if suffix == ".json" and isinstance(doc, dict):
        doc = {"format": "blovl-mission", **doc}
        text = json.dumps(doc, allow_nan=True)
    p.write_text(text)
    if suffix == ".json":
        from mavlink_bridge.files import read_items_json

        try:
            read_items_json(p)
        except BridgeInputError as exc:
            assert "\n" not in str(exc)
    else:
        _load(p)


waypoint_fields = st.sampled_from(
    ["0", "1", "2", "16", "22", "6", "3", "5", "nan", "inf", "-inf", "1e308", "47.39", "8.54",
     "x", "-1", "999999999999", "1" * 400, "65536", "256", "0.5", "1e-9", "1.5"])


@SETTINGS
@given(rows=st.lists(st.lists(waypoint_fields, min_size=11, max_size=11), min_size=1,
                     max_size=4),
       ragged=st.lists(waypoint_fields, max_size=14))
def test_any_waypoints_text_is_read_or_refused_in_one_line(tmp_path, rows, ragged):
    # rows numbered as they should be (to get past the index check), the rest random, and a
    # last line of any length
    lines = ["\t".join([str(k), *f]) for k, f in enumerate(rows)] + ["\t".join(ragged)]
    p = tmp_path / "x.waypoints"
    p.write_text("QGC WPL 110\n" + "\n".join(lines) + "\n")
    _load(p)


@SETTINGS
@given(data=st.data())
def test_mutated_valid_files_are_read_or_refused_in_one_line(tmp_path, data):
    files = _valid_files(tmp_path)
    name = data.draw(st.sampled_from(sorted(files)))
    raw = bytearray(files[name])
    for _ in range(data.draw(st.integers(min_value=1, max_value=4))):
        k = data.draw(st.integers(min_value=0, max_value=len(raw) - 1))
        raw[k:k + 1] = data.draw(st.sampled_from([b"9", b"-", b"e", b"", b"\"", b"]", b"nan",
                                                  b"1e999", b"\t", b"\n", b"\x00", b"\xff"]))
    p = tmp_path / name
    p.write_bytes(bytes(raw))
    _load(p)


SCENARIO = Scenario(start=[0, 0, 20], target=[300, 0, 30], min_alt=5, max_alt=200)


@SETTINGS
@given(doc=json_values)
def test_any_obstacle_file_content_is_taken_or_refused_in_one_line(doc):
    try:
        e = parse_extras(doc, SCENARIO)
    except ObstacleFileError as exc:
        assert "\n" not in str(exc)
        return
    for o in e.obstacles:
        assert all(math.isfinite(v) for v in o.footprint.ravel())
