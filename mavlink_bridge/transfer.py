"""The mission-transfer client as state machines with no socket.

Each operation is its own class, with its own fields and its own transition table:

- :class:`UploadTransfer`: MISSION_COUNT, then each item the vehicle asks for, until its ACK;
- :class:`DownloadTransfer`: MISSION_REQUEST_LIST, then MISSION_REQUEST_INT item by item, and
  our ACK;
- :class:`ClearTransfer`: MISSION_CLEAR_ALL, until the ACK;
- :class:`SetCurrentTransfer`: MAV_CMD_DO_SET_MISSION_CURRENT (and the deprecated
  MISSION_SET_CURRENT), until COMMAND_ACK or a MISSION_CURRENT that shows the item.

They share :class:`MissionTransfer`, their base: the driving interface, the addressing, the
outcome, and the step machinery (a transmission, its timeout from the link's
:class:`RttEstimator`, at most ``TransferConfig.max_retries`` retransmissions, giving up).
Build them with :meth:`MissionTransfer.upload`, :meth:`~MissionTransfer.download`,
:meth:`~MissionTransfer.clear` or :meth:`~MissionTransfer.set_current`, and drive them from
outside::

    out = t.start(now_s)              # messages to send
    out = t.receive(msg, now_s=now)   # for every message from the vehicle
    out = t.poll(now_s)               # whenever now_s reaches t.deadline_s
    t.done, t.error, t.items          # the outcome

Every (state, event) pair that does something is listed in the class's ``TRANSITIONS``; any
other pair is ignored (unrelated or late messages are normal on a shared link). The protocol
follows MAVLINK.md: COUNT is resent until the first request; an item asked again is sent again;
every step has a timeout and at most ``max_retries`` retries; ArduPilot's mid-transfer
INVALID_SEQUENCE ACK is not fatal; a request beyond count, an early ACK or an error ACK end the
upload with an error naming the step and the result code.

Timeouts adapt to the link: the round-trip times of exchanges that needed a single
transmission (Karn's rule) set the timeout (:class:`RttEstimator`), doubled from the third
attempt of a step. On loopback a lost message costs about ten milliseconds; on a radio link the
timeout grows to the link's RTT.

>>> from .protocol import MissionItem, MissionRequest, MissionAck
>>> items = [MissionItem(seq=0, frame=6, command=16, current=1, x=1, y=2, z=10.0)]
>>> t = MissionTransfer.upload(items, target_system=1, target_component=1)
>>> [type(m).__name__ for m in t.start(0.0)]
['MissionCount']
>>> [type(m).__name__ for m in t.receive(MissionRequest(target_system=0, target_component=0,
...                                                      seq=0), now_s=0.01)]
['MissionItemInt']
>>> t.receive(MissionAck(target_system=0, target_component=0, type=0), now_s=0.02), t.done, t.ok
([], True, True)
"""

from __future__ import annotations

import logging
import math
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from enum import Enum
from typing import ClassVar, Protocol

from .errors import (
    BridgeInputError,
    LocalProtocolError,
    RemoteProtocolError,
    TransferCancelled,
    TransferError,
    TransferRejected,
    TransferTimeout,
)
from .protocol import (
    Cmd,
    CommandAck,
    CommandLong,
    MavResult,
    Message,
    MissionAck,
    MissionClearAll,
    MissionCount,
    MissionCurrent,
    MissionItem,
    MissionItemInt,
    MissionRequest,
    MissionRequestList,
    MissionResult,
    MissionSetCurrent,
    MissionType,
    mav_result_name,
    mission_type_name,
    result_name,
)

__all__ = [
    "OPERATIONS",
    "Cancel",
    "ClearTransfer",
    "DownloadTransfer",
    "MissionTransfer",
    "RttEstimator",
    "SetCurrentTransfer",
    "State",
    "Timeout",
    "Transfer",
    "TransferConfig",
    "UploadTransfer",
]

log = logging.getLogger(__name__)


@dataclass(frozen=True, kw_only=True)
class TransferConfig:
    """Timing of the transfer client.

    Parameters
    ----------
    timeout_s : timeout of a step before any round trip has been measured (and always, when
        ``adaptive`` is False).
    min_timeout_s, max_timeout_s : bounds of the adaptive timeout.
    max_retries : retransmissions allowed per step (MAVLINK.md: 5).
    min_step_s : a step of an upload is given up no sooner than this after its first
        transmission, even when its retries ran out faster, so that the vehicle's own
        re-requests (ArduPilot: after 1 s, PX4: after 250 ms) still count.
    min_step_ours_s : the same for the steps we drive (download, clear, set current): on a
        fast link the retries are over in a fraction of a second, and a vehicle that stalls
        that long still answers.
    adaptive : measure the round-trip time and set the timeout from it.
    backoff : double the timeout from the third attempt of a step on.
    """

    timeout_s: float = 0.5
    min_timeout_s: float = 0.005
    max_timeout_s: float = 1.5
    max_retries: int = 5
    min_step_s: float = 1.5
    min_step_ours_s: float = 0.5
    adaptive: bool = True
    backoff: bool = True

    def __post_init__(self) -> None:
        for name in ("min_step_s", "min_step_ours_s"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise BridgeInputError(f"{name}: must be >= 0 s, got {v!r}")
        for name in ("timeout_s", "min_timeout_s", "max_timeout_s"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise BridgeInputError(f"{name}: must be a positive number of seconds, got {v!r}")
        if self.min_timeout_s > self.max_timeout_s:
            raise BridgeInputError(f"min_timeout_s {self.min_timeout_s} exceeds max_timeout_s "
                                   f"{self.max_timeout_s}")
        if isinstance(self.max_retries, bool) or not isinstance(self.max_retries, int) \
                or self.max_retries < 0:
            raise BridgeInputError(f"max_retries: must be an integer >= 0, got "
                                   f"{self.max_retries!r}")


class RttEstimator:
    """Round-trip times of a link, shared by the transfers on that link.

    Two kinds of exchange, two estimates:

    - Where we ask and the vehicle answers (download, clear, set current, the first COUNT), a
      sample is clean, and the timeout is ``srtt + 4 * rttvar`` (RFC 6298), so jitter and
      reordering do not cause spurious repeats, which a strict vehicle (PX4 ends a download on
      an out-of-order request) does not forgive.
    - Where the vehicle asks (the items of an upload), it also re-requests on its own timer
      (PX4 every 250 ms, ArduPilot every second), and the answer to such a re-request looks like
      a slow answer to our single transmission, which Karn's rule cannot spot; once timeouts
      exceed the vehicle's period every sample is such a one. There the timeout is 3 times the
      shortest of the last ``window`` samples, which is never one of those. A spurious repeat
      of an item costs nothing: vehicles drop or refuse an item they did not ask for.

    Both are kept within ``[min_timeout_s, max_timeout_s]``.
    """

    def __init__(self, config: TransferConfig | None = None, *, window: int = 16) -> None:
        self.config = config or TransferConfig()
        self._recent: deque[float] = deque(maxlen=window)
        self.srtt_s: float | None = None
        self.rttvar_s = 0.0
        self.samples = 0

    def sample(self, rtt_s: float, *, clean: bool) -> None:
        """One round trip; ``clean``: the vehicle answers only when asked (see above)."""
        if not (math.isfinite(rtt_s) and rtt_s >= 0):
            return
        self._recent.append(float(rtt_s))
        self.samples += 1
        if clean:
            if self.srtt_s is None:
                self.srtt_s, self.rttvar_s = rtt_s, rtt_s / 2
            else:
                self.rttvar_s = 0.75 * self.rttvar_s + 0.25 * abs(self.srtt_s - rtt_s)
                self.srtt_s = 0.875 * self.srtt_s + 0.125 * rtt_s

    @property
    def min_s(self) -> float | None:
        return min(self._recent) if self._recent else None

    def timeout_s(self, attempt: int = 0, *, vehicle_driven: bool = False) -> float:
        """Timeout of the ``attempt``-th transmission of a step (0 = the first)."""
        c = self.config
        if not c.adaptive or (vehicle_driven and not self._recent) or \
                (not vehicle_driven and self.srtt_s is None):
            base = c.timeout_s
        elif vehicle_driven:
            base = 3 * min(self._recent)
        else:
            base = self.srtt_s + 4 * self.rttvar_s
        base = min(max(base, c.min_timeout_s), c.max_timeout_s) if c.adaptive else base
        # The first retry comes quickly (a single lost message is the common case); from then
        # on the timeout doubles, so a step that fails has waited long enough to mean it.
        factor = 1 if (attempt < 2 or not c.backoff) else 2 ** (attempt - 1)
        return min(base * factor, max(base, c.max_timeout_s))


class State(Enum):
    IDLE = "idle"
    UPLOAD_COUNT = "upload: waiting for the first request"
    UPLOAD_ITEMS = "upload: sending items"
    DOWNLOAD_LIST = "download: waiting for the count"
    DOWNLOAD_ITEMS = "download: requesting items"
    CLEAR = "clear: waiting for the ack"
    SET_CURRENT = "set current: waiting for the confirmation"
    DONE = "done"
    FAILED = "failed"


class Timeout:
    """Event: the current step's deadline passed (made by :meth:`MissionTransfer.poll`)."""


class Cancel:
    """Event: the caller cancels (made by :meth:`MissionTransfer.cancel`)."""


Transitions = dict[tuple[State, type], str]


def _cancellable(table: Transitions) -> Transitions:
    """``table``, and Cancel handled by ``_cancel`` in every state it names."""
    return {**table, **{(state, Cancel): "_cancel" for state, _ in table}}


class Transfer(Protocol):
    """What :meth:`Session.run <mavlink_bridge.session.Session.run>` drives: a transfer here, or a
    :class:`~mavlink_bridge.command.CommandTransfer`."""

    deadline_s: float
    retries_total: int

    @property
    def done(self) -> bool: ...

    @property
    def error(self) -> TransferError | None: ...

    def start(self, now_s: float) -> list[Message]: ...

    def receive(self, msg: Message, *, now_s: float) -> list[Message]: ...

    def poll(self, now_s: float) -> list[Message]: ...

    def cancel(self, now_s: float) -> list[Message]: ...


class MissionTransfer:
    """One mission operation against one vehicle: the base of the four operations (see the
    module docstring), which set the class attributes below and handle their events.

    ``own_system``/``own_component``: when given, messages addressed to someone else are ignored.
    ``on_progress(done, total)``: called as items go or come.
    """

    #: The operation's name in errors: "upload", "download", "clear" or "set_current".
    operation: ClassVar[str]
    #: (state, event type) -> name of the method that handles it. Nothing else changes the
    #: state, except :meth:`start` (IDLE -> ``FIRST``).
    TRANSITIONS: ClassVar[Transitions]
    FIRST: ClassVar[State]
    #: The vehicle drives the exchange and re-asks on its own timer (an upload): see
    #: :class:`RttEstimator` and ``TransferConfig.min_step_s``.
    VEHICLE_DRIVEN: ClassVar[bool] = False

    def __init__(self, *, target_system: int, target_component: int,
                 mission_type: int = MissionType.MISSION,
                 config: TransferConfig | None = None, rtt: RttEstimator | None = None,
                 own_system: int | None = None, own_component: int | None = None,
                 on_progress: Callable[[int, int], None] | None = None) -> None:
        self.target_system = int(target_system)
        self.target_component = int(target_component)
        self.mission_type = int(mission_type)
        self.config = config or (rtt.config if rtt else TransferConfig())
        self.rtt = rtt or RttEstimator(self.config)
        self.own_system = own_system
        self.own_component = own_component
        self.on_progress = on_progress
        self.state = State.IDLE
        self.error: TransferError | None = None
        self.deadline_s = math.inf
        self.retries_total = 0
        #: True when every item of an upload was sent and requested but the vehicle's final
        #: ACK never came (or came only as an error after a retransmission of the last item):
        #: the mission may well be complete on the vehicle, and only a download can tell.
        self.final_ack_uncertain = False
        # The step in progress: the message we wait on an answer to.
        self._retries = 0
        self._sent_at_s: float | None = None
        self._step_started_s = 0.0
        self._sent_count = 0  # its transmissions

    # -- construction ---------------------------------------------------------------------

    @staticmethod
    def upload(items: Sequence[MissionItem], *, target_system: int, target_component: int,
               mission_type: int | None = None, **kw) -> UploadTransfer:
        """Upload ``items`` (seq = index, one mission type). Empty ``items`` clears by COUNT 0."""
        return UploadTransfer(items, target_system=target_system,
                              target_component=target_component, mission_type=mission_type,
                              **kw)

    @staticmethod
    def download(*, target_system: int, target_component: int,
                 mission_type: int = MissionType.MISSION,
                 resume: tuple[int, Sequence[MissionItem]] | None = None,
                 **kw) -> DownloadTransfer:
        """Download a mission type; see :class:`DownloadTransfer` for ``resume``."""
        return DownloadTransfer(target_system=target_system, target_component=target_component,
                                mission_type=mission_type, resume=resume, **kw)

    @staticmethod
    def clear(*, target_system: int, target_component: int,
              mission_type: int = MissionType.MISSION, **kw) -> ClearTransfer:
        return ClearTransfer(target_system=target_system, target_component=target_component,
                             mission_type=mission_type, **kw)

    @staticmethod
    def set_current(seq: int, *, target_system: int, target_component: int,
                    count: int | None = None, expect_seq: int | None = None,
                    **kw) -> SetCurrentTransfer:
        """Make ``seq`` the current mission item; see :class:`SetCurrentTransfer`."""
        return SetCurrentTransfer(seq, target_system=target_system,
                                  target_component=target_component, count=count,
                                  expect_seq=expect_seq, **kw)

    # -- outcome --------------------------------------------------------------------------

    @property
    def done(self) -> bool:
        return self.state in (State.DONE, State.FAILED)

    @property
    def ok(self) -> bool:
        return self.state is State.DONE

    @property
    def items(self) -> list[MissionItem]:
        """The items sent (upload) or received (download); none for the other operations."""
        return []

    @property
    def partial(self) -> tuple[int, list[MissionItem]] | None:
        """(count, the items received so far) of a download, once the count is known."""
        return None

    @property
    def what(self) -> str:
        """The operation in messages: "mission upload of 14 items"."""
        raise NotImplementedError

    # -- driving --------------------------------------------------------------------------

    def start(self, now_s: float) -> list[Message]:
        if self.state is not State.IDLE:
            raise LocalProtocolError(f"{self.what}: already started (state: {self.state.value})")
        self.state = self.FIRST
        return self._begin(now_s)

    def receive(self, msg: Message, *, now_s: float) -> list[Message]:
        """Handle one message from the vehicle; return the messages to send."""
        if self.done or not self._addressed_to_us(msg):
            return []
        return self._dispatch(msg, now_s)

    def poll(self, now_s: float) -> list[Message]:
        """Handle the passing of time; call it when ``now_s >= deadline_s`` (or any time)."""
        if self.done or now_s < self.deadline_s:
            return []
        return self._dispatch(Timeout(), now_s)

    def cancel(self, now_s: float) -> list[Message]:
        """Stop the transfer: tell the vehicle (MISSION_ACK OPERATION_CANCELLED) and fail."""
        if self.done:
            return []
        if self.state is State.IDLE:
            self._fail(TransferCancelled, "cancelled by us before it started", step="start")
            return []
        return self._dispatch(Cancel(), now_s)

    # -- what each operation provides -----------------------------------------------------

    def _begin(self, now_s: float) -> list[Message]:
        """The first transmission, in state ``FIRST``."""
        raise NotImplementedError

    def _step(self) -> str:
        """Where the operation is, in errors: "count", "item 6", "final ack", "list"."""
        raise NotImplementedError

    # -- the shared machinery -------------------------------------------------------------

    def _dispatch(self, event: object, now_s: float) -> list[Message]:
        handler = self.TRANSITIONS.get((self.state, type(event)))
        if handler is None:
            log.debug("%s: ignoring %s in state %s", self.what, type(event).__name__,
                      self.state.name)
            return []
        return getattr(self, handler)(event, now_s)

    def _addressed_to_us(self, msg: Message) -> bool:
        ts = getattr(msg, "target_system", 0)
        tc = getattr(msg, "target_component", 0)
        if self.own_system is not None and ts not in (0, self.own_system):
            return False
        if self.own_component is not None and tc not in (0, self.own_component):
            return False
        mt = getattr(msg, "mission_type", None)
        if mt is not None and self.mission_type != MissionType.ALL and mt != self.mission_type:
            log.debug("%s: ignoring %s for mission_type %s", self.what, type(msg).__name__, mt)
            return False
        return True

    def _arm_timer(self, now_s: float) -> None:
        self.deadline_s = now_s + self.rtt.timeout_s(self._retries,
                                                     vehicle_driven=self.VEHICLE_DRIVEN)

    def _send_first(self, now_s: float, msg: Message) -> list[Message]:
        """Send the first transmission of a new step."""
        self._retries = 0
        self._sent_count = 1
        self._sent_at_s = now_s
        self._step_started_s = now_s
        self._arm_timer(now_s)
        return [msg]

    def _retry(self, now_s: float, make: Callable[[], Message], step: str,
               why: str, *, result: int | None = None) -> list[Message]:
        """Retransmit (``make()`` builds the message after the counters moved), or give up.

        ``result``: the retry answers an error code of the vehicle; giving up then is a
        TransferRejected with that code, not a timeout.
        """
        if self._retries >= self.config.max_retries:
            give_up_s = self._step_started_s + (self.config.min_step_s if self.VEHICLE_DRIVEN
                                                else self.config.min_step_ours_s)
            if now_s < give_up_s and why == "timeout":
                self.deadline_s = give_up_s  # no more copies; wait for the vehicle's own retry
                return []
            kind = TransferTimeout if result is None else TransferRejected
            self._fail(kind, f"{why}: no progress after {self._retries} retries "
                       f"({now_s - self._step_started_s:.2f} s)", step=step, result=result)
            return []
        self._retries += 1
        self.retries_total += 1
        self._sent_count += 1
        self._arm_timer(now_s)
        log.debug("%s: %s at %s, retry %d", self.what, why, step, self._retries)
        return [make()]

    def _measured(self, now_s: float) -> None:
        # Karn: a reply to a retransmitted message could answer any of its copies.
        if self._sent_count == 1 and self._sent_at_s is not None:
            self.rtt.sample(now_s - self._sent_at_s, clean=not self.VEHICLE_DRIVEN)

    def _fail(self, kind: type[TransferError], detail: str, *, step: str,
              result: int | None = None) -> None:
        self.state = State.FAILED
        self.deadline_s = math.inf
        self.error = kind(f"{self.what} failed at {step}: {detail}", operation=self.operation,
                          mission_type=self.mission_type, step=step, result=result)
        log.info("%s", self.error)

    def _finish(self) -> None:
        self.state = State.DONE
        self.deadline_s = math.inf

    def _ack(self, result: int) -> MissionAck:
        return MissionAck(target_system=self.target_system,
                          target_component=self.target_component, type=int(result),
                          mission_type=self.mission_type)

    def _progress(self, done: int, total: int) -> None:
        if self.on_progress is not None:
            self.on_progress(done, total)

    def _cancel(self, event: Cancel, now_s: float) -> list[Message]:
        self._fail(TransferCancelled, "cancelled by us", step=self._step())
        return [self._ack(MissionResult.OPERATION_CANCELLED)]


# -- upload -----------------------------------------------------------------------------------

class UploadTransfer(MissionTransfer):
    """Upload ``items`` (seq = index, one mission type); empty ``items`` clears by COUNT 0.

    ``send_ahead``: on a timeout, send the next item along with the repeated one. Only for
    vehicles that drop an item they did not ask for (PX4 does): then a lost request costs one
    timeout, not the vehicle's own 250 ms re-request. A vehicle that stores whatever arrives
    (MAVSDK's mission server) must not get it.
    """

    operation = "upload"
    FIRST = State.UPLOAD_COUNT
    VEHICLE_DRIVEN = True
    TRANSITIONS = _cancellable({
        (State.UPLOAD_COUNT, MissionRequest): "_on_request",
        (State.UPLOAD_ITEMS, MissionRequest): "_on_request",
        (State.UPLOAD_COUNT, MissionAck): "_on_ack",
        (State.UPLOAD_ITEMS, MissionAck): "_on_ack",
        (State.UPLOAD_COUNT, Timeout): "_on_count_timeout",
        (State.UPLOAD_ITEMS, Timeout): "_on_item_timeout",
    })

    def __init__(self, items: Sequence[MissionItem], *, mission_type: int | None = None,
                 send_ahead: bool = False, **kw) -> None:
        items = list(items)
        mt = items[0].mission_type if (items and mission_type is None) else (
            MissionType.MISSION if mission_type is None else int(mission_type))
        for k, it in enumerate(items):
            if not isinstance(it, MissionItem):
                raise BridgeInputError(f"upload: item {k} is not a MissionItem: {it!r}")
            if it.seq != k:
                raise BridgeInputError(f"upload: item {k} has seq {it.seq}; seq must equal the "
                                       "index")
            if it.mission_type != mt:
                raise BridgeInputError(f"upload: item {k} has mission_type {it.mission_type}, "
                                       f"not {mt} ({mission_type_name(mt)}) like the others")
        if mt == MissionType.ALL:
            raise BridgeInputError("upload: mission_type 255 (all) is only for clear")
        if len(items) > 65535:
            raise BridgeInputError(f"upload: {len(items)} items exceed MISSION_COUNT's limit")
        super().__init__(mission_type=mt, **kw)
        self.send_ahead = bool(send_ahead)
        self._items = items
        self._sent: set[int] = set()    # seqs sent at least once
        self._highest_requested = -1    # the vehicle holds every item before this one
        self._last_sent = -1            # the item the current step waits on
        self._last_resent = False       # ... and it went out again on a timeout

    @property
    def items(self) -> list[MissionItem]:
        return list(self._items)

    @property
    def what(self) -> str:
        return f"{mission_type_name(self.mission_type)} upload of {len(self._items)} items"

    @property
    def sent_every_item(self) -> bool:
        """Every item went out at least once: the vehicle may have completed the upload even
        when we did not see it end (its final MISSION_ACK lost)."""
        return len(self._sent) == len(self._items)

    def _begin(self, now_s: float) -> list[Message]:
        return self._send_first(now_s, self._count_msg())

    def _step(self) -> str:
        if self.state is State.UPLOAD_COUNT:
            return "count"
        if len(self._sent) == len(self._items):
            return "final ack"
        return f"item {self._last_sent}"

    def _count_msg(self) -> MissionCount:
        return MissionCount(target_system=self.target_system,
                            target_component=self.target_component, count=len(self._items),
                            mission_type=self.mission_type)

    def _item_msg(self, seq: int) -> MissionItemInt:
        self._sent.add(seq)
        return MissionItemInt(target_system=self.target_system,
                              target_component=self.target_component, item=self._items[seq])

    def _on_request(self, req: MissionRequest, now_s: float) -> list[Message]:
        n, seq = len(self._items), req.seq
        if seq >= n:
            self._fail(RemoteProtocolError,
                       f"the vehicle requested seq {seq}, beyond the {n} items announced",
                       step=f"item {seq}")
            return []
        self.state = State.UPLOAD_ITEMS
        self._last_sent = seq
        self._last_resent = False
        if seq > self._highest_requested:
            # Progress: the vehicle has everything before seq.
            if seq == self._highest_requested + 1:
                self._measured(now_s)
            self._highest_requested = seq
            self._progress(seq, n)
            return self._send_first(now_s, self._item_msg(seq))
        # Asked again (our item was lost), or asked for an earlier one: send it again, as a
        # retry of this step.
        return self._retry(now_s, lambda: self._item_msg(seq), f"item {seq}",
                           f"the vehicle asked for seq {seq} again")

    def _on_ack(self, ack: MissionAck, now_s: float) -> list[Message]:
        n = len(self._items)
        step = self._step()
        if ack.type == MissionResult.ACCEPTED:
            if len(self._sent) == n:
                self._measured(now_s)
                self._progress(n, n)
                self._finish()
                return []
            # It says it holds a whole mission: perhaps ours, an earlier attempt that it
            # completed with the items of this one (the same items), perhaps not. Only a
            # download can tell which.
            self.final_ack_uncertain = True
            self._fail(RemoteProtocolError,
                       f"the vehicle answered {result_name(ack.type)} before it was sent all "
                       f"items ({len(self._sent)} of {n})", step=step, result=ack.type)
            return []
        if ack.type == MissionResult.INVALID_SEQUENCE:
            # ArduPilot answers a duplicate or out-of-order item so, and asks for the right one
            # only a second later. If it says so to a repeat of the item it asked for last, it
            # holds that item and wants the next: its request was lost. Send the next at once.
            k = self._last_sent
            if self._last_resent and k == self._highest_requested and k + 1 < n:
                log.debug("%s: INVALID_SEQUENCE to a repeat of %d: sending %d", self.what, k,
                          k + 1)
                self._sent_count = 2  # no RTT sample from this exchange
                return self._on_request(MissionRequest(
                    target_system=0, target_component=0, seq=k + 1,
                    mission_type=self.mission_type), now_s)
            log.debug("%s: vehicle answered INVALID_SEQUENCE at %s (not fatal)", self.what, step)
            return []
        if step == "final ack":
            # Every item went out. An error now may answer a late or repeated copy of an item
            # after the upload completed (its ACCEPTED lost or still on its way), or reject the
            # last item. Only a download can tell which.
            self.final_ack_uncertain = True
            self._fail(TransferRejected, f"the vehicle answered {result_name(ack.type)} after "
                       "the last item", step=step, result=ack.type)
            return []
        if ack.type == MissionResult.OPERATION_CANCELLED:
            self._fail(TransferCancelled, "the vehicle cancelled the upload "
                       f"({result_name(ack.type)})", step=step, result=ack.type)
            return []
        self._fail(TransferRejected, f"vehicle answered {result_name(ack.type)}", step=step,
                   result=ack.type)
        return []

    def _on_count_timeout(self, event: Timeout, now_s: float) -> list[Message]:
        return self._retry(now_s, self._count_msg, "count", "timeout")

    def _on_item_timeout(self, event: Timeout, now_s: float) -> list[Message]:
        step = self._step()
        k = self._last_sent
        out = self._retry(now_s, lambda: self._item_msg(k), step, "timeout")
        if self.state is State.FAILED and step == "final ack":
            self.final_ack_uncertain = True
        if out:
            self._last_resent = True
            if self.send_ahead and k == self._highest_requested and k + 1 < len(self._items):
                out.append(self._item_msg(k + 1))
        return out


# -- download ---------------------------------------------------------------------------------

class DownloadTransfer(MissionTransfer):
    """Download a mission type.

    ``resume=(count, items)``: the first items of a download that failed; if the vehicle
    announces the same count, ask from ``len(items)`` on. Only for vehicles that answer any
    request by seq at any time (``Flavour.answers_any_request``: ArduPilot does; PX4 wants
    seq 0 first).
    """

    operation = "download"
    FIRST = State.DOWNLOAD_LIST
    TRANSITIONS = _cancellable({
        (State.DOWNLOAD_LIST, MissionCount): "_on_count",
        (State.DOWNLOAD_ITEMS, MissionCount): "_on_count_again",
        (State.DOWNLOAD_ITEMS, MissionItemInt): "_on_item",
        (State.DOWNLOAD_LIST, MissionAck): "_on_ack",
        (State.DOWNLOAD_ITEMS, MissionAck): "_on_ack",
        (State.DOWNLOAD_LIST, Timeout): "_on_list_timeout",
        (State.DOWNLOAD_ITEMS, Timeout): "_on_item_timeout",
    })

    def __init__(self, *, mission_type: int = MissionType.MISSION,
                 resume: tuple[int, Sequence[MissionItem]] | None = None, **kw) -> None:
        if int(mission_type) == MissionType.ALL:
            raise BridgeInputError("download: mission_type 255 (all) is only for clear")
        super().__init__(mission_type=mission_type, **kw)
        self._count: int | None = None
        self._received: list[MissionItem] = []
        self._resume = None if resume is None else (int(resume[0]), list(resume[1]))

    @property
    def items(self) -> list[MissionItem]:
        return list(self._received)

    @property
    def partial(self) -> tuple[int, list[MissionItem]] | None:
        if self._count is None:
            return None
        return self._count, list(self._received)

    @property
    def what(self) -> str:
        n = "" if self._count is None else f" of {self._count} items"
        return f"{mission_type_name(self.mission_type)} download{n}"

    def _begin(self, now_s: float) -> list[Message]:
        return self._send_first(now_s, self._list_msg())

    def _step(self) -> str:
        if self.state is State.DOWNLOAD_LIST:
            return "list"
        return f"item {len(self._received)}"

    def _list_msg(self) -> MissionRequestList:
        return MissionRequestList(target_system=self.target_system,
                                  target_component=self.target_component,
                                  mission_type=self.mission_type)

    def _request_msg(self, seq: int) -> MissionRequest:
        return MissionRequest(target_system=self.target_system,
                              target_component=self.target_component, seq=seq,
                              mission_type=self.mission_type)

    def _on_count(self, msg: MissionCount, now_s: float) -> list[Message]:
        self._measured(now_s)
        self._count = int(msg.count)
        if self._resume is not None and self._resume[0] == self._count:
            self._received = [it for k, it in enumerate(self._resume[1]) if it.seq == k]
        self._progress(len(self._received), self._count)
        if len(self._received) >= self._count:
            self._received = self._received[:self._count]
            self._finish()
            return [self._ack(MissionResult.ACCEPTED)]
        self.state = State.DOWNLOAD_ITEMS
        return self._send_first(now_s, self._request_msg(len(self._received)))

    def _on_count_again(self, msg: MissionCount, now_s: float) -> list[Message]:
        if msg.count != self._count:
            self._fail(RemoteProtocolError, f"the vehicle announced {msg.count} items after "
                       f"announcing {self._count}", step=self._step())
            return [self._ack(MissionResult.ERROR)]
        return []  # a duplicate of the first COUNT

    def _on_item(self, msg: MissionItemInt, now_s: float) -> list[Message]:
        item, expected, count = msg.item, len(self._received), self._count
        if item.seq != expected or count is None:
            # A duplicate or a late answer to an earlier request: drop it; the timer re-asks.
            log.debug("%s: dropping item %d while waiting for %d", self.what, item.seq, expected)
            return []
        self._measured(now_s)
        self._received.append(item)
        self._progress(len(self._received), count)
        if len(self._received) == count:
            self._finish()
            return [self._ack(MissionResult.ACCEPTED)]
        return self._send_first(now_s, self._request_msg(expected + 1))

    def _on_ack(self, ack: MissionAck, now_s: float) -> list[Message]:
        # An ACK carries no sequence number, so one that arrives during a download may answer
        # something else: a late copy of an item of the upload before it, say. An error is
        # therefore answered by asking again, as a retry; a vehicle that means it says it
        # every time, and the download fails with its code once the retries are used up.
        step = self._step()
        if ack.type == MissionResult.OPERATION_CANCELLED:
            self._fail(TransferCancelled, "the vehicle cancelled the download", step=step,
                       result=ack.type)
            return []
        if ack.type == MissionResult.ACCEPTED:
            log.debug("%s: ignoring an ACCEPTED ACK during a download", self.what)
            return []
        k = len(self._received)
        make = self._list_msg if self.state is State.DOWNLOAD_LIST else (
            lambda: self._request_msg(k))
        return self._retry(now_s, make, step, f"vehicle answered {result_name(ack.type)}",
                           result=ack.type)

    def _on_list_timeout(self, event: Timeout, now_s: float) -> list[Message]:
        return self._retry(now_s, self._list_msg, "list", "timeout")

    def _on_item_timeout(self, event: Timeout, now_s: float) -> list[Message]:
        k = len(self._received)
        return self._retry(now_s, lambda: self._request_msg(k), self._step(), "timeout")


# -- clear ------------------------------------------------------------------------------------

class ClearTransfer(MissionTransfer):
    """MISSION_CLEAR_ALL of a mission type (255: all of them), until the vehicle's ACK."""

    operation = "clear"
    FIRST = State.CLEAR
    TRANSITIONS = _cancellable({
        (State.CLEAR, MissionAck): "_on_ack",
        (State.CLEAR, Timeout): "_on_timeout",
    })

    @property
    def what(self) -> str:
        return f"clear of {mission_type_name(self.mission_type)}"

    def _begin(self, now_s: float) -> list[Message]:
        return self._send_first(now_s, self._clear_msg())

    def _step(self) -> str:
        return "clear"

    def _clear_msg(self) -> MissionClearAll:
        return MissionClearAll(target_system=self.target_system,
                               target_component=self.target_component,
                               mission_type=self.mission_type)

    def _on_ack(self, ack: MissionAck, now_s: float) -> list[Message]:
        if ack.type == MissionResult.ACCEPTED:
            self._finish()
        elif ack.type == MissionResult.OPERATION_CANCELLED:
            self._fail(TransferCancelled, "the vehicle cancelled", step="clear",
                       result=ack.type)
        else:
            self._fail(TransferRejected, f"vehicle answered {result_name(ack.type)}",
                       step="clear", result=ack.type)
        return []

    def _on_timeout(self, event: Timeout, now_s: float) -> list[Message]:
        return self._retry(now_s, self._clear_msg, "clear", "timeout")


# -- set current ------------------------------------------------------------------------------

class SetCurrentTransfer(MissionTransfer):
    """Make ``seq`` the current mission item.

    Each attempt sends MAV_CMD_DO_SET_MISSION_CURRENT and the deprecated MISSION_SET_CURRENT
    (vehicles act on one or the other; both are idempotent). It is done on COMMAND_ACK ACCEPTED
    or on a MISSION_CURRENT reporting ``expect_seq`` (default ``seq``; ArduPilot reports 1 when
    asked for 0, the home slot). ``count``: the mission's length, to refuse a ``seq`` beyond it.
    """

    operation = "set_current"
    FIRST = State.SET_CURRENT
    TRANSITIONS = _cancellable({
        (State.SET_CURRENT, MissionCurrent): "_on_report",
        (State.SET_CURRENT, CommandAck): "_on_command_ack",
        (State.SET_CURRENT, Timeout): "_on_timeout",
    })

    def __init__(self, seq: int, *, count: int | None = None, expect_seq: int | None = None,
                 **kw) -> None:
        if isinstance(seq, bool) or not isinstance(seq, int) or seq < 0 \
                or (count is not None and seq >= count):
            bound = "" if count is None else f" of a {count}-item mission"
            raise BridgeInputError(f"set current: invalid index {seq!r}{bound}")
        super().__init__(**kw)
        self._seq = seq
        self._expect_seq = seq if expect_seq is None else int(expect_seq)

    @property
    def what(self) -> str:
        return f"set current item {self._seq}"

    def _begin(self, now_s: float) -> list[Message]:
        return [*self._send_first(now_s, self._command_msg()), self._legacy_msg()]

    def _step(self) -> str:
        return "set current"

    def _command_msg(self) -> CommandLong:
        # COMMAND_LONG retransmissions carry an increasing confirmation number.
        p = (float(self._seq), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        return CommandLong(target_system=self.target_system,
                           target_component=self.target_component,
                           command=Cmd.DO_SET_MISSION_CURRENT,
                           confirmation=min(max(self._sent_count - 1, 0), 255), params=p)

    def _legacy_msg(self) -> MissionSetCurrent:
        return MissionSetCurrent(target_system=self.target_system,
                                 target_component=self.target_component, seq=self._seq)

    def _on_report(self, msg: MissionCurrent, now_s: float) -> list[Message]:
        if msg.seq == self._expect_seq:
            self._finish()
        return []  # an older report, still showing the previous item

    def _on_command_ack(self, ack: CommandAck, now_s: float) -> list[Message]:
        if ack.command != Cmd.DO_SET_MISSION_CURRENT:
            return []
        if ack.result == MavResult.ACCEPTED:
            self._finish()
        elif ack.result in (MavResult.IN_PROGRESS, MavResult.UNSUPPORTED):
            pass  # UNSUPPORTED: the vehicle may still act on MISSION_SET_CURRENT
        else:
            self._fail(TransferRejected, f"vehicle answered {mav_result_name(ack.result)}",
                       step="set current", result=ack.result)
        return []

    def _on_timeout(self, event: Timeout, now_s: float) -> list[Message]:
        out = self._retry(now_s, self._command_msg, "set current", "timeout")
        return [*out, self._legacy_msg()] if out else out


#: The four operations, each with its own TRANSITIONS.
OPERATIONS: tuple[type[MissionTransfer], ...] = (UploadTransfer, DownloadTransfer,
                                                 ClearTransfer, SetCurrentTransfer)
