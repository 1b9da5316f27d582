"""GeoJSON (RFC 7946) in and out: scenarios read from a FeatureCollection, plans written as one.

The project's one GeoJSON module; every position goes through :mod:`planner.geodesy`, so what
:func:`geojson_document` writes, :func:`scenario_from_geojson` and :func:`path_from_geojson`
read back to the same ENU metres (within micrometres):

- positions are ``[lon_deg, lat_deg]`` or ``[lon_deg, lat_deg, alt_rel_m]``, where ``alt_rel_m``
  is the altitude above the origin's ground (the planner's "up");
- a footprint vertex (x, y) is written at the latitude and longitude of the ENU point
  (x, y, 0) and read back as the point of that latitude and longitude with up 0;
- the start, the target and the path's waypoints carry their up as the third member.

No files are touched here: the functions take and give JSON values (``planner.io`` and
``mavlink_bridge.files`` read and write the files).

>>> from planner import Obstacle, Origin, Plan, Scenario
>>> o = Origin(lat_deg=47.397742, lon_deg=8.545594, alt_m=488.0)
>>> s = Scenario(start=[0, 0, 20], target=[300, 10, 40], origin=o, clearance=2.0, obstacles=[
...     Obstacle(id=1, footprint=[[100, -20], [140, -20], [140, 20], [100, 20]], base=0, top=80)])
>>> p = Plan(waypoints=[[0, 0, 20], [100, -25, 90], [300, 10, 40]], planner="x", origin=o)
>>> doc = geojson_document(p, scenario=s)
>>> [f["geometry"]["type"] for f in doc["features"]]
['LineString', 'Point', 'Point', 'Polygon']
>>> back = scenario_from_geojson(doc)
>>> back.obstacles[0].footprint.round(6).tolist(), back.target.round(6).tolist()
([[100.0, -20.0], [140.0, -20.0], [140.0, 20.0], [100.0, 20.0]], [300.0, 10.0, 40.0])
>>> from planner.geodesy import wgs84_to_enu
>>> wgs84_to_enu(path_from_geojson(doc), o).round(6).tolist()[1]
[100.0, -25.0, 90.0]
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from .checks import describe, expect_list, expect_object, is_number
from .errors import PlanFileError, ScenarioError
from .geodesy import enu_to_wgs84, wgs84_to_enu
from .limits import (
    MAX_FOOTPRINT_VERTICES,
    MAX_OBSTACLES,
    altitude_m,
    at_most,
    latitude_deg,
    longitude_deg,
)
from .scenario import DEFAULT_CLEARANCE, DEFAULT_MIN_ALT, Obstacle, Origin, Scenario, _label

if TYPE_CHECKING:
    from .result import Plan

__all__ = ["geojson_document", "path_from_geojson", "scenario_from_geojson"]


# -- reading a scenario -----------------------------------------------------------------------

def _feature_height_props(props: Mapping, fid: str) -> tuple[Any, Any]:
    if "top" in props:
        top, base = props["top"], props.get("base", 0.0)
    elif "height" in props:
        top, base = props["height"], props.get("min_height", 0.0)
    else:
        raise ScenarioError(f"obstacle {fid}: missing property 'height' (or 'top')")

    def num(v: Any) -> Any:  # OSM exports often carry heights as numeric strings
        if isinstance(v, str) and len(v) <= 64:
            try:
                return float(v)
            except ValueError:
                return v  # rejected with its value by Obstacle
        return v

    return num(base), num(top)


def _lonlat(ring: Any, fid: str) -> np.ndarray:
    """(N, 2) [lon, lat] degrees of a GeoJSON linear ring, each checked (numbers, in range)."""
    if not isinstance(ring, list):
        raise ScenarioError(f"obstacle {fid}: a ring must be a list of [lon, lat], got "
                            f"{describe(ring)}")
    if len(ring) > MAX_FOOTPRINT_VERTICES + 1:  # a closed ring repeats its first position
        at_most(len(ring), MAX_FOOTPRINT_VERTICES, f"obstacle {fid}", "footprint vertices",
                "MAX_FOOTPRINT_VERTICES")
    out = np.empty((len(ring), 2))
    for j, p in enumerate(ring):
        # an altitude as third member is allowed by RFC 7946 (and ignored: the prism has its own)
        if not isinstance(p, list) or len(p) not in (2, 3):
            raise ScenarioError(f"obstacle {fid}: position {j} must be [lon, lat], got "
                                f"{describe(p)}")
        out[j, 0] = longitude_deg(p[0], f"obstacle {fid}: position {j} lon")
        out[j, 1] = latitude_deg(p[1], f"obstacle {fid}: position {j} lat")
    return out


def scenario_from_geojson(obj: Any, *, origin: Origin | None = None, **overrides: Any) -> Scenario:
    """Build a scenario from a GeoJSON FeatureCollection ([lon, lat] positions, RFC 7946).

    Polygon and MultiPolygon features are obstacles, with ``height``/``min_height`` or
    ``top``/``base`` properties in metres (holes are ignored: a courtyard is not flyable).
    Point features with property ``role`` = ``"start"`` or ``"target"`` give those points as
    [lon, lat, alt above the origin]. LineStrings (a path, as in an exported plan) are skipped.
    Scenario fields (``name``, ``clearance``, ``min_alt``, ``max_alt``, ``max_climb_deg``,
    ``max_descent_deg``, ``origin``) may be given in the collection's top-level ``properties``
    member and are overridden by keyword arguments. Positions are converted to ENU around
    ``origin`` (:func:`planner.geodesy.wgs84_to_enu`, footprints at up 0); without one, around
    the mean of the obstacle vertices at altitude 0.

    Every position is checked (numbers, latitudes and longitudes in range, at most
    ``MAX_FOOTPRINT_VERTICES`` per ring and ``MAX_OBSTACLES`` polygons) before geodesy, and the
    ENU result against :mod:`planner.limits`; anything else is a ScenarioError.
    """
    if not isinstance(obj, Mapping) or obj.get("type") != "FeatureCollection":
        raise ScenarioError("geojson: expected a FeatureCollection")
    feats = obj.get("features")
    if not isinstance(feats, list):
        raise ScenarioError("geojson: 'features' must be a list")
    top_props = obj.get("properties")
    if top_props is None:
        top_props = {}
    if not isinstance(top_props, Mapping):
        raise ScenarioError(f"geojson: 'properties' must be an object, got {describe(top_props)}")
    props = dict(top_props)
    props.update({k: v for k, v in overrides.items() if v is not None})
    if origin is not None and not isinstance(origin, Origin):
        raise ScenarioError(f"origin: expected an Origin, got {describe(origin)}")
    if origin is None and props.get("origin") is not None:
        origin = props["origin"] if isinstance(props["origin"], Origin) else \
            Origin.from_dict(props["origin"])

    rings: list[tuple[Any, np.ndarray, Any, Any]] = []
    points_: dict[str, tuple[float, float, Any]] = {}
    for i, f in enumerate(feats):
        if not isinstance(f, Mapping) or not isinstance(f.get("geometry"), Mapping):
            raise ScenarioError(f"geojson: feature {i} has no geometry")
        fprops = f.get("properties")
        if fprops is None:
            fprops = {}
        if not isinstance(fprops, Mapping):
            raise ScenarioError(f"geojson: feature {i}: 'properties' must be an object, got "
                                f"{describe(fprops)}")
        geom = f["geometry"]
        gtype, coords = geom.get("type"), geom.get("coordinates")
        if gtype == "Point":
            role = fprops.get("role")
            if isinstance(role, str) and role in ("start", "target"):
                if not isinstance(coords, list) or len(coords) != 3:
                    raise ScenarioError(f"geojson: {role} point needs [lon, lat, alt], got "
                                        f"{describe(coords)}")
                points_[role] = (longitude_deg(coords[0], f"geojson: {role} lon"),
                                 latitude_deg(coords[1], f"geojson: {role} lat"),
                                 altitude_m(coords[2], f"geojson: {role} alt"))
            continue
        if gtype in ("LineString", "MultiLineString"):
            continue  # a path, e.g. of an exported plan: not an obstacle
        fid = fprops.get("id", f.get("id", i))
        if isinstance(fid, (bool, float)) or not isinstance(fid, (int, str)):
            raise ScenarioError(f"geojson: feature {i}: id must be an integer or a string, got "
                                f"{describe(fid)}")
        label = _label(fid)
        if gtype == "Polygon":
            parts = [coords]
        elif gtype == "MultiPolygon":
            parts = coords
        else:
            raise ScenarioError(f"obstacle {label}: unsupported geometry type {describe(gtype)}")
        base, top = _feature_height_props(fprops, label)
        if not isinstance(parts, list):
            raise ScenarioError(f"obstacle {label}: malformed coordinates")
        for k, part in enumerate(parts):
            if not isinstance(part, list) or not part or not isinstance(part[0], list):
                raise ScenarioError(f"obstacle {label}: malformed polygon coordinates")
            pid = fid if len(parts) == 1 else f"{label}-{k}"
            at_most(len(rings) + 1, MAX_OBSTACLES, "geojson", "polygons", "MAX_OBSTACLES")
            rings.append((pid, _lonlat(part[0], _label(pid)), base, top))

    for role in ("start", "target"):
        if role not in points_ and role not in props:
            raise ScenarioError(f"geojson: missing {role} (a Point feature with role {role!r})")

    if origin is None:
        if not rings:
            raise ScenarioError("geojson: no obstacles and no origin to place the frame")
        # the mean of the distinct vertices (a closed ring repeats its first one)
        allpts = np.concatenate([r[:-1] if len(r) > 1 and np.array_equal(r[0], r[-1]) else r
                                 for _, r, _, _ in rings])
        origin = Origin(lat_deg=float(allpts[:, 1].mean()), lon_deg=float(allpts[:, 0].mean()),
                        alt_m=0.0)

    # every footprint vertex (at up 0), then the start and target points, converted at once
    roles = [role for role in ("start", "target") if role in points_]
    sizes = [len(r) for _, r, _, _ in rings]
    lla = np.zeros((sum(sizes) + len(roles), 3))
    if rings:
        lla[:sum(sizes), :2] = np.concatenate([r for _, r, _, _ in rings])[:, ::-1]
    for j, role in enumerate(roles):
        lon, lat, alt = points_[role]
        lla[sum(sizes) + j] = (lat, lon, alt)
    with np.errstate(all="ignore"):  # the limits below judge the result
        enu = wgs84_to_enu(lla, origin)
    bounds = np.cumsum([0, *sizes])
    obstacles = [Obstacle(id=fid, footprint=enu[bounds[k]:bounds[k + 1], :2], base=base, top=top)
                 for k, (fid, _, base, top) in enumerate(rings)]
    ends_enu = dict(zip(roles, enu[bounds[-1]:]))

    def endpoint(role: str) -> Any:
        if role in ends_enu:
            e, n, _ = ends_enu[role]
            return [float(e), float(n), points_[role][2]]
        return props[role]

    return Scenario(
        name=props.get("name", "geojson"),
        origin=origin,
        start=endpoint("start"),
        target=endpoint("target"),
        clearance=props.get("clearance", DEFAULT_CLEARANCE),
        min_alt=props.get("min_alt", DEFAULT_MIN_ALT),
        max_alt=props.get("max_alt"),
        max_climb_deg=props.get("max_climb_deg"),
        max_descent_deg=props.get("max_descent_deg"),
        obstacles=tuple(obstacles),
    )


# -- writing a plan (and its scenario) --------------------------------------------------------

def _ring_lonlat(footprint_enu: np.ndarray, origin: Origin) -> list[list[float]]:
    pts = np.column_stack([footprint_enu, np.zeros(len(footprint_enu))])
    ring = [[float(lon), float(lat)] for lat, lon, _ in enu_to_wgs84(pts, origin)]
    return [*ring, ring[0]]  # closed; the footprint is counter-clockwise, and so is the ring


def geojson_document(plan: Plan, *, scenario: Scenario | None = None,
                     origin: Origin | None = None) -> dict:
    """A FeatureCollection: the path (LineString, [lon, lat, alt above the origin]), start and
    target points, and the scenario's obstacles (Polygons with ``base``/``top`` in metres).

    Parameters
    ----------
    plan : a :class:`planner.Plan` (``waypoints`` (N, 3) ENU metres, ``origin``).
    scenario : its :class:`planner.Scenario`, whose obstacles and fields (name, clearance,
        min_alt, max_alt, max_climb_deg, max_descent_deg) are written too.
    origin : overrides ``plan.origin`` (then ``scenario.origin``).

    The start/target points and obstacles use the conventions of :func:`scenario_from_geojson`
    (which reads polygons and points, not the path line), so the scenario is read back from the
    same document; :func:`path_from_geojson` reads the path.
    """
    o = origin or plan.origin or (scenario.origin if scenario is not None else None)
    if o is None:
        raise PlanFileError("geojson: the plan has no geographic origin")
    lla = enu_to_wgs84(np.asarray(plan.waypoints, dtype=float), o)
    coords = [[float(lon), float(lat), float(alt)] for lat, lon, alt in lla]
    feats: list[dict] = [
        {"type": "Feature", "properties": {"kind": "path", "planner": plan.planner,
                                           "length_m": float(plan.length_m),
                                           "altitude": "metres above the origin"},
         "geometry": {"type": "LineString", "coordinates": coords}},
        {"type": "Feature", "properties": {"role": "start"},
         "geometry": {"type": "Point", "coordinates": coords[0]}},
        {"type": "Feature", "properties": {"role": "target"},
         "geometry": {"type": "Point", "coordinates": coords[-1]}},
    ]
    props: dict[str, Any] = {"name": plan.scenario_name or "plan",
                             "origin": {"lat": o.lat_deg, "lon": o.lon_deg, "alt": o.alt_m}}
    if scenario is not None:
        props.update(name=scenario.name, clearance=scenario.clearance, min_alt=scenario.min_alt)
        for key in ("max_alt", "max_climb_deg", "max_descent_deg"):
            if getattr(scenario, key) is not None:
                props[key] = getattr(scenario, key)
        for ob in scenario.obstacles:
            feats.append({"type": "Feature",
                          "properties": {"id": ob.id, "base": ob.base, "top": ob.top},
                          "geometry": {"type": "Polygon",
                                       "coordinates": [_ring_lonlat(ob.footprint, o)]}})
    return {"type": "FeatureCollection", "properties": props, "features": feats}


# -- reading a plan's path --------------------------------------------------------------------

def _obj(v: Any, where: str) -> Mapping:
    return expect_object(v, where, PlanFileError)


def _list(v: Any, where: str) -> list:
    return expect_list(v, where, PlanFileError)


def _number(v: Any, where: str) -> float:
    if not is_number(v):
        raise PlanFileError(f"{where}: expected a number, got {describe(v)}")
    try:
        return float(v)
    except OverflowError:
        raise PlanFileError(f"{where}: {str(v)[:20]}... is too large a number") from None


def path_from_geojson(obj: Any, *, where: str = "geojson") -> np.ndarray:
    """(N, 3) ``[lat_deg, lon_deg, alt_rel_m]`` of the first LineString of a FeatureCollection
    (the path :func:`geojson_document` writes); :func:`planner.geodesy.wgs84_to_enu` turns it
    into ENU metres. ``where`` (a file name) starts every error message."""
    doc = _obj(obj, where)
    for k, f in enumerate(_list(doc.get("features"), f"{where}: features")):
        g = _obj(_obj(f, f"{where}: feature {k}").get("geometry"), f"{where}: feature {k}")
        if g.get("type") == "LineString":
            rows = []
            for j, c in enumerate(_list(g.get("coordinates"), f"{where}: feature {k}")):
                if not isinstance(c, list) or len(c) != 3:
                    raise PlanFileError(f"{where}: feature {k} position {j}: expected "
                                        f"[lon, lat, alt], got {describe(c)}")
                lon, lat, alt = (_number(v, f"{where}: feature {k}") for v in c)
                rows.append([lat, lon, alt])
            return np.array(rows, dtype=float).reshape(-1, 3)
    raise PlanFileError(f"{where}: no LineString path feature")
