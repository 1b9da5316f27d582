"""Flight paths as missions, laid out the way each autopilot needs them in flight, pure.

MAVLINK.md, as seen on the real autopilots:

- ArduPilot keeps the current index across an upload and restarts that command from the new
  mission. So a replanned mission keeps the flown prefix (home, takeoff, the items already
  passed) and puts the new path from the current index on: the vehicle turns towards the new
  item with the same seq, with no jump back and no set-current.
- PX4 resets the current item to 0 after an upload and flies there at once. So a replanned
  mission holds only what is still to be flown, item 0 being the next waypoint.

A :class:`FlightMission` is the items and, per seq, the ENU point the item flies to (None for
home and DO items) and whether the leg to it keeps the clearance (the way out of an obstacle's
clearance cannot).

>>> import numpy as np
>>> from planner import Origin
>>> from .mission import ItemBuilder
>>> from .replan import FlightPath
>>> b = ItemBuilder(Origin(lat_deg=47.4, lon_deg=8.5, alt_m=400.0))
>>> fp = FlightPath(waypoints=[[0, 0, 0], [0, 0, 20], [50, 0, 20]], checked=[True, True],
...                 first_item=2, takeoff=True)
>>> m = build_initial(fp, flavour="ardupilot", build=b)
>>> [Cmd(i.command).name for i in m.items], m.first_new, m.total
(['NAV_WAYPOINT', 'NAV_TAKEOFF', 'NAV_WAYPOINT'], 1, 2)
>>> r = build_replan(m, current_seq=2, fp=FlightPath(waypoints=[[20, 0, 20], [30, 5, 20],
...                  [50, 0, 20]], checked=[True, True]), build=b)
>>> len(r.items), r.first_new, r.points[2].tolist()
(4, 2, [30.0, 5.0, 20.0])
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .errors import MissionBuildError
from .mission import FLAVOURS, ItemBuilder, finish_items
from .protocol import Cmd, MissionItem
from .replan import FlightPath

__all__ = ["FlightMission", "build_initial", "build_replan"]

_NAV_LAST = 95  # MAV_CMD_NAV_LAST: commands below it are NAV commands


@dataclass(frozen=True, kw_only=True, eq=False)
class FlightMission:
    """A mission and what its items mean (see the module docstring)."""

    items: tuple[MissionItem, ...]
    points: tuple[np.ndarray | None, ...]
    leg_checked: tuple[bool, ...]
    #: the item the vehicle flies right after the upload
    first_new: int
    flavour: str

    def __post_init__(self) -> None:
        n = len(self.items)
        if len(self.points) != n or len(self.leg_checked) != n:
            raise MissionBuildError(f"flight mission: {n} items, {len(self.points)} points, "
                                    f"{len(self.leg_checked)} leg flags")
        if self.flavour not in FLAVOURS:
            raise MissionBuildError(f"flight mission: unknown flavour {self.flavour!r}")

    @property
    def total(self) -> int:
        """What MISSION_CURRENT.total reports for it (ArduPilot leaves home out)."""
        return len(self.items) - (1 if self.flavour == "ardupilot" else 0)

    @property
    def last_nav(self) -> int:
        """The seq of the last item with a point (the target, or the landing)."""
        for seq in range(len(self.items) - 1, -1, -1):
            if self.points[seq] is not None:
                return seq
        return len(self.items) - 1

    @property
    def takeoff_seq(self) -> int | None:
        for seq, it in enumerate(self.items):
            if it.command == Cmd.NAV_TAKEOFF:
                return seq
        return None

    def point(self, seq: int) -> np.ndarray | None:
        return self.points[seq] if 0 <= seq < len(self.points) else None

    def next_point_seq(self, seq: int) -> int | None:
        """The first item at or after ``seq`` that flies to a point."""
        for s in range(max(0, seq), len(self.points)):
            if self.points[s] is not None:
                return s
        return None

    def remaining(self, seq: int) -> np.ndarray:
        """The points still to fly from item ``seq`` on, (K, 3)."""
        pts = [p for p in self.points[max(0, seq):] if p is not None]
        return np.array(pts, dtype=float).reshape(-1, 3)

    def to_dict(self) -> dict[str, Any]:
        return {"flavour": self.flavour, "first_new": self.first_new,
                "items": [_item_json(it) for it in self.items],
                "points": [None if p is None else [float(v) for v in p] for p in self.points],
                "leg_checked": list(self.leg_checked)}

    @classmethod
    def from_dict(cls, d: Any) -> FlightMission:
        try:
            items = tuple(MissionItem(**{k: (float("nan") if v is None else v)
                                         for k, v in it.items()}) for it in d["items"])
            points = tuple(None if p is None else np.array(p, dtype=float) for p in d["points"])
            return cls(items=items, points=points,
                       leg_checked=tuple(bool(v) for v in d["leg_checked"]),
                       first_new=int(d["first_new"]), flavour=str(d["flavour"]))
        except (KeyError, TypeError, ValueError) as exc:
            raise MissionBuildError(f"flight mission: malformed ({exc})") from None


def _item_json(it: MissionItem) -> dict[str, Any]:
    out = it.as_dict()
    for k, v in out.items():
        if isinstance(v, float) and math.isnan(v):
            out[k] = None
    return out


def _is_nav(it: MissionItem) -> bool:
    return it.command < _NAV_LAST


def _path_items(fp: FlightPath, build: ItemBuilder
                ) -> tuple[list[MissionItem], list[np.ndarray | None], list[bool]]:
    """The waypoint (and landing) items of a path, with their points and leg flags."""
    pts = fp.item_points()
    items = build.waypoints(pts) if len(pts) else []
    points: list[np.ndarray | None] = [np.array(p) for p in pts]
    # the leg into waypoint k is segment k - 1
    legs = [bool(fp.checked[k - 1]) for k in range(fp.first_item, fp.first_item + len(pts))]
    if fp.land:
        items.append(build.land(fp.waypoints[-1]))
        points.append(np.array(fp.waypoints[-1]))
        legs.append(bool(fp.checked[-1]))
    return items, points, legs


def build_initial(fp: FlightPath, *, flavour: str, build: ItemBuilder) -> FlightMission:
    """The first mission: (home,) takeoff, (speed,) the path's waypoints."""
    if not fp.takeoff:
        return build_replan(None, current_seq=0, fp=fp, build=build, flavour=flavour)
    items: list[MissionItem] = []
    points: list[np.ndarray | None] = []
    legs: list[bool] = []
    if flavour == "ardupilot":
        items.append(build.home())
        points.append(None)
        legs.append(True)
    first = len(items)
    items.append(build.takeoff(fp.waypoints[1]))
    points.append(np.array(fp.waypoints[1]))
    legs.append(bool(fp.checked[0]))
    speed = build.speed()
    items += speed
    points += [None] * len(speed)
    legs += [True] * len(speed)
    more, more_points, more_legs = _path_items(fp, build)
    return FlightMission(items=tuple(finish_items(items + more, current=first)),
                         points=tuple(points + more_points), leg_checked=tuple(legs + more_legs),
                         first_new=first, flavour=flavour)


def build_replan(old: FlightMission | None, *, current_seq: int, fp: FlightPath,
                 build: ItemBuilder, flavour: str | None = None,
                 keep_through: int | None = None) -> FlightMission:
    """The mission that flies ``fp`` from where the vehicle is, for its flavour.

    ``current_seq``: the item the vehicle flies now. ``keep_through``: an item that must stay
    (a takeoff still climbing): ArduPilot keeps the prefix up to it, PX4 starts with it again.
    """
    flavour = flavour or (old.flavour if old is not None else None)
    if flavour not in FLAVOURS:
        raise MissionBuildError(f"flight mission: unknown flavour {flavour!r}")
    more, more_points, more_legs = _path_items(fp, build)
    if not more:
        raise MissionBuildError("flight mission: the path has no waypoint to fly to")
    items: list[MissionItem] = []
    points: list[np.ndarray | None] = []
    legs: list[bool] = []
    if flavour == "ardupilot":
        if old is None:
            items, points, legs = [build.home()], [None], [True]
        else:
            cut = max(1, current_seq)
            if keep_through is not None:
                cut = max(cut, keep_through + 1)
            # DO items the vehicle has not passed yet (a speed change) stay with the prefix
            while cut < len(old.items) and not _is_nav(old.items[cut]):
                cut += 1
            cut = min(cut, len(old.items))
            items = list(old.items[:cut])
            points = list(old.points[:cut])
            legs = list(old.leg_checked[:cut])
        first = len(items)
    else:
        if old is not None and keep_through is not None:
            items = [old.items[keep_through]]
            points = [old.points[keep_through]]
            legs = [old.leg_checked[keep_through]]
        speed = build.speed()
        items += speed
        points += [None] * len(speed)
        legs += [True] * len(speed)
        first = 0
    if flavour == "ardupilot":
        # the vehicle keeps its index: the takeoff it still climbs, or the first new item
        expect = keep_through if (old is not None and keep_through is not None) else first
    else:
        expect = 0  # PX4 starts again at 0
    return FlightMission(items=tuple(finish_items(items + more, current=expect)),
                         points=tuple(points + more_points), leg_checked=tuple(legs + more_legs),
                         first_new=expect, flavour=flavour)
