"""Paths in flight, pure: the world a companion plans in, the paths it plans from where the
vehicle is, and the checks of the path being flown.

- :class:`World`: the scenario plus the obstacle file's extras (:class:`Extras`): the obstacles
  and the target every path is planned and checked against.
- :class:`FlightPath`: a path that starts where the vehicle is (or on the ground at home) and
  ends at the target (or on the ground at home), with what each part of it is: the climb at
  home, a way out of the clearance of an obstacle, the planned path, the descent.
- :func:`initial_path`, :func:`path_from`, :func:`path_home`: the three ways a path is made.
  Every one has passed :func:`planner.verify.check_segments` against every obstacle with the
  clearance (all but a way out of the clearance, which cannot keep it, and which the path says
  it takes) and the altitude bounds (all but the climb and the descent at home).
- :func:`deviation_m`, :func:`first_blocked`: what the daemon watches in flight.

>>> from planner import Scenario
>>> w = World(Scenario(start=[0, 0, 20], target=[100, 0, 20], min_alt=10))
>>> p = initial_path(w, home_enu=[0.0, 0.0, 0.0])
>>> p.waypoints.tolist(), p.takeoff, p.first_item
([[0.0, 0.0, 0.0], [0.0, 0.0, 20.0], [100.0, 0.0, 20.0]], True, 2)
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

import planner
from planner import NoPathError, Obstacle, PlannerConfig, Scenario, ScenarioError
from planner.errors import VerificationError
from planner.scenario import point_prism_distance
from planner.verify import check_segments

__all__ = [
    "DEFAULT_MARGIN_M",
    "Extras",
    "FlightPath",
    "HomeClimbError",
    "World",
    "deviation_m",
    "first_blocked",
    "initial_path",
    "land_is_clear",
    "path_from",
    "path_home",
]

class HomeClimbError(VerificationError):
    """The climb straight up from the vehicle's home comes within the clearance of an
    obstacle: home is no place to take off from. A fact of the input, not a planner bug."""


#: Extra distance beyond the clearance that paths planned in flight keep from obstacles, so
#: that a vehicle that strays by a little from its line (wind, a turn) stays clear.
DEFAULT_MARGIN_M = 2.0
#: The lowest climb a takeoff is planned to.
MIN_CLIMB_M = 2.0
_SAME_POINT_M = 0.05


@dataclass(frozen=True, kw_only=True, eq=False)
class Extras:
    """What the obstacle file adds: obstacles (ids already made unique) and a new target."""

    obstacles: tuple[Obstacle, ...] = ()
    target: np.ndarray | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "obstacles", tuple(self.obstacles))
        if self.target is not None:
            t = np.array(self.target, dtype=float)
            t.setflags(write=False)
            object.__setattr__(self, "target", t)

    def same_as(self, other: Extras) -> bool:
        if len(self.obstacles) != len(other.obstacles):
            return False
        if (self.target is None) != (other.target is None):
            return False
        if self.target is not None and not np.array_equal(self.target, other.target):
            return False
        return all(a == b for a, b in zip(self.obstacles, other.obstacles))


class World:
    """The scenario and the extras in force: the obstacles, the target, the constraints."""

    def __init__(self, scenario: Scenario, extras: Extras | None = None, *,
                 target: Sequence[float] | None = None,
                 cache: planner.PlanCache | None = None) -> None:
        self.scenario = scenario
        self.extras = extras or Extras()
        self.obstacles: tuple[Obstacle, ...] = scenario.obstacles + self.extras.obstacles
        #: shared by every plan among these obstacles (their inflation)
        self.cache = cache or planner.PlanCache()
        if target is not None:
            t = np.array(target, dtype=float)
        elif self.extras.target is not None:
            t = np.array(self.extras.target, dtype=float)
        else:
            t = np.array(scenario.target, dtype=float)
        t.setflags(write=False)
        self.target = t

    @property
    def clearance(self) -> float:
        return self.scenario.clearance

    @property
    def min_alt(self) -> float:
        return self.scenario.min_alt

    @property
    def max_alt(self) -> float | None:
        return self.scenario.max_alt

    @property
    def origin(self):
        return self.scenario.origin

    def with_extras(self, extras: Extras) -> World:
        return World(self.scenario, extras)

    def with_target(self, target: Sequence[float]) -> World:
        w = World(self.scenario, self.extras, target=target, cache=self.cache)
        w.obstacles = self.obstacles  # the same tuple: the cache still knows it
        return w

    def scenario_for(self, start: Sequence[float], target: Sequence[float]) -> Scenario:
        """A scenario from ``start`` to ``target`` with every obstacle; ScenarioError when an
        endpoint is within the clearance or out of the altitude bounds."""
        return self.scenario.replace(start=np.asarray(start, dtype=float),
                                     target=np.asarray(target, dtype=float),
                                     obstacles=self.obstacles)

    def distance_m(self, point: Sequence[float]) -> tuple[float, object]:
        """Distance from ``point`` to the nearest obstacle and its id (inf, None: none)."""
        if not self.obstacles:
            return math.inf, None
        d = point_prism_distance(np.asarray(point, dtype=float)[None], self.obstacles)[0]
        k = int(np.argmin(d))
        return float(d[k]), self.obstacles[k].id


@dataclass(frozen=True, kw_only=True, eq=False)
class FlightPath:
    """A path in flight (ENU metres from the scenario's origin).

    ``waypoints[0]`` is where the vehicle is (or will be when the upload lands), or the ground
    at home; ``waypoints[first_item:]`` become the mission's waypoint items. ``takeoff``: the
    path starts on the ground and climbs (a takeoff item to ``waypoints[1]``); ``land``: it ends
    with the descent to the ground at ``waypoints[-1]`` (a land item). ``checked[k]``: segment k
    was verified against the clearance; the only unchecked one is a way out of the clearance,
    which ``note`` describes.
    """

    waypoints: np.ndarray
    checked: np.ndarray
    first_item: int = 1
    takeoff: bool = False
    land: bool = False
    note: str = ""
    planning_s: float = 0.0
    min_distance_m: float = math.inf
    closest_obstacle: object = None
    length_m: float = field(init=False)

    def __post_init__(self) -> None:
        w = np.array(self.waypoints, dtype=float)
        if w.ndim != 2 or w.shape[1] != 3 or len(w) < 2 or not np.all(np.isfinite(w)):
            raise ValueError(f"waypoints: expected finite (N >= 2, 3) metres, got {w.shape}")
        w.setflags(write=False)
        c = np.array(self.checked, dtype=bool)
        if c.shape != (len(w) - 1,):
            raise ValueError(f"checked: one flag per segment, got {c.shape} for {len(w)} points")
        c.setflags(write=False)
        if not 1 <= self.first_item < len(w):
            raise ValueError(f"first_item {self.first_item} out of range for {len(w)} points")
        object.__setattr__(self, "waypoints", w)
        object.__setattr__(self, "checked", c)
        object.__setattr__(self, "length_m", planner.path_length(w))

    @property
    def target(self) -> np.ndarray:
        return self.waypoints[-1]

    def item_points(self) -> np.ndarray:
        """The points that become NAV_WAYPOINT items (without a final descent's ground point)."""
        end = len(self.waypoints) - 1 if self.land else len(self.waypoints)
        return self.waypoints[self.first_item:end]


# -- planning ---------------------------------------------------------------------------------

def _config(config: PlannerConfig | None, margin_m: float) -> PlannerConfig:
    base = config or PlannerConfig()
    return PlannerConfig(planner=base.planner, angles_deg=base.angles_deg,
                         extension=base.extension, margin_m=margin_m,
                         max_iterations=base.max_iterations, max_core_calls=base.max_core_calls,
                         kernels=base.kernels)


def _margin(world: World, target: np.ndarray, margin_m: float) -> float:
    """The margin, less where the target is closer to an obstacle than clearance + margin."""
    d, _ = world.distance_m(target)
    slack = d - world.clearance
    if slack < margin_m + 0.1:
        return max(0.01, min(margin_m, 0.5 * slack))
    return margin_m


def _plan_leg(world: World, start: np.ndarray, target: np.ndarray, config: PlannerConfig
              ) -> np.ndarray:
    if np.linalg.norm(target - start) < _SAME_POINT_M:
        return np.stack([start, target])
    try:
        scenario = world.scenario_for(start, target)
    except ScenarioError as exc:
        raise NoPathError(f"cannot plan from {np.round(start, 1).tolist()} to "
                          f"{np.round(target, 1).tolist()}: {exc}") from None
    return planner.plan(scenario, config, cache=world.cache).waypoints


def _checked(world: World, waypoints: np.ndarray, checked: np.ndarray, *,
             bounded_from: int, bounded_to: int) -> tuple[float, object]:
    """Verify the checked segments against the clearance and the points in
    ``[bounded_from, bounded_to)`` against the altitude bounds; the closest approach."""
    z = waypoints[bounded_from:bounded_to, 2]
    lo, hi = world.min_alt, world.max_alt
    tol = 1e-6
    if len(z) and z.min() < lo - tol:
        k = bounded_from + int(np.argmin(z))
        raise VerificationError(f"waypoint {k} at {z.min():.2f} m is below min_alt {lo:g} m")
    if len(z) and hi is not None and z.max() > hi + tol:
        k = bounded_from + int(np.argmax(z))
        raise VerificationError(f"waypoint {k} at {z.max():.2f} m is above max_alt {hi:g} m")
    best, closest = math.inf, None
    k = 0
    while k < len(checked):
        if not checked[k]:
            k += 1
            continue
        j = k
        while j < len(checked) and checked[j]:
            j += 1
        try:
            r = check_segments(waypoints[k:j + 1], world.obstacles, world.clearance)
        except VerificationError as exc:
            raise VerificationError(f"from waypoint {k}: {exc}") from None
        if r.min_distance_m < best:
            best, closest = r.min_distance_m, r.closest_obstacle
        k = j
    return best, closest


def _finish(world: World, waypoints: np.ndarray, checked: np.ndarray, *, first_item: int,
            takeoff: bool = False, land: bool = False, note: str = "",
            t0: float) -> FlightPath:
    w = np.asarray(waypoints, dtype=float)
    keep = np.r_[True, np.linalg.norm(np.diff(w, axis=0), axis=1) > 1e-9]
    if not keep.all():
        # a repeated point carries no segment; keep the flags of the segments that remain
        seg_keep = keep[1:]
        w, checked = w[keep], np.asarray(checked)[seg_keep]
        first_item = int(np.count_nonzero(keep[:first_item])) or 1
    if len(w) < 2:
        w = np.stack([w[0], w[0]])
        checked = np.array([True])
    bounded_from = 1 if takeoff else 0
    bounded_to = len(w) - 1 if land else len(w)
    best, closest = _checked(world, w, np.asarray(checked, dtype=bool),
                             bounded_from=bounded_from, bounded_to=bounded_to)
    first_item = min(max(1, first_item), len(w) - 1)
    return FlightPath(waypoints=w, checked=checked, first_item=first_item, takeoff=takeoff,
                      land=land, note=note, planning_s=time.perf_counter() - t0,
                      min_distance_m=best, closest_obstacle=closest)


def initial_path(world: World, *, home_enu: Sequence[float],
                 config: PlannerConfig | None = None,
                 margin_m: float = DEFAULT_MARGIN_M) -> FlightPath:
    """From the ground at home: the climb at home to the start's altitude, a planned leg to the
    scenario's start (when home is not below it), and the planned path to the target.

    Raises NoPathError when no path exists, HomeClimbError when the climb comes within the
    clearance of an obstacle, VerificationError when a path fails its verification (a bug).
    """
    t0 = time.perf_counter()
    ground = np.array(home_enu, dtype=float)
    start = np.array(world.scenario.start, dtype=float)
    if start[2] - ground[2] < MIN_CLIMB_M:
        raise NoPathError(f"the start's altitude {start[2]:g} m is less than {MIN_CLIMB_M:g} m "
                          f"above home ({ground[2]:.2f} m): nothing to take off to")
    top = np.array([ground[0], ground[1], start[2]])
    try:
        check_segments(np.stack([ground, top]), world.obstacles, world.clearance)
    except VerificationError as exc:
        raise HomeClimbError(f"the climb at home {np.round(ground, 2).tolist()}: {exc}"
                             ) from None
    target = world.target
    config_leg = _config(config, _margin(world, start, margin_m))
    legs = [_plan_leg(world, top, start, config_leg)] if \
        np.linalg.norm(top[:2] - start[:2]) >= _SAME_POINT_M else [top[None]]
    legs.append(_plan_leg(world, start, target, _config(config, _margin(world, target, margin_m))))
    w = np.concatenate([ground[None], legs[0], legs[1][1:]])
    return _finish(world, w, np.ones(len(w) - 1, dtype=bool), first_item=2, takeoff=True, t0=t0)


def _way_out(world: World, position: np.ndarray, margin_m: float
             ) -> tuple[np.ndarray, bool, str]:
    """(the point to plan from, whether the leg to it keeps the clearance, a note)."""
    q = planner.free_point(position, world.obstacles, clearance=world.clearance,
                           min_alt=world.min_alt, max_alt=world.max_alt, margin_m=margin_m)
    if np.linalg.norm(q - position) < 1e-9:
        return q, True, ""
    leg = np.stack([position, q])
    try:
        check_segments(leg, world.obstacles, world.clearance)
        return q, True, ""
    except VerificationError:
        pass
    # It may not cross another obstacle (one that holds the vehicle, a no-fly volume that
    # appeared around it, it can only leave).
    around = point_prism_distance(position[None], world.obstacles)[0] <= 0.0
    others = [o for o, inside in zip(world.obstacles, around) if not inside]
    try:
        check_segments(leg, others, 0.0)
    except VerificationError as exc:
        raise NoPathError(f"the vehicle at {np.round(position, 1).tolist()} has no way out of "
                          f"the clearance that does not cross an obstacle: {exc}") from None
    d, oid = world.distance_m(position)
    step = q - position
    return q, False, (f"the vehicle is {d:.1f} m from obstacle {oid}, within the clearance "
                      f"{world.clearance:g} m: out of it by the shortest way first "
                      f"({np.linalg.norm(step):.1f} m to {np.round(q, 1).tolist()})")


def path_from(world: World, position: Sequence[float], *, config: PlannerConfig | None = None,
              margin_m: float = DEFAULT_MARGIN_M, target: Sequence[float] | None = None
              ) -> FlightPath:
    """From ``position`` (in the air) to ``target`` (default the world's): out of the
    clearance first if the vehicle is within it, then the planned path.

    Raises NoPathError when no path exists (the message says why).
    """
    t0 = time.perf_counter()
    p = np.array(position, dtype=float)
    goal = world.target if target is None else np.array(target, dtype=float)
    m = _margin(world, goal, margin_m)
    q, leg_ok, note = _way_out(world, p, m)
    w = _plan_leg(world, q, goal, _config(config, m))
    if np.linalg.norm(q - p) >= 1e-9:
        w = np.concatenate([p[None], w])
        checked = np.r_[leg_ok, np.ones(len(w) - 2, dtype=bool)]
    else:
        checked = np.ones(len(w) - 1, dtype=bool)
    return _finish(world, w, checked, first_item=1, note=note, t0=t0)


def path_home(world: World, position: Sequence[float], *, home_enu: Sequence[float],
              altitude_m: float, config: PlannerConfig | None = None,
              margin_m: float = DEFAULT_MARGIN_M) -> FlightPath:
    """From ``position`` to ``altitude_m`` above home, then the descent to the ground there:
    a return planned around the obstacles (never the autopilot's straight-line RTL)."""
    t0 = time.perf_counter()
    home = np.array(home_enu, dtype=float)
    hi = math.inf if world.max_alt is None else world.max_alt
    above = np.array([home[0], home[1], min(max(altitude_m, world.min_alt), hi)])
    fp = path_from(world, position, config=config, margin_m=margin_m, target=above)
    w = np.concatenate([fp.waypoints, home[None]])
    checked = np.r_[fp.checked, True]
    return _finish(world, w, checked, first_item=fp.first_item, land=True, note=fp.note, t0=t0)


def land_is_clear(world: World, position: Sequence[float], *, ground_up_m: float = 0.0
                  ) -> tuple[bool, str]:
    """Whether the column below ``position`` down to the ground is clear by the clearance
    (so that landing there is safe); and why not."""
    p = np.array(position, dtype=float)
    ground = np.array([p[0], p[1], ground_up_m])
    if p[2] - ground_up_m < 1e-6:
        return True, ""
    try:
        check_segments(np.stack([p, ground]), world.obstacles, world.clearance)
    except VerificationError as exc:
        return False, str(exc)
    return True, ""


# -- watching ---------------------------------------------------------------------------------

def _point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    d = b - a
    len2 = np.einsum("ij,ij->i", d, d)
    t = np.clip(np.einsum("ij,ij->i", p - a, d) / np.where(len2 > 0, len2, 1.0), 0.0, 1.0)
    return np.linalg.norm(a + d * t[:, None] - p, axis=1)


def deviation_m(waypoints: np.ndarray, next_index: int, position: Sequence[float]) -> float:
    """Distance from ``position`` to the part of the path still to fly: from the waypoint
    before ``next_index`` to the end."""
    w = np.asarray(waypoints, dtype=float)
    k = min(max(1, int(next_index)), len(w) - 1)
    p = np.asarray(position, dtype=float)
    return float(_point_segment_distance(p, w[k - 1:-1], w[k:]).min())


def first_blocked(world: World, polyline: np.ndarray, *, checked: Sequence[bool] | None = None
                  ) -> str | None:
    """None when every (checked) segment of ``polyline`` keeps the clearance; else the
    verification's one line naming the segment and the obstacle."""
    w = np.asarray(polyline, dtype=float)
    if len(w) < 2:
        return None
    flags = np.ones(len(w) - 1, dtype=bool) if checked is None else np.asarray(checked, bool)
    try:
        _checked(world, w, flags, bounded_from=0, bounded_to=0)
    except VerificationError as exc:
        return str(exc)
    return None
