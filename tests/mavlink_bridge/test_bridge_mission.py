"""Mission building: Plan -> MISSION_ITEM_INT items, fences from obstacles, and verification."""

from __future__ import annotations

import math

import numpy as np
import pymap3d
import pytest

from mavlink_bridge.compare import mission_differences
from mavlink_bridge.errors import BridgeInputError, MissionBuildError
from mavlink_bridge.mission import (
    FenceOptions,
    MissionOptions,
    fence_items,
    rally_items,
    to_mission_items,
    waypoint_items,
)
from mavlink_bridge.protocol import Cmd, Frame, MissionItem, MissionType
from mavlink_bridge.units import deg_to_e7
from planner import Obstacle, Origin, Plan

ORIGIN = Origin(lat_deg=47.397742, lon_deg=8.545594, alt_m=488.0)
WAYPOINTS = [[0.0, 0.0, 20.0], [120.0, 40.0, 35.5], [300.0, -80.0, 60.25], [960.0, 960.0, 150.0]]


def make_plan(origin=ORIGIN, waypoints=WAYPOINTS):
    return Plan(waypoints=waypoints, planner="test", origin=origin)


def expected_xy(w, origin=ORIGIN):
    lat, lon, _ = pymap3d.enu2geodetic(w[0], w[1], w[2], origin.lat_deg, origin.lon_deg,
                                       origin.alt_m)
    return deg_to_e7(lat), deg_to_e7(lon)


def test_ardupilot_mission_layout():
    items = to_mission_items(make_plan())
    assert [it.seq for it in items] == list(range(len(items)))
    home, takeoff, *wps = items
    assert (home.command, home.frame) == (Cmd.NAV_WAYPOINT, Frame.GLOBAL)
    assert (home.x, home.y, home.z) == (deg_to_e7(ORIGIN.lat_deg), deg_to_e7(ORIGIN.lon_deg),
                                        ORIGIN.alt_m)
    assert takeoff.command == Cmd.NAV_TAKEOFF and takeoff.z == WAYPOINTS[0][2]
    assert (takeoff.x, takeoff.y) == expected_xy(WAYPOINTS[0])
    assert len(wps) == len(WAYPOINTS)
    for it, w in zip(wps, WAYPOINTS):
        assert it.command == Cmd.NAV_WAYPOINT
        assert it.frame == Frame.GLOBAL_RELATIVE_ALT_INT
        assert (it.x, it.y) == expected_xy(w)
        assert it.z == pytest.approx(w[2], abs=1e-5)
        assert it.param2 == 2.0 and math.isnan(it.param4)
    assert sum(it.current for it in items) == 1 and takeoff.current == 1


def test_px4_mission_has_no_home_slot():
    items = to_mission_items(make_plan(), options=MissionOptions(flavour="px4"))
    assert items[0].command == Cmd.NAV_TAKEOFF and items[0].current == 1
    assert len(items) == 1 + len(WAYPOINTS)
    assert [(w.x, w.y) for w in waypoint_items(items, flavour="px4")] == \
        [expected_xy(w) for w in WAYPOINTS]


def test_amsl_altitudes_are_origin_plus_up():
    items = to_mission_items(make_plan(), options=MissionOptions(altitude="amsl"))
    wps = waypoint_items(items, flavour="ardupilot")
    assert all(it.frame == Frame.GLOBAL_INT for it in wps)
    assert [it.z for it in wps] == pytest.approx([ORIGIN.alt_m + w[2] for w in WAYPOINTS])


def test_optional_items():
    opts = MissionOptions(flavour="ardupilot", takeoff=False, speed_m_s=7.5, final="land")
    items = to_mission_items(make_plan(), options=opts)
    assert [it.command for it in items] == [Cmd.NAV_WAYPOINT, Cmd.DO_CHANGE_SPEED] + \
        [Cmd.NAV_WAYPOINT] * len(WAYPOINTS) + [Cmd.NAV_LAND]
    speed = items[1]
    assert (speed.param1, speed.param2, speed.param3) == (1.0, 7.5, -1.0)
    land = items[-1]
    assert (land.x, land.y, land.z) == (*expected_xy(WAYPOINTS[-1]), 0.0)
    rtl = to_mission_items(make_plan(), options=MissionOptions(final="rtl"))[-1]
    assert rtl.command == Cmd.NAV_RETURN_TO_LAUNCH and rtl.frame == Frame.MISSION


def test_plan_without_origin_is_refused():
    with pytest.raises(MissionBuildError, match="no geographic origin"):
        to_mission_items(make_plan(origin=None))
    # An origin given separately is used.
    items = to_mission_items(make_plan(origin=None), origin=ORIGIN)
    assert items[0].x == deg_to_e7(ORIGIN.lat_deg)


@pytest.mark.parametrize("kw, match", [
    ({"flavour": "inav"}, "'inav'"),
    ({"altitude": "terrain"}, "'terrain'"),
    ({"final": "loiter"}, "'loiter'"),
    ({"acceptance_radius_m": -1}, "-1"),
    ({"speed_m_s": 0}, "speed_m_s"),
    ({"hold_s": float("nan")}, "nan"),
])
def test_bad_options_name_the_value(kw, match):
    with pytest.raises(MissionBuildError, match=match):
        MissionOptions(**kw)


def test_mission_item_validates_fields():
    with pytest.raises(BridgeInputError, match="x"):
        MissionItem(seq=0, frame=6, command=16, x=1.5)
    with pytest.raises(BridgeInputError, match="seq"):
        MissionItem(seq=70000, frame=6, command=16)
    it = MissionItem(seq=0, frame=6, command=16, z=20.1)
    assert it.z == float(np.float32(20.1))
    assert it == it.replace() and it != it.replace(z=20.2)


SQUARE = [[100.0, 100.0], [140.0, 100.0], [140.0, 130.0], [100.0, 130.0]]
TRIANGLE = [[500.0, -200.0], [560.0, -200.0], [530.0, -150.0]]


def test_fence_exclusion_polygons():
    obstacles = [Obstacle(id=1, footprint=SQUARE, base=0, top=50),
                 Obstacle(id=2, footprint=TRIANGLE, base=0, top=80)]
    fence = fence_items(obstacles, ORIGIN)
    assert fence.polygons == 2 and fence.skipped_ids == ()
    items = fence.items
    assert [it.seq for it in items] == list(range(7))
    assert all(it.mission_type == MissionType.FENCE and
               it.command == Cmd.NAV_FENCE_POLYGON_VERTEX_EXCLUSION for it in items)
    assert [it.param1 for it in items] == [4.0] * 4 + [3.0] * 3
    for it, (e, n) in zip(items, [tuple(v) for v in obstacles[0].footprint] +
                          [tuple(v) for v in obstacles[1].footprint]):
        assert (it.x, it.y) == expected_xy([e, n, 0.0])


def test_fence_leaves_out_obstacles_the_path_crosses_and_adds_an_inclusion_box():
    over = Obstacle(id="low", footprint=[[40, -10], [60, -10], [60, 10], [40, 10]], base=0,
                    top=5)
    aside = Obstacle(id="far", footprint=SQUARE, base=0, top=50)
    path = [[0, 0, 20], [100, 0, 20]]
    fence = fence_items([over, aside], ORIGIN, path_enu=path,
                        options=FenceOptions(inclusion_margin_m=25.0))
    assert fence.skipped_ids == ("low",)
    assert fence.polygons == 2
    inclusion = [it for it in fence.items
                 if it.command == Cmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION]
    assert len(inclusion) == 4 and inclusion[0].seq == 0
    lats = [it.x for it in inclusion]
    lons = [it.y for it in inclusion]
    for x, y in [expected_xy([0, 0, 0]), expected_xy([140, 130, 0])]:
        assert min(lats) < x < max(lats) and min(lons) < y < max(lons)


def test_rally_points():
    items = rally_items([[47.4, 8.5, 30.0], [47.41, 8.51, 40.0]])
    assert [(it.seq, it.command, it.mission_type, it.x, it.z) for it in items] == [
        (0, Cmd.NAV_RALLY_POINT, 2, 474000000, 30.0), (1, Cmd.NAV_RALLY_POINT, 2, 474100000, 40.0)]


# -- verification -----------------------------------------------------------------------------

def test_verify_accepts_what_a_faithful_vehicle_returns():
    sent = to_mission_items(make_plan())
    got = [sent[0].replace(x=1, y=2, z=400.0)]  # the vehicle's own home
    got += [it.replace(frame=Frame.GLOBAL_RELATIVE_ALT, current=0, z=round(it.z, 2),
                       param2=0.0, param4=0.0) for it in sent[1:]]
    assert mission_differences(sent, got, flavour="ardupilot") == []


def test_verify_reports_every_kind_of_difference():
    sent = to_mission_items(make_plan(), options=MissionOptions(flavour="px4"))
    assert mission_differences(sent, sent[:-1], flavour="px4")[0].startswith("count")
    shifted = list(sent)
    shifted[2] = shifted[2].replace(x=shifted[2].x + 1)
    assert mission_differences(sent, shifted, flavour="px4") == \
        [f"seq 2: x {sent[2].x} != {sent[2].x + 1}"]
    radius = list(sent)
    radius[2] = radius[2].replace(param2=0.0)
    assert "param2" in mission_differences(sent, radius, flavour="px4")[0]
    # ArduPilot Copter does not store the acceptance radius: not a difference there.
    assert mission_differences(sent, radius, flavour="ardupilot") == []
    high = list(sent)
    high[1] = high[1].replace(z=high[1].z + 0.05)
    assert "z" in mission_differences(sent, high, flavour="px4")[0]
    reordered = [sent[0], sent[2], sent[1]] + list(sent[3:])
    assert mission_differences(sent, reordered, flavour="px4")


def test_verify_checks_the_px4_first_item_but_skips_the_ardupilot_home():
    sent = to_mission_items(make_plan(), options=MissionOptions(flavour="px4"))
    got = [sent[0].replace(x=sent[0].x + 5)] + list(sent[1:])
    assert mission_differences(sent, got, flavour="px4")
    assert mission_differences(sent, got, flavour="ardupilot") == []
