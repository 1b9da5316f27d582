"""blovl's planner: pure computation from a Scenario to a verified Plan.

>>> from planner import Scenario, plan, PlannerConfig
>>> s = Scenario(start=[0, 0, 20], target=[100, 0, 20])
>>> p = plan(s, PlannerConfig(planner="blovl3d"))
>>> p.waypoints.tolist(), round(p.length_m, 3)
([[0.0, 0.0, 20.0], [100.0, 0.0, 20.0]], 100.0)
"""

from . import limits
from .api import PlanCache, plan, warm_up
from .config import PAPER_ANGLES_DEG, PLANNERS, PlannerConfig
from .errors import (
    ConfigError,
    InputError,
    NoPathError,
    OutputFileError,
    PlanFileError,
    PlanningError,
    PlanningLimitError,
    ScenarioError,
    VerificationError,
)
from .free import free_point
from .geojson import geojson_document, path_from_geojson, scenario_from_geojson
from .io import check_output_path, load_plan, load_scenario, save_plan, save_scenario
from .progress import Progress
from .result import Plan, path_length
from .scenario import Obstacle, Origin, Scenario

__all__ = [
    "PAPER_ANGLES_DEG",
    "PLANNERS",
    "ConfigError",
    "InputError",
    "NoPathError",
    "Obstacle",
    "Origin",
    "OutputFileError",
    "Plan",
    "PlanCache",
    "PlanFileError",
    "PlannerConfig",
    "PlanningError",
    "PlanningLimitError",
    "Progress",
    "Scenario",
    "ScenarioError",
    "VerificationError",
    "check_output_path",
    "free_point",
    "geojson_document",
    "limits",
    "load_plan",
    "load_scenario",
    "path_from_geojson",
    "path_length",
    "plan",
    "save_plan",
    "save_scenario",
    "scenario_from_geojson",
    "warm_up",
]
