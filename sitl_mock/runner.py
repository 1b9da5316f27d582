"""The thin driver: moves messages between UDP links and the :class:`Autopilot`.

One thread, one ``select`` loop. Every turn it reads the sockets, hands each message to the
vehicle, polls the vehicle (which advances its clock) and sends everything the vehicle said
on every link. The clock is injected, so a test can drive :meth:`Simulator.step` by hand.
A turn's work is bounded whatever the speedup or the traffic (at most
``sitl_mock.limits.MAX_STEPS_PER_CALL`` physics steps per call into the vehicle, and 1000
datagrams per link and turn), so the stop checks (signals, ``duration_s``) come round every
few tens of milliseconds.
"""

from __future__ import annotations

import logging
import select
import time
from collections.abc import Callable, Sequence

from .autopilot import Autopilot
from .link import UdpLink
from .mavlink import Message

__all__ = ["Simulator"]

logger = logging.getLogger(__name__)

_TURN_S = 0.02  # longest wait between two polls of the vehicle (link seconds)


class Simulator:
    """Runs one vehicle on some links until told to stop."""

    def __init__(self, autopilot: Autopilot, links: Sequence[UdpLink], *,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.autopilot = autopilot
        self.links = list(links)
        self.clock = clock
        self._me = (autopilot.config.sysid, autopilot.config.compid)
        self.errors = 0

    def step(self, now_s: float) -> None:
        """One turn: read, handle, poll, send."""
        for link in self.links:
            link.read(now_s)
        for link in self.links:
            for msg in link.messages(now_s):
                src = (msg.get_srcSystem(), msg.get_srcComponent())
                if src == self._me:
                    continue  # our own messages echoed back by a router
                try:
                    out = self.autopilot.receive(msg, src=src, now_s=now_s)
                except Exception:
                    # A bug of the mock must not take the vehicle down mid-test: say it loudly.
                    self.errors += 1
                    logger.exception("error handling %s from %s", msg.get_type(), src)
                    continue
                self._broadcast(out, now_s)
        self._broadcast(self.autopilot.poll(now_s), now_s)
        for link in self.links:
            link.flush(now_s)

    def _broadcast(self, msgs: list[Message], now_s: float) -> None:
        for msg in msgs:
            for link in self.links:
                link.send(msg, now_s)

    def run(self, *, duration_s: float | None = None,
            should_stop: Callable[[], bool] = lambda: False) -> None:
        """Loop until ``should_stop()`` or ``duration_s`` link seconds have passed."""
        start = self.clock()
        while not should_stop():
            now = self.clock()
            if duration_s is not None and now - start >= duration_s:
                break
            self.step(now)
            wait = _TURN_S
            for link in self.links:
                due = link.next_due()
                if due is not None:
                    wait = min(wait, max(0.0, due - self.clock()))
            try:
                select.select(self.links, [], [], wait)
            except InterruptedError:
                pass

    def close(self) -> None:
        for link in self.links:
            link.close()
