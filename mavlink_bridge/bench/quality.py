"""Path quality: how much longer each planner's path is than a near-optimal reference.

For every cell (kind, obstacles, clearance, ceiling) a few random scenarios
(:func:`planner.generate.random_scenario`, seeds ``seed0``, ``seed0 + 1``, ...) are planned by
each planner; every path is verified (:func:`planner.plan` does). The reference
(:func:`mavlink_bridge.bench.reference.reference_path`) is a visibility graph over Steiner points
on the obstacles' edges, searched within the ellipsoid that the shortest planner path bounds and
pulled taut: its own error shows in the refinement (the same scenario at half the spacing), run
on a sample of the scenarios (``refine="sample"``: the first scenario of each kind and size) or
on all (``refine="all"``). A length ratio is the planner's length over the reference's: 1 is
optimal; a ratio below 1 means the planner beat the reference (the reference's error), and the
result says so (``beats_reference``).

Ceilings: ``None`` is the kind's own max_alt (300 m; 200 m with every top above it for
walls2d); a number is a max_alt below many tops, so that a path must go around where it would
go over, with the target lowered to ``CEILING_TARGET_BELOW_M`` under it (the paper's target is
at 150 m). walls2d sets its own ceiling, so it has only ``None``.

Peers (:mod:`mavlink_bridge.bench.peers`, where installed): OMPL's BIT* and RRT* at each budget
of ``peer_budgets_s`` (the ratio of the path after OMPL's simplifySolution; the raw one is in the
JSON too), and extremitypathfinder where the problem is 2D.
"""

from __future__ import annotations

import math
import os
import statistics
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from planner import PlannerConfig, PlanningError, load_scenario, plan, warm_up
from planner.api import kernels_backend
from planner.config import PLANNERS
from planner.generate import KINDS, PAPER_TARGET, random_scenario
from planner.sections import inflate

from . import peers as peer_mod
from .reference import reference_path, segment_test, taut_backend

__all__ = ["CEILING_M", "CEILING_TARGET_BELOW_M", "DEFAULT_SCENARIOS", "QUALITY_PLANNERS",
           "QUICK_SCENARIOS", "format_quality", "quality"]

#: The planners compared, when present in planner.config.PLANNERS.
QUALITY_PLANNERS: tuple[str, ...] = ("taut3d", "blovl3d", "blovl2d", "vg2d")

#: The ceiling variant's max_alt (metres): below 45 % of the paper kind's tops (10..200 m).
CEILING_M = 120.0

#: Under a ceiling the target is lowered to this far below it (the paper's is at 150 m).
CEILING_TARGET_BELOW_M = 20.0

#: Scenarios per cell: by default (about 15 minutes on a quiet 2-core machine with the peers)
#: and with ``--quick`` (about 7).
DEFAULT_SCENARIOS = 4
QUICK_SCENARIOS = 2

#: A ratio below 1 by more than this is a planner beating the reference.
_BEAT_TOL = 1e-9


def _cells(kinds: Sequence[str], sizes: Sequence[int], clearances: Sequence[float],
           ceilings: Sequence[float | None]) -> list[tuple[str, int, float, float | None]]:
    out = []
    for kind in kinds:
        for n in sizes:
            for c in clearances:
                for ceiling in ((None,) if kind == "walls2d" else ceilings):
                    out.append((kind, int(n), float(c), ceiling))
    return out


def _scenario(kind: str, n: int, clearance: float, ceiling: float | None, seed: int):
    name = f"{kind}-{n}-clr{clearance:g}-seed{seed}"
    if ceiling is None:
        return random_scenario(n, seed=seed, kind=kind, clearance=clearance, name=name)
    target = (PAPER_TARGET[0], PAPER_TARGET[1],
              min(PAPER_TARGET[2], ceiling - CEILING_TARGET_BELOW_M))
    return random_scenario(n, seed=seed, kind=kind, clearance=clearance, max_alt=ceiling,
                           target=target, name=f"{name}-ceiling{ceiling:g}")


def _city_label(path: str | os.PathLike) -> str:
    """A city's kind in the table: its file's name, or its folder's where the file is called
    scenario.json."""
    p = Path(path)
    return p.parent.name if p.stem == "scenario" and p.parent.name else p.stem


def _city_scenario(city, label: str, clearance: float, ceiling: float | None):
    """A real city's scenario with the cell's clearance and ceiling (the target lowered under
    the ceiling as for the random kinds)."""
    name = f"{label}-clr{clearance:g}"
    if ceiling is None:
        return city.replace(clearance=clearance, name=name)
    t = city.target
    return city.replace(clearance=clearance, max_alt=ceiling, name=f"{name}-ceiling{ceiling:g}",
                        target=(t[0], t[1], min(float(t[2]), ceiling - CEILING_TARGET_BELOW_M)))


def _plan_one(scenario, name: str, kernels: str) -> dict:
    t0 = time.perf_counter()
    try:
        p = plan(scenario, PlannerConfig(planner=name, kernels=kernels))
    except PlanningError as exc:
        return {"ok": False, "error": f"{type(exc).__name__}: {exc}",
                "time_s": time.perf_counter() - t0}
    return {"ok": True, "length_m": p.length_m, "time_s": time.perf_counter() - t0,
            "waypoints": len(p.waypoints),
            "min_obstacle_distance_m": _finite(p.stats.min_obstacle_distance_m)}


def _finite(x: float) -> float | None:
    """JSON has no infinity: None where nothing was within the measured range."""
    return float(x) if x is not None and math.isfinite(x) else None


def _peer_runs(scenario, kernels: str, budgets: Sequence[float], seed: int,
               have: dict[str, bool], vg2d: dict | None) -> dict:
    out: dict = {}
    prisms = inflate(scenario.obstacles, scenario.clearance + PlannerConfig().margin_m)
    if have.get("ompl"):
        free = segment_test(prisms, kernels=kernels, scenario=scenario)
        for name in peer_mod.OMPL_PLANNERS:
            for b in budgets:
                try:
                    r = peer_mod.ompl_path(scenario, prisms, free, planner=name, budget_s=b,
                                           seed=seed)
                except Exception as exc:  # noqa: BLE001 - a peer's crash is its result
                    r = {"solved": False, "time_s": 0.0, "crashed": f"{type(exc).__name__}: "
                                                                   f"{exc}"}
                r.pop("waypoints", None)
                r["min_obstacle_distance_m"] = _finite(r.get("min_obstacle_distance_m"))
                ok = r.get("solved") and r.get("simplified_verified")
                r.update({"ok": bool(ok), "length_m": r.get("simplified_length_m"),
                          "raw_length_m": r.get("length_m")})
                if not r.get("solved"):
                    r["error"] = r.pop("crashed", f"no solution within {b:g} s")
                out[f"{name} {b:g}s"] = r
    if have.get("extremitypathfinder") and peer_mod.is_2d(scenario, prisms):
        try:
            r = peer_mod.extremity_path(scenario, prisms)
        except Exception as exc:  # noqa: BLE001 - a peer's crash is its result
            r = {"solved": False, "error": f"{type(exc).__name__}: {exc}", "time_s": 0.0}
        r.pop("waypoints", None)
        r["ok"] = bool(r.get("solved") and r.get("verified"))
        if vg2d and vg2d.get("ok") and r["ok"]:
            r["minus_vg2d_m"] = r["length_m"] - vg2d["length_m"]
        out["extremitypathfinder"] = r
    return out


def _ratios(runs: dict, ref_len: float | None) -> list[str]:
    """Adds ``ratio`` (and ``beats_reference``) to each successful run; the names that beat."""
    beat = []
    for name, r in runs.items():
        if ref_len and r.get("ok") and r.get("length_m") is not None:
            r["ratio"] = r["length_m"] / ref_len
            r["beats_reference"] = bool(r["ratio"] < 1.0 - _BEAT_TOL)
            if r["beats_reference"]:
                beat.append(name)
    return beat


def quality(*, kinds: Sequence[str] | None = None, sizes: Sequence[int] = (100, 200),
            clearances: Sequence[float] = (0.0, 5.0),
            ceilings: Sequence[float | None] = (None, CEILING_M),
            scenarios_per_cell: int = DEFAULT_SCENARIOS,
            planners: Sequence[str] = QUALITY_PLANNERS,
            peers: bool | None = None, peer_budgets_s: Sequence[float] = (0.1, 1.0),
            spacing_m: float = 5.0, refine: str = "sample", seed0: int = 0,
            kernels: str = "auto", progress: Callable[[str], object] | None = None,
            cities: Sequence[str | os.PathLike] = ()) -> dict:
    """Run the quality benchmark; returns the JSON-ready result (see :func:`format_quality`).

    Parameters
    ----------
    kinds : scenario kinds (default every kind of ``planner.generate.KINDS``).
    sizes, clearances, ceilings : the cells' obstacle counts, clearances (metres) and ceilings
        (max_alt in metres; None: the kind's own).
    scenarios_per_cell : random scenarios per cell, seeds ``seed0``, ``seed0 + 1``, ...
    planners : planner names; one that ``planner.config.PLANNERS`` lacks is skipped and listed
        in ``skipped_planners``.
    peers : run the installed peers (None: whatever is installed; False: none).
    peer_budgets_s : OMPL's time budgets, seconds.
    spacing_m : the reference's Steiner point spacing, metres.
    refine : "sample" (the reference again at half the spacing for the first scenario of each
        kind and size), "all" or "none".
    progress : called with a line per scenario.
    cities : scenario files of real cities: each is a kind of its own (named after its file, or
        its folder for a scenario.json), one scenario per clearance and ceiling, its own start
        and target (under a ceiling the target is lowered as for the random kinds).

    Result keys: ``protocol``, ``spacing_m``, ``kernels``, ``taut_backend``, ``warm_up_s``,
    ``planners``, ``skipped_planners``, ``peers`` (installed, enabled, budgets, what the length
    is), ``scenarios`` (per scenario: cell, seed, name, ``reference`` (length_m, points,
    time_s, ... or error), ``runs`` (per planner and peer: ok, length_m, ratio,
    beats_reference, time_s, min_obstacle_distance_m, error), ``refinement``), ``cells`` (per
    cell and run name: n, failures, median_ratio, worst_ratio, median_time_s,
    min_closest_m), ``summary`` (per run name over all scenarios), ``taut3d_vs_bitstar``,
    ``beat_reference`` (every run that beat the reference), ``refinement`` (the sample),
    ``time_s``.
    """
    t_start = time.perf_counter()
    if refine not in ("sample", "all", "none"):
        raise ValueError(f"refine: expected 'sample', 'all' or 'none', got {refine!r}")
    kinds = tuple(KINDS if kinds is None else kinds)
    for k in kinds:
        if k not in KINDS:
            raise ValueError(f"kind {k!r}: not one of planner.generate.KINDS {KINDS}")
    skipped = [p for p in planners if p not in PLANNERS]
    run_planners = [p for p in planners if p in PLANNERS]
    have = peer_mod.available()
    use_peers = any(have.values()) if peers is None else bool(peers)
    have = {k: v and use_peers for k, v in have.items()}
    real = [(_city_label(path), load_scenario(path)) for path in cities]
    warm_s = warm_up(kernels=kernels)
    cells = _cells(kinds, sizes, clearances, ceilings)
    # (kind, obstacles, clearance, ceiling, seed, scenario): the random ones, then the cities
    jobs = [(kind, n, clearance, ceiling, seed0 + j, None)
            for kind, n, clearance, ceiling in cells for j in range(scenarios_per_cell)]
    jobs += [(label, len(city.obstacles), float(c), ceiling, None, city)
             for label, city in real for c in clearances for ceiling in ceilings]
    rows = []
    refined: set[tuple[str, int]] = set()
    total = len(jobs)
    for kind, n, clearance, ceiling, seed, city in jobs:
        s = (_scenario(kind, n, clearance, ceiling, seed) if city is None else
             _city_scenario(city, kind, clearance, ceiling))
        runs = {name: _plan_one(s, name, kernels) for name in run_planners}
        lengths = [r["length_m"] for r in runs.values() if r["ok"]]
        row: dict = {"kind": kind, "obstacles": n, "clearance_m": clearance,
                     "ceiling_m": ceiling, "max_alt_m": s.max_alt, "seed": seed,
                     "name": s.name, "runs": runs}
        ref_len = None
        if lengths:
            upper = min(lengths)
            try:
                ref = reference_path(s, upper_bound_m=upper, spacing_m=spacing_m,
                                     kernels=kernels)
            except PlanningError as exc:
                row["reference"] = {"error": f"{type(exc).__name__}: {exc}"}
            else:
                ref_len = ref.length_m
                d = ref.to_dict()
                d.pop("waypoints")
                row["reference"] = d
                if refine == "all" or (refine == "sample" and (kind, n) not in refined):
                    refined.add((kind, n))
                    fine = reference_path(s, upper_bound_m=upper, spacing_m=spacing_m / 2,
                                          kernels=kernels)
                    row["refinement"] = {
                        "spacings_m": [spacing_m, spacing_m / 2],
                        "lengths_m": [ref.length_m, fine.length_m],
                        "points": [ref.points, fine.points],
                        "time_s": [ref.time_s, fine.time_s],
                        "change": (ref.length_m - fine.length_m) / fine.length_m}
        else:
            row["reference"] = {"error": "no planner found a path to bound the search"}
        if use_peers:
            runs.update(_peer_runs(s, kernels, peer_budgets_s, seed or 0, have,
                                   runs.get("vg2d")))
        row["beats_reference"] = _ratios(runs, ref_len)
        rows.append(row)
        if progress is not None:
            progress(_progress_line(len(rows), total, row))
    return {
        "protocol": (f"{scenarios_per_cell} random scenario(s) per cell (kind, obstacles, "
                     f"clearance, ceiling), seeds {seed0}..{seed0 + scenarios_per_cell - 1}; "
                     f"ratio = length / reference length"),
        "spacing_m": spacing_m, "refine": refine, "kernels": kernels_backend(kernels),
        "taut_backend": taut_backend(), "warm_up_s": warm_s, "planners": run_planners,
        "skipped_planners": skipped,
        "peers": {"installed": peer_mod.available(), "enabled": use_peers,
                  "budgets_s": list(peer_budgets_s),
                  "length": "OMPL: after OMPL's own simplifySolution (at most 1 s, not counted "
                            "in time_s); raw_length_m: before"},
        "kinds": list(kinds), "cities": [str(path) for path in cities],
        "sizes": [int(n) for n in sizes],
        "clearances_m": [float(c) for c in clearances], "ceilings_m": list(ceilings),
        "scenarios": rows, "cells": _cell_table(rows), "summary": _summary(rows),
        "taut3d_vs_bitstar": _taut_vs_bitstar(rows, max(peer_budgets_s, default=1.0)),
        "beat_reference": [{"scenario": r["name"], "run": name,
                            "ratio": r["runs"][name]["ratio"]}
                           for r in rows for name in r["beats_reference"]],
        "refinement": [{"scenario": r["name"], **r["refinement"]} for r in rows
                       if "refinement" in r],
        "time_s": time.perf_counter() - t_start,
    }


def _progress_line(i: int, n: int, row: dict) -> str:
    ref = row["reference"]
    head = f"[{i}/{n}] {row['name']}: reference "
    head += f"{ref['length_m']:.1f} m ({ref['time_s']:.1f} s)" if "length_m" in ref else "failed"
    parts = [f"{k} {r['ratio']:.4f}" for k, r in row["runs"].items() if "ratio" in r]
    return head + "; " + ", ".join(parts)


def _stats(runs: list[dict]) -> dict:
    ok = [r for r in runs if r.get("ok") and "ratio" in r]
    out: dict = {"n": len(runs), "ok": len(ok), "failures": len(runs) - len(ok)}
    if ok:
        ratios = [r["ratio"] for r in ok]
        out.update({"median_ratio": statistics.median(ratios), "worst_ratio": max(ratios),
                    "median_time_s": statistics.median(r["time_s"] for r in ok),
                    "beats_reference": sum(bool(r.get("beats_reference")) for r in ok)})
        closest = [r["min_obstacle_distance_m"] for r in ok
                   if r.get("min_obstacle_distance_m") is not None]
        out["min_closest_m"] = min(closest) if closest else None
    return out


def _run_names(rows: list[dict]) -> list[str]:
    names: list[str] = []
    for r in rows:
        for k in r["runs"]:
            if k not in names:
                names.append(k)
    return names


def _cell_table(rows: list[dict]) -> list[dict]:
    out = []
    keys: list[tuple] = []
    for r in rows:
        key = (r["kind"], r["obstacles"], r["clearance_m"], r["ceiling_m"])
        if key not in keys:
            keys.append(key)
    for key in keys:
        mine = [r for r in rows if (r["kind"], r["obstacles"], r["clearance_m"],
                                    r["ceiling_m"]) == key]
        out.append({"kind": key[0], "obstacles": key[1], "clearance_m": key[2],
                    "ceiling_m": key[3], "max_alt_m": mine[0]["max_alt_m"],
                    "runs": {name: _stats([r["runs"][name] for r in mine if name in r["runs"]])
                             for name in _run_names(mine)}})
    return out


def _summary(rows: list[dict]) -> dict:
    return {name: _stats([r["runs"][name] for r in rows if name in r["runs"]])
            for name in _run_names(rows)}


def _taut_vs_bitstar(rows: list[dict], budget_s: float) -> dict | None:
    """In how many scenarios taut3d's path is shorter than BIT*'s at ``budget_s`` (a BIT* that
    found no path counts as longer), among those where taut3d found one."""
    key = f"BITstar {budget_s:g}s"
    both = [r for r in rows if "taut3d" in r["runs"] and key in r["runs"]
            and r["runs"]["taut3d"].get("ok")]
    if not both:
        return None
    shorter = 0
    for r in both:
        b = r["runs"][key]
        if not b.get("ok") or b["length_m"] > r["runs"]["taut3d"]["length_m"]:
            shorter += 1
    return {"peer": key, "scenarios": len(both), "taut3d_shorter": shorter,
            "fraction": shorter / len(both)}


def _fmt(x: float | None, spec: str) -> str:
    return "-" if x is None else format(x, spec)


def format_quality(result: dict) -> str:
    """The table (per cell and planner: median and worst length ratio to the reference, median
    time, closest approach, failures), a summary line per planner, the refinement sample and
    any run that beat the reference."""
    lines = [f"Path quality: {result['protocol']}",
             (f"reference: Steiner points every {result['spacing_m']:g} m on the inflated "
              f"obstacles' edges, A* in the ellipsoid of the shortest planner path, pulled "
              f"taut ({result['taut_backend']}), verified")]
    if result["skipped_planners"]:
        lines.append("skipped (not in planner.config.PLANNERS): "
                     + ", ".join(result["skipped_planners"]))
    pe = result["peers"]
    if not pe["enabled"]:
        inst = [k for k, v in pe["installed"].items() if v]
        lines.append("peers: off" + (f" (installed: {', '.join(inst)})" if inst else
                                     " (none installed: pip install blovl[peers])"))
    else:
        lines.append(f"peers: {', '.join(k for k, v in pe['installed'].items() if v)}; "
                     f"OMPL lengths after its simplifySolution, time = the solve's budget")
    wide = max([9] + [len(c["kind"]) for c in result["cells"]])
    head = (f"{'kind':<{wide}} {'n':>4} {'clr':>4} {'max_alt':>7} | {'planner':<20} "
            f"{'median':>7} {'worst':>7} {'med s':>7} {'closest m':>9} {'fail':>4}")
    lines += [head, "-" * len(head)]
    for c in result["cells"]:
        # (a city's own scenario may have no ceiling)
        top = "none" if c["max_alt_m"] is None else f"{c['max_alt_m']:g}"
        cell = f"{c['kind']:<{wide}} {c['obstacles']:>4} {c['clearance_m']:>4g} {top:>7}"
        for name, st in c["runs"].items():
            lines.append(
                f"{cell} | {name:<20} {_fmt(st.get('median_ratio'), '.4f'):>7} "
                f"{_fmt(st.get('worst_ratio'), '.4f'):>7} "
                f"{_fmt(st.get('median_time_s'), '.3f'):>7} "
                f"{_fmt(st.get('min_closest_m'), '.2f'):>9} {st['failures']:>4}")
            cell = " " * len(cell)
    lines.append("")
    lines.append("over all scenarios (length / reference):")
    for name, st in result["summary"].items():
        lines.append(
            f"  {name:<20} median {_fmt(st.get('median_ratio'), '.4f')}, worst "
            f"{_fmt(st.get('worst_ratio'), '.4f')}, {st['ok']}/{st['n']} planned"
            + (f", beat the reference {st['beats_reference']}x" if st.get("beats_reference")
               else ""))
    tb = result.get("taut3d_vs_bitstar")
    if tb:
        lines.append(f"  taut3d shorter than {tb['peer']} in {tb['taut3d_shorter']}/"
                     f"{tb['scenarios']} scenarios ({100 * tb['fraction']:.0f} %; a BIT* "
                     f"without a path counts as longer)")
    if result["refinement"]:
        lines.append("reference refinement (length at spacing s vs s/2):")
        for r in result["refinement"]:
            lines.append(f"  {r['scenario']:<34} {r['lengths_m'][0]:.3f} m at "
                         f"{r['spacings_m'][0]:g} m, {r['lengths_m'][1]:.3f} m at "
                         f"{r['spacings_m'][1]:g} m: change {100 * r['change']:+.4f} %")
    if result["beat_reference"]:
        lines.append("beat the reference (the reference's own error):")
        for b in result["beat_reference"]:
            lines.append(f"  {b['scenario']} {b['run']}: ratio {b['ratio']:.6f}")
    failed = [r["name"] for r in result["scenarios"] if "error" in r["reference"]]
    if failed:
        lines.append(f"no reference for: {', '.join(failed)}")
    lines.append("med s: wall time of planner.plan (inflation, planning, verification); OMPL: "
                 "its solve; closest m: the path's closest approach to an obstacle (- : none "
                 "within the clearance + 1 m)")
    lines.append(f"{result['time_s']:.0f} s in all; warm-up {result['warm_up_s']:.1f} s")
    return "\n".join(lines)
