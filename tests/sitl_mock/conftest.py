"""Shared helpers of the sitl_mock tests: a wire that packs and parses every message."""

from __future__ import annotations

import pytest

from sitl_mock.mavlink import Codec
from sitl_mock.mavlink import dialect as mav
from sitl_mock.mission_server import MissionServer

GCS = (245, 190)
OTHER = (246, 190)


class Wire:
    """Carries messages between test code acting as a ground station and a MissionServer.

    Every message is packed and parsed by pymavlink in both directions, so the server sees
    exactly what a socket would give it.
    """

    def __init__(self, server: MissionServer, gcs: tuple[int, int] = GCS) -> None:
        self.server = server
        self.vehicle_codec = Codec(sysid=server.sysid, compid=server.compid)
        self.gcs_codecs: dict[tuple[int, int], Codec] = {}
        self.gcs = gcs

    def _codec(self, who: tuple[int, int]) -> Codec:
        if who not in self.gcs_codecs:
            self.gcs_codecs[who] = Codec(sysid=who[0], compid=who[1])
        return self.gcs_codecs[who]

    def _back(self, out: list, who: tuple[int, int]) -> list:
        codec = self._codec(who)
        return [m for msg in out for m in codec.parse(self.vehicle_codec.pack(msg))]

    def send(self, msg, now_s: float, who: tuple[int, int] | None = None) -> list:
        who = who or self.gcs
        (parsed,) = self.vehicle_codec.parse(self._codec(who).pack(msg))
        src = (parsed.get_srcSystem(), parsed.get_srcComponent())
        return self._back(self.server.receive(parsed, src=src, now_s=now_s), who)

    def poll(self, now_s: float) -> list:
        return self._back(self.server.poll(now_s), self.gcs)


def count(n: int, mission_type: int = 0, target=(1, 1)):
    return mav.MAVLink_mission_count_message(target[0], target[1], n, mission_type)


def item(seq: int, mission_type: int = 0, *, command: int = 16, frame: int = 6,
         lat: float = 47.3978, lon: float = 8.5456, z: float = 20.0, current: int = 0,
         param1: float = 0.0, target=(1, 1)):
    return mav.MAVLink_mission_item_int_message(
        target[0], target[1], seq, frame, command, current, 1, param1, 0.0, 0.0, 0.0,
        round(lat * 1e7), round(lon * 1e7), z, mission_type)


def request_int(seq: int, mission_type: int = 0, target=(1, 1)):
    return mav.MAVLink_mission_request_int_message(target[0], target[1], seq, mission_type)


def request_list(mission_type: int = 0, target=(1, 1)):
    return mav.MAVLink_mission_request_list_message(target[0], target[1], mission_type)


def ack(result: int = 0, mission_type: int = 0, target=(1, 1)):
    return mav.MAVLink_mission_ack_message(target[0], target[1], result, mission_type)


# The command each mission type accepts, for tests parametrised over the types.
TYPE_COMMAND = {
    0: mav.MAV_CMD_NAV_WAYPOINT,
    1: mav.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
    2: mav.MAV_CMD_NAV_RALLY_POINT,
}


def typed_item(seq: int, mission_type: int, **kw):
    kw.setdefault("command", TYPE_COMMAND[mission_type])
    if mission_type == 1:
        kw.setdefault("param1", 4.0)  # vertex count of the polygon
    return item(seq, mission_type, lat=47.3978 + seq * 1e-4, **kw)


@pytest.fixture(params=["ardupilot", "px4"])
def flavour(request) -> str:
    return request.param


class Pilot:
    """A ground station at GCS driving an Autopilot on a fake link clock.

    Every message goes through pymavlink both ways. ``self.seen`` keeps everything the
    vehicle sent, with the link time it was sent at. ``send(msg, who=OTHER)`` and
    ``command(..., who=OTHER)`` speak as a second client on the same link.
    """

    def __init__(self, autopilot, gcs: tuple[int, int] = GCS) -> None:
        self.ap = autopilot
        self.gcs = gcs
        self.now = 0.0
        self.vehicle_codec = Codec(sysid=autopilot.config.sysid, compid=autopilot.config.compid)
        self.gcs_codec = Codec(sysid=gcs[0], compid=gcs[1])
        self._codecs = {gcs: self.gcs_codec}
        self.seen: list[tuple[float, object]] = []
        self._take(self.ap.poll(self.now))

    def _take(self, out: list) -> list:
        got = [m for msg in out for m in self.gcs_codec.parse(self.vehicle_codec.pack(msg))]
        self.seen += [(self.now, m) for m in got]
        return got

    def send(self, msg, who: tuple[int, int] | None = None) -> list:
        who = who or self.gcs
        if who not in self._codecs:
            self._codecs[who] = Codec(sysid=who[0], compid=who[1])
        (parsed,) = self.vehicle_codec.parse(self._codecs[who].pack(msg))
        src = (parsed.get_srcSystem(), parsed.get_srcComponent())
        return self._take(self.ap.receive(parsed, src=src, now_s=self.now))

    def advance(self, seconds: float, step_s: float = 0.05) -> list:
        got = []
        end = self.now + seconds
        while self.now < end - 1e-9:
            self.now = min(end, self.now + step_s)
            got += self._take(self.ap.poll(self.now))
        return got

    def until(self, predicate, timeout_s: float, step_s: float = 0.05) -> list:
        """Advance until ``predicate(msg)`` holds for a message; those messages."""
        end = self.now + timeout_s
        got = []
        while self.now < end - 1e-9:
            self.now = min(end, self.now + step_s)
            out = self._take(self.ap.poll(self.now))
            got += out
            if any(predicate(m) for m in out):
                return got
        raise AssertionError(f"nothing matched within {timeout_s} s of link time")

    def command(self, command: int, *params: float, use_int: bool = False, frame: int = 6,
                x: int = 0, y: int = 0, who: tuple[int, int] | None = None):
        """COMMAND_LONG (or COMMAND_INT); returns (ack, other messages)."""
        p = list(params) + [0.0] * (7 - len(params))
        if use_int:
            msg = mav.MAVLink_command_int_message(1, 1, frame, command, 0, 0, *p[:4], x, y, p[6])
        else:
            msg = mav.MAVLink_command_long_message(1, 1, command, 0, *p)
        out = self.send(msg, who)
        acks = [m for m in out if m.get_type() == "COMMAND_ACK" and m.command == command]
        assert len(acks) == 1, [m.get_type() for m in out]
        return acks[0], [m for m in out if m is not acks[0]]

    def of_type(self, kind: str, since: float = 0.0) -> list:
        return [m for t, m in self.seen if m.get_type() == kind and t >= since]

    def texts(self) -> list[str]:
        return [m.text for m in self.of_type("STATUSTEXT")]

    def upload(self, items: list, mission_type: int = 0) -> list:
        """A clean upload of MISSION_ITEM_INT messages; asserts it is accepted; all answers."""
        answers = out = self.send(count(len(items), mission_type))
        for it in items:
            out = self.send(it)
            answers = answers + out
        acks = [m for m in out if m.get_type() == "MISSION_ACK"]
        assert acks and acks[-1].type == 0, [m.get_type() for m in out]
        return answers
