"""The Director on its own: messages handed to it, its actions answered by hand, a clock that
is only numbers. No socket, no mock vehicle, no loop."""

from __future__ import annotations

import numpy as np
import pytest

from mavlink_bridge.director import (
    Command,
    Director,
    Download,
    Exit,
    FlyConfig,
    Phase,
    Upload,
    UploadOutcome,
)
from mavlink_bridge.modes import set_mode_params
from mavlink_bridge.protocol import (
    Cmd,
    ExtendedSysState,
    GlobalPositionInt,
    Heartbeat,
    HomePosition,
    MissionCurrent,
    StatusText,
)
from mavlink_bridge.replan import World
from planner import Obstacle, Origin, Scenario
from planner.geodesy import enu_to_wgs84

ORIGIN = Origin(lat_deg=47.397742, lon_deg=8.545594, alt_m=488.0)
SCENARIO = Scenario(start=[5.0, 5.0, 20.0], target=[200.0, 0.0, 30.0], min_alt=5.0,
                    clearance=5.0, origin=ORIGIN,
                    obstacles=(Obstacle(id="wall", footprint=[[90, -40], [110, -40], [110, 40],
                                                              [90, 40]], base=0, top=200),))
AUTOPILOT = {"ardupilot": 3, "px4": 12}
MODES = {("ardupilot", "STABILIZE"): 0, ("ardupilot", "GUIDED"): 4, ("ardupilot", "AUTO"): 3,
         ("ardupilot", "LOITER"): 5, ("px4", "AUTO_LOITER"): (4 << 16) | (3 << 24),
         ("px4", "AUTO_MISSION"): (4 << 16) | (4 << 24), ("px4", "POSCTL"): 3 << 16}


class Script:
    """A director and the vehicle's side of the conversation, written by hand."""

    def __init__(self, flavour: str = "ardupilot", **config) -> None:
        config.setdefault("arm", True)
        self.flavour = flavour
        self.d = Director(FlyConfig(**config), World(SCENARIO), flavour=flavour)
        self.t = 0.0
        self.mode = "STABILIZE" if flavour == "ardupilot" else "AUTO_LOITER"
        self.armed = False
        self.total = 0

    def send(self, *msgs, dt: float = 0.05) -> None:
        self.t += dt
        for m in msgs:
            self.d.observe(m, self.t)

    def heartbeat(self, mode: str | None = None, armed: bool | None = None, dt: float = 0.05):
        self.mode = mode or self.mode
        self.armed = self.armed if armed is None else armed
        self.send(Heartbeat(type=2, autopilot=AUTOPILOT[self.flavour],
                            base_mode=1 | (128 if self.armed else 0),
                            custom_mode=MODES[(self.flavour, self.mode)]), dt=dt)

    def position(self, enu, dt: float = 0.05) -> None:
        lat, lon, up = enu_to_wgs84([enu], ORIGIN)[0]
        self.send(GlobalPositionInt(time_boot_ms=int(self.t * 1000), lat=round(lat * 1e7),
                                    lon=round(lon * 1e7), alt=round((ORIGIN.alt_m + up) * 1000),
                                    relative_alt=round(up * 1000), vx=0, vy=0, vz=0), dt=dt)

    def status(self, seq=0, state=2):
        self.send(MissionCurrent(seq=seq, total=self.total, mission_state=state))

    def ready(self) -> None:
        """Heartbeat, a fix on the ground at the origin, home, MISSION_CURRENT."""
        self.heartbeat()
        self.position([0.0, 0.0, 0.0])
        self.send(HomePosition(latitude=round(ORIGIN.lat_deg * 1e7),
                               longitude=round(ORIGIN.lon_deg * 1e7), altitude=488_000),
                  ExtendedSysState(landed_state=1))
        self.status()

    def act(self):
        return self.d.next_action(self.t)

    def answer(self, action, outcome) -> None:
        self.d.complete(action, outcome, self.t)

    def skip_streams(self):
        """Answer the telemetry requests; the first other action."""
        while True:
            a = self.act()
            if isinstance(a, Command) and (a.purpose.startswith("stream")
                                           or a.purpose == "home position"):
                self.answer(a, 0)
                continue
            return a

    def fly(self) -> Upload:
        """Up to FOLLOWING: the first upload and the start sequence, each accepted."""
        self.ready()
        up = self.skip_streams()
        assert isinstance(up, Upload) and up.purpose == "initial"
        self.total = len(up.mission) - (1 if self.flavour == "ardupilot" else 0)
        self.answer(up, UploadOutcome(ok=True, mission_ok=True, elapsed_s=0.05))
        steps = []
        while self.d.phase is Phase.STARTING:
            a = self.act()
            if a is None:
                self.heartbeat()
                continue
            steps.append(a.purpose)
            self.answer(a, 0)
            if a.purpose == "arm":
                self.armed = True
        self.mission = up.mission
        self.steps = steps
        return up


@pytest.mark.parametrize("flavour, steps", [
    ("ardupilot", ["mode GUIDED", "arm", "mode AUTO", "mission start"]),
    ("px4", ["arm", "mission start"]),
])
def test_it_uploads_then_starts_the_flight_the_way_each_autopilot_expects(flavour, steps):
    s = Script(flavour)
    up = s.fly()
    assert s.steps == steps
    assert s.d.phase is Phase.FOLLOWING and s.d.flight_started
    first = up.mission[1 if flavour == "ardupilot" else 0]
    assert first.command == Cmd.NAV_TAKEOFF and first.current == 1


def test_arming_refused_is_asked_again_a_second_later_with_the_vehicles_reason():
    s = Script("px4")
    s.ready()
    up = s.skip_streams()
    s.answer(up, UploadOutcome(ok=True, mission_ok=True, elapsed_s=0.05))
    arm = s.act()
    assert arm.purpose == "arm"
    s.answer(arm, 4)  # MAV_RESULT_FAILED, and the reason just after
    s.send(StatusText(severity=2, text="Preflight Fail: heading estimate not stable"))
    assert s.act() is None            # not at once
    s.t += 1.0
    again = s.act()
    assert again.purpose == "arm"
    assert any("Preflight Fail" in e.text for e in s.d.events if e.kind == "refused")


def test_a_heartbeat_sent_before_its_mode_change_is_not_the_pilot_taking_over():
    s = Script("ardupilot")
    s.fly()
    s.heartbeat("STABILIZE", armed=False, dt=0.01)  # on its way before the vehicle changed mode
    s.position([0.0, 0.0, 1.0])
    assert s.act() is None and s.d.exit is None
    s.heartbeat("AUTO", armed=True, dt=1.0)
    s.position([0.0, 0.0, 5.0])
    s.act()
    assert s.d.exit is None
    s.heartbeat("LOITER", dt=1.0)   # the pilot's switch
    assert s.act() is None
    assert s.d.exit[0] == Exit.STOOD_BACK and "LOITER" in s.d.exit[1]


def test_a_mission_count_it_did_not_upload_is_checked_by_a_download():
    s = Script("ardupilot")
    up = s.fly()
    s.heartbeat("AUTO", armed=True, dt=2.0)
    s.position([0.0, 0.0, 10.0])
    s.status(seq=1, state=3)
    assert s.act() is None            # its own mission: nothing to check
    s.total += 3
    s.status(seq=1, state=3)          # someone else's upload
    audit = s.act()
    assert isinstance(audit, Download) and audit.purpose == "audit"
    s.answer(audit, list(up.mission))  # the same after all (a lost message, say)
    assert s.d.exit is None
    s.t += 2.0
    s.status(seq=1, state=3)
    audit = s.act()
    other = [it.replace(z=it.z + 10) for it in up.mission]
    s.answer(audit, other)
    assert s.d.exit[0] == Exit.STOOD_BACK and "another ground station" in s.d.exit[1]


def test_the_link_silent_past_the_timeout_exits_5():
    s = Script("ardupilot", link_timeout_s=3.0)
    s.fly()
    s.heartbeat("AUTO", armed=True, dt=1.0)
    s.position([0.0, 0.0, 10.0])
    s.t += 2.0
    assert s.act() is None and s.d.exit is None
    assert any("no telemetry" in e.text for e in s.d.events)
    s.t += 1.5
    assert s.act() is None
    assert s.d.exit[0] == Exit.LINK_LOST and "flies on" in s.d.exit[1]


def test_a_stop_before_anything_was_sent_exits_at_once():
    s = Script("ardupilot")
    s.ready()
    s.d.request_stop("SIGTERM")
    assert s.act() is None
    assert s.d.exit == (Exit.TERMINATED, "stopped by SIGTERM; nothing was started")


def test_a_stop_after_an_upload_that_may_have_damaged_the_mission_holds_first():
    s = Script("ardupilot")
    s.fly()
    s.heartbeat("AUTO", armed=True, dt=1.0)
    s.position([0.0, 0.0, 20.0])
    s.d._pending_extras = False
    # a replan's upload failed half way (ArduPilot writes item by item), then SIGTERM
    s.d._last_upload_damaged = True
    s.d.request_stop("SIGTERM")
    hold = s.act()
    assert isinstance(hold, Command) and hold.params[:2] == set_mode_params("ardupilot",
                                                                            "BRAKE")[:2]
    s.answer(hold, 0)
    assert s.d.exit[0] == Exit.TERMINATED and "commanded BRAKE" in s.d.exit[1]


def test_a_position_off_the_path_waits_for_the_interval_but_a_blocked_leg_does_not():
    s = Script("ardupilot", max_deviation_m=5.0, replan_interval_s=1.0)
    s.fly()
    s.heartbeat("AUTO", armed=True, dt=1.0)
    s.status(seq=3, state=3)           # past the takeoff
    path = s.d.path.waypoints
    leg = path[2] + 0.5 * (path[3] - path[2])
    s.position(leg + [0.0, 12.0, 0.0])  # 12 m off: a replan
    first = s.act()
    assert isinstance(first, Upload) and first.purpose == "deviation"
    s.answer(first, UploadOutcome(ok=True, mission_ok=True, elapsed_s=0.02))
    seq = s.d.mission.first_new
    s.status(seq=seq, state=3)          # it flies the first new item
    start = s.d.path.waypoints[0]
    s.position(start + [0.0, 15.0, 0.0], dt=0.1)  # off again at once
    assert s.act() is None              # within the interval: it waits
    # from the far side of the wall, the leg to that item runs through it: at once
    q = s.d.mission.points[s.d.mission.next_point_seq(seq)]
    centre = np.array([100.0, 0.0, q[2]])
    s.position(2 * centre - q, dt=0.1)
    blocked = s.act()
    assert isinstance(blocked, Upload) and blocked.purpose == "blocked"
    assert s.t - s.d.replans[-1].decided_s < 1.0   # sooner than the interval


@pytest.mark.parametrize("setting, value", [("on_no_path", "panic"), ("final", "crash")])
def test_an_unknown_fly_setting_is_an_input_error_naming_it(setting, value):
    from mavlink_bridge.errors import BridgeInputError, FlyConfigError

    with pytest.raises(FlyConfigError, match=rf"{setting}: '{value}' is not one of") as caught:
        FlyConfig(**{setting: value})
    assert isinstance(caught.value, BridgeInputError)
