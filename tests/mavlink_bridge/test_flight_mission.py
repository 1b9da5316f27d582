"""Flight paths as missions, per autopilot (MAVLINK.md): ArduPilot keeps the flown prefix and
its current index; PX4 gets only what is still to fly, item 0 the next waypoint."""

from __future__ import annotations

import numpy as np
import pytest

from mavlink_bridge.flight_mission import FlightMission, build_initial, build_replan
from mavlink_bridge.mission import ItemBuilder, MissionOptions
from mavlink_bridge.protocol import Cmd
from mavlink_bridge.replan import FlightPath
from planner import Origin
from planner.geodesy import wgs84_to_enu

ORIGIN = Origin(lat_deg=47.397742, lon_deg=8.545594, alt_m=488.0)
INITIAL = FlightPath(waypoints=[[0, 0, 0], [0, 0, 20], [30, 10, 20], [80, 40, 35],
                                [150, 60, 40]], checked=[True] * 4, first_item=2, takeoff=True)


def builder(speed=None, home_up_m=0.0):
    return ItemBuilder(ORIGIN, MissionOptions(speed_m_s=speed, acceptance_radius_m=3.0),
                       home_up_m=home_up_m)


def commands(m: FlightMission) -> list[str]:
    return [Cmd(it.command).name for it in m.items]


def enu(item, home_up_m=0.0) -> np.ndarray:
    return wgs84_to_enu([[item.lat_deg, item.lon_deg, item.z + home_up_m]], ORIGIN)[0]


@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
def test_initial_mission_takes_off_at_home_then_flies_every_waypoint(flavour):
    m = build_initial(INITIAL, flavour=flavour, build=builder(speed=8.0))
    head = ["NAV_WAYPOINT"] if flavour == "ardupilot" else []  # ArduPilot's home slot
    assert commands(m) == head + ["NAV_TAKEOFF", "DO_CHANGE_SPEED"] + ["NAV_WAYPOINT"] * 3
    assert [it.seq for it in m.items] == list(range(len(m.items)))
    assert sum(it.current for it in m.items) == 1
    takeoff = m.items[m.takeoff_seq]
    assert takeoff.z == pytest.approx(20.0)
    for seq in range(len(m.items)):
        if m.points[seq] is not None and m.items[seq].command == Cmd.NAV_WAYPOINT:
            np.testing.assert_allclose(enu(m.items[seq]), m.points[seq], atol=0.02)
    assert m.total == (len(m.items) - 1 if flavour == "ardupilot" else len(m.items))
    np.testing.assert_allclose(m.remaining(0)[-1], [150, 60, 40])


def test_altitudes_are_sent_above_the_vehicles_home():
    m = build_initial(INITIAL, flavour="px4", build=builder(home_up_m=3.0))
    assert m.items[0].z == pytest.approx(17.0)       # the takeoff to 20 m above the origin
    assert m.items[-1].z == pytest.approx(37.0)


NEW = FlightPath(waypoints=[[60, 30, 30], [90, 70, 38], [150, 60, 40]], checked=[True, True])


def test_ardupilot_replan_keeps_the_flown_prefix_and_the_current_index():
    old = build_initial(INITIAL, flavour="ardupilot", build=builder(speed=8.0))
    cur = 4  # flying towards (80, 40, 35)
    r = build_replan(old, current_seq=cur, fp=NEW, build=builder(speed=8.0))
    assert list(r.items[:cur]) == [it.replace(current=0) for it in old.items[:cur]]  # NaN-aware
    assert r.first_new == cur and r.items[cur].current == 1
    np.testing.assert_allclose(r.points[cur], [90, 70, 38])  # the path's first waypoint
    assert commands(r)[cur:] == ["NAV_WAYPOINT"] * 2


def test_ardupilot_replan_while_climbing_keeps_the_takeoff_current():
    old = build_initial(INITIAL, flavour="ardupilot", build=builder(speed=8.0))
    fp = FlightPath(waypoints=[[0, 0, 20], [40, -20, 25], [150, 60, 40]], checked=[True, True])
    r = build_replan(old, current_seq=1, fp=fp, build=builder(speed=8.0), keep_through=1)
    assert commands(r) == ["NAV_WAYPOINT", "NAV_TAKEOFF", "DO_CHANGE_SPEED", "NAV_WAYPOINT",
                           "NAV_WAYPOINT"]
    assert r.first_new == 1 and r.items[1].current == 1


def test_px4_replan_holds_only_what_is_left_with_item_0_the_next_waypoint():
    old = build_initial(INITIAL, flavour="px4", build=builder())
    r = build_replan(old, current_seq=3, fp=NEW, build=builder())
    assert commands(r) == ["NAV_WAYPOINT", "NAV_WAYPOINT"]
    assert r.first_new == 0 and r.items[0].current == 1
    np.testing.assert_allclose(enu(r.items[0]), [90, 70, 38], atol=0.02)
    assert all(it.command != Cmd.NAV_TAKEOFF for it in r.items)  # no jump back to the takeoff


def test_px4_replan_while_climbing_starts_with_the_takeoff_again():
    old = build_initial(INITIAL, flavour="px4", build=builder())
    fp = FlightPath(waypoints=[[0, 0, 20], [40, -20, 25], [150, 60, 40]], checked=[True, True])
    r = build_replan(old, current_seq=0, fp=fp, build=builder(), keep_through=0)
    assert commands(r) == ["NAV_TAKEOFF", "NAV_WAYPOINT", "NAV_WAYPOINT"]


def test_a_way_out_of_the_clearance_is_marked_on_its_item():
    old = build_initial(INITIAL, flavour="px4", build=builder())
    fp = FlightPath(waypoints=[[60, 30, 30], [60, 22, 30], [150, 60, 40]],
                    checked=[False, True], note="out")
    r = build_replan(old, current_seq=3, fp=fp, build=builder())
    assert r.leg_checked[:2] == (False, True)


def test_a_return_home_ends_with_a_landing_at_home():
    old = build_initial(INITIAL, flavour="ardupilot", build=builder())
    fp = FlightPath(waypoints=[[150, 60, 40], [0, 0, 20], [0, 0, 0]], checked=[True, True],
                    land=True)
    r = build_replan(old, current_seq=5, fp=fp, build=builder())
    assert commands(r)[-2:] == ["NAV_WAYPOINT", "NAV_LAND"]
    np.testing.assert_allclose(r.points[r.last_nav], [0, 0, 0])


@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
def test_round_trip_through_the_state_file_form(flavour):
    m = build_initial(INITIAL, flavour=flavour, build=builder(speed=5.0))
    back = FlightMission.from_dict(m.to_dict())
    assert list(back.items) == list(m.items)
    assert back.first_new == m.first_new and back.leg_checked == m.leg_checked
    assert all((a is None and b is None) or np.allclose(a, b)
               for a, b in zip(m.points, back.points))
