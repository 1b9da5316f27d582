"""The mock vehicle: identity, commands, modes, arming, flight and telemetry, without sockets.

:class:`Autopilot` is driven like the mission server: ``receive(msg, src=..., now_s=...)`` for
each incoming message and ``poll(now_s)`` often (every 10-50 ms); both return the messages to
send. ``now_s`` is the link clock (seconds, any origin). The vehicle's own time, which drives
the flight, runs ``speedup`` times faster from the first call on, so tests fly a mission in
seconds, or jump the clock and never sleep. One call runs at most ``MAX_STEPS_PER_CALL``
physics steps (1000 steps of 0.1 s, see :mod:`sitl_mock.limits`): when more are due at once
(a jump of the clock, a machine too slow for the speedup), the vehicle's clock falls behind
the link's (:attr:`Autopilot.behind_s`), says so once in the log, and runs on from there.
Protocol timers (mission re-requests, stream rates, the 1 Hz HEARTBEAT) run on the link
clock, because the partners on the link live in real time; everything the vehicle does
(readiness to arm, hold times, auto-disarm) runs on its own clock.

Commands (COMMAND_LONG and COMMAND_INT, each answered by COMMAND_ACK; unknown ones
UNSUPPORTED): COMPONENT_ARM_DISARM, NAV_TAKEOFF, DO_SET_MODE (and the SET_MODE message),
MISSION_START, DO_SET_MISSION_CURRENT (PX4: UNSUPPORTED, as PX4 1.18 answers; its
MISSION_SET_CURRENT message works), NAV_RETURN_TO_LAUNCH, NAV_LAND, DO_REPOSITION,
DO_CHANGE_SPEED, REQUEST_MESSAGE, SET_MESSAGE_INTERVAL, GET_MESSAGE_INTERVAL,
REQUEST_AUTOPILOT_CAPABILITIES, GET_HOME_POSITION. SET_POSITION_TARGET_GLOBAL_INT steers the
vehicle in GUIDED (ArduPilot) or OFFBOARD (PX4).

Readiness: the vehicle may arm ``ready_after_s`` of its time after boot (by default the
flavour's: ArduPilot 20 s, PX4 5 s); until then arming is refused with the flavour's texts
("PreArm: Need Position Estimate", then "Arm: AHRS: waiting for home"; PX4 "Preflight Fail:
heading estimate not stable"). It gets its GPS fix half way through that wait: before it,
GLOBAL_POSITION_INT and GPS_RAW_INT carry latitude and longitude 0 (GPS_RAW_INT: NO_FIX, no
satellites; altitudes still come) and modes that need a position are refused. HOME_POSITION
comes once it may arm: before, it is not streamed, and asked for (REQUEST_MESSAGE 242,
GET_HOME_POSITION) it is refused (ArduPilot FAILED, PX4 TEMPORARILY_REJECTED). Arming is refused too in modes that
cannot be armed (ArduPilot's AUTO, RTL, LAND). Home moves to where the vehicle is armed, as on
both autopilots.

RC_CHANNELS_OVERRIDE (from any client; per channel 0 releases it, UINT16_MAX leaves it as it
was; an override lapses after the flavour's timeout): on ArduPilot, channel 5 is the
flight-mode switch (six positions in ArduCopter's PWM bands, the modes of ``mode_slots``); a
new position held for 0.2 s changes the mode, with the usual checks. On PX4 a stick (channels
1-4) moved more than 100 us off centre in an AUTO mode, armed, hands over to Position mode
("Pilot took over using sticks", COM_RC_OVERRIDE).

MISSION_CURRENT is sent whenever its seq, total or state changes; MISSION_ITEM_REACHED when an
item is reached.

>>> ap = Autopilot(VehicleConfig(speedup=10.0))
>>> [m.get_type() for m in ap.poll(0.0)]
['HEARTBEAT', 'MISSION_CURRENT']
>>> arm = mav.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
>>> [(m.get_type(), getattr(m, "result", None)) for m in ap.receive(arm, src=(255, 190), now_s=0.1)]
[('COMMAND_ACK', 4), ('STATUSTEXT', None)]
>>> ap.ready_after_s, ap.poll(2.0) and ap.ready   # ArduPilot's 20 vehicle seconds later
(20.0, True)
>>> ap.receive(arm, src=(255, 190), now_s=2.0)[0].result
0
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, field

from .errors import ConfigError
from .flavour import Behaviour, Flavour, Mode, flavour_by_name
from .flight import Body, FlightLimits, Wind
from .geo import LocalFrame
from .limits import (
    ALTITUDE_M,
    LATITUDE_DEG,
    LONGITUDE_DEG,
    MAX_STEPS_PER_CALL,
    NOT_NEGATIVE,
    POSITIVE,
    READY_AFTER_S,
    SEED,
    SPEED_M_S,
    SPEEDUP,
    check_wind,
)
from .mavlink import Message
from .mavlink import dialect as mav
from .mission_server import MISSION, MissionServer
from .navigator import Land, NavEvent, Navigator, Rtl, Setpoint
from .streams import DATA_STREAM_GROUPS, STREAMABLE, Streams, default_intervals

__all__ = ["Autopilot", "TrackSample", "VehicleConfig"]

logger = logging.getLogger(__name__)

_FORCE_MAGIC = 21196  # param2 of COMPONENT_ARM_DISARM that skips the checks
_NO_POSITION_MODES = frozenset({"STABILIZE", "ALT_HOLD", "LAND", "MANUAL", "ALTCTL",
                                "STABILIZED"})
_OFFBOARD_SETPOINT_MAX_AGE_S = 1.0
_MODE_SWITCH_DEBOUNCE_S = 0.2   # ArduPilot's SWITCH_DEBOUNCE_TIME_MS
_RC_CENTRE_US = 1500
_RC_UNCHANGED = 0xFFFF          # RC_CHANNELS_OVERRIDE: leave this channel as it is
_RC_RELEASE = 0                 # ... give this channel back to the radio
_STICK_CHANNELS = (1, 2, 3, 4)
_UINT16_MAX = 0xFFFF
_SENSORS = (mav.MAV_SYS_STATUS_SENSOR_3D_GYRO | mav.MAV_SYS_STATUS_SENSOR_3D_ACCEL
            | mav.MAV_SYS_STATUS_SENSOR_3D_MAG | mav.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
            | mav.MAV_SYS_STATUS_SENSOR_GPS | mav.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
            | mav.MAV_SYS_STATUS_SENSOR_BATTERY | mav.MAV_SYS_STATUS_PREARM_CHECK)
# Unhealthy until the vehicle is ready: no GPS fix, and so the pre-arm checks fail.
_NEEDS_FIX = mav.MAV_SYS_STATUS_SENSOR_GPS | mav.MAV_SYS_STATUS_PREARM_CHECK
_CAPABILITIES = (mav.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
                 | mav.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
                 | mav.MAV_PROTOCOL_CAPABILITY_MISSION_INT
                 | mav.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                 | mav.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
                 | mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2
                 | mav.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
                 | mav.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY)
# flight_sw_version: major, minor, patch, FIRMWARE_VERSION_TYPE_OFFICIAL (255)
_SW_VERSION = {"ardupilot": (4 << 24) | (5 << 16) | (7 << 8) | 255,
               "px4": (1 << 24) | (15 << 16) | (0 << 8) | 255}
_RC_OVERRIDE_CHANNELS = 8   # chan1_raw..chan8_raw; 9-18 (MAVLink 2 extensions) are not used
_MISSION_MESSAGES = frozenset({
    "MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_REQUEST_INT",
    "MISSION_REQUEST", "MISSION_REQUEST_LIST", "MISSION_ACK", "MISSION_CLEAR_ALL",
    "MISSION_SET_CURRENT"})


@dataclass(frozen=True)
class VehicleConfig:
    """Everything that makes one mock vehicle; validated at construction."""

    flavour: str | Flavour = "ardupilot"
    home: tuple[float, float, float] = (47.397742, 8.545594, 488.0)
    sysid: int = 1
    compid: int = 1
    speed_m_s: float = 5.0
    speedup: float = 1.0
    wind_m_s: tuple[float, float] = (0.0, 0.0)   # east, north
    seed: int = 0
    capacity: int = 500
    ready_after_s: float | None = None  # vehicle s until the GPS fix; None: the flavour's
    acceptance_radius_m: float = 2.0
    step_s: float = 0.1             # physics step, vehicle seconds
    heartbeat_period_s: float = 1.0  # link seconds
    auto_disarm_s: float | None = None   # None: the flavour's
    limits: FlightLimits = field(default_factory=FlightLimits)

    def __post_init__(self) -> None:
        object.__setattr__(self, "flavour", flavour_by_name(self.flavour))
        # The bounds of the command line's flags (sitl_mock.limits), and finite numbers only.
        try:
            lat, lon, alt = self.home
        except (TypeError, ValueError):
            raise ConfigError(f"VehicleConfig home {self.home!r} is not (latitude, longitude, "
                              f"altitude)") from None
        LATITUDE_DEG.check(lat, "VehicleConfig home latitude (--home)")
        LONGITUDE_DEG.check(lon, "VehicleConfig home longitude (--home)")
        ALTITUDE_M.check(alt, "VehicleConfig home altitude (--home)")
        SPEED_M_S.check(self.speed_m_s, "VehicleConfig speed_m_s (--speed)")
        SPEEDUP.check(self.speedup, "VehicleConfig speedup (--speedup)")
        check_wind(self.wind_m_s, f"VehicleConfig wind_m_s (--wind) {self.wind_m_s!r}")
        SEED.check(self.seed, "VehicleConfig seed (--seed)")
        if self.ready_after_s is not None:
            READY_AFTER_S.check(self.ready_after_s, "VehicleConfig ready_after_s (--ready-after)")
        for name in ("step_s", "heartbeat_period_s", "acceptance_radius_m"):
            POSITIVE.check(getattr(self, name), f"VehicleConfig {name}")
        if self.auto_disarm_s is not None:
            NOT_NEGATIVE.check(self.auto_disarm_s, "VehicleConfig auto_disarm_s")
        if not 1 <= self.sysid <= 255 or not 0 <= self.compid <= 255:
            raise ConfigError(f"sysid {self.sysid} / compid {self.compid} out of range")


@dataclass(frozen=True)
class TrackSample:
    """One flown position, as written to the --track file."""

    t_s: float
    latitude_deg: float
    longitude_deg: float
    altitude_m: float
    relative_altitude_m: float
    east_m: float
    north_m: float
    mode: str
    armed: bool
    landed: bool
    seq: int


@dataclass(frozen=True)
class _Command:
    """COMMAND_LONG and COMMAND_INT in one shape (COMMAND_INT x/y in degrees as p5/p6)."""

    command: int
    p: tuple[float, float, float, float, float, float, float]
    frame: int | None
    src: tuple[int, int]

    def i(self, k: int, default: int = 0) -> int:
        """Parameter ``k`` (0-based) as an integer; NaN (unset, as MAVSDK sends) gives default."""
        v = self.p[k]
        return default if math.isnan(v) else round(v)


class Autopilot:
    """The mock vehicle (see the module docstring)."""

    def __init__(self, config: VehicleConfig | None = None, *,
                 on_step: Callable[[TrackSample], None] | None = None) -> None:
        self.config = config or VehicleConfig()
        cfg = self.config
        self.flavour: Flavour = cfg.flavour  # type: ignore[assignment]
        lat, lon, alt = cfg.home
        self.frame = LocalFrame(lat, lon, alt)
        self.server = MissionServer(flavour=self.flavour, capacity=cfg.capacity,
                                    sysid=cfg.sysid, compid=cfg.compid, home=cfg.home)
        self.navigator = Navigator(self.server, self.flavour, self.frame,
                                   acceptance_radius_m=cfg.acceptance_radius_m)
        self.body = Body(east_m=0.0, north_m=0.0, alt_m=alt, ground_alt_m=alt)
        self.limits = FlightLimits(**{**cfg.limits.__dict__, "speed_m_s": cfg.speed_m_s})
        self.wind = Wind(*cfg.wind_m_s, seed=cfg.seed)
        self.home = (0.0, 0.0, float(alt))          # east, north, altitude AMSL
        self.mode: Mode = self.flavour.mode_by_name(self.flavour.initial_mode)
        self.armed = False
        self.streams = Streams(default_intervals(self.flavour.streams_by_default))
        self._on_step = on_step
        self._auto_disarm_s = (self.flavour.auto_disarm_s if cfg.auto_disarm_s is None
                               else cfg.auto_disarm_s)
        self._ready_after_s = (self.flavour.ready_after_s if cfg.ready_after_s is None
                               else float(cfg.ready_after_s))
        self._link_t0: float | None = None
        self._link_now = 0.0
        self._sim_s = 0.0
        self._steps = 0
        self._clock_base = (0.0, 0.0)   # (link s, vehicle s) the vehicle's clock runs from
        self._behind_s = 0.0            # vehicle seconds it let go rather than catch up
        self._said_behind = False
        self._next_heartbeat: float | None = None
        self._outbox: list[Message] = []
        self._hold: tuple[float, float, float] | None = None
        self._guided: tuple[float, float, float] | None = None
        self._offboard_setpoint_link_s: float | None = None
        self._takeoff_alt: float | None = None
        self._rtl: Rtl | None = None
        self._land: Land | None = None
        self._ground_since: float | None = None
        self._mission_started = False
        self._mission_revision = self.server.revision(MISSION)
        self._last_mission_current: tuple[int, int, int] | None = None
        self._geo_cache: tuple[int, tuple[float, float]] | None = None
        self._ready_announced = False
        self._ignored: set[str] = set()
        self._rc_us: dict[int, tuple[int, float]] = {}  # channel -> (PWM us, vehicle s set)
        self._switch_position: int | None = None  # the mode switch's established position
        self._switch_pending: tuple[int, float] | None = None  # (position, vehicle s seen)

    # ------------------------------------------------------------------ public state

    @property
    def sim_time_s(self) -> float:
        """The vehicle's clock: seconds since the first call, times ``speedup`` (less
        :attr:`behind_s`)."""
        return self._sim_s

    @property
    def behind_s(self) -> float:
        """Vehicle seconds its clock let go because more was due at once than one call runs
        (``sitl_mock.limits.MAX_STEPS_PER_CALL`` physics steps); 0 unless it fell behind."""
        return self._behind_s

    @property
    def ready_after_s(self) -> float:
        """Vehicle seconds from boot to the GPS fix (the configured or the flavour's)."""
        return self._ready_after_s

    @property
    def ready(self) -> bool:
        """It may arm, and it knows where home is."""
        return self._sim_s >= self._ready_after_s

    @property
    def has_fix(self) -> bool:
        """It knows where it is (GPS fix): half way through the wait to arm."""
        return self._sim_s >= 0.5 * self._ready_after_s

    @property
    def position(self) -> tuple[float, float, float]:
        """(latitude_deg, longitude_deg, altitude_m AMSL)."""
        lat, lon = self._geodetic()
        return lat, lon, self.body.alt_m

    @property
    def relative_altitude_m(self) -> float:
        return self.body.alt_m - self.home[2]

    @property
    def home_position(self) -> tuple[float, float, float]:
        lat, lon = self.frame.to_geodetic(self.home[0], self.home[1])
        return lat, lon, self.home[2]

    # ------------------------------------------------------------------ entry points

    def receive(self, msg: Message, *, src: tuple[int, int], now_s: float) -> list[Message]:
        """Handle one message from ``src`` = (sysid, compid); the messages to send."""
        self._advance(now_s)
        kind = msg.get_type()
        out: list[Message] = []
        if kind in _MISSION_MESSAGES:
            out = self.server.receive(msg, src=src, now_s=now_s)
            if kind == "MISSION_SET_CURRENT" and any(
                    m.get_type() == "MISSION_CURRENT" for m in out):
                self._current_item_set()
                # The confirmation carries the state that follows (ArduPilot: NOT_STARTED).
                out = [self.server.mission_current_message()
                       if m.get_type() == "MISSION_CURRENT" else m for m in out]
        elif kind in ("COMMAND_LONG", "COMMAND_INT"):
            if self._for_me(msg):
                out = self._command(self._normalise(msg, src))
        elif kind == "SET_MODE":
            if msg.target_system in (0, self.config.sysid):
                out = self._set_mode_message(msg, src)
        elif kind == "SET_POSITION_TARGET_GLOBAL_INT":
            if self._for_me(msg):
                self._position_target(msg)
        elif kind == "REQUEST_DATA_STREAM":
            if self._for_me(msg):
                self._request_data_stream(msg)
        elif kind == "RC_CHANNELS_OVERRIDE":
            if self._for_me(msg):
                self._rc_override(msg)
        elif kind == "TIMESYNC":
            if msg.tc1 == 0:
                out = [mav.MAVLink_timesync_message(int(now_s * 1e9), msg.ts1)]
        elif kind not in self._ignored and kind != "HEARTBEAT":
            self._ignored.add(kind)
            logger.debug("ignoring %s messages (first from %s)", kind, src)
        return self._drain(out)

    def poll(self, now_s: float) -> list[Message]:
        """Advance the vehicle to ``now_s``; heartbeat, telemetry, timers, events."""
        self._advance(now_s)
        out = self.server.poll(now_s)
        if self._next_heartbeat is None or now_s >= self._next_heartbeat:
            self._next_heartbeat = now_s + self.config.heartbeat_period_s
            out.append(self._heartbeat())
        for msg_id in self.streams.due(now_s):
            msg = self._build(msg_id)
            if msg is not None:
                out.append(msg)
        return self._drain(out)

    # ------------------------------------------------------------------ time and physics

    def _advance(self, now_s: float) -> None:
        if not math.isfinite(now_s):
            return
        if self._link_t0 is None:
            self._link_t0 = now_s
            self._link_now = now_s
            self._clock_base = (now_s, 0.0)
            self._emit_sample()
        if now_s < self._link_now:
            return
        self._link_now = now_s
        base_link, base_sim = self._clock_base
        target = base_sim + (now_s - base_link) * self.config.speedup
        step = self.config.step_s
        due_s = target - self._sim_s
        for _ in range(MAX_STEPS_PER_CALL):
            if self._sim_s + step > target + 1e-9:
                return
            self._physics(step)
            self._sim_s += step
            self._steps += 1
            self._after_step()
        if self._sim_s + step <= target + 1e-9:
            # More was due than one call may run: the vehicle's clock falls behind the link's
            # (and restarts from here) rather than keep its caller from its stop checks.
            self._behind_s += target - self._sim_s
            self._clock_base = (now_s, self._sim_s)
            (logger.debug if self._said_behind else logger.warning)(
                "the vehicle's clock falls behind real time: %.0f vehicle seconds were due at "
                "once, more than the %d physics steps of %g s one turn may run (speedup %g); "
                "it now runs slower than asked", due_s, MAX_STEPS_PER_CALL, step,
                self.config.speedup)
            self._said_behind = True

    def _physics(self, dt: float) -> None:
        body = self.body
        wind = self.wind.step(dt)
        if not self.armed:
            if not body.landed:
                # Disarmed in the air (forced): the motors stop.
                body.alt_m = body.ground_alt_m
                body.fly_to((body.east_m, body.north_m, body.ground_alt_m), dt, self.limits)
            return
        behaviour = self.mode.behaviour
        events: list[tuple[NavEvent, object]] = []
        if behaviour is Behaviour.MISSION:
            setpoint, events = self.navigator.step(body, self._sim_s, self.home)
        elif behaviour is Behaviour.GUIDED:
            setpoint = self._guided_setpoint()
        elif behaviour is Behaviour.TAKEOFF:
            setpoint = self._takeoff_setpoint()
        elif behaviour is Behaviour.RTL:
            assert self._rtl is not None
            setpoint = self._rtl.setpoint(body)
        elif behaviour is Behaviour.LAND:
            assert self._land is not None
            setpoint = self._land.setpoint(body)
        else:
            setpoint = self._hold_setpoint()
        if body.landed and setpoint.alt_m <= body.ground_alt_m + 0.05:
            wind = (0.0, 0.0)
        body.fly_to((setpoint.east_m, setpoint.north_m, setpoint.alt_m), dt, self.limits,
                    wind=wind, speed_m_s=setpoint.speed_m_s)
        self._handle_events(events)
        if behaviour is Behaviour.RTL and self._rtl is not None and self._rtl.done(body):
            self._touchdown("RTL")
        elif behaviour is Behaviour.LAND and self._land is not None and self._land.done(body):
            self._touchdown("LAND")

    def _after_step(self) -> None:
        body = self.body
        if not self._ready_announced and self.has_fix:
            self._ready_announced = True
            if self.flavour.home_at_seq0:
                self._text(mav.MAV_SEVERITY_INFO, "EKF3 IMU0 is using GPS")
        if self.armed and body.landed:
            if self._ground_since is None:
                self._ground_since = self._sim_s
            elif 0 < self._auto_disarm_s <= self._sim_s - self._ground_since:
                self._text(mav.MAV_SEVERITY_INFO, "Disarming motors")
                self._disarm("auto disarm on the ground")
        else:
            self._ground_since = None
        self._rc_step()
        self._update_mission_state()
        current = self._mission_current(force=False)
        if current is not None:  # every change, even one between two polls
            self._outbox.append(current)
        if self.armed or not body.landed:
            self._emit_sample()

    def _handle_events(self, events: list[tuple[NavEvent, object]]) -> None:
        for kind, value in events:
            if kind is NavEvent.REACHED:
                self._outbox.append(mav.MAVLink_mission_item_reached_message(int(value)))
            elif kind is NavEvent.TEXT:
                severity, text = value  # type: ignore[misc]
                self._text(severity, text)
            elif kind is NavEvent.TOUCHDOWN:
                self._touchdown("mission")
            elif kind is NavEvent.COMPLETE:
                logger.info("mission complete at seq %d", self.server.current_seq)

    def _touchdown(self, why: str) -> None:
        if self.armed:
            logger.info("landed (%s); disarming", why)
            self._disarm("landed")

    def _hold_setpoint(self) -> Setpoint:
        if self._hold is None:
            self._hold = (self.body.east_m, self.body.north_m, self.body.alt_m)
        return Setpoint(*self._hold)

    def _guided_setpoint(self) -> Setpoint:
        if self.flavour.name == "px4" and self._offboard_stale():
            # PX4 leaves OFFBOARD when the setpoints stop.
            self._text(mav.MAV_SEVERITY_WARNING, "Failsafe: no offboard setpoints, holding")
            self._enter(self.flavour.mode_by_name("AUTO_LOITER"))
            return self._hold_setpoint()
        if self._guided is None:
            return self._hold_setpoint()
        return Setpoint(*self._guided)

    def _offboard_stale(self) -> bool:
        last = self._offboard_setpoint_link_s
        return last is None or self._link_now - last > _OFFBOARD_SETPOINT_MAX_AGE_S

    def _takeoff_setpoint(self) -> Setpoint:
        assert self._takeoff_alt is not None
        if self.body.alt_m >= self._takeoff_alt - 0.5:
            # PX4 holds once its takeoff is done.
            self._enter(self.flavour.mode_by_name("AUTO_LOITER"))
            return self._hold_setpoint()
        if self._hold is None:
            self._hold = (self.body.east_m, self.body.north_m, self._takeoff_alt)
        return Setpoint(*self._hold)

    def _update_mission_state(self) -> None:
        revision = self.server.revision(MISSION)
        if revision != self._mission_revision:
            self._mission_revision = revision
            self._mission_started = False
        in_mission = self.mode.behaviour is Behaviour.MISSION
        nav = self.navigator
        if in_mission and self.armed and not nav.complete and not nav.waiting:
            self._mission_started = True
        if nav.complete:
            state = mav.MISSION_STATE_COMPLETE
        elif nav.waiting:
            state = mav.MISSION_STATE_NOT_STARTED  # ArduPilot: stopped until MISSION_START
        elif in_mission and self.armed:
            state = mav.MISSION_STATE_ACTIVE
        elif self._mission_started:
            state = mav.MISSION_STATE_PAUSED
        else:
            state = mav.MISSION_STATE_NOT_STARTED
        self.server.mission_state_override = state
        self.server.mission_mode = 1 if in_mission else (2 if self._mission_started else 0)

    # ------------------------------------------------------------------ modes and arming

    def _enter(self, mode: Mode) -> None:
        """Switch without checks (the checks are in :meth:`_try_mode`)."""
        if mode is self.mode:
            return
        logger.info("mode %s -> %s", self.mode.name, mode.name)
        if self.mode.behaviour is Behaviour.MISSION:
            self.navigator.forget()
        self.mode = mode
        self._hold = None
        self._rtl = None
        self._land = None
        if mode.behaviour is Behaviour.GUIDED:
            self._guided = None
        elif mode.behaviour is Behaviour.RTL:
            self._rtl = Rtl(self.body, self.home, self.flavour.rtl_altitude_m)
        elif mode.behaviour is Behaviour.LAND:
            self._land = Land(self.body)
        elif mode.behaviour is Behaviour.MISSION:
            self.navigator.start()

    def _try_mode(self, mode: Mode) -> str | None:
        """Enter ``mode``; None on success, else the reason told to the pilot."""
        if mode is self.mode:
            return None
        if mode.name not in _NO_POSITION_MODES and not self.has_fix:
            return f"Mode change to {mode.name} failed: requires position"
        if mode.behaviour is Behaviour.MISSION:
            if self.server.mission_total in (0, 0xFFFF):
                return f"Mode change to {mode.name} failed: no mission"
            if self.flavour.needs_takeoff_item and self.armed and self.body.landed:
                self.navigator.restart_if_complete()
                first = self.navigator.first_nav_item()
                if first is None or first.command != mav.MAV_CMD_NAV_TAKEOFF:
                    return "Auto: Missing Takeoff Cmd"
        if (mode.behaviour is Behaviour.GUIDED and self.flavour.name == "px4"
                and self._offboard_stale()):
            return "Offboard: no setpoint stream"
        if mode.behaviour is Behaviour.TAKEOFF and not self.armed:
            return "Takeoff denied: disarmed"
        if mode.behaviour is Behaviour.TAKEOFF:
            self._takeoff_alt = self.body.alt_m + self.flavour.takeoff_altitude_m
        self._enter(mode)
        return None

    def _arm(self, force: bool) -> str | None:
        if self.armed:
            return None
        if not force:
            if not self.ready:
                return self._prearm_text()
            if not self.mode.armable:
                return self.flavour.not_armable_text
        self.armed = True
        self._ground_since = None
        # Both autopilots put home where they are armed.
        self.home = (self.body.east_m, self.body.north_m, self.body.alt_m)
        lat, lon, alt = self.home_position
        self.server.set_home(lat, lon, alt)
        logger.info("armed in %s at %.7f, %.7f, %.2f m", self.mode.name, lat, lon, alt)
        return None

    def _prearm_text(self) -> str:
        # The flavour's reasons follow one another over the wait (ArduPilot: no position
        # estimate, then no home).
        texts = self.flavour.prearm_texts
        phase = int(self._sim_s / self._ready_after_s * len(texts)) if self._ready_after_s else 0
        return texts[min(phase, len(texts) - 1)]

    def _disarm(self, why: str) -> None:
        if self.armed:
            logger.info("disarmed (%s)", why)
        self.armed = False
        self._ground_since = None
        if self.mode.behaviour is Behaviour.TAKEOFF:
            self._enter(self.flavour.mode_by_name("AUTO_LOITER"))

    # ------------------------------------------------------------------ commands

    def _for_me(self, msg: Message) -> bool:
        return (msg.target_system in (0, self.config.sysid)
                and msg.target_component in (0, self.config.compid))

    @staticmethod
    def _normalise(msg: Message, src: tuple[int, int]) -> _Command:
        if msg.get_type() == "COMMAND_INT":
            x, y = msg.x, msg.y
            p5 = x * 1e-7 if msg.frame != mav.MAV_FRAME_MISSION else float(x)
            p6 = y * 1e-7 if msg.frame != mav.MAV_FRAME_MISSION else float(y)
            p = (msg.param1, msg.param2, msg.param3, msg.param4, p5, p6, msg.z)
            return _Command(msg.command, p, msg.frame, src)
        p = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6,
             msg.param7)
        return _Command(msg.command, p, None, src)

    def _command(self, cmd: _Command) -> list[Message]:
        handler = _COMMAND_HANDLERS.get(cmd.command)
        if handler is None:
            result, extra = mav.MAV_RESULT_UNSUPPORTED, []
        else:
            result, extra = getattr(self, handler)(cmd)
        logger.debug("command %s %s from %s: %s", _command_name(cmd.command),
                     ", ".join(f"{v:g}" for v in cmd.p), cmd.src,
                     mav.enums["MAV_RESULT"][result].name)
        ack = mav.MAVLink_command_ack_message(cmd.command, result, 0, 0, cmd.src[0], cmd.src[1])
        return [ack, *extra]

    def _refuse(self, text: str, result: int = mav.MAV_RESULT_FAILED,
                severity: int = mav.MAV_SEVERITY_CRITICAL) -> tuple[int, list[Message]]:
        logger.info("refused: %s", text)
        return result, [self._statustext(severity, text)]

    def _cmd_arm_disarm(self, cmd: _Command) -> tuple[int, list[Message]]:
        force = cmd.i(1) == _FORCE_MAGIC
        if cmd.i(0) == 1:
            reason = self._arm(force)
            if reason is not None:
                return self._refuse(reason)
            return mav.MAV_RESULT_ACCEPTED, []
        if not self.body.landed and not force:
            return self._refuse("Disarm: vehicle is flying")
        self._disarm("commanded")
        return mav.MAV_RESULT_ACCEPTED, []

    def _cmd_takeoff(self, cmd: _Command) -> tuple[int, list[Message]]:
        if not self.armed:
            return self._refuse("Takeoff: vehicle not armed")
        if not self.body.landed:
            return self._refuse("Takeoff: already flying")
        if self.flavour.name == "px4":
            # PX4: param7 is AMSL (NaN: its default height); it switches to AUTO_TAKEOFF.
            alt = cmd.p[6]
            target = (self.body.alt_m + self.flavour.takeoff_altitude_m if math.isnan(alt)
                      else float(alt))
            self._enter(self.flavour.mode_by_name("AUTO_TAKEOFF"))
            self._takeoff_alt = max(target, self.body.ground_alt_m + 1.0)
            self._hold = None
            return mav.MAV_RESULT_ACCEPTED, []
        # ArduPilot: only in GUIDED; param7 is the altitude above home.
        if self.mode.behaviour is not Behaviour.GUIDED:
            return self._refuse("Takeoff: mode does not support takeoff")
        height = cmd.p[6] if not math.isnan(cmd.p[6]) else self.flavour.takeoff_altitude_m
        self._guided = (self.body.east_m, self.body.north_m, self.home[2] + max(height, 1.0))
        return mav.MAV_RESULT_ACCEPTED, []

    def _cmd_do_set_mode(self, cmd: _Command) -> tuple[int, list[Message]]:
        if not cmd.i(0) & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return self._refuse("Mode change failed: only custom modes are supported")
        mode = self.flavour.mode_from_command(cmd.i(1), cmd.i(2))
        return self._change_mode(mode, f"{cmd.i(1)}/{cmd.i(2)}")

    def _change_mode(self, mode: Mode | None, asked: str) -> tuple[int, list[Message]]:
        if mode is None:
            return self._refuse(f"Mode change failed: unknown mode {asked}")
        reason = self._try_mode(mode)
        if reason is not None:
            return self._refuse(reason)
        return mav.MAV_RESULT_ACCEPTED, []

    def _set_mode_message(self, msg: Message, src: tuple[int, int]) -> list[Message]:
        # ArduPilot acknowledges SET_MODE with a COMMAND_ACK whose command is the message id.
        if msg.base_mode & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            result, extra = self._change_mode(self.flavour.mode_by_custom(msg.custom_mode),
                                              str(msg.custom_mode))
        else:
            result, extra = self._refuse("Mode change failed: only custom modes are supported")
        ack = mav.MAVLink_command_ack_message(mav.MAVLINK_MSG_ID_SET_MODE, result, 0, 0,
                                              src[0], src[1])
        return [ack, *extra]

    def _cmd_mission_start(self, cmd: _Command) -> tuple[int, list[Message]]:
        first = cmd.i(0)
        if first > 0 and not self.server.set_current(first):
            return self._refuse(f"Mission start: item {first} not in list")
        result, extra = self._change_mode(self.flavour.mode_for(Behaviour.MISSION), "mission")
        if result == mav.MAV_RESULT_ACCEPTED:
            self.navigator.start()
            self._update_mission_state()
        return result, extra

    def _cmd_set_mission_current(self, cmd: _Command) -> tuple[int, list[Message]]:
        if not self.flavour.set_current_command:
            return mav.MAV_RESULT_UNSUPPORTED, []  # PX4 1.18: use MISSION_SET_CURRENT
        seq = cmd.i(0, default=-1)
        if not self.server.set_current(seq):
            return self._refuse(f"Mission item {seq} not in list")
        self._current_item_set()
        return mav.MAV_RESULT_ACCEPTED, [self._mission_current(force=True)]

    def _current_item_set(self) -> None:
        self.navigator.current_item_set()
        self._update_mission_state()

    def _cmd_rtl(self, cmd: _Command) -> tuple[int, list[Message]]:
        return self._change_mode(self.flavour.mode_for(Behaviour.RTL), "RTL")

    def _cmd_land(self, cmd: _Command) -> tuple[int, list[Message]]:
        return self._change_mode(self.flavour.mode_for(Behaviour.LAND), "LAND")

    def _cmd_change_speed(self, cmd: _Command) -> tuple[int, list[Message]]:
        if cmd.p[1] not in SPEED_M_S:
            return self._refuse(f"Change speed: {cmd.p[1]:g} m/s is not a speed")
        self.limits = FlightLimits(**{**self.limits.__dict__, "speed_m_s": float(cmd.p[1])})
        self.navigator.speed_m_s = None
        return mav.MAV_RESULT_ACCEPTED, []

    def _cmd_reposition(self, cmd: _Command) -> tuple[int, list[Message]]:
        if self.body.landed:
            return self._refuse("Reposition: vehicle is on the ground")
        target = self._target_from(cmd.p[4], cmd.p[5], cmd.p[6], cmd.frame)
        if cmd.p[0] in SPEED_M_S:  # -1 (or 0, NaN): keep the speed
            self.limits = FlightLimits(**{**self.limits.__dict__, "speed_m_s": float(cmd.p[0])})
        if self.flavour.name == "px4":
            self._enter(self.flavour.mode_by_name("AUTO_LOITER"))
            self._hold = target
            return mav.MAV_RESULT_ACCEPTED, []
        if self.mode.behaviour is not Behaviour.GUIDED:
            if not cmd.i(1) & mav.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE:
                return self._refuse("Reposition: not in GUIDED")
            self._enter(self.flavour.mode_for(Behaviour.GUIDED))
        self._guided = target
        return mav.MAV_RESULT_ACCEPTED, []

    def _cmd_request_message(self, cmd: _Command) -> tuple[int, list[Message]]:
        msg_id = cmd.i(0, default=-1)
        msg = self._build(msg_id)
        if msg is None:
            if msg_id == mav.MAVLINK_MSG_ID_HOME_POSITION:
                return self.flavour.no_home_result, []  # no home until it may arm
            return mav.MAV_RESULT_FAILED, []
        return mav.MAV_RESULT_ACCEPTED, [msg]

    def _cmd_autopilot_capabilities(self, cmd: _Command) -> tuple[int, list[Message]]:
        return mav.MAV_RESULT_ACCEPTED, [self._autopilot_version()]

    def _cmd_get_home(self, cmd: _Command) -> tuple[int, list[Message]]:
        msg = self._home_position()
        if msg is None:
            return self.flavour.no_home_result, []
        return mav.MAV_RESULT_ACCEPTED, [msg]

    def _cmd_set_message_interval(self, cmd: _Command) -> tuple[int, list[Message]]:
        msg_id, interval_us = cmd.i(0, default=-1), cmd.i(1)
        if msg_id not in STREAMABLE:
            return mav.MAV_RESULT_FAILED, []
        if interval_us < 0:
            self.streams.set_interval(msg_id, None)
        elif interval_us == 0:
            self.streams.reset(msg_id)
        else:
            self.streams.set_interval(msg_id, interval_us * 1e-6)
        return mav.MAV_RESULT_ACCEPTED, []

    def _cmd_get_message_interval(self, cmd: _Command) -> tuple[int, list[Message]]:
        msg_id = cmd.i(0, default=-1)
        if msg_id == mav.MAVLINK_MSG_ID_HEARTBEAT:
            interval_us = int(self.config.heartbeat_period_s * 1e6)
        elif msg_id in STREAMABLE:
            interval = self.streams.interval(msg_id)
            interval_us = -1 if interval is None else int(interval * 1e6)
        else:
            interval_us = 0
        return mav.MAV_RESULT_ACCEPTED, [mav.MAVLink_message_interval_message(msg_id,
                                                                              interval_us)]

    # ------------------------------------------------------------------ steering

    def _target_from(self, lat: float, lon: float, alt: float,
                     frame: int | None) -> tuple[float, float, float]:
        if math.isnan(lat) or math.isnan(lon) or (lat == 0 and lon == 0):
            e, n = self.body.east_m, self.body.north_m
        else:
            e, n = self.frame.to_local(lat, lon)
        if math.isnan(alt):
            a = self.body.alt_m
        elif frame in (mav.MAV_FRAME_GLOBAL, mav.MAV_FRAME_GLOBAL_INT):
            a = alt
        elif frame in (mav.MAV_FRAME_GLOBAL_TERRAIN_ALT, mav.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT):
            a = self.body.ground_alt_m + alt
        else:
            a = self.home[2] + alt
        return e, n, max(a, self.body.ground_alt_m + 0.5)

    def _position_target(self, msg: Message) -> None:
        ignore_position = (mav.POSITION_TARGET_TYPEMASK_X_IGNORE
                           | mav.POSITION_TARGET_TYPEMASK_Y_IGNORE
                           | mav.POSITION_TARGET_TYPEMASK_Z_IGNORE)
        if msg.type_mask & ignore_position == ignore_position:
            return  # velocity or acceleration targets are not simulated
        target = self._target_from(msg.lat_int * 1e-7, msg.lon_int * 1e-7, msg.alt,
                                   msg.coordinate_frame)
        if self.flavour.name == "px4":
            self._offboard_setpoint_link_s = self._link_now
            if self.mode.behaviour is Behaviour.GUIDED and not self.body.landed:
                self._guided = target
            return
        if self.mode.behaviour is Behaviour.GUIDED and not self.body.landed:
            self._guided = target

    def _request_data_stream(self, msg: Message) -> None:
        group = DATA_STREAM_GROUPS.get(msg.req_stream_id)
        if group is None:
            return
        for msg_id in group:
            if msg.start_stop and msg.req_message_rate > 0:
                self.streams.set_rate_hz(msg_id, msg.req_message_rate)
            else:
                self.streams.set_interval(msg_id, None)

    def _rc_override(self, msg: Message) -> None:
        now = self._sim_s
        moved = False
        for ch in range(1, _RC_OVERRIDE_CHANNELS + 1):
            value = getattr(msg, f"chan{ch}_raw")
            if value == _RC_UNCHANGED:
                continue
            if value == _RC_RELEASE:
                self._rc_us.pop(ch, None)
                continue
            before = self._rc_us.get(ch)
            self._rc_us[ch] = (value, now)
            takeover_us = self.flavour.stick_takeover_us
            if (ch in _STICK_CHANNELS and takeover_us is not None
                    and abs(value - _RC_CENTRE_US) > takeover_us
                    and (before is None or before[0] != value)):
                moved = True
        if moved:
            self._stick_takeover()

    def _stick_takeover(self) -> None:
        # PX4's COM_RC_OVERRIDE: sticks moved in an auto mode give the pilot Position mode.
        flavour = self.flavour
        if (not self.armed or flavour.stick_takeover_mode is None
                or self.mode.name not in flavour.stick_takeover_modes):
            return
        reason = self._try_mode(flavour.mode_by_name(flavour.stick_takeover_mode))
        if reason is None:
            self._text(mav.MAV_SEVERITY_INFO, "Pilot took over using sticks")
        else:
            logger.info("stick takeover refused: %s", reason)

    def _rc_step(self) -> None:
        """Lapse old overrides; read ArduPilot's flight-mode switch (debounced)."""
        if not self._rc_us:
            return
        now = self._sim_s
        timeout = self.flavour.rc_override_timeout_s
        for ch, (_us, set_s) in list(self._rc_us.items()):
            if now - set_s > timeout:
                del self._rc_us[ch]  # back to the radio, and there is none
        ch = self.flavour.mode_channel
        if ch is None or ch not in self._rc_us:
            return
        position = self.flavour.mode_switch_position(self._rc_us[ch][0])
        if position is None or position == self._switch_position:
            self._switch_pending = None
            return
        if self._switch_pending is None or self._switch_pending[0] != position:
            self._switch_pending = (position, now)
            return
        if now - self._switch_pending[1] < _MODE_SWITCH_DEBOUNCE_S - 1e-9:
            return
        # A new position, held long enough: the mode changes once, not at every message.
        self._switch_position = position
        self._switch_pending = None
        mode = self.flavour.mode_by_name(self.flavour.mode_slots[position])
        reason = self._try_mode(mode)
        if reason is not None:
            self._text(mav.MAV_SEVERITY_WARNING, reason)
        else:
            logger.info("mode switch position %d: %s", position + 1, mode.name)

    # ------------------------------------------------------------------ messages

    def _drain(self, out: list[Message]) -> list[Message]:
        msgs = self._outbox + out
        self._outbox = []
        for msg in msgs:
            if msg.get_type() == "MISSION_CURRENT":  # already said: do not say it twice
                self._last_mission_current = (msg.seq, msg.total, msg.mission_state)
        current = self._mission_current(force=False)
        if current is not None:
            msgs.append(current)
        return msgs

    def _text(self, severity: int, text: str) -> None:
        self._outbox.append(self._statustext(severity, text))

    @staticmethod
    def _statustext(severity: int, text: str) -> Message:
        return mav.MAVLink_statustext_message(severity, text.encode()[:50], 0, 0)

    def _mission_current(self, *, force: bool) -> Message | None:
        msg = self.server.mission_current_message()
        key = (msg.seq, msg.total, msg.mission_state)
        if not force and key == self._last_mission_current:
            return None
        self._last_mission_current = key
        return msg

    def _build(self, msg_id: int) -> Message | None:
        builders = {
            mav.MAVLINK_MSG_ID_HEARTBEAT: self._heartbeat,
            mav.MAVLINK_MSG_ID_SYS_STATUS: self._sys_status,
            mav.MAVLINK_MSG_ID_GPS_RAW_INT: self._gps_raw_int,
            mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: self._global_position_int,
            mav.MAVLINK_MSG_ID_ATTITUDE: self._attitude,
            mav.MAVLINK_MSG_ID_VFR_HUD: self._vfr_hud,
            mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: self._extended_sys_state,
            mav.MAVLINK_MSG_ID_MISSION_CURRENT: self.server.mission_current_message,
            mav.MAVLINK_MSG_ID_HOME_POSITION: self._home_position,
            mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION: self._autopilot_version,
        }
        builder = builders.get(msg_id)
        return builder() if builder is not None else None

    def _geodetic(self) -> tuple[float, float]:
        if self._geo_cache is None or self._geo_cache[0] != self._steps:
            self._geo_cache = (self._steps, self.frame.to_geodetic(self.body.east_m,
                                                                   self.body.north_m))
        return self._geo_cache[1]

    def _time_boot_ms(self) -> int:
        return int(self._sim_s * 1000) & 0xFFFFFFFF

    def _heartbeat(self) -> Message:
        base = (mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mav.MAV_MODE_FLAG_STABILIZE_ENABLED
                | mav.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED)
        if self.mode.behaviour not in (Behaviour.HOLD,):
            base |= mav.MAV_MODE_FLAG_GUIDED_ENABLED
        if self.armed:
            base |= mav.MAV_MODE_FLAG_SAFETY_ARMED
        status = mav.MAV_STATE_ACTIVE if self.armed else mav.MAV_STATE_STANDBY
        return mav.MAVLink_heartbeat_message(mav.MAV_TYPE_QUADROTOR, self.flavour.autopilot,
                                             base, self.mode.custom_mode, status, 3)

    def _sys_status(self) -> Message:
        health = _SENSORS if self.has_fix else _SENSORS & ~_NEEDS_FIX
        return mav.MAVLink_sys_status_message(_SENSORS, _SENSORS, health, 200, 12600, -1, 100,
                                              0, 0, 0, 0, 0, 0, 0, 0, 0)

    def _gps_raw_int(self) -> Message:
        if not self.has_fix:
            # No fix: nothing known, the accuracies and course "unknown".
            return mav.MAVLink_gps_raw_int_message(
                int(self._sim_s * 1e6), mav.GPS_FIX_TYPE_NO_FIX, 0, 0, 0, _UINT16_MAX,
                _UINT16_MAX, 0, _UINT16_MAX, 0, 0, 0, 0, 0, 0, 0)
        lat, lon = self._geodetic()
        ve, vn, _ = self.body.velocity_m_s
        return mav.MAVLink_gps_raw_int_message(
            int(self._sim_s * 1e6), mav.GPS_FIX_TYPE_3D_FIX, round(lat * 1e7), round(lon * 1e7),
            round(self.body.alt_m * 1000), 80, 120, round(math.hypot(ve, vn) * 100),
            round(self.body.heading_deg * 100) % 36000, 12,
            round(self.body.alt_m * 1000), 500, 800, 100, 0, 0)

    def _global_position_int(self) -> Message:
        # Without the GPS fix both autopilots say latitude and longitude 0; the barometer
        # still gives the altitudes.
        lat, lon = self._geodetic() if self.has_fix else (0.0, 0.0)
        ve, vn, vu = self.body.velocity_m_s
        return mav.MAVLink_global_position_int_message(
            self._time_boot_ms(), round(lat * 1e7), round(lon * 1e7),
            round(self.body.alt_m * 1000), round(self.relative_altitude_m * 1000),
            round(vn * 100), round(ve * 100), round(-vu * 100),
            round(self.body.heading_deg * 100) % 36000)

    def _attitude(self) -> Message:
        yaw = math.radians(self.body.heading_deg)
        yaw = yaw - 2 * math.pi if yaw > math.pi else yaw
        return mav.MAVLink_attitude_message(self._time_boot_ms(), 0.0, 0.0, yaw, 0.0, 0.0, 0.0)

    def _vfr_hud(self) -> Message:
        ve, vn, vu = self.body.velocity_m_s
        speed = math.hypot(ve, vn)
        throttle = 0 if self.body.landed else 50
        return mav.MAVLink_vfr_hud_message(speed, speed, round(self.body.heading_deg) % 360,
                                           throttle, self.body.alt_m, vu)

    def _extended_sys_state(self) -> Message:
        if self.body.landed:
            state = mav.MAV_LANDED_STATE_ON_GROUND
        elif (self.mode.behaviour in (Behaviour.LAND, Behaviour.RTL)
              and self.body.velocity_m_s[2] < -0.1):
            state = mav.MAV_LANDED_STATE_LANDING
        elif self.body.height_m < 1.0 and self.body.velocity_m_s[2] > 0.1:
            state = mav.MAV_LANDED_STATE_TAKEOFF
        else:
            state = mav.MAV_LANDED_STATE_IN_AIR
        return mav.MAVLink_extended_sys_state_message(mav.MAV_VTOL_STATE_MC, state)

    def _home_position(self) -> Message | None:
        if not self.ready:
            return None  # no home until it may arm
        lat, lon, alt = self.home_position
        he, hn, ha = self.home
        return mav.MAVLink_home_position_message(
            round(lat * 1e7), round(lon * 1e7), round(alt * 1000), hn, he, -(ha - self.frame.altitude_m),
            [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, int(self._sim_s * 1e6))

    def _autopilot_version(self) -> Message:
        return mav.MAVLink_autopilot_version_message(
            _CAPABILITIES, _SW_VERSION[self.flavour.name], 0, 0, 0, [0] * 8, [0] * 8, [0] * 8,
            0, 0, self.config.sysid, [0] * 18)

    def _emit_sample(self) -> None:
        if self._on_step is None:
            return
        lat, lon = self._geodetic()
        self._on_step(TrackSample(
            t_s=round(self._sim_s, 6), latitude_deg=lat, longitude_deg=lon,
            altitude_m=self.body.alt_m, relative_altitude_m=self.relative_altitude_m,
            east_m=self.body.east_m, north_m=self.body.north_m, mode=self.mode.name,
            armed=self.armed, landed=self.body.landed, seq=self.server.current_seq))


def _command_name(command: int) -> str:
    entry = mav.enums["MAV_CMD"].get(command)
    return entry.name if entry is not None else f"command {command}"


# The command dispatch table: MAV_CMD -> handler method.
_COMMAND_HANDLERS = {
    mav.MAV_CMD_COMPONENT_ARM_DISARM: "_cmd_arm_disarm",
    mav.MAV_CMD_NAV_TAKEOFF: "_cmd_takeoff",
    mav.MAV_CMD_DO_SET_MODE: "_cmd_do_set_mode",
    mav.MAV_CMD_MISSION_START: "_cmd_mission_start",
    mav.MAV_CMD_DO_SET_MISSION_CURRENT: "_cmd_set_mission_current",
    mav.MAV_CMD_NAV_RETURN_TO_LAUNCH: "_cmd_rtl",
    mav.MAV_CMD_NAV_LAND: "_cmd_land",
    mav.MAV_CMD_DO_CHANGE_SPEED: "_cmd_change_speed",
    mav.MAV_CMD_DO_REPOSITION: "_cmd_reposition",
    mav.MAV_CMD_REQUEST_MESSAGE: "_cmd_request_message",
    mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: "_cmd_autopilot_capabilities",
    mav.MAV_CMD_GET_HOME_POSITION: "_cmd_get_home",
    mav.MAV_CMD_SET_MESSAGE_INTERVAL: "_cmd_set_message_interval",
    mav.MAV_CMD_GET_MESSAGE_INTERVAL: "_cmd_get_message_interval",
}
