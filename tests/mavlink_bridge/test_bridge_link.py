"""The link layer: codec round trips through bytes, signing, URLs, and a real UDP link."""

from __future__ import annotations

import json
import math
import socket

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from mavlink_bridge import protocol
from mavlink_bridge.errors import LinkError, LinkURLError
from mavlink_bridge.link import (
    _WIRE,
    Codec,
    Endpoint,
    Identity,
    Link,
    parse_signing_key,
    parse_url,
    wait_for_autopilot,
)
from mavlink_bridge.protocol import (
    MISSION_TYPE_NAMES,
    CommandAck,
    CommandLong,
    ExtendedSysState,
    Flavour,
    GlobalPositionInt,
    GpsRawInt,
    Heartbeat,
    HomePosition,
    MavAutopilot,
    MavType,
    MissionAck,
    MissionClearAll,
    MissionCount,
    MissionCurrent,
    MissionItem,
    MissionItemInt,
    MissionItemReached,
    MissionRequest,
    MissionRequestList,
    MissionSetCurrent,
    StatusText,
    Timesync,
    Unknown,
)

ITEM = MissionItem(seq=3, frame=6, command=16, current=1, autocontinue=1, param1=1.5,
                   param2=2.0, param3=0.0, param4=math.nan, x=473977420, y=-85455940, z=20.25,
                   mission_type=1)

MESSAGES = [
    Heartbeat(type=MavType.ONBOARD_CONTROLLER, autopilot=MavAutopilot.INVALID, system_status=4),
    MissionCount(target_system=1, target_component=1, count=300, mission_type=2),
    MissionRequest(target_system=245, target_component=191, seq=7, mission_type=1),
    MissionRequest(target_system=245, target_component=191, seq=7, legacy=True),
    MissionItemInt(target_system=1, target_component=1, item=ITEM),
    MissionAck(target_system=1, target_component=1, type=13, mission_type=1),
    MissionRequestList(target_system=1, target_component=1, mission_type=2),
    MissionClearAll(target_system=1, target_component=1, mission_type=255),
    MissionCurrent(seq=4, total=9, mission_state=2),
    MissionSetCurrent(target_system=1, target_component=1, seq=4),
    CommandLong(target_system=1, target_component=1, command=224, confirmation=2,
                params=(4.0, 0, 0, 0, 0, 0, 0)),
    CommandAck(command=224, result=0, target_system=245, target_component=191),
    StatusText(severity=6, text="Flight plan received"),
    Timesync(tc1=0, ts1=123456789),
    GlobalPositionInt(time_boot_ms=5, lat=473977420, lon=85455940, alt=508000,
                      relative_alt=20000, vx=-1, vy=2, vz=3, hdg=9000),
    GpsRawInt(fix_type=3, lat=473977420, lon=85455940, satellites_visible=10),
    HomePosition(latitude=473977420, longitude=85455940, altitude=488000),
    ExtendedSysState(landed_state=2, vtol_state=0),
    MissionItemReached(seq=3),
    # the legacy float MISSION_ITEM: degrees for a global frame, raw values for the others
    MissionItemInt(target_system=1, target_component=1, legacy=True,  # 47.5, 8.5: exact floats
                   item=ITEM.replace(frame=3, x=475000000, y=85000000)),
    MissionItemInt(target_system=1, target_component=1, legacy=True,
                   item=ITEM.replace(frame=2, command=20, x=7, y=-3)),
]


@pytest.mark.parametrize("msg", MESSAGES, ids=lambda m: type(m).__name__)
def test_codec_round_trip_through_mavlink2_bytes(msg):
    tx, rx = Codec(245, 191), Codec(1, 1)
    data = tx.encode(msg)
    assert data[0] == 0xFD  # MAVLink 2
    (got,) = rx.decode(data)
    assert (got.src_system, got.src_component) == (245, 191)
    assert got.msg == msg


def test_legacy_mission_item_is_read_as_degE7_rounded():
    raw = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    m = mavlink2.MAVLink_mission_item_message(245, 191, 2, 3, 16, 0, 1, 0, 0, 0, 0,
                                              47.3977421, 8.5455939, 30.0, 0)
    (got,) = Codec(245, 191).decode(m.pack(raw))
    assert got.msg.legacy and got.msg.item.frame == 3
    # float32 keeps about 7 digits: the nearest degE7 to what was sent, not a truncation
    assert abs(got.msg.item.x - 473977421) <= 20 and abs(got.msg.item.y - 85455939) <= 5


def test_unknown_messages_and_garbage():
    raw = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    m = mavlink2.MAVLink_system_time_message(1, 2)
    rx = Codec(245, 191)
    (got,) = rx.decode(m.pack(raw))
    assert got.msg == Unknown(name="SYSTEM_TIME")
    assert rx.decode(b"\x00\x01garbage\xfd\x09") == []


def test_signing():
    key = parse_signing_key("correct horse battery staple")
    assert len(key) == 32
    signed = Codec(1, 1, signing_key=key)
    data = signed.encode(MESSAGES[1])
    assert data[2] & 0x01  # the signed flag
    assert Codec(245, 191, signing_key=key).decode(data)[0].msg == MESSAGES[1]
    assert Codec(245, 191, signing_key=parse_signing_key("wrong")).decode(data) == []
    unsigned = Codec(1, 1).encode(MESSAGES[1])
    assert Codec(245, 191, signing_key=key).decode(unsigned) == []
    assert Codec(245, 191, signing_key=key, allow_unsigned=True).decode(unsigned)
    hexkey = "00" * 31 + "ff"
    assert parse_signing_key(hexkey) == bytes(31) + b"\xff"
    with pytest.raises(LinkURLError):
        parse_signing_key("")


@pytest.mark.parametrize("url, ep", [
    ("udpin:127.0.0.1:14550", Endpoint(kind="udpin", host="127.0.0.1", port=14550)),
    ("udpin://0.0.0.0:14540", Endpoint(kind="udpin", host="0.0.0.0", port=14540)),
    ("udpout:192.168.1.5:14555", Endpoint(kind="udpout", host="192.168.1.5", port=14555)),
    ("udp:127.0.0.1:14550", Endpoint(kind="udpin", host="127.0.0.1", port=14550)),
    ("tcp:localhost:5760", Endpoint(kind="tcp", host="localhost", port=5760)),
    ("serial:/dev/ttyACM0:921600", Endpoint(kind="serial", device="/dev/ttyACM0", baud=921600)),
    ("/dev/ttyUSB0", Endpoint(kind="serial", device="/dev/ttyUSB0", baud=57600)),
    ("COM3:115200", Endpoint(kind="serial", device="COM3", baud=115200)),
])
def test_parse_url(url, ep):
    assert parse_url(url) == ep


@pytest.mark.parametrize("url, match", [
    ("", "empty"), ("udpin:14550", "HOST:PORT"), ("udpin:127.0.0.1:99999", "99999"),
    ("tcp:host:port", "'port'"), ("http://x:1", "unknown kind 'http'"),
    ("mission.tlog", "unknown kind"),
])
def test_parse_url_errors_name_the_value(url, match):
    with pytest.raises(LinkURLError, match=match):
        parse_url(url)


def test_serial_baud_default_comes_from_the_caller():
    assert parse_url("/dev/ttyS1", baud=115200).baud == 115200


def test_flavour_of_autopilot():
    assert Flavour.of_autopilot(MavAutopilot.ARDUPILOTMEGA) == "ardupilot"
    assert Flavour.of_autopilot(MavAutopilot.PX4) == "px4"
    assert Flavour.of_autopilot(MavAutopilot.GENERIC) is Flavour.PX4


def test_flavour_is_its_string_where_strings_were_used():
    # The CLI's and the state files' strings: equal, formatted, hashed and dumped as they are.
    assert Flavour("px4") is Flavour.PX4 and Flavour(Flavour.PX4) is Flavour.PX4
    assert f"{Flavour.ARDUPILOT} vehicle" == "ardupilot vehicle" == f"{Flavour.ARDUPILOT!s} vehicle"
    assert {"ardupilot": 1, "px4": 2}[Flavour.PX4] == 2
    assert json.dumps({"flavour": Flavour.PX4}) == '{"flavour": "px4"}'
    assert Flavour.ARDUPILOT.home_at_seq0 and not Flavour.PX4.home_at_seq0
    assert Flavour.PX4.atomic_upload and not Flavour.ARDUPILOT.atomic_upload


# The bridge's protocol vocabulary is plain Python (its state machines need no pymavlink); each
# of its enums must be MAVLink's, name for name and value for value.
ENUMS = [(protocol.MissionType, "MAV_MISSION_TYPE", "MAV_MISSION_TYPE_"),
         (protocol.MissionResult, "MAV_MISSION_RESULT", "MAV_MISSION_"),
         (protocol.MissionState, "MISSION_STATE", "MISSION_STATE_"),
         (protocol.LandedState, "MAV_LANDED_STATE", "MAV_LANDED_STATE_"),
         (protocol.Frame, "MAV_FRAME", "MAV_FRAME_"),
         (protocol.Cmd, "MAV_CMD", "MAV_CMD_"),
         (protocol.MavResult, "MAV_RESULT", "MAV_RESULT_"),
         (protocol.MavType, "MAV_TYPE", "MAV_TYPE_"),
         (protocol.MavAutopilot, "MAV_AUTOPILOT", "MAV_AUTOPILOT_")]


# In MAVLink's common.xml, but newer than the dialect of the pymavlink this project pins.
NEWER_THAN_THE_DIALECT = {(protocol.MavResult, "CANCELLED")}


@pytest.mark.parametrize("enum, mavlink, prefix", ENUMS, ids=lambda e: getattr(e, "__name__", e))
def test_protocol_enums_are_mavlinks(enum, mavlink, prefix):
    entries = mavlink2.enums[mavlink]
    for member in enum:
        if (enum, member.name) in NEWER_THAN_THE_DIALECT and member.value not in entries:
            continue
        assert entries[member.value].name == prefix + member.name, member


def test_message_ids_are_mavlinks():
    for member in protocol.MsgId:
        assert mavlink2.mavlink_map[member.value].msgname == member.name


def test_mission_type_names_are_mavlinks():
    for value, name in MISSION_TYPE_NAMES.items():
        entry = mavlink2.enums["MAV_MISSION_TYPE"][value].name
        assert name.split()[0] == entry.removeprefix("MAV_MISSION_TYPE_").lower()


@pytest.mark.parametrize("wire", _WIRE, ids=lambda w: w.name)
def test_codec_table_names_real_fields(wire):
    # Every field the table reads or writes is a field of pymavlink's message, and every one
    # of our message classes it names can go both ways.
    have = set(wire.pymavlink_class.fieldnames)
    for ours, conv in wire.carried:
        assert set((ours,) if conv is None else conv.theirs) <= have, ours
    assert set(wire.sent) <= have
    assert all(w.cls is not Unknown for w in _WIRE)


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.network
def test_udp_link_finds_the_autopilot_and_takes_its_sysid():
    port = free_udp_port()
    link = Link(parse_url(f"udpin:127.0.0.1:{port}"), identity=Identity.companion())
    peer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    peer.settimeout(2.0)
    try:
        # A GCS, a companion (autopilot INVALID) and then the autopilot; on loopback they are
        # in the link's socket when sendto returns, so no thread has to keep announcing them.
        for c, hb in ((Codec(255, 190), Heartbeat(type=MavType.GCS,
                                                  autopilot=MavAutopilot.INVALID)),
                      (Codec(7, 191), Heartbeat(type=MavType.ONBOARD_CONTROLLER,
                                                autopilot=MavAutopilot.INVALID)),
                      (Codec(42, 1), Heartbeat(type=MavType.QUADROTOR,
                                               autopilot=MavAutopilot.ARDUPILOTMEGA))):
            peer.sendto(c.encode(hb), ("127.0.0.1", port))
        v = wait_for_autopilot(link, timeout_s=5.0)
        assert (v.system, v.component, v.flavour) == (42, 1, "ardupilot")
        assert link.codec.system == 42 and link.codec.component == 191
        link.heartbeat()
        # what the bridge says next is ours, as the vehicle's sysid (a wait on the socket)
        reader = Codec(42, 1)
        ours = []
        while not ours:
            try:
                data, _ = peer.recvfrom(2048)
            except TimeoutError:
                pytest.fail("no heartbeat from the bridge within 2 s")
            ours = [r for r in reader.decode(data) if (r.src_system, r.src_component) == (42, 191)]
        assert ours[-1].msg.type == MavType.ONBOARD_CONTROLLER
        assert ours[-1].msg.autopilot == MavAutopilot.INVALID
    finally:
        peer.close()
        link.close()


class SteppingClock:
    """A link clock that moves ``step_s`` at each read: with steps as long as the link's
    longest receive wait (0.5 s), every wait is over when it is next read, so nothing blocks."""

    def __init__(self, step_s: float = 0.5, max_reads: int = 1000) -> None:
        self.now = 100.0
        self.step_s = step_s
        self.reads = 0
        self.max_reads = max_reads

    def __call__(self) -> float:
        self.reads += 1
        if self.reads > self.max_reads:
            raise AssertionError(f"read {self.max_reads} times: the wait never gave up")
        self.now += self.step_s
        return self.now


@pytest.mark.network
def test_no_autopilot_is_a_link_error_once_the_wait_is_over_on_the_links_clock():
    port = free_udp_port()
    clock = SteppingClock()
    with Link(parse_url(f"udpin:127.0.0.1:{port}"), clock=clock) as link:
        start = clock.now
        with pytest.raises(LinkError, match=rf"no autopilot heartbeat on udpin:127.0.0.1:{port} "
                                            r"within 3 s: nothing arrived at all"):
            wait_for_autopilot(link, timeout_s=3.0)
        # not before 3 s of the link's clock, and at the first look after that (a turn of its
        # loop reads the clock 4 times here: 2 s)
        assert 3.0 <= clock.now - start <= 3.0 + 4 * clock.step_s


def test_unopenable_link_is_a_link_error():
    with pytest.raises(LinkError, match="cannot open"):
        Link(parse_url("serial:/dev/does-not-exist-blovl:57600"))
