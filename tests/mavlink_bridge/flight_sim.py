"""The mock vehicle (``sitl_mock.autopilot.Autopilot``, the same one ``python -m sitl_mock``
runs) and any number of clients, joined in memory on a fake clock.

Every message is packed to MAVLink 2 bytes by its sender and parsed by the receiver. The
vehicle broadcasts to every client, as a router does. Faults per direction come from a seeded
RNG (loss, duplication, reordering), and :meth:`VehicleNet.blackout` drops everything for a
while (a radio out of range). Time moves only when a client waits in ``recv``, so a whole flight
runs in a few seconds of CPU and nothing sleeps.
"""

from __future__ import annotations

import random

from bridge_sim import Channel as _Channel
from bridge_sim import Faults

from mavlink_bridge.link import Codec, Endpoint, Received, Vehicle
from mavlink_bridge.protocol import Heartbeat, MavAutopilot, MavType, Message
from sitl_mock.autopilot import Autopilot
from sitl_mock.mavlink import Codec as MockCodec


class VehicleNet:
    """One mock vehicle and its clients on a fake clock (see the module docstring)."""

    POLL_S = 0.02  # the mock's main loop turns this often (sitl_mock.runner)

    def __init__(self, autopilot: Autopilot, *, faults: Faults | None = None,
                 seed: int = 0) -> None:
        self.ap = autopilot
        self.rng = random.Random(seed)
        self.faults = faults or Faults(delay_s=0.002, jitter_s=0.001)
        self.codec = MockCodec(sysid=autopilot.config.sysid, compid=autopilot.config.compid)
        self.now_s = 0.0
        self.clients: list[SimLink] = []
        self._next_poll_s = 0.0
        self._blackouts: list[tuple[float, float]] = []
        #: messages of the vehicle for which this returns True are lost (a selective fault)
        self.drop_out = lambda msg: False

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
                    self._broadcast(self.ap.receive(msg, src=src, now_s=self.now_s))
        if self.now_s >= self._next_poll_s:
            self._next_poll_s = self.now_s + self.POLL_S
            self._broadcast(self.ap.poll(self.now_s))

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
    """Looks like :class:`mavlink_bridge.link.Link` to the daemon: send, recv (which moves the
    fake clock), clock, codec, heartbeats, endpoint."""

    def __init__(self, net: VehicleNet, *, ids: tuple[int, int] = (1, 191),
                 mav_type: int = MavType.ONBOARD_CONTROLLER) -> None:
        self.net = net
        self.codec = Codec(*ids)
        self.up = _Channel(net.rng, net.faults)
        self.down = _Channel(net.rng, net.faults)
        self.endpoint = Endpoint(kind="udpin", host="sim", port=1)
        self.mav_type = mav_type
        self.sent: list[Message] = []
        self._last_hb = -1e9
        net.clients.append(self)

    def clock(self) -> float:
        return self.net.now_s

    def send(self, msg: Message) -> None:
        self.sent.append(msg)
        self.up.send(self.codec.encode(msg), self.net.now_s)

    def send_all(self, msgs: list[Message]) -> None:
        for m in msgs:
            self.send(m)

    def heartbeat_if_due(self, period_s: float = 1.0) -> None:
        if self.net.now_s - self._last_hb >= period_s:
            self._last_hb = self.net.now_s
            self.send(Heartbeat(type=self.mav_type, autopilot=MavAutopilot.INVALID,
                                system_status=4))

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

    def __enter__(self) -> SimLink:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def vehicle_of(ap: Autopilot) -> Vehicle:
    return Vehicle(system=ap.config.sysid, component=ap.config.compid,
                   autopilot=ap.flavour.autopilot, mav_type=2)
