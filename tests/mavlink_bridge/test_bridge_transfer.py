"""The transfer client's state machine against a vehicle scripted message by message.

The cases follow the checklist of MAVLINK.md (what MAVSDK's and QGroundControl's transfer tests
cover): COUNT resent and timed out, items resent, retries exhausted, early and error ACKs,
ArduPilot's INVALID_SEQUENCE, cancel, download duplicates, clear and set current.
"""

from __future__ import annotations

import pytest

from mavlink_bridge.errors import (
    BridgeInputError,
    LocalProtocolError,
    RemoteProtocolError,
    TransferCancelled,
    TransferRejected,
    TransferTimeout,
)
from mavlink_bridge.protocol import (
    Cmd,
    CommandAck,
    CommandLong,
    Heartbeat,
    MissionAck,
    MissionClearAll,
    MissionCount,
    MissionCurrent,
    MissionItem,
    MissionItemInt,
    MissionRequest,
    MissionRequestList,
    MissionResult,
    MissionSetCurrent,
    StatusText,
)
from mavlink_bridge.transfer import (
    OPERATIONS,
    Cancel,
    MissionTransfer,
    RttEstimator,
    State,
    Timeout,
    TransferConfig,
)

ME = (245, 191)
VEHICLE = {"target_system": 1, "target_component": 1}
FIXED = TransferConfig(timeout_s=0.5, adaptive=False, backoff=False, min_step_s=0.0,
                       min_step_ours_s=0.0)


def items(n, mission_type=0):
    return [MissionItem(seq=k, frame=6, command=16, current=int(k == 0), x=470000000 + k,
                        y=85000000 + k, z=10.0 + k, mission_type=mission_type)
            for k in range(n)]


def up(n=3, *, config=FIXED, **kw):
    t = MissionTransfer.upload(items(n, kw.pop("mission_type", 0)), **VEHICLE, config=config,
                               own_system=ME[0], own_component=ME[1], **kw)
    return t, t.start(0.0)


def req(seq, *, legacy=False, mission_type=0, to=ME):
    return MissionRequest(target_system=to[0], target_component=to[1], seq=seq,
                          mission_type=mission_type, legacy=legacy)


def ack(result=0, mission_type=0):
    return MissionAck(target_system=ME[0], target_component=ME[1], type=result,
                      mission_type=mission_type)


def sent_seqs(msgs):
    return [m.item.seq for m in msgs if isinstance(m, MissionItemInt)]


ACTIVE = {"upload": {State.UPLOAD_COUNT, State.UPLOAD_ITEMS},
          "download": {State.DOWNLOAD_LIST, State.DOWNLOAD_ITEMS},
          "clear": {State.CLEAR}, "set_current": {State.SET_CURRENT}}


@pytest.mark.parametrize("op", OPERATIONS, ids=lambda op: op.operation)
def test_every_active_state_handles_cancel_and_timeout_and_ended_states_nothing(op):
    table = op.TRANSITIONS
    states = {s for s, _ in table}
    assert states == ACTIVE[op.operation] and op.FIRST in states
    for s in states:
        assert table[(s, Cancel)] == "_cancel"
        assert (s, Timeout) in table
    assert not states & {State.IDLE, State.DONE, State.FAILED}
    assert all(callable(getattr(op, name, None)) for name in table.values())


def test_a_transfer_started_twice_is_our_protocol_error():
    t, _ = up(2)
    with pytest.raises(LocalProtocolError, match="already started"):
        t.start(0.1)


# -- upload -----------------------------------------------------------------------------------

@pytest.mark.parametrize("bad, match", [
    ([items(2)[1]], "seq 1"),
    (items(1) + items(2, mission_type=1)[1:], "mission_type 1"),
])
def test_upload_refuses_bad_input_before_sending(bad, match):
    with pytest.raises(BridgeInputError, match=match):
        MissionTransfer.upload(bad, **VEHICLE)


def test_upload_happy_path_answers_both_request_kinds():
    t, out = up(3)
    assert out == [MissionCount(**VEHICLE, count=3, mission_type=0)]
    assert sent_seqs(t.receive(req(0), now_s=0.1)) == [0]
    assert sent_seqs(t.receive(req(1, legacy=True), now_s=0.2)) == [1]  # ArduPilot's request
    assert sent_seqs(t.receive(req(2), now_s=0.3)) == [2]
    assert t.receive(ack(0), now_s=0.4) == [] and t.ok and t.error is None
    assert t.retries_total == 0


def test_count_is_resent_until_the_first_request_then_times_out():
    t, _ = up(2)
    for k in range(1, 6):
        out = t.poll(0.5 * k + 1e-9)
        assert out == [MissionCount(**VEHICLE, count=2, mission_type=0)]
    assert t.poll(2.5) == [] and t.poll(3.0 + 1e-9) == []
    assert isinstance(t.error, TransferTimeout)
    assert t.error.step == "count" and "5 retries" in str(t.error)
    assert t.retries_total == 5


def test_no_timeout_during_a_healthy_slow_transfer():
    t, _ = up(4)
    now = 0.0
    for k in range(4):
        now += 0.4  # each answer inside the 0.5 s timeout
        assert t.poll(now) == []
        t.receive(req(k), now_s=now)
    t.receive(ack(), now_s=now + 0.4)
    assert t.ok and t.retries_total == 0


def test_an_item_asked_again_is_sent_again_and_counts_as_a_retry():
    t, _ = up(3)
    t.receive(req(0), now_s=0.1)
    assert sent_seqs(t.receive(req(0), now_s=0.2)) == [0]
    t.receive(req(1), now_s=0.3)
    assert sent_seqs(t.receive(req(0), now_s=0.35)) == [0]  # going back is allowed
    assert sent_seqs(t.receive(req(1), now_s=0.4)) == [1]
    t.receive(req(2), now_s=0.5)
    t.receive(ack(), now_s=0.6)
    assert t.ok and t.retries_total == 3  # 0 twice more, 1 once more


def test_retries_are_exhausted_by_endless_re_requests():
    t, _ = up(3)
    t.receive(req(0), now_s=0.0)
    t.receive(req(1), now_s=0.01)
    for k in range(5):
        assert sent_seqs(t.receive(req(1), now_s=0.02 + k * 0.01)) == [1]
    assert t.receive(req(1), now_s=0.1) == []
    assert isinstance(t.error, TransferTimeout) and t.error.step == "item 1"


def test_item_timeout_resends_the_last_item():
    t, _ = up(3)
    t.receive(req(0), now_s=0.1)
    t.receive(req(1), now_s=0.2)
    assert sent_seqs(t.poll(0.7 + 1e-9)) == [1]
    assert t.state is State.UPLOAD_ITEMS and t.retries_total == 1


def test_request_beyond_count_fails_naming_the_seq():
    t, _ = up(3)
    t.receive(req(0), now_s=0.1)
    assert t.receive(req(3), now_s=0.2) == []
    assert isinstance(t.error, RemoteProtocolError)
    assert "seq 3" in str(t.error) and "3 items" in str(t.error)


@pytest.mark.parametrize("answered", [0, 1, 2])
def test_early_accept_is_a_protocol_error_whose_verdict_a_download_gives(answered):
    """The vehicle says it holds a whole mission: maybe ours (an earlier attempt it completed
    with this one's items), maybe not; the session reads it back to know."""
    t, _ = up(3)
    for k in range(answered):
        t.receive(req(k), now_s=0.1 * (k + 1))
    assert not t.final_ack_uncertain
    t.receive(ack(MissionResult.ACCEPTED), now_s=0.5)
    assert isinstance(t.error, RemoteProtocolError)
    assert f"({answered} of 3)" in str(t.error) and t.error.result == 0
    assert t.final_ack_uncertain and not t.sent_every_item


@pytest.mark.parametrize("code, name", [
    (MissionResult.DENIED, "MAV_MISSION_DENIED"),
    (MissionResult.NO_SPACE, "MAV_MISSION_NO_SPACE"),
    (MissionResult.UNSUPPORTED_FRAME, "MAV_MISSION_UNSUPPORTED_FRAME"),
    (MissionResult.INVALID_PARAM7, "MAV_MISSION_INVALID_PARAM7"),
    (MissionResult.ERROR, "MAV_MISSION_ERROR"),
])
@pytest.mark.parametrize("at", [None, 0, 1])
def test_error_ack_fails_naming_step_and_result(code, name, at):
    t, _ = up(3)
    if at is not None:
        for k in range(at + 1):
            t.receive(req(k), now_s=0.1)
    t.receive(ack(code), now_s=0.2)
    assert isinstance(t.error, TransferRejected)
    assert t.error.result == code and name in str(t.error)
    assert t.error.step == ("count" if at is None else f"item {at}")
    assert f"failed at {t.error.step}" in str(t.error)
    assert not t.final_ack_uncertain


def test_vehicle_cancel_ends_the_upload():
    t, _ = up(3)
    t.receive(req(0), now_s=0.1)
    t.receive(ack(MissionResult.OPERATION_CANCELLED), now_s=9.0)
    assert isinstance(t.error, TransferCancelled) and "cancelled" in str(t.error)


def test_invalid_sequence_mid_transfer_is_not_fatal():
    t, _ = up(3)
    t.receive(req(0), now_s=0.1)
    assert t.receive(ack(MissionResult.INVALID_SEQUENCE), now_s=0.15) == []
    assert not t.done
    t.receive(req(1), now_s=0.2)
    t.receive(req(2), now_s=0.3)
    t.receive(ack(), now_s=0.4)
    assert t.ok


def test_invalid_sequence_to_a_repeated_item_sends_the_next():
    # The vehicle stored item 1, its request for 2 was lost, our repeat of 1 is "out of
    # sequence": so it wants 2. ArduPilot would only ask again a second later.
    t, _ = up(4)
    t.receive(req(0), now_s=0.0)
    t.receive(req(1), now_s=0.01)
    assert sent_seqs(t.poll(0.6)) == [1]
    assert sent_seqs(t.receive(ack(MissionResult.INVALID_SEQUENCE), now_s=0.61)) == [2]
    t.receive(req(3), now_s=0.62)
    t.receive(ack(), now_s=0.63)
    assert t.ok


def test_final_ack_lost_is_marked_uncertain_not_success():
    t, _ = up(2)
    t.receive(req(0), now_s=0.0)
    t.receive(req(1), now_s=0.01)
    # the vehicle's ACCEPTED is lost; ArduPilot answers a repeat of the last item with ERROR
    assert sent_seqs(t.poll(0.52)) == [1]
    t.receive(ack(MissionResult.ERROR), now_s=0.53)
    assert not t.ok and t.final_ack_uncertain and t.error.step == "final ack"
    # and when nothing answers at all
    t2, _ = up(2)
    t2.receive(req(0), now_s=0.0)
    t2.receive(req(1), now_s=0.01)
    now = 0.01
    while not t2.done:
        now += 0.5
        t2.poll(now)
    assert isinstance(t2.error, TransferTimeout) and t2.final_ack_uncertain


def test_an_error_ack_after_the_last_item_leaves_the_verdict_to_a_download():
    t, _ = up(2)
    t.receive(req(0), now_s=0.0)
    t.receive(req(1), now_s=0.01)
    t.receive(ack(MissionResult.INVALID_PARAM7), now_s=0.02)
    assert isinstance(t.error, TransferRejected) and t.final_ack_uncertain
    assert "MAV_MISSION_INVALID_PARAM7" in str(t.error) and t.error.step == "final ack"


def test_unrelated_and_misaddressed_messages_are_ignored():
    t, _ = up(2)
    noise = [Heartbeat(type=2, autopilot=3), StatusText(severity=6, text="hello"),
             MissionCurrent(seq=0), req(0, to=(200, 191)), req(0, mission_type=1),
             ack(MissionResult.DENIED, mission_type=2), CommandAck(command=400, result=0)]
    for m in noise:
        assert t.receive(m, now_s=0.1) == []
    assert t.state is State.UPLOAD_COUNT
    t.receive(req(0), now_s=0.2)
    t.receive(req(1), now_s=0.3)
    t.receive(ack(), now_s=0.4)
    assert t.ok


def test_cancel_tells_the_vehicle():
    t, _ = up(3)
    t.receive(req(0), now_s=0.1)
    out = t.cancel(0.2)
    assert out == [MissionAck(**VEHICLE, type=MissionResult.OPERATION_CANCELLED,
                              mission_type=0)]
    assert isinstance(t.error, TransferCancelled) and t.done
    assert t.cancel(0.3) == [] and t.receive(req(1), now_s=0.3) == []


def test_upload_of_nothing_is_a_count_of_zero():
    t = MissionTransfer.upload([], **VEHICLE, config=FIXED, mission_type=1)
    assert t.start(0.0) == [MissionCount(**VEHICLE, count=0, mission_type=1)]
    t.receive(ack(0, mission_type=1), now_s=0.1)
    assert t.ok


def test_send_ahead_adds_the_next_item_to_a_repeat():
    t, _ = up(4, send_ahead=True)
    t.receive(req(0), now_s=0.0)
    t.receive(req(1), now_s=0.01)
    assert sent_seqs(t.poll(0.6)) == [1, 2]
    # PX4 took the unrequested 2 and asks for 3; the ACK after 3 is not early.
    t.receive(req(3), now_s=0.61)
    t.receive(ack(), now_s=0.62)
    assert t.ok


def test_step_is_given_up_only_after_min_step_s():
    cfg = TransferConfig(timeout_s=0.1, adaptive=False, backoff=False, min_step_s=2.0,
                         max_retries=2)
    t, _ = up(2, config=cfg)
    assert t.poll(0.1) and t.poll(0.2)           # two retries
    assert t.poll(0.4) == [] and not t.done      # out of retries, but waits for the vehicle
    assert t.deadline_s == pytest.approx(2.0)
    t.receive(req(0), now_s=1.5)                 # the vehicle's own re-request arrives
    assert not t.done and t.state is State.UPLOAD_ITEMS


# -- download ---------------------------------------------------------------------------------

def down(**kw):
    t = MissionTransfer.download(**VEHICLE, config=FIXED, own_system=ME[0],
                                 own_component=ME[1], **kw)
    return t, t.start(0.0)


def item_msg(seq, mission_type=0):
    return MissionItemInt(target_system=ME[0], target_component=ME[1],
                          item=items(seq + 1, mission_type)[seq])


def count(n, mission_type=0):
    return MissionCount(target_system=ME[0], target_component=ME[1], count=n,
                        mission_type=mission_type)


def test_download_happy_path():
    t, out = down()
    assert out == [MissionRequestList(**VEHICLE, mission_type=0)]
    assert t.receive(count(3), now_s=0.1) == [MissionRequest(**VEHICLE, seq=0)]
    assert t.receive(item_msg(0), now_s=0.2) == [MissionRequest(**VEHICLE, seq=1)]
    assert t.receive(item_msg(1), now_s=0.3) == [MissionRequest(**VEHICLE, seq=2)]
    assert t.receive(item_msg(2), now_s=0.4) == [MissionAck(**VEHICLE, type=0)]
    assert t.ok and t.items == items(3)


def test_download_of_an_empty_mission():
    t, _ = down(mission_type=2)
    assert t.receive(count(0, 2), now_s=0.1) == [MissionAck(**VEHICLE, type=0, mission_type=2)]
    assert t.ok and t.items == []


def test_request_list_resent_then_given_up():
    t, _ = down()
    for k in range(1, 6):
        assert t.poll(0.5 * k) == [MissionRequestList(**VEHICLE, mission_type=0)]
    t.poll(3.0)
    assert isinstance(t.error, TransferTimeout) and t.error.step == "list"


def test_download_requests_resent_then_timed_out():
    t, _ = down()
    t.receive(count(2), now_s=0.0)
    t.receive(item_msg(0), now_s=0.1)
    for k in range(1, 6):
        assert t.poll(0.1 + 0.5 * k) == [MissionRequest(**VEHICLE, seq=1)]
    t.poll(5.0)
    assert isinstance(t.error, TransferTimeout) and t.error.step == "item 1"


def test_download_second_item_re_requested_then_succeeds():
    t, _ = down()
    t.receive(count(2), now_s=0.0)
    t.receive(item_msg(0), now_s=0.1)
    assert t.poll(0.6) == [MissionRequest(**VEHICLE, seq=1)]
    t.receive(item_msg(1), now_s=0.7)
    assert t.ok and t.retries_total == 1


def test_download_ignores_duplicates_and_out_of_order_items():
    t, _ = down()
    t.receive(count(3), now_s=0.0)
    t.receive(item_msg(0), now_s=0.1)
    assert t.receive(item_msg(0), now_s=0.11) == []
    assert t.receive(item_msg(2), now_s=0.12) == []
    assert t.receive(count(3), now_s=0.13) == []
    t.receive(item_msg(1), now_s=0.2)
    t.receive(item_msg(2), now_s=0.3)
    assert t.ok and [it.seq for it in t.items] == [0, 1, 2]


def test_download_count_that_changes_is_a_protocol_error():
    t, _ = down()
    t.receive(count(3), now_s=0.0)
    t.receive(count(4), now_s=0.1)
    assert isinstance(t.error, RemoteProtocolError)


def test_download_error_ack_is_retried_then_fails_with_its_code():
    t, _ = down()
    # a late ACK (of an earlier transfer, say) is answered by asking again
    assert t.receive(ack(MissionResult.ERROR), now_s=0.1) == [
        MissionRequestList(**VEHICLE, mission_type=0)]
    t.receive(count(1), now_s=0.2)
    t.receive(item_msg(0), now_s=0.3)
    assert t.ok
    # a vehicle that refuses every time
    t, _ = down()
    for k in range(5):
        assert t.receive(ack(MissionResult.DENIED), now_s=0.1 + k / 100)
    assert t.receive(ack(MissionResult.DENIED), now_s=0.2) == []
    assert isinstance(t.error, TransferRejected) and "MAV_MISSION_DENIED" in str(t.error)
    assert t.error.result == MissionResult.DENIED and t.error.step == "list"


def test_download_cancel():
    t, _ = down()
    t.receive(count(2), now_s=0.0)
    assert t.cancel(0.1) == [MissionAck(**VEHICLE, type=15)]
    assert isinstance(t.error, TransferCancelled)


# -- clear and set current --------------------------------------------------------------------

def test_clear():
    t = MissionTransfer.clear(**VEHICLE, mission_type=255, config=FIXED)
    assert t.start(0.0) == [MissionClearAll(**VEHICLE, mission_type=255)]
    assert t.poll(0.5) == [MissionClearAll(**VEHICLE, mission_type=255)]
    t.receive(ack(0, mission_type=255), now_s=0.6)
    assert t.ok
    t = MissionTransfer.clear(**VEHICLE, config=FIXED)
    t.start(0.0)
    t.receive(ack(MissionResult.ERROR), now_s=0.1)
    assert isinstance(t.error, TransferRejected) and t.error.step == "clear"


def test_set_current_confirmed_by_mission_current():
    t = MissionTransfer.set_current(3, **VEHICLE, config=FIXED)
    out = t.start(0.0)
    assert isinstance(out[0], CommandLong) and out[0].command == Cmd.DO_SET_MISSION_CURRENT
    assert out[0].params[0] == 3.0 and out[0].confirmation == 0
    assert out[1] == MissionSetCurrent(**VEHICLE, seq=3)
    t.receive(MissionCurrent(seq=1), now_s=0.1)   # an older report
    assert not t.done
    t.receive(MissionCurrent(seq=3), now_s=0.2)
    assert t.ok


def test_set_current_retransmitted_with_confirmation_then_acked():
    t = MissionTransfer.set_current(2, **VEHICLE, config=FIXED)
    t.start(0.0)
    out = t.poll(0.5)
    assert out[0].confirmation == 1 and isinstance(out[1], MissionSetCurrent)
    t.receive(CommandAck(command=Cmd.DO_SET_MISSION_CURRENT, result=0), now_s=0.6)
    assert t.ok


def test_set_current_timed_out_or_denied():
    t = MissionTransfer.set_current(2, **VEHICLE, config=FIXED)
    t.start(0.0)
    now = 0.0
    while not t.done:
        now += 0.5
        t.poll(now)
    assert isinstance(t.error, TransferTimeout) and t.error.step == "set current"
    t = MissionTransfer.set_current(2, **VEHICLE, config=FIXED)
    t.start(0.0)
    t.receive(CommandAck(command=Cmd.DO_SET_MISSION_CURRENT, result=2), now_s=0.1)
    assert isinstance(t.error, TransferRejected) and "MAV_RESULT_DENIED" in str(t.error)


def test_set_current_refuses_an_invalid_index():
    with pytest.raises(BridgeInputError, match="invalid index 5 of a 5-item"):
        MissionTransfer.set_current(5, **VEHICLE, count=5)
    with pytest.raises(BridgeInputError, match="-1"):
        MissionTransfer.set_current(-1, **VEHICLE)


# -- timing -----------------------------------------------------------------------------------

def test_timeout_adapts_to_the_shortest_round_trip_and_backs_off():
    cfg = TransferConfig(timeout_s=0.5, min_timeout_s=0.01, max_timeout_s=1.5)
    rtt = RttEstimator(cfg)
    assert rtt.timeout_s() == 0.5
    for s in (0.3, 0.02, 0.25, 0.021):  # two answers to the vehicle's own re-requests
        rtt.sample(s, clean=False)
    assert rtt.timeout_s(vehicle_driven=True) == pytest.approx(0.06)
    assert [round(rtt.timeout_s(k, vehicle_driven=True), 3) for k in range(6)] == [
        0.06, 0.06, 0.12, 0.24, 0.48, 0.96]
    rtt.sample(0.0001, clean=False)
    assert rtt.timeout_s(vehicle_driven=True) == 0.01
    assert rtt.timeout_s(10) <= 1.5
    assert rtt.timeout_s() == 0.5  # no clean sample yet for the exchanges we drive


def test_timeout_of_exchanges_we_drive_covers_the_jitter():
    rtt = RttEstimator(TransferConfig(min_timeout_s=0.01))
    for s in [0.005, 0.005, 0.06, 0.005, 0.08, 0.005, 0.005, 0.07]:
        rtt.sample(s, clean=True)
    assert rtt.timeout_s() > 0.08            # srtt + 4 rttvar
    assert rtt.timeout_s(vehicle_driven=True) == pytest.approx(0.015)


def test_upload_measures_the_link():
    cfg = TransferConfig(timeout_s=0.5, min_timeout_s=0.01)
    t, _ = up(3, config=cfg)
    t.receive(req(0), now_s=0.02)
    assert t.deadline_s == pytest.approx(0.02 + 0.06)


def test_download_resumes_where_a_failed_one_stopped_if_the_count_is_the_same():
    t, _ = down(resume=(3, items(2)))
    assert t.receive(count(3), now_s=0.1) == [MissionRequest(**VEHICLE, seq=2)]
    t.receive(item_msg(2), now_s=0.2)
    assert t.ok and t.items == items(3)
    t, _ = down(resume=(4, items(2)))  # the vehicle's mission changed: start from 0
    assert t.receive(count(3), now_s=0.1) == [MissionRequest(**VEHICLE, seq=0)]
    t, _ = down()
    t.receive(count(3), now_s=0.0)
    t.receive(item_msg(0), now_s=0.1)
    assert t.partial == (3, items(1))
