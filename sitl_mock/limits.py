"""The bounds of every setting of the mock, in one place.

The command line checks its flags against these when it parses them (one error line, exit code
2); :class:`~sitl_mock.autopilot.VehicleConfig` and :class:`~sitl_mock.faults.FaultConfig`
check the same bounds when they are built from Python. Every number must be finite: NaN and
infinities are refused everywhere.

==========================  ==============================  ===================================
setting                     allowed                         flag
==========================  ==============================  ===================================
speedup                     0 < X <= 1000                   ``--speedup``
cruise speed                0 < V <= 100 m/s                ``--speed``
wind                        speed (magnitude of E,N) <= 50  ``--wind``
home latitude, longitude    -90..90, -180..180 degrees      ``--home``
home altitude               -1000..20000 m AMSL             ``--home``
link delay                  0..60000 ms (0..60 s)           ``--delay-ms``
loss, duplicate, reorder    0..1                            ``--loss`` ``--duplicate`` ...
duration                    0 < S <= 2592000 s (30 days)    ``--duration``
ready after                 0..3600 vehicle seconds         ``--ready-after``
seed                        an integer 0..4294967295        ``--seed``
link port                   1..65535 (udpin: 0 = any)       ``--link``
links                       host resolves; no two links     ``--link``
                            bind or send to one address
==========================  ==============================  ===================================

Why the speedup stops at 1000: the physics steps 0.1 s of vehicle time, so 1000x is 10,000
steps per real second and 200 steps (20 vehicle seconds, up to 2 km of flight at 100 m/s)
between two turns of the runner's loop; faster, the telemetry would skip whole legs.

However fast the vehicle is asked to go, one call of ``Autopilot.poll`` or ``receive`` runs at
most :data:`MAX_STEPS_PER_CALL` physics steps; when more are due (a slow machine, a process
that was stopped, a clock jump) the vehicle's clock falls behind the link's instead of
catching up, so the runner's loop always comes back to its stop checks (signals,
``--duration``) within milliseconds.

>>> SPEEDUP.check(10.0, "speedup")
10.0
>>> SPEEDUP.check(float("inf"), "speedup")
Traceback (most recent call last):
...
sitl_mock.errors.ConfigError: speedup inf is not finite; expected a number more than 0 and at most 1000 (times real time)
>>> PROBABILITY.describe()
'a number from 0 to 1'
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

from .errors import ConfigError

__all__ = [
    "ALTITUDE_M",
    "DELAY_MS",
    "DELAY_S",
    "DURATION_S",
    "LATITUDE_DEG",
    "LONGITUDE_DEG",
    "MAX_DELAY_S",
    "MAX_SPEEDUP",
    "MAX_STEPS_PER_CALL",
    "NOT_NEGATIVE",
    "POSITIVE",
    "PROBABILITY",
    "READY_AFTER_S",
    "SEED",
    "SPEEDUP",
    "SPEED_M_S",
    "WIND_M_S",
    "WIND_PART_M_S",
    "Range",
    "check_wind",
]


@dataclass(frozen=True)
class Range:
    """A closed range of finite numbers (``low`` itself excluded if ``low_open``)."""

    low: float
    high: float
    unit: str = ""
    low_open: bool = False
    integer: bool = False

    def __contains__(self, value: object) -> bool:
        if not self._kind_ok(value):
            return False
        if not _finite(value):
            return False
        above = value > self.low if self.low_open else value >= self.low  # type: ignore[operator]
        return above and value <= self.high  # type: ignore[operator]

    def _kind_ok(self, value: object) -> bool:
        if isinstance(value, bool):
            return False
        return isinstance(value, numbers.Integral if self.integer else numbers.Real)

    def describe(self) -> str:
        """'a number from 0 to 1', 'a number more than 0 and at most 100 m/s', ..."""
        kind = "an integer" if self.integer else "a number"
        low, high = _g(self.low), _g(self.high)
        text = (f"{kind} more than {low} and at most {high}" if self.low_open
                else f"{kind} from {low} to {high}")
        return f"{text} {self.unit}" if self.unit else text

    def problem(self, value: object, shown: str | None = None) -> str | None:
        """Why ``value`` is not allowed (``shown`` as it was written), or None if it is."""
        if value in self:
            return None
        shown = repr(value) if shown is None else shown
        if not self._kind_ok(value):
            kind = "an integer" if self.integer else "a number"
            return f"{shown} is not {kind}; expected {self.describe()}"
        if not _finite(value):
            return f"{shown} is not finite; expected {self.describe()}"
        return f"{shown} is out of range; expected {self.describe()}"

    def check(self, value, name: str):
        """``value`` if allowed, else :class:`ConfigError` naming ``name``, value and range."""
        problem = self.problem(value)
        if problem is not None:
            raise ConfigError(f"{name} {problem}")
        return value


def _finite(value) -> bool:
    # An int is finite however large (math.isfinite would overflow converting it).
    return isinstance(value, numbers.Integral) or math.isfinite(value)


def _g(x: float) -> str:
    return f"{x:g}" if abs(x) < 1e6 else str(int(x))


#: At most this many times real time. The physics steps 0.1 s of vehicle time (see above).
MAX_SPEEDUP = 1000.0
SPEEDUP = Range(0.0, MAX_SPEEDUP, "(times real time)", low_open=True)
#: Horizontal cruise speed (the flag, VehicleConfig.speed_m_s, DO_CHANGE_SPEED, DO_REPOSITION).
SPEED_M_S = Range(0.0, 100.0, "m/s", low_open=True)
#: The mean wind's speed, the magnitude of (east, north); gusts come on top.
WIND_M_S = Range(0.0, 50.0, "m/s")
#: ... and so each of its components.
WIND_PART_M_S = Range(-WIND_M_S.high, WIND_M_S.high, "m/s")
LATITUDE_DEG = Range(-90.0, 90.0, "degrees")
LONGITUDE_DEG = Range(-180.0, 180.0, "degrees")
ALTITUDE_M = Range(-1000.0, 20000.0, "m")
#: The fixed delay of every datagram.
MAX_DELAY_S = 60.0
DELAY_S = Range(0.0, MAX_DELAY_S, "s")
DELAY_MS = Range(0.0, MAX_DELAY_S * 1000.0, "ms")
PROBABILITY = Range(0.0, 1.0)
#: --duration: at most 30 days (without it the mock runs until stopped).
DURATION_S = Range(0.0, 30 * 86400.0, "seconds", low_open=True)
#: Vehicle seconds from boot until it may arm.
READY_AFTER_S = Range(0.0, 3600.0, "seconds")
SEED = Range(0, 2**32 - 1, integer=True)
#: The most physics steps one call of Autopilot.poll/receive runs (100 vehicle seconds at the
#: 0.1 s step: five times what one 20 ms turn of the runner needs at MAX_SPEEDUP).
MAX_STEPS_PER_CALL = 1000
#: Settings without a flag (VehicleConfig.step_s, heartbeat_period_s, ...): finite and positive,
#: or finite and not negative.
POSITIVE = Range(0.0, 1e9, low_open=True)
NOT_NEGATIVE = Range(0.0, 1e9)


def check_wind(wind_m_s, name: str) -> tuple[float, float]:
    """``wind_m_s`` (east, north) if both are finite and its speed is within ``WIND_M_S``."""
    try:
        east, north = wind_m_s
    except (TypeError, ValueError):
        raise ConfigError(f"{name} {wind_m_s!r} is not (east, north) in m/s") from None
    for part, value in (("east", east), ("north", north)):
        problem = WIND_PART_M_S.problem(value)
        if problem is not None:
            raise ConfigError(f"{name} {part} {problem}")
    speed = math.hypot(east, north)
    if speed not in WIND_M_S:
        raise ConfigError(f"{name}: the wind speed {speed:g} m/s is out of range; expected "
                          f"{WIND_M_S.describe()}")
    return east, north
