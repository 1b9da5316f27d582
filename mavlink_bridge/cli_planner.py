"""``blovl plan``, ``blovl scenario``, ``blovl bench``."""

from __future__ import annotations

import argparse
import sys

import planner
from planner import PlannerConfig


def _angles(text: str) -> tuple[float, ...]:
    try:
        vals = tuple(float(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"angles must be comma-separated degrees, got {text!r}")
    if not vals:
        raise argparse.ArgumentTypeError(f"angles must list at least one angle, got {text!r}")
    return vals


def register(sub: "argparse._SubParsersAction") -> None:
    p = sub.add_parser("plan", help="plan a path for a scenario file (JSON or GeoJSON)")
    p.add_argument("scenario", help="scenario JSON or GeoJSON file")
    p.add_argument("--planner", default="blovl3d", choices=planner.PLANNERS)
    p.add_argument("--angles", type=_angles, default=None, metavar="DEG,DEG,...",
                   help="rotation angles of the plane in degrees (blovl3d)")
    p.add_argument("--out", help="write the plan JSON here")
    p.add_argument("--plot", help="write a picture (top and 3D view) here")
    p.set_defaults(func=cmd_plan)


def cmd_plan(args: argparse.Namespace) -> int:
    scenario = planner.load_scenario(args.scenario)
    kw = {"planner": args.planner}
    if args.angles is not None:
        kw["angles_deg"] = args.angles
    result = planner.plan(scenario, PlannerConfig(**kw))
    if args.out:
        planner.save_plan(result, args.out)
    print(f"{result.planner}: {len(result.waypoints)} waypoints, {result.length_m:.1f} m",
          file=sys.stdout)
    return 0
