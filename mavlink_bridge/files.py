"""Mission files: QGroundControl ``.plan``, ``QGC WPL 110`` ``.waypoints``, GeoJSON, and our
own JSON of raw items.

The common model is :class:`MissionFile`: the mission items without ArduPilot's home slot, the
fence and rally items, and the home position apart (``.plan`` calls it
``plannedHomePosition``; a ``.waypoints`` file has it on line 0; ArduPilot keeps it at seq 0).
:meth:`MissionFile.mission_items` puts it back for ArduPilot.

Coordinates are written so that reading them back gives the same degE7 integers, and params
and altitudes the same float32 values (NaN is ``null`` in JSON and ``nan`` in ``.waypoints``).
Every write is atomic (a failed write leaves no half-written file); every read error names the
file and the place. The GeoJSON document (and its geodesy) is :mod:`planner.geojson`'s; this
module writes and reads the file.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from planner.checks import expect_list, expect_object, one_of
from planner.errors import PlanFileError, ScenarioError
from planner.geojson import geojson_document, path_from_geojson
from planner.io import read_json, write_bytes_atomic

from .errors import BridgeInputError, MissionFileError
from .mission import FLAVOURS, renumber
from .protocol import GLOBAL_FRAMES, Cmd, Frame, MissionItem, MissionType
from .units import deg_to_e7

__all__ = [
    "FORMATS",
    "MissionFile",
    "format_of",
    "read_geojson_path",
    "read_items_json",
    "read_mission_file",
    "read_plan",
    "read_waypoints",
    "write_geojson",
    "write_items_json",
    "write_mission_file",
    "write_plan",
    "write_waypoints",
]

FORMATS = {".plan": "plan", ".waypoints": "waypoints", ".txt": "waypoints", ".json": "json",
           ".geojson": "geojson"}

_FIRMWARE = {"ardupilot": 3, "px4": 12}  # MAV_AUTOPILOT numbers, as QGC writes them
_QUADROTOR = 2


def file_digest(path: str | os.PathLike) -> str:
    """The SHA-256 of a file's bytes (what a plan file records of the scenario it was planned
    against)."""
    import hashlib

    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def format_of(path: str | os.PathLike) -> str:
    """"plan", "waypoints", "json" or "geojson", from the file name."""
    suffix = Path(path).suffix.lower()
    if suffix not in FORMATS:
        raise BridgeInputError(f"{path}: unknown mission file kind {suffix or '(none)'!r}; use "
                               ".plan, .waypoints, .json or .geojson")
    return FORMATS[suffix]


def _f32_text(v: float) -> float | None:
    """The shortest decimal that reads back as the same float32 (None for NaN)."""
    if math.isnan(v):
        return None
    return float(str(np.float32(v)))


def _deg(e7: int) -> float:
    return e7 / 1e7


@dataclass(frozen=True, kw_only=True)
class MissionFile:
    """Mission, fence and rally items (seq from 0, no home slot) and the home position.

    ``home``: (lat_deg, lon_deg, alt_m AMSL) or None. ``flavour``: whose layout the mission was
    made for ("ardupilot" missions get the home slot back in :meth:`mission_items`).
    """

    mission: tuple[MissionItem, ...] = ()
    fence: tuple[MissionItem, ...] = ()
    rally: tuple[MissionItem, ...] = ()
    home: tuple[float, float, float] | None = None
    flavour: str = "ardupilot"
    cruise_speed_m_s: float = 5.0
    notes: dict = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        one_of(self.flavour, FLAVOURS, "flavour", "autopilot flavour", BridgeInputError)
        for name, mt in (("mission", 0), ("fence", 1), ("rally", 2)):
            items = tuple(getattr(self, name))
            for k, it in enumerate(items):
                if it.mission_type != mt:
                    raise BridgeInputError(f"{name} item {k}: mission_type {it.mission_type}, "
                                           f"expected {mt}")
            object.__setattr__(self, name, tuple(renumber(items)))
        if self.mission and not any(it.current for it in self.mission):
            # As QGroundControl and MAVSDK do: the first real item is current.
            object.__setattr__(self, "mission",
                               (self.mission[0].replace(current=1), *self.mission[1:]))
        if self.home is not None:
            object.__setattr__(self, "home", tuple(float(v) for v in self.home))

    @classmethod
    def from_items(cls, items: Sequence[MissionItem], *, flavour: str,
                   fence: Sequence[MissionItem] = (), rally: Sequence[MissionItem] = (),
                   home: tuple[float, float, float] | None = None, **kw: Any) -> MissionFile:
        """From mission items as uploaded or downloaded (with ArduPilot's home at seq 0)."""
        items = list(items)
        if flavour == "ardupilot" and items:
            h = items[0]
            home = home or (_deg(h.x), _deg(h.y), h.z)
            items = items[1:]
        return cls(mission=tuple(items), fence=tuple(fence), rally=tuple(rally), home=home,
                   flavour=flavour, **kw)

    def mission_items(self, flavour: str | None = None) -> list[MissionItem]:
        """The mission as uploaded to ``flavour`` (default: the file's)."""
        flavour = flavour or self.flavour
        items = list(self.mission)
        if flavour == "ardupilot":
            lat, lon, alt = self.home if self.home is not None else (0.0, 0.0, 0.0)
            items.insert(0, MissionItem(seq=0, frame=Frame.GLOBAL, command=Cmd.NAV_WAYPOINT,
                                        x=deg_to_e7(lat), y=deg_to_e7(lon), z=alt))
        return renumber(items)

    def waypoints_lla(self) -> np.ndarray:
        """(N, 3) [lat_deg, lon_deg, z] of the mission's NAV_WAYPOINTs, in order."""
        rows = [[_deg(it.x), _deg(it.y), it.z] for it in self.mission
                if it.command == Cmd.NAV_WAYPOINT]
        return np.array(rows, dtype=float).reshape(-1, 3)


# -- QGroundControl .plan ---------------------------------------------------------------------

def _simple_item(it: MissionItem, jump_id: int) -> dict:
    if it.frame in GLOBAL_FRAMES:
        x, y = _deg(it.x), _deg(it.y)
    else:
        x, y = float(it.x), float(it.y)
    return {
        "type": "SimpleItem",
        "command": it.command,
        "frame": it.frame,
        "params": [_f32_text(p) for p in it.params] + [x, y, _f32_text(it.z)],
        "autoContinue": bool(it.autocontinue),
        "doJumpId": jump_id,
    }


def _fence_json(fence: Sequence[MissionItem], where: str) -> dict:
    polygons: list[dict] = []
    circles: list[dict] = []
    out: dict[str, Any] = {"version": 2, "polygons": polygons, "circles": circles}
    k = 0
    while k < len(fence):
        it = fence[k]
        if it.command in (Cmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                          Cmd.NAV_FENCE_POLYGON_VERTEX_EXCLUSION):
            n = int(it.param1)
            ring = fence[k:k + n]
            if n < 3 or len(ring) < n or any(v.command != it.command for v in ring):
                raise MissionFileError(f"{where}: fence item {k}: a polygon of {n} vertices "
                                       "does not follow")
            polygons.append({"inclusion": it.command == Cmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                             "polygon": [[_deg(v.x), _deg(v.y)] for v in ring], "version": 1})
            k += n
        elif it.command in (Cmd.NAV_FENCE_CIRCLE_INCLUSION, Cmd.NAV_FENCE_CIRCLE_EXCLUSION):
            circles.append({"circle": {"center": [_deg(it.x), _deg(it.y)],
                                       "radius": _f32_text(it.param1)},
                            "inclusion": it.command == Cmd.NAV_FENCE_CIRCLE_INCLUSION,
                            "version": 1})
            k += 1
        elif it.command == Cmd.NAV_FENCE_RETURN_POINT:
            out["breachReturn"] = [_deg(it.x), _deg(it.y), _f32_text(it.z)]
            k += 1
        else:
            raise MissionFileError(f"{where}: fence item {k}: command {it.command} is not a "
                                   "fence command")
    return out


def plan_document(mf: MissionFile) -> dict:
    """The QGroundControl ``.plan`` JSON object of ``mf``."""
    home = mf.home
    if home is None:
        first = next((it for it in mf.mission if it.frame in GLOBAL_FRAMES
                      and it.command in (Cmd.NAV_TAKEOFF, Cmd.NAV_WAYPOINT)), None)
        home = (_deg(first.x), _deg(first.y), 0.0) if first is not None else (0.0, 0.0, 0.0)
    return {
        "fileType": "Plan",
        "version": 1,
        "groundStation": "blovl",
        "mission": {
            "version": 2,
            "firmwareType": _FIRMWARE[mf.flavour],
            "vehicleType": _QUADROTOR,
            "cruiseSpeed": mf.cruise_speed_m_s,
            "hoverSpeed": mf.cruise_speed_m_s,
            "plannedHomePosition": [home[0], home[1], home[2]],
            "items": [_simple_item(it, k + 1) for k, it in enumerate(mf.mission)],
        },
        "geoFence": _fence_json(mf.fence, "plan"),
        "rallyPoints": {"version": 2,
                        "points": [[_deg(it.x), _deg(it.y), _f32_text(it.z)] for it in mf.rally]},
    }


def _dump(obj: Any) -> bytes:
    return (json.dumps(obj, indent=2, allow_nan=False) + "\n").encode("utf-8")


def write_plan(path: str | os.PathLike, mf: MissionFile) -> None:
    write_bytes_atomic(path, _dump(plan_document(mf)))


def _num(v: Any, where: str, *, null_ok: bool = True) -> float:
    if v is None and null_ok:
        return math.nan
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise MissionFileError(f"{where}: expected a number, got {v!r}")
    try:
        return float(v)
    except OverflowError:
        raise MissionFileError(f"{where}: {str(v)[:20]}... is too large a number") from None


def _int(v: Any, where: str) -> int:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or (
            isinstance(v, float) and not (math.isfinite(v) and v == int(v))):
        raise MissionFileError(f"{where}: expected an integer, got {v!r}")
    return int(v)


def _raw_xy(v: float, where: str) -> int:
    """x or y of a frame without latitude/longitude: a raw int32 (NaN: 0)."""
    if math.isnan(v):
        return 0
    if not (math.isfinite(v) and -(2 ** 31) <= v < 2 ** 31):
        raise MissionFileError(f"{where}: {v!r} does not fit the item's int32 x/y")
    return round(v)


def _obj(v: Any, where: str) -> Mapping:
    return expect_object(v, where, MissionFileError)


def _list(v: Any, where: str) -> list:
    return expect_list(v, where, MissionFileError)


def _latlon(v: Any, where: str) -> tuple[int, int]:
    if not isinstance(v, list) or len(v) < 2:
        raise MissionFileError(f"{where}: expected [lat, lon, ...], got {v!r}")
    lat, lon = _num(v[0], where, null_ok=False), _num(v[1], where, null_ok=False)
    if not (-90 <= lat <= 90 and -180 <= lon <= 180):
        raise MissionFileError(f"{where}: ({lat:g}, {lon:g}) is not a latitude/longitude")
    return deg_to_e7(lat), deg_to_e7(lon)


def _item(**kw: Any) -> MissionItem:
    where = kw.pop("where")
    try:
        return MissionItem(**kw)
    except BridgeInputError as exc:
        raise MissionFileError(f"{where}: {exc}") from None


def _plan_items(doc: dict, where: str) -> list[MissionItem]:
    items = []
    for k, raw in enumerate(_list(doc.get("items", []), f"{where}: mission.items")):
        w = f"{where}: mission item {k}"
        raw = _obj(raw, w)
        if raw.get("type") != "SimpleItem":
            raise MissionFileError(f"{w}: type {raw.get('type')!r} is not supported (only "
                                   "SimpleItem; save complex items as simple ones)")
        for key in ("command", "frame", "params", "autoContinue"):
            if key not in raw:
                raise MissionFileError(f"{w}: missing {key!r}")
        params = _list(raw["params"], f"{w}: params")
        if len(params) != 7:
            raise MissionFileError(f"{w}: params must hold 7 values, got {len(params)}")
        frame = _int(raw["frame"], f"{w}: frame")
        p = [_num(v, f"{w}: params[{i}]") for i, v in enumerate(params)]
        if frame in GLOBAL_FRAMES:
            if math.isnan(p[4]) or math.isnan(p[5]):
                x = y = 0
            else:
                x, y = _latlon([p[4], p[5]], f"{w}: position")
        else:
            x, y = _raw_xy(p[4], f"{w}: params[4]"), _raw_xy(p[5], f"{w}: params[5]")
        items.append(_item(seq=k, frame=frame, command=_int(raw["command"], f"{w}: command"),
                           autocontinue=int(bool(raw["autoContinue"])), param1=p[0],
                           param2=p[1], param3=p[2], param4=p[3], x=x, y=y,
                           z=0.0 if math.isnan(p[6]) else p[6], where=w))
    return items


def _plan_fence(doc: dict, where: str) -> list[MissionItem]:
    items: list[MissionItem] = []
    for k, poly in enumerate(_list(doc.get("polygons", []), f"{where}: geoFence.polygons")):
        w = f"{where}: fence polygon {k}"
        poly = _obj(poly, w)
        ring = _list(poly.get("polygon"), f"{w}: polygon")
        if len(ring) < 3:
            raise MissionFileError(f"{w}: needs at least 3 vertices, got {len(ring)}")
        cmd = (Cmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION if poly.get("inclusion", True)
               else Cmd.NAV_FENCE_POLYGON_VERTEX_EXCLUSION)
        for j, v in enumerate(ring):
            x, y = _latlon(v, f"{w} vertex {j}")
            items.append(_item(seq=0, frame=Frame.GLOBAL_INT, command=cmd,
                               param1=float(len(ring)), x=x, y=y,
                               mission_type=MissionType.FENCE, where=w))
    for k, circ in enumerate(_list(doc.get("circles", []), f"{where}: geoFence.circles")):
        w = f"{where}: fence circle {k}"
        c = _obj(_obj(circ, w).get("circle"), f"{w}: circle")
        x, y = _latlon(c.get("center"), f"{w}: center")
        cmd = (Cmd.NAV_FENCE_CIRCLE_INCLUSION if circ.get("inclusion", True)
               else Cmd.NAV_FENCE_CIRCLE_EXCLUSION)
        items.append(_item(seq=0, frame=Frame.GLOBAL_INT, command=cmd,
                           param1=_num(c.get("radius"), f"{w}: radius", null_ok=False), x=x,
                           y=y, mission_type=MissionType.FENCE, where=w))
    if doc.get("breachReturn") is not None:
        br = _list(doc["breachReturn"], f"{where}: breachReturn")
        x, y = _latlon(br, f"{where}: breachReturn")
        z = _num(br[2], f"{where}: breachReturn") if len(br) > 2 else 0.0
        items.insert(0, _item(seq=0, frame=Frame.GLOBAL_INT, command=Cmd.NAV_FENCE_RETURN_POINT,
                              x=x, y=y, z=0.0 if math.isnan(z) else z,
                              mission_type=MissionType.FENCE, where=where))
    return items


def read_plan(path: str | os.PathLike, *, flavour: str | None = None) -> MissionFile:
    """Read a QGroundControl ``.plan`` (version 1; mission version 2; SimpleItems)."""
    where = str(path)
    doc = _obj(_load_json(path), where)
    if doc.get("fileType") != "Plan":
        raise MissionFileError(f"{where}: fileType is {doc.get('fileType')!r}, not 'Plan'")
    if doc.get("version") != 1:
        raise MissionFileError(f"{where}: .plan version {doc.get('version')!r} is not "
                               "supported (1 is)")
    mission = _obj(doc.get("mission"), f"{where}: mission")
    if mission.get("version") != 2:
        raise MissionFileError(f"{where}: mission version {mission.get('version')!r} is not "
                               "supported (2 is)")
    if flavour is None:
        flavour = "px4" if mission.get("firmwareType") == _FIRMWARE["px4"] else "ardupilot"
    home = None
    if mission.get("plannedHomePosition") is not None:
        h = _list(mission["plannedHomePosition"], f"{where}: plannedHomePosition")
        if len(h) != 3:
            raise MissionFileError(f"{where}: plannedHomePosition must be [lat, lon, alt]")
        home = (_num(h[0], where, null_ok=False), _num(h[1], where, null_ok=False),
                _num(h[2], where, null_ok=False))
    fence = _plan_fence(_obj(doc.get("geoFence", {"version": 2}), f"{where}: geoFence"), where)
    rally_doc = _obj(doc.get("rallyPoints", {"version": 2}), f"{where}: rallyPoints")
    rally = []
    for k, pt in enumerate(_list(rally_doc.get("points", []), f"{where}: rallyPoints.points")):
        w = f"{where}: rally point {k}"
        x, y = _latlon(pt, w)
        z = _num(pt[2], w) if len(pt) > 2 else 0.0
        rally.append(_item(seq=k, frame=Frame.GLOBAL_RELATIVE_ALT_INT,
                           command=Cmd.NAV_RALLY_POINT, x=x, y=y, z=z,
                           mission_type=MissionType.RALLY, where=w))
    speed = mission.get("cruiseSpeed", 5.0)
    return MissionFile(mission=tuple(_plan_items(mission, where)), fence=tuple(fence),
                       rally=tuple(rally), home=home, flavour=flavour,
                       cruise_speed_m_s=float(speed) if isinstance(speed, (int, float)) else 5.0)


def _load_json(path: str | os.PathLike) -> Any:
    try:
        return read_json(path)
    except ScenarioError as exc:  # the planner's reader names the file and the fault
        raise MissionFileError(str(exc)) from None


# -- QGC WPL 110 .waypoints -------------------------------------------------------------------

def _wpl_num(v: float) -> str:
    if math.isnan(v):
        return "nan"
    text = str(np.float32(v))
    return text if ("." in text or "e" in text or "n" in text) else text + ".0"


def waypoints_text(mf: MissionFile) -> str:
    """``QGC WPL 110``: a header, home on line 0, then the mission items from index 1."""
    lat, lon, alt = mf.home if mf.home is not None else (0.0, 0.0, 0.0)
    home = MissionItem(seq=0, frame=Frame.GLOBAL, command=Cmd.NAV_WAYPOINT, x=deg_to_e7(lat),
                       y=deg_to_e7(lon), z=alt)
    lines = ["QGC WPL 110"]
    for k, it in enumerate([home, *mf.mission]):
        if it.frame in GLOBAL_FRAMES:
            x, y = f"{it.x / 1e7:.8f}", f"{it.y / 1e7:.8f}"
        else:
            x, y = str(it.x), str(it.y)
        # Mission Planner marks the home line current when nothing else is.
        current = it.current if k else int(not any(i.current for i in mf.mission))
        lines.append("\t".join([str(k), str(current), str(it.frame), str(it.command),
                                *(_wpl_num(p) for p in it.params), x, y, _wpl_num(it.z),
                                str(it.autocontinue)]))
    return "\n".join(lines) + "\n"


def write_waypoints(path: str | os.PathLike, mf: MissionFile) -> None:
    write_bytes_atomic(path, waypoints_text(mf).encode("utf-8"))


def read_waypoints(path: str | os.PathLike, *, flavour: str = "ardupilot") -> MissionFile:
    """Read ``QGC WPL 110``; line 0 is home."""
    from planner.limits import MAX_FILE_BYTES

    p = Path(path)
    try:
        with open(p, "rb") as f:
            raw = f.read(MAX_FILE_BYTES + 1)
        if len(raw) > MAX_FILE_BYTES:
            raise MissionFileError(f"{p}: the file is more than the limit of {MAX_FILE_BYTES} "
                                   f"bytes (planner.limits.MAX_FILE_BYTES)")
        lines = raw.decode("utf-8").splitlines()
    except FileNotFoundError:
        raise MissionFileError(f"{p}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise MissionFileError(f"{p}: cannot read ({exc})") from None
    if not lines or lines[0].strip() != "QGC WPL 110":
        first = lines[0].strip() if lines else ""
        raise MissionFileError(f"{p}: first line is {first!r}, expected 'QGC WPL 110'")
    rows: list[MissionItem] = []
    for n, line in enumerate(lines[1:], start=2):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        f = line.split()
        w = f"{p}: line {n}"
        if len(f) != 12:
            raise MissionFileError(f"{w}: expected 12 fields, got {len(f)}")
        try:
            seq, current, frame, command = (int(v) for v in f[:4])
            p1, p2, p3, p4, fx, fy, z = (float(v) for v in f[4:11])
            autocontinue = int(f[11])
        except ValueError:
            raise MissionFileError(f"{w}: not numbers: {line.strip()!r}") from None
        if seq != len(rows):
            raise MissionFileError(f"{w}: index {seq}, expected {len(rows)}")
        if frame in GLOBAL_FRAMES:
            x, y = _latlon([fx, fy], w)
        else:
            x, y = _raw_xy(fx, f"{w}: x"), _raw_xy(fy, f"{w}: y")
        rows.append(_item(seq=seq, frame=frame, command=command, current=current,
                          autocontinue=autocontinue, param1=p1, param2=p2, param3=p3,
                          param4=p4, x=x, y=y, z=z, where=w))
    if not rows:
        return MissionFile(flavour=flavour)
    h = rows[0]
    return MissionFile(mission=tuple(rows[1:]), home=(_deg(h.x), _deg(h.y), h.z),
                       flavour=flavour)


# -- our JSON of raw items --------------------------------------------------------------------

def _item_json(it: MissionItem) -> dict:
    d = it.as_dict()
    for k in ("param1", "param2", "param3", "param4", "z"):
        d[k] = _f32_text(d[k])
    return d


def items_document(mf: MissionFile) -> dict:
    return {"format": "blovl-mission", "version": 1, "flavour": mf.flavour,
            "home": None if mf.home is None else list(mf.home),
            "mission": [_item_json(it) for it in mf.mission],
            "fence": [_item_json(it) for it in mf.fence],
            "rally": [_item_json(it) for it in mf.rally],
            "waypoints_wgs84": mf.waypoints_lla().tolist()}


def write_items_json(path: str | os.PathLike, mf: MissionFile) -> None:
    write_bytes_atomic(path, _dump(items_document(mf)))


def read_items_json(path: str | os.PathLike) -> MissionFile:
    where = str(path)
    doc = _obj(_load_json(path), where)
    if doc.get("format") != "blovl-mission":
        raise MissionFileError(f"{where}: not a blovl mission JSON (format "
                               f"{doc.get('format')!r})")
    out: dict[str, tuple[MissionItem, ...]] = {}
    names = [f.name for f in MissionItem.__dataclass_fields__.values()]
    for key in ("mission", "fence", "rally"):
        items = []
        for k, raw in enumerate(_list(doc.get(key, []), f"{where}: {key}")):
            raw = _obj(raw, f"{where}: {key} item {k}")
            kw = {}
            for name in names:
                v = raw.get(name, 0)
                if name in ("param1", "param2", "param3", "param4", "z"):
                    v = _num(v, f"{where}: {key} item {k}: {name}")
                kw[name] = v
            items.append(_item(where=f"{where}: {key} item {k}", **kw))
        out[key] = tuple(items)
    home = doc.get("home")
    if home is not None:
        h = _list(home, f"{where}: home")
        home = tuple(_num(v, f"{where}: home", null_ok=False) for v in h)
    try:
        return MissionFile(**out, home=home, flavour=str(doc.get("flavour", "ardupilot")))
    except BridgeInputError as exc:
        raise MissionFileError(f"{where}: {exc}") from None


# -- GeoJSON (planner.geojson owns the format) -----------------------------------------------

def write_geojson(path: str | os.PathLike, plan: Any, *, scenario: Any = None,
                  origin: Any = None) -> None:
    """Write ``planner.geojson.geojson_document(plan, ...)`` to ``path``, atomically."""
    try:
        doc = geojson_document(plan, scenario=scenario, origin=origin)
    except PlanFileError as exc:  # no origin: an input the bridge cannot export
        raise BridgeInputError(str(exc)) from None
    write_bytes_atomic(path, _dump(doc))


def read_geojson_path(path: str | os.PathLike) -> np.ndarray:
    """(N, 3) [lat_deg, lon_deg, alt above origin] of the path LineString of a GeoJSON file
    (``planner.geojson.path_from_geojson``)."""
    doc = _load_json(path)
    try:
        return path_from_geojson(doc, where=str(path))
    except PlanFileError as exc:
        raise MissionFileError(str(exc)) from None


# -- by file name -----------------------------------------------------------------------------

def write_mission_file(path: str | os.PathLike, mf: MissionFile) -> str:
    """Write ``mf`` in the format the file name asks for; returns the format."""
    kind = format_of(path)
    if kind == "plan":
        write_plan(path, mf)
    elif kind == "waypoints":
        write_waypoints(path, mf)  # the format holds the mission only
    elif kind == "json":
        write_items_json(path, mf)
    else:
        raise BridgeInputError(f"{path}: GeoJSON holds a path, not mission items; export a "
                               "plan to it instead")
    return kind


def read_mission_file(path: str | os.PathLike, *, flavour: str | None = None) -> MissionFile:
    kind = format_of(path)
    if kind == "plan":
        return read_plan(path, flavour=flavour)
    if kind == "waypoints":
        return read_waypoints(path, flavour=flavour or "ardupilot")
    if kind == "json":
        return read_items_json(path)
    raise BridgeInputError(f"{path}: a GeoJSON file is a path, not a mission")

