"""Independent verification of a 3D path against the scenario.

It shares nothing with the planners' geometry (no inflation, no cross-sections, no visibility
tests): it measures the exact Euclidean distance of every segment to every (raw) obstacle prism.

For a segment S and a prism Q = F x [base, top] that S does not enter, the distance is attained
either at an endpoint of S (the point-to-prism distance, which for a product of sets is
sqrt(d_F(xy)^2 + d_[base, top](z)^2)) or between S and an edge of Q (the top and bottom rings and
the vertical edges): the distance to a planar face is affine along S, so an interior minimum lies
on the face's boundary. Candidate (segment, prism) pairs come from an STRtree; the segment-edge
distances are computed for all candidate pairs at once.

The climb and descent limits of a scenario (``max_climb_deg``, ``max_descent_deg``) are checked
per segment by :func:`check_slopes`, the one rule a planner shares: a segment's angle is
atan2(dz, horizontal length), 90 degrees for a vertical one, and may exceed its limit by
``SLOPE_TOL_DEG`` at most.

The check cannot be fooled by its own arithmetic: the inputs must be finite (coordinates within
``MAX_COORD_M``, where float64 keeps the distances exact to well below ``TOL_M``), every
overflow, invalid operation or division by zero in the computation raises, and every distance it
measured must be finite. Any of these is a :class:`VerificationError` that says so: a path the
check cannot measure is a path that fails, never one that passes.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely

from .checks import describe, finite_float, is_number
from .errors import VerificationError
from .limits import MAX_SLOPE_DEG
from .scenario import Obstacle, Scenario

__all__ = ["MAX_COORD_M", "SLOPE_TOL_DEG", "TOL_M", "VerificationReport", "check_segments",
           "check_slopes", "segment_segment_distance", "segment_slopes_deg", "verify_path"]

#: Numerical tolerance of the checks, metres.
TOL_M = 1e-6

#: Numerical tolerance of the climb and descent limits, degrees.
SLOPE_TOL_DEG = 1e-6

#: Largest |coordinate| of a path the check measures, metres (10 000 km; the planner's inputs are
#: within planner.limits, far inside). Beyond it a segment's length times float64's epsilon
#: approaches TOL_M, so a distance could be overestimated: such a path is refused, not measured.
MAX_COORD_M = 1e7


@dataclass(frozen=True, kw_only=True)
class VerificationReport:
    """What the check measured: the smallest obstacle distance and which obstacle it was, the
    altitudes, and the steepest climb and descent of a segment (degrees above and below the
    horizontal, both >= 0; 0 when no segment climbs or descends)."""

    segments: int
    min_distance_m: float
    closest_obstacle: object
    min_alt_m: float
    max_alt_m: float
    max_climb_deg_seen: float = 0.0
    max_descent_deg_seen: float = 0.0


def segment_segment_distance(p1: np.ndarray, q1: np.ndarray, p2: np.ndarray,
                             q2: np.ndarray) -> np.ndarray:
    """Distances (K,) between 3D segments p1[k]q1[k] and p2[k]q2[k] (closest points, clamped;
    degenerate segments are points)."""
    d1 = q1 - p1
    d2 = q2 - p2
    r = p1 - p2
    a = np.einsum("ij,ij->i", d1, d1)
    e = np.einsum("ij,ij->i", d2, d2)
    f = np.einsum("ij,ij->i", d2, r)
    c = np.einsum("ij,ij->i", d1, r)
    b = np.einsum("ij,ij->i", d1, d2)
    eps = 1e-24
    pa = a > eps
    pe = e > eps
    sa = np.where(pa, a, 1.0)
    se = np.where(pe, e, 1.0)
    denom = a * e - b * b
    general = pa & pe
    with np.errstate(divide="ignore", invalid="ignore"):
        s_gen = np.where(general & (denom > eps * np.maximum(a * e, eps)),
                         np.clip((b * f - c * e) / np.where(denom > 0, denom, 1.0), 0.0, 1.0), 0.0)
    t_gen = (b * s_gen + f) / se
    s_lo = np.clip(-c / sa, 0.0, 1.0)
    s_hi = np.clip((b - c) / sa, 0.0, 1.0)
    s_gen = np.where(t_gen < 0.0, s_lo, np.where(t_gen > 1.0, s_hi, s_gen))
    t_gen = np.clip(t_gen, 0.0, 1.0)
    # first segment a point: t from projecting it; second a point: s likewise
    s = np.where(general, s_gen, np.where(pa, s_lo, 0.0))
    t = np.where(general, t_gen, np.where(pe, np.clip(f / se, 0.0, 1.0), 0.0))
    c1 = p1 + d1 * s[:, None]
    c2 = p2 + d2 * t[:, None]
    best = np.linalg.norm(c1 - c2, axis=1)
    # Each candidate is a true distance between points of the segments, so the minimum with the
    # four endpoint-to-segment distances is exact, also where (nearly) parallel segments make
    # the closed form ill-conditioned: there the minimum involves an endpoint.
    for p, o, dd, len2 in ((p1, p2, d2, e), (q1, p2, d2, e), (p2, p1, d1, a), (q2, p1, d1, a)):
        u = np.clip(np.einsum("ij,ij->i", p - o, dd) / np.where(len2 > eps, len2, 1.0), 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(o + dd * u[:, None] - p, axis=1))
    return best


def segment_slopes_deg(starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """Angles (K,) of the segments starts[k] -> ends[k] above the horizontal, degrees.

    atan2(dz, horizontal length): positive when the segment climbs, negative when it descends,
    +-90 for a vertical segment, 0 for a level one or a point.

    >>> segment_slopes_deg(np.zeros((2, 3)), np.array([[10.0, 0, 10], [0, 0, -5]]))
    array([ 45., -90.])
    """
    d = np.asarray(ends, dtype=float) - np.asarray(starts, dtype=float)
    return np.degrees(np.arctan2(d[:, 2], np.hypot(d[:, 0], d[:, 1])))


def _slope_limit(value: Any, what: str) -> float | None:
    """A climb or descent limit as a float in (0, MAX_SLOPE_DEG], or None; else
    VerificationError."""
    if value is None:
        return None
    v = finite_float(value, what, VerificationError)
    if not 0.0 < v <= MAX_SLOPE_DEG:
        raise VerificationError(f"{what} {v:g} degrees is outside the slope limits above 0 up "
                                f"to {MAX_SLOPE_DEG:g} degrees")
    return v


def check_slopes(waypoints: Any, max_climb_deg: float | None = None,
                 max_descent_deg: float | None = None) -> tuple[float, float]:
    """Check the climb and descent angle of every segment of a 3D polyline.

    A segment that climbs (dz > 0) may be at most ``max_climb_deg`` above the horizontal, one
    that descends (dz < 0) at most ``max_descent_deg`` below it, each up to ``SLOPE_TOL_DEG``
    (angles of :func:`segment_slopes_deg`; a vertical segment is 90 degrees). None: no limit.

    Parameters
    ----------
    waypoints : (N >= 2, 3) ENU metres.
    max_climb_deg, max_descent_deg : the limits, degrees in (0, 90], or None.

    Returns
    -------
    (steepest climb, steepest descent) measured, degrees >= 0 (0 when no segment climbs or
    descends).

    Raises
    ------
    VerificationError
        naming the first segment beyond its limit, its endpoints, its angle and the limit; also
        when the path or a limit is not valid.

    Examples
    --------
    >>> check_slopes([[0, 0, 0], [10, 0, 10], [20, 0, 5]], max_climb_deg=60)
    (45.0, 26.56505117707799)
    >>> check_slopes([[0, 0, 0], [10, 0, 0], [20, 0, 10]], max_climb_deg=30)
    Traceback (most recent call last):
    ...
    planner.errors.VerificationError: segment 1 [10.0, 0.0, 0.0] -> [20.0, 0.0, 10.0] climbs at 45.0000 degrees, steeper than max_climb_deg 30 degrees
    """
    w = _path_array(waypoints)
    climb = _slope_limit(max_climb_deg, "max_climb_deg")
    descent = _slope_limit(max_descent_deg, "max_descent_deg")
    a, b = w[:-1], w[1:]
    angle = segment_slopes_deg(a, b)
    dz = b[:, 2] - a[:, 2]
    bad = np.zeros(len(angle), dtype=bool)
    if climb is not None:
        bad |= (dz > 0.0) & (angle > climb + SLOPE_TOL_DEG)
    if descent is not None:
        bad |= (dz < 0.0) & (-angle > descent + SLOPE_TOL_DEG)
    if np.any(bad):
        i = int(np.flatnonzero(bad)[0])
        verb, key, limit = (("climbs", "max_climb_deg", climb) if dz[i] > 0.0
                            else ("descends", "max_descent_deg", descent))
        raise VerificationError(
            f"segment {i} {a[i].round(3).tolist()} -> {b[i].round(3).tolist()} {verb} at "
            f"{abs(angle[i]):.4f} degrees, steeper than {key} {limit:g} degrees")
    up = angle[dz > 0.0]
    down = angle[dz < 0.0]
    return (float(up.max()) if len(up) else 0.0, float(-down.min()) if len(down) else 0.0)


def _meets_prisms(a: np.ndarray, b: np.ndarray, polys: np.ndarray, base: np.ndarray,
                  top: np.ndarray, *, open_interior: bool) -> np.ndarray:
    """Bool (K,): whether segment a[k]-b[k] meets prism k (its open interior if
    ``open_interior``, else the closed prism)."""
    shrink = TOL_M if open_interior else 0.0
    lo, hi = base + shrink, top - shrink
    za, zb = a[:, 2], b[:, 2]
    dz = zb - za
    flat = np.abs(dz) < 1e-12
    with np.errstate(divide="ignore", invalid="ignore"):
        ta = np.where(flat, -np.inf, (lo - za) / np.where(flat, 1.0, dz))
        tb = np.where(flat, np.inf, (hi - za) / np.where(flat, 1.0, dz))
    t0 = np.maximum(0.0, np.minimum(ta, tb))
    t1 = np.minimum(1.0, np.maximum(ta, tb))
    in_slab = np.where(flat, (za > lo) & (za < hi) if open_interior else (za >= lo) & (za <= hi),
                       (t1 > t0) if open_interior else (t1 >= t0))
    out = np.zeros(len(a), dtype=bool)
    k = np.nonzero(in_slab)[0]
    if len(k) == 0:
        return out
    p0 = a[k] + t0[k, None] * (b[k] - a[k])
    p1 = a[k] + t1[k, None] * (b[k] - a[k])
    pts = np.all(np.abs(p0[:, :2] - p1[:, :2]) < 1e-12, axis=1)
    geoms = shapely.linestrings(np.stack([p0[:, :2], p1[:, :2]], axis=1))
    if np.any(pts):
        geoms[pts] = shapely.points(p0[pts, :2])
    if open_interior:
        out[k] = shapely.relate_pattern(geoms, polys[k], "T********")
    else:
        out[k] = shapely.intersects(geoms, polys[k])
    return out


def _path_array(waypoints: Any) -> np.ndarray:
    """The path as a finite (N >= 2, 3) array within MAX_COORD_M, else VerificationError."""
    try:
        with np.errstate(over="raise", invalid="raise"):
            w = np.array(waypoints, dtype=float)
    except (ValueError, TypeError, OverflowError, FloatingPointError, RecursionError) as exc:
        raise VerificationError(f"path is not an (N, 3) array of numbers "
                                f"({type(exc).__name__})") from None
    if w.ndim != 2 or w.shape[1] != 3 or len(w) < 2:
        raise VerificationError(f"path must be (N >= 2, 3), got shape {w.shape}")
    if not np.all(np.isfinite(w)):
        i = int(np.nonzero(~np.all(np.isfinite(w), axis=1))[0][0])
        raise VerificationError(f"path has non-finite coordinates: waypoint {i} is "
                                f"{w[i].tolist()}")
    far = np.abs(w) > MAX_COORD_M
    if np.any(far):
        i = int(np.nonzero(np.any(far, axis=1))[0][0])
        raise VerificationError(f"waypoint {i} {w[i].tolist()} is beyond {MAX_COORD_M:g} m, "
                                f"where the check's arithmetic is no longer exact to "
                                f"{TOL_M:g} m (planner.verify.MAX_COORD_M); it cannot be "
                                f"verified")
    return w


def verify_path(scenario: Scenario, waypoints: np.ndarray) -> VerificationReport:
    """Check a path: endpoints, altitude bounds, the climb and descent limits
    (:func:`check_slopes`), and the clearance to every obstacle.

    Raises VerificationError naming the segment, the obstacle and the distance (or the angle and
    the limit) on failure, and when the path or a distance is not finite (the check never passes
    what it cannot measure).
    """
    w = _path_array(waypoints)
    if not np.array_equal(w[0], scenario.start):
        raise VerificationError(f"path starts at {w[0].tolist()}, not at the start "
                                f"{scenario.start.tolist()}")
    if not np.array_equal(w[-1], scenario.target):
        raise VerificationError(f"path ends at {w[-1].tolist()}, not at the target "
                                f"{scenario.target.tolist()}")
    z = w[:, 2]
    i_lo = int(np.argmin(z))
    if z[i_lo] < scenario.min_alt - TOL_M:
        raise VerificationError(f"waypoint {i_lo} at altitude {z[i_lo]:.3f} m is below min_alt "
                                f"{scenario.min_alt:g} m")
    i_hi = int(np.argmax(z))
    if scenario.max_alt is not None and z[i_hi] > scenario.max_alt + TOL_M:
        raise VerificationError(f"waypoint {i_hi} at altitude {z[i_hi]:.3f} m is above max_alt "
                                f"{scenario.max_alt:g} m")
    climb, descent = check_slopes(w, scenario.max_climb_deg, scenario.max_descent_deg)
    report = check_segments(w, scenario.obstacles, scenario.clearance)
    return VerificationReport(segments=report.segments, min_distance_m=report.min_distance_m,
                              closest_obstacle=report.closest_obstacle,
                              min_alt_m=float(z.min()), max_alt_m=float(z.max()),
                              max_climb_deg_seen=climb, max_descent_deg_seen=descent)


def check_segments(waypoints: np.ndarray, obstacles: Sequence[Obstacle],
                   clearance: float) -> VerificationReport:
    """Check only the clearance of the segments of a 3D polyline to every obstacle: no endpoint
    or altitude checks (a leg from where a vehicle is, a climb from the ground).

    Raises VerificationError naming the segment, the obstacle and the distance on failure, and
    when the path, the clearance, an obstacle or a measured distance is not finite, or the
    arithmetic overflowed; ``min_distance_m`` is measured up to ``clearance`` + 1 m (inf beyond:
    no obstacle that near). The steepest climb and descent are measured, not checked.
    """
    w = _path_array(waypoints)
    if not is_number(clearance):
        raise VerificationError(f"clearance must be a number, got {describe(clearance)}")
    try:
        c = float(clearance)
    except OverflowError:
        c = math.inf
    if not (np.isfinite(c) and c >= 0.0):
        raise VerificationError(f"clearance must be finite and >= 0 m, got {c!r}")
    obstacles = tuple(obstacles)
    polys = np.array([o.polygon for o in obstacles], dtype=object)
    base = np.array([o.base for o in obstacles], dtype=float)
    top = np.array([o.top for o in obstacles], dtype=float)
    if obstacles:
        with np.errstate(invalid="ignore"):
            box = np.column_stack([shapely.bounds(polys), base, top])
            ok = np.all(np.isfinite(box) & (np.abs(box) <= MAX_COORD_M), axis=1) & (base < top)
        if not np.all(ok):
            k = int(np.nonzero(~ok)[0][0])
            raise VerificationError(
                f"obstacle {obstacles[k].id} has non-finite or out-of-range coordinates "
                f"(bounds {box[k, :4].tolist()}, base {float(base[k])!r}, top "
                f"{float(top[k])!r}); the path cannot be verified against it")
    try:
        with np.errstate(over="raise", invalid="raise", divide="raise", under="ignore"):
            report = _check_segments(w, obstacles, polys, base, top, c)
    except FloatingPointError as exc:
        raise VerificationError(f"the distance computation overflowed or was undefined "
                                f"({exc}); the path cannot be verified") from None
    climb, descent = check_slopes(w)
    return dataclasses.replace(report, max_climb_deg_seen=climb, max_descent_deg_seen=descent)


def _check_segments(w: np.ndarray, obstacles: tuple[Obstacle, ...], polys: np.ndarray,
                    base: np.ndarray, top: np.ndarray, c: float) -> VerificationReport:
    z = w[:, 2]
    a, b = w[:-1], w[1:]
    n_seg = len(a)
    best = (np.inf, None)
    if obstacles:
        tree = shapely.STRtree(polys)
        lines = shapely.linestrings(np.stack([a[:, :2], b[:, :2]], axis=1))
        pts = np.all(a[:, :2] == b[:, :2], axis=1)  # vertical segments
        if np.any(pts):
            lines = np.where(pts, shapely.points(a[:, :2]), lines)
        seg, obs = tree.query(lines, predicate="dwithin", distance=c + 1.0)
        zlo = np.minimum(a[seg, 2], b[seg, 2])
        zhi = np.maximum(a[seg, 2], b[seg, 2])
        near = (zhi >= base[obs] - c - 1.0) & (zlo <= top[obs] + c + 1.0)
        seg, obs = seg[near], obs[near]
        dist = np.full(len(seg), np.inf)
        if len(seg):
            # endpoints: the product form of the point-to-prism distance, pair by pair
            def pz(p: np.ndarray) -> np.ndarray:
                dh = shapely.distance(shapely.points(p[:, :2]), polys[obs])
                dz = np.maximum(0.0, np.maximum(base[obs] - p[:, 2], p[:, 2] - top[obs]))
                return np.hypot(dh, dz)

            da = pz(a[seg])
            db = pz(b[seg])
            dist = np.minimum(da, db)
            # prism edges: bottom ring, top ring, vertical edges
            counts = np.array([len(obstacles[k].footprint) for k in obs])
            pair = np.repeat(np.arange(len(seg)), counts)
            ring = np.concatenate([obstacles[k].footprint for k in obs])
            nxt = np.concatenate([np.roll(obstacles[k].footprint, -1, axis=0) for k in obs])
            bz = base[obs][pair]
            tz = top[obs][pair]
            e_starts = []
            e_ends = []
            for z0, z1, r0, r1 in ((bz, bz, ring, nxt), (tz, tz, ring, nxt), (bz, tz, ring, ring)):
                e_starts.append(np.column_stack([r0, z0]))
                e_ends.append(np.column_stack([r1, z1]))
            e0 = np.concatenate(e_starts)
            e1 = np.concatenate(e_ends)
            pp = np.tile(pair, 3)
            for lo in range(0, len(pp), 1_000_000):
                sl = slice(lo, lo + 1_000_000)
                dd = segment_segment_distance(a[seg[pp[sl]]], b[seg[pp[sl]]], e0[sl], e1[sl])
                np.minimum.at(dist, pp[sl], dd)
            # segments that meet the prism itself (distance 0): with a clearance, touching
            # is too close; with none, only entering the open interior is a collision
            if not np.all(np.isfinite(dist)):
                k = int(np.nonzero(~np.isfinite(dist))[0][0])
                raise VerificationError(
                    f"segment {int(seg[k])}: its distance to obstacle "
                    f"{obstacles[int(obs[k])].id} is not finite ({dist[k]!r}); the path "
                    f"cannot be verified")
            meets = _meets_prisms(a[seg], b[seg], polys[obs], base[obs], top[obs],
                                  open_interior=(c == 0.0))
            for k in np.nonzero(meets)[0]:
                raise VerificationError(
                    f"segment {int(seg[k])} {a[seg[k]].round(3).tolist()} -> "
                    f"{b[seg[k]].round(3).tolist()} passes through obstacle "
                    f"{obstacles[int(obs[k])].id}")
            bad = np.nonzero(dist < c - TOL_M)[0]
            if len(bad):
                k = bad[np.argmin(dist[bad])]
                raise VerificationError(
                    f"segment {int(seg[k])} {a[seg[k]].round(3).tolist()} -> "
                    f"{b[seg[k]].round(3).tolist()} comes {dist[k]:.4f} m from obstacle "
                    f"{obstacles[int(obs[k])].id}, closer than the clearance {c:g} m")
            k = int(np.argmin(dist))
            best = (float(dist[k]), obstacles[int(obs[k])].id)
    return VerificationReport(segments=n_seg, min_distance_m=best[0], closest_obstacle=best[1],
                              min_alt_m=float(z.min()), max_alt_m=float(z.max()))
