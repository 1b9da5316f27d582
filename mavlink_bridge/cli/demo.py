"""``blovl demo``: the whole companion loop on one machine, in well under a minute.

It starts the mock autopilot (``python -m sitl_mock``, ArduPilot by default, with wind) on a
free loopback port, flies the bundled 150-obstacle mission with ``blovl fly --arm``, drops a
pop-up obstacle on the planned path when the vehicle has flown half of it (written to the
obstacle file, as an operator or a sensor would), shows the replanning live, and when the
vehicle arrives writes ``demo.png`` (the planned paths and the flown track) and prints a
summary: planned and flown length, the replans and their times, and the closest approach to
any obstacle along the track the mock flew.
"""

from __future__ import annotations

import argparse
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import planner
from planner import Obstacle
from planner.geodesy import wgs84_to_enu
from planner.io import write_json_atomic
from planner.scenario import point_prism_distance
from sitl_mock.track import read_track

from ..director import Director
from ..errors import BridgeInputError
from .args import kernels, number

__all__ = ["DEMO_MISSION", "popup_obstacle", "register", "track_enu"]

DEMO_MISSION = Path(__file__).resolve().parents[2] / "missions" / "demo-150-origin.json"
_POPUP_SIZE_M = 50.0


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def popup_obstacle(path: np.ndarray, position: np.ndarray, *, ahead_m: float, clearance: float,
                   target: np.ndarray, size_m: float = _POPUP_SIZE_M,
                   obstacle_id: str = "popup") -> Obstacle | None:
    """A box that stands on ``path`` about ``ahead_m`` ahead of ``position`` (ENU metres),
    taller than the path there, clear of the vehicle and of the target by more than the box
    and the clearance; None when the path left is too short for one."""
    w = np.asarray(path, dtype=float)
    p = np.asarray(position, dtype=float)
    seg = np.diff(w, axis=0)
    lengths = np.linalg.norm(seg, axis=1)
    # where the vehicle is along the path: the nearest point of the nearest segment
    t = np.clip(np.einsum("ij,ij->i", p - w[:-1], seg) / np.maximum(lengths ** 2, 1e-12), 0, 1)
    near = w[:-1] + seg * t[:, None]
    k = int(np.argmin(np.linalg.norm(near - p, axis=1)))
    s_here = float(lengths[:k].sum() + t[k] * lengths[k])
    s_drop = s_here + ahead_m
    cum = np.r_[0.0, np.cumsum(lengths)]
    if s_drop >= cum[-1]:
        return None
    j = int(np.searchsorted(cum, s_drop, side="right") - 1)
    centre = w[j] + seg[j] * ((s_drop - cum[j]) / max(lengths[j], 1e-12))
    half = size_m / 2
    keep_off = half * np.sqrt(2) + clearance + 10.0
    if np.linalg.norm((centre - p)[:2]) < keep_off or \
            np.linalg.norm((centre - np.asarray(target))[:2]) < keep_off:
        return None
    x, y = centre[:2]
    return Obstacle(id=obstacle_id, footprint=[[x - half, y - half], [x + half, y - half],
                                               [x + half, y + half], [x - half, y + half]],
                    base=0.0, top=float(centre[2]) + 40.0)


def track_enu(records: list[dict], origin) -> np.ndarray:
    """The mock's --track records in the scenario's ENU frame (up above the origin's ground)."""
    if not records:
        return np.zeros((0, 3))
    lla = np.array([[r["lat"], r["lon"], r["alt_m"] - origin.alt_m] for r in records])
    return wgs84_to_enu(lla, origin)


class _Popup:
    """Drops the pop-up once the vehicle has flown half of the first plan."""

    def __init__(self, path: Path, scenario, *, enabled: bool = True) -> None:
        self.path = path
        self.scenario = scenario
        self.enabled = enabled
        self.dropped: Obstacle | None = None

    def __call__(self, d: Director, now_s: float) -> None:
        if not self.enabled or self.dropped is not None or d.path is None or not d.paths:
            return
        p = d.vs.position_enu
        if p is None or d.phase.name != "FOLLOWING":
            return
        first = d.paths[0]
        flown = planner.path_length(np.array(d.track)) if len(d.track) >= 2 else 0.0
        if flown < 0.5 * first.length_m:
            return
        ob = popup_obstacle(d.path.waypoints, p, ahead_m=150.0, clearance=d.world.clearance,
                            target=d.world.target)
        if ob is None:
            self.enabled = False
            return
        write_json_atomic(self.path, {"obstacles": [ob.to_dict()]})
        self.dropped = ob
        d._event("popup", f"demo: a pop-up obstacle {_POPUP_SIZE_M:g} m wide appears on the "
                 f"path 150 m ahead, at {np.round(ob.polygon.centroid.coords[0], 0).tolist()}",
                 now_s)


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "demo", help="fly the bundled mission on the mock autopilot, with wind and a pop-up "
                     "obstacle",
        description="Start the mock autopilot on a free loopback port, fly the bundled "
                    "150-obstacle mission with blovl fly, drop a pop-up obstacle on the path "
                    "halfway, replan, arrive, write demo.png and a summary.")
    p.add_argument("--flavour", choices=("ardupilot", "px4"), default="ardupilot",
                   help="which autopilot the mock behaves like (default ardupilot)")
    p.add_argument("--speedup", type=number(float, above=0), default=5.0,
                   help="the mock's simulated time runs this much faster (default 5)")
    p.add_argument("--speed", type=number(float, above=0), default=10.0, metavar="M_S",
                   help="the vehicle's cruise speed (default 10 m/s)")
    p.add_argument("--wind", default="3,-2", metavar="E,N",
                   help="wind towards east and north in m/s, with gusts (default 3,-2)")
    p.add_argument("--no-popup", action="store_true", help="fly without the pop-up obstacle")
    p.add_argument("--plot", default="demo.png", metavar="FILE.png",
                   help="the picture to write (default demo.png)")
    p.add_argument("--log", default=None, metavar="FILE", help="the flight log (JSON lines)")
    p.add_argument("--mission", default=str(DEMO_MISSION), metavar="SCENARIO",
                   help="the scenario to fly (default the bundled demo mission)")
    p.add_argument("--workdir", default=None, metavar="DIR",
                   help="keep the obstacle file, the mock's flown track (track.jsonl), its log "
                        "and the daemon's state here (default a new temporary folder)")
    p.set_defaults(func=cmd_demo)


def cmd_demo(args: argparse.Namespace) -> int:
    from ..plot import picture_format
    from .app import build_parser
    from .args import check_outputs
    from .fly import Prepared, fly_prepared

    picture_format(args.plot, "--plot")
    check_outputs([("--plot", args.plot), ("--log", args.log)], [args.mission])
    scenario = planner.load_scenario(args.mission)
    if scenario.origin is None:
        raise BridgeInputError(f"{args.mission}: the demo needs a scenario with an origin")
    o = scenario.origin
    if args.workdir:
        work = Path(args.workdir)
        try:
            work.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise BridgeInputError(f"--workdir {work}: cannot create it ({exc.strerror})"
                                   ) from None
    else:
        work = Path(tempfile.mkdtemp(prefix="blovl-demo-"))
    obstacles = work / "obstacles.json"
    track = work / "track.jsonl"
    port = free_udp_port()
    warm_s = planner.warm_up(kernels=kernels())
    if warm_s > 2.0:
        print(f"compiled the planner's kernels in {warm_s:.1f} s (once per installation)")
    mock_cmd = [sys.executable, "-m", "sitl_mock", "--link", f"udpout:127.0.0.1:{port}",
                "--flavour", args.flavour, "--home", f"{o.lat_deg},{o.lon_deg},{o.alt_m}",
                "--speed", f"{args.speed:g}", "--speedup", f"{args.speedup:g}",
                f"--wind={args.wind}", "--seed", "1", "--track", str(track)]
    argv = ["fly", str(args.mission), "--connect", f"udpin:127.0.0.1:{port}", "--arm",
            "--obstacles-file", str(obstacles), "--plot", args.plot,
            "--state-dir", str(work / "state"), "--wait", "20", "--speed", f"{args.speed:g}"]
    if args.log:
        argv += ["--log", args.log]
    fly_args = build_parser().parse_args(argv)
    prep = Prepared(fly_args)
    print(f"demo: {scenario.name} ({len(scenario.obstacles)} obstacles), a mock {args.flavour} "
          f"vehicle at {args.speedup:g}x speed on udp 127.0.0.1:{port}, wind {args.wind} m/s")
    popup = _Popup(obstacles, scenario, enabled=not args.no_popup)
    mock_log = open(work / "mock.log", "w", encoding="utf-8")  # noqa: SIM115
    mock = subprocess.Popen(mock_cmd, stdout=mock_log, stderr=subprocess.STDOUT,
                            env=dict(os.environ, PYTHONUNBUFFERED="1"))
    t0 = time.monotonic()
    try:
        code = fly_prepared(prep, on_tick=popup)
    finally:
        mock.terminate()
        try:
            mock.wait(timeout=10)
        except subprocess.TimeoutExpired:
            mock.kill()
        mock_log.close()
    d = getattr(prep, "fly_result", None)
    records = read_track(str(track)) if track.exists() else []
    flown = track_enu([r for r in records if not r["landed"]], o)
    obstacles_all = list(scenario.obstacles) + ([popup.dropped] if popup.dropped else [])
    lines = [f"demo: {time.monotonic() - t0:.0f} s"]
    if d is not None and d.paths:
        lines.append(f"planned {d.paths[0].length_m:.1f} m")
    if len(flown) >= 2:
        lines.append(f"flown {planner.path_length(flown):.1f} m")
        dist = point_prism_distance(flown, obstacles_all)
        k = np.unravel_index(int(np.argmin(dist)), dist.shape)
        lines.append(f"closest approach {dist[k]:.1f} m to obstacle {obstacles_all[k[1]].id} "
                     f"(clearance {scenario.clearance:g} m)")
    print("; ".join(lines))
    if d is not None:
        for r in d.replans:
            detect = r.decided_s - r.trigger_s
            print(f"demo: replan ({r.reason}: {r.detail}): detected in {detect * 1e3:.0f} ms, "
                  f"planned in {r.plan_s * 1e3:.0f} ms, uploaded and verified in "
                  f"{r.upload_s * 1e3:.0f} ms; new path {r.path.length_m:.0f} m")
    if code != 0:
        print(f"demo: the mock's log is in {work / 'mock.log'}", file=sys.stderr)
    return code
