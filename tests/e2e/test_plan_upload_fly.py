"""The whole chain over loopback UDP: plan a scenario, upload it with ``blovl upload`` to
``python -m sitl_mock``, fly it, and check the flown track against the obstacles.

The mock has two links: one to the bridge (which uploads and verifies), one to a pymavlink ground
station in the test (which arms and starts the mission, as a pilot would). Every wait is for a
message or a process, with a timeout.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import planner
from planner.scenario import point_prism_distance
from sitl_mock.track import read_track
from tests.sitl_mock.procs import free_udp_port, running_mock

pytestmark = pytest.mark.network

MISSION = Path(__file__).resolve().parents[2] / "missions" / "zurich-paper-75-origin.json"


def test_planned_mission_is_uploaded_verified_and_flown_clear_of_the_obstacles(gcs, tmp_path):
    scenario = planner.load_scenario(MISSION)
    plan = planner.plan(scenario, planner.PlannerConfig(planner="blovl3d"))
    plan_file = tmp_path / "plan.json"
    planner.save_plan(plan, plan_file)
    track = tmp_path / "track.jsonl"
    bridge_port = free_udp_port()
    o = scenario.origin
    with running_mock("--link", f"udpout:127.0.0.1:{bridge_port}",
                      "--link", f"udpout:127.0.0.1:{gcs.port}",
                      "--home", f"{o.lat_deg},{o.lon_deg},{o.alt_m}",
                      "--speed", "15", "--speedup", "30", "--track", str(track)) as mock:
        gcs.expect("HEARTBEAT")
        up = subprocess.run([sys.executable, "-m", "mavlink_bridge", "upload", str(plan_file),
                             "--connect", f"udpin:127.0.0.1:{bridge_port}",
                             "--obstacles", str(MISSION)],
                            capture_output=True, text=True, timeout=120, check=False)
        assert up.returncode == 0, up.stderr
        assert "verified" in up.stdout
        # home, takeoff, then one waypoint per planned waypoint
        last_seq = len(plan.waypoints) + 1
        gcs.arm_when_ready(30.0)
        assert gcs.command(300).result == 0  # MAV_CMD_MISSION_START
        reached = []
        while not reached or reached[-1] != last_seq:
            reached.append(gcs.expect("MISSION_ITEM_REACHED", 60.0).seq)
        assert mock.stop() == 0
    assert reached == sorted(set(reached))  # in order, none skipped twice
    assert reached[-1] == last_seq

    records = read_track(str(track))
    airborne = [r for r in records if r["seq"] >= 2]  # from the first waypoint on
    pts = np.array([[r["east_m"], r["north_m"], r["rel_alt_m"]] for r in airborne])
    # the vehicle never entered an obstacle, and kept most of the clearance (it turns inside
    # its acceptance radius, so it may cut a corner by a little)
    d = point_prism_distance(pts, scenario.obstacles).min(axis=1)
    assert d.min() > 0.0
    assert d.min() >= scenario.clearance - 3.0
    # it passed every planned waypoint and ended at the target
    for w in plan.waypoints:
        assert np.min(np.linalg.norm(pts - w, axis=1)) < 5.0, w.tolist()
    np.testing.assert_allclose(pts[-1], scenario.target, atol=3.0)
