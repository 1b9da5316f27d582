"""``python -m sitl_mock`` and ``blovl sim``: run the mock vehicle on UDP links.

Examples::

    python -m sitl_mock                                   # udpout:127.0.0.1:14550, ArduPilot
    python -m sitl_mock --link udpin:0.0.0.0:14551 --flavour px4 --speedup 10
    blovl sim --link udpout:127.0.0.1:14540 --loss 0.2 --wind=-3,1 --track flown.jsonl

It runs until killed (SIGINT or SIGTERM end it cleanly, exit code 0) or for ``--duration``
seconds. A line on stderr says where it listens or sends; the exit prints link statistics.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import os
import signal
import sys
import time
from collections.abc import Callable, Sequence

from .autopilot import Autopilot, VehicleConfig
from .errors import ConfigError, SitlMockError
from .faults import FaultConfig
from .limits import (
    ALTITUDE_M,
    DELAY_MS,
    DURATION_S,
    LATITUDE_DEG,
    LONGITUDE_DEG,
    MAX_SPEEDUP,
    PROBABILITY,
    READY_AFTER_S,
    SEED,
    SPEED_M_S,
    SPEEDUP,
    WIND_M_S,
    WIND_PART_M_S,
    Range,
    check_wind,
)
from .link import LinkUrl, UdpLink, check_distinct
from .mavlink import Codec, parse_signing_key
from .runner import Simulator
from .track import TrackWriter

__all__ = ["add_arguments", "build_parser", "main", "run"]

logger = logging.getLogger(__name__)

DEFAULT_LINK = "udpout:127.0.0.1:14550"
DEFAULT_HOME = "47.397742,8.545594,488"


def _number(text: str, bound: Range, what: str = "") -> float:
    """``text`` as a float within ``bound``, or the usage error that names it."""
    try:
        value = float(text)
    except ValueError:
        value = None
    shown = f"{what} {text!r}" if what else repr(text)
    problem = bound.problem(value, shown) if value is not None else (
        f"{shown} is not a number; expected {bound.describe()}")
    if problem is not None:
        raise argparse.ArgumentTypeError(problem)
    return value  # type: ignore[return-value]


def _in(bound: Range) -> Callable[[str], float]:
    def parse(text: str) -> float:
        return _number(text, bound)
    return parse


def _floats(text: str, n: int, what: str) -> list[str]:
    parts = text.split(",")
    if len(parts) != n:
        raise argparse.ArgumentTypeError(f"{text!r}: expected {n} comma-separated numbers "
                                         f"({what})")
    return parts


def _home(text: str) -> tuple[float, float, float]:
    lat, lon, alt = _floats(text, 3, "LAT,LON,ALT")
    return (_number(lat, LATITUDE_DEG, f"{text!r}: latitude"),
            _number(lon, LONGITUDE_DEG, f"{text!r}: longitude"),
            _number(alt, ALTITUDE_M, f"{text!r}: altitude"))


def _wind(text: str) -> tuple[float, float]:
    east, north = _floats(text, 2, "E,N in m/s")
    try:
        return check_wind((_number(east, WIND_PART_M_S, f"{text!r}: east"),
                           _number(north, WIND_PART_M_S, f"{text!r}: north")), repr(text))
    except ConfigError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _seed(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer; expected "
                                         f"{SEED.describe()}") from None
    problem = SEED.problem(value, repr(text))
    if problem is not None:
        raise argparse.ArgumentTypeError(problem)
    return value


def _link(text: str) -> LinkUrl:
    try:
        url = LinkUrl.parse(text)
        url.address()  # the host must resolve
    except ConfigError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return url


class _Links(argparse.Action):
    """``--link``, repeatable; a link that clashes with an earlier one is a usage error."""

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        links = [*(getattr(namespace, self.dest, None) or []), values]
        try:
            check_distinct(links)
        except ConfigError as exc:
            raise argparse.ArgumentError(self, str(exc)) from None
        setattr(namespace, self.dest, links)


def _signing_key(text: str) -> str:
    try:
        parse_signing_key(text)
    except ConfigError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def _track(text: str) -> str:
    folder = os.path.dirname(os.path.abspath(text)) if text else ""
    if not text or os.path.isdir(text):
        raise argparse.ArgumentTypeError(f"{text!r} is not a file name")
    if not os.path.isdir(folder):
        raise argparse.ArgumentTypeError(f"{text!r}: no folder {folder}")
    return text


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The mock's flags, shared by ``python -m sitl_mock`` and ``blovl sim``."""
    parser.add_argument("--link", action=_Links, type=_link, metavar="URL",
                        help="udpout:HOST:PORT sends to a client there and answers whoever "
                             "replies; udpin:HOST:PORT listens (port 0: any free port). "
                             "Repeatable, but no two may bind or send to the same address. "
                             f"Default {DEFAULT_LINK}")
    parser.add_argument("--home", type=_home, default=_home(DEFAULT_HOME), metavar="LAT,LON,ALT",
                        help=f"start and home position, degrees and metres AMSL: latitude "
                             f"-90..90, longitude -180..180, altitude "
                             f"{ALTITUDE_M.low:g}..{ALTITUDE_M.high:g} (default {DEFAULT_HOME})")
    parser.add_argument("--flavour", choices=("ardupilot", "px4"), default="ardupilot",
                        help="whose conventions to follow: modes, home at seq 0, legacy "
                             "MISSION_REQUEST, non-atomic upload (ardupilot, the default), or "
                             "PX4's")
    parser.add_argument("--speed", type=_in(SPEED_M_S), default=5.0, metavar="M_S",
                        help=f"horizontal cruise speed in m/s, more than 0 and at most "
                             f"{SPEED_M_S.high:g} (default 5)")
    parser.add_argument("--speedup", type=_in(SPEEDUP), default=1.0, metavar="X",
                        help=f"simulated time runs X times faster than real time (default 1), "
                             f"at most {MAX_SPEEDUP:g}: the physics steps 0.1 s of vehicle "
                             f"time, so {MAX_SPEEDUP:g}x is already 10,000 steps a second and "
                             f"20 vehicle seconds between two turns of the loop. A machine too "
                             f"slow for X lets the vehicle's clock fall behind (said in the log)")
    parser.add_argument("--ready-after", type=_in(READY_AFTER_S), default=None, metavar="S",
                        help="vehicle seconds from start to the GPS fix: until then arming is "
                             "refused, latitude/longitude read 0 and there is no home "
                             f"(0..{READY_AFTER_S.high:g}; default: the flavour's, ArduPilot "
                             "20, PX4 5)")
    parser.add_argument("--loss", type=_in(PROBABILITY), default=0.0, metavar="P",
                        help="drop each datagram, in and out, with probability P (0..1)")
    parser.add_argument("--duplicate", type=_in(PROBABILITY), default=0.0, metavar="P",
                        help="deliver each datagram twice with probability P (0..1)")
    parser.add_argument("--reorder", type=_in(PROBABILITY), default=0.0, metavar="P",
                        help="hold each datagram back 30-150 ms with probability P (0..1), so "
                             "later ones overtake it")
    parser.add_argument("--delay-ms", type=_in(DELAY_MS), default=0.0, metavar="N",
                        help=f"delay every datagram by N milliseconds (0..{DELAY_MS.high:g})")
    parser.add_argument("--seed", type=_seed, default=0, metavar="N",
                        help=f"seed of the fault and gust random numbers, 0..{SEED.high} "
                             f"(default 0)")
    parser.add_argument("--wind", type=_wind, default=(0.0, 0.0), metavar="E,N",
                        help="wind towards east and north in m/s, with gusts; the vehicle "
                             "fights it and leaves its line (write --wind=-3,1 for negatives); "
                             f"its speed at most {WIND_M_S.high:g} m/s")
    parser.add_argument("--signing-key", type=_signing_key, default=None, metavar="HEX",
                        help="32-byte key as 64 hex digits: sign everything sent and accept "
                             "only messages signed with it")
    parser.add_argument("--track", type=_track, default=None, metavar="FILE",
                        help="write the flown positions as JSON lines")
    parser.add_argument("--duration", type=_in(DURATION_S), default=None, metavar="S",
                        help=f"stop after S seconds, at most {DURATION_S.high:.0f} (30 days; "
                             f"default: run until killed)")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m sitl_mock",
        description="A mock MAVLink autopilot (multicopter) on UDP that flies its mission.")
    parser.add_argument("-v", "--verbose", action="count", default=0,
                        help="more log output (-vv for debug)")
    add_arguments(parser)
    return parser


def run(args: argparse.Namespace) -> int:
    """Run the mock with parsed flags; the exit code."""
    try:
        return _run(args)
    except SitlMockError as exc:
        print(f"sitl_mock: error: {exc}", file=sys.stderr)
        return 2


def _run(args: argparse.Namespace) -> int:
    # SIGINT and SIGTERM stop it from here on, even before the loop runs.
    stop = _StopFlag()
    with stop.installed():
        return _run_until(args, stop)


def _run_until(args: argparse.Namespace, stop: _StopFlag) -> int:
    # The flags were checked when parsed; a Namespace made by hand is checked here, with the
    # same bounds (in VehicleConfig, FaultConfig and these).
    key = parse_signing_key(args.signing_key) if args.signing_key else None
    if args.duration is not None:
        DURATION_S.check(args.duration, "--duration")
    faults = FaultConfig(loss=args.loss, duplicate=args.duplicate, reorder=args.reorder,
                         delay_s=args.delay_ms / 1000.0)
    config = VehicleConfig(flavour=args.flavour, home=tuple(args.home), speed_m_s=args.speed,
                           speedup=args.speedup, wind_m_s=tuple(args.wind), seed=args.seed,
                           ready_after_s=args.ready_after)
    urls = args.link or [LinkUrl.parse(DEFAULT_LINK)]
    check_distinct(urls)
    with contextlib.ExitStack() as stack:
        writer = None
        if args.track:
            try:
                track_file = stack.enter_context(open(args.track, "w", encoding="utf-8"))
            except OSError as exc:
                raise ConfigError(f"--track {args.track}: {exc.strerror}") from exc
            writer = TrackWriter(track_file, origin_alt_m=config.home[2])
            stack.callback(writer.flush)
        autopilot = Autopilot(config, on_step=writer)
        links = []
        for index, url in enumerate(urls):
            codec = Codec(sysid=config.sysid, compid=config.compid, signing_key=key,
                          link_id=index)
            link = UdpLink(url, codec, faults, seed=args.seed, index=index)
            stack.callback(link.close)
            links.append(link)
        sim = Simulator(autopilot, links)
        for link in links:
            verb = "listening on" if link.url.mode == "udpin" else "sending to"
            print(f"sitl_mock: {config.flavour.name} vehicle sysid {config.sysid} "
                  f"{verb} {link.url} (local port {link.local_port})", file=sys.stderr,
                  flush=True)
        started = time.monotonic()
        sim.run(duration_s=args.duration, should_stop=stop)
        print(f"sitl_mock: stopped after {time.monotonic() - started:.1f} s"
              f"{' (' + stop.reason + ')' if stop.reason else ''}", file=sys.stderr)
        for link in links:
            print(f"sitl_mock: {link.summary()}", file=sys.stderr, flush=True)
        if sim.errors:
            print(f"sitl_mock: {sim.errors} messages could not be handled (see the log)",
                  file=sys.stderr)
            return 1
    return 0


class _StopFlag:
    """True once SIGINT or SIGTERM arrived."""

    def __init__(self) -> None:
        self.reason = ""

    def __call__(self) -> bool:
        return bool(self.reason)

    def _handler(self, signum: int, _frame: object) -> None:
        self.reason = signal.Signals(signum).name

    @contextlib.contextmanager
    def installed(self):
        previous = {}
        try:
            for sig in (signal.SIGINT, signal.SIGTERM):
                previous[sig] = signal.signal(sig, self._handler)
        except ValueError:
            pass  # not the main thread: the caller stops us another way
        try:
            yield self
        finally:
            for sig, handler in previous.items():
                signal.signal(sig, handler)


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    level = logging.WARNING - 10 * min(args.verbose, 2)
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    return run(args)
