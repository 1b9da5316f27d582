"""blovl's planner: pure computation from a Scenario to a verified Plan.

>>> from planner import Scenario, plan, PlannerConfig
>>> s = Scenario(start=[0, 0, 20], target=[100, 0, 20])
>>> p = plan(s, PlannerConfig(planner="blovl3d"))
>>> p.waypoints.tolist(), round(p.length_m, 3)
([[0.0, 0.0, 20.0], [100.0, 0.0, 20.0]], 100.0)
"""

from .config import PAPER_ANGLES_DEG, PLANNERS, PlannerConfig
from .errors import NoPathError, PlanningError, ScenarioError, VerificationError
from .io import load_plan, load_scenario, save_plan, save_scenario
from .result import Plan, path_length
from .scenario import Obstacle, Origin, Scenario, scenario_from_geojson
from .api import plan

__all__ = [
    "PAPER_ANGLES_DEG", "PLANNERS", "PlannerConfig", "NoPathError", "PlanningError",
    "ScenarioError", "VerificationError", "load_plan", "load_scenario", "save_plan",
    "save_scenario", "Plan", "path_length", "Obstacle", "Origin", "Scenario",
    "scenario_from_geojson", "plan",
]
