"""MAVSDK (the ``mavsdk`` package, libcmavsdk) as an independent client of the running mock.

MAVSDK listens (``udpin://127.0.0.1:PORT``) and the mock sends to it
(``python -m sitl_mock --link udpout:127.0.0.1:PORT``), as a companion would run them.
Every wait is for a MAVLink-driven event (connection, result, callback) with a timeout.

What MAVSDK needs, found here: with the ArduPilot flavour MAVSDK gets no position until it asks
(``Telemetry.set_rate_position``), as with real ArduPilot; MissionRaw uploads and downloads
ArduPilot missions with home at seq 0 as they are, so nothing needs PX4 conventions.
"""

from __future__ import annotations

import contextlib
import math
import threading
import time

import pytest

from sitl_mock.geo import LocalFrame

from .procs import free_udp_port, running_mock

pytestmark = pytest.mark.network

from mavsdk import ComponentType, Configuration, ConnectionResult, Mavsdk
from mavsdk.plugins.action import Action, ActionError
from mavsdk.plugins.mission_raw import MissionItem, MissionRaw, MissionRawError
from mavsdk.plugins.telemetry import Telemetry

HOME = (47.397742, 8.545594, 488.0)
FRAME = LocalFrame(*HOME)
CONNECT_S = 10.0


@contextlib.contextmanager
def connected(flavour: str, *extra: str):
    """The mock on a free port and a MAVSDK ground station connected to it."""
    port = free_udp_port()
    with running_mock("--link", f"udpout:127.0.0.1:{port}", "--flavour", flavour,
                      "--speedup", "10", "--speed", "10", *extra) as mock:
        config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
        with Mavsdk(config) as sdk:
            assert sdk.add_any_connection(f"udpin://127.0.0.1:{port}") == ConnectionResult.SUCCESS
            system = sdk.first_autopilot(CONNECT_S)
            assert system is not None, f"MAVSDK saw no autopilot:\n{mock.stderr}"
            yield system, mock


def raw(seq, frame, command, lat, lon, z, *, mission_type=0, current=0, param1=0.0):
    return MissionItem(seq, frame, command, current, 1, param1, 0.0, 0.0, 0.0,
                       round(lat * 1e7), round(lon * 1e7), z, mission_type)


def mission_items(flavour: str, legs) -> list:
    items = []
    if flavour == "ardupilot":
        items.append(raw(0, 0, 16, *HOME))
    items.append(raw(len(items), 6, 22, HOME[0], HOME[1], 10.0, current=1))
    for e, n, up in legs:
        items.append(raw(len(items), 6, 16, *FRAME.to_geodetic(e, n), up))
    return items


def fence_items() -> list:
    corners = [(20, 20), (40, 20), (40, 40), (20, 40)]
    return [raw(i, 0, 5002, *FRAME.to_geodetic(e, n), 0.0, mission_type=1, current=int(i == 0),
                param1=4.0) for i, (e, n) in enumerate(corners)]


def rally_items() -> list:
    return [raw(i, 6, 5100, *FRAME.to_geodetic(e, n), 20.0, mission_type=2, current=int(i == 0))
            for i, (e, n) in enumerate([(-30, 0), (0, -30)])]


def same(sent, back, *, ardupilot_home: bool) -> None:
    assert len(back) == len(sent)
    for a, b in zip(sent, back):
        assert (b.seq, b.mission_type) == (a.seq, a.mission_type)
        if ardupilot_home and b.seq == 0 and b.mission_type == 0:
            assert (b.frame, b.x, b.y, b.z) == (0, 473977420, 85455940, 488.0)
            continue
        assert (b.command, b.x, b.y, b.param1) == (a.command, a.x, a.y, a.param1)
        assert b.z == pytest.approx(a.z, abs=0.005)
        # ArduPilot keeps the frame's meaning, not its INT encoding: 6 comes back as 3.
        assert b.frame == ({6: 3, 5: 0}.get(a.frame, a.frame) if ardupilot_home else a.frame)


def wait_event(subscribe, done, timeout_s: float, what: str):
    """Subscribe a callback; wait until ``done(value)``; the values seen."""
    seen: list = []
    event = threading.Event()

    def callback(value, _user_data=None):
        seen.append(value)
        if done(value):
            event.set()

    subscribe(callback)
    assert event.wait(timeout_s), f"timed out waiting for {what}; last {seen[-1:]}"
    return seen


def subscribe_value(subscribe, get, done):
    """Subscribe a callback for ``done(value)``, then look at ``get()`` once (a value that came
    before the subscription); the event that is set once a value is done, and the values."""
    seen: list = []
    event = threading.Event()

    def callback(value, _user_data=None):
        seen.append(value)
        if done(value):
            event.set()

    subscribe(callback)
    callback(get())
    return event, seen


def arm_when_ready(action: Action, timeout_s: float = 15.0) -> list:
    """Arm, asking again after each refusal; the refusals."""
    refusals = []
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        try:
            action.arm()
            return refusals
        except ActionError as exc:
            refusals.append(exc.result)
    raise AssertionError(f"never armed; refusals {refusals}")


# --------------------------------------------------------------------------- tests


@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
def test_mavsdk_connects_and_recognises_the_autopilot(flavour):
    with connected(flavour) as (system, _mock):
        assert system.is_connected() and system.has_autopilot()
        assert system.autopilot_type().name == flavour.upper()
        assert system.get_system_id() == 1


@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
def test_mavsdk_mission_fence_and_rally_upload_and_download(flavour):
    with connected(flavour) as (system, _mock):
        mr = MissionRaw(system)
        mission = mission_items(flavour, [(0, 40, 12), (40, 40, 15)])
        mr.upload_mission(mission)
        same(mission, mr.download_mission(), ardupilot_home=flavour == "ardupilot")
        fence = fence_items()
        mr.upload_geofence(fence)
        same(fence, mr.download_geofence(), ardupilot_home=flavour == "ardupilot")
        rally = rally_items()
        mr.upload_rally_points(rally)
        same(rally, mr.download_rallypoints(), ardupilot_home=flavour == "ardupilot")
        # The mission is still there: each type is stored separately.
        assert len(mr.download_mission()) == len(mission)


# ArduPilot gets its fix after its own 20 s (2 s here); PX4 has it at once, to save the wait.
@pytest.mark.parametrize("flavour, ready", [("ardupilot", []), ("px4", ["--ready-after", "0"])],
                         ids=["ardupilot", "px4"])
def test_mavsdk_position_telemetry(flavour, ready):
    with connected(flavour, *ready) as (system, _mock):
        telemetry = Telemetry(system)
        # MAVSDK asks for HOME_POSITION once it has AUTOPILOT_VERSION, and again every 2 s
        # while it is refused (before the fix): follow its answers from now on.
        home_known, homes = subscribe_value(telemetry.subscribe_home, telemetry.home,
                                            lambda h: not math.isnan(h.latitude_deg))
        if flavour == "ardupilot":
            telemetry.set_rate_position(5.0)  # ArduPilot streams nothing until asked
        # Latitude and longitude read 0 until the GPS fix, then the position.
        seen = wait_event(telemetry.subscribe_position, lambda p: p.latitude_deg != 0.0, 10.0,
                          "a position with the GPS fix")
        assert all(p.latitude_deg == p.longitude_deg == 0.0 for p in seen[:-1])
        pos = seen[-1]
        assert (pos.latitude_deg, pos.longitude_deg) == pytest.approx(HOME[:2], abs=1e-7)
        assert pos.absolute_altitude_m == pytest.approx(488.0, abs=0.01)
        assert home_known.wait(10.0), f"timed out waiting for the home position; {homes[-1:]}"
        home = next(h for h in homes if not math.isnan(h.latitude_deg))
        assert (home.latitude_deg, home.longitude_deg) == pytest.approx(HOME[:2], abs=1e-7)


# PX4's own 5 s (0.5 s here); ArduPilot's shortened to 10 s (1 s): either is refused at first.
@pytest.mark.parametrize("flavour, ready", [("ardupilot", ["--ready-after", "10"]), ("px4", [])],
                         ids=["ardupilot", "px4"])
def test_mavsdk_arms_starts_the_mission_and_sees_it_to_the_last_item(flavour, ready):
    with connected(flavour, *ready) as (system, _mock):
        mr, action, telemetry = MissionRaw(system), Action(system), Telemetry(system)
        legs = [(0, 60, 15), (60, 60, 20), (60, 0, 15)]
        mission = mission_items(flavour, legs)
        mr.upload_mission(mission)
        refusals = arm_when_ready(action)
        assert refusals, "the first arm right after start should be refused (not ready)"
        assert all(r.name == "FAILED" for r in refusals)  # MAV_RESULT_FAILED, as ArduPilot
        if flavour == "ardupilot":
            telemetry.set_rate_position(10.0)
        mr.start_mission()
        progress = wait_event(mr.subscribe_mission_progress,
                              lambda p: p.current == p.total == len(mission), 30.0,
                              "progress to the last item")
        currents = [p.current for p in progress]
        assert currents == sorted(currents)  # it only went forward
        pos = wait_event(telemetry.subscribe_position, lambda p: True, 5.0, "a position")[-1]
        e, n = FRAME.to_local(pos.latitude_deg, pos.longitude_deg)
        assert math.dist((e, n, pos.relative_altitude_m), legs[-1]) <= 2.5
        assert telemetry.armed()


@pytest.mark.slow
@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_mavsdk_upload_gets_through_20_percent_loss(flavour):
    """``--loss 0.2`` drops a fifth of all datagrams, both ways.

    The mock re-requests what is lost, so MAVSDK's items get through; but MAVSDK cannot
    recover from a lost final MISSION_ACK (it never re-sends the last item; its own lossy
    test never drops the ACK), nor, against ArduPilot's 1 s re-requests,
    from an item lost twice (it gives up after 5 half-second timeouts, counting its own).
    So a failed attempt is followed by another, as a ground station user or a companion
    would, and the test asks for success within a few attempts, with the download verifying.
    """
    attempts = {"px4": 5, "ardupilot": 8}[flavour]
    with connected(flavour, "--loss", "0.2", "--seed", "5") as (system, mock):
        mr = MissionRaw(system)
        mission = mission_items(flavour, [(0, 40, 12), (40, 40, 15)])
        failures = []
        for _ in range(attempts):
            try:
                mr.upload_mission(mission)
                break
            except MissionRawError as exc:
                failures.append(exc.result.name)
        else:
            raise AssertionError(f"no upload in {attempts} attempts: {failures}")
        for _ in range(3):
            try:
                back = mr.download_mission()
                break
            except MissionRawError as exc:
                failures.append(f"download {exc.result.name}")
        else:
            raise AssertionError(f"no download in 3 attempts: {failures}")
        print(f"{flavour}: failed attempts before success: {failures}")
        same(mission, back, ardupilot_home=flavour == "ardupilot")
        mock.stop()
        assert "faults in: dropped" in mock.stderr
        dropped_in = int(mock.stderr.split("faults in: dropped ")[1].split(",")[0])
        assert dropped_in > 0
