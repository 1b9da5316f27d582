"""``blovl plan`` and ``blovl bench``."""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path

import planner
from planner import PlannerConfig
from planner.config import DEFAULT_PLANNER, EXTENSION_RULES

from ..files import file_digest
from .args import check_outputs, kernels, number, number_list


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("plan", help="plan a path for a scenario file (JSON or GeoJSON)",
                       description="Plan a verified path; write the plan JSON and a picture.")
    p.add_argument("scenario", help="scenario JSON or GeoJSON file")
    p.add_argument("--planner", default=DEFAULT_PLANNER, choices=planner.PLANNERS,
                   help="planner (default %(default)s)")
    p.add_argument("--angles", type=number_list(float), default=None, metavar="DEG,DEG,...",
                   help="rotation angles of the plane about the base line, degrees (blovl3d, "
                        "taut3d; default the paper's 0,10,30,45,60,120,135,150,170)")
    p.add_argument("--extension", choices=EXTENSION_RULES, default="touching",
                   help="what Core counts as an 'extension' of the obstacles on the base line")
    p.add_argument("--max-time", type=number(float, above=0, at_most=86_400), default=None,
                   metavar="S", help="stop planning after S seconds with a clear message "
                                     "(default: no cap)")
    p.add_argument("--max-iterations", type=number(int, above=0, at_most=1_000_000),
                   default=None, metavar="N",
                   help="the planners' cap on their receding-horizon steps (default 200)")
    p.add_argument("--out", help="write the plan JSON here")
    p.add_argument("--plot", help="write a picture (top view and 3D view) here: .png, .svg or "
                                  ".pdf")
    p.add_argument("--planes", action="store_true",
                   help="draw the rotated planes the planner chose in the picture")
    p.set_defaults(func=cmd_plan)

    b = sub.add_parser("bench", help="benchmarks: the paper's Table 2, the Manhattan city, "
                                     "mission upload, replanning in flight, path quality",
                       description="Reproduce the paper's Table 2 protocol (random scenarios "
                                   "of 50..200 obstacles, 10 each) and print it beside the "
                                   "paper's figures; optionally the Manhattan city, the "
                                   "upload benchmark and replanning in flight (the daemon on "
                                   "the mock, one flight per scenario and trigger for every "
                                   "10 --runs), or the planners' path lengths against a "
                                   "near-optimal reference (--suite quality, not part of "
                                   "'all': about 15 minutes, --quick about 7). Writes JSON "
                                   "with --json.")
    b.add_argument("--suite", choices=("table2", "manhattan", "upload", "replan", "quality",
                                       "all"),
                   default="table2")
    b.add_argument("--sizes", type=number_list(int, at_least=0),
                   default=_TABLE2_SIZES, metavar="N,N,...",
                   help="obstacle counts (Table 2: 50,75,...,200; quality: 100,200)")
    b.add_argument("--runs", type=number(int, above=0), default=10,
                   help="scenarios per size (Table 2: 10)")
    b.add_argument("--seed", type=int, default=0, help="first seed of the random scenarios")
    b.add_argument("--kind", default="paper", help="scenario kind (planner.generate.KINDS)")
    b.add_argument("--json", dest="json_out", metavar="FILE", help="write the results here")
    q = b.add_argument_group("--suite quality")
    q.add_argument("--quick", action="store_true",
                   help="two scenarios per cell (default: four)")
    q.add_argument("--full", action="store_true",
                   help="refine the reference (half the spacing) on every scenario, not only "
                        "on the first of each kind and size")
    q.add_argument("--scenarios", type=number(int, above=0), default=None, metavar="N",
                   help="random scenarios per cell (kind, obstacles, clearance, ceiling)")
    q.add_argument("--kinds", type=lambda t: tuple(k.strip() for k in t.split(",") if k.strip()),
                   default=None, metavar="KIND,...",
                   help="scenario kinds (default: all of planner.generate.KINDS)")
    q.add_argument("--city", dest="cities", action="append", default=[], metavar="SCENARIO",
                   help="also a real city's scenario file (e.g. ../shared/data/"
                        "osm-manhattan-ues/scenario.json), with each clearance and ceiling; "
                        "with --kinds none only the cities")
    q.add_argument("--peers", action=argparse.BooleanOptionalAction, default=None,
                   help="compare with OMPL's BIT* and RRT* and extremitypathfinder (default: "
                        "where installed, pip install blovl[peers])")
    b.set_defaults(func=cmd_bench)


def plan_scenario(scenario: planner.Scenario, config: PlannerConfig, *,
                  progress: bool = False) -> planner.Plan:
    """planner.plan, after loading the compiled kernels; the first run of an installation
    compiles them, which takes long enough to say so. ``progress``: a live line on a
    terminal while it plans."""
    warm_s = planner.warm_up(kernels=config.kernels)
    if warm_s > 2.0:
        print(f"compiled the planner's kernels in {warm_s:.1f} s (once per installation; "
              f"later runs load them)", file=sys.stderr)
    show = progress and sys.stderr.isatty()
    shown = []

    def report(p) -> None:
        left = "" if p.remaining_m is None else f", {p.remaining_m:.0f} m to the target"
        sys.stderr.write(f"\r\x1b[Kplanning ({p.planner}): {p.iterations} steps{left}, "
                         f"{p.elapsed_s:.1f} s")
        sys.stderr.flush()
        shown.append(True)

    try:
        return planner.plan(scenario, config, progress=report if show else None)
    finally:
        if shown:
            sys.stderr.write("\r\x1b[K")
            sys.stderr.flush()


def cmd_plan(args: argparse.Namespace) -> int:
    from ..plot import picture_format

    fmt = picture_format(args.plot, "--plot") if args.plot else None
    check_outputs([("--out", args.out), ("--plot", args.plot)], [args.scenario])
    out = Path(args.out) if args.out else None
    plot = Path(args.plot) if args.plot else None
    scenario = planner.load_scenario(args.scenario)
    kw = {"planner": args.planner, "extension": args.extension, "max_time_s": args.max_time,
          "kernels": kernels()}
    if args.angles is not None:
        kw["angles_deg"] = args.angles
    if args.max_iterations is not None:
        kw["max_iterations"] = args.max_iterations
    result = plan_scenario(scenario, PlannerConfig(**kw), progress=True)
    png = None
    if plot is not None:
        from ..plot import render_png

        png = render_png(scenario, result, show_planes=args.planes, fmt=fmt)
    # write only once everything is computed, so that a failure leaves no file behind
    if out is not None:
        doc = result.to_dict()
        # what it was planned against, so that upload and export check the plan alone too
        doc["planned_against"] = {"path": str(Path(args.scenario).resolve()),
                                  "sha256": file_digest(args.scenario)}
        planner.io.write_json_atomic(out, doc)
    if png is not None:
        from planner.io import write_bytes_atomic

        write_bytes_atomic(plot, png)
    st = result.stats
    closest = st.min_obstacle_distance_m
    # the verification measures distances up to 1 m beyond the clearance
    closest = (f"closest obstacle {closest:.2f} m" if math.isfinite(closest) else
               f"no obstacle within {scenario.clearance + 1.0:g} m")
    print(f"{result.planner}: {len(result.waypoints)} waypoints, {result.length_m:.1f} m, "
          f"{st.time_s * 1e3:.1f} ms, {st.iterations} iterations, "
          f"{st.planes_tried} planes; verified, {closest}"
          + (f"; wrote {out}" if out else "") + (f", {plot}" if plot else ""), file=sys.stdout)
    return 0


#: Table 2's sizes, the default of --sizes (a suite with other defaults sees it is not given).
_TABLE2_SIZES = (50, 75, 100, 125, 150, 175, 200)


def cmd_bench(args: argparse.Namespace) -> int:
    from ..bench.machine import format_machine, machine_info

    check_outputs([("--json", args.json_out)])
    out = Path(args.json_out) if args.json_out else None
    results: dict = {"machine": machine_info()}
    print(format_machine(results["machine"]))
    if args.suite in ("table2", "all"):
        from ..bench.table2 import format_table2, table2

        t2 = table2(sizes=args.sizes, runs=args.runs, seed=args.seed, kind=args.kind,
                    kernels=kernels())
        results["table2"] = t2
        print(format_table2(t2))
    if args.suite in ("manhattan", "all"):
        from ..bench.city import city, format_city
        from ..bench.data import manhattan_path

        m = city(manhattan_path(), kernels=kernels())
        results["manhattan"] = m
        print(format_city(m))
    if args.suite in ("upload", "all"):
        from ..bench.upload import format_upload_table, run_upload_benchmark

        rows = [run_upload_benchmark(n_items=100, loss=loss, repeats=10, flavour=flavour)
                for flavour in ("ardupilot", "px4") for loss in (0.0, 0.2)]
        results["upload"] = rows
        print(format_upload_table(rows))
    if args.suite in ("replan", "all"):
        from ..bench.replan import flights_for_runs, format_replan_table, run_replan_benchmark

        r = run_replan_benchmark(flights=flights_for_runs(args.runs),
                                 progress=lambda line: print(line, file=sys.stderr))
        results["replan"] = r
        print(format_replan_table(r))
    if args.suite == "quality":
        from planner.generate import KINDS

        from ..bench import quality as bench_quality
        from ..errors import BridgeInputError

        opts: dict = {"refine": "all" if args.full else "sample",
                      "scenarios_per_cell": (bench_quality.QUICK_SCENARIOS if args.quick else
                                             bench_quality.DEFAULT_SCENARIOS)}
        if args.scenarios is not None:
            opts["scenarios_per_cell"] = args.scenarios
        if args.sizes is not _TABLE2_SIZES:
            opts["sizes"] = args.sizes
        if args.kinds == ("none",) and args.cities:
            opts["kinds"] = ()
        elif args.kinds is not None:
            bad = [k for k in args.kinds if k not in KINDS]
            if bad or not args.kinds:
                raise BridgeInputError(f"--kinds: {', '.join(bad) or 'none given'}: expected "
                                       f"some of {', '.join(KINDS)}"
                                       + (" (or none, with --city)" if args.kinds == ("none",)
                                          else ""))
            opts["kinds"] = args.kinds
        for path in args.cities:
            if not os.path.isfile(path):
                raise BridgeInputError(f"--city {path}: no such file")
        opts["cities"] = args.cities
        q = bench_quality.quality(peers=args.peers, seed0=args.seed, kernels=kernels(),
                                  progress=lambda line: print(line, file=sys.stderr), **opts)
        results["quality"] = q
        print(bench_quality.format_quality(q))
    if out is not None:
        planner.io.write_json_atomic(out, results)
        print(f"wrote {out}")
    return 0
