"""blovl's planner: pure computation from a Scenario to a verified Plan.

>>> from planner import Scenario, plan, PlannerConfig
>>> s = Scenario(start=[0, 0, 20], target=[100, 0, 20])
>>> p = plan(s, PlannerConfig(planner="blovl3d"))
>>> p.waypoints.tolist(), round(p.length_m, 3)
([[0.0, 0.0, 20.0], [100.0, 0.0, 20.0]], 100.0)
"""

from .api import PlanCache, plan, warm_up
from .config import PAPER_ANGLES_DEG, PLANNERS, PlannerConfig
from .errors import NoPathError, PlanningError, ScenarioError, VerificationError
from .free import free_point
from .io import load_plan, load_scenario, save_plan, save_scenario
from .result import Plan, path_length
from .scenario import Obstacle, Origin, Scenario, scenario_from_geojson

__all__ = [
    "PAPER_ANGLES_DEG",
    "PLANNERS",
    "NoPathError",
    "Obstacle",
    "Origin",
    "Plan",
    "PlanCache",
    "PlannerConfig",
    "PlanningError",
    "Scenario",
    "ScenarioError",
    "VerificationError",
    "free_point",
    "load_plan",
    "load_scenario",
    "path_length",
    "plan",
    "save_plan",
    "save_scenario",
    "scenario_from_geojson",
    "warm_up",
]
