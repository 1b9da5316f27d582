"""``blovl plan`` and ``blovl bench``: outputs, and one clear line with exit 2 on bad input."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pymap3d
import pytest

import planner.config
from mavlink_bridge.cli import main

REPO = Path(__file__).resolve().parents[2]
ORIGIN_MISSION = REPO / "missions" / "zurich-paper-75-origin.json"


def scenario_file(tmp_path, **changes):
    d = {"name": "cli", "origin": {"lat": 47.397742, "lon": 8.545594, "alt": 488.0},
         "start": [0.0, 0.0, 20.0], "target": [100.0, 0.0, 20.0], "clearance": 2.0,
         "min_alt": 5.0, "max_alt": 200.0,
         "obstacles": [{"id": 1, "footprint": [[40, -10], [60, -10], [60, 10], [40, 10]],
                        "base": 0.0, "top": 50.0}]}
    d.update(changes)
    p = tmp_path / "s.json"
    p.write_text(json.dumps(d))
    return p


def test_plan_writes_plan_json_and_picture(tmp_path, capsys):
    out, png = tmp_path / "plan.json", tmp_path / "plan.png"
    assert main(["plan", str(scenario_file(tmp_path)), "--out", str(out), "--plot", str(png),
                 "--planes"]) == 0
    plan = json.loads(out.read_text())
    w = np.array(plan["waypoints"])
    assert w[0].tolist() == [0, 0, 20] and w[-1].tolist() == [100, 0, 20]
    assert plan["planner"] == planner.config.DEFAULT_PLANNER == "taut3d"
    # Round the side of the 20 m box (50 m high, cheaper than over it) at the 2 m clearance:
    # to the corner 12 m out, along 24 m, back (the planner's 1 cm margin adds under 1 cm).
    assert plan["length_m"] == pytest.approx(2 * math.hypot(38.0, 12.0) + 24.0, abs=0.05)
    lat, lon, _ = pymap3d.enu2geodetic(w[:, 0], w[:, 1], w[:, 2], 47.397742, 8.545594, 488.0)
    wgs = np.array(plan["waypoints_wgs84"])
    np.testing.assert_allclose(wgs[:, 0], lat, atol=1e-12)
    np.testing.assert_allclose(wgs[:, 1], lon, atol=1e-12)
    np.testing.assert_allclose(wgs[:, 2], w[:, 2])  # altitude above the origin, not ellipsoidal
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "verified" in capsys.readouterr().out


def test_plan_says_how_close_the_path_comes(tmp_path, capsys):
    """The summary line gives the closest approach, or says that nothing is near."""
    assert main(["plan", str(scenario_file(tmp_path))]) == 0
    assert "closest obstacle 2.01 m" in capsys.readouterr().out  # clearance 2 m + 1 cm margin
    far = [{"id": 1, "footprint": [[40, 50], [60, 50], [60, 70], [40, 70]], "base": 0.0,
            "top": 50.0}]
    assert main(["plan", str(scenario_file(tmp_path, obstacles=far))]) == 0
    assert "no obstacle within 3 m" in capsys.readouterr().out


@pytest.mark.parametrize("planner", ["blovl2d", "blovl3d", "vg2d"])
def test_plan_with_each_planner_and_angles(tmp_path, planner):
    out = tmp_path / "p.json"
    assert main(["plan", str(ORIGIN_MISSION), "--planner", planner, "--angles", "0,45,90",
                 "--out", str(out)]) == 0
    plan = json.loads(out.read_text())
    assert plan["planner"] == planner
    if planner == "blovl3d":
        assert plan["stats"]["angles_deg"] == [0, 45, 90]


@pytest.mark.parametrize("changes, words", [
    ({"start": [50.0, 0.0, 20.0]}, ["start", "inside obstacle 1"]),
    ({"obstacles": [{"id": 1, "footprint": [[0, 0], [1, 1]], "top": 3}]},
     ["obstacle 1", "at least 3"]),
    ({"target": [100.0, 0.0, 500.0]}, ["target", "altitude 500"]),
])
def test_bad_scenario_one_line_exit_2_nothing_written(tmp_path, capsys, changes, words):
    out, png = tmp_path / "plan.json", tmp_path / "plan.png"
    code = main(["plan", str(scenario_file(tmp_path, **changes)), "--out", str(out),
                 "--plot", str(png)])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1 and err.startswith("blovl: error:")
    for w in words:
        assert w in err
    assert not out.exists() and not png.exists()


def test_malformed_json_and_missing_output_folder(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    assert main(["plan", str(bad)]) == 2
    assert "not valid JSON" in capsys.readouterr().err
    assert main(["plan", str(scenario_file(tmp_path)), "--out",
                 str(tmp_path / "no" / "such" / "p.json")]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_no_path_exits_3_and_writes_nothing(tmp_path, capsys):
    walls = [{"id": i, "footprint": fp, "base": 0, "top": 250} for i, fp in enumerate([
        [[70, -30], [130, -30], [130, -20], [70, -20]], [[70, 20], [130, 20], [130, 30], [70, 30]],
        [[70, -30], [80, -30], [80, 30], [70, 30]], [[120, -30], [130, -30], [130, 30], [120, 30]],
    ])]
    out = tmp_path / "p.json"
    code = main(["plan", str(scenario_file(tmp_path, obstacles=walls)), "--out", str(out)])
    assert code == 3
    assert "no path" in capsys.readouterr().err
    assert not out.exists()


def test_bad_flag_values_exit_2(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["plan", str(scenario_file(tmp_path)), "--angles", "ten"])
    assert exc.value.code == 2
    assert "--angles" in capsys.readouterr().err


def test_console_script_runs_without_traceback(tmp_path):
    r = subprocess.run([sys.executable, "-m", "mavlink_bridge", "plan",
                        str(scenario_file(tmp_path, start=[50.0, 0.0, 20.0]))],
                       capture_output=True, text=True, timeout=60, check=False)
    assert r.returncode == 2
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_bench_table2_prints_the_paper_and_writes_json(tmp_path, capsys):
    out = tmp_path / "bench.json"
    assert main(["bench", "--sizes", "20", "--runs", "2", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "Table 2" in text and "paper 2D ave" in text
    assert "reference loop" in text
    data = json.loads(out.read_text())
    assert data["machine"]["reference_loop_ms"] > 0
    row = data["table2"]["rows"][0]
    assert row["obstacles"] == 20
    for name in ("blovl2d", "blovl3d"):
        assert row[name]["time_s"]["n"] + len(row[name]["failures"]) == 2
        assert row[name]["time_s"]["median"] > 0


def test_a_planner_bug_exits_70_asks_for_a_report_and_writes_nothing(tmp_path, monkeypatch,
                                                                     capsys):
    """A path the planner makes that its own verification rejects is a bug, not "no path": its
    own exit code and a request to report it; no plan file is written."""
    import planner.api

    def straight_through(scenario, prisms, config, budget):
        # a broken planner: the straight line, through the box of scenario_file
        return np.stack([scenario.start, scenario.target]), {"iterations": 1}

    monkeypatch.setitem(planner.api._PLANNERS, "blovl3d", straight_through)
    out = tmp_path / "plan.json"
    assert main(["plan", str(scenario_file(tmp_path)), "--out", str(out)]) == 70
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "produced a path that fails verification" in err
    assert "passes through obstacle" in err
    assert "bug in blovl: please report it" in err
    assert not out.exists()
