"""What benchmark figures were measured on: the machine, and how fast it runs Python now."""

from __future__ import annotations

import os
import platform
import statistics
import time
from collections.abc import Sequence
from pathlib import Path

__all__ = ["cell", "format_machine", "machine_info", "reference_loop_ms", "summary"]


def reference_loop_ms(repeats: int = 5) -> float:
    """Median milliseconds of a fixed pure-Python loop (a million additions): how fast this
    machine runs Python at the moment, so that figures from different machines, or from the same
    shared machine on different days, can be compared (most of a plan's time is Python)."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        x = 0
        for i in range(1_000_000):
            x += i
        times.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(times)


def machine_info() -> dict:
    """What the figures were measured on, and how fast it ran Python (reference_loop_ms)."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version(),
            "platform": platform.platform(), "reference_loop_ms": reference_loop_ms()}


def format_machine(info: dict) -> str:
    return (f"machine: {info['cpu']}, {info['cores']} cores, Python {info['python']}; "
            f"reference loop (a million Python additions) {info['reference_loop_ms']:.0f} ms, "
            f"median of 5 (a slower machine gives more)")


def summary(values: Sequence[float]) -> dict:
    """n, min, max, mean and median of ``values`` (only n when there are none)."""
    if not values:
        return {"n": 0}
    return {"n": len(values), "min": min(values), "max": max(values),
            "mean": statistics.fmean(values), "median": statistics.median(values)}


def cell(d: dict, key: str, fmt: str = "{:.3f}") -> str:
    """A summary's ``key`` for a table, or "-" when it has no values."""
    return fmt.format(d[key]) if d.get("n") else "-"
