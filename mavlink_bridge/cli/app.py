"""The ``blovl`` command line: the parser, logging, and one line and an exit code per error.

Each group of subcommands lives in its own module with a ``register(subparsers)`` function;
this module builds the parser, configures logging and turns errors into one line and an exit code:

- 0 success
- 1 a MAVLink operation failed (BridgeError)
- 2 bad input: a scenario, plan, flag or file that is invalid, or an output that cannot be
  written safely (the planner's InputError: scenario, config, plan file, output path; the
  bridge's BridgeInputError; usage errors)
- 3 no path found (NoPathError) or another planning failure
- 70 a planner bug: the planner produced a path that its own independent verification rejects
  (VerificationError); nothing is written or sent, and the message asks for a report
"""

from __future__ import annotations

import argparse
import logging
import sys

from planner.errors import (
    InputError,
    NoPathError,
    PlanningError,
    PlanningLimitError,
    VerificationError,
)

from ..errors import REPORT_TO, BridgeError, BridgeInputError
from . import demo, fly, mission, plan, scenario, sim

__all__ = ["build_parser", "main"]


#: A planner bug (sysexits' EX_SOFTWARE): a path the planner made failed its own verification.
PLANNER_BUG = 70

#: The flag that raises each of the planner's caps.
_LIMIT_FLAGS = {"max_iterations": "--max-iterations N", "max_time_s": "--max-time S"}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="blovl", description="3D mission planner (BLOVL3D) with MAVLink upload and a mock "
                                  "autopilot.")
    parser.add_argument("-v", "--verbose", action="count", default=0,
                        help="more log output (-vv for debug)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for module in (demo, plan, scenario, mission, fly, sim):
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    level = logging.WARNING - 10 * min(args.verbose, 2)
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    try:
        return int(args.func(args) or 0)
    except InputError as exc:  # scenario, config, plan file, output path
        print(f"blovl: error: {exc}", file=sys.stderr)
        return 2
    except PlanningLimitError as exc:
        flag = _LIMIT_FLAGS.get(getattr(exc, "limit", ""), "")
        print(f"blovl: no path within the limit: {exc}"
              + (f" (blovl plan {flag})" if flag else ""), file=sys.stderr)
        return 3
    except NoPathError as exc:
        print(f"blovl: no path: {exc}", file=sys.stderr)
        return 3
    except VerificationError as exc:
        print(f"blovl: internal error: {exc}; nothing was written or sent. This is a bug in "
              f"blovl: please report it to {REPORT_TO} with the scenario file and this command "
              f"line", file=sys.stderr)
        return PLANNER_BUG
    except PlanningError as exc:
        print(f"blovl: planning failed: {exc}", file=sys.stderr)
        return 3
    except BridgeInputError as exc:
        print(f"blovl: error: {exc}", file=sys.stderr)
        return 2
    except BridgeError as exc:
        print(f"blovl: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt as exc:
        # during an upload the message says what the vehicle's mission now is
        text = str(exc)
        print(f"blovl: interrupted{': ' + text if text else ''}", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
