"""The companion's decisions in flight, as a state machine with no socket and no clock.

:class:`Director` is driven by a thin loop (:mod:`mavlink_bridge.fly`)::

    d.observe(msg, now_s)              # every message from the autopilot
    d.set_extras(extras, now_s, ...)   # the obstacle file changed (valid content)
    action = d.next_action(now_s)      # what to do now, or None
    d.complete(action, outcome, now_s) # what came of it
    d.events, d.exit                   # what to tell the user; the exit code once done

Actions are :class:`Command` (a COMMAND_LONG; outcome its MAV_RESULT or None), :class:`Upload`
(fence before, mission, fence after, each verified by download; outcome an
:class:`UploadOutcome`), :class:`SetCurrent` (outcome True or an exception) and
:class:`Download` (outcome the items or an exception). One action runs at a time; telemetry
keeps arriving through ``observe`` while it runs.

Phases: TELEMETRY (streams asked for, waiting for the fix and home) -> RESUMING (a restart:
is the vehicle's mission ours?) or PREFLIGHT (home checked, the first path planned and
uploaded) -> STARTING (``arm``: ArduPilot GUIDED, arm, AUTO, MISSION_START; PX4 arm,
MISSION_START; arming asked again while refused) or WAITING (for the pilot) -> FOLLOWING
(triggers, replans, arrival) -> FINAL (the final action) -> DONE.

Replanning in FOLLOWING, from where the vehicle will be when the upload lands (its position
plus its velocity times the measured latency), never with a path verification rejects:

1. the leg from the vehicle to its next waypoint, or the rest of the path, no longer keeps the
   clearance (a pop-up, a drift towards a building): at once, whatever the interval;
2. the obstacle file changed (obstacles or target);
3. the vehicle is further than ``max_deviation_m`` from the path;

2 and 3 wait ``replan_interval_s`` after the last replan. No path: the safe action
(``on_no_path``), exit 3. Stand back (exit 4) at once when the mode leaves the mission mode
without us, the vehicle is disarmed by someone else, or the vehicle's mission is not ours
(MISSION_CURRENT.total changing without an upload of ours, or a verifying download when in
doubt). Link silent past ``link_timeout_s``: exit 5 (the vehicle flies on). Exit codes are
in :class:`Exit`.
"""

from __future__ import annotations

import enum
import logging
import math
import re
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from planner import NoPathError, PlannerConfig
from planner.errors import VerificationError

from .compare import mission_differences
from .errors import REPORT_TO, FlyConfigError, MissionBuildError
from .flight_mission import FlightMission, build_initial, build_replan
from .mission import FenceOptions, ItemBuilder, MissionOptions, fence_items
from .modes import GUIDED_MODE, HOLD_MODES, LAND_MODE, MISSION_MODE, set_mode_params
from .protocol import Cmd, MavResult, Message, MissionItem, MissionState, MsgId, mav_result_name
from .replan import (
    DEFAULT_MARGIN_M,
    Extras,
    FlightPath,
    HomeClimbError,
    World,
    deviation_m,
    first_blocked,
    initial_path,
    land_is_clear,
    path_from,
    path_home,
)
from .telemetry import VehicleState

__all__ = [
    "Command",
    "Director",
    "Download",
    "Event",
    "Exit",
    "FlyConfig",
    "Phase",
    "SetCurrent",
    "Upload",
    "UploadOutcome",
]

log = logging.getLogger(__name__)

#: Replans for a blocked path come at most this often (a block that a new path cannot clear
#: must not become an upload storm).
_BLOCKED_SPACING_S = 0.3
#: What the autopilots say when a mission arrives (ArduPilot "Flight plan received", "Auto
#: mission changed").
_MISSION_TEXT = re.compile(r"flight plan received|mission (changed|received|uploaded)",
                           re.IGNORECASE)
#: How long after the position fix to wait for HOME_POSITION before taking the vehicle's place
#: on the ground as home.
_HOME_WAIT_S = 1.0
#: A heartbeat received this long after a mode change of ours shows the mode for certain.
_MODE_SETTLE_S = 0.5

SAFE_ACTIONS = ("hold", "rtl", "land")
FINAL_ACTIONS = ("none", "land", "rtl")


def _bug_message(exc: VerificationError, done: str) -> str:
    return (f"planner bug: a planned path failed its own verification ({exc}); {done}. Please "
            f"report it to {REPORT_TO} with the scenario, the obstacle file and the log")


class Exit(enum.IntEnum):
    """Exit codes of ``blovl fly`` (the systemd unit restarts only on 1 and 5)."""

    ARRIVED = 0
    FAILED = 1
    BAD_INPUT = 2
    NO_PATH = 3
    STOOD_BACK = 4
    LINK_LOST = 5
    PLANNER_BUG = 70
    INTERRUPTED = 130
    TERMINATED = 143


class Phase(enum.Enum):
    TELEMETRY = "waiting for telemetry"
    RESUMING = "checking the vehicle's mission"
    PREFLIGHT = "planning and uploading"
    STARTING = "starting the flight"
    WAITING = "waiting for the pilot"
    FOLLOWING = "following"
    FINAL = "final action"
    DONE = "done"


@dataclass(frozen=True, kw_only=True)
class FlyConfig:
    """What ``blovl fly`` was asked to do (all validated by the CLI)."""

    arm: bool = False
    max_deviation_m: float = 10.0
    replan_interval_s: float = 1.0
    link_timeout_s: float = 5.0
    on_no_path: str = "hold"
    final: str = "none"
    acceptance_radius_m: float = 3.0
    acceptance_alt_m: float = 2.0
    home_alt_tolerance_m: float = 5.0
    home_distance_m: float = 50.0
    fence: bool = False
    inclusion_margin_m: float | None = None
    mission: MissionOptions = field(default_factory=MissionOptions)
    planner: PlannerConfig = field(default_factory=PlannerConfig)
    margin_m: float = DEFAULT_MARGIN_M
    fix_timeout_s: float = 120.0
    arm_timeout_s: float = 120.0
    position_rate_hz: float = 10.0
    initial_latency_s: float = 0.3

    @property
    def plan_margin_m(self) -> float:
        """The margin beyond the clearance of every path planned in flight: ``margin_m``, and
        at least what a vehicle cuts off a corner when it turns for the next waypoint as soon
        as it is within the acceptance radius and height of one (up to the hypotenuse of the
        two: the distance from the corner to the chord it flies instead)."""
        return max(self.margin_m, math.hypot(self.acceptance_radius_m, self.acceptance_alt_m))

    def __post_init__(self) -> None:
        if self.on_no_path not in SAFE_ACTIONS:
            raise FlyConfigError(f"on_no_path: {self.on_no_path!r} is not one of {SAFE_ACTIONS}")
        if self.final not in FINAL_ACTIONS:
            raise FlyConfigError(f"final: {self.final!r} is not one of {FINAL_ACTIONS}")


# -- actions and what comes of them -------------------------------------------------------------

@dataclass(frozen=True)
class Command:
    command: int
    params: tuple[float, ...]
    purpose: str
    retries: int = 3


@dataclass(frozen=True)
class Upload:
    mission: tuple[MissionItem, ...]
    purpose: str
    fence_before: tuple[MissionItem, ...] | None = None
    fence_after: tuple[MissionItem, ...] | None = None


@dataclass(frozen=True)
class UploadOutcome:
    ok: bool
    elapsed_s: float
    #: the mission itself went up verified (a fence after it may still have failed)
    mission_ok: bool = False
    error: BaseException | None = None
    retries: int = 0
    #: False when the vehicle is known to keep what it had (nothing sent, PX4's atomic swap)
    may_be_damaged: bool = True


@dataclass(frozen=True)
class SetCurrent:
    seq: int


@dataclass(frozen=True)
class Download:
    purpose: str


Action = Command | Upload | SetCurrent | Download


@dataclass(frozen=True)
class Event:
    """One thing to tell the user (a line) and the log (with ``data``)."""

    kind: str
    text: str
    t_s: float
    data: dict = field(default_factory=dict)


@dataclass
class _Replan:
    reason: str
    trigger_s: float
    decided_s: float
    path: FlightPath
    mission: FlightMission
    detail: str = ""
    plan_s: float = 0.0
    upload_s: float = 0.0


# -- the director -------------------------------------------------------------------------------

class Director:
    """See the module docstring.

    Parameters
    ----------
    config : what to do.
    world : the scenario and the extras in force at start.
    flavour : "ardupilot" or "px4" (the mission layout and the modes).
    resume : the state a previous run saved (:meth:`snapshot`), for a restart in flight.
    perf_clock : measures planning time (the loop's clock may be a fake one).
    """

    def __init__(self, config: FlyConfig, world: World, *, flavour: str,
                 resume: dict | None = None,
                 perf_clock: Callable[[], float] = time.perf_counter) -> None:
        if world.origin is None:
            raise MissionBuildError("the scenario has no geographic origin: a flight needs one "
                                    "(\"origin\": {lat, lon, alt})")
        self.cfg = config
        self.world = world
        self.flavour = flavour
        self.perf = perf_clock
        self.vs = VehicleState(flavour, world.origin)
        self.phase = Phase.TELEMETRY
        self.events: deque[Event] = deque()
        self.exit: tuple[int, str] | None = None
        self.resume = resume
        # the mission and path in force
        self.mission: FlightMission | None = None
        self.path: FlightPath | None = None
        self.paths: list[FlightPath] = []
        self.replans: list[_Replan] = []
        self.goal = "target"
        self.home_above: np.ndarray | None = None
        self.fence_ids: frozenset | None = None
        self.flight_started = False
        self.state_dirty = False
        # following
        #: (the first new item, where its leg starts) of the mission in force: the leg into
        #: the first item of a new path starts where the path does, not at an older item
        self._leg_start: tuple[int, np.ndarray] | None = None
        self._last_replan_s = -math.inf
        self._latency_s = config.initial_latency_s
        self._pending_extras = False
        self._extras_s: float | None = None
        self._rest_checked_version = -1
        self._extras_version = 0
        self._doubt: str | None = None
        self._grace_until_s = -math.inf
        self._confirm: tuple[int, float] | None = None   # (expected current, since)
        self._upload_failures = 0
        self._track_t: list[float] = []
        self.track: list[np.ndarray] = []
        # commands and modes
        self._expected_mode: str | None = None
        self._mode_accepted_s = -math.inf   # when a mode change or arming of ours was accepted
        self._start_steps: list[tuple[str, Command]] = []
        self._step_since_s = 0.0
        self._retry_at_s = -math.inf
        self._arm_first_s: float | None = None
        self._last_refusal = ""
        self._refusal: tuple[str, float, int | None] | None = None
        self._streams_asked_s = -math.inf
        self._stream_queue: list[Command] = []
        self._telemetry_since_s: float | None = None
        self._fix_reported = False
        self._home_asked_s = -math.inf
        self._waiting_said = False
        self._final_started = False
        self._safe: tuple[str, str] | None = None   # (action, why) being commanded
        self._stop: str | None = None
        self._pending: Action | None = None
        self._pending_replan: _Replan | None = None
        self._last_upload_damaged = False
        self._last_seq: int | None = None
        self._quiet_said = False
        self._seq_assumed: tuple[int, float] | None = None  # (seq, since) until MISSION_CURRENT
        self._mission_since_s = -math.inf
        self._new_fence_ids: frozenset | None = None
        self._home_why = ""           # why the vehicle returns home (a safe action), or ""
        self._queued: list[Action] = []
        self._safe_modes: list[str] = []
        self._safe_code = Exit.NO_PATH
        self._last_blocked_s = -math.inf
        self._fix_s: float | None = None
        self._home_assumed = False

    # -- input -------------------------------------------------------------------------------

    def observe(self, msg: Message, now_s: float) -> None:
        """A message from the autopilot."""
        before_mode, before_armed = self.vs.mode, self.vs.armed
        self.vs.update(msg, now_s)
        if self._telemetry_since_s is None:
            self._telemetry_since_s = now_s
        if self._quiet_said:
            self._quiet_said = False
            self._event("link", "telemetry back after a gap", now_s)
        kind = type(msg).__name__
        if kind == "StatusText":
            self._event("vehicle", f"vehicle: {msg.text}", now_s, severity=msg.severity)
            if _MISSION_TEXT.search(msg.text) and self._ours_settled(now_s):
                # the vehicle says it took a mission, and not from us: read it back
                self._doubt = f"the vehicle said {msg.text!r} with no upload of ours"
        elif kind == "GlobalPositionInt" and self.vs.position_enu is not None:
            self.track.append(self.vs.position_enu.copy())
            self._track_t.append(now_s)
        elif kind == "MissionItemReached":
            self._reached(int(msg.seq), now_s)
        elif kind == "MissionCurrent":
            self._mission_current(now_s)
        elif kind == "Heartbeat":
            if before_mode is not None and self.vs.mode != before_mode:
                self._event("mode", f"mode {before_mode} -> {self.vs.mode}", now_s,
                            mode=self.vs.mode)
            if before_armed is not None and self.vs.armed != before_armed:
                self._event("armed" if self.vs.armed else "disarmed",
                            "armed" if self.vs.armed else "disarmed", now_s)
                if self.vs.armed and self.phase in (Phase.STARTING, Phase.WAITING):
                    self.flight_started = True
                    self.state_dirty = True

    def set_extras(self, extras: Extras, now_s: float, *, changed_s: float | None = None) -> None:
        """The obstacle file's new content; ``changed_s``: when the file was written (the
        loop's clock), for the replan's detection time."""
        old = self.world.extras
        self.world = World(self.world.scenario, extras, target=self.home_above
                           if self.goal == "home" else None, cache=self.world.cache)
        self._extras_version += 1
        added = len(extras.obstacles) - len(old.obstacles)
        what = [f"{len(extras.obstacles)} extra obstacles"]
        if (extras.target is None) != (old.target is None) or (
                extras.target is not None and not np.array_equal(extras.target, old.target)):
            what.append("target " + ("the scenario's" if extras.target is None
                                     else str(np.round(extras.target, 1).tolist())))
        self._event("obstacles", f"obstacle file: {', '.join(what)}"
                    + (f" ({added:+d})" if added else ""), now_s,
                    obstacles=[o.id for o in extras.obstacles],
                    target=None if extras.target is None else extras.target.tolist())
        self._pending_extras = True
        self._extras_s = changed_s if changed_s is not None else now_s

    def request_stop(self, why: str) -> None:
        """SIGTERM or SIGINT: finish what runs, then exit (hold if the mission is in doubt)."""
        if self._stop is None:
            self._stop = why

    # -- output -------------------------------------------------------------------------------

    def _event(self, kind: str, text: str, now_s: float, **data: Any) -> None:
        self.events.append(Event(kind, text, now_s, data))

    def _finish(self, code: int, text: str, now_s: float) -> None:
        if self.exit is None:
            self.exit = (int(code), text)
            self.phase = Phase.DONE
            self.state_dirty = True
            self._event("exit", text, now_s, code=int(code))

    def status(self, now_s: float) -> str:
        """A one-line summary for a live display."""
        vs = self.vs
        parts = [self.phase.value]
        if vs.mode:
            parts.append(f"{vs.mode}{' armed' if vs.armed else ''}")
        if self.mission is not None and vs.mission_seq is not None:
            parts.append(f"item {vs.mission_seq}/{self.mission.last_nav}")
        if vs.position_enu is not None:
            goal = self._goal_point()
            d = float(np.linalg.norm(goal - vs.position_enu))
            parts.append(f"{d:.0f} m to {'home' if self.goal == 'home' else 'target'}")
            parts.append(f"alt {vs.position_enu[2]:.0f} m")
            parts.append(f"{float(np.linalg.norm(vs.velocity_enu[:2])):.1f} m/s")
        age = vs.age_s(now_s)
        if age > 1.5 and math.isfinite(age):
            parts.append(f"link quiet {age:.0f} s")
        return " | ".join(parts)

    def snapshot(self) -> dict:
        """What a restart needs to carry on (written to the state file)."""
        return {
            "phase": self.phase.name, "flight_started": self.flight_started,
            "finished": self.exit is not None and self.exit[0] in (0, 2, 3, 4),
            "goal": self.goal,
            "home_above": None if self.home_above is None else self.home_above.tolist(),
            "mission": None if self.mission is None else self.mission.to_dict(),
            "path": None if self.path is None else {
                "waypoints": self.path.waypoints.tolist(),
                "checked": self.path.checked.tolist(), "first_item": self.path.first_item,
                "takeoff": self.path.takeoff, "land": self.path.land},
            "fence_ids": None if self.fence_ids is None else sorted(map(str, self.fence_ids)),
            "exit": None if self.exit is None else list(self.exit),
        }

    # -- deciding -----------------------------------------------------------------------------

    def next_action(self, now_s: float) -> Action | None:
        """The next thing to do, or None (call again soon)."""
        if self.exit is not None or self._pending is not None:
            return None
        action = self._decide(now_s)
        self._pending = action
        return action

    def _decide(self, now_s: float) -> Action | None:
        age = self.vs.age_s(now_s)
        if self.vs.last_message_s is not None and age > self.cfg.link_timeout_s:
            self._finish(Exit.LINK_LOST, f"link lost: nothing from the vehicle for {age:.1f} s "
                         f"(more than --link-timeout {self.cfg.link_timeout_s:g} s); the vehicle "
                         f"flies on with the mission it holds and its own failsafe rules", now_s)
            return None
        if self._stop is not None and self._safe is None:
            return self._stopping(now_s)
        if self._safe is not None:
            return self._safe_action(now_s)
        if self.vs.last_message_s is not None and age > 1.5:
            if not self._quiet_said:
                self._quiet_said = True
                self._event("link", f"no telemetry for {age:.1f} s; waiting", now_s)
            return None
        if self._stream_queue:
            return self._stream_queue.pop(0)
        vs = self.vs
        if (self.phase is not Phase.TELEMETRY and vs.position_s is not None
                and now_s - vs.position_s > 3.0 and now_s - self._streams_asked_s > 3.0):
            # heartbeats come but positions do not (an autopilot that rebooted streams nothing
            # until asked again)
            self._streams_asked_s = now_s
            self._event("link", "no position for 3 s: asking for the telemetry again", now_s)
            self._stream_queue = self._stream_commands()
            return self._stream_queue.pop(0)
        if self.phase is Phase.TELEMETRY:
            return self._telemetry(now_s)
        if self.phase is Phase.RESUMING:
            return Download(purpose="resume")
        if self.phase is Phase.PREFLIGHT:
            return self._preflight(now_s)
        if self.phase is Phase.STARTING:
            return self._starting(now_s)
        if self.phase is Phase.WAITING:
            return self._waiting(now_s)
        if self.phase is Phase.FOLLOWING:
            return self._following(now_s)
        if self.phase is Phase.FINAL:
            return self._final(now_s)
        return None

    # TELEMETRY ---------------------------------------------------------------------------------

    def _stream_commands(self) -> list[Command]:
        hz = self.cfg.position_rate_hz

        def interval(msg_id: int, rate_hz: float) -> Command:
            return Command(Cmd.SET_MESSAGE_INTERVAL, (float(msg_id), 1e6 / rate_hz, 0, 0, 0, 0,
                                                      0), f"stream {MsgId(msg_id).name}",
                           retries=2)

        return [interval(MsgId.GLOBAL_POSITION_INT, hz), interval(MsgId.MISSION_CURRENT, 2.0),
                interval(MsgId.EXTENDED_SYS_STATE, 1.0), interval(MsgId.HOME_POSITION, 0.5),
                interval(MsgId.GPS_RAW_INT, 1.0)]

    def _telemetry(self, now_s: float) -> Action | None:
        vs = self.vs
        if now_s - self._streams_asked_s > 3.0 and (vs.position_s is None
                                                    or now_s - vs.position_s > 3.0):
            # ArduPilot streams nothing until asked; ask again while nothing comes
            self._streams_asked_s = now_s
            self._stream_queue = self._stream_commands()
            return self._stream_queue.pop(0)
        if vs.home_lla is None and now_s - self._home_asked_s > 2.0:
            self._home_asked_s = now_s
            return Command(Cmd.REQUEST_MESSAGE, (float(MsgId.HOME_POSITION), 0, 0, 0, 0, 0, 0),
                           "home position", retries=1)
        since = self._telemetry_since_s if self._telemetry_since_s is not None else now_s
        if vs.has_fix and self._fix_s is None:
            self._fix_s = now_s
            self._home_asked_s = -math.inf  # ask for home again at once
        if (vs.home_lla is None and vs.has_fix and vs.armed is False and vs.on_ground is not False
                and now_s - self._fix_s > _HOME_WAIT_S):
            # Autopilots report home only once they may arm, and set it where they arm: on
            # the ground, that is where the vehicle is now.
            vs.home_lla = vs.lla
            self._home_assumed = True
        if not vs.has_fix or vs.home_lla is None or vs.armed is None \
                or vs.mission_state is None:
            if now_s - since > self.cfg.fix_timeout_s:
                missing = [n for n, ok in (("a position fix", vs.has_fix),
                                           ("the home position", vs.home_lla is not None),
                                           ("a heartbeat", vs.armed is not None),
                                           ("MISSION_CURRENT", vs.mission_state is not None))
                           if not ok]
                self._finish(Exit.FAILED, f"no {', '.join(missing)} from the vehicle within "
                             f"{self.cfg.fix_timeout_s:g} s", now_s)
            elif not vs.has_fix and not self._fix_reported:
                self._fix_reported = True
                self._event("telemetry", "waiting for the vehicle's position fix", now_s)
            return None
        self._event("telemetry", f"position fix; home {vs.home_lla[0]:.7f}, "
                    f"{vs.home_lla[1]:.7f}, {vs.home_lla[2]:.1f} m"
                    f"{' (where it stands: no HOME_POSITION yet)' if self._home_assumed else ''}"
                    f"; {vs.mode}{', armed' if vs.armed else ''}", now_s)
        return self._situation(now_s)

    def _situation(self, now_s: float) -> Action | None:
        vs = self.vs
        r = self.resume
        unfinished = r is not None and not r.get("finished")
        if vs.armed:
            if unfinished and r.get("mission") is not None:
                self.phase = Phase.RESUMING
                self._event("resume", "started while the vehicle is armed: checking that it "
                            "flies the mission this daemon uploaded", now_s)
                return Download(purpose="resume")
            self._finish(Exit.STOOD_BACK, f"the vehicle is already armed ({vs.mode}"
                         f"{', in the air' if vs.airborne else ''}) and flies no mission of this "
                         f"daemon: standing back (blovl fly starts from a disarmed vehicle on "
                         f"the ground)", now_s)
            return None
        if unfinished and r.get("flight_started") and self.cfg.arm:
            self._finish(Exit.STOOD_BACK, "a flight of this scenario was started and did not "
                         "finish (see the state file); the vehicle is disarmed: not arming or "
                         "taking off on a restart. Remove the state file to fly again", now_s)
            return None
        problem = self._home_problem()
        if problem:
            self._finish(Exit.BAD_INPUT, problem, now_s)
            return None
        self.phase = Phase.PREFLIGHT
        return self._preflight(now_s)

    def _home_problem(self) -> str:
        vs = self.vs
        home = vs.home_enu
        origin = self.world.origin
        dz = vs.home_lla[2] - origin.alt_m
        if abs(dz) > self.cfg.home_alt_tolerance_m:
            return (f"the vehicle's home altitude {vs.home_lla[2]:.1f} m AMSL is {dz:+.1f} m from "
                    f"the scenario origin's {origin.alt_m:g} m (more than --home-alt-tolerance "
                    f"{self.cfg.home_alt_tolerance_m:g} m): wrong scenario, or wrong origin "
                    f"altitude")
        start = self.world.scenario.start
        d = float(np.hypot(*(home[:2] - start[:2])))
        if d > self.cfg.home_distance_m:
            return (f"the vehicle's home is {d:.1f} m from the scenario's start "
                    f"({home[0]:.1f}, {home[1]:.1f} vs {start[0]:.1f}, {start[1]:.1f} m east, "
                    f"north; more than --home-distance {self.cfg.home_distance_m:g} m): wrong "
                    f"scenario or wrong vehicle")
        return ""

    # PREFLIGHT ----------------------------------------------------------------------------------

    def _builder(self) -> ItemBuilder:
        return ItemBuilder(self.world.origin, self.cfg.mission, home_up_m=self.vs.home_up_m)

    def _preflight(self, now_s: float) -> Action | None:
        home = self.vs.home_enu
        t0 = self.perf()
        try:
            fp = initial_path(self.world, home_enu=home, config=self.cfg.planner,
                              margin_m=self.cfg.plan_margin_m)
        except NoPathError as exc:
            self._finish(Exit.NO_PATH, f"no path from home to the target: {exc}", now_s)
            return None
        except HomeClimbError as exc:
            self._finish(Exit.BAD_INPUT, f"cannot take off at home: {exc}", now_s)
            return None
        except VerificationError as exc:
            self._finish(Exit.PLANNER_BUG, _bug_message(exc, "nothing was uploaded"), now_s)
            return None
        plan_s = self.perf() - t0
        mission = build_initial(fp, flavour=self.flavour, build=self._builder())
        self._event("planned", f"planned {len(fp.waypoints)} waypoints, {fp.length_m:.1f} m in "
                    f"{plan_s * 1e3:.0f} ms (verified; closest obstacle "
                    f"{_closest(fp, self.world.clearance)})", now_s,
                    length_m=fp.length_m, plan_s=plan_s,
                    waypoints=fp.waypoints.tolist())
        fence_before, _ = self._fence_for(fp, fp.waypoints, initial=True)
        self._pending_replan = _Replan(reason="initial", trigger_s=now_s, decided_s=now_s,
                                       path=fp, mission=mission, plan_s=plan_s)
        return Upload(mission=mission.items, purpose="initial", fence_before=fence_before)

    # STARTING / WAITING -------------------------------------------------------------------------

    def _mode_command(self, name: str) -> Command:
        return Command(Cmd.DO_SET_MODE, set_mode_params(self.flavour, name), f"mode {name}")

    def _begin_start(self, now_s: float) -> None:
        arm = Command(Cmd.COMPONENT_ARM_DISARM, (1, 0, 0, 0, 0, 0, 0), "arm")
        start = Command(Cmd.MISSION_START, (0, 0, 0, 0, 0, 0, 0), "mission start")
        steps: list[tuple[str, Command]] = []
        if self.flavour == "ardupilot":
            steps.append((GUIDED_MODE["ardupilot"], self._mode_command(GUIDED_MODE["ardupilot"])))
        steps.append(("arm", arm))
        if self.flavour == "ardupilot":
            steps.append((MISSION_MODE["ardupilot"], self._mode_command(MISSION_MODE["ardupilot"])))
        steps.append(("start", start))
        self._start_steps = steps
        self._step_since_s = now_s
        self._arm_first_s = None
        self.phase = Phase.STARTING

    def _starting(self, now_s: float) -> Action | None:
        if not self._start_steps:
            self._enter_following(now_s, "mission started")
            return None
        if now_s < self._retry_at_s:
            return None
        self._say_refusal(now_s)
        name, cmd = self._start_steps[0]
        if name == "arm" and self.vs.armed:
            self._start_steps.pop(0)
            return self._starting(now_s)
        if name not in ("arm", "start"):
            self._expected_mode = name
        elif name == "start":
            self._expected_mode = MISSION_MODE[self.flavour]
        return cmd

    def _waiting(self, now_s: float) -> Action | None:
        vs = self.vs
        if not self._waiting_said:
            self._waiting_said = True
            self._event("waiting", f"mission uploaded; waiting for the pilot to arm and start "
                        f"it ({MISSION_MODE[self.flavour]})", now_s)
        if vs.armed and vs.mode == MISSION_MODE[self.flavour]:
            self.flight_started = True
            self._enter_following(now_s, "the pilot started the mission")
        return None

    def _enter_following(self, now_s: float, why: str) -> None:
        self.phase = Phase.FOLLOWING
        self.flight_started = True
        self.state_dirty = True
        self._expected_mode = MISSION_MODE[self.flavour]
        self._event("started", why, now_s)

    # FOLLOWING ---------------------------------------------------------------------------------

    def _goal_point(self) -> np.ndarray:
        if self.goal == "home" and self.home_above is not None:
            return self.home_above
        return self.world.target

    def _stand_back(self, now_s: float) -> bool:
        vs = self.vs
        # Only a heartbeat sent well after our last mode change counts (one sent before it may
        # still be on its way).
        settled = vs.heartbeat_s is not None and \
            vs.heartbeat_s - self._mode_accepted_s >= _MODE_SETTLE_S
        if self._expected_mode and vs.mode and vs.mode != self._expected_mode and settled:
            self._finish(Exit.STOOD_BACK, f"the pilot took over: the mode changed to {vs.mode} "
                         f"without blovl; standing back (not fighting, not restarting)", now_s)
            return True
        if vs.armed is False and settled and self.phase is Phase.FOLLOWING \
                and not self._landed_ok():
            self._finish(Exit.STOOD_BACK, "the vehicle was disarmed by someone else; standing "
                         "back", now_s)
            return True
        return False

    def _landed_ok(self) -> bool:
        """Disarmed after a landing this daemon asked for (a return home, a final land)."""
        return bool(self.path is not None and self.path.land) or self._final_started

    def _ours_settled(self, now_s: float) -> bool:
        """A mission of ours is in force, no upload of ours runs or just ended: what the
        vehicle says about its mission now is not about one of ours."""
        if self.mission is None or isinstance(self._pending, Upload):
            return False
        if self.phase not in (Phase.FOLLOWING, Phase.WAITING, Phase.STARTING, Phase.FINAL):
            return False
        return now_s >= self._grace_until_s

    def _mission_current(self, now_s: float) -> None:
        vs = self.vs
        m = self.mission
        if not self._ours_settled(now_s):
            return
        if vs.mission_total is not None and vs.mission_total != m.total:
            self._doubt = (f"MISSION_CURRENT says {vs.mission_total} items, the mission "
                           f"uploaded has {m.total}")
        seq = vs.mission_seq
        if seq is not None and self._last_seq is not None and seq < self._last_seq \
                and self._confirm is None:
            self._doubt = f"the current item went back from {self._last_seq} to {seq}"
        self._last_seq = seq

    def _reached(self, seq: int, now_s: float) -> None:
        m = self.mission
        if m is None or self.phase is not Phase.FOLLOWING:
            return
        if any(s == seq for s in self.vs.reached_since(self._mission_since_s)[:-1]):
            return  # said already (a duplicated message)
        self._event("reached", f"item {seq} reached", now_s, seq=seq)

    def _arrived(self, p: np.ndarray) -> bool:
        goal = self._goal_point()
        dh = float(np.hypot(*(p[:2] - goal[:2])))
        dz = abs(float(p[2] - goal[2]))
        r, rz = self.cfg.acceptance_radius_m, self.cfg.acceptance_alt_m
        if dh <= r and dz <= rz:
            return True
        m = self.mission
        last = m.last_nav if m is not None else None
        since = self._mission_since_s
        fresh = self.vs.mission_current_s is not None and self.vs.mission_current_s > since
        done = ((fresh and self.vs.mission_state == MissionState.COMPLETE)
                or (last is not None and any(s >= last for s in self.vs.reached_since(since))))
        return done and dh <= 2 * r and dz <= 2 * rz

    def _following(self, now_s: float) -> Action | None:
        vs = self.vs
        if self._queued:
            return self._queued.pop(0)
        if self._stand_back(now_s):
            return None
        if self._doubt is not None:
            self._event("doubt", f"checking the vehicle's mission: {self._doubt}", now_s)
            return Download(purpose="audit")
        if self._confirm is not None:
            action = self._confirm_current(now_s)
            if action is not None or self._confirm is not None:
                return action
        p = vs.position_enu
        if p is None or self.mission is None or self.path is None:
            return None
        if self.goal == "home" and self.path.land:
            if vs.on_ground or vs.armed is False:
                return self._landed_home(now_s)
            home = self.path.waypoints[-1]
            if float(np.hypot(*(p[:2] - home[:2]))) <= self.cfg.acceptance_radius_m:
                return None  # the descent onto home: the mission's NAV_LAND flies it
        elif self._arrived(p):
            return self._arrive(now_s)
        new_obstacles = self._rest_checked_version != self._extras_version
        blocked = self._blocked(p)
        if blocked and now_s - self._last_blocked_s >= _BLOCKED_SPACING_S:
            self._last_blocked_s = now_s
            # what made it blocked: the obstacle file, or the vehicle's own position
            trigger = (self._extras_s if new_obstacles and self._extras_s is not None
                       else vs.position_s or now_s)
            return self._replan(now_s, "blocked", blocked, trigger_s=trigger)
        if now_s - self._last_replan_s < self.cfg.replan_interval_s:
            return None
        if self._pending_extras:
            self._pending_extras = False
            return self._replan(now_s, "obstacles", "the obstacle file changed",
                                trigger_s=self._extras_s or now_s)
        if self._mission_ended(now_s):
            return self._replan(now_s, "ended", "the vehicle ended its mission short of the "
                                f"{self.goal}", trigger_s=vs.mission_current_s or now_s)
        if self._climbing() is not None:
            return None  # the autopilot's own vertical takeoff: a new path would not change it
        dev = deviation_m(self._remaining(self._seq()), 1, p)
        if dev > self.cfg.max_deviation_m:
            return self._replan(now_s, "deviation", f"{dev:.1f} m off the path",
                                trigger_s=vs.position_s or now_s)
        return None

    def _mission_ended(self, now_s: float) -> bool:
        """The vehicle reports its mission complete and holds (it has stopped: a position
        sample from before it got there is not yet a stop short) though it is not there."""
        vs = self.vs
        return (vs.mission_state == MissionState.COMPLETE and vs.mission_current_s is not None
                and vs.mission_current_s > self._mission_since_s
                and float(np.linalg.norm(vs.velocity_enu)) < 0.5)

    def _seq(self) -> int:
        """The item the vehicle flies: as MISSION_CURRENT says, or, until it reports on the
        mission just uploaded, the item it should fly."""
        m = self.mission
        vs = self.vs
        if self._seq_assumed is not None:
            seq, since = self._seq_assumed
            if vs.mission_current_s is None or vs.mission_current_s <= since:
                return seq
            self._seq_assumed = None
        seq = vs.mission_seq if vs.mission_seq is not None else m.first_new
        return min(max(seq, 0), len(m.items) - 1)

    def _remaining(self, seq: int) -> np.ndarray:
        """The polyline still to fly: from where the current leg began to the end."""
        m = self.mission
        nxt = m.next_point_seq(seq)
        if nxt is None:
            nxt = m.last_nav
        rest = m.remaining(nxt)
        prev = [k for k in range(nxt) if m.points[k] is not None]
        if self._leg_start is not None and self._leg_start[0] == nxt:
            start = self._leg_start[1]
        elif prev:
            start = m.points[prev[-1]]
        else:
            start = rest[0]
        return np.concatenate([start[None], rest])

    def _blocked(self, p: np.ndarray) -> str | None:
        m = self.mission
        seq = self._seq()
        nxt = m.next_point_seq(seq)
        if nxt is None:
            return None
        if m.leg_checked[nxt] and not (self.path.land and nxt == m.last_nav):
            why = first_blocked(self.world, np.stack([p, m.points[nxt]]))
            if why:
                return f"the leg to item {nxt}: {why}"
        if self._rest_checked_version != self._extras_version:
            rest = m.remaining(nxt)
            legs = [m.leg_checked[s] for s in range(nxt + 1, len(m.items))
                    if m.points[s] is not None]
            self._rest_checked_version = self._extras_version
            why = first_blocked(self.world, rest, checked=legs) if len(rest) >= 2 else None
            if why:
                return f"the rest of the path: {why}"
        return None

    def _predicted(self, p: np.ndarray) -> np.ndarray:
        ahead = p + self.vs.velocity_enu * self._latency_s
        if first_blocked(self.world, np.stack([p, ahead])) is not None:
            return p.copy()
        return ahead

    def _climbing(self) -> int | None:
        """The takeoff item's seq while the vehicle still flies it."""
        m = self.mission
        t = m.takeoff_seq
        if t is not None and self._seq() <= t:
            return t
        return None

    def _replan(self, now_s: float, reason: str, detail: str, *, trigger_s: float
                ) -> Action | None:
        p = self.vs.position_enu
        climbing = self._climbing()
        t0 = self.perf()
        try:
            if climbing is not None:
                start = self.mission.points[climbing]
                why = first_blocked(self.world, np.stack([p, start]))
                if why:
                    raise NoPathError(f"the climb at home is blocked: {why}")
            else:
                start = self._predicted(p)
            if self.goal == "home":
                fp = path_home(self.world, start, home_enu=self.vs.home_enu,
                               altitude_m=float(self.home_above[2]), config=self.cfg.planner,
                               margin_m=self.cfg.plan_margin_m)
            else:
                fp = path_from(self.world, start, config=self.cfg.planner,
                               margin_m=self.cfg.plan_margin_m)
        except NoPathError as exc:
            return self._no_path(f"no path: {exc} (replanning because {detail})", now_s)
        except VerificationError as exc:
            return self._planner_bug(exc, now_s)
        plan_s = self.perf() - t0
        self._pending_extras = False  # this plan has the obstacle file's latest content
        mission = build_replan(self.mission, current_seq=self._seq(), fp=fp,
                               build=self._builder(), keep_through=climbing)
        if fp.note:
            self._event("escape", fp.note, now_s)
        fence_before, fence_after = self._fence_for(fp, np.concatenate([p[None], fp.waypoints]))
        self._pending_replan = _Replan(reason=reason, trigger_s=trigger_s, decided_s=now_s,
                                       path=fp, mission=mission, detail=detail, plan_s=plan_s)
        self._last_replan_s = now_s
        return Upload(mission=mission.items, purpose=reason, fence_before=fence_before,
                      fence_after=fence_after)

    def _fence_for(self, fp: FlightPath, polyline: np.ndarray, *, initial: bool = False
                   ) -> tuple[tuple | None, tuple | None]:
        """(fence to upload before the mission, fence to upload after it): obstacles the new
        path flies over or under leave the fence before the vehicle flies it; obstacles it no
        longer crosses join it once the vehicle flies the new path."""
        if not self.cfg.fence:
            return None, None
        opts = FenceOptions(inclusion_margin_m=self.cfg.inclusion_margin_m)
        new = fence_items(self.world.obstacles, self.world.origin, path_enu=polyline,
                          options=opts)
        skipped = set(new.skipped_ids)
        new_ids = frozenset(o.id for o in self.world.obstacles if o.id not in skipped)
        old_ids = self.fence_ids
        self._new_fence_ids = new_ids
        if initial or old_ids is None:
            return new.items, None
        if new_ids == old_ids:
            return None, None
        both = new_ids & old_ids
        before = None
        if old_ids - new_ids:
            keep = [o for o in self.world.obstacles if o.id in both]
            before = fence_items(keep, self.world.origin, options=FenceOptions(
                inclusion_margin_m=self.cfg.inclusion_margin_m, skip_crossed=False),
                path_enu=polyline).items
        after = new.items if new_ids != both or before is None else None
        return before, after

    def _confirm_current(self, now_s: float) -> Action | None:
        """After a replan: does the vehicle fly the item it should? Set it if it moved on
        during the upload (MISSION_CURRENT confirms)."""
        expect, since = self._confirm
        vs = self.vs
        seq = vs.mission_seq
        fresh = vs.mission_current_s is not None and vs.mission_current_s > since
        if not fresh:
            if now_s - since > 2.0:
                self._confirm = None  # no report: carry on; the audit watches totals
            return None
        self._confirm = None
        if self.mission is None:
            return None
        if vs.mission_state == MissionState.COMPLETE and not self._arrived(vs.position_enu):
            # It finished the old mission while the new one went up (ArduPilot writes items one
            # by one): it holds until told where to go on and to start again (MAVLINK.md).
            nxt = self._next_unreached(expect)
            self._event("restart", f"the vehicle ended the mission during the upload: "
                        f"going on from item {nxt}", now_s)
            self._queued = [Command(Cmd.MISSION_START, (0,) * 7, "mission start")]
            self._last_seq = None
            return SetCurrent(seq=nxt)
        if seq == expect:
            return None
        if self.flavour == "px4" and seq is not None and seq <= self.mission.next_point_seq(0):
            return None  # PX4 starts again at 0 and passes DO items at once
        decided = self.replans[-1].decided_s if self.replans else since
        if seq is not None and seq > expect and any(s >= expect
                                                    for s in vs.reached_since(decided)):
            return None  # it reached the new item while the upload ran
        self._event("set-current", f"the vehicle flies item {seq}, not {expect}: setting it",
                    now_s)
        return SetCurrent(seq=expect)

    def _next_unreached(self, expect: int) -> int:
        """The first item from ``expect`` on that the vehicle has not reached since the
        upload, and that flies somewhere."""
        m = self.mission
        reached = set(self.vs.reached_since(self._mission_since_s))
        for seq in range(expect, len(m.items)):
            if m.points[seq] is not None and seq not in reached:
                return seq
        return m.last_nav

    def _arrive(self, now_s: float) -> Action | None:
        p = self.vs.position_enu
        goal = self._goal_point()
        self._event("arrived", f"arrived {np.linalg.norm(p - goal):.1f} m from the "
                    f"{'target' if self.goal == 'target' else 'point above home'}", now_s,
                    position=p.tolist())
        if self.cfg.final == "none" or self.goal == "home":
            self._finish(Exit.ARRIVED, "arrived at the target", now_s)
            return None
        self.phase = Phase.FINAL
        return self._final(now_s)

    def _landed_home(self, now_s: float) -> Action | None:
        why = self._home_why or "returned home"
        code = Exit.NO_PATH if self._home_why else Exit.ARRIVED
        self._finish(code, f"{why}: landed at home", now_s)
        return None

    # FINAL ------------------------------------------------------------------------------------

    def _final(self, now_s: float) -> Action | None:
        vs = self.vs
        if self.cfg.final == "land":
            if self._final_started:
                if vs.on_ground or vs.armed is False:
                    self._finish(Exit.ARRIVED, "arrived at the target and landed", now_s)
                return None
            ok, why = land_is_clear(self.world, vs.position_enu, ground_up_m=vs.home_up_m)
            if not ok:
                return self._command_safe("hold", f"arrived, but the ground below the target is "
                                          f"not free ({why}): not landing", Exit.NO_PATH, now_s)
            self._final_started = True
            self._expected_mode = LAND_MODE[self.flavour]
            return self._mode_command(LAND_MODE[self.flavour])
        # rtl: a verified path home, uploaded as a mission
        return self._go_home(now_s, "arrived at the target; returning home")

    def _go_home(self, now_s: float, why: str) -> Action | None:
        vs = self.vs
        self.goal = "home"
        home = vs.home_enu
        alt = float(self.world.scenario.start[2])
        self.home_above = np.array([home[0], home[1], alt])
        self.world = self.world.with_target(self.home_above)
        try:
            fp = path_home(self.world, vs.position_enu, home_enu=home, altitude_m=alt,
                           config=self.cfg.planner, margin_m=self.cfg.plan_margin_m)
        except NoPathError as exc:
            return self._command_safe("hold", f"{why}, but there is no path home ({exc})",
                                      Exit.NO_PATH, now_s)
        except VerificationError as exc:
            return self._planner_bug(exc, now_s)
        self._event("return", f"{why}: {fp.length_m:.0f} m planned home", now_s)
        self.phase = Phase.FOLLOWING
        mission = build_replan(self.mission, current_seq=self._seq(), fp=fp,
                               build=self._builder())
        self._pending_replan = _Replan(reason="return", trigger_s=now_s, decided_s=now_s,
                                       path=fp, mission=mission, detail=why)
        self._last_replan_s = now_s
        return Upload(mission=mission.items, purpose="return")

    # no path and safe actions ------------------------------------------------------------------

    def _planner_bug(self, exc: VerificationError, now_s: float) -> Action | None:
        """A path planned in flight failed its own verification: nothing of it is sent; the
        vehicle holds, and the exit (70) asks for a report."""
        why = _bug_message(exc, "the path was not sent")
        self._event("planner-bug", why, now_s)
        return self._command_safe("hold", why, Exit.PLANNER_BUG, now_s)

    def _no_path(self, why: str, now_s: float) -> Action | None:
        self._event("no-path", why, now_s)
        action = self.cfg.on_no_path
        if action == "rtl" and self.goal != "home":
            self._home_why = f"no path to the target ({why})"
            return self._go_home(now_s, "no path to the target")
        return self._command_safe("hold" if action == "rtl" else action, why, Exit.NO_PATH,
                                  now_s)

    def _command_safe(self, action: str, why: str, code: int, now_s: float) -> Action | None:
        """Command the safe action (hold, or land where the ground below is free); the exit
        follows its acceptance with ``code``."""
        vs = self.vs
        if action == "land":
            ok, reason = (land_is_clear(self.world, vs.position_enu, ground_up_m=vs.home_up_m)
                          if vs.position_enu is not None else (False, "no position"))
            if not ok:
                why = f"{why}; the ground below is not free ({reason}): holding instead"
                action = "hold"
        self._safe = (action, why)
        self._safe_code = code
        self._safe_modes = list((LAND_MODE[self.flavour],) if action == "land"
                                else HOLD_MODES[self.flavour])
        return self._safe_action(now_s)

    def _safe_action(self, now_s: float) -> Action | None:
        _, why = self._safe
        if not self._safe_modes:
            self._finish(Exit.FAILED, f"{why}; and the vehicle refused the safe action "
                         f"({self._last_refusal or 'no answer'})", now_s)
            return None
        self._expected_mode = self._safe_modes[0]
        return self._mode_command(self._safe_modes[0])

    def _stopping(self, now_s: float) -> Action | None:
        code = Exit.INTERRUPTED if self._stop == "SIGINT" else Exit.TERMINATED
        if self._last_upload_damaged and self.flight_started:
            return self._command_safe("hold", f"stopped by {self._stop} after an upload that "
                                      f"did not end verified", code, now_s)
        flying = self.phase in (Phase.FOLLOWING, Phase.FINAL)
        self._finish(code, f"stopped by {self._stop}; "
                     + ("the vehicle flies on with its verified mission" if flying else
                        "nothing was started" if not self.flight_started else
                        "the vehicle keeps its verified mission"), now_s)
        return None

    # -- outcomes -------------------------------------------------------------------------------

    def complete(self, action: Action, outcome: Any, now_s: float) -> None:
        """The result of ``action`` (see the module docstring for each kind's outcome)."""
        self._pending = None
        if self.exit is not None:
            return
        if isinstance(action, Command):
            self._command_done(action, outcome, now_s)
        elif isinstance(action, Upload):
            self._upload_done(action, outcome, now_s)
        elif isinstance(action, SetCurrent):
            if outcome is not True:
                self._event("error", f"could not set the current item {action.seq}: {outcome}",
                            now_s)
        elif isinstance(action, Download):
            self._download_done(action, outcome, now_s)

    def _refusal_text(self, since_s: float) -> str:
        texts = self.vs.texts_since(since_s - 0.5)
        return texts[-1] if texts else ""

    def _command_done(self, cmd: Command, result: int | None, now_s: float) -> None:
        if result == MavResult.ACCEPTED and cmd.command in (
                Cmd.DO_SET_MODE, Cmd.MISSION_START, Cmd.COMPONENT_ARM_DISARM):
            self._mode_accepted_s = now_s
        if cmd.purpose.startswith("stream") or cmd.purpose == "home position":
            if result not in (MavResult.ACCEPTED, None):
                log.info("%s: %s", cmd.purpose, mav_result_name(result))
            return
        if self._safe is not None:
            if result == MavResult.ACCEPTED:
                action, why = self._safe
                self._finish(self._safe_code, f"{why}; commanded {self._safe_modes[0]} "
                             f"({action})", now_s)
            else:
                self._last_refusal = (self._refusal_text(now_s) or
                                      ("no answer" if result is None else mav_result_name(result)))
                self._event("refused", f"{cmd.purpose} refused: {self._last_refusal}", now_s)
                self._safe_modes.pop(0)
            return
        if self.phase is Phase.FINAL:
            if result != MavResult.ACCEPTED:
                self._final_started = False
                self._command_safe("hold", f"arrived, but {cmd.purpose} was refused "
                                   f"({self._refusal_text(now_s) or mav_result_name(result or 4)})",
                                   Exit.NO_PATH, now_s)
            else:
                self._event("final", "landing at the target", now_s)
            return
        if self.phase is Phase.FOLLOWING and cmd.purpose == "mission start":
            return  # after a return's upload
        if self.phase is not Phase.STARTING:
            return
        name, _ = self._start_steps[0]
        if result == MavResult.ACCEPTED:
            self._start_steps.pop(0)
            if name not in ("arm", "start"):
                self._event("command", f"mode {name}", now_s)
            if name == "arm":
                self.flight_started = True
                self.state_dirty = True
            return
        # The vehicle's reason (a STATUSTEXT) comes just after its COMMAND_ACK: it is told when
        # the command is asked again, a second later.
        self._refusal = (cmd.purpose, now_s, result)
        first = self._arm_first_s if name == "arm" else self._step_since_s
        if name == "arm" and self._arm_first_s is None:
            self._arm_first_s = first = now_s
        if now_s - first > self.cfg.arm_timeout_s:
            what = "the vehicle refused to arm" if name == "arm" else f"{cmd.purpose} refused"
            self._finish(Exit.FAILED, f"{what} for {self.cfg.arm_timeout_s:g} s: "
                         f"{self._refusal_reason(now_s)}", now_s)
            return
        self._retry_at_s = now_s + 1.0

    def _refusal_reason(self, now_s: float) -> str:
        _, at_s, result = self._refusal
        return self._refusal_text(at_s) or ("no answer" if result is None
                                            else mav_result_name(result))

    def _say_refusal(self, now_s: float) -> None:
        if self._refusal is None:
            return
        purpose, _, _ = self._refusal
        reason = self._refusal_reason(now_s)
        self._refusal = None
        if reason != self._last_refusal:
            what = "arming" if purpose == "arm" else purpose
            self._event("refused", f"{what} refused: {reason}; asking again", now_s,
                        reason=reason)
        self._last_refusal = reason

    def _upload_done(self, up: Upload, outcome: UploadOutcome, now_s: float) -> None:
        rp = self._pending_replan
        self._pending_replan = None
        if outcome.mission_ok and not outcome.ok:
            # the mission is on the vehicle, a fence is not: fly it, send the whole fence later
            self._event("error", f"fence upload failed: {outcome.error}", now_s)
            self._new_fence_ids = None
        if outcome.mission_ok:
            self._upload_failures = 0
            self._last_upload_damaged = False
            self.mission = rp.mission
            self.path = rp.path
            self.paths.append(rp.path)
            self._grace_until_s = now_s + 1.5
            self._mission_since_s = now_s
            self._seq_assumed = (rp.mission.first_new, now_s)
            self._rest_checked_version = self._extras_version
            self._last_seq = None
            if self.cfg.fence:
                self.fence_ids = self._new_fence_ids
            rp.upload_s = outcome.elapsed_s
            self.state_dirty = True
            n = len(up.mission)
            if up.purpose == "initial":
                self._event("uploaded", f"uploaded and verified {n} mission items in "
                            f"{outcome.elapsed_s:.2f} s", now_s, items=n,
                            upload_s=outcome.elapsed_s)
                self._leg_start = (rp.mission.first_new, rp.path.waypoints[0].copy())
                if self.cfg.arm:
                    self._begin_start(now_s)
                else:
                    self.phase = Phase.WAITING
                return
            nxt = rp.mission.next_point_seq(rp.mission.first_new)
            self._leg_start = (nxt, rp.path.waypoints[0].copy())
            self.replans.append(rp)
            total = now_s - rp.trigger_s
            self._latency_s = 0.5 * self._latency_s + 0.5 * (rp.plan_s + rp.upload_s)
            words = {"blocked": "path blocked", "deviation": "deviation",
                     "obstacles": "new obstacles", "return": "return home"}
            self._event("replanned", f"{words.get(rp.reason, rp.reason)}: {rp.detail} -> "
                        f"replanned {rp.path.length_m:.0f} m in {rp.plan_s * 1e3:.0f} ms, "
                        f"uploaded {n} items in {outcome.elapsed_s * 1e3:.0f} ms "
                        f"({total * 1e3:.0f} ms from the trigger)", now_s,
                        reason=rp.reason, detail=rp.detail, plan_s=rp.plan_s,
                        upload_s=outcome.elapsed_s, detect_s=rp.decided_s - rp.trigger_s,
                        total_s=total, length_m=rp.path.length_m,
                        waypoints=rp.path.waypoints.tolist(), items=n)
            if up.purpose == "return":
                if self.flavour == "ardupilot":
                    self._queued = [SetCurrent(seq=rp.mission.first_new),
                                          Command(Cmd.MISSION_START, (0,) * 7, "mission start")]
                else:
                    self._queued = [Command(Cmd.MISSION_START, (0,) * 7, "mission start")]
                self._confirm = None
            else:
                self._confirm = (rp.mission.first_new, now_s)
            return
        # failed
        err = outcome.error
        self._last_upload_damaged = outcome.may_be_damaged
        self._upload_failures += 1
        if self.vs.age_s(now_s) > self.cfg.link_timeout_s:
            self._finish(Exit.LINK_LOST, f"link lost during an upload ({err}); the vehicle's "
                         f"own failsafe rules", now_s)
            return
        if up.purpose == "initial":
            self._finish(Exit.FAILED, f"the first upload failed: {err}", now_s)
            return
        self._event("error", f"upload failed: {err}", now_s)
        if self._upload_failures >= 2:
            self._command_safe("hold", f"the in-flight upload failed twice ({err})",
                               Exit.FAILED, now_s)
        else:
            self._last_replan_s = -math.inf
            self._rest_checked_version = -1  # check again, and replan at once if blocked

    def _download_done(self, d: Download, outcome: Any, now_s: float) -> None:
        if isinstance(outcome, BaseException):
            if d.purpose == "resume":
                self._finish(Exit.FAILED, f"cannot read the vehicle's mission to resume: "
                             f"{outcome}", now_s)
            else:
                self._event("error", f"verifying download failed: {outcome}", now_s)
                self._doubt = None
                self._grace_until_s = now_s + 2.0
            return
        items = list(outcome)
        if d.purpose == "resume":
            self._resume_with(items, now_s)
            return
        self._doubt = None
        if self.mission is not None and mission_differences(
                list(self.mission.items), items, flavour=self.flavour):
            self._finish(Exit.STOOD_BACK, "another ground station uploaded a different "
                         "mission: standing back (not fighting, not restarting)", now_s)
        else:
            self._grace_until_s = now_s + 1.0
            self._last_seq = self.vs.mission_seq

    def _resume_with(self, items: list[MissionItem], now_s: float) -> None:
        r = self.resume or {}
        try:
            mission = FlightMission.from_dict(r["mission"])
            p = r["path"]
            path = FlightPath(waypoints=p["waypoints"], checked=p["checked"],
                              first_item=p["first_item"], takeoff=p["takeoff"], land=p["land"])
        except (KeyError, TypeError, ValueError, MissionBuildError) as exc:
            self._finish(Exit.STOOD_BACK, f"the state file is unreadable ({exc}): not adopting "
                         f"the vehicle's mission; standing back", now_s)
            return
        if mission.flavour != self.flavour or mission_differences(list(mission.items), items,
                                                                  flavour=self.flavour):
            self._finish(Exit.STOOD_BACK, "the vehicle flies a mission that is not the one this "
                         "daemon uploaded: not adopting it; standing back", now_s)
            return
        self.mission, self.path = mission, path
        self.paths.append(path)
        self.goal = r.get("goal", "target")
        if r.get("home_above") is not None:
            self.home_above = np.array(r["home_above"], dtype=float)
            self.world = self.world.with_target(self.home_above)
        if r.get("fence_ids") is not None:
            self.fence_ids = frozenset(r["fence_ids"])
        if self.vs.position_enu is not None and self.vs.mission_seq is not None:
            self._leg_start = (self.vs.mission_seq, self.vs.position_enu.copy())
        vs = self.vs
        self.phase = Phase.FOLLOWING
        self.flight_started = True
        self._expected_mode = MISSION_MODE[self.flavour]
        self._grace_until_s = now_s + 1.0
        if vs.mode != MISSION_MODE[self.flavour]:
            self._finish(Exit.STOOD_BACK, f"the vehicle holds this daemon's mission but is in "
                         f"{vs.mode}, not {MISSION_MODE[self.flavour]}: the pilot has it; "
                         f"standing back", now_s)
            return
        self._event("resumed", f"the vehicle flies this daemon's mission (item "
                    f"{vs.mission_seq}): carrying on", now_s)
        self.state_dirty = True



def _closest(fp: FlightPath, clearance: float) -> str:
    d = fp.min_distance_m
    # the verification measures distances up to 1 m beyond the clearance
    return f"{d:.1f} m" if d <= clearance + 1.0 else f"more than {clearance + 1.0:g} m away"
