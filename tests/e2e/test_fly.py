"""``blovl fly`` and ``blovl demo`` as a user runs them: real processes, real UDP on
127.0.0.1, the mock autopilot ``python -m sitl_mock`` of both flavours, a pymavlink ground
station and MAVSDK as other clients, and the mock's own flown track as the judge.

The speedup stays at 5 or below for the flights that replan, so that the vehicle moves only a
few metres per replan, and one flight runs at speedup 1 through the arming refusals. Every wait
is for a line, a message or a process, with a timeout. The flights run in real time and mostly
wait, so some run side by side: a test that flies both autopilots flies them at the same time
(:func:`tests.e2e.flying.fly_each_flavour`), and ``blovl demo`` flies beside the other tests
(the fixture ``demo_run``; its test is the module's last).
"""

from __future__ import annotations

import json
import re
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import planner
from mavlink_bridge.cli.demo import DEMO_MISSION, popup_obstacle
from planner import Obstacle
from planner.io import write_json_atomic
from planner.scenario import point_prism_distance
from sitl_mock.track import read_track
from tests.e2e.flying import (
    FlyProcess,
    Relay,
    clear_point,
    flown_track,
    fly_each_flavour,
    last_path,
    small_scenario,
)
from tests.sitl_mock.procs import free_udp_port, running_mock

pytestmark = pytest.mark.network

MOCK_FLIGHT = ("--speed", "10", "--speedup", "5")


def fly_args(scenario_file, port, tmp_path, *extra):
    return [str(scenario_file), "--connect", f"udpin:127.0.0.1:{port}", "--arm",
            "--state-dir", str(tmp_path / "state"), "--wait", "20", *extra]


def halfway(fly: FlyProcess, timeout_s: float = 60.0) -> None:
    planned = fly.event("planned", timeout_s)["length_m"]
    fly.wait_for(lambda r: "telemetry" in r and fly.flown_m() > 0.5 * planned, timeout_s,
                 "the vehicle half way")


def now_position(fly: FlyProcess) -> np.ndarray:
    return np.array([r["telemetry"]["enu_m"] for r in fly.records
                     if "telemetry" in r and r["telemetry"]["enu_m"] is not None][-1])


def test_fly_replans_round_a_pop_up_and_flies_to_a_new_target(tmp_path):
    fly_each_flavour(_pop_up_then_a_new_target, tmp_path)


def _pop_up_then_a_new_target(flavour, tmp_path):
    scenario_file = tmp_path / "s.json"
    s = small_scenario(scenario_file)
    obstacles_file = tmp_path / "obstacles.json"
    track = tmp_path / "track.jsonl"
    port = free_udp_port()
    new_target = clear_point(s, [300.0, 150.0, 40.0])
    with running_mock("--link", f"udpout:127.0.0.1:{port}", "--flavour", flavour,
                      *MOCK_FLIGHT, "--ready-after", "6", "--wind=3,-2",
                      "--track", str(track)) as mock:
        fly = FlyProcess(fly_args(scenario_file, port, tmp_path, "--obstacles-file",
                                  str(obstacles_file), "--plot", str(tmp_path / "fly.png")),
                         tmp_path / "log.jsonl")
        try:
            halfway(fly)
            ob = popup_obstacle(last_path(fly), now_position(fly), ahead_m=120.0,
                                clearance=s.clearance, target=s.target, size_m=30.0)
            assert ob is not None
            mark = fly.mark()  # (the wind may have made it replan before)
            write_json_atomic(obstacles_file, {"obstacles": [ob.to_dict()]})
            replan = fly.event("replanned", 30.0, since=mark,
                               where=lambda r: "file:popup" in r["detail"])
            assert replan["reason"] == "blocked"
            # then a new target, with the pop-up kept
            mark = fly.mark()
            write_json_atomic(obstacles_file, {"obstacles": [ob.to_dict()],
                                               "target": new_target})
            fly.event("replanned", 30.0, since=mark, where=lambda r: r["reason"] == "obstacles")
            assert fly.wait(120.0) == 0, fly.output
        finally:
            fly.close()
        assert mock.stop() == 0
    assert "arrived at the target" in fly.output and (tmp_path / "fly.png").exists()
    pop = Obstacle(id="file:popup", footprint=ob.footprint, base=ob.base, top=ob.top)
    flown = flown_track(track)
    assert point_prism_distance(flown, [*s.obstacles, pop]).min() >= s.clearance - 1.0
    np.testing.assert_allclose(flown[-1], new_target, atol=4.0)


def test_link_loss_is_survived_and_a_restart_carries_on_the_flight(tmp_path):
    fly_each_flavour(_link_loss_then_a_restart, tmp_path)


def _link_loss_then_a_restart(flavour, tmp_path):
    scenario_file = tmp_path / "s.json"
    s = small_scenario(scenario_file)
    track = tmp_path / "track.jsonl"
    client_port = free_udp_port()
    relay = Relay(client_port)
    try:
        with running_mock("--link", f"udpout:127.0.0.1:{relay.vehicle_port}", "--flavour",
                          flavour, *MOCK_FLIGHT, "--ready-after", "6", "--wind=2,1",
                          "--track", str(track)) as mock:
            args = fly_args(scenario_file, client_port, tmp_path)
            fly = FlyProcess(args, tmp_path / "log1.jsonl")
            try:
                fly.event("started", 40.0)
                fly.event("reached", 30.0, where=lambda r: r["seq"] >= 2)
                mark = fly.mark()
                relay.cut()           # a few seconds out of range
                fly.event("link", 10.0, where=lambda r: "no telemetry" in r["text"], since=mark)
                relay.restore()
                fly.event("link", 10.0, where=lambda r: "back" in r["text"], since=mark)
                seq = fly.event("reached", 30.0, where=lambda r: r["seq"] >= 4)["seq"]
                fly.kill()            # the process dies mid-flight
                assert fly.wait(10) == -signal.SIGKILL
            finally:
                fly.close()
            again = FlyProcess(args, tmp_path / "log2.jsonl")
            try:
                again.event("resumed", 30.0)
                assert again.wait(120.0) == 0, again.output
            finally:
                again.close()
            assert mock.stop() == 0
    finally:
        relay.close()
    assert not again.events("uploaded") and not again.events("planned")  # nothing restarted
    recs = read_track(str(track))
    flying = [r for r in recs if r["armed"]]
    first, last = flying[0]["t_s"], flying[-1]["t_s"]
    # one takeoff: armed once, and never on the ground between
    assert all(r["armed"] for r in recs if first <= r["t_s"] <= last)
    assert not any(r["landed"] and r["t_s"] > first + 10 for r in flying)
    flown = flown_track(track)
    assert point_prism_distance(flown, s.obstacles).min() >= s.clearance - 1.0
    np.testing.assert_allclose(flown[-1], s.target, atol=4.0)
    assert seq >= 4


def test_a_mode_change_by_the_pilot_makes_it_stand_back(gcs_each, tmp_path):
    fly_each_flavour(_a_mode_change_by_the_pilot, tmp_path, gcs=gcs_each)


def _a_mode_change_by_the_pilot(flavour, gcs, tmp_path):
    scenario_file = tmp_path / "s.json"
    small_scenario(scenario_file)
    port = free_udp_port()
    # the pilot's mode: ArduPilot LOITER (5); PX4 Position (main mode 3)
    params, custom = ((1, 5, 0), 5) if flavour == "ardupilot" else ((1, 3, 0), 3 << 16)
    with running_mock("--link", f"udpout:127.0.0.1:{port}", "--link",
                      f"udpout:127.0.0.1:{gcs.port}", "--flavour", flavour, *MOCK_FLIGHT,
                      "--ready-after", "6"):
        fly = FlyProcess(fly_args(scenario_file, port, tmp_path), tmp_path / "log.jsonl")
        try:
            fly.event("reached", 40.0, where=lambda r: r["seq"] >= 1)  # in the air
            gcs.expect("HEARTBEAT")  # (a UDP ground station learns the vehicle's address)
            assert gcs.command(176, *params).result == 0
            assert fly.wait(10.0) == 4, fly.output
        finally:
            fly.close()
        # the pilot's mode stays: it did not fight back (two heartbeats after its exit)
        for _ in range(2):
            gcs.expect("HEARTBEAT", where=lambda m: m.get_srcSystem() == 1
                       and m.custom_mode == custom)
    assert "pilot took over" in fly.output


def test_another_ground_station_uploading_with_mavsdk_makes_it_stand_back(tmp_path):
    fly_each_flavour(_another_ground_station_uploading_with_mavsdk, tmp_path)


def _another_ground_station_uploading_with_mavsdk(flavour, tmp_path):
    from mavsdk import ComponentType, Configuration, ConnectionResult, Mavsdk
    from mavsdk.plugins.mission_raw import MissionItem, MissionRaw

    scenario_file = tmp_path / "s.json"
    small_scenario(scenario_file)
    port, sdk_port = free_udp_port(), free_udp_port()
    with running_mock("--link", f"udpout:127.0.0.1:{port}", "--link",
                      f"udpout:127.0.0.1:{sdk_port}", "--flavour", flavour, *MOCK_FLIGHT,
                      "--ready-after", "6"):
        fly = FlyProcess(fly_args(scenario_file, port, tmp_path), tmp_path / "log.jsonl")
        try:
            fly.event("reached", 40.0, where=lambda r: r["seq"] >= 1)  # in the air
            config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
            with Mavsdk(config) as sdk:
                assert sdk.add_any_connection(f"udpin://127.0.0.1:{sdk_port}") == \
                    ConnectionResult.SUCCESS
                system = sdk.first_autopilot(10.0)
                assert system is not None
                lat, lon = 473977420, 85455940
                items = [MissionItem(0, 6, 16, 1, 1, 0, 0, 0, 0, lat + 3000, lon, 30.0, 0),
                         MissionItem(1, 6, 16, 0, 1, 0, 0, 0, 0, lat + 3000, lon + 3000,
                                     30.0, 0)]
                if flavour == "ardupilot":  # home at seq 0
                    items = [MissionItem(0, 0, 16, 0, 1, 0, 0, 0, 0, lat, lon, 488.0, 0)] + [
                        MissionItem(it.seq + 1, *[getattr(it, f) for f in (
                            "frame", "command", "current", "autocontinue", "param1", "param2",
                            "param3", "param4", "x", "y", "z", "mission_type")])
                        for it in items]
                MissionRaw(system).upload_mission(items)
                assert fly.wait(15.0) == 4, fly.output
        finally:
            fly.close()
    assert "another ground station" in fly.output


def test_an_obstacle_it_cannot_avoid_commands_hold_and_exits_3(gcs_each, tmp_path):
    fly_each_flavour(_an_obstacle_it_cannot_avoid, tmp_path, gcs=gcs_each)


def _an_obstacle_it_cannot_avoid(flavour, gcs, tmp_path):
    scenario_file = tmp_path / "s.json"
    s = small_scenario(scenario_file)
    obstacles_file = tmp_path / "obstacles.json"
    port = free_udp_port()
    hold = 17 if flavour == "ardupilot" else (4 << 16) | (3 << 24)  # BRAKE; PX4 Hold
    with running_mock("--link", f"udpout:127.0.0.1:{port}", "--link",
                      f"udpout:127.0.0.1:{gcs.port}", "--flavour", flavour, *MOCK_FLIGHT,
                      "--ready-after", "6"):
        fly = FlyProcess(fly_args(scenario_file, port, tmp_path, "--obstacles-file",
                                  str(obstacles_file)), tmp_path / "log.jsonl")
        try:
            fly.event("reached", 40.0, where=lambda r: r["seq"] >= 2)
            x, y = s.target[:2]
            write_json_atomic(obstacles_file, {"obstacles": [{
                "id": "cap", "footprint": [[x - 40, y - 40], [x + 40, y - 40], [x + 40, y + 40],
                                           [x - 40, y + 40]], "base": 0, "top": 500}]})
            assert fly.wait(30.0) == 3, fly.output
        finally:
            fly.close()
        gcs.expect("HEARTBEAT", where=lambda m: m.get_srcSystem() == 1
                   and m.custom_mode == hold)
    assert "no path" in fly.output and "(hold)" in fly.output


def test_a_flight_at_speedup_1_arms_through_the_refusals(tmp_path):
    scenario_file = tmp_path / "s.json"
    # a short hop (32 m): what needs speedup 1 is arming through the refusals in real time; the
    # flights among obstacles are the other tests'
    s = small_scenario(scenario_file, n=3, seed=4, start=(10, 5, 10), target=(35, 25, 12),
                       area_m=80.0)
    port = free_udp_port()
    with running_mock("--link", f"udpout:127.0.0.1:{port}", "--flavour", "px4",
                      "--speed", "10", "--speedup", "1"):
        fly = FlyProcess(fly_args(scenario_file, port, tmp_path), tmp_path / "log.jsonl")
        try:
            assert fly.wait(90.0) == 0, fly.output
        finally:
            fly.close()
    refused = [r["text"] for r in fly.events("refused")]
    assert refused and "Preflight Fail" in refused[0], fly.output
    assert fly.events("arrived")
    np.testing.assert_allclose(fly.events("arrived")[0]["position"], s.target, atol=4.0)


DEMO_TEST = "test_blovl_demo_flies_through_wind_and_a_pop_up_and_writes_its_picture"
DEMO_TIMEOUT_S = 180.0


@pytest.fixture(scope="module", autouse=True)
def demo_run(request, _warm_kernels, tmp_path_factory):
    """The README's first command, ``blovl demo``, started when this module's first test
    begins (the kernels in the cache by then), so that it flies beside the other tests' flights:
    it is a process of its own and mostly waits for its vehicle. Its test, the module's last,
    waits for it and checks what it did. Not started when that test is not selected."""
    if not any(item.name == DEMO_TEST for item in request.session.items):
        yield None
        return
    folder = tmp_path_factory.mktemp("demo")
    stdout, stderr = folder / "stdout.txt", folder / "stderr.txt"
    with open(stdout, "w", encoding="utf-8") as out, open(stderr, "w", encoding="utf-8") as err:
        # at 15 m/s instead of the demo's 10 (the speedup stays 5), to keep the suite short
        proc = subprocess.Popen([sys.executable, "-m", "mavlink_bridge", "demo", "--workdir",
                                 str(folder / "work"), "--plot", str(folder / "demo.png"),
                                 "--speed", "15"], stdout=out, stderr=err, cwd=folder)
    started = time.monotonic()
    try:
        yield proc, started, folder
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_blovl_demo_flies_through_wind_and_a_pop_up_and_writes_its_picture(demo_run):
    """The README's first command (ArduPilot, wind, a pop-up halfway), checked against the
    track the mock flew. It ran beside this module's other tests (``demo_run``)."""
    proc, started, tmp_path = demo_run
    work = tmp_path / "work"
    returncode = proc.wait(timeout=max(0.0, DEMO_TIMEOUT_S - (time.monotonic() - started)))
    out = (tmp_path / "stdout.txt").read_text() + (tmp_path / "stderr.txt").read_text()
    assert returncode == 0, out
    assert "arrived at the target" in out and "pop-up obstacle" in out
    assert re.search(r"demo: replan \(blocked", out), out
    assert re.search(r"closest approach [\d.]+ m", out)
    png = (tmp_path / "demo.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 50_000
    scenario = planner.load_scenario(DEMO_MISSION)
    pop = json.loads((work / "obstacles.json").read_text())["obstacles"]
    obstacles = [*scenario.obstacles, *(Obstacle.from_dict(o) for o in pop)]
    flown = flown_track(work / "track.jsonl")
    assert point_prism_distance(flown, obstacles).min() >= scenario.clearance - 1.0
    np.testing.assert_allclose(flown[-1], scenario.target, atol=4.0)
