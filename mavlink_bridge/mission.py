"""Plans to mission items, pure: no I/O, no pymavlink.

ArduPilot missions start with the home slot (seq 0, overwritten by the vehicle), then
NAV_TAKEOFF to the start altitude when the vehicle starts on the ground, an optional
DO_CHANGE_SPEED, one NAV_WAYPOINT per planned waypoint (start and target included), and an
optional final NAV_LAND or NAV_RETURN_TO_LAUNCH. PX4 missions are the same without the home
slot. Obstacles become fence exclusion polygons (mission_type 1, command 5002), optionally
inside an inclusion polygon around the whole area.

>>> from planner import Origin, Plan
>>> plan = Plan(waypoints=[[0, 0, 20], [100, 0, 30]], planner="demo",
...             origin=Origin(lat_deg=47.397742, lon_deg=8.545594, alt_m=488.0))
>>> [(i.seq, Cmd(i.command).name, i.z) for i in to_mission_items(plan)]
[(0, 'NAV_WAYPOINT', 488.0), (1, 'NAV_TAKEOFF', 20.0), (2, 'NAV_WAYPOINT', 20.0), (3, 'NAV_WAYPOINT', 30.0)]
"""

from __future__ import annotations

import logging
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from planner.checks import one_of
from planner.geodesy import enu_to_wgs84

from .errors import MissionBuildError
from .protocol import Cmd, Flavour, Frame, MissionItem, MissionType
from .units import amsl_m, deg_to_e7

if TYPE_CHECKING:
    from planner import Obstacle, Origin, Plan

__all__ = [
    "ALTITUDE_MODES",
    "FINAL_ACTIONS",
    "FLAVOURS",
    "MAX_ITEMS",
    "Fence",
    "FenceOptions",
    "ItemBuilder",
    "MissionOptions",
    "fence_items",
    "finish_items",
    "rally_items",
    "renumber",
    "to_mission_items",
    "waypoint_items",
]

log = logging.getLogger(__name__)

FLAVOURS = tuple(f.value for f in Flavour)  # ("ardupilot", "px4"), the CLI's choices
ALTITUDE_MODES = ("relative", "amsl")
FINAL_ACTIONS = ("none", "land", "rtl")
#: MISSION_COUNT.count is a uint16.
MAX_ITEMS = 65535

_NAN = float("nan")


def _check_flavour(flavour: Flavour | str) -> Flavour:
    return Flavour(one_of(flavour, FLAVOURS, "flavour", "autopilot flavour", MissionBuildError))


def _nonneg(value: Any, what: str) -> float:
    try:
        f = float(value)
    except (TypeError, ValueError):
        raise MissionBuildError(f"{what}: expected a number, got {value!r}") from None
    if not (math.isfinite(f) and f >= 0):
        raise MissionBuildError(f"{what}: must be a finite number >= 0, got {value!r}")
    return f


@dataclass(frozen=True, kw_only=True)
class MissionOptions:
    """How a plan becomes a mission.

    Parameters
    ----------
    flavour : "ardupilot" (home item at seq 0) or "px4" (no home item).
    altitude : "relative" sends the plan's up as metres above home (frame 6); "amsl" sends
        origin altitude + up (frame 5).
    takeoff : the vehicle starts on the ground: add NAV_TAKEOFF to the start altitude.
    acceptance_radius_m : NAV_WAYPOINT param2 (ArduPilot Copter ignores it and uses WPNAV_RADIUS).
    hold_s : NAV_WAYPOINT param1, time to hold at each waypoint.
    speed_m_s : if given, a DO_CHANGE_SPEED (ground speed) before the first waypoint.
    final : "none", "land" (NAV_LAND at the target) or "rtl".
    """

    flavour: Flavour | str = Flavour.ARDUPILOT
    altitude: str = "relative"
    takeoff: bool = True
    acceptance_radius_m: float = 2.0
    hold_s: float = 0.0
    speed_m_s: float | None = None
    final: str = "none"

    def __post_init__(self) -> None:
        object.__setattr__(self, "flavour", _check_flavour(self.flavour))
        one_of(self.altitude, ALTITUDE_MODES, "altitude", "mode", MissionBuildError)
        one_of(self.final, FINAL_ACTIONS, "final", "action", MissionBuildError)
        object.__setattr__(self, "acceptance_radius_m",
                           _nonneg(self.acceptance_radius_m, "acceptance_radius_m"))
        object.__setattr__(self, "hold_s", _nonneg(self.hold_s, "hold_s"))
        if self.speed_m_s is not None:
            s = _nonneg(self.speed_m_s, "speed_m_s")
            if s == 0:
                raise MissionBuildError("speed_m_s: must be > 0 m/s, got 0")
            object.__setattr__(self, "speed_m_s", s)
        object.__setattr__(self, "takeoff", bool(self.takeoff))


def _origin_of(plan: Plan, origin: Origin | None) -> Origin:
    o = origin if origin is not None else plan.origin
    if o is None:
        raise MissionBuildError(
            "plan has no geographic origin, so its ENU waypoints have no latitude/longitude; "
            "plan a scenario with an \"origin\" {lat, lon, alt}")
    return o


def renumber(items: Iterable[MissionItem]) -> list[MissionItem]:
    """The items with ``seq`` = their index."""
    return [it.replace(seq=k) for k, it in enumerate(items)]


class ItemBuilder:
    """Mission items (mission_type 0, seq 0: renumber them) at ENU points of a frame.

    ``home_up_m``: the up of the vehicle's home in the frame (its altitude above the origin's
    ground); relative altitudes are sent above home, so ``z = up - home_up_m``.
    """

    def __init__(self, origin: Origin, options: MissionOptions | None = None, *,
                 home_up_m: float = 0.0) -> None:
        self.origin = origin
        self.options = options or MissionOptions()
        self.home_up_m = float(home_up_m)
        if self.options.altitude == "relative":
            self.frame = Frame.GLOBAL_RELATIVE_ALT_INT
        else:
            self.frame = Frame.GLOBAL_INT

    def _z(self, up: float) -> float:
        if self.options.altitude == "relative":
            return float(up) - self.home_up_m
        return amsl_m(up, self.origin)

    def _lla(self, points_enu: Any) -> np.ndarray:
        w = np.array(points_enu, dtype=float, ndmin=2)
        if w.ndim != 2 or w.shape[1] != 3 or not np.all(np.isfinite(w)):
            raise MissionBuildError(f"points: expected finite (N, 3) metres, got {w.shape}")
        return enu_to_wgs84(w, self.origin)

    def home(self) -> MissionItem:
        """ArduPilot's home slot (its content is overwritten by the vehicle)."""
        o = self.origin
        return MissionItem(seq=0, frame=Frame.GLOBAL, command=Cmd.NAV_WAYPOINT,
                           x=deg_to_e7(o.lat_deg), y=deg_to_e7(o.lon_deg), z=float(o.alt_m))

    def takeoff(self, point_enu: Any) -> MissionItem:
        """NAV_TAKEOFF to the point's altitude (multicopters climb where they are)."""
        lat, lon, up = self._lla(point_enu)[0]
        return MissionItem(seq=0, frame=self.frame, command=Cmd.NAV_TAKEOFF, param4=_NAN,
                           x=deg_to_e7(lat), y=deg_to_e7(lon), z=self._z(up))

    def speed(self) -> list[MissionItem]:
        """DO_CHANGE_SPEED to the options' ground speed, or nothing."""
        if self.options.speed_m_s is None:
            return []
        # 1 = ground speed; -1 throttle = no change.
        return [MissionItem(seq=0, frame=Frame.MISSION, command=Cmd.DO_CHANGE_SPEED,
                            param1=1.0, param2=self.options.speed_m_s, param3=-1.0)]

    def waypoints(self, points_enu: Any) -> list[MissionItem]:
        """One NAV_WAYPOINT per point."""
        o = self.options
        return [MissionItem(seq=0, frame=self.frame, command=Cmd.NAV_WAYPOINT,
                            param1=o.hold_s, param2=o.acceptance_radius_m, param4=_NAN,
                            x=deg_to_e7(lat), y=deg_to_e7(lon), z=self._z(up))
                for lat, lon, up in self._lla(points_enu)]

    def land(self, point_enu: Any) -> MissionItem:
        """NAV_LAND at the point's latitude and longitude (on the ground there)."""
        lat, lon, _ = self._lla(point_enu)[0]
        return MissionItem(seq=0, frame=self.frame, command=Cmd.NAV_LAND, param4=_NAN,
                           x=deg_to_e7(lat), y=deg_to_e7(lon), z=self._z(self.home_up_m))

    @staticmethod
    def rtl() -> MissionItem:
        return MissionItem(seq=0, frame=Frame.MISSION, command=Cmd.NAV_RETURN_TO_LAUNCH)


def finish_items(items: Sequence[MissionItem], *, current: int) -> list[MissionItem]:
    """The items renumbered (seq = index) with exactly item ``current`` current; refuses more
    items than MISSION_COUNT can announce."""
    if len(items) > MAX_ITEMS:
        raise MissionBuildError(f"mission: {len(items)} items exceed the MAVLink limit of "
                                f"{MAX_ITEMS}")
    out = [it.replace(current=0) for it in renumber(items)]
    if out:
        out[current] = out[current].replace(current=1)
    return out


def to_mission_items(plan: Plan, *, origin: Origin | None = None,
                     options: MissionOptions | None = None) -> list[MissionItem]:
    """Mission items (mission_type 0) for ``plan``; seq = index; exactly one item is current.

    Parameters
    ----------
    plan : a ``planner.Plan`` (``waypoints`` (N, 3) ENU metres, ``origin``).
    origin : overrides ``plan.origin``.
    options : :class:`MissionOptions`.
    """
    opts = options or MissionOptions()
    o = _origin_of(plan, origin)
    w = np.array(plan.waypoints, dtype=float)
    if w.ndim != 2 or w.shape[1] != 3 or len(w) < 1 or not np.all(np.isfinite(w)):
        raise MissionBuildError(f"plan: waypoints must be finite (N, 3) metres, got {w.shape}")
    build = ItemBuilder(o, opts)
    items: list[MissionItem] = []
    if opts.flavour.home_at_seq0:
        items.append(build.home())
    first_real = len(items)
    if opts.takeoff:
        items.append(build.takeoff(w[0]))
    items += build.speed()
    items += build.waypoints(w)
    if opts.final == "land":
        items.append(build.land(w[-1]))
    elif opts.final == "rtl":
        items.append(build.rtl())
    return finish_items(items, current=first_real)


def waypoint_items(items: Sequence[MissionItem], *, flavour: Flavour | str
                   ) -> list[MissionItem]:
    """The NAV_WAYPOINT items after the home slot (ArduPilot), in order: one per planned waypoint."""
    start = 1 if _check_flavour(flavour).home_at_seq0 else 0
    return [it for it in items[start:] if it.command == Cmd.NAV_WAYPOINT]


@dataclass(frozen=True, kw_only=True)
class FenceOptions:
    """Which fence to build from obstacles.

    inclusion_margin_m : if given, add an inclusion polygon: the bounding rectangle of the path
        and the obstacles, grown by this margin.
    skip_crossed : leave out obstacles whose footprint the path's top view crosses (the path
        flies over or under them); a fence polygon forbids the whole column, so keeping them
        would make the vehicle breach its own fence.
    """

    inclusion_margin_m: float | None = None
    skip_crossed: bool = True

    def __post_init__(self) -> None:
        if self.inclusion_margin_m is not None:
            object.__setattr__(self, "inclusion_margin_m",
                               _nonneg(self.inclusion_margin_m, "inclusion_margin_m"))


@dataclass(frozen=True, kw_only=True)
class Fence:
    """Fence items (mission_type 1) and the ids of the obstacles left out of them."""

    items: tuple[MissionItem, ...]
    skipped_ids: tuple[Any, ...] = ()
    polygons: int = 0


def _polygon_items(ring_enu: np.ndarray, origin: Origin, command: int) -> list[MissionItem]:
    pts = np.column_stack([ring_enu, np.zeros(len(ring_enu))])
    lla = enu_to_wgs84(pts, origin)
    n = len(lla)
    return [MissionItem(seq=0, frame=Frame.GLOBAL_INT, command=command, param1=float(n),
                        x=deg_to_e7(lat), y=deg_to_e7(lon), mission_type=MissionType.FENCE)
            for lat, lon, _ in lla]


def fence_items(obstacles: Sequence[Obstacle], origin: Origin | None, *,
                path_enu: Any = None,
                options: FenceOptions | None = None) -> Fence:
    """Fence exclusion polygons for ``obstacles`` (their footprints, counter-clockwise).

    Parameters
    ----------
    obstacles : ``planner.Obstacle`` objects (``footprint`` (N, 2) ENU metres, ``id``).
    origin : the ENU frame's geographic origin.
    path_enu : (M, 3) planned path, for ``skip_crossed`` and the inclusion rectangle.
    options : :class:`FenceOptions`.
    """
    opts = options or FenceOptions()
    if origin is None:
        raise MissionBuildError("fence: no geographic origin for the obstacles")
    path = None if path_enu is None else np.array(path_enu, dtype=float, ndmin=2)
    line = None
    if path is not None and opts.skip_crossed and len(path) >= 1:
        import shapely

        line = (shapely.LineString(path[:, :2]) if len(path) >= 2
                else shapely.Point(path[0, :2]))
    items: list[MissionItem] = []
    skipped: list[Any] = []
    polygons = 0
    all_xy = [] if path is None else [path[:, :2]]
    for ob in obstacles:
        ring = np.array(ob.footprint, dtype=float)
        all_xy.append(ring)
        if line is not None and line.intersects(ob.polygon):
            skipped.append(ob.id)
            continue
        items.extend(_polygon_items(ring, origin, Cmd.NAV_FENCE_POLYGON_VERTEX_EXCLUSION))
        polygons += 1
    if skipped:
        log.info("fence: left out obstacles %s: the path passes over or under them, and a "
                    "fence polygon forbids the whole column", ", ".join(map(str, skipped)))
    if opts.inclusion_margin_m is not None:
        if not all_xy:
            raise MissionBuildError("fence: an inclusion polygon needs a path or obstacles")
        xy = np.concatenate(all_xy)
        m = opts.inclusion_margin_m
        x0, y0 = xy.min(axis=0) - m
        x1, y1 = xy.max(axis=0) + m
        rect = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
        items = _polygon_items(rect, origin, Cmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION) + items
        polygons += 1
    if len(items) > MAX_ITEMS:
        raise MissionBuildError(f"fence: {len(items)} vertices exceed the MAVLink limit")
    return Fence(items=tuple(renumber(items)), skipped_ids=tuple(skipped), polygons=polygons)


def rally_items(points_lla: Any, *, frame: int = Frame.GLOBAL_RELATIVE_ALT_INT
                ) -> list[MissionItem]:
    """Rally points (mission_type 2) at ``[lat_deg, lon_deg, alt_m]`` rows."""
    pts = np.array(points_lla, dtype=float, ndmin=2) if len(points_lla) else np.zeros((0, 3))
    if pts.ndim != 2 or (len(pts) and pts.shape[1] != 3) or not np.all(np.isfinite(pts)):
        raise MissionBuildError(f"rally: expected finite [lat, lon, alt] rows, got {pts.shape}")
    return [MissionItem(seq=k, frame=frame, command=Cmd.NAV_RALLY_POINT, x=deg_to_e7(lat),
                        y=deg_to_e7(lon), z=alt, mission_type=MissionType.RALLY)
            for k, (lat, lon, alt) in enumerate(pts)]
