"""UDP links in pymavlink's URL style, with MAVLink framing, signing and fault injection.

* ``udpout:HOST:PORT`` sends to a client listening there, and also answers whoever else
  sends to this link's socket.
* ``udpin:HOST:PORT`` listens there and answers everyone who has sent to it.

Each datagram carries one MAVLink 2 message. Faults apply to both directions: what arrives
passes the inbound injector before it is parsed, what leaves passes the outbound one.
"""

from __future__ import annotations

import errno
import logging
import random
import socket
from collections.abc import Sequence
from dataclasses import dataclass

from .errors import LinkURLError
from .faults import FaultConfig, FaultInjector
from .mavlink import Codec, Message

__all__ = ["LinkUrl", "UdpLink", "check_distinct"]

logger = logging.getLogger(__name__)

_MAX_PEERS = 16
_MAX_READS = 1000  # datagrams taken off a socket per turn; the rest wait for the next one
_ANY = "0.0.0.0"


@dataclass(frozen=True)
class LinkUrl:
    """A parsed ``udpin:``/``udpout:`` URL."""

    mode: str
    host: str
    port: int

    @classmethod
    def parse(cls, text: str) -> LinkUrl:
        parts = text.strip().split(":")
        if len(parts) != 3 or parts[0] not in ("udpin", "udpout"):
            raise LinkURLError(f"link {text!r}: expected udpin:HOST:PORT or udpout:HOST:PORT")
        mode, host, port_text = parts
        try:
            port = int(port_text)
        except ValueError:
            raise LinkURLError(f"link {text!r}: port {port_text!r} is not a number") from None
        if not host:
            raise LinkURLError(f"link {text!r}: no host")
        if mode == "udpin" and not 0 <= port <= 65535:
            raise LinkURLError(f"link {text!r}: port {port} out of range; expected 1 to 65535, "
                               f"or 0 for any free port")
        if mode == "udpout" and not 1 <= port <= 65535:
            raise LinkURLError(f"link {text!r}: port {port} out of range; expected 1 to 65535")
        return cls(mode, host, port)

    def address(self) -> tuple[str, int]:
        """(IPv4 address, port) of the host; :class:`LinkURLError` if it does not resolve."""
        try:
            infos = socket.getaddrinfo(self.host, self.port, socket.AF_INET, socket.SOCK_DGRAM)
        except (OSError, UnicodeError) as exc:
            reason = (exc.strerror if isinstance(exc, OSError) and exc.strerror
                      else "not a valid host name")
            raise LinkURLError(f"link {str(self)!r}: host {self.host!r} does not resolve to an "
                               f"IPv4 address ({reason})") from None
        return infos[0][4][0], self.port

    def __str__(self) -> str:
        return f"{self.mode}:{self.host}:{self.port}"


class UdpLink:
    """One UDP socket, its peers, its codec and its faults."""

    def __init__(self, url: LinkUrl, codec: Codec, faults: FaultConfig | None = None, *,
                 seed: int = 0, index: int = 0) -> None:
        self.url = url
        self.codec = codec
        faults = faults or FaultConfig()
        self.inbound = FaultInjector(faults, rng=random.Random(f"{seed}:{index}:in"))
        self.outbound = FaultInjector(faults, rng=random.Random(f"{seed}:{index}:out"))
        self.peers: dict[tuple[str, int], None] = {}
        self.received = 0
        self.sent = 0
        try:
            self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            self.sock.setblocking(False)
            if url.mode == "udpin":
                self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
                self.sock.bind((url.host, url.port))
            else:
                self.sock.bind(("0.0.0.0", 0))
                self._add_peer(url.address())
        except OSError as exc:
            raise LinkURLError(f"link {url}: {exc.strerror or exc}") from exc

    @property
    def local_port(self) -> int:
        return self.sock.getsockname()[1]

    def fileno(self) -> int:
        return self.sock.fileno()

    def close(self) -> None:
        self.sock.close()

    def _add_peer(self, addr: tuple[str, int]) -> None:
        if addr not in self.peers:
            if len(self.peers) >= _MAX_PEERS:
                self.peers.pop(next(iter(self.peers)))
            self.peers[addr] = None
            logger.info("link %s: peer %s:%d", self.url, *addr)

    def read(self, now_s: float) -> None:
        """Take the waiting datagrams off the socket (into the inbound fault queue), at most
        ``_MAX_READS`` of them, so that a flood cannot keep the runner from its stop checks."""
        for _ in range(_MAX_READS):
            try:
                data, addr = self.sock.recvfrom(65535)
            except BlockingIOError:
                return
            except OSError as exc:
                # A peer that went away makes Linux report ECONNREFUSED on the next read.
                if exc.errno in (errno.ECONNREFUSED, errno.ECONNRESET):
                    continue
                raise
            self._add_peer(addr)
            self.inbound.push(data, now_s)

    def messages(self, now_s: float) -> list[Message]:
        """The messages whose datagrams have passed the inbound faults by ``now_s``."""
        out = []
        for data in self.inbound.pop_due(now_s):
            msgs = self.codec.parse(data)
            self.received += len(msgs)
            out.extend(msgs)
        return out

    def send(self, msg: Message, now_s: float) -> None:
        self.outbound.push(self.codec.pack(msg), now_s)

    def flush(self, now_s: float) -> None:
        for data in self.outbound.pop_due(now_s):
            for addr in list(self.peers):
                try:
                    self.sock.sendto(data, addr)
                    self.sent += 1
                except OSError as exc:
                    # Nobody listening (yet): UDP just loses it, like a radio would.
                    if exc.errno not in (errno.ECONNREFUSED, errno.ENETUNREACH, errno.EAGAIN):
                        logger.debug("link %s: send to %s failed: %s", self.url, addr, exc)

    def next_due(self) -> float | None:
        times = [t for t in (self.inbound.next_due(), self.outbound.next_due()) if t is not None]
        return min(times) if times else None

    def summary(self) -> str:
        i, o = self.inbound.stats, self.outbound.stats
        text = (f"{self.url}: received {self.received} messages, sent {self.sent} datagrams")
        if self.inbound.config.any:
            text += (f"; faults in: dropped {i.dropped}, duplicated {i.duplicated}, reordered "
                     f"{i.reordered}; out: dropped {o.dropped}, duplicated {o.duplicated}, "
                     f"reordered {o.reordered}")
        if self.codec.signing:
            text += f"; rejected {self.codec.rejected} unsigned or badly signed"
        return text


def check_distinct(urls: Sequence[LinkUrl]) -> None:
    """:class:`LinkURLError` if two links would bind, or send to, the same host and port.

    Two ``udpin`` on one port clash if their addresses are equal or one is ``0.0.0.0`` (each
    would get some of the datagrams); two ``udpout`` to one address would send everything
    twice; a ``udpout`` to a ``udpin`` of the same mock would talk to itself. ``udpin`` port 0
    (any free port) clashes with nothing.

    >>> check_distinct([LinkUrl.parse("udpin:127.0.0.1:14550"), LinkUrl.parse("udpin:0.0.0.0:14550")])
    Traceback (most recent call last):
    ...
    sitl_mock.errors.LinkURLError: --link udpin:127.0.0.1:14550 and --link udpin:0.0.0.0:14550 both bind port 14550
    """
    resolved: list[tuple[LinkUrl, str]] = []
    for url in urls:
        ip, port = url.address()
        for other, other_ip in resolved:
            if port != other.port or port == 0:
                continue
            if url == other:
                raise LinkURLError(f"--link {url} given twice")
            both = f"--link {other} and --link {url}"
            if url.mode == other.mode == "udpin":
                if ip == other_ip or _ANY in (ip, other_ip):
                    raise LinkURLError(f"{both} both bind port {port}")
            elif url.mode == other.mode:
                if ip == other_ip:
                    raise LinkURLError(f"{both} both send to {ip}:{port}")
            else:
                (listen, listen_ip), (send, send_ip) = sorted(
                    [(url, ip), (other, other_ip)], key=lambda u: u[0].mode)
                if send_ip == listen_ip or listen_ip == _ANY and _is_local(send_ip):
                    raise LinkURLError(f"--link {send} would send to the mock's own --link "
                                       f"{listen}")
        resolved.append((url, ip))


def _is_local(ip: str) -> bool:
    return ip == _ANY or ip.startswith("127.")
