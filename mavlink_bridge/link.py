"""The link layer: the one module of the bridge that touches pymavlink.

- :func:`parse_url`: ``udpin:HOST:PORT``, ``udpout:HOST:PORT``, ``tcp:HOST:PORT``,
  ``serial:DEVICE[:BAUD]`` or a bare device path (``/dev/ttyACM0``, ``COM3``) with a baud rate.
- :class:`Codec`: our :mod:`~mavlink_bridge.protocol` messages <-> MAVLink 2 bytes, with its own
  ``pymavlink.dialects.v20.common.MAVLink`` instance (so no global dialect, always MAVLink 2),
  the sender's ids, and optional MAVLink 2 signing.
- :class:`Link`: a connection (pymavlink's transports carry the bytes; our codec frames them)
  that sends messages and receives them with a timeout, never returning None.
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
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import common as mavlink2

from .errors import LinkError, LinkURLError
from .protocol import (
    GLOBAL_FRAMES,
    CommandAck,
    CommandLong,
    ExtendedSysState,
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
    "Vehicle",
    "flavour_of",
    "from_pymavlink",
    "open_link",
    "parse_signing_key",
    "parse_url",
    "to_pymavlink",
    "wait_for_autopilot",
]

log = logging.getLogger(__name__)

COMPANION_COMPONENT = 191  # MAV_COMP_ID_ONBOARD_COMPUTER
GCS_SYSTEM = 255
GCS_COMPONENT = 190  # MAV_COMP_ID_MISSIONPLANNER
DEFAULT_BAUD = 57600
_MAV_STATE_ACTIVE = 4


# -- messages <-> pymavlink -------------------------------------------------------------------

def _item_from(m: Any, legacy: bool) -> MissionItem:
    x, y = m.x, m.y
    if legacy:
        # MISSION_ITEM carries degrees as float32 for global frames; other frames raw values.
        scale = 1e7 if m.frame in GLOBAL_FRAMES else 1.0
        x, y = round(float(x) * scale), round(float(y) * scale)
    return MissionItem(seq=m.seq, frame=m.frame, command=m.command, current=m.current,
                       autocontinue=m.autocontinue, param1=m.param1, param2=m.param2,
                       param3=m.param3, param4=m.param4, x=int(x), y=int(y), z=m.z,
                       mission_type=getattr(m, "mission_type", 0))


#: Telemetry messages whose fields carry the MAVLink names: pymavlink name -> (our class, the
#: fields in the order of pymavlink's constructor, with values for the ones we do not keep).
_TELEMETRY: dict[str, tuple[type, tuple[str, ...], dict[str, Any]]] = {
    "GLOBAL_POSITION_INT": (GlobalPositionInt, ("time_boot_ms", "lat", "lon", "alt",
                                                "relative_alt", "vx", "vy", "vz", "hdg"), {}),
    "GPS_RAW_INT": (GpsRawInt, ("time_usec", "fix_type", "lat", "lon", "alt", "eph", "epv",
                                "vel", "cog", "satellites_visible"),
                    {"time_usec": 0, "alt": 0, "eph": 65535, "epv": 65535, "vel": 65535,
                     "cog": 65535}),
    "HOME_POSITION": (HomePosition, ("latitude", "longitude", "altitude", "x", "y", "z", "q",
                                     "approach_x", "approach_y", "approach_z"),
                      {"x": 0.0, "y": 0.0, "z": 0.0, "q": [1.0, 0.0, 0.0, 0.0],
                       "approach_x": 0.0, "approach_y": 0.0, "approach_z": 0.0}),
    "EXTENDED_SYS_STATE": (ExtendedSysState, ("vtol_state", "landed_state"), {}),
    "MISSION_ITEM_REACHED": (MissionItemReached, ("seq",), {}),
}
_TELEMETRY_NAME = {cls: name for name, (cls, _, _) in _TELEMETRY.items()}


def from_pymavlink(m: Any) -> Message:
    """A pymavlink message as one of ours (:class:`Unknown` for the rest)."""
    name = m.get_type()
    telemetry = _TELEMETRY.get(name)
    if telemetry is not None:
        cls, names, unused = telemetry
        return cls(**{f: getattr(m, f) for f in names if f not in unused})
    if name == "HEARTBEAT":
        return Heartbeat(type=m.type, autopilot=m.autopilot, base_mode=m.base_mode,
                         custom_mode=m.custom_mode, system_status=m.system_status)
    if name in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
        return MissionRequest(target_system=m.target_system,
                              target_component=m.target_component, seq=m.seq,
                              mission_type=getattr(m, "mission_type", 0),
                              legacy=name == "MISSION_REQUEST")
    if name in ("MISSION_ITEM_INT", "MISSION_ITEM"):
        return MissionItemInt(target_system=m.target_system,
                              target_component=m.target_component,
                              item=_item_from(m, name == "MISSION_ITEM"),
                              legacy=name == "MISSION_ITEM")
    if name == "MISSION_ACK":
        return MissionAck(target_system=m.target_system, target_component=m.target_component,
                          type=m.type, mission_type=getattr(m, "mission_type", 0))
    if name == "MISSION_COUNT":
        return MissionCount(target_system=m.target_system, target_component=m.target_component,
                            count=m.count, mission_type=getattr(m, "mission_type", 0))
    if name == "MISSION_REQUEST_LIST":
        return MissionRequestList(target_system=m.target_system,
                                  target_component=m.target_component,
                                  mission_type=getattr(m, "mission_type", 0))
    if name == "MISSION_CLEAR_ALL":
        return MissionClearAll(target_system=m.target_system,
                               target_component=m.target_component,
                               mission_type=getattr(m, "mission_type", 0))
    if name == "MISSION_SET_CURRENT":
        return MissionSetCurrent(target_system=m.target_system,
                                 target_component=m.target_component, seq=m.seq)
    if name == "MISSION_CURRENT":
        return MissionCurrent(seq=m.seq, total=getattr(m, "total", 0),
                              mission_state=getattr(m, "mission_state", 0))
    if name == "COMMAND_ACK":
        return CommandAck(command=m.command, result=m.result,
                          target_system=getattr(m, "target_system", 0),
                          target_component=getattr(m, "target_component", 0))
    if name == "COMMAND_LONG":
        return CommandLong(target_system=m.target_system, target_component=m.target_component,
                           command=m.command, confirmation=m.confirmation,
                           params=(m.param1, m.param2, m.param3, m.param4, m.param5, m.param6,
                                   m.param7))
    if name == "TIMESYNC":
        return Timesync(tc1=m.tc1, ts1=m.ts1)
    if name == "STATUSTEXT":
        text = m.text.decode("utf-8", "replace") if isinstance(m.text, bytes) else str(m.text)
        return StatusText(severity=m.severity, text=text.rstrip("\x00"))
    return Unknown(name=name)


def to_pymavlink(msg: Message) -> Any:
    """One of our messages as a pymavlink ``common`` (MAVLink 2) message object."""
    name = _TELEMETRY_NAME.get(type(msg))
    if name is not None:
        _, names, unused = _TELEMETRY[name]
        cls = getattr(mavlink2, f"MAVLink_{name.lower()}_message")
        return cls(*(unused[f] if f in unused else getattr(msg, f) for f in names))
    if isinstance(msg, MissionItemInt):
        it = msg.item
        return mavlink2.MAVLink_mission_item_int_message(
            msg.target_system, msg.target_component, it.seq, it.frame, it.command, it.current,
            it.autocontinue, it.param1, it.param2, it.param3, it.param4, it.x, it.y, it.z,
            it.mission_type)
    if isinstance(msg, MissionRequest):
        cls = (mavlink2.MAVLink_mission_request_message if msg.legacy
               else mavlink2.MAVLink_mission_request_int_message)
        return cls(msg.target_system, msg.target_component, msg.seq, msg.mission_type)
    if isinstance(msg, MissionCount):
        return mavlink2.MAVLink_mission_count_message(msg.target_system, msg.target_component,
                                                      msg.count, msg.mission_type)
    if isinstance(msg, MissionAck):
        return mavlink2.MAVLink_mission_ack_message(msg.target_system, msg.target_component,
                                                    msg.type, msg.mission_type)
    if isinstance(msg, MissionRequestList):
        return mavlink2.MAVLink_mission_request_list_message(
            msg.target_system, msg.target_component, msg.mission_type)
    if isinstance(msg, MissionClearAll):
        return mavlink2.MAVLink_mission_clear_all_message(
            msg.target_system, msg.target_component, msg.mission_type)
    if isinstance(msg, MissionSetCurrent):
        return mavlink2.MAVLink_mission_set_current_message(msg.target_system,
                                                            msg.target_component, msg.seq)
    if isinstance(msg, MissionCurrent):
        return mavlink2.MAVLink_mission_current_message(msg.seq, msg.total, msg.mission_state)
    if isinstance(msg, CommandLong):
        return mavlink2.MAVLink_command_long_message(
            msg.target_system, msg.target_component, msg.command, msg.confirmation,
            *msg.params)
    if isinstance(msg, CommandAck):
        return mavlink2.MAVLink_command_ack_message(
            msg.command, msg.result, 0, 0, msg.target_system, msg.target_component)
    if isinstance(msg, Heartbeat):
        return mavlink2.MAVLink_heartbeat_message(msg.type, msg.autopilot, msg.base_mode,
                                                  msg.custom_mode, msg.system_status, 3)
    if isinstance(msg, Timesync):
        return mavlink2.MAVLink_timesync_message(msg.tc1, msg.ts1)
    if isinstance(msg, StatusText):
        return mavlink2.MAVLink_statustext_message(msg.severity, msg.text.encode()[:50])
    raise TypeError(f"cannot send {type(msg).__name__}")


# -- codec ------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Received:
    """A message with the ids of its sender."""

    src_system: int
    src_component: int
    msg: Message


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
    """A MAVLink 2 connection: ``send`` our messages, ``recv`` them with a timeout.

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

    def send_all(self, msgs: list[Message]) -> None:
        for m in msgs:
            self.send(m)

    def heartbeat(self) -> None:
        self.send(Heartbeat(type=self.identity.mav_type, autopilot=MavAutopilot.INVALID,
                            system_status=_MAV_STATE_ACTIVE))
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
    def flavour(self) -> str:
        return flavour_of(self.autopilot)


def flavour_of(autopilot: int) -> str:
    """"ardupilot" for MAV_AUTOPILOT_ARDUPILOTMEGA, "px4" for the rest (PX4 and generic
    autopilots keep no home slot in the mission)."""
    return "ardupilot" if autopilot == MavAutopilot.ARDUPILOTMEGA else "px4"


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
