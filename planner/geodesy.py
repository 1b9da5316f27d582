"""Local ENU metres <-> WGS84 around a scenario's origin: the project's one geodesy.

The planner works in east/north/up metres on the tangent plane of ``origin`` (pymap3d, WGS84
ellipsoid). Its "up" is the altitude above the origin's ground, which MAVLink sends as the
altitude relative to home (frame 6); it is not the ellipsoidal height of the tangent plane, which
rises above the ellipsoid with distance (about 2 m at 5 km, 785 m at 100 km). So

- :func:`enu_to_wgs84` gives the latitude and longitude of the ENU point and keeps its up:
  ``[lat_deg, lon_deg, alt_rel_m = up]``;
- :func:`wgs84_to_enu` is its exact inverse: the ENU point whose latitude and longitude are the
  given ones and whose up is ``alt_rel_m``.

A footprint vertex (x, y) is the point (x, y, 0) of the plane: its latitude and longitude are
those of ``enu_to_wgs84([[x, y, 0]])``, and ``wgs84_to_enu`` with ``alt_rel_m = 0`` reads it
back. Every part of the project (the plan's WGS84 waypoints, the mission items, the fence, the
GeoJSON files, the telemetry) converts with these two functions and nothing else.

>>> from planner import Origin
>>> o = Origin(lat_deg=47.397742, lon_deg=8.545594, alt_m=488.0)
>>> lat, lon, alt = enu_to_wgs84([[1000.0, 500.0, 50.0]], o)[0]
>>> round(float(lat), 7), round(float(lon), 7), float(alt)
(47.4022381, 8.5588408, 50.0)
>>> [round(float(v), 6) for v in wgs84_to_enu([[lat, lon, alt]], o)[0]]
[1000.0, 500.0, 50.0]
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pymap3d

from .checks import describe
from .errors import ScenarioError

__all__ = ["enu_to_wgs84", "wgs84_to_enu"]


def _origin_tuple(origin: Any) -> tuple[float, float, float]:
    try:
        return float(origin.lat_deg), float(origin.lon_deg), float(origin.alt_m)
    except (AttributeError, TypeError, ValueError):
        raise ScenarioError(f"origin: expected an Origin (lat_deg, lon_deg, alt_m), got "
                            f"{describe(origin)}") from None


def _rows(value: Any, what: str, columns: str) -> np.ndarray:
    """``value`` as a new (N, 3) float array (a copy: the caller's array is never changed)."""
    try:
        arr = np.array(value, dtype=float, ndmin=2)
    except (TypeError, ValueError):
        raise ScenarioError(f"{what}: expected (N, 3) {columns}, got {describe(value)}") from None
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ScenarioError(f"{what}: expected (N, 3) {columns}, got shape {arr.shape}")
    return arr


def enu_to_wgs84(enu_m: Any, origin: Any) -> np.ndarray:
    """ENU metres -> ``[lat_deg, lon_deg, alt_rel_m]``, where ``alt_rel_m`` is the "up".

    Parameters
    ----------
    enu_m : (N, 3) or (3,) east, north, up in metres from ``origin``; not modified.
    origin : the frame's origin, an object with ``lat_deg``, ``lon_deg`` (WGS84 degrees) and
        ``alt_m`` (metres AMSL of the ground), such as :class:`planner.Origin`.

    Returns
    -------
    (N, 3) float array: WGS84 latitude and longitude in degrees (pymap3d's ``enu2geodetic``)
    and the altitude above the origin's ground in metres, equal to the up given.
    """
    p = _rows(enu_m, "enu_m", "metres [east, north, up]")
    lat0, lon0, h0 = _origin_tuple(origin)
    lat, lon, _ = pymap3d.enu2geodetic(p[:, 0], p[:, 1], p[:, 2], lat0, lon0, h0)
    return np.column_stack([np.atleast_1d(lat), np.atleast_1d(lon), p[:, 2]])


def wgs84_to_enu(lla: Any, origin: Any) -> np.ndarray:
    """``[lat_deg, lon_deg, alt_rel_m]`` -> ENU metres; the inverse of :func:`enu_to_wgs84`.

    Parameters
    ----------
    lla : (N, 3) or (3,) WGS84 latitude and longitude in degrees and the altitude above the
        origin's ground in metres; not modified.
    origin : as for :func:`enu_to_wgs84`.

    Returns
    -------
    (N, 3) float array: east, north, up in metres of the point of the given latitude and
    longitude whose up is ``alt_rel_m`` exactly.

    Notes
    -----
    The points of one latitude and longitude form the ellipsoid's normal there, and ECEF (so
    ENU) is linear in the ellipsoidal height along it. The ENU point at height
    ``origin.alt_m + alt_rel_m`` is moved along that normal, given in ENU components, until its
    up is ``alt_rel_m``: one step, exact, instead of the tangent plane's height read back.
    """
    q = _rows(lla, "lla", "[lat_deg, lon_deg, alt_rel_m]")
    lat0, lon0, h0 = _origin_tuple(origin)
    up = q[:, 2]
    e, n, u = (np.atleast_1d(v) for v in
               pymap3d.geodetic2enu(q[:, 0], q[:, 1], h0 + up, lat0, lon0, h0))
    phi, dlam = np.radians(q[:, 0]), np.radians(q[:, 1] - lon0)
    phi0 = np.radians(lat0)
    # the unit normal at (lat, lon) in the origin's east, north, up
    ne = np.cos(phi) * np.sin(dlam)
    nn = np.cos(phi0) * np.sin(phi) - np.sin(phi0) * np.cos(phi) * np.cos(dlam)
    nu = np.sin(phi0) * np.sin(phi) + np.cos(phi0) * np.cos(phi) * np.cos(dlam)
    t = (up - u) / nu
    return np.column_stack([e + t * ne, n + t * nn, up])
