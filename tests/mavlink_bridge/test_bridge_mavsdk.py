"""MAVSDK as an independent implementation: its mission_raw_server receives our upload, and its
QGroundControl importer reads our .plan files as the missions we upload."""

from __future__ import annotations

import socket
import subprocess
import sys
import threading

import pytest
from mavsdk import ComponentType, Configuration, Mavsdk
from mavsdk.plugins.mission_raw import MissionRaw
from mavsdk.plugins.mission_raw_server import MissionRawServer

from mavlink_bridge.compare import mission_differences
from mavlink_bridge.files import MissionFile, write_plan
from mavlink_bridge.link import Identity, open_link, wait_for_autopilot
from mavlink_bridge.mission import MissionOptions, fence_items, rally_items, to_mission_items
from mavlink_bridge.protocol import MissionItem
from mavlink_bridge.session import Session
from mavlink_bridge.transfer import TransferConfig
from planner import Obstacle, Origin, Plan

pytestmark = pytest.mark.network

ORIGIN = Origin(lat_deg=47.397742, lon_deg=8.545594, alt_m=488.0)
WAYPOINTS = [[0, 0, 20], [150, 60, 35.5], [320, -45, 60.25], [500, 500, 80]]


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def as_ours(items) -> list[MissionItem]:
    return [MissionItem(seq=i.seq, frame=i.frame, command=i.command, current=i.current,
                        autocontinue=i.autocontinue, param1=i.param1, param2=i.param2,
                        param3=i.param3, param4=i.param4, x=i.x, y=i.y, z=i.z,
                        mission_type=i.mission_type) for i in items]


def test_mission_raw_server_receives_our_upload_intact():
    port = free_port()
    items = to_mission_items(Plan(waypoints=WAYPOINTS, planner="t", origin=ORIGIN),
                             options=MissionOptions(flavour="px4", speed_m_s=4.0, final="rtl"))
    received: list = []
    arrived = threading.Event()
    with Mavsdk(Configuration.create_with_component_type(ComponentType.AUTOPILOT)) as sdk:
        server = MissionRawServer(sdk.server_component())

        def on_mission(result, plan, _user):
            received.append((result, plan.mission_items))
            arrived.set()

        server.subscribe_incoming_mission(on_mission)
        with open_link(f"udpin:127.0.0.1:{port}", identity=Identity.gcs()) as link:
            sdk.add_any_connection(f"udpout://127.0.0.1:{port}")
            vehicle = wait_for_autopilot(link, timeout_s=10.0)
            # MAVSDK's server stores every item that arrives, even a repeat, so give it time.
            session = Session(link, vehicle, config=TransferConfig(min_timeout_s=0.3))
            report = session.upload_verified(items, flavour="px4", attempts=1)
            assert arrived.wait(5.0)
    assert report.retries == 0
    (result, got), = received
    assert int(result) == 1  # SUCCESS
    assert as_ours(got) == items


def import_with_mavsdk(plan_path, connect_url) -> object:
    cfg = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    with Mavsdk(cfg) as sdk:
        sdk.add_any_connection(connect_url)
        system = sdk.first_autopilot(10.0)
        assert system is not None, "no autopilot for MAVSDK"
        return MissionRaw(system).import_qgroundcontrol_mission(str(plan_path))


def sample(flavour):
    plan = Plan(waypoints=WAYPOINTS, planner="t", origin=ORIGIN)
    items = to_mission_items(plan, options=MissionOptions(flavour=flavour, final="land"))
    obstacles = [Obstacle(id=1, footprint=[[60, -40], [90, -40], [90, -10], [60, -10]],
                          base=0, top=40)]
    fence = fence_items(obstacles, ORIGIN).items
    rally = rally_items([[47.398, 8.546, 30.0]])
    home = (ORIGIN.lat_deg, ORIGIN.lon_deg, ORIGIN.alt_m)
    return items, MissionFile.from_items(items, flavour=flavour, fence=fence, rally=rally,
                                         home=home)


def test_mavsdk_imports_our_plan_as_an_ardupilot_mission(tmp_path):
    """Against the ArduPilot-flavoured mock, MAVSDK puts plannedHomePosition at seq 0."""
    items, mf = sample("ardupilot")
    write_plan(tmp_path / "m.plan", mf)
    port = free_port()
    mock = subprocess.Popen([sys.executable, "-m", "sitl_mock", "--link",
                             f"udpout:127.0.0.1:{port}", "--flavour", "ardupilot",
                             "--duration", "30"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        data = import_with_mavsdk(tmp_path / "m.plan", f"udpin://127.0.0.1:{port}")
    finally:
        mock.terminate()
        mock.wait(10)
    got = as_ours(data.mission_items)
    assert mission_differences(items, got, flavour="ardupilot") == []
    home = got[0]
    assert (home.x, home.y, home.z) == (items[0].x, items[0].y, items[0].z)
    assert [(i.command, i.x, i.y, i.param1) for i in as_ours(data.geofence_items)] == \
        [(i.command, i.x, i.y, i.param1) for i in mf.fence]
    assert [(i.x, i.y, i.z) for i in as_ours(data.rally_items)] == \
        [(i.x, i.y, i.z) for i in mf.rally]


def test_mavsdk_imports_our_plan_as_a_px4_mission(tmp_path):
    items, mf = sample("px4")
    write_plan(tmp_path / "m.plan", mf)
    port = free_port()
    with Mavsdk(Configuration.create_with_component_type(ComponentType.AUTOPILOT)) as vehicle:
        vehicle.server_component()
        vehicle.add_any_connection(f"udpout://127.0.0.1:{port}")
        data = import_with_mavsdk(tmp_path / "m.plan", f"udpin://127.0.0.1:{port}")
    assert as_ours(data.mission_items) == items
