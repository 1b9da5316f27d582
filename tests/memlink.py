"""The tests' in-memory MAVLink link: a mock vehicle and its clients on a fake clock.

The vehicle is anything of ``sitl_mock`` that takes pymavlink messages in ``receive(msg, src=,
now_s=)`` and gives its own out of that and of ``poll(now_s)``: the bare mission server
(``MissionServer``) or the whole vehicle (``Autopilot``, the one ``python -m sitl_mock`` runs).
A client is a :class:`SimLink`, which is a :class:`mavlink_bridge.link.Transport` like the real
link, so the bridge's own :class:`~mavlink_bridge.session.Session` (or its daemon) is the
client: the tests have one protocol client, not one each.

Every message is packed to MAVLink 2 bytes by its sender (the bridge's codec on one side,
``sitl_mock.mavlink.Codec`` on the other) and parsed by the receiver, so the wire format is
exercised. The vehicle broadcasts to every client, as a router does. Faults per direction come
from a seeded RNG (loss, duplication, reordering, delay); :meth:`SimNet.blackout` drops
everything for a while (a radio out of range), ``tamper`` rewrites or drops what the vehicle
says. Time moves only when a client waits in ``recv`` (or in :meth:`SimNet.run_for`), so
nothing sleeps and a whole flight runs in a few seconds of CPU.
"""

from __future__ import annotations

import heapq
import itertools
import math
import random
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from mavlink_bridge.link import Codec, Endpoint, Received, Vehicle, heartbeat_of
from mavlink_bridge.protocol import MavType, Message
from sitl_mock.mavlink import Codec as MockCodec

if TYPE_CHECKING:
    from typing_extensions import Self  # typing's own from Python 3.11

__all__ = ["Channel", "Faults", "SimLink", "SimNet", "vehicle_of"]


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
        return self._heap[0][0] if self._heap else math.inf

    def due(self, now_s: float) -> list[bytes]:
        out = []
        while self._heap and self._heap[0][0] <= now_s:
            out.append(heapq.heappop(self._heap)[2])
        return out


def _server_of(vehicle: Any) -> Any:
    """The vehicle's MissionServer (an Autopilot's ``server``, or the server itself)."""
    return getattr(vehicle, "server", vehicle)


def vehicle_of(vehicle: Any) -> Vehicle:
    """The :class:`~mavlink_bridge.link.Vehicle` a client finds (a quadrotor)."""
    server = _server_of(vehicle)
    return Vehicle(system=server.sysid, component=server.compid,
                   autopilot=server.flavour.autopilot, mav_type=MavType.QUADROTOR)


class SimNet:
    """One mock vehicle and its clients on a fake clock (see the module docstring).

    Parameters
    ----------
    vehicle : a ``MissionServer`` or an ``Autopilot``.
    faults : of every client's channels, both ways.
    seed : of the faults.
    tamper : ``tamper(msg) -> msg | None`` rewrites (or, with None, drops) each pymavlink message
        the vehicle sends (a vehicle that shifts a coordinate, say).
    deaf : the vehicle hears and says nothing, ever.
    """

    POLL_S = 0.05  # how often the vehicle's timers run (the mock's loop polls its server so)

    def __init__(self, vehicle: Any, *, faults: Faults | None = None, seed: int = 0,
                 tamper: Callable[[Any], Any] | None = None, deaf: bool = False) -> None:
        self.vehicle = vehicle
        self.rng = random.Random(seed)
        self.faults = faults or Faults()
        server = _server_of(vehicle)
        self.codec = MockCodec(sysid=server.sysid, compid=server.compid)
        self.now_s = 0.0
        self.clients: list[SimLink] = []
        self.tamper = tamper
        #: messages of the vehicle for which this returns True are lost (a selective fault)
        self.drop_out: Callable[[Any], bool] = lambda msg: False
        self._next_poll_s = 0.0
        self._blackouts: list[tuple[float, float]] = [(0.0, math.inf)] if deaf else []

    def blackout(self, start_s: float, duration_s: float) -> None:
        """Drop every datagram, both ways, from ``start_s`` for ``duration_s`` (fake seconds)."""
        self._blackouts.append((start_s, start_s + duration_s))

    def _dark(self) -> bool:
        return any(a <= self.now_s < b for a, b in self._blackouts)

    def _broadcast(self, msgs: list) -> None:
        if self._dark():
            return
        for m in msgs:
            if self.drop_out(m):
                continue
            if self.tamper is not None:
                m = self.tamper(m)
                if m is None:
                    continue
            data = self.codec.pack(m)
            for c in self.clients:
                c.down.send(data, self.now_s)

    def _run_vehicle(self) -> None:
        for c in self.clients:
            for data in c.up.due(self.now_s):
                if self._dark():
                    continue
                for msg in self.codec.parse(data):
                    src = (msg.get_srcSystem(), msg.get_srcComponent())
                    self._broadcast(self.vehicle.receive(msg, src=src, now_s=self.now_s))
        if self.now_s >= self._next_poll_s:
            self._next_poll_s = self.now_s + self.POLL_S
            self._broadcast(self.vehicle.poll(self.now_s))

    def advance(self, until_s: float, client: SimLink) -> None:
        """Run until a datagram is due for ``client``, or until ``until_s``."""
        while True:
            self._run_vehicle()
            if client.down.next_time() <= self.now_s or self.now_s >= until_s:
                return
            nxt = min([self._next_poll_s, until_s, client.down.next_time()]
                      + [c.up.next_time() for c in self.clients])
            self.now_s = max(self.now_s, nxt)

    def run_for(self, duration_s: float) -> None:
        """Let time pass with no client reading (their datagrams pile up as in a socket)."""
        end = self.now_s + duration_s
        while self.now_s < end:
            self._run_vehicle()
            nxt = min([self._next_poll_s, end] + [c.up.next_time() for c in self.clients])
            self.now_s = max(self.now_s, nxt)


class SimLink:
    """A client of a :class:`SimNet`: a :class:`mavlink_bridge.link.Transport` (send, recv, which
    moves the fake clock, clock, codec, heartbeats), with an endpoint and ``close`` as the
    daemon expects of a link.

    ``heartbeats``: send our HEARTBEAT (as ``mav_type``) once a second, as the real link does;
    off, the client says only what its transfers say.
    """

    def __init__(self, net: SimNet, *, ids: tuple[int, int] = (1, 191),
                 mav_type: int = MavType.ONBOARD_CONTROLLER, heartbeats: bool = True) -> None:
        self.net = net
        self.codec = Codec(*ids)
        self.up = Channel(net.rng, net.faults)
        self.down = Channel(net.rng, net.faults)
        self.endpoint = Endpoint(kind="udpin", host="sim", port=1)
        self.mav_type = mav_type
        self.heartbeats = heartbeats
        self.sent: list[Message] = []
        self._last_hb = -math.inf
        net.clients.append(self)

    def clock(self) -> float:
        return self.net.now_s

    def send(self, msg: Message) -> None:
        self.sent.append(msg)
        self.up.send(self.codec.encode(msg), self.net.now_s)

    def send_all(self, msgs: Iterable[Message]) -> None:
        for m in msgs:
            self.send(m)

    def heartbeat_if_due(self, period_s: float = 1.0) -> None:
        if self.heartbeats and self.net.now_s - self._last_hb >= period_s:
            self._last_hb = self.net.now_s
            self.send(heartbeat_of(self.mav_type))

    def recv(self, timeout_s: float) -> list[Received]:
        net = self.net
        end = net.now_s + max(0.0, timeout_s)
        while True:
            net.advance(end, self)
            got = []
            for data in self.down.due(net.now_s):
                got.extend(self.codec.decode(data))
            if got or net.now_s >= end:
                return got

    def close(self) -> None:
        if self in self.net.clients:
            self.net.clients.remove(self)

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
