"""Progress reports and the time cap of one :func:`planner.plan` call.

The planners call :meth:`Budget.tick` from their outer loops (each receding-horizon step, each
plane tried, each Core call of BLOVL). A tick raises :class:`planner.PlanningLimitError` once
``PlannerConfig.max_time_s`` has passed, and hands a :class:`Progress` to the caller's callback
at the first tick and then at most every ``interval_s`` (a quarter of a second).

>>> seen = []
>>> clock = iter([0.0, 0.0, 0.1, 0.3, 0.6]).__next__
>>> b = Budget("blovl3d", max_time_s=0.5, progress=seen.append, clock=clock)
>>> b.tick(0, remaining_m=100.0); b.tick(1, remaining_m=80.0); b.tick(2, remaining_m=60.0)
>>> [(p.iterations, p.remaining_m) for p in seen]
[(0, 100.0), (2, 60.0)]
>>> b.tick(3, remaining_m=40.0)
Traceback (most recent call last):
...
planner.errors.PlanningLimitError: blovl3d stopped at its time cap max_time_s=0.5 after 0.6 s without reaching the target (3 iterations, 40.0 m from it); raise max_time_s
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

from .errors import PlanningLimitError

__all__ = ["PROGRESS_INTERVAL_S", "Budget", "Progress"]

#: Shortest time between two progress reports, seconds.
PROGRESS_INTERVAL_S = 0.25


@dataclass(frozen=True, kw_only=True)
class Progress:
    """How far a plan has got.

    Attributes
    ----------
    planner : the planner's name (``PlannerConfig.planner``).
    iterations : receding-horizon steps taken (waypoints fixed) so far.
    elapsed_s : seconds since :func:`planner.plan` started.
    remaining_m : straight-line distance from the current waypoint to the target, metres, where
        the planner has a current waypoint (blovl3d, blovl2d); else None.
    fraction : share of the work done, 0 to 1, where the planner knows it (1.0 in the last
        report of a plan that succeeded); else None.
    """

    planner: str
    iterations: int
    elapsed_s: float
    remaining_m: float | None = None
    fraction: float | None = None


class Budget:
    """The clock of one plan: the time cap and the throttled progress callback.

    Parameters
    ----------
    planner : the planner's name, for messages and reports.
    max_time_s : the cap (``PlannerConfig.max_time_s``); None for none. A tick at or after it
        raises :class:`planner.PlanningLimitError` (so 0 stops at the first tick).
    progress : called with a :class:`Progress`; None for no reports. An exception it raises
        goes out of :func:`planner.plan` (a way to cancel a plan).
    clock : seconds, monotonic (``time.perf_counter``; tests pass a fake one).
    interval_s : shortest time between two reports.
    """

    def __init__(self, planner: str, *, max_time_s: float | None = None,
                 progress: Callable[[Progress], object] | None = None,
                 clock: Callable[[], float] = time.perf_counter,
                 interval_s: float = PROGRESS_INTERVAL_S) -> None:
        self.planner = planner
        self.max_time_s = max_time_s
        self.progress = progress
        self.clock = clock
        self.interval_s = interval_s
        self.t0 = clock()
        self._last_report = -math.inf
        self.iterations = 0
        self.remaining_m: float | None = None

    def elapsed_s(self) -> float:
        return self.clock() - self.t0

    def tick(self, iterations: int | None = None, *, remaining_m: float | None = None,
             fraction: float | None = None) -> None:
        """Note where the planner is; raise at the time cap; report when a report is due."""
        if self.max_time_s is None and self.progress is None:
            return
        if iterations is not None:
            self.iterations = int(iterations)
        if remaining_m is not None:
            self.remaining_m = float(remaining_m)
        now = self.clock()
        elapsed = now - self.t0
        if self.max_time_s is not None and elapsed >= self.max_time_s:
            where = "" if self.remaining_m is None else \
                f", {self.remaining_m:.1f} m from it"
            raise PlanningLimitError(
                f"{self.planner} stopped at its time cap max_time_s={self.max_time_s:g} after "
                f"{elapsed:.3g} s without reaching the target ({self.iterations} "
                f"iterations{where}); raise max_time_s", limit="max_time_s",
                value=self.max_time_s, remaining_m=self.remaining_m)
        if self.progress is not None and now - self._last_report >= self.interval_s:
            self._last_report = now
            self.progress(Progress(planner=self.planner, iterations=self.iterations,
                                   elapsed_s=elapsed, remaining_m=self.remaining_m,
                                   fraction=fraction))

    def done(self, iterations: int) -> None:
        """The last report of a plan that reached the target (always sent)."""
        if self.progress is not None:
            self.progress(Progress(planner=self.planner, iterations=int(iterations),
                                   elapsed_s=self.elapsed_s(), remaining_m=0.0, fraction=1.0))
