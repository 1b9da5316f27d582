"""The fault injector: loss, duplication, reordering, delay; seeded and clock-free."""

from __future__ import annotations

import math
import random

import pytest

from sitl_mock.errors import ConfigError
from sitl_mock.faults import FaultConfig, FaultInjector


def run(faults: FaultInjector, n: int = 2000, gap_s: float = 0.01) -> list[bytes]:
    out = []
    for i in range(n):
        faults.push(i.to_bytes(4, "big"), i * gap_s)
        out += faults.pop_due(i * gap_s)
    out += faults.pop_due(1e9)
    return out


def test_without_faults_everything_passes_at_once_in_order():
    faults = FaultInjector()
    faults.push(b"x", 1.0)
    assert faults.pop_due(1.0) == [b"x"]
    got = run(FaultInjector())
    assert got == [i.to_bytes(4, "big") for i in range(2000)]


def test_loss_drops_about_that_share():
    faults = FaultInjector(loss=0.2, rng=random.Random(3))
    got = run(faults)
    assert 0.16 < 1 - len(got) / 2000 < 0.24
    assert faults.stats.dropped == 2000 - len(got)
    assert got == sorted(got)  # loss alone keeps the order


def test_duplicates_arrive_twice():
    faults = FaultInjector(duplicate=0.3, rng=random.Random(3))
    got = run(faults)
    assert len(got) == 2000 + faults.stats.duplicated
    assert 0.25 < faults.stats.duplicated / 2000 < 0.35
    assert set(got) == {i.to_bytes(4, "big") for i in range(2000)}


def test_reordering_lets_later_datagrams_overtake_but_loses_none():
    faults = FaultInjector(reorder=0.2, rng=random.Random(3))
    got = run(faults)
    assert sorted(got) == [i.to_bytes(4, "big") for i in range(2000)]
    assert got != sorted(got)
    assert faults.stats.reordered > 300


def test_delay_holds_each_datagram_that_long():
    faults = FaultInjector(delay_s=0.25)
    faults.push(b"a", 1.0)
    assert faults.next_due() == pytest.approx(1.25)
    assert faults.pop_due(1.2499) == []
    assert faults.pop_due(1.25) == [b"a"]
    assert faults.next_due() is None


def test_the_same_seed_gives_the_same_faults():
    def once():
        return run(FaultInjector(loss=0.1, duplicate=0.1, reorder=0.1, rng=random.Random(9)))
    assert once() == once()


@pytest.mark.parametrize("kwargs", [{"loss": 1.5}, {"duplicate": -0.1}, {"reorder": 2.0},
                                    {"delay_s": -1.0}, {"loss": math.nan},
                                    {"reorder": math.inf}, {"delay_s": math.nan},
                                    {"delay_s": math.inf}, {"delay_s": 60.001}])
def test_invalid_fault_settings_are_refused(kwargs):
    with pytest.raises(ConfigError):
        FaultConfig(**kwargs)
