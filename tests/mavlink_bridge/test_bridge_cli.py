"""``blovl upload / download / export / clear`` against ``python -m sitl_mock`` over loopback UDP.

The mock runs as a subprocess sending to a free port; the CLI listens there (``udpin``). What
ends up on the vehicle is read back independently with MAVSDK.
"""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pymap3d
import pytest
from mavsdk import ComponentType, Configuration, Mavsdk
from mavsdk.plugins.mission_raw import MissionRaw

from mavlink_bridge.cli import main
from mavlink_bridge.link import Codec
from mavlink_bridge.protocol import Cmd, Heartbeat, MavAutopilot, MavType, MissionCount
from mavlink_bridge.units import deg_to_e7
from planner import Origin, Plan, Scenario, save_plan, save_scenario

pytestmark = pytest.mark.network

ORIGIN = Origin(lat_deg=47.397742, lon_deg=8.545594, alt_m=488.0)


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Mock:
    def __init__(self, flavour: str, *extra: str) -> None:
        self.port = free_port()
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "sitl_mock", "--link", f"udpout:127.0.0.1:{self.port}",
             "--flavour", flavour, "--duration", "120", *extra],
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        self.url = f"udpin:127.0.0.1:{self.port}"
        self._lines: list[str] = []
        self._done = False
        self._changed = threading.Condition()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.proc.stderr is not None
        for line in self.proc.stderr:
            with self._changed:
                self._lines.append(line)
                self._changed.notify_all()
        with self._changed:
            self._done = True
            self._changed.notify_all()

    def wait_line(self, predicate, timeout_s: float, what: str) -> str:
        """The first line of the mock's stderr for which ``predicate`` holds (waits for it)."""
        def found():
            return next((line for line in self._lines if predicate(line)), None)

        with self._changed:
            self._changed.wait_for(lambda: self._done or found() is not None, timeout_s)
            line = found()
            if line is None:
                raise AssertionError(f"no {what} from the mock within {timeout_s} s:\n"
                                     + "".join(self._lines[-20:]))
            return line

    def stop(self) -> str:
        self.proc.terminate()
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self._reader.join(timeout=5)
        with self._changed:
            return "".join(self._lines)


@pytest.fixture(params=["ardupilot", "px4"])
def mock(request):
    m = Mock(request.param)
    m.flavour = request.param
    yield m
    m.stop()


def run_cli(capsys, *argv: str) -> tuple[int, str, str]:
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


def mavsdk_download(url: str) -> list:
    """The mission as MAVSDK reads it from the vehicle (an independent client)."""
    cfg = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    with Mavsdk(cfg) as sdk:
        sdk.add_any_connection(url.replace("udpin:", "udpin://"))
        system = sdk.first_autopilot(10.0)
        assert system is not None
        return MissionRaw(system).download_mission()


def scenario_file(tmp_path, *, obstacles=()):
    s = Scenario(start=[10.0, -20.0, 25.0], target=[640.0, 410.0, 70.0], obstacles=obstacles,
                 name="cli-test", origin=ORIGIN, min_alt=5.0)
    path = tmp_path / "scenario.json"
    save_scenario(s, path)
    return path


def test_upload_puts_every_planned_waypoint_on_the_vehicle_where_pymap3d_puts_it(
        tmp_path, capsys, mock):
    import planner

    path = scenario_file(tmp_path)
    plan = planner.plan(planner.load_scenario(path))
    rc, out, err = run_cli(capsys, "upload", str(path), "--connect", mock.url)
    assert rc == 0, err
    assert out.startswith("uploaded and verified") and mock.flavour in out
    items = mavsdk_download(mock.url)
    wps = [i for i in items if i.command == Cmd.NAV_WAYPOINT]
    if mock.flavour == "ardupilot":
        wps = wps[1:]  # the home slot
    assert len(wps) == len(plan.waypoints)
    for it, (e, n, u) in zip(wps, plan.waypoints):
        lat, lon, _ = pymap3d.enu2geodetic(e, n, u, ORIGIN.lat_deg, ORIGIN.lon_deg, ORIGIN.alt_m)
        assert (it.x, it.y) == (deg_to_e7(lat), deg_to_e7(lon))
        assert it.z == pytest.approx(u, abs=0.01)
        # GLOBAL_RELATIVE_ALT_INT as sent; ArduPilot keeps the frame's meaning, not its INT
        # encoding, and gives GLOBAL_RELATIVE_ALT back
        assert it.frame == {"ardupilot": 3, "px4": 6}[mock.flavour]


def test_upload_plan_with_fence_then_download(tmp_path, capsys, mock):
    from planner import Obstacle

    obstacles = (Obstacle(id=7, footprint=[[200, 300], [260, 300], [260, 360], [200, 360]],
                          base=0, top=60),)
    sc = scenario_file(tmp_path, obstacles=obstacles)
    plan = Plan(waypoints=[[10, -20, 25], [100, 0, 40], [640, 410, 70]], planner="hand",
                origin=ORIGIN)
    plan_path = tmp_path / "plan.json"
    save_plan(plan, plan_path)
    rc, out, err = run_cli(capsys, "upload", str(plan_path), "--connect", mock.url, "--fence",
                           "--obstacles", str(sc), "--inclusion-margin", "30", "--final", "rtl")
    assert rc == 0, err
    assert "8 fence items" in out  # the inclusion box and the obstacle, 4 vertices each
    out_path = tmp_path / "down.json"
    rc, out, err = run_cli(capsys, "download", "--connect", mock.url, "--out", str(out_path))
    assert rc == 0, err
    doc = json.loads(out_path.read_text())
    assert [i["command"] for i in doc["fence"]] == [5001] * 4 + [5002] * 4
    assert doc["mission"][-1]["command"] == Cmd.NAV_RETURN_TO_LAUNCH
    assert len(doc["waypoints_wgs84"]) == 3
    plan_out = tmp_path / "down.plan"
    rc, _, err = run_cli(capsys, "download", "--connect", mock.url, "--out", str(plan_out))
    assert rc == 0, err
    assert len(json.loads(plan_out.read_text())["geoFence"]["polygons"]) == 2
    rc, out, _ = run_cli(capsys, "clear", "--connect", mock.url, "--type", "fence")
    assert rc == 0 and "cleared the fence" in out


@pytest.mark.slow
@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
def test_upload_under_30_percent_loss_succeeds_within_its_retries(tmp_path, capsys, flavour):
    m = Mock(flavour, "--loss", "0.3", "--seed", "7")
    try:
        rc, out, err = run_cli(capsys, "upload", str(scenario_file(tmp_path)), "--connect",
                               m.url, "--wait", "20")
    finally:
        log = m.stop()
    assert rc == 0, err
    assert "retries" in out
    assert "dropped" in log  # the mock did lose messages


def test_a_vehicle_that_never_answers_times_out_after_its_wait(tmp_path, capsys):
    # The wait itself (that it ends once --wait seconds have passed on the link's clock) is
    # test_bridge_link's, on a fake clock; here: the flag is the wait, and the message says so.
    port = free_port()
    rc, _out, err = run_cli(capsys, "upload", str(scenario_file(tmp_path)), "--connect",
                           f"udpin:127.0.0.1:{port}", "--wait", "1")
    assert rc == 1
    assert f"no autopilot heartbeat on udpin:127.0.0.1:{port} within 1 s" in err, err
    assert "nothing was sent" in err
    assert err.count("\n") == 1  # one line


def test_a_vehicle_that_only_sends_heartbeats_gives_a_timeout_error(tmp_path, capsys):
    """--retries 2 --attempts 2: the count is sent 3 times per attempt, then it gives up."""
    port = free_port()
    vehicle = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    vehicle.bind(("127.0.0.1", 0))
    stop = threading.Event()

    def heartbeats():
        codec = Codec(1, 1)
        while True:
            vehicle.sendto(codec.encode(Heartbeat(type=MavType.QUADROTOR,
                                                  autopilot=MavAutopilot.ARDUPILOTMEGA)),
                           ("127.0.0.1", port))
            if stop.wait(0.2):  # the vehicle's heartbeat rate
                return

    th = threading.Thread(target=heartbeats, daemon=True)
    th.start()
    try:
        rc, _out, err = run_cli(capsys, "upload", str(scenario_file(tmp_path)), "--connect",
                               f"udpin:127.0.0.1:{port}", "--timeout", "0.2", "--retries", "2",
                               "--attempts", "2")
    finally:
        stop.set()
        th.join(2)
    # Everything the CLI sent is in the vehicle's socket by now (loopback delivers at once).
    vehicle.setblocking(False)
    heard = []
    codec = Codec(1, 1)
    try:
        while True:
            heard += [r.msg for r in codec.decode(vehicle.recv(65535))]
    except BlockingIOError:
        pass
    finally:
        vehicle.close()
    assert rc == 1
    counts = [m for m in heard if isinstance(m, MissionCount)]
    assert len(counts) == 2 * (1 + 2), [type(m).__name__ for m in heard]
    assert {m.count for m in counts} == {4}
    assert "mission upload of 4 items failed at count" in err and "no progress after 2 retries" in err
    assert "(attempt 2 of 2; attempt 1 failed at count)" in err
    assert "may be damaged" in err
    assert err.count("\n") == 1


def test_export_writes_every_format(tmp_path, capsys):
    path = scenario_file(tmp_path)
    for name in ("m.plan", "m.waypoints", "m.geojson", "m.json"):
        rc, out, err = run_cli(capsys, "export", str(path), "--to", str(tmp_path / name),
                               "--flavour", "px4")
        assert rc == 0, err
        assert (tmp_path / name).exists() and out.startswith("wrote")


@pytest.mark.parametrize("argv, code, match", [
    (["upload", "nope.json", "--connect", "udpin:127.0.0.1:1"], 2, "no such file"),
    (["upload", "{scenario}", "--connect", "bogus:1"], 2, "unknown kind 'bogus'"),
    (["upload", "{plan}", "--connect", "udpin:127.0.0.1:1"], 2, "cannot be checked"),
    (["upload", "{plan}", "--connect", "udpin:127.0.0.1:1", "--unverified"], 2,
     "no geographic origin"),
    (["upload", "{plan}", "--connect", "udpin:127.0.0.1:1", "--fence", "--unverified"], 2,
     "needs the obstacles"),
    (["export", "{scenario}", "--to", "x.kml"], 2, "'.kml'"),
    (["download", "--connect", "udpin:127.0.0.1:1", "--types", "waypoints"], 2, "'waypoints'"),
])
def test_bad_input_exits_2_before_sending(tmp_path, capsys, argv, code, match):
    sc = scenario_file(tmp_path)
    plan = tmp_path / "noorigin.json"
    save_plan(Plan(waypoints=[[0, 0, 10], [10, 0, 10]], planner="hand"), plan)
    argv = [a.format(scenario=sc, plan=plan) for a in argv]
    rc, _out, err = run_cli(capsys, *argv)
    assert rc == code and match in err and err.count("\n") == 1


def test_the_installed_entry_point(tmp_path):
    """``blovl`` as users run it: a subprocess, its exit code and its one line."""
    m = Mock("ardupilot")
    try:
        proc = subprocess.run([sys.executable, "-m", "mavlink_bridge", "upload",
                               str(scenario_file(tmp_path)), "--connect", m.url],
                              check=False, capture_output=True, text=True, timeout=60)
    finally:
        m.stop()
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.count("\n") == 1 and "verified" in proc.stdout


def test_upload_of_a_downloaded_plan_file_round_trips(tmp_path, capsys):
    m = Mock("ardupilot")
    try:
        rc, _, err = run_cli(capsys, "upload", str(scenario_file(tmp_path)), "--connect", m.url,
                             "--speed", "6")
        assert rc == 0, err
        first = tmp_path / "first.plan"
        assert run_cli(capsys, "download", "--connect", m.url, "--out", str(first))[0] == 0
        rc, _, err = run_cli(capsys, "upload", str(first), "--connect", m.url)
        assert rc == 0, err
        second = tmp_path / "second.waypoints"
        assert run_cli(capsys, "download", "--connect", m.url, "--out", str(second))[0] == 0
    finally:
        m.stop()
    a = json.loads(first.read_text())["mission"]["items"]
    lines = second.read_text().splitlines()[2:]  # header, home
    assert len(lines) == len(a)
    for item, line in zip(a, lines):
        f = line.split("\t")
        assert int(f[3]) == item["command"]
        assert np.isclose(float(f[8]), item["params"][4]) and np.isclose(float(f[9]),
                                                                          item["params"][5])


def test_upload_of_a_scenario_with_obstacles_uses_the_planner(tmp_path, capsys):
    import planner
    from planner import Obstacle

    walls = (Obstacle(id=1, footprint=[[200, -100], [240, -100], [240, 300], [200, 300]],
                      base=0, top=120),
             Obstacle(id=2, footprint=[[400, 100], [440, 100], [440, 500], [400, 500]],
                      base=0, top=120))
    path = scenario_file(tmp_path, obstacles=walls)
    plan = planner.plan(planner.load_scenario(path))
    assert len(plan.waypoints) > 2  # it had to go around
    m = Mock("ardupilot")
    try:
        rc, _out, err = run_cli(capsys, "upload", str(path), "--connect", m.url, "--fence")
        assert rc == 0, err
        items = mavsdk_download(m.url)
    finally:
        m.stop()
    wps = [i for i in items if i.command == Cmd.NAV_WAYPOINT][1:]
    expected = plan.waypoints_wgs84()
    assert [(i.x, i.y) for i in wps] == [(deg_to_e7(a), deg_to_e7(b)) for a, b, _ in expected]


def test_signed_link(tmp_path, capsys):
    key = "a1" * 32
    m = Mock("px4", "--signing-key", key)
    try:
        rc, out, err = run_cli(capsys, "upload", str(scenario_file(tmp_path)), "--connect", m.url,
                               "--signing-key", key)
        assert rc == 0 and "verified" in out, err
        # Unsigned, the vehicle ignores us: the upload times out and says so.
        rc, _out, err = run_cli(capsys, "upload", str(scenario_file(tmp_path)), "--connect", m.url,
                               "--timeout", "0.2", "--retries", "1", "--attempts", "1")
        assert rc == 1 and "failed at count" in err
        assert "keeps its previous mission" in err
    finally:
        m.stop()


def test_no_heartbeat_says_what_was_heard_instead(tmp_path, capsys):
    """A wrong --target-system, a signing-key mismatch and an empty port each get a message
    that says what to fix."""
    sc = str(scenario_file(tmp_path))
    m = Mock("ardupilot", "--signing-key", "b2" * 32)
    try:
        rc, _, err = run_cli(capsys, "clear", "--connect", m.url, "--wait", "1.5",
                             "--signing-key", "b2" * 32, "--target-system", "7")
        assert rc == 1 and "heard the autopilot(s) 1/1, not system 7" in err
        rc, _, err = run_cli(capsys, "clear", "--connect", m.url, "--wait", "1.5",
                             "--signing-key", "c3" * 32)
        assert rc == 1 and "wrong or missing MAVLink 2 signature" in err
    finally:
        m.stop()
    rc, _, err = run_cli(capsys, "upload", sc, "--connect", f"udpin:127.0.0.1:{free_port()}",
                         "--wait", "0.5")
    assert rc == 1 and "nothing arrived at all" in err


#: ``python -m mavlink_bridge`` with SIGINT's default Python handler, whatever the parent had.
_WITH_SIGINT = ("import runpy, signal, sys; signal.signal(signal.SIGINT, "
                "signal.default_int_handler); sys.argv[0] = 'blovl'; "
                "runpy.run_module('mavlink_bridge', run_name='__main__', alter_sys=True)")


def test_ctrl_c_during_an_upload_says_what_the_vehicle_now_holds(tmp_path):
    """SIGINT in the middle of an upload to ArduPilot (which replaces its mission item by
    item): exit 130, one line, and the sentence on the vehicle's mission."""
    import signal

    # every datagram 0.2 s late (an item every 0.4 s), and each mission message it handles in
    # its debug log
    m = Mock("ardupilot", "--delay-ms", "200", "-vv")
    try:
        # the demo's 150 obstacles: thirteen mission items (an empty scenario has four, and
        # after the third item only the last one and the read-back were left, too short for
        # the signal to land in on a busy machine)
        mission = Path(__file__).resolve().parents[2] / "missions" / "demo-150-origin.json"
        # (SIGINT raising KeyboardInterrupt as it does at a terminal: a shell that starts the
        # tests in the background has them ignore it, and a child inherits that)
        proc = subprocess.Popen([sys.executable, "-c", _WITH_SIGINT, "upload",
                                 str(mission), "--connect", m.url, "--wait", "10"],
                                stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
        try:
            # the vehicle has replaced its first items: the upload is under way, with more
            # than ten items (four seconds) to go
            m.wait_line(lambda line: "MISSION_ITEM_INT seq 2 from" in line, 30.0,
                        "third mission item")
            proc.send_signal(signal.SIGINT)
            _out, err = proc.communicate(timeout=15)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.communicate()
    finally:
        m.stop()
    assert proc.returncode == 130, err
    assert "Traceback" not in err and err.count("\n") == 1
    assert err.startswith("blovl: interrupted") and "may be damaged" in err


def test_ctrl_c_while_planning_ends_with_one_line(tmp_path, monkeypatch, capsys):
    """The interrupt raised inside the planner, where its first progress report runs (as a
    SIGINT then would), not a signal timed to land while it plans."""
    import planner
    import planner.generate
    from mavlink_bridge.cli import entry

    city = tmp_path / "city.json"
    planner.save_scenario(planner.generate.random_scenario(n=40, seed=1, kind="city"), city)
    real_plan = planner.plan
    reports = []

    def ctrl_c(progress):
        reports.append(progress)
        raise KeyboardInterrupt

    def plan_until_interrupted(scenario, config=None, **kw):
        return real_plan(scenario, config, **{**kw, "progress": ctrl_c})

    monkeypatch.setattr(planner, "plan", plan_until_interrupted)
    assert entry.main(["plan", str(city), "--planner", "vg2d"], exit_now=False) == 130
    assert [r.planner for r in reports] == ["vg2d"]  # it was planning, and stopped there
    out, err = capsys.readouterr()
    assert err == "blovl: interrupted\n" and "wrote" not in out


def test_a_ctrl_c_while_the_modules_load_is_one_line(monkeypatch, capsys):
    import mavlink_bridge.cli.app as cli_module
    from mavlink_bridge.cli import entry

    def interrupted(*_a, **_k):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli_module, "main", interrupted)
    assert entry.main(["plan", "x.json"], exit_now=False) == 130
    assert capsys.readouterr().err == "blovl: interrupted\n"
