"""Nothing unverified reaches the vehicle: ``upload`` and ``export`` check every path against
every obstacle they know (the scenario, ``--obstacles``, the scenario a plan file was planned
against) before anything is built, sent or written. The link in these tests leads nowhere
(``--wait`` short): a check that did not come first would end in "no autopilot heartbeat"
(exit 1), not in exit 2."""

from __future__ import annotations

import json

import pytest

import planner
from mavlink_bridge import cli
from mavlink_bridge.files import MissionFile, write_mission_file
from mavlink_bridge.mission import MissionOptions, to_mission_items
from planner import Obstacle, Origin, Plan, Scenario
from tests.sitl_mock.procs import free_udp_port

ORIGIN = Origin(lat_deg=47.397742, lon_deg=8.545594, alt_m=488.0)
TOWER = Obstacle(id=17, footprint=[[240, -20], [260, -20], [260, 20], [240, 20]], base=0,
                 top=150)


def scenario_file(tmp_path, obstacles=(TOWER,), name="s.json"):
    s = Scenario(start=[0.0, 0.0, 30.0], target=[500.0, 0.0, 30.0], obstacles=obstacles,
                 clearance=5.0, min_alt=5.0, origin=ORIGIN)
    path = tmp_path / name
    planner.save_scenario(s, path)
    return path


def run(capsys, *argv):
    try:
        code = cli.main(list(argv))
    except SystemExit as exc:
        code = exc.code
    out = capsys.readouterr()
    return code, out.out, out.err


def dead_link():
    return ["--connect", f"udpin:127.0.0.1:{free_udp_port()}", "--wait", "0.3"]


def straight_plan(tmp_path):
    """A hand-made plan straight through the tower."""
    p = tmp_path / "through.json"
    planner.save_plan(Plan(waypoints=[[0, 0, 30], [500, 0, 30]], planner="hand",
                           origin=ORIGIN), p)
    return p


def test_a_plan_through_an_obstacle_is_never_uploaded(tmp_path, capsys):
    code, _, err = run(capsys, "upload", str(straight_plan(tmp_path)), *dead_link(),
                       "--obstacles", str(scenario_file(tmp_path)), "--fence")
    assert code == 2
    assert "segment 0" in err and "obstacle 17" in err and "nothing was sent" in err
    assert "flies over or under" not in err  # an obstacle it passes through is the error
    assert err.count("\n") == 1


def test_a_plan_through_an_obstacle_is_never_exported(tmp_path, capsys):
    out = tmp_path / "m.plan"
    code, _, err = run(capsys, "export", str(straight_plan(tmp_path)), "--to", str(out),
                       "--obstacles", str(scenario_file(tmp_path)))
    assert code == 2 and "obstacle 17" in err
    assert not out.exists()


def test_a_plan_made_by_blovl_plan_is_checked_alone_against_its_scenario(tmp_path, capsys):
    sc = scenario_file(tmp_path)
    plan = tmp_path / "plan.json"
    assert run(capsys, "plan", str(sc), "--out", str(plan))[0] == 0
    doc = json.loads(plan.read_text())
    assert doc["planned_against"]["path"] == str(sc.resolve())
    out = tmp_path / "m.waypoints"
    code, _, err = run(capsys, "export", str(plan), "--to", str(out))
    assert code == 0, err
    # a new building across the planned path, written into the scenario afterwards
    w = doc["waypoints"]
    mid = [(a + b) / 2 for a, b in zip(w[1][:2], w[2][:2])] if len(w) > 2 else [250.0, 0.0]
    block = Obstacle(id="new", footprint=[[mid[0] - 3, mid[1] - 3], [mid[0] + 3, mid[1] - 3],
                                          [mid[0] + 3, mid[1] + 3], [mid[0] - 3, mid[1] + 3]],
                     base=0, top=300)
    scenario_file(tmp_path, obstacles=(TOWER, block))
    out.unlink()
    code, _, err = run(capsys, "export", str(plan), "--to", str(out))
    assert code == 2 and "obstacle new" in err and "changed since" in err
    assert not out.exists()


def test_a_plan_whose_scenario_is_gone_needs_obstacles_or_an_explicit_unverified(
        tmp_path, capsys):
    sc = scenario_file(tmp_path)
    plan = tmp_path / "plan.json"
    assert run(capsys, "plan", str(sc), "--out", str(plan))[0] == 0
    sc.unlink()
    out = tmp_path / "m.json"
    code, _, err = run(capsys, "export", str(plan), "--to", str(out))
    assert code == 2 and "is gone" in err and "--unverified" in err and not out.exists()
    code, _, err = run(capsys, "export", str(plan), "--to", str(out), "--unverified")
    assert code == 0 and "UNVERIFIED" in err and out.exists()


def test_a_hand_made_plan_cannot_be_sent_unchecked_by_accident(tmp_path, capsys):
    code, _, err = run(capsys, "upload", str(straight_plan(tmp_path)), *dead_link())
    assert code == 2 and "cannot be checked" in err


@pytest.mark.parametrize("suffix", [".plan", ".waypoints"])
def test_a_mission_file_is_checked_when_obstacles_are_given(suffix, tmp_path, capsys):
    items = to_mission_items(Plan(waypoints=[[0, 0, 30], [500, 0, 30]], planner="x",
                                  origin=ORIGIN), options=MissionOptions())
    mf = MissionFile.from_items(items, flavour="ardupilot")
    path = tmp_path / f"m{suffix}"
    write_mission_file(path, mf)
    code, _, err = run(capsys, "upload", str(path), *dead_link(), "--obstacles",
                       str(scenario_file(tmp_path)))
    assert code == 2 and "obstacle 17" in err
    # without obstacles it goes (here to a link with nobody: exit 1) with a note first
    code, _, err = run(capsys, "upload", str(path), *dead_link())
    assert code == 1 and "was not checked against any obstacles" in err


def test_the_fence_note_names_only_obstacles_flown_over(tmp_path, capsys):
    low = Obstacle(id="low", footprint=[[100, -10], [120, -10], [120, 10], [100, 10]], base=0,
                   top=10)  # the path flies over it at 30 m
    sc = scenario_file(tmp_path, obstacles=(low,))
    plan = tmp_path / "p.json"
    planner.save_plan(Plan(waypoints=[[0, 0, 30], [500, 0, 30]], planner="hand",
                           origin=ORIGIN), plan)
    out = tmp_path / "m.plan"
    code, _, err = run(capsys, "export", str(plan), "--to", str(out), "--obstacles", str(sc),
                       "--fence")
    assert code == 0, err
    assert "leaves out obstacles low" in err
