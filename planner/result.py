"""The planner's output: a Plan (waypoints in local ENU metres, its length and statistics)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .checks import describe
from .errors import PlanFileError, ScenarioError
from .geodesy import enu_to_wgs84
from .limits import MAX_WAYPOINTS, points
from .scenario import Origin

__all__ = ["Plan", "PlanStats", "PlaneRecord", "jsonable", "path_length"]


def path_length(waypoints: np.ndarray) -> float:
    """Sum of the Euclidean lengths of the segments of an (N, D) path, in metres."""
    w = np.asarray(waypoints, dtype=float)
    if len(w) < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(w, axis=0), axis=1).sum())


def _vector(value: Any, n: int) -> tuple[float, ...] | None:
    """``value`` as n finite floats, or None."""
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):  # OverflowError: an int beyond any float
        return None
    if a.shape != (n,) or not np.all(np.isfinite(a)):
        return None
    return tuple(float(x) for x in a)


@dataclass(frozen=True, kw_only=True)
class PlaneRecord:
    """A plane a planner chose (or tried), as the picture draws it: the plane through ``origin``
    spanned by the unit vectors ``axis_u`` (along the base line) and ``axis_v``, over the
    rectangle ``extent_m`` = (u_min, u_max, v_min, v_max) of the path in it; ``angle_deg`` its
    rotation about the base line (None when not recorded)."""

    origin: tuple[float, float, float]
    axis_u: tuple[float, float, float]
    axis_v: tuple[float, float, float]
    extent_m: tuple[float, float, float, float]
    angle_deg: float | None = None

    def corners(self) -> np.ndarray:
        """The rectangle's corners (4, 3), ENU metres."""
        o, u, v = (np.asarray(x, dtype=float) for x in (self.origin, self.axis_u, self.axis_v))
        umin, umax, vmin, vmax = self.extent_m
        return np.array([o + a * u + b * v for a, b in
                         ((umin, vmin), (umax, vmin), (umax, vmax), (umin, vmax))])

    def to_dict(self) -> dict:
        d: dict[str, Any] = {"origin": list(self.origin), "axis_u": list(self.axis_u),
                             "axis_v": list(self.axis_v), "extent_m": list(self.extent_m)}
        if self.angle_deg is not None:
            d["angle_deg"] = self.angle_deg
        return d

    @classmethod
    def from_dict(cls, d: Any) -> PlaneRecord | None:
        """The record of a plane entry, or None for one that is not a valid plane (a plan file's
        stats are informative: a malformed plane is left out of the picture, not an error)."""
        if not isinstance(d, Mapping):
            return None
        parts = [_vector(d.get(k), n) for k, n in
                 (("origin", 3), ("axis_u", 3), ("axis_v", 3), ("extent_m", 4))]
        if any(p is None for p in parts):
            return None
        angle = d.get("angle_deg")
        angle = _vector([angle], 1) if angle is not None else None
        o, u, v, e = parts
        return cls(origin=o, axis_u=u, axis_v=v, extent_m=e,
                   angle_deg=None if angle is None else angle[0])


#: PlanStats' whole-number fields.
_COUNTS = ("iterations", "planes_tried", "core_calls", "failed_planes", "pruned_planes",
           "obstacles")
#: PlanStats' fields of seconds or metres (None where not measured).
_MEASURES = ("time_s", "verify_time_s", "min_obstacle_distance_m")


@dataclass(frozen=True, kw_only=True)
class PlanStats:
    """What the planner measured, the plan's ``stats`` (in a plan file, its ``"stats"`` object).

    ``iterations`` the planner's steps (BLOVL3D: waypoints moved to; BLOVL: legs; taut3d: taut
    passes); ``planes_tried`` planes searched (taut3d: those through start and target), ``failed_planes`` those without a path, ``pruned_planes`` those given up as
    unable to win; ``core_calls`` Core or exact searches; ``planes`` the chosen planes, one per
    iteration (drawn by ``blovl plan --planes``); ``guard`` why the planner took a fallback, if
    it did; ``time_s`` planning seconds, ``verify_time_s`` the verification's;
    ``min_obstacle_distance_m`` the closest approach to an obstacle as the verification measured
    it (infinite when no obstacle is within 1 m beyond the clearance; null in JSON);
    ``angles_deg``, ``extension`` the configuration used; ``obstacles`` how many there were;
    ``extra`` anything else a planner or a plan file recorded (kept as it is).
    """

    iterations: int = 0
    planes_tried: int = 0
    core_calls: int = 0
    failed_planes: int = 0
    pruned_planes: int = 0
    planes: tuple[PlaneRecord, ...] = ()
    guard: str | None = None
    time_s: float | None = None
    verify_time_s: float | None = None
    min_obstacle_distance_m: float = math.inf
    angles_deg: tuple[float, ...] = ()
    extension: str = ""
    obstacles: int = 0
    extra: Mapping[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict:
        """The JSON object of a plan file (numbers plain, infinity as null)."""
        d: dict[str, Any] = {k: getattr(self, k) for k in _COUNTS + _MEASURES}
        d.update({"planes": [p.to_dict() for p in self.planes],
                  "angles_deg": list(self.angles_deg), "extension": self.extension})
        if self.guard is not None:
            d["guard"] = self.guard
        d.update({k: v for k, v in self.extra.items() if k not in d})
        return jsonable(d)

    @classmethod
    def from_dict(cls, d: Any, *, where: str = "plan: stats") -> PlanStats:
        """Stats from a planner's dict or a plan file's object; a known field of the wrong type
        is a PlanFileError naming it, malformed planes are left out (see PlaneRecord)."""
        if isinstance(d, PlanStats):
            return d
        if not isinstance(d, Mapping):
            raise PlanFileError(f"{where} must be an object, got {describe(d)}")
        d = {str(k): v for k, v in d.items()}
        kw: dict[str, Any] = {}
        for k in _COUNTS:
            if k in d:
                v = d.pop(k)
                if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
                    raise PlanFileError(f"{where}.{k} must be a whole number, got {describe(v)}")
                kw[k] = int(v)
        for k in _MEASURES:
            if k in d:
                v = d.pop(k)
                if v is None:
                    continue
                if isinstance(v, bool) or not isinstance(v, (int, float, np.number)):
                    raise PlanFileError(f"{where}.{k} must be a number, got {describe(v)}")
                try:
                    kw[k] = float(v)
                except OverflowError:  # an int beyond any float
                    raise PlanFileError(f"{where}.{k} must be a number of metres or seconds, "
                                        f"got {describe(v)}") from None
        if "planes" in d:
            raw = d.pop("planes")
            if not isinstance(raw, (list, tuple)):
                raise PlanFileError(f"{where}.planes must be a list, got {describe(raw)}")
            kw["planes"] = tuple(r for r in map(PlaneRecord.from_dict, raw) if r is not None)
        if "angles_deg" in d:
            raw = d.pop("angles_deg")
            angles = _vector(raw, len(raw)) if isinstance(raw, (list, tuple)) else None
            if angles is None:
                raise PlanFileError(f"{where}.angles_deg must be a list of numbers, got "
                                    f"{describe(raw)}")
            kw["angles_deg"] = angles
        for k in ("extension", "guard"):
            if k in d:
                v = d.pop(k)
                if v is None and k == "guard":
                    continue
                if not isinstance(v, str):
                    raise PlanFileError(f"{where}.{k} must be a string, got {describe(v)}")
                kw[k] = v
        return cls(**kw, extra=d)

    def replace(self, **changes: Any) -> PlanStats:
        """A copy with ``changes``."""
        return dataclasses.replace(self, **changes)


@dataclass(frozen=True, kw_only=True, eq=False)
class Plan:
    """A planned path. ``waypoints`` is (N, 3) ENU metres, first the start, last the target.

    ``stats`` is what the planner measured (:class:`PlanStats`; a mapping of its fields is
    converted).
    ``origin`` is copied from the scenario so that the plan alone can be turned into a mission.
    Waypoints are within :mod:`planner.limits` (at most ``MAX_WAYPOINTS``).
    """

    waypoints: np.ndarray
    planner: str
    stats: PlanStats = field(default_factory=PlanStats)
    origin: Origin | None = None
    scenario_name: str = ""
    length_m: float = field(init=False)

    def __post_init__(self) -> None:
        try:
            w = points(self.waypoints, "plan", "waypoint", dim=3,
                       max_count=MAX_WAYPOINTS, count_name="MAX_WAYPOINTS")
        except ScenarioError as exc:  # the limits' message, for a plan
            raise PlanFileError(str(exc)) from None
        if len(w) < 2:
            raise PlanFileError(f"plan: waypoints must be at least 2 [x, y, z], got {len(w)}")
        if not isinstance(self.planner, str):
            raise PlanFileError(f"plan: planner must be a string, got {describe(self.planner)}")
        if not isinstance(self.scenario_name, str):
            raise PlanFileError(f"plan: scenario must be a string, got "
                                f"{describe(self.scenario_name)}")
        stats = PlanStats.from_dict(self.stats)
        if self.origin is not None and not isinstance(self.origin, Origin):
            raise PlanFileError(f"plan: origin must be an Origin, got {describe(self.origin)}")
        w.setflags(write=False)
        object.__setattr__(self, "waypoints", w)
        object.__setattr__(self, "stats", stats)
        object.__setattr__(self, "length_m", path_length(w))

    def waypoints_wgs84(self) -> np.ndarray:
        """(N, 3) [lat_deg, lon_deg, alt_rel_m]: the ENU "up" is kept as the altitude above the
        origin (MAVLink frame 6), not the ellipsoidal height of the tangent plane."""
        if self.origin is None:
            raise PlanFileError("plan: no geographic origin, so no WGS84 waypoints")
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
        d["stats"] = self.stats.to_dict()
        return d

    @classmethod
    def from_dict(cls, d: Any) -> Plan:
        if not isinstance(d, Mapping):
            raise PlanFileError(f"plan: expected a JSON object, got {type(d).__name__}")
        for key in ("waypoints", "planner"):
            if key not in d:
                raise PlanFileError(f"plan: missing field {key!r}")
        origin = d.get("origin")
        stats = d.get("stats")
        scenario = d.get("scenario")
        try:
            origin = None if origin is None else Origin.from_dict(origin)
        except ScenarioError as exc:
            raise PlanFileError(f"plan: {exc}") from None
        return cls(waypoints=d["waypoints"], planner=d["planner"],
                   stats={} if stats is None else stats,
                   scenario_name="" if scenario is None else scenario, origin=origin)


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
