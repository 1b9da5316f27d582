"""The planners: the paper's 2D BLOVL, BLOVL3D (Algorithm 3), and an exact 2D baseline.

- ``blovl2d``: the paper's 2D planner. Horizontal: every obstacle is a wall of unlimited height,
  the path is BLOVL among the inflated footprints, and the altitude changes linearly with the
  distance flown from the start's to the target's.
- ``blovl3d``: Algorithm 3. From the current point, BasePlane towards the target; in the plane
  rotated about the base line by each angle of the angle vector, BLOVL among the cross-sections;
  keep the shortest of those paths, advance to its second waypoint, repeat until at the target.
- ``vg2d``: the exact shortest path of the 2D problem (the visibility graph among all
  footprints), with the same altitude profile as blovl2d: a baseline to compare BLOVL with.
- ``taut3d`` (the default): the exact shortest path of each rotated plane through start and
  target, paths at a few flight levels (the exact 2D path among the obstacles that reach the
  level, joined to start and target in vertical planes: over the lower obstacles, round the
  taller ones) and raised paths, the shortest few pulled taut in 3D (:mod:`planner.taut`: every
  bend slides along the obstacle edge it wraps, round corners, and bends no longer needed are
  dropped); the shortest of them within the climb limits, spliced with the vertical planes from
  its bends to the higher endpoint and pulled taut again where that is shorter (BLOVL3D runs
  only where no plane through start and target has a path). The only planner that honours
  ``max_climb_deg`` / ``max_descent_deg`` (for the others a path that breaks them is no path).

Each returns (waypoints (N, 3), stats). Every leg they produce avoids the inflated obstacles by
construction; :func:`planner.plan` still verifies the whole path independently. Each takes the
plan's :class:`planner.progress.Budget` and ticks it in its loops (the time cap and the progress
reports); a cap reached is a :class:`planner.PlanningLimitError` that names it. The 2D geometry
runs on the kernels backend ``config.kernels`` (:func:`planner._kernels.load`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np
import shapely

from ._kernels import Kernels
from ._kernels import load as load_kernels
from .config import PlannerConfig
from .errors import NoPathError, PlanningLimitError
from .frames import PlaneFrame, base_plane, ground_frame, rotate3d
from .progress import Budget
from .result import path_length
from .scenario import Scenario
from .sections import Prisms, cross_sections
from .taut import pull_taut, segments_free, slopes_ok
from .visibility import PlaneWorld, Pruned

__all__ = ["plan_blovl2d", "plan_blovl3d", "plan_taut3d", "plan_vg2d"]


def _linear_altitude(path2: np.ndarray, z0: float, z1: float) -> np.ndarray:
    seg = np.linalg.norm(np.diff(path2, axis=0), axis=1)
    s = np.r_[0.0, np.cumsum(seg)]
    total = s[-1]
    frac = s / total if total > 0 else np.linspace(0.0, 1.0, len(path2))
    return z0 + (z1 - z0) * frac


def _walls_world(scenario: Scenario, prisms: Prisms, config: PlannerConfig,
                 kernels: Kernels) -> PlaneWorld:
    """Every obstacle that reaches the altitudes the path flies through is a wall.

    The 2D path's altitude changes linearly from the start's to the target's, so an obstacle
    wholly below the lower of the two or wholly above the higher can never be hit: it is left out.
    """
    start, target = scenario.start[:2], scenario.target[:2]
    z_lo = min(float(scenario.start[2]), float(scenario.target[2]))
    z_hi = max(float(scenario.start[2]), float(scenario.target[2]))
    keep = np.nonzero((prisms.top > z_lo) & (prisms.base < z_hi))[0]
    if len(keep) < len(prisms):
        prisms = Prisms.from_rings([prisms.ids[i] for i in keep], [prisms.rings[i] for i in keep],
                                   prisms.base[keep], prisms.top[keep])
    if len(prisms):
        pts = shapely.points(np.stack([start, target]))
        for label, p in (("start", pts[0]), ("target", pts[1])):
            inside = np.nonzero(shapely.contains(prisms.polygons, p))[0]
            if len(inside):
                raise NoPathError(
                    f"{config.planner} treats every obstacle as a wall, and the {label} lies "
                    f"over obstacle {prisms.ids[inside[0]]} (inflated footprint); use blovl3d")
    return PlaneWorld(prisms.polygons, extension=config.extension, kernels=kernels)


def _two_d(scenario: Scenario, prisms: Prisms, config: PlannerConfig, exact: bool,
           budget: Budget) -> tuple[np.ndarray, dict]:
    world = _walls_world(scenario, prisms, config, load_kernels(config.kernels))
    s2, t2 = scenario.start[:2].copy(), scenario.target[:2].copy()
    total = float(np.hypot(*(t2 - s2)))
    budget.tick(0, remaining_m=total)
    if exact:
        path2 = world.exact(s2, t2, tick=lambda: budget.tick(0))
    else:
        def tick(k: int, left: float) -> None:
            budget.tick(k, remaining_m=left)

        try:
            path2 = world.blovl(s2, t2, max_iterations=config.max_iterations,
                                max_core_calls=config.max_core_calls, tick=tick)
        except PlanningLimitError as exc:
            if exc.limit == "max_time_s":
                raise
            raise PlanningLimitError(
                f"{config.planner} stopped at its iteration cap {exc.limit}={exc.value} without "
                f"reaching the target ({exc}); raise {exc.limit}", limit=exc.limit,
                value=exc.value, remaining_m=exc.remaining_m) from None
    if len(path2) == 1:  # straight up or down (or nowhere): one leg
        path2 = np.stack([s2, t2])
    z = _linear_altitude(path2, float(scenario.start[2]), float(scenario.target[2]))
    w = np.column_stack([path2, z])
    w[0] = scenario.start
    w[-1] = scenario.target
    frame = ground_frame()
    stats = {"iterations": len(path2) - 1, "planes_tried": 1, "core_calls": world.core_calls,
             "planes": [_plane_stats(frame, path2, 0.0)]}
    return w, stats


def plan_blovl2d(scenario: Scenario, prisms: Prisms, config: PlannerConfig,
                 budget: Budget | None = None) -> tuple[np.ndarray, dict]:
    """The paper's 2D BLOVL with obstacles as walls and a linear altitude profile."""
    return _two_d(scenario, prisms, config, False, budget or Budget(config.planner))


def plan_vg2d(scenario: Scenario, prisms: Prisms, config: PlannerConfig,
              budget: Budget | None = None) -> tuple[np.ndarray, dict]:
    """The exact 2D shortest path among all footprints (walls), linear altitude profile."""
    return _two_d(scenario, prisms, config, True, budget or Budget(config.planner))


def _plane_stats(frame: PlaneFrame, path2: np.ndarray, angle: float) -> dict:
    pad = 0.1 * max(1.0, float(np.ptp(path2[:, 1])))
    return {"origin": frame.origin.tolist(), "axis_u": frame.axis_u.tolist(),
            "axis_v": frame.axis_v.tolist(), "angle_deg": angle,
            "extent_m": [float(path2[:, 0].min() - pad), float(path2[:, 0].max() + pad),
                         float(path2[:, 1].min() - pad), float(path2[:, 1].max() + pad)]}


def _altitude_filter(frame: PlaneFrame, scenario: Scenario):
    """The altitude bounds as obstacles of the plane: z < min_alt and z > max_alt are two
    half-planes of each rotated plane. The band between them is convex, so a segment between two
    points inside it stays inside: it is enough that every path vertex lies in the band. (The
    points where an obstacle meets a bound are never bends of a shortest path: the free space is
    convex there.) So the bounds act by removing the vertices outside the band from the graph."""
    lo = scenario.min_alt - 1e-9
    hi = math.inf if scenario.max_alt is None else scenario.max_alt + 1e-9

    def ok(uv: np.ndarray) -> np.ndarray:
        z = frame.altitude(uv)
        return (z >= lo) & (z <= hi)

    return ok


@dataclass
class _Candidate:
    angle: float
    frame: PlaneFrame
    path2: np.ndarray
    length: float


def plan_blovl3d(scenario: Scenario, prisms: Prisms, config: PlannerConfig,
                 budget: Budget | None = None) -> tuple[np.ndarray, dict]:
    """Algorithm 3 (BLOVL3D) with the paper's receding horizon over rotated planes.

    Guard: if the loop revisits a waypoint or reaches ``max_iterations``, the rest of the current
    best plane path (itself free of obstacles) is followed to the target and
    ``stats["guard"]`` says so. When every plane fails and BLOVL stopped at one of its caps in
    some, the error is a :class:`planner.PlanningLimitError` naming that cap.
    """
    budget = budget or Budget(config.planner)
    kernels = load_kernels(config.kernels)
    target = scenario.target
    p = scenario.start
    ps = [p]
    planes_tried = 0
    core_calls = 0
    pruned = 0
    failures: list[str] = []
    chosen_planes: list[dict] = []
    guard = None
    for k in range(config.max_iterations):
        if np.array_equal(p, target):
            break
        length_to_target = float(np.linalg.norm(target - p))
        budget.tick(k, remaining_m=length_to_target)
        base = base_plane(p, target)
        s2 = np.zeros(2)
        t2 = np.array([0.0, length_to_target])
        best: _Candidate | None = None
        # Core's first path in each plane is a lower bound of BLOVL's path there; trying the
        # planes from the lowest bound up lets most of them stop early (same result).
        trials = []
        capped: list[PlanningLimitError] = []

        def tick(_j: int, _left: float, k: int = k) -> None:
            budget.tick(k)

        for angle in config.angles_deg:
            budget.tick(k)
            frame = rotate3d(base, angle)
            sections = cross_sections(prisms, frame, kernels=kernels)
            world = PlaneWorld(sections.rings, node_ok=_altitude_filter(frame, scenario),
                               extension=config.extension, kernels=kernels)
            planes_tried += 1
            try:
                lower = path_length(world.core(s2, t2))
            except PlanningLimitError:
                raise
            except NoPathError as exc:
                failures.append(f"{angle:g} deg: {exc}")
                core_calls += world.core_calls
                continue
            trials.append((lower, angle, frame, world))
        trials.sort(key=lambda x: x[0])
        for lower, angle, frame, world in trials:
            try:
                if best is not None and lower >= best.length - 1e-9:
                    raise Pruned(0.0)
                path2 = world.blovl(s2, t2, max_iterations=config.max_iterations,
                                    max_core_calls=config.max_core_calls,
                                    bound=np.inf if best is None else best.length - 1e-9,
                                    tick=tick)
            except Pruned:
                pruned += 1
                continue
            except PlanningLimitError as exc:
                if exc.limit == "max_time_s":
                    raise
                capped.append(exc)
                failures.append(f"{angle:g} deg: {exc}")
                continue
            except NoPathError as exc:
                failures.append(f"{angle:g} deg: {exc}")
                continue
            finally:
                core_calls += world.core_calls
            length = path_length(path2)
            if best is None or length < best.length - 1e-9:
                best = _Candidate(angle=angle, frame=frame, path2=path2, length=length)
        if best is None:
            # every plane failed (a pruned plane needs a best one, so none was pruned)
            where = "the start" if k == 0 else f"waypoint {k} {np.round(p, 2).tolist()}"
            if capped:
                cap = capped[0]
                others = len(config.angles_deg) - len(capped)
                raise PlanningLimitError(
                    f"blovl3d stopped at its iteration cap {cap.limit}={cap.value} without "
                    f"reaching the target: in {len(capped)} of the {len(config.angles_deg)} "
                    f"planes through {where}, {length_to_target:.1f} m from the target, BLOVL "
                    f"reached the cap (first: {cap})"
                    + (f", and {others} have no path" if others else "")
                    + f"; raise {cap.limit}",
                    limit=cap.limit, value=cap.value, remaining_m=length_to_target)
            raise NoPathError(f"blovl3d: no plane through {where} towards the target has a path "
                              f"({'; '.join(failures[-len(config.angles_deg):])})")
        chosen_planes.append(_plane_stats(best.frame, best.path2, best.angle))
        w3 = best.frame.to_global(best.path2)
        w3[0] = p
        w3[-1] = target
        nxt = w3[1]
        revisit = bool(np.any(np.all(np.abs(np.array(ps) - nxt) <= 1e-6, axis=1)))
        if revisit or k == config.max_iterations - 1:
            guard = ("revisited a waypoint" if revisit else
                     f"{config.max_iterations} iterations") + \
                "; followed the best plane's path to the target"
            ps.extend(w3[1:])
            break
        ps.append(nxt)
        p = nxt
    if len(ps) == 1:  # the start is the target: a path of no length
        ps.append(target)
    stats = {"iterations": len(chosen_planes), "planes_tried": planes_tried,
             "core_calls": core_calls, "failed_planes": len(failures),
             "pruned_planes": pruned,
             "planes": chosen_planes}
    if guard:
        stats["guard"] = guard
    return np.array(ps), stats


#: The planes of taut3d's exact candidates about the base line: BasePlane's own (0) and every 20
#: degrees from 30 to 150, the vertical plane included. The near-horizontal ones (10, 20, 160,
#: 170) are left out: among buildings they are the costliest searches, and the level and raised
#: candidates cover them; planes every 10 degrees gave the same worst cases in the quality
#: benchmark at 15 % more time. The vertical plane comes first: it cuts only what lies under the
#: line between the endpoints, so its search is the cheapest, and the first path found bounds
#: all the others. (BLOVL3D, where taut3d falls back on it, uses ``PlannerConfig.angles_deg``.)
TAUT_PLANE_ANGLES_DEG: tuple[float, ...] = (90.0, 0.0, 30.0, 50.0, 70.0, 110.0, 130.0, 150.0)

#: taut3d pulls taut only the candidates within this fraction of the shortest one, and of each
#: kind at most so many, the shortest first ("plane": the planes' and BLOVL3D's).
TAUT_CANDIDATE_SLACK = 0.01

#: The level and raised candidates' searches go on to this fraction beyond that slack (see
#: :func:`plan_taut3d`).
TAUT_LEVEL_SLACK = 0.03
TAUT_CANDIDATES = {"plane": 3, "level": 3, "raised": 3}


def _within_ellipsoid(prisms: Prisms, s: np.ndarray, t: np.ndarray, length: float) -> Prisms:
    """The prisms that a path from s to t no longer than ``length`` can reach: those whose
    bounding box has |s - x| + |x - t| <= length somewhere (the distances from s and from t to
    the box bound that sum from below)."""
    if not len(prisms) or not math.isfinite(length):
        return prisms
    lo = np.column_stack([prisms.bounds[:, :2], prisms.base])
    hi = np.column_stack([prisms.bounds[:, 2:], prisms.top])

    def dist(p: np.ndarray) -> np.ndarray:
        return np.linalg.norm(np.maximum(0.0, np.maximum(lo - p, p - hi)), axis=1)

    keep = np.nonzero(dist(s) + dist(t) <= length)[0]
    if len(keep) == len(prisms):
        return prisms
    return prisms.subset(keep)


def _plane_exact(scenario: Scenario, prisms: Prisms, config: PlannerConfig, kernels: Kernels,
                 angle: float, budget: Budget, bound: float, s: np.ndarray | None = None,
                 t: np.ndarray | None = None) -> np.ndarray | None:
    """The exact shortest path from ``s`` to ``t`` (default: the scenario's start and target)
    in the plane through them rotated by ``angle`` about the line between them (among all the
    cross-sections, within the altitude bounds), in 3D; None where the plane has none, or none
    shorter than ``bound``."""
    s = scenario.start if s is None else s
    t = scenario.target if t is None else t
    frame = rotate3d(base_plane(s, t), angle)
    sections = cross_sections(prisms, frame, kernels=kernels)
    world = PlaneWorld(sections.rings, node_ok=_altitude_filter(frame, scenario),
                       extension=config.extension, kernels=kernels)
    try:
        path2 = world.exact(np.zeros(2), np.array([0.0, float(np.linalg.norm(t - s))]),
                            tick=lambda: budget.tick(0), bound=bound)
    except PlanningLimitError:
        raise
    except (NoPathError, Pruned):
        return None
    w = frame.to_global(path2)
    w[0], w[-1] = s, t
    return w


#: taut3d's level candidates: at most so many flight levels (see :func:`_level_candidates`).
TAUT_LEVELS = 6

#: and at most so many raises for the raised candidates (see :func:`_raises`): the raised paths
#: change class at a few metres' difference, so they are sampled more finely.
TAUT_RAISES = 12

#: Of those, at most so many with the shortest 2D paths are joined to start and target; and of
#: the raised ones (:func:`_raises`), so many.
TAUT_LEVEL_LEGS = 6
TAUT_RAISED_LEGS = 3

#: A level lies this far above the inflated top it clears (metres).
_LEVEL_ABOVE_M = 1e-3

#: Raised candidates are raised by at least this much (metres): less is BasePlane's own plane,
#: which the plane candidates have, and it is the costliest among buildings.
_RAISE_MIN_M = 10.0

#: Where a leg meets a level path, it ends this far short of the corner (metres), on the free
#: 2D segment that leads to it, so that the corner is not on the leg's own plane's boundary.
_LEG_SHORT_M = 1e-3


def _spread(values: np.ndarray, most: int) -> np.ndarray:
    """At most ``most`` of the sorted ``values``, evenly over their ranks, the last always."""
    if len(values) <= most:
        return values
    return values[np.unique(np.linspace(len(values) - 1, 0, most).round().astype(int))]


def _levels(scenario: Scenario, prisms: Prisms) -> list[float]:
    """Flight levels for the level candidates: just above the inflated tops of the prisms
    (those above both endpoints and within the altitude bounds), at most ``TAUT_LEVELS``
    of them spread over the ranks of those tops, the highest always among them; the ceiling
    itself when there is one (over everything lower than it); and the higher endpoint's
    height."""
    lo = max(float(scenario.start[2]), float(scenario.target[2]), float(scenario.min_alt))
    hi = math.inf if scenario.max_alt is None else float(scenario.max_alt)
    tops = np.unique(prisms.top[(prisms.top > lo) & (prisms.top + _LEVEL_ABOVE_M < hi)])
    levels = [float(z) for z in _spread(tops + _LEVEL_ABOVE_M, TAUT_LEVELS)]
    if math.isfinite(hi) and hi > lo:
        levels.append(hi)
    # and the higher endpoint's own height: climb (or descend) there first, then fly level
    levels.append(lo)
    return sorted(set(levels))


def _level_path(scenario: Scenario, prisms: Prisms, config: PlannerConfig, kernels: Kernels,
                z: float, budget: Budget, bound: float) -> np.ndarray | None:
    """The exact 2D path from the start's (x, y) to the target's at level ``z`` among the
    prisms that reach it (the lower ones are flown over), (N, 2) with N >= 3; None where that
    is a straight line (no level path: the plane candidates have it), where the start or the
    target lies under a prism that reaches it, or no path shorter than ``bound``."""
    keep = np.nonzero((prisms.base < z) & (prisms.top > z))[0]
    if not len(keep):
        return None
    polygons = prisms.polygons[keep]
    s2, t2 = scenario.start[:2], scenario.target[:2]
    ends = shapely.points(np.stack([s2, t2]))
    if np.any(shapely.intersects(polygons[:, None], ends[None, :])):
        return None
    world = PlaneWorld(polygons, extension=config.extension, kernels=kernels)
    try:
        path2 = world.exact(s2.copy(), t2.copy(), tick=lambda: budget.tick(0), bound=bound)
    except PlanningLimitError:
        raise
    except (NoPathError, Pruned):
        return None
    return path2 if len(path2) >= 3 else None


def _raises(scenario: Scenario, prisms: Prisms) -> list[float]:
    """Heights for the raised candidates: how far the line from start to target must be
    raised to pass just over the inflated top of each prism (at the prism's place along it),
    those of at least ``_RAISE_MIN_M`` that keep the lower raised endpoint under the ceiling
    (the raised plane's corners above it are left out by its search, the raised endpoints are
    not flown), at most ``TAUT_RAISES`` of them spread over their ranks, the highest always
    among them. None where start and target are at one height (the flight levels are those
    paths)."""
    s, t = scenario.start, scenario.target
    if abs(float(t[2] - s[2])) < 1.0 or not len(prisms):
        return []
    hi = math.inf if scenario.max_alt is None else float(scenario.max_alt)
    d = t[:2] - s[:2]
    dd = float(d @ d)
    mid = 0.5 * (prisms.bounds[:, :2] + prisms.bounds[:, 2:])
    f = np.clip((mid - s[:2]) @ d / dd, 0.0, 1.0) if dd > 0 else np.zeros(len(mid))
    up = prisms.top + _LEVEL_ABOVE_M - (s[2] + f * (t[2] - s[2]))
    up = np.unique(up[(up >= _RAISE_MIN_M) & (min(float(s[2]), float(t[2])) + up < hi)])
    return [float(u) for u in _spread(up, TAUT_RAISES)]


def _raised_path(scenario: Scenario, prisms: Prisms, config: PlannerConfig, kernels: Kernels,
                 up: float, budget: Budget, bound: float) -> np.ndarray | None:
    """The exact path from start to target both raised by ``up`` in the plane through them
    that is level across the line (BasePlane's), in 3D, (N, 3) with N >= 3; None where it is
    straight, or there is none shorter than ``bound``."""
    rise = np.array([0.0, 0.0, up])
    w = _plane_exact(scenario, prisms, config, kernels, 0.0, budget, bound,
                     scenario.start + rise, scenario.target + rise)
    return w if w is not None and len(w) >= 3 else None


def _leg(scenario: Scenario, prisms: Prisms, config: PlannerConfig, kernels: Kernels,
         budget: Budget, p: np.ndarray, q: np.ndarray, most: float = math.inf
         ) -> np.ndarray | None:
    """A path from ``p`` to ``q`` no longer than ``most``: the exact one in the vertical plane
    through them, or else straight up (or down) from the lower to the other's height and then
    level. That second path lies in the same plane, so the first is no longer: the search
    stops at its length (or at ``most``). None where there is none within ``most``."""
    if p[2] <= q[2]:
        elbow = np.stack([p, np.array([p[0], p[1], q[2]]), q])
    else:
        elbow = np.stack([p, np.array([q[0], q[1], p[2]]), q])
    if float(np.linalg.norm(q - p)) > most:
        return None
    if float(np.hypot(*(q[:2] - p[:2]))) > 1e-9:
        bound = min(path_length(elbow) + 1e-6, most)
        # the shortest path in a vertical plane among the prisms' rectangles goes forward: only
        # the prisms across the segment between p and q (seen from above) can be in its way
        lo, hi = np.minimum(p[:2], q[:2]), np.maximum(p[:2], q[:2])
        box = prisms.bounds
        near = np.nonzero((box[:, 0] <= hi[0]) & (box[:, 2] >= lo[0]) & (box[:, 1] <= hi[1])
                          & (box[:, 3] >= lo[1]))[0]
        near = near[shapely.intersects(prisms.polygons[near],
                                       shapely.LineString([p[:2], q[:2]]))]
        w = _plane_exact(scenario, prisms.subset(near), config, kernels, 90.0, budget, bound,
                         p, q)
        if w is not None:
            # (the search may finish before it checks its bound: a longer path is none)
            return w if path_length(w) <= most else None
    return elbow if path_length(elbow) <= most else None


def _short_of(corner: np.ndarray, towards: np.ndarray) -> np.ndarray:
    d = towards - corner
    n = float(np.linalg.norm(d))
    return corner + d * min(_LEG_SHORT_M / n, 0.5) if n > 0 else corner


def _level_candidates(scenario: Scenario, prisms: Prisms, config: PlannerConfig,
                      kernels: Kernels, budget: Budget, bound: Callable[[], float]
                      ) -> Iterator[tuple[str, np.ndarray, float | None]]:
    """Paths that fly over the lower obstacles and round the taller ones: for each flight
    level (:func:`_levels`), the exact 2D path at that level among the prisms that reach it,
    its corners at the level; and for each raise (:func:`_raises`) the corners of the raised
    path (:func:`_raised_path`). The corners are joined to the start and the target by legs in
    the vertical planes through them (over what lies between: :func:`_leg`). No plane through
    start and target holds such a path where it goes over some obstacles and round others.
    Each comes with, for a level path, the length it would have with its climb spread evenly
    (its horizontal length and the rise: it climbs at its ends, where the taut pass spreads the
    climb over the way); None for a raised one."""
    s, t = scenario.start, scenario.target
    rise = float(abs(t[2] - s[2]))
    levels, raised = [], []
    for z in _levels(scenario, prisms):
        budget.tick(0)
        # a 3D path of horizontal length h is at least hypot(h, rise) long
        b = bound()
        path2 = _level_path(scenario, prisms, config, kernels, z, budget,
                            math.sqrt(max(b * b - rise * rise, 0.0)) + 1e-6)
        if path2 is not None:
            levels.append((f"level {z:.1f} m",
                           np.column_stack([path2[1:-1], np.full(len(path2) - 2, z)])))
    for up in _raises(scenario, prisms):
        budget.tick(0)
        w = _raised_path(scenario, prisms, config, kernels, up, budget, bound())
        if w is not None:
            raised.append((f"raised {up:.1f} m", w[1:-1]))

    # the legs cost more than the level paths: only for the most promising of each kind, by
    # the length with straight legs (no longer than any legs)
    def straight(corners: np.ndarray) -> float:
        return path_length(np.concatenate([s[None], corners, t[None]]))

    def level(corners: np.ndarray) -> float:  # a 3D path over that 2D length is no shorter
        return math.hypot(path_length(np.concatenate([s[None], corners, t[None]])[:, :2]), rise)

    best = []
    for found, key, most, spread in ((levels, level, TAUT_LEVEL_LEGS, True),
                                     (raised, straight, TAUT_RAISED_LEGS, False)):
        found.sort(key=lambda f: key(f[1]))
        best += [(*f, spread) for f in found[:most] if straight(f[1]) <= bound()]
    for name, corners, spread in best:
        first = _short_of(corners[0], np.array([s[0], s[1], corners[0][2]]))
        last = _short_of(corners[-1], np.array([t[0], t[1], corners[-1][2]]))
        # each leg within what the bound leaves it (the other leg at least straight)
        middle = (path_length(corners) + float(np.linalg.norm(corners[0] - first))
                  + float(np.linalg.norm(last - corners[-1])))
        leg1 = _leg(scenario, prisms, config, kernels, budget, s, first,
                    bound() - middle - float(np.linalg.norm(t - last)))
        if leg1 is None:
            continue
        leg2 = _leg(scenario, prisms, config, kernels, budget, last, t,
                    bound() - middle - path_length(leg1))
        if leg2 is None:
            continue
        w = np.concatenate([leg1, corners, leg2])
        # (the legs' planes and the level keep the altitude bounds; a straight climb from an
        # endpoint, where its leg's plane has no path, may pass under an overhang)
        if np.all(segments_free(prisms, w[:-1], w[1:], kernels=kernels)):
            yield name, w, math.hypot(path_length(w[:, :2]), rise) if spread else None


#: taut3d pulls taut so many of the shortest splices (:func:`_splices`).
TAUT_SPLICES = 2


def _splices(scenario: Scenario, prisms: Prisms, config: PlannerConfig, kernels: Kernels,
             budget: Budget, w: np.ndarray) -> list[tuple[str, np.ndarray]]:
    """Paths that keep the taut path ``w`` up to one of its bends and go on from there to the
    higher endpoint in the vertical plane through them (the exact path in it, :func:`_leg`:
    over what lies between); the ``TAUT_SPLICES`` shortest of those shorter than ``w`` and
    within the climb limits. They reach the paths that go round some obstacles and then climb
    over others (above both endpoints, where the flight levels are too high to follow), where
    the path must climb anyway. (Splices towards the lower endpoint, and a second round of
    splices, never shortened a path of the quality benchmark: they are not made.)"""
    up = float(scenario.target[2]) >= float(scenario.start[2])
    v = w if up else w[::-1]
    end = v[-1]
    length = path_length(v)
    run = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(v, axis=0), axis=1))])
    found = []
    for i in range(1, len(v) - 1):
        budget.tick(0)
        rest = _leg(scenario, prisms, config, kernels, budget, v[i], end,
                    length - run[i] - 1e-6)
        if rest is not None and len(rest) > 2:
            c = np.concatenate([v[:i + 1], rest[1:]])
            found.append((f"on from bend {i}" if up else f"up to bend {len(v) - 1 - i}",
                          c if up else c[::-1]))
    found.sort(key=lambda f: path_length(f[1]))
    # (a leg straight up and then level, where its plane has no path, is not checked: see
    # :func:`_leg`)
    return [f for f in found if np.all(slopes_ok(f[1][:-1], f[1][1:], scenario))
            and np.all(segments_free(prisms, f[1][:-1], f[1][1:], kernels=kernels))
            ][:TAUT_SPLICES]


def plan_taut3d(scenario: Scenario, prisms: Prisms, config: PlannerConfig,
                budget: Budget | None = None) -> tuple[np.ndarray, dict]:
    """The exact path of each rotated plane through start and target, and the level and raised
    candidates (over the lower obstacles, round the taller: :func:`_level_candidates`); the
    shortest few of them pulled taut in 3D (:func:`planner.taut.pull_taut`); the shortest of
    those, spliced with the vertical planes from its bends to the higher endpoint
    (:func:`_splices`) and pulled taut again where that shortens it. BLOVL3D runs only where
    no plane through start and target has a path: its receding horizon changes planes on the
    way."""
    budget = budget or Budget(config.planner)
    kernels = load_kernels(config.kernels)
    # (name, path, the length with its climb spread evenly, for the level candidates)
    candidates: list[tuple[str, np.ndarray, float | None]] = []
    stats: dict = {}
    errors: list[str] = []
    # only the candidates within the slack of the shortest one (within the climb limits) are
    # pulled taut, so each search may stop as soon as it cannot come within it
    shortest = math.inf
    # a path no longer than the shortest so far stays inside the ellipsoid with the endpoints as
    # foci and that length: the obstacles wholly outside it cannot matter to any path that could
    # win (the first plane with a path sets it; its search saw every obstacle)
    bound = math.inf
    near = prisms

    def within() -> float:
        return shortest * (1.0 + TAUT_CANDIDATE_SLACK)

    def keep(name: str, w: np.ndarray | None, estimate: float | None = None) -> None:
        nonlocal shortest
        if w is None:
            return
        length = path_length(w)
        if (length if estimate is None else estimate) <= within():
            candidates.append((name, w, estimate))
            if length < shortest and np.all(slopes_ok(w[:-1], w[1:], scenario)):
                shortest = length

    def bound_by_shortest() -> None:
        nonlocal bound, near
        if not math.isfinite(bound) and math.isfinite(shortest):
            bound = shortest + 1e-6
            near = _within_ellipsoid(prisms, scenario.start, scenario.target, bound)

    for angle in TAUT_PLANE_ANGLES_DEG:
        budget.tick(0)
        keep(f"plane {angle:g} deg",
             _plane_exact(scenario, near, config, kernels, angle, budget, within()))
        bound_by_shortest()
    if not math.isfinite(bound):
        # no plane through start and target has a path within the climb limits: BLOVL3D's
        # receding horizon changes planes on the way
        try:
            w, stats = plan_blovl3d(scenario, prisms, config, budget)
            keep("blovl3d", w)
        except PlanningLimitError as exc:
            if exc.limit == "max_time_s":
                raise
            errors.append(f"blovl3d: {exc}")
        except NoPathError as exc:
            errors.append(f"blovl3d: {exc}")
        bound_by_shortest()
    # the level candidates are searched within a wider slack and kept by their length with the
    # climb spread evenly (see _level_candidates)
    for name, w, spread in _level_candidates(scenario, near, config, kernels, budget,
                                             lambda: within() * (1.0 + TAUT_LEVEL_SLACK)):
        keep(name, w, spread)
    if not candidates:
        raise NoPathError("taut3d: neither any plane through start and target nor BLOVL3D "
                          "has a path (" + "; ".join(errors) + ")")
    # the taut pass keeps a segment that is too steep as it is (it only makes moves that keep
    # every segment within the limits), so a candidate too steep somewhere cannot be used
    steep: list[str] = []
    fine = []
    for name, w, e in candidates:
        slopes = slopes_ok(w[:-1], w[1:], scenario)
        if np.all(slopes):
            fine.append((name, w, e))
        else:
            i = int(np.nonzero(~slopes)[0][0])
            steep.append(f"{name}: segment {i} {np.round(w[i], 2).tolist()} -> "
                         f"{np.round(w[i + 1], 2).tolist()}")
    # and it shortens a path by a few per cent at most: the candidates far longer than the
    # shortest cannot win
    raw = np.array([path_length(w) for _, w, _ in fine])
    # several planes often give the same path (where it bends on the same edges): one of each;
    # the level and raised candidates shorten more in the taut pass than the others (their
    # legs and levels are far from taut), so the shortest of each pool are taken
    keys = [np.round(w, 3).tobytes() for _, w, _ in fine]
    seen: set[bytes] = set()
    pools: dict[str, list[int]] = {kind: [] for kind in TAUT_CANDIDATES}
    for i in np.argsort(raw, kind="stable"):
        if raw[i] <= raw.min() * (1.0 + TAUT_CANDIDATE_SLACK) and keys[i] not in seen:
            seen.add(keys[i])
            kind = fine[i][0].split()[0]
            pools[kind if kind in pools else "plane"].append(int(i))
    chosen = [i for kind, most in TAUT_CANDIDATES.items() for i in pools[kind][:most]]
    # and the level candidate shortest with its climb spread evenly (mostly the highest: the
    # ceiling, over everything lower; of equal ones the highest), where it is not among them
    spread = [(round(e, 6), -float(w[:, 2].max()), i) for i, (_, w, e) in enumerate(fine)
              if e is not None]
    if spread and min(spread)[0] <= raw.min() * (1.0 + TAUT_CANDIDATE_SLACK):
        i = min(spread)[2]
        if keys[i] not in {keys[j] for j in chosen}:
            chosen.append(i)
    pulled = [fine[i][:2] for i in chosen]
    best = None
    for name, w in pulled:
        budget.tick(0)
        # (a candidate longer than the bound may leave the ellipsoid: it is pulled taut among
        # every obstacle)
        among = near if path_length(w) <= bound else prisms
        taut = pull_taut(among, w, scenario=scenario, kernels=kernels)
        length = path_length(taut)
        if length > bound and not np.all(segments_free(prisms, taut[:-1], taut[1:],
                                                        kernels=kernels)):
            continue  # it left the ellipsoid, where the candidate's search saw no obstacle
        if best is None or length < best[2] - 1e-9:
            best = (name, taut, length)
    if best is None:
        limits = ", ".join(f"{k} {getattr(scenario, k):g}" for k in
                           ("max_climb_deg", "max_descent_deg") if getattr(scenario, k) is not None)
        raise NoPathError(f"taut3d: no path within the climb limits ({limits}): every candidate "
                          f"climbs or descends too steeply somewhere ({'; '.join(steep)}); "
                          f"taut3d plans no spirals, so a target much higher or lower than "
                          f"the start needs more room or a gentler limit")
    spliced = _splices(scenario, near, config, kernels, budget, best[1])
    for name, w in spliced:
        budget.tick(0)
        taut = pull_taut(near, w, scenario=scenario, kernels=kernels)
        length = path_length(taut)
        if length < best[2] - 1e-9:
            best = (f"{best[0].split(', ')[0]}, {name}", taut, length)
    name, w, _ = best
    # its own steps: the taut passes, and the planes through start and target it searched (and
    # BLOVL3D's, where it ran)
    stats = dict(stats) if stats else {"iterations": 0, "planes_tried": 0, "core_calls": 0,
                                        "planes": []}
    stats["iterations"] = len(pulled) + len(spliced)
    stats["planes_tried"] = stats.get("planes_tried", 0) + len(TAUT_PLANE_ANGLES_DEG)
    stats["candidate"] = name
    stats["candidates"] = len(pulled)
    return w, stats
