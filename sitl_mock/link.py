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
from dataclasses import dataclass

from .errors import LinkUrlError
from .faults import FaultConfig, FaultInjector
from .mavlink import Codec, Message

__all__ = ["LinkUrl", "UdpLink"]

logger = logging.getLogger(__name__)

_MAX_PEERS = 16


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
            raise LinkUrlError(f"link {text!r}: expected udpin:HOST:PORT or udpout:HOST:PORT")
        mode, host, port_text = parts
        try:
            port = int(port_text)
        except ValueError:
            raise LinkUrlError(f"link {text!r}: port {port_text!r} is not a number") from None
        if not 0 <= port <= 65535 or (mode == "udpout" and port == 0):
            raise LinkUrlError(f"link {text!r}: port {port} out of range")
        if not host:
            raise LinkUrlError(f"link {text!r}: no host")
        return cls(mode, host, port)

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
                self._add_peer((socket.gethostbyname(url.host), url.port))
        except OSError as exc:
            raise LinkUrlError(f"link {url}: {exc.strerror or exc}") from exc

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
        """Take every waiting datagram off the socket (into the inbound fault queue)."""
        while True:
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
