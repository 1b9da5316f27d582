"""The planner's one entry point: ``plan(scenario, config) -> Plan``."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
import shapely

from ._kernels import load as load_kernels
from .config import PlannerConfig
from .errors import NoPathError, ScenarioError, VerificationError
from .limits import MAX_WAYPOINTS, points
from .planners import plan_blovl2d, plan_blovl3d, plan_taut3d, plan_vg2d
from .progress import Budget, Progress
from .result import Plan
from .scenario import Obstacle, Scenario, point_prism_distance
from .sections import Prisms, inflate
from .taut import slopes_ok
from .verify import verify_path
from .visibility import rings_from_coords, segments_blocked

__all__ = ["PlanCache", "kernels_backend", "plan", "warm_up"]

_PLANNERS = {"taut3d": plan_taut3d, "blovl2d": plan_blovl2d, "blovl3d": plan_blovl3d,
             "vg2d": plan_vg2d}


def _drop_repeats(w: np.ndarray) -> np.ndarray:
    keep = np.r_[True, np.any(np.abs(np.diff(w, axis=0)) > 1e-9, axis=1)]
    keep[-1] = True
    out = w[keep]
    if len(out) > 2 and np.allclose(out[-2], out[-1], atol=1e-9, rtol=0):
        out = np.delete(out, -2, axis=0)
    return out


def _endpoints_outside(scenario: Scenario, prisms: Prisms, config: PlannerConfig) -> None:
    """A valid scenario keeps its endpoints at least the clearance from every obstacle, but the
    outline the planner keeps clear of is a little larger: the clearance plus the margin, with
    mitred corners (see planner.sections.inflate). An endpoint in that gap cannot be planned
    from; say so instead of reporting an enclosed target."""
    if not len(prisms):
        return
    for label, p in (("start", scenario.start), ("target", scenario.target)):
        over = shapely.contains_xy(prisms.polygons, p[0], p[1])
        inside = np.nonzero(over & (prisms.base < p[2]) & (p[2] < prisms.top))[0]
        if len(inside):
            k = int(inside[0])
            d = float(point_prism_distance(p[None], [scenario.obstacles[k]])[0, 0])
            raise NoPathError(
                f"the {label} {np.round(p, 2).tolist()} is {d:.2f} m from obstacle "
                f"{prisms.ids[k]}, outside the clearance {scenario.clearance:g} m but inside "
                f"the outline the planner keeps clear of (the clearance plus "
                f"{config.margin_m:g} m, corners mitred out to twice that): move it further "
                f"from the obstacle, or lower the clearance")


#: The planners that plan for the scenario's climb limits (the others may break them).
_HONOUR_SLOPES = ("taut3d",)


def _within_slope_limits(scenario: Scenario, config: PlannerConfig, w: np.ndarray) -> None:
    """A planner that does not plan for the climb limits may still find a path within them;
    where its path breaks them, that is no path from it (not a bug): say which planner does."""
    if config.planner in _HONOUR_SLOPES or (scenario.max_climb_deg is None
                                            and scenario.max_descent_deg is None):
        return
    ok = slopes_ok(w[:-1], w[1:], scenario)
    if not np.all(ok):
        i = int(np.nonzero(~ok)[0][0])
        raise NoPathError(
            f"{config.planner} does not plan for the climb limits, and its path breaks them at "
            f"segment {i} {np.round(w[i], 2).tolist()} -> {np.round(w[i + 1], 2).tolist()}; "
            f"{', '.join(_HONOUR_SLOPES)} plans within them")


class PlanCache:
    """Work that plans among the same obstacles can share: the inflated obstacles.

    A companion that replans in flight plans again and again among the same (immutable)
    obstacles, and inflating a city costs tens of milliseconds each time. The cache is the
    caller's: it keeps the last few obstacle sets by the identity of their tuple and the
    inflation distance.

    >>> cache = PlanCache()
    >>> s = Scenario(start=[0, 0, 20], target=[100, 0, 20])
    >>> plan(s, cache=cache).length_m == plan(s, cache=cache).length_m
    True
    """

    def __init__(self, size: int = 4) -> None:
        self.size = size
        self._entries: list[tuple[tuple, float, Prisms]] = []

    def inflated(self, obstacles: tuple, distance: float, *,
                 tick: Callable[[], None] | None = None) -> Prisms:
        for obs, d, prisms in self._entries:
            if obs is obstacles and d == distance:
                return prisms
        prisms = inflate(obstacles, distance, tick=tick)
        # the entry holds the tuple itself, so its identity stays valid while it is cached
        self._entries = [(obstacles, distance, prisms), *self._entries[:self.size - 1]]
        return prisms


def plan(scenario: Scenario, config: PlannerConfig | None = None, *,
         cache: PlanCache | None = None,
         progress: Callable[[Progress], object] | None = None) -> Plan:
    """Plan a path from ``scenario.start`` to ``scenario.target`` and verify it.

    Obstacles are inflated by the scenario's clearance plus ``config.margin_m``; the returned path
    has passed :func:`planner.verify.verify_path` against every raw obstacle with the clearance
    and the altitude bounds. A start equal to the target gives a path of length 0 (the point
    twice).

    Parameters
    ----------
    scenario : what to plan.
    config : the planner and its options (default ``PlannerConfig()``).
    cache : a :class:`PlanCache` shared by plans among the same obstacles.
    progress : called now and then (at the first look at the clock, then at most every
        ``planner.progress.PROGRESS_INTERVAL_S``, and once at the end) with a
        :class:`planner.Progress`: the planner, its iterations, the time so far and the distance
        left to the target.

    Raises
    ------
    PlanningLimitError
        when the planner stopped at ``config.max_iterations``, ``max_core_calls`` or
        ``max_time_s`` (a NoPathError; the message names the cap and its value).
    NoPathError
        when the planner finds no path (the message says why).
    VerificationError
        when a computed path fails verification (a planner bug; the path is not returned).
    """
    config = config or PlannerConfig()
    if not isinstance(scenario, Scenario):
        raise ScenarioError(f"plan: expected a Scenario, got {type(scenario).__name__}")
    if not isinstance(config, PlannerConfig):
        raise ScenarioError(f"plan: expected a PlannerConfig, got {type(config).__name__}")
    t0 = time.perf_counter()
    budget = Budget(config.planner, max_time_s=config.max_time_s, progress=progress)
    if np.array_equal(scenario.start, scenario.target):
        # nothing to fly: every planner gives the same (verified) path of no length
        waypoints = np.stack([scenario.start, scenario.target])
        stats = {"iterations": 0, "planes_tried": 0, "core_calls": 0, "planes": []}
    else:
        distance = scenario.clearance + config.margin_m
        budget.tick(0, remaining_m=float(np.linalg.norm(scenario.target - scenario.start)))

        def tick() -> None:
            budget.tick(0)

        prisms = (cache.inflated(scenario.obstacles, distance, tick=tick) if cache is not None
                  else inflate(scenario.obstacles, distance, tick=tick))
        _endpoints_outside(scenario, prisms, config)
        budget.tick(0)
        waypoints, stats = _PLANNERS[config.planner](scenario, prisms, config, budget)
        waypoints = _drop_repeats(np.asarray(waypoints, dtype=float))
        _within_slope_limits(scenario, config, waypoints)
        try:
            points(waypoints, "the path found", "waypoint", dim=3, max_count=MAX_WAYPOINTS,
                   count_name="MAX_WAYPOINTS")
        except ScenarioError as exc:
            # around an obstacle at the edge of the planning area, a path may leave it
            raise NoPathError(f"{config.planner} found no path within the planner's limits: "
                              f"{exc}") from None
    t_plan = time.perf_counter() - t0
    try:
        report = verify_path(scenario, waypoints)
    except VerificationError as exc:
        raise VerificationError(f"{config.planner} produced a path that fails verification "
                                f"(a planner bug, the path is discarded): {exc}") from None
    stats = dict(stats)
    stats.update({
        "time_s": t_plan,
        "verify_time_s": time.perf_counter() - t0 - t_plan,
        "min_obstacle_distance_m": report.min_distance_m,
        "angles_deg": list(config.angles_deg),
        "extension": config.extension,
        "obstacles": len(scenario.obstacles),
    })
    result = Plan(waypoints=waypoints, planner=config.planner, stats=stats,
                  origin=scenario.origin, scenario_name=scenario.name)
    budget.done(int(stats.get("iterations", 0)))
    return result


def kernels_backend(kernels: str = "auto") -> str:
    """What runs the 2D geometry for ``PlannerConfig.kernels`` = ``kernels`` on this machine:
    "compiled" or "python" ("auto" is compiled where numba loads). A ConfigError for an unknown
    backend, or for "compiled" where numba does not load."""
    return load_kernels(kernels).name


def warm_up(*, kernels: str = "auto") -> float:
    """Compile (first run on a machine) or load (later runs) the planner's compiled kernels by
    planning a small scenario with every planner and rule, so that the next plan is timed
    without that cost. A long-running process calls this once at start. Returns the seconds it
    took.

    ``kernels``: the backend the plans will use (``PlannerConfig.kernels``); with "python" there
    is nothing to compile, and "compiled" raises a ScenarioError where numba does not load.
    """
    t0 = time.perf_counter()
    backend = load_kernels(kernels)
    ell = [(40, 0), (70, 0), (70, 30), (55, 30), (55, 12), (40, 12)]
    obstacles = (Obstacle(id="a", footprint=np.array([(20, -20), (40, -20), (40, 20), (20, 20)],
                                                      dtype=float), base=0.0, top=40.0),
                 Obstacle(id="b", footprint=np.array([(40, -10), (60, -10), (60, 10), (40, 10)],
                                                      dtype=float), base=0.0, top=25.0),
                 Obstacle(id="c", footprint=np.array(ell, dtype=float), base=0.0, top=60.0))
    scenario = Scenario(start=np.array([0.0, 0.0, 10.0]), target=np.array([100.0, 5.0, 20.0]),
                        obstacles=obstacles, clearance=2.0, min_alt=5.0, name="warm-up")
    for name, extension in (("taut3d", "touching"), ("blovl3d", "none"),
                            ("blovl2d", "touching"), ("vg2d", "touching")):
        plan(scenario, PlannerConfig(planner=name, extension=extension, kernels=kernels))
    # the bulk visibility test (segments_blocked), which planning does not call
    rings = rings_from_coords(obstacles[2].footprint, np.zeros(6, dtype=np.int64),
                              kernels=backend)
    segments_blocked(rings, np.zeros((1, 2)), np.array([[60.0, 20.0]]), kernels=backend)
    return time.perf_counter() - t0
