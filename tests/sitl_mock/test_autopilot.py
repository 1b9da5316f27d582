"""The vehicle without a socket: identity, telemetry, readiness, commands, modes, RC override,
flight and missions changed in flight.

A fake link clock drives it (conftest.Pilot); nothing sleeps. The vehicle's own clock runs
``speedup`` times faster, so a mission flies in a few link seconds.
"""

from __future__ import annotations

import itertools
import logging
import math

import pytest

from sitl_mock.autopilot import Autopilot, VehicleConfig
from sitl_mock.errors import ConfigError
from sitl_mock.geo import LocalFrame
from sitl_mock.limits import MAX_SPEEDUP, MAX_STEPS_PER_CALL
from sitl_mock.mavlink import dialect as mav

from .conftest import OTHER, Pilot, item

HOME = (47.397742, 8.545594, 488.0)
FRAME = LocalFrame(*HOME)
ACCEPTED = mav.MAV_RESULT_ACCEPTED
FAILED = mav.MAV_RESULT_FAILED
ARM = mav.MAV_CMD_COMPONENT_ARM_DISARM
SET_MODE = mav.MAV_CMD_DO_SET_MODE
CUSTOM = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
ARDUPILOT_MODES = {"STABILIZE": 0, "AUTO": 3, "GUIDED": 4, "LOITER": 5, "RTL": 6, "LAND": 9}
PX4_MODES = {"AUTO_LOITER": (4, 3), "AUTO_MISSION": (4, 4), "AUTO_RTL": (4, 5),
             "AUTO_LAND": (4, 6), "POSCTL": (3, 0)}
# ArduCopter's mode numbers of the six flight-mode switch positions the mock has.
SWITCH_MODES = {"STABILIZE": 0, "ALT_HOLD": 2, "LOITER": 5, "AUTO": 3, "RTL": 6, "LAND": 9}
RESTARTED = "Auto mission changed, restarted command"


def vehicle(flavour="ardupilot", **kw) -> Pilot:
    kw.setdefault("speedup", 10.0)
    kw.setdefault("speed_m_s", 10.0)
    return Pilot(Autopilot(VehicleConfig(flavour=flavour, home=HOME, **kw)))


def wp(seq, east, north, rel_alt, *, command=16, param1=0.0, param2=0.0, current=0):
    lat, lon = FRAME.to_geodetic(east, north)
    msg = item(seq, command=command, lat=lat, lon=lon, z=rel_alt, current=current)
    msg.param1, msg.param2 = param1, param2
    return msg


def mission(flavour, legs, takeoff_m=10.0):
    """Takeoff and waypoints (east, north, rel_alt), with ArduPilot's home at seq 0."""
    items = []
    if flavour == "ardupilot":
        items.append(wp(0, 0.0, 0.0, 0.0))
    items.append(wp(len(items), 0.0, 0.0, takeoff_m, command=mav.MAV_CMD_NAV_TAKEOFF,
                    current=1))
    for leg in legs:
        items.append(wp(len(items), *leg))
    return items


def until_ready(p: Pilot) -> None:
    """Advance the link clock past the vehicle's GPS fix (its configured or flavour delay)."""
    p.advance(max(0.0, p.ap.ready_after_s / p.ap.config.speedup - p.now) + 0.1)
    assert p.ap.ready


def ready_and_armed(p: Pilot) -> None:
    until_ready(p)
    ack, _ = p.command(ARM, 1)
    assert ack.result == ACCEPTED


def set_mode(p: Pilot, name: str, who: tuple[int, int] | None = None):
    if p.ap.flavour.name == "px4":
        main, sub = PX4_MODES[name]
        return p.command(SET_MODE, CUSTOM, main, sub, who=who)
    return p.command(SET_MODE, CUSTOM, ARDUPILOT_MODES[name], who=who)


def fly(p: Pilot, flavour: str, legs, **kw):
    """Upload, arm, start; returns the seq of the last item."""
    items = mission(flavour, legs, **kw)
    p.upload(items)
    ready_and_armed(p)
    ack, _ = p.command(mav.MAV_CMD_MISSION_START)
    assert ack.result == ACCEPTED
    return len(items) - 1


def reached(p: Pilot) -> list[int]:
    return [m.seq for m in p.of_type("MISSION_ITEM_REACHED")]


def local(p: Pilot) -> tuple[float, float, float]:
    b = p.ap.body
    return b.east_m, b.north_m, b.alt_m - HOME[2]


def is_reached(seq: int):
    return lambda m: m.get_type() == "MISSION_ITEM_REACHED" and m.seq == seq


def currents(msgs) -> list[tuple[int, int]]:
    return [(m.seq, m.total) for m in msgs if m.get_type() == "MISSION_CURRENT"]


# Where the vehicle is when an item on the way is reached: within its radius, plus one
# physics step (polled every step, 0.01 link s at speedup 10) of 10 m/s.
ON_THE_WAY_M = 2.0 + 1.0


def next_beat(p: Pilot):
    """The next HEARTBEAT (they come every link second)."""
    got = p.until(lambda m: m.get_type() == "HEARTBEAT", 1.1)
    return [m for m in got if m.get_type() == "HEARTBEAT"][-1]


def rc(target=(1, 1), **channels: int):
    """RC_CHANNELS_OVERRIDE with ``chN=PWM``; channels not named are UINT16_MAX (left alone)."""
    values = [channels.get(f"ch{n}", 0xFFFF) for n in range(1, 9)]
    return mav.MAVLink_rc_channels_override_message(*target, *values)


# --------------------------------------------------------------------------- identity


@pytest.mark.parametrize("flavour, autopilot, mode", [
    ("ardupilot", mav.MAV_AUTOPILOT_ARDUPILOTMEGA, 0), ("px4", mav.MAV_AUTOPILOT_PX4, 0x03040000)])
def test_heartbeat_identity_at_1_hz(flavour, autopilot, mode):
    p = vehicle(flavour)
    p.advance(5.0, step_s=0.25)  # polls that land on each whole second (0.25 is exact)
    times = [t for t, m in p.seen if m.get_type() == "HEARTBEAT"]
    assert times == [0.0, 1.0, 2.0, 3.0, 4.0, 5.0]
    hb = p.of_type("HEARTBEAT")[0]
    assert (hb.get_srcSystem(), hb.get_srcComponent()) == (1, 1)
    assert (hb.type, hb.autopilot, hb.custom_mode) == (mav.MAV_TYPE_QUADROTOR, autopilot, mode)
    assert not hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED
    ready_and_armed(p)
    p.until(lambda m: m.get_type() == "HEARTBEAT", 1.1)  # the next beat, before auto-disarm
    assert p.of_type("HEARTBEAT")[-1].base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED


def test_autopilot_version_has_the_mission_int_capability(flavour):
    p = vehicle(flavour)
    for command, args in ((mav.MAV_CMD_REQUEST_MESSAGE, (148,)),
                          (mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, (1,))):
        ack, extra = p.command(command, *args)
        assert ack.result == ACCEPTED
        (version,) = [m for m in extra if m.get_type() == "AUTOPILOT_VERSION"]
        assert version.capabilities & mav.MAV_PROTOCOL_CAPABILITY_MISSION_INT
        assert version.capabilities & mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2


def test_home_position_on_request(flavour):
    p = vehicle(flavour)
    until_ready(p)
    ack, extra = p.command(mav.MAV_CMD_REQUEST_MESSAGE, 242)
    assert ack.result == ACCEPTED
    (home,) = [m for m in extra if m.get_type() == "HOME_POSITION"]
    assert (home.latitude, home.longitude, home.altitude) == (473977420, 85455940, 488000)


def test_unknown_command_is_unsupported(flavour):
    ack, _ = vehicle(flavour).command(31999)
    assert ack.result == mav.MAV_RESULT_UNSUPPORTED
    assert (ack.target_system, ack.target_component) == (245, 190)


def test_request_for_a_message_it_cannot_make_fails():
    ack, extra = vehicle().command(mav.MAV_CMD_REQUEST_MESSAGE, 9999)
    assert ack.result == FAILED and extra == []


# --------------------------------------------------------------------------- telemetry


def test_ardupilot_streams_nothing_until_asked_then_at_the_asked_rate():
    p = vehicle("ardupilot")
    p.advance(3.0)
    assert p.of_type("GLOBAL_POSITION_INT") == []
    ack, _ = p.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, 33, 200_000)  # 5 Hz
    assert ack.result == ACCEPTED
    start = p.now
    p.advance(2.0)
    assert 9 <= len(p.of_type("GLOBAL_POSITION_INT", since=start)) <= 11
    ack, _ = p.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, 33, -1)
    stop = p.now + 0.01
    p.advance(1.0)
    assert p.of_type("GLOBAL_POSITION_INT", since=stop) == []


def test_request_data_stream_turns_a_group_on_and_off():
    p = vehicle("ardupilot")
    p.send(mav.MAVLink_request_data_stream_message(1, 1, mav.MAV_DATA_STREAM_EXTENDED_STATUS,
                                                   2, 1))
    start = p.now
    p.advance(2.0)
    assert 3 <= len(p.of_type("SYS_STATUS", since=start)) <= 5
    assert p.of_type("GPS_RAW_INT", since=start)
    p.send(mav.MAVLink_request_data_stream_message(1, 1, mav.MAV_DATA_STREAM_EXTENDED_STATUS,
                                                   2, 0))
    stop = p.now + 0.01
    p.advance(1.0)
    assert p.of_type("SYS_STATUS", since=stop) == []


def test_px4_streams_position_without_being_asked():
    p = vehicle("px4")
    p.advance(2.0)
    assert len(p.of_type("GLOBAL_POSITION_INT")) >= 8
    assert p.of_type("EXTENDED_SYS_STATE") and p.of_type("SYS_STATUS")


def test_get_message_interval_reports_the_rate():
    p = vehicle("ardupilot")
    p.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, 24, 500_000)
    ack, extra = p.command(mav.MAV_CMD_GET_MESSAGE_INTERVAL, 24)
    assert ack.result == ACCEPTED
    assert [(m.message_id, m.interval_us) for m in extra] == [(24, 500_000)]


def test_position_telemetry_follows_the_vehicle(flavour):
    p = vehicle(flavour)
    p.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, 33, 100_000)
    fly(p, flavour, [(0.0, 60.0, 15.0)])
    p.until(lambda m: m.get_type() == "MISSION_ITEM_REACHED" and m.seq == p.ap.server.count() - 1,
            30.0)
    p.advance(0.2)
    pos = p.of_type("GLOBAL_POSITION_INT")[-1]
    lat, lon = FRAME.to_geodetic(0.0, 60.0)
    assert abs(pos.lat - lat * 1e7) < 30 and abs(pos.lon - lon * 1e7) < 30  # within 2-3 m
    assert abs(pos.relative_alt - 15000) < 2100
    assert abs(pos.alt - (488000 + pos.relative_alt)) <= 1


# --------------------------------------------------------------------------- arming


def test_arming_is_refused_with_a_reason_until_the_vehicle_is_ready(flavour):
    p = vehicle(flavour, ready_after_s=5.0)
    ack, extra = p.command(ARM, 1)
    assert ack.result == FAILED
    texts = [m.text for m in extra if m.get_type() == "STATUSTEXT"]
    prefix = "PreArm:" if flavour == "ardupilot" else "Preflight Fail:"
    assert texts and texts[0].startswith(prefix)
    assert not p.ap.armed
    p.advance(0.6)  # 6 vehicle seconds
    ack, _ = p.command(ARM, 1)
    assert ack.result == ACCEPTED and p.ap.armed


def test_ardupilot_cannot_be_armed_in_auto():
    p = vehicle("ardupilot")
    p.upload(mission("ardupilot", [(0.0, 20.0, 10.0)]))
    until_ready(p)
    ack, _ = set_mode(p, "AUTO")
    assert ack.result == ACCEPTED
    ack, extra = p.command(ARM, 1)
    assert ack.result == FAILED
    assert "not armable" in extra[0].text


def test_disarm_in_flight_is_refused_unless_forced():
    p = vehicle("ardupilot")
    fly(p, "ardupilot", [(0.0, 100.0, 20.0)])
    p.advance(1.0)
    assert not p.ap.body.landed
    ack, _ = p.command(ARM, 0)
    assert ack.result == FAILED and p.ap.armed
    ack, _ = p.command(ARM, 0, 21196)
    assert ack.result == ACCEPTED and not p.ap.armed


def test_auto_disarm_after_ten_seconds_on_the_ground(flavour):
    p = vehicle(flavour)
    ready_and_armed(p)
    p.advance(0.9)
    assert p.ap.armed
    p.advance(0.3)
    assert not p.ap.armed
    assert "Disarming motors" in p.texts()


# --------------------------------------------------------------------------- modes


@pytest.mark.parametrize("name", list(ARDUPILOT_MODES))
def test_ardupilot_modes_by_command_and_by_set_mode(name):
    for how in ("command", "message"):
        p = vehicle("ardupilot")
        p.upload(mission("ardupilot", [(0.0, 20.0, 10.0)]))
        until_ready(p)
        if how == "command":
            ack, _ = p.command(SET_MODE, CUSTOM, ARDUPILOT_MODES[name])
        else:
            (ack, *_) = p.send(mav.MAVLink_set_mode_message(1, CUSTOM, ARDUPILOT_MODES[name]))
            assert ack.command == mav.MAVLINK_MSG_ID_SET_MODE
        assert ack.result == ACCEPTED
        p.advance(1.1)
        assert p.of_type("HEARTBEAT")[-1].custom_mode == ARDUPILOT_MODES[name]


@pytest.mark.parametrize("name", list(PX4_MODES))
def test_px4_modes_by_command(name):
    p = vehicle("px4")
    p.upload(mission("px4", [(0.0, 20.0, 10.0)]))
    until_ready(p)
    ack, _ = set_mode(p, name)
    assert ack.result == ACCEPTED
    p.advance(1.1)
    main, sub = PX4_MODES[name]
    assert p.of_type("HEARTBEAT")[-1].custom_mode == (main << 16) | (sub << 24)


def test_mode_change_by_command_int(flavour):
    p = vehicle(flavour)
    until_ready(p)
    name = "LOITER" if flavour == "ardupilot" else "POSCTL"
    mode = ARDUPILOT_MODES.get(name) or PX4_MODES[name][0]
    ack, _ = p.command(SET_MODE, CUSTOM, mode, use_int=True, frame=2)
    assert ack.result == ACCEPTED
    assert p.ap.mode.name == name


def test_unknown_mode_and_modes_needing_position_before_ready_are_refused():
    p = vehicle("ardupilot", ready_after_s=50.0)
    ack, _ = p.command(SET_MODE, CUSTOM, 77)
    assert ack.result == FAILED
    ack, extra = p.command(SET_MODE, CUSTOM, ARDUPILOT_MODES["GUIDED"])
    assert ack.result == FAILED and "requires position" in extra[0].text
    ack, _ = p.command(SET_MODE, CUSTOM, ARDUPILOT_MODES["LAND"])
    assert ack.result == ACCEPTED


def test_auto_needs_a_mission(flavour):
    p = vehicle(flavour)
    until_ready(p)
    ack, extra = p.command(mav.MAV_CMD_MISSION_START)
    assert ack.result == FAILED and "no mission" in extra[0].text


def test_ardupilot_refuses_auto_on_the_ground_without_a_takeoff_item():
    p = vehicle("ardupilot")
    p.upload([wp(0, 0, 0, 0), wp(1, 0.0, 30.0, 10.0), wp(2, 30.0, 30.0, 10.0)])
    ready_and_armed(p)
    ack, extra = p.command(mav.MAV_CMD_MISSION_START)
    assert ack.result == FAILED
    assert extra[0].text == "Auto: Missing Takeoff Cmd"


def test_px4_takes_off_by_itself_before_a_first_waypoint():
    p = vehicle("px4")
    p.upload([wp(0, 0.0, 40.0, 15.0, current=1), wp(1, 40.0, 40.0, 15.0)])
    ready_and_armed(p)
    assert p.command(mav.MAV_CMD_MISSION_START)[0].result == ACCEPTED
    p.until(lambda m: m.get_type() == "MISSION_ITEM_REACHED" and m.seq == 1, 30.0)
    assert reached(p) == [0, 1]


# --------------------------------------------------------------------------- flight


@pytest.mark.parametrize("speedup", [5.0, 40.0])
def test_mission_flown_to_its_last_item_in_order(flavour, speedup):
    p = vehicle(flavour, speedup=speedup)
    legs = [(0.0, 50.0, 10.0), (50.0, 50.0, 20.0), (50.0, 0.0, 15.0)]
    last = fly(p, flavour, legs)
    p.until(lambda m: m.get_type() == "MISSION_ITEM_REACHED" and m.seq == last,
            200.0 / speedup)
    first = 1 if flavour == "ardupilot" else 0
    assert reached(p) == list(range(first, last + 1))
    e, n, up = local(p)
    assert math.dist((e, n, up), legs[-1]) <= 2.0 + 1e-6
    current = p.of_type("MISSION_CURRENT")[-1]
    assert current.seq == last
    assert current.total == (last if flavour == "ardupilot" else last + 1)
    p.advance(0.5)
    assert p.of_type("MISSION_CURRENT")[-1].mission_state == mav.MISSION_STATE_COMPLETE


def test_every_step_of_a_calm_leg_is_on_the_line(flavour):
    samples = []
    ap = Autopilot(VehicleConfig(flavour=flavour, home=HOME, speedup=10.0, speed_m_s=8.0),
                   on_step=samples.append)
    p = Pilot(ap)
    legs = [(0.0, 0.0, 10.0), (80.0, 40.0, 30.0)]
    last = fly(p, flavour, legs)
    p.until(lambda m: m.get_type() == "MISSION_ITEM_REACHED" and m.seq == last, 30.0)
    leg = [s for s in samples if s.seq == last]
    a, b = (0.0, 0.0, 10.0), (80.0, 40.0, 30.0)
    for s in leg:
        pt = (s.east_m, s.north_m, s.relative_altitude_m)
        t = sum((pt[i] - a[i]) * (b[i] - a[i]) for i in range(3)) / sum(
            (b[i] - a[i]) ** 2 for i in range(3))
        closest = [a[i] + t * (b[i] - a[i]) for i in range(3)]
        assert math.dist(pt, closest) < 2.1  # it joins the leg from within the takeoff radius
    # Samples come every physics step; the vehicle never moves farther than speed * step.
    for s0, s1 in itertools.pairwise(samples):
        assert math.hypot(s1.east_m - s0.east_m, s1.north_m - s0.north_m) <= 8.0 * 0.1 + 1e-6


def test_wind_moves_the_vehicle_off_its_line(flavour):
    worst = {}
    for wind in ((0.0, 0.0), (4.0, 0.0)):
        samples = []
        ap = Autopilot(VehicleConfig(flavour=flavour, home=HOME, speedup=20.0, speed_m_s=6.0,
                                     wind_m_s=wind, seed=2), on_step=samples.append)
        p = Pilot(ap)
        last = fly(p, flavour, [(0.0, 0.0, 10.0), (0.0, 150.0, 10.0)])
        p.until(lambda m, last=last: m.get_type() == "MISSION_ITEM_REACHED" and m.seq == last,
                60.0)
        worst[wind] = max(abs(s.east_m) for s in samples if s.seq == last)
    assert worst[(0.0, 0.0)] < 0.01
    assert worst[(4.0, 0.0)] > 1.5


def test_acceptance_radius_and_hold_time_of_an_item(flavour):
    samples = []
    ap = Autopilot(VehicleConfig(flavour=flavour, home=HOME, speedup=10.0, speed_m_s=10.0),
                   on_step=samples.append)
    p = Pilot(ap)
    first = 1 if flavour == "ardupilot" else 0
    items = mission(flavour, [])
    items.append(wp(len(items), 0.0, 100.0, 10.0, param2=25.0))          # wide radius
    items.append(wp(len(items), 0.0, 200.0, 10.0, param1=5.0))           # hold 5 s
    p.upload(items)
    ready_and_armed(p)
    p.command(mav.MAV_CMD_MISSION_START)
    # Steps of one physics step (0.01 link s = 0.1 vehicle s), to see where it happened.
    p.until(lambda m: m.get_type() == "MISSION_ITEM_REACHED" and m.seq == first + 1, 30.0,
            step_s=0.01)
    # 25 m before the point (not 2 m), seen within two physics steps of 1 m.
    assert 75.0 <= p.ap.body.north_m <= 77.01
    p.until(lambda m: m.get_type() == "MISSION_ITEM_REACHED" and m.seq == first + 2, 30.0,
            step_s=0.01)
    arrived = next(s.t_s for s in samples if abs(s.north_m - 200.0) <= 2.0)
    assert p.ap.sim_time_s - arrived == pytest.approx(5.0, abs=0.25)  # +- two steps
    assert p.ap.body.north_m == pytest.approx(200.0, abs=0.01)  # it held there


def set_current(p: Pilot, how: str, seq: int) -> list:
    """Set the current item by the message or the command; the MISSION_CURRENT answers."""
    if how == "message":
        out = p.send(mav.MAVLink_mission_set_current_message(1, 1, seq))
    else:
        ack, out = p.command(mav.MAV_CMD_DO_SET_MISSION_CURRENT, seq, use_int=how == "int",
                             frame=mav.MAV_FRAME_MISSION)
        assert ack.result == ACCEPTED
    return [m for m in out if m.get_type() == "MISSION_CURRENT"]


@pytest.mark.parametrize("flavour, how", [("ardupilot", "long"), ("ardupilot", "int"),
                                          ("ardupilot", "message"), ("px4", "message")])
def test_set_current_in_flight_skips_ahead(flavour, how):
    p = vehicle(flavour, speedup=10.0)
    legs = [(0.0, 60.0, 10.0), (60.0, 60.0, 10.0), (60.0, 0.0, 10.0)]
    last = fly(p, flavour, legs)
    first = 1 if flavour == "ardupilot" else 0
    p.until(lambda m: m.get_type() == "MISSION_ITEM_REACHED" and m.seq == first, 20.0)
    answers = set_current(p, how, last)
    assert [(m.seq, m.mission_state) for m in answers] == [(last, mav.MISSION_STATE_ACTIVE)]
    p.until(lambda m: m.get_type() == "MISSION_ITEM_REACHED" and m.seq == last, 30.0)
    assert reached(p) == [first, last]
    assert math.dist(local(p), legs[-1]) <= 2.0 + 1e-6


def test_mission_replaced_in_flight_is_flown_from_the_current_item(flavour):
    p = vehicle(flavour, speedup=10.0)
    fly(p, flavour, [(0.0, 80.0, 10.0), (80.0, 80.0, 10.0)])
    first = 1 if flavour == "ardupilot" else 0
    p.until(lambda m: m.get_type() == "MISSION_ITEM_REACHED" and m.seq == first, 20.0)
    p.advance(0.3)  # on its way north
    # A companion replans: new legs to the west, then makes the first of them current.
    new = mission(flavour, [(-40.0, 40.0, 12.0), (-40.0, 120.0, 12.0)])
    p.upload(new)
    assert set_current(p, "message", first + 1)[0].seq == first + 1
    last = len(new) - 1
    p.until(lambda m: m.get_type() == "MISSION_ITEM_REACHED" and m.seq == last, 40.0)
    assert math.dist(local(p), (-40.0, 120.0, 12.0)) <= 2.0 + 1e-6
    assert p.ap.body.east_m < -30.0


def test_rtl_flies_home_lands_and_disarms(flavour):
    p = vehicle(flavour, speedup=20.0)
    fly(p, flavour, [(60.0, 60.0, 20.0), (120.0, 0.0, 20.0)])
    p.until(lambda m: m.get_type() == "MISSION_ITEM_REACHED", 20.0)
    p.advance(0.3)
    ack, _ = p.command(mav.MAV_CMD_NAV_RETURN_TO_LAUNCH)
    assert ack.result == ACCEPTED
    for _ in range(400):
        p.advance(0.1)
        if not p.ap.armed:
            break
    assert not p.ap.armed and p.ap.body.landed
    assert math.hypot(p.ap.body.east_m, p.ap.body.north_m) <= 1.0


def test_land_lands_where_it_is_and_disarms(flavour):
    p = vehicle(flavour, speedup=20.0)
    fly(p, flavour, [(0.0, 200.0, 25.0)])
    p.until(lambda m: m.get_type() == "MISSION_ITEM_REACHED", 20.0)
    p.advance(0.5)
    here = (p.ap.body.east_m, p.ap.body.north_m)
    ack, _ = p.command(mav.MAV_CMD_NAV_LAND)
    assert ack.result == ACCEPTED
    for _ in range(400):
        p.advance(0.1)
        if not p.ap.armed:
            break
    assert p.ap.body.landed and not p.ap.armed
    assert math.dist(here, (p.ap.body.east_m, p.ap.body.north_m)) < 0.5
    p.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, 245, 100_000)
    p.advance(0.2)
    assert p.of_type("EXTENDED_SYS_STATE")[-1].landed_state == mav.MAV_LANDED_STATE_ON_GROUND


def test_mission_ending_with_land_disarms_on_the_ground(flavour):
    p = vehicle(flavour, speedup=20.0)
    items = mission(flavour, [(0.0, 40.0, 10.0)])
    items.append(wp(len(items), 0.0, 60.0, 0.0, command=mav.MAV_CMD_NAV_LAND))
    p.upload(items)
    ready_and_armed(p)
    p.command(mav.MAV_CMD_MISSION_START)
    p.until(lambda m: m.get_type() == "MISSION_ITEM_REACHED" and m.seq == len(items) - 1, 30.0)
    assert p.ap.body.landed and not p.ap.armed
    assert p.ap.body.north_m == pytest.approx(60.0, abs=1.0)


def test_guided_takeoff_and_goto_by_position_target():
    p = vehicle("ardupilot", speedup=20.0)
    until_ready(p)
    assert set_mode(p, "GUIDED")[0].result == ACCEPTED
    assert p.command(ARM, 1)[0].result == ACCEPTED
    ack, _ = p.command(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 12.0)
    assert ack.result == ACCEPTED
    p.advance(0.5)
    assert p.ap.relative_altitude_m == pytest.approx(12.0, abs=0.01)
    lat, lon = FRAME.to_geodetic(30.0, -20.0)
    p.send(mav.MAVLink_set_position_target_global_int_message(
        0, 1, 1, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 0b110111111000, round(lat * 1e7),
        round(lon * 1e7), 18.0, 0, 0, 0, 0, 0, 0, 0, 0))
    p.advance(1.0)
    assert math.dist(local(p), (30.0, -20.0, 18.0)) < 0.01


def test_px4_offboard_needs_a_setpoint_stream():
    p = vehicle("px4", speedup=20.0)
    fly(p, "px4", [(0.0, 100.0, 20.0)])
    p.advance(0.3)
    ack, extra = p.command(SET_MODE, CUSTOM, 6, 0)
    assert ack.result == FAILED and "setpoint" in extra[0].text
    lat, lon = FRAME.to_geodetic(-30.0, 30.0)
    target = mav.MAVLink_set_position_target_global_int_message(
        0, 1, 1, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 0b110111111000, round(lat * 1e7),
        round(lon * 1e7), 25.0, 0, 0, 0, 0, 0, 0, 0, 0)
    p.send(target)
    assert p.command(SET_MODE, CUSTOM, 6, 0)[0].result == ACCEPTED
    for _ in range(30):
        p.send(target)
        p.advance(0.1)
    assert math.dist(local(p), (-30.0, 30.0, 25.0)) < 0.5


def test_reposition_in_guided(flavour):
    p = vehicle(flavour, speedup=20.0)
    fly(p, flavour, [(0.0, 100.0, 20.0)])
    p.advance(0.3)
    if flavour == "ardupilot":
        set_mode(p, "GUIDED")
    lat, lon = FRAME.to_geodetic(40.0, 10.0)
    ack, _ = p.command(mav.MAV_CMD_DO_REPOSITION, -1, 0, 0, math.nan, 0, 0, 30.0, use_int=True,
                       frame=mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, x=round(lat * 1e7),
                       y=round(lon * 1e7))
    assert ack.result == ACCEPTED
    p.advance(2.0)
    assert math.dist(local(p), (40.0, 10.0, 30.0)) < 0.5


def test_vehicle_clock_runs_speedup_times_faster_than_the_link():
    p = vehicle(speedup=7.0)
    p.advance(2.0)
    assert p.ap.sim_time_s == pytest.approx(14.0, abs=0.11)


# --------------------------------------------------------------------------- bounded work


def test_a_huge_clock_jump_runs_a_bounded_number_of_steps_and_falls_behind(caplog):
    ap = Autopilot(VehicleConfig(home=HOME, speedup=MAX_SPEEDUP, ready_after_s=0.0))
    ap.poll(0.0)
    step = ap.config.step_s
    with caplog.at_level(logging.WARNING, logger="sitl_mock.autopilot"):
        ap.poll(100.0)  # 10**6 steps due (unbounded, seconds of work)
        # The vehicle's clock moves by whole steps: this call ran MAX_STEPS_PER_CALL of them.
        assert ap.sim_time_s == pytest.approx(MAX_STEPS_PER_CALL * step)
        assert ap.behind_s == pytest.approx(100.0 * MAX_SPEEDUP - MAX_STEPS_PER_CALL * step)
        ap.poll(1e9)  # 10**13 steps due: as many again, no more
        assert ap.sim_time_s == pytest.approx(2 * MAX_STEPS_PER_CALL * step)
        ap.receive(mav.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3), src=(245, 190),
                   now_s=2e9)  # a message handled late runs the same bounded catch-up
        assert ap.sim_time_s == pytest.approx(3 * MAX_STEPS_PER_CALL * step)
    assert ap.behind_s == pytest.approx(2e9 * MAX_SPEEDUP - 3 * MAX_STEPS_PER_CALL * step)
    behind = [r for r in caplog.records if "falls behind" in r.getMessage()]
    assert len(behind) == 1  # said once
    # From there it runs on at its speedup without catching up: 0.0625 link s, 62.5 vehicle s.
    ap.poll(2e9 + 0.0625)
    assert ap.sim_time_s == pytest.approx(3 * MAX_STEPS_PER_CALL * step + 62.5)


def test_a_jump_in_flight_is_bounded_too():
    samples = []
    ap = Autopilot(VehicleConfig(home=HOME, speedup=MAX_SPEEDUP, speed_m_s=10.0,
                                 ready_after_s=0.0), on_step=samples.append)
    p = Pilot(ap)
    fly(p, "ardupilot", [(0.0, 5000.0, 30.0)])
    p.advance(0.01)
    assert not ap.body.landed
    before, behind = len(samples), ap.behind_s
    ap.poll(p.now + 1e6)
    assert len(samples) - before == MAX_STEPS_PER_CALL  # one track sample per step
    assert ap.behind_s - behind == pytest.approx(1e6 * MAX_SPEEDUP
                                                 - MAX_STEPS_PER_CALL * ap.config.step_s)


def test_at_the_highest_speedup_polled_every_turn_it_keeps_up(caplog):
    p = vehicle(speedup=MAX_SPEEDUP)
    with caplog.at_level(logging.WARNING, logger="sitl_mock.autopilot"):
        p.advance(1.0, step_s=0.02)  # the runner's turn
    assert p.ap.behind_s == 0.0
    assert p.ap.sim_time_s == pytest.approx(1000.0, abs=0.11)
    assert not caplog.records


@pytest.mark.parametrize("kw, says", [
    ({"speedup": math.inf}, "speedup"), ({"speedup": 1e12}, "speedup"),
    ({"speedup": math.nan}, "speedup"), ({"speedup": 0.0}, "speedup"),
    ({"speed_m_s": math.nan}, "speed_m_s"), ({"speed_m_s": 101.0}, "speed_m_s"),
    ({"home": (47.0, 8.0, math.inf)}, "altitude"), ({"home": (math.nan, 8.0, 400.0)}, "latitude"),
    ({"home": (47.0, 181.0, 400.0)}, "longitude"), ({"home": (47.0, 8.0)}, "home"),
    ({"wind_m_s": (math.nan, 0.0)}, "wind_m_s"), ({"wind_m_s": (40.0, 40.0)}, "wind speed"),
    ({"seed": -1}, "seed"), ({"seed": 2**32}, "seed"), ({"seed": 1.5}, "seed"),
    ({"ready_after_s": 3601.0}, "ready_after_s"), ({"step_s": math.inf}, "step_s"),
    ({"heartbeat_period_s": math.nan}, "heartbeat_period_s"),
    ({"acceptance_radius_m": 0.0}, "acceptance_radius_m"),
    ({"auto_disarm_s": math.inf}, "auto_disarm_s"),
])
def test_vehicle_config_refuses_what_the_flags_refuse(kw, says):
    with pytest.raises(ConfigError, match=says):
        VehicleConfig(**kw)


def test_vehicle_config_takes_the_limits_themselves():
    VehicleConfig(speedup=MAX_SPEEDUP, speed_m_s=100.0, home=(-90.0, 180.0, 20000.0),
                  wind_m_s=(30.0, -40.0), seed=2**32 - 1, ready_after_s=3600.0)


def test_change_speed_to_no_speed_is_refused():
    p = vehicle()
    for bad in (math.inf, math.nan, 0.0, 101.0):
        ack, _ = p.command(mav.MAV_CMD_DO_CHANGE_SPEED, 1, bad)
        assert ack.result == FAILED
    assert p.ap.limits.speed_m_s == 10.0
    assert p.command(mav.MAV_CMD_DO_CHANGE_SPEED, 1, 12.0)[0].result == ACCEPTED
    assert p.ap.limits.speed_m_s == 12.0


def test_home_moves_to_where_the_vehicle_is_armed():
    p = vehicle("ardupilot", speedup=20.0)
    fly(p, "ardupilot", [(0.0, 50.0, 10.0)])
    p.until(lambda m: m.get_type() == "MISSION_ITEM_REACHED" and m.seq == 2, 20.0)
    p.command(mav.MAV_CMD_NAV_LAND)
    for _ in range(200):
        p.advance(0.1)
        if not p.ap.armed:
            break
    assert p.command(ARM, 1)[0].result == FAILED  # not in LAND
    assert set_mode(p, "LOITER")[0].result == ACCEPTED
    assert p.command(ARM, 1)[0].result == ACCEPTED
    lat, lon, _alt = p.ap.home_position
    assert FRAME.to_local(lat, lon)[1] == pytest.approx(50.0, abs=2.0)
    ack, extra = p.command(mav.MAV_CMD_REQUEST_MESSAGE, 242)
    assert ack.result == ACCEPTED and extra[0].latitude == round(lat * 1e7)


def test_px4_mission_set_current_message_after_the_end_flies_again():
    p = vehicle("px4", speedup=20.0)
    last = fly(p, "px4", [(0.0, 40.0, 10.0), (40.0, 40.0, 10.0)])
    p.until(lambda m: m.get_type() == "MISSION_ITEM_REACHED" and m.seq == last, 20.0)
    assert [m.seq for m in set_current(p, "message", last - 1)] == [last - 1]
    p.until(lambda m: m.get_type() == "MISSION_ITEM_REACHED" and m.seq == last - 1, 20.0)
    p.until(lambda m: m.get_type() == "MISSION_ITEM_REACHED" and m.seq == last, 20.0)
    assert reached(p)[-2:] == [last - 1, last]


@pytest.mark.parametrize("how", ["message", "long", "int"])
def test_ardupilot_after_the_end_holds_and_a_new_current_item_waits_for_mission_start(how):
    p = vehicle("ardupilot", speedup=20.0)
    last = fly(p, "ardupilot", [(0.0, 40.0, 10.0), (40.0, 40.0, 10.0)])
    p.until(lambda m: m.get_type() == "MISSION_ITEM_REACHED" and m.seq == last, 20.0)
    p.advance(0.5)
    done = p.of_type("MISSION_CURRENT")[-1]
    assert (done.seq, done.mission_state) == (last, mav.MISSION_STATE_COMPLETE)
    assert p.ap.mode.name == "AUTO" and math.dist(local(p), (40.0, 40.0, 10.0)) <= 2.0 + 1e-6
    answers = set_current(p, how, last - 1)
    assert [(m.seq, m.mission_state) for m in answers] == [
        (last - 1, mav.MISSION_STATE_NOT_STARTED)]
    here, since = local(p), p.now
    p.advance(2.0)  # 40 vehicle seconds: nothing moves
    assert local(p) == pytest.approx(here, abs=1e-9)
    assert p.of_type("MISSION_ITEM_REACHED", since=since) == []
    assert {m.mission_state for m in p.of_type("MISSION_CURRENT", since=since)} <= {
        mav.MISSION_STATE_NOT_STARTED}
    ack, _ = p.command(mav.MAV_CMD_MISSION_START)
    assert ack.result == ACCEPTED
    p.until(lambda m: m.get_type() == "MISSION_ITEM_REACHED" and m.seq == last, 20.0)
    assert reached(p)[-3:] == [last, last - 1, last]  # flown again from the item set
    assert math.dist(local(p), (40.0, 40.0, 10.0)) <= 2.0 + 1e-6


def test_ardupilot_upload_after_the_end_keeps_it_complete_until_mission_start():
    p = vehicle("ardupilot", speedup=20.0)
    last = fly(p, "ardupilot", [(0.0, 40.0, 10.0)])
    p.until(lambda m: m.get_type() == "MISSION_ITEM_REACHED" and m.seq == last, 20.0)
    p.advance(0.2)
    here, since = local(p), p.now
    p.upload(mission("ardupilot", [(-40.0, 0.0, 10.0), (-40.0, -40.0, 10.0)]))
    p.advance(1.0)
    assert local(p) == pytest.approx(here, abs=1e-9)
    assert p.of_type("MISSION_CURRENT")[-1].mission_state == mav.MISSION_STATE_COMPLETE
    assert p.of_type("MISSION_ITEM_REACHED", since=since) == []
    assert p.command(mav.MAV_CMD_MISSION_START)[0].result == ACCEPTED
    p.until(lambda m: m.get_type() == "MISSION_ITEM_REACHED" and m.seq == 3, 20.0)
    assert reached(p)[-3:] == [1, 2, 3]  # the new mission, from its first item
    assert math.dist(local(p), (-40.0, -40.0, 10.0)) <= 2.0 + 1e-6


# --------------------------------------------------------------------------- readiness (GPS fix)


@pytest.mark.parametrize("flavour, ready_s, reasons", [
    ("ardupilot", 20.0, ["PreArm: Need Position Estimate", "Arm: AHRS: waiting for home"]),
    ("px4", 5.0, ["Preflight Fail: heading estimate not stable"]),
])
def test_arming_is_refused_for_the_flavours_first_seconds_with_its_reasons(flavour, ready_s,
                                                                            reasons):
    p = vehicle(flavour)  # speedup 10: a link step of 0.05 s is half a vehicle second
    said = []
    while True:
        ack, extra = p.command(ARM, 1)
        if ack.result == ACCEPTED:
            break
        assert ack.result == FAILED and p.now < 5.0
        (text,) = [m for m in extra if m.get_type() == "STATUSTEXT"]
        assert text.severity <= mav.MAV_SEVERITY_CRITICAL
        said.append(text.text)
        p.advance(0.05)
    assert ready_s <= p.ap.sim_time_s <= ready_s + 0.6
    assert [t for i, t in enumerate(said) if i == 0 or said[i - 1] != t] == reasons


@pytest.mark.parametrize("bad", [-1.0, math.nan, math.inf])
def test_ready_after_must_be_a_finite_number_not_below_zero(bad):
    with pytest.raises(ConfigError, match="ready_after_s"):
        VehicleConfig(ready_after_s=bad)


def test_ready_after_overrides_the_flavours_delay(flavour):
    assert vehicle(flavour, ready_after_s=0.0).command(ARM, 1)[0].result == ACCEPTED
    p = vehicle(flavour, ready_after_s=30.0)
    p.advance(2.9)
    assert p.command(ARM, 1)[0].result == FAILED
    p.advance(0.2)
    assert p.command(ARM, 1)[0].result == ACCEPTED


def test_no_position_before_the_gps_fix_and_no_home_before_it_may_arm(flavour):
    p = vehicle(flavour)
    for msg_id in (33, 24, 242):  # PX4 streams them anyway; ArduPilot once asked
        assert p.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 200_000)[0].result == ACCEPTED
    # the fix comes half way through the wait to arm
    p.advance(0.5 * p.ap.ready_after_s / p.ap.config.speedup - 0.2)
    assert not p.ap.has_fix
    positions, fixes = p.of_type("GLOBAL_POSITION_INT"), p.of_type("GPS_RAW_INT")
    assert positions and fixes
    for pos in positions:
        assert (pos.lat, pos.lon) == (0, 0)
        assert (pos.alt, pos.relative_alt) == (488000, 0)  # altitudes still come
    for gps in fixes:
        assert (gps.fix_type, gps.satellites_visible, gps.lat, gps.lon) == (
            mav.GPS_FIX_TYPE_NO_FIX, 0, 0, 0)
    assert p.of_type("HOME_POSITION") == []
    refused = FAILED if flavour == "ardupilot" else mav.MAV_RESULT_TEMPORARILY_REJECTED
    for command, args in ((mav.MAV_CMD_REQUEST_MESSAGE, (242,)),
                          (mav.MAV_CMD_GET_HOME_POSITION, ())):
        ack, extra = p.command(command, *args)
        assert ack.result == refused
        assert [m for m in extra if m.get_type() == "HOME_POSITION"] == []
    fix = p.now
    p.advance(0.3)
    assert p.ap.has_fix and not p.ap.ready
    pos = p.of_type("GLOBAL_POSITION_INT", since=fix)[-1]
    assert (pos.lat, pos.lon) == (473977420, 85455940)
    gps = p.of_type("GPS_RAW_INT", since=fix)[-1]
    assert gps.fix_type == mav.GPS_FIX_TYPE_3D_FIX and gps.satellites_visible > 0
    assert (gps.lat, gps.lon) == (473977420, 85455940)
    assert p.of_type("HOME_POSITION", since=fix) == []   # home only once it may arm
    assert p.command(ARM, 1)[0].result == FAILED         # still refused
    fix = p.now
    p.advance(0.5 * p.ap.ready_after_s / p.ap.config.speedup + 0.3)
    assert p.ap.ready
    streamed = p.of_type("HOME_POSITION", since=fix)
    assert streamed and (streamed[-1].latitude, streamed[-1].longitude) == (473977420, 85455940)
    for command, args in ((mav.MAV_CMD_REQUEST_MESSAGE, (242,)),
                          (mav.MAV_CMD_GET_HOME_POSITION, ())):
        ack, extra = p.command(command, *args)
        assert ack.result == ACCEPTED
        assert [m.get_type() for m in extra] == ["HOME_POSITION"]


# --------------------------------------------------------------------------- missions in flight


def test_px4_upload_in_flight_makes_item_0_current_and_flies_back_to_the_takeoff_point():
    p = vehicle("px4")
    fly(p, "px4", [(0.0, 60.0, 10.0), (60.0, 60.0, 10.0)])  # 0 takeoff, 1, 2
    p.until(is_reached(1), 20.0)
    p.advance(0.2)
    assert p.ap.body.east_m > 10.0  # on its way east to item 2
    new = mission("px4", [(0.0, 60.0, 10.0), (60.0, 60.0, 10.0)])
    new[0].current, new[2].current = 0, 1  # the flag on item 2 does not count on PX4
    assert currents(p.upload(new)) == [(0, 3)]
    p.advance(0.01)
    (ve, vn, _), (e, n, _) = p.ap.body.velocity_m_s, local(p)
    # At once back towards the takeoff point at (0, 0), at full speed.
    assert (ve * -e + vn * -n) / math.hypot(e, n) == pytest.approx(10.0, abs=0.1)
    p.until(is_reached(0), 20.0, step_s=0.01)
    # Reached there, at its altitude: not on the spot where the upload found it.
    assert math.dist(local(p), (0.0, 0.0, 10.0)) <= ON_THE_WAY_M
    p.until(is_reached(2), 30.0)
    assert reached(p) == [0, 1, 0, 1, 2]


def test_px4_shorter_upload_in_flight_also_resets_to_item_0():
    p = vehicle("px4")
    fly(p, "px4", [(0.0, 40.0, 10.0), (40.0, 40.0, 10.0), (40.0, 80.0, 10.0)])  # 0..3
    p.until(is_reached(2), 20.0)
    answers = p.upload([wp(0, -30.0, 40.0, 12.0), wp(1, -30.0, 0.0, 12.0, current=1)])
    assert currents(answers) == [(0, 2)]
    p.until(is_reached(1), 30.0)
    assert reached(p) == [0, 1, 2, 0, 1]
    assert math.dist(local(p), (-30.0, 0.0, 12.0)) <= 2.0 + 1e-6


@pytest.mark.parametrize("use_int", [False, True])
def test_px4_answers_do_set_mission_current_unsupported_and_changes_nothing(use_int):
    p = vehicle("px4")
    fly(p, "px4", [(0.0, 60.0, 10.0), (60.0, 60.0, 10.0)])
    p.until(is_reached(0), 20.0)
    ack, extra = p.command(mav.MAV_CMD_DO_SET_MISSION_CURRENT, 2, use_int=use_int,
                           frame=mav.MAV_FRAME_MISSION)
    assert ack.result == mav.MAV_RESULT_UNSUPPORTED
    assert [m for m in extra if m.get_type() == "MISSION_CURRENT"] == []
    p.until(is_reached(1), 20.0)  # it flew on to item 1, not 2
    assert reached(p) == [0, 1]
    assert p.of_type("MISSION_CURRENT")[-1].seq == 2  # and then to 2, as planned
    # The MISSION_SET_CURRENT message still works on PX4.
    assert [m.seq for m in set_current(p, "message", 0)] == [0]
    p.until(is_reached(0), 20.0)


def test_ardupilot_upload_in_flight_keeps_the_index_and_restarts_that_command():
    p = vehicle("ardupilot")
    fly(p, "ardupilot", [(0.0, 80.0, 10.0), (80.0, 80.0, 10.0)])  # 0 home, 1 takeoff, 2, 3
    p.until(is_reached(1), 20.0)
    p.advance(0.3)
    assert p.ap.body.velocity_m_s[1] > 5.0  # north, towards item 2
    since = p.now
    p.upload(mission("ardupilot", [(-60.0, 40.0, 10.0), (-60.0, 120.0, 10.0)]))
    p.advance(0.01)
    (ve, vn, _), (e, n, _) = p.ap.body.velocity_m_s, local(p)
    # At once towards the new item 2, at full speed.
    assert (ve * (-60.0 - e) + vn * (40.0 - n)) / math.hypot(-60.0 - e, 40.0 - n) == \
        pytest.approx(10.0, abs=0.1)
    said = [m for m in p.of_type("STATUSTEXT", since=since) if m.text == RESTARTED]
    assert [m.severity for m in said] == [mav.MAV_SEVERITY_CRITICAL]
    p.until(is_reached(2), 20.0, step_s=0.01)
    assert math.dist(local(p), (-60.0, 40.0, 10.0)) <= ON_THE_WAY_M
    assert {m.seq for m in p.of_type("MISSION_CURRENT", since=since)} == {3}  # no jump back
    p.until(is_reached(3), 20.0)
    assert reached(p) == [1, 2, 3]
    assert math.dist(local(p), (-60.0, 120.0, 10.0)) <= 2.0 + 1e-6


def test_ardupilot_says_it_restarted_once_per_upload_that_changes_the_current_item():
    p = vehicle("ardupilot")
    legs = [(0.0, 100.0, 10.0), (80.0, 100.0, 10.0)]
    fly(p, "ardupilot", legs)
    p.until(is_reached(1), 20.0)
    p.upload(mission("ardupilot", legs))  # the same items: nothing to restart
    p.advance(0.1)
    p.upload(mission("ardupilot", [(10.0, 100.0, 10.0), (80.0, 100.0, 10.0)]))
    p.advance(0.1)
    p.upload(mission("ardupilot", [(10.0, 100.0, 10.0), (90.0, 100.0, 10.0)]))  # not item 2
    p.advance(0.1)
    p.upload(mission("ardupilot", [(20.0, 100.0, 10.0), (80.0, 100.0, 10.0)]))
    p.advance(0.1)
    assert p.texts().count(RESTARTED) == 2
    p.until(is_reached(2), 20.0, step_s=0.01)
    assert math.dist(local(p), (20.0, 100.0, 10.0)) <= ON_THE_WAY_M


def test_ardupilot_upload_during_the_takeoff_lets_the_takeoff_finish_first():
    p = vehicle("ardupilot", speedup=5.0)
    fly(p, "ardupilot", [(0.0, 40.0, 10.0)], takeoff_m=20.0)
    p.advance(0.5)  # climbing, item 1
    assert 1.0 < local(p)[2] < 15.0
    p.upload(mission("ardupilot", [(40.0, 0.0, 10.0)], takeoff_m=5.0))
    p.until(is_reached(1), 20.0)
    assert local(p)[2] == pytest.approx(20.0, abs=0.5)  # the takeoff it had started
    assert RESTARTED not in p.texts()
    p.until(is_reached(2), 20.0)
    assert math.dist(local(p), (40.0, 0.0, 10.0)) <= 2.0 + 1e-6  # then the new mission


def test_ardupilot_upload_shorter_than_the_current_index_leaves_seq_past_the_end_and_holds():
    p = vehicle("ardupilot")
    fly(p, "ardupilot", [(0.0, 40.0, 10.0), (0.0, 80.0, 10.0), (0.0, 120.0, 10.0)])
    p.until(is_reached(2), 20.0)  # flying to item 3 of 4
    p.upload(mission("ardupilot", [(40.0, 0.0, 10.0)]))  # home, takeoff, one waypoint
    current = p.of_type("MISSION_CURRENT")[-1]
    assert (current.seq, current.total) == (3, 2)
    p.advance(0.1)
    here, since = local(p), p.now
    p.advance(2.0)
    assert local(p) == pytest.approx(here, abs=1e-9)
    assert p.of_type("MISSION_ITEM_REACHED", since=since) == []
    assert p.ap.mode.name == "AUTO"
    current = p.of_type("MISSION_CURRENT")[-1]
    assert (current.seq, current.total) == (3, 2)


def test_a_second_client_changes_the_mode_mid_mission(flavour):
    p = vehicle(flavour)
    last = fly(p, flavour, [(0.0, 100.0, 10.0)])
    p.until(is_reached(last - 1), 20.0)
    p.advance(0.2)
    hold, auto = ("LOITER", "AUTO") if flavour == "ardupilot" else ("AUTO_LOITER", "AUTO_MISSION")
    ack, _ = set_mode(p, hold, who=OTHER)
    assert ack.result == ACCEPTED and (ack.target_system, ack.target_component) == OTHER
    beat = next_beat(p)
    assert beat.custom_mode == p.ap.flavour.mode_by_name(hold).custom_mode
    here = local(p)
    p.advance(1.0)
    assert local(p) == pytest.approx(here, abs=1e-9)  # it holds
    assert set_mode(p, auto)[0].result == ACCEPTED  # and the first client takes it back
    p.until(is_reached(last), 20.0)


# --------------------------------------------------------------------------- RC override


@pytest.mark.parametrize("pwm, name", [
    (1000, "STABILIZE"), (1230, "STABILIZE"), (1231, "ALT_HOLD"), (1360, "ALT_HOLD"),
    (1361, "LOITER"), (1490, "LOITER"), (1491, "AUTO"), (1620, "AUTO"), (1621, "RTL"),
    (1749, "RTL"), (1750, "LAND"), (2000, "LAND")])
def test_ardupilot_channel_5_selects_the_mode_of_its_band(pwm, name):
    p = vehicle("ardupilot")
    p.upload(mission("ardupilot", [(0.0, 20.0, 10.0)]))
    until_ready(p)
    assert set_mode(p, "GUIDED")[0].result == ACCEPTED  # in no slot: every band is a change
    assert p.send(rc(ch5=pwm), who=OTHER) == []  # no answer to an override
    p.advance(0.1)
    beat = next_beat(p)
    assert beat.custom_mode == SWITCH_MODES[name]


def test_ardupilot_mode_switch_acts_on_a_change_of_band_held_for_its_debounce():
    # Speedup 1: the switch is read every physics step of 0.1 s, link and vehicle alike.
    p = vehicle("ardupilot", speedup=1.0, ready_after_s=0.0)
    p.send(rc(ch5=1300), who=OTHER)
    p.advance(0.2)  # seen twice, 0.1 s apart
    assert p.ap.mode.name == "STABILIZE"  # not yet: it must hold 0.2 s
    p.advance(0.1)
    assert p.ap.mode.name == "ALT_HOLD"
    assert set_mode(p, "LOITER")[0].result == ACCEPTED
    for pwm in (1300, 1320, 1240, 1360):  # the same band again and again: no change
        p.send(rc(ch5=pwm), who=OTHER)
        p.advance(0.3)
    assert p.ap.mode.name == "LOITER"
    p.send(rc(ch5=1700), who=OTHER)  # a blip into another band, shorter than the debounce
    p.advance(0.2)
    p.send(rc(ch5=1300), who=OTHER)
    p.advance(0.5)
    assert p.ap.mode.name == "LOITER"
    p.send(rc(ch5=1700), who=OTHER)
    p.advance(0.3)
    assert p.ap.mode.name == "RTL"


def test_ardupilot_mode_switch_refusal_is_told_once_and_the_mode_kept():
    p = vehicle("ardupilot", ready_after_s=50.0)  # no position for a while
    for _ in range(5):
        p.send(rc(ch5=1400), who=OTHER)  # LOITER needs a position
        p.advance(0.1)
    said = [m for m in p.of_type("STATUSTEXT") if "LOITER" in m.text]
    assert [m.text for m in said] == ["Mode change to LOITER failed: requires position"]
    assert p.ap.mode.name == "STABILIZE"


def test_ardupilot_sticks_releases_and_overrides_for_others_leave_the_mode():
    p = vehicle("ardupilot")
    fly(p, "ardupilot", [(0.0, 100.0, 10.0)])
    p.until(is_reached(1), 20.0)
    for msg in (rc(ch1=1900, ch2=1100, ch3=1000, ch4=2000), rc(target=(7, 1), ch5=1000),
                rc(ch5=0), rc(ch5=0xFFFF)):
        p.send(msg, who=OTHER)
        p.advance(0.1)
    assert p.ap.mode.name == "AUTO"
    p.until(is_reached(2), 20.0)  # the mission went on


@pytest.mark.parametrize("channel", [1, 2, 3, 4])
def test_px4_a_stick_moved_in_an_auto_mode_hands_over_to_position_mode(channel):
    p = vehicle("px4")
    fly(p, "px4", [(0.0, 100.0, 10.0)])
    p.until(is_reached(0), 20.0)
    stick = f"ch{channel}"
    # Centred, within 100 us, released, left alone; and channel 5 is no mode switch on PX4.
    for values in ({stick: 1500}, {stick: 1600}, {stick: 1400}, {stick: 0}, {stick: 0xFFFF},
                   {"ch5": 1000}):
        p.send(rc(**values), who=OTHER)
        p.advance(0.05)
    assert p.ap.mode.name == "AUTO_MISSION"
    out = p.send(rc(**{stick: 1601}), who=OTHER)
    assert "Pilot took over using sticks" in [m.text for m in out if m.get_type() == "STATUSTEXT"]
    here = local(p)
    beat = next_beat(p)
    assert beat.custom_mode == 3 << 16  # POSCTL
    p.advance(1.0)
    assert local(p) == pytest.approx(here, abs=1e-9)  # holds where it was taken over


def test_px4_sticks_leave_a_disarmed_vehicle_alone():
    p = vehicle("px4")
    until_ready(p)
    p.send(rc(ch1=1900), who=OTHER)
    p.advance(0.2)
    assert p.ap.mode.name == "AUTO_LOITER"
    assert "Pilot took over using sticks" not in p.texts()


# --------------------------------------------------------------------------- progress messages


def test_mission_current_for_every_change_and_item_reached_once_per_item(flavour):
    p = vehicle(flavour, speedup=40.0)
    legs = [(0.0, 5.0 * n, 10.0) for n in range(1, 9)]  # 0.5 s legs: several per link poll
    last = fly(p, flavour, legs)
    p.until(is_reached(last), 20.0)
    p.advance(0.5)
    first = 1 if flavour == "ardupilot" else 0
    assert reached(p) == list(range(first, last + 1))
    seqs = [m.seq for m in p.of_type("MISSION_CURRENT")]
    changes = [s for i, s in enumerate(seqs) if i == 0 or seqs[i - 1] != s]
    assert changes[changes.index(first):] == list(range(first, last + 1))
    assert p.of_type("MISSION_CURRENT")[-1].mission_state == mav.MISSION_STATE_COMPLETE
    since = p.now
    p.advance(2.0)
    assert p.of_type("MISSION_ITEM_REACHED", since=since) == []  # sent once, not streamed
