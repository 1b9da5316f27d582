"""The client against the mock's MissionServer through an in-memory link with faults.

Every message crosses as MAVLink 2 bytes. Time is a fake clock: the 500 fault schedules run in
a few seconds. The property: every verified upload ends verified, with exactly the items sent on
the vehicle, or fails with a clear UploadError; never success with a wrong mission.
"""

from __future__ import annotations

import random

import numpy as np
import pytest

from mavlink_bridge.compare import mission_differences
from mavlink_bridge.errors import TransferError, UploadError, VerifyMismatch
from mavlink_bridge.mission import MissionOptions, fence_items, rally_items, to_mission_items
from mavlink_bridge.protocol import MissionItem
from mavlink_bridge.session import Session, damage_note
from mavlink_bridge.transfer import TransferConfig
from planner import Obstacle, Origin, Plan
from sitl_mock.mission_server import MissionServer
from tests.memlink import Faults, SimLink, SimNet, vehicle_of

CLIENT = (245, 191)
ORIGIN = Origin(lat_deg=47.397742, lon_deg=8.545594, alt_m=488.0)
HOME = (ORIGIN.lat_deg, ORIGIN.lon_deg, ORIGIN.alt_m)
STAGES = ("upload", "uncertain", "verify-download", "verify")  # of session.damage_note


def random_plan(rng: np.random.Generator, n: int) -> Plan:
    w = np.column_stack([rng.uniform(-2000, 2000, n), rng.uniform(-2000, 2000, n),
                         rng.uniform(5, 300, n)])
    return Plan(waypoints=w, planner="test", origin=ORIGIN)


def session_for(server, *, faults=None, seed=0, tamper=None, deaf=False, config=None):
    net = SimNet(server, faults=faults or Faults(), seed=seed, tamper=tamper, deaf=deaf)
    return net, Session(SimLink(net, ids=CLIENT, heartbeats=False), vehicle_of(server),
                        config=config)


def stored_matches(server: MissionServer, sent: list[MissionItem], flavour: str,
                   mission_type: int = 0) -> bool:
    got = [MissionItem(**{k: getattr(it, k) for k in (
        "seq", "frame", "command", "current", "autocontinue", "param1", "param2", "param3",
        "param4", "x", "y", "z", "mission_type")}) for it in server.items(mission_type)]
    return mission_differences(sent, got, flavour=flavour) == []


@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
def test_clean_link_upload_is_verified_and_on_the_vehicle(flavour):
    server = MissionServer(flavour=flavour, home=HOME)
    items = to_mission_items(random_plan(np.random.default_rng(1), 30),
                             options=MissionOptions(flavour=flavour, speed_m_s=5, final="rtl"))
    _, s = session_for(server)
    report = s.upload_verified(items)
    assert report.attempts == 1 and report.retries == 0 and report.count == len(items)
    assert stored_matches(server, items, flavour)
    stored = server.stored(0)
    start = 1 if flavour == "ardupilot" else 0
    assert [(it.x, it.y) for it in stored[start:]] == [(it.x, it.y) for it in items[start:]]


@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
def test_fence_and_rally_uploads(flavour):
    server = MissionServer(flavour=flavour, home=HOME)
    obstacles = [Obstacle(id=k, footprint=[[100 * k, 0], [100 * k + 40, 0], [100 * k + 40, 30],
                                           [100 * k, 30]], base=0, top=50) for k in range(1, 4)]
    fence = fence_items(obstacles, ORIGIN).items
    rally = rally_items([[47.398, 8.546, 30.0]])
    _, s = session_for(server, faults=Faults(loss=0.1), seed=5)
    s.upload_verified(fence, flavour=flavour)
    s.upload_verified(rally, flavour=flavour)
    assert stored_matches(server, list(fence), flavour, mission_type=1)
    assert stored_matches(server, rally, flavour, mission_type=2)
    assert server.count(0) == (1 if flavour == "ardupilot" else 0)  # the mission untouched


def test_download_clear_and_set_current():
    server = MissionServer(flavour="ardupilot", home=HOME)
    items = to_mission_items(random_plan(np.random.default_rng(2), 5))
    _, s = session_for(server, faults=Faults(loss=0.1, duplicate=0.1), seed=2)
    s.upload_verified(items)
    got = s.download()
    assert got[0].x == round(HOME[0] * 1e7) and len(got) == len(items)
    s.set_current(3)
    assert server.current_seq == 3
    s.clear()
    (home,) = s.download()  # ArduPilot keeps its home slot, and only that
    assert (home.seq, home.x, home.y) == (0, round(HOME[0] * 1e7), round(HOME[1] * 1e7))
    assert server.count(0) == 1


def test_a_vehicle_that_shifts_a_waypoint_fails_verification():
    server = MissionServer(flavour="px4", home=HOME)
    items = to_mission_items(random_plan(np.random.default_rng(3), 10),
                             options=MissionOptions(flavour="px4"))

    def shift(msg):
        if msg.get_type() == "MISSION_ITEM_INT" and msg.seq == 4:
            msg.x += 1  # one degE7: a centimetre
        return msg

    _, s = session_for(server, tamper=shift)
    with pytest.raises(UploadError) as ei:
        s.upload_verified(items)
    assert isinstance(ei.value.__cause__, VerifyMismatch)
    assert "seq 4: x" in str(ei.value) and "do not fly it" in str(ei.value)
    assert ei.value.mission_may_be_damaged


@pytest.mark.parametrize("flavour, intact", [("ardupilot", False), ("px4", True)])
def test_a_vehicle_that_goes_silent_mid_upload(flavour, intact):
    server = MissionServer(flavour=flavour, home=HOME)
    old = to_mission_items(random_plan(np.random.default_rng(4), 8),
                           options=MissionOptions(flavour=flavour))
    _, s = session_for(server)
    s.upload_verified(old)
    new = to_mission_items(random_plan(np.random.default_rng(5), 8),
                           options=MissionOptions(flavour=flavour))
    seen = {"requests": 0}

    def drop_after_three(msg):  # the radio link dies after the vehicle's third request
        if msg.get_type() in ("MISSION_REQUEST", "MISSION_REQUEST_INT"):
            seen["requests"] += 1
        return None if seen["requests"] > 3 else msg

    net, s = session_for(server, tamper=drop_after_three)
    with pytest.raises(UploadError) as ei:
        s.upload_verified(new, attempts=2)
    text = str(ei.value)
    assert "failed at count" in text and "attempt 1 failed at item 2" in text
    if intact:
        assert "keeps its previous mission" in text and not ei.value.mission_may_be_damaged
        assert stored_matches(server, old, flavour)
    else:
        assert "may be damaged" in text and ei.value.mission_may_be_damaged
        assert not stored_matches(server, old, flavour)
    assert net.now_s < 30.0  # bounded: two attempts of a few seconds each


def test_a_deaf_vehicle_times_out_in_bounded_time():
    server = MissionServer(flavour="ardupilot", home=HOME)
    net, s = session_for(server, deaf=True)
    with pytest.raises(UploadError) as ei:
        s.upload_verified(to_mission_items(random_plan(np.random.default_rng(6), 3)),
                          attempts=2)
    assert isinstance(ei.value.__cause__, TransferError) and "failed at count" in str(ei.value)
    assert net.now_s < 2 * 8.0


def test_500_random_fault_schedules_never_report_a_wrong_mission_as_verified():
    rng = random.Random(20240601)
    outcomes = {"verified": 0, "failed": 0, "caught_tamper": 0}
    for schedule in range(500):
        flavour = rng.choice(["ardupilot", "px4"])
        faults = Faults(loss=rng.choice([0.0, 0.05, 0.15, 0.3]) * rng.random() * 2,
                        duplicate=rng.random() * 0.2, reorder=rng.random() * 0.3,
                        reorder_s=rng.random() * 0.1, delay_s=rng.random() * 0.03,
                        jitter_s=rng.random() * 0.01)
        n = rng.randint(2, 25)
        server = MissionServer(flavour=flavour, home=HOME)
        plan = random_plan(np.random.default_rng(schedule), n)
        opts = MissionOptions(flavour=flavour, speed_m_s=rng.choice([None, 4.0]),
                              final=rng.choice(["none", "land", "rtl"]))
        items = to_mission_items(plan, options=opts)
        tampered = rng.random() < 0.1
        victim = rng.randrange(1, len(items))

        def tamper(msg, victim=victim, tampered=tampered):
            if tampered and msg.get_type() == "MISSION_ITEM_INT" and msg.seq == victim:
                msg.y -= 3
            return msg

        net, s = session_for(server, faults=faults, seed=schedule, tamper=tamper)
        try:
            report = s.upload_verified(items, attempts=3)
        except UploadError as exc:
            text = str(exc)
            # what went wrong: a transfer that failed, or a mission read back that differs
            if isinstance(exc.__cause__, VerifyMismatch):
                assert "differs" in text, text
            else:
                assert isinstance(exc.__cause__, TransferError) and "failed" in text, text
            # and what the vehicle now holds: the note of one stage, which agrees with the flag
            notes = {damage_note(flavour, stage=stage) for stage in STAGES}
            (damaged,) = {d for note, d in notes if text.endswith(note)} or {None}
            assert exc.mission_may_be_damaged is damaged, text
            if not damaged:
                # not damaged: its previous mission (none here); a PX4 that completed an earlier
                # attempt after the client gave up on it is told as "either ... or the new one"
                assert server.count(0) == 0, text
            if tampered:
                outcomes["caught_tamper"] += isinstance(exc.__cause__, VerifyMismatch)
            outcomes["failed"] += 1
        else:
            assert not tampered, f"schedule {schedule}: a shifted item was reported verified"
            assert report.count == len(items)
            assert stored_matches(server, items, flavour), f"schedule {schedule}"
            outcomes["verified"] += 1
        assert net.now_s < 120.0, f"schedule {schedule} took {net.now_s:.1f} s of link time"
    # Most schedules must get through (the losses are up to 60 % only in a few of them).
    assert outcomes["verified"] > 350, outcomes
    assert outcomes["caught_tamper"] > 20, outcomes


def test_loss_of_30_percent_still_succeeds_within_the_retries():
    failures = 0
    for seed in range(40):
        flavour = ("ardupilot", "px4")[seed % 2]
        server = MissionServer(flavour=flavour, home=HOME)
        items = to_mission_items(random_plan(np.random.default_rng(seed), 4),
                                 options=MissionOptions(flavour=flavour))
        _, s = session_for(server, faults=Faults(loss=0.3), seed=seed,
                           config=TransferConfig())
        try:
            s.upload_verified(items)
        except UploadError:
            failures += 1
    assert failures <= 1
