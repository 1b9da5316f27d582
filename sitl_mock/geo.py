"""Local east/north metres around the simulation origin, and back (WGS84, pymap3d).

The vehicle keeps its horizontal position as east/north metres on the tangent plane of the
origin and its height as metres AMSL. Heights are never taken from the tangent plane's "up"
(which rises above the ellipsoid with distance), so a relative altitude of 20 m is 20 m above
the home altitude anywhere, as autopilots treat it.

>>> frame = LocalFrame(47.397742, 8.545594, 488.0)
>>> east, north = frame.to_local(47.398742, 8.545594)
>>> abs(round(east, 3)), round(north, 1)
(0.0, 111.2)
>>> lat, lon = frame.to_geodetic(east, north)
>>> round(lat, 9), round(lon, 9)
(47.398742, 8.545594)
"""

from __future__ import annotations

import math

import pymap3d

__all__ = ["LocalFrame", "bearing_deg"]


class LocalFrame:
    """East/north metres around ``(latitude_deg, longitude_deg)``; ``altitude_m`` is the ground."""

    def __init__(self, latitude_deg: float, longitude_deg: float, altitude_m: float) -> None:
        self.latitude_deg = float(latitude_deg)
        self.longitude_deg = float(longitude_deg)
        self.altitude_m = float(altitude_m)

    def to_local(self, latitude_deg: float, longitude_deg: float) -> tuple[float, float]:
        """(east_m, north_m) of a point, on the tangent plane of the origin."""
        east, north, _up = pymap3d.geodetic2enu(latitude_deg, longitude_deg, self.altitude_m,
                                                self.latitude_deg, self.longitude_deg,
                                                self.altitude_m)
        return float(east), float(north)

    def to_geodetic(self, east_m: float, north_m: float) -> tuple[float, float]:
        """(latitude_deg, longitude_deg) of a point given on the tangent plane."""
        # The point of the plane lies below the ellipsoid by about d^2 / 2R; giving that "up"
        # keeps the round trip exact to the millimetre.
        up = -(east_m * east_m + north_m * north_m) / (2 * 6_371_000.0)
        lat, lon, _h = pymap3d.enu2geodetic(east_m, north_m, up, self.latitude_deg,
                                            self.longitude_deg, self.altitude_m)
        return float(lat), float(lon)


def bearing_deg(east_m: float, north_m: float) -> float:
    """Compass bearing of a horizontal vector, 0 to 360 degrees (0 north, 90 east)."""
    return math.degrees(math.atan2(east_m, north_m)) % 360.0
