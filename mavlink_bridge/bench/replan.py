"""Benchmark: replanning in flight, from the trigger to the verified re-upload.

Each flight is what ``blovl fly --arm`` does on a vehicle: the real daemon
(:func:`mavlink_bridge.cli.fly.fly_prepared`, in this process) flies a scenario on the mock
autopilot (``python -m sitl_mock``, a subprocess on a free loopback port) until it arrives.
Two triggers make it replan:

- ``obstacle file``: every ``popup_period_s`` a pop-up box appears on the path in force about
  150 m ahead of the vehicle (:func:`mavlink_bridge.cli.demo.popup_obstacle`), written atomically to
  the obstacle file with the earlier pop-ups, which stay. The trigger is the file's change (the
  daemon maps its modification time to its own clock); the replans are ``blocked`` (the path
  crosses the new box) or ``obstacles``.
- ``deviation``: a crosswind (``--wind``) pushes the vehicle off its line, and
  ``--max-deviation 2 --replan-interval 1`` makes the daemon replan when the telemetry shows it
  more than 2 m off the path. The trigger is the position message that showed it.

The daemon times every replan itself (the Event "replanned"): detection is from the trigger to
its decision, planning the planner's time (with the path's verification), upload the mission's
upload and its verifying download, total from the trigger to the verified upload (so it also
holds building the mission items and waiting for the loop). A flight that does not arrive
(exit 0) is a failure, reported with the daemon's exit message; its replans still count.

>>> r = run_replan_benchmark(scenarios=("demo-150",), flights=1)      # doctest: +SKIP
>>> print(format_replan_table(r))                                     # doctest: +SKIP
"""

from __future__ import annotations

import contextlib
import io
import logging
import math
import os
import subprocess
import sys
import tempfile
import textwrap
import time
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import planner
from planner import ScenarioError
from planner.geodesy import enu_to_wgs84
from planner.io import write_json_atomic

from ..cli.args import kernels
from ..cli.demo import DEMO_MISSION, free_udp_port, popup_obstacle
from ..director import Director, Event, Exit, Phase
from ..errors import BridgeError, BridgeInputError
from ..fly import Console
from .data import manhattan_path

__all__ = ["SCENARIOS", "TRIGGERS", "flights_for_runs", "format_replan_table",
           "run_replan_benchmark"]

log = logging.getLogger(__name__)

#: The trigger kinds, and the director's replan reasons that each of them causes.
TRIGGERS: dict[str, tuple[str, ...]] = {
    "obstacle file": ("blocked", "obstacles"),
    "deviation": ("deviation",),
}
#: The scenarios by name (see :func:`_scenario_file`).
SCENARIOS = ("demo-150", "manhattan")

_SPEED_M_S = 10.0
_POPUP_AHEAD_M = 150.0
_FIGURES = ("detect_s", "plan_s", "upload_s", "total_s")
_HEADER = ("Replanning in flight: milliseconds from the trigger (the obstacle file's change, or "
           "the telemetry that shows the deviation) to the verified re-upload, as the daemon "
           "times them; median (90th percentile) over the n replans of that trigger. "
           "detection: trigger -> the daemon's decision; planning: plan and verify the path; "
           "upload: upload and verifying download; total: trigger -> verified upload. "
           "Goal: total median under 300 ms (aim 150 ms).")


@dataclass(frozen=True, kw_only=True)
class _Case:
    """One scenario to fly: its file, and where the mock's home is (geodetic, AMSL metres)."""

    name: str
    path: Path
    obstacles: int
    home_lla: tuple[float, float, float]


def _scenario_file(name: str) -> Path:
    if name == "demo-150":
        return DEMO_MISSION
    if name == "manhattan":
        return manhattan_path()
    raise ValueError(f"scenario {name!r}: not one of {SCENARIOS}")


def _case(name: str) -> _Case:
    """The case of scenario ``name``: the demo's vehicle stands at the origin (32 m from the
    start), Manhattan's at the start (its origin is in the middle of the city)."""
    path = _scenario_file(name)
    s = planner.load_scenario(path)
    o = s.origin
    if name == "manhattan":
        lat, lon, _ = enu_to_wgs84([[s.start[0], s.start[1], 0.0]], o)[0]
        home = (float(lat), float(lon), float(o.alt_m))
    else:
        home = (float(o.lat_deg), float(o.lon_deg), float(o.alt_m))
    return _Case(name=name, path=path, obstacles=len(s.obstacles), home_lla=home)


class _Recorder(Console):
    """A console that prints nothing and keeps the "replanned" events and the last lines."""

    def __init__(self) -> None:
        super().__init__(out=io.StringIO(), err=io.StringIO(), live=False)
        self.replanned: list[Event] = []
        self.last_lines: deque[str] = deque(maxlen=8)

    def event(self, ev: Event) -> None:
        if ev.kind == "replanned":
            self.replanned.append(ev)
        self.last_lines.append(ev.text)

    def status(self, text: str) -> None:
        pass


class _Popups:
    """The ``on_tick`` of a flight: with an obstacle file (``path``), a pop-up box on the path
    in force every ``period_s`` while the daemon follows, the earlier ones kept in the file;
    in every flight, a stop once it has run ``limit_s``."""

    def __init__(self, path: Path | None, *, period_s: float, limit_s: float) -> None:
        self.path = path
        self.period_s = period_s
        self.limit_s = limit_s
        self.obstacles: list[dict] = []
        #: the flight was stopped for running past ``limit_s`` (not by a signal)
        self.timed_out = False
        self._next_s: float | None = None
        self._start_s: float | None = None

    def __call__(self, d: Director, now_s: float) -> None:
        if self._start_s is None:
            self._start_s = now_s
        if now_s - self._start_s > self.limit_s:
            self.timed_out = True
            d.request_stop(f"the benchmark's limit of {self.limit_s:g} s per flight")
            return
        p = d.vs.position_enu
        if self.path is None or d.phase is not Phase.FOLLOWING or d.path is None or p is None:
            return
        if self._next_s is None:
            self._next_s = now_s + self.period_s
        if now_s < self._next_s:
            return
        self._next_s = now_s + self.period_s
        ob = popup_obstacle(d.path.waypoints, p, ahead_m=_POPUP_AHEAD_M,
                            clearance=d.world.clearance, target=d.world.target,
                            obstacle_id=f"popup-{len(self.obstacles) + 1}")
        if ob is None:
            return  # too close to the target: try again later (the path may change)
        self.obstacles.append(ob.to_dict())
        write_json_atomic(self.path, {"obstacles": self.obstacles})


@contextlib.contextmanager
def _mock_running(cmd: list[str], log_path: Path) -> Iterator[subprocess.Popen]:
    """The mock autopilot as a subprocess (its output in ``log_path``) while the block runs;
    stopped after it whatever happens (killed if it does not end within 10 s)."""
    with open(log_path, "w", encoding="utf-8") as out:
        mock = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT,
                                env=dict(os.environ, PYTHONUNBUFFERED="1"))
        try:
            yield mock
        finally:
            mock.terminate()
            with contextlib.suppress(subprocess.TimeoutExpired):
                mock.wait(timeout=10)
            mock.kill()  # nothing to do once it has ended
            mock.wait()


def _fly_once(case: _Case, trigger: str, *, work: Path, speedup: float, wind: str,
              popup_period_s: float, limit_s: float, seed: int) -> dict:
    """One flight of ``case`` with ``trigger``; its exit, replans (all reasons) and duration."""
    from ..cli import build_parser
    from ..cli.fly import Prepared, fly_prepared

    port = free_udp_port()
    lat, lon, alt = case.home_lla
    mock_cmd = [sys.executable, "-m", "sitl_mock", "--link", f"udpout:127.0.0.1:{port}",
                "--home", f"{lat!r},{lon!r},{alt!r}", "--speed", f"{_SPEED_M_S:g}",
                "--speedup", f"{speedup:g}", "--ready-after", "4", "--seed", str(seed)]
    argv = ["fly", str(case.path), "--connect", f"udpin:127.0.0.1:{port}", "--arm",
            "--state-dir", str(work / "state"), "--wait", "20", "--speed", f"{_SPEED_M_S:g}",
            "--quiet"]
    obstacles = None
    if trigger == "obstacle file":
        obstacles = work / "obstacles.json"
        write_json_atomic(obstacles, {"obstacles": []})
        argv += ["--obstacles-file", str(obstacles)]
    else:
        mock_cmd.append(f"--wind={wind}")
        argv += ["--max-deviation", "2", "--replan-interval", "1"]
    prep = Prepared(build_parser().parse_args(argv))
    console = _Recorder()
    popups = _Popups(obstacles, period_s=popup_period_s, limit_s=limit_s)
    printed = io.StringIO()
    error = None
    code = None
    mock_log = work / "mock.log"
    t0 = time.monotonic()
    try:
        with _mock_running(mock_cmd, mock_log), contextlib.redirect_stdout(printed), \
                contextlib.redirect_stderr(printed):
            code = int(fly_prepared(prep, console=console, on_tick=popups))
    except (BridgeError, OSError) as exc:
        error = f"{type(exc).__name__}: {exc}"
    duration_s = time.monotonic() - t0
    if code in (Exit.INTERRUPTED, Exit.TERMINATED) and not popups.timed_out:
        raise KeyboardInterrupt  # the user stopped the benchmark, not just this flight
    d: Director | None = getattr(prep, "fly_result", None)
    replans = []
    for rp, ev in zip(d.replans if d is not None else (), console.replanned, strict=True):
        replans.append({"reason": rp.reason, "detail": rp.detail,
                        "detect_s": rp.decided_s - rp.trigger_s, "plan_s": rp.plan_s,
                        "upload_s": rp.upload_s, "total_s": ev.data["total_s"],
                        "items": ev.data["items"], "length_m": rp.path.length_m})
    if error is None and d is not None and d.exit is not None:
        exit_text = d.exit[1]
    else:
        exit_text = error or "the daemon ended without an exit message"
    ok = code == Exit.ARRIVED
    flight = {"exit_code": code, "exit": exit_text, "arrived": ok, "duration_s": duration_s,
              "popups": len(popups.obstacles), "replans": replans}
    if not ok:
        flight["last_events"] = list(console.last_lines)
        flight["mock_log_tail"] = mock_log.read_text(encoding="utf-8",
                                                     errors="replace").splitlines()[-5:]
    return flight


def _stats(values: Sequence[float]) -> dict:
    if not values:
        return {"n": 0}
    v = np.asarray(values, dtype=float)
    return {"n": len(v), "median": float(np.median(v)), "p90": float(np.percentile(v, 90)),
            "min": float(v.min()), "max": float(v.max())}


def run_replan_benchmark(*, scenarios: Sequence[str] = SCENARIOS,
                         triggers: Sequence[str] = tuple(TRIGGERS), flights: int = 1,
                         speedup: float = 5.0, wind: str = "6,0", popup_period_s: float = 2.5,
                         limit_s: float = 240.0, seed: int = 1,
                         progress: Callable[[str], None] | None = None) -> dict:
    """Fly each scenario ``flights`` times per trigger kind and gather the replans' times.

    Parameters
    ----------
    scenarios : names out of :data:`SCENARIOS`; one whose file is absent is skipped (with
        the reason in ``skipped``).
    triggers : kinds out of :data:`TRIGGERS`.
    flights : flights per scenario and trigger kind.
    speedup : the mock's simulated time runs this much faster than real time (the daemon's
        times are real ones).
    wind : ``E,N`` m/s of the deviation flights' crosswind.
    popup_period_s : real seconds between two pop-ups in the obstacle-file flights.
    limit_s : a flight still running after this many seconds is stopped (a failure).
    seed : the mock's seed of the first flight (then one more per flight).
    progress : called with one line after each flight.

    Returns
    -------
    dict with ``protocol``, ``rows`` (per scenario and trigger: ``scenario``, ``obstacles``,
    ``trigger``, ``reasons``, ``flights`` (each with its exit, duration and every replan),
    ``n``, ``detect_s``, ``plan_s``, ``upload_s``, ``total_s`` (n, median, p90, min, max over
    the replans of the trigger's reasons), ``other_replans`` and ``failures``) and ``skipped``.
    """
    for what, names, known in (("scenarios", scenarios, SCENARIOS),
                               ("triggers", triggers, tuple(TRIGGERS))):
        unknown = [n for n in names if n not in known]
        if unknown:
            raise ValueError(f"{what}: {unknown[0]!r} is not one of {known}")
    if flights < 1:
        raise ValueError(f"flights: must be >= 1, got {flights!r}")
    warm_s = planner.warm_up(kernels=kernels())
    rows: list[dict] = []
    skipped: list[dict] = []
    k = 0
    for name in scenarios:
        try:
            case = _case(name)
        except (ScenarioError, BridgeInputError, OSError) as exc:
            skipped.append({"scenario": name, "reason": str(exc)})
            continue
        for trigger in triggers:
            row: dict = {"scenario": name, "scenario_file": str(case.path),
                         "obstacles": case.obstacles, "trigger": trigger,
                         "reasons": list(TRIGGERS[trigger]), "flights": []}
            for _ in range(flights):
                with tempfile.TemporaryDirectory(prefix="blovl-bench-replan-") as tmp:
                    f = _fly_once(case, trigger, work=Path(tmp), speedup=speedup, wind=wind,
                                  popup_period_s=popup_period_s, limit_s=limit_s,
                                  seed=seed + k)
                k += 1
                row["flights"].append(f)
                if progress is not None:
                    progress(f"replan bench: {name}, {trigger}: exit {f['exit_code']} in "
                             f"{f['duration_s']:.0f} s, {len(f['replans'])} replans")
            mine = [r for f in row["flights"] for r in f["replans"]
                    if r["reason"] in TRIGGERS[trigger]]
            row["n"] = len(mine)
            for key in _FIGURES:
                row[key] = _stats([r[key] for r in mine])
            row["other_replans"] = sum(len(f["replans"]) for f in row["flights"]) - len(mine)
            row["failures"] = [{"flight": i, "exit_code": f["exit_code"], "exit": f["exit"]}
                               for i, f in enumerate(row["flights"]) if not f["arrived"]]
            rows.append(row)
    return {"protocol": f"{flights} flight(s) per scenario and trigger on the mock "
                        f"(speed {_SPEED_M_S:g} m/s, speedup {speedup:g}); obstacle file: a "
                        f"pop-up {_POPUP_AHEAD_M:g} m ahead every {popup_period_s:g} s; "
                        f"deviation: wind {wind} m/s, --max-deviation 2 --replan-interval 1",
            "warm_up_s": warm_s, "rows": rows, "skipped": skipped}


def _ms(stats: dict, key: str) -> str:
    return f"{stats[key] * 1e3:.0f}" if stats.get("n") else "-"


def format_replan_table(result: dict) -> str:
    """One row per scenario and trigger: medians (90th percentiles) in milliseconds; then the
    failed flights and the skipped scenarios."""
    head = (f"{'scenario':<10} {'trigger':<13} {'flights':>7} {'n':>4} | "
            + " ".join(f"{h:>11}" for h in ("detection", "planning", "upload", "total"))
            + " | failed")
    lines = [*textwrap.wrap(_HEADER, width=len(head), break_on_hyphens=False),
             *textwrap.wrap(f"Protocol: {result['protocol']}.", width=len(head),
                            break_on_hyphens=False),
             head, "-" * len(head)]
    for row in result["rows"]:
        cells = " ".join(f"{_ms(row[k], 'median') + ' (' + _ms(row[k], 'p90') + ')':>11}"
                         for k in _FIGURES)
        lines.append(f"{row['scenario']:<10} {row['trigger']:<13} {len(row['flights']):>7} "
                     f"{row['n']:>4} | {cells} | {len(row['failures'])}")
    for row in result["rows"]:
        for f in row["failures"]:
            lines.append(f"FAILED: {row['scenario']}, {row['trigger']}, flight {f['flight']}: "
                         f"exit {f['exit_code']}: {f['exit']}")
    for s in result["skipped"]:
        lines.append(f"skipped {s['scenario']}: {s['reason']}")
    return "\n".join(lines)


def flights_for_runs(runs: int) -> int:
    """Flights per scenario and trigger for ``blovl bench --runs`` (10 by default, Table 2's
    scenarios per size): a tenth of it, at least one."""
    return max(1, math.ceil(runs / 10))
