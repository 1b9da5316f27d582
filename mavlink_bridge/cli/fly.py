"""``blovl fly``: the companion daemon. It flies a scenario's mission on a vehicle, follows the
telemetry and replans in flight (see :mod:`mavlink_bridge.director` for the decisions and
:mod:`mavlink_bridge.fly` for the loop).

Exit codes (the systemd unit in ``deploy/`` restarts only on 1 and 5):

- 0 arrived (then ``--final`` ran)
- 1 any other MAVLink failure
- 2 bad input (nothing was sent)
- 3 no path: the safe action (``--on-no-path``) was commanded
- 4 stood back: the pilot took over, another ground station uploaded a mission, or the vehicle
  flies a mission that is not this daemon's
- 5 the link was lost for longer than ``--link-timeout`` (the vehicle flies on)
- 70 a planner bug: a path planned failed its own verification; it was not sent, the vehicle
  was commanded to hold (in flight), and the message asks for a report
- 130 / 143 stopped by SIGINT / SIGTERM
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Any

import numpy as np

import planner
from planner import Obstacle, PlannerConfig, ScenarioError
from planner.config import DEFAULT_PLANNER

from ..director import SAFE_ACTIONS, Director, Exit, FlyConfig
from ..errors import BridgeInputError
from ..fly import Console, FlightLog, StateFile, StopFlag, run_flight, scenario_digest
from ..mission import ALTITUDE_MODES, MissionOptions
from ..obstacle_file import ObstacleFile, ObstacleFileError
from ..replan import DEFAULT_MARGIN_M, Extras, World
from .args import check_outputs, kernels, number
from .link import add_link_args, connect, flavour_for, signing_key

__all__ = ["add_fly_args", "fly_config", "register", "state_dir_default"]

STATE_FILE = "fly-state.json"


def state_dir_default() -> Path:
    """systemd's StateDirectory, else $XDG_STATE_HOME/blovl, else ~/.local/state/blovl."""
    if os.environ.get("STATE_DIRECTORY"):
        return Path(os.environ["STATE_DIRECTORY"].split(":")[0])
    base = os.environ.get("XDG_STATE_HOME") or os.path.join(os.path.expanduser("~"), ".local",
                                                           "state")
    return Path(base) / "blovl"


def add_fly_args(p: argparse.ArgumentParser) -> None:
    """The mission and flight flags of ``fly`` (``demo`` takes them too)."""
    g = p.add_argument_group("mission")
    g.add_argument("--planner", choices=planner.PLANNERS, default=DEFAULT_PLANNER,
                   help="planner (default %(default)s)")
    g.add_argument("--altitude", choices=ALTITUDE_MODES, default="relative",
                   help="relative: above home, frame 6 (default); amsl: frame 5")
    g.add_argument("--acceptance-radius", type=number(float, above=0), default=3.0, metavar="M",
                   help="arrived within this horizontal distance of the target; also the "
                        "waypoints' acceptance radius (default 3 m)")
    g.add_argument("--acceptance-alt", type=number(float, above=0), default=2.0, metavar="M",
                   help="arrived within this height of the target (default 2 m)")
    g.add_argument("--speed", type=number(float, above=0), default=None, metavar="M_S",
                   help="add DO_CHANGE_SPEED to this ground speed")
    g.add_argument("--final", choices=("none", "land", "rtl"), default="none",
                   help="after arriving: nothing (hold at the target, default), land there if "
                        "the ground below is free, or fly a verified path home and land")
    g.add_argument("--fence", action="store_true",
                   help="the obstacles as fence exclusion polygons too, updated on replans so "
                        "the vehicle never breaches its own fence")
    g.add_argument("--inclusion-margin", type=number(float, at_least=0), default=None,
                   metavar="M", help="with --fence: an inclusion box around everything")
    g = p.add_argument_group("flight")
    g.add_argument("--arm", action="store_true",
                   help="arm and start the mission (never a vehicle already armed or flying); "
                        "without it, wait for the pilot to start it")
    g.add_argument("--obstacles-file", default=None, metavar="FILE",
                   help='JSON {"obstacles": [...], "target": [e, n, u]} watched in flight')
    g.add_argument("--max-deviation", type=number(float, above=0), default=10.0, metavar="M",
                   help="replan when the vehicle is further than this from its path "
                        "(default 10 m)")
    g.add_argument("--replan-interval", type=number(float, at_least=0), default=1.0,
                   metavar="S", help="least time between two replans, unless the path is "
                                     "blocked (default 1 s)")
    g.add_argument("--margin", type=number(float, at_least=0.01), default=DEFAULT_MARGIN_M,
                   metavar="M", help=f"paths planned in flight keep this much more than the "
                                     f"clearance from obstacles, and at least the hypotenuse of "
                                     f"the acceptance radius and height, by which a vehicle may "
                                     f"cut a corner (default {DEFAULT_MARGIN_M:g} m: 3.6 m with "
                                     f"the default acceptance)")
    g.add_argument("--on-no-path", choices=SAFE_ACTIONS, default="hold",
                   help="when no path exists: hold (BRAKE/LOITER, default), rtl (a verified "
                        "path home, never the autopilot's straight line) or land (only where "
                        "the ground below is free)")
    g.add_argument("--link-timeout", type=number(float, above=0), default=5.0, metavar="S",
                   help="exit 5 after this long without telemetry (default 5 s)")
    g.add_argument("--home-alt-tolerance", type=number(float, at_least=0), default=5.0,
                   metavar="M", help="refuse when home is further than this from the origin's "
                                     "altitude (default 5 m)")
    g.add_argument("--home-distance", type=number(float, at_least=0), default=50.0, metavar="M",
                   help="refuse when home is further than this from the start horizontally "
                        "(default 50 m)")
    g.add_argument("--fix-timeout", type=number(float, above=0), default=120.0, metavar="S",
                   help="longest wait for the position fix and home (default 120 s)")
    g.add_argument("--arm-timeout", type=number(float, above=0), default=120.0, metavar="S",
                   help="longest time arming may be refused before giving up (default 120 s)")
    g.add_argument("--position-rate", type=number(float, above=0), default=10.0, metavar="HZ",
                   help="GLOBAL_POSITION_INT rate asked for (default 10 Hz)")
    g = p.add_argument_group("output")
    g.add_argument("--log", default=None, metavar="FILE",
                   help="append every event and telemetry sample here as JSON lines")
    g.add_argument("--plot", default=None, metavar="FILE.png",
                   help="at the end, a picture of the planned paths and the flown track "
                        "(.png, .svg or .pdf)")
    g.add_argument("--state-dir", default=None, metavar="DIR",
                   help="where the daemon keeps its state for a restart (default "
                        "$STATE_DIRECTORY, else ~/.local/state/blovl)")
    g.add_argument("--quiet", action="store_true", help="no live status line")


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "fly", help="fly a scenario's mission and replan in flight (the companion daemon)",
        description="Connect as the companion computer, plan from where the vehicle is, upload "
                    "(verified), start the flight (--arm) or wait for the pilot, follow the "
                    "telemetry and replan when the path is blocked, the vehicle strays or the "
                    "obstacle file changes. Exit codes: 0 arrived, 1 MAVLink failure, 2 bad "
                    "input, 3 no path (safe action commanded), 4 stood back (pilot or another "
                    "ground station), 5 link lost, 70 planner bug (path not sent, hold commanded).")
    p.add_argument("scenario", help="scenario JSON or GeoJSON, with a geographic origin")
    add_link_args(p)
    add_fly_args(p)
    p.set_defaults(func=cmd_fly)


def fly_config(args: argparse.Namespace) -> FlyConfig:
    """The director's configuration from the flags."""
    options = MissionOptions(flavour="ardupilot", altitude=args.altitude, takeoff=True,
                             acceptance_radius_m=args.acceptance_radius, speed_m_s=args.speed)
    return FlyConfig(
        arm=args.arm, max_deviation_m=args.max_deviation,
        replan_interval_s=args.replan_interval, link_timeout_s=args.link_timeout,
        on_no_path=args.on_no_path, final=args.final,
        acceptance_radius_m=args.acceptance_radius, acceptance_alt_m=args.acceptance_alt,
        home_alt_tolerance_m=args.home_alt_tolerance, home_distance_m=args.home_distance,
        fence=args.fence, inclusion_margin_m=args.inclusion_margin, mission=options,
        planner=PlannerConfig(planner=args.planner, kernels=kernels()), margin_m=args.margin,
        fix_timeout_s=args.fix_timeout, arm_timeout_s=args.arm_timeout,
        position_rate_hz=args.position_rate)


def _extras_doc(extras: Extras) -> dict:
    return {"obstacles": [o.to_dict() for o in extras.obstacles],
            "target": None if extras.target is None else extras.target.tolist()}


def _extras_from_state(state: dict | None) -> Extras | None:
    doc = (state or {}).get("extras")
    if not isinstance(doc, dict):
        return None
    try:
        obstacles = tuple(Obstacle.from_dict(o, i) for i, o in enumerate(doc["obstacles"]))
        target = doc.get("target")
        return Extras(obstacles=obstacles,
                      target=None if target is None else np.array(target, dtype=float))
    except (KeyError, TypeError, ScenarioError):
        return None


class Prepared:
    """Everything checked before a byte is sent."""

    def __init__(self, args: argparse.Namespace) -> None:
        self.args = args
        if args.plot:
            from ..plot import picture_format

            picture_format(args.plot, "--plot")
        check_outputs([("--plot", args.plot), ("--log", args.log)],
                      [args.scenario, args.obstacles_file])
        self.log_path = Path(args.log) if args.log else None
        self.plot_path = Path(args.plot) if args.plot else None
        signing_key(args)  # a malformed key is refused before anything else
        scenario = planner.load_scenario(args.scenario)
        if scenario.origin is None:
            raise BridgeInputError(f"{args.scenario}: the scenario has no geographic origin "
                                   "(\"origin\": {lat, lon, alt}); a flight needs one")
        self.scenario = scenario
        self.config = fly_config(args)
        state_dir = Path(args.state_dir) if args.state_dir else state_dir_default()
        self.state = StateFile(state_dir / STATE_FILE, digest=scenario_digest(scenario))
        saved = self.state.load()
        self.resume = None if saved is None or saved.get("other_scenario") else saved
        self.errors: list[str] = []
        self.obstacle_file = None
        extras = Extras()
        if args.obstacles_file:
            self.obstacle_file = ObstacleFile(args.obstacles_file, scenario,
                                              on_error=self.errors.append)
            try:
                extras = self.obstacle_file.read_now()
            except ObstacleFileError as exc:
                kept = _extras_from_state(self.resume)
                if kept is None:
                    raise BridgeInputError(f"--obstacles-file {args.obstacles_file}: "
                                           f"{exc}") from None
                self.errors.append(f"{args.obstacles_file}: {exc}; keeping the content saved "
                                   f"in the state file")
                extras = kept
                self.obstacle_file.extras = kept
        # made last: a refused start leaves nothing behind
        try:
            state_dir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise BridgeInputError(f"--state-dir {state_dir}: cannot create it "
                                   f"({exc.strerror})") from None
        if not os.access(state_dir, os.W_OK):
            raise BridgeInputError(f"--state-dir {state_dir}: not writable")
        self.world = World(scenario, extras)


def _summary(director: Director, scenario: Any) -> str:
    lines = []
    if director.paths:
        lines.append(f"planned {director.paths[0].length_m:.1f} m"
                     + (f", last plan {director.paths[-1].length_m:.1f} m"
                        if len(director.paths) > 1 else ""))
    if len(director.track) >= 2:
        flown = planner.path_length(np.array(director.track))
        lines.append(f"flown {flown:.1f} m (telemetry)")
    if director.replans:
        total = [r.plan_s + r.upload_s for r in director.replans]
        lines.append(f"{len(director.replans)} replans, median {np.median(total) * 1e3:.0f} ms "
                     f"(plan + upload)")
    return "; ".join(lines)


def cmd_fly(args: argparse.Namespace) -> int:
    prep = Prepared(args)
    warm_s = planner.warm_up(kernels=kernels())
    if warm_s > 2.0:
        print(f"compiled the planner's kernels in {warm_s:.1f} s (once per installation)",
              file=sys.stderr)
    return fly_prepared(prep)


def fly_prepared(prep: Prepared, *, console: Console | None = None, on_tick=None,
                 director_hook=None) -> int:
    """Connect and fly what :class:`Prepared` checked; the exit code."""
    args = prep.args
    console = console or Console(live=None if not args.quiet else False)
    link, vehicle, session = connect(args)
    flavour = flavour_for(args, vehicle)
    seen: dict = {}
    with link:
        director = Director(prep.config, prep.world, flavour=flavour, resume=prep.resume)
        if director_hook is not None:
            director_hook(director)
        director._event("connected", f"connected to {flavour} vehicle {vehicle.system}/"
                        f"{vehicle.component} on {link.endpoint} as "
                        f"{link.codec.system}/{link.codec.component}", link.clock())
        for text in prep.errors:
            director._event("error", text, link.clock())
        if prep.obstacle_file is not None:
            prep.obstacle_file.on_error = lambda text: director._event("error", text,
                                                                        link.clock())
        flight_log = FlightLog(prep.log_path)

        def extra() -> dict:
            for o in director.world.extras.obstacles:
                seen[o.id] = o
            return {"vehicle": {"system": vehicle.system, "component": vehicle.component,
                                "flavour": flavour},
                    "extras": _extras_doc(director.world.extras)}

        stop = StopFlag()
        try:
            with stop.installed():
                code = run_flight(director, link, vehicle, session,
                                  obstacle_file=prep.obstacle_file, console=console,
                                  flight_log=flight_log, state=prep.state, state_extra=extra,
                                  stop=stop, attempts=args.attempts, on_tick=on_tick)
        finally:
            flight_log.close()
    for o in director.world.extras.obstacles:
        seen[o.id] = o
    summary = _summary(director, prep.scenario)
    if summary:
        print(f"blovl fly: {summary}")
    if prep.plot_path is not None and (director.paths or director.track):
        from ..plot import plot_flight

        plot_flight(prep.plot_path, prep.scenario,
                    planned=[p.waypoints for p in director.paths],
                    flown=np.array(director.track) if len(director.track) >= 2 else None,
                    extra_obstacles=list(seen.values()),
                    replans=[r.path.waypoints[0] for r in director.replans])
        print(f"blovl fly: wrote {prep.plot_path}")
    prep.fly_result = director
    if director.exit is not None and code == director.exit[0]:
        stream = sys.stdout if code == Exit.ARRIVED else sys.stderr
        print(f"blovl fly: {director.exit[1]} (exit {code})", file=stream)
    return code

