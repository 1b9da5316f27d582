"""The planner's one entry point: ``plan(scenario, config) -> Plan``."""

from __future__ import annotations

from .config import PlannerConfig
from .errors import NoPathError
from .result import Plan
from .scenario import Scenario

__all__ = ["plan"]


def plan(scenario: Scenario, config: PlannerConfig | None = None) -> Plan:
    """Plan a verified path for ``scenario`` (work in progress: only the obstacle-free case)."""
    config = config or PlannerConfig()
    if scenario.obstacles:
        raise NoPathError("planner core under construction")
    return Plan(waypoints=[scenario.start, scenario.target], planner=config.planner,
                origin=scenario.origin, scenario_name=scenario.name)
