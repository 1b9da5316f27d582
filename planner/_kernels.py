"""Compiled (numba) versions of the hottest 2D code of :mod:`planner.visibility` and
:mod:`planner.sections`.

A plan calls the visibility test a few thousand times on small inputs; in numpy each call costs
tens of array operations, so the time goes to their overhead. These loops do the same tests, with
the same tolerances and in the same order of cases, as the numpy code they replace:

- ``blocked`` / ``entered``: whether segments enter an obstacle (visibility) and which obstacles
  the base line enters (Core's O_BL);
- ``shortest_path``: A* in the reduced visibility graph, testing only the edges it reaches
  (``astar_start`` / ``astar_steps``: the same search in pieces, between which a caller looks at
  the clock);
- ``core_chain``: Core under the touching rule in one call (O_BL, its rings, the nodes, A*);
- ``touch_components`` / ``group_corners``: groups of touching obstacles, and which vertices are
  convex corners of their group's union (the nodes);
- ``ring_arrays``: what :meth:`planner.visibility.RingSet.from_coords` derives;
- ``oblique_sections``: the cross-sections of prisms with convex footprints.

The numpy code stays as the reference (the tests compare the two) and as the fallback when numba
is missing or ``BLOVL_NO_JIT=1`` is set (``AVAILABLE`` is then False).

Compiled code is cached on disk (``cache=True``): the first run on a machine compiles for 10 to
30 s on a 2-core x86 machine (more on a small ARM board), later runs load it in under a second;
:func:`planner.warm_up` does either before a plan is timed. Every helper is called with one set
of argument types (no literal constants, no read-only or transposed arrays), so that each is
compiled once, and numba's own sorts are not used (they cost seconds of compiling).
"""

from __future__ import annotations

import logging
import math
import os

import numpy as np

njit = None
if os.environ.get("BLOVL_NO_JIT", "") in ("", "0"):
    try:  # numba is a dependency where it has wheels; elsewhere the numpy code runs
        from numba import njit
    except (ImportError, OSError) as exc:  # pragma: no cover - depends on the platform
        if getattr(exc, "name", None) != "numba":  # installed, but broken or mismatched
            logging.getLogger(__name__).warning(
                "numba does not load (%s): the planner runs its numpy code, about 6 times "
                "slower", exc)

AVAILABLE = njit is not None

#: Must equal visibility.TOL_M and visibility.TOL_SIN (checked by the tests).
TOL_M = 1e-7
TOL_SIN = 1e-10

#: "No vertex" for a segment end, typed int64 (a literal -1 would compile the helpers that take
#: it once more, for that constant).
_NO_VERTEX = np.int64(-1)


#: Whether compiled code is kept on disk between runs (False when numba finds no writable
#: cache directory: then every process compiles again).
CACHED = AVAILABLE


def _jit(fn):
    global CACHED
    if not AVAILABLE:
        return fn
    options = {"nogil": True, "error_model": "numpy"}
    if CACHED:
        try:
            return njit(cache=True, **options)(fn)
        except RuntimeError:  # numba: "cannot cache function ...: no locator available"
            CACHED = False
            logging.getLogger(__name__).warning(
                "numba has no writable cache directory next to %s or in the user's cache: the "
                "planner's kernels are compiled again in every process (set NUMBA_CACHE_DIR "
                "to a writable directory to keep them)", __file__)
    return njit(**options)(fn)


@_jit
def _enters(eo, ei, convex, v, dx, dy):
    """Whether the segment (dx, dy) from vertex v points strictly into its obstacle (by more
    than TOL_SIN in angle and TOL_M at its far end)."""
    ln = math.hypot(dx, dy)
    if ln == 0.0:
        return False
    thr = max(TOL_SIN, TOL_M / ln)
    s1 = (eo[v, 0] * dy - eo[v, 1] * dx) / ln
    s2 = (dx * ei[v, 1] - dy * ei[v, 0]) / ln
    if convex[v]:
        return s1 > thr and s2 > thr
    return s2 > thr or s1 > thr


@_jit
def _edge_blocks(verts, eo, ei, elen, convex, e, ax, ay, dx, dy, ld):
    """Whether the segment from (ax, ay) along (dx, dy) (length ld, never 0) enters the
    obstacle through edge e: a proper crossing, or passing through e's start vertex into the
    interior angle there."""
    r0x = verts[e, 0] - ax
    r0y = verts[e, 1] - ay
    eux = eo[e, 0]
    euy = eo[e, 1]
    dxe = dx * euy - dy * eux
    o1 = (dx * r0y - dy * r0x) / ld
    o2 = o1 + dxe * elen[e] / ld
    on_line = abs(o1) <= TOL_M
    if not (o1 * o2 < 0.0 or on_line):
        return False
    o3 = euy * r0x - eux * r0y
    o4 = o3 - dxe
    if ((o1 > TOL_M and o2 < -TOL_M) or (o1 < -TOL_M and o2 > TOL_M)) and \
            ((o3 > TOL_M and o4 < -TOL_M) or (o3 < -TOL_M and o4 > TOL_M)):
        return True
    if on_line:
        t = (r0x * dx + r0y * dy) / (ld * ld)
        tol_t = TOL_M / ld
        if tol_t < t < 1.0 - tol_t:
            return _enters(eo, ei, convex, e, dx, dy) or _enters(eo, ei, convex, e, -dx, -dy)
    return False


@_jit
def _deep_inside(verts, nxt, lo, hi, px, py):
    """Whether (px, py) lies inside ring lo..hi-1 and farther than TOL_M from its boundary."""
    return not _near_ring(verts, nxt, lo, hi, px, py, TOL_M) and \
        _inside_ring(verts, nxt, lo, hi, px, py)


@_jit
def _near_ring(verts, nxt, lo, hi, px, py, tol):
    """Whether (px, py) lies within ``tol`` of the boundary of ring lo..hi-1."""
    for k in range(lo, hi):
        f = nxt[k]
        if _point_segment_distance(px, py, verts[k, 0], verts[k, 1], verts[f, 0],
                                   verts[f, 1]) <= tol:
            return True
    return False


@_jit
def _one_segment(verts, nxt, owner, eo, ei, elen, convex, ebox, rstart, rend, pbox, ax, ay, bx, by,
                 va, vb, hits):
    """Test one segment against every edge (bounding boxes first).

    With ``hits`` empty: return at the first way in (True) or False. Otherwise mark in ``hits``
    every ring the segment enters and return whether any."""
    collect = len(hits) > 0
    dx = bx - ax
    dy = by - ay
    ld = math.hypot(dx, dy)
    if ld == 0.0:
        ld = 1.0
    found = False
    if va >= 0 and _enters(eo, ei, convex, va, dx, dy):
        if not collect:
            return True
        found = True
        hits[owner[va]] = True
    if vb >= 0 and _enters(eo, ei, convex, vb, -dx, -dy):
        if not collect:
            return True
        found = True
        hits[owner[vb]] = True
    xlo = min(ax, bx)
    xhi = max(ax, bx)
    ylo = min(ay, by)
    yhi = max(ay, by)
    for e in range(len(verts)):
        if xlo > ebox[e, 2] or xhi < ebox[e, 0] or ylo > ebox[e, 3] or yhi < ebox[e, 1]:
            continue
        if _edge_blocks(verts, eo, ei, elen, convex, e, ax, ay, dx, dy, ld):
            if not collect:
                return True
            found = True
            hits[owner[e]] = True
    if va < 0 and vb < 0:
        # a segment between two points that are not vertices can lie wholly inside a polygon
        mx = 0.5 * (ax + bx)
        my = 0.5 * (ay + by)
        for r in range(len(rstart)):
            if rend[r] <= rstart[r]:
                continue
            if not (pbox[r, 0] < mx < pbox[r, 2] and pbox[r, 1] < my < pbox[r, 3]):
                continue
            if collect and hits[r]:
                continue
            if _deep_inside(verts, nxt, rstart[r], rend[r], mx, my):
                if not collect:
                    return True
                found = True
                hits[r] = True
    return found


@_jit
def blocked(verts, nxt, prv, owner, eo, ei, elen, convex, ebox, rstart, rend, pbox, a, b, ia, ib):
    """Bool (m,): whether segment a[i] -> b[i] enters an obstacle. ``ia``/``ib``: the vertex
    index of an endpoint or -1."""
    m = len(a)
    out = np.zeros(m, dtype=np.bool_)
    none = np.zeros(0, dtype=np.bool_)
    for i in range(m):
        out[i] = _one_segment(verts, nxt, owner, eo, ei, elen, convex, ebox, rstart, rend, pbox,
                              a[i, 0], a[i, 1], b[i, 0], b[i, 1], ia[i], ib[i], none)
    return out


@_jit
def entered(verts, nxt, prv, owner, eo, ei, elen, convex, ebox, rstart, rend, pbox, ax, ay, bx, by):
    """Bool (n_rings,): the rings that the segment (ax, ay) -> (bx, by) enters (ends free)."""
    hits = np.zeros(max(1, len(rstart)), dtype=np.bool_)
    if len(rstart) == 0:
        return hits[:0]
    _one_segment(verts, nxt, owner, eo, ei, elen, convex, ebox, rstart, rend, pbox, ax, ay, bx, by,
                 _NO_VERTEX, _NO_VERTEX, hits)
    return hits


@_jit
def _tangent(verts, nxt, prv, v, ox, oy):
    """Whether the line from vertex v to (ox, oy) keeps both ring neighbours of v on one side."""
    cx = verts[v, 0]
    cy = verts[v, 1]
    dx = ox - cx
    dy = oy - cy
    ld = math.hypot(dx, dy)
    if ld == 0.0:
        ld = 1.0
    p = prv[v]
    q = nxt[v]
    o1 = (dx * (verts[p, 1] - cy) - dy * (verts[p, 0] - cx)) / ld
    o2 = (dx * (verts[q, 1] - cy) - dy * (verts[q, 0] - cx)) / ld
    return not ((o1 > TOL_M and o2 < -TOL_M) or (o1 < -TOL_M and o2 > TOL_M))


@_jit
def _point_segment_distance(px, py, x0, y0, x1, y1):
    ex = x1 - x0
    ey = y1 - y0
    l2 = ex * ex + ey * ey
    t = 0.0 if l2 == 0.0 else ((px - x0) * ex + (py - y0) * ey) / l2
    t = min(1.0, max(0.0, t))
    return math.hypot(px - x0 - t * ex, py - y0 - t * ey)


@_jit
def _segments_near(ax, ay, bx, by, cx, cy, dx, dy, tol):
    """Whether segments ab and cd cross or come within ``tol`` of each other."""
    d1 = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
    d2 = (bx - ax) * (dy - ay) - (by - ay) * (dx - ax)
    d3 = (dx - cx) * (ay - cy) - (dy - cy) * (ax - cx)
    d4 = (dx - cx) * (by - cy) - (dy - cy) * (bx - cx)
    if ((d1 > 0.0 and d2 < 0.0) or (d1 < 0.0 and d2 > 0.0)) and \
            ((d3 > 0.0 and d4 < 0.0) or (d3 < 0.0 and d4 > 0.0)):
        return True
    return (_point_segment_distance(ax, ay, cx, cy, dx, dy) <= tol
            or _point_segment_distance(bx, by, cx, cy, dx, dy) <= tol
            or _point_segment_distance(cx, cy, ax, ay, bx, by) <= tol
            or _point_segment_distance(dx, dy, ax, ay, bx, by) <= tol)


@_jit
def _inside_ring(verts, nxt, lo, hi, px, py):
    inside = False
    for k in range(lo, hi):
        y0 = verts[k, 1]
        y1 = verts[nxt[k], 1]
        if (y0 > py) != (y1 > py):
            x0 = verts[k, 0]
            if px < x0 + (py - y0) * (verts[nxt[k], 0] - x0) / (y1 - y0):
                inside = not inside
    return inside


@_jit
def _rings_near(verts, nxt, ebox, rstart, rend, r, q, tol):
    """Whether rings r and q overlap or come within ``tol`` of each other."""
    for e in range(rstart[r], rend[r]):
        for f in range(rstart[q], rend[q]):
            if ebox[e, 0] > ebox[f, 2] + tol or ebox[f, 0] > ebox[e, 2] + tol or \
                    ebox[e, 1] > ebox[f, 3] + tol or ebox[f, 1] > ebox[e, 3] + tol:
                continue
            if _segments_near(verts[e, 0], verts[e, 1], verts[nxt[e], 0], verts[nxt[e], 1],
                              verts[f, 0], verts[f, 1], verts[nxt[f], 0], verts[nxt[f], 1], tol):
                return True
    # no boundaries meet: one ring is inside the other or they are apart
    if rend[r] > rstart[r] and _inside_ring(verts, nxt, rstart[q], rend[q],
                                            verts[rstart[r], 0], verts[rstart[r], 1]):
        return True
    return rend[q] > rstart[q] and _inside_ring(verts, nxt, rstart[r], rend[r],
                                                verts[rstart[q], 0], verts[rstart[q], 1])


@_jit
def _find(parent, i):
    while parent[i] != i:
        parent[i] = parent[parent[i]]
        i = parent[i]
    return i


@_jit
def _counting_order(keys):
    """Indices that sort the small non-negative integers ``keys``, ties in index order (a
    counting sort: linear, and quick to compile, unlike numba's np.argsort)."""
    n = len(keys)
    top = 0
    for i in range(n):
        top = max(top, keys[i] + 1)
    start = np.zeros(top + 1, dtype=np.int64)
    for i in range(n):
        start[keys[i] + 1] += 1
    for k in range(top):
        start[k + 1] += start[k]
    order = np.empty(n, dtype=np.int64)
    for i in range(n):
        order[start[keys[i]]] = i
        start[keys[i]] += 1
    return order


@_jit
def touch_components(verts, nxt, prv, owner, eo, ei, elen, convex, ebox, rstart, rend, pbox, order,
                     tol):
    """Component label of each ring under 'overlaps or comes within tol', transitively. Labels
    are numbered in the order of each component's lowest ring. ``order``: the rings by the low x
    of their bounding box (np.argsort of pbox[:, 0], made by the caller)."""
    n = len(rstart)
    parent = np.arange(n)
    # sweep along x over the bounding boxes
    for a in range(n):
        r = order[a]
        for b in range(a + 1, n):
            q = order[b]
            if pbox[q, 0] > pbox[r, 2] + tol:
                break
            if pbox[q, 1] > pbox[r, 3] + tol or pbox[r, 1] > pbox[q, 3] + tol:
                continue
            if _find(parent, r) == _find(parent, q):
                continue
            if _rings_near(verts, nxt, ebox, rstart, rend, r, q, tol):
                parent[_find(parent, r)] = _find(parent, q)
    labels = np.empty(n, dtype=np.int64)
    first = np.full(n, -1, dtype=np.int64)
    count = 0
    for r in range(n):
        root = _find(parent, r)
        if first[root] < 0:
            first[root] = count
            count += 1
        labels[r] = first[root]
    return labels


#: "No limit" on the visibility tests of astar_steps, typed int64 (see _NO_VERTEX).
_NO_LIMIT = np.int64(-1)


@_jit
def astar_start(verts, nxt, prv, owner, eo, ei, elen, convex, ebox, rstart, rend, pbox, nodes,
                sx, sy, tx, ty, g, f, pred, done, h, to_t, cur):
    """The start of shortest_path's A*: sets its state (g, f, pred, done, h: k + 1 values;
    to_t: k; cur: 2) for astar_steps, which then joins s to the nodes it sees. Returns -2 when s
    sees t directly (no search is needed), else 0."""
    none = np.zeros(0, dtype=np.bool_)
    if not _one_segment(verts, nxt, owner, eo, ei, elen, convex, ebox, rstart, rend, pbox,
                        sx, sy, tx, ty, _NO_VERTEX, _NO_VERTEX, none):
        return -2
    k = len(nodes)
    # positions 0..k-1 are the nodes, k is the target; the start is expanded first
    g[:] = np.inf
    f[:] = np.inf
    pred[:] = -1
    done[:] = False
    to_t[:] = 0  # 0 unknown, 1 sees t with a tangent, 2 does not
    for q in range(k):
        v = nodes[q]
        h[q] = math.hypot(verts[v, 0] - tx, verts[v, 1] - ty)
    h[k] = 0.0
    cur[0] = -2  # -2: joining s to the nodes; -1: choosing the next node; u >= 0: expanding u
    cur[1] = 0   # the next node to look at
    return 0


@_jit
def astar_steps(verts, nxt, prv, owner, eo, ei, elen, convex, ebox, rstart, rend, pbox, nodes,
                sx, sy, tx, ty, g, f, pred, done, h, to_t, cur, max_tests):
    """Go on with the A* that astar_start began, for at most ``max_tests`` visibility tests
    (``_NO_LIMIT``: to the end). Returns what shortest_path returns, or [-3] when it stopped at
    ``max_tests`` (its state, with where it was in ``cur``, is kept: call again to go on)."""
    none = np.zeros(0, dtype=np.bool_)
    k = len(nodes)
    tests = 0
    if cur[0] == -2:
        for q in range(cur[1], k):
            if max_tests >= 0 and tests >= max_tests:
                cur[1] = q
                return np.full(1, -3, dtype=np.int64)
            v = nodes[q]
            x = verts[v, 0]
            y = verts[v, 1]
            if math.hypot(x - sx, y - sy) <= TOL_M or math.hypot(x - tx, y - ty) <= TOL_M:
                done[q] = True  # a node at s or t is s or t itself (no zero-length legs)
                continue
            if _tangent(verts, nxt, prv, v, sx, sy):
                tests += 1
                if not _one_segment(verts, nxt, owner, eo, ei, elen, convex, ebox, rstart, rend,
                                    pbox, sx, sy, x, y, _NO_VERTEX, v, none):
                    g[q] = math.hypot(x - sx, y - sy)
                    f[q] = g[q] + h[q]
        cur[0] = -1
        cur[1] = 0
    while True:
        u = cur[0]
        if u < 0:
            best = np.inf
            for q in range(k + 1):
                if not done[q] and f[q] < best:
                    best = f[q]
                    u = q
            if u < 0:
                return np.full(1, -1, dtype=np.int64)
            if u == k:
                break
            done[u] = True
            cur[0] = u
            cur[1] = 0
        vu = nodes[u]
        xu = verts[vu, 0]
        yu = verts[vu, 1]
        for q in range(cur[1], k):
            if done[q] or q == u:
                continue
            vq = nodes[q]
            xq = verts[vq, 0]
            yq = verts[vq, 1]
            w = math.hypot(xq - xu, yq - yu)
            if g[u] + w >= g[q]:
                continue
            if not (_tangent(verts, nxt, prv, vu, xq, yq) and _tangent(verts, nxt, prv, vq, xu, yu)):
                continue
            if max_tests >= 0 and tests >= max_tests:
                cur[1] = q
                return np.full(1, -3, dtype=np.int64)
            tests += 1
            if _one_segment(verts, nxt, owner, eo, ei, elen, convex, ebox, rstart, rend, pbox,
                            xu, yu, xq, yq, vu, vq, none):
                continue
            g[q] = g[u] + w
            f[q] = g[q] + h[q]
            pred[q] = u
        if not done[k] and g[u] + h[u] < g[k]:
            if to_t[u] == 0:
                sees = _tangent(verts, nxt, prv, vu, tx, ty) and not _one_segment(
                    verts, nxt, owner, eo, ei, elen, convex, ebox, rstart, rend, pbox,
                    tx, ty, xu, yu, _NO_VERTEX, vu, none)
                to_t[u] = 1 if sees else 2
            if to_t[u] == 1:
                g[k] = g[u] + h[u]
                f[k] = g[k]
                pred[k] = u
        cur[0] = -1
        cur[1] = 0
    chain = np.empty(k, dtype=np.int64)
    n = 0
    c = pred[k]
    while c >= 0:
        chain[n] = c
        n += 1
        c = pred[c]
    return chain[:n][::-1].copy()


@_jit
def shortest_path(verts, nxt, prv, owner, eo, ei, elen, convex, ebox, rstart, rend, pbox, nodes,
                  sx, sy, tx, ty):
    """Shortest path s -> t in the reduced visibility graph among ``nodes`` (vertex indices),
    by A* with the straight distance to t as heuristic. Edges are found when their first node
    is expanded, so only the part of the graph the search reaches is tested. An edge joins two
    points that see each other and is tangent to the obstacle at each node end.

    Nodes within TOL_M of s or t are left out: they are s or t.

    Returns the node positions along the path, [-2] when s sees t directly, or [-1] when there
    is no path. (astar_start and astar_steps are the same search in pieces, for a caller that
    looks at the clock between them.)"""
    k = len(nodes)
    g = np.empty(k + 1)
    f = np.empty(k + 1)
    pred = np.empty(k + 1, dtype=np.int64)
    done = np.empty(k + 1, dtype=np.bool_)
    h = np.empty(k + 1)
    to_t = np.empty(k, dtype=np.int8)
    cur = np.empty(2, dtype=np.int64)
    if astar_start(verts, nxt, prv, owner, eo, ei, elen, convex, ebox, rstart, rend, pbox, nodes,
                   sx, sy, tx, ty, g, f, pred, done, h, to_t, cur) == -2:
        return np.full(1, -2, dtype=np.int64)
    return astar_steps(verts, nxt, prv, owner, eo, ei, elen, convex, ebox, rstart, rend, pbox,
                       nodes, sx, sy, tx, ty, g, f, pred, done, h, to_t, cur, _NO_LIMIT)


@_jit
def core_chain(verts, nxt, prv, owner, eo, ei, elen, convex, ebox, rstart, rend, pbox, labels,
               first, members, alt_ok, corner, sx, sy, tx, ty):
    """Core (Algorithm 1) under the touching rule, in one call: the groups (``labels``, with
    ``first``/``members`` from _group_index) that the base line s -> t enters make O_BL; A*
    (shortest_path) among O_BL's rings only. The nodes are the vertices allowed by ``alt_ok``
    that are convex corners of their group's union (union_corner), found when first needed and
    kept in ``corner`` (per vertex: 0 not yet known, 1 a corner, 2 not).

    Returns (the path's vertices as indices into these rings, [-2] when the base line enters
    nothing or [-1] when there is no path; the number of groups in O_BL)."""
    hits = entered(verts, nxt, prv, owner, eo, ei, elen, convex, ebox, rstart, rend, pbox,
                   sx, sy, tx, ty)
    nr = len(rstart)
    group_hit = np.zeros(len(first) - 1, dtype=np.bool_)
    n_groups = 0
    for r in range(nr):
        if hits[r] and not group_hit[labels[r]]:
            group_hit[labels[r]] = True
            n_groups += 1
    if n_groups == 0:
        return np.full(1, -2, dtype=np.int64), 0
    rings = np.empty(nr, dtype=np.int64)  # in increasing order, as RingSet.subset takes them
    m = 0
    for r in range(nr):
        if group_hit[labels[r]]:
            rings[m] = r
            m += 1
    rings = rings[:m]
    v2, n2, p2, o2, eo2, ei2, el2, cv2, eb2, rs2, re2, pb2 = subset_rings(
        verts, nxt, prv, owner, eo, ei, elen, convex, ebox, rstart, rend, pbox, rings)
    # the subset's vertex q is vertex source[q] of these rings
    source = np.empty(len(v2), dtype=np.int64)
    nodes = np.empty(len(v2), dtype=np.int64)
    q = 0
    k = 0
    for a in range(m):
        for v in range(rstart[rings[a]], rend[rings[a]]):
            source[q] = v
            if alt_ok[v]:
                if corner[v] == 0:
                    corner[v] = 1 if union_corner(verts, eo, ei, convex, rstart, rend, pbox, nxt,
                                                  owner, labels, first, members, v, TOL_M) else 2
                if corner[v] == 1:
                    nodes[k] = q
                    k += 1
            q += 1
    chain = shortest_path(v2, n2, p2, o2, eo2, ei2, el2, cv2, eb2, rs2, re2, pb2, nodes[:k],
                          sx, sy, tx, ty)
    if chain[0] < 0:
        return chain, n_groups
    out = np.empty(len(chain), dtype=np.int64)
    for i in range(len(chain)):
        out[i] = source[nodes[chain[i]]]
    return out, n_groups


@_jit
def _cone(eo, ei, k):
    """The obstacle's interior angle at vertex k: the direction of its next edge (radians) and
    the angle from there counter-clockwise to its previous edge."""
    a0 = math.atan2(eo[k, 1], eo[k, 0])
    return a0, (math.atan2(ei[k, 1], ei[k, 0]) - a0) % (2.0 * math.pi)


@_jit
def _group_index(labels):
    """The rings of each group, in increasing order: group g holds rings
    members[first[g]:first[g + 1]]."""
    members = _counting_order(labels)
    ng = labels[members[-1]] + 1 if len(labels) else 0
    first = np.zeros(ng + 1, dtype=np.int64)
    for q in range(len(labels)):
        first[labels[q] + 1] += 1
    for g in range(ng):
        first[g + 1] += first[g]
    return first, members


@_jit
def union_corner(verts, eo, ei, convex, rstart, rend, pbox, nxt, owner, labels, first, members,
                 v, tol):
    """Whether vertex v is a convex corner of the union of its group (``labels``: the group of
    each ring; ``first``/``members``: the rings of each group, from _group_index), so a place
    where a shortest path may bend.

    It is when v is convex in its own ring, lies inside no other ring of the group and on no
    other ring's edge, and where other rings have a vertex at the same point (duplicated or
    nested obstacles), all their interior angles there form one piece of less than 180 degrees;
    of such a shared corner only the copy in the lowest-numbered ring counts.
    """
    if not convex[v]:
        return False
    r = owner[v]
    g = labels[r]
    nq = first[g + 1] - first[g]
    if nq == 1:
        return True  # alone in its group: a convex vertex is a corner
    x = verts[v, 0]
    y = verts[v, 1]
    a0, w0 = _cone(eo, ei, v)
    starts = np.empty(nq)
    widths = np.empty(nq)
    n = 0
    twin = False
    for qi in range(first[g], first[g + 1]):
        q = members[qi]
        if q == r:
            continue
        if x < pbox[q, 0] - tol or x > pbox[q, 2] + tol or y < pbox[q, 1] - tol or \
                y > pbox[q, 3] + tol:
            continue
        same = -1
        for k in range(rstart[q], rend[q]):
            if math.hypot(verts[k, 0] - x, verts[k, 1] - y) <= tol:
                same = k
                break
        if same >= 0:
            if not convex[same]:
                return False
            twin = twin or q < r
            s, w = _cone(eo, ei, same)
            starts[n] = (s - a0) % (2.0 * math.pi)
            widths[n] = w
            n += 1
        elif _near_ring(verts, nxt, rstart[q], rend[q], x, y, tol) or \
                _inside_ring(verts, nxt, rstart[q], rend[q], x, y):
            return False
    # join the other angles to v's own [0, w0], each as it is or one turn back
    lo = 0.0
    hi = w0
    joined = np.zeros(n, dtype=np.bool_)
    grew = True
    while grew:
        grew = False
        for i in range(n):
            if joined[i]:
                continue
            for s in (starts[i], starts[i] - 2.0 * math.pi):
                if s <= hi + TOL_SIN and s + widths[i] >= lo - TOL_SIN:
                    lo = min(lo, s)
                    hi = max(hi, s + widths[i])
                    joined[i] = True
                    grew = True
                    break
    for i in range(n):
        if not joined[i]:
            return False  # the obstacles only touch at v: a pinch, not a corner
    return not twin and hi - lo < math.pi - TOL_SIN


@_jit
def group_corners(verts, nxt, prv, owner, eo, ei, elen, convex, ebox, rstart, rend, pbox, labels,
                  first, members, tol):
    """Bool (n,): union_corner for every vertex."""
    out = np.empty(len(verts), dtype=np.bool_)
    for v in range(len(verts)):
        out[v] = union_corner(verts, eo, ei, convex, rstart, rend, pbox, nxt, owner, labels, first,
                              members, v, tol)
    return out


@_jit
def subset_rings(verts, nxt, prv, owner, eo, ei, elen, convex, ebox, rstart, rend, pbox, rings):
    """RingSet.subset: the rings listed (increasing), renumbered 0..len-1, with their vertex
    arrays and the ring start/end of each, in the order of the kernel arguments."""
    m = len(rings)
    nv = 0
    for a in range(m):
        nv += rend[rings[a]] - rstart[rings[a]]
    v2 = np.empty((nv, 2))
    n2 = np.empty(nv, dtype=np.int64)
    p2 = np.empty(nv, dtype=np.int64)
    o2 = np.empty(nv, dtype=np.int64)
    eo2 = np.empty((nv, 2))
    ei2 = np.empty((nv, 2))
    el2 = np.empty(nv)
    cv2 = np.empty(nv, dtype=np.bool_)
    eb2 = np.empty((nv, 4))
    rs2 = np.empty(m, dtype=np.int64)
    re2 = np.empty(m, dtype=np.int64)
    pb2 = np.empty((m, 4))
    q = 0
    for a in range(m):
        r = rings[a]
        shift = q - rstart[r]
        rs2[a] = q
        for k in range(rstart[r], rend[r]):
            v2[q, 0] = verts[k, 0]
            v2[q, 1] = verts[k, 1]
            n2[q] = nxt[k] + shift
            p2[q] = prv[k] + shift
            o2[q] = a
            eo2[q, 0] = eo[k, 0]
            eo2[q, 1] = eo[k, 1]
            ei2[q, 0] = ei[k, 0]
            ei2[q, 1] = ei[k, 1]
            el2[q] = elen[k]
            cv2[q] = convex[k]
            for c in range(4):
                eb2[q, c] = ebox[k, c]
            q += 1
        re2[a] = q
        for c in range(4):
            pb2[a, c] = pbox[r, c]
    return v2, n2, p2, o2, eo2, ei2, el2, cv2, eb2, rs2, re2, pb2


@_jit
def ring_arrays(coords, ring_idx, n_rings):
    """What RingSet.from_coords derives, in one pass: consecutive repeated vertices and a
    closing vertex are dropped, clockwise rings reversed; then the topology (nxt, prv), edge
    directions and lengths, edge and ring bounding boxes and the convex vertices."""
    n = len(coords)
    keep = np.zeros(n, dtype=np.bool_)
    start = 0
    while start < n:
        end = start
        while end < n and ring_idx[end] == ring_idx[start]:
            end += 1
        first = start
        last = start
        keep[start] = True
        for k in range(start + 1, end):
            if coords[k, 0] != coords[last, 0] or coords[k, 1] != coords[last, 1]:
                keep[k] = True
                last = k
        # a last vertex that repeats the first (after the repeats were dropped)
        if last != first and coords[last, 0] == coords[first, 0] and \
                coords[last, 1] == coords[first, 1]:
            keep[last] = False
        start = end
    m = 0
    for k in range(n):
        if keep[k]:
            m += 1
    verts = np.empty((m, 2))
    owner = np.empty(m, dtype=np.int64)
    q = 0
    for k in range(n):
        if keep[k]:
            verts[q, 0] = coords[k, 0]
            verts[q, 1] = coords[k, 1]
            owner[q] = ring_idx[k]
            q += 1
    nxt = np.empty(m, dtype=np.int64)
    prv = np.empty(m, dtype=np.int64)
    pbox = np.zeros((n_rings, 4))
    start = 0
    while start < m:
        end = start
        while end < m and owner[end] == owner[start]:
            end += 1
        area = 0.0
        for k in range(start, end):
            j = k + 1 if k + 1 < end else start
            area += verts[k, 0] * verts[j, 1] - verts[j, 0] * verts[k, 1]
        if area < 0.0:  # clockwise: reverse in place
            lo = start
            hi = end - 1
            while lo < hi:
                for c in range(2):
                    tmp = verts[lo, c]
                    verts[lo, c] = verts[hi, c]
                    verts[hi, c] = tmp
                lo += 1
                hi -= 1
        r = owner[start]
        pbox[r, 0] = np.inf
        pbox[r, 1] = np.inf
        pbox[r, 2] = -np.inf
        pbox[r, 3] = -np.inf
        for k in range(start, end):
            nxt[k] = k + 1 if k + 1 < end else start
            prv[k] = k - 1 if k > start else end - 1
            pbox[r, 0] = min(pbox[r, 0], verts[k, 0])
            pbox[r, 1] = min(pbox[r, 1], verts[k, 1])
            pbox[r, 2] = max(pbox[r, 2], verts[k, 0])
            pbox[r, 3] = max(pbox[r, 3], verts[k, 1])
        start = end
    eo = np.empty((m, 2))
    ei = np.empty((m, 2))
    elen = np.empty(m)
    ebox = np.empty((m, 4))
    convex = np.empty(m, dtype=np.bool_)
    for k in range(m):
        j = nxt[k]
        p = prv[k]
        dx = verts[j, 0] - verts[k, 0]
        dy = verts[j, 1] - verts[k, 1]
        ln = math.hypot(dx, dy)
        elen[k] = ln
        eo[k, 0] = dx / ln
        eo[k, 1] = dy / ln
        px = verts[p, 0] - verts[k, 0]
        py = verts[p, 1] - verts[k, 1]
        lp = math.hypot(px, py)
        ei[k, 0] = px / lp
        ei[k, 1] = py / lp
        ebox[k, 0] = min(verts[k, 0], verts[j, 0]) - TOL_M
        ebox[k, 1] = min(verts[k, 1], verts[j, 1]) - TOL_M
        ebox[k, 2] = max(verts[k, 0], verts[j, 0]) + TOL_M
        ebox[k, 3] = max(verts[k, 1], verts[j, 1]) + TOL_M
        convex[k] = eo[k, 0] * ei[k, 1] - eo[k, 1] * ei[k, 0] > TOL_SIN
    return verts, owner, nxt, prv, eo, ei, elen, ebox, pbox, convex


@_jit
def _times(x, y, m):
    """The row vector (x, y) times the 2 x 2 matrix m."""
    return x * m[0, 0] + y * m[1, 0], x * m[0, 1] + y * m[1, 1]


@_jit
def oblique_sections(verts, offsets, base, top, convex, o, g, m, rot):
    """Cross-sections of prisms with the plane z = o[2] + g . (xy - o[:2]) (see
    planner.sections): footprints wholly in [base, top] as they are, convex ones clipped to the
    strip where the plane's height is in [base, top]; both mapped to plane coordinates by m.

    Returns (coords (n, 2), ring number of each vertex, source prism of each ring, the prisms
    partly cut whose footprint is not convex: left to shapely). Rings come in the order of the
    numpy code: whole footprints, then the clipped ones by vertex count, then prism index."""
    n = len(base)
    ox = o[0]
    oy = o[1]
    gn = math.hypot(g[0], g[1])
    rot_t = np.ascontiguousarray(rot.T)
    full = np.zeros(n, dtype=np.bool_)
    part = np.zeros(n, dtype=np.bool_)
    total = 0
    for i in range(n):
        zmin = np.inf
        zmax = -np.inf
        for k in range(offsets[i], offsets[i + 1]):
            z = o[2] + (verts[k, 0] - ox) * g[0] + (verts[k, 1] - oy) * g[1]
            zmin = min(zmin, z)
            zmax = max(zmax, z)
        if zmax > base[i] and zmin < top[i]:
            if zmin >= base[i] and zmax <= top[i]:
                full[i] = True
            else:
                part[i] = True
            total += 3 * (offsets[i + 1] - offsets[i])
    coords = np.empty((total, 2))
    ring = np.empty(total, dtype=np.int64)
    src = np.empty(n, dtype=np.int64)
    nv = 0
    nr = 0
    for i in range(n):
        if full[i]:
            for k in range(offsets[i], offsets[i + 1]):
                coords[nv, 0], coords[nv, 1] = _times(verts[k, 0] - ox, verts[k, 1] - oy, m)
                ring[nv] = nr
                nv += 1
            src[nr] = i
            nr += 1
    counts = offsets[1:] - offsets[:-1]
    n_cand = 0
    most = 0
    for i in range(n):
        if part[i] and convex[i]:
            n_cand += 1
            most = max(most, counts[i])
    cand = np.empty(n_cand, dtype=np.int64)
    c = 0
    for i in range(n):
        if part[i] and convex[i]:
            cand[c] = i
            c += 1
    cand = cand[_counting_order(counts[cand])]
    qr = np.empty((most, 2))
    out = np.empty((3 * most, 2))
    for i in cand:
        lo = (base[i] - o[2]) / gn
        hi = (top[i] - o[2]) / gn
        kk = counts[i]
        for a in range(kk):
            qr[a, 0], qr[a, 1] = _times(verts[offsets[i] + a, 0] - ox,
                                        verts[offsets[i] + a, 1] - oy, rot)
        c = 0
        for a in range(kk):
            b = a + 1 if a + 1 < kk else 0
            y0 = qr[a, 1]
            y1 = qr[b, 1]
            if lo <= y0 <= hi:
                out[c, 0] = qr[a, 0]
                out[c, 1] = y0
                c += 1
            dy = y1 - y0
            t_lo = (lo - y0) / dy if (y0 - lo) * (y1 - lo) < 0 else np.inf
            t_hi = (hi - y0) / dy if (y0 - hi) * (y1 - hi) < 0 else np.inf
            for t in (min(t_lo, t_hi), max(t_lo, t_hi)):
                if t != np.inf:
                    out[c, 0] = qr[a, 0] + t * (qr[b, 0] - qr[a, 0])
                    out[c, 1] = y0 + t * dy
                    c += 1
        if c < 3:
            continue
        for a in range(c):
            # back to ground axes (rot is orthogonal: its inverse is its transpose), then into
            # the plane
            x, y = _times(out[a, 0], out[a, 1], rot_t)
            coords[nv, 0], coords[nv, 1] = _times(x, y, m)
            ring[nv] = nr
            nv += 1
        src[nr] = i
        nr += 1
    rest = np.empty(n, dtype=np.int64)
    nrest = 0
    for i in range(n):
        if part[i] and not convex[i]:
            rest[nrest] = i
            nrest += 1
    return coords[:nv], ring[:nv], src[:nr], rest[:nrest]
