"""``blovl sim``: run the mock autopilot (the flags of ``python -m sitl_mock``)."""

from __future__ import annotations

import argparse


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``blovl sim`` to the ``blovl`` parser."""
    from sitl_mock.cli import add_arguments

    parser = subparsers.add_parser(
        "sim", help="run the mock autopilot on UDP",
        description="A mock MAVLink autopilot (multicopter) on UDP that flies its mission; "
                    "the same as python -m sitl_mock.")
    add_arguments(parser)
    parser.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from sitl_mock.cli import run

    return run(args)
