"""A real city: each planner plans the scenario in a fresh child process, so that its peak
memory (the child's maximum resident set) is its own; the median time of the runs."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Sequence

from planner import PlannerConfig

from .machine import cell, summary

__all__ = ["city", "format_city"]


_CHILD = r"""
import json, resource, sys, time
import planner
s = planner.load_scenario(sys.argv[1])
warm = planner.warm_up(kernels=sys.argv[3])
t0 = time.perf_counter()
p = planner.plan(s, planner.PlannerConfig(planner=sys.argv[2], kernels=sys.argv[3]))
dt = time.perf_counter() - t0
print(json.dumps({"time_s": dt, "length_m": p.length_m, "waypoints": len(p.waypoints),
                  "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
                  "obstacles": len(s.obstacles), "warm_up_s": warm}))
"""


def city(path: str | os.PathLike, *,
         planners: Sequence[str] = ("blovl2d", "blovl3d", "taut3d"),
         repeats: int = 3, kernels: str = "auto") -> dict:
    """Plan a city scenario with each planner, each run in a fresh child process; the median time
    and the largest peak resident memory of the runs."""
    PlannerConfig(kernels=kernels)  # a ConfigError naming a bad backend, before any child
    out: dict = {"scenario": str(path), "kernels": kernels, "runs": {}}
    every: dict[str, list[dict]] = {name: [] for name in planners}
    # the planners take turns, so that a shared machine's drifting load weighs on them alike;
    # a planner that failed once is not run again
    for _ in range(repeats):
        for name in planners:
            runs = every[name]
            if any("error" in r for r in runs):
                continue
            proc = subprocess.run([sys.executable, "-c", _CHILD, str(path), name, kernels],
                                  capture_output=True, text=True, check=False)
            if proc.returncode != 0:
                runs.append({"error": proc.stderr.strip().splitlines()[-1:]})
                continue
            runs.append(json.loads(proc.stdout))
    for name in planners:
        runs = every[name]
        ok = [r for r in runs if "error" not in r]
        out["runs"][name] = {
            "time_s": summary([r["time_s"] for r in ok]),
            "peak_rss_mb": max((r["peak_rss_mb"] for r in ok), default=None),
            "length_m": ok[0]["length_m"] if ok else None,
            "waypoints": ok[0]["waypoints"] if ok else None,
            "obstacles": ok[0]["obstacles"] if ok else None,
            "warm_up_s": summary([r["warm_up_s"] for r in ok]),
            "errors": [r["error"] for r in runs if "error" in r],
        }
    return out


def format_city(result: dict) -> str:
    lines = [f"City: {result['scenario']}",
             (f"{'planner':>8} | {'median s':>8} {'min':>7} {'max':>7} | {'peak MB':>7} | "
              f"{'length m':>8} | waypoints")]
    if result.get("kernels") == "python":
        lines.insert(1, "kernels: python (uncompiled)")
    for name, r in result["runs"].items():
        t = r["time_s"]
        peak = f"{r['peak_rss_mb']:.0f}" if r["peak_rss_mb"] else "-"
        length = f"{r['length_m']:.1f}" if r["length_m"] else "-"
        lines.append(f"{name:>8} | {cell(t, 'median'):>8} {cell(t, 'min'):>7} {cell(t, 'max'):>7} | "
                     f"{peak:>7} | {length:>8} | {r['waypoints']}"
                     + (f"  errors: {r['errors']}" if r["errors"] else ""))
    lines.append("peak MB: the planning process's maximum resident set (Python, numpy, shapely, "
                 "numba, the scenario and the planner); each run in a fresh process, timed after "
                 "planner.warm_up (compiled kernels loaded)")
    return "\n".join(lines)
