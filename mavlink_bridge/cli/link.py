"""Connection flags and connecting, shared by the commands that talk to a vehicle
(``upload``, ``download``, ``clear``, ``fly``)."""

from __future__ import annotations

import argparse
import os
from collections.abc import Callable
from typing import Any

from ..link import (
    Identity,
    Link,
    Received,
    Vehicle,
    open_link,
    parse_signing_key,
    wait_for_autopilot,
)
from ..mission import FLAVOURS
from ..session import Session
from ..transfer import TransferConfig
from .args import number

__all__ = ["SIGNING_KEY_ENV", "add_link_args", "connect", "flavour_for", "signing_key"]

SIGNING_KEY_ENV = "BLOVL_SIGNING_KEY"


def add_link_args(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("connection")
    g.add_argument("--connect", required=True, metavar="URL",
                   help="udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT or serial:DEVICE:BAUD")
    g.add_argument("--baud", type=number(int, above=0, at_most=20_000_000), default=None,
                   help="baud rate of a serial device given without one (default 57600)")
    g.add_argument("--role", choices=("companion", "gcs"), default="companion",
                   help="companion: the vehicle's sysid and component 191 (default); gcs: "
                        "255/190")
    g.add_argument("--sysid", type=number(int, above=0, at_most=255), default=None,
                   help="our system id (default: the vehicle's as a companion, 255 as a gcs)")
    g.add_argument("--target-system", type=number(int, above=0, at_most=255), default=None,
                   help="talk to the autopilot with this sysid (default: the first heard)")
    g.add_argument("--signing-key", default=None, metavar="KEY",
                   help=f"MAVLink 2 signing: 64 hex digits or a passphrase (or set "
                        f"{SIGNING_KEY_ENV})")
    g.add_argument("--wait", type=number(float, above=0, at_most=86_400), default=10.0,
                   metavar="S",
                   help="seconds to wait for the autopilot's heartbeat (default 10)")
    g.add_argument("--timeout", type=number(float, above=0, at_most=60), default=0.5,
                   metavar="S",
                   help="timeout of a step before the link is measured (default 0.5 s)")
    g.add_argument("--retries", type=number(int, at_least=0, at_most=100), default=5,
                   help="retries per step (default 5)")
    g.add_argument("--attempts", type=number(int, above=0, at_most=100), default=3,
                   help="times a transfer that timed out is started again (default 3)")
    g.add_argument("--flavour", choices=("auto", *FLAVOURS), default="auto",
                   help="mission layout: from the autopilot's heartbeat (default) or forced")


def signing_key(args: argparse.Namespace) -> bytes | None:
    """The signing key of ``--signing-key`` or the environment (checked: LinkURLError). A
    ``--signing-key`` given empty is refused: it would quietly mean an unsigned link."""
    if args.signing_key is not None:
        return parse_signing_key(args.signing_key)
    text = os.environ.get(SIGNING_KEY_ENV)
    return parse_signing_key(text) if text else None


def transfer_config(args: argparse.Namespace) -> TransferConfig:
    return TransferConfig(timeout_s=args.timeout, max_retries=args.retries)


def connect(args: argparse.Namespace, *, on_message: Callable[[Received], None] | None = None
            ) -> tuple[Link, Vehicle, Session]:
    """Open the link, wait for the autopilot's heartbeat; (link, vehicle, session)."""
    key = signing_key(args)
    identity = (Identity.gcs(args.sysid or 255) if args.role == "gcs"
                else Identity.companion(args.sysid))
    link = open_link(args.connect, baud=args.baud, identity=identity, signing_key=key)
    try:
        vehicle = wait_for_autopilot(link, timeout_s=args.wait, system=args.target_system,
                                     on_message=on_message)
    except BaseException:
        link.close()
        raise
    return link, vehicle, Session(link, vehicle, config=transfer_config(args),
                                  on_message=on_message)


def flavour_for(args: argparse.Namespace, vehicle: Any) -> str:
    """The mission layout: the vehicle's, or the one ``--flavour`` forces."""
    return vehicle.flavour if args.flavour == "auto" else args.flavour
