"""The planner's output: a Plan (waypoints in local ENU metres, its length and statistics)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .checks import describe
from .errors import ScenarioError
from .geodesy import enu_to_wgs84
from .limits import MAX_WAYPOINTS, points
from .scenario import Origin

__all__ = ["Plan", "jsonable", "path_length"]


def path_length(waypoints: np.ndarray) -> float:
    """Sum of the Euclidean lengths of the segments of an (N, D) path, in metres."""
    w = np.asarray(waypoints, dtype=float)
    if len(w) < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(w, axis=0), axis=1).sum())


@dataclass(frozen=True, kw_only=True, eq=False)
class Plan:
    """A planned path. ``waypoints`` is (N, 3) ENU metres, first the start, last the target.

    ``stats`` holds what the planner measured (iterations, planes tried, time_s, ...).
    ``origin`` is copied from the scenario so that the plan alone can be turned into a mission.
    Waypoints are within :mod:`planner.limits` (at most ``MAX_WAYPOINTS``).
    """

    waypoints: np.ndarray
    planner: str
    stats: Mapping[str, Any] = field(default_factory=dict)
    origin: Origin | None = None
    scenario_name: str = ""
    length_m: float = field(init=False)

    def __post_init__(self) -> None:
        w = points(self.waypoints, "plan", "waypoint", dim=3,
                   max_count=MAX_WAYPOINTS, count_name="MAX_WAYPOINTS")
        if len(w) < 2:
            raise ScenarioError(f"plan: waypoints must be at least 2 [x, y, z], got {len(w)}")
        if not isinstance(self.planner, str):
            raise ScenarioError(f"plan: planner must be a string, got {describe(self.planner)}")
        if not isinstance(self.scenario_name, str):
            raise ScenarioError(f"plan: scenario must be a string, got "
                                f"{describe(self.scenario_name)}")
        if not isinstance(self.stats, Mapping):
            raise ScenarioError(f"plan: stats must be an object, got {describe(self.stats)}")
        if self.origin is not None and not isinstance(self.origin, Origin):
            raise ScenarioError(f"plan: origin must be an Origin, got {describe(self.origin)}")
        w.setflags(write=False)
        object.__setattr__(self, "waypoints", w)
        object.__setattr__(self, "stats", dict(self.stats))
        object.__setattr__(self, "length_m", path_length(w))

    def waypoints_wgs84(self) -> np.ndarray:
        """(N, 3) [lat_deg, lon_deg, alt_rel_m]: the ENU "up" is kept as the altitude above the
        origin (MAVLink frame 6), not the ellipsoidal height of the tangent plane."""
        if self.origin is None:
            raise ScenarioError("plan: no geographic origin, so no WGS84 waypoints")
        return enu_to_wgs84(self.waypoints, self.origin)

    def to_dict(self) -> dict:
        d: dict[str, Any] = {
            "scenario": self.scenario_name,
            "planner": self.planner,
            "length_m": self.length_m,
            "waypoints": self.waypoints.tolist(),
        }
        if self.origin is not None:
            d["origin"] = self.origin.to_dict()
            d["waypoints_wgs84"] = self.waypoints_wgs84().tolist()
        d["stats"] = jsonable(self.stats)
        return d

    @classmethod
    def from_dict(cls, d: Any) -> Plan:
        if not isinstance(d, Mapping):
            raise ScenarioError(f"plan: expected a JSON object, got {type(d).__name__}")
        for key in ("waypoints", "planner"):
            if key not in d:
                raise ScenarioError(f"plan: missing field {key!r}")
        origin = d.get("origin")
        stats = d.get("stats")
        scenario = d.get("scenario")
        return cls(waypoints=d["waypoints"], planner=d["planner"],
                   stats={} if stats is None else stats,
                   scenario_name="" if scenario is None else scenario,
                   origin=None if origin is None else Origin.from_dict(origin))


def jsonable(v: Any, *, digits: int | None = None) -> Any:
    """``v`` with numpy values made plain and non-finite floats made None (JSON has neither);
    floats rounded to ``digits`` when given."""
    if isinstance(v, Mapping):
        return {str(k): jsonable(x, digits=digits) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [jsonable(x, digits=digits) for x in v]
    if isinstance(v, np.ndarray):
        return jsonable(v.tolist(), digits=digits)
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, (np.floating, float)):
        f = float(v)
        if not math.isfinite(f):
            return None
        return f if digits is None else round(f, digits)
    return v
