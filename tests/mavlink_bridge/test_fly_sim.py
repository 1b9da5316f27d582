"""The whole daemon (Director + the fly loop + Session) against the mock vehicle in memory,
on a fake clock: every trigger, stand-back, link loss, restart, safe action and final action,
for both autopilots' mission layouts, with faulty links. Nothing sleeps; a flight takes a
second or two of CPU.

The vehicle is ``sitl_mock.autopilot.Autopilot``, the one ``python -m sitl_mock`` runs; what it
flew comes from its own physics steps (``on_step``), not from the daemon's telemetry.
"""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest

import planner
import planner.generate
from mavlink_bridge.director import Director, Exit, FlyConfig, Phase, Upload
from mavlink_bridge.fly import Console, run_flight
from mavlink_bridge.mission import MissionOptions, to_mission_items
from mavlink_bridge.modes import set_mode_params
from mavlink_bridge.obstacle_file import ObstacleFile
from mavlink_bridge.protocol import Cmd, CommandLong, MavType
from mavlink_bridge.replan import World
from mavlink_bridge.session import Session
from planner import Obstacle, Origin
from planner.geodesy import wgs84_to_enu
from planner.scenario import point_prism_distance
from sitl_mock.autopilot import Autopilot, VehicleConfig
from tests.mavlink_bridge.flight_sim import Faults, SimLink, VehicleNet, vehicle_of

ORIGIN = Origin(lat_deg=47.397742, lon_deg=8.545594, alt_m=488.0)
HOME = (ORIGIN.lat_deg, ORIGIN.lon_deg, ORIGIN.alt_m)
FLAVOURS = ["ardupilot", "px4"]
SCENARIO = planner.generate.random_scenario(
    n=40, seed=2, area_m=500.0, start=(20, 15, 20), target=(450, 430, 60), origin=ORIGIN,
    name="sim-40")


class Flight:
    """One mock vehicle, the daemon's link to it, a director; ``run`` flies until exit."""

    def fresh_link(self) -> None:
        """Connect now (a daemon started later hears only what the vehicle says from now)."""
        self.link.close()
        self.link = SimLink(self.net)
        self.session = Session(self.link, self.vehicle)

    def __init__(self, flavour="ardupilot", *, scenario=SCENARIO, faults=None,
                 wind=(0.0, 0.0), resume=None, obstacle_file=None, net=None, ap=None,
                 **config) -> None:
        self.flavour = flavour
        self.scenario = scenario
        self.samples = []
        if ap is None:
            ap = Autopilot(VehicleConfig(flavour=flavour, home=HOME, speedup=5.0,
                                         speed_m_s=10.0, wind_m_s=wind, seed=3),
                           on_step=self.samples.append)
        self.ap = ap
        self.net = net or VehicleNet(ap, faults=faults or Faults(), seed=11)
        self.link = SimLink(self.net)
        self.vehicle = vehicle_of(ap)
        self.session = Session(self.link, self.vehicle)
        config.setdefault("arm", True)
        config.setdefault("mission", MissionOptions(acceptance_radius_m=3.0))
        self.director = Director(FlyConfig(**config), World(scenario), flavour=flavour,
                                 resume=resume)
        self.obstacle_file = obstacle_file
        self.uploads: list[tuple[float, tuple]] = []
        self.lines: list[str] = []

    def run(self, on_tick=None, *, limit_s=400.0) -> int:
        d = self.director
        original = d.complete

        def complete(action, outcome, now_s):
            if isinstance(action, Upload) and outcome.mission_ok:
                self.uploads.append((now_s, action.mission))
            original(action, outcome, now_s)

        d.complete = complete

        def tick(director, now_s):
            if now_s > limit_s:
                raise AssertionError(f"no exit within {limit_s} fake seconds: "
                                     f"{director.status(now_s)}")
            if on_tick is not None:
                on_tick(director, now_s)

        console = Console(live=False)
        console.event = lambda ev: self.lines.append(ev.text)
        return run_flight(d, self.link, self.vehicle, self.session, console=console,
                          obstacle_file=self.obstacle_file, on_tick=tick)

    def flown_enu(self) -> np.ndarray:
        """What the vehicle flew, in the scenario's frame, from takeoff on."""
        air = [s for s in self.samples if not s.landed]
        if not air:
            return np.zeros((0, 3))
        lla = np.array([[s.latitude_deg, s.longitude_deg, s.altitude_m - ORIGIN.alt_m]
                        for s in air])
        return wgs84_to_enu(lla, ORIGIN)

    def closest(self, obstacles) -> float:
        return float(point_prism_distance(self.flown_enu(), obstacles).min())

    def said(self, words: str) -> bool:
        return any(words in line for line in self.lines)


def halfway(d: Director) -> bool:
    return (d.phase is Phase.FOLLOWING and d.paths and len(d.track) > 2
            and planner.path_length(np.array(d.track)) > 0.5 * d.paths[0].length_m)


def box(oid, centre, half, top):
    x, y = centre
    return {"id": oid, "footprint": [[x - half, y - half], [x + half, y - half],
                                     [x + half, y + half], [x - half, y + half]],
            "base": 0, "top": top}


def ahead_on_path(d: Director, metres: float) -> np.ndarray:
    """The point of the path in force ``metres`` ahead of the vehicle."""
    from mavlink_bridge.cli.demo import popup_obstacle

    ob = popup_obstacle(d.path.waypoints, d.vs.position_enu, ahead_m=metres,
                        clearance=d.world.clearance, target=d.world.target, size_m=2.0)
    assert ob is not None
    return np.array(ob.polygon.centroid.coords[0])


# -- whole flights ------------------------------------------------------------------------

@pytest.fixture(scope="module")
def plain_flight():
    """``plain_flight(flavour)``: a Flight with the defaults and no trigger, and its exit code;
    flown once per flavour for every test that looks at it (the fake clock and the seeds make
    it the same flight each time). Those tests only read it."""
    flown: dict[str, tuple[Flight, int]] = {}

    def get(flavour: str) -> tuple[Flight, int]:
        if flavour not in flown:
            f = Flight(flavour)
            flown[flavour] = (f, f.run())
        return flown[flavour]

    return get


@pytest.mark.parametrize("flavour", FLAVOURS)
def test_a_whole_flight_arrives_and_keeps_clear(flavour, plain_flight):
    f, code = plain_flight(flavour)
    assert code == Exit.ARRIVED
    d = f.director
    assert d.exit[1] == "arrived at the target"
    flown = f.flown_enu()
    np.testing.assert_allclose(flown[-1], SCENARIO.target, atol=3.0)
    assert f.closest(SCENARIO.obstacles) >= SCENARIO.clearance - 1.0
    # one upload, laid out for the autopilot: ArduPilot's home slot, then the takeoff
    assert len(f.uploads) == 1
    first = f.uploads[0][1]
    takeoff = 1 if flavour == "ardupilot" else 0
    assert first[takeoff].command == Cmd.NAV_TAKEOFF
    assert f.said("armed") and f.said("mission started")


@pytest.mark.parametrize("flavour", FLAVOURS)
def test_a_lossy_link_with_duplicates_and_reordering_still_arrives(flavour):
    f = Flight(flavour, faults=Faults(loss=0.1, duplicate=0.05, reorder=0.05))
    assert f.run() == Exit.ARRIVED
    assert f.closest(SCENARIO.obstacles) >= SCENARIO.clearance - 1.0


@pytest.mark.parametrize("flavour", FLAVOURS)
def test_with_wind_it_still_arrives_clear_of_the_obstacles(flavour):
    f = Flight(flavour, wind=(4.0, -3.0), max_deviation_m=4.0)
    assert f.run() == Exit.ARRIVED
    assert f.closest(SCENARIO.obstacles) >= SCENARIO.clearance - 1.0


def test_without_arm_it_waits_for_the_pilot_then_follows():
    f = Flight("ardupilot", arm=False)
    gcs = SimLink(f.net, ids=(255, 190), mav_type=MavType.GCS)
    started = []

    pilot_session = Session(gcs, f.vehicle)

    def pilot(d, now_s):
        if d.phase is Phase.WAITING and not started and f.ap.ready:
            started.append(now_s)
            for cmd, params in ((Cmd.DO_SET_MODE, set_mode_params("ardupilot", "GUIDED")),
                                (Cmd.COMPONENT_ARM_DISARM, (1,) + (0,) * 6),
                                (Cmd.DO_SET_MODE, set_mode_params("ardupilot", "AUTO")),
                                (Cmd.MISSION_START, (0,) * 7)):
                assert pilot_session.command(cmd, params) == 0

    assert f.run(pilot) == Exit.ARRIVED
    assert started and f.said("waiting for the pilot") and f.said("the pilot started")
    sent = [m for m in f.link.sent if isinstance(m, CommandLong)]
    assert not any(m.command == Cmd.COMPONENT_ARM_DISARM for m in sent)  # it never armed


# -- replanning -----------------------------------------------------------------------------

@pytest.mark.parametrize("flavour", FLAVOURS)
def test_a_pop_up_on_the_path_makes_it_replan_and_the_track_keeps_clear(flavour, tmp_path):
    path = tmp_path / "obstacles.json"
    popped = {}

    def drop(d, now_s):
        if not popped and halfway(d):
            centre = ahead_on_path(d, 80.0)
            popped["ob"] = box("p", centre[:2], 15.0, 200.0)
            popped["at"] = d.vs.position_enu.copy()
            popped["seq"] = d.vs.mission_seq
            popped["mission"] = d.mission.items
            path.write_text(json.dumps({"obstacles": [popped["ob"]]}))

    f = Flight(flavour, obstacle_file=ObstacleFile(path, SCENARIO))
    assert f.run(drop) == Exit.ARRIVED
    d = f.director
    assert popped and d.replans and d.replans[0].reason == "blocked"
    assert "file:p" in d.replans[0].detail
    pop = Obstacle.from_dict(popped["ob"])
    assert f.closest([*SCENARIO.obstacles, pop]) >= SCENARIO.clearance - 1.0
    new = f.uploads[1][1]
    if flavour == "ardupilot":
        # the flown prefix kept; the new path from the current index on
        cut = d.replans[0].mission.first_new
        assert cut == popped["seq"] and list(new[:cut]) == [
            it.replace(current=0) for it in popped["mission"][:cut]]
    else:
        assert new[0].command == Cmd.NAV_WAYPOINT  # only what is left: no takeoff at 0
    # it never turned back: after the replan it never came back near where it was
    flown = f.flown_enu()
    k = int(np.argmin(np.linalg.norm(flown - popped["at"], axis=1)))
    later = np.linalg.norm(flown[k + 50:, :2] - popped["at"][:2], axis=1)
    assert later.min() > 5.0


def clear_point(near, scenario=SCENARIO, margin=15.0):
    """A point near ``near`` at least ``margin`` from every obstacle."""
    rng = np.random.default_rng(0)
    for _ in range(1000):
        p = np.array(near, dtype=float) + np.r_[rng.uniform(-40, 40, 2), 0.0]
        if point_prism_distance(p[None], scenario.obstacles).min() >= margin:
            return p.tolist()
    raise AssertionError("no clear point")


def test_a_new_target_in_the_file_is_flown_to(tmp_path):
    path = tmp_path / "obstacles.json"
    new_target = clear_point([300.0, 120.0, 45.0])

    def move(d, now_s):
        if halfway(d) and not path.exists():
            path.write_text(json.dumps({"target": new_target}))

    f = Flight("px4", obstacle_file=ObstacleFile(path, SCENARIO))
    assert f.run(move) == Exit.ARRIVED
    assert f.director.replans[0].reason == "obstacles"
    np.testing.assert_allclose(f.flown_enu()[-1], new_target, atol=3.0)


def test_drifting_off_the_path_triggers_a_replan_no_more_often_than_the_interval():
    f = Flight("ardupilot", wind=(6.0, 0.0), max_deviation_m=1.0, replan_interval_s=2.0)
    assert f.run() == Exit.ARRIVED
    d = f.director
    drift = [r for r in d.replans if r.reason == "deviation"]
    assert drift
    for prev, cur in itertools.pairwise(d.replans):
        if cur.reason == "deviation":  # only a blocked path may come sooner
            assert cur.decided_s - prev.decided_s >= 2.0 - 1e-9
    assert f.closest(SCENARIO.obstacles) >= SCENARIO.clearance - 1.0


def test_an_obstacle_it_cannot_avoid_commands_hold_and_exits_3(tmp_path):
    path = tmp_path / "obstacles.json"

    def cap(d, now_s):
        if halfway(d) and not path.exists():
            path.write_text(json.dumps({"obstacles": [box("cap", SCENARIO.target[:2], 40.0,
                                                          500.0)]}))

    f = Flight("ardupilot", obstacle_file=ObstacleFile(path, SCENARIO))
    assert f.run(cap) == Exit.NO_PATH
    assert f.ap.mode.name in ("BRAKE", "LOITER")
    assert "commanded BRAKE" in f.director.exit[1]


def test_on_no_path_rtl_flies_a_verified_path_home_and_lands(tmp_path):
    path = tmp_path / "obstacles.json"

    def cap(d, now_s):
        if halfway(d) and not path.exists():
            path.write_text(json.dumps({"obstacles": [box("cap", SCENARIO.target[:2], 40.0,
                                                          500.0)]}))

    f = Flight("px4", obstacle_file=ObstacleFile(path, SCENARIO), on_no_path="rtl")
    assert f.run(cap) == Exit.NO_PATH
    assert "landed at home" in f.director.exit[1]
    assert f.ap.body.landed and not f.ap.armed
    home_enu = wgs84_to_enu([[*HOME[:2], 0.0]], ORIGIN)[0]
    np.testing.assert_allclose(f.flown_enu()[-1][:2], home_enu[:2], atol=3.0)
    pop = Obstacle.from_dict(box("cap", SCENARIO.target[:2], 40.0, 500.0))
    assert f.closest([*SCENARIO.obstacles, pop]) >= SCENARIO.clearance - 1.0
    assert f.ap.mode.name == "AUTO_MISSION"  # a mission home, not the autopilot's own RTL


# -- finals ------------------------------------------------------------------------------------

@pytest.mark.parametrize("flavour", FLAVOURS)
def test_final_land_lands_at_the_target(flavour):
    f = Flight(flavour, final="land")
    assert f.run() == Exit.ARRIVED
    assert "landed" in f.director.exit[1]
    assert f.ap.body.landed
    np.testing.assert_allclose(f.flown_enu()[-1][:2], SCENARIO.target[:2], atol=3.0)


def test_final_rtl_flies_a_planned_path_home():
    f = Flight("ardupilot", final="rtl")
    assert f.run() == Exit.ARRIVED
    assert f.said("returning home") and f.ap.body.landed
    assert f.closest(SCENARIO.obstacles) >= SCENARIO.clearance - 1.0


# -- standing back --------------------------------------------------------------------------

@pytest.mark.parametrize("flavour", FLAVOURS)
def test_a_mode_change_by_the_pilot_makes_it_stand_back(flavour):
    f = Flight(flavour)
    gcs = SimLink(f.net, ids=(255, 190), mav_type=MavType.GCS)
    hold = "LOITER" if flavour == "ardupilot" else "AUTO_LOITER"
    sent = []

    def pilot(d, now_s):
        if halfway(d) and not sent:
            sent.append(now_s)
            gcs.send(CommandLong(target_system=1, target_component=1, command=Cmd.DO_SET_MODE,
                                 params=set_mode_params(flavour, hold)))

    assert f.run(pilot) == Exit.STOOD_BACK
    assert "pilot took over" in f.director.exit[1] and hold in f.director.exit[1]
    assert f.net.now_s - sent[0] < 2.5                 # at once (heartbeats are 1 Hz)
    assert f.ap.mode.name == hold                      # it did not fight back
    commands = [m for m in f.link.sent if isinstance(m, CommandLong)
                and m.command == Cmd.DO_SET_MODE]
    assert all(set_mode_params(flavour, hold) != m.params for m in commands)


@pytest.mark.parametrize("flavour", FLAVOURS)
def test_another_ground_station_uploading_a_mission_makes_it_stand_back(flavour):
    f = Flight(flavour)
    gcs = SimLink(f.net, ids=(255, 190), mav_type=MavType.GCS)
    done = []

    def other(d, now_s):
        if halfway(d) and not done:
            plan = planner.Plan(waypoints=[[100, 100, 40], [200, 50, 40], [300, 300, 50]],
                                planner="other", origin=ORIGIN)
            items = to_mission_items(plan, options=MissionOptions(flavour=flavour,
                                                                  takeoff=False))
            Session(gcs, f.vehicle).upload_verified(items)
            done.append(f.net.now_s)

    assert f.run(other) == Exit.STOOD_BACK
    assert "another ground station" in f.director.exit[1]
    assert f.net.now_s - done[0] < 5.0


def test_arm_never_arms_a_vehicle_that_is_already_armed():
    f = Flight("ardupilot")
    gcs = SimLink(f.net, ids=(255, 190), mav_type=MavType.GCS)
    f.net.run_for(f.ap.ready_after_s / f.ap.config.speedup + 0.5)  # ready to arm
    pilot = Session(gcs, f.vehicle)
    assert pilot.command(Cmd.DO_SET_MODE, set_mode_params("ardupilot", "GUIDED")) == 0
    assert pilot.command(Cmd.COMPONENT_ARM_DISARM, (1,) + (0,) * 6) == 0
    assert f.ap.armed
    f.fresh_link()
    assert f.run() == Exit.STOOD_BACK
    assert "already armed" in f.director.exit[1]
    assert not any(isinstance(m, CommandLong) and m.command == Cmd.COMPONENT_ARM_DISARM
                   for m in f.link.sent)
    assert not f.uploads


# -- the link ---------------------------------------------------------------------------------

@pytest.mark.parametrize("flavour", FLAVOURS)
def test_a_few_seconds_of_link_loss_are_survived(flavour):
    f = Flight(flavour)
    cut = []

    def radio(d, now_s):
        if halfway(d) and not cut:
            cut.append(now_s)
            f.net.blackout(now_s, 3.0)

    assert f.run(radio) == Exit.ARRIVED
    assert f.said("no telemetry for") and f.said("telemetry back")


def test_link_lost_past_the_timeout_exits_5_and_the_vehicle_flies_on():
    f = Flight("ardupilot", link_timeout_s=3.0)

    def radio(d, now_s):
        if halfway(d):
            f.net.blackout(now_s, 1000.0)

    assert f.run(radio) == Exit.LINK_LOST
    mission_before = f.ap.server.stored(0)
    f.net.run_for(60.0)  # no daemon: the autopilot flies its verified mission to the end
    assert f.ap.server.stored(0) == mission_before
    np.testing.assert_allclose(f.flown_enu()[-1], SCENARIO.target, atol=3.0)


# -- restarts ---------------------------------------------------------------------------------

class Crash(Exception):
    """The daemon's process dies (its state file stays)."""

@pytest.mark.parametrize("flavour", FLAVOURS)
def test_a_restart_mid_flight_carries_on_without_restarting_the_mission(flavour):
    first = Flight(flavour)

    def crash(d, now_s):
        if halfway(d):
            raise Crash

    with pytest.raises(Crash):
        first.director.events.clear()
        run_flight(first.director, first.link, first.vehicle, first.session,
                   console=Console(live=False), on_tick=crash)
    state = json.loads(json.dumps(first.director.snapshot()))
    first.link.close()
    seq_at_crash = first.ap.server.current_seq
    second = Flight(flavour, net=first.net, ap=first.ap, resume=state)
    second.samples = first.samples
    assert second.run() == Exit.ARRIVED
    assert second.said("carrying on")
    assert not second.uploads          # the vehicle's mission is ours: nothing sent again
    assert not any(isinstance(m, CommandLong) and m.command in (Cmd.COMPONENT_ARM_DISARM,
                                                                Cmd.MISSION_START)
                   for m in second.link.sent)
    assert first.ap.server.current_seq >= seq_at_crash


def test_a_restart_never_adopts_a_mission_that_is_not_its_own():
    first = Flight("ardupilot")

    def crash(d, now_s):
        if halfway(d):
            raise Crash

    with pytest.raises(Crash):
        run_flight(first.director, first.link, first.vehicle, first.session,
                   console=Console(live=False), on_tick=crash)
    state = json.loads(json.dumps(first.director.snapshot()))
    state["mission"]["items"][3]["x"] += 1000  # not what the vehicle holds
    first.link.close()
    second = Flight("ardupilot", net=first.net, ap=first.ap, resume=state)
    assert second.run() == Exit.STOOD_BACK
    assert "not the one this daemon uploaded" in second.director.exit[1]
    assert not second.uploads


def test_a_restart_on_the_ground_after_a_started_flight_does_not_arm():
    f = Flight("ardupilot", resume={"flight_started": True, "finished": False,
                                    "mission": None})
    assert f.run() == Exit.STOOD_BACK
    assert "not arming" in f.director.exit[1]
    assert not f.ap.armed and not f.uploads


# -- checks before the flight ---------------------------------------------------------------

def test_home_far_from_the_start_is_refused_naming_the_distance():
    from planner.geodesy import enu_to_wgs84

    far = enu_to_wgs84([[120.0, 40.0, 0.0]], ORIGIN)[0]
    ap = Autopilot(VehicleConfig(flavour="px4", home=(far[0], far[1], ORIGIN.alt_m),
                                 speedup=5.0))
    f = Flight("px4", ap=ap)
    assert f.run() == Exit.BAD_INPUT
    assert "m from the scenario's start" in f.director.exit[1]
    assert "--home-distance 50" in f.director.exit[1]
    assert not f.uploads


def test_home_altitude_off_the_origins_is_refused():
    ap = Autopilot(VehicleConfig(flavour="ardupilot", home=(*HOME[:2], HOME[2] + 12.0),
                                 speedup=5.0))
    f = Flight("ardupilot", ap=ap)
    assert f.run() == Exit.BAD_INPUT
    assert "+12.0 m" in f.director.exit[1]


def test_arming_refused_at_first_is_asked_again_saying_why(plain_flight):
    f, code = plain_flight("ardupilot")
    assert code == Exit.ARRIVED
    refusals = [line for line in f.lines if line.startswith("arming refused")]
    # the mock refuses arming for its first seconds, as ArduPilot does (MAVLINK.md)
    assert refusals and ("PreArm" in refusals[0] or "Arm" in refusals[0])


# -- more triggers and failures -----------------------------------------------------------------

def test_a_pop_up_around_the_vehicle_is_left_by_the_shortest_way_first(tmp_path):
    path = tmp_path / "obstacles.json"
    where = {}

    def engulf(d, now_s):
        if halfway(d) and not where:
            p = d.vs.position_enu
            where["p"] = p.copy()
            # a no-fly volume appears with the vehicle 3 m inside its west face
            x0 = p[0] - 3.0
            path.write_text(json.dumps({"obstacles": [{
                "id": "nfz", "footprint": [[x0, p[1] - 30], [x0 + 60, p[1] - 30],
                                           [x0 + 60, p[1] + 30], [x0, p[1] + 30]],
                "base": 0, "top": 400}]}))

    f = Flight("ardupilot", obstacle_file=ObstacleFile(path, SCENARIO))
    assert f.run(engulf) == Exit.ARRIVED
    assert f.said("out of it by the shortest way first")
    first = f.director.replans[0]
    assert not first.path.checked[0] and first.path.checked[1:].all()


def test_on_no_path_land_lands_where_the_ground_below_is_free(tmp_path):
    from mavlink_bridge.replan import land_is_clear

    path = tmp_path / "obstacles.json"

    def cap(d, now_s):
        # when the vehicle is over open ground (over a roof it holds instead: next test)
        if halfway(d) and not path.exists() and land_is_clear(d.world, d.vs.position_enu)[0]:
            path.write_text(json.dumps({"obstacles": [box("cap", SCENARIO.target[:2], 40.0,
                                                          500.0)]}))

    f = Flight("ardupilot", obstacle_file=ObstacleFile(path, SCENARIO), on_no_path="land")
    assert f.run(cap) == Exit.NO_PATH
    assert "commanded LAND" in f.director.exit[1]
    assert f.ap.mode.name == "LAND"


def test_on_no_path_land_over_a_roof_holds_instead(tmp_path):
    from mavlink_bridge.replan import land_is_clear

    path = tmp_path / "obstacles.json"

    def cap(d, now_s):
        p, v = d.vs.position_enu, d.vs.velocity_enu
        # over a roof now and still in half a second (when the file has been read)
        if d.phase is Phase.FOLLOWING and p is not None and not path.exists() \
                and not land_is_clear(d.world, p)[0] and not land_is_clear(d.world, p + v)[0]:
            path.write_text(json.dumps({"obstacles": [box("cap", SCENARIO.target[:2], 40.0,
                                                          500.0)]}))

    f = Flight("ardupilot", obstacle_file=ObstacleFile(path, SCENARIO), on_no_path="land")
    assert f.run(cap) == Exit.NO_PATH
    assert path.exists(), "the path never crossed a roof in this scenario"
    assert "the ground below is not free" in f.director.exit[1]
    assert f.ap.mode.name in ("BRAKE", "LOITER")


def test_an_in_flight_upload_that_fails_twice_commands_hold(tmp_path):
    path = tmp_path / "obstacles.json"
    popped = []

    def drop(d, now_s):
        if halfway(d) and not popped:
            popped.append(1)
            # from now on the vehicle's item requests are lost (telemetry still comes)
            f.net.drop_out = lambda m: m.get_type() in ("MISSION_REQUEST", "MISSION_REQUEST_INT")
            centre = ahead_on_path(d, 80.0)
            path.write_text(json.dumps({"obstacles": [box("p", centre[:2], 15.0, 200.0)]}))

    f = Flight("ardupilot", obstacle_file=ObstacleFile(path, SCENARIO))
    assert f.run(drop) == Exit.FAILED
    assert "failed twice" in f.director.exit[1] and "commanded BRAKE" in f.director.exit[1]
    assert f.said("upload failed")


def test_a_stop_during_an_upload_lets_it_finish_verified(tmp_path):
    """SIGTERM while a replanned mission goes up: the upload ends verified, then it exits;
    the vehicle holds exactly that mission, never a truncated one."""
    from mavlink_bridge.fly import StopFlag

    path = tmp_path / "obstacles.json"
    stop = StopFlag()
    f = Flight("ardupilot", obstacle_file=ObstacleFile(path, SCENARIO))
    d = f.director
    observe = d.observe

    def observe_and_signal(msg, now_s):
        if isinstance(d._pending, Upload) and d._pending.purpose != "initial":
            stop.reason = "SIGTERM"  # what the signal handler does
        observe(msg, now_s)

    d.observe = observe_and_signal

    def drop(dd, now_s):
        if halfway(dd) and not path.exists():
            centre = ahead_on_path(dd, 80.0)
            path.write_text(json.dumps({"obstacles": [box("p", centre[:2], 15.0, 200.0)]}))

    code = run_flight(d, f.link, f.vehicle, f.session, console=Console(live=False),
                      obstacle_file=f.obstacle_file, stop=stop, on_tick=drop)
    assert code == Exit.TERMINATED
    assert "flies on with its verified mission" in d.exit[1]
    assert len(d.replans) == 1  # the upload the signal came in finished, verified
    held = f.ap.server.stored(0)
    assert len(held) == len(d.mission.items)
    assert [(it.x, it.y, it.command) for it in held[1:]] == [
        (it.x, it.y, it.command) for it in d.mission.items[1:]]


def test_another_ground_station_uploading_a_mission_of_the_same_length_is_noticed():
    f = Flight("ardupilot")
    gcs = SimLink(f.net, ids=(255, 190), mav_type=MavType.GCS)
    done = []

    def other(d, now_s):
        if halfway(d) and not done:
            items = [it.replace(z=it.z + 7.0) if it.command == Cmd.NAV_WAYPOINT and it.seq > 0
                     else it for it in d.mission.items]  # the same count, other altitudes
            Session(gcs, f.vehicle).upload_verified(items)
            done.append(f.net.now_s)

    assert f.run(other) == Exit.STOOD_BACK
    assert "another ground station" in f.director.exit[1]


@pytest.mark.parametrize("flavour", FLAVOURS)
def test_the_fence_never_holds_an_obstacle_the_path_flies_over(flavour, tmp_path):
    """With --fence, every fence on the vehicle (checked after each upload) leaves out the
    obstacles the rest of the path crosses in top view, pop-up and replans included."""
    import shapely

    path = tmp_path / "obstacles.json"

    def drop(d, now_s):
        if halfway(d) and not path.exists():
            centre = ahead_on_path(d, 80.0)
            path.write_text(json.dumps({"obstacles": [box("p", centre[:2], 15.0, 60.0)]}))

    f = Flight(flavour, obstacle_file=ObstacleFile(path, SCENARIO), fence=True)
    checks = []
    original = f.director.complete

    def complete(action, outcome, now_s):
        original(action, outcome, now_s)
        if isinstance(action, Upload) and outcome.ok:
            d = f.director
            fence = f.ap.server.items(1)
            polys, k = [], 0
            while k < len(fence):
                n = int(fence[k].param1)
                ring = np.array([[it.latitude_deg, it.longitude_deg, 0.0]
                                 for it in fence[k:k + n]])
                polys.append(shapely.Polygon(wgs84_to_enu(ring, ORIGIN)[:, :2]))
                k += n
            rest = np.concatenate([d.vs.position_enu[None], d.path.waypoints])
            line = shapely.LineString(rest[:, :2])
            checks.append((len(polys), sum(line.intersects(pg) for pg in polys)))

    f.director.complete = complete
    assert f.run(drop) == Exit.ARRIVED
    assert checks and all(crossed == 0 for _, crossed in checks)
    assert all(n > 0 for n, _ in checks)


# -- a planner bug in flight: the path is not sent, the vehicle holds, exit 70 -----------------

@pytest.mark.parametrize("flavour", FLAVOURS)
def test_a_replan_that_fails_its_verification_is_not_sent_holds_and_exits_70(flavour, tmp_path,
                                                                               monkeypatch):
    import mavlink_bridge.director as director_mod
    from planner.errors import VerificationError

    path = tmp_path / "obstacles.json"
    bug = "segment 3 passes 0.4 m from obstacle p (clearance 5 m)"

    def broken(*args, **kwargs):
        raise VerificationError(bug)

    def drop(d, now_s):
        if not path.exists() and halfway(d):
            monkeypatch.setattr(director_mod, "path_from", broken)
            path.write_text(json.dumps({"obstacles": [box("p", ahead_on_path(d, 80.0)[:2],
                                                          15.0, 200.0)]}))

    f = Flight(flavour, obstacle_file=ObstacleFile(path, SCENARIO))
    assert f.run(drop) == Exit.PLANNER_BUG == 70
    assert len(f.uploads) == 1  # the initial mission only: nothing of the failed replan
    assert f.ap.mode.behaviour.name == "HOLD", f.ap.mode  # BRAKE/LOITER, AUTO_LOITER
    why = f.director.exit[1]
    assert "planner bug" in why and bug in why and "report" in why
    assert f.said("planner bug")


@pytest.mark.parametrize("error, code, said", [
    ("verification", Exit.PLANNER_BUG, "nothing was uploaded"),  # a planner bug
    ("home climb", Exit.BAD_INPUT, "cannot take off at home"),    # the input: no bug
])
def test_a_first_path_that_fails_its_verification_exits_before_any_upload(error, code, said,
                                                                           monkeypatch):
    import mavlink_bridge.director as director_mod
    from mavlink_bridge.replan import HomeClimbError
    from planner.errors import VerificationError

    kind = VerificationError if error == "verification" else HomeClimbError
    why = "waypoint 2 at 3.00 m is below min_alt 5 m"

    def failed(*args, **kwargs):
        raise kind(why)

    monkeypatch.setattr(director_mod, "initial_path", failed)
    f = Flight("px4")
    assert f.run() == code
    assert f.uploads == [] and not f.ap.armed
    assert why in f.director.exit[1] and said in f.director.exit[1]
