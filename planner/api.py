"""The planner's one entry point: ``plan(scenario, config) -> Plan``."""

from __future__ import annotations

import time

import numpy as np

from .blovl3d import plan_blovl2d, plan_blovl3d, plan_vg2d
from .config import PlannerConfig
from .errors import VerificationError
from .result import Plan
from .scenario import Scenario
from .sections import inflate
from .verify import verify_path

__all__ = ["plan"]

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
