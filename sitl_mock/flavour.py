"""What differs between the ArduPilot-like and the PX4-like vehicle (see MAVLINK.md).

A :class:`Flavour` is a frozen table of conventions; the mission server, the command handler
and the navigator read it instead of testing the flavour's name. ArduPilot's flight-mode
channel (RC channel 5) selects one of six mode slots by its PWM, in ArduCopter's bands:

>>> ARDUPILOT.mode_by_name("AUTO").custom_mode, PX4.mode_by_name("AUTO_MISSION").custom_mode
(3, 67371008)
>>> [ARDUPILOT.mode_switch_position(pwm) for pwm in (1000, 1230, 1231, 1500, 1749, 1750)]
[0, 0, 1, 3, 4, 5]
>>> ARDUPILOT.mode_slots[3], PX4.mode_switch_position(1500)
('AUTO', None)
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

from .errors import ConfigError
from .mavlink import dialect as mav

__all__ = ["ARDUPILOT", "FLAVOURS", "PX4", "Behaviour", "Flavour", "Mode", "flavour_by_name"]


class Behaviour(enum.Enum):
    """What the vehicle does in a mode, whatever the flavour calls it."""

    HOLD = "hold"          # hover where it is (manual modes without a pilot, LOITER, Hold)
    MISSION = "mission"    # fly the stored mission (AUTO, Mission)
    GUIDED = "guided"      # go to the position target a companion sets (GUIDED, Offboard)
    TAKEOFF = "takeoff"    # climb to the takeoff altitude, then hold (PX4 Takeoff)
    RTL = "rtl"            # return home and land
    LAND = "land"          # land where it is


@dataclass(frozen=True)
class Mode:
    """A flight mode: its name, its HEARTBEAT custom_mode and its behaviour."""

    name: str
    custom_mode: int
    behaviour: Behaviour
    armable: bool = True


# Upper PWM bound (us) of each of ArduCopter's six flight-mode switch positions (read_6pos_switch).
_MODE_SWITCH_BANDS_US = (1230, 1360, 1490, 1620, 1749)
# RC inputs outside these (us) are errors, and the mode switch ignores them (RC_MIN/MAX_LIMIT_PWM).
_RC_VALID_US = (800, 2200)


def _px4_mode(main: int, sub: int = 0) -> int:
    # PX4 packs main_mode into bits 16-23 and sub_mode into bits 24-31 of custom_mode.
    return (main << 16) | (sub << 24)


@dataclass(frozen=True)
class Flavour:
    """The conventions of one autopilot family.

    The mission protocol's times are seconds of the link clock (see
    :mod:`sitl_mock.mission_server`); the vehicle's (readiness, auto-disarm, RC override) are
    seconds of the vehicle's own clock (see :mod:`sitl_mock.autopilot`).
    """

    name: str
    autopilot: int
    modes: tuple[Mode, ...]
    initial_mode: str
    # Mission protocol
    home_at_seq0: bool            # seq 0 of the mission is home, overwritten by the vehicle
    atomic_upload: bool           # a new plan replaces the old only once complete
    legacy_request: bool          # upload items are asked for with MISSION_REQUEST (40)
    request_interval_s: float     # re-request the expected item after this long
    give_up_after_s: float        # cancel an upload after this long without a good message
    download_frames_non_int: bool  # *_INT frames come back as their float-frame numbers
    altitude_step_m: float        # altitudes are stored at this resolution (0 = exact)
    bad_seq_ack: bool             # an unexpected item gets MISSION_ACK INVALID_SEQUENCE
    stateful_download: bool       # a download has a partner (others DENIED) and ends with its ACK
    # Flight
    rtl_altitude_m: float
    takeoff_altitude_m: float     # used when a takeoff command gives no altitude
    auto_disarm_s: float          # disarm after this long armed on the ground (0 = never)
    needs_takeoff_item: bool      # AUTO refused on the ground unless the mission starts with one
    streams_by_default: bool      # telemetry flows before anyone asks for it
    ready_after_s: float          # vehicle seconds from boot to the GPS fix (arming allowed)
    prearm_texts: tuple[str, ...]  # why arming is refused before that, in turn over the wait
    not_armable_text: str
    no_home_result: int           # COMMAND_ACK result of a home request before the fix
    # Mission in flight (MAVLINK.md, ArduCopter 4.7 and PX4 1.18 in their SITL)
    upload_resets_current: bool   # a completed upload makes item 0 current (PX4), in flight too
    set_current_command: bool     # MAV_CMD_DO_SET_MISSION_CURRENT works (PX4: UNSUPPORTED)
    restart_text: str | None      # said when the current waypoint changed under it (ArduPilot)
    complete_until_start: bool    # a finished mission stays done until MISSION_START or AUTO
    airborne_takeoff_flies_there: bool  # NAV_TAKEOFF in the air is flown to as a waypoint
    # RC_CHANNELS_OVERRIDE
    rc_override_timeout_s: float  # an overridden channel falls back after this (vehicle s)
    mode_channel: int | None      # RC channel of the flight-mode switch (ArduPilot FLTMODE_CH)
    mode_slots: tuple[str, ...]   # the modes of the six switch positions (FLTMODE1..6)
    stick_takeover_us: int | None  # a stick this far from 1500 us leaves an AUTO mode (PX4)
    stick_takeover_modes: frozenset[str]  # the modes the sticks take over from
    stick_takeover_mode: str | None  # ... into this one

    def mode_by_name(self, name: str) -> Mode:
        for mode in self.modes:
            if mode.name == name.upper():
                return mode
        raise ConfigError(f"{self.name} has no mode {name!r}; it has "
                          f"{', '.join(m.name for m in self.modes)}")

    def mode_by_custom(self, custom_mode: int) -> Mode | None:
        """The mode a custom_mode value names, or None."""
        if self.name == "px4":
            main = (custom_mode >> 16) & 0xFF
            sub = (custom_mode >> 24) & 0xFF if main == 4 else 0
            custom_mode = _px4_mode(main, sub)
        for mode in self.modes:
            if mode.custom_mode == custom_mode:
                return mode
        return None

    def mode_from_command(self, param2: int, param3: int) -> Mode | None:
        """The mode MAV_CMD_DO_SET_MODE asks for (param2 custom mode; PX4: param2 main, param3 sub)."""
        if self.name == "px4":
            return self.mode_by_custom(_px4_mode(int(param2), int(param3)))
        return self.mode_by_custom(int(param2))

    def mode_switch_position(self, pwm_us: int) -> int | None:
        """The flight-mode switch position (0-5) at ``pwm_us``; None without a switch or if
        the PWM is not a valid RC input."""
        if self.mode_channel is None or not _RC_VALID_US[0] < pwm_us < _RC_VALID_US[1]:
            return None
        return sum(pwm_us > upper for upper in _MODE_SWITCH_BANDS_US)

    def mode_for(self, behaviour: Behaviour) -> Mode:
        """The flavour's usual mode for a behaviour (the first in its table)."""
        for mode in self.modes:
            if mode.behaviour is behaviour:
                return mode
        raise ConfigError(f"{self.name} has no mode for {behaviour.value}")


ARDUPILOT = Flavour(
    name="ardupilot",
    autopilot=mav.MAV_AUTOPILOT_ARDUPILOTMEGA,
    # ArduCopter's mode numbers. AUTO, RTL and LAND cannot be armed in (AUTO_OPTIONS = 0).
    modes=(
        Mode("STABILIZE", 0, Behaviour.HOLD),
        Mode("ALT_HOLD", 2, Behaviour.HOLD),
        Mode("AUTO", 3, Behaviour.MISSION, armable=False),
        Mode("GUIDED", 4, Behaviour.GUIDED),
        Mode("LOITER", 5, Behaviour.HOLD),
        Mode("RTL", 6, Behaviour.RTL, armable=False),
        Mode("LAND", 9, Behaviour.LAND, armable=False),
        Mode("POSHOLD", 16, Behaviour.HOLD),
        Mode("BRAKE", 17, Behaviour.HOLD),
    ),
    initial_mode="STABILIZE",
    home_at_seq0=True,
    atomic_upload=False,
    legacy_request=True,
    request_interval_s=1.0,
    give_up_after_s=8.0,
    download_frames_non_int=True,
    altitude_step_m=0.01,
    bad_seq_ack=True,
    stateful_download=False,
    rtl_altitude_m=15.0,
    takeoff_altitude_m=2.5,
    auto_disarm_s=10.0,
    needs_takeoff_item=True,
    streams_by_default=False,
    # About 20 s in ArduCopter 4.7's SITL. Its pre-arm checks fail first (no position), then,
    # those passed, the arming checks (no home yet).
    ready_after_s=20.0,
    prearm_texts=("PreArm: Need Position Estimate", "Arm: AHRS: waiting for home"),
    not_armable_text="Arm: Mode not armable",
    no_home_result=mav.MAV_RESULT_FAILED,
    upload_resets_current=False,
    set_current_command=True,
    restart_text="Auto mission changed, restarted command",
    complete_until_start=True,
    airborne_takeoff_flies_there=False,
    rc_override_timeout_s=3.0,      # RC_OVERRIDE_TIME
    mode_channel=5,
    mode_slots=("STABILIZE", "ALT_HOLD", "LOITER", "AUTO", "RTL", "LAND"),
    stick_takeover_us=None,
    stick_takeover_modes=frozenset(),
    stick_takeover_mode=None,
)

PX4 = Flavour(
    name="px4",
    autopilot=mav.MAV_AUTOPILOT_PX4,
    modes=(
        Mode("AUTO_LOITER", _px4_mode(4, 3), Behaviour.HOLD),
        Mode("AUTO_MISSION", _px4_mode(4, 4), Behaviour.MISSION),
        Mode("OFFBOARD", _px4_mode(6), Behaviour.GUIDED),
        Mode("AUTO_TAKEOFF", _px4_mode(4, 2), Behaviour.TAKEOFF),
        Mode("AUTO_RTL", _px4_mode(4, 5), Behaviour.RTL, armable=False),
        Mode("AUTO_LAND", _px4_mode(4, 6), Behaviour.LAND, armable=False),
        Mode("MANUAL", _px4_mode(1), Behaviour.HOLD),
        Mode("ALTCTL", _px4_mode(2), Behaviour.HOLD),
        Mode("POSCTL", _px4_mode(3), Behaviour.HOLD),
        Mode("STABILIZED", _px4_mode(7), Behaviour.HOLD),
    ),
    initial_mode="AUTO_LOITER",
    home_at_seq0=False,
    atomic_upload=True,
    legacy_request=False,
    request_interval_s=0.25,
    give_up_after_s=5.0,
    download_frames_non_int=False,
    altitude_step_m=0.0,
    bad_seq_ack=False,
    stateful_download=True,
    rtl_altitude_m=60.0,
    takeoff_altitude_m=2.5,
    auto_disarm_s=10.0,
    needs_takeoff_item=False,
    streams_by_default=True,
    ready_after_s=5.0,              # "a few seconds" in PX4 1.18's SITL
    prearm_texts=("Preflight Fail: heading estimate not stable",),
    not_armable_text="Arming denied: not possible in this flight mode",
    no_home_result=mav.MAV_RESULT_TEMPORARILY_REJECTED,
    upload_resets_current=True,
    set_current_command=False,
    restart_text=None,
    complete_until_start=False,
    airborne_takeoff_flies_there=True,
    rc_override_timeout_s=0.5,      # COM_RC_LOSS_T
    mode_channel=None,
    mode_slots=(),
    stick_takeover_us=100,          # COM_RC_OVERRIDE: auto modes give way to the sticks
    stick_takeover_modes=frozenset({"AUTO_LOITER", "AUTO_MISSION", "AUTO_TAKEOFF", "AUTO_RTL",
                                    "AUTO_LAND"}),
    stick_takeover_mode="POSCTL",
)

FLAVOURS = {f.name: f for f in (ARDUPILOT, PX4)}


def flavour_by_name(name: str | Flavour) -> Flavour:
    """``"ardupilot"`` or ``"px4"`` (or a :class:`Flavour`, returned as is)."""
    if isinstance(name, Flavour):
        return name
    try:
        return FLAVOURS[name.lower()]
    except KeyError:
        raise ConfigError(f"unknown flavour {name!r}; choose one of {', '.join(FLAVOURS)}") from None
