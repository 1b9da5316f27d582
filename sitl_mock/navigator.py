"""What the vehicle is flying towards: the stored mission in AUTO, and RTL and LAND.

No MAVLink I/O and no clock: :meth:`Navigator.step` is called once per physics step with the
body and the simulated time, and says where to fly (a :class:`Setpoint`) and what happened
(:class:`NavEvent` s: an item reached, the mission complete, a touchdown, a text). The mission
is read from the :class:`~sitl_mock.mission_server.MissionServer` at every step, by its current
seq, so a mission replaced in flight, or a new current item, is flown from the next step on.

Items flown: NAV_TAKEOFF (climb where it is; PX4, already in the air, flies to the item's
position and altitude as to a waypoint, turning back if it had passed it), NAV_WAYPOINT and the
loiters (param1 hold time, NAV_WAYPOINT param2 acceptance radius; latitude 0 and longitude 0
mean "here"), NAV_LAND (fly there, then descend), NAV_RETURN_TO_LAUNCH, DO_CHANGE_SPEED,
DO_JUMP. Other DO_/CONDITION_ items are passed over. MISSION_ITEM_REACHED is due for every NAV
item once reached and its hold time is over (ArduPilot also reports NAV_TAKEOFF; so does PX4).

A current item that changes under the vehicle (an upload in flight) is flown at once. ArduPilot
restarts only a waypoint that way ("Auto mission changed, restarted command"); a takeoff, land
or RTL in progress runs to its end first. A current seq past the end of the mission (an
ArduPilot upload shorter than the current index) makes the vehicle hold where it is.

After the last item the mission is complete and the vehicle holds. ArduPilot keeps it complete
through uploads; a new current item then stops it at that item (:attr:`Navigator.waiting`,
reported NOT_STARTED) until :meth:`Navigator.start` (MISSION_START, or AUTO entered). PX4 flies
on from a new current item, or from item 0 of a new upload, at once.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

from .flavour import Flavour
from .flight import Body
from .geo import LocalFrame
from .mavlink import dialect as mav
from .mission_server import MISSION, MissionItem, MissionServer

__all__ = ["Land", "NavEvent", "Navigator", "Rtl", "Setpoint", "item_altitude_m"]

_WAYPOINTS = frozenset({
    mav.MAV_CMD_NAV_WAYPOINT, mav.MAV_CMD_NAV_SPLINE_WAYPOINT, mav.MAV_CMD_NAV_LOITER_TURNS,
    mav.MAV_CMD_NAV_LOITER_TIME, mav.MAV_CMD_NAV_LOITER_UNLIM, mav.MAV_CMD_NAV_LOITER_TO_ALT,
})
_RELATIVE_FRAMES = frozenset({mav.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                              mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mav.MAV_FRAME_MISSION})
_TERRAIN_FRAMES = frozenset({mav.MAV_FRAME_GLOBAL_TERRAIN_ALT,
                             mav.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT})
_TAKEOFF_DONE_M = 0.5      # a takeoff is done this close to its altitude
_LAND_APPROACH_M = 1.0     # NAV_LAND descends once this close to its point


@dataclass(frozen=True)
class Setpoint:
    """Fly to (east_m, north_m, alt_m AMSL) at ``speed_m_s`` (None: the vehicle's speed)."""

    east_m: float
    north_m: float
    alt_m: float
    speed_m_s: float | None = None


class NavEvent(enum.Enum):
    REACHED = "reached"        # value: the seq
    COMPLETE = "complete"      # the last item is done
    TOUCHDOWN = "touchdown"    # landed at the end of a LAND or RTL: disarm
    TEXT = "text"              # value: (MAV_SEVERITY, text) of a STATUSTEXT for the pilot


def item_altitude_m(item: MissionItem, home_alt_m: float, ground_alt_m: float) -> float:
    """The item's altitude AMSL from its frame (relative to home, to terrain, or AMSL)."""
    if item.frame in _RELATIVE_FRAMES:
        return home_alt_m + item.z
    if item.frame in _TERRAIN_FRAMES:
        return ground_alt_m + item.z  # flat terrain at the ground altitude of the origin
    return item.z


class Land:
    """Descend where it is (or fly to ``point`` first, at the current altitude), then touch down."""

    def __init__(self, body: Body, point: tuple[float, float] | None = None) -> None:
        self.point = point if point is not None else (body.east_m, body.north_m)
        self._approach_alt = body.alt_m
        self._descending = point is None

    def setpoint(self, body: Body) -> Setpoint:
        e, n = self.point
        if not self._descending:
            if math.hypot(e - body.east_m, n - body.north_m) <= _LAND_APPROACH_M:
                self._descending = True
            else:
                return Setpoint(e, n, self._approach_alt)
        return Setpoint(e, n, body.ground_alt_m - 1.0)

    def done(self, body: Body) -> bool:
        return self._descending and body.landed


class Rtl:
    """Climb to the return altitude if lower, fly home at it, land there."""

    def __init__(self, body: Body, home: tuple[float, float, float], rtl_height_m: float) -> None:
        self.home = home
        self.return_alt_m = max(body.alt_m, home[2] + rtl_height_m)
        self._phase = "climb"
        self._land: Land | None = None

    def setpoint(self, body: Body) -> Setpoint:
        he, hn, _ = self.home
        if self._phase == "climb":
            if body.alt_m >= self.return_alt_m - _TAKEOFF_DONE_M:
                self._phase = "return"
            else:
                return Setpoint(body.east_m, body.north_m, self.return_alt_m)
        if self._phase == "return":
            if math.hypot(he - body.east_m, hn - body.north_m) <= _LAND_APPROACH_M:
                self._phase = "land"
                self._land = Land(body)
            else:
                return Setpoint(he, hn, self.return_alt_m)
        assert self._land is not None
        return self._land.setpoint(body)

    def done(self, body: Body) -> bool:
        return self._land is not None and self._land.done(body)


@dataclass
class _Active:
    seq: int
    item: MissionItem
    kind: str                       # "takeoff", "goto", "land", "rtl"
    target: tuple[float, float, float]
    radius_m: float
    hold_s: float                   # math.inf: loiter for ever
    arrived_s: float | None = None
    climb_first_alt_m: float | None = None   # PX4 takes off before a first waypoint
    land: Land | None = None
    rtl: Rtl | None = None


class Navigator:
    """Flies the stored mission (see the module docstring)."""

    def __init__(self, server: MissionServer, flavour: Flavour, frame: LocalFrame, *,
                 acceptance_radius_m: float = 2.0, rtl_height_m: float | None = None) -> None:
        self.server = server
        self.flavour = flavour
        self.frame = frame
        self.acceptance_radius_m = acceptance_radius_m
        self.rtl_height_m = flavour.rtl_altitude_m if rtl_height_m is None else rtl_height_m
        self.speed_m_s: float | None = None      # DO_CHANGE_SPEED
        self.complete = False
        self.waiting = False                     # stopped at the current item until start()
        self._active: _Active | None = None
        self._hold: tuple[float, float, float] | None = None
        self._jumps: dict[int, int] = {}
        self._revision = server.revision(MISSION)

    # ------------------------------------------------------------------ control

    def restart_if_complete(self) -> None:
        """Entering AUTO after the end starts the mission again from its first item."""
        if self.complete:
            self.server.set_current(1 if self.flavour.home_at_seq0 else 0)
            self.complete = False
            self._active = None
            self._jumps.clear()

    def start(self) -> None:
        """MISSION_START or AUTO entered: from the first item if complete, else from the current."""
        self.restart_if_complete()
        self.waiting = False

    def current_item_set(self) -> None:
        """A new current item was set: a finished mission goes on from it, or waits there."""
        if not self.complete:
            return
        self.complete = False
        if self.flavour.complete_until_start:
            # ArduPilot: the mission is stopped at that item until MISSION_START.
            self.waiting = True
            self._active = None

    def forget(self) -> None:
        """Leave the active item (another mode takes over); it is taken up again on return."""
        self._active = None
        self._hold = None

    def first_nav_item(self) -> MissionItem | None:
        """The first NAV item at or after the current seq (ArduPilot's takeoff check)."""
        for it in self.server.stored(MISSION)[self.server.current_seq:]:
            if self.flavour.home_at_seq0 and it.seq == 0:
                continue
            if it.command < mav.MAV_CMD_NAV_LAST:
                return it
        return None

    # ------------------------------------------------------------------ stepping

    def step(self, body: Body, sim_s: float, home: tuple[float, float, float]
             ) -> tuple[Setpoint, list[tuple[NavEvent, object]]]:
        """Where to fly during the next physics step, and what happened."""
        events: list[tuple[NavEvent, object]] = []
        if self.server.revision(MISSION) != self._revision:
            self._revision = self.server.revision(MISSION)
            self._jumps.clear()
            if not self.flavour.complete_until_start:
                self.complete = False  # PX4 flies a new upload; ArduPilot's mission stays done
        if self.waiting:
            return self._hold_here(body), events
        for _ in range(64):  # DO items are done at once; DO_JUMP loops are bounded per step
            active = self._activate(body, home, events)
            if active is None or active.kind != "do":
                break
        if active is None or active.kind == "do":
            return self._hold_here(body), events
        self._hold = None
        setpoint = self._fly(active, body, home)
        if self._reached(active, body, sim_s):
            events += self._finish(active)
            if active.kind in ("land", "rtl"):
                events.append((NavEvent.TOUCHDOWN, active.seq))
        return setpoint, events

    def _activate(self, body: Body, home: tuple[float, float, float],
                  events: list) -> _Active | None:
        stored = self.server.stored(MISSION)
        seq = self.server.current_seq
        if self.flavour.home_at_seq0 and seq == 0 and len(stored) > 1:
            self.server.set_current(1)
            seq = 1
        if self.complete or seq >= len(stored) or (self.flavour.home_at_seq0 and seq == 0):
            self._active = None
            return None
        item = stored[seq]
        active = self._active
        if active is not None and active.seq == seq and active.kind != "do":
            if active.item == item:
                return active
            restart_text = self.flavour.restart_text
            if restart_text is not None:
                # ArduCopter restarts the current command from the new mission only in its
                # waypoint submode; a takeoff, land or RTL under way goes on as it was.
                if active.kind != "goto":
                    return active
                events.append((NavEvent.TEXT, (mav.MAV_SEVERITY_CRITICAL, restart_text)))
        self._active = self._start(seq, item, body, home, events)
        return self._active

    def _start(self, seq: int, item: MissionItem, body: Body,
               home: tuple[float, float, float], events: list) -> _Active:
        here = (body.east_m, body.north_m, body.alt_m)
        cmd = item.command
        if cmd >= mav.MAV_CMD_NAV_LAST:
            self._do_command(seq, item, events)
            return _Active(seq, item, "do", here, 0.0, 0.0)
        alt = item_altitude_m(item, home[2], body.ground_alt_m)
        if item.x == 0 and item.y == 0:
            e, n = body.east_m, body.north_m
        else:
            e, n = self.frame.to_local(item.latitude_deg, item.longitude_deg)
        if cmd == mav.MAV_CMD_NAV_TAKEOFF:
            if not body.landed and self.flavour.airborne_takeoff_flies_there:
                # PX4 in the air flies to the takeoff point as to a waypoint: no reach on the spot.
                return _Active(seq, item, "goto", (e, n, alt), self.acceptance_radius_m, 0.0)
            alt = max(alt, body.alt_m) if not body.landed else alt
            return _Active(seq, item, "takeoff", (body.east_m, body.north_m, alt), 0.0, 0.0)
        if cmd == mav.MAV_CMD_NAV_LAND:
            point = None if (item.x == 0 and item.y == 0) else (e, n)
            return _Active(seq, item, "land", (e, n, body.ground_alt_m), 0.0, 0.0,
                           land=Land(body, point))
        if cmd == mav.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            return _Active(seq, item, "rtl", home, 0.0, 0.0,
                           rtl=Rtl(body, home, self.rtl_height_m))
        radius = self.acceptance_radius_m
        hold = 0.0
        if cmd == mav.MAV_CMD_NAV_WAYPOINT:
            radius = item.param2 if item.param2 > 0 else radius
            hold = max(0.0, item.param1)
        elif cmd == mav.MAV_CMD_NAV_LOITER_TIME:
            hold = max(0.0, item.param1)
        elif cmd == mav.MAV_CMD_NAV_LOITER_UNLIM:
            hold = math.inf
        elif cmd not in _WAYPOINTS:
            # An unknown NAV command: fly to its position if it has one, then go on.
            pass
        active = _Active(seq, item, "goto", (e, n, alt), radius, hold)
        if body.landed and not self.flavour.needs_takeoff_item:
            # PX4 takes off where it stands before flying to a first waypoint.
            active.climb_first_alt_m = max(alt, body.ground_alt_m + self.flavour.takeoff_altitude_m)
        return active

    def _do_command(self, seq: int, item: MissionItem, events: list) -> None:
        nxt = seq + 1
        if item.command == mav.MAV_CMD_DO_CHANGE_SPEED and item.param2 > 0:
            self.speed_m_s = float(item.param2)
        elif item.command == mav.MAV_CMD_DO_JUMP:
            repeat = int(item.param2)
            done = self._jumps.get(seq, 0)
            if repeat < 0 or done < repeat:
                self._jumps[seq] = done + 1
                nxt = int(item.param1)
        self._go_to_seq(nxt, events)

    def _fly(self, active: _Active, body: Body, home: tuple[float, float, float]) -> Setpoint:
        if active.kind == "land":
            assert active.land is not None
            return self._with_speed(active.land.setpoint(body))
        if active.kind == "rtl":
            assert active.rtl is not None
            return self._with_speed(active.rtl.setpoint(body))
        if active.climb_first_alt_m is not None:
            if body.alt_m >= active.climb_first_alt_m - _TAKEOFF_DONE_M:
                active.climb_first_alt_m = None
            else:
                return Setpoint(body.east_m, body.north_m, active.climb_first_alt_m)
        e, n, a = active.target
        return Setpoint(e, n, a, self.speed_m_s)

    def _with_speed(self, sp: Setpoint) -> Setpoint:
        return Setpoint(sp.east_m, sp.north_m, sp.alt_m, self.speed_m_s)

    def _reached(self, active: _Active, body: Body, sim_s: float) -> bool:
        if active.kind == "land":
            return active.land is not None and active.land.done(body)
        if active.kind == "rtl":
            return active.rtl is not None and active.rtl.done(body)
        if active.kind == "takeoff":
            return body.alt_m >= active.target[2] - _TAKEOFF_DONE_M
        if active.climb_first_alt_m is not None:
            return False
        if active.arrived_s is None:
            if body.distance_to(active.target) > active.radius_m:
                return False
            active.arrived_s = sim_s
        return sim_s - active.arrived_s >= active.hold_s

    def _finish(self, active: _Active) -> list[tuple[NavEvent, object]]:
        events: list[tuple[NavEvent, object]] = [(NavEvent.REACHED, active.seq)]
        if self.flavour.home_at_seq0:
            events.append((NavEvent.TEXT, (mav.MAV_SEVERITY_INFO,
                                           f"Reached command #{active.seq}")))
        self._go_to_seq(active.seq + 1, events)
        return events

    def _go_to_seq(self, seq: int, events: list) -> None:
        if seq < self.server.count(MISSION) and self.server.set_current(seq):
            return
        if not self.complete:
            self.complete = True
            events.append((NavEvent.COMPLETE, None))
            if self.flavour.home_at_seq0:
                events.append((NavEvent.TEXT, (mav.MAV_SEVERITY_INFO, "Mission complete")))
        self._active = None

    def _hold_here(self, body: Body) -> Setpoint:
        if self._hold is None:
            self._hold = (body.east_m, body.north_m, body.alt_m)
        e, n, a = self._hold
        return Setpoint(e, n, a)
