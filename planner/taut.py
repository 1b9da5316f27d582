"""The 3D shortening pass: a path pulled taut around the obstacle edges it wraps.

A shortest path among prisms bends only on their edges: the vertical edges (a footprint vertex,
from base to top) and the rings of the top and bottom faces. Every bend of a BLOVL3D path lies on
such an edge (it is a vertex of a cross-section: where the plane cuts a vertical edge, or where
it cuts the footprint at the height of a top or a base). :func:`pull_taut` keeps each bend on its
edge and slides it there, all at once, to the shortest polyline through the same sequence of
edges: the length is a convex function of the positions along the edges, minimised by
:func:`planner._kernels.taut_solve`. Then it lets a bend that ended at a corner go round it (onto
the next edge at that corner: from a vertical edge over the top, say), and drops every bend the
path no longer needs (the straight segment between its neighbours is free). Every move is kept
only where the segments it changes stay out of every inflated prism
(:func:`segments_free`) and within the altitude bounds and the climb limits; a bend whose move
would enter an obstacle stays where it was. So the result is never longer than the path it
started from, and as free as it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._kernels import Kernels, kernel_array
from .result import path_length
from .scenario import Scenario
from .sections import Prisms

__all__ = ["FREE_EPS_M", "pull_taut", "segments_free", "segments_hit", "slopes_ok"]

#: The prisms are shrunk by this much for the free-space test (metres), so that a segment that
#: runs along a face or over a top, as taut paths do, is free despite rounding. It is far below
#: the margin by which the prisms are inflated beyond the clearance (PlannerConfig.margin_m).
FREE_EPS_M = 1e-6

#: Points closer than this to an edge lie on it (metres).
_ON_EDGE_M = 1e-5

#: The solver stops when no bend moves more than this in a sweep (metres), or after so many
#: sweeps.
_SOLVE_TOL_M = 1e-9
_SOLVE_SWEEPS = np.int64(20000)

#: Rounds of solve, go round corners, drop bends.
_ROUNDS = 12

#: The bends round a prism are tried this many at a time, the shortest first.
_WRAP_BATCH = 4

#: A solve whose segments would enter obstacles goes part of the way: half, a quarter, ... at
#: most so many halvings.
_PART_STEPS = 8

# the kinds of edge a bend may slide along
_FIXED, _VERTICAL, _TOP, _BOTTOM = 0, 1, 2, 3


def segments_hit(prisms: Prisms, a: np.ndarray, b: np.ndarray, *,
                 kernels: Kernels) -> np.ndarray:
    """Int (m,): a prism that the 3D segment a[i] -> b[i] passes through, or -1 where it stays
    out of every prism (touching a face, an edge or a top is out; see ``FREE_EPS_M``)."""
    a = kernel_array(np.asarray(a, dtype=float).reshape(-1, 3), float)
    b = kernel_array(np.asarray(b, dtype=float).reshape(-1, 3), float)
    if not len(prisms) or not len(a):
        return np.full(len(a), -1, dtype=np.int64)
    arr = prisms.arrays
    box = kernel_array(prisms.bounds, float)
    return kernels.prisms_blocked(arr.verts, arr.offsets, arr.base, arr.top, box, a, b,
                                  FREE_EPS_M)


def segments_free(prisms: Prisms, a: np.ndarray, b: np.ndarray, *,
                  kernels: Kernels) -> np.ndarray:
    """Bool (m,): whether the 3D segment a[i] -> b[i] stays out of every prism (touching a
    face, an edge or a top is out; see ``FREE_EPS_M``)."""
    return segments_hit(prisms, a, b, kernels=kernels) < 0


def slopes_ok(a: np.ndarray, b: np.ndarray, scenario: Scenario) -> np.ndarray:
    """Bool (m,): whether segment a[i] -> b[i] climbs no steeper than the scenario's
    ``max_climb_deg`` and descends no steeper than its ``max_descent_deg`` (no limit: True)."""
    climb, descent = scenario.max_climb_deg, scenario.max_descent_deg
    ok = np.ones(len(a), dtype=bool)
    if climb is None and descent is None:
        return ok
    dz = b[:, 2] - a[:, 2]
    h = np.hypot(b[:, 0] - a[:, 0], b[:, 1] - a[:, 1])
    angle = np.degrees(np.arctan2(np.abs(dz), h))
    # a little inside the limit, so that the verification's own rounding never fails it
    if climb is not None:
        ok &= ~((dz > 0) & (angle > climb - 1e-7))
    if descent is not None:
        ok &= ~((dz < 0) & (angle > descent - 1e-7))
    return ok


@dataclass
class _Edge:
    """The segment a bend slides along: ``a + t * d`` for t in [0, 1]; ``kind`` one of the
    kinds above, on prism ``k`` at footprint vertex ``j`` (the edge's start for a ring edge)."""

    kind: int
    k: int
    j: int
    a: np.ndarray
    d: np.ndarray


class _Edges:
    """The edges of the inflated prisms a bend may lie on, within the altitude bounds."""

    def __init__(self, prisms: Prisms, scenario: Scenario) -> None:
        self.prisms = prisms
        self.lo = float(scenario.min_alt)
        self.hi = math.inf if scenario.max_alt is None else float(scenario.max_alt)

    def ring(self, k: int) -> np.ndarray:
        return self.prisms.rings[k]

    def vertical(self, k: int, j: int) -> _Edge | None:
        lo = max(float(self.prisms.base[k]), self.lo)
        hi = min(float(self.prisms.top[k]), self.hi)
        if not hi > lo:
            return None
        v = self.ring(k)[j]
        return _Edge(_VERTICAL, k, j, np.array([v[0], v[1], lo]), np.array([0.0, 0.0, hi - lo]))

    def flat(self, kind: int, k: int, j: int) -> _Edge | None:
        z = float(self.prisms.top[k] if kind == _TOP else self.prisms.base[k])
        if not self.lo <= z <= self.hi:
            return None
        r = self.ring(k)
        v0, v1 = r[j], r[(j + 1) % len(r)]
        return _Edge(kind, k, j, np.array([v0[0], v0[1], z]),
                     np.array([v1[0] - v0[0], v1[1] - v0[1], 0.0]))

    def find(self, p: np.ndarray) -> _Edge | None:
        """An edge that the point lies on (a vertical edge before a ring edge), or None."""
        box = self.prisms.bounds
        tol = _ON_EDGE_M
        near = np.nonzero((box[:, 0] - tol <= p[0]) & (p[0] <= box[:, 2] + tol)
                          & (box[:, 1] - tol <= p[1]) & (p[1] <= box[:, 3] + tol)
                          & (self.prisms.base - tol <= p[2]) & (p[2] <= self.prisms.top + tol))[0]
        flat: _Edge | None = None
        for k in near:
            k = int(k)
            r = self.ring(k)
            dv = np.hypot(r[:, 0] - p[0], r[:, 1] - p[1])
            j = int(np.argmin(dv))
            if dv[j] <= tol:
                e = self.vertical(k, j)
                if e is not None:
                    return e
            for kind, z in ((_TOP, self.prisms.top[k]), (_BOTTOM, self.prisms.base[k])):
                if flat is None and abs(p[2] - z) <= tol:
                    nxt = np.roll(r, -1, axis=0)
                    d = nxt - r
                    l2 = np.einsum("ij,ij->i", d, d)
                    u = np.clip(np.einsum("ij,ij->i", p[:2] - r, d) / np.where(l2 > 0, l2, 1.0),
                                0.0, 1.0)
                    dist = np.hypot(*(r + u[:, None] * d - p[:2]).T)
                    i = int(np.argmin(dist))
                    if dist[i] <= tol:
                        flat = self.flat(kind, k, i)
        return flat

    def round_corner(self, e: _Edge, at_end: bool) -> list[tuple[_Edge, float]]:
        """The edges that meet ``e`` at its end (``at_end``) or start, each with the t of the
        corner on it: where a bend that reached that corner may go on."""
        n = len(self.ring(e.k))
        out: list[tuple[_Edge, float]] = []
        if e.kind == _VERTICAL:
            top_end = at_end and self.prisms.top[e.k] <= self.hi
            bottom_end = not at_end and self.prisms.base[e.k] >= self.lo
            for kind, ok in ((_TOP, top_end), (_BOTTOM, bottom_end)):
                if ok:
                    for j, t in (((e.j - 1) % n, 1.0), (e.j, 0.0)):
                        f = self.flat(kind, e.k, j)
                        if f is not None:
                            out.append((f, t))
        elif e.kind in (_TOP, _BOTTOM):
            v = (e.j + 1) % n if at_end else e.j
            vert = self.vertical(e.k, v)
            if vert is not None:
                out.append((vert, 1.0 if e.kind == _TOP else 0.0))
            other = self.flat(e.kind, e.k, v if at_end else (e.j - 1) % n)
            if other is not None:
                out.append((other, 0.0 if at_end else 1.0))
        return out


def _bends(p: np.ndarray, q: np.ndarray, a: np.ndarray, d: np.ndarray
           ) -> tuple[np.ndarray, np.ndarray]:
    """For each edge ``a[i] + t * d[i]``: the t where |p - x| + |x - q| is least, and that
    length (the one-bend case of taut_solve: the two half-planes through the edge unfolded)."""
    ln = np.linalg.norm(d, axis=1)
    u = d / ln[:, None]
    vp, vq = p - a, q - a
    sp = np.einsum("ij,ij->i", vp, u)
    sq = np.einsum("ij,ij->i", vq, u)
    rp = np.linalg.norm(vp - sp[:, None] * u, axis=1)
    rq = np.linalg.norm(vq - sq[:, None] * u, axis=1)
    r = rp + rq
    s = np.where(r > 0, sp + (sq - sp) * rp / np.where(r > 0, r, 1.0), 0.5 * (sp + sq))
    t = np.clip(s / ln, 0.0, 1.0)
    x = a + t[:, None] * d
    return t, np.linalg.norm(x - p, axis=1) + np.linalg.norm(q - x, axis=1)


def _one_bend(p: np.ndarray, q: np.ndarray, e: _Edge) -> tuple[float, float]:
    """The t on ``e`` where |p - x| + |x - q| is least, and that length."""
    t, length = _bends(p, q, e.a[None], e.d[None])
    return float(t[0]), float(length[0])


class _Taut:
    """The state of one shortening: the path, and for each vertex its edge and t."""

    def __init__(self, path: np.ndarray, prisms: Prisms, scenario: Scenario,
                 kernels: Kernels) -> None:
        self.prisms = prisms
        self.scenario = scenario
        self.kernels = kernels
        self.edges = _Edges(prisms, scenario)
        # the edges of each prism that a wrap round it may bend on (made once per prism)
        self._round: dict[int, tuple[list[_Edge], np.ndarray, np.ndarray]] = {}
        self.pts = np.array(path, dtype=float)
        self.edge: list[_Edge | None] = [None] + [self.edges.find(p) for p in self.pts[1:-1]] \
            + [None]
        self.t = np.zeros(len(self.pts))
        for i, e in enumerate(self.edge):
            if e is not None:
                ln2 = float(e.d @ e.d)
                self.t[i] = min(1.0, max(0.0, float((self.pts[i] - e.a) @ e.d) / ln2))
                # the bend exactly on its edge (it was within _ON_EDGE_M of it)
                self.pts[i] = e.a + self.t[i] * e.d

    def check(self, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per segment: whether it is free of the prisms, within the altitude bounds and the
        climb limits; and the prism it passes through (-1: none, or not checked)."""
        good = slopes_ok(a, b, self.scenario)
        z = np.concatenate([a[:, 2], b[:, 2]])
        lo = self.scenario.min_alt - 1e-9
        hi = math.inf if self.scenario.max_alt is None else self.scenario.max_alt + 1e-9
        inside = (z >= lo) & (z <= hi)
        good &= inside[:len(a)] & inside[len(a):]
        hit = np.full(len(a), -1, dtype=np.int64)
        todo = np.nonzero(good)[0]
        if len(todo):
            hit[todo] = segments_hit(self.prisms, a[todo], b[todo], kernels=self.kernels)
            good[todo] = hit[todo] < 0
        return good, hit

    def ok(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Bool per segment: free of the prisms, within the altitude bounds, the climb limits."""
        return self.check(a, b)[0]

    def wrap(self, p: np.ndarray, q: np.ndarray, k: int) -> tuple[_Edge, float] | None:
        """The shortest bend on an edge of prism ``k`` (vertical, top or bottom) that takes
        the segment p -> q round it with both new segments fine; None where there is none."""
        if k not in self._round:
            edges = [e for j in range(len(self.edges.ring(k)))
                     for e in (self.edges.vertical(k, j), self.edges.flat(_TOP, k, j),
                               self.edges.flat(_BOTTOM, k, j)) if e is not None]
            self._round[k] = (edges, np.array([e.a for e in edges]).reshape(-1, 3),
                              np.array([e.d for e in edges]).reshape(-1, 3))
        edges, ea, ed = self._round[k]
        if not edges:
            return None
        t, length = _bends(p, q, ea, ed)
        order = np.argsort(length)
        # the shortest bends first, a few at a time (then four times as many each time): the
        # first fine one is taken, and it is mostly among the first
        lo, size = 0, _WRAP_BATCH
        while lo < len(order):
            part = order[lo:lo + size]
            lo, size = lo + size, size * 4
            x = ea[part] + t[part, None] * ed[part]
            a = np.concatenate([np.repeat(p[None], len(x), axis=0), x])
            b = np.concatenate([x, np.repeat(q[None], len(x), axis=0)])
            good = self.ok(a, b)
            fine = np.nonzero(good[:len(x)] & good[len(x):])[0]
            if len(fine):
                i = int(part[fine[0]])
                return edges[i], float(t[i])
        return None

    def solve(self) -> bool:
        """Slide the bends to the shortest polyline through their edges, keeping the old place
        of every bend next to a segment that would not be free. Whether anything moved."""
        n = len(self.pts)
        if n <= 2:
            return False
        movable = np.array([e is not None for e in self.edge])
        a = np.zeros((n, 3))
        d = np.zeros((n, 3))
        for i, e in enumerate(self.edge):
            if e is not None:
                a[i], d[i] = e.a, e.d
        old_pts, old_t = self.pts.copy(), self.t.copy()
        for _ in range(n):
            pts = old_pts.copy()
            t = old_t.copy()
            self.kernels.taut_solve(pts, a, d, t, movable, _SOLVE_TOL_M, _SOLVE_SWEEPS)
            bad, wraps, complete = self._wraps(pts)
            if complete:
                if self._try(pts, t, wraps):
                    return True
                # the detours cost more than the sliding saved: keep the old path, and stop
                # the bends next to those segments instead
                stuck = bad
            else:
                # part of the way: the length is convex in the t's, so every point between
                # the old t's and the solved ones is shorter than the old; the farthest one
                # whose segments are fine (or each bend round the one prism it enters there)
                if self._part_way(old_t, t, a, d, movable):
                    return True
                stuck = np.array([i for i in bad if wraps.get(int(i)) is None], dtype=int)
            # freeze the bends at both ends of every segment that is not fine, and solve again
            before = int(movable.sum())
            movable[stuck] = False
            movable[stuck + 1] = False
            movable[0] = movable[-1] = False
            if int(movable.sum()) == before:
                break
        return False

    def _wraps(self, pts: np.ndarray
               ) -> tuple[np.ndarray, dict[int, tuple[_Edge, float] | None], bool]:
        """The segments of ``pts`` that are not fine; for each that passes through a prism,
        the bend round an edge of it that makes it fine (None where there is none); and
        whether every bad segment has one."""
        good, hit = self.check(pts[:-1], pts[1:])
        bad = np.nonzero(~good)[0]
        wraps = {int(i): self.wrap(pts[i], pts[i + 1], int(hit[i])) for i in bad
                 if hit[i] >= 0}
        return bad, wraps, all(wraps.get(int(i)) is not None for i in bad)

    def _try(self, pts: np.ndarray, t: np.ndarray,
             wraps: dict[int, tuple[_Edge, float] | None]) -> bool:
        """Take the path ``pts`` (with the wraps) where it is shorter than the current one;
        whether it was taken."""
        before_len = path_length(self.pts)
        old = (self.pts, self.t, self.edge)
        self._take(pts, t, wraps)
        if path_length(self.pts) < before_len - 1e-9:
            return True
        self.pts, self.t, self.edge = old
        return False

    def _part_way(self, old_t: np.ndarray, new_t: np.ndarray, a: np.ndarray, d: np.ndarray,
                  movable: np.ndarray) -> bool:
        """Move the movable bends from ``old_t`` towards ``new_t`` as far as the segments stay
        fine, halving the step up to ``_PART_STEPS`` times; where a step makes each bad
        segment enter one prism that a bend round it avoids, take those bends if the path is
        shorter with them (else halve on). Whether the path moved."""
        step = 1.0
        for _ in range(_PART_STEPS):
            step *= 0.5
            t = old_t + step * (new_t - old_t)
            pts = self.pts.copy()
            pts[movable] = a[movable] + t[movable, None] * d[movable]
            _, wraps, complete = self._wraps(pts)
            # (where the detours cost more than the step saves, a shorter step may need none)
            if complete and self._try(pts, t, wraps):
                return True
        return False

    def _take(self, pts: np.ndarray, t: np.ndarray,
              wraps: dict[int, tuple[_Edge, float] | None]) -> None:
        """The solved path, with a new bend after vertex i for each wrap of segment i."""
        new_pts, new_t, new_edge = [], [], []
        for i in range(len(pts)):
            new_pts.append(pts[i])
            new_t.append(t[i])
            new_edge.append(self.edge[i])
            w = wraps.get(i)
            if w is not None:
                e, te = w
                new_pts.append(e.a + te * e.d)
                new_t.append(te)
                new_edge.append(e)
        self.pts = np.array(new_pts)
        self.t = np.array(new_t)
        self.edge = new_edge

    def go_round(self) -> bool:
        """Let each bend that reached the end of its edge go on along an edge at that corner,
        where that shortens the path. Whether any did."""
        changed = False
        for i in range(1, len(self.pts) - 1):
            e = self.edge[i]
            if e is None or 1e-12 < self.t[i] < 1.0 - 1e-12:
                continue
            p, q = self.pts[i - 1], self.pts[i + 1]
            here = float(np.linalg.norm(self.pts[i] - p) + np.linalg.norm(q - self.pts[i]))
            best = None
            for f, _t_corner in self.edges.round_corner(e, at_end=self.t[i] >= 0.5):
                t, length = _one_bend(p, q, f)
                if length < here - 1e-9 and (best is None or length < best[2]):
                    best = (f, t, length)
            if best is None:
                continue
            f, t, _ = best
            x = f.a + t * f.d
            if np.all(self.ok(np.stack([p, x]), np.stack([x, q]))):
                self.edge[i], self.t[i], self.pts[i] = f, t, x
                changed = True
        return changed

    def drop(self) -> bool:
        """Drop the bends the path does not need: where the straight segment between the two
        neighbours is free (no two neighbours at once). Whether any was dropped."""
        dropped = False
        while len(self.pts) > 2:
            i = np.arange(1, len(self.pts) - 1)
            good = self.ok(self.pts[i - 1], self.pts[i + 1])
            take: list[int] = []
            for j in i[good]:
                if not take or j > take[-1] + 1:
                    take.append(int(j))
            if not take:
                break
            keep = np.ones(len(self.pts), dtype=bool)
            keep[take] = False
            self.pts = self.pts[keep]
            self.t = self.t[keep]
            self.edge = [e for e, k in zip(self.edge, keep) if k]
            dropped = True
        return dropped


def pull_taut(prisms: Prisms, path: np.ndarray, *, scenario: Scenario,
              kernels: Kernels) -> np.ndarray:
    """The path shortened by sliding its bends along the edges of the (inflated) prisms they
    lie on, going round corners and dropping bends it no longer needs (see the module
    docstring). The first and last points stay; a bend on no edge stays where it is (it may
    still be dropped). Every segment of the result is free of the prisms, within the altitude
    bounds and the climb limits where the input's were; it is never longer than the input."""
    state = _Taut(np.asarray(path, dtype=float), prisms, scenario, kernels)
    state.drop()
    for _ in range(_ROUNDS):
        moved = state.solve()
        rounded = state.go_round()
        dropped = state.drop()
        if not (moved or rounded or dropped):
            break
    return state.pts
