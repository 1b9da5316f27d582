"""What the vehicle says about itself, gathered from its telemetry, pure.

:class:`VehicleState` takes every message from the autopilot (``update(msg, now_s)``) and keeps
the latest of each kind: armed and mode (HEARTBEAT), position and velocity
(GLOBAL_POSITION_INT, in the scenario's ENU frame once a fix and the home are known), home
(HOME_POSITION), the mission's progress (MISSION_CURRENT, MISSION_ITEM_REACHED), landed state
(EXTENDED_SYS_STATE), the GPS fix and the vehicle's texts (STATUSTEXT).

ENU "up" is the altitude above the scenario origin's ground: the vehicle's altitude above home
plus home's altitude above the origin (the mission's relative altitudes are flown above home).

>>> from planner import Origin
>>> from .protocol import GlobalPositionInt, Heartbeat, HomePosition
>>> v = VehicleState("ardupilot", Origin(lat_deg=47.397742, lon_deg=8.545594, alt_m=488.0))
>>> v.update(HomePosition(latitude=473977420, longitude=85455940, altitude=489_000), 0.0)
>>> v.update(GlobalPositionInt(time_boot_ms=1, lat=473977420, lon=85455940, alt=509_000,
...                            relative_alt=20_000, vx=100, vy=0, vz=0), 0.1)
>>> [round(float(x), 3) + 0.0 for x in v.position_enu], v.velocity_enu.tolist()
([0.0, 0.0, 21.0], [0.0, 1.0, 0.0])
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np

from planner.geodesy import wgs84_to_enu

from .modes import mode_name
from .protocol import (
    ExtendedSysState,
    GlobalPositionInt,
    GpsRawInt,
    Heartbeat,
    HomePosition,
    LandedState,
    Message,
    MissionCurrent,
    MissionItemReached,
    StatusText,
)

__all__ = ["StatusLine", "VehicleState"]

_ARMED = 128  # MAV_MODE_FLAG_SAFETY_ARMED


@dataclass(frozen=True)
class StatusLine:
    """One STATUSTEXT with when it arrived."""

    t_s: float
    severity: int
    text: str


class VehicleState:
    """The latest of the vehicle's telemetry (see the module docstring)."""

    def __init__(self, flavour: str, origin: Any) -> None:
        self.flavour = flavour
        self.origin = origin
        self.armed: bool | None = None
        self.custom_mode: int | None = None
        self.mode: str | None = None
        self.heartbeat_s: float | None = None
        self.last_message_s: float | None = None
        self.has_fix = False
        self.gps_fix_type: int | None = None
        self.lla: tuple[float, float, float] | None = None   # lat_deg, lon_deg, alt_m AMSL
        self.relative_alt_m: float | None = None
        self.position_enu: np.ndarray | None = None
        self.velocity_enu = np.zeros(3)
        self.position_s: float | None = None
        self.home_lla: tuple[float, float, float] | None = None
        self.home_s: float | None = None
        self.landed_state: int | None = None
        self.mission_seq: int | None = None
        self.mission_total: int | None = None
        self.mission_state: int | None = None
        self.mission_current_s: float | None = None
        self.reached: deque[tuple[int, float]] = deque(maxlen=64)
        self.texts: deque[StatusLine] = deque(maxlen=32)

    # -- derived --------------------------------------------------------------------------

    @property
    def home_up_m(self) -> float:
        """Home's altitude above the origin's ground (0 until home is known)."""
        if self.home_lla is None or self.origin is None:
            return 0.0
        return self.home_lla[2] - float(self.origin.alt_m)

    @property
    def home_enu(self) -> np.ndarray | None:
        """Home in the ENU frame (on the ground there)."""
        if self.home_lla is None or self.origin is None:
            return None
        lat, lon, _ = self.home_lla
        return wgs84_to_enu([[lat, lon, self.home_up_m]], self.origin)[0]

    @property
    def on_ground(self) -> bool | None:
        """From EXTENDED_SYS_STATE when the vehicle sends it, else None."""
        if self.landed_state is None or self.landed_state == LandedState.UNDEFINED:
            return None
        return self.landed_state == LandedState.ON_GROUND

    @property
    def airborne(self) -> bool:
        """In the air: as the vehicle says, or (without EXTENDED_SYS_STATE) armed and more
        than a metre above home."""
        g = self.on_ground
        if g is not None:
            return not g
        return bool(self.armed) and (self.relative_alt_m or 0.0) > 1.0

    def age_s(self, now_s: float) -> float:
        """Seconds since the last message from the vehicle (inf: none yet)."""
        return math.inf if self.last_message_s is None else now_s - self.last_message_s

    def reached_since(self, t_s: float) -> list[int]:
        return [seq for seq, t in self.reached if t >= t_s]

    def texts_since(self, t_s: float) -> list[str]:
        return [line.text for line in self.texts if line.t_s >= t_s]

    # -- input ----------------------------------------------------------------------------

    def update(self, msg: Message, now_s: float) -> None:
        self.last_message_s = now_s
        if isinstance(msg, Heartbeat):
            self.heartbeat_s = now_s
            self.armed = bool(msg.base_mode & _ARMED)
            self.custom_mode = int(msg.custom_mode)
            self.mode = mode_name(self.flavour, msg.custom_mode)
        elif isinstance(msg, GlobalPositionInt):
            self._position(msg, now_s)
        elif isinstance(msg, HomePosition):
            if msg.latitude != 0 or msg.longitude != 0:
                self.home_lla = (msg.latitude / 1e7, msg.longitude / 1e7, msg.altitude / 1000.0)
                self.home_s = now_s
        elif isinstance(msg, MissionCurrent):
            self.mission_seq = int(msg.seq)
            self.mission_total = int(msg.total)
            self.mission_state = int(msg.mission_state)
            self.mission_current_s = now_s
        elif isinstance(msg, MissionItemReached):
            self.reached.append((int(msg.seq), now_s))
        elif isinstance(msg, ExtendedSysState):
            self.landed_state = int(msg.landed_state)
        elif isinstance(msg, GpsRawInt):
            self.gps_fix_type = int(msg.fix_type)
        elif isinstance(msg, StatusText):
            self.texts.append(StatusLine(now_s, int(msg.severity), msg.text))

    def _position(self, msg: GlobalPositionInt, now_s: float) -> None:
        if not msg.has_fix:
            self.has_fix = False
            return
        self.has_fix = True
        lat, lon = msg.lat / 1e7, msg.lon / 1e7
        self.lla = (lat, lon, msg.alt / 1000.0)
        self.relative_alt_m = msg.relative_alt / 1000.0
        # NED cm/s -> ENU m/s
        self.velocity_enu = np.array([msg.vy, msg.vx, -msg.vz], dtype=float) / 100.0
        self.position_s = now_s
        if self.origin is None:
            return
        if self.home_lla is not None:
            up = self.relative_alt_m + self.home_up_m
        else:
            up = msg.alt / 1000.0 - float(self.origin.alt_m)
        self.position_enu = wgs84_to_enu([[lat, lon, up]], self.origin)[0]
