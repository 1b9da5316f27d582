"""The one module of ``sitl_mock`` that imports pymavlink.

Everything else takes the MAVLink 2 ``common`` dialect from here (``from .mavlink import
dialect as mav``) and never touches ``mavutil`` or its global dialect state. Bytes become
messages, and messages bytes, only in :class:`Codec`.

>>> from sitl_mock.mavlink import Codec, dialect
>>> a, b = Codec(sysid=1, compid=1), Codec(sysid=255, compid=190)
>>> msgs = b.parse(a.pack(dialect.MAVLink_heartbeat_message(2, 3, 0, 0, 3, 3)))
>>> [(m.get_type(), m.get_srcSystem()) for m in msgs]
[('HEARTBEAT', 1)]
"""

from __future__ import annotations

import logging
import time

from pymavlink.dialects.v20 import common as dialect

from .errors import ConfigError

__all__ = ["Codec", "Message", "dialect", "message_name", "parse_signing_key"]

logger = logging.getLogger(__name__)

Message = dialect.MAVLink_message

# MAVLink signing timestamps count 10 microsecond units since 2015-01-01 00:00 UTC.
_SIGNING_EPOCH_S = 1420070400


def message_name(msg_id: int) -> str:
    """The message's name for logs and errors, e.g. ``MISSION_COUNT``; ``#id`` when unknown."""
    cls = dialect.mavlink_map.get(msg_id)
    return cls.msgname if cls is not None else f"#{msg_id}"


def parse_signing_key(text: str) -> bytes:
    """A 32-byte signing key from 64 hex digits (as MAVProxy's ``signing`` key file holds it)."""
    try:
        key = bytes.fromhex(text.strip())
    except ValueError as exc:
        raise ConfigError(f"signing key {text!r} is not hexadecimal") from exc
    if len(key) != 32:
        raise ConfigError(f"signing key must be 32 bytes (64 hex digits), got {len(key)} bytes")
    return key


class _Collector:
    """A file for pymavlink's ``MAVLink.send`` that keeps the bytes of the last message."""

    def __init__(self) -> None:
        self.data = b""

    def write(self, data: bytes) -> None:
        self.data = bytes(data)


class Codec:
    """Packs and parses MAVLink 2 for one link, with optional signing.

    Parameters
    ----------
    sysid, compid:
        The identity written into every packed message.
    signing_key:
        32 bytes. When given, every packed message is signed and :meth:`parse` drops every
        message that is unsigned or wrongly signed (counted in :attr:`rejected`).
    link_id:
        The signing link id of this link.
    """

    def __init__(self, *, sysid: int, compid: int, signing_key: bytes | None = None,
                 link_id: int = 0) -> None:
        self._out = _Collector()
        self._mav = dialect.MAVLink(self._out, srcSystem=sysid, srcComponent=compid)
        self._mav.robust_parsing = True
        self.rejected = 0
        self.bad = 0
        if signing_key is not None:
            if len(signing_key) != 32:
                raise ConfigError(f"signing key must be 32 bytes, got {len(signing_key)}")
            signing = self._mav.signing
            signing.secret_key = signing_key
            signing.link_id = link_id
            signing.sign_outgoing = True
            signing.allow_unsigned_callback = None
            signing.timestamp = int((time.time() - _SIGNING_EPOCH_S) * 100_000)

    @property
    def signing(self) -> bool:
        return self._mav.signing.secret_key is not None

    def pack(self, msg: Message) -> bytes:
        """The bytes of ``msg`` as MAVLink 2 from this codec's sysid/compid."""
        self._mav.send(msg)
        return self._out.data

    def parse(self, data: bytes) -> list[Message]:
        """The messages in ``data`` (one UDP datagram); bad and rejected ones are left out."""
        try:
            parsed = self._mav.parse_buffer(data) or []
        except dialect.MAVError as exc:
            # robust parsing turns most errors into BAD_DATA; this is what remains.
            logger.debug("unparsable datagram of %d bytes: %s", len(data), exc)
            self.bad += 1
            return []
        good = []
        for msg in parsed:
            if msg.get_type() == "BAD_DATA":
                reason = str(getattr(msg, "reason", ""))
                if "signature" in reason.lower():
                    self.rejected += 1
                    logger.debug("rejected a message with a missing or wrong signature")
                else:
                    self.bad += 1
                    logger.debug("bad data: %s", reason)
                continue
            good.append(msg)
        return good

