"""The quality benchmark: its JSON and table, the ratios against the reference, the command
line, and the peers where they are installed (no assertion on wall-clock time)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from mavlink_bridge import cli
from mavlink_bridge.bench import peers as peer_mod
from mavlink_bridge.bench import quality as bench_quality
from mavlink_bridge.bench.quality import QUALITY_PLANNERS, format_quality, quality
from mavlink_bridge.bench.reference import segment_test
from planner import Obstacle, PlannerConfig, Scenario, plan
from planner.config import PLANNERS
from planner.generate import random_scenario
from planner.sections import inflate
from planner.verify import verify_path

RESULT_KEYS = {"protocol", "spacing_m", "refine", "kernels", "taut_backend", "warm_up_s",
               "planners", "skipped_planners", "peers", "kinds", "cities", "sizes",
               "clearances_m",
               "ceilings_m", "scenarios", "cells", "summary", "taut3d_vs_bitstar",
               "beat_reference", "refinement", "time_s"}
ROW_KEYS = {"kind", "obstacles", "clearance_m", "ceiling_m", "max_alt_m", "seed", "name",
            "runs", "reference", "beats_reference"}
STAT_KEYS = {"n", "ok", "failures", "median_ratio", "worst_ratio", "median_time_s",
             "beats_reference", "min_closest_m"}


def check_ratios(result):
    """Every ratio is >= 1 unless the run is flagged as beating the reference, and the flags
    and the list of beaters agree."""
    flagged = set()
    for row in result["scenarios"]:
        ref = row["reference"]
        assert "length_m" in ref, ref
        for name, r in row["runs"].items():
            if not r.get("ok"):
                continue
            assert r["ratio"] == pytest.approx(r["length_m"] / ref["length_m"], rel=1e-12)
            if r["ratio"] < 1.0 - 1e-9:
                assert r["beats_reference"] and name in row["beats_reference"]
                flagged.add((row["name"], name))
            else:
                assert not r["beats_reference"]
    assert flagged == {(b["scenario"], b["run"]) for b in result["beat_reference"]}


@pytest.fixture(scope="module")
def tiny():
    return quality(kinds=("paper",), sizes=(10,), clearances=(5.0,), ceilings=(None,),
                   scenarios_per_cell=1, peers=False)


def test_tiny_run_has_the_documented_keys(tiny):
    assert set(tiny) == RESULT_KEYS
    assert tiny["planners"] == [p for p in QUALITY_PLANNERS if p in PLANNERS]
    assert tiny["skipped_planners"] == [p for p in QUALITY_PLANNERS if p not in PLANNERS]
    assert tiny["peers"]["enabled"] is False
    assert len(tiny["scenarios"]) == 1
    row = tiny["scenarios"][0]
    assert ROW_KEYS <= set(row) and row["kind"] == "paper" and row["obstacles"] == 10
    assert set(row["runs"]) == set(tiny["planners"])
    for r in row["runs"].values():
        assert r["ok"] and r["length_m"] > 0 and r["time_s"] >= 0 and r["waypoints"] >= 2
    ref = row["reference"]
    assert {"length_m", "graph_length_m", "points", "spacing_m", "upper_bound_m",
            "edges_tested", "time_s", "backend"} <= set(ref)
    assert ref["length_m"] <= ref["upper_bound_m"] + 1e-6
    # the sample refinement runs on the first scenario of each kind and size
    assert len(tiny["refinement"]) == 1 and tiny["refinement"][0]["spacings_m"] == [
        tiny["spacing_m"], tiny["spacing_m"] / 2]
    (cell,) = tiny["cells"]
    assert (cell["kind"], cell["obstacles"], cell["clearance_m"], cell["ceiling_m"]) == (
        "paper", 10, 5.0, None)
    for st in cell["runs"].values():
        assert STAT_KEYS <= set(st) and st["n"] == st["ok"] == 1
        assert st["worst_ratio"] >= st["median_ratio"]
    assert set(tiny["summary"]) == set(tiny["planners"])
    json.dumps(tiny, allow_nan=False)  # plain JSON: no inf or NaN


def test_tiny_run_ratios(tiny):
    check_ratios(tiny)


def test_tiny_run_table(tiny):
    table = format_quality(tiny)
    assert "median" in table and "worst" in table and "closest m" in table
    for name in tiny["planners"]:
        assert name in table
    assert "reference refinement" in table and "peers: off" in table
    assert "over all scenarios" in table


def test_unknown_planner_is_skipped_and_said():
    r = quality(kinds=("walls2d",), sizes=(8,), clearances=(0.0,), scenarios_per_cell=1,
                planners=("vg2d", "no-such-planner"), peers=False, refine="none")
    assert r["planners"] == ["vg2d"] and r["skipped_planners"] == ["no-such-planner"]
    assert r["refinement"] == []
    assert "skipped (not in planner.config.PLANNERS): no-such-planner" in format_quality(r)
    check_ratios(r)


def test_ceiling_variant_lowers_max_alt_and_target():
    r = quality(kinds=("paper", "walls2d"), sizes=(6,), clearances=(5.0,),
                ceilings=(None, 120.0), scenarios_per_cell=1, peers=False, refine="none",
                planners=("blovl3d",))
    cells = [(c["kind"], c["ceiling_m"], c["max_alt_m"]) for c in r["cells"]]
    # walls2d sets its own ceiling: no ceiling variant
    assert cells == [("paper", None, 300.0), ("paper", 120.0, 120.0), ("walls2d", None, 200.0)]
    check_ratios(r)


def test_a_real_city_is_a_kind_of_its_own_with_each_clearance_and_ceiling(tmp_path):
    from planner.io import save_scenario

    path = tmp_path / "somecity" / "scenario.json"
    path.parent.mkdir()
    # (a city's own scenario, like the Manhattan one, may have no ceiling)
    save_scenario(random_scenario(12, seed=4, kind="city").replace(max_alt=None), path)
    r = quality(kinds=(), cities=[path], clearances=(0.0, 5.0), ceilings=(None, 120.0),
                peers=False, refine="none", planners=("taut3d", "blovl3d"))
    assert r["cities"] == [str(path)] and r["kinds"] == []
    cells = [(c["kind"], c["obstacles"], c["clearance_m"], c["ceiling_m"], c["max_alt_m"])
             for c in r["cells"]]
    assert cells == [("somecity", 12, 0.0, None, None), ("somecity", 12, 0.0, 120.0, 120.0),
                     ("somecity", 12, 5.0, None, None), ("somecity", 12, 5.0, 120.0, 120.0)]
    table = format_quality(r)
    assert "somecity    12    0    none | taut3d" in table
    assert "somecity    12    5     120 | taut3d" in table
    assert [row["name"] for row in r["scenarios"]] == [
        "somecity-clr0", "somecity-clr0-ceiling120", "somecity-clr5", "somecity-clr5-ceiling120"]
    assert all(row["seed"] is None for row in r["scenarios"])
    check_ratios(r)


def test_cli_quality_city_options(tmp_path, monkeypatch, capsys):
    calls = []
    monkeypatch.setattr(bench_quality, "quality", lambda **kw: calls.append(kw) or {})
    monkeypatch.setattr(bench_quality, "format_quality", lambda r: "table")
    city = tmp_path / "c.json"
    city.write_text("{}")
    assert cli.main(["bench", "--suite", "quality", "--kinds", "none", "--city", str(city)]) == 0
    (kw,) = calls
    assert kw["kinds"] == () and kw["cities"] == [str(city)]
    capsys.readouterr()
    missing = tmp_path / "nowhere.json"
    assert cli.main(["bench", "--suite", "quality", "--city", str(missing)]) == 2
    assert f"--city {missing}: no such file" in capsys.readouterr().err
    # no kinds and no city: nothing to run
    assert cli.main(["bench", "--suite", "quality", "--kinds", "none"]) == 2
    assert "(or none, with --city)" in capsys.readouterr().err
    assert len(calls) == 1


def test_bad_options():
    with pytest.raises(ValueError, match="refine"):
        quality(refine="sometimes")
    with pytest.raises(ValueError, match="kind"):
        quality(kinds=("nowhere",))


def test_cli_quality_runs_the_same_function(tmp_path, monkeypatch, capsys):
    calls = []
    original = bench_quality.quality

    def small(**kw):
        calls.append(kw)
        return original(**{**kw, "clearances": (5.0,), "ceilings": (None,)})

    monkeypatch.setattr(bench_quality, "quality", small)
    out = tmp_path / "q.json"
    assert cli.main(["bench", "--suite", "quality", "--quick", "--sizes", "10", "--kinds",
                     "paper", "--no-peers", "--json", str(out)]) == 0
    (kw,) = calls
    assert kw["scenarios_per_cell"] == bench_quality.QUICK_SCENARIOS
    assert kw["sizes"] == (10,) and kw["kinds"] == ("paper",)
    assert kw["peers"] is False and kw["refine"] == "sample"
    doc = json.loads(out.read_text())
    assert doc["machine"]["reference_loop_ms"] > 0
    assert set(doc["quality"]) == RESULT_KEYS
    check_ratios(doc["quality"])
    printed = capsys.readouterr()
    assert "Path quality" in printed.out and f"wrote {out}" in printed.out
    assert "paper-10-clr5-seed0" in printed.err  # the progress lines


def test_cli_quality_options(tmp_path, monkeypatch):
    calls = []
    monkeypatch.setattr(bench_quality, "quality", lambda **kw: calls.append(kw) or {})
    monkeypatch.setattr(bench_quality, "format_quality", lambda r: "table")
    assert cli.main(["bench", "--suite", "quality", "--scenarios", "3", "--full"]) == 0
    (kw,) = calls
    assert kw["scenarios_per_cell"] == 3 and kw["refine"] == "all" and kw["peers"] is None
    assert "sizes" not in kw and "kinds" not in kw  # the suite's own defaults
    assert cli.main(["bench", "--suite", "quality", "--kinds", "paper,atlantis"]) == 2


# -- the peers, where installed -----------------------------------------------------------------

def _box_scenario():
    box = Obstacle(id=1, footprint=[[-20, -20], [20, -20], [20, 20], [-20, 20]], base=0,
                   top=50)
    return Scenario(start=[-100, 0, 20], target=[100, 0, 20], obstacles=[box], clearance=2.0,
                    max_alt=40)


def test_scenario_box_holds_the_obstacles_and_endpoints():
    s = _box_scenario()
    prisms = inflate(s.obstacles, s.clearance + PlannerConfig().margin_m)
    lo, hi = peer_mod.scenario_box(s, prisms)
    assert lo[2] == s.min_alt and hi[2] == s.max_alt
    m = peer_mod.BOX_MARGIN_M
    assert np.allclose(lo[:2], [-100 - m, -22.01 - m]) and np.allclose(hi[:2], [100 + m,
                                                                               22.01 + m])
    s2 = Scenario(start=[-100, 0, 20], target=[100, 0, 20], obstacles=s.obstacles)
    assert peer_mod.scenario_box(s2, prisms)[1][2] == pytest.approx(52.01 + 50.0)
    assert peer_mod.is_2d(s, prisms) and not peer_mod.is_2d(s2, prisms)


@pytest.mark.parametrize("name", peer_mod.OMPL_PLANNERS)
def test_ompl_peer_is_verified_or_reports_no_solution(name):
    pytest.importorskip("ompl", reason="OMPL is not installed (pip install blovl[peers])")
    s = _box_scenario()
    prisms = inflate(s.obstacles, s.clearance + PlannerConfig().margin_m)
    r = peer_mod.ompl_path(s, prisms, segment_test(prisms, scenario=s), planner=name,
                           budget_s=0.3, seed=1)
    assert r["planner"] == name and r["time_s"] >= 0 and isinstance(r["solved"], bool)
    if not r["solved"]:
        return  # a peer without a path in its budget is a result, not an error
    assert r["verified"] and r["simplified_verified"], r.get("error")
    w = np.array(r["waypoints"])
    assert np.allclose(w[0], s.start) and np.allclose(w[-1], s.target)
    shortest = 2 * math.hypot(100 - 22.01, 22.01) + 2 * 22.01
    assert r["simplified_length_m"] >= shortest - 1e-6
    assert r["simplified_length_m"] <= r["length_m"] + 1e-9


def test_extremitypathfinder_peer_matches_vg2d():
    pytest.importorskip("extremitypathfinder",
                        reason="extremitypathfinder is not installed (pip install blovl[peers])")
    s = random_scenario(25, seed=2, kind="walls2d")
    prisms = inflate(s.obstacles, s.clearance + PlannerConfig().margin_m)
    assert peer_mod.is_2d(s, prisms)
    r = peer_mod.extremity_path(s, prisms)
    assert r["solved"] and r["verified"], r.get("error")
    verify_path(s, np.array(r["waypoints"]))
    vg = plan(s, PlannerConfig(planner="vg2d")).length_m
    assert r["length_m"] == pytest.approx(vg, rel=1e-6)


def test_quality_with_peers_where_installed():
    have = peer_mod.available()
    if not any(have.values()):
        pytest.skip("no peer installed (pip install blovl[peers])")
    r = quality(kinds=("walls2d",), sizes=(12,), clearances=(5.0,), scenarios_per_cell=1,
                peers=True, peer_budgets_s=(0.1,), refine="none", planners=("vg2d",))
    runs = r["scenarios"][0]["runs"]
    if have["ompl"]:
        for name in peer_mod.OMPL_PLANNERS:
            p = runs[f"{name} 0.1s"]
            assert p["ok"] or "error" in p
    if have["extremitypathfinder"]:
        assert runs["extremitypathfinder"]["ok"]
        assert abs(runs["extremitypathfinder"]["minus_vg2d_m"]) < 1e-6
    check_ratios(r)
    json.dumps(r, allow_nan=False)
    assert "peers: " in format_quality(r)

