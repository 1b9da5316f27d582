"""The link layer: the one module of the bridge that touches pymavlink.

- :func:`parse_url`: ``udpin:HOST:PORT``, ``udpout:HOST:PORT``, ``tcp:HOST:PORT``,
  ``serial:DEVICE[:BAUD]`` or a bare device path (``/dev/ttyACM0``, ``COM3``) with a baud rate.
- :func:`to_pymavlink` / :func:`from_pymavlink`: our :mod:`~mavlink_bridge.protocol` messages
  <-> pymavlink's, both driven by one table (``_WIRE``).
- :class:`Codec`: our messages <-> MAVLink 2 bytes, with its own
  ``pymavlink.dialects.v20.common.MAVLink`` instance (so no global dialect, always MAVLink 2),
  the sender's ids, and optional MAVLink 2 signing.
- :class:`Transport`: what the drivers need of a link; :class:`Link` is the real one, a
  connection (pymavlink's transports carry the bytes; our codec frames them) that sends
  messages and receives them with a timeout, never returning None.
- :func:`wait_for_autopilot`: the autopilot found by its heartbeat (autopilot != INVALID).

Ids: a companion computer takes the vehicle's sysid and component 191 and sends heartbeats as
MAV_TYPE_ONBOARD_CONTROLLER; a ground station uses 255/190 and MAV_TYPE_GCS.

>>> c = Codec(system=1, component=191)
>>> hb = Heartbeat(type=MavType.ONBOARD_CONTROLLER, autopilot=MavAutopilot.INVALID)
>>> [(r.src_system, r.src_component, r.msg == hb) for r in Codec(1, 1).decode(c.encode(hb))]
[(1, 191, True)]
"""

from __future__ import annotations

import hashlib
import logging
import math
import re
import select
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from dataclasses import fields as dataclass_fields
from functools import cached_property
from typing import Any, Protocol

from pymavlink.dialects.v20 import common as mavlink2

from .errors import LinkError, LinkURLError
from .protocol import (
    GLOBAL_FRAMES,
    CommandAck,
    CommandLong,
    ExtendedSysState,
    Flavour,
    GlobalPositionInt,
    GpsRawInt,
    Heartbeat,
    HomePosition,
    MavAutopilot,
    MavType,
    Message,
    MissionAck,
    MissionClearAll,
    MissionCount,
    MissionCurrent,
    MissionItem,
    MissionItemInt,
    MissionItemReached,
    MissionRequest,
    MissionRequestList,
    MissionSetCurrent,
    StatusText,
    Timesync,
    Unknown,
)

__all__ = [
    "COMPANION_COMPONENT",
    "GCS_COMPONENT",
    "GCS_SYSTEM",
    "Codec",
    "Endpoint",
    "Identity",
    "Link",
    "Received",
    "Transport",
    "Vehicle",
    "from_pymavlink",
    "heartbeat_of",
    "open_link",
    "parse_signing_key",
    "parse_url",
    "to_pymavlink",
    "wait_for_autopilot",
]

log = logging.getLogger(__name__)

COMPANION_COMPONENT = mavlink2.MAV_COMP_ID_ONBOARD_COMPUTER  # 191
GCS_SYSTEM = 255
GCS_COMPONENT = mavlink2.MAV_COMP_ID_MISSIONPLANNER  # 190
DEFAULT_BAUD = 57600


# -- messages <-> pymavlink -------------------------------------------------------------------
# One table, :data:`_WIRE`, maps each of our message classes to its pymavlink message(s); both
# directions read it. By default a dataclass field is the pymavlink field of the same name;
# ``convert`` says otherwise for a field (a tuple of pymavlink fields, or other units), ``form``
# names the values of our fields that this pymavlink message stands for (``legacy=True`` for
# MISSION_REQUEST), and ``sent`` gives what to send in the pymavlink fields we do not keep
# (others go as 0).

@dataclass(frozen=True)
class _Convert:
    """One field of ours from pymavlink's fields ``theirs``: ``read(*values)`` makes it,
    ``write(value)`` gives the values back, in the order of ``theirs``."""

    theirs: tuple[str, ...]
    read: Callable[..., Any]
    write: Callable[[Any], tuple]


@dataclass(frozen=True)
class _Wire:
    """Our message class ``cls`` as the pymavlink message ``name``."""

    cls: type[Message]
    name: str
    form: dict[str, Any] = field(default_factory=dict)
    convert: dict[str, _Convert] = field(default_factory=dict)
    sent: dict[str, Any] = field(default_factory=dict)

    @cached_property
    def pymavlink_class(self) -> type:
        return mavlink2.mavlink_map[getattr(mavlink2, f"MAVLINK_MSG_ID_{self.name}")]

    @cached_property
    def carried(self) -> tuple[tuple[str, _Convert | None], ...]:
        """Our fields it carries, each with its conversion (None: the pymavlink field of that
        name, as it is)."""
        return tuple((f.name, self.convert.get(f.name)) for f in dataclass_fields(self.cls)
                     if f.name not in self.form)

    @cached_property
    def filler(self) -> dict[str, Any]:
        """What goes in the pymavlink fields none of ours carries: ``sent``, or zeros."""
        cls = self.pymavlink_class
        ours = {t for name, conv in self.carried for t in ((name,) if conv is None
                                                            else conv.theirs)}
        out = {}
        for name, kind, n in zip(cls.fieldnames, cls.fieldtypes, cls.array_lengths):
            if name not in ours:
                out[name] = self.sent.get(name, b"" if kind == "char" else [0] * n if n else 0)
        return out

    def matches(self, msg: Message) -> bool:
        return all(getattr(msg, k) == v for k, v in self.form.items())


_ITEM_FIELDS = tuple(f.name for f in dataclass_fields(MissionItem))


def _item_of_int(*values: Any) -> MissionItem:
    return MissionItem(**dict(zip(_ITEM_FIELDS, values)))


def _int_of_item(item: MissionItem) -> tuple:
    return tuple(getattr(item, f) for f in _ITEM_FIELDS)


def _degrees_scale(frame: int) -> float:
    # The float MISSION_ITEM carries degrees for global frames, raw values for the others.
    return 1e7 if frame in GLOBAL_FRAMES else 1.0


def _item_of_float(*values: Any) -> MissionItem:
    v = dict(zip(_ITEM_FIELDS, values))
    scale = _degrees_scale(v["frame"])
    # round, not truncate: float32 degrees hold about 7 digits
    return MissionItem(**{**v, "x": round(float(v["x"]) * scale),
                          "y": round(float(v["y"]) * scale)})


def _float_of_item(item: MissionItem) -> tuple:
    scale = _degrees_scale(item.frame)
    return tuple(getattr(item, f) / scale if f in ("x", "y") else getattr(item, f)
                 for f in _ITEM_FIELDS)


def _text_of(raw: Any) -> str:
    text = raw.decode("utf-8", "replace") if isinstance(raw, bytes) else str(raw)
    return text.rstrip("\x00")


_PARAMS = tuple(f"param{n}" for n in range(1, 8))
_ITEM_INT = _Convert(_ITEM_FIELDS, _item_of_int, _int_of_item)
_ITEM_FLOAT = _Convert(_ITEM_FIELDS, _item_of_float, _float_of_item)

_WIRE: tuple[_Wire, ...] = (
    _Wire(Heartbeat, "HEARTBEAT", sent={"mavlink_version": 3}),  # what every MAVLink sends
    _Wire(MissionRequest, "MISSION_REQUEST_INT", form={"legacy": False}),
    _Wire(MissionRequest, "MISSION_REQUEST", form={"legacy": True}),
    _Wire(MissionItemInt, "MISSION_ITEM_INT", form={"legacy": False},
          convert={"item": _ITEM_INT}),
    _Wire(MissionItemInt, "MISSION_ITEM", form={"legacy": True}, convert={"item": _ITEM_FLOAT}),
    _Wire(MissionAck, "MISSION_ACK"),
    _Wire(MissionCount, "MISSION_COUNT"),
    _Wire(MissionRequestList, "MISSION_REQUEST_LIST"),
    _Wire(MissionClearAll, "MISSION_CLEAR_ALL"),
    _Wire(MissionSetCurrent, "MISSION_SET_CURRENT"),
    _Wire(MissionCurrent, "MISSION_CURRENT"),
    _Wire(CommandLong, "COMMAND_LONG",
          convert={"params": _Convert(_PARAMS, lambda *p: p, tuple)}),
    _Wire(CommandAck, "COMMAND_ACK"),
    _Wire(Timesync, "TIMESYNC"),
    _Wire(StatusText, "STATUSTEXT",
          convert={"text": _Convert(("text",), _text_of, lambda t: (t.encode()[:50],))}),
    # telemetry
    _Wire(GlobalPositionInt, "GLOBAL_POSITION_INT"),
    _Wire(GpsRawInt, "GPS_RAW_INT", sent={"eph": 65535, "epv": 65535, "vel": 65535,
                                          "cog": 65535}),
    _Wire(HomePosition, "HOME_POSITION", sent={"q": [1.0, 0.0, 0.0, 0.0]}),
    _Wire(ExtendedSysState, "EXTENDED_SYS_STATE"),
    _Wire(MissionItemReached, "MISSION_ITEM_REACHED"),
)
_BY_NAME = {w.name: w for w in _WIRE}
_BY_CLASS: dict[type, list[_Wire]] = {}
for _w in _WIRE:
    _BY_CLASS.setdefault(_w.cls, []).append(_w)


def from_pymavlink(m: Any) -> Message:
    """A pymavlink message as one of ours (:class:`Unknown` for the rest)."""
    name = m.get_type()
    wire = _BY_NAME.get(name)
    if wire is None:
        return Unknown(name=name)
    values = dict(wire.form)
    for ours, conv in wire.carried:
        theirs = (ours,) if conv is None else conv.theirs
        if not all(hasattr(m, f) for f in theirs):
            continue  # a field this pymavlink does not have: our default
        got = [getattr(m, f) for f in theirs]
        values[ours] = got[0] if conv is None else conv.read(*got)
    return wire.cls(**values)


def to_pymavlink(msg: Message) -> Any:
    """One of our messages as a pymavlink ``common`` (MAVLink 2) message object."""
    wire = next((w for w in _BY_CLASS.get(type(msg), ()) if w.matches(msg)), None)
    if wire is None:
        raise TypeError(f"cannot send {type(msg).__name__}")
    values = dict(wire.filler)
    for ours, conv in wire.carried:
        if conv is None:
            values[ours] = getattr(msg, ours)
        else:
            values.update(zip(conv.theirs, conv.write(getattr(msg, ours))))
    return wire.pymavlink_class(**values)


# -- codec ------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Received:
    """A message with the ids of its sender."""

    src_system: int
    src_component: int
    msg: Message


def heartbeat_of(mav_type: int) -> Heartbeat:
    """Our own HEARTBEAT: ``mav_type`` (companion or GCS), not an autopilot, active."""
    return Heartbeat(type=mav_type, autopilot=MavAutopilot.INVALID,
                     system_status=mavlink2.MAV_STATE_ACTIVE)


class Transport(Protocol):
    """What :class:`~mavlink_bridge.session.Session` and the daemon need of a link: our
    messages out, the vehicle's in (with a timeout, never None), the link's clock, and our
    heartbeat. Implemented by :class:`Link` and by the tests' in-memory link, so that the same
    driver runs on both.
    """

    #: Frames our messages; ``codec.system`` / ``codec.component`` are who we are on the link.
    codec: Codec

    def clock(self) -> float:
        """The link's time in seconds (monotonic, any origin)."""
        ...

    def send(self, msg: Message) -> None: ...

    def send_all(self, msgs: Iterable[Message]) -> None: ...

    def recv(self, timeout_s: float) -> list[Received]:
        """What arrives within ``timeout_s``; returns as soon as one batch arrives, ``[]`` when
        nothing does."""
        ...

    def heartbeat_if_due(self, period_s: float = 1.0) -> None:
        """Send our heartbeat if ``period_s`` has passed since the last one."""
        ...


class _Sink:
    def __init__(self) -> None:
        self.chunks: list[bytes] = []

    def write(self, data: bytes) -> None:
        self.chunks.append(bytes(data))


def parse_signing_key(text: str) -> bytes:
    """A 32-byte MAVLink 2 signing key: 64 hex digits as they are, any other text hashed with
    SHA-256 (as MAVProxy's ``signing setup PASSPHRASE`` does)."""
    if not isinstance(text, str) or not text:
        raise LinkURLError("signing key: expected 64 hex digits or a passphrase, got nothing")
    if re.fullmatch(r"[0-9a-fA-F]{64}", text):
        return bytes.fromhex(text)
    return hashlib.sha256(text.encode("utf-8")).digest()


class Codec:
    """Frames our messages as MAVLink 2 with the sender ids ``system``/``component``, and parses
    bytes back (bad CRCs, unknown ids and, with signing, bad or missing signatures are dropped).
    """

    def __init__(self, system: int, component: int, *, signing_key: bytes | None = None,
                 link_id: int = 0, allow_unsigned: bool = False,
                 clock: Callable[[], float] = time.time) -> None:
        self._sink = _Sink()
        self.mav = mavlink2.MAVLink(self._sink, srcSystem=int(system),
                                    srcComponent=int(component))
        self.mav.robust_parsing = True
        #: packets dropped: undecodable (bad CRC, unknown id) / a wrong or missing signature
        self.dropped = 0
        self.bad_signature = 0
        if signing_key is not None:
            if len(signing_key) != 32:
                raise LinkURLError(f"signing key: must be 32 bytes, got {len(signing_key)}")
            s = self.mav.signing
            s.secret_key = bytes(signing_key)
            s.sign_outgoing = True
            s.link_id = int(link_id) & 0xFF
            # Signing timestamps count 10 us units since 2015-01-01 and must only grow.
            s.timestamp = int(max(clock() - 1420070400, 0) * 100_000)
            if allow_unsigned:
                s.allow_unsigned_callback = lambda _mav, _msgid: True

    @property
    def system(self) -> int:
        return self.mav.srcSystem

    @system.setter
    def system(self, value: int) -> None:
        self.mav.srcSystem = int(value)

    @property
    def component(self) -> int:
        return self.mav.srcComponent

    def encode(self, msg: Message) -> bytes:
        self.mav.send(to_pymavlink(msg))
        data = b"".join(self._sink.chunks)
        self._sink.chunks.clear()
        return data

    def decode(self, data: bytes) -> list[Received]:
        out: list[Received] = []
        try:
            parsed = self.mav.parse_buffer(data) or []
        except mavlink2.MAVError as exc:  # only without robust parsing; kept as a guard
            log.debug("dropping undecodable bytes: %s", exc)
            self.dropped += 1
            return out
        for m in parsed:
            if m.get_type() == "BAD_DATA":
                if "signature" in str(getattr(m, "reason", "")).lower():
                    self.bad_signature += 1
                else:
                    self.dropped += 1
                continue
            try:
                msg = from_pymavlink(m)
            except (ValueError, TypeError) as exc:
                log.debug("dropping %s: %s", m.get_type(), exc)
                self.dropped += 1
                continue
            out.append(Received(m.get_srcSystem(), m.get_srcComponent(), msg))
        return out


# -- URLs and connections ---------------------------------------------------------------------

@dataclass(frozen=True, kw_only=True)
class Endpoint:
    """A parsed connection URL."""

    kind: str  # "udpin", "udpout", "tcp", "serial"
    host: str = ""
    port: int = 0
    device: str = ""
    baud: int = 0

    def __str__(self) -> str:
        if self.kind == "serial":
            return f"serial:{self.device}:{self.baud}"
        return f"{self.kind}:{self.host}:{self.port}"


_HOST_LABEL = re.compile(r"(?!-)[A-Za-z0-9-]{1,63}(?<!-)")


def _host(host: str, url: str) -> str:
    """``host``, which must be an IPv4 address or a host name (RFC 1123)."""
    import ipaddress

    if re.fullmatch(r"[0-9.]+", host):
        try:
            ipaddress.IPv4Address(host)
        except ValueError:
            raise LinkURLError(f"connection {url!r}: host {host!r} is not an IPv4 address"
                               ) from None
        return host
    if len(host) > 253 or not all(_HOST_LABEL.fullmatch(label) for label in host.split(".")):
        raise LinkURLError(f"connection {url!r}: host {host!r} is not a host name or an "
                           f"IPv4 address")
    return host


def _port(text: str, url: str) -> int:
    if not text.isdigit() or not 0 < int(text) < 65536:
        raise LinkURLError(f"connection {url!r}: port must be 1..65535, got {text!r}")
    return int(text)


def parse_url(url: str, *, baud: int | None = None) -> Endpoint:
    """Parse a connection URL (see the module docstring). ``baud`` is the default for serial."""
    if not isinstance(url, str) or not url.strip():
        raise LinkURLError("connection: empty URL; use udpin:HOST:PORT, udpout:HOST:PORT, "
                           "tcp:HOST:PORT or serial:DEVICE:BAUD")
    url = url.strip()
    m = re.fullmatch(r"(udpin|udpout|udp|tcp)://?(.*)", url)
    if m:  # MAVSDK-style udpin://host:port
        url = f"{m.group(1)}:{m.group(2)}"
    scheme, _, rest = url.partition(":")
    if scheme in ("udpin", "udpout", "udp", "tcp"):
        host, sep, port = rest.rpartition(":")
        if not sep or not host:
            raise LinkURLError(f"connection {url!r}: expected {scheme}:HOST:PORT")
        kind = "udpin" if scheme == "udp" else scheme
        return Endpoint(kind=kind, host=_host(host, url), port=_port(port, url))
    if scheme == "serial" or url.startswith("/dev/") or re.fullmatch(r"COM\d+(:\d+)?", url):
        body = rest if scheme == "serial" else url
        device, sep, b = body.rpartition(":")
        if not sep or not b.isdigit():
            device, b = body, ""
        if not device:
            raise LinkURLError(f"connection {url!r}: no serial device")
        rate = int(b) if b else (baud or DEFAULT_BAUD)
        if rate <= 0:
            raise LinkURLError(f"connection {url!r}: baud must be > 0, got {rate}")
        return Endpoint(kind="serial", device=device, baud=rate)
    raise LinkURLError(f"connection {url!r}: unknown kind {scheme!r}; use udpin:HOST:PORT, "
                       "udpout:HOST:PORT, tcp:HOST:PORT or serial:DEVICE:BAUD")


@dataclass(frozen=True, kw_only=True)
class Identity:
    """Who we are on the link. ``system`` None: take the vehicle's sysid once it is heard."""

    role: str = "companion"  # or "gcs"
    system: int | None = None
    component: int = COMPANION_COMPONENT

    @classmethod
    def companion(cls, system: int | None = None) -> Identity:
        return cls(role="companion", system=system, component=COMPANION_COMPONENT)

    @classmethod
    def gcs(cls, system: int = GCS_SYSTEM) -> Identity:
        return cls(role="gcs", system=system, component=GCS_COMPONENT)

    @property
    def mav_type(self) -> int:
        return MavType.ONBOARD_CONTROLLER if self.role == "companion" else MavType.GCS


class Link:
    """A MAVLink 2 connection (a :class:`Transport`): ``send`` our messages, ``recv`` them with
    a timeout.

    The transport comes from pymavlink (``mavudp``, ``mavtcp``, ``mavserial``) and is used for
    bytes only; framing, ids and signing are this link's :class:`Codec`. Use as a context
    manager, or call :meth:`close`.
    """

    def __init__(self, endpoint: Endpoint, *, identity: Identity | None = None,
                 signing_key: bytes | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        from pymavlink import mavutil  # transports only; its global dialect is never used

        self.endpoint = endpoint
        self.identity = identity or Identity.companion()
        self.clock = clock
        system = self.identity.system if self.identity.system is not None else 1
        self.codec = Codec(system, self.identity.component, signing_key=signing_key)
        self._last_heartbeat_s = -math.inf
        try:
            if endpoint.kind in ("udpin", "udpout"):
                self._port = mavutil.mavudp(f"{endpoint.host}:{endpoint.port}",
                                            input=endpoint.kind == "udpin")
            elif endpoint.kind == "tcp":
                self._port = mavutil.mavtcp(f"{endpoint.host}:{endpoint.port}", retries=1)
            else:
                try:
                    import serial  # noqa: F401  (pymavlink's serial transport needs it)
                except ImportError:
                    raise LinkError(f"cannot open {endpoint}: serial links need pyserial "
                                    "(pip install pyserial)") from None
                self._port = mavutil.mavserial(endpoint.device, baud=endpoint.baud)
        except LinkError:
            raise
        except (OSError, ValueError) as exc:
            raise LinkError(f"cannot open {endpoint}: {exc}") from exc
        except Exception as exc:  # pymavlink raises bare Exceptions for serial ports
            raise LinkError(f"cannot open {endpoint}: {exc}") from exc
        self._closed = False

    # context manager
    def __enter__(self) -> Link:  # noqa: PYI034 (typing.Self needs Python 3.11)
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            try:
                self._port.close()
            except OSError:
                pass

    def set_system(self, system: int) -> None:
        """Send from now on as ``system`` (a companion takes the vehicle's sysid)."""
        self.codec.system = system

    def send(self, msg: Message) -> None:
        data = self.codec.encode(msg)
        try:
            self._port.write(data)
        except OSError as exc:
            raise LinkError(f"{self.endpoint}: send failed: {exc}") from exc

    def send_all(self, msgs: Iterable[Message]) -> None:
        for m in msgs:
            self.send(m)

    def heartbeat(self) -> None:
        self.send(heartbeat_of(self.identity.mav_type))
        self._last_heartbeat_s = self.clock()

    def heartbeat_if_due(self, period_s: float = 1.0) -> None:
        if self.clock() - self._last_heartbeat_s >= period_s:
            self.heartbeat()

    def _fileno(self) -> int | None:
        try:
            return self._port.fd if self._port.fd is not None else self._port.port.fileno()
        except AttributeError:
            return None

    def recv(self, timeout_s: float) -> list[Received]:
        """Messages that arrive within ``timeout_s`` (returns as soon as one batch arrives)."""
        fd = self._fileno()
        end = self.clock() + max(0.0, timeout_s)
        while True:
            try:
                data = self._port.recv(4096)
            except OSError as exc:
                raise LinkError(f"{self.endpoint}: receive failed: {exc}") from exc
            if data:
                got = self.codec.decode(bytes(data) if not isinstance(data, bytes) else data)
                if got:
                    return got
                continue
            left = end - self.clock()
            if left <= 0:
                return []
            if fd is not None:
                try:
                    select.select([fd], [], [], left)
                except (OSError, ValueError) as exc:
                    raise LinkError(f"{self.endpoint}: {exc}") from exc
            else:
                time.sleep(min(left, 0.005))


def open_link(url: str, *, baud: int | None = None, identity: Identity | None = None,
              signing_key: bytes | None = None) -> Link:
    """Open a :class:`Link` from a connection URL."""
    return Link(parse_url(url, baud=baud), identity=identity, signing_key=signing_key)


# -- finding the autopilot --------------------------------------------------------------------

@dataclass(frozen=True, kw_only=True)
class Vehicle:
    """The autopilot heard on a link."""

    system: int
    component: int
    autopilot: int
    mav_type: int

    @property
    def flavour(self) -> Flavour:
        return Flavour.of_autopilot(self.autopilot)

    @property
    def drops_unrequested_items(self) -> bool:
        """PX4 drops a mission item it did not ask for, so sending ahead is safe there
        (``UploadTransfer.send_ahead``); other vehicles (generic ones with PX4's layout,
        MAVSDK's mission server) are not assumed to."""
        return self.autopilot == MavAutopilot.PX4


def wait_for_autopilot(link: Link, *, timeout_s: float = 10.0, system: int | None = None,
                       on_message: Callable[[Received], None] | None = None) -> Vehicle:
    """Wait for a heartbeat from an autopilot (autopilot != INVALID, not a GCS), sending our own
    heartbeats meanwhile (so that a vehicle that listens learns our address).

    A companion with no fixed sysid takes the vehicle's. Raises LinkError on timeout.
    """
    start = link.clock()
    link.heartbeat()
    heard: dict[tuple[int, int], Heartbeat] = {}
    messages = 0
    while True:
        left = timeout_s - (link.clock() - start)
        if left <= 0:
            raise LinkError(f"no autopilot heartbeat on {link.endpoint} within {timeout_s:g} s: "
                            f"{_what_was_heard(link, heard, messages, system)}")
        for r in link.recv(min(left, 0.5)):
            messages += 1
            if on_message is not None:
                on_message(r)
            m = r.msg
            if isinstance(m, Heartbeat):
                heard[(r.src_system, r.src_component)] = m
            if not isinstance(m, Heartbeat) or m.autopilot == MavAutopilot.INVALID \
                    or m.type == MavType.GCS:
                continue
            if system is not None and r.src_system != system:
                continue
            v = Vehicle(system=r.src_system, component=r.src_component, autopilot=m.autopilot,
                        mav_type=m.type)
            if link.identity.system is None:
                link.set_system(v.system)
            log.info("autopilot %d/%d (%s) on %s", v.system, v.component, v.flavour,
                     link.endpoint)
            return v
        link.heartbeat_if_due()


def _what_was_heard(link: Link, heard: dict, messages: int, system: int | None) -> str:
    """What arrived instead of the autopilot's heartbeat, so that the user knows what to fix."""
    codec = link.codec
    parts = []
    autopilots = sorted(k for k, hb in heard.items()
                        if hb.autopilot != MavAutopilot.INVALID and hb.type != MavType.GCS)
    others = sorted(k for k in heard if k not in autopilots)
    if autopilots and system is not None:
        ids = ", ".join(f"{s}/{c}" for s, c in autopilots)
        parts.append(f"heard the autopilot(s) {ids}, not system {system} "
                     f"(--target-system {system})")
    if others:
        ids = ", ".join(f"{s}/{c}" for s, c in others)
        parts.append(f"heard heartbeats only from non-autopilots {ids} (ground stations or "
                     f"companions)")
    if codec.bad_signature:
        parts.append(f"{codec.bad_signature} packets had a wrong or missing MAVLink 2 signature"
                     f" (check --signing-key)")
    if codec.dropped:
        parts.append(f"{codec.dropped} packets could not be decoded (a wrong baud rate, or "
                     f"not MAVLink)")
    if messages and not heard:
        parts.append(f"{messages} messages but no HEARTBEAT")
    if not parts:
        parts.append("nothing arrived at all (is the vehicle or the router sending to this "
                     "address and port?)")
    return "; ".join(parts)
