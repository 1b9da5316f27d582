"""Local ENU metres <-> WGS84 around a scenario's origin (pymap3d, WGS84 ellipsoid).

The planner's "up" is height above the origin. MAVLink sends it as the altitude relative to home
(frame 6), not as the ellipsoidal height of the tangent plane, which rises above the ellipsoid
with distance (about 2 m at 5 km). So ``enu_to_wgs84`` returns ``alt_rel_m = up`` exactly, and
``wgs84_to_enu`` finds the ENU point that has the given latitude, longitude and up.

>>> from planner import Origin
>>> o = Origin(lat_deg=47.397742, lon_deg=8.545594, alt_m=488.0)
>>> lat, lon, alt = enu_to_wgs84([[1000.0, 500.0, 50.0]], o)[0]
>>> round(float(alt), 3), [round(float(v), 3) for v in wgs84_to_enu([[lat, lon, alt]], o)[0]]
(50.0, [1000.0, 500.0, 50.0])
>>> deg_to_e7(47.39774205), deg_to_e7(-0.00000005)
(473977421, -1)
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pymap3d

from .errors import MissionBuildError

__all__ = ["amsl_m", "deg_to_e7", "e7_to_deg", "enu_to_wgs84", "wgs84_to_enu"]


def _origin_tuple(origin: Any) -> tuple[float, float, float]:
    return float(origin.lat_deg), float(origin.lon_deg), float(origin.alt_m)


def enu_to_wgs84(enu_m: Any, origin: Any) -> np.ndarray:
    """(N, 3) ENU metres -> (N, 3) ``[lat_deg, lon_deg, alt_rel_m]``; ``alt_rel_m`` is the "up".

    Parameters
    ----------
    enu_m : (N, 3) or (3,) east, north, up in metres from ``origin``; not modified.
    origin : an object with ``lat_deg``, ``lon_deg``, ``alt_m`` (``planner.Origin``).
    """
    p = np.array(enu_m, dtype=float, ndmin=2)
    if p.ndim != 2 or p.shape[1] != 3:
        raise MissionBuildError(f"enu_m: expected (N, 3) metres, got shape {p.shape}")
    lat0, lon0, h0 = _origin_tuple(origin)
    lat, lon, _ = pymap3d.enu2geodetic(p[:, 0], p[:, 1], p[:, 2], lat0, lon0, h0)
    return np.column_stack([np.atleast_1d(lat), np.atleast_1d(lon), p[:, 2]])


def wgs84_to_enu(lla: Any, origin: Any, *, iterations: int = 4) -> np.ndarray:
    """Inverse of :func:`enu_to_wgs84`: ``[lat_deg, lon_deg, alt_rel_m]`` -> ENU metres.

    The ENU point whose latitude and longitude are the given ones and whose up equals
    ``alt_rel_m`` is found by correcting the ellipsoidal height a few times (each pass shrinks
    the error by the tangent-plane slope, about 1e-3 per km, so 4 passes reach nanometres).
    """
    q = np.array(lla, dtype=float, ndmin=2)
    if q.ndim != 2 or q.shape[1] != 3:
        raise MissionBuildError(f"lla: expected (N, 3) [lat_deg, lon_deg, alt_rel_m], got {q.shape}")
    lat0, lon0, h0 = _origin_tuple(origin)
    up = q[:, 2]
    h = h0 + up
    e = n = u = np.zeros_like(up)
    for _ in range(max(1, iterations)):
        e, n, u = (np.atleast_1d(v) for v in
                   pymap3d.geodetic2enu(q[:, 0], q[:, 1], h, lat0, lon0, h0))
        h = h + (up - u)
    return np.column_stack([e, n, up])


def deg_to_e7(deg: float) -> int:
    """Degrees -> degE7 integer, rounded half away from zero (never truncated)."""
    v = float(deg) * 1e7
    if not math.isfinite(v):
        raise MissionBuildError(f"coordinate {deg!r} is not finite")
    return math.floor(v + 0.5) if v >= 0 else -math.floor(-v + 0.5)


def e7_to_deg(e7: int) -> float:
    return int(e7) / 1e7


def amsl_m(alt_rel_m: float, origin: Any) -> float:
    """Altitude above mean sea level of a point ``alt_rel_m`` above the origin's ground."""
    return float(origin.alt_m) + float(alt_rel_m)
