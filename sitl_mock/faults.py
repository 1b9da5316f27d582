"""Link faults: loss, duplication, reordering and delay of datagrams, seeded so runs repeat.

A :class:`FaultInjector` sits on one direction of one link. :meth:`~FaultInjector.push` hands
it a datagram at ``now_s``; :meth:`~FaultInjector.pop_due` returns those whose time has come,
in delivery order. No clock is read. With no faults a datagram is due at once.

>>> import random
>>> faults = FaultInjector(delay_s=0.1, rng=random.Random(1))
>>> faults.push(b"a", 0.0)
>>> faults.pop_due(0.05), faults.pop_due(0.1)
([], [b'a'])
"""

from __future__ import annotations

import heapq
import itertools
import random
from dataclasses import dataclass

from .limits import DELAY_S, PROBABILITY

__all__ = ["FaultConfig", "FaultInjector", "FaultStats"]

_REORDER_HOLD_S = (0.03, 0.15)  # a reordered datagram is held back this much longer


@dataclass(frozen=True)
class FaultConfig:
    """Probabilities per datagram (0..1) and a fixed delay in seconds (0..60, ``DELAY_S``)."""

    loss: float = 0.0
    duplicate: float = 0.0
    reorder: float = 0.0
    delay_s: float = 0.0

    def __post_init__(self) -> None:
        for name in ("loss", "duplicate", "reorder"):
            PROBABILITY.check(getattr(self, name), f"FaultConfig {name} (--{name})")
        DELAY_S.check(self.delay_s, "FaultConfig delay_s (--delay-ms / 1000)")

    @property
    def any(self) -> bool:
        return bool(self.loss or self.duplicate or self.reorder or self.delay_s)


@dataclass
class FaultStats:
    passed: int = 0
    dropped: int = 0
    duplicated: int = 0
    reordered: int = 0


class FaultInjector:
    """One direction of a faulty link."""

    def __init__(self, config: FaultConfig | None = None, *, rng: random.Random | None = None,
                 loss: float = 0.0, duplicate: float = 0.0, reorder: float = 0.0,
                 delay_s: float = 0.0) -> None:
        self.config = config or FaultConfig(loss, duplicate, reorder, delay_s)
        self._rng = rng or random.Random(0)
        self._queue: list[tuple[float, int, bytes]] = []
        self._counter = itertools.count()
        self.stats = FaultStats()

    def push(self, datagram: bytes, now_s: float) -> None:
        cfg = self.config
        rng = self._rng
        if cfg.loss and rng.random() < cfg.loss:
            self.stats.dropped += 1
            return
        copies = 1
        if cfg.duplicate and rng.random() < cfg.duplicate:
            copies = 2
            self.stats.duplicated += 1
        for _ in range(copies):
            due = now_s + cfg.delay_s
            if cfg.reorder and rng.random() < cfg.reorder:
                due += rng.uniform(*_REORDER_HOLD_S)
                self.stats.reordered += 1
            heapq.heappush(self._queue, (due, next(self._counter), datagram))

    def pop_due(self, now_s: float) -> list[bytes]:
        out = []
        while self._queue and self._queue[0][0] <= now_s:
            out.append(heapq.heappop(self._queue)[2])
        self.stats.passed += len(out)
        return out

    def next_due(self) -> float | None:
        """When the next held datagram is due, or None."""
        return self._queue[0][0] if self._queue else None
