"""Running ``blovl fly`` as a real process next to ``python -m sitl_mock``, for the end-to-end
tests: its JSON log followed as it is written, a UDP relay that can cut the link, the mock's
flown track in the scenario's frame. Every wait is for a line or a message, with a timeout.

The log is followed with Linux inotify: a wait sleeps in ``select`` until the process writes
to the log (or exits), and never polls the file on a timer.

:func:`fly_each_flavour` flies a test's flight on both autopilots at the same time.
"""

from __future__ import annotations

import ctypes
import json
import os
import select
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

import planner
import planner.generate
from planner import Origin
from planner.geodesy import wgs84_to_enu
from sitl_mock.track import read_track

ORIGIN = Origin(lat_deg=47.397742, lon_deg=8.545594, alt_m=488.0)
FLAVOURS = ("ardupilot", "px4")


def fly_each_flavour(flight: Callable[..., None], tmp_path: Path, **each: dict) -> None:
    """``flight(flavour=..., tmp_path=..., **{name: each[name][flavour]})`` for every flavour at
    the same time, each in a thread with a folder of its own under ``tmp_path`` (so its own
    mock, ports, processes and files). The flights run in real time and mostly wait for the
    vehicle, so both take about as long as one. Fails after both have ended, naming the
    flavour of each failure (the first one's traceback chained)."""
    folders = {f: tmp_path / f for f in FLAVOURS}
    for folder in folders.values():
        folder.mkdir()
    with ThreadPoolExecutor(max_workers=len(FLAVOURS), thread_name_prefix="flight") as pool:
        running = {f: pool.submit(flight, flavour=f, tmp_path=folders[f],
                                  **{name: values[f] for name, values in each.items()})
                   for f in FLAVOURS}
        failed = {f: job.exception() for f, job in running.items()}
    failed = {f: exc for f, exc in failed.items() if exc is not None}
    if failed:
        raise AssertionError("\n\n".join(f"[{f}] {type(exc).__name__}: {exc}"
                                          for f, exc in failed.items())
                             ) from next(iter(failed.values()))


def small_scenario(path: Path, *, n: int = 25, seed: int = 2, start=(20, 15, 20),
                   target=(320, 300, 50), area_m: float = 350.0) -> planner.Scenario:
    """A city of ``n`` boxes on ``area_m`` with an origin at the mock's default home, written
    to ``path``."""
    s = planner.generate.random_scenario(n=n, seed=seed, area_m=area_m, start=start,
                                         target=target, origin=ORIGIN, name=f"e2e-{n}")
    planner.save_scenario(s, path)
    return s


def clear_point(scenario, near, *, margin_m: float = 15.0) -> list[float]:
    """A point near ``near`` at least ``margin_m`` from every obstacle."""
    from planner.scenario import point_prism_distance

    rng = np.random.default_rng(0)
    for _ in range(2000):
        p = np.array(near, dtype=float) + np.r_[rng.uniform(-60, 60, 2), 0.0]
        if point_prism_distance(p[None], scenario.obstacles).min() >= margin_m:
            return p.tolist()
    raise AssertionError(f"no point {margin_m} m clear of the obstacles near {near}")


class LogWatch:
    """Readable (``select``) once a file has been written to or closed since :meth:`clear`
    (Linux inotify: IN_MODIFY, IN_CLOSE_WRITE)."""

    _EVENTS = 0x00000002 | 0x00000008

    def __init__(self, path: Path) -> None:
        libc = ctypes.CDLL(None, use_errno=True)
        if not hasattr(libc, "inotify_init1"):
            raise OSError("following a log as it is written needs Linux inotify")
        self._fd = libc.inotify_init1(os.O_NONBLOCK | os.O_CLOEXEC)
        if self._fd < 0:
            raise OSError(ctypes.get_errno(), "inotify_init1 failed")
        if libc.inotify_add_watch(self._fd, os.fsencode(path), self._EVENTS) < 0:
            err = ctypes.get_errno()
            os.close(self._fd)
            raise OSError(err, f"inotify_add_watch {path} failed")

    def fileno(self) -> int:
        return self._fd

    def clear(self) -> None:
        """Forget the writes so far (call before reading the file: a write after that read
        makes it readable again)."""
        try:
            while os.read(self._fd, 65536):
                pass
        except BlockingIOError:
            pass

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1


class FlyProcess:
    """``python -m mavlink_bridge fly ...`` with ``--log``; its output kept, its log followed."""

    def __init__(self, args: list[str], log: Path) -> None:
        self.log = log
        log.touch()  # fly appends to it; it must exist to be watched
        self._watch = LogWatch(log)
        # written to (by the output reader) when the process has closed its output: exited
        self._exit_r, self._exit_w = os.pipe()
        self._exited = threading.Event()
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        self.proc = subprocess.Popen([sys.executable, "-m", "mavlink_bridge", "fly", *args,
                                      "--log", str(log), "--quiet"],
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                     env=env, errors="replace")
        self.lines: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        self._offset = 0
        self.records: list[dict] = []

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.append(line)
        self._exited.set()
        try:
            os.write(self._exit_w, b"x")
        except OSError:
            pass  # closed already: nobody waits any more

    @property
    def output(self) -> str:
        return "".join(self.lines)

    def poll_log(self) -> list[dict]:
        """New complete records of the log since the last call."""
        if not self.log.exists():
            return []
        with open(self.log, encoding="utf-8") as f:
            f.seek(self._offset)
            chunk = f.read()
        end = chunk.rfind("\n") + 1
        self._offset += len(chunk[:end].encode("utf-8"))
        new = [json.loads(line) for line in chunk[:end].splitlines() if line.strip()]
        self.records += new
        return new

    def mark(self) -> int:
        """The number of log records so far (to wait for one written after now)."""
        self.poll_log()
        return len(self.records)

    def wait_for(self, predicate, timeout_s: float, what: str, *, since: int = 0):
        """The first log record from number ``since`` on for which ``predicate`` is true; waits
        for the process to write to its log (or to exit), at most ``timeout_s``."""
        end = time.monotonic() + timeout_s
        seen = since
        while True:
            exited = self._exited.is_set()  # (then everything it wrote is in the file)
            self._watch.clear()
            self.poll_log()
            for r in self.records[seen:]:
                if predicate(r):
                    return r
            seen = len(self.records)
            if exited:
                code = self.proc.wait(5)
                raise AssertionError(f"blovl fly exited ({code}) before {what}:\n{self.output}")
            left = end - time.monotonic()
            if left <= 0:
                raise AssertionError(f"no {what} within {timeout_s} s:\n{self.output}")
            select.select([self._watch, self._exit_r], [], [], left)

    def event(self, kind: str, timeout_s: float = 60.0, where=lambda r: True, *,
              since: int = 0) -> dict:
        return self.wait_for(lambda r: r.get("event") == kind and where(r), timeout_s,
                             f"event {kind!r}", since=since)

    def events(self, kind: str) -> list[dict]:
        self.poll_log()
        return [r for r in self.records if r.get("event") == kind]

    def flown_m(self) -> float:
        pts = [r["telemetry"]["enu_m"] for r in self.records
               if "telemetry" in r and r["telemetry"]["enu_m"] is not None]
        return planner.path_length(np.array(pts)) if len(pts) >= 2 else 0.0

    def wait(self, timeout_s: float = 120.0) -> int:
        try:
            code = self.proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            raise AssertionError(f"blovl fly did not exit within {timeout_s} s:\n"
                                 f"{self.output}") from None
        self._reader.join(timeout=5)
        self.poll_log()
        return code

    def kill(self, sig: int = signal.SIGKILL) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(sig)

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(5)
        self._reader.join(timeout=5)
        self._watch.close()
        for fd in (self._exit_r, self._exit_w):
            if fd >= 0:
                os.close(fd)
        self._exit_r = self._exit_w = -1


class Relay:
    """A UDP relay between the mock (which sends to ``vehicle_port``) and a client listening
    on ``client_port``; :meth:`cut` drops everything both ways, as a radio out of range."""

    def __init__(self, client_port: int) -> None:
        self.vehicle_side = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.vehicle_side.bind(("127.0.0.1", 0))
        self.vehicle_port = self.vehicle_side.getsockname()[1]
        self.client_side = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.client_side.bind(("127.0.0.1", 0))
        self.client = ("127.0.0.1", client_port)
        self.vehicle: tuple | None = None
        self.dark = False
        self._stop = False
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        socks = [self.vehicle_side, self.client_side]
        while not self._stop:
            ready, _, _ = select.select(socks, [], [], 0.05)
            for s in ready:
                try:
                    data, addr = s.recvfrom(65535)
                except OSError:
                    continue
                if s is self.vehicle_side:
                    self.vehicle = addr
                    if not self.dark:
                        self._send(self.client_side, data, self.client)
                elif self.vehicle is not None and not self.dark:
                    self._send(self.vehicle_side, data, self.vehicle)

    @staticmethod
    def _send(sock: socket.socket, data: bytes, addr: tuple) -> None:
        try:
            sock.sendto(data, addr)
        except OSError:
            pass  # nobody listening yet: UDP loses it

    def cut(self) -> None:
        self.dark = True

    def restore(self) -> None:
        self.dark = False

    def close(self) -> None:
        self._stop = True
        self._thread.join(timeout=2)
        self.vehicle_side.close()
        self.client_side.close()


def flown_track(track_file: Path) -> np.ndarray:
    """The mock's --track in the scenario's ENU frame (up above the origin's ground), from
    takeoff on."""
    recs = [r for r in read_track(str(track_file)) if not r["landed"]]
    if not recs:
        return np.zeros((0, 3))
    lla = np.array([[r["lat"], r["lon"], r["alt_m"] - ORIGIN.alt_m] for r in recs])
    return wgs84_to_enu(lla, ORIGIN)


def last_path(fly: FlyProcess) -> np.ndarray:
    """The path in force: the last planned or replanned waypoints in the log."""
    fly.poll_log()
    for r in reversed(fly.records):
        if r.get("event") in ("planned", "replanned") and r.get("waypoints"):
            return np.array(r["waypoints"])
    raise AssertionError("no plan in the log yet")
