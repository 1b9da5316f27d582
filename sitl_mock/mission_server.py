"""The vehicle side of the MAVLink mission protocol, as a state machine without sockets or clock.

:class:`MissionServer` stores the mission, the fence and the rally points (mission_type 0, 1
and 2, each separately) and serves uploads, downloads, clears and set-current requests the way
ArduPilot or PX4 do (``flavour``). It never reads a clock: every call passes ``now_s``, the
time of the link in seconds (any origin, monotonic), and :meth:`MissionServer.poll` is called
often (every 50 ms is plenty) to re-request lost items and give up on silent partners.

Interface
---------
``MissionServer(*, flavour="ardupilot", capacity=500, sysid=1, compid=1, home=None)``

``receive(msg, *, src, now_s) -> list``
    ``msg`` is a message object of ``pymavlink.dialects.v20.common``; ``src`` the sender's
    ``(sysid, compid)``. Messages not addressed to this vehicle (target_system, and
    target_component 0, ``compid`` or 190) and messages that are not mission messages are
    ignored (``[]``). The answer is a list of messages of the same dialect, each targeted at
    the partner (``target_system``/``target_component``) where the message has those fields.
``poll(now_s) -> list``
    Re-requests and timeouts; also ``[]`` most of the time.
``items(mission_type=0) -> tuple[MissionItem, ...]``
    What a download would return now (for ArduPilot, seq 0 is the real home).
``count(mission_type)``, ``current_seq``, ``set_current(seq)``, ``revision(mission_type)``,
``set_home(lat_deg, lon_deg, alt_m)``, ``mission_current_message()``, ``state``, ``partner``.

States and transitions
----------------------
``IDLE`` -> ``RECEIVING`` on MISSION_COUNT (n > 0, n <= capacity); ``RECEIVING`` -> ``IDLE``
when the last item is stored (ACK ACCEPTED), on an invalid item (ACK UNSUPPORTED,
UNSUPPORTED_FRAME or ERROR), on the partner's OPERATION_CANCELLED, or after ``give_up_after_s``
without a good message (ACK OPERATION_CANCELLED). A COUNT from the partner restarts the upload;
anyone else is DENIED while a transfer runs. With the PX4 flavour a download is a state too:
``IDLE`` -> ``SENDING`` on MISSION_REQUEST_LIST, back on the partner's ACK, an out-of-order
request (ACK ERROR) or silence; ArduPilot answers downloads without a state, as it does.
The table ``_TRANSITIONS`` below maps every (state, message) pair to its handler.

Flavour differences (see MAVLINK.md)
------------------------------------
* ArduPilot: the upload is *not* atomic. MISSION_COUNT truncates the stored list at once and
  every item replaces the stored one as it arrives, so a cancelled upload leaves a mix of old
  and new items, and a vehicle flying AUTO flies whatever is stored. Seq 0 of the mission is
  home: it is stored but downloaded as the vehicle's real home (frame 0, AMSL), MISSION_CURRENT
  total excludes it, and the count is never below 1. Items are requested with the legacy
  MISSION_REQUEST (answer with MISSION_ITEM_INT); an unexpected seq gets MISSION_ACK
  INVALID_SEQUENCE and the upload goes on; the expected item is re-requested every 1 s, and
  the upload is cancelled after 8 s of silence. INT frames come back as their float-frame
  numbers (6 as 3) and altitudes in whole centimetres. The current seq is kept across an
  upload, even when the new mission is shorter (MISSION_CURRENT then reports a seq beyond
  its end, as ArduCopter does).
* PX4: the upload is atomic: items go to a second buffer that replaces the stored list only
  when the last one arrives, so a failed upload keeps the old plan; the swap makes item 0
  current, whatever current flags the items carry (in flight too, as PX4 1.18 does). Requests
  are MISSION_REQUEST_INT, re-sent every 250 ms; an unexpected seq is dropped silently; the
  transfer is abandoned after 5 s of silence. A duplicate of the last item after completion is
  answered with the ACK again.
* Both: a legacy MISSION_REQUEST in a download is answered with a legacy MISSION_ITEM, as both
  autopilots do. Deviations from PX4 kept for one contract: others are answered DENIED (PX4
  says ERROR or nothing) and a timed-out upload ends with OPERATION_CANCELLED (PX4 sends none).

Example
-------
>>> from sitl_mock.mavlink import dialect as mav
>>> server = MissionServer(flavour="px4")
>>> gcs = (255, 190)
>>> [m.get_type() for m in server.receive(
...     mav.MAVLink_mission_count_message(1, 1, 1, 0), src=gcs, now_s=0.0)]
['MISSION_REQUEST_INT']
>>> item = mav.MAVLink_mission_item_int_message(1, 1, 0, 6, 16, 1, 1, 0, 0, 0, 0,
...                                             473977420, 85455940, 20.0, 0)
>>> [(m.get_type(), m.type) for m in server.receive(item, src=gcs, now_s=0.1)]
[('MISSION_ACK', 0)]
>>> server.items(0)[0].z
20.0
"""

from __future__ import annotations

import enum
import logging
from collections.abc import Callable
from dataclasses import dataclass, replace

from .errors import ConfigError
from .flavour import Flavour, flavour_by_name
from .mavlink import Message
from .mavlink import dialect as mav

__all__ = [
    "FENCE",
    "GLOBAL_FRAMES",
    "MISSION",
    "RALLY",
    "MissionItem",
    "MissionServer",
    "ServerState",
]

logger = logging.getLogger(__name__)

MISSION = mav.MAV_MISSION_TYPE_MISSION
FENCE = mav.MAV_MISSION_TYPE_FENCE
RALLY = mav.MAV_MISSION_TYPE_RALLY
ALL_TYPES = (MISSION, FENCE, RALLY)
_TYPE_NAMES = {MISSION: "mission", FENCE: "fence", RALLY: "rally"}

# Frames whose x/y are latitude/longitude (degE7 in the *_INT messages).
GLOBAL_FRAMES = frozenset({
    mav.MAV_FRAME_GLOBAL, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT, mav.MAV_FRAME_GLOBAL_INT,
    mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mav.MAV_FRAME_GLOBAL_TERRAIN_ALT,
    mav.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
})
_ACCEPTED_FRAMES = GLOBAL_FRAMES | {mav.MAV_FRAME_MISSION}
# What ArduPilot stores of an *_INT frame: the flag, not the encoding.
_NON_INT_FRAME = {
    mav.MAV_FRAME_GLOBAL_INT: mav.MAV_FRAME_GLOBAL,
    mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: mav.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    mav.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT: mav.MAV_FRAME_GLOBAL_TERRAIN_ALT,
}
_FENCE_COMMANDS = frozenset({
    mav.MAV_CMD_NAV_FENCE_RETURN_POINT, mav.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
    mav.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION, mav.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION,
    mav.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION,
})
_RALLY_COMMANDS = frozenset({mav.MAV_CMD_NAV_RALLY_POINT})
_KNOWN_COMMANDS = frozenset(
    value for value, entry in mav.enums["MAV_CMD"].items() if not entry.name.endswith("ENUM_END"))
_MISSION_COMMANDS = _KNOWN_COMMANDS - _FENCE_COMMANDS - _RALLY_COMMANDS
_COMMANDS_OF_TYPE = {MISSION: _MISSION_COMMANDS, FENCE: _FENCE_COMMANDS, RALLY: _RALLY_COMMANDS}
_POLYGON_COMMANDS = frozenset({mav.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                               mav.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION})

_MISSIONPLANNER_COMPID = mav.MAV_COMP_ID_MISSIONPLANNER
_UINT16_MAX = 0xFFFF


@dataclass(frozen=True)
class MissionItem:
    """One stored item, the fields of MISSION_ITEM_INT (x, y in degE7 for global frames)."""

    seq: int
    frame: int
    command: int
    current: int
    autocontinue: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int
    y: int
    z: float
    mission_type: int = MISSION

    @classmethod
    def from_message(cls, msg: Message) -> MissionItem:
        """From MISSION_ITEM_INT, or from the legacy MISSION_ITEM (degrees become degE7)."""
        x, y = msg.x, msg.y
        if msg.get_type() == "MISSION_ITEM":
            if msg.frame in GLOBAL_FRAMES:
                x, y = round(x * 1e7), round(y * 1e7)
            else:
                x, y = int(x), int(y)
        return cls(seq=msg.seq, frame=msg.frame, command=msg.command, current=msg.current,
                   autocontinue=msg.autocontinue, param1=msg.param1, param2=msg.param2,
                   param3=msg.param3, param4=msg.param4, x=int(x), y=int(y), z=float(msg.z),
                   mission_type=getattr(msg, "mission_type", MISSION))

    def to_message(self, target: tuple[int, int], *, legacy: bool = False) -> Message:
        """MISSION_ITEM_INT for ``target``, or the legacy MISSION_ITEM (x, y in degrees)."""
        if legacy:
            scale = 1e-7 if self.frame in GLOBAL_FRAMES else 1.0
            return mav.MAVLink_mission_item_message(
                target[0], target[1], self.seq, self.frame, self.command, self.current,
                self.autocontinue, self.param1, self.param2, self.param3, self.param4,
                self.x * scale, self.y * scale, self.z, self.mission_type)
        return mav.MAVLink_mission_item_int_message(
            target[0], target[1], self.seq, self.frame, self.command, self.current,
            self.autocontinue, self.param1, self.param2, self.param3, self.param4,
            self.x, self.y, self.z, self.mission_type)

    @property
    def latitude_deg(self) -> float:
        return self.x * 1e-7

    @property
    def longitude_deg(self) -> float:
        return self.y * 1e-7


class ServerState(enum.Enum):
    IDLE = "idle"
    RECEIVING = "receiving"   # an upload from the partner is in progress
    SENDING = "sending"       # a download to the partner is in progress (PX4 flavour only)


class _Event(enum.Enum):
    COUNT = "count"
    ITEM = "item"
    REQUEST = "request"
    REQUEST_LIST = "request_list"
    ACK = "ack"
    CLEAR_ALL = "clear_all"
    SET_CURRENT = "set_current"


_EVENT_OF_MESSAGE = {
    "MISSION_COUNT": _Event.COUNT,
    "MISSION_ITEM_INT": _Event.ITEM,
    "MISSION_ITEM": _Event.ITEM,
    "MISSION_REQUEST_INT": _Event.REQUEST,
    "MISSION_REQUEST": _Event.REQUEST,
    "MISSION_REQUEST_LIST": _Event.REQUEST_LIST,
    "MISSION_ACK": _Event.ACK,
    "MISSION_CLEAR_ALL": _Event.CLEAR_ALL,
    "MISSION_SET_CURRENT": _Event.SET_CURRENT,
}

_S, _E = ServerState, _Event
# Every (state, event) pair and the method that handles it. A handler returns the messages
# to send and sets self._state itself; the next states it may choose follow the arrow.
_TRANSITIONS: dict[tuple[ServerState, _Event], str] = {
    (_S.IDLE, _E.COUNT): "_start_upload",                 # -> RECEIVING | IDLE (0, NO_SPACE)
    (_S.IDLE, _E.ITEM): "_item_without_upload",           # -> IDLE (re-ACK or ERROR)
    (_S.IDLE, _E.REQUEST_LIST): "_start_download",        # -> SENDING (PX4) | IDLE
    (_S.IDLE, _E.REQUEST): "_request_without_download",   # -> IDLE (ArduPilot answers)
    (_S.IDLE, _E.ACK): "_ignore",
    (_S.IDLE, _E.CLEAR_ALL): "_clear",                    # -> IDLE
    (_S.IDLE, _E.SET_CURRENT): "_set_current_message",    # -> IDLE
    (_S.RECEIVING, _E.COUNT): "_count_while_receiving",   # partner: restart; others DENIED
    (_S.RECEIVING, _E.ITEM): "_receive_item",             # -> RECEIVING | IDLE
    (_S.RECEIVING, _E.REQUEST_LIST): "_deny",
    (_S.RECEIVING, _E.REQUEST): "_deny",
    (_S.RECEIVING, _E.ACK): "_ack_while_receiving",       # partner's cancel -> IDLE
    (_S.RECEIVING, _E.CLEAR_ALL): "_refuse_clear",
    (_S.RECEIVING, _E.SET_CURRENT): "_set_current_while_busy",
    (_S.SENDING, _E.COUNT): "_count_while_sending",       # partner: -> RECEIVING; others DENIED
    (_S.SENDING, _E.ITEM): "_deny",
    (_S.SENDING, _E.REQUEST_LIST): "_request_list_while_sending",  # partner: restart
    (_S.SENDING, _E.REQUEST): "_send_requested_item",     # -> SENDING | IDLE (ERROR)
    (_S.SENDING, _E.ACK): "_ack_while_sending",           # partner -> IDLE
    (_S.SENDING, _E.CLEAR_ALL): "_refuse_clear",
    (_S.SENDING, _E.SET_CURRENT): "_set_current_while_busy",
}


@dataclass
class _Upload:
    partner: tuple[int, int]
    mission_type: int
    count: int
    expected: int
    last_request_s: float
    last_good_s: float
    buffer: list[MissionItem]


@dataclass
class _Download:
    partner: tuple[int, int]
    mission_type: int
    count: int
    next_seq: int
    last_good_s: float


@dataclass
class _Completed:
    """The last finished upload, to answer a duplicate of its last item (PX4)."""

    partner: tuple[int, int]
    mission_type: int
    count: int


class MissionServer:
    """Mission, fence and rally storage and transfer for one vehicle (see module docstring).

    Parameters
    ----------
    flavour:
        ``"ardupilot"`` or ``"px4"`` (or a :class:`~sitl_mock.flavour.Flavour`).
    capacity:
        Most items each mission type can hold; a larger MISSION_COUNT gets NO_SPACE.
    sysid, compid:
        This vehicle's identity; messages addressed to others are ignored.
    home:
        ``(latitude_deg, longitude_deg, altitude_m AMSL)`` reported as seq 0 (ArduPilot).
    request_interval_s, give_up_after_s:
        Override the flavour's re-request period and upload timeout.
    on_change:
        Called with the mission_type whenever stored items change.
    """

    def __init__(self, *, flavour: str | Flavour = "ardupilot", capacity: int = 500,
                 sysid: int = 1, compid: int = 1,
                 home: tuple[float, float, float] | None = None,
                 request_interval_s: float | None = None, give_up_after_s: float | None = None,
                 on_change: Callable[[int], None] | None = None) -> None:
        self.flavour = flavour_by_name(flavour)
        if capacity < 1:
            raise ConfigError(f"capacity must be at least 1, got {capacity}")
        self.capacity = capacity
        self.sysid = sysid
        self.compid = compid
        self.request_interval_s = (self.flavour.request_interval_s if request_interval_s is None
                                   else request_interval_s)
        self.give_up_after_s = (self.flavour.give_up_after_s if give_up_after_s is None
                                else give_up_after_s)
        self._home = home or (0.0, 0.0, 0.0)
        self._on_change = on_change
        self._store: dict[int, list[MissionItem]] = {t: [] for t in ALL_TYPES}
        if self.flavour.home_at_seq0:
            self._store[MISSION].append(self._home_item())
        self._revision = {t: 0 for t in ALL_TYPES}
        self._state = ServerState.IDLE
        self._upload: _Upload | None = None
        self._download: _Download | None = None
        self._completed: _Completed | None = None
        self._current_seq = self._first_seq()
        self.mission_state_override: int | None = None
        self.mission_mode = 0

    # ----------------------------------------------------------------- public queries

    @property
    def state(self) -> ServerState:
        return self._state

    @property
    def partner(self) -> tuple[int, int] | None:
        """The (sysid, compid) of the current transfer's partner, or None when idle."""
        if self._upload is not None:
            return self._upload.partner
        if self._download is not None:
            return self._download.partner
        return None

    def items(self, mission_type: int = MISSION) -> tuple[MissionItem, ...]:
        """The items a download of ``mission_type`` would return now."""
        self._check_type(mission_type)
        return tuple(self._download_item(mission_type, seq)
                     for seq in range(len(self._store[mission_type])))

    def stored(self, mission_type: int = MISSION) -> tuple[MissionItem, ...]:
        """The items as stored (for ArduPilot, seq 0 is the uploaded home item)."""
        self._check_type(mission_type)
        return tuple(self._store[mission_type])

    def count(self, mission_type: int = MISSION) -> int:
        self._check_type(mission_type)
        return len(self._store[mission_type])

    def revision(self, mission_type: int = MISSION) -> int:
        """A counter that grows whenever the stored items of ``mission_type`` change."""
        return self._revision[mission_type]

    @property
    def current_seq(self) -> int:
        return self._current_seq

    def set_current(self, seq: int) -> bool:
        """Make ``seq`` the current mission item; False (and no change) if out of range.

        For ArduPilot, seq 0 (home) means the first real item, as ArduCopter does.
        """
        count = len(self._store[MISSION])
        if self.flavour.home_at_seq0 and seq == 0 and count > 1:
            seq = 1
        if not 0 <= seq < count:
            return False
        self._current_seq = seq
        return True

    def set_home(self, latitude_deg: float, longitude_deg: float, altitude_m: float) -> None:
        self._home = (latitude_deg, longitude_deg, altitude_m)

    @property
    def mission_total(self) -> int:
        """MISSION_CURRENT.total: ArduPilot leaves home out; PX4 says 65535 for no mission."""
        count = len(self._store[MISSION])
        if self.flavour.home_at_seq0:
            return max(0, count - 1)
        return count if count > 0 else _UINT16_MAX

    @property
    def mission_state(self) -> int:
        """MISSION_CURRENT.mission_state; the vehicle sets :attr:`mission_state_override`."""
        if self.mission_total in (0, _UINT16_MAX):
            return mav.MISSION_STATE_NO_MISSION
        if self.mission_state_override is not None:
            return self.mission_state_override
        return mav.MISSION_STATE_NOT_STARTED

    def mission_current_message(self) -> Message:
        # With a mission the seq is reported as it is, even past the end of a shorter upload.
        seq = self._current_seq if self.mission_total not in (0, _UINT16_MAX) else 0
        return mav.MAVLink_mission_current_message(seq, self.mission_total, self.mission_state,
                                                   self.mission_mode)

    # ----------------------------------------------------------------- protocol entry points

    def receive(self, msg: Message, *, src: tuple[int, int], now_s: float) -> list[Message]:
        """Handle one incoming message; the answer is the list of messages to send."""
        event = _EVENT_OF_MESSAGE.get(msg.get_type())
        if event is None or not self._addressed_to_me(msg):
            return []
        src = (int(src[0]), int(src[1]))
        handler = getattr(self, _TRANSITIONS[(self._state, event)])
        before = self._state
        out = handler(msg, src, now_s)
        if logger.isEnabledFor(logging.DEBUG):
            logger.debug("%s seq %s from %s in %s -> %s", msg.get_type(), getattr(msg, "seq", "-"),
                         src, before.value, [_describe(m) for m in out])
        return out

    def poll(self, now_s: float) -> list[Message]:
        """Re-request a lost item or give up on a silent partner."""
        out = self._poll(now_s)
        if out and logger.isEnabledFor(logging.DEBUG):
            logger.debug("timer -> %s", [_describe(m) for m in out])
        return out

    def _poll(self, now_s: float) -> list[Message]:
        up = self._upload
        if up is not None:
            if now_s - up.last_good_s >= self.give_up_after_s:
                logger.info("upload of %d %s items from %s timed out at seq %d", up.count,
                            _TYPE_NAMES[up.mission_type], up.partner, up.expected)
                self._end_transfer()
                return [self._ack(up.partner, up.mission_type, mav.MAV_MISSION_OPERATION_CANCELLED),
                        *self._text(mav.MAV_SEVERITY_WARNING, "Mission upload timed out")]
            if now_s - up.last_request_s >= self.request_interval_s:
                up.last_request_s = now_s
                return [self._request(up)]
            return []
        down = self._download
        if down is not None and now_s - down.last_good_s >= self.give_up_after_s:
            logger.info("download to %s abandoned at seq %d", down.partner, down.next_seq)
            self._end_transfer()
        return []

    # ----------------------------------------------------------------- upload handlers

    def _start_upload(self, msg: Message, src: tuple[int, int], now_s: float) -> list[Message]:
        mission_type = getattr(msg, "mission_type", MISSION)
        if mission_type not in ALL_TYPES:
            return [self._ack(src, mission_type, mav.MAV_MISSION_UNSUPPORTED)]
        count = msg.count
        if count > self.capacity:
            return [self._ack(src, mission_type, mav.MAV_MISSION_NO_SPACE),
                    *self._text(mav.MAV_SEVERITY_WARNING,
                                f"Only {self.capacity} items are supported")]
        self._completed = None
        if count == 0:
            self._clear_type(mission_type)
            return [self._ack(src, mission_type, mav.MAV_MISSION_ACCEPTED)]
        if not self.flavour.atomic_upload:
            # ArduPilot truncates the stored list at once: the upload is not atomic.
            self._truncate(mission_type, count)
        self._upload = _Upload(partner=src, mission_type=mission_type, count=count, expected=0,
                               last_request_s=now_s, last_good_s=now_s, buffer=[])
        self._download = None
        self._state = ServerState.RECEIVING
        return [self._request(self._upload)]

    def _count_while_receiving(self, msg: Message, src: tuple[int, int],
                               now_s: float) -> list[Message]:
        up = self._upload
        assert up is not None
        if src != up.partner:
            return [self._ack(src, getattr(msg, "mission_type", MISSION), mav.MAV_MISSION_DENIED)]
        # The same partner starts again (its COUNT may have crossed our first request).
        self._end_transfer()
        return self._start_upload(msg, src, now_s)

    def _count_while_sending(self, msg: Message, src: tuple[int, int],
                             now_s: float) -> list[Message]:
        down = self._download
        assert down is not None
        if src != down.partner and down.next_seq < down.count:
            return [self._ack(src, getattr(msg, "mission_type", MISSION), mav.MAV_MISSION_DENIED)]
        # The partner (or anyone, once every item went out) may have lost its final ACK.
        self._end_transfer()
        return self._start_upload(msg, src, now_s)

    def _receive_item(self, msg: Message, src: tuple[int, int], now_s: float) -> list[Message]:
        up = self._upload
        assert up is not None
        mission_type = getattr(msg, "mission_type", MISSION)
        if msg.seq != up.expected:
            # Out of order or a duplicate: drop it; the timer asks for the expected one again.
            logger.debug("dropped item %d (expected %d) from %s", msg.seq, up.expected, src)
            if self.flavour.bad_seq_ack:
                return [self._ack(src, mission_type, mav.MAV_MISSION_INVALID_SEQUENCE)]
            return []
        if src != up.partner:
            return [self._ack(src, mission_type, mav.MAV_MISSION_DENIED)]
        if mission_type != up.mission_type:
            return [self._ack(src, mission_type, mav.MAV_MISSION_ERROR)]
        item = MissionItem.from_message(msg)
        result = self._check_item(item)
        if result != mav.MAV_MISSION_ACCEPTED:
            logger.info("upload of %d %s items failed at seq %d: %s", up.count,
                        _TYPE_NAMES[up.mission_type], item.seq,
                        mav.enums["MAV_MISSION_RESULT"][result].name)
            self._end_transfer()
            return [self._ack(src, up.mission_type, result)]
        item = self._as_stored(item)
        up.last_good_s = now_s
        if self.flavour.atomic_upload:
            up.buffer.append(item)
        else:
            self._write(up.mission_type, item)
        up.expected += 1
        if up.expected < up.count:
            up.last_request_s = now_s
            return [self._request(up)]
        return self._complete_upload(up)

    def _complete_upload(self, up: _Upload) -> list[Message]:
        if self.flavour.atomic_upload:
            # PX4 swaps the finished buffer in: the old plan stayed whole until now.
            self._store[up.mission_type] = list(up.buffer)
            self._changed(up.mission_type)
        if up.mission_type == MISSION and self.flavour.upload_resets_current:
            # PX4 starts a new mission from its first item; the current flags do not count.
            self._current_seq = 0
            self.mission_state_override = None
        self._end_transfer()
        self._completed = _Completed(up.partner, up.mission_type, up.count)
        out = [self._ack(up.partner, up.mission_type, mav.MAV_MISSION_ACCEPTED)]
        if up.mission_type == MISSION and self.flavour.home_at_seq0:
            out += self._text(mav.MAV_SEVERITY_INFO, "Flight plan received")
        logger.info("stored %d %s items from %s", up.count, _TYPE_NAMES[up.mission_type],
                    up.partner)
        return out

    def _item_without_upload(self, msg: Message, src: tuple[int, int],
                             now_s: float) -> list[Message]:
        mission_type = getattr(msg, "mission_type", MISSION)
        done = self._completed
        if (done is not None and self.flavour.atomic_upload and src == done.partner
                and mission_type == done.mission_type and msg.seq == done.count - 1):
            # PX4: the partner did not get our final ACK and sent the last item again.
            return [self._ack(src, mission_type, mav.MAV_MISSION_ACCEPTED)]
        return [self._ack(src, mission_type, mav.MAV_MISSION_ERROR)]

    def _ack_while_receiving(self, msg: Message, src: tuple[int, int],
                             now_s: float) -> list[Message]:
        up = self._upload
        assert up is not None
        if src == up.partner and msg.type == mav.MAV_MISSION_OPERATION_CANCELLED:
            logger.info("partner %s cancelled the upload at seq %d", src, up.expected)
            self._end_transfer()
        return []

    # ----------------------------------------------------------------- download handlers

    def _start_download(self, msg: Message, src: tuple[int, int], now_s: float) -> list[Message]:
        mission_type = getattr(msg, "mission_type", MISSION)
        if mission_type not in ALL_TYPES:
            return [self._ack(src, mission_type, mav.MAV_MISSION_UNSUPPORTED)]
        count = len(self._store[mission_type])
        if self.flavour.stateful_download:
            self._download = _Download(partner=src, mission_type=mission_type, count=count,
                                       next_seq=0, last_good_s=now_s)
            self._state = ServerState.SENDING if count > 0 else ServerState.IDLE
            if count == 0:
                self._download = None
        return [mav.MAVLink_mission_count_message(src[0], src[1], count, mission_type)]

    def _request_list_while_sending(self, msg: Message, src: tuple[int, int],
                                    now_s: float) -> list[Message]:
        down = self._download
        assert down is not None
        if src != down.partner and down.next_seq < down.count:
            return [self._ack(src, getattr(msg, "mission_type", MISSION), mav.MAV_MISSION_DENIED)]
        self._end_transfer()
        return self._start_download(msg, src, now_s)

    def _request_without_download(self, msg: Message, src: tuple[int, int],
                                  now_s: float) -> list[Message]:
        if self.flavour.stateful_download:
            return []  # PX4 ignores requests outside a download
        mission_type = getattr(msg, "mission_type", MISSION)
        if mission_type not in ALL_TYPES:
            return [self._ack(src, mission_type, mav.MAV_MISSION_UNSUPPORTED)]
        if not 0 <= msg.seq < len(self._store[mission_type]):
            return [self._ack(src, mission_type, mav.MAV_MISSION_INVALID_SEQUENCE)]
        return [self._item_message(mission_type, msg.seq, src, msg)]

    def _send_requested_item(self, msg: Message, src: tuple[int, int],
                             now_s: float) -> list[Message]:
        down = self._download
        assert down is not None
        mission_type = getattr(msg, "mission_type", MISSION)
        if src != down.partner:
            return [self._ack(src, mission_type, mav.MAV_MISSION_DENIED)]
        if mission_type != down.mission_type:
            return []
        if msg.seq == down.next_seq and msg.seq < down.count:
            down.next_seq += 1
        elif msg.seq != down.next_seq - 1:
            # PX4 accepts the next item or the last one again; anything else ends the download.
            self._end_transfer()
            return [self._ack(src, mission_type, mav.MAV_MISSION_ERROR)]
        down.last_good_s = now_s
        if msg.seq >= len(self._store[mission_type]):
            self._end_transfer()
            return [self._ack(src, mission_type, mav.MAV_MISSION_ERROR)]
        return [self._item_message(mission_type, msg.seq, src, msg)]

    def _ack_while_sending(self, msg: Message, src: tuple[int, int],
                           now_s: float) -> list[Message]:
        down = self._download
        assert down is not None
        if src == down.partner:
            self._end_transfer()
        return []

    # ----------------------------------------------------------------- clear and current

    def _clear(self, msg: Message, src: tuple[int, int], now_s: float) -> list[Message]:
        mission_type = getattr(msg, "mission_type", MISSION)
        if mission_type == mav.MAV_MISSION_TYPE_ALL:
            for t in ALL_TYPES:
                self._clear_type(t)
        elif mission_type in ALL_TYPES:
            self._clear_type(mission_type)
        else:
            return [self._ack(src, mission_type, mav.MAV_MISSION_UNSUPPORTED)]
        self._completed = None
        return [self._ack(src, mission_type, mav.MAV_MISSION_ACCEPTED)]

    def _refuse_clear(self, msg: Message, src: tuple[int, int], now_s: float) -> list[Message]:
        return [self._ack(src, getattr(msg, "mission_type", MISSION), mav.MAV_MISSION_ERROR)]

    def _set_current_message(self, msg: Message, src: tuple[int, int],
                             now_s: float) -> list[Message]:
        if not self.set_current(msg.seq):
            return self._text(mav.MAV_SEVERITY_WARNING, f"Mission item {msg.seq} not in list")
        return [self.mission_current_message()]

    def _set_current_while_busy(self, msg: Message, src: tuple[int, int],
                                now_s: float) -> list[Message]:
        if self.flavour.stateful_download:
            return self._text(mav.MAV_SEVERITY_WARNING, "IGN WP CURR CMD: Busy")
        return self._set_current_message(msg, src, now_s)

    # ----------------------------------------------------------------- shared handlers

    def _deny(self, msg: Message, src: tuple[int, int], now_s: float) -> list[Message]:
        return [self._ack(src, getattr(msg, "mission_type", MISSION), mav.MAV_MISSION_DENIED)]

    def _ignore(self, msg: Message, src: tuple[int, int], now_s: float) -> list[Message]:
        return []

    # ----------------------------------------------------------------- helpers

    def _addressed_to_me(self, msg: Message) -> bool:
        if msg.target_system not in (0, self.sysid):
            return False
        return getattr(msg, "target_component", 0) in (0, self.compid, _MISSIONPLANNER_COMPID)

    def _check_type(self, mission_type: int) -> None:
        if mission_type not in ALL_TYPES:
            raise ConfigError(f"mission_type must be 0, 1 or 2, got {mission_type}")

    def _check_item(self, item: MissionItem) -> int:
        if item.mission_type == MISSION and item.seq == 0 and self.flavour.home_at_seq0:
            return mav.MAV_MISSION_ACCEPTED  # home: the vehicle overwrites it anyway
        if item.command not in _COMMANDS_OF_TYPE[item.mission_type]:
            return mav.MAV_MISSION_UNSUPPORTED
        if item.frame not in _ACCEPTED_FRAMES:
            return mav.MAV_MISSION_UNSUPPORTED_FRAME
        if item.command in _POLYGON_COMMANDS and item.param1 < 3:
            return mav.MAV_MISSION_INVALID_PARAM1
        return mav.MAV_MISSION_ACCEPTED

    def _as_stored(self, item: MissionItem) -> MissionItem:
        step = self.flavour.altitude_step_m
        if step > 0 and item.frame in GLOBAL_FRAMES:
            # ArduPilot keeps altitudes as whole centimetres.
            item = replace(item, z=round(round(item.z / step) * step, 6))
        return replace(item, current=0)

    def _write(self, mission_type: int, item: MissionItem) -> None:
        store = self._store[mission_type]
        if item.seq < len(store):
            store[item.seq] = item
        else:
            store.append(item)
        self._changed(mission_type)

    def _truncate(self, mission_type: int, count: int) -> None:
        store = self._store[mission_type]
        if len(store) > count:
            del store[count:]
            self._changed(mission_type)

    def _clear_type(self, mission_type: int) -> None:
        store = self._store[mission_type]
        store.clear()
        if mission_type == MISSION:
            if self.flavour.home_at_seq0:
                store.append(self._home_item())
            self._current_seq = self._first_seq()
            self.mission_state_override = None
        self._changed(mission_type)

    def _changed(self, mission_type: int) -> None:
        self._revision[mission_type] += 1
        if self._on_change is not None:
            self._on_change(mission_type)

    def _first_seq(self) -> int:
        return 1 if self.flavour.home_at_seq0 else 0

    def _end_transfer(self) -> None:
        self._upload = None
        self._download = None
        self._state = ServerState.IDLE

    def _home_item(self) -> MissionItem:
        lat, lon, alt = self._home
        return MissionItem(seq=0, frame=mav.MAV_FRAME_GLOBAL, command=mav.MAV_CMD_NAV_WAYPOINT,
                           current=0, autocontinue=1, param1=0.0, param2=0.0, param3=0.0,
                           param4=0.0, x=round(lat * 1e7), y=round(lon * 1e7), z=float(alt),
                           mission_type=MISSION)

    def _download_item(self, mission_type: int, seq: int) -> MissionItem:
        if mission_type == MISSION and seq == 0 and self.flavour.home_at_seq0:
            item = self._home_item()
        else:
            item = self._store[mission_type][seq]
            if self.flavour.download_frames_non_int:
                item = replace(item, frame=_NON_INT_FRAME.get(item.frame, item.frame))
        current = int(mission_type == MISSION and seq == self._current_seq)
        return replace(item, seq=seq, current=current, mission_type=mission_type)

    def _item_message(self, mission_type: int, seq: int, target: tuple[int, int],
                      request: Message) -> Message:
        legacy = request.get_type() == "MISSION_REQUEST"
        return self._download_item(mission_type, seq).to_message(target, legacy=legacy)

    def _request(self, up: _Upload) -> Message:
        if self.flavour.legacy_request:
            return mav.MAVLink_mission_request_message(up.partner[0], up.partner[1], up.expected,
                                                       up.mission_type)
        return mav.MAVLink_mission_request_int_message(up.partner[0], up.partner[1],
                                                       up.expected, up.mission_type)

    @staticmethod
    def _ack(target: tuple[int, int], mission_type: int, result: int) -> Message:
        return mav.MAVLink_mission_ack_message(target[0], target[1], result, mission_type)

    @staticmethod
    def _text(severity: int, text: str) -> list[Message]:
        return [mav.MAVLink_statustext_message(severity, text.encode()[:50], 0, 0)]


def _describe(msg: Message) -> str:
    kind = msg.get_type()
    if kind == "MISSION_ACK":
        return f"{kind} {mav.enums['MAV_MISSION_RESULT'][msg.type].name}"
    if hasattr(msg, "seq"):
        return f"{kind} {msg.seq}"
    if hasattr(msg, "count"):
        return f"{kind} {msg.count}"
    return kind
