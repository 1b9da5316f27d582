"""Benchmarks: the paper's Table 2 protocol, and a real city.

Table 2 of the paper: random scenarios of 50, 75, ..., 200 obstacles, ten of each, planned with the
2D and the 3D algorithm; min, max and average seconds (Matlab on a 2.4 GHz Core 2 Duo). Here each
scenario is :func:`planner.generate.random_scenario` (kind "paper" by default) and each time is the
wall time of one :func:`planner.plan` call (inflation, planning and the independent verification),
after :func:`planner.warm_up` has compiled or loaded the compiled kernels.

Pure computation apart from :func:`city`, which runs each planner in a child process so that its
peak memory (the child's maximum resident set) is measured alone.
"""

from __future__ import annotations

import json
import os
import platform
import statistics
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from .api import plan, warm_up
from .config import PlannerConfig
from .errors import PlanningError
from .generate import random_scenario

__all__ = ["PAPER_TABLE2", "city", "format_city", "format_machine", "format_table2", "machine_info",
           "reference_loop_ms", "table2"]

#: The paper's Table 2: obstacles -> ((2D min, max, ave), (3D min, max, ave)) in seconds.
PAPER_TABLE2: dict[int, tuple[tuple[float, float, float], tuple[float, float, float]]] = {
    50: ((0.01, 0.25, 0.13), (0.65, 1.84, 1.27)),
    75: ((0.02, 0.20, 0.15), (1.03, 6.93, 2.63)),
    100: ((0.04, 0.28, 0.21), (1.97, 8.14, 4.08)),
    125: ((0.06, 0.39, 0.27), (2.59, 17.54, 8.77)),
    150: ((0.08, 0.43, 0.35), (5.18, 22.16, 11.63)),
    175: ((0.15, 0.83, 0.50), (6.82, 35.79, 21.13)),
    200: ((0.19, 0.98, 0.62), (7.16, 48.77, 26.42)),
}


def reference_loop_ms(repeats: int = 5) -> float:
    """Median milliseconds of a fixed pure-Python loop (a million additions): how fast this
    machine runs Python at the moment, so that figures from different machines, or from the same
    shared machine on different days, can be compared (most of a plan's time is Python)."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        x = 0
        for i in range(1_000_000):
            x += i
        times.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(times)


def machine_info() -> dict:
    """What the figures were measured on, and how fast it ran Python (reference_loop_ms)."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version(),
            "platform": platform.platform(), "reference_loop_ms": reference_loop_ms()}


def format_machine(info: dict) -> str:
    return (f"machine: {info['cpu']}, {info['cores']} cores, Python {info['python']}; "
            f"reference loop (a million Python additions) {info['reference_loop_ms']:.0f} ms, "
            f"median of 5 (a slower machine gives more)")


def _summary(values: Sequence[float]) -> dict:
    if not values:
        return {"n": 0}
    return {"n": len(values), "min": min(values), "max": max(values),
            "mean": statistics.fmean(values), "median": statistics.median(values)}


def table2(*, sizes: Sequence[int] = (50, 75, 100, 125, 150, 175, 200), runs: int = 10,
           seed: int = 0, kind: str = "paper",
           planners: Sequence[str] = ("blovl2d", "blovl3d")) -> dict:
    """Run the Table 2 protocol. Returns per size and planner the time and length summaries and
    the failures (NoPathError messages), plus the paper's figures."""
    warm_s = warm_up()
    rows = []
    for n in sizes:
        row: dict = {"obstacles": n, "paper": PAPER_TABLE2.get(n)}
        for name in planners:
            times, lengths, failures, waypoints = [], [], [], []
            for k in range(runs):
                s = random_scenario(n, seed=seed + k, kind=kind)
                t0 = time.perf_counter()
                try:
                    p = plan(s, PlannerConfig(planner=name))
                except PlanningError as exc:
                    failures.append(f"seed {seed + k}: {exc}")
                    continue
                times.append(time.perf_counter() - t0)
                lengths.append(p.length_m)
                waypoints.append(len(p.waypoints))
            row[name] = {"time_s": _summary(times), "length_m": _summary(lengths),
                         "waypoints": _summary(waypoints), "failures": failures}
        rows.append(row)
    return {"protocol": f"{runs} random '{kind}' scenarios per size, seeds {seed}..{seed + runs - 1}",
            "warm_up_s": warm_s, "rows": rows}


def _f(d: dict, key: str, fmt: str = "{:.3f}") -> str:
    return fmt.format(d[key]) if d.get("n") else "-"


def format_table2(result: dict) -> str:
    """Table 2 beside the paper's figures (seconds), with path lengths."""
    head = (f"{'N':>4} | {'2D min':>7} {'max':>6} {'ave':>6} {'med':>6} | "
            f"{'3D min':>7} {'max':>6} {'ave':>6} {'med':>6} | {'paper 2D ave':>12} "
            f"{'3D ave':>7} | {'len 2D':>7} {'len 3D':>7} | fail")
    lines = [f"Table 2 protocol: {result['protocol']}; seconds per plan (wall time)", head,
             "-" * len(head)]
    for row in result["rows"]:
        d2 = row.get("blovl2d", {})
        d3 = row.get("blovl3d", {})
        t2, t3 = d2.get("time_s", {}), d3.get("time_s", {})
        paper = row.get("paper")
        p2 = f"{paper[0][2]:.2f}" if paper else "-"
        p3 = f"{paper[1][2]:.2f}" if paper else "-"
        fails = len(d2.get("failures", [])) + len(d3.get("failures", []))
        lines.append(
            f"{row['obstacles']:>4} | {_f(t2, 'min'):>7} {_f(t2, 'max'):>6} {_f(t2, 'mean'):>6} "
            f"{_f(t2, 'median'):>6} | {_f(t3, 'min'):>7} {_f(t3, 'max'):>6} {_f(t3, 'mean'):>6} "
            f"{_f(t3, 'median'):>6} | {p2:>12} {p3:>7} | "
            f"{_f(d2.get('length_m', {}), 'mean', '{:.1f}'):>7} "
            f"{_f(d3.get('length_m', {}), 'mean', '{:.1f}'):>7} | {fails}")
    lines.append("paper: Matlab, Intel Core 2 Duo 2.4 GHz, 2 GB (min/max in its Table 2)")
    if "warm_up_s" in result:
        lines.append(f"before timing: {result['warm_up_s']:.2f} s to compile or load the "
                     f"compiled kernels (planner.warm_up)")
    return "\n".join(lines)


_CHILD = r"""
import json, resource, sys, time
import planner
s = planner.load_scenario(sys.argv[1])
warm = planner.warm_up()
t0 = time.perf_counter()
p = planner.plan(s, planner.PlannerConfig(planner=sys.argv[2]))
dt = time.perf_counter() - t0
print(json.dumps({"time_s": dt, "length_m": p.length_m, "waypoints": len(p.waypoints),
                  "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
                  "obstacles": len(s.obstacles), "warm_up_s": warm}))
"""


def city(path: str | os.PathLike, *, planners: Sequence[str] = ("blovl2d", "blovl3d"),
         repeats: int = 3) -> dict:
    """Plan a city scenario with each planner, each run in a fresh child process; the median time
    and the largest peak resident memory of the runs."""
    out: dict = {"scenario": str(path), "runs": {}}
    for name in planners:
        runs = []
        for _ in range(repeats):
            proc = subprocess.run([sys.executable, "-c", _CHILD, str(path), name],
                                  capture_output=True, text=True, check=False)
            if proc.returncode != 0:
                runs.append({"error": proc.stderr.strip().splitlines()[-1:]})
                break
            runs.append(json.loads(proc.stdout))
        ok = [r for r in runs if "error" not in r]
        out["runs"][name] = {
            "time_s": _summary([r["time_s"] for r in ok]),
            "peak_rss_mb": max((r["peak_rss_mb"] for r in ok), default=None),
            "length_m": ok[0]["length_m"] if ok else None,
            "waypoints": ok[0]["waypoints"] if ok else None,
            "obstacles": ok[0]["obstacles"] if ok else None,
            "warm_up_s": _summary([r["warm_up_s"] for r in ok]),
            "errors": [r["error"] for r in runs if "error" in r],
        }
    return out


def format_city(result: dict) -> str:
    lines = [f"City: {result['scenario']}",
             (f"{'planner':>8} | {'median s':>8} {'min':>7} {'max':>7} | {'peak MB':>7} | "
              f"{'length m':>8} | waypoints")]
    for name, r in result["runs"].items():
        t = r["time_s"]
        peak = f"{r['peak_rss_mb']:.0f}" if r["peak_rss_mb"] else "-"
        length = f"{r['length_m']:.1f}" if r["length_m"] else "-"
        lines.append(f"{name:>8} | {_f(t, 'median'):>8} {_f(t, 'min'):>7} {_f(t, 'max'):>7} | "
                     f"{peak:>7} | {length:>8} | {r['waypoints']}"
                     + (f"  errors: {r['errors']}" if r["errors"] else ""))
    lines.append("peak MB: the planning process's maximum resident set (Python, numpy, shapely, "
                 "numba, the scenario and the planner); each run in a fresh process, timed after "
                 "planner.warm_up (compiled kernels loaded)")
    return "\n".join(lines)
