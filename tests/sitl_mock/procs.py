"""Running ``python -m sitl_mock`` as a real process, and a pymavlink ground station to talk to
it, for the network tests."""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator

MAVLINK_SILENCE_S = 10.0  # longest wait for any expected message in these tests


def free_udp_port() -> int:
    """A port nobody is bound to right now on 127.0.0.1 (for clients that bind it themselves)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class MockProcess:
    """A running mock; :meth:`stop` ends it with a signal and returns its exit code."""

    def __init__(self, args: list[str], *, module: str = "sitl_mock") -> None:
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        cmd = [sys.executable, "-m", module, *args]
        self.proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                     env=env, text=True, errors="replace")
        self._lines: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        self.returncode: int | None = None

    def _read(self) -> None:
        assert self.proc.stderr is not None
        for line in self.proc.stderr:
            self._lines.append(line)

    def stop(self, sig: int = signal.SIGTERM, timeout_s: float = 10.0) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        return self.wait(timeout_s)

    def wait(self, timeout_s: float) -> int:
        self.returncode = self.proc.wait(timeout=timeout_s)
        self._reader.join(timeout=5)
        return self.returncode

    @property
    def stderr(self) -> str:
        return "".join(self._lines)

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.wait(5)


@contextlib.contextmanager
def running_mock(*args: str, module: str = "sitl_mock") -> Iterator[MockProcess]:
    mock = MockProcess(list(args), module=module)
    try:
        yield mock
    finally:
        if mock.proc.poll() is None:
            mock.stop()
        if mock.returncode not in (None, 0):
            print(mock.stderr, file=sys.stderr)
        mock.close()


class Gcs:
    """A pymavlink (mavutil) ground station listening on a free UDP port of 127.0.0.1."""

    def __init__(self, mavutil, url: str = "udpin:127.0.0.1:0", sysid: int = 245) -> None:
        self.conn = mavutil.mavlink_connection(url, source_system=sysid, source_component=190,
                                               dialect="common")
        self.mav = self.conn.mav
        self.port = self.conn.port.getsockname()[1]

    def expect(self, kind, timeout_s: float = MAVLINK_SILENCE_S, where=lambda m: True):
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            msg = self.conn.recv_match(type=kind, blocking=True, timeout=0.2)
            if msg is not None and where(msg):
                return msg
        raise AssertionError(f"no {kind} within {timeout_s} s")

    def command(self, command: int, *params: float, timeout_s: float = 5.0):
        p = list(params) + [0.0] * (7 - len(params))
        self.mav.command_long_send(1, 1, command, 0, *p)
        return self.expect("COMMAND_ACK", timeout_s, lambda m: m.command == command)

    def arm_when_ready(self, timeout_s: float = 15.0):
        """Arm, asking again after each refusal (as a pilot would) until it is accepted."""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if self.command(400, 1).result == 0:
                return
            self.expect("HEARTBEAT")  # the next heartbeat, then ask again
        raise AssertionError("the vehicle never accepted arming")

    def close(self) -> None:
        self.conn.close()
