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

from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np
import shapely
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components, dijkstra

from .errors import NoPathError

__all__ = ["RingSet", "PlaneWorld", "shortest_path", "segments_blocked"]

#: Points closer than this (metres) to a line count as on it.
TOL_M = 1e-7
#: Sine tolerance of the angle tests at vertices.
TOL_SIN = 1e-10
#: Above this many (segment x edge) pairs, candidate pairs come from an STRtree.
_DENSE_LIMIT = 400_000


def _orient(polys: np.ndarray) -> np.ndarray:
    if hasattr(shapely, "orient_polygons"):
        return shapely.orient_polygons(polys)
    return np.array([shapely.geometry.polygon.orient(p, 1.0) for p in polys], dtype=object)


@dataclass(frozen=True, kw_only=True, eq=False)
class RingSet:
    """Counter-clockwise rings of disjoint polygons, vertex-indexed.

    ``verts`` (n, 2); ``nxt``/``prv`` the neighbouring vertex on the same ring; ``owner`` the
    polygon of each vertex; ``convex`` whether the obstacle is convex there (a candidate bend).
    """

    verts: np.ndarray
    nxt: np.ndarray
    prv: np.ndarray
    owner: np.ndarray
    convex: np.ndarray
    polygons: np.ndarray
    _tree: list = field(default_factory=list, repr=False)

    @classmethod
    def from_polygons(cls, polygons: Sequence) -> "RingSet":
        polys = np.asarray(polygons, dtype=object)
        if len(polys) == 0:
            z = np.zeros(0, dtype=np.int64)
            return cls(verts=np.zeros((0, 2)), nxt=z, prv=z, owner=z,
                       convex=np.zeros(0, dtype=bool), polygons=polys)
        polys = _orient(shapely.polygons(shapely.get_exterior_ring(polys)))
        coords, ring_idx = shapely.get_coordinates(shapely.get_exterior_ring(polys),
                                                   return_index=True)
        # drop each ring's closing vertex
        last = np.r_[ring_idx[1:] != ring_idx[:-1], True]
        keep = ~last
        coords, ring_idx = coords[keep], ring_idx[keep]
        # drop repeated consecutive vertices
        same = np.r_[False, (np.all(coords[1:] == coords[:-1], axis=1))
                     & (ring_idx[1:] == ring_idx[:-1])]
        coords, ring_idx = coords[~same], ring_idx[~same]
        n = len(coords)
        idx = np.arange(n)
        starts = np.r_[0, np.nonzero(ring_idx[1:] != ring_idx[:-1])[0] + 1]
        ends = np.r_[starts[1:], n]
        first = np.repeat(starts, ends - starts)
        lastv = np.repeat(ends - 1, ends - starts)
        nxt = np.where(idx == lastv, first, idx + 1)
        prv = np.where(idx == first, lastv, idx - 1)
        eo = coords[nxt] - coords
        ei = coords[prv] - coords
        cr = eo[:, 0] * ei[:, 1] - eo[:, 1] * ei[:, 0]
        norm = np.linalg.norm(eo, axis=1) * np.linalg.norm(ei, axis=1)
        convex = cr > TOL_SIN * norm
        return cls(verts=coords, nxt=nxt, prv=prv, owner=ring_idx.astype(np.int64),
                   convex=convex, polygons=polys)

    def __len__(self) -> int:
        return len(self.verts)

    def edge_tree(self) -> shapely.STRtree:
        if not self._tree:
            lines = shapely.linestrings(np.stack([self.verts, self.verts[self.nxt]], axis=1))
            self._tree.append(shapely.STRtree(lines))
        return self._tree[0]


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _enters(rs: RingSet, v: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Whether direction ``d`` from vertex ``v`` points strictly into its obstacle's interior."""
    c = rs.verts[v]
    eo = rs.verts[rs.nxt[v]] - c
    ei = rs.verts[rs.prv[v]] - c
    ln = np.linalg.norm(d, axis=-1)
    ln = np.where(ln == 0.0, np.inf, ln)  # a zero-length segment enters nothing
    s1 = _cross(eo, d) / (np.linalg.norm(eo, axis=-1) * ln)
    s2 = _cross(d, ei) / (np.linalg.norm(ei, axis=-1) * ln)
    s3 = _cross(ei, d) / (np.linalg.norm(ei, axis=-1) * ln)
    s4 = _cross(d, eo) / (np.linalg.norm(eo, axis=-1) * ln)
    conv = rs.convex[v]
    inside_convex = (s1 > TOL_SIN) & (s2 > TOL_SIN)
    inside_reflex = ~((s3 >= -TOL_SIN) & (s4 >= -TOL_SIN))
    return np.where(conv, inside_convex, inside_reflex)


def _candidate_pairs(rs: RingSet, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(segment, edge) pairs whose bounding boxes overlap (edge k runs from vertex k)."""
    m, n = len(a), len(rs)
    if m == 0 or n == 0:
        z = np.zeros(0, dtype=np.int64)
        return z, z
    if m * n > _DENSE_LIMIT:
        lines = shapely.linestrings(np.stack([a, b], axis=1))
        seg, edge = rs.edge_tree().query(lines)
        return seg.astype(np.int64), edge.astype(np.int64)
    e0 = rs.verts
    e1 = rs.verts[rs.nxt]
    exmin = np.minimum(e0[:, 0], e1[:, 0]) - TOL_M
    exmax = np.maximum(e0[:, 0], e1[:, 0]) + TOL_M
    eymin = np.minimum(e0[:, 1], e1[:, 1]) - TOL_M
    eymax = np.maximum(e0[:, 1], e1[:, 1]) + TOL_M
    sxmin = np.minimum(a[:, 0], b[:, 0])[:, None]
    sxmax = np.maximum(a[:, 0], b[:, 0])[:, None]
    symin = np.minimum(a[:, 1], b[:, 1])[:, None]
    symax = np.maximum(a[:, 1], b[:, 1])[:, None]
    ov = (sxmin <= exmax) & (sxmax >= exmin) & (symin <= eymax) & (symax >= eymin)
    seg, edge = np.nonzero(ov)
    return seg, edge


def _blocking(rs: RingSet, a: np.ndarray, b: np.ndarray, ia: np.ndarray | None,
              ib: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """The (segment, vertex) pairs by which segments a->b enter an obstacle."""
    a = np.asarray(a, dtype=float).reshape(-1, 2)
    b = np.asarray(b, dtype=float).reshape(-1, 2)
    seg, edge = _candidate_pairs(rs, a, b)
    out_s = []
    out_v = []
    if len(seg):
        pa, pb = a[seg], b[seg]
        e0 = rs.verts[edge]
        e1 = rs.verts[rs.nxt[edge]]
        d = pb - pa
        ld = np.linalg.norm(d, axis=1)
        ld = np.where(ld == 0.0, 1.0, ld)
        e = e1 - e0
        le = np.linalg.norm(e, axis=1)
        le = np.where(le == 0.0, 1.0, le)
        o1 = _cross(d, e0 - pa) / ld
        o2 = _cross(d, e1 - pa) / ld
        o3 = _cross(e, pa - e0) / le
        o4 = _cross(e, pb - e0) / le
        proper = (((o1 > TOL_M) & (o2 < -TOL_M)) | ((o1 < -TOL_M) & (o2 > TOL_M))) & \
                 (((o3 > TOL_M) & (o4 < -TOL_M)) | ((o3 < -TOL_M) & (o4 > TOL_M)))
        t = np.einsum("ij,ij->i", e0 - pa, d) / (ld * ld)
        tol_t = TOL_M / ld
        on = (np.abs(o1) <= TOL_M) & (t > tol_t) & (t < 1.0 - tol_t)
        hit = proper.copy()
        if np.any(on):
            k = np.nonzero(on)[0]
            dd = d[k]
            ent = _enters(rs, edge[k], dd) | _enters(rs, edge[k], -dd)
            hit[k[ent]] = True
        out_s.append(seg[hit])
        out_v.append(edge[hit])
    for ends, sign in ((ia, 1.0), (ib, -1.0)):
        if ends is None:
            continue
        ends = np.asarray(ends, dtype=np.int64)
        k = np.nonzero(ends >= 0)[0]
        if len(k):
            ent = _enters(rs, ends[k], sign * (b[k] - a[k]))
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


@dataclass(frozen=True, kw_only=True, eq=False)
class _Graph:
    """The reduced visibility graph among one set of obstacles, without start and target."""

    rings: RingSet
    nodes: np.ndarray  # vertex indices of rs that are nodes
    rows: np.ndarray
    cols: np.ndarray
    weights: np.ndarray


def _build_graph(rs: RingSet, node_mask: np.ndarray) -> _Graph:
    nodes = np.nonzero(node_mask)[0]
    k = len(nodes)
    if k >= 2:
        i, j = np.triu_indices(k, 1)
        vi, vj = nodes[i], nodes[j]
        pi, pj = rs.verts[vi], rs.verts[vj]
        ok = _tangent_at(rs, vi, pj) & _tangent_at(rs, vj, pi)
        i, j, vi, vj = i[ok], j[ok], vi[ok], vj[ok]
        free = ~segments_blocked(rs, rs.verts[vi], rs.verts[vj], vi, vj)
        i, j = i[free], j[free]
        w = np.linalg.norm(rs.verts[nodes[i]] - rs.verts[nodes[j]], axis=1)
    else:
        i = j = np.zeros(0, dtype=np.int64)
        w = np.zeros(0)
    return _Graph(rings=rs, nodes=nodes, rows=i, cols=j, weights=w)


def _graph_path(g: _Graph, s: np.ndarray, t: np.ndarray, s_vertex: int = -1) -> np.ndarray | None:
    """Shortest path s -> t in graph ``g`` plus the edges of s and t; None if none exists."""
    rs = g.rings
    k = len(g.nodes)
    pts = rs.verts[g.nodes]
    ends = np.stack([s, t])
    # edges from s and t to the nodes (tangent at the node end), and s -> t
    a = np.concatenate([np.repeat(ends, k, axis=0), s[None]])
    bi = np.concatenate([np.tile(g.nodes, 2), [-1]])
    b = np.concatenate([np.tile(pts, (2, 1)), t[None]])
    src = np.concatenate([np.full(k, k), np.full(k, k + 1), [k]])
    dst = np.concatenate([np.arange(k), np.arange(k), [k + 1]])
    ok = np.ones(len(a), dtype=bool)
    if k:
        ok[:-1] = _tangent_at(rs, bi[:-1], a[:-1])
    ia = np.full(len(a), -1, dtype=np.int64)
    if s_vertex >= 0:
        ia[src == k] = s_vertex
    sel = np.nonzero(ok)[0]
    free = ~segments_blocked(rs, a[sel], b[sel], ia[sel], bi[sel])
    sel = sel[free]
    w = np.linalg.norm(b[sel] - a[sel], axis=1)
    rows = np.concatenate([g.rows, src[sel]])
    cols = np.concatenate([g.cols, dst[sel]])
    wts = np.concatenate([g.weights, w]) + 1e-12  # explicit zeros would vanish from the matrix
    n = k + 2
    mat = csr_matrix((wts, (rows, cols)), shape=(n, n))
    dist, pred = dijkstra(mat, directed=False, indices=k, return_predecessors=True)
    if not np.isfinite(dist[k + 1]):
        return None
    path = [k + 1]
    while path[-1] != k:
        path.append(int(pred[path[-1]]))
    path.reverse()
    allpts = np.concatenate([pts, ends])
    out = allpts[path]
    out[0] = s
    out[-1] = t
    return out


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
        raise NoPathError(f"no path from {tuple(np.round(s, 3))} to {tuple(np.round(t, 3))} "
                          f"among {len(rs.polygons)} obstacles: the target is enclosed or the "
                          f"start is boxed in")
    return p


def _components(polys: np.ndarray) -> np.ndarray:
    """Component label of each polygon under 'touches or overlaps'."""
    n = len(polys)
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    tree = shapely.STRtree(polys)
    i, j = tree.query(polys, predicate="intersects")
    mat = csr_matrix((np.ones(len(i)), (i, j)), shape=(n, n))
    _, labels = connected_components(mat, directed=False)
    return labels


def _merge(polys: np.ndarray, labels: np.ndarray | None = None) -> np.ndarray:
    """Union each group of touching/overlapping polygons into one polygon without holes."""
    if len(polys) == 0:
        return polys
    if labels is None:
        labels = _components(polys)
    order = np.argsort(labels, kind="stable")
    lab = labels[order]
    cut = np.r_[0, np.nonzero(lab[1:] != lab[:-1])[0] + 1, len(lab)]
    out = []
    for a, b in zip(cut[:-1], cut[1:]):
        members = polys[order[a:b]]
        if len(members) == 1:
            geom = members[0]
        else:
            geom = shapely.union_all(members)
        for part in shapely.get_parts(geom):
            if shapely.get_type_id(part) == 3 and part.area > 0:
                out.append(shapely.Polygon(part.exterior))
    return np.array(out, dtype=object)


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

    def __init__(self, sections: Sequence, *, node_ok: Callable[[np.ndarray], np.ndarray] | None
                 = None, extension: str = "touching") -> None:
        self.sections = np.asarray(sections, dtype=object)
        self.extension = extension
        self.node_ok = node_ok
        if extension == "touching":
            self.blobs = _merge(self.sections)
        else:
            self.blobs = self.sections
        self.rings = RingSet.from_polygons(self.blobs) if extension == "touching" else \
            RingSet.from_polygons(self.sections)
        self._graphs: dict[frozenset, _Graph] = {}
        self.core_calls = 0

    # -- helpers ---------------------------------------------------------------------------

    def crossed(self, s: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Indices of the obstacles (blobs, or sections for extension="none") that the segment
        s -> t enters."""
        seg, v = _blocking(self.rings, s[None], t[None], None, None)
        return np.unique(self.rings.owner[v])

    def _graph(self, members: frozenset) -> _Graph:
        g = self._graphs.get(members)
        if g is None:
            polys = self.rings.polygons[sorted(members)]
            if self.extension == "none":
                polys = _merge(polys)
            rs = RingSet.from_polygons(polys)
            mask = rs.convex.copy()
            if self.node_ok is not None and len(rs):
                mask &= self.node_ok(rs.verts)
            g = _build_graph(rs, mask)
            self._graphs[members] = g
        return g

    # -- the paper's algorithms ---------------------------------------------------------------

    def core(self, s: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Algorithm 1 (Core): the shortest path s -> t among O_BL only (K, 2).

        The path may cross obstacles outside O_BL; BLOVL deals with that.
        """
        self.core_calls += 1
        s = np.asarray(s, dtype=float)
        t = np.asarray(t, dtype=float)
        hit = self.crossed(s, t)
        if len(hit) == 0:
            return np.stack([s, t])
        g = self._graph(frozenset(int(h) for h in hit))
        p = _graph_path(g, s, t)
        if p is None:
            raise NoPathError(f"Core: no path from {tuple(np.round(s, 2))} to "
                              f"{tuple(np.round(t, 2))} around the {len(hit)} obstacle group(s) "
                              f"on the base line (target enclosed or start boxed in)")
        return p

    def blovl(self, s: np.ndarray, t: np.ndarray, *, max_iterations: int = 200,
              max_core_calls: int = 200) -> np.ndarray:
        """Algorithm 2 (BLOVL): receding-horizon Core until each leg is unobstructed.

        Returns the waypoints (K, 2) from s to t; every leg is free of every obstacle of the
        plane, because a leg is only taken when Core finds nothing on it.
        """
        s = np.asarray(s, dtype=float)
        t = np.asarray(t, dtype=float)
        w = [s]
        for _ in range(max_iterations):
            wj = w[-1]
            if np.array_equal(wj, t):
                return np.array(w)
            u_target = t
            for _call in range(max_core_calls):
                u = self.core(wj, u_target)
                if len(u) == 2:  # m = 1: the leg wj -> u_target is unobstructed
                    break
                u_target = u[1]
            else:
                raise NoPathError(f"BLOVL: Core recursion from {tuple(np.round(wj, 2))} did not "
                                  f"settle after {max_core_calls} calls")
            for prev in w:
                if np.allclose(prev, u_target, atol=1e-9, rtol=0):
                    raise NoPathError(f"BLOVL: revisits waypoint {tuple(np.round(prev, 2))}; "
                                      f"it loops instead of reaching the target")
            w.append(np.asarray(u_target, dtype=float))
        raise NoPathError(f"BLOVL: target not reached after {max_iterations} waypoints")

    def exact(self, s: np.ndarray, t: np.ndarray) -> np.ndarray:
        """The exact shortest path among every obstacle of the plane."""
        self.core_calls += 1
        g = self._graph(frozenset(range(len(self.rings.polygons))))
        p = _graph_path(g, np.asarray(s, dtype=float), np.asarray(t, dtype=float))
        if p is None:
            raise NoPathError("no path in the plane: the target is enclosed or the start is "
                              "boxed in")
        return p
