"""2D shortest paths among polygons: visibility, the paper's Core (Algorithm 1) and BLOVL
(Algorithm 2).

The obstacles of a plane are its cross-sections, counter-clockwise rings
(:class:`planner._kernels.RingArrays`) that may touch or overlap. The geometry is the one
implementation in :mod:`planner._kernels`, run by the backend the caller passes (a
:class:`planner._kernels.Kernels`, from ``PlannerConfig.kernels``):

- Visibility: a segment is blocked by a section when it enters its interior: it crosses an edge
  properly, passes through a vertex into the interior angle there, or leaves one of its own
  endpoint vertices into that vertex's interior angle (a diagonal). Running along an edge or
  touching a vertex is allowed, also along a wall two sections share exactly (a seam: see
  :mod:`planner._kernels` for when one can arise, and why that is the rule).
- Groups: sections that touch or overlap, transitively. A shortest path bends only at the convex
  corners of a group's union (the nodes), and each of its edges is tangent to the obstacle at
  both ends (the reduced visibility graph).
- Search: A* from the start, which tests only the edges it reaches.

Core's O_BL ("the obstacles that lie on the base line and their extensions") is read with a
switchable rule (``extension``): ``"touching"`` (default) adds, transitively, the sections that
touch or overlap a section the base line crosses, so that O_BL is a set of whole groups;
``"none"`` keeps only the crossed sections (grouped among themselves for the nodes).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from functools import cached_property

import numpy as np
import shapely

from ._kernels import TOL_M, TOL_SIN, Groups, Kernels, RingArrays, kernel_array
from .errors import NoPathError, PlanningLimitError

__all__ = ["TOL_M", "TOL_SIN", "PlaneWorld", "Pruned", "ring_areas", "ring_polygons",
           "rings_from_coords", "rings_from_polygons", "segments_blocked", "shortest_path",
           "touch_groups"]

#: Visibility tests of a search with a clock between two looks at it (see _search).
_TESTS_PER_TICK = 256


def _pt(p: np.ndarray) -> str:
    """A point for a message: (12.35, -4.00)."""
    return "(" + ", ".join(f"{float(c):.2f}" for c in p) + ")"


_writeable = kernel_array


def rings_from_coords(coords: np.ndarray, ring_idx: np.ndarray, *, kernels: Kernels,
                      n_rings: int | None = None) -> RingArrays:
    """Rings from vertices (n, 2) grouped by ring (``ring_idx`` non-decreasing; not closed, any
    orientation). Repeated consecutive vertices and a closing vertex are dropped; clockwise rings
    are reversed. ``n_rings`` (default: the largest ring number + 1) may count empty rings."""
    coords = _writeable(np.asarray(coords, dtype=float).reshape(-1, 2), float)
    ring_idx = _writeable(np.asarray(ring_idx).reshape(-1), np.int64)
    if len(ring_idx) != len(coords):
        raise ValueError(f"rings_from_coords: {len(coords)} vertices but {len(ring_idx)} ring "
                         f"numbers")
    if len(ring_idx) > 1 and (ring_idx[1:] < ring_idx[:-1]).any():
        raise ValueError("rings_from_coords: vertices must be grouped by ring in ring order")
    if n_rings is None:
        n_rings = int(ring_idx[-1]) + 1 if len(ring_idx) else 0
    if len(ring_idx) and (ring_idx[0] < 0 or ring_idx[-1] >= n_rings):
        raise ValueError(f"rings_from_coords: ring numbers must be in 0..{n_rings - 1}")
    return kernels.ring_arrays(coords, ring_idx, int(n_rings))


def rings_from_polygons(polygons: Sequence, *, kernels: Kernels) -> RingArrays:
    """Rings of the exteriors of shapely polygons (holes are ignored: they count as filled), one
    ring per polygon (none for an empty one).

    Raises ValueError for any other geometry (a MultiPolygon would have no exterior, so it
    would silently block nothing)."""
    polys = np.asarray(polygons, dtype=object).reshape(-1)
    if len(polys) == 0:
        return rings_from_coords(np.zeros((0, 2)), np.zeros(0, dtype=np.int64), n_rings=0,
                                 kernels=kernels)
    bad = np.nonzero(shapely.get_type_id(polys) != 3)[0]
    if len(bad):
        item = polys[bad[0]]
        kind = item.geom_type if isinstance(item, shapely.Geometry) else type(item).__name__
        raise ValueError(f"rings_from_polygons: item {int(bad[0])} is a {kind}, not a Polygon")
    coords, ring_idx = shapely.get_coordinates(shapely.get_exterior_ring(polys),
                                               return_index=True)
    return rings_from_coords(coords, ring_idx, n_rings=len(polys), kernels=kernels)


def ring_polygons(rings: RingArrays) -> np.ndarray:
    """The rings as shapely polygons (an empty polygon for a ring with fewer than 3 vertices)."""
    out = np.full(len(rings.rstart), shapely.Polygon(), dtype=object)
    ok = rings.rend - rings.rstart >= 3
    if np.any(ok):
        keep = ok[rings.owner]
        _, idx = np.unique(rings.owner[keep], return_inverse=True)
        out[ok] = shapely.polygons(shapely.linearrings(rings.verts[keep], indices=idx))
    return out


def ring_areas(rings: RingArrays) -> np.ndarray:
    """Signed area of each ring, square metres (positive: counter-clockwise)."""
    v = rings.verts
    w = v[rings.nxt]
    cr = v[:, 0] * w[:, 1] - w[:, 0] * v[:, 1]
    return 0.5 * np.bincount(rings.owner, weights=cr, minlength=len(rings.rstart))


def touch_groups(rings: RingArrays, *, kernels: Kernels) -> Groups:
    """The groups of rings that touch or overlap (closer than TOL_M), transitively."""
    order = np.argsort(rings.pbox[:, 0]).astype(np.int64, copy=False)
    return kernels.group_index(kernels.touch_components(rings, order, TOL_M))


def segments_blocked(rings: RingArrays, a: np.ndarray, b: np.ndarray,
                     ia: np.ndarray | None = None, ib: np.ndarray | None = None, *,
                     kernels: Kernels) -> np.ndarray:
    """Bool (m,): whether each segment a[i] -> b[i] enters an obstacle of ``rings``.

    ``ia`` / ``ib`` give, where an endpoint is a vertex of ``rings``, its index (else -1), so
    that a segment leaving a vertex into its own obstacle (a diagonal) is caught.
    """
    a = _writeable(np.asarray(a, dtype=float).reshape(-1, 2), float)
    b = _writeable(np.asarray(b, dtype=float).reshape(-1, 2), float)
    m = len(a)
    if m == 0 or len(rings.verts) == 0:
        return np.zeros(m, dtype=bool)
    neg = np.full(m, -1, dtype=np.int64)
    ia = neg if ia is None else _writeable(np.asarray(ia).reshape(-1), np.int64)
    ib = neg if ib is None else _writeable(np.asarray(ib).reshape(-1), np.int64)
    return kernels.blocked(rings, a, b, ia, ib)


def _search(kernels: Kernels, rings: RingArrays, nodes: np.ndarray, s: np.ndarray,
            t: np.ndarray, tick: Callable[[], None] | None = None, *,
            tests_per_tick: int = _TESTS_PER_TICK, bound: float = np.inf) -> np.ndarray | None:
    """The kernels' A* from s to t among ``nodes`` of ``rings``: the path (K, 2), or None when
    there is none. With ``tick``, in pieces of ``tests_per_tick`` visibility tests with a call
    of it between them (the planner's clock, which may raise to stop the search).

    ``bound`` (with ``tick``): raise :class:`Pruned` once every path left is at least that long
    (the least estimate of the open nodes, a lower bound, reached it)."""
    sx, sy, tx, ty = float(s[0]), float(s[1]), float(t[0]), float(t[1])
    if tick is None:
        chain = kernels.shortest_path(rings, nodes, sx, sy, tx, ty)
    else:
        state = kernels.search_state(len(nodes))
        if kernels.astar_start(rings, nodes, sx, sy, tx, ty, state) == -2:
            chain = np.full(1, -2, dtype=np.int64)
        else:
            while True:
                tick()
                if bound < np.inf and state.cur[0] != -2:  # (-2: still seeding from s)
                    open_f = state.f[~state.done]
                    if not len(open_f) or float(open_f.min()) >= bound:
                        raise Pruned(0.0)
                chain = kernels.astar_steps(rings, nodes, sx, sy, tx, ty, state,
                                            np.int64(tests_per_tick))
                if chain[0] != -3:
                    break
    if chain[0] == -2:
        return np.stack([s, t])
    if chain[0] == -1:
        return None
    return np.concatenate([s[None], rings.verts[nodes[chain]], t[None]])


def shortest_path(polygons: Sequence, s: np.ndarray, t: np.ndarray, *,
                  kernels: Kernels) -> np.ndarray:
    """The shortest path (K, 2) from s to t among shapely polygons or multipolygons (their
    parts' exteriors; they may touch or overlap), exact up to the seams (see the module
    docstring).

    Raises NoPathError when t cannot be reached.
    """
    world = PlaneWorld(shapely.get_parts(np.asarray(polygons, dtype=object).reshape(-1)),
                       kernels=kernels)
    s = np.asarray(s, dtype=float)
    t = np.asarray(t, dtype=float)
    try:
        return world.exact(s, t)
    except NoPathError:
        raise NoPathError(f"no path from {_pt(s)} to {_pt(t)} among "
                          f"{len(world.atoms.rstart)} obstacles: the target is enclosed or the "
                          f"start is boxed in") from None


def _length(p: np.ndarray) -> float:
    d = np.diff(p, axis=0)
    return float(np.hypot(d[:, 0], d[:, 1]).sum())


class Pruned(Exception):
    """BLOVL stopped early: its path could not be shorter than the bound it was given."""


class PlaneWorld:
    """The obstacles of one plane (cross-sections in plane coordinates) and the 2D searches on
    them: Core, BLOVL and the exact shortest path.

    Parameters
    ----------
    sections : the sections as :class:`planner._kernels.RingArrays`, or shapely polygons in
        plane coordinates (may touch or overlap).
    kernels : the backend that runs the geometry (:func:`planner._kernels.load`).
    node_ok : optional function (K, 2) -> bool (K,) saying which points may be path vertices
        (the altitude bounds); segments between allowed points stay allowed because the
        feasible altitude band is convex.
    extension : "touching" or "none" (see the module docstring).
    """

    def __init__(self, sections: Sequence | RingArrays, *, kernels: Kernels,
                 node_ok: Callable[[np.ndarray], np.ndarray] | None = None,
                 extension: str = "touching") -> None:
        self.kernels = kernels
        if isinstance(sections, RingArrays):
            self.atoms = sections
        else:
            self.atoms = rings_from_polygons(sections, kernels=kernels)
        self.extension = extension
        self.node_ok = node_ok
        self._o_bl_searches: dict[frozenset, tuple[RingArrays, np.ndarray]] = {}
        self._core_cache: dict[tuple[bytes, bytes], np.ndarray] = {}
        self.core_calls = 0

    @property
    def sections(self) -> np.ndarray:
        """The cross-sections as shapely polygons."""
        return ring_polygons(self.atoms)

    @cached_property
    def groups(self) -> Groups:
        """The groups of sections under 'touches or overlaps, transitively'."""
        return touch_groups(self.atoms, kernels=self.kernels)

    @property
    def labels(self) -> np.ndarray:
        """The group of each section."""
        return self.groups.labels

    def crossed(self, s: np.ndarray, t: np.ndarray) -> frozenset:
        """O_BL for the base line s -> t: the groups (extension="touching") or the sections
        (extension="none") it enters. A section is entered when its interior is; running along
        the shared wall of two touching sections enters neither."""
        hit = np.nonzero(self.kernels.entered(self.atoms, float(s[0]), float(s[1]),
                                              float(t[0]), float(t[1])))[0]
        if self.extension == "touching" and len(hit):
            hit = self.labels[hit]
        return frozenset(hit.tolist())

    def o_bl(self, s: np.ndarray, t: np.ndarray) -> np.ndarray:
        """The sections in Core's O_BL for the base line s -> t (indices into ``sections``)."""
        hit = self.crossed(np.asarray(s, dtype=float), np.asarray(t, dtype=float))
        if self.extension == "touching":
            return np.nonzero(np.isin(self.labels, sorted(hit)))[0]
        return np.array(sorted(hit), dtype=np.int64)

    @cached_property
    def _alt_ok(self) -> np.ndarray:
        """Bool per vertex: inside the altitude band (node_ok)."""
        n = len(self.atoms.verts)
        ok = self.node_ok(self.atoms.verts) if self.node_ok is not None and n else \
            np.ones(n, dtype=bool)
        return _writeable(ok, bool)

    @cached_property
    def _corner(self) -> np.ndarray:
        """Per vertex, whether it is a corner of its group's union, as core_chain finds it when
        first needed (0 not yet known, 1 a corner, 2 not)."""
        return np.zeros(len(self.atoms.verts), dtype=np.int8)

    def _nodes(self, rings: RingArrays, groups: Groups, alt_ok: np.ndarray) -> np.ndarray:
        """The vertices of ``rings`` that may be bends: convex corners of their group's union,
        inside the altitude band."""
        corners = self.kernels.group_corners(rings, groups, TOL_M)
        return np.nonzero(corners & alt_ok)[0].astype(np.int64)

    @cached_property
    def _all_nodes(self) -> np.ndarray:
        """The nodes among all sections (the exact search)."""
        return self._nodes(self.atoms, self.groups, self._alt_ok)

    def _o_bl_search(self, members: frozenset) -> tuple[RingArrays, np.ndarray]:
        """Under extension="none": the rings of the crossed sections ``members`` and their
        nodes (corners of the unions of the groups they form among themselves)."""
        got = self._o_bl_searches.get(members)
        if got is None:
            idx = np.array(sorted(members), dtype=np.int64)
            rings = self.kernels.subset_rings(self.atoms, idx)
            source = np.nonzero(np.isin(self.atoms.owner, idx))[0]
            got = (rings, self._nodes(rings, touch_groups(rings, kernels=self.kernels),
                                      self._alt_ok[source]))
            self._o_bl_searches[members] = got
        return got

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
        if self.extension == "touching":
            # crossed, the nodes of O_BL and the search, in one kernel call
            chain, n_groups = self.kernels.core_chain(
                self.atoms, self.groups, self._alt_ok, self._corner, float(s[0]), float(s[1]),
                float(t[0]), float(t[1]))
            if chain[0] == -1:
                raise NoPathError(self._core_failure(s, t, int(n_groups)))
            p = np.stack([s, t]) if chain[0] == -2 else \
                np.concatenate([s[None], self.atoms.verts[chain], t[None]])
        else:
            hit = self.crossed(s, t)
            if not hit:
                p = np.stack([s, t])
            else:
                rings, nodes = self._o_bl_search(hit)
                p = _search(self.kernels, rings, nodes, s, t)
                if p is None:
                    raise NoPathError(self._core_failure(s, t, len(hit)))
        self._core_cache[key] = p
        return p

    @staticmethod
    def _core_failure(s: np.ndarray, t: np.ndarray, n_hit: int) -> str:
        return (f"Core: no path from {_pt(s)} to {_pt(t)} around the {n_hit} obstacle group(s) "
                f"on the base line (target enclosed or start boxed in)")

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
              tick: Callable[[], None] | None = None, bound: float = np.inf) -> np.ndarray:
        """The shortest path among every obstacle of the plane (exact up to the seams, see the
        module docstring).

        ``tick`` is called now and then during the search (the planner's clock: it may raise
        to stop it); with it, ``bound``: raise :class:`Pruned` as soon as the path cannot be
        shorter than that."""
        self.core_calls += 1
        nodes = self._all_nodes
        if tick is not None:
            tick()
        p = _search(self.kernels, self.atoms, nodes, np.asarray(s, dtype=float),
                    np.asarray(t, dtype=float), tick, bound=bound)
        if p is None:
            raise NoPathError("no path in the plane: the target is enclosed or the start is "
                              "boxed in")
        return p
