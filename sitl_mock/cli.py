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
import math
import signal
import sys
import time
from collections.abc import Sequence

from .autopilot import Autopilot, VehicleConfig
from .errors import ConfigError, SitlMockError
from .faults import FaultConfig
from .link import LinkUrl, UdpLink
from .mavlink import Codec, parse_signing_key
from .runner import Simulator
from .track import TrackWriter

__all__ = ["add_arguments", "build_parser", "main", "run"]

logger = logging.getLogger(__name__)

DEFAULT_LINK = "udpout:127.0.0.1:14550"
DEFAULT_HOME = "47.397742,8.545594,488"


def _floats(text: str, n: int, what: str) -> tuple[float, ...]:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{what} {text!r}: not numbers") from None
    if len(values) != n:
        raise argparse.ArgumentTypeError(f"{what} {text!r}: expected {n} comma-separated numbers")
    return values


def _home(text: str) -> tuple[float, float, float]:
    lat, lon, alt = _floats(text, 3, "home")
    if not (-90 <= lat <= 90 and -180 <= lon <= 180):
        raise argparse.ArgumentTypeError(f"home {text!r}: latitude or longitude out of range")
    return lat, lon, alt


def _wind(text: str) -> tuple[float, float]:
    east, north = _floats(text, 2, "wind")
    return east, north


def _probability(text: str) -> float:
    try:
        p = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not 0.0 <= p <= 1.0:
        raise argparse.ArgumentTypeError(f"{text!r} is not a probability from 0 to 1")
    return p


def _positive(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not v > 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be positive")
    return v


def _seconds(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of seconds") from None
    if not (math.isfinite(v) and v >= 0):
        raise argparse.ArgumentTypeError(f"{text!r} must be a finite number of seconds >= 0")
    return v


def _link(text: str) -> LinkUrl:
    try:
        return LinkUrl.parse(text)
    except ConfigError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The mock's flags, shared by ``python -m sitl_mock`` and ``blovl sim``."""
    parser.add_argument("--link", action="append", type=_link, metavar="URL",
                        help="udpout:HOST:PORT sends to a client there and answers whoever "
                             "replies; udpin:HOST:PORT listens. Repeatable. "
                             f"Default {DEFAULT_LINK}")
    parser.add_argument("--home", type=_home, default=_home(DEFAULT_HOME), metavar="LAT,LON,ALT",
                        help=f"start and home position, degrees and metres AMSL "
                             f"(default {DEFAULT_HOME})")
    parser.add_argument("--flavour", choices=("ardupilot", "px4"), default="ardupilot",
                        help="whose conventions to follow: modes, home at seq 0, legacy "
                             "MISSION_REQUEST, non-atomic upload (ardupilot, the default), or "
                             "PX4's")
    parser.add_argument("--speed", type=_positive, default=5.0, metavar="M_S",
                        help="horizontal cruise speed (default 5 m/s)")
    parser.add_argument("--speedup", type=_positive, default=1.0, metavar="X",
                        help="simulated time runs X times faster than real time (default 1)")
    parser.add_argument("--ready-after", type=_seconds, default=None, metavar="S",
                        help="vehicle seconds from start to the GPS fix: until then arming is "
                             "refused, latitude/longitude read 0 and there is no home "
                             "(default: the flavour's, ArduPilot 20, PX4 5)")
    parser.add_argument("--loss", type=_probability, default=0.0, metavar="P",
                        help="drop each datagram, in and out, with probability P")
    parser.add_argument("--duplicate", type=_probability, default=0.0, metavar="P",
                        help="deliver each datagram twice with probability P")
    parser.add_argument("--reorder", type=_probability, default=0.0, metavar="P",
                        help="hold each datagram back 30-150 ms with probability P, so later "
                             "ones overtake it")
    parser.add_argument("--delay-ms", type=float, default=0.0, metavar="N",
                        help="delay every datagram by N milliseconds")
    parser.add_argument("--seed", type=int, default=0, metavar="N",
                        help="seed of the fault and gust random numbers (default 0)")
    parser.add_argument("--wind", type=_wind, default=(0.0, 0.0), metavar="E,N",
                        help="wind towards east and north in m/s, with gusts; the vehicle "
                             "fights it and leaves its line (write --wind=-3,1 for negatives)")
    parser.add_argument("--signing-key", default=None, metavar="HEX",
                        help="32-byte key as 64 hex digits: sign everything sent and accept "
                             "only messages signed with it")
    parser.add_argument("--track", default=None, metavar="FILE",
                        help="write the flown positions as JSON lines")
    parser.add_argument("--duration", type=_positive, default=None, metavar="S",
                        help="stop after S seconds (default: run until killed)")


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
    key = parse_signing_key(args.signing_key) if args.signing_key else None
    if args.delay_ms < 0:
        raise ConfigError(f"--delay-ms must not be negative, got {args.delay_ms}")
    faults = FaultConfig(loss=args.loss, duplicate=args.duplicate, reorder=args.reorder,
                         delay_s=args.delay_ms / 1000.0)
    config = VehicleConfig(flavour=args.flavour, home=tuple(args.home), speed_m_s=args.speed,
                           speedup=args.speedup, wind_m_s=tuple(args.wind), seed=args.seed,
                           ready_after_s=args.ready_after)
    urls = args.link or [LinkUrl.parse(DEFAULT_LINK)]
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
        stop = _StopFlag()
        with stop.installed():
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
