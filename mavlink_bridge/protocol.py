"""MAVLink mission-protocol vocabulary as plain Python: enums, the mission item, the messages.

Nothing here imports pymavlink. The state machines (:mod:`mavlink_bridge.transfer`) and the
mission builders speak these types; :mod:`mavlink_bridge.link` is the one place that turns them
into pymavlink messages and bytes and back.

This is the one module of the bridge that defines protocol constants. The enums carry the
values and the names of MAVLink's ``common.xml`` (``MissionType.FENCE`` is
``MAV_MISSION_TYPE_FENCE``; the tests check every member against pymavlink's dialect), and what
is derived from them (mission-type names, the global frames) is derived here, once. The mock
autopilot, which must not import the bridge, takes the same names from the dialect itself.

Floating-point fields that MAVLink carries as ``float`` (``param1..4``, ``z``) are stored rounded to
float32, so an item equals the copy of itself that comes back from a vehicle.

>>> item = MissionItem(seq=1, frame=Frame.GLOBAL_RELATIVE_ALT_INT, command=Cmd.NAV_WAYPOINT,
...                    x=473977420, y=85455940, z=20.1)
>>> item.z == float(np.float32(20.1)), item.lat_deg
(True, 47.397742)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from enum import Enum, IntEnum
from typing import Any

import numpy as np

from .errors import BridgeInputError

__all__ = [
    "GLOBAL_FRAMES",
    "LOCATION_COMMANDS",
    "MISSION_TYPE_NAMES",
    "RELATIVE_FRAMES",
    "Cmd",
    "CommandAck",
    "CommandLong",
    "ExtendedSysState",
    "Flavour",
    "Frame",
    "GlobalPositionInt",
    "GpsRawInt",
    "Heartbeat",
    "HomePosition",
    "LandedState",
    "MavAutopilot",
    "MavResult",
    "MavType",
    "Message",
    "MissionAck",
    "MissionClearAll",
    "MissionCount",
    "MissionCurrent",
    "MissionItem",
    "MissionItemInt",
    "MissionItemReached",
    "MissionRequest",
    "MissionRequestList",
    "MissionResult",
    "MissionSetCurrent",
    "MissionState",
    "MissionType",
    "MsgId",
    "StatusText",
    "Timesync",
    "Unknown",
    "int_frame",
    "mav_result_name",
    "mission_type_name",
    "result_name",
]


class MissionType(IntEnum):
    """MAV_MISSION_TYPE: each type is stored separately on the vehicle; ALL is for clear only."""

    MISSION = 0
    FENCE = 1
    RALLY = 2
    ALL = 255

    @property
    def label(self) -> str:
        """What messages call it: "mission", "fence", "rally", "all mission types"."""
        return "all mission types" if self is MissionType.ALL else self.name.lower()


#: mission_type -> its name in messages ("fence" for 1).
MISSION_TYPE_NAMES: dict[int, str] = {int(t): t.label for t in MissionType}


def mission_type_name(mission_type: int) -> str:
    """``fence`` for 1; ``type 7`` for a number MAVLink does not define."""
    return MISSION_TYPE_NAMES.get(int(mission_type), f"type {mission_type}")


class MissionState(IntEnum):
    """MISSION_STATE of MISSION_CURRENT."""

    UNKNOWN = 0
    NO_MISSION = 1
    NOT_STARTED = 2
    ACTIVE = 3
    PAUSED = 4
    COMPLETE = 5


class LandedState(IntEnum):
    """MAV_LANDED_STATE of EXTENDED_SYS_STATE."""

    UNDEFINED = 0
    ON_GROUND = 1
    IN_AIR = 2
    TAKEOFF = 3
    LANDING = 4


class MsgId(IntEnum):
    """Message ids this project asks a vehicle to stream (MAV_CMD_SET_MESSAGE_INTERVAL)."""

    SYS_STATUS = 1
    GPS_RAW_INT = 24
    GLOBAL_POSITION_INT = 33
    MISSION_CURRENT = 42
    MISSION_ITEM_REACHED = 46
    HOME_POSITION = 242
    EXTENDED_SYS_STATE = 245


class MissionResult(IntEnum):
    """MAV_MISSION_RESULT."""

    ACCEPTED = 0
    ERROR = 1
    UNSUPPORTED_FRAME = 2
    UNSUPPORTED = 3
    NO_SPACE = 4
    INVALID = 5
    INVALID_PARAM1 = 6
    INVALID_PARAM2 = 7
    INVALID_PARAM3 = 8
    INVALID_PARAM4 = 9
    INVALID_PARAM5_X = 10
    INVALID_PARAM6_Y = 11
    INVALID_PARAM7 = 12
    INVALID_SEQUENCE = 13
    DENIED = 14
    OPERATION_CANCELLED = 15


def result_name(code: int) -> str:
    """``MAV_MISSION_DENIED`` for 14; the number itself for a code this module does not know."""
    try:
        return f"MAV_MISSION_{MissionResult(code).name}"
    except ValueError:
        return f"MAV_MISSION_RESULT {code}"


class Frame(IntEnum):
    """MAV_FRAME (the ones missions use)."""

    GLOBAL = 0
    LOCAL_NED = 1
    MISSION = 2
    GLOBAL_RELATIVE_ALT = 3
    LOCAL_ENU = 4
    GLOBAL_INT = 5
    GLOBAL_RELATIVE_ALT_INT = 6
    GLOBAL_TERRAIN_ALT = 10
    GLOBAL_TERRAIN_ALT_INT = 11


#: Frames whose x/y are latitude/longitude in degE7 (in MISSION_ITEM_INT).
GLOBAL_FRAMES = frozenset({Frame.GLOBAL, Frame.GLOBAL_RELATIVE_ALT, Frame.GLOBAL_INT,
                           Frame.GLOBAL_RELATIVE_ALT_INT, Frame.GLOBAL_TERRAIN_ALT,
                           Frame.GLOBAL_TERRAIN_ALT_INT})
#: Frames whose z is above home (or terrain), not above mean sea level.
RELATIVE_FRAMES = frozenset({Frame.GLOBAL_RELATIVE_ALT, Frame.GLOBAL_RELATIVE_ALT_INT,
                             Frame.GLOBAL_TERRAIN_ALT, Frame.GLOBAL_TERRAIN_ALT_INT})

_INT_OF = {Frame.GLOBAL: Frame.GLOBAL_INT, Frame.GLOBAL_RELATIVE_ALT: Frame.GLOBAL_RELATIVE_ALT_INT,
           Frame.GLOBAL_TERRAIN_ALT: Frame.GLOBAL_TERRAIN_ALT_INT}


def int_frame(frame: int) -> int:
    """The ``_INT`` twin of a global frame (ArduPilot answers 3 for 6, 0 for 5); others as given."""
    return int(_INT_OF.get(int(frame), frame))


class Cmd(IntEnum):
    """The MAV_CMD values this project sends or reads."""

    NAV_WAYPOINT = 16
    NAV_LOITER_UNLIM = 17
    NAV_RETURN_TO_LAUNCH = 20
    NAV_LAND = 21
    NAV_TAKEOFF = 22
    NAV_LOITER_TIME = 19
    DO_SET_MODE = 176
    DO_CHANGE_SPEED = 178
    DO_SET_MISSION_CURRENT = 224
    COMPONENT_ARM_DISARM = 400
    MISSION_START = 300
    GET_HOME_POSITION = 410
    SET_MESSAGE_INTERVAL = 511
    REQUEST_MESSAGE = 512
    NAV_FENCE_RETURN_POINT = 5000
    NAV_FENCE_POLYGON_VERTEX_INCLUSION = 5001
    NAV_FENCE_POLYGON_VERTEX_EXCLUSION = 5002
    NAV_FENCE_CIRCLE_INCLUSION = 5003
    NAV_FENCE_CIRCLE_EXCLUSION = 5004
    NAV_RALLY_POINT = 5100


#: Commands whose x/y/z are a position (the rest carry 0 there and any frame).
LOCATION_COMMANDS = frozenset({16, 17, 18, 19, 21, 22, 31, 82, 5000, 5001, 5002, 5003, 5004,
                               5100})


class MavResult(IntEnum):
    """MAV_RESULT of COMMAND_ACK."""

    ACCEPTED = 0
    TEMPORARILY_REJECTED = 1
    DENIED = 2
    UNSUPPORTED = 3
    FAILED = 4
    IN_PROGRESS = 5
    CANCELLED = 6


def mav_result_name(code: int) -> str:
    """``MAV_RESULT_FAILED`` for 4; the number itself for a code this module does not know."""
    try:
        return f"MAV_RESULT_{MavResult(code).name}"
    except ValueError:
        return f"MAV_RESULT {code}"


class MavType(IntEnum):
    """MAV_TYPE (of a HEARTBEAT)."""

    GENERIC = 0
    FIXED_WING = 1
    QUADROTOR = 2
    GCS = 6
    ONBOARD_CONTROLLER = 18


class MavAutopilot(IntEnum):
    """MAV_AUTOPILOT (of a HEARTBEAT); INVALID: not an autopilot (a GCS, a companion)."""

    GENERIC = 0
    ARDUPILOTMEGA = 3
    INVALID = 8
    PX4 = 12


class Flavour(str, Enum):
    """The autopilot family whose mission conventions apply (MAVLINK.md).

    A str enum, so that the strings of the CLI (``--flavour px4``) and of state files are
    flavours as they are: ``Flavour("px4") is Flavour.PX4`` and ``Flavour.PX4 == "px4"``. The
    conventions are properties, so that code asks ``flavour.home_at_seq0`` rather than testing
    names.

    >>> Flavour.of_autopilot(MavAutopilot.ARDUPILOTMEGA), f"{Flavour.PX4}"
    (<Flavour.ARDUPILOT: 'ardupilot'>, 'px4')
    >>> Flavour("ardupilot").home_at_seq0, Flavour.PX4.atomic_upload
    (True, True)
    """

    ARDUPILOT = "ardupilot"
    PX4 = "px4"

    # Printed, formatted and hashed as the plain string (Python 3.11 prints "Flavour.PX4").
    __str__ = str.__str__
    __format__ = str.__format__
    __hash__ = str.__hash__

    @classmethod
    def of_autopilot(cls, autopilot: int) -> Flavour:
        """ARDUPILOT for MAV_AUTOPILOT_ARDUPILOTMEGA, PX4 for the rest (PX4 and generic
        autopilots keep no home slot in the mission)."""
        return cls.ARDUPILOT if autopilot == MavAutopilot.ARDUPILOTMEGA else cls.PX4

    @property
    def home_at_seq0(self) -> bool:
        """Seq 0 of the mission is the home slot, which the vehicle overwrites (ArduPilot)."""
        return self is Flavour.ARDUPILOT

    @property
    def atomic_upload(self) -> bool:
        """A new mission replaces the old one only once its upload completes (PX4)."""
        return self is Flavour.PX4

    @property
    def answers_any_request(self) -> bool:
        """Any item may be requested at any time, so a failed download can be resumed where it
        stopped (ArduPilot; PX4 wants seq 0 first)."""
        return self is Flavour.ARDUPILOT


def _f32(value: Any, what: str) -> float:
    try:
        f = float(value)
    except (TypeError, ValueError):
        raise BridgeInputError(f"{what}: expected a number, got {value!r}") from None
    if math.isinf(f) or (math.isfinite(f) and abs(f) > 3.4e38):
        raise BridgeInputError(f"{what}: {f!r} does not fit a float32")
    return float(np.float32(f))


def _uint(value: Any, what: str, bits: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise BridgeInputError(f"{what}: expected an integer, got {value!r}")
    v = int(value)
    if not 0 <= v < (1 << bits):
        raise BridgeInputError(f"{what}: {v} is outside [0, {(1 << bits) - 1}]")
    return v


def _int32(value: Any, what: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise BridgeInputError(f"{what}: expected an integer (degE7 or a raw int32), got {value!r}")
    v = int(value)
    if not -(1 << 31) <= v < (1 << 31):
        raise BridgeInputError(f"{what}: {v} does not fit an int32")
    return v


@dataclass(frozen=True, kw_only=True)
class MissionItem:
    """One MISSION_ITEM_INT as stored on a vehicle (the MAVLink field names, without targets).

    ``x``/``y`` are latitude/longitude in degE7 for global frames; ``z`` is metres (above home in
    the relative frames, AMSL in the others). Unused params are NaN where MAVLink says "unset"
    and 0 where a vehicle expects 0. Equality treats NaN as equal to NaN.
    """

    seq: int
    frame: int
    command: int
    current: int = 0
    autocontinue: int = 1
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: int = 0
    y: int = 0
    z: float = 0.0
    mission_type: int = MissionType.MISSION

    def __post_init__(self) -> None:
        where = f"mission item {self.seq!r}"
        set_ = object.__setattr__
        set_(self, "seq", _uint(self.seq, f"{where}: seq", 16))
        set_(self, "frame", _uint(self.frame, f"{where}: frame", 8))
        set_(self, "command", _uint(self.command, f"{where}: command", 16))
        set_(self, "current", _uint(self.current, f"{where}: current", 8))
        set_(self, "autocontinue", _uint(self.autocontinue, f"{where}: autocontinue", 8))
        set_(self, "mission_type", _uint(self.mission_type, f"{where}: mission_type", 8))
        for name in ("param1", "param2", "param3", "param4", "z"):
            set_(self, name, _f32(getattr(self, name), f"{where}: {name}"))
        set_(self, "x", _int32(self.x, f"{where}: x"))
        set_(self, "y", _int32(self.y, f"{where}: y"))

    @property
    def params(self) -> tuple[float, float, float, float]:
        return (self.param1, self.param2, self.param3, self.param4)

    @property
    def lat_deg(self) -> float:
        return self.x / 1e7

    @property
    def lon_deg(self) -> float:
        return self.y / 1e7

    @property
    def is_global(self) -> bool:
        return self.frame in GLOBAL_FRAMES

    def replace(self, **changes: Any) -> MissionItem:
        return replace(self, **changes)

    def as_dict(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in fields(self)}

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, MissionItem):
            return NotImplemented
        for f in fields(self):
            a, b = getattr(self, f.name), getattr(other, f.name)
            if a != b and not (isinstance(a, float) and isinstance(b, float)
                               and math.isnan(a) and math.isnan(b)):
                return False
        return True

    __hash__ = None  # type: ignore[assignment]


# -- messages ---------------------------------------------------------------------------------
# Only the fields the bridge uses. ``target_*`` is where a message goes; the link layer fills in
# the sender's ids. Messages are immutable values, compared by content.

@dataclass(frozen=True, kw_only=True)
class Message:
    """Base of the messages the state machines exchange."""


@dataclass(frozen=True, kw_only=True)
class MissionCount(Message):
    target_system: int
    target_component: int
    count: int
    mission_type: int = MissionType.MISSION


@dataclass(frozen=True, kw_only=True)
class MissionRequest(Message):
    """MISSION_REQUEST_INT, or the deprecated MISSION_REQUEST when ``legacy`` (ArduPilot)."""

    target_system: int
    target_component: int
    seq: int
    mission_type: int = MissionType.MISSION
    legacy: bool = False


@dataclass(frozen=True, kw_only=True)
class MissionItemInt(Message):
    """MISSION_ITEM_INT carrying ``item``. ``legacy``: it arrived as a float MISSION_ITEM."""

    target_system: int
    target_component: int
    item: MissionItem
    legacy: bool = False


@dataclass(frozen=True, kw_only=True)
class MissionAck(Message):
    target_system: int
    target_component: int
    type: int
    mission_type: int = MissionType.MISSION


@dataclass(frozen=True, kw_only=True)
class MissionRequestList(Message):
    target_system: int
    target_component: int
    mission_type: int = MissionType.MISSION


@dataclass(frozen=True, kw_only=True)
class MissionClearAll(Message):
    target_system: int
    target_component: int
    mission_type: int = MissionType.MISSION


@dataclass(frozen=True, kw_only=True)
class MissionSetCurrent(Message):
    """The deprecated MISSION_SET_CURRENT (still what many vehicles and mocks act on)."""

    target_system: int
    target_component: int
    seq: int


@dataclass(frozen=True, kw_only=True)
class MissionCurrent(Message):
    seq: int
    total: int = 0
    mission_state: int = 0


@dataclass(frozen=True, kw_only=True)
class CommandLong(Message):
    target_system: int
    target_component: int
    command: int
    confirmation: int = 0
    params: tuple[float, ...] = (0.0,) * 7

    def __post_init__(self) -> None:
        p = tuple(float(v) for v in self.params)
        if len(p) != 7:
            raise BridgeInputError(f"COMMAND_LONG {self.command}: needs 7 params, got {len(p)}")
        object.__setattr__(self, "params", p)


@dataclass(frozen=True, kw_only=True)
class CommandAck(Message):
    command: int
    result: int
    target_system: int = 0
    target_component: int = 0


@dataclass(frozen=True, kw_only=True)
class Heartbeat(Message):
    type: int
    autopilot: int
    base_mode: int = 0
    custom_mode: int = 0
    system_status: int = 0


@dataclass(frozen=True, kw_only=True)
class MissionItemReached(Message):
    seq: int


@dataclass(frozen=True, kw_only=True)
class GlobalPositionInt(Message):
    """GLOBAL_POSITION_INT in the message's units: degE7, millimetres, cm/s (NED velocity)."""

    time_boot_ms: int
    lat: int
    lon: int
    alt: int            # mm AMSL
    relative_alt: int   # mm above home
    vx: int             # cm/s north
    vy: int             # cm/s east
    vz: int             # cm/s down
    hdg: int = 65535

    @property
    def has_fix(self) -> bool:
        """Autopilots report latitude and longitude 0 until their position estimate is ready."""
        return not (self.lat == 0 and self.lon == 0)


@dataclass(frozen=True, kw_only=True)
class GpsRawInt(Message):
    fix_type: int
    lat: int
    lon: int
    satellites_visible: int = 255


@dataclass(frozen=True, kw_only=True)
class HomePosition(Message):
    """HOME_POSITION: latitude/longitude degE7, altitude mm AMSL."""

    latitude: int
    longitude: int
    altitude: int


@dataclass(frozen=True, kw_only=True)
class ExtendedSysState(Message):
    landed_state: int
    vtol_state: int = 0


@dataclass(frozen=True, kw_only=True)
class Timesync(Message):
    """TIMESYNC: a request has ``tc1`` 0; the answer echoes ``ts1`` (nanoseconds)."""

    tc1: int
    ts1: int


@dataclass(frozen=True, kw_only=True)
class StatusText(Message):
    severity: int
    text: str


@dataclass(frozen=True, kw_only=True)
class Unknown(Message):
    """Any other message: its name only (the state machines ignore it)."""

    name: str
    fields_: dict = field(default_factory=dict, compare=False)
