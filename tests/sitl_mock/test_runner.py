"""The runner's loop on a fake clock: when ``duration_s`` and ``should_stop`` end it."""

from __future__ import annotations

from sitl_mock.autopilot import Autopilot, VehicleConfig
from sitl_mock.runner import Simulator

SPEEDUP = 10.0


class FakeClock:
    """Each read is ``tick_s`` later than the one before; too many reads fail the test (a loop
    that never ends would otherwise hang it)."""

    def __init__(self, tick_s: float, max_reads: int = 100) -> None:
        self.now = 0.0
        self.tick_s = tick_s
        self.reads = 0
        self.max_reads = max_reads

    def __call__(self) -> float:
        self.reads += 1
        if self.reads > self.max_reads:
            raise AssertionError(f"the loop read the clock {self.max_reads} times and went on")
        now = self.now
        self.now += self.tick_s
        return now


def runner(clock: FakeClock) -> tuple[Simulator, list[float]]:
    """A runner with no links (a turn waits at most 20 ms in select), and the link times of its
    turns."""
    sim = Simulator(Autopilot(VehicleConfig(speedup=SPEEDUP)), [], clock=clock)
    turns: list[float] = []
    step = sim.step
    sim.step = lambda now_s: (turns.append(now_s), step(now_s))[1]
    return sim, turns


def test_duration_ends_the_loop_at_the_first_turn_that_many_link_seconds_on():
    sim, turns = runner(FakeClock(tick_s=0.25))
    sim.run(duration_s=1.0)
    # start at 0.0; turns at 0.25, 0.5, 0.75; at 1.0 the duration is over: no turn
    assert turns == [0.25, 0.5, 0.75]


def test_should_stop_ends_the_loop_before_the_next_turn():
    sim, turns = runner(FakeClock(tick_s=0.25))
    sim.run(should_stop=lambda: len(turns) == 2)
    assert turns == [0.25, 0.5]
