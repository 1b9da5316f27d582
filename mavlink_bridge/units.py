"""MAVLink's encodings of positions: latitudes and longitudes as degE7 integers, and altitudes
AMSL (frame 5) from the altitude above the origin's ground.

These are the wire format's, not geodesy: ENU <-> WGS84 is :mod:`planner.geodesy`, for the whole
project; this module turns its degrees and metres into what MISSION_ITEM_INT carries.

>>> deg_to_e7(47.39774205), deg_to_e7(-0.00000005)
(473977421, -1)
>>> e7_to_deg(473977421)
47.3977421
"""

from __future__ import annotations

import math
from typing import Any

from .errors import MissionBuildError

__all__ = ["amsl_m", "deg_to_e7", "e7_to_deg"]


def deg_to_e7(deg: float) -> int:
    """Degrees -> degE7 integer, rounded half away from zero (never truncated)."""
    v = float(deg) * 1e7
    if not math.isfinite(v):
        raise MissionBuildError(f"coordinate {deg!r} is not finite")
    return math.floor(v + 0.5) if v >= 0 else -math.floor(-v + 0.5)


def e7_to_deg(e7: int) -> float:
    """degE7 integer -> degrees."""
    return int(e7) / 1e7


def amsl_m(alt_rel_m: float, origin: Any) -> float:
    """Altitude above mean sea level of a point ``alt_rel_m`` above the origin's ground
    (``origin.alt_m`` metres AMSL)."""
    return float(origin.alt_m) + float(alt_rel_m)
