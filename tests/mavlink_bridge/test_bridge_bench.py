"""The upload and replan benchmarks run and report what they measured (no assertion on
wall-clock time)."""

from __future__ import annotations

import functools
import json

import pytest

from mavlink_bridge import cli
from mavlink_bridge.bench import replan as bench_replan
from mavlink_bridge.bench.upload import (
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


@pytest.mark.network
def test_replan_benchmark_times_every_replan_of_both_triggers(tmp_path, monkeypatch, capsys):
    # one small scenario (in place of the 150-obstacle one; a path of about 330 m, room for
    # several pop-ups and drifts), one flight per trigger, flown faster than the default
    import planner
    import planner.generate

    origin = planner.Origin(lat_deg=47.397742, lon_deg=8.545594, alt_m=488.0)
    city = tmp_path / "city.json"
    planner.save_scenario(planner.generate.random_scenario(
        n=25, seed=2, area_m=350.0, start=(20, 15, 20), target=(220, 200, 40), origin=origin),
        city)
    monkeypatch.setattr(bench_replan, "_scenario_file", lambda name: city)
    small = functools.partial(bench_replan.run_replan_benchmark, scenarios=("demo-150",),
                              speedup=15.0, popup_period_s=0.7)
    monkeypatch.setattr(bench_replan, "run_replan_benchmark", small)
    out = tmp_path / "bench.json"
    assert cli.main(["bench", "--suite", "replan", "--runs", "1", "--json", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["machine"]["reference_loop_ms"] > 0
    r = doc["replan"]
    assert r["skipped"] == []
    rows = {row["trigger"]: row for row in r["rows"]}
    assert set(rows) == set(bench_replan.TRIGGERS)
    for trigger, row in rows.items():
        assert row["scenario"] == "demo-150" and row["obstacles"] == 25
        assert len(row["flights"]) == 1 and row["failures"] == [], row["flights"]
        flight = row["flights"][0]
        assert flight["arrived"] and flight["exit_code"] == 0 and flight["exit"]
        mine = [rp for rp in flight["replans"] if rp["reason"] in bench_replan.TRIGGERS[trigger]]
        assert len(mine) == row["n"] >= 1
        for rp in flight["replans"]:
            assert rp["detect_s"] >= 0 and rp["plan_s"] >= 0 and rp["upload_s"] >= 0
            assert rp["total_s"] >= rp["plan_s"] + rp["upload_s"]
            assert rp["items"] >= 2 and rp["length_m"] > 0
        for key in ("detect_s", "plan_s", "upload_s", "total_s"):
            st = row[key]
            assert st["n"] == row["n"] and st["min"] <= st["median"] <= st["p90"] <= st["max"]
    assert rows["obstacle file"]["flights"][0]["popups"] >= 1
    table = capsys.readouterr().out
    assert "obstacle file" in table and "deviation" in table and "median" in table
    assert "machine:" in table and f"wrote {out}" in table
