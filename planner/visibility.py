"""2D shortest paths among polygons: the visibility graph, the paper's Core (Algorithm 1) and
BLOVL (Algorithm 2).

Obstacles in a plane are disjoint "blobs": polygons made by merging the cross-sections that touch
or overlap (holes filled). Their vertices are stored as counter-clockwise rings (:class:`RingSet`).

Visibility is tested for many segments at once. A segment is blocked by a polygon when it enters
its interior, which happens in one of three ways, all tested in numpy with a distance tolerance:
it crosses an edge properly; it passes through a vertex into the interior angle there; or it
leaves one of its own endpoint vertices into that vertex's interior angle (a diagonal). Running
along an edge or touching a vertex is allowed.

Shortest paths only bend at convex obstacle vertices, and each of their edges is tangent to the
obstacle at both ends (the reduced visibility graph); other pairs are never tested.

Core's O_BL ("the obstacles that lie on the base line and their extensions") is read with a
switchable rule (``extension``): ``"touching"`` (default) adds, transitively, the obstacles that
touch or overlap an obstacle the base line crosses — a merged blob is exactly such a group;
``"none"`` keeps only the crossed cross-sections.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import shapely
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components, dijkstra, floyd_warshall

from . import _kernels
from .errors import NoPathError, PlanningLimitError

__all__ = ["PlaneWorld", "RingSet", "segments_blocked", "shortest_path"]

#: Points closer than this (metres) to a line count as on it.
TOL_M = 1e-7
#: Sine tolerance of the angle tests at vertices.
TOL_SIN = 1e-10
#: Use the compiled kernels of planner._kernels where numba is there (tests switch it off to
#: compare with the numpy code).
USE_JIT = True
#: Above this many (segment x edge) pairs, candidate pairs come from an STRtree.
_DENSE_LIMIT = 400_000


def _pt(p: np.ndarray) -> str:
    """A point for a message: (12.35, -4.00)."""
    return "(" + ", ".join(f"{float(c):.2f}" for c in p) + ")"


def _ring_bounds(ring_idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """First and one-past-last vertex of each run of equal ring numbers."""
    n = len(ring_idx)
    if n == 0:
        z = np.zeros(0, dtype=np.int64)
        return z, z
    cut = np.flatnonzero(ring_idx[1:] != ring_idx[:-1]) + 1
    starts = np.concatenate(([0], cut))
    ends = np.concatenate((cut, [n]))
    return starts, ends


def ring_topology(ring_idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Next and previous vertex on the same ring, for vertices grouped by ring (ring_idx sorted)."""
    n = len(ring_idx)
    starts, ends = _ring_bounds(ring_idx)
    nxt = np.arange(1, n + 1)
    prv = np.arange(-1, n - 1)
    nxt[ends - 1] = starts
    prv[starts] = ends - 1
    return nxt, prv


def ring_areas(coords: np.ndarray, ring_idx: np.ndarray, nxt: np.ndarray, n_rings: int
               ) -> np.ndarray:
    """Signed area of each ring (positive counter-clockwise)."""
    c = coords
    cr = c[:, 0] * c[nxt, 1] - c[nxt, 0] * c[:, 1]
    return 0.5 * np.bincount(ring_idx, weights=cr, minlength=n_rings)


@dataclass(frozen=True, kw_only=True, eq=False)
class RingSet:
    """Counter-clockwise rings of polygons, vertex-indexed.

    ``verts`` (n, 2); ``nxt``/``prv`` the neighbouring vertex on the same ring; ``owner`` the
    polygon of each vertex (0..n_rings-1, vertices grouped by owner); ``convex`` whether the
    obstacle is convex there (a candidate bend). Edge k runs from vertex k to ``nxt[k]``: ``eo`` is
    its unit direction, ``elen`` its length; ``ei`` is the unit direction from vertex k to
    ``prv[k]``. ``polygons`` (shapely) are made on first use.
    """

    verts: np.ndarray
    nxt: np.ndarray
    prv: np.ndarray
    owner: np.ndarray
    n_rings: int
    convex: np.ndarray
    eo: np.ndarray
    ei: np.ndarray
    elen: np.ndarray
    ebox: np.ndarray
    pbox: np.ndarray
    _cache: dict = field(default_factory=dict, repr=False)

    @classmethod
    def from_coords(cls, coords: np.ndarray, ring_idx: np.ndarray, *, n_rings: int | None = None,
                    polygons: np.ndarray | None = None) -> RingSet:
        """Rings from vertices grouped by ring (not closed, any orientation). Repeated
        consecutive vertices are dropped; clockwise rings are reversed."""
        coords = np.asarray(coords, dtype=float).reshape(-1, 2)
        ring_idx = np.asarray(ring_idx, dtype=np.int64)
        if n_rings is None:
            n_rings = int(ring_idx.max()) + 1 if len(ring_idx) else 0
        if _kernels.AVAILABLE and USE_JIT and len(coords):
            verts, owner, nxt, prv, eo, ei, elen, ebox, pbox, convex = _kernels.ring_arrays(
                np.require(coords, requirements=("C", "W")), ring_idx, n_rings)
            rs = cls(verts=verts, nxt=nxt, prv=prv, owner=owner, n_rings=n_rings, convex=convex,
                     eo=eo, ei=ei, elen=elen, ebox=ebox, pbox=pbox)
            if polygons is not None:
                rs._cache["polygons"] = polygons
            return rs
        if len(coords):
            same = np.concatenate(([False], (coords[1:, 0] == coords[:-1, 0])
                                   & (coords[1:, 1] == coords[:-1, 1])
                                   & (ring_idx[1:] == ring_idx[:-1])))
            if np.any(same):
                coords, ring_idx = coords[~same], ring_idx[~same]
            nxt, _ = ring_topology(ring_idx)
            # a ring whose last vertex repeats its first
            closing = np.all(coords == coords[nxt], axis=1) & (nxt != np.arange(len(coords)))
            if np.any(closing):
                coords, ring_idx = coords[~closing], ring_idx[~closing]
                nxt, _ = ring_topology(ring_idx)
            area = ring_areas(coords, ring_idx, nxt, n_rings)
            cw = area < 0
            if np.any(cw[ring_idx]):
                # reverse the clockwise rings in place: within each ring, index start+end-i
                starts, ends = _ring_bounds(ring_idx)
                lo = np.repeat(starts, ends - starts)
                hi = np.repeat(ends - 1, ends - starts)
                i = np.arange(len(ring_idx))
                perm = np.where(cw[ring_idx], lo + hi - i, i)
                coords = coords[perm]
        nxt, prv = ring_topology(ring_idx)
        n = len(coords)
        if n:
            eo = coords[nxt] - coords
            elen = np.hypot(eo[:, 0], eo[:, 1])
            eo = eo / elen[:, None]
            ei = coords[prv] - coords
            ei = ei / np.hypot(ei[:, 0], ei[:, 1])[:, None]
            e1 = coords[nxt]
            ebox = np.column_stack([np.minimum(coords[:, 0], e1[:, 0]) - TOL_M,
                                    np.minimum(coords[:, 1], e1[:, 1]) - TOL_M,
                                    np.maximum(coords[:, 0], e1[:, 0]) + TOL_M,
                                    np.maximum(coords[:, 1], e1[:, 1]) + TOL_M])
            starts, _ = _ring_bounds(ring_idx)
            pbox = np.zeros((n_rings, 4))
            present = ring_idx[starts]
            pbox[present, 0] = np.minimum.reduceat(coords[:, 0], starts)
            pbox[present, 1] = np.minimum.reduceat(coords[:, 1], starts)
            pbox[present, 2] = np.maximum.reduceat(coords[:, 0], starts)
            pbox[present, 3] = np.maximum.reduceat(coords[:, 1], starts)
        else:
            eo = ei = np.zeros((0, 2))
            elen = np.zeros(0)
            ebox = np.zeros((0, 4))
            pbox = np.zeros((n_rings, 4))
        rs = cls(verts=coords, nxt=nxt, prv=prv, owner=ring_idx, n_rings=n_rings,
                 convex=_cross(eo, ei) > TOL_SIN, eo=eo, ei=ei, elen=elen, ebox=ebox, pbox=pbox)
        if polygons is not None:
            rs._cache["polygons"] = polygons
        return rs

    @classmethod
    def from_polygons(cls, polygons: Sequence) -> RingSet:
        """Rings of the exteriors of shapely polygons (holes are ignored)."""
        polys = np.asarray(polygons, dtype=object)
        if len(polys) == 0:
            return cls.from_coords(np.zeros((0, 2)), np.zeros(0, dtype=np.int64), n_rings=0)
        coords, ring_idx = shapely.get_coordinates(shapely.get_exterior_ring(polys),
                                                   return_index=True)
        return cls.from_coords(coords, ring_idx, n_rings=len(polys))

    @property
    def polygons(self) -> np.ndarray:
        """Shapely polygons of the rings (counter-clockwise, no holes)."""
        polys = self._cache.get("polygons")
        if polys is None:
            if self.n_rings == 0:
                polys = np.zeros(0, dtype=object)
            else:
                polys = shapely.polygons(shapely.linearrings(self.verts, indices=self.owner))
            self._cache["polygons"] = polys
        return polys

    def subset(self, rings: np.ndarray) -> RingSet:
        """The rings listed (renumbered 0..len-1 in the order given, which must be increasing)."""
        rings = np.asarray(rings, dtype=np.int64)
        if _kernels.AVAILABLE and USE_JIT:
            args = _kernels.subset_rings(*self.kernel_args(), rings)
            verts, nxt, prv, owner, eo, ei, elen, convex, ebox, _, _, pbox = args
            out = RingSet(verts=verts, nxt=nxt, prv=prv, owner=owner, n_rings=len(rings),
                          convex=convex, eo=eo, ei=ei, elen=elen, ebox=ebox, pbox=pbox)
            out._cache["kernel"] = args
        else:
            mask = np.zeros(self.n_rings, dtype=bool)
            mask[rings] = True
            keep = mask[self.owner]
            newpos = np.cumsum(keep) - 1
            renum = np.full(self.n_rings, -1, dtype=np.int64)
            renum[rings] = np.arange(len(rings))
            out = RingSet(verts=self.verts[keep], nxt=newpos[self.nxt[keep]],
                          prv=newpos[self.prv[keep]], owner=renum[self.owner[keep]],
                          n_rings=len(rings), convex=self.convex[keep], eo=self.eo[keep],
                          ei=self.ei[keep], elen=self.elen[keep], ebox=self.ebox[keep],
                          pbox=self.pbox[rings])
        if "polygons" in self._cache:
            out._cache["polygons"] = self._cache["polygons"][rings]
        return out

    @staticmethod
    def concat(parts: Sequence[RingSet]) -> RingSet:
        parts = [p for p in parts if p.n_rings]
        if not parts:
            return RingSet.from_coords(np.zeros((0, 2)), np.zeros(0, dtype=np.int64), n_rings=0)
        if len(parts) == 1:
            return parts[0]
        voff = np.cumsum([0] + [len(p.verts) for p in parts])
        roff = np.cumsum([0] + [p.n_rings for p in parts])
        out = RingSet(
            verts=np.concatenate([p.verts for p in parts]),
            nxt=np.concatenate([p.nxt + o for p, o in zip(parts, voff)]),
            prv=np.concatenate([p.prv + o for p, o in zip(parts, voff)]),
            owner=np.concatenate([p.owner + o for p, o in zip(parts, roff)]),
            n_rings=int(roff[-1]),
            convex=np.concatenate([p.convex for p in parts]),
            eo=np.concatenate([p.eo for p in parts]), ei=np.concatenate([p.ei for p in parts]),
            elen=np.concatenate([p.elen for p in parts]),
            ebox=np.concatenate([p.ebox for p in parts]),
            pbox=np.concatenate([p.pbox for p in parts]))
        if all("polygons" in p._cache for p in parts):
            out._cache["polygons"] = np.concatenate([p._cache["polygons"] for p in parts])
        return out

    def __len__(self) -> int:
        return len(self.verts)

    def kernel_args(self) -> tuple:
        """The arrays the compiled kernels take, in their order (made once)."""
        args = self._cache.get("kernel")
        if args is None:
            r = np.arange(self.n_rings)
            rstart = np.searchsorted(self.owner, r, side="left").astype(np.int64)
            rend = np.searchsorted(self.owner, r, side="right").astype(np.int64)
            c = np.ascontiguousarray
            args = (c(self.verts, dtype=float), c(self.nxt, dtype=np.int64),
                    c(self.prv, dtype=np.int64), c(self.owner, dtype=np.int64), c(self.eo, dtype=float),
                    c(self.ei, dtype=float), c(self.elen, dtype=float),
                    c(self.convex, dtype=bool), c(self.ebox, dtype=float), rstart, rend,
                    c(self.pbox, dtype=float))
            self._cache["kernel"] = args
        return args

    def edge_tree(self) -> shapely.STRtree:
        tree = self._cache.get("tree")
        if tree is None:
            lines = shapely.linestrings(np.stack([self.verts, self.verts[self.nxt]], axis=1))
            tree = shapely.STRtree(lines)
            self._cache["tree"] = tree
        return tree


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _enters(rs: RingSet, v: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Whether the segment ``d`` from vertex ``v`` points strictly into its obstacle's interior.

    Strictly: by more than TOL_SIN in angle and with its far end more than TOL_M from the lines
    of both edges at v, so that a segment that runs along an edge to within TOL_M (the distance
    tolerance of the whole test) does not enter."""
    ln = np.hypot(d[:, 0], d[:, 1])
    ln = np.where(ln == 0.0, np.inf, ln)  # a zero-length segment enters nothing
    thr = np.maximum(TOL_SIN, TOL_M / ln)
    eo = rs.eo[v]
    ei = rs.ei[v]
    s1 = _cross(eo, d) / ln  # sine of the angle from eo to d
    s2 = _cross(d, ei) / ln  # sine of the angle from d to ei
    inside_convex = (s1 > thr) & (s2 > thr)
    # at a reflex vertex the exterior is the cone from ei to eo (less than 180 degrees)
    inside_reflex = (s2 > thr) | (s1 > thr)
    return np.where(rs.convex[v], inside_convex, inside_reflex)


def _candidate_pairs(rs: RingSet, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(segment, edge) pairs whose bounding boxes overlap."""
    m, n = len(a), len(rs)
    if m == 0 or n == 0:
        z = np.zeros(0, dtype=np.int64)
        return z, z
    if m * n > _DENSE_LIMIT:
        lines = shapely.linestrings(np.stack([a, b], axis=1))
        seg, edge = rs.edge_tree().query(lines)
        return seg.astype(np.int64), edge.astype(np.int64)
    eb = rs.ebox
    ov = (np.minimum(a[:, 0], b[:, 0])[:, None] <= eb[:, 2])
    ov &= (np.maximum(a[:, 0], b[:, 0])[:, None] >= eb[:, 0])
    ov &= (np.minimum(a[:, 1], b[:, 1])[:, None] <= eb[:, 3])
    ov &= (np.maximum(a[:, 1], b[:, 1])[:, None] >= eb[:, 1])
    seg, edge = np.nonzero(ov)
    return seg, edge


#: Segments per chunk, so that the (segment, edge) candidate arrays stay small (memory).
_CHUNK_PAIRS = 400_000


def _blocking(rs: RingSet, a: np.ndarray, b: np.ndarray, ia: np.ndarray | None,
              ib: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """The (segment, vertex) pairs by which segments a->b enter an obstacle."""
    a = np.asarray(a, dtype=float).reshape(-1, 2)
    b = np.asarray(b, dtype=float).reshape(-1, 2)
    m = len(a)
    step = max(1, _CHUNK_PAIRS // max(1, min(len(rs), 400)))
    if m <= step:
        return _blocking_chunk(rs, a, b, ia, ib)
    out_s, out_v = [], []
    for lo in range(0, m, step):
        sl = slice(lo, lo + step)
        s_, v_ = _blocking_chunk(rs, a[sl], b[sl], None if ia is None else ia[sl],
                                 None if ib is None else ib[sl])
        out_s.append(s_ + lo)
        out_v.append(v_)
    return np.concatenate(out_s), np.concatenate(out_v)


def _blocking_chunk(rs: RingSet, a: np.ndarray, b: np.ndarray, ia: np.ndarray | None,
                    ib: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    a = np.asarray(a, dtype=float).reshape(-1, 2)
    b = np.asarray(b, dtype=float).reshape(-1, 2)
    seg, edge = _candidate_pairs(rs, a, b)
    out_s = []
    out_v = []
    dall = b - a
    lall = np.hypot(dall[:, 0], dall[:, 1])
    lall = np.where(lall == 0.0, 1.0, lall)
    if len(seg):
        d = dall[seg]
        ld = lall[seg]
        r0 = rs.verts[edge] - a[seg]  # from the segment's start to the edge's start
        eu = rs.eo[edge]
        dxe = d[:, 0] * eu[:, 1] - d[:, 1] * eu[:, 0]
        # signed distances of the edge's ends from the segment's line
        o1 = (d[:, 0] * r0[:, 1] - d[:, 1] * r0[:, 0]) / ld
        o2 = o1 + dxe * rs.elen[edge] / ld
        # only edges with ends on both sides, or a start on the line, can block: keep those
        keep = np.nonzero((o1 * o2 < 0.0) | (np.abs(o1) <= TOL_M))[0]
        seg, edge = seg[keep], edge[keep]
        d, ld, r0, eu, dxe, o1, o2 = d[keep], ld[keep], r0[keep], eu[keep], dxe[keep], \
            o1[keep], o2[keep]
        o3 = eu[:, 1] * r0[:, 0] - eu[:, 0] * r0[:, 1]  # the segment's ends from the edge's line
        o4 = o3 - dxe
        hit = (((o1 > TOL_M) & (o2 < -TOL_M)) | ((o1 < -TOL_M) & (o2 > TOL_M))) & \
              (((o3 > TOL_M) & (o4 < -TOL_M)) | ((o3 < -TOL_M) & (o4 > TOL_M)))
        t = (r0[:, 0] * d[:, 0] + r0[:, 1] * d[:, 1]) / (ld * ld)
        tol_t = TOL_M / ld
        on = np.nonzero((np.abs(o1) <= TOL_M) & (t > tol_t) & (t < 1.0 - tol_t) & ~hit)[0]
        if len(on):
            dd = d[on]
            ent = _enters(rs, edge[on], dd) | _enters(rs, edge[on], -dd)
            hit[on[ent]] = True
        out_s.append(seg[hit])
        out_v.append(edge[hit])
    # a segment between two points that are not vertices can lie wholly inside a polygon
    free_ends = np.ones(len(a), dtype=bool)
    for ends in (ia, ib):
        if ends is not None:
            free_ends &= np.asarray(ends) < 0
    k = np.nonzero(free_ends)[0]
    if len(k) and rs.n_rings:
        mid = 0.5 * (a[k] + b[k])
        pb = rs.pbox
        near = (mid[:, None, 0] > pb[:, 0]) & (mid[:, None, 0] < pb[:, 2]) & \
            (mid[:, None, 1] > pb[:, 1]) & (mid[:, None, 1] < pb[:, 3])
        si, pi = np.nonzero(near)
        if len(si):
            inside = shapely.contains_xy(rs.polygons[pi], mid[si, 0], mid[si, 1])
            si, pi = si[inside], pi[inside]
            if len(si):
                deep = shapely.distance(shapely.get_exterior_ring(rs.polygons[pi]),
                                        shapely.points(mid[si])) > TOL_M
                si, pi = si[deep], pi[deep]
                if len(si):
                    first_vertex = np.searchsorted(rs.owner, pi)
                    out_s.append(k[si])
                    out_v.append(first_vertex)
    for ends, sign in ((ia, 1.0), (ib, -1.0)):
        if ends is None:
            continue
        ends = np.asarray(ends, dtype=np.int64)
        k = np.nonzero(ends >= 0)[0]
        if len(k):
            ent = _enters(rs, ends[k], sign * dall[k])
            out_s.append(k[ent])
            out_v.append(ends[k][ent])
    if not out_s:
        z = np.zeros(0, dtype=np.int64)
        return z, z
    return np.concatenate(out_s), np.concatenate(out_v)


def segments_blocked(rs: RingSet, a: np.ndarray, b: np.ndarray, ia: np.ndarray | None = None,
                     ib: np.ndarray | None = None) -> np.ndarray:
    """Bool (m,): whether each segment a[i] -> b[i] enters an obstacle of ``rs``.

    ``ia``/``ib`` give, where an endpoint is a vertex of ``rs``, its index (else -1), so that a
    segment leaving a vertex into its own obstacle (a diagonal) is caught.
    """
    a = np.asarray(a, dtype=float).reshape(-1, 2)
    b = np.asarray(b, dtype=float).reshape(-1, 2)
    if _kernels.AVAILABLE and USE_JIT:
        m = len(a)
        if m == 0 or len(rs) == 0:
            return np.zeros(m, dtype=bool)
        neg = np.full(m, -1, dtype=np.int64)
        ia = neg if ia is None else np.ascontiguousarray(ia, dtype=np.int64)
        ib = neg if ib is None else np.ascontiguousarray(ib, dtype=np.int64)
        # every edge, bounding boxes first (the compiled search never tests many segments at
        # once, so no spatial index pays for itself)
        return _kernels.blocked(*rs.kernel_args(), np.ascontiguousarray(a),
                                np.ascontiguousarray(b), ia, ib)
    s, _ = _blocking(rs, a, b, ia, ib)
    out = np.zeros(len(a), dtype=bool)
    out[s] = True
    return out


def _tangent_at(rs: RingSet, v: np.ndarray, other: np.ndarray) -> np.ndarray:
    """Whether the line from vertex v to points ``other`` keeps both ring neighbours of v on one
    side: only such edges can be on a shortest path."""
    c = rs.verts[v]
    d = other - c
    ld = np.linalg.norm(d, axis=1)
    ld = np.where(ld == 0.0, 1.0, ld)
    o1 = _cross(d, rs.verts[rs.prv[v]] - c) / ld
    o2 = _cross(d, rs.verts[rs.nxt[v]] - c) / ld
    return ~(((o1 > TOL_M) & (o2 < -TOL_M)) | ((o1 < -TOL_M) & (o2 > TOL_M)))


#: The numpy code: graphs with at most this many nodes get all-pairs shortest paths when
#: built, so that each query is one numpy minimum; larger ones run Dijkstra per query. (The
#: compiled kernels search every graph with A*, finding its edges on the way.)
_ALL_PAIRS_MAX_NODES = 120
#: Node pairs tested at once when a graph is built whole (memory).
_GRAPH_PAIRS_PER_BLOCK = 500_000


@dataclass(frozen=True, kw_only=True, eq=False)
class _Graph:
    """The reduced visibility graph among one set of obstacles, without start and target."""

    rings: RingSet
    nodes: np.ndarray  # vertex indices of rings that are nodes
    matrix: csr_matrix | None  # the edges, when there are no all-pairs distances
    dist: np.ndarray | None  # all-pairs distances (k, k), or None
    pred: np.ndarray | None
    lazy: bool = False  # no edges yet: the compiled search finds them (planner._kernels)


def _build_graph(rs: RingSet, node_mask: np.ndarray) -> _Graph:
    nodes = np.nonzero(node_mask)[0]
    k = len(nodes)
    if _kernels.AVAILABLE and USE_JIT:
        # the compiled A* finds the edges it needs while it searches (see _graph_path)
        return _Graph(rings=rs, nodes=nodes, matrix=None, dist=None, pred=None, lazy=True)
    if k >= 2:
        # node pairs (i < j) in blocks of rows, so that memory stays bounded on a large graph
        rows = max(1, _GRAPH_PAIRS_PER_BLOCK // k)
        ii, jj = [], []
        for lo in range(0, k - 1, rows):
            hi = min(k - 1, lo + rows)
            i, j = np.nonzero(np.arange(k)[None, :] > np.arange(lo, hi)[:, None])
            i += lo
            vi, vj = nodes[i], nodes[j]
            pi, pj = rs.verts[vi], rs.verts[vj]
            ok = _tangent_at(rs, vi, pj) & _tangent_at(rs, vj, pi)
            i, j, vi, vj = i[ok], j[ok], vi[ok], vj[ok]
            free = ~segments_blocked(rs, rs.verts[vi], rs.verts[vj], vi, vj)
            ii.append(i[free])
            jj.append(j[free])
        i, j = np.concatenate(ii), np.concatenate(jj)
        w = np.linalg.norm(rs.verts[nodes[i]] - rs.verts[nodes[j]], axis=1)
    else:
        i = j = np.zeros(0, dtype=np.int64)
        w = np.zeros(0)
    dist = pred = mat = None
    if 0 < k <= _ALL_PAIRS_MAX_NODES:
        dense = np.zeros((k, k))
        dense[i, j] = w + 1e-12  # zeros mean "no edge" to csgraph
        dist, pred = floyd_warshall(dense, directed=False, return_predecessors=True)
    else:
        mat = csr_matrix((w + 1e-12, (i, j)), shape=(k, k))
    return _Graph(rings=rs, nodes=nodes, matrix=mat, dist=dist, pred=pred)


#: Visibility tests of the compiled A* between two looks at the clock (see _lazy_search).
_TESTS_PER_TICK = np.int64(256)


def _lazy_search(g: _Graph, s: np.ndarray, t: np.ndarray, tick: Callable[[], None] | None
                 ) -> np.ndarray:
    """The compiled A* on a lazy graph; with ``tick``, in pieces of ``_TESTS_PER_TICK``
    visibility tests with a call of it between them (the planner's clock, which may raise to
    stop the search)."""
    args = g.rings.kernel_args()
    nodes = g.nodes.astype(np.int64)
    sx, sy, tx, ty = float(s[0]), float(s[1]), float(t[0]), float(t[1])
    if tick is None:
        return _kernels.shortest_path(*args, nodes, sx, sy, tx, ty)
    k = len(nodes)
    state = (np.empty(k + 1), np.empty(k + 1), np.empty(k + 1, dtype=np.int64),
             np.empty(k + 1, dtype=np.bool_), np.empty(k + 1), np.empty(k, dtype=np.int8),
             np.empty(2, dtype=np.int64))
    if _kernels.astar_start(*args, nodes, sx, sy, tx, ty, *state) == -2:
        return np.full(1, -2, dtype=np.int64)
    while True:
        tick()
        chain = _kernels.astar_steps(*args, nodes, sx, sy, tx, ty, *state, _TESTS_PER_TICK)
        if chain[0] != -3:
            return chain


def _graph_path(g: _Graph, s: np.ndarray, t: np.ndarray,
                tick: Callable[[], None] | None = None) -> np.ndarray | None:
    """Shortest path s -> t in graph ``g`` plus the edges of s and t; None if none exists.

    ``tick`` is called now and then during a long search (the compiled one only)."""
    rs = g.rings
    if g.lazy:
        chain = _lazy_search(g, s, t, tick)
        if chain[0] == -2:
            return np.stack([s, t])
        if chain[0] == -1:
            return None
        return np.concatenate([s[None], rs.verts[g.nodes[chain]], t[None]])
    k = len(g.nodes)
    pts = rs.verts[g.nodes]
    # one batch: s -> t, s -> nodes, t -> nodes (each node end tangent to its obstacle); a node
    # within TOL_M of s or t is s or t itself (no zero-length legs)
    apart = (np.hypot(*(pts - s).T) > TOL_M) & (np.hypot(*(pts - t).T) > TOL_M)
    si = np.nonzero(apart & _tangent_at(rs, g.nodes, np.broadcast_to(s, pts.shape)))[0] if k \
        else np.zeros(0, dtype=np.int64)
    ti = np.nonzero(apart & _tangent_at(rs, g.nodes, np.broadcast_to(t, pts.shape)))[0] if k \
        else np.zeros(0, dtype=np.int64)
    a = np.concatenate([s[None], np.broadcast_to(s, (len(si), 2)), np.broadcast_to(t, (len(ti), 2))])
    b = np.concatenate([t[None], pts[si], pts[ti]])
    ib = np.concatenate([[-1], g.nodes[si], g.nodes[ti]])
    blocked = segments_blocked(rs, a, b, None, ib)
    if not blocked[0]:
        return np.stack([s, t])
    ti = ti[~blocked[1 + len(si):]]
    si = si[~blocked[1:1 + len(si)]]
    if len(si) == 0 or len(ti) == 0:
        return None
    ds = np.full(k, np.inf)
    dt = np.full(k, np.inf)
    ds[si] = np.hypot(*(pts[si] - s).T)
    dt[ti] = np.hypot(*(pts[ti] - t).T)
    if g.dist is not None:
        tot = ds[si, None] + g.dist[np.ix_(si, ti)] + dt[None, ti]
        flat = int(np.argmin(tot))
        if not np.isfinite(tot.flat[flat]):
            return None
        i, j = si[flat // len(ti)], ti[flat % len(ti)]
        chain = [j]
        while chain[-1] != i:
            chain.append(int(g.pred[i, chain[-1]]))
        chain.reverse()
    else:
        # one Dijkstra from a virtual source joined to the nodes s sees
        coo = g.matrix.tocoo()
        rows = np.concatenate([coo.row, np.full(len(si), k)])
        cols = np.concatenate([coo.col, si])
        wts = np.concatenate([coo.data, ds[si] + 1e-12])
        mat = csr_matrix((wts, (rows, cols)), shape=(k + 1, k + 1))
        dist, pred = dijkstra(mat, directed=False, indices=k, return_predecessors=True)
        tot = dist[ti] + dt[ti]
        jj = int(np.argmin(tot))
        if not np.isfinite(tot[jj]):
            return None
        chain = [int(ti[jj])]
        while pred[chain[-1]] != k:
            chain.append(int(pred[chain[-1]]))
        chain.reverse()
    return np.concatenate([s[None], pts[chain], t[None]])


def shortest_path(polygons: Sequence, s: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Exact shortest path (K, 2) from s to t among disjoint polygons (holes are filled).

    Raises NoPathError when t cannot be reached.
    """
    rs = RingSet.from_polygons(_merge(np.asarray(polygons, dtype=object)))
    g = _build_graph(rs, rs.convex)
    s = np.asarray(s, dtype=float)
    t = np.asarray(t, dtype=float)
    p = _graph_path(g, s, t)
    if p is None:
        raise NoPathError(f"no path from {_pt(s)} to {_pt(t)} "
                          f"among {rs.n_rings} obstacles: the target is enclosed or the "
                          f"start is boxed in")
    return p


def _components(polys: np.ndarray, bounds: np.ndarray | None = None) -> np.ndarray:
    """Component label of each polygon under 'touches or overlaps', transitively (closer than
    TOL_M counts as touching). Labels are numbered in the order of each component's lowest
    polygon."""
    n = len(polys)
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    if n <= 600:
        # bounding boxes first (numpy), then the exact test on the overlapping pairs only
        b = shapely.bounds(polys) if bounds is None else bounds
        lo, hi = b[:, :2] - TOL_M, b[:, 2:] + TOL_M
        i, j = np.nonzero(np.triu((lo[:, None, 0] <= hi[None, :, 0])
                                  & (hi[:, None, 0] >= lo[None, :, 0])
                                  & (lo[:, None, 1] <= hi[None, :, 1])
                                  & (hi[:, None, 1] >= lo[None, :, 1]), 1))
        if len(i):
            hit = shapely.dwithin(polys[i], polys[j], TOL_M)
            i, j = i[hit], j[hit]
    else:
        tree = shapely.STRtree(polys)
        i, j = tree.query(polys, predicate="dwithin", distance=TOL_M)
    if len(i) == 0:
        return np.arange(n)
    mat = csr_matrix((np.ones(len(i)), (i, j)), shape=(n, n))
    _, labels = connected_components(mat, directed=False)
    return labels


def _merge(polys: np.ndarray, labels: np.ndarray | None = None) -> np.ndarray:
    """Union each group of touching/overlapping polygons into one polygon without holes.

    Polygons alone in their group are returned as they are (they have no holes)."""
    if len(polys) == 0:
        return polys
    if labels is None:
        labels = _components(polys)
    counts = np.bincount(labels)
    single = counts[labels] == 1
    out = list(polys[single])
    multi = np.nonzero(~single)[0]
    if len(multi):
        order = multi[np.argsort(labels[multi], kind="stable")]
        lab = labels[order]
        starts, ends = _ring_bounds(lab)
        for a, b in zip(starts, ends):
            geom = shapely.union_all(polys[order[a:b]])
            for part in shapely.get_parts(geom):
                if shapely.get_type_id(part) == 3 and part.area > 0:
                    out.append(shapely.Polygon(part.exterior))
    return np.array(out, dtype=object)


def _length(p: np.ndarray) -> float:
    d = np.diff(p, axis=0)
    return float(np.hypot(d[:, 0], d[:, 1]).sum())


#: Groups of at most this many touching/overlapping sections are not merged (see
#: PlaneWorld._graph); with the compiled kernels no group is (their cost per edge is small).
_SMALL_GROUP = 8


def _small_group_limit() -> float:
    return np.inf if _kernels.AVAILABLE and USE_JIT else _SMALL_GROUP


class Pruned(Exception):
    """BLOVL stopped early: its path could not be shorter than the bound it was given."""


class PlaneWorld:
    """The obstacles of one plane (cross-sections in plane coordinates) and the 2D searches on
    them: Core, BLOVL and the exact shortest path.

    Parameters
    ----------
    sections : shapely polygons in plane coordinates (may overlap).
    node_ok : optional function (K, 2) -> bool (K,) saying which points may be path vertices
        (the altitude bounds); segments between allowed points stay allowed because the
        feasible altitude band is convex.
    extension : "touching" or "none" (see the module docstring).
    """

    def __init__(self, sections: Sequence | RingSet, *,
                 node_ok: Callable[[np.ndarray], np.ndarray] | None = None,
                 extension: str = "touching") -> None:
        if isinstance(sections, RingSet):
            self.atoms = sections
        else:
            self.atoms = RingSet.from_polygons(np.asarray(sections, dtype=object))
        self.extension = extension
        self.node_ok = node_ok
        self._labels: np.ndarray | None = None
        self._merged_groups: dict[int, RingSet] = {}
        self._graphs: dict[frozenset, _Graph] = {}
        self._core_cache: dict[tuple[bytes, bytes], np.ndarray] = {}
        self.core_calls = 0

    @property
    def sections(self) -> np.ndarray:
        """The cross-sections as shapely polygons."""
        return self.atoms.polygons

    # -- helpers ---------------------------------------------------------------------------

    @property
    def labels(self) -> np.ndarray:
        """Group of each section under 'touches or overlaps, transitively'."""
        if self._labels is None:
            if _kernels.AVAILABLE and USE_JIT:
                self._labels = _kernels.touch_components(
                    *self.atoms.kernel_args(), np.argsort(self.atoms.pbox[:, 0]), TOL_M)
            else:
                self._labels = _components(self.atoms.polygons, self.atoms.pbox)
        return self._labels

    def crossed(self, s: np.ndarray, t: np.ndarray) -> frozenset:
        """O_BL for the base line s -> t: the groups (extension="touching") or the sections
        (extension="none") it enters. A section is entered when its interior is; running along
        the shared wall of two touching sections enters neither."""
        if _kernels.AVAILABLE and USE_JIT:
            hit = np.nonzero(_kernels.entered(*self.atoms.kernel_args(), float(s[0]),
                                              float(s[1]), float(t[0]), float(t[1])))[0]
        else:
            _, v = _blocking(self.atoms, s[None], t[None], None, None)
            hit = np.unique(self.atoms.owner[v])
        if self.extension == "touching" and len(hit):
            hit = self.labels[hit]
        return frozenset(hit.tolist())

    def o_bl(self, s: np.ndarray, t: np.ndarray) -> np.ndarray:
        """The sections in Core's O_BL for the base line s -> t (indices into ``sections``)."""
        hit = self.crossed(np.asarray(s, dtype=float), np.asarray(t, dtype=float))
        if self.extension == "touching":
            return np.nonzero(self._in_groups(hit))[0]
        return np.array(sorted(hit), dtype=np.int64)

    def _in_groups(self, groups) -> np.ndarray:
        """Bool per section: whether its group is one of ``groups``."""
        chosen = np.zeros(len(self._group_sizes), dtype=bool)
        chosen[list(groups)] = True
        return chosen[self.labels]

    @cached_property
    def _group_sizes(self) -> np.ndarray:
        return np.bincount(self.labels) if len(self.labels) else np.zeros(0, dtype=np.int64)

    @cached_property
    def _small_group_nodes(self) -> np.ndarray:
        """Which vertices of the sections may be nodes when their group is small (see _graph):
        the convex corners of the group's union (_kernels.union_corner)."""
        atoms = self.atoms
        sizes = self._group_sizes
        if not len(sizes) or sizes.max() == 1:
            return atoms.convex.copy()
        if _kernels.AVAILABLE and USE_JIT:
            return _kernels.group_corners(*atoms.kernel_args(), self.labels, *self._group_index,
                                          TOL_M)
        ok = atoms.convex.copy()
        polys = atoms.polygons
        rstart, rend, pbox = atoms.kernel_args()[9:12]
        first, members = self._group_index
        for group in np.nonzero((sizes > 1) & (sizes <= _small_group_limit()))[0]:
            idx = np.nonzero(self.labels == group)[0]
            vs = np.nonzero(np.isin(atoms.owner, idx) & ok)[0]
            near = shapely.dwithin(shapely.points(atoms.verts[vs])[:, None],
                                   polys[idx][None, :], TOL_M)
            near[idx[None, :] == atoms.owner[vs][:, None]] = False
            # the few vertices on or in another section: the same test as the kernels, in Python
            for v in vs[near.any(axis=1)]:
                ok[v] = _kernels.union_corner(atoms.verts, atoms.eo, atoms.ei, atoms.convex,
                                              rstart, rend, pbox, atoms.nxt, atoms.owner,
                                              self.labels, first, members, int(v), TOL_M)
        return ok

    def _merged(self, group: int) -> RingSet:
        """A large group's sections merged into one outline (cached)."""
        rs = self._merged_groups.get(group)
        if rs is None:
            idx = np.nonzero(self.labels == group)[0]
            rs = RingSet.from_polygons(
                _merge(self.atoms.polygons[idx], np.zeros(len(idx), dtype=np.int64)))
            self._merged_groups[group] = rs
        return rs

    def _graph(self, members: frozenset) -> _Graph:
        """The reduced visibility graph among the obstacles of ``members`` (groups or sections).

        Touching rule: a small group keeps its sections as they are. A shortest path never bends
        at the notches where overlapping sections cross (they are concave), so no union is
        needed; the nodes are the convex corners of the union: no vertex inside or on another
        section (which also keeps every node off other obstacles' boundaries, as the visibility
        test needs), except that duplicated or nested sections that share a corner keep one copy
        of it. The
        numpy code merges a large group (a city block of row houses) into one outline, which has
        far fewer edges to test; the compiled kernels keep every group as it is. Both give the
        same nodes: the union's convex vertices are exactly those.
        """
        g = self._graphs.get(members)
        if g is None:
            if self.extension == "touching":
                sizes = self._group_sizes
                order = sorted(members)
                limit = _small_group_limit()
                small = [m for m in order if sizes[m] <= limit]
                parts, masks = [], []
                if small:
                    keep = self._in_groups(small)
                    parts.append(self.atoms.subset(np.nonzero(keep)[0]))
                    masks.append(self._small_group_nodes[keep[self.atoms.owner]])
                for m in order:
                    if sizes[m] > limit:
                        parts.append(self._merged(m))
                        masks.append(parts[-1].convex)
                rs = RingSet.concat(parts)
                mask = np.concatenate(masks) if masks else rs.convex.copy()
            else:
                rs = RingSet.from_polygons(_merge(self.atoms.polygons[sorted(members)]))
                mask = rs.convex.copy()
            if self.node_ok is not None and len(rs):
                mask = mask & self.node_ok(rs.verts)
            g = _build_graph(rs, mask)
            self._graphs[members] = g
        return g

    # -- the paper's algorithms ---------------------------------------------------------------

    def core(self, s: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Algorithm 1 (Core): the shortest path s -> t among O_BL only (K, 2).

        The path may cross obstacles outside O_BL; BLOVL deals with that.
        """
        s = np.asarray(s, dtype=float)
        t = np.asarray(t, dtype=float)
        key = (s.tobytes(), t.tobytes())
        cached = self._core_cache.get(key)
        if cached is not None:
            return cached
        self.core_calls += 1
        if self.extension == "touching" and _kernels.AVAILABLE and USE_JIT:
            # the same steps (crossed, _graph, _graph_path) in one compiled call
            first, members, alt_ok, corner = self._core_state
            chain, n_groups = _kernels.core_chain(*self.atoms.kernel_args(), self.labels, first,
                                                  members, alt_ok, corner, float(s[0]),
                                                  float(s[1]), float(t[0]), float(t[1]))
            if chain[0] == -1:
                raise NoPathError(self._core_failure(s, t, n_groups))
            p = np.stack([s, t]) if chain[0] == -2 else \
                np.concatenate([s[None], self.atoms.verts[chain], t[None]])
            self._core_cache[key] = p
            return p
        hit = self.crossed(s, t)
        if not hit:
            p = np.stack([s, t])
            self._core_cache[key] = p
            return p
        g = self._graph(hit)
        p = _graph_path(g, s, t)
        if p is None:
            raise NoPathError(self._core_failure(s, t, len(hit)))
        self._core_cache[key] = p
        return p

    @staticmethod
    def _core_failure(s: np.ndarray, t: np.ndarray, n_hit: int) -> str:
        return (f"Core: no path from {_pt(s)} to {_pt(t)} around the {n_hit} obstacle group(s) "
                f"on the base line (target enclosed or start boxed in)")

    @cached_property
    def _core_state(self) -> tuple:
        """What _kernels.core_chain keeps for this plane: the rings of each group, the vertices
        inside the altitude band, and which are corners of their group's union (filled in as
        Core reaches them)."""
        first, members = self._group_index
        n = len(self.atoms)
        alt_ok = self.node_ok(self.atoms.verts) if self.node_ok is not None and n else \
            np.ones(n, dtype=bool)
        return first, members, np.ascontiguousarray(alt_ok, dtype=bool), np.zeros(n, np.int8)

    @cached_property
    def _group_index(self) -> tuple[np.ndarray, np.ndarray]:
        """The rings of each group (see _kernels._group_index)."""
        if _kernels.AVAILABLE and USE_JIT:
            return _kernels._group_index(self.labels)
        first = np.concatenate([[0], np.cumsum(self._group_sizes)]).astype(np.int64)
        return first, np.argsort(self.labels, kind="stable").astype(np.int64)

    def blovl(self, s: np.ndarray, t: np.ndarray, *, max_iterations: int = 200,
              max_core_calls: int = 200, bound: float = np.inf,
              tick: Callable[[int, float], None] | None = None) -> np.ndarray:
        """Algorithm 2 (BLOVL): receding-horizon Core until each leg is unobstructed.

        Returns the waypoints (K, 2) from s to t; every leg is free of every obstacle of the
        plane, because a leg is only taken when Core finds nothing on it.

        ``bound``: give up (raise :class:`Pruned`) as soon as the path so far plus a lower bound
        of the rest (the straight distance, then Core's path to the target) reaches it; BLOVL3D
        passes the best length found in another plane, so a plane that cannot win is not
        finished. The result is the same as without a bound.

        ``tick(waypoints_so_far, distance_left_m)`` is called before every Core call (the
        planner's clock: it may raise to stop). Reaching ``max_iterations`` waypoints or
        ``max_core_calls`` calls in one step raises :class:`planner.PlanningLimitError` naming
        the cap (its ``remaining_m`` is the straight distance left to ``t``).
        """
        s = np.asarray(s, dtype=float)
        t = np.asarray(t, dtype=float)
        w = [s]
        flown = 0.0
        for _ in range(max_iterations):
            wj = w[-1]
            if np.array_equal(wj, t):
                return np.array(w)
            left = float(np.hypot(*(t - wj)))
            if flown + left >= bound:
                raise Pruned(flown)
            u_target = t
            for call in range(max_core_calls):
                if tick is not None:
                    tick(len(w) - 1, left)
                u = self.core(wj, u_target)
                if call == 0 and flown + _length(u) >= bound:
                    # Core's path avoids only some obstacles, so it is no longer than any path
                    # in this plane: a lower bound on what BLOVL can still achieve
                    raise Pruned(flown)
                if len(u) == 2:  # m = 1: the leg wj -> u_target is unobstructed
                    break
                u_target = u[1]
            else:
                raise PlanningLimitError(
                    f"BLOVL stopped at its cap max_core_calls={max_core_calls}: Core's recursion "
                    f"from {_pt(wj)} did not settle, {left:.1f} m from the target",
                    limit="max_core_calls", value=max_core_calls, remaining_m=left)
            if np.any(np.all(np.abs(np.array(w) - u_target) <= 1e-9, axis=1)):
                raise NoPathError(f"BLOVL: revisits waypoint {_pt(u_target)}; "
                                  f"it loops instead of reaching the target")
            flown += float(np.hypot(*(u_target - wj)))
            w.append(np.asarray(u_target, dtype=float))
        if np.array_equal(w[-1], t):
            return np.array(w)
        left = float(np.hypot(*(t - w[-1])))
        raise PlanningLimitError(
            f"BLOVL stopped at its cap max_iterations={max_iterations} at {_pt(w[-1])}, "
            f"{left:.1f} m from the target", limit="max_iterations", value=max_iterations,
            remaining_m=left)

    def exact(self, s: np.ndarray, t: np.ndarray, *,
              tick: Callable[[], None] | None = None) -> np.ndarray:
        """The exact shortest path among every obstacle of the plane.

        ``tick`` is called now and then during the search (the planner's clock: it may raise
        to stop it)."""
        self.core_calls += 1
        members = range(self.atoms.n_rings)
        if self.extension == "touching":
            members = np.unique(self.labels) if self.atoms.n_rings else []
        g = self._graph(frozenset(int(m) for m in members))
        if tick is not None:
            tick()
        p = _graph_path(g, np.asarray(s, dtype=float), np.asarray(t, dtype=float), tick)
        if p is None:
            raise NoPathError("no path in the plane: the target is enclosed or the start is "
                              "boxed in")
        return p
