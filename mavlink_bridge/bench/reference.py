"""A near-optimal 3D reference path, against which the quality benchmark measures the planners.

The shortest path among vertical prisms bends only on their edges: the vertical edges at convex
footprint corners, and the top and bottom ring edges (where the path goes over or under). The
reference discretises them: Steiner points at most ``spacing_m`` apart along every such edge of
the inflated prisms (the obstacles inflated by the clearance plus the planners' margin, as the
planners see them), inside the altitude band, plus the start and the target. It keeps only the
points inside the ellipsoid ``|s - v| + |v - t| <= U`` (plus a slack of a few spacings), where
``U`` is the length of a verified path: every point of a path no longer than that lies in it, so
only the prisms that meet the ellipsoid are tested against. A* over the points' visibility graph
tests an edge only when it could improve the node it leads to, in one batched segment test per
expanded node, and only where it is tangent at its ends (a path that bends on a vertical edge
wraps the corner: seen from above, both its segments there are tangent to the footprint). The
graph path is then pulled taut (each bend slid along the edge it lies on, round corners, bends
no longer needed dropped) and verified by :func:`planner.verify.verify_path`.

Error. Moving each of the k bends of the optimal path to the nearest Steiner point on its edge
(at most ``spacing_m / 2`` away) lengthens it by at most ``spacing_m`` per bend, so the graph
path is within ``k * spacing_m`` of the optimum of its class (the same edges in the same order),
and pulling it taut removes that: what is left is the choice of class, where a class with more
bends pays more for the discretisation, and tautening finds the optimum of the class it starts
in. :func:`refinement` shows what is left: the same scenario at spacing s, s/2, ... and how much
the length changed (among close-packed convex obstacles, a few hundredths of a per cent at 5 m).

The visibility test is ``planner.taut.segments_free`` (compiled) and the tautening
``planner.taut.pull_taut``, then a polish by this module's own tautening (which knows the edges,
and only ever shortens); where ``planner.taut`` is absent, this module's stand-ins (numpy and
shapely: the same answers, tens of times slower). ``Reference.backend`` says which ran.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import shapely

from planner import PlannerConfig, PlanningError, Scenario, plan
from planner.result import path_length
from planner.sections import Prisms, inflate
from planner.verify import verify_path

__all__ = ["Edges", "Points", "Reference", "SegmentTest", "prism_edges", "reference_path",
           "refinement", "segment_test", "steiner_points", "taut_backend"]

#: How far inside its boundary a point must be to count as inside an inflated prism (metres): the
#: stand-in's tolerance, far below the planners' 1 cm margin, which verification keeps as slack.
_TOL_M = 1e-6

#: Slack of the ellipsoid over the upper bound, in spacings: the graph path may be up to about
#: a spacing per bend longer than the optimum, and its points must not be cut off.
_ELLIPSOID_SLACK_SPACINGS = 4.0


# -- the segment test and the tautening: planner.taut where it exists, else the stand-ins -------

def _taut_module():
    try:
        from planner import taut
    except ImportError:
        return None
    if not (hasattr(taut, "segments_free") and hasattr(taut, "pull_taut")):
        return None
    return taut


def taut_backend() -> str:
    """Which segment test and tautening the reference uses: "planner.taut" or "stand-in"."""
    return "planner.taut" if _taut_module() is not None else "stand-in"


SegmentTest = Callable[[np.ndarray, np.ndarray], np.ndarray]


class _StandInSegments:
    """Bool (K,): segment a[k] -> b[k] avoids the open interior of every prism (the stand-in of
    ``planner.taut.segments_free``: an STRtree of the footprints shrunk by ``_TOL_M``, the
    segment clipped to each candidate's altitude slab, a shapely interior test)."""

    def __init__(self, prisms: Prisms) -> None:
        self.prisms = prisms
        if len(prisms):
            self.shrunk = shapely.buffer(prisms.polygons, -_TOL_M, join_style="mitre")
            self.tree = shapely.STRtree(prisms.polygons)
            self.lo = prisms.base + _TOL_M
            self.hi = prisms.top - _TOL_M

    def __call__(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        a = np.asarray(a, dtype=float).reshape(-1, 3)
        b = np.asarray(b, dtype=float).reshape(-1, 3)
        out = np.ones(len(a), dtype=bool)
        if not len(self.prisms) or not len(a):
            return out
        flat_xy = np.all(np.abs(a[:, :2] - b[:, :2]) < 1e-12, axis=1)
        lines = shapely.linestrings(np.stack([a[:, :2], b[:, :2]], axis=1))
        if np.any(flat_xy):
            lines[flat_xy] = shapely.points(a[flat_xy, :2])
        seg, obs = self.tree.query(lines, predicate="intersects")
        za, zb = a[seg, 2], b[seg, 2]
        lo, hi = self.lo[obs], self.hi[obs]
        near = (np.maximum(za, zb) > lo) & (np.minimum(za, zb) < hi)
        seg, obs, za, zb, lo, hi = seg[near], obs[near], za[near], zb[near], lo[near], hi[near]
        if not len(seg):
            return out
        dz = zb - za
        flat = np.abs(dz) < 1e-12
        with np.errstate(divide="ignore", invalid="ignore"):
            ta = np.where(flat, 0.0, (lo - za) / np.where(flat, 1.0, dz))
            tb = np.where(flat, 1.0, (hi - za) / np.where(flat, 1.0, dz))
        t0 = np.clip(np.minimum(ta, tb), 0.0, 1.0)
        t1 = np.clip(np.maximum(ta, tb), 0.0, 1.0)
        keep = t1 > t0
        seg, obs, t0, t1 = seg[keep], obs[keep], t0[keep], t1[keep]
        if not len(seg):
            return out
        d = b[seg] - a[seg]
        p0 = a[seg, :2] + t0[:, None] * d[:, :2]
        p1 = a[seg, :2] + t1[:, None] * d[:, :2]
        pts = np.all(np.abs(p0 - p1) < 1e-12, axis=1)
        geoms = shapely.linestrings(np.stack([p0, p1], axis=1))
        if np.any(pts):
            geoms[pts] = shapely.points(p0[pts])
        hit = shapely.relate_pattern(geoms, self.shrunk[obs], "T********")
        out[seg[hit]] = False
        return out


def segment_test(prisms: Prisms, *, kernels: str = "auto",
                 scenario: Scenario | None = None) -> SegmentTest:
    """``free(a, b) -> bool (K,)``: segment a[k] -> b[k] (3D) avoids the open interior of every
    prism of ``prisms``; ``planner.taut.segments_free`` where it exists, else the stand-in. With
    ``scenario``, also within its climb and descent limits where it has them
    (``planner.taut.slopes_ok``)."""
    taut = _taut_module()
    if taut is None:
        return _StandInSegments(prisms)
    from planner._kernels import load

    k = load(kernels)
    slopes = getattr(taut, "slopes_ok", None) if scenario is not None else None
    limited = slopes is not None and any(
        getattr(scenario, name, None) is not None
        for name in ("max_climb_deg", "max_descent_deg"))

    def free(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        a = np.ascontiguousarray(a, dtype=float).reshape(-1, 3)
        b = np.ascontiguousarray(b, dtype=float).reshape(-1, 3)
        ok = np.asarray(taut.segments_free(prisms, a, b, kernels=k), dtype=bool)
        if limited:
            ok &= np.asarray(slopes(a, b, scenario), dtype=bool)
        return ok

    return free


# -- the edges and the Steiner points -----------------------------------------------------------

class Edges(NamedTuple):
    """The edges a shortest path can bend on: edge m runs from ``e0[m]`` to ``e1[m]`` (3D).
    A vertical edge stands at a convex footprint corner whose neighbouring vertices are
    ``prev[m]`` and ``next[m]`` (2D); a ring edge has NaN there."""

    e0: np.ndarray
    e1: np.ndarray
    prev: np.ndarray
    next: np.ndarray


class Points(NamedTuple):
    """Steiner points ``xyz`` (P, 3); where a point lies on one vertical edge only (not at a
    corner with a ring edge), ``prev`` and ``next`` (P, 2) are its corner's neighbouring
    vertices, else NaN: a shortest path that bends there wraps the corner, so seen from above
    both its segments at the point are tangent to the footprint (the tangency filter)."""

    xyz: np.ndarray
    prev: np.ndarray
    next: np.ndarray


def prism_edges(prisms: Prisms, *, min_alt: float, max_alt: float | None) -> Edges:
    """The edges a shortest path can bend on, clipped to the altitude band. Vertical edges at
    convex footprint corners, from max(base, min_alt) to min(top, max_alt); the top ring edges
    where min_alt <= top <= max_alt; the bottom ring edges where min_alt < base <= max_alt.
    (At a reflex corner the free space is convex: no shortest path bends there.)"""
    hi_alt = math.inf if max_alt is None else float(max_alt)
    e0: list[np.ndarray] = []
    e1: list[np.ndarray] = []
    pv: list[np.ndarray] = []
    nv: list[np.ndarray] = []
    for ring, base, top in zip(prisms.rings, prisms.base, prisms.top):
        nxt = np.roll(ring, -1, axis=0)
        prv = np.roll(ring, 1, axis=0)
        u, w = ring - prv, nxt - ring
        convex = u[:, 0] * w[:, 1] - u[:, 1] * w[:, 0] > 0.0
        lo, hi = max(float(base), float(min_alt)), min(float(top), hi_alt)
        if hi > lo:
            v = ring[convex]
            e0.append(np.column_stack([v, np.full(len(v), lo)]))
            e1.append(np.column_stack([v, np.full(len(v), hi)]))
            pv.append(prv[convex])
            nv.append(nxt[convex])
        for z, ok in ((float(top), min_alt <= top <= hi_alt),
                      (float(base), min_alt < base <= hi_alt)):
            if ok:
                e0.append(np.column_stack([ring, np.full(len(ring), z)]))
                e1.append(np.column_stack([nxt, np.full(len(ring), z)]))
                pv.append(np.full((len(ring), 2), np.nan))
                nv.append(np.full((len(ring), 2), np.nan))
    if not e0:
        z3, z2 = np.zeros((0, 3)), np.zeros((0, 2))
        return Edges(z3, z3, z2, z2)
    return Edges(*(np.concatenate(x) for x in (e0, e1, pv, nv)))


def steiner_points(edges: Edges, spacing_m: float) -> Points:
    """Points at most ``spacing_m`` apart along every edge, both ends included, each point
    once (a point shared by several edges gets no tangency filter)."""
    e0, e1 = edges.e0, edges.e1
    if not len(e0):
        z3, z2 = np.zeros((0, 3)), np.zeros((0, 2))
        return Points(z3, z2, z2)
    length = np.linalg.norm(e1 - e0, axis=1)
    n = np.maximum(1, np.ceil(length / spacing_m - 1e-9).astype(np.int64))
    owner = np.repeat(np.arange(len(e0)), n + 1)
    first = np.repeat(np.cumsum(n + 1) - (n + 1), n + 1)
    k = np.arange(len(owner)) - first
    f = (k / n[owner])[:, None]
    pts = e0[owner] + f * (e1[owner] - e0[owner])
    # the corners are shared by several edges: keep each once, without a filter
    _, idx, inv, counts = np.unique(np.round(pts, 9), axis=0, return_index=True,
                                    return_inverse=True, return_counts=True)
    order = np.sort(idx)
    shared = counts[inv.reshape(-1)][order] > 1
    prv = edges.prev[owner[order]].copy()
    nxt = edges.next[owner[order]].copy()
    prv[shared] = np.nan
    nxt[shared] = np.nan
    return Points(pts[order], prv, nxt)


def _tangent(v_xy: np.ndarray, prv: np.ndarray, nxt: np.ndarray,
             other_xy: np.ndarray) -> np.ndarray:
    """Bool (K,): seen from above, the line from ``other_xy`` through the corner ``v_xy`` does
    not enter the footprint there (both neighbouring vertices on one side of it, or on it);
    True where there is no filter (NaN) or the segment is vertical."""
    d = v_xy - other_xy
    dn = np.linalg.norm(d, axis=-1)
    a, b = prv - v_xy, nxt - v_xy
    ca = (d[..., 0] * a[..., 1] - d[..., 1] * a[..., 0]) / np.maximum(
        dn * np.linalg.norm(a, axis=-1), 1e-300)
    cb = (d[..., 0] * b[..., 1] - d[..., 1] * b[..., 0]) / np.maximum(
        dn * np.linalg.norm(b, axis=-1), 1e-300)
    with np.errstate(invalid="ignore"):
        ok = ~((ca < -1e-9) & (cb > 1e-9) | (ca > 1e-9) & (cb < -1e-9))
    return ok | np.isnan(prv[..., 0]) | (dn < 1e-9)


def _inside_any(prisms: Prisms, pts: np.ndarray) -> np.ndarray:
    """Bool (P,): the point lies in the open interior (by more than ``_TOL_M``) of a prism."""
    out = np.zeros(len(pts), dtype=bool)
    if not len(prisms) or not len(pts):
        return out
    shrunk = shapely.buffer(prisms.polygons, -_TOL_M, join_style="mitre")
    tree = shapely.STRtree(shrunk)
    p, q = tree.query(shapely.points(pts[:, :2]), predicate="intersects")
    z = pts[p, 2]
    inside = (z > prisms.base[q] + _TOL_M) & (z < prisms.top[q] - _TOL_M)
    out[p[inside]] = True
    return out


# -- the search ---------------------------------------------------------------------------------

def _astar(points: Points, free: SegmentTest, bound: float) -> tuple[list[int] | None, int]:
    """A* over the visibility graph of ``pts`` from point 0 to point 1 (h: the distance to the
    target, consistent, so each node is expanded once with its exact g). Expanding a node tests,
    in one batch, only the edges that would improve the node they lead to and keep it within
    ``bound`` (g + |uv| + h <= bound) and pass the tangency filter at both ends (see
    :class:`Points`). Returns the path's point indices (None: no path) and the number of edges
    tested.

    (Testing lazily instead, an edge only when its end node comes first in the queue, was tried:
    among walls most nodes' nearest candidates are blocked, so it tested almost as many edges,
    one node at a time, and took ten times longer.)"""
    pts, prv, nxt = points
    xy = pts[:, :2]
    n = len(pts)
    h = np.linalg.norm(pts - pts[1], axis=1)
    g = np.full(n, np.inf)
    g[0] = 0.0
    parent = np.full(n, -1, dtype=np.int64)
    closed = np.zeros(n, dtype=bool)
    f = np.full(n, np.inf)
    f[0] = h[0]
    tested = 0
    while True:
        u = int(np.argmin(f))
        if not math.isfinite(f[u]):
            return None, tested
        if u == 1:
            break
        closed[u] = True
        f[u] = np.inf
        cand = g[u] + np.linalg.norm(pts - pts[u], axis=1)
        idx = np.nonzero(~closed & (cand < g - 1e-9) & (cand + h <= bound))[0]
        idx = idx[_tangent(xy[idx], prv[idx], nxt[idx], xy[u])]
        if not np.isnan(prv[u, 0]):
            idx = idx[_tangent(xy[u], prv[u], nxt[u], xy[idx])]
        if not len(idx):
            continue
        tested += len(idx)
        ok = idx[free(np.broadcast_to(pts[u], (len(idx), 3)), pts[idx])]
        g[ok] = cand[ok]
        parent[ok] = u
        f[ok] = cand[ok] + h[ok]
    path = [1]
    while path[-1] != 0:
        path.append(int(parent[path[-1]]))
    return path[::-1], tested


# -- the tautening stand-in ---------------------------------------------------------------------

def _on_edges(p: np.ndarray, e0: np.ndarray, e1: np.ndarray, tol: float = 1e-6) -> np.ndarray:
    """Indices of the edges that pass within ``tol`` of point p."""
    d = e1 - e0
    len2 = np.einsum("ij,ij->i", d, d)
    t = np.clip(np.einsum("ij,ij->i", p - e0, d) / np.where(len2 > 0, len2, 1.0), 0.0, 1.0)
    dist = np.linalg.norm(e0 + t[:, None] * d - p, axis=1)
    return np.nonzero(dist <= tol)[0]


def _best_on_edge(a: np.ndarray, b: np.ndarray, e0: np.ndarray, e1: np.ndarray) -> np.ndarray:
    """For each row, the point x of edge e0 -> e1 that minimises |a - x| + |x - b| (a convex
    function of the edge parameter: bisection on its derivative)."""
    d = e1 - e0
    lo = np.zeros(len(a))
    hi = np.ones(len(a))

    def slope(t: np.ndarray) -> np.ndarray:
        x = e0 + t[:, None] * d
        ua, ub = x - a, x - b
        na = np.maximum(np.linalg.norm(ua, axis=1), 1e-15)
        nb = np.maximum(np.linalg.norm(ub, axis=1), 1e-15)
        return np.einsum("ij,ij->i", ua, d) / na + np.einsum("ij,ij->i", ub, d) / nb

    for _ in range(60):
        mid = 0.5 * (lo + hi)
        up = slope(mid) > 0.0
        hi = np.where(up, mid, hi)
        lo = np.where(up, lo, mid)
    t = 0.5 * (lo + hi)
    t = np.where(slope(np.zeros(len(a))) >= 0.0, 0.0, np.where(slope(np.ones(len(a))) <= 0.0,
                                                                1.0, t))
    return e0 + t[:, None] * d


def _pull_taut_standin(w: np.ndarray, *, free: SegmentTest, e0: np.ndarray, e1: np.ndarray,
                       rounds: int = 200) -> np.ndarray:
    """The stand-in of ``planner.taut.pull_taut``: slide every bend along the edges it lies on to
    the point that shortens the path most (every segment kept free), drop the bends whose
    neighbours see each other; repeat until nothing changes."""
    w = np.array(w, dtype=float)
    for _ in range(rounds):
        before = path_length(w)
        # drop bends no longer needed (string pulling: the farthest visible waypoint)
        keep = [0]
        i = 0
        while i < len(w) - 1:
            j = len(w) - 1
            while j > i + 1:
                if free(w[i][None], w[j][None])[0]:
                    break
                j -= 1
            keep.append(j)
            i = j
        w = w[keep]
        # slide each bend along each edge it lies on (at a corner: every edge that meets there)
        for i in range(1, len(w) - 1):
            edges = _on_edges(w[i], e0, e1)
            if not len(edges):
                continue
            a = np.broadcast_to(w[i - 1], (len(edges), 3))
            b = np.broadcast_to(w[i + 1], (len(edges), 3))
            x = _best_on_edge(a, b, e0[edges], e1[edges])
            gain = (np.linalg.norm(w[i - 1] - w[i]) + np.linalg.norm(w[i] - w[i + 1])
                    - np.linalg.norm(a - x, axis=1) - np.linalg.norm(x - b, axis=1))
            for k in np.argsort(-gain):
                if gain[k] <= 1e-12:
                    break
                if np.all(free(np.stack([w[i - 1], x[k]]), np.stack([x[k], w[i + 1]]))):
                    w[i] = x[k]
                    break
        if before - path_length(w) <= 1e-9 * max(1.0, before):
            break
    return w


def _pull_taut(prisms: Prisms, w: np.ndarray, *, scenario: Scenario, kernels: str,
               free: SegmentTest, e0: np.ndarray, e1: np.ndarray) -> np.ndarray:
    taut = _taut_module()
    if taut is None:
        return _pull_taut_standin(w, free=free, e0=e0, e1=e1)
    from planner._kernels import load

    out = np.asarray(taut.pull_taut(prisms, np.asarray(w, dtype=float), scenario=scenario,
                                    kernels=load(kernels)), dtype=float)
    # polish with the stand-in where the edges are known: it only shortens, keeping every
    # segment free, so it can never make the reference worse
    return _pull_taut_standin(out, free=free, e0=e0, e1=e1, rounds=20)


# -- the reference ------------------------------------------------------------------------------

@dataclass(frozen=True, kw_only=True)
class Reference:
    """A near-optimal verified path.

    length_m : the tautened path's length.
    waypoints : the path (N, 3), ENU metres, verified by :func:`planner.verify.verify_path`.
    graph_length_m : the length of the visibility-graph path before it was pulled taut.
    points : the graph's points (Steiner points in the ellipsoid, plus the endpoints).
    spacing_m : the largest distance between neighbouring Steiner points along an edge.
    upper_bound_m : U, the length of the verified path that bounds the ellipsoid.
    edges_tested : visibility tests run by the search.
    time_s : wall time of the whole computation.
    backend : "planner.taut" or "stand-in" (which segment test and tautening ran).
    """

    length_m: float
    waypoints: np.ndarray
    graph_length_m: float
    points: int
    spacing_m: float
    upper_bound_m: float
    edges_tested: int
    time_s: float
    backend: str

    def to_dict(self) -> dict:
        return {"length_m": self.length_m, "graph_length_m": self.graph_length_m,
                "points": self.points, "spacing_m": self.spacing_m,
                "upper_bound_m": self.upper_bound_m, "edges_tested": self.edges_tested,
                "time_s": self.time_s, "backend": self.backend,
                "waypoints": np.round(self.waypoints, 4).tolist()}


def _in_ellipsoid(prisms: Prisms, s: np.ndarray, t: np.ndarray, bound: float) -> Prisms:
    """The prisms that may meet the ellipsoid |s - v| + |v - t| <= bound: a segment between
    two of its points stays in it (it is convex), so no other prism can block one. Every point
    of the ellipsoid lies within its semi-minor axis b of the focal segment s-t, so a prism
    whose footprint is farther than b from that segment seen from above, or whose altitudes lie
    more than b beyond both endpoints', is left out."""
    if not len(prisms):
        return prisms
    c = 0.5 * float(np.linalg.norm(t - s))
    a = 0.5 * bound
    b = math.sqrt(max(a * a - c * c, 0.0)) + 1.0
    line = shapely.LineString([s[:2], t[:2]]) if c > 0 else shapely.Point(s[:2])
    near = shapely.dwithin(prisms.polygons, line, b)
    near &= (prisms.top >= min(s[2], t[2]) - b) & (prisms.base <= max(s[2], t[2]) + b)
    if np.all(near):
        return prisms
    k = np.nonzero(near)[0]
    return Prisms.from_rings([prisms.ids[i] for i in k], [prisms.rings[i] for i in k],
                             prisms.base[k], prisms.top[k])


def _upper_bound(scenario: Scenario, kernels: str) -> float:
    """The shortest verified length among the planners that find a path."""
    from planner.config import PLANNERS

    best = math.inf
    for name in ("taut3d", "blovl3d", "vg2d"):
        if name not in PLANNERS:
            continue
        try:
            best = min(best, plan(scenario, PlannerConfig(planner=name, kernels=kernels)).length_m)
        except PlanningError:
            continue
    if not math.isfinite(best):
        raise PlanningError(f"reference: no planner found a path for {scenario.name!r} to bound "
                            f"the search; pass upper_bound_m")
    return best


def reference_path(scenario: Scenario, *, upper_bound_m: float | None = None,
                   spacing_m: float = 10.0, margin_m: float | None = None,
                   kernels: str = "auto") -> Reference:
    """The near-optimal reference path of ``scenario``.

    Parameters
    ----------
    scenario : the problem.
    upper_bound_m : the length of a verified path (e.g. blovl3d's): the search keeps only the
        points of the ellipsoid it bounds (plus a slack of a few spacings). None: the shortest of
        the planners' verified paths.
    spacing_m : the largest distance between neighbouring Steiner points along an edge, metres.
    margin_m : inflation beyond the clearance; None: the planners' (``PlannerConfig.margin_m``).
    kernels : the planner's kernels backend for ``planner.taut``.

    Raises
    ------
    PlanningError
        When no path exists within the bound (a bound shorter than every path), or the
        tautened path fails verification (a VerificationError).

    Examples
    --------
    >>> from planner import Obstacle
    >>> box = Obstacle(id=1, footprint=[[-20, -20], [20, -20], [20, 20], [-20, 20]], base=0,
    ...                top=50)
    >>> s = Scenario(start=[-100, 0, 20], target=[100, 0, 20], obstacles=[box], clearance=0,
    ...              max_alt=40)
    >>> r = reference_path(s, spacing_m=5.0)
    >>> round(r.length_m, 2), r.waypoints.shape  # round two corners of the square, inflated 1 cm
    (204.93, (4, 3))
    """
    t0 = time.perf_counter()
    if not (isinstance(spacing_m, (int, float)) and math.isfinite(spacing_m) and spacing_m > 0):
        raise ValueError(f"spacing_m: must be a finite number > 0, got {spacing_m!r}")
    margin = PlannerConfig().margin_m if margin_m is None else float(margin_m)
    s, t = scenario.start, scenario.target
    if upper_bound_m is None:
        upper_bound_m = _upper_bound(scenario, kernels)
    bound = float(upper_bound_m) + _ELLIPSOID_SLACK_SPACINGS * spacing_m
    prisms = _in_ellipsoid(inflate(scenario.obstacles, scenario.clearance + margin), s, t,
                           bound)
    free = segment_test(prisms, kernels=kernels, scenario=scenario)
    edges = prism_edges(prisms, min_alt=scenario.min_alt, max_alt=scenario.max_alt)
    e0, e1 = edges.e0, edges.e1
    if free(s[None], t[None])[0]:
        w = np.stack([s, t])
        graph_len, n_points, tested = path_length(w), 2, 1
    else:
        cand = steiner_points(edges, spacing_m)
        xyz = cand.xyz
        keep = np.linalg.norm(xyz - s, axis=1) + np.linalg.norm(xyz - t, axis=1) <= bound
        keep[keep] = ~_inside_any(prisms, xyz[keep])
        nan2 = np.full((2, 2), np.nan)
        points = Points(np.concatenate([np.stack([s, t]), xyz[keep]]),
                        np.concatenate([nan2, cand.prev[keep]]),
                        np.concatenate([nan2, cand.next[keep]]))
        pts = points.xyz
        path, tested = _astar(points, free, bound)
        if path is None:
            raise PlanningError(
                f"reference: no path within {bound:.1f} m among {len(pts)} points (spacing "
                f"{spacing_m:g} m) for {scenario.name!r}; is the upper bound "
                f"{float(upper_bound_m):.1f} m the length of a verified path?")
        w = pts[path]
        graph_len, n_points = path_length(w), len(pts)
        w = _pull_taut(prisms, w, scenario=scenario, kernels=kernels, free=free, e0=e0, e1=e1)
    w = np.array(w, dtype=float)
    w[0], w[-1] = s, t
    verify_path(scenario, w)
    return Reference(length_m=path_length(w), waypoints=w, graph_length_m=graph_len,
                     points=n_points, spacing_m=float(spacing_m),
                     upper_bound_m=float(upper_bound_m), edges_tested=int(tested),
                     time_s=time.perf_counter() - t0, backend=taut_backend())


def refinement(scenario: Scenario, *, upper_bound_m: float | None = None,
               spacing_m: float = 10.0, levels: int = 2, kernels: str = "auto") -> dict:
    """The reference at spacing s, s/2, ... (``levels`` of them): its lengths and how much the
    length changed from each spacing to the next and from the first to the last (relative to
    the last, the finest). A change near 0 shows the reference's own error is small."""
    if upper_bound_m is None:
        upper_bound_m = _upper_bound(scenario, kernels)
    refs = [reference_path(scenario, upper_bound_m=upper_bound_m, spacing_m=spacing_m / 2 ** k,
                           kernels=kernels) for k in range(levels)]
    lengths = [r.length_m for r in refs]
    finest = lengths[-1]
    return {"spacings_m": [r.spacing_m for r in refs], "lengths_m": lengths,
            "points": [r.points for r in refs], "time_s": [r.time_s for r in refs],
            "steps": [(lengths[k] - lengths[k + 1]) / lengths[k + 1]
                      for k in range(len(lengths) - 1)],
            "change": (lengths[0] - finest) / finest if finest > 0 else 0.0}
