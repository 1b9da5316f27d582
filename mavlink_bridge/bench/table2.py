"""The paper's Table 2 protocol: random scenarios of 50, 75, ..., 200 obstacles, ten of each,
planned with the 2D and the 3D algorithm; min, max and average seconds (the paper: Matlab on a
2.4 GHz Core 2 Duo).

Here each scenario is :func:`planner.generate.random_scenario` (kind "paper" by default) and each
time is the wall time of one :func:`planner.plan` call (inflation, planning and the independent
verification), after :func:`planner.warm_up` has compiled or loaded the compiled kernels.
``kernels`` chooses the backend of the planner's geometry (``PlannerConfig.kernels``; "python"
times the uncompiled one).
"""

from __future__ import annotations

import time
from collections.abc import Sequence

from planner import PlannerConfig, PlanningError, plan, warm_up
from planner.api import kernels_backend
from planner.generate import random_scenario

from .machine import cell, summary

__all__ = ["PAPER_TABLE2", "format_table2", "table2"]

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


def table2(*, sizes: Sequence[int] = (50, 75, 100, 125, 150, 175, 200), runs: int = 10,
           seed: int = 0, kind: str = "paper",
           planners: Sequence[str] = ("blovl2d", "blovl3d", "taut3d"),
           kernels: str = "auto") -> dict:
    """Run the Table 2 protocol. Returns per size and planner the time and length summaries and
    the failures (NoPathError messages), plus the paper's figures and the kernels backend."""
    warm_s = warm_up(kernels=kernels)
    backend = kernels_backend(kernels)
    rows = []
    for n in sizes:
        row: dict = {"obstacles": n, "paper": PAPER_TABLE2.get(n)}
        got: dict[str, dict[str, list]] = {name: {"times": [], "lengths": [], "failures": [],
                                                  "waypoints": []} for name in planners}
        # the planners take turns on each scenario, so that a shared machine's load, which
        # drifts over seconds, weighs on them alike
        for k in range(runs):
            s = random_scenario(n, seed=seed + k, kind=kind)
            for name in planners:
                g = got[name]
                t0 = time.perf_counter()
                try:
                    p = plan(s, PlannerConfig(planner=name, kernels=kernels))
                except PlanningError as exc:
                    g["failures"].append(f"seed {seed + k}: {exc}")
                    continue
                g["times"].append(time.perf_counter() - t0)
                g["lengths"].append(p.length_m)
                g["waypoints"].append(len(p.waypoints))
        for name, g in got.items():
            row[name] = {"time_s": summary(g["times"]), "length_m": summary(g["lengths"]),
                         "waypoints": summary(g["waypoints"]), "failures": g["failures"]}
        rows.append(row)
    return {"protocol": f"{runs} random '{kind}' scenarios per size, seeds {seed}..{seed + runs - 1}",
            "warm_up_s": warm_s, "kernels": backend, "rows": rows}


def format_table2(result: dict) -> str:
    """Table 2 beside the paper's figures (seconds), with path lengths."""
    head = (f"{'N':>4} | {'2D min':>7} {'max':>6} {'ave':>6} {'med':>6} | "
            f"{'3D min':>7} {'max':>6} {'ave':>6} {'med':>6} | {'paper 2D ave':>12} "
            f"{'3D ave':>7} | {'len 2D':>7} {'len 3D':>7} | {'taut3d med':>10} {'len':>7} | "
            f"fail")
    lines = [f"Table 2 protocol: {result['protocol']}; seconds per plan (wall time)", head,
             "-" * len(head)]
    for row in result["rows"]:
        d2 = row.get("blovl2d", {})
        d3 = row.get("blovl3d", {})
        dt = row.get("taut3d", {})
        t2, t3 = d2.get("time_s", {}), d3.get("time_s", {})
        paper = row.get("paper")
        p2 = f"{paper[0][2]:.2f}" if paper else "-"
        p3 = f"{paper[1][2]:.2f}" if paper else "-"
        fails = sum(len(d.get("failures", [])) for d in (d2, d3, dt))
        lines.append(
            f"{row['obstacles']:>4} | {cell(t2, 'min'):>7} {cell(t2, 'max'):>6} {cell(t2, 'mean'):>6} "
            f"{cell(t2, 'median'):>6} | {cell(t3, 'min'):>7} {cell(t3, 'max'):>6} {cell(t3, 'mean'):>6} "
            f"{cell(t3, 'median'):>6} | {p2:>12} {p3:>7} | "
            f"{cell(d2.get('length_m', {}), 'mean', '{:.1f}'):>7} "
            f"{cell(d3.get('length_m', {}), 'mean', '{:.1f}'):>7} | "
            f"{cell(dt.get('time_s', {}), 'median'):>10} "
            f"{cell(dt.get('length_m', {}), 'mean', '{:.1f}'):>7} | {fails}")
    lines.append("paper: Matlab, Intel Core 2 Duo 2.4 GHz, 2 GB (min/max in its Table 2); "
                 "taut3d: the default planner (not in the paper)")
    if result.get("kernels", "compiled") != "compiled":
        lines.append(f"kernels: {result['kernels']} (uncompiled)")
    elif "warm_up_s" in result:
        lines.append(f"before timing: {result['warm_up_s']:.2f} s to compile or load the "
                     f"compiled kernels (planner.warm_up)")
    return "\n".join(lines)


