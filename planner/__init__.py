"""blovl's planner: pure computation from a Scenario to a verified Plan.

No sockets, processes, printing or environment; no module-level mutable state. Modules, bottom up:

- :mod:`planner.errors` (input errors per kind, no path, planner bug), :mod:`planner.limits`
  (the bounds of every input), :mod:`planner.checks` (the validation helpers the application
  shares)
- :mod:`planner.scenario` (the model, exact prism distances), :mod:`planner.geodesy` (ENU <->
  WGS84, the project's one convention), :mod:`planner.geojson` (GeoJSON in and out),
  :mod:`planner.io` (scenario and plan files, atomic writes, safe outputs), :mod:`planner.result`
  (``Plan``, ``PlanStats``), :mod:`planner.generate` (random scenarios)
- :mod:`planner.frames` (plane frames), :mod:`planner.sections` (inflation, cross-sections),
  :mod:`planner._kernels` (the 2D geometry: one implementation, compiled by numba or run as
  Python), :mod:`planner.visibility` (Core, BLOVL and the exact search on a plane)
- :mod:`planner.taut` (the 3D shortening pass), :mod:`planner.planners` (taut3d, the default;
  blovl2d, blovl3d, vg2d), :mod:`planner.verify` (the independent path
  verification), :mod:`planner.free` (the nearest point outside the clearance),
  :mod:`planner.api` (``plan``, ``PlanCache``, ``warm_up``), :mod:`planner.config` (options)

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
