"""``blovl upload``, ``blovl download``, ``blovl export``, ``blovl clear``.

``upload`` exits 0 only after the mission read back from the vehicle equals the one sent;
otherwise the CLI prints one line (saying whether the vehicle's previous mission may be
damaged) and exits 1. Bad input exits 2 before anything is sent.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path
from typing import Any

import planner
from planner import PlannerConfig

from ..errors import BridgeInputError, LinkError, TransferRejected
from ..files import (
    MissionFile,
    file_digest,
    format_of,
    read_items_json,
    read_mission_file,
    write_geojson,
    write_mission_file,
)
from ..mission import (
    ALTITUDE_MODES,
    FINAL_ACTIONS,
    FLAVOURS,
    MissionOptions,
)
from ..protocol import MISSION_TYPE_NAMES, MissionResult, MissionType
from ..service import build_bundle, mission_path_enu, upload_parts, verify_against
from .args import check_outputs, kernels, number
from .link import add_link_args, connect, flavour_for
from .plan import plan_scenario

__all__ = ["register"]

log = logging.getLogger(__name__)

# -- arguments --------------------------------------------------------------------------------

def _add_mission_args(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("mission")
    g.add_argument("--planner", choices=planner.PLANNERS, default=None,
                   help="planner for a scenario input (default: the planner's default)")
    g.add_argument("--altitude", choices=ALTITUDE_MODES, default="relative",
                   help="relative: above home, frame 6 (default); amsl: frame 5")
    g.add_argument("--airborne", action="store_true",
                   help="the vehicle is already flying: no NAV_TAKEOFF item")
    g.add_argument("--acceptance-radius", type=number(float, at_least=0, at_most=1000),
                   default=2.0, metavar="M",
                   help="NAV_WAYPOINT acceptance radius (default 2 m)")
    g.add_argument("--speed", type=number(float, above=0, at_most=200), default=None,
                   metavar="M_S",
                   help="add DO_CHANGE_SPEED to this ground speed")
    g.add_argument("--final", choices=FINAL_ACTIONS, default="none",
                   help="end with NAV_LAND at the target or RTL (default none)")
    g.add_argument("--fence", action="store_true",
                   help="also the obstacles as fence exclusion polygons (from the scenario)")
    g.add_argument("--inclusion-margin", type=number(float, at_least=0, at_most=100_000),
                   default=None, metavar="M",
                   help="with --fence: an inclusion box around everything, this much larger")
    g.add_argument("--obstacles", default=None, metavar="SCENARIO",
                   help="a scenario whose obstacles the path is checked against (and the fence "
                        "made of, when the input is a plan or a mission file)")
    g.add_argument("--unverified", action="store_true",
                   help="send or write a plan that cannot be checked against any obstacle "
                        "(it says so loudly)")


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add this module's subcommands to the ``blovl`` parser."""
    p = subparsers.add_parser(
        "upload", help="upload a plan or scenario and verify it by downloading it back",
        description="Plan a scenario (or take a plan, .plan, .waypoints or mission JSON), "
                    "upload it to the vehicle and download it back to compare item by item. "
                    "Exits 0 only when the vehicle holds exactly the mission sent.")
    p.add_argument("source", metavar="PLAN_OR_SCENARIO",
                   help="plan JSON, scenario JSON/GeoJSON, .plan, .waypoints or mission JSON")
    add_link_args(p)
    _add_mission_args(p)
    p.set_defaults(func=cmd_upload)

    p = subparsers.add_parser("download", help="download the vehicle's mission, fence and rally",
                              description="Download mission, fence and rally points.")
    add_link_args(p)
    p.add_argument("--out", default=None, metavar="FILE",
                   help="write them to FILE.plan, FILE.waypoints (mission only) or FILE.json")
    p.add_argument("--types", default="mission,fence,rally",
                   help="comma-separated mission types to download (default all three)")
    p.set_defaults(func=cmd_download)

    p = subparsers.add_parser("export", help="write a plan as .plan, .waypoints or GeoJSON",
                              description="Turn a plan (or a scenario, planned first) into a "
                                          "mission file, without a vehicle.")
    p.add_argument("source", metavar="PLAN_OR_SCENARIO")
    p.add_argument("--to", required=True, metavar="FILE",
                   help="FILE.plan, FILE.waypoints, FILE.geojson or FILE.json")
    p.add_argument("--flavour", choices=FLAVOURS, default="ardupilot",
                   help="mission layout (default ardupilot)")
    _add_mission_args(p)
    p.set_defaults(func=cmd_export)

    p = subparsers.add_parser("clear", help="clear the vehicle's mission, fence or rally")
    add_link_args(p)
    p.add_argument("--type", choices=("mission", "fence", "rally", "all"), default="mission")
    p.set_defaults(func=cmd_clear)


# -- inputs -----------------------------------------------------------------------------------

def _options(args: argparse.Namespace, flavour: str) -> MissionOptions:
    return MissionOptions(flavour=flavour, altitude=args.altitude, takeoff=not args.airborne,
                          acceptance_radius_m=args.acceptance_radius, speed_m_s=args.speed,
                          final=args.final)


def _note(text: str) -> None:
    print(f"blovl: note: {text}", file=sys.stderr)


def _warn_unverified(args: argparse.Namespace) -> None:
    if getattr(args, "unverified_warning", None):
        print(args.unverified_warning, file=sys.stderr)


def _plan_checks(args: argparse.Namespace, data: dict) -> list[tuple[Any, str]]:
    """The scenarios a plan file is checked against: ``--obstacles``, and the scenario the plan
    says it was planned against (``planned_against``, written by ``blovl plan``)."""
    checks: list[tuple[Any, str]] = []
    if args.obstacles:
        checks.append((planner.load_scenario(args.obstacles), args.obstacles))
    ref = data.get("planned_against")
    if isinstance(ref, dict) and isinstance(ref.get("path"), str):
        p = Path(ref["path"])
        if p.exists():
            if file_digest(p) != ref.get("sha256"):
                _note(f"{p} changed since {args.source} was planned; checking the path "
                      f"against what it holds now")
            checks.append((planner.load_scenario(p), str(p)))
        elif not checks and not args.unverified:
            raise BridgeInputError(
                f"{args.source}: it was planned against {p}, which is gone, so its path cannot "
                f"be checked: give --obstacles SCENARIO, or --unverified to send it unchecked")
    return checks


def _load_source(args: argparse.Namespace) -> tuple[Any, Any, MissionFile | None]:
    """(plan, scenario, mission file): a plan (planned from a scenario, which is kept for its
    obstacles), or a mission file read as it is. Every path is checked against every obstacle
    known (the scenario, ``--obstacles``, the one a plan file was planned against) before
    anything is built or sent; a path that fails is PathRejected (exit 2)."""
    path = Path(args.source)
    suffix = path.suffix.lower()
    mf = None
    if suffix in (".plan", ".waypoints", ".txt"):
        mf = read_mission_file(path)
    else:
        data = planner.io.read_json(path)
        if isinstance(data, dict) and data.get("format") == "blovl-mission":
            mf = read_items_json(path)
    if mf is not None:
        if args.obstacles:
            scenario = planner.load_scenario(args.obstacles)
            if scenario.origin is None:
                raise BridgeInputError(f"--obstacles {args.obstacles}: no geographic origin to "
                                       f"place the mission's waypoints in")
            verify_against(mission_path_enu(mf, scenario.origin), scenario, what=args.source,
                           against=args.obstacles)
        else:
            _note(f"{args.source} was not checked against any obstacles (give --obstacles "
                  f"SCENARIO to check it)")
        return None, None, mf
    if isinstance(data, dict) and "waypoints" in data and "planner" in data:
        plan = planner.load_plan(path)
        checks = _plan_checks(args, data)
        for scenario, name in checks:
            verify_against(plan.waypoints, scenario, what=args.source, against=name)
        if not checks:
            if not args.unverified:
                raise BridgeInputError(
                    f"{args.source}: this plan does not say what it was planned against, so "
                    f"its path cannot be checked: give --obstacles SCENARIO, or --unverified "
                    f"to send it unchecked")
            # said once everything else is checked, just before it is sent or written
            args.unverified_warning = (f"blovl: WARNING: {args.source} is UNVERIFIED "
                                       f"(--unverified): its path was checked against no "
                                       f"obstacle")
        return plan, (checks[0][0] if checks else None), None
    scenario = planner.load_scenario(path)
    config = (PlannerConfig(planner=args.planner, kernels=kernels()) if args.planner else
              PlannerConfig(kernels=kernels()))
    plan = plan_scenario(scenario, config, progress=True)  # verified by the planner
    if args.obstacles:
        verify_against(plan.waypoints, planner.load_scenario(args.obstacles),
                       what=args.source, against=args.obstacles)
    log.info("planned %s: %d waypoints, %.1f m", scenario.name, len(plan.waypoints),
             plan.length_m)
    return plan, scenario, None


def _bundle(args: argparse.Namespace, source: tuple, flavour: str) -> MissionFile:
    plan, scenario, mf = source
    bundle = build_bundle(plan=plan, scenario=scenario, mission_file=mf,
                          options=_options(args, flavour), fence=args.fence,
                          inclusion_margin_m=args.inclusion_margin, source=args.source)
    if bundle.fence_skipped and flavour == getattr(args, "_noted_flavour", flavour):
        args._noted_flavour = flavour
        print(f"blovl: note: the fence leaves out obstacles "
              f"{', '.join(map(str, bundle.fence_skipped))}: the path flies over or under "
              "them, and a fence polygon forbids the whole column", file=sys.stderr)
    return bundle.mission_file


# -- commands ---------------------------------------------------------------------------------

def cmd_upload(args: argparse.Namespace) -> int:
    # Everything that can be refused before a byte is sent is checked first: the input, the
    # options, the URL and the signing key. The layout depends on the flavour, so both are
    # built when it is "auto".
    source = _load_source(args)
    built = {fl: _bundle(args, source, fl) for fl in
             (FLAVOURS if args.flavour == "auto" else (args.flavour,))}
    try:
        link, vehicle, session = connect(args)
    except LinkError as exc:
        raise LinkError(f"{exc}; nothing was sent, the vehicle's mission is unchanged") from exc
    with link:
        flavour = flavour_for(args, vehicle)
        mf = built[flavour]
        _warn_unverified(args)
        parts = [("mission", mf.mission_items(flavour))]
        parts += [(name, list(extra)) for name, extra in (("fence", mf.fence),
                                                          ("rally", mf.rally)) if extra]
        summary = upload_parts(session, parts, flavour=flavour, attempts=args.attempts)
    print(f"uploaded and verified {summary.describe()} on {flavour} vehicle "
          f"{vehicle.system}/{vehicle.component} in {summary.elapsed_s:.2f} s "
          f"({summary.retries} retries)")
    return 0


def _types(text: str) -> list[int]:
    names = {"mission": 0, "fence": 1, "rally": 2}
    out = []
    for t in (x.strip() for x in text.split(",") if x.strip()):
        if t not in names:
            raise BridgeInputError(f"--types: unknown mission type {t!r}; use mission, fence, "
                                   "rally")
        out.append(names[t])
    if not out:
        raise BridgeInputError("--types: name at least one of mission, fence, rally")
    return out


def cmd_download(args: argparse.Namespace) -> int:
    types = _types(args.types)
    if args.out:
        format_of(args.out)  # refuse a bad name before connecting
        check_outputs([("--out", args.out)])
    link, vehicle, session = connect(args)
    got: dict[int, list] = {}
    with link:
        flavour = flavour_for(args, vehicle)
        for mt in types:
            try:
                got[mt] = session.download(mission_type=mt, attempts=args.attempts)
            except TransferRejected as exc:
                if mt != MissionType.MISSION and exc.result in (MissionResult.UNSUPPORTED,
                                                                MissionResult.DENIED):
                    print(f"blovl: note: the vehicle has no {MISSION_TYPE_NAMES[mt]}: {exc}",
                          file=sys.stderr)
                    continue
                raise
    mf = MissionFile.from_items(got.get(0, []), flavour=flavour, fence=got.get(1, []),
                                rally=got.get(2, []))
    summary = ", ".join(f"{len(v)} {MISSION_TYPE_NAMES[k]} items" for k, v in got.items())
    if args.out:
        kind = write_mission_file(args.out, mf)
        if kind == "waypoints" and (mf.fence or mf.rally):
            print("blovl: note: a .waypoints file holds the mission only", file=sys.stderr)
        print(f"downloaded {summary} from {flavour} vehicle {vehicle.system}/"
              f"{vehicle.component}; wrote {args.out}")
    else:
        print(f"downloaded {summary} from {flavour} vehicle {vehicle.system}/"
              f"{vehicle.component}")
        for mt, items in got.items():
            for it in items:
                print(json.dumps({"type": MISSION_TYPE_NAMES[mt], "seq": it.seq,
                                  "command": it.command, "frame": it.frame,
                                  "lat": it.lat_deg, "lon": it.lon_deg, "z": it.z}))
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    kind = format_of(args.to)
    check_outputs([("--to", args.to)], [args.source, args.obstacles])
    source = _load_source(args)
    mf = _bundle(args, source, args.flavour)
    _warn_unverified(args)
    if kind == "geojson":
        plan, scenario = mf.notes.get("plan"), mf.notes.get("scenario")
        if plan is None:
            raise BridgeInputError(f"{args.source}: GeoJSON export needs a plan or a scenario, "
                                   "not a mission file")
        write_geojson(args.to, plan, scenario=scenario)
        what = f"the path ({len(plan.waypoints)} waypoints)"
        if scenario is not None:
            what += f" and {len(scenario.obstacles)} obstacles"
    else:
        write_mission_file(args.to, mf)
        what = f"{len(mf.mission_items())} mission items"
        if mf.fence and kind != "waypoints":
            what += f", {len(mf.fence)} fence items"
        if kind == "waypoints" and (mf.fence or mf.rally):
            print("blovl: note: a .waypoints file holds the mission only", file=sys.stderr)
    print(f"wrote {what} to {args.to}")
    return 0


def cmd_clear(args: argparse.Namespace) -> int:
    mt = {"mission": 0, "fence": 1, "rally": 2, "all": 255}[args.type]
    link, vehicle, session = connect(args)
    with link:
        session.clear(mission_type=mt)
    print(f"cleared the {MISSION_TYPE_NAMES[mt]} of vehicle {vehicle.system}/{vehicle.component}")
    return 0


