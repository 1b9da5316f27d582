"""The nearest point a plan can start from: out of every inflated obstacle, within the altitude
bounds.

A vehicle that wind pushed within the clearance of an obstacle (or that an obstacle appeared
around) is not at a valid start: :func:`planner.plan` keeps every path outside the obstacles
inflated by the clearance plus its margin. :func:`free_point` finds the shortest way out: the
nearest of the point moved into the altitude bounds, the nearest point outside the union of the
inflated footprints at that altitude, and the points straight above and below the inflated
prisms over it.

>>> from planner import Obstacle
>>> box = Obstacle(id=1, footprint=[[0, 0], [10, 0], [10, 10], [0, 10]], base=0, top=30)
>>> [round(float(v), 2) for v in free_point([12.0, 5.0, 20.0], [box], clearance=5.0)]
[15.06, 5.0, 20.0]
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import shapely
import shapely.ops

from .errors import NoPathError
from .scenario import Obstacle
from .sections import inflate

__all__ = ["free_point"]

#: How far beyond the planner's outline the point is put, so that it is outside it for certain.
_OUTSIDE_M = 0.05


def _inside(prisms, p: np.ndarray) -> np.ndarray:
    """Bool per inflated prism: ``p`` is in its open interior."""
    if not len(prisms):
        return np.zeros(0, dtype=bool)
    over = shapely.contains_xy(prisms.polygons, p[0], p[1])
    return over & (prisms.base < p[2]) & (p[2] < prisms.top)


def free_point(point: Sequence[float], obstacles: Sequence[Obstacle], *, clearance: float,
               min_alt: float = 0.0, max_alt: float | None = None,
               margin_m: float = 0.01) -> np.ndarray:
    """The point nearest to ``point`` (ENU metres) that is outside every obstacle inflated by
    ``clearance + margin_m`` (the outline :func:`planner.plan` keeps clear of) and within
    ``[min_alt, max_alt]``; ``point`` itself when it is.

    Raises NoPathError when every candidate is inside an obstacle or out of the altitude bounds
    (the point is boxed in).
    """
    p = np.array(point, dtype=float)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise ValueError(f"point: expected three finite metres, got {point!r}")
    hi = np.inf if max_alt is None else float(max_alt)
    clamped = p.copy()
    clamped[2] = min(max(p[2], float(min_alt)), hi)
    r = float(clearance) + float(margin_m) + _OUTSIDE_M
    obstacles = list(obstacles)
    if not obstacles:
        return clamped
    d = shapely.distance(np.array([o.polygon for o in obstacles], dtype=object),
                         shapely.Point(p[0], p[1]))
    near = [obstacles[k] for k in np.nonzero(d <= 2.5 * r + 1.0)[0]]
    if not near:
        return clamped
    prisms = inflate(near, r)
    if not np.any(_inside(prisms, clamped)):
        return clamped
    candidates = []
    # horizontally out of the union of the footprints at this altitude
    at_z = (prisms.base < clamped[2]) & (clamped[2] < prisms.top)
    union = shapely.union_all(prisms.polygons[at_z])
    b = shapely.ops.nearest_points(union.boundary, shapely.Point(clamped[0], clamped[1]))[0]
    candidates.append(np.array([b.x, b.y, clamped[2]]))
    # straight up over, or down under, the prisms above this spot
    for sign in (1.0, -1.0):
        q = clamped.copy()
        for _ in range(len(prisms) + 1):
            inside = _inside(prisms, q)
            if not np.any(inside):
                break
            q[2] = (prisms.top[inside].max() + 0.01 if sign > 0
                    else prisms.base[inside].min() - 0.01)
        if min_alt <= q[2] <= hi and not np.any(_inside(prisms, q)):
            candidates.append(q)
    candidates.sort(key=lambda q: float(np.linalg.norm(q - p)))
    for q in candidates:
        if not np.any(_inside(prisms, q)) and min_alt <= q[2] <= hi:
            return q
    raise NoPathError(f"the point {np.round(p, 2).tolist()} is boxed in: no way out of the "
                      f"obstacles inflated by the clearance {clearance:g} m within the altitude "
                      f"bounds")
