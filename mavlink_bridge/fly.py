"""The thin loop of ``blovl fly`` around the :class:`~mavlink_bridge.director.Director`.

It moves messages from the link to the director, runs the director's actions on the
:class:`~mavlink_bridge.session.Session` (uploads verified by download, commands, set-current,
downloads), looks at the obstacle file, and tells the user: one line per event on stdout, a
live status line on a terminal, every event and telemetry sample as JSON lines in the log
(appended and flushed as they happen), the state file after every verified upload (so that a
restart carries on), and the picture at the end.

Signals: the first SIGINT or SIGTERM lets the action that runs finish (an upload is never left
half-done by us) and then stops; a second one cancels the transfer, and the loop commands hold.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import os
import signal
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, TextIO

from planner.io import write_json_atomic
from planner.result import jsonable

from .director import (
    Command,
    Director,
    Download,
    Event,
    Exit,
    SetCurrent,
    Upload,
    UploadOutcome,
)
from .errors import BridgeError, TransferError, UploadError
from .link import Link, Received, Vehicle
from .modes import HOLD_MODES, set_mode_params
from .obstacle_file import ObstacleFile
from .protocol import Cmd, GlobalPositionInt
from .service import upload_parts
from .session import Session

__all__ = ["Console", "FlightLog", "StateFile", "StopFlag", "run_flight", "scenario_digest"]

log = logging.getLogger(__name__)

_LIVE_PERIOD_S = 0.25
_RECV_S = 0.01


def scenario_digest(scenario: Any) -> str:
    """A digest of the scenario's content (what a state file was written for)."""
    text = json.dumps(scenario.to_dict(), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


class StopFlag:
    """Set by the first SIGINT or SIGTERM; a second one raises KeyboardInterrupt."""

    def __init__(self) -> None:
        self.reason: str | None = None

    def _handler(self, signum: int, _frame: object) -> None:
        if self.reason is not None:
            raise KeyboardInterrupt
        self.reason = signal.Signals(signum).name

    @contextlib.contextmanager
    def installed(self) -> Iterator[StopFlag]:
        previous = {}
        try:
            for sig in (signal.SIGINT, signal.SIGTERM):
                previous[sig] = signal.signal(sig, self._handler)
        except ValueError:
            pass  # not the main thread
        try:
            yield self
        finally:
            for sig, handler in previous.items():
                signal.signal(sig, handler)


class Console:
    """Event lines on ``out``; a live status line on ``err`` when it is a terminal. The
    defaults are the process's ``sys.stdout`` and ``sys.stderr`` when the console is made (not
    when this module was imported: they may have been replaced since)."""

    def __init__(self, out: TextIO | None = None, err: TextIO | None = None, *,
                 live: bool | None = None, quiet_kinds: tuple[str, ...] = ()) -> None:
        self.out = sys.stdout if out is None else out
        self.err = sys.stderr if err is None else err
        self.live = self.err.isatty() if live is None else live
        self.quiet_kinds = quiet_kinds
        self._live_shown = False
        self._next_live_s = 0.0
        self._t0 = time.monotonic()

    def event(self, ev: Event) -> None:
        if ev.kind in self.quiet_kinds:
            return
        self._clear()
        stamp = time.monotonic() - self._t0
        self.out.write(f"[{stamp:7.2f}] {ev.text}\n")
        self.out.flush()

    def status(self, text: str) -> None:
        if not self.live:
            return
        now = time.monotonic()
        if now < self._next_live_s:
            return
        self._next_live_s = now + _LIVE_PERIOD_S
        self.err.write("\r\x1b[K" + text[:200])
        self.err.flush()
        self._live_shown = True

    def _clear(self) -> None:
        if self._live_shown:
            self.err.write("\r\x1b[K")
            self.err.flush()
            self._live_shown = False

    def close(self) -> None:
        self._clear()


class FlightLog:
    """JSON lines, appended and flushed one by one (a crash loses nothing written)."""

    def __init__(self, path: str | os.PathLike | None) -> None:
        self.path = path
        self._f = None if path is None else open(path, "a", encoding="utf-8")  # noqa: SIM115
        self._t0 = time.monotonic()

    def write(self, record: dict) -> None:
        if self._f is None:
            return
        record = {"t_unix": round(time.time(), 3),
                  "t_s": round(time.monotonic() - self._t0, 3), **record}
        self._f.write(json.dumps(jsonable(record, digits=4), separators=(",", ":")) + "\n")
        self._f.flush()

    def close(self) -> None:
        if self._f is not None:
            self._f.close()
            self._f = None


class StateFile:
    """The daemon's own state (atomically replaced): what a restart needs to carry on."""

    def __init__(self, path: str | os.PathLike, *, digest: str) -> None:
        self.path = Path(path)
        self.digest = digest

    def load(self) -> dict | None:
        """The saved state of this scenario, or None (none, unreadable, or another scenario:
        then the message says so in the log)."""
        try:
            data = json.loads(self.path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            return None
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            log.warning("state file %s unreadable (%s): starting without it", self.path, exc)
            return None
        if not isinstance(data, dict) or data.get("format") != "blovl-fly-state":
            log.warning("state file %s is not a blovl fly state: ignored", self.path)
            return None
        if data.get("scenario_digest") != self.digest:
            # a state of another scenario: its flight is not ours to carry on
            data = {**data, "other_scenario": True}
        return data

    def save(self, snapshot: dict, **extra: Any) -> None:
        doc = {"format": "blovl-fly-state", "version": 1, "scenario_digest": self.digest,
               "saved_unix": round(time.time(), 3), **extra, **snapshot}
        self.path.parent.mkdir(parents=True, exist_ok=True)
        write_json_atomic(self.path, jsonable(doc))


def _sample(d: Director, msg: GlobalPositionInt) -> dict:
    vs = d.vs
    return {"telemetry": {
        "enu_m": None if vs.position_enu is None else vs.position_enu.tolist(),
        "velocity_m_s": vs.velocity_enu.tolist(), "mode": vs.mode, "armed": vs.armed,
        "seq": vs.mission_seq, "lat": msg.lat / 1e7, "lon": msg.lon / 1e7,
        "rel_alt_m": msg.relative_alt / 1000.0}}


def run_flight(director: Director, link: Link, vehicle: Vehicle, session: Session, *,
               obstacle_file: ObstacleFile | None = None, console: Console | None = None,
               flight_log: FlightLog | None = None, state: StateFile | None = None,
               state_extra: Callable[[], dict] | None = None, stop: StopFlag | None = None,
               attempts: int = 3,
               on_tick: Callable[[Director, float], None] | None = None) -> int:
    """Fly until the director exits; its exit code.

    ``on_tick(director, now_s)`` is called every turn (the demo drops its pop-up from there).
    """
    console = console or Console()
    clock = link.clock

    def feed(r: Received) -> None:
        if (r.src_system, r.src_component) != (vehicle.system, vehicle.component):
            return
        now = clock()
        director.observe(r.msg, now)
        if isinstance(r.msg, GlobalPositionInt) and flight_log is not None:
            flight_log.write(_sample(director, r.msg))

    session.on_message = feed

    def drain() -> None:
        while director.events:
            ev = director.events.popleft()
            # the log line first: whoever wakes on the console line finds it written
            if flight_log is not None:
                flight_log.write({"event": ev.kind, "text": ev.text, **ev.data})
            console.event(ev)
        if director.state_dirty and state is not None:
            director.state_dirty = False
            try:
                state.save(director.snapshot(), **(state_extra() if state_extra else {}))
            except OSError as exc:
                console.event(Event("error", f"cannot write the state file {state.path}: "
                                    f"{exc.strerror}", clock()))

    try:
        while director.exit is None:
            now = clock()
            if stop is not None and stop.reason is not None:
                director.request_stop(stop.reason)
            for r in link.recv(_RECV_S):
                feed(r)
            now = clock()
            if obstacle_file is not None:
                extras = obstacle_file.poll(now)
                if extras is not None:
                    changed = now
                    if obstacle_file.mtime_s is not None:
                        changed = now - max(0.0, time.time() - obstacle_file.mtime_s)
                    director.set_extras(extras, now, changed_s=changed)
            if on_tick is not None:
                on_tick(director, now)
            action = director.next_action(now)
            if action is not None:
                outcome = _execute(action, session, director.flavour, attempts, clock)
                director.complete(action, outcome, clock())
            link.heartbeat_if_due()
            drain()
            console.status(director.status(clock()))
    except KeyboardInterrupt:
        # a second signal during a transfer: the transfer was cancelled; hold if in flight
        drain()
        if director.flight_started:
            _hold_now(session, director.flavour, console, clock)
        console.event(Event("exit", "interrupted", clock()))
        return Exit.INTERRUPTED
    finally:
        drain()
        console.close()
    return director.exit[0]


def _hold_now(session: Session, flavour: str, console: Console, clock) -> None:
    for mode in HOLD_MODES[flavour]:
        try:
            result = session.command(Cmd.DO_SET_MODE, set_mode_params(flavour, mode), retries=2)
        except (BridgeError, KeyboardInterrupt):
            result = None
        if result == 0:
            console.event(Event("hold", f"commanded {mode}", clock()))
            return
    console.event(Event("error", "could not command hold", clock()))


def _execute(action: Any, session: Session, flavour: str, attempts: int, clock) -> Any:
    if isinstance(action, Command):
        try:
            return session.command(action.command, action.params, retries=action.retries)
        except BridgeError as exc:
            log.warning("%s: %s", action.purpose, exc)
            return None
    if isinstance(action, Upload):
        parts = []
        if action.fence_before is not None:
            parts.append(("fence", action.fence_before))
        parts.append(("mission", action.mission))
        if action.fence_after is not None:
            parts.append(("fence", action.fence_after))
        t0 = clock()
        # In flight the director tries once more itself (from a new plan) and then holds:
        # an upload that retries for seconds lets the vehicle fly on towards what blocked it.
        tries = attempts if action.purpose == "initial" else 1
        try:
            summary = upload_parts(session, parts, flavour=flavour, attempts=tries)
        except UploadError as exc:
            done = getattr(exc, "verified_parts", ())
            mission_ok = "mission" in done
            return UploadOutcome(ok=False, mission_ok=mission_ok, elapsed_s=clock() - t0,
                                 error=exc, may_be_damaged=exc.mission_may_be_damaged)
        except BridgeError as exc:
            return UploadOutcome(ok=False, elapsed_s=clock() - t0, error=exc)
        return UploadOutcome(ok=True, mission_ok=True, elapsed_s=clock() - t0,
                             retries=summary.retries, may_be_damaged=False)
    if isinstance(action, SetCurrent):
        try:
            session.set_current(action.seq)
            return True
        except BridgeError as exc:
            return exc
    if isinstance(action, Download):
        try:
            return session.download(mission_type=0, attempts=attempts)
        except (TransferError, BridgeError) as exc:
            return exc
    raise TypeError(f"unknown action {action!r}")
