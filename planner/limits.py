"""The planner's input limits, in one place.

Every loader checks its input against these before anything reaches GEOS (shapely), numpy's
geometry or pymap3d: :class:`planner.Obstacle`, :class:`planner.Scenario`,
:class:`planner.Origin`, :class:`planner.Plan` when they are built, and
:func:`planner.scenario_from_geojson` and :mod:`planner.io` when they read. A value beyond a limit
is a :class:`planner.ScenarioError` whose one-line message names the field, the value and the
limit, e.g.::

    obstacle 3: footprint vertex 2 x 1e+09 m is beyond the limit of 100 km from the origin
    (planner.limits.MAX_OFFSET_M)

==========================  ==================================================================
limit                       what it bounds
==========================  ==================================================================
``MAX_OFFSET_M``            100 km: \\|x\\| and \\|y\\| (east, north) of every point: start, target,
                            footprint vertices, waypoints
``MIN_ALT_M``/``MAX_ALT_M`` -1000 m to 20 000 m: z, ``base``, ``top``, ``min_alt``, ``max_alt``,
                            the origin's ``alt``, waypoints' z
``MAX_CLEARANCE_M``         1000 m: ``clearance`` is within 0 to 1000 m
``MAX_SLOPE_DEG``           90 degrees: ``max_climb_deg`` and ``max_descent_deg`` are above 0
                            and at most 90 degrees (90 allows a vertical climb)
``LAT_RANGE_DEG``           latitudes within -90 to 90 degrees (origin, GeoJSON positions)
``LON_RANGE_DEG``           longitudes within -180 to 180 degrees
``MAX_OBSTACLES``           100 000 obstacles in a scenario (a GeoJSON MultiPolygon's parts
                            count one each)
``MAX_FOOTPRINT_VERTICES``  10 000 vertices in one footprint
``MAX_WAYPOINTS``           100 000 waypoints in a plan
``MAX_FILE_BYTES``          50 MiB: a scenario or plan file (checked before it is read whole)
``MAX_JSON_DEPTH``          64 levels of nested arrays and objects in a file
==========================  ==================================================================

Numbers must also be finite: nan, inf and integers too large for a float (a 400-digit one) are
refused. The limits are generous for a UAV's mission (a flight of 100 km around its origin, up
to 20 km high) and keep every computation far from float overflow: squared distances stay below
1e12 m^2, where float64 still resolves micrometres.

>>> offset_m(250.0, "start[0]")
250.0
>>> offset_m(1e9, "obstacle 3: footprint vertex 2 x")
Traceback (most recent call last):
...
planner.errors.ScenarioError: obstacle 3: footprint vertex 2 x 1e+09 m is beyond the limit of 100 km from the origin (planner.limits.MAX_OFFSET_M)
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from .checks import describe, finite_float
from .errors import ScenarioError

__all__ = [
    "LAT_RANGE_DEG",
    "LON_RANGE_DEG",
    "MAX_ALT_M",
    "MAX_CLEARANCE_M",
    "MAX_FILE_BYTES",
    "MAX_FOOTPRINT_VERTICES",
    "MAX_JSON_DEPTH",
    "MAX_OBSTACLES",
    "MAX_OFFSET_M",
    "MAX_SLOPE_DEG",
    "MAX_WAYPOINTS",
    "MIN_ALT_M",
    "altitude_m",
    "at_most",
    "clearance_m",
    "latitude_deg",
    "longitude_deg",
    "offset_m",
    "points",
    "slope_deg",
]

#: Largest |x| and |y| (east, north) of any point, metres from the origin.
MAX_OFFSET_M = 100_000.0
#: Lowest altitude (z, base, top, min_alt, max_alt, the origin's alt), metres.
MIN_ALT_M = -1_000.0
#: Highest altitude, metres.
MAX_ALT_M = 20_000.0
#: Largest clearance, metres (the smallest is 0).
MAX_CLEARANCE_M = 1_000.0
#: Steepest climb or descent limit, degrees above the horizontal (a limit must be above 0).
MAX_SLOPE_DEG = 90.0
#: Latitudes, degrees.
LAT_RANGE_DEG = (-90.0, 90.0)
#: Longitudes, degrees.
LON_RANGE_DEG = (-180.0, 180.0)
#: Most obstacles in a scenario.
MAX_OBSTACLES = 100_000
#: Most vertices in one obstacle's footprint.
MAX_FOOTPRINT_VERTICES = 10_000
#: Most waypoints in a plan.
MAX_WAYPOINTS = 100_000
#: Largest scenario or plan file, bytes (50 MiB).
MAX_FILE_BYTES = 50 * 1024 * 1024
#: Deepest nesting of arrays and objects in a file read.
MAX_JSON_DEPTH = 64

_ALT = (f"is outside the altitude limits {MIN_ALT_M:g} to {MAX_ALT_M:g} m "
        f"(planner.limits.MIN_ALT_M, planner.limits.MAX_ALT_M)")


def offset_m(value: Any, what: str) -> float:
    """``value`` as a finite float within ``MAX_OFFSET_M`` of 0 (an east or north coordinate)."""
    v = finite_float(value, what)
    if abs(v) > MAX_OFFSET_M:
        raise ScenarioError(f"{what} {v:g} m is beyond the limit of {MAX_OFFSET_M / 1000:g} km "
                            f"from the origin (planner.limits.MAX_OFFSET_M)")
    return v


def altitude_m(value: Any, what: str) -> float:
    """``value`` as a finite float within ``MIN_ALT_M`` .. ``MAX_ALT_M``."""
    v = finite_float(value, what)
    if not MIN_ALT_M <= v <= MAX_ALT_M:
        raise ScenarioError(f"{what} {v:g} m {_ALT}")
    return v


def clearance_m(value: Any, what: str = "clearance") -> float:
    """``value`` as a finite float within 0 .. ``MAX_CLEARANCE_M``."""
    v = finite_float(value, what)
    if not 0.0 <= v <= MAX_CLEARANCE_M:
        raise ScenarioError(f"{what} {v:g} m is outside 0 to {MAX_CLEARANCE_M:g} m "
                            f"(planner.limits.MAX_CLEARANCE_M)")
    return v


def slope_deg(value: Any, what: str) -> float:
    """``value`` as a finite float above 0 and at most ``MAX_SLOPE_DEG`` (a climb or descent
    limit, degrees above the horizontal).

    >>> slope_deg(30, "max_climb_deg")
    30.0
    >>> slope_deg(0, "max_climb_deg")
    Traceback (most recent call last):
    ...
    planner.errors.ScenarioError: max_climb_deg 0 degrees is outside the slope limits above 0 up to 90 degrees (planner.limits.MAX_SLOPE_DEG)
    """
    v = finite_float(value, what)
    if not 0.0 < v <= MAX_SLOPE_DEG:
        raise ScenarioError(f"{what} {v:g} degrees is outside the slope limits above 0 up to "
                            f"{MAX_SLOPE_DEG:g} degrees (planner.limits.MAX_SLOPE_DEG)")
    return v


def latitude_deg(value: Any, what: str) -> float:
    """``value`` as a finite float within ``LAT_RANGE_DEG``."""
    v = finite_float(value, what)
    lo, hi = LAT_RANGE_DEG
    if not lo <= v <= hi:
        raise ScenarioError(f"{what} {v:g} degrees is outside the latitudes {lo:g} to {hi:g} "
                            f"(planner.limits.LAT_RANGE_DEG)")
    return v


def longitude_deg(value: Any, what: str) -> float:
    """``value`` as a finite float within ``LON_RANGE_DEG``."""
    v = finite_float(value, what)
    lo, hi = LON_RANGE_DEG
    if not lo <= v <= hi:
        raise ScenarioError(f"{what} {v:g} degrees is outside the longitudes {lo:g} to {hi:g} "
                            f"(planner.limits.LON_RANGE_DEG)")
    return v


def at_most(count: int, limit: int, what: str, noun: str, name: str) -> None:
    """Refuse ``count`` ``noun`` beyond ``limit`` (the constant ``planner.limits.<name>``)."""
    if count > limit:
        raise ScenarioError(f"{what}: {count} {noun} are more than the limit of {limit} "
                            f"(planner.limits.{name})")


_AXES = ("x", "y", "z")


def points(value: Any, what: str, noun: str, *, dim: int, max_count: int, count_name: str,
           plural: str | None = None) -> np.ndarray:
    """An (N, dim) float array from a sequence of [x, y] or [x, y, z] numbers (or an array).

    x and y must be within ``MAX_OFFSET_M``, z within the altitude limits; each error names
    the point (``{what}: {noun} {i} x ...``). At most ``max_count`` points (checked first;
    ``plural`` of ``noun`` for that message, default ``noun + "s"``).
    """
    plural = plural or f"{noun}s"
    if isinstance(value, np.ndarray) and value.dtype.kind in "iuf" and value.ndim == 2 \
            and value.shape[1] == dim:
        arr = np.asarray(value, dtype=float)
        at_most(len(arr), max_count, what, plural, count_name)
        lo = np.array([-MAX_OFFSET_M, -MAX_OFFSET_M, MIN_ALT_M][:dim])
        hi = np.array([MAX_OFFSET_M, MAX_OFFSET_M, MAX_ALT_M][:dim])
        bad = ~(np.isfinite(arr) & (arr >= lo) & (arr <= hi))
        if not bad.any():
            return arr.copy()
        value = arr.tolist()  # report the first bad value as the lists do
    elif isinstance(value, np.ndarray):
        value = value.tolist()
    if not isinstance(value, Sequence) or isinstance(value, (str, bytes)):
        raise ScenarioError(f"{what}: expected a list of {plural} [{', '.join(_AXES[:dim])}], "
                            f"got {describe(value)}")
    at_most(len(value), max_count, what, plural, count_name)
    out = np.empty((len(value), dim))
    for i, p in enumerate(value):
        if isinstance(p, np.ndarray):
            p = p.tolist()
        if not isinstance(p, (list, tuple)) or len(p) != dim:
            raise ScenarioError(f"{what}: {noun} {i} must be [{', '.join(_AXES[:dim])}], got "
                                f"{describe(p)}")
        for k in range(dim):
            label = f"{what}: {noun} {i} {_AXES[k]}"
            out[i, k] = altitude_m(p[k], label) if k == 2 else offset_m(p[k], label)
    return out
