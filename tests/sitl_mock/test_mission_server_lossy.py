"""The mission server against a plain client through a faulty in-memory link (hypothesis).

The client does what MAVLINK.md asks of one: it answers each request with that item, resends
COUNT while nothing is requested, starts again when the vehicle falls silent (its final ACK
may be lost), ignores an INVALID_SEQUENCE ACK (ArduPilot goes on after it), and downloads to
verify, starting the download again on an error ACK (PX4 ends a download on an old duplicate
request). Loss, duplication and reordering come from the mock's own
FaultInjector on a fake clock; every message is packed and parsed by pymavlink.
"""

from __future__ import annotations

import random

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sitl_mock.faults import FaultInjector
from sitl_mock.mavlink import Codec
from sitl_mock.mavlink import dialect as mav
from sitl_mock.mission_server import MissionServer

from .conftest import GCS, count, request_int, request_list, typed_item

STEP_S = 0.01
CLIENT_TIMEOUT_S = 0.5


class Link:
    """Client <-> server with faults both ways."""

    def __init__(self, server: MissionServer, faults: dict, seed: int) -> None:
        self.server = server
        self.now = 0.0
        self.up = FaultInjector(rng=random.Random(seed), **faults)
        self.down = FaultInjector(rng=random.Random(seed + 1), **faults)
        self.client_codec = Codec(sysid=GCS[0], compid=GCS[1])
        self.server_codec = Codec(sysid=1, compid=1)
        self.inbox: list = []
        self._next_poll = 0.0

    def send(self, msg) -> None:
        self.up.push(self.client_codec.pack(msg), self.now)

    def tick(self) -> list:
        """Advance one step; the messages that reached the client."""
        self.now += STEP_S
        for data in self.up.pop_due(self.now):
            for msg in self.server_codec.parse(data):
                src = (msg.get_srcSystem(), msg.get_srcComponent())
                for out in self.server.receive(msg, src=src, now_s=self.now):
                    self.down.push(self.server_codec.pack(out), self.now)
        if self.now >= self._next_poll:
            self._next_poll = self.now + 0.05
            for out in self.server.poll(self.now):
                self.down.push(self.server_codec.pack(out), self.now)
        return [m for data in self.down.pop_due(self.now) for m in self.client_codec.parse(data)]


def upload(link: Link, items: list, mission_type: int, deadline_s: float) -> bool:
    link.send(count(len(items), mission_type))
    requested, last_progress, last_restart = False, link.now, link.now
    while link.now < deadline_s:
        for msg in link.tick():
            kind = msg.get_type()
            if kind in ("MISSION_REQUEST", "MISSION_REQUEST_INT"):
                requested, last_progress = True, link.now
                link.send(items[msg.seq])
            elif kind == "MISSION_ACK" and msg.mission_type == mission_type:
                if msg.type == mav.MAV_MISSION_ACCEPTED:
                    return True
                if (msg.type != mav.MAV_MISSION_INVALID_SEQUENCE
                        and link.now - last_restart > CLIENT_TIMEOUT_S):
                    # A real failure (e.g. a cancel after a long silence): start again, but
                    # not once per duplicate of that answer.
                    link.send(count(len(items), mission_type))
                    requested, last_progress = False, link.now
                    last_restart = link.now
        silent = link.now - last_progress
        if (not requested and silent > CLIENT_TIMEOUT_S) or silent > 3 * CLIENT_TIMEOUT_S:
            # COUNT lost, or the final ACK lost (the vehicle asks for nothing more): again.
            link.send(count(len(items), mission_type))
            requested, last_progress = False, link.now
    return False


def download(link: Link, mission_type: int, deadline_s: float) -> list | None:
    link.send(request_list(mission_type))
    expected, got, asked_at, retries = None, [], link.now, 0
    while link.now < deadline_s:
        for msg in link.tick():
            kind = msg.get_type()
            if kind == "MISSION_COUNT" and expected is None:
                expected = msg.count
                if expected == 0:
                    return []
                link.send(request_int(0, mission_type))
                asked_at = link.now
            elif (kind == "MISSION_ACK" and msg.type != mav.MAV_MISSION_ACCEPTED
                  and link.now - asked_at > CLIENT_TIMEOUT_S / 5):
                # PX4 ends a download on a request it did not expect (an old duplicate).
                expected, got = None, []
                link.send(request_list(mission_type))
                asked_at = link.now
            elif kind == "MISSION_ITEM_INT" and expected is not None and msg.seq == len(got):
                got.append(msg)
                if len(got) == expected:
                    link.send(mav.MAVLink_mission_ack_message(1, 1, 0, mission_type))
                    return got
                link.send(request_int(len(got), mission_type))
                asked_at, retries = link.now, 0
        if link.now - asked_at > CLIENT_TIMEOUT_S:
            retries += 1
            if retries > 3:
                # No answer to the same question three times: PX4 may have ended the
                # download (its ERROR lost on the way); start again, as MAVSDK's user would.
                expected, got, retries = None, [], 0
            link.send(request_list(mission_type) if expected is None
                      else request_int(len(got), mission_type))
            asked_at = link.now
    return None


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(flavour=st.sampled_from(["ardupilot", "px4"]), mission_type=st.sampled_from([0, 1, 2]),
       n=st.integers(1, 12), seed=st.integers(0, 10_000),
       loss=st.sampled_from([0.0, 0.1, 0.25]), duplicate=st.sampled_from([0.0, 0.1]),
       reorder=st.sampled_from([0.0, 0.1]))
def test_upload_then_download_round_trips_through_faults(flavour, mission_type, n, seed, loss,
                                                         duplicate, reorder):
    server = MissionServer(flavour=flavour, home=(47.397742, 8.545594, 488.0))
    link = Link(server, {"loss": loss, "duplicate": duplicate, "reorder": reorder}, seed)
    items = [typed_item(s, mission_type, current=int(s == 0), z=10.0 + s) for s in range(n)]
    assert upload(link, items, mission_type, deadline_s=120.0), "upload never accepted"
    back = download(link, mission_type, deadline_s=link.now + 60.0)
    assert back is not None, "download never completed"
    skip_home = flavour == "ardupilot" and mission_type == 0
    assert len(back) == n
    for sent, got in zip(items, back):
        if skip_home and got.seq == 0:
            continue
        assert (got.seq, got.command, got.x, got.y, got.z) == (
            sent.seq, sent.command, sent.x, sent.y, sent.z)
    # Whatever happened on the way, the server is ready for the next transfer.
    for _ in range(int((server.give_up_after_s + 1.0) / STEP_S)):
        link.tick()
    assert server.state.value == "idle"
