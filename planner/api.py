"""The planner's one entry point: ``plan(scenario, config) -> Plan``."""

from __future__ import annotations

import time

import numpy as np

from .blovl3d import plan_blovl2d, plan_blovl3d, plan_vg2d
from .config import PlannerConfig
from .errors import VerificationError
from .result import Plan
from .scenario import Obstacle, Scenario
from .sections import inflate
from .verify import verify_path
from .visibility import RingSet, segments_blocked

__all__ = ["plan", "warm_up"]

_PLANNERS = {"blovl2d": plan_blovl2d, "blovl3d": plan_blovl3d, "vg2d": plan_vg2d}


def _drop_repeats(w: np.ndarray) -> np.ndarray:
    keep = np.r_[True, np.any(np.abs(np.diff(w, axis=0)) > 1e-9, axis=1)]
    keep[-1] = True
    out = w[keep]
    if len(out) > 2 and np.allclose(out[-2], out[-1], atol=1e-9, rtol=0):
        out = np.delete(out, -2, axis=0)
    return out


def plan(scenario: Scenario, config: PlannerConfig | None = None) -> Plan:
    """Plan a path from ``scenario.start`` to ``scenario.target`` and verify it.

    Obstacles are inflated by the scenario's clearance plus ``config.margin_m``; the returned path
    has passed :func:`planner.verify.verify_path` against every raw obstacle with the clearance
    and the altitude bounds.

    Raises
    ------
    NoPathError
        when the planner finds no path (the message says why).
    VerificationError
        when a computed path fails verification (a planner bug; the path is not returned).
    """
    config = config or PlannerConfig()
    t0 = time.perf_counter()
    prisms = inflate(scenario.obstacles, scenario.clearance + config.margin_m)
    waypoints, stats = _PLANNERS[config.planner](scenario, prisms, config)
    waypoints = _drop_repeats(np.asarray(waypoints, dtype=float))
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
    return Plan(waypoints=waypoints, planner=config.planner, stats=stats, origin=scenario.origin,
                scenario_name=scenario.name)


def warm_up() -> float:
    """Compile (first run on a machine) or load (later runs) the planner's compiled kernels by
    planning a small scenario with every planner, so that the next plan is timed without that
    cost. A long-running process calls this once at start. Returns the seconds it took."""
    t0 = time.perf_counter()
    ell = [(40, 0), (70, 0), (70, 30), (55, 30), (55, 12), (40, 12)]
    obstacles = (Obstacle(id="a", footprint=np.array([(20, -20), (40, -20), (40, 20), (20, 20)],
                                                      dtype=float), base=0.0, top=40.0),
                 Obstacle(id="b", footprint=np.array([(40, -10), (60, -10), (60, 10), (40, 10)],
                                                      dtype=float), base=0.0, top=25.0),
                 Obstacle(id="c", footprint=np.array(ell, dtype=float), base=0.0, top=60.0))
    scenario = Scenario(start=np.array([0.0, 0.0, 10.0]), target=np.array([100.0, 5.0, 20.0]),
                        obstacles=obstacles, clearance=2.0, min_alt=5.0, name="warm-up")
    for name in ("blovl3d", "blovl2d", "vg2d"):
        plan(scenario, PlannerConfig(planner=name))
    # the bulk test of large graphs (not reached by a scenario this small)
    rings = RingSet.from_coords(obstacles[2].footprint, np.zeros(6, dtype=np.int64))
    segments_blocked(rings, np.zeros((1, 2)), np.array([[60.0, 20.0]]))
    return time.perf_counter() - t0
