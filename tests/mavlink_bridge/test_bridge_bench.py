"""The upload benchmark runs and reports what it measured (no assertion on wall-clock time)."""

from __future__ import annotations

import pytest

from mavlink_bridge.bench_upload import (
    benchmark_mission,
    format_upload_table,
    run_upload_benchmark,
)
from mavlink_bridge.errors import BridgeInputError


@pytest.mark.parametrize("flavour, fixed", [("ardupilot", 2), ("px4", 1)])
def test_benchmark_mission_has_exactly_n_items(flavour, fixed):
    items = benchmark_mission(100, flavour)
    assert len(items) == 100 and [it.seq for it in items] == list(range(100))
    with pytest.raises(BridgeInputError, match="at least"):
        benchmark_mission(fixed + 1, flavour)


@pytest.mark.network
@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
def test_benchmark_runs_against_the_mock(flavour):
    r = run_upload_benchmark(n_items=20, loss=0.1, repeats=2, flavour=flavour)
    assert r["failures"] == 0 and len(r["runs_s"]) == 2 and len(r["retries"]) == 2
    assert r["min_s"] <= r["median_s"] <= r["max_s"]
    assert all(a >= 1 for a in r["attempts"])
    table = format_upload_table([r])
    assert flavour in table and "median s" in table and len(table.splitlines()) == 3
