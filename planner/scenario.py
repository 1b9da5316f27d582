"""Scenario model: obstacles, start, target and constraints, with validation.

A scenario is local east/north/up metres around an optional geographic origin. Every obstacle is a
vertical prism over a simple polygon footprint (convex or not) from ``base`` to ``top``.

>>> s = Scenario.from_dict({"start": [0, 0, 20], "target": [100, 0, 20], "obstacles": [
...     {"id": 1, "footprint": [[40, -10], [60, -10], [60, 10], [40, 10]], "base": 0, "top": 50}]})
>>> len(s.obstacles), s.obstacles[0].top
(1, 50.0)
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import shapely
from shapely.geometry import Polygon

from .checks import describe, is_number
from .errors import ScenarioError
from .limits import (
    MAX_FOOTPRINT_VERTICES,
    MAX_OBSTACLES,
    altitude_m,
    at_most,
    clearance_m,
    latitude_deg,
    longitude_deg,
    offset_m,
    points,
    slope_deg,
)

__all__ = ["DEFAULT_CLEARANCE", "DEFAULT_MIN_ALT", "Obstacle", "Origin", "Scenario"]

DEFAULT_MIN_ALT = 0.0
DEFAULT_CLEARANCE = 0.0


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return repr(v) if not math.isfinite(v) else f"{v:g}"
    if isinstance(v, (list, tuple, np.ndarray)):
        return "(" + ", ".join(_fmt(float(x)) if is_number(x) else repr(x) for x in v) + ")"
    return repr(v)


def _label(oid: Any) -> str:
    """An obstacle id as it appears in messages: short, one line, whatever it is."""
    if isinstance(oid, str) and len(oid) <= 60 and oid.isprintable():
        return oid
    if isinstance(oid, (int, np.integer)) and not isinstance(oid, bool) and abs(int(oid)) < 10**30:
        return str(int(oid))
    return describe(oid)


def _point3(value: Any, what: str) -> np.ndarray:
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if not isinstance(value, (list, tuple)) or len(value) != 3:
        raise ScenarioError(f"{what}: expected [x, y, z] in metres, got {describe(value)}")
    arr = np.array([offset_m(value[0], f"{what}[0]"), offset_m(value[1], f"{what}[1]"),
                    altitude_m(value[2], f"{what}[2]")], dtype=float)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, kw_only=True)
class Origin:
    """Geographic origin of the local ENU frame: WGS84 degrees, ``alt_m`` metres AMSL of the ground."""

    lat_deg: float
    lon_deg: float
    alt_m: float = 0.0

    def __post_init__(self) -> None:
        lat = latitude_deg(self.lat_deg, "origin.lat")
        lon = longitude_deg(self.lon_deg, "origin.lon")
        alt = altitude_m(self.alt_m, "origin.alt")
        object.__setattr__(self, "lat_deg", lat)
        object.__setattr__(self, "lon_deg", lon)
        object.__setattr__(self, "alt_m", alt)

    @classmethod
    def from_dict(cls, d: Any) -> Origin:
        if not isinstance(d, Mapping):
            raise ScenarioError(f"origin: expected an object with lat, lon, alt, got "
                                f"{describe(d)}")
        for key in ("lat", "lon"):
            if key not in d:
                raise ScenarioError(f"origin: missing field {key!r}")
        return cls(lat_deg=d["lat"], lon_deg=d["lon"], alt_m=d.get("alt", 0.0))

    def to_dict(self) -> dict:
        return {"lat": self.lat_deg, "lon": self.lon_deg, "alt": self.alt_m}


@dataclass(frozen=True, kw_only=True, eq=False)
class Obstacle:
    """A vertical prism: a simple polygon ``footprint`` (N, 2) extruded from ``base`` to ``top``.

    The footprint may be given in any vertex order, closed or not; it is stored counter-clockwise
    and not closed. Non-convex footprints are valid. Vertices, ``base`` and ``top`` are within
    :mod:`planner.limits`; at most ``MAX_FOOTPRINT_VERTICES`` vertices.
    """

    id: int | str
    footprint: np.ndarray
    base: float
    top: float
    polygon: Polygon = field(init=False, repr=False)

    def __post_init__(self) -> None:
        oid = self.id
        if isinstance(oid, (bool, np.bool_)) or not isinstance(oid, (int, str, np.integer)):
            raise ScenarioError(f"obstacle {describe(oid)}: id must be an integer or a string")
        if isinstance(oid, np.integer):
            oid = int(oid)
            object.__setattr__(self, "id", oid)
        name = f"obstacle {_label(oid)}"
        base = altitude_m(self.base, f"{name}: base")
        top = altitude_m(self.top, f"{name}: top")
        if top <= base:
            raise ScenarioError(f"{name}: top {top:g} must be above base {base:g}")
        raw = self.footprint
        # a closed ring repeats its first vertex: one more than the limit is allowed for it
        if isinstance(raw, (Sequence, np.ndarray)) and not isinstance(raw, (str, bytes)) and \
                len(raw) > MAX_FOOTPRINT_VERTICES + 1:
            at_most(len(raw), MAX_FOOTPRINT_VERTICES, name, "footprint vertices",
                    "MAX_FOOTPRINT_VERTICES")
        arr = points(raw, name, "footprint vertex", dim=2, plural="footprint vertices",
                     max_count=MAX_FOOTPRINT_VERTICES + 1, count_name="MAX_FOOTPRINT_VERTICES")
        # Drop a closing vertex and consecutive repeats: they carry no shape.
        clean: list[tuple[float, float]] = []
        for p in map(tuple, arr.tolist()):
            if not clean or p != clean[-1]:
                clean.append(p)
        if len(clean) > 1 and clean[0] == clean[-1]:
            clean.pop()
        at_most(len(clean), MAX_FOOTPRINT_VERTICES, name, "footprint vertices",
                "MAX_FOOTPRINT_VERTICES")
        if len(clean) < 3:
            raise ScenarioError(f"{name}: footprint needs at least 3 distinct vertices, got {len(clean)}")
        poly = Polygon(clean)
        arr = np.asarray(clean)
        if np.linalg.matrix_rank(arr - arr.mean(axis=0), tol=1e-9) < 2:
            raise ScenarioError(f"{name}: footprint has zero area (its vertices are collinear)")
        if not poly.is_valid:
            reason = shapely.is_valid_reason(poly)
            raise ScenarioError(f"{name}: footprint is not a simple polygon ({reason})")
        if poly.area <= 0.0:
            raise ScenarioError(f"{name}: footprint has zero area")
        poly = counter_clockwise(poly)
        fp = np.asarray(poly.exterior.coords, dtype=float)[:-1]
        fp.setflags(write=False)
        object.__setattr__(self, "footprint", fp)
        object.__setattr__(self, "base", base)
        object.__setattr__(self, "top", top)
        object.__setattr__(self, "polygon", poly)

    @classmethod
    def from_dict(cls, d: Any, index: int = 0) -> Obstacle:
        if not isinstance(d, Mapping):
            raise ScenarioError(f"obstacles[{index}]: expected an object, got {describe(d)}")
        oid = d.get("id", index)
        for key in ("footprint", "top"):
            if key not in d:
                raise ScenarioError(f"obstacle {_label(oid)}: missing field {key!r}")
        return cls(id=oid, footprint=d["footprint"], base=d.get("base", 0.0), top=d["top"])

    def to_dict(self) -> dict:
        return {"id": self.id, "footprint": self.footprint.tolist(), "base": self.base,
                "top": self.top}

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Obstacle):
            return NotImplemented
        return (self.id == other.id and self.base == other.base and self.top == other.top
                and self.footprint.shape == other.footprint.shape
                and bool(np.all(self.footprint == other.footprint)))

    __hash__ = None  # type: ignore[assignment]


def counter_clockwise(poly: Polygon) -> Polygon:
    """The polygon with its exterior counter-clockwise (shapely < 2.1 lacks orient_polygons)."""
    if hasattr(shapely, "orient_polygons"):
        return shapely.orient_polygons(poly)
    return shapely.geometry.polygon.orient(poly, 1.0)


def point_prism_distance(points: np.ndarray, obstacles: Sequence[Obstacle]) -> np.ndarray:
    """Euclidean distance (M, K) from each 3D point to each solid prism (0 inside).

    A prism is the product of its footprint and the interval [base, top], so the squared
    distance is the squared horizontal distance to the footprint plus the squared vertical
    distance to the interval.
    """
    pts = np.atleast_2d(np.asarray(points, dtype=float))
    if not obstacles:
        return np.zeros((len(pts), 0))
    polys = np.array([o.polygon for o in obstacles], dtype=object)
    base = np.array([o.base for o in obstacles])
    top = np.array([o.top for o in obstacles])
    p2 = shapely.points(pts[:, :2])
    dh = shapely.distance(p2[:, None], polys[None, :])
    z = pts[:, 2:3]
    dz = np.maximum(0.0, np.maximum(base[None, :] - z, z - top[None, :]))
    return np.hypot(dh, dz)


@dataclass(frozen=True, kw_only=True, eq=False)
class Scenario:
    """A planning problem in local ENU metres.

    ``clearance`` is the distance the path keeps from every obstacle; ``min_alt``/``max_alt``
    bound its altitude (``max_alt`` None: no upper bound). ``max_climb_deg`` and
    ``max_descent_deg`` bound the angle of every segment above and below the horizontal,
    degrees in (0, 90] (None: no limit; each applies on its own). Every value is within
    :mod:`planner.limits` (at most ``MAX_OBSTACLES`` obstacles).

    A climb limit that the start and the target cannot meet at all (a target above the start
    with no room to climb to it) is not an input error: the planner says that no path exists.

    >>> s = Scenario(start=[0, 0, 20], target=[100, 0, 40], max_climb_deg=30)
    >>> s.max_climb_deg, s.max_descent_deg, s.to_dict()["max_climb_deg"]
    (30.0, None, 30.0)
    """

    start: np.ndarray
    target: np.ndarray
    obstacles: tuple[Obstacle, ...] = ()
    clearance: float = DEFAULT_CLEARANCE
    min_alt: float = DEFAULT_MIN_ALT
    max_alt: float | None = None
    max_climb_deg: float | None = None
    max_descent_deg: float | None = None
    name: str = "scenario"
    origin: Origin | None = None

    def __post_init__(self) -> None:
        start = _point3(self.start, "start")
        target = _point3(self.target, "target")
        clearance = clearance_m(self.clearance, "clearance")
        min_alt = altitude_m(self.min_alt, "min_alt")
        max_alt = None if self.max_alt is None else altitude_m(self.max_alt, "max_alt")
        if max_alt is not None and max_alt <= min_alt:
            raise ScenarioError(f"max_alt: {max_alt:g} must be above min_alt {min_alt:g}")
        climb = None if self.max_climb_deg is None else slope_deg(self.max_climb_deg,
                                                                   "max_climb_deg")
        descent = None if self.max_descent_deg is None else slope_deg(self.max_descent_deg,
                                                                       "max_descent_deg")
        if not isinstance(self.name, str):
            raise ScenarioError(f"name: expected a string, got {describe(self.name)}")
        if self.origin is not None and not isinstance(self.origin, Origin):
            raise ScenarioError(f"origin: expected an Origin, got {describe(self.origin)}")
        if isinstance(self.obstacles, (str, bytes, Mapping)) or \
                not isinstance(self.obstacles, Iterable):
            raise ScenarioError(f"obstacles: expected a sequence of Obstacle objects, got "
                                f"{describe(self.obstacles)}")
        obstacles = tuple(self.obstacles)
        at_most(len(obstacles), MAX_OBSTACLES, "obstacles", "obstacles", "MAX_OBSTACLES")
        for o in obstacles:
            if not isinstance(o, Obstacle):
                raise ScenarioError(f"obstacles: expected Obstacle objects, got {describe(o)}")
        seen: set = set()
        for o in obstacles:
            if o.id in seen:
                raise ScenarioError(f"obstacle {_label(o.id)}: duplicate id")
            seen.add(o.id)
        for label, p in (("start", start), ("target", target)):
            z = float(p[2])
            if z < min_alt or (max_alt is not None and z > max_alt):
                hi = "inf" if max_alt is None else f"{max_alt:g}"
                raise ScenarioError(
                    f"{label} {_fmt(p)}: altitude {z:g} m is outside [min_alt, max_alt] = "
                    f"[{min_alt:g}, {hi}]")
        if obstacles:
            d = point_prism_distance(np.stack([start, target]), obstacles)
            for row, label, p in ((0, "start", start), (1, "target", target)):
                k = int(np.argmin(d[row]))
                if clearance == 0.0:
                    # on a face is allowed; inside any of the obstacles it touches is not
                    inside = [j for j in np.nonzero(d[row] <= 0.0)[0]
                              if _strictly_inside(p, obstacles[j])]
                    if inside:
                        k = int(inside[0])
                if d[row, k] < clearance or (clearance == 0.0 and d[row, k] <= 0.0
                                             and _strictly_inside(p, obstacles[k])):
                    what = "inside" if d[row, k] == 0.0 else f"{d[row, k]:.2f} m from"
                    raise ScenarioError(
                        f"{label} {_fmt(p)} is {what} obstacle {_label(obstacles[k].id)}, "
                        f"closer than the clearance {clearance:g} m")
        object.__setattr__(self, "start", start)
        object.__setattr__(self, "target", target)
        object.__setattr__(self, "clearance", clearance)
        object.__setattr__(self, "min_alt", min_alt)
        object.__setattr__(self, "max_alt", max_alt)
        object.__setattr__(self, "max_climb_deg", climb)
        object.__setattr__(self, "max_descent_deg", descent)
        object.__setattr__(self, "obstacles", obstacles)

    # -- dict / JSON form (ARCHITECTURE.md) ---------------------------------------------------

    @classmethod
    def from_dict(cls, d: Any) -> Scenario:
        """Build from the JSON object of ARCHITECTURE.md (unknown keys are ignored)."""
        if not isinstance(d, Mapping):
            raise ScenarioError(f"scenario: expected a JSON object, got {type(d).__name__}")
        for key in ("start", "target", "obstacles"):
            if key not in d:
                raise ScenarioError(f"scenario: missing field {key!r}")
        obs = d["obstacles"]
        if not isinstance(obs, list):
            raise ScenarioError(f"obstacles: expected a list, got {type(obs).__name__}")
        at_most(len(obs), MAX_OBSTACLES, "obstacles", "obstacles", "MAX_OBSTACLES")
        origin = d.get("origin")
        return cls(
            name=d.get("name", "scenario"),
            origin=None if origin is None else Origin.from_dict(origin),
            start=d["start"],
            target=d["target"],
            clearance=d.get("clearance", DEFAULT_CLEARANCE),
            min_alt=d.get("min_alt", DEFAULT_MIN_ALT),
            max_alt=d.get("max_alt"),
            max_climb_deg=d.get("max_climb_deg"),
            max_descent_deg=d.get("max_descent_deg"),
            obstacles=tuple(Obstacle.from_dict(o, i) for i, o in enumerate(obs)),
        )

    def to_dict(self) -> dict:
        """The scenario as the JSON object :meth:`from_dict` reads; the optional fields
        (``origin``, ``max_alt``, ``max_climb_deg``, ``max_descent_deg``) only when set."""
        d: dict[str, Any] = {"name": self.name}
        if self.origin is not None:
            d["origin"] = self.origin.to_dict()
        d["start"] = self.start.tolist()
        d["target"] = self.target.tolist()
        d["clearance"] = self.clearance
        d["min_alt"] = self.min_alt
        if self.max_alt is not None:
            d["max_alt"] = self.max_alt
        if self.max_climb_deg is not None:
            d["max_climb_deg"] = self.max_climb_deg
        if self.max_descent_deg is not None:
            d["max_descent_deg"] = self.max_descent_deg
        d["obstacles"] = [o.to_dict() for o in self.obstacles]
        return d

    def replace(self, **changes: Any) -> Scenario:
        """A copy with some fields changed (validated again)."""
        fields = {"start": self.start, "target": self.target, "obstacles": self.obstacles,
                  "clearance": self.clearance, "min_alt": self.min_alt, "max_alt": self.max_alt,
                  "max_climb_deg": self.max_climb_deg, "max_descent_deg": self.max_descent_deg,
                  "name": self.name, "origin": self.origin}
        fields.update(changes)
        return Scenario(**fields)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Scenario):
            return NotImplemented
        return self.to_dict() == other.to_dict()

    __hash__ = None  # type: ignore[assignment]


def _strictly_inside(p: np.ndarray, o: Obstacle) -> bool:
    """With zero clearance a point on a face is allowed; only the open interior is forbidden."""
    if not (o.base < p[2] < o.top):
        return False
    return bool(shapely.contains_xy(o.polygon, p[0], p[1])) and \
        o.polygon.exterior.distance(shapely.Point(p[0], p[1])) > 0.0

