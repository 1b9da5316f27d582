"""Independent verification of a 3D path against the scenario.

It shares nothing with the planners' geometry (no inflation, no cross-sections, no visibility
tests): it measures the exact Euclidean distance of every segment to every (raw) obstacle prism.

For a segment S and a prism Q = F x [base, top] that S does not enter, the distance is attained
either at an endpoint of S (the point-to-prism distance, which for a product of sets is
sqrt(d_F(xy)^2 + d_[base, top](z)^2)) or between S and an edge of Q (the top and bottom rings and
the vertical edges): the distance to a planar face is affine along S, so an interior minimum lies
on the face's boundary. Candidate (segment, prism) pairs come from an STRtree; the segment-edge
distances are computed for all candidate pairs at once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely

from .errors import VerificationError
from .scenario import Scenario

__all__ = ["verify_path", "VerificationReport", "segment_segment_distance", "TOL_M"]

#: Numerical tolerance of the checks, metres.
TOL_M = 1e-6


@dataclass(frozen=True, kw_only=True)
class VerificationReport:
    """What the check measured: the smallest obstacle distance and which obstacle it was."""

    segments: int
    min_distance_m: float
    closest_obstacle: object
    min_alt_m: float
    max_alt_m: float


def segment_segment_distance(p1: np.ndarray, q1: np.ndarray, p2: np.ndarray,
                             q2: np.ndarray) -> np.ndarray:
    """Distances (K,) between 3D segments p1[k]q1[k] and p2[k]q2[k] (closest points, clamped)."""
    d1 = q1 - p1
    d2 = q2 - p2
    r = p1 - p2
    a = np.einsum("ij,ij->i", d1, d1)
    e = np.einsum("ij,ij->i", d2, d2)
    f = np.einsum("ij,ij->i", d2, r)
    c = np.einsum("ij,ij->i", d1, r)
    b = np.einsum("ij,ij->i", d1, d2)
    denom = a * e - b * b
    eps = 1e-18
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(denom > eps * np.maximum(a * e, eps), (b * f - c * e) / denom, 0.0)
        s = np.clip(np.where(a > eps, s, 0.0), 0.0, 1.0)
        t = np.where(e > eps, (b * s + f) / e, 0.0)
        # clamp t and recompute s where needed
        t_lo = t < 0.0
        t_hi = t > 1.0
        t = np.clip(t, 0.0, 1.0)
        s_re = np.where(a > eps, np.clip(np.where(t_lo, -c, b - c) / a, 0.0, 1.0), 0.0)
        s = np.where(t_lo | t_hi, s_re, s)
    c1 = p1 + d1 * s[:, None]
    c2 = p2 + d2 * t[:, None]
    return np.linalg.norm(c1 - c2, axis=1)


def _enters_interior(scenario: Scenario, a: np.ndarray, b: np.ndarray, k: int) -> bool:
    """Whether segment a-b passes through the open interior of obstacle k."""
    o = scenario.obstacles[k]
    lo, hi = o.base + TOL_M, o.top - TOL_M
    za, zb = a[2], b[2]
    if za == zb:
        if not (lo < za < hi):
            return False
        t0, t1 = 0.0, 1.0
    else:
        ta, tb = (lo - za) / (zb - za), (hi - za) / (zb - za)
        t0, t1 = max(0.0, min(ta, tb)), min(1.0, max(ta, tb))
        if t1 <= t0:
            return False
    p0 = a + t0 * (b - a)
    p1 = a + t1 * (b - a)
    if np.allclose(p0[:2], p1[:2], atol=1e-12):
        return bool(shapely.contains_xy(o.polygon, p0[0], p0[1])) and \
            o.polygon.exterior.distance(shapely.Point(p0[:2])) > TOL_M
    line = shapely.LineString([p0[:2], p1[:2]])
    return bool(shapely.relate_pattern(line, o.polygon, "T********"))


def verify_path(scenario: Scenario, waypoints: np.ndarray) -> VerificationReport:
    """Check a path: endpoints, altitude bounds, and the clearance to every obstacle.

    Raises VerificationError naming the segment, the obstacle and the distance on failure.
    """
    w = np.asarray(waypoints, dtype=float)
    if w.ndim != 2 or w.shape[1] != 3 or len(w) < 2:
        raise VerificationError(f"path must be (N >= 2, 3), got shape {w.shape}")
    if not np.all(np.isfinite(w)):
        raise VerificationError("path has non-finite coordinates")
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
    a, b = w[:-1], w[1:]
    n_seg = len(a)
    c = scenario.clearance
    obstacles = scenario.obstacles
    best = (np.inf, None)
    if obstacles:
        polys = np.array([o.polygon for o in obstacles], dtype=object)
        base = np.array([o.base for o in obstacles])
        top = np.array([o.top for o in obstacles])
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
            # crossings of the interior
            for k in np.nonzero(dist <= TOL_M)[0]:
                if _enters_interior(scenario, a[seg[k]], b[seg[k]], int(obs[k])):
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
