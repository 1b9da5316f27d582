"""``blovl scenario``: make random scenarios like the paper's, and summarise scenario files.

::

    blovl scenario random --n 150 --seed 3 --out missions/paper-150-seed3.json
    blovl scenario random --n 75 --seed 7 --origin 47.397742,8.545594,488 --out zurich.json
    blovl scenario random --n 60 --seed 1 --kind nonconvex --out nonconvex-60.json
    blovl scenario show missions/paper-150-seed3.json
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from planner.errors import OutputFileError, ScenarioError
from planner.generate import KINDS, random_scenario
from planner.io import load_scenario, save_scenario
from planner.scenario import Origin, Scenario

from .args import number

__all__ = ["cmd_random", "cmd_show", "register", "summary"]


def _origin(text: str) -> Origin:
    parts = [p.strip() for p in text.split(",")]
    try:
        if len(parts) not in (2, 3):
            raise ValueError
        vals = [float(p) for p in parts]
        return Origin(lat_deg=vals[0], lon_deg=vals[1], alt_m=vals[2] if len(vals) == 3 else 0.0)
    except ScenarioError as exc:  # before ValueError, which it may derive from
        raise argparse.ArgumentTypeError(f"{exc} (from {text!r})") from None
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected LAT,LON[,ALT] in degrees and metres, got {text!r}") from None


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``blovl scenario random`` and ``blovl scenario show`` to the ``blovl`` parser."""
    p = subparsers.add_parser("scenario", help="make random scenarios, summarise scenario files")
    sub = p.add_subparsers(dest="scenario_command", metavar="SUBCOMMAND", required=True)

    r = sub.add_parser(
        "random", help="write a random scenario like the paper's (1000 x 1000 m)",
        description="Write a random scenario like the paper's: obstacles in a 1000 x 1000 m "
                    "area, start (26.48, 18.29, 20), target (959.76, 960.92, 150). The same "
                    "--n, --seed and --kind give the same file.")
    r.add_argument("--n", type=number(int, at_least=0), required=True,
                   help="number of obstacles")
    r.add_argument("--seed", type=number(int, at_least=0), required=True,
                   help="random seed (integer >= 0)")
    r.add_argument("--kind", choices=KINDS, default="paper",
                   help="obstacle kind, see planner.generate (nonconvex: L, U and T shapes; "
                        "default: %(default)s)")
    r.add_argument("--clearance", type=number(float, at_least=0), default=5.0, metavar="M",
                   help="distance the path must keep from obstacles, m (default: %(default)s)")
    r.add_argument("--origin", type=_origin, default=None, metavar="LAT,LON[,ALT]",
                   help="geographic origin of the local frame (WGS84 degrees, m AMSL)")
    r.add_argument("--name", default=None, help="scenario name (default: KIND-N-seedSEED)")
    r.add_argument("--out", required=True, metavar="FILE", help="scenario JSON file to write")
    r.set_defaults(func=cmd_random)

    s = sub.add_parser("show", help="print a summary of a scenario file (JSON or GeoJSON)")
    s.add_argument("scenario", metavar="FILE", help="scenario JSON or GeoJSON file")
    s.set_defaults(func=cmd_show)


def cmd_random(args: argparse.Namespace) -> int:
    from .args import check_outputs

    check_outputs([("--out", args.out)])
    scenario = random_scenario(args.n, seed=args.seed, kind=args.kind, clearance=args.clearance,
                               origin=args.origin, name=args.name)
    out = Path(args.out)
    try:
        save_scenario(scenario, out)
    except OSError as exc:
        raise OutputFileError(f"{out}: cannot write ({exc.strerror or exc})") from None
    print(f"{out}: {scenario.name}, {len(scenario.obstacles)} obstacles", file=sys.stdout)
    return 0


def cmd_show(args: argparse.Namespace) -> int:
    print(summary(load_scenario(args.scenario)), file=sys.stdout)
    return 0


def summary(scenario: Scenario) -> str:
    """A few lines about ``scenario``: name, origin, endpoints, constraints, obstacles, bounds."""
    def pt(p: np.ndarray) -> str:
        return "(" + ", ".join(f"{v:.2f}" for v in p) + ")"

    alt = (f">= {scenario.min_alt:g} m" if scenario.max_alt is None
           else f"{scenario.min_alt:g}..{scenario.max_alt:g} m")
    lines = [f"name:       {scenario.name}"]
    if scenario.origin is not None:
        o = scenario.origin
        lines.append(f"origin:     {o.lat_deg:.7f}, {o.lon_deg:.7f}, {o.alt_m:g} m")
    slopes = [f"{what} <= {limit:g} deg" for what, limit in
              (("climb", scenario.max_climb_deg), ("descent", scenario.max_descent_deg))
              if limit is not None]
    lines += [f"start:      {pt(scenario.start)}",
              f"target:     {pt(scenario.target)}",
              f"clearance:  {scenario.clearance:g} m; altitude {alt}"
              + "".join(f"; {s}" for s in slopes)]
    obs = scenario.obstacles
    if not obs:
        lines.append("obstacles:  0")
        return "\n".join(lines)
    xy = np.concatenate([o.footprint for o in obs])
    tops = np.array([o.top for o in obs])
    bases = np.array([o.base for o in obs])
    convex = sum(o.polygon.convex_hull.area - o.polygon.area <= 1e-9 * o.polygon.area
                 for o in obs)
    lines += [
        (f"obstacles:  {len(obs)} ({convex} convex, {len(obs) - convex} non-convex), "
         f"{len(xy)} vertices"),
        (f"bounds:     x {xy[:, 0].min():.2f}..{xy[:, 0].max():.2f} m, "
         f"y {xy[:, 1].min():.2f}..{xy[:, 1].max():.2f} m"),
        (f"heights:    base {bases.min():g}..{bases.max():g} m, "
         f"top {tops.min():g}..{tops.max():g} m"),
    ]
    return "\n".join(lines)
