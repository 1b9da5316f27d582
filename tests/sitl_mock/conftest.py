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
