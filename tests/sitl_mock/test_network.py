"""The running mock (``python -m sitl_mock``) over loopback UDP, with pymavlink as the client.

Every wait is for a MAVLink message or for the process to exit, with a timeout.
"""

from __future__ import annotations

import math
import re
import signal
import subprocess
import time

import pytest
from shapely.geometry import LineString, Polygon

from sitl_mock.geo import LocalFrame
from sitl_mock.limits import MAX_SPEEDUP
from sitl_mock.track import read_track

from .procs import MAVLINK_SILENCE_S, Gcs, running_mock

pytestmark = pytest.mark.network

HOME = (47.397742, 8.545594, 488.0)
FRAME = LocalFrame(*HOME)
KEY = bytes(range(32))


@pytest.fixture
def mavutil(monkeypatch):
    monkeypatch.setenv("MAVLINK20", "1")
    from pymavlink import mavutil as module
    return module


@pytest.fixture
def gcs(mavutil):
    g = Gcs(mavutil)
    yield g
    g.close()


def upload(gcs: Gcs, items: list[tuple], mission_type: int = 0, request: str | None = None):
    """Upload (frame, command, lat, lon, z, param1) tuples as the vehicle asks for them."""
    gcs.mav.mission_count_send(1, 1, len(items), mission_type)
    kinds = ["MISSION_REQUEST", "MISSION_REQUEST_INT"]
    while True:
        msg = gcs.expect(kinds + ["MISSION_ACK"])
        if msg.get_type() == "MISSION_ACK":
            return msg
        if request is not None:
            assert msg.get_type() == request
        frame, command, lat, lon, z, p1 = items[msg.seq]
        gcs.mav.mission_item_int_send(1, 1, msg.seq, frame, command, int(msg.seq == 1), 1, p1,
                                      0, 0, 0, round(lat * 1e7), round(lon * 1e7), z,
                                      mission_type)


def download(gcs: Gcs, mission_type: int = 0) -> list:
    gcs.mav.mission_request_list_send(1, 1, mission_type)
    n = gcs.expect("MISSION_COUNT").count
    items = []
    for seq in range(n):
        gcs.mav.mission_request_int_send(1, 1, seq, mission_type)
        items.append(gcs.expect("MISSION_ITEM_INT", where=lambda m, seq=seq: m.seq == seq))
    gcs.mav.mission_ack_send(1, 1, 0, mission_type)
    return items


def waypoints(legs, takeoff_m=10.0) -> list[tuple]:
    """ArduPilot's mission: home, takeoff, then (east, north, rel_alt) waypoints."""
    items = [(0, 16, *HOME, 0.0), (6, 22, HOME[0], HOME[1], takeoff_m, 0.0)]
    for e, n, up in legs:
        lat, lon = FRAME.to_geodetic(e, n)
        items.append((6, 16, lat, lon, up, 0.0))
    return items


def fly(gcs: Gcs, legs):
    ack = upload(gcs, waypoints(legs))
    assert ack.type == 0
    gcs.arm_when_ready()
    assert gcs.command(300).result == 0  # MAV_CMD_MISSION_START
    last = len(legs) + 1
    gcs.expect("MISSION_ITEM_REACHED", 30.0, lambda m: m.seq == last)
    return last


# --------------------------------------------------------------------------- identity


@pytest.mark.parametrize("flavour, autopilot", [("ardupilot", 3), ("px4", 12)])
def test_first_heartbeat_says_who_it_is(gcs, flavour, autopilot):
    with running_mock("--link", f"udpout:127.0.0.1:{gcs.port}", "--flavour", flavour):
        hb = gcs.expect("HEARTBEAT")
        assert (hb.get_srcSystem(), hb.get_srcComponent()) == (1, 1)
        assert (hb.type, hb.autopilot) == (2, autopilot)
        version = gcs.command(512, 148)  # REQUEST_MESSAGE AUTOPILOT_VERSION
        assert version.result == 0
        caps = gcs.expect("AUTOPILOT_VERSION").capabilities
        assert caps & 4  # MAV_PROTOCOL_CAPABILITY_MISSION_INT


def test_arming_is_refused_at_first_with_a_prearm_text(gcs):
    # The flavour's own delay (ArduPilot: 20 vehicle seconds, 2 s here), no --ready-after.
    with running_mock("--link", f"udpout:127.0.0.1:{gcs.port}", "--speedup", "10"):
        gcs.expect("HEARTBEAT")
        ack = gcs.command(400, 1)
        assert ack.result == 4  # MAV_RESULT_FAILED
        text = gcs.expect("STATUSTEXT", where=lambda m: m.text.startswith("PreArm"))
        assert text.severity <= 3
        gcs.arm_when_ready()
        # Asked for at once: the 1 Hz beat could come after the auto-disarm on the ground
        # (10 vehicle seconds, 1 s here).
        assert gcs.command(512, 0).result == 0  # MAV_CMD_REQUEST_MESSAGE HEARTBEAT
        gcs.expect("HEARTBEAT", where=lambda m: m.base_mode & 128)


# --------------------------------------------------------------------------- missions


@pytest.mark.parametrize("flavour, asks_with", [("ardupilot", "MISSION_REQUEST"),
                                                ("px4", "MISSION_REQUEST_INT")])
def test_pymavlink_upload_and_download_of_each_type(gcs, flavour, asks_with):
    with running_mock("--link", f"udpout:127.0.0.1:{gcs.port}", "--flavour", flavour):
        gcs.expect("HEARTBEAT")
        mission = waypoints([(0, 40, 10), (40, 40, 12)])
        fence = [(0, 5002, *FRAME.to_geodetic(e, n), 0.0, 4.0)
                 for e, n in ((10, 10), (20, 10), (20, 20), (10, 20))]
        rally = [(6, 5100, *FRAME.to_geodetic(-30, 5), 15.0, 0.0)]
        for mission_type, items in ((0, mission), (1, fence), (2, rally)):
            ack = upload(gcs, items, mission_type, request=asks_with)
            assert (ack.type, ack.mission_type) == (0, mission_type)
            back = download(gcs, mission_type)
            assert len(back) == len(items)
            for (frame, command, lat, lon, z, _p1), got in zip(items, back):
                if flavour == "ardupilot" and mission_type == 0 and got.seq == 0:
                    assert (got.x, got.y, got.z) == (473977420, 85455940, 488.0)  # real home
                    continue
                assert (got.command, got.x, got.y) == (command, round(lat * 1e7), round(lon * 1e7))
                assert got.z == pytest.approx(z, abs=0.005)


def test_flight_plan_received_is_announced(gcs):
    with running_mock("--link", f"udpout:127.0.0.1:{gcs.port}"):
        gcs.expect("HEARTBEAT")
        assert upload(gcs, waypoints([(0, 30, 10)])).type == 0
        gcs.expect("STATUSTEXT", where=lambda m: m.text == "Flight plan received")


# --------------------------------------------------------------------------- flight


def test_flown_track_goes_round_an_obstacle_and_never_enters_it(gcs, tmp_path):
    track = tmp_path / "track.jsonl"
    # A block between home and the goal; the plan goes round its north-west corner.
    block = Polygon([(10, 10), (90, 10), (90, 90), (10, 90)])
    legs = [(0, 100, 15), (100, 100, 15)]
    with running_mock("--link", f"udpout:127.0.0.1:{gcs.port}", "--speedup", "20",
                      "--speed", "10", "--ready-after", "2", "--track", str(track)) as mock:
        gcs.expect("HEARTBEAT")
        fly(gcs, legs)
        assert mock.stop() == 0
    records = read_track(str(track))
    assert records and {"t_s", "lat", "lon", "alt_m", "rel_alt_m", "east_m", "north_m",
                        "mode", "armed", "seq"} <= set(records[0])
    path = LineString([(r["east_m"], r["north_m"]) for r in records])
    assert not path.intersects(block)
    end = records[-1]
    assert math.dist((end["east_m"], end["north_m"]), (100, 100)) <= 2.5
    assert end["rel_alt_m"] == pytest.approx(15.0, abs=2.0)
    lat, lon = FRAME.to_geodetic(end["east_m"], end["north_m"])
    assert (end["lat"], end["lon"]) == pytest.approx((lat, lon), abs=1e-8)


def test_wind_flag_pushes_the_vehicle_off_its_line(gcs, tmp_path):
    track = tmp_path / "track.jsonl"
    with running_mock("--link", f"udpout:127.0.0.1:{gcs.port}", "--speedup", "20",
                      "--speed", "6", "--wind=4,0", "--seed", "3", "--ready-after", "2",
                      "--track", str(track)) as mock:
        gcs.expect("HEARTBEAT")
        last = fly(gcs, [(0, 0, 10), (0, 150, 10)])
        assert mock.stop() == 0
    leg = [r for r in read_track(str(track)) if r["seq"] == last]
    assert max(abs(r["east_m"]) for r in leg) > 1.5


@pytest.mark.parametrize("flavour, override, mode, text", [
    ("ardupilot", {"chan5_raw": 1300}, 2, None),  # flight-mode channel: ALT_HOLD's band
    ("px4", {"chan1_raw": 1700}, 3 << 16, "Pilot took over using sticks"),  # POSCTL
])
def test_rc_override_from_a_second_client_changes_the_mode(mavutil, flavour, override, mode,
                                                           text):
    pilot, other = Gcs(mavutil), Gcs(mavutil, sysid=246)
    channels = [override.get(f"chan{n}_raw", 0xFFFF) for n in range(1, 9)]
    try:
        with running_mock("--link", f"udpout:127.0.0.1:{pilot.port}", "--link",
                          f"udpout:127.0.0.1:{other.port}", "--flavour", flavour,
                          "--ready-after", "0"):
            pilot.expect("HEARTBEAT")
            other.expect("HEARTBEAT")
            if flavour == "px4":
                pilot.arm_when_ready()  # the sticks take over from an AUTO mode only armed
            # Sent as a ground station does, a few times a second, until the mode shows.
            end = time.monotonic() + MAVLINK_SILENCE_S
            beat, texts = None, []
            while time.monotonic() < end and not (beat and beat.custom_mode == mode):
                other.mav.rc_channels_override_send(1, 1, *channels)
                msg = pilot.conn.recv_match(type=["HEARTBEAT", "STATUSTEXT"], blocking=True,
                                            timeout=0.2)
                if msg is not None and msg.get_type() == "STATUSTEXT":
                    texts.append(msg.text)
                elif msg is not None:
                    beat = msg
            assert beat is not None and beat.custom_mode == mode
            if text is not None:
                assert texts.count(text) == 1  # once, though the stick stays there
    finally:
        pilot.close()
        other.close()


def test_px4_upload_in_flight_resets_to_item_0(gcs):
    plan = [(0, 40, 10), (40, 40, 10), (40, 80, 10)]
    replan = [(-20, 60, 12), (-20, 100, 12)]

    def items(legs):
        return [(6, 16, *FRAME.to_geodetic(e, n), up, 0.0) for e, n, up in legs]

    with running_mock("--link", f"udpout:127.0.0.1:{gcs.port}", "--flavour", "px4",
                      "--speedup", "20", "--speed", "10", "--ready-after", "0"):
        gcs.expect("HEARTBEAT")
        assert upload(gcs, items(plan)).type == 0
        gcs.arm_when_ready()
        assert gcs.command(300).result == 0  # MAV_CMD_MISSION_START
        gcs.expect("MISSION_ITEM_REACHED", 30.0, lambda m: m.seq == 1)
        assert upload(gcs, items(replan)).type == 0  # with current=1 on item 1: no matter
        current = gcs.expect("MISSION_CURRENT", where=lambda m: m.total == len(replan))
        assert current.seq == 0
        assert gcs.expect("MISSION_ITEM_REACHED", 30.0).seq == 0  # the new item 0, first
        assert gcs.expect("MISSION_ITEM_REACHED", 30.0).seq == 1
        pos = gcs.expect("GLOBAL_POSITION_INT")
        e, n = FRAME.to_local(pos.lat * 1e-7, pos.lon * 1e-7)
        assert math.dist((e, n, pos.relative_alt / 1000), replan[-1]) <= 2.5


# --------------------------------------------------------------------------- links


def test_signing_key_makes_it_ignore_unsigned_messages(mavutil):
    gcs = Gcs(mavutil)
    try:
        with running_mock("--link", f"udpout:127.0.0.1:{gcs.port}", "--signing-key",
                          KEY.hex()) as mock:
            hb = gcs.expect("HEARTBEAT")
            assert hb.get_msgbuf()[2] & 0x01  # MAVLINK_IFLAG_SIGNED: it signs what it sends
            # Unsigned: no answer, while heartbeats keep coming.
            gcs.mav.command_long_send(1, 1, 512, 0, 148, 0, 0, 0, 0, 0, 0)
            for _ in range(2):
                gcs.expect("HEARTBEAT")
            assert gcs.conn.recv_match(type="COMMAND_ACK", blocking=False) is None
            gcs.conn.setup_signing(KEY, sign_outgoing=True)
            assert gcs.command(512, 148).result == 0
            assert gcs.expect("HEARTBEAT").get_signed()  # and with our key
            assert mock.stop() == 0
            assert "rejected 1 unsigned" in mock.stderr
    finally:
        gcs.close()


# At the highest speedup the loop has the most to do; signals and --duration still end it.


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_signals_end_it_cleanly_at_the_highest_speedup(gcs, sig):
    # How soon it comes back to its stop checks is the bounded work of a turn (see
    # test_autopilot's bounded-work tests); here: the signal ends it, cleanly, and says so.
    with running_mock("--link", f"udpout:127.0.0.1:{gcs.port}", "--speedup",
                      f"{MAX_SPEEDUP:g}", "--ready-after", "0") as mock:
        gcs.expect("HEARTBEAT")
        try:
            code = mock.stop(sig, timeout_s=MAVLINK_SILENCE_S)
        except subprocess.TimeoutExpired:
            pytest.fail(f"still running {MAVLINK_SILENCE_S:g} s after "
                        f"{signal.Signals(sig).name}:\n{mock.stderr}")
        assert code == 0, mock.stderr
        assert f"({signal.Signals(sig).name})" in mock.stderr


def test_duration_ends_it_by_itself_at_the_highest_speedup(gcs):
    # When it stops (after duration_s link seconds, not before) is test_runner's, on a fake
    # clock; here: the flag is obeyed with nobody stopping it, and the exit is clean.
    with running_mock("--link", f"udpout:127.0.0.1:{gcs.port}", "--speedup",
                      f"{MAX_SPEEDUP:g}", "--duration", "1") as mock:
        gcs.expect("HEARTBEAT")
        try:
            code = mock.wait(MAVLINK_SILENCE_S)
        except subprocess.TimeoutExpired:
            pytest.fail(f"--duration 1 still running after {MAVLINK_SILENCE_S:g} s:\n"
                        f"{mock.stderr}")
        assert code == 0, mock.stderr
        # "stopped after N s" with no "(SIGTERM)": no signal ended it
        assert re.search(r"stopped after [0-9.]+ s\n", mock.stderr), mock.stderr


def test_udpin_link_answers_whoever_speaks_first(mavutil):
    from .procs import free_udp_port
    port = free_udp_port()
    with running_mock("--link", f"udpin:127.0.0.1:{port}") as mock:
        gcs = Gcs(mavutil, f"udpout:127.0.0.1:{port}")
        try:
            end = time.monotonic() + MAVLINK_SILENCE_S
            hb = None
            while hb is None and time.monotonic() < end:
                gcs.mav.heartbeat_send(6, 8, 0, 0, 0)  # until the mock is up and hears it
                hb = gcs.conn.recv_match(type="HEARTBEAT", blocking=True, timeout=0.3)
            assert hb is not None and hb.get_srcSystem() == 1
            assert "listening on udpin" in mock.stderr
        finally:
            gcs.close()


def test_several_links_each_get_the_vehicle(mavutil):
    a, b = Gcs(mavutil), Gcs(mavutil, sysid=246)
    try:
        with running_mock("--link", f"udpout:127.0.0.1:{a.port}", "--link",
                          f"udpout:127.0.0.1:{b.port}", "--ready-after", "0"):
            assert a.expect("HEARTBEAT").get_srcSystem() == 1
            assert b.expect("HEARTBEAT").get_srcSystem() == 1
            assert b.command(512, 242).result == 0  # home, known from the start here
    finally:
        a.close()
        b.close()


def test_total_loss_lets_nothing_through(gcs):
    with running_mock("--link", f"udpout:127.0.0.1:{gcs.port}", "--loss", "1",
                      "--duration", "1.5") as mock:
        assert mock.wait(10.0) == 0
        assert gcs.conn.recv_match(blocking=False) is None
        assert "out: dropped 0" not in mock.stderr and "dropped" in mock.stderr


def test_blovl_sim_runs_the_same_mock(gcs):
    with running_mock("sim", "--link", f"udpout:127.0.0.1:{gcs.port}", "--flavour", "px4",
                      "--duration", "1.5", module="mavlink_bridge") as mock:
        assert gcs.expect("HEARTBEAT").autopilot == 12
        assert mock.wait(10.0) == 0


def test_delay_flag_delays_both_ways(gcs, monkeypatch):
    """``--delay-ms 250`` holds what arrives and what leaves for 250 ms of the runner's clock.

    The command line builds its links and runner as always (real sockets on 127.0.0.1); only
    the runner's loop is replaced by a script that steps it at chosen link times, so the delay
    is seen in which step lets a message through, not measured with a clock.
    """
    from sitl_mock import cli
    from sitl_mock.runner import Simulator

    seen: dict[str, list] = {}

    def acks_at(sim: Simulator, now_s: float) -> list:
        sim.step(now_s)  # sent on loopback before step returns: there if it was sent
        out = []
        while (msg := gcs.conn.recv_match(type="COMMAND_ACK", blocking=False)) is not None:
            out.append(msg)
        return out

    class Scripted(Simulator):
        def run(self, *, duration_s=None, should_stop=lambda: False):
            vehicle_receive = self.autopilot.receive

            def receive(msg, *, src, now_s):
                if msg.get_type() == "COMMAND_LONG":
                    seen.setdefault("handled", []).append(now_s)
                return vehicle_receive(msg, src=src, now_s=now_s)

            self.autopilot.receive = receive
            self.step(0.0)   # the first heartbeat, held until 0.25
            self.step(0.25)
            gcs.expect("HEARTBEAT")  # the ground station learns the vehicle's address
            gcs.mav.command_long_send(1, 1, 512, 0, 242, 0, 0, 0, 0, 0, 0)
            # read off the socket at 1.0: handled at 1.25, its answer sent at 1.5
            seen["steps"] = [f"{t:g}: {len(acks_at(self, t))}"
                             for t in (1.0, 1.2499, 1.25, 1.4999, 1.5)]

    monkeypatch.setattr(cli, "Simulator", Scripted)
    args = cli.build_parser().parse_args(["--link", f"udpout:127.0.0.1:{gcs.port}",
                                          "--delay-ms", "250", "--ready-after", "0"])
    assert cli.run(args) == 0
    assert seen["handled"] == [1.25]  # 250 ms in
    assert seen["steps"] == ["1: 0", "1.2499: 0", "1.25: 0", "1.4999: 0", "1.5: 1"]  # and out


def test_duplicate_flag_delivers_everything_twice(gcs):
    with running_mock("--link", f"udpout:127.0.0.1:{gcs.port}", "--duplicate", "1"):
        first = gcs.expect("HEARTBEAT")
        again = gcs.expect("HEARTBEAT")
        assert again.get_seq() == first.get_seq()  # the same datagram, not the next beat
