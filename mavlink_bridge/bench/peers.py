"""Other planners to compare with, each used only where it is installed (the extra ``peers``:
``pip install blovl[peers]``).

- OMPL (its Python bindings, 2.x): BIT* and RRT* in the box of the scenario (the obstacles'
  bounds and the endpoints plus a margin; z from min_alt to max_alt, or to the highest top plus
  50 m), minimising path length. The state validity checker and the motion validator are exact
  against the inflated prisms (the same outline the planners keep clear of): a state is valid
  outside the open interior of every prism, a motion when the batched segment test
  (:func:`mavlink_bridge.bench.reference.segment_test`: ``planner.taut.segments_free``, compiled,
  where it exists) passes its segment, so no collision can hide between two checked states.
  Each run returns the raw path and the same path simplified by OMPL's own
  ``simplifySolution`` (shortcutting and smoothing, after the budget), both verified by
  :func:`planner.verify.verify_path`. No solution within the budget is a result (``solved``
  False), not an error.
- extremitypathfinder: the exact 2D shortest path among the inflated footprints (their union,
  as it takes non-overlapping holes), lifted with the same linear altitude profile as vg2d: a
  second implementation of vg2d's problem, for scenarios where the problem is 2D (every obstacle
  reaches from below min_alt to above max_alt).
"""

from __future__ import annotations

import importlib.util
import math
import time

import numpy as np
import shapely

from planner import Scenario
from planner.errors import VerificationError
from planner.result import path_length
from planner.sections import Prisms
from planner.verify import verify_path

from .reference import SegmentTest

__all__ = ["BOX_MARGIN_M", "OMPL_PLANNERS", "available", "extremity_path", "is_2d",
           "ompl_path", "scenario_box"]

#: The OMPL planners, by the name the benchmark reports.
OMPL_PLANNERS = ("BITstar", "RRTstar")

#: The margin of the sampling box beyond the obstacles and the endpoints, metres.
BOX_MARGIN_M = 50.0

#: Above the highest top where there is no max_alt, metres.
_ABOVE_TOPS_M = 50.0

#: The longest OMPL's simplifySolution may take, seconds.
_SIMPLIFY_S = 1.0


def available() -> dict[str, bool]:
    """Which peers are installed: {"ompl": bool, "extremitypathfinder": bool}."""
    return {name: importlib.util.find_spec(name) is not None
            for name in ("ompl", "extremitypathfinder")}


def scenario_box(scenario: Scenario, prisms: Prisms) -> tuple[np.ndarray, np.ndarray]:
    """The sampling box (low (3,), high (3,)): the prisms' footprints and the endpoints plus
    ``BOX_MARGIN_M`` horizontally; from min_alt to max_alt (or the highest top plus 50 m)."""
    ends = np.stack([scenario.start, scenario.target])
    lo = ends[:, :2].min(axis=0)
    hi = ends[:, :2].max(axis=0)
    if len(prisms):
        lo = np.minimum(lo, prisms.bounds[:, :2].min(axis=0))
        hi = np.maximum(hi, prisms.bounds[:, 2:].max(axis=0))
    top = float(max(ends[:, 2].max(), prisms.top.max() if len(prisms) else 0.0))
    z_hi = scenario.max_alt if scenario.max_alt is not None else top + _ABOVE_TOPS_M
    return (np.r_[lo - BOX_MARGIN_M, scenario.min_alt],
            np.r_[hi + BOX_MARGIN_M, z_hi])


def _points_free(prisms: Prisms):
    """``ok(x, y, z) -> bool``: the point is outside the open interior of every prism."""
    if not len(prisms):
        return lambda x, y, z: True
    bx0, by0, bx1, by1 = (np.ascontiguousarray(prisms.bounds[:, k]) for k in range(4))
    base, top, polys = prisms.base, prisms.top, prisms.polygons

    def ok(x: float, y: float, z: float) -> bool:
        near = np.nonzero((bx0 < x) & (x < bx1) & (by0 < y) & (y < by1) & (base < z)
                          & (z < top))[0]
        if not len(near):
            return True
        inside = shapely.contains_xy(polys[near], x, y)
        return not bool(np.any(inside))

    return ok


def _seed_ompl(seed: int) -> None:
    from ompl import util as ou

    # OMPL takes its seed once, before its first random number generator; later calls are
    # ignored (with an error message, silenced here), so this seeds the first run of a process
    ou.setLogLevel(ou.LogLevel.LOG_NONE)
    try:
        ou.RNG.setSeed(int(seed))
    except (AttributeError, TypeError, RuntimeError):
        pass
    finally:
        ou.setLogLevel(ou.LogLevel.LOG_ERROR)


def ompl_path(scenario: Scenario, prisms: Prisms, free: SegmentTest, *, planner: str,
              budget_s: float, seed: int = 0) -> dict:
    """Plan with an OMPL planner (one of ``OMPL_PLANNERS``) for ``budget_s`` seconds.

    Returns a dict: ``solved`` (an exact solution within the budget), ``time_s`` (the solve's
    wall time), and where solved ``length_m`` and ``verified`` of the raw path,
    ``simplified_length_m``, ``simplified_verified`` and ``simplify_time_s`` of the path after
    OMPL's simplifySolution (at most ``_SIMPLIFY_S``), ``waypoints`` (the simplified path,
    rounded), ``min_obstacle_distance_m`` (of the simplified path) and ``error`` (a
    verification's message) where one fails.
    """
    from ompl import base as ob
    from ompl import geometric as og

    if planner not in OMPL_PLANNERS:
        raise ValueError(f"planner: expected one of {OMPL_PLANNERS}, got {planner!r}")
    _seed_ompl(seed)
    lo, hi = scenario_box(scenario, prisms)
    space = ob.RealVectorStateSpace(3)
    bounds = ob.RealVectorBounds(3)
    for k in range(3):
        bounds.setLow(k, float(lo[k]))
        bounds.setHigh(k, float(hi[k]))
    space.setBounds(bounds)
    ss = og.SimpleSetup(space)
    si = ss.getSpaceInformation()
    point_ok = _points_free(prisms)
    ss.setStateValidityChecker(lambda s: point_ok(s[0], s[1], s[2]))

    class Motion(ob.MotionValidator):
        """Exact: the segment between two states against every inflated prism, one batched
        (compiled) segment test per motion."""

        def checkMotion(self, s1, s2) -> bool:
            a = np.array([[s1[0], s1[1], s1[2]]])
            b = np.array([[s2[0], s2[1], s2[2]]])
            return bool(free(a, b)[0]) and point_ok(s2[0], s2[1], s2[2])

    motion = Motion(si)
    si.setMotionValidator(motion)
    start, goal = si.allocState(), si.allocState()
    start[0:3] = [float(v) for v in scenario.start]
    goal[0:3] = [float(v) for v in scenario.target]
    ss.setStartAndGoalStates(start, goal)
    ss.setOptimizationObjective(ob.PathLengthOptimizationObjective(si))
    ss.setPlanner(getattr(og, planner)(si))
    t0 = time.perf_counter()
    status = ss.solve(float(budget_s))
    elapsed = time.perf_counter() - t0
    out: dict = {"planner": planner, "budget_s": float(budget_s), "time_s": elapsed,
                 "status": status.asString(), "solved": bool(ss.haveExactSolutionPath())}
    if not out["solved"]:
        return out

    def states(path) -> np.ndarray:
        w = np.array([[path.getState(i)[k] for k in range(3)]
                      for i in range(path.getStateCount())])
        w[0], w[-1] = scenario.start, scenario.target
        return w

    raw = states(ss.getSolutionPath())
    out["length_m"] = path_length(raw)
    out["states"] = len(raw)
    out["verified"], err = _verified(scenario, raw)
    t1 = time.perf_counter()
    ss.simplifySolution(_SIMPLIFY_S)
    out["simplify_time_s"] = time.perf_counter() - t1
    simple = states(ss.getSolutionPath())
    out["simplified_length_m"] = path_length(simple)
    out["simplified_verified"], err2 = _verified(scenario, simple)
    if out["simplified_verified"]:
        out["min_obstacle_distance_m"] = verify_path(scenario, simple).min_distance_m
    out["waypoints"] = np.round(simple, 3).tolist()
    errors = [e for e in (err, err2) if e]
    if errors:
        out["error"] = "; ".join(errors)
    return out


def _verified(scenario: Scenario, w: np.ndarray) -> tuple[bool, str | None]:
    try:
        verify_path(scenario, w)
    except VerificationError as exc:
        return False, str(exc)
    return True, None


def is_2d(scenario: Scenario, prisms: Prisms) -> bool:
    """Whether the problem is 2D: there is a max_alt, and every inflated prism reaches from
    at most min_alt to above max_alt (no path can go over or under any of them)."""
    return (scenario.max_alt is not None and len(prisms) > 0
            and bool(np.all(prisms.top > scenario.max_alt))
            and bool(np.all(prisms.base <= scenario.min_alt)))


def extremity_path(scenario: Scenario, prisms: Prisms) -> dict:
    """The exact 2D shortest path among the inflated footprints by extremitypathfinder, lifted
    with vg2d's linear altitude profile. Returns ``length_m``, ``length_2d_m``, ``time_s``,
    ``verified`` (and ``error``), ``waypoints``; ``solved`` False where it finds no path."""
    from extremitypathfinder import PolygonEnvironment

    t0 = time.perf_counter()
    s2, t2 = scenario.start[:2], scenario.target[:2]
    union = shapely.union_all(prisms.polygons) if len(prisms) else shapely.Polygon()
    parts = [p for p in shapely.get_parts(union) if isinstance(p, shapely.Polygon)]
    lo, hi = scenario_box(scenario, prisms)
    boundary = [(lo[0], lo[1]), (hi[0], lo[1]), (hi[0], hi[1]), (lo[0], hi[1])]
    holes = []
    for p in parts:
        ring = np.asarray(shapely.polygons(p.exterior).exterior.coords)[:-1]
        if shapely.LinearRing(ring).is_ccw:
            ring = ring[::-1]  # holes clockwise
        holes.append([tuple(v) for v in ring])
    env = PolygonEnvironment()
    env.store(boundary, holes, validate=False)  # store() also prepares the visibility graph
    path, length = env.find_shortest_path(tuple(s2), tuple(t2), verify=False)
    elapsed = time.perf_counter() - t0
    if not path or length is None or not math.isfinite(length):
        return {"solved": False, "time_s": elapsed}
    p2 = np.array(path, dtype=float)
    seg = np.linalg.norm(np.diff(p2, axis=0), axis=1)
    s = np.r_[0.0, np.cumsum(seg)]
    frac = s / s[-1] if s[-1] > 0 else np.linspace(0.0, 1.0, len(p2))
    z = scenario.start[2] + (scenario.target[2] - scenario.start[2]) * frac
    w = np.column_stack([p2, z])
    w[0], w[-1] = scenario.start, scenario.target
    ok, err = _verified(scenario, w)
    out = {"solved": True, "time_s": elapsed, "length_2d_m": float(length),
           "length_m": path_length(w), "verified": ok,
           "waypoints": np.round(w, 3).tolist()}
    if err:
        out["error"] = err
    return out
