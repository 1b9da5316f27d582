"""The mission server on its own: every vehicle-side case of MAVSDK's transfer tests.

Messages go through pymavlink in both directions (conftest.Wire). Time is passed in; nothing
sleeps.
"""

from __future__ import annotations

import pytest

from sitl_mock.mavlink import dialect as mav
from sitl_mock.mission_server import MissionServer, ServerState

from .conftest import (
    GCS,
    OTHER,
    TYPE_COMMAND,
    Wire,
    ack,
    count,
    item,
    request_int,
    request_list,
    typed_item,
)

ACCEPTED = mav.MAV_MISSION_ACCEPTED
REQUEST_TYPE = {"ardupilot": "MISSION_REQUEST", "px4": "MISSION_REQUEST_INT"}


def types(msgs) -> list[str]:
    return [m.get_type() for m in msgs]


def only(msgs, kind: str):
    found = [m for m in msgs if m.get_type() == kind]
    assert len(found) == 1, f"expected one {kind} in {types(msgs)}"
    return found[0]


def upload(wire: Wire, items: list, *, t0: float = 0.0, mission_type: int = 0) -> list:
    """A clean upload; returns every message the server sent."""
    sent = wire.send(count(len(items), mission_type), t0)
    for i, it in enumerate(items):
        sent += wire.send(it, t0 + 0.01 * (i + 1))
    return sent


def download(wire: Wire, mission_type: int = 0, t0: float = 0.0) -> list:
    (answer,) = wire.send(request_list(mission_type), t0)
    assert answer.get_type() == "MISSION_COUNT"
    got = []
    for seq in range(answer.count):
        (it,) = wire.send(request_int(seq, mission_type), t0 + 0.01 * (seq + 1))
        assert it.get_type() == "MISSION_ITEM_INT" and it.seq == seq
        got.append(it)
    wire.send(ack(ACCEPTED, mission_type), t0 + 1.0)
    return got


# --------------------------------------------------------------------------- uploads


@pytest.mark.parametrize("mission_type", [0, 1, 2])
def test_upload_requests_each_item_in_order_and_stores_them(flavour, mission_type):
    wire = Wire(MissionServer(flavour=flavour))
    items = [typed_item(seq, mission_type, current=int(seq == 0)) for seq in range(4)]
    sent = wire.send(count(4, mission_type), 0.0)
    for seq, it in enumerate(items):
        request = only(sent, REQUEST_TYPE[flavour])
        assert (request.seq, request.mission_type) == (seq, mission_type)
        assert (request.target_system, request.target_component) == GCS
        assert wire.server.state is ServerState.RECEIVING
        sent = wire.send(it, 0.1 * (seq + 1))
    final = only(sent, "MISSION_ACK")
    assert (final.type, final.mission_type, final.target_system) == (ACCEPTED, mission_type, GCS[0])
    assert wire.server.state is ServerState.IDLE
    stored = wire.server.stored(mission_type)
    assert [(s.seq, s.command, s.x) for s in stored] == [(i.seq, i.command, i.x) for i in items]


def test_ardupilot_announces_a_received_flight_plan():
    wire = Wire(MissionServer(flavour="ardupilot"))
    sent = upload(wire, [item(0), item(1)])
    text = only(sent, "STATUSTEXT")
    assert text.text == "Flight plan received"


@pytest.mark.parametrize("mission_type", [0, 1, 2])
def test_empty_upload_clears_and_is_accepted(flavour, mission_type):
    wire = Wire(MissionServer(flavour=flavour))
    upload(wire, [typed_item(s, mission_type, current=int(s == 0)) for s in range(3)],
           mission_type=mission_type)
    sent = wire.send(count(0, mission_type), 5.0)
    assert only(sent, "MISSION_ACK").type == ACCEPTED
    home_only = 1 if (flavour == "ardupilot" and mission_type == 0) else 0
    assert wire.server.count(mission_type) == home_only
    assert wire.server.state is ServerState.IDLE


@pytest.mark.parametrize("mission_type", [0, 1, 2])
def test_too_many_items_get_no_space_and_change_nothing(flavour, mission_type):
    wire = Wire(MissionServer(flavour=flavour, capacity=5))
    upload(wire, [typed_item(s, mission_type, current=int(s == 0)) for s in range(3)],
           mission_type=mission_type)
    before = wire.server.stored(mission_type)
    sent = wire.send(count(6, mission_type), 5.0)
    assert only(sent, "MISSION_ACK").type == mav.MAV_MISSION_NO_SPACE
    assert wire.server.state is ServerState.IDLE
    assert wire.server.stored(mission_type) == before
    assert wire.send(count(5, mission_type), 6.0)[0].get_type() == REQUEST_TYPE[flavour]


def test_lost_request_is_sent_again_after_the_flavour_interval(flavour):
    server = MissionServer(flavour=flavour)
    wire = Wire(server)
    wire.send(count(3), 0.0)
    wire.send(item(0), 0.1)  # the server now asks for 1; pretend that request was lost
    interval = server.request_interval_s
    assert wire.poll(0.1 + interval * 0.9) == []
    again = wire.poll(0.1 + interval * 1.01)
    assert only(again, REQUEST_TYPE[flavour]).seq == 1
    assert wire.poll(0.1 + interval * 1.5) == []  # not again until another interval
    assert only(wire.poll(0.1 + interval * 2.02), REQUEST_TYPE[flavour]).seq == 1


def test_silent_partner_gets_operation_cancelled_and_no_more_requests(flavour):
    server = MissionServer(flavour=flavour)
    wire = Wire(server)
    wire.send(count(3), 0.0)
    wire.send(item(0), 0.5)
    t, rerequests, cancels = 0.5, 0, []
    while t < 0.5 + server.give_up_after_s + 1.0:
        t += 0.05
        for m in wire.poll(t):
            if m.get_type() == REQUEST_TYPE[flavour]:
                rerequests += 1
            elif m.get_type() == "MISSION_ACK":
                cancels.append((t, m.type))
    assert rerequests >= 3
    assert len(cancels) == 1
    cancel_t, result = cancels[0]
    assert result == mav.MAV_MISSION_OPERATION_CANCELLED
    assert cancel_t == pytest.approx(0.5 + server.give_up_after_s, abs=0.06)
    assert server.state is ServerState.IDLE
    assert wire.poll(t + 10.0) == []


def test_a_slow_but_steady_upload_never_times_out(flavour):
    server = MissionServer(flavour=flavour)
    wire = Wire(server)
    n = 6
    gap = server.give_up_after_s * 0.6  # the whole upload lasts longer than give_up_after_s
    wire.send(count(n), 0.0)
    t = 0.0
    for seq in range(n):
        for step in range(1, 7):
            for m in wire.poll(t + gap * step / 6 - 0.01):
                assert m.get_type() != "MISSION_ACK"
        t += gap
        sent = wire.send(item(seq, current=int(seq == 0)), t)
    assert only(sent, "MISSION_ACK").type == ACCEPTED


def test_count_sent_again_by_the_partner_restarts_the_upload(flavour):
    wire = Wire(MissionServer(flavour=flavour))
    wire.send(count(3), 0.0)
    assert only(wire.send(count(3), 0.2), REQUEST_TYPE[flavour]).seq == 0
    wire.send(item(0, current=1), 0.3)
    assert only(wire.send(count(2), 0.4), REQUEST_TYPE[flavour]).seq == 0
    sent = wire.send(item(0, current=1), 0.5) + wire.send(item(1), 0.6)
    assert only(sent, "MISSION_ACK").type == ACCEPTED
    assert wire.server.count(0) == 2


def test_duplicate_item_is_dropped_and_the_upload_goes_on(flavour):
    wire = Wire(MissionServer(flavour=flavour))
    wire.send(count(3), 0.0)
    wire.send(item(0, current=1), 0.1)
    dup = wire.send(item(0, current=1), 0.2)
    if flavour == "ardupilot":
        # ArduPilot answers INVALID_SEQUENCE, yet the upload is not over.
        assert only(dup, "MISSION_ACK").type == mav.MAV_MISSION_INVALID_SEQUENCE
    else:
        assert dup == []
    assert wire.server.state is ServerState.RECEIVING
    sent = wire.send(item(1, z=30.0), 0.3) + wire.send(item(2, z=40.0), 0.4)
    assert only(sent, "MISSION_ACK").type == ACCEPTED
    assert [s.z for s in wire.server.stored(0)[1:]] == [30.0, 40.0]


def test_item_out_of_order_is_dropped_and_the_expected_one_asked_again(flavour):
    server = MissionServer(flavour=flavour)
    wire = Wire(server)
    wire.send(count(3), 0.0)
    wire.send(item(0, current=1), 0.1)
    wire.send(item(2, z=99.0), 0.15)  # item 1 was lost, 2 overtook it
    assert server.state is ServerState.RECEIVING
    assert 99.0 not in [s.z for s in server.stored(0)]  # neither flavour stored item 2
    again = wire.poll(0.15 + server.request_interval_s)
    assert only(again, REQUEST_TYPE[flavour]).seq == 1
    sent = wire.send(item(1, z=31.0), 1.5) + wire.send(item(2, z=32.0), 1.6)
    assert only(sent, "MISSION_ACK").type == ACCEPTED
    assert [s.z for s in server.stored(0)[1:]] == [31.0, 32.0]


def test_another_partner_is_denied_while_an_upload_runs(flavour):
    wire = Wire(MissionServer(flavour=flavour))
    wire.send(count(2), 0.0)
    assert only(wire.send(count(5), 0.1, who=OTHER), "MISSION_ACK").type == mav.MAV_MISSION_DENIED
    denied_item = only(wire.send(item(0), 0.2, who=OTHER), "MISSION_ACK")
    assert (denied_item.type, denied_item.target_system) == (mav.MAV_MISSION_DENIED, OTHER[0])
    denied_list = only(wire.send(request_list(), 0.25, who=OTHER), "MISSION_ACK")
    assert denied_list.type == mav.MAV_MISSION_DENIED
    assert wire.server.partner == GCS
    sent = wire.send(item(0, current=1), 0.3) + wire.send(item(1), 0.4)
    assert only(sent, "MISSION_ACK").type == ACCEPTED


def test_partner_cancel_ends_the_upload(flavour):
    server = MissionServer(flavour=flavour)
    wire = Wire(server)
    upload(wire, [item(0, current=1), item(1, z=10.0), item(2, z=11.0)])
    wire.send(count(3), 1.0)
    wire.send(item(0, current=1), 1.1)
    assert wire.send(ack(mav.MAV_MISSION_OPERATION_CANCELLED), 1.2) == []
    assert server.state is ServerState.IDLE
    assert wire.poll(1.2 + server.request_interval_s * 3) == []


def test_an_accepted_ack_from_the_client_mid_upload_does_not_end_it(flavour):
    wire = Wire(MissionServer(flavour=flavour))
    wire.send(count(2), 0.0)
    wire.send(ack(ACCEPTED), 0.1)
    assert wire.server.state is ServerState.RECEIVING


def test_unrelated_messages_do_not_disturb_a_transfer(flavour):
    wire = Wire(MissionServer(flavour=flavour))
    noise = [mav.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3),
             mav.MAVLink_mission_current_message(0, 0, 0, 0),
             mav.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)]
    sent = wire.send(count(2), 0.0)
    for m in noise:
        assert wire.send(m, 0.05) == []
    sent = wire.send(item(0, current=1), 0.1)
    for m in noise:
        assert wire.send(m, 0.15) == []
    sent = wire.send(item(1), 0.2)
    assert only(sent, "MISSION_ACK").type == ACCEPTED


def test_messages_for_another_vehicle_are_ignored(flavour):
    wire = Wire(MissionServer(flavour=flavour))
    assert wire.send(count(2, target=(7, 1)), 0.0) == []
    assert wire.send(request_list(target=(7, 1)), 0.0) == []
    assert wire.server.state is ServerState.IDLE
    # target_component 0 (any) and 190 (mission planner) are for us.
    assert types(wire.send(count(2, target=(1, 190)), 0.1)) == [REQUEST_TYPE[flavour]]


@pytest.mark.parametrize("bad, result", [
    ({"command": 4242}, mav.MAV_MISSION_UNSUPPORTED),
    ({"command": mav.MAV_CMD_NAV_RALLY_POINT}, mav.MAV_MISSION_UNSUPPORTED),
    ({"frame": mav.MAV_FRAME_LOCAL_NED}, mav.MAV_MISSION_UNSUPPORTED_FRAME),
])
def test_invalid_item_aborts_the_upload_with_its_reason(flavour, bad, result):
    wire = Wire(MissionServer(flavour=flavour))
    wire.send(count(3), 0.0)
    wire.send(item(0, current=1), 0.1)
    sent = wire.send(item(1, **bad), 0.2)
    assert only(sent, "MISSION_ACK").type == result
    assert wire.server.state is ServerState.IDLE


def test_fence_polygon_needs_three_vertices(flavour):
    wire = Wire(MissionServer(flavour=flavour))
    wire.send(count(1, 1), 0.0)
    sent = wire.send(item(0, 1, command=TYPE_COMMAND[1], param1=2.0), 0.1)
    assert only(sent, "MISSION_ACK").type == mav.MAV_MISSION_INVALID_PARAM1


def test_legacy_mission_item_upload_is_accepted_in_degrees(flavour):
    wire = Wire(MissionServer(flavour=flavour))
    wire.send(count(2), 0.0)
    for seq in range(2):
        legacy = mav.MAVLink_mission_item_message(1, 1, seq, 3, 16, int(seq == 0), 1, 0, 0, 0, 0,
                                                  47.3981234, 8.5461234, 25.0, 0)
        sent = wire.send(legacy, 0.1 * (seq + 1))
    assert only(sent, "MISSION_ACK").type == ACCEPTED
    stored = wire.server.stored(0)[1]
    # float32 degrees hold about 2e-6 degrees near 47: the legacy message's own limit.
    assert abs(stored.x - 473981234) <= 20 and abs(stored.y - 85461234) <= 20


def test_px4_keeps_the_old_plan_until_the_new_one_is_complete():
    server = MissionServer(flavour="px4")
    wire = Wire(server)
    upload(wire, [item(0, current=1, z=10.0), item(1, z=11.0), item(2, z=12.0)])
    old = server.items(0)
    wire.send(count(2), 5.0)
    wire.send(item(0, current=1, z=50.0), 5.1)
    assert server.items(0) == old
    # Abandoned: PX4 still has the whole old plan.
    for t in range(6, 12):
        wire.poll(float(t))
    assert server.state is ServerState.IDLE
    assert server.items(0) == old


def test_ardupilot_replaces_the_plan_as_items_arrive():
    server = MissionServer(flavour="ardupilot")
    wire = Wire(server)
    upload(wire, [item(0), item(1, z=10.0, current=1), item(2, z=11.0), item(3, z=12.0)])
    rev = server.revision(0)
    wire.send(count(3), 5.0)  # truncates to 3 at once
    assert server.count(0) == 3
    wire.send(item(0), 5.1)
    wire.send(item(1, z=50.0), 5.2)
    assert [s.z for s in server.stored(0)[1:]] == [50.0, 11.0]
    assert server.revision(0) > rev
    for t in range(6, 16):
        wire.poll(float(t))  # abandoned: the mix of new and old stays
    assert [s.z for s in server.stored(0)[1:]] == [50.0, 11.0]


def test_px4_answers_a_repeated_last_item_with_the_ack_again():
    wire = Wire(MissionServer(flavour="px4"))
    upload(wire, [item(0, current=1), item(1)])
    again = wire.send(item(1), 1.0)
    assert only(again, "MISSION_ACK").type == ACCEPTED


def test_px4_upload_makes_item_0_current_whatever_the_current_flags():
    server = MissionServer(flavour="px4")
    wire = Wire(server)
    upload(wire, [item(0), item(1), item(2, current=1)])
    assert server.current_seq == 0
    wire.send(mav.MAVLink_mission_set_current_message(1, 1, 2), 1.0)
    assert server.current_seq == 2
    # Again, and shorter: the swap resets to 0 whatever was current before.
    upload(wire, [item(0), item(1, current=1)], t0=2.0)
    assert server.current_seq == 0
    assert server.mission_current_message().seq == 0


def test_ardupilot_keeps_the_current_seq_across_a_shorter_upload():
    server = MissionServer(flavour="ardupilot")
    wire = Wire(server)
    upload(wire, [item(0)] + [item(s, z=10.0 + s) for s in range(1, 5)])
    assert server.set_current(3)
    upload(wire, [item(0), item(1, current=1), item(2)], t0=1.0)
    current = server.mission_current_message()
    assert (server.current_seq, current.seq, current.total) == (3, 3, 2)  # past the end


# --------------------------------------------------------------------------- downloads


@pytest.mark.parametrize("mission_type", [0, 1, 2])
def test_download_returns_what_was_uploaded(flavour, mission_type):
    wire = Wire(MissionServer(flavour=flavour, home=(47.397742, 8.545594, 488.0)))
    items = [typed_item(s, mission_type, current=int(s == 0), z=20.0 + s) for s in range(4)]
    upload(wire, items, mission_type=mission_type)
    got = download(wire, mission_type, t0=2.0)
    assert len(got) == 4
    for sent, back in zip(items, got):
        assert (back.target_system, back.target_component) == GCS
        assert back.mission_type == mission_type
        if flavour == "ardupilot" and mission_type == 0 and back.seq == 0:
            continue
        assert (back.command, back.x, back.y, back.z) == (sent.command, sent.x, sent.y, sent.z)
        expected_frame = 3 if flavour == "ardupilot" else 6  # ArduPilot: INT frames as float
        assert back.frame == expected_frame


def test_ardupilot_downloads_its_real_home_as_seq_0():
    wire = Wire(MissionServer(flavour="ardupilot", home=(47.397742, 8.545594, 488.0)))
    upload(wire, [item(0, lat=1.0, lon=2.0, z=0.0), item(1, current=1)])
    home = download(wire, 0, t0=1.0)[0]
    assert (home.frame, home.x, home.y, home.z) == (0, 473977420, 85455940, 488.0)
    assert wire.server.mission_total == 1


def test_ardupilot_stores_altitudes_in_whole_centimetres():
    wire = Wire(MissionServer(flavour="ardupilot"))
    upload(wire, [item(0), item(1, z=12.3456, current=1)])
    assert download(wire, 0, t0=1.0)[1].z == pytest.approx(12.35, abs=1e-5)


@pytest.mark.parametrize("mission_type", [0, 1, 2])
def test_download_of_nothing(flavour, mission_type):
    wire = Wire(MissionServer(flavour=flavour))
    (answer,) = wire.send(request_list(mission_type), 0.0)
    expected = 1 if (flavour == "ardupilot" and mission_type == 0) else 0
    assert (answer.get_type(), answer.count, answer.mission_type) == (
        "MISSION_COUNT", expected, mission_type)
    assert wire.server.state is ServerState.IDLE


def test_a_request_asked_again_is_answered_again(flavour):
    wire = Wire(MissionServer(flavour=flavour))
    upload(wire, [item(0, current=1), item(1, z=33.0), item(2)])
    wire.send(request_list(), 1.0)
    wire.send(request_int(0), 1.1)
    first = wire.send(request_int(1), 1.2)
    second = wire.send(request_int(1), 1.3)  # our item was lost on the way back
    assert only(first, "MISSION_ITEM_INT").z == only(second, "MISSION_ITEM_INT").z == 33.0


def test_request_beyond_the_end_is_an_error(flavour):
    wire = Wire(MissionServer(flavour=flavour))
    upload(wire, [item(0, current=1), item(1)])
    wire.send(request_list(), 1.0)
    answer = only(wire.send(request_int(5), 1.1), "MISSION_ACK")
    # ArduPilot names the sequence number; PX4 answers a request it did not expect with ERROR.
    expected = {"ardupilot": mav.MAV_MISSION_INVALID_SEQUENCE, "px4": mav.MAV_MISSION_ERROR}
    assert answer.type == expected[flavour]
    assert wire.server.state is ServerState.IDLE


def test_legacy_request_is_answered_with_a_legacy_item(flavour):
    wire = Wire(MissionServer(flavour=flavour))
    upload(wire, [item(0, current=1), item(1, lat=47.3981234, lon=8.5461234)])
    wire.send(request_list(), 1.0)
    wire.send(request_int(0), 1.1)
    legacy = mav.MAVLink_mission_request_message(1, 1, 1, 0)
    answer = only(wire.send(legacy, 1.2), "MISSION_ITEM")
    assert answer.x == pytest.approx(47.3981234, abs=2e-6)  # float32 degrees
    assert answer.y == pytest.approx(8.5461234, abs=2e-6)


def test_px4_download_has_one_partner_and_ends_with_its_ack():
    server = MissionServer(flavour="px4")
    wire = Wire(server)
    upload(wire, [item(0, current=1), item(1)])
    wire.send(request_list(), 1.0)
    assert server.state is ServerState.SENDING
    assert only(wire.send(request_list(), 1.1, who=OTHER), "MISSION_ACK").type == mav.MAV_MISSION_DENIED
    assert only(wire.send(request_int(0), 1.2, who=OTHER), "MISSION_ACK").type == mav.MAV_MISSION_DENIED
    wire.send(request_int(0), 1.3)
    wire.send(request_int(1), 1.4)
    wire.send(ack(ACCEPTED), 1.5)
    assert server.state is ServerState.IDLE


def test_px4_download_cancelled_or_abandoned_returns_to_idle():
    server = MissionServer(flavour="px4")
    wire = Wire(server)
    upload(wire, [item(0, current=1), item(1)])
    wire.send(request_list(), 1.0)
    wire.send(ack(mav.MAV_MISSION_OPERATION_CANCELLED), 1.1)
    assert server.state is ServerState.IDLE
    wire.send(request_list(), 2.0)
    wire.poll(2.0 + server.give_up_after_s + 0.1)
    assert server.state is ServerState.IDLE


def test_px4_upload_after_a_download_whose_final_ack_was_lost():
    server = MissionServer(flavour="px4")
    wire = Wire(server)
    upload(wire, [item(0, current=1), item(1)])
    wire.send(request_list(), 1.0)
    wire.send(request_int(0), 1.1)
    wire.send(request_int(1), 1.2)  # the client's ACK is lost
    assert only(wire.send(count(1), 1.3), "MISSION_REQUEST_INT").seq == 0


# --------------------------------------------------------------------------- clear, current


@pytest.mark.parametrize("mission_type", [0, 1, 2])
def test_clear_all_clears_one_type_only(flavour, mission_type):
    wire = Wire(MissionServer(flavour=flavour))
    for t in (0, 1, 2):
        upload(wire, [typed_item(s, t, current=int(s == 0)) for s in range(3)], mission_type=t,
               t0=t * 1.0)
    sent = wire.send(mav.MAVLink_mission_clear_all_message(1, 1, mission_type), 5.0)
    assert only(sent, "MISSION_ACK").type == ACCEPTED
    for t in (0, 1, 2):
        emptied = 1 if (flavour == "ardupilot" and t == 0) else 0
        assert wire.server.count(t) == (emptied if t == mission_type else 3)


def test_clear_all_with_type_255_clears_everything(flavour):
    wire = Wire(MissionServer(flavour=flavour))
    for t in (0, 1, 2):
        upload(wire, [typed_item(s, t, current=int(s == 0)) for s in range(2)], mission_type=t)
    sent = wire.send(mav.MAVLink_mission_clear_all_message(1, 1, 255), 5.0)
    assert only(sent, "MISSION_ACK").type == ACCEPTED
    assert [wire.server.count(t) for t in (1, 2)] == [0, 0]
    # MISSION_CURRENT.total of no mission: ArduPilot 0 (its home slot left out), PX4 65535.
    assert wire.server.mission_total == {"ardupilot": 0, "px4": 0xFFFF}[flavour]


def test_clear_during_an_upload_is_refused(flavour):
    wire = Wire(MissionServer(flavour=flavour))
    wire.send(count(2), 0.0)
    sent = wire.send(mav.MAVLink_mission_clear_all_message(1, 1, 0), 0.1)
    assert only(sent, "MISSION_ACK").type == mav.MAV_MISSION_ERROR
    assert wire.server.state is ServerState.RECEIVING


def test_set_current_is_confirmed_by_mission_current(flavour):
    server = MissionServer(flavour=flavour)
    wire = Wire(server)
    upload(wire, [item(0, current=1), item(1), item(2), item(3)])
    sent = wire.send(mav.MAVLink_mission_set_current_message(1, 1, 2), 1.0)
    current = only(sent, "MISSION_CURRENT")
    assert current.seq == 2 == server.current_seq
    assert current.total == (3 if flavour == "ardupilot" else 4)


def test_set_current_out_of_range_changes_nothing(flavour):
    server = MissionServer(flavour=flavour)
    wire = Wire(server)
    upload(wire, [item(0, current=1), item(1)])
    before = server.current_seq
    sent = wire.send(mav.MAVLink_mission_set_current_message(1, 1, 9), 1.0)
    assert "MISSION_CURRENT" not in types(sent)
    assert server.current_seq == before


def test_ardupilot_set_current_0_means_the_first_real_item():
    server = MissionServer(flavour="ardupilot")
    upload(Wire(server), [item(0), item(1), item(2)])
    assert server.set_current(0) and server.current_seq == 1
