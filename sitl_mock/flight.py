"""A kinematic multicopter: it flies straight at a target within speed and climb limits.

No MAVLink and no clock here: :meth:`Body.fly_to` advances the body by ``dt_s`` simulated
seconds. The body heads for its target on a straight 3D line, scaled so that neither the
horizontal speed nor the climb or descent rate is exceeded (so a leg flown from one waypoint to
the next stays on the line between them). Wind blows it: the controller subtracts a wind
*estimate* that follows the real wind with a lag of ``wind_tau_s``, and a gusty part of the wind
(seeded, so runs repeat) keeps the estimate behind; the air speed it may use to fight the wind
is limited too. Blown off, it heads for its target again from where it is, so in wind it
leaves the planned line by metres, as a real one does in gusts.

>>> body = Body(east_m=0.0, north_m=0.0, alt_m=488.0, ground_alt_m=488.0)
>>> limits = FlightLimits(speed_m_s=5.0, climb_m_s=2.0)
>>> for _ in range(100):
...     _ = body.fly_to((0.0, 0.0, 498.0), 0.1, limits)
>>> round(body.alt_m, 3), body.landed
(498.0, False)
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass

__all__ = ["Body", "FlightLimits", "Wind"]


@dataclass(frozen=True)
class FlightLimits:
    """Speed and climb limits (m/s) and how hard the controller can fight the wind."""

    speed_m_s: float = 5.0            # horizontal speed over ground it aims for
    climb_m_s: float = 2.5
    descent_m_s: float = 1.5
    land_speed_m_s: float = 0.5       # final descent, below land_slow_alt_m above ground
    land_slow_alt_m: float = 10.0
    max_air_speed_m_s: float = 15.0   # the most air speed it may use against the wind
    wind_tau_s: float = 2.0           # lag of the wind estimate

    def __post_init__(self) -> None:
        for name in ("speed_m_s", "climb_m_s", "descent_m_s", "land_speed_m_s",
                     "max_air_speed_m_s", "wind_tau_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)}")


class Wind:
    """A steady wind (east, north m/s) plus seeded gusts of about ``gust_ratio`` of its speed."""

    def __init__(self, east_m_s: float = 0.0, north_m_s: float = 0.0, *, gust_ratio: float = 0.3,
                 gust_tau_s: float = 3.0, seed: int = 0) -> None:
        self.mean = (float(east_m_s), float(north_m_s))
        speed = math.hypot(*self.mean)
        self._sigma = gust_ratio * speed
        self._tau = gust_tau_s
        self._rng = random.Random(seed)
        self._gust = [0.0, 0.0]

    @property
    def calm(self) -> bool:
        return self.mean == (0.0, 0.0)

    def step(self, dt_s: float) -> tuple[float, float]:
        """The wind during the next ``dt_s`` (an Ornstein-Uhlenbeck gust on the mean)."""
        if self._sigma > 0:
            a = math.exp(-dt_s / self._tau)
            b = self._sigma * math.sqrt(1 - a * a)
            self._gust = [a * g + b * self._rng.gauss(0.0, 1.0) for g in self._gust]
        return self.mean[0] + self._gust[0], self.mean[1] + self._gust[1]


@dataclass
class Body:
    """Where the vehicle is: east/north metres on the local plane, altitude metres AMSL."""

    east_m: float
    north_m: float
    alt_m: float
    ground_alt_m: float
    landed: bool = True
    velocity_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)   # east, north, up
    wind_estimate_m_s: tuple[float, float] = (0.0, 0.0)
    heading_deg: float = 0.0

    @property
    def height_m(self) -> float:
        """Height above the ground below it."""
        return self.alt_m - self.ground_alt_m

    def distance_to(self, target: tuple[float, float, float]) -> float:
        e, n, a = target
        return math.sqrt((e - self.east_m) ** 2 + (n - self.north_m) ** 2 + (a - self.alt_m) ** 2)

    def fly_to(self, target: tuple[float, float, float], dt_s: float, limits: FlightLimits, *,
               wind: tuple[float, float] = (0.0, 0.0), speed_m_s: float | None = None) -> float:
        """Move for ``dt_s`` towards ``target`` (east_m, north_m, alt_m); the distance left."""
        speed = limits.speed_m_s if speed_m_s is None else speed_m_s
        te, tn, ta = target
        ta = max(ta, self.ground_alt_m)
        de, dn, da = te - self.east_m, tn - self.north_m, ta - self.alt_m
        if self.landed and da <= 0.0:
            self._rest()
            return math.hypot(de, dn)
        dist = math.sqrt(de * de + dn * dn + da * da)
        horizontal = math.hypot(de, dn)
        # The largest speed along the line that keeps every limit.
        scale = dist / dt_s
        if horizontal > 1e-9:
            scale = min(scale, speed * dist / horizontal)
        if da > 1e-9:
            scale = min(scale, limits.climb_m_s * dist / da)
        elif da < -1e-9:
            rate = limits.descent_m_s
            if self.height_m <= limits.land_slow_alt_m:
                rate = min(rate, limits.land_speed_m_s)
            scale = min(scale, rate * dist / -da)
        if dist > 1e-9:
            ve, vn, vu = de / dist * scale, dn / dist * scale, da / dist * scale
        else:
            ve = vn = vu = 0.0
        self._move(ve, vn, vu, dt_s, limits, wind)
        return self.distance_to((te, tn, ta))

    def _move(self, ve: float, vn: float, vu: float, dt_s: float, limits: FlightLimits,
              wind: tuple[float, float]) -> None:
        airborne = not self.landed or vu > 0
        if airborne:
            # Ask for air velocity = wanted ground velocity - wind estimate, within limits.
            we, wn = self.wind_estimate_m_s
            ae, an = ve - we, vn - wn
            air = math.hypot(ae, an)
            if air > limits.max_air_speed_m_s:
                ae, an = ae * limits.max_air_speed_m_s / air, an * limits.max_air_speed_m_s / air
            ge, gn = ae + wind[0], an + wind[1]
            k = min(1.0, dt_s / limits.wind_tau_s)
            self.wind_estimate_m_s = (we + (wind[0] - we) * k, wn + (wind[1] - wn) * k)
        else:
            ge = gn = 0.0
        self.east_m += ge * dt_s
        self.north_m += gn * dt_s
        self.alt_m += vu * dt_s
        self.velocity_m_s = (ge, gn, vu)
        if math.hypot(ge, gn) > 0.2:
            self.heading_deg = math.degrees(math.atan2(ge, gn)) % 360.0
        if self.alt_m <= self.ground_alt_m + 1e-6 and vu <= 0.0:
            self.alt_m = self.ground_alt_m
            self._rest()
        elif self.alt_m > self.ground_alt_m + 0.05:
            self.landed = False

    def _rest(self) -> None:
        # On the ground the wind cannot move it, and the position controller forgets its wind.
        self.landed = True
        self.velocity_m_s = (0.0, 0.0, 0.0)
        self.wind_estimate_m_s = (0.0, 0.0)
