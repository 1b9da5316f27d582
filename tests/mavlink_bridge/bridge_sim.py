"""An in-memory link between the bridge's client and the mock's MissionServer, on a fake clock.

Every message is packed to MAVLink 2 bytes by the sender's codec (the bridge's
``mavlink_bridge.link.Codec`` on one side, ``sitl_mock.mavlink.Codec`` on the other) and parsed
on the other side, so the wire format is exercised. Faults come from a seeded RNG: loss,
duplication, reordering (a random extra delay) and delay. Time only moves when ``recv`` waits,
so nothing sleeps.
"""

from __future__ import annotations

import heapq
import itertools
import random
from collections.abc import Callable
from dataclasses import dataclass

from mavlink_bridge.link import Codec, Received, Vehicle
from mavlink_bridge.protocol import Message
from sitl_mock.mavlink import Codec as MockCodec
from sitl_mock.mission_server import MissionServer

CLIENT = (245, 191)
VEHICLE = (1, 1)


@dataclass(frozen=True, kw_only=True)
class Faults:
    loss: float = 0.0        # probability that a datagram is lost (each direction)
    duplicate: float = 0.0   # probability that it arrives twice
    reorder: float = 0.0     # probability that it is held back by up to ``reorder_s``
    reorder_s: float = 0.05
    delay_s: float = 0.001   # one-way latency
    jitter_s: float = 0.0005


class Channel:
    """One direction: datagrams in, datagrams out at their delivery time."""

    def __init__(self, rng: random.Random, faults: Faults) -> None:
        self.rng = rng
        self.faults = faults
        self._heap: list[tuple[float, int, bytes]] = []
        self._tie = itertools.count()
        self.sent = self.lost = self.duplicated = 0

    def send(self, data: bytes, now_s: float) -> None:
        f, rng = self.faults, self.rng
        self.sent += 1
        copies = 2 if rng.random() < f.duplicate else 1
        self.duplicated += copies - 1
        for _ in range(copies):
            if rng.random() < f.loss:
                self.lost += 1
                continue
            t = now_s + f.delay_s + rng.random() * f.jitter_s
            if rng.random() < f.reorder:
                t += rng.random() * f.reorder_s
            heapq.heappush(self._heap, (t, next(self._tie), data))

    def next_time(self) -> float:
        return self._heap[0][0] if self._heap else float("inf")

    def due(self, now_s: float) -> list[bytes]:
        out = []
        while self._heap and self._heap[0][0] <= now_s:
            out.append(heapq.heappop(self._heap)[2])
        return out


class SimNet:
    """A client codec, a vehicle (MissionServer) and two faulty channels between them.

    ``tamper(msg) -> msg`` may rewrite the vehicle's outgoing pymavlink messages (a vehicle that
    shifts a coordinate, say).
    """

    POLL_S = 0.05  # the mock's main loop polls its MissionServer this often

    def __init__(self, server: MissionServer, *, faults: Faults = Faults(), seed: int = 0,
                 tamper: Callable | None = None, deaf: bool = False) -> None:
        self.server = server
        self.rng = random.Random(seed)
        self.up = Channel(self.rng, faults)
        self.down = Channel(self.rng, faults)
        self.vehicle_codec = MockCodec(sysid=server.sysid, compid=server.compid)
        self.now_s = 0.0
        self.tamper = tamper
        self.deaf = deaf
        self._next_poll_s = 0.0

    def _vehicle_send(self, msgs: list) -> None:
        for m in msgs:
            if self.tamper is not None:
                m = self.tamper(m)
                if m is None:
                    continue
            self.down.send(self.vehicle_codec.pack(m), self.now_s)

    def _run_vehicle(self) -> None:
        for data in self.up.due(self.now_s):
            if self.deaf:
                continue
            for msg in self.vehicle_codec.parse(data):
                self._vehicle_send(self.server.receive(
                    msg, src=(msg.get_srcSystem(), msg.get_srcComponent()), now_s=self.now_s))
        if self.now_s >= self._next_poll_s:
            self._next_poll_s = self.now_s + self.POLL_S
            if not self.deaf:
                self._vehicle_send(self.server.poll(self.now_s))

    def advance(self, until_s: float) -> None:
        """Run the vehicle until a datagram for the client is due, or until ``until_s``."""
        while True:
            self._run_vehicle()
            if self.down.next_time() <= self.now_s or self.now_s >= until_s:
                return
            self.now_s = min(self.up.next_time(), self.down.next_time(), self._next_poll_s,
                             until_s)


class SimLink:
    """Looks like :class:`mavlink_bridge.link.Link` to a Session: send, recv, clock, codec."""

    def __init__(self, net: SimNet, *, ids: tuple[int, int] = CLIENT) -> None:
        self.net = net
        self.codec = Codec(*ids)
        self.sent: list[Message] = []

    def clock(self) -> float:
        return self.net.now_s

    def send(self, msg: Message) -> None:
        self.sent.append(msg)
        self.net.up.send(self.codec.encode(msg), self.net.now_s)

    def send_all(self, msgs: list[Message]) -> None:
        for m in msgs:
            self.send(m)

    def heartbeat_if_due(self, period_s: float = 1.0) -> None:
        pass

    def recv(self, timeout_s: float) -> list[Received]:
        net = self.net
        end = net.now_s + max(0.0, timeout_s)
        while True:
            net.advance(end)
            got = []
            for data in net.down.due(net.now_s):
                got.extend(self.codec.decode(data))
            if got or net.now_s >= end:
                return got


def vehicle_for(server: MissionServer) -> Vehicle:
    return Vehicle(system=server.sysid, component=server.compid,
                   autopilot=server.flavour.autopilot, mav_type=2)
