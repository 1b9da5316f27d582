"""The planner's geometry kernels (2D visibility and search, 3D segments against prisms, the
taut solver): one implementation of each operation, compiled by numba or run as plain Python.

A plan calls the visibility test a few thousand times on small inputs, so the geometry is written
as loops over scalars, which numba compiles to machine code. The operations (the fields of
:class:`Kernels`):

- ``ring_arrays`` / ``subset_rings``: the arrays of a set of polygon rings (:class:`RingArrays`);
- ``blocked`` / ``entered``: whether segments enter an obstacle (visibility), and which obstacles
  a segment enters (Core's O_BL);
- ``touch_components`` / ``group_index`` / ``group_corners``: the groups of touching or
  overlapping obstacles (:class:`Groups`), and which vertices are convex corners of their group's
  union (the only places where a shortest path bends: the nodes);
- ``shortest_path``: A* in the reduced visibility graph among given nodes, testing only the edges
  it reaches (``search_state`` / ``astar_start`` / ``astar_steps``: the same search in pieces,
  between which a caller looks at the clock);
- ``core_chain``: Core (Algorithm 1) under the touching rule in one call: O_BL, its nodes, A*;
- ``oblique_sections``: the cross-sections of prisms with a non-vertical plane (whole footprints
  and clipped convex ones; :mod:`planner.sections` leaves the rest to shapely);
- ``prisms_blocked``: whether 3D segments pass through prisms (the free-space test of the 3D
  shortening pass, :mod:`planner.taut`, and of the benchmarks' reference and peers);
- ``taut_solve``: the shortest polyline whose vertices slide along given segments (the bends of
  a 3D path along the obstacle edges they wrap).

Visibility. A segment is blocked by an obstacle when it enters its interior: it crosses an edge
properly, passes through a vertex into the interior angle there, or leaves one of its own
endpoint vertices into that vertex's interior angle (a diagonal). Points within ``TOL_M`` of a
line count as on it. Running along an edge or touching a vertex is not entering.

Seams: obstacles that touch exactly. The rule above is applied to each obstacle on its own, so a
segment may run along a wall that two obstacles share, or pass through a point where two meet:
it enters neither interior. That is the rule :mod:`planner.verify` applies at clearance 0 (only
an obstacle's open interior is a collision, per obstacle), so such a path is never one it
rejects. With any clearance or margin (``PlannerConfig.margin_m`` is 1 cm by default) obstacles
that touch have cross-sections that overlap by twice that, so no seam is left between them; a
seam between inflated sections only arises where two raw obstacles are exactly twice the
inflation apart, and a path along it keeps exactly the inflation from both. The nodes are the
convex corners of each group's union, so a path may cross a seam as one straight leg but never
bends on one (a vertex two obstacles share is no node). Only with clearance and margin both 0
can a seam be flown, e.g. between row houses.

Backends (:func:`load`). The functions of this module are plain Python: ``"python"`` runs them as
they are; ``"compiled"`` runs the same functions compiled by numba (each compiled with the
compiled versions of the others as its globals); ``"auto"`` is compiled where numba loads and
Python elsewhere (with a warning when numba is installed but does not load). There is no second
implementation: the tests run both backends against independent oracles.

Compiled code is cached on disk (``cache=True``): the first run on a machine compiles for 10 to
30 s on a 2-core x86 machine (more on a small ARM board), later runs load it in under a second;
:func:`planner.warm_up` does either before a plan is timed. Every helper is called with one set
of argument types (no literal constants, no read-only or transposed arrays: the structs hold
C-contiguous, writeable float64, int64 and bool arrays), so that each is compiled once, and
numba's own sorts are not used (they cost seconds of compiling). In compiled code, reading an
array out of a struct costs a reference count (an atomic operation) each time: the kernels read
the fields they use into locals once, and the helpers called per edge, per node pair or per
visibility test take those arrays, not the structs (passing the structs made plans about 1.5
times slower).
"""

from __future__ import annotations

import functools
import logging
import math
import types
from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .errors import ConfigError

__all__ = ["BACKENDS", "TOL_M", "TOL_SIN", "CorePath", "Groups", "Kernels", "PlaneCut",
           "PrismArrays", "RingArrays", "Search", "SectionCoords", "kernel_array", "load"]

#: Points closer than this (metres) to a line count as on it.
TOL_M = 1e-7
#: Sine tolerance of the angle tests at vertices.
TOL_SIN = 1e-10

#: The values of ``PlannerConfig.kernels``.
BACKENDS = ("auto", "compiled", "python")

#: "No vertex" for a segment end, typed int64 (a literal -1 would compile the helpers that take
#: it once more, for that constant).
_NO_VERTEX = np.int64(-1)
#: "No limit" on the visibility tests of astar_steps, typed int64 (see _NO_VERTEX).
NO_LIMIT = np.int64(-1)


def kernel_array(x: np.ndarray, dtype) -> np.ndarray:
    """``x`` as a C-contiguous, writeable array of ``dtype``, the one layout the compiled kernels
    are compiled for: ``x`` itself where it is one (np.require costs microseconds even then,
    and a plan makes thousands of these), else a copy."""
    if x.dtype == dtype and x.flags.c_contiguous and x.flags.writeable:
        return x
    return np.require(x, dtype=dtype, requirements=("C", "W"))


# -- the structs ------------------------------------------------------------------------------

class RingArrays(NamedTuple):
    """Counter-clockwise polygon rings, vertex-indexed, vertices grouped by ring in ring order.

    Vertex k: ``verts[k]`` (n, 2) its position; ``nxt[k]`` / ``prv[k]`` the next and previous
    vertex on its ring; ``owner[k]`` its ring; ``convex[k]`` whether its polygon is convex there
    (turns left by more than TOL_SIN: a candidate bend). Edge k runs from vertex k to ``nxt[k]``:
    ``eo[k]`` its unit direction, ``elen[k]`` its length, ``ebox[k]`` its bounding box
    (xmin, ymin, xmax, ymax) grown by TOL_M; ``ei[k]`` is the unit direction from vertex k to
    ``prv[k]``. Ring r holds vertices ``rstart[r]:rend[r]`` (none for an empty ring) and has the
    bounding box ``pbox[r]`` (zeros for an empty ring).
    """

    verts: np.ndarray
    nxt: np.ndarray
    prv: np.ndarray
    owner: np.ndarray
    convex: np.ndarray
    eo: np.ndarray
    ei: np.ndarray
    elen: np.ndarray
    ebox: np.ndarray
    rstart: np.ndarray
    rend: np.ndarray
    pbox: np.ndarray


class Groups(NamedTuple):
    """Groups of rings: ``labels[r]`` the group of ring r (numbered in the order of each group's
    lowest ring); group g holds rings ``members[first[g]:first[g + 1]]``, in increasing order."""

    labels: np.ndarray
    first: np.ndarray
    members: np.ndarray


class Search(NamedTuple):
    """The state of one A* over k nodes (positions 0..k-1) and the target (position k):
    ``g`` / ``f`` cost so far and estimate, ``pred`` predecessor, ``done`` expanded, ``h`` the
    heuristic (k + 1 each); ``to_t`` whether node q sees the target (0 unknown, 1 yes, 2 no; k);
    ``cur`` where the search is (2: see astar_steps)."""

    g: np.ndarray
    f: np.ndarray
    pred: np.ndarray
    done: np.ndarray
    h: np.ndarray
    to_t: np.ndarray
    cur: np.ndarray


class CorePath(NamedTuple):
    """Core's result: ``chain`` the path's vertices (indices into the rings; [-2] when the base
    line enters nothing, [-1] when there is no path); ``n_groups`` the groups in O_BL."""

    chain: np.ndarray
    n_groups: int


class PrismArrays(NamedTuple):
    """Prisms: footprint i is ``verts[offsets[i]:offsets[i + 1]]`` (counter-clockwise), from
    ``base[i]`` to ``top[i]``; ``convex[i]`` whether the footprint is convex."""

    verts: np.ndarray
    offsets: np.ndarray
    base: np.ndarray
    top: np.ndarray
    convex: np.ndarray


class PlaneCut(NamedTuple):
    """A non-vertical plane over the ground: its height is
    ``origin[2] + slope . (xy - origin[:2])``; ``to_plane`` (2, 2) maps ground offsets from
    ``origin[:2]`` (row vectors) to plane coordinates; ``rot`` (2, 2, orthogonal) maps them to
    (level line, slope line) axes."""

    origin: np.ndarray
    slope: np.ndarray
    to_plane: np.ndarray
    rot: np.ndarray


class SectionCoords(NamedTuple):
    """oblique_sections' result: ``coords`` (n, 2) the rings' vertices in plane coordinates,
    ``ring`` the ring of each vertex, ``source`` the prism of each ring, ``rest`` the prisms partly
    cut whose footprint is not convex (not cut here)."""

    coords: np.ndarray
    ring: np.ndarray
    source: np.ndarray
    rest: np.ndarray


# -- the kernels ------------------------------------------------------------------------------

#: The names of this module's kernels, in definition order (see _compile).
_KERNELS: list[str] = []


def _kernel(fn):
    """Mark a function as a kernel: it stays plain Python here, and :func:`load` compiles it."""
    _KERNELS.append(fn.__name__)
    return fn


@_kernel
def _enters(eo, ei, convex, v, dx, dy):
    """Whether the segment (dx, dy) from vertex v points strictly into its obstacle: by more
    than TOL_SIN in angle and with its far end more than TOL_M from the lines of both edges at v,
    so that a segment along an edge to within TOL_M does not enter."""
    ln = math.hypot(dx, dy)
    if ln == 0.0:
        return False  # a zero-length segment enters nothing
    thr = max(TOL_SIN, TOL_M / ln)
    s1 = (eo[v, 0] * dy - eo[v, 1] * dx) / ln  # sine of the angle from eo to d
    s2 = (dx * ei[v, 1] - dy * ei[v, 0]) / ln  # sine of the angle from d to ei
    if convex[v]:
        return s1 > thr and s2 > thr
    # at a reflex vertex the exterior is the cone from ei to eo (less than 180 degrees)
    return s2 > thr or s1 > thr


@_kernel
def _edge_blocks(verts, eo, ei, elen, convex, e, ax, ay, dx, dy, ld):
    """Whether the segment from (ax, ay) along (dx, dy) (length ld, never 0) enters the
    obstacle through edge e: a proper crossing, or passing through e's start vertex into the
    interior angle there, or leaving it there into the interior angle when the vertex is at an
    end of the segment (an end that is a vertex of another ring at the same point, a duplicate
    or nested obstacle's, or no vertex but within TOL_M of one)."""
    r0x = verts[e, 0] - ax
    r0y = verts[e, 1] - ay
    eux = eo[e, 0]
    euy = eo[e, 1]
    dxe = dx * euy - dy * eux
    # signed distances of the edge's ends from the segment's line
    o1 = (dx * r0y - dy * r0x) / ld
    o2 = o1 + dxe * elen[e] / ld
    on_line = abs(o1) <= TOL_M
    if not (o1 * o2 < 0.0 or on_line):
        return False
    o3 = euy * r0x - eux * r0y  # the segment's ends from the edge's line
    o4 = o3 - dxe
    if ((o1 > TOL_M and o2 < -TOL_M) or (o1 < -TOL_M and o2 > TOL_M)) and \
            ((o3 > TOL_M and o4 < -TOL_M) or (o3 < -TOL_M and o4 > TOL_M)):
        return True
    if on_line:
        t = (r0x * dx + r0y * dy) / (ld * ld)
        tol_t = TOL_M / ld
        if tol_t < t < 1.0 - tol_t:
            return _enters(eo, ei, convex, e, dx, dy) or _enters(eo, ei, convex, e, -dx, -dy)
        if abs(t) <= tol_t:  # the vertex is at the segment's start
            return _enters(eo, ei, convex, e, dx, dy)
        if abs(t - 1.0) <= tol_t:  # at its end
            return _enters(eo, ei, convex, e, -dx, -dy)
    return False


@_kernel
def _point_segment_distance(px, py, x0, y0, x1, y1):
    ex = x1 - x0
    ey = y1 - y0
    l2 = ex * ex + ey * ey
    t = 0.0 if l2 == 0.0 else ((px - x0) * ex + (py - y0) * ey) / l2
    t = min(1.0, max(0.0, t))
    return math.hypot(px - x0 - t * ex, py - y0 - t * ey)


@_kernel
def _near_ring(verts, nxt, lo, hi, px, py, tol):
    """Whether (px, py) lies within ``tol`` of the boundary of the ring of vertices lo..hi-1."""
    for k in range(lo, hi):
        f = nxt[k]
        if _point_segment_distance(px, py, verts[k, 0], verts[k, 1], verts[f, 0],
                                   verts[f, 1]) <= tol:
            return True
    return False


@_kernel
def _inside_ring(verts, nxt, lo, hi, px, py):
    """Whether (px, py) lies inside the ring of vertices lo..hi-1 (even-odd rule; a point on it
    may fall either way)."""
    inside = False
    for k in range(lo, hi):
        y0 = verts[k, 1]
        y1 = verts[nxt[k], 1]
        if (y0 > py) != (y1 > py):
            x0 = verts[k, 0]
            if px < x0 + (py - y0) * (verts[nxt[k], 0] - x0) / (y1 - y0):
                inside = not inside
    return inside


@_kernel
def _deep_inside(verts, nxt, lo, hi, px, py):
    """Whether (px, py) lies inside the ring of vertices lo..hi-1 and farther than TOL_M from
    its boundary."""
    return not _near_ring(verts, nxt, lo, hi, px, py, TOL_M) and \
        _inside_ring(verts, nxt, lo, hi, px, py)


@_kernel
def _midpoint_inside(verts, nxt, rstart, rend, pbox, ax, ay, bx, by, hits):
    """Whether the midpoint of the segment lies inside a ring, farther than TOL_M from its
    boundary. With ``hits`` empty: return at the first such ring; otherwise mark in ``hits``
    every such ring not marked yet and return whether any."""
    collect = len(hits) > 0
    mx = 0.5 * (ax + bx)
    my = 0.5 * (ay + by)
    found = False
    for q in range(len(rstart)):
        if rend[q] <= rstart[q]:
            continue
        if not (pbox[q, 0] < mx < pbox[q, 2] and pbox[q, 1] < my < pbox[q, 3]):
            continue
        if collect and hits[q]:
            continue
        if _deep_inside(verts, nxt, rstart[q], rend[q], mx, my):
            if not collect:
                return True
            found = True
            hits[q] = True
    return found


@_kernel
def _one_segment(verts, nxt, owner, convex, eo, ei, elen, ebox, rstart, rend, pbox, ax, ay, bx,
                 by, va, vb, hits):
    """Test one segment against every edge of the rings whose arrays are given (bounding boxes
    first). ``va`` / ``vb``: the vertex index of an end, or -1.

    With ``hits`` empty: return at the first way in (True) or False. Otherwise mark in ``hits``
    every ring the segment enters and return whether any.

    (It takes the arrays, not the RingArrays: a field read from a struct costs a reference
    count, and this is called once per visibility test.)"""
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
    # a segment between two points that are not vertices can lie wholly inside a polygon
    if va < 0 and vb < 0 and _midpoint_inside(verts, nxt, rstart, rend, pbox, ax, ay, bx, by,
                                              hits):
        found = True
    return found


@_kernel
def blocked(r, a, b, ia, ib):
    """Bool (m,): whether segment a[i] -> b[i] enters an obstacle of the rings ``r``.
    ``ia`` / ``ib`` (int64 (m,)): the vertex index of an end that is a vertex of ``r``, or -1,
    so that a segment leaving a vertex into its own obstacle (a diagonal) is caught. An end may
    lie on another ring too (at a vertex of it, on an edge, inside it): leaving into it is
    entering it."""
    m = len(a)
    out = np.zeros(m, dtype=np.bool_)
    none = np.zeros(0, dtype=np.bool_)
    verts = r.verts
    nxt = r.nxt
    owner = r.owner
    convex = r.convex
    eo = r.eo
    ei = r.ei
    elen = r.elen
    ebox = r.ebox
    rstart = r.rstart
    rend = r.rend
    pbox = r.pbox
    for i in range(m):
        out[i] = _one_segment(verts, nxt, owner, convex, eo, ei, elen, ebox, rstart, rend, pbox,
                              a[i, 0], a[i, 1], b[i, 0], b[i, 1], ia[i], ib[i], none)
        if not out[i] and (ia[i] >= 0 or ib[i] >= 0):
            # _one_segment leaves out the midpoint test for a segment from a vertex: in the
            # searches such an end is a node, which lies inside no ring. Here it may lie inside
            # another ring, and the segment wholly in it.
            out[i] = _midpoint_inside(verts, nxt, rstart, rend, pbox, a[i, 0], a[i, 1],
                                      b[i, 0], b[i, 1], none)
    return out


@_kernel
def entered(r, ax, ay, bx, by):
    """Bool (n_rings,): the rings that the segment (ax, ay) -> (bx, by) enters (its ends are
    not vertices)."""
    hits = np.zeros(max(1, len(r.rstart)), dtype=np.bool_)
    if len(r.rstart) == 0:
        return hits[:0]
    _one_segment(r.verts, r.nxt, r.owner, r.convex, r.eo, r.ei, r.elen, r.ebox, r.rstart, r.rend,
                 r.pbox, ax, ay, bx, by, _NO_VERTEX, _NO_VERTEX, hits)
    return hits


#: The tangent test's tolerance (metres): ten times ``TOL_M``. It only prunes edges (each
#: edge it keeps is still tested for visibility), so it errs on keeping them: a segment that
#: passes within ``TOL_M`` of a vertex counts as passing through it, and the edge that bends
#: there instead, nearly along the ring edge, must not be pruned as crossing it.
_TANGENT_TOL_M = 10.0 * TOL_M


@_kernel
def _tangent(verts, nxt, prv, v, ox, oy):
    """Whether the line from vertex v to (ox, oy) keeps both ring neighbours of v on one side
    (within ``_TANGENT_TOL_M``): only such edges can be on a shortest path."""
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
    tol = _TANGENT_TOL_M
    return not ((o1 > tol and o2 < -tol) or (o1 < -tol and o2 > tol))


@_kernel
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


@_kernel
def _rings_near(r, p, q, tol):
    """Whether rings p and q overlap or come within ``tol`` of each other."""
    verts = r.verts
    nxt = r.nxt
    ebox = r.ebox
    p0 = r.rstart[p]
    p1 = r.rend[p]
    q0 = r.rstart[q]
    q1 = r.rend[q]
    for e in range(p0, p1):
        for f in range(q0, q1):
            if ebox[e, 0] > ebox[f, 2] + tol or ebox[f, 0] > ebox[e, 2] + tol or \
                    ebox[e, 1] > ebox[f, 3] + tol or ebox[f, 1] > ebox[e, 3] + tol:
                continue
            if _segments_near(verts[e, 0], verts[e, 1], verts[nxt[e], 0], verts[nxt[e], 1],
                              verts[f, 0], verts[f, 1], verts[nxt[f], 0], verts[nxt[f], 1], tol):
                return True
    # no boundaries meet: one ring is inside the other or they are apart
    if p1 > p0 and _inside_ring(verts, nxt, q0, q1, verts[p0, 0], verts[p0, 1]):
        return True
    return q1 > q0 and _inside_ring(verts, nxt, p0, p1, verts[q0, 0], verts[q0, 1])


@_kernel
def _find(parent, i):
    while parent[i] != i:
        parent[i] = parent[parent[i]]
        i = parent[i]
    return i


@_kernel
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


@_kernel
def touch_components(r, order, tol):
    """Int64 (n_rings,): the group of each ring under 'overlaps or comes within tol',
    transitively, numbered in the order of each group's lowest ring. ``order``: the rings by the
    low x of their bounding box (np.argsort of pbox[:, 0], made by the caller)."""
    n = len(r.rstart)
    pbox = r.pbox
    parent = np.arange(n)
    # sweep along x over the bounding boxes
    for a in range(n):
        p = order[a]
        for b in range(a + 1, n):
            q = order[b]
            if pbox[q, 0] > pbox[p, 2] + tol:
                break
            if pbox[q, 1] > pbox[p, 3] + tol or pbox[p, 1] > pbox[q, 3] + tol:
                continue
            if _find(parent, p) == _find(parent, q):
                continue
            if _rings_near(r, p, q, tol):
                parent[_find(parent, p)] = _find(parent, q)
    labels = np.empty(n, dtype=np.int64)
    first = np.full(n, -1, dtype=np.int64)
    count = 0
    for p in range(n):
        root = _find(parent, p)
        if first[root] < 0:
            first[root] = count
            count += 1
        labels[p] = first[root]
    return labels


@_kernel
def group_index(labels):
    """The :class:`Groups` of ``labels`` (int64, each group numbered by its lowest ring)."""
    members = _counting_order(labels)
    ng = labels[members[-1]] + 1 if len(labels) else 0
    first = np.zeros(ng + 1, dtype=np.int64)
    for q in range(len(labels)):
        first[labels[q] + 1] += 1
    for g in range(ng):
        first[g + 1] += first[g]
    return Groups(labels, first, members)


@_kernel
def _cone(eo, ei, k):
    """The obstacle's interior angle at vertex k: the direction of its next edge (radians) and
    the angle from there counter-clockwise to its previous edge."""
    a0 = math.atan2(eo[k, 1], eo[k, 0])
    return a0, (math.atan2(ei[k, 1], ei[k, 0]) - a0) % (2.0 * math.pi)


@_kernel
def union_corner(verts, nxt, owner, convex, eo, ei, rstart, rend, pbox, labels, first, members,
                 v, tol):
    """Whether vertex v is a convex corner of the union of its group, so a place where a
    shortest path may bend (a node).

    It is when v is convex in its own ring, lies inside no other ring of the group and on no
    other ring's edge, and where other rings have a vertex at the same point (duplicated or
    nested obstacles), all their interior angles there form one piece of less than 180 degrees;
    of such a shared corner only the copy in the lowest-numbered ring counts.

    (It takes the arrays of the RingArrays and the Groups: it is called once per vertex.)
    """
    if not convex[v]:
        return False
    q0 = owner[v]
    g = labels[q0]
    lo_m = first[g]
    hi_m = first[g + 1]
    if hi_m - lo_m == 1:
        return True  # alone in its group: a convex vertex is a corner
    x = verts[v, 0]
    y = verts[v, 1]
    a0, w0 = _cone(eo, ei, v)
    starts = np.empty(hi_m - lo_m)
    widths = np.empty(hi_m - lo_m)
    n = 0
    twin = False
    for qi in range(lo_m, hi_m):
        q = members[qi]
        if q == q0:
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
            twin = twin or q < q0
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


@_kernel
def group_corners(r, groups, tol):
    """Bool (n,): union_corner for every vertex."""
    verts = r.verts
    nxt = r.nxt
    owner = r.owner
    convex = r.convex
    eo = r.eo
    ei = r.ei
    rstart = r.rstart
    rend = r.rend
    pbox = r.pbox
    labels = groups.labels
    first = groups.first
    members = groups.members
    out = np.empty(len(verts), dtype=np.bool_)
    for v in range(len(verts)):
        out[v] = union_corner(verts, nxt, owner, convex, eo, ei, rstart, rend, pbox, labels,
                              first, members, v, tol)
    return out


@_kernel
def search_state(k):
    """A :class:`Search` for k nodes (its values are set by astar_start)."""
    return Search(np.empty(k + 1), np.empty(k + 1), np.empty(k + 1, dtype=np.int64),
                  np.empty(k + 1, dtype=np.bool_), np.empty(k + 1), np.empty(k, dtype=np.int8),
                  np.empty(2, dtype=np.int64))


@_kernel
def astar_start(r, nodes, sx, sy, tx, ty, st):
    """The start of shortest_path's A*: sets its state ``st`` (a search_state of len(nodes))
    for astar_steps, which then joins s to the nodes it sees. Returns -2 when s sees t directly
    (no search is needed), else 0."""
    none = np.zeros(0, dtype=np.bool_)
    if not _one_segment(r.verts, r.nxt, r.owner, r.convex, r.eo, r.ei, r.elen, r.ebox, r.rstart,
                        r.rend, r.pbox, sx, sy, tx, ty, _NO_VERTEX, _NO_VERTEX, none):
        return -2
    k = len(nodes)
    # positions 0..k-1 are the nodes, k is the target; the start is expanded first
    st.g[:] = np.inf
    st.f[:] = np.inf
    st.pred[:] = -1
    st.done[:] = False
    st.to_t[:] = 0
    verts = r.verts
    h = st.h
    for q in range(k):
        v = nodes[q]
        h[q] = math.hypot(verts[v, 0] - tx, verts[v, 1] - ty)
    h[k] = 0.0
    st.cur[0] = -2  # -2: joining s to the nodes; -1: choosing the next node; u >= 0: expanding u
    st.cur[1] = 0   # the next node to look at
    return 0


@_kernel
def astar_steps(r, nodes, sx, sy, tx, ty, st, max_tests):
    """Go on with the A* that astar_start began, for at most ``max_tests`` visibility tests
    (``NO_LIMIT``: to the end). Returns what shortest_path returns, or [-3] when it stopped at
    ``max_tests`` (its state, with where it was in ``st.cur``, is kept: call again to go on)."""
    none = np.zeros(0, dtype=np.bool_)
    verts = r.verts
    nxt = r.nxt
    prv = r.prv
    owner = r.owner
    convex = r.convex
    eo = r.eo
    ei = r.ei
    elen = r.elen
    ebox = r.ebox
    rstart = r.rstart
    rend = r.rend
    pbox = r.pbox
    g = st.g
    f = st.f
    pred = st.pred
    done = st.done
    h = st.h
    to_t = st.to_t
    cur = st.cur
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
                if not _one_segment(verts, nxt, owner, convex, eo, ei, elen, ebox, rstart, rend,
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
            if not (_tangent(verts, nxt, prv, vu, xq, yq) and
                    _tangent(verts, nxt, prv, vq, xu, yu)):
                continue
            if max_tests >= 0 and tests >= max_tests:
                cur[1] = q
                return np.full(1, -3, dtype=np.int64)
            tests += 1
            if _one_segment(verts, nxt, owner, convex, eo, ei, elen, ebox, rstart, rend, pbox,
                            xu, yu, xq, yq, vu, vq, none):
                continue
            g[q] = g[u] + w
            f[q] = g[q] + h[q]
            pred[q] = u
        if not done[k] and g[u] + h[u] < g[k]:
            if to_t[u] == 0:
                sees = _tangent(verts, nxt, prv, vu, tx, ty) and \
                    not _one_segment(verts, nxt, owner, convex, eo, ei, elen, ebox, rstart,
                                     rend, pbox, tx, ty, xu, yu, _NO_VERTEX, vu, none)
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


@_kernel
def shortest_path(r, nodes, sx, sy, tx, ty):
    """Shortest path s -> t in the reduced visibility graph among ``nodes`` (int64 vertex
    indices of ``r``), by A* with the straight distance to t as heuristic. Edges are found when
    their first node is expanded, so only the part of the graph the search reaches is tested. An
    edge joins two points that see each other and is tangent to the obstacle at each node end.

    Nodes within TOL_M of s or t are left out: they are s or t.

    Returns the node positions along the path, [-2] when s sees t directly, or [-1] when there
    is no path. (astar_start and astar_steps are the same search in pieces, for a caller that
    looks at the clock between them.)"""
    st = search_state(len(nodes))
    if astar_start(r, nodes, sx, sy, tx, ty, st) == -2:
        return np.full(1, -2, dtype=np.int64)
    return astar_steps(r, nodes, sx, sy, tx, ty, st, NO_LIMIT)


@_kernel
def subset_rings(r, rings):
    """The rings listed (int64, increasing), renumbered 0..len-1."""
    verts = r.verts
    nxt = r.nxt
    prv = r.prv
    convex = r.convex
    eo = r.eo
    ei = r.ei
    elen = r.elen
    ebox = r.ebox
    rstart = r.rstart
    rend = r.rend
    pbox = r.pbox
    m = len(rings)
    nv = 0
    for a in range(m):
        nv += rend[rings[a]] - rstart[rings[a]]
    v2 = np.empty((nv, 2))
    n2 = np.empty(nv, dtype=np.int64)
    p2 = np.empty(nv, dtype=np.int64)
    o2 = np.empty(nv, dtype=np.int64)
    cv2 = np.empty(nv, dtype=np.bool_)
    eo2 = np.empty((nv, 2))
    ei2 = np.empty((nv, 2))
    el2 = np.empty(nv)
    eb2 = np.empty((nv, 4))
    rs2 = np.empty(m, dtype=np.int64)
    re2 = np.empty(m, dtype=np.int64)
    pb2 = np.empty((m, 4))
    q = 0
    for a in range(m):
        p = rings[a]
        shift = q - rstart[p]
        rs2[a] = q
        for k in range(rstart[p], rend[p]):
            v2[q, 0] = verts[k, 0]
            v2[q, 1] = verts[k, 1]
            n2[q] = nxt[k] + shift
            p2[q] = prv[k] + shift
            o2[q] = a
            cv2[q] = convex[k]
            eo2[q, 0] = eo[k, 0]
            eo2[q, 1] = eo[k, 1]
            ei2[q, 0] = ei[k, 0]
            ei2[q, 1] = ei[k, 1]
            el2[q] = elen[k]
            for c in range(4):
                eb2[q, c] = ebox[k, c]
            q += 1
        re2[a] = q
        for c in range(4):
            pb2[a, c] = pbox[p, c]
    return RingArrays(v2, n2, p2, o2, cv2, eo2, ei2, el2, eb2, rs2, re2, pb2)


@_kernel
def core_chain(r, groups, alt_ok, corner, sx, sy, tx, ty):
    """Core (Algorithm 1) under the touching rule, in one call: the groups that the base line
    s -> t enters make O_BL; A* (shortest_path) among O_BL's rings only. The nodes are the
    vertices allowed by ``alt_ok`` (bool (n,)) that are convex corners of their group's union
    (union_corner), found when first needed and kept in ``corner`` (int8 (n,): 0 not yet known,
    1 a corner, 2 not).

    Returns a :class:`CorePath` (its chain indexes these rings)."""
    hits = entered(r, sx, sy, tx, ty)
    labels = groups.labels
    nr = len(r.rstart)
    group_hit = np.zeros(len(groups.first) - 1, dtype=np.bool_)
    n_groups = 0
    for q in range(nr):
        if hits[q] and not group_hit[labels[q]]:
            group_hit[labels[q]] = True
            n_groups += 1
    if n_groups == 0:
        return CorePath(np.full(1, -2, dtype=np.int64), n_groups)
    rings = np.empty(nr, dtype=np.int64)  # in increasing order, as subset_rings takes them
    m = 0
    for q in range(nr):
        if group_hit[labels[q]]:
            rings[m] = q
            m += 1
    rings = rings[:m]
    sub = subset_rings(r, rings)
    # the subset's vertex q is vertex source[q] of these rings
    nv = len(sub.verts)
    source = np.empty(nv, dtype=np.int64)
    nodes = np.empty(nv, dtype=np.int64)
    verts = r.verts
    nxt = r.nxt
    owner = r.owner
    convex = r.convex
    eo = r.eo
    ei = r.ei
    rstart = r.rstart
    rend = r.rend
    pbox = r.pbox
    first = groups.first
    members = groups.members
    q = 0
    k = 0
    for a in range(m):
        for v in range(rstart[rings[a]], rend[rings[a]]):
            source[q] = v
            if alt_ok[v]:
                if corner[v] == 0:
                    corner[v] = 1 if union_corner(verts, nxt, owner, convex, eo, ei, rstart, rend,
                                                  pbox, labels, first, members, v, TOL_M) else 2
                if corner[v] == 1:
                    nodes[k] = q
                    k += 1
            q += 1
    chain = shortest_path(sub, nodes[:k], sx, sy, tx, ty)
    if chain[0] < 0:
        return CorePath(chain, n_groups)
    out = np.empty(len(chain), dtype=np.int64)
    for i in range(len(chain)):
        out[i] = source[nodes[chain[i]]]
    return CorePath(out, n_groups)


@_kernel
def ring_arrays(coords, ring_idx, n_rings):
    """The :class:`RingArrays` of polygons given as vertices (float (n, 2)) grouped by ring
    (``ring_idx``: int64, non-decreasing, each < n_rings), not closed, in any orientation:
    consecutive repeated vertices and a closing vertex are dropped, clockwise rings reversed;
    then the topology, the edges, the bounding boxes and the convex vertices."""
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
    rstart = np.zeros(n_rings, dtype=np.int64)
    rend = np.zeros(n_rings, dtype=np.int64)
    for k in range(m):
        rend[owner[k]] += 1
    for p in range(n_rings):  # counts to ends: empty rings sit where they would start
        rstart[p] = rend[p - 1] if p > 0 else 0
        rend[p] += rstart[p]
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
        p = owner[start]
        pbox[p, 0] = np.inf
        pbox[p, 1] = np.inf
        pbox[p, 2] = -np.inf
        pbox[p, 3] = -np.inf
        for k in range(start, end):
            nxt[k] = k + 1 if k + 1 < end else start
            prv[k] = k - 1 if k > start else end - 1
            pbox[p, 0] = min(pbox[p, 0], verts[k, 0])
            pbox[p, 1] = min(pbox[p, 1], verts[k, 1])
            pbox[p, 2] = max(pbox[p, 2], verts[k, 0])
            pbox[p, 3] = max(pbox[p, 3], verts[k, 1])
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
    return RingArrays(verts, nxt, prv, owner, convex, eo, ei, elen, ebox, rstart, rend, pbox)


@_kernel
def _times(x, y, m):
    """The row vector (x, y) times the 2 x 2 matrix m."""
    return x * m[0, 0] + y * m[1, 0], x * m[0, 1] + y * m[1, 1]


@_kernel
def oblique_sections(p, cut):
    """Cross-sections of the prisms ``p`` (:class:`PrismArrays`) with the plane ``cut``
    (:class:`PlaneCut`, not vertical): footprints wholly in [base, top] as they are, convex ones
    clipped to the strip where the plane's height is in [base, top] (Sutherland-Hodgman against
    its two lines); both mapped to plane coordinates.

    Returns a :class:`SectionCoords`. Rings come in this order: whole footprints, then the
    clipped ones by vertex count, then prism index."""
    verts = p.verts
    offsets = p.offsets
    base = p.base
    top = p.top
    convex = p.convex
    o = cut.origin
    g = cut.slope
    m = cut.to_plane
    rot = cut.rot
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
                part[i] = True  # never on a level plane (gn == 0): every height is o[2] there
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
    return SectionCoords(coords[:nv], ring[:nv], src[:nr], rest[:nrest])


# -- the compiled backend's entry points ------------------------------------------------------
#
# Numba types a struct (NamedTuple) argument in Python, field by field, at every call from
# Python: about 4 us for a RingArrays, as long as many of these calls take (and it boxes a struct
# result more slowly than a tuple). So Python calls the operations that a plan calls once per
# plane or per Core call through these entry points: they take the structs' fields as separate
# arguments (numba types arrays in C), rebuild the structs and give a struct result back as a
# plain tuple (_entry_points spreads the arguments and rebuilds the result). Each entry point
# costs about a second more of compiling on a clean machine, so the other operations, called
# rarely, have none. The slices count the structs' fields: RingArrays 12, Groups 3, PrismArrays
# 5, PlaneCut 4 (a test checks them against the structs).

@_kernel
def _deep_in_footprint(verts, lo, hi, px, py, eps):
    """Whether (px, py) lies inside the footprint of vertices lo..hi-1 (closed ring, even-odd
    rule) and farther than ``eps`` from its boundary."""
    inside = False
    for k in range(lo, hi):
        f = k + 1 if k + 1 < hi else lo
        x0 = verts[k, 0]
        y0 = verts[k, 1]
        x1 = verts[f, 0]
        y1 = verts[f, 1]
        if _point_segment_distance(px, py, x0, y0, x1, y1) <= eps:
            return False
        if (y0 > py) != (y1 > py) and px < x0 + (py - y0) * (x1 - x0) / (y1 - y0):
            inside = not inside
    return inside


@_kernel
def _enters_footprint(verts, lo, hi, ax, ay, bx, by, eps, ts):
    """Whether the 2D segment (ax, ay) -> (bx, by) passes through the footprint of vertices
    lo..hi-1 deeper than ``eps``: the segment is cut wherever it meets the ring (crossings,
    and the vertices within ``eps`` of it), and each piece between two cuts lies wholly in or
    out, so testing each piece's midpoint decides. ``ts`` is scratch space of at least
    2 * (hi - lo) + 2 floats."""
    dx = bx - ax
    dy = by - ay
    l2 = dx * dx + dy * dy
    if l2 <= eps * eps:
        return _deep_in_footprint(verts, lo, hi, 0.5 * (ax + bx), 0.5 * (ay + by), eps)
    n = 0
    ts[n] = 0.0
    n += 1
    ts[n] = 1.0
    n += 1
    for k in range(lo, hi):
        f = k + 1 if k + 1 < hi else lo
        x0 = verts[k, 0]
        y0 = verts[k, 1]
        ex = verts[f, 0] - x0
        ey = verts[f, 1] - y0
        # the vertex, where it lies within eps of the segment
        t = ((x0 - ax) * dx + (y0 - ay) * dy) / l2
        if 0.0 < t < 1.0 and _point_segment_distance(x0, y0, ax, ay, bx, by) <= eps:
            ts[n] = t
            n += 1
        den = dx * ey - dy * ex
        if den != 0.0:
            t = ((x0 - ax) * ey - (y0 - ay) * ex) / den
            u = ((x0 - ax) * dy - (y0 - ay) * dx) / den
            if 0.0 < t < 1.0 and 0.0 <= u <= 1.0:
                ts[n] = t
                n += 1
    # insertion sort of the cuts (few; numba's sorts cost seconds to compile)
    for i in range(1, n):
        v = ts[i]
        j = i - 1
        while j >= 0 and ts[j] > v:
            ts[j + 1] = ts[j]
            j -= 1
        ts[j + 1] = v
    for i in range(n - 1):
        if ts[i + 1] - ts[i] <= 0.0:
            continue
        m = 0.5 * (ts[i] + ts[i + 1])
        if _deep_in_footprint(verts, lo, hi, ax + m * dx, ay + m * dy, eps):
            return True
    return False


@_kernel
def prisms_blocked(verts, offsets, base, top, pbox, a, b, eps):
    """Int64 (m,): the first prism that the 3D segment a[i] -> b[i] passes through deeper than
    ``eps``, or -1 where it passes through none: prism k is the footprint ``verts[offsets[k]:offsets[k + 1]]`` (a simple ring, any
    orientation) from ``base[k]`` to ``top[k]``, with the bounding box ``pbox[k]`` (xmin, ymin,
    xmax, ymax). A segment along a face, an edge or over a top is not blocked: the prisms are
    shrunk by ``eps`` (the slab to [base + eps, top - eps], the footprint to the points farther
    than ``eps`` from its ring)."""
    m = len(a)
    out = np.full(m, -1, dtype=np.int64)
    most = 2
    for k in range(len(base)):
        most = max(most, 2 * (offsets[k + 1] - offsets[k]) + 2)
    ts = np.zeros(most)
    for i in range(m):
        ax = a[i, 0]
        ay = a[i, 1]
        az = a[i, 2]
        dx = b[i, 0] - ax
        dy = b[i, 1] - ay
        dz = b[i, 2] - az
        xlo = min(ax, b[i, 0])
        xhi = max(ax, b[i, 0])
        ylo = min(ay, b[i, 1])
        yhi = max(ay, b[i, 1])
        zlo = min(az, b[i, 2])
        zhi = max(az, b[i, 2])
        for k in range(len(base)):
            lo = base[k] + eps
            hi = top[k] - eps
            if zhi <= lo or zlo >= hi or xhi < pbox[k, 0] or xlo > pbox[k, 2] or \
                    yhi < pbox[k, 1] or ylo > pbox[k, 3]:
                continue
            if dz == 0.0:
                t0 = 0.0
                t1 = 1.0
            else:
                ta = (lo - az) / dz
                tb = (hi - az) / dz
                t0 = max(0.0, min(ta, tb))
                t1 = min(1.0, max(ta, tb))
                if t1 <= t0:
                    continue
            if _enters_footprint(verts, offsets[k], offsets[k + 1], ax + t0 * dx, ay + t0 * dy,
                                 ax + t1 * dx, ay + t1 * dy, eps, ts):
                out[i] = k
                break
    return out


@_kernel
def taut_solve(pts, a, d, t, movable, tol, max_sweeps):
    """Shorten the polyline ``pts`` (n, 3; changed in place) by sliding each movable vertex i
    along its segment ``a[i] + t[i] * d[i]``, t in [0, 1] (``t`` changed in place), with the
    others fixed: Gauss-Seidel sweeps of the exact one-dimensional minimum of the two segments
    at i, until no vertex moves more than ``tol`` metres in a sweep or after ``max_sweeps``.

    The length is a convex function of the t's (a sum of norms of affine maps), so the sweeps
    converge to its minimum over the box. The minimum for one vertex between fixed neighbours
    p and q: unfold the two half-planes through the line onto one plane, p at (s_p, r_p) and
    q at (s_q, -r_q) (along the line, distance from it); the straight line between them meets
    the line at s_p + (s_q - s_p) r_p / (r_p + r_q). Returns the sweeps made."""
    n = len(pts)
    for sweep in range(max_sweeps):
        worst = 0.0
        for i in range(1, n - 1):
            if not movable[i]:
                continue
            dx = d[i, 0]
            dy = d[i, 1]
            dz = d[i, 2]
            ln = math.sqrt(dx * dx + dy * dy + dz * dz)
            if ln == 0.0:
                continue
            ux = dx / ln
            uy = dy / ln
            uz = dz / ln
            px = pts[i - 1, 0] - a[i, 0]
            py = pts[i - 1, 1] - a[i, 1]
            pz = pts[i - 1, 2] - a[i, 2]
            sp = px * ux + py * uy + pz * uz
            rp = math.sqrt(max(0.0, px * px + py * py + pz * pz - sp * sp))
            qx = pts[i + 1, 0] - a[i, 0]
            qy = pts[i + 1, 1] - a[i, 1]
            qz = pts[i + 1, 2] - a[i, 2]
            sq = qx * ux + qy * uy + qz * uz
            rq = math.sqrt(max(0.0, qx * qx + qy * qy + qz * qz - sq * sq))
            if rp + rq > 0.0:
                s = sp + (sq - sp) * rp / (rp + rq)
            else:
                s = 0.5 * (sp + sq)
            tn = min(1.0, max(0.0, s / ln))
            worst = max(worst, abs(tn - t[i]) * ln)
            t[i] = tn
            pts[i, 0] = a[i, 0] + tn * dx
            pts[i, 1] = a[i, 1] + tn * dy
            pts[i, 2] = a[i, 2] + tn * dz
        if worst <= tol:
            return sweep + 1
    return max_sweeps


#: The names of the entry points, in definition order: "_in_" + the operation's name.
_ENTRIES: list[str] = []


def _entry(fn):
    """Mark a function as an entry point of the compiled backend (compiled by :func:`load`)."""
    _ENTRIES.append(fn.__name__)
    return fn


@_entry
def _in_ring_arrays(*a):
    return ring_arrays(*a)[:]


@_entry
def _in_touch_components(*a):
    return touch_components(RingArrays(*a[:12]), *a[12:])


@_entry
def _in_group_index(*a):
    return group_index(*a)[:]


@_entry
def _in_core_chain(*a):
    return core_chain(RingArrays(*a[:12]), Groups(*a[12:15]), *a[15:])[:]


@_entry
def _in_oblique_sections(*a):
    return oblique_sections(PrismArrays(*a[:5]), PlaneCut(*a[5:]))[:]


# -- the backends -----------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class Kernels:
    """One backend of the kernels: this module's functions as they are (``name`` "python") or
    compiled by numba ("compiled": called through the entry points above, with the same
    arguments and results). Get one with :func:`load`; the operations are documented on the
    functions of the same names in :mod:`planner._kernels`.

    ``cached``: whether compiled code is kept on disk between runs (False for "python", and where
    numba finds no writable cache directory: then every process compiles again).
    """

    name: str
    cached: bool
    ring_arrays: Callable[..., RingArrays]
    subset_rings: Callable[..., RingArrays]
    blocked: Callable[..., np.ndarray]
    entered: Callable[..., np.ndarray]
    touch_components: Callable[..., np.ndarray]
    group_index: Callable[..., Groups]
    group_corners: Callable[..., np.ndarray]
    search_state: Callable[..., Search]
    astar_start: Callable[..., int]
    astar_steps: Callable[..., np.ndarray]
    shortest_path: Callable[..., np.ndarray]
    core_chain: Callable[..., CorePath]
    oblique_sections: Callable[..., SectionCoords]
    prisms_blocked: Callable[..., np.ndarray]
    taut_solve: Callable[..., int]


_OPERATIONS = ("ring_arrays", "subset_rings", "blocked", "entered", "touch_components",
               "group_index", "group_corners", "search_state", "astar_start", "astar_steps",
               "shortest_path", "core_chain", "oblique_sections", "prisms_blocked",
               "taut_solve")


def _backend(name: str, cached: bool, namespace: dict) -> Kernels:
    return Kernels(name=name, cached=cached, **{op: namespace[op] for op in _OPERATIONS})


def _entry_points(ns: dict) -> dict[str, Callable]:
    """The operations of the compiled backend as Python calls them: those with an entry point
    call it with the fields of their struct arguments spread out and make the struct of a
    struct result; the others are the compiled kernels themselves (all in ``ns``)."""
    in_ring_arrays, in_touch_components, in_group_index, in_core_chain, in_oblique_sections = \
        (ns[name] for name in _ENTRIES)

    def ring_arrays(coords, ring_idx, n_rings):
        return RingArrays._make(in_ring_arrays(coords, ring_idx, n_rings))

    def touch_components(r, order, tol):
        return in_touch_components(*r, order, tol)

    def group_index(labels):
        return Groups._make(in_group_index(labels))

    def core_chain(r, groups, alt_ok, corner, sx, sy, tx, ty):
        return CorePath._make(in_core_chain(*r, *groups, alt_ok, corner, sx, sy, tx, ty))

    def oblique_sections(p, cut):
        return SectionCoords._make(in_oblique_sections(*p, *cut))

    out = {op: ns[op] for op in _OPERATIONS}
    for fn in (ring_arrays, touch_components, group_index, core_chain, oblique_sections):
        fn.__doc__ = globals()[fn.__name__].__doc__
        out[fn.__name__] = fn
    return out


@functools.cache
def _compiled() -> Kernels | str:
    """The compiled backend, or why there is none. Made once per process (numba compiles or
    loads each function at its first call)."""
    try:  # numba is a dependency where it has wheels; elsewhere the Python backend runs
        import numba
    except (ImportError, OSError) as exc:
        if getattr(exc, "name", None) == "numba":
            return "numba is not installed"
        return f"numba does not load ({type(exc).__name__}: {exc})"  # installed, but broken
    options = {"nogil": True, "error_model": "numpy"}
    namespace = dict(globals())  # the compiled functions' globals: the compiled kernels
    cached = True
    for name in _KERNELS + _ENTRIES:
        py = globals()[name]
        fn = types.FunctionType(py.__code__, namespace, name, py.__defaults__, py.__closure__)
        fn.__qualname__ = py.__qualname__
        fn.__doc__ = py.__doc__
        if cached:
            try:
                namespace[name] = numba.njit(cache=True, **options)(fn)
                continue
            except RuntimeError:  # numba: "cannot cache function ...: no locator available"
                cached = False
                logging.getLogger(__name__).warning(
                    "numba has no writable cache directory next to %s or in the user's cache: "
                    "the planner's kernels are compiled again in every process (set "
                    "NUMBA_CACHE_DIR to a writable directory to keep them)", __file__)
        namespace[name] = numba.njit(**options)(fn)
    return _backend("compiled", cached, _entry_points(namespace))


@functools.cache
def load(backend: str = "auto") -> Kernels:
    """The kernels of ``backend``, one of ``BACKENDS``: "compiled" (numba), "python" (the same
    functions uncompiled, much slower), or "auto" (compiled where numba loads, else Python).

    Raises
    ------
    ConfigError
        for an unknown backend, or "compiled" where numba is missing or does not load.
    """
    if backend == "python":
        return _backend("python", False, globals())
    if backend not in BACKENDS:
        raise ConfigError(f"kernels: unknown backend {backend!r}; choose from "
                          f"{', '.join(BACKENDS)}")
    compiled = _compiled()
    if isinstance(compiled, Kernels):
        return compiled
    if backend == "compiled":
        raise ConfigError(f"kernels: 'compiled' needs numba, and {compiled}; use 'auto' or "
                          f"'python'")
    if compiled.startswith("numba does not load"):
        logging.getLogger(__name__).warning(
            "%s: the planner runs its kernels uncompiled, 50 to 100 times slower", compiled)
    return load("python")
