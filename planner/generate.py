"""Random scenarios like the paper's: prisms in a 1000 x 1000 m area between fixed endpoints.

The paper (section 4, Table 2) plans among 50..200 random rectangular obstacles of random height,
from (26.48, 18.29, 20) to (959.76, 960.92, 150). :func:`random_scenario` makes such scenarios and
harder kinds (``KINDS``):

=========  =================================================  ======================  =======
kind       footprints                                         tops (m)                max_alt
=========  =================================================  ======================  =======
paper      axis-aligned rectangles, sides 10..80 m            10..200                 300
rotated    rectangles turned 5..85 degrees, sides 10..80 m    10..200                 300
convex     hulls of 5..10 random points, 30..120 m across     10..200                 300
nonconvex  L, U and T shapes (a third each) in a box of       10..200                 300
           sides 20..100 m, turned 0..360 degrees, cut
           deep enough to be clearly non-convex (area at
           most 92 % of the convex hull's)
city       one building per lot of a square street grid       10..60 (65 %),          300
           (streets a quarter of the pitch, 85 % of the lots  60..150 (25 %),
           built), a quarter of them L-shaped (non-convex)    160..400 (10 %)
walls2d    axis-aligned rectangles, sides 10..80 m            max_alt + clearance     200
                                                              + 10..100
=========  =================================================  ======================  =======

Sizes and tops are drawn uniformly in the ranges shown (``size_m`` and ``height_m`` change them).
Every obstacle stands on the ground (``base`` 0). Obstacles may overlap. None comes closer than
``clearance + endpoint_slack_m`` to the start or the target, measured horizontally (so that
the 2D planner, for which every obstacle is a wall, can plan them too): such an obstacle is drawn
again.
Coordinates are rounded to 1 cm, so that files are short and read well; the kinds' properties
(rectangles, convexity, the L, U and T shapes) hold for the rounded vertices.

>>> s = random_scenario(150, seed=3)
>>> s.name, len(s.obstacles), s.start.tolist(), s.min_alt, s.max_alt
('paper-150-seed3', 150, [26.48, 18.29, 20.0], 5.0, 300.0)
>>> random_scenario(150, seed=3) == s
True
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np
import shapely

from .checks import finite_float, one_of
from .errors import ScenarioError
from .scenario import Obstacle, Origin, Scenario

__all__ = ["KINDS", "PAPER_AREA_M", "PAPER_START", "PAPER_TARGET", "random_scenario"]

#: The kinds of :func:`random_scenario`.
KINDS: tuple[str, ...] = ("paper", "rotated", "convex", "nonconvex", "city", "walls2d")

#: The endpoints and the side of the square area of the paper's example (section 4).
PAPER_START: tuple[float, float, float] = (26.48, 18.29, 20.0)
PAPER_TARGET: tuple[float, float, float] = (959.76, 960.92, 150.0)
PAPER_AREA_M = 1000.0

_MAX_REDRAWS = 200  # rounds of redrawing obstacles too close to an endpoint before giving up
_RECT_TURN_DEG = (5.0, 85.0)  # turns of the rotated kind: never within 5 degrees of the axes
_CONVEX_POINTS = (5, 10)  # random points per convex hull
# The nonconvex kind's arms, as fractions of the box they are drawn in (see _nonconvex_polygons):
# wide enough to be arms (at least 3 m in a 20 m box), cut deep enough to be clearly non-convex.
_L_ARM = (0.25, 0.6)  # both arms of an L, of the box's width and height
_U_SIDE = (0.2, 0.35)  # each side arm of a U, of the box's width
_U_BASE = (0.25, 0.5)  # the bar joining them, of the box's height
_T_BAR = (0.25, 0.5)  # the bar of a T, of the box's height
_T_STEM = (0.25, 0.5)  # the stem of a T, of the box's width
_T_MARGIN = 0.15  # at least this much of the box's width on either side of the stem
_CITY_STREET_FRACTION = 0.25  # street width as a fraction of the block pitch
_CITY_FILL = 0.85  # share of the city's lots that hold a building; the rest are open squares
_CITY_L_SHARE = 0.25
_CITY_HEIGHT_BANDS_M = ((10.0, 60.0), (60.0, 150.0), (160.0, 400.0))
_CITY_BAND_SHARES = (0.65, 0.25, 0.10)


@dataclass(frozen=True, kw_only=True)
class _Kind:
    size_m: tuple[float, float] | None  # None: the kind decides the footprints' size
    height_m: tuple[float, float] | None  # None: the kind decides the tops
    max_alt: float


# min_alt 5 m: the start's 20 m leaves room above it for a 5 m clearance, and a UAV lower than
# a few metres meets trees and people. max_alt 300 m: above the tallest random top (200 m) plus
# a clearance, so that going over is always possible where the kind allows it (the move the
# paper's rotated planes find), and twice the target's 150 m. walls2d lowers it to 200 m and
# puts every top above max_alt + clearance: no path can go over, the problem is 2D.
_KINDS = MappingProxyType({
    "paper": _Kind(size_m=(10.0, 80.0), height_m=(10.0, 200.0), max_alt=300.0),
    "rotated": _Kind(size_m=(10.0, 80.0), height_m=(10.0, 200.0), max_alt=300.0),
    "convex": _Kind(size_m=(30.0, 120.0), height_m=(10.0, 200.0), max_alt=300.0),
    "nonconvex": _Kind(size_m=(20.0, 100.0), height_m=(10.0, 200.0), max_alt=300.0),
    "city": _Kind(size_m=None, height_m=None, max_alt=300.0),
    "walls2d": _Kind(size_m=(10.0, 80.0), height_m=None, max_alt=200.0),
})
_WALL_TOP_ABOVE_M = (10.0, 100.0)  # walls2d tops: max_alt + clearance + this range


def random_scenario(
    n: int,
    *,
    seed: int,
    kind: str = "paper",
    clearance: float = 5.0,
    size_m: tuple[float, float] | None = None,
    height_m: tuple[float, float] | None = None,
    min_alt: float = 5.0,
    max_alt: float | None = None,
    area_m: float = PAPER_AREA_M,
    start: Sequence[float] = PAPER_START,
    target: Sequence[float] = PAPER_TARGET,
    endpoint_slack_m: float = 1.0,
    origin: Origin | None = None,
    name: str | None = None,
) -> Scenario:
    """A random scenario of ``n`` obstacles; the same arguments give the same scenario.

    Parameters
    ----------
    n : number of obstacles (>= 0).
    seed : seed of ``numpy.random.default_rng`` (>= 0).
    kind : one of ``KINDS`` (see the module's table).
    clearance : the scenario's clearance, metres (>= 0).
    size_m : (min, max) side of the rectangles, width across of the convex polygons, or side of
        the box of the L, U and T shapes, metres; None: the kind's default. Not for ``city``,
        whose blocks follow from ``n`` and the area.
    height_m : (min, max) of the uniform random tops, metres; None: the kind's default. Not for
        ``city`` (its own height bands) and ``walls2d`` (tops follow max_alt).
    min_alt, max_alt : altitude bounds of the path, metres; ``max_alt`` None: the kind's default
        (300 m, 200 m for walls2d).
    area_m : side of the square area [0, area_m]^2 that holds the footprints, metres.
    start, target : the endpoints [x, y, z], metres; the paper's by default.
    endpoint_slack_m : obstacles keep ``clearance + endpoint_slack_m`` from both endpoints, so
        that a planner that inflates by a little more than the clearance still starts outside.
    origin : geographic origin of the scenario, or None for a purely local one.
    name : the scenario's name; None: ``"{kind}-{n}-seed{seed}"``.

    Raises
    ------
    ScenarioError
        On a bad argument, or when no placement keeps the endpoints clear.

    Examples
    --------
    >>> s = random_scenario(20, seed=1, kind="walls2d")
    >>> all(o.top > s.max_alt + s.clearance for o in s.obstacles)
    True
    """
    n = _count(n)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ScenarioError(f"seed: must be an integer >= 0, got {seed!r}")
    one_of(kind, KINDS, "kind", "kind")
    spec = _KINDS[kind]
    clearance = _nonneg(clearance, "clearance")
    slack = _nonneg(endpoint_slack_m, "endpoint_slack_m")
    area = _nonneg(area_m, "area_m")
    if area <= 0.0:
        raise ScenarioError(f"area_m: must be > 0 m, got {area:g}")
    if size_m is not None and spec.size_m is None:
        raise ScenarioError(f"size_m: does not apply to kind {kind!r} (its blocks follow from n)")
    if height_m is not None and spec.height_m is None:
        raise ScenarioError(f"height_m: does not apply to kind {kind!r} (it sets its own tops)")
    size = _range(size_m, "size_m", positive=True) if size_m is not None else spec.size_m
    if size is not None and size[1] > area:
        raise ScenarioError(f"size_m: max {size[1]:g} m does not fit in the area of {area:g} m")
    heights = _range(height_m, "height_m", positive=True) if height_m is not None else spec.height_m
    max_alt = spec.max_alt if max_alt is None else finite_float(max_alt, "max_alt")
    min_alt = finite_float(min_alt, "min_alt")
    p_start = np.array(start, dtype=float)
    p_target = np.array(target, dtype=float)
    for label, p in (("start", p_start), ("target", p_target)):
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ScenarioError(f"{label}: expected finite [x, y, z] in metres, got {p.tolist()}")
    ends = np.stack([p_start, p_target])
    keep = clearance + slack
    rng = np.random.default_rng(int(seed))

    if kind == "walls2d":
        lo = max_alt + clearance
        heights = (lo + _WALL_TOP_ABOVE_M[0], lo + _WALL_TOP_ABOVE_M[1])
    if kind == "city":
        footprints, tops = _city(n, rng, area=area, ends=ends, keep=keep)
    else:
        make = {"paper": _rectangles, "walls2d": _rectangles, "rotated": _rotated_rectangles,
                "convex": _convex_polygons, "nonconvex": _nonconvex_polygons}[kind]

        def draw(m: int) -> tuple[list[np.ndarray], np.ndarray]:
            fps = make(m, rng, size=size, area=area)
            return fps, rng.uniform(heights[0], heights[1], m).round(2)

        footprints, tops = _keep_endpoints_clear(draw, n, ends=ends, keep=keep)

    obstacles = tuple(Obstacle(id=i + 1, footprint=fp, base=0.0, top=float(t))
                      for i, (fp, t) in enumerate(zip(footprints, tops)))
    return Scenario(start=p_start, target=p_target, obstacles=obstacles, clearance=clearance,
                    min_alt=min_alt, max_alt=max_alt, origin=origin,
                    name=f"{kind}-{n}-seed{int(seed)}" if name is None else name)


# -- argument checks ----------------------------------------------------------------------------

def _count(n: Any) -> int:
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
        raise ScenarioError(f"n: the number of obstacles must be an integer >= 0, got {n!r}")
    return int(n)


def _nonneg(v: Any, what: str) -> float:
    f = finite_float(v, what)
    if f < 0.0:
        raise ScenarioError(f"{what}: must be >= 0, got {f:g}")
    return f


def _range(r: Any, what: str, *, positive: bool) -> tuple[float, float]:
    try:
        lo, hi = (float(x) for x in r)
    except (TypeError, ValueError):
        raise ScenarioError(f"{what}: expected (min, max) in metres, got {r!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi)) or hi < lo or (positive and lo <= 0.0):
        raise ScenarioError(f"{what}: need finite 0 < min <= max, got ({lo:g}, {hi:g})")
    return lo, hi


# -- placement ----------------------------------------------------------------------------------

def _endpoint_distance(footprints: list[np.ndarray], tops: np.ndarray,
                       ends: np.ndarray) -> np.ndarray:
    """(K, 2) horizontal distance from each footprint to each endpoint, metres.

    Horizontal, not 3D: no obstacle stands under or over an endpoint, so that the 2D planner
    (every obstacle a wall) can plan the same scenarios as BLOVL3D, as in the paper's Table 2.
    """
    del tops  # heights do not matter for a horizontal distance
    if not footprints:
        return np.zeros((0, len(ends)))
    sizes = np.array([len(f) for f in footprints])
    rings = shapely.linearrings(np.concatenate(footprints), indices=np.repeat(
        np.arange(len(footprints)), sizes))
    polys = shapely.polygons(rings)
    return shapely.distance(polys[:, None], shapely.points(ends[:, :2])[None, :])


def _keep_endpoints_clear(draw, n: int, *, ends: np.ndarray,
                          keep: float) -> tuple[list[np.ndarray], np.ndarray]:
    """Draw n obstacles, then draw again, in place, those closer than ``keep`` to an endpoint."""
    footprints, tops = draw(n)
    bad = np.flatnonzero((_endpoint_distance(footprints, tops, ends) < keep).any(axis=1))
    for _ in range(_MAX_REDRAWS):
        if len(bad) == 0:
            return footprints, tops
        fps, ts = draw(len(bad))
        still = (_endpoint_distance(fps, ts, ends) < keep).any(axis=1)
        for j, i in enumerate(bad):
            footprints[i] = fps[j]
            tops[i] = ts[j]
        bad = bad[still]
    raise ScenarioError(
        f"cannot keep {len(bad)} of {n} obstacles {keep:g} m away from the start and the target "
        f"after {_MAX_REDRAWS} draws; use smaller obstacles or a smaller clearance")


def _rectangles(m: int, rng: np.random.Generator, *, size: tuple[float, float],
                area: float) -> list[np.ndarray]:
    wh = rng.uniform(size[0], size[1], (m, 2))
    lo = rng.uniform(0.0, 1.0, (m, 2)) * (area - wh)
    x0, y0 = lo.T.round(2)
    x1, y1 = (lo + wh).T.round(2)
    corners = np.stack([np.stack([x0, y0], 1), np.stack([x1, y0], 1),
                        np.stack([x1, y1], 1), np.stack([x0, y1], 1)], axis=1)
    return list(corners)


def _rotated_rectangles(m: int, rng: np.random.Generator, *, size: tuple[float, float],
                        area: float) -> list[np.ndarray]:
    wh = rng.uniform(size[0], size[1], (m, 2))
    turn = np.radians(rng.uniform(*_RECT_TURN_DEG, m))
    half = 0.5 * wh[:, None, :] * np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]])
    c, s = np.cos(turn)[:, None], np.sin(turn)[:, None]
    local = np.stack([c * half[..., 0] - s * half[..., 1], s * half[..., 0] + c * half[..., 1]],
                     axis=-1)
    return _place(local, rng, area)


def _convex_polygons(m: int, rng: np.random.Generator, *, size: tuple[float, float],
                     area: float) -> list[np.ndarray]:
    counts = rng.integers(_CONVEX_POINTS[0], _CONVEX_POINTS[1] + 1, m)
    k = int(counts.sum())
    owner = np.repeat(np.arange(m), counts)
    # Points in the outer part of a disc, stretched and turned: hulls from round to long that
    # fill most of their ellipse (points all over the disc would give many small slivers).
    r = rng.uniform(0.7, 1.0, k)
    phi = rng.uniform(0.0, 2 * np.pi, k)
    radius = 0.5 * rng.uniform(size[0], size[1], m)
    stretch = rng.uniform(0.5, 1.0, m)
    turn = rng.uniform(0.0, np.pi, m)
    x = radius[owner] * r * np.cos(phi)
    y = radius[owner] * stretch[owner] * r * np.sin(phi)
    c, s = np.cos(turn[owner]), np.sin(turn[owner])
    pts = np.column_stack([c * x - s * y, s * x + c * y])
    # The centre is drawn so that a polygon of this radius stays in the area.
    centre = rng.uniform(0.0, 1.0, (m, 2)) * (area - 2 * radius[:, None]) + radius[:, None]
    pts = (pts + centre[owner]).round(2)
    hulls = shapely.convex_hull(shapely.multipoints(pts, indices=owner))
    # The hull of the rounded points has its vertices on the 1 cm grid, so it stays convex.
    out = []
    for i, h in enumerate(hulls):
        if not isinstance(h, shapely.Polygon) or h.area < 1.0:
            # Collinear draws (never seen in practice): a hexagon of the drawn radius instead.
            a = np.radians(np.arange(0, 360, 60))
            hexagon = (centre[i] + radius[i] * np.column_stack([np.cos(a), np.sin(a)])).round(2)
            h = shapely.convex_hull(shapely.multipoints(hexagon))
        out.append(np.asarray(h.exterior.coords)[:-1])
    return out


def _nonconvex_polygons(m: int, rng: np.random.Generator, *, size: tuple[float, float],
                        area: float) -> list[np.ndarray]:
    """m L-, U- or T-shaped footprints (a third each), in boxes of sides drawn from ``size``,
    turned 0..360 degrees and placed in the area.

    In a box [0, w] x [0, h] (u, v as fractions of w and h):

    - L: the box without its corner above u = a, v = b (a, b in ``_L_ARM``): 6 vertices, one
      reflex; at least 16 % of the box is cut, so its area is at most 92 % of its hull's.
    - U: two side arms of widths ``_U_SIDE`` on a bar of height ``_U_BASE``: 8 vertices, two
      reflex ones joined by the bottom edge of the notch (adjacent on the ring).
    - T: a bar of height ``_T_BAR`` across the top on a stem of width ``_T_STEM``, at least
      ``_T_MARGIN`` from either side: 8 vertices, two reflex ones with the stem's two bottom
      corners between them.
    """
    w = rng.uniform(size[0], size[1], m)
    h = rng.uniform(size[0], size[1], m)
    shape = rng.integers(0, 3, m)  # 0 L, 1 U, 2 T
    p = rng.uniform(0.0, 1.0, (m, 3))  # each shape's proportions, scaled to its ranges below
    turn = np.radians(rng.uniform(0.0, 360.0, m))

    def within(r: tuple[float, float], x: np.ndarray) -> np.ndarray:
        return r[0] + (r[1] - r[0]) * x

    shapes = []
    for i in range(m):
        if shape[i] == 0:
            a, b = within(_L_ARM, p[i, 0]), within(_L_ARM, p[i, 1])
            uv = [(0, 0), (1, 0), (1, b), (a, b), (a, 1), (0, 1)]
        elif shape[i] == 1:
            left, right = within(_U_SIDE, p[i, 0]), within(_U_SIDE, p[i, 1])
            b = within(_U_BASE, p[i, 2])
            uv = [(0, 0), (1, 0), (1, 1), (1 - right, 1), (1 - right, b), (left, b), (left, 1),
                  (0, 1)]
        else:
            stem = within(_T_STEM, p[i, 0])
            left = within((_T_MARGIN, 1.0 - _T_MARGIN - stem), p[i, 1])
            bar = 1.0 - within(_T_BAR, p[i, 2])
            uv = [(left, 0), (left + stem, 0), (left + stem, bar), (1, bar), (1, 1), (0, 1),
                  (0, bar), (left, bar)]
        box = np.array(uv, dtype=float) * np.array([w[i], h[i]])
        box -= 0.5 * np.array([w[i], h[i]])  # turned about the box's centre
        c, s = math.cos(turn[i]), math.sin(turn[i])
        shapes.append(box @ np.array([[c, s], [-s, c]]))
    # _place takes shapes of one vertex count at a time; the draws keep their order
    out: list[np.ndarray] = [np.zeros((0, 2))] * m
    for k in (6, 8):
        idx = [i for i in range(m) if len(shapes[i]) == k]
        if idx:
            for i, fp in zip(idx, _place(np.stack([shapes[i] for i in idx]), rng, area)):
                out[i] = fp
    return out


def _place(local: np.ndarray, rng: np.random.Generator, area: float) -> list[np.ndarray]:
    """Shift (m, k, 2) shapes around their centre to random places inside [0, area]^2."""
    lo = local.min(axis=1)
    hi = local.max(axis=1)
    span = hi - lo
    shift = rng.uniform(0.0, 1.0, (len(local), 2)) * np.maximum(area - span, 0.0) - lo
    return list((local + shift[:, None, :]).round(2))


def _city(n: int, rng: np.random.Generator, *, area: float, ends: np.ndarray,
          keep: float) -> tuple[list[np.ndarray], np.ndarray]:
    """n buildings on a square grid of blocks with streets between them.

    The grid is the smallest that holds n buildings in ``_CITY_FILL`` of its lots, leaving out
    the lots whose block comes within ``keep`` of an endpoint (there the endpoint is in a square).
    """
    if n == 0:
        return [], np.zeros(0)
    cols = max(1, math.ceil(math.sqrt(n / _CITY_FILL)))
    while True:
        pitch = area / cols
        street = _CITY_STREET_FRACTION * pitch
        ij = np.stack(np.meshgrid(np.arange(cols), np.arange(cols), indexing="ij"), -1)
        block_lo = (ij.reshape(-1, 2) * pitch + street / 2)
        block_hi = block_lo + (pitch - street)
        # Horizontal distance from each block to each endpoint (a box: clamp and measure).
        near = np.clip(ends[None, :, :2], block_lo[:, None, :], block_hi[:, None, :])
        dist = np.linalg.norm(near - ends[None, :, :2], axis=-1)
        free = np.flatnonzero((dist >= keep).all(axis=1))
        if len(free) >= n:
            break
        cols += 1
    lots = np.sort(rng.choice(free, size=n, replace=False))
    lo, hi = block_lo[lots], block_hi[lots]
    side = pitch - street
    # Set back each side of the building from its block by up to 6 % of the block.
    lo = lo + rng.uniform(0.0, 0.06 * side, (n, 2))
    hi = hi - rng.uniform(0.0, 0.06 * side, (n, 2))
    lo, hi = lo.round(2), hi.round(2)
    # An L-shaped building: a random corner cut away, 30..60 % of each side.
    is_l = rng.uniform(0.0, 1.0, n) < _CITY_L_SHARE
    corner = rng.integers(0, 4, n)
    cut = rng.uniform(0.3, 0.6, (n, 2))
    band = rng.choice(len(_CITY_BAND_SHARES), size=n, p=_CITY_BAND_SHARES)
    bands = np.array(_CITY_HEIGHT_BANDS_M)
    tops = rng.uniform(bands[band, 0], bands[band, 1]).round(2)
    footprints = []
    for i in range(n):
        (x0, y0), (x1, y1) = lo[i], hi[i]
        if not is_l[i]:
            footprints.append(np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]]))
            continue
        cx = round(x1 - cut[i, 0] * (x1 - x0), 2)
        cy = round(y1 - cut[i, 1] * (y1 - y0), 2)
        # Cut at the (x1, y1) corner, then mirrored across the block's axes to the drawn corner.
        ring = np.array([[x0, y0], [x1, y0], [x1, cy], [cx, cy], [cx, y1], [x0, y1]])
        if corner[i] & 1:
            ring[:, 0] = x0 + x1 - ring[:, 0]
        if corner[i] & 2:
            ring[:, 1] = y0 + y1 - ring[:, 1]
        footprints.append(ring.round(2))
    return footprints, tops
