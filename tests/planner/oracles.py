"""What the planner's geometry is checked against: the kernels backends to run, and independent
answers to each question the kernels answer, from shapely and brute force (none of it uses
:mod:`planner._kernels` or :mod:`planner.visibility`)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import shapely
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from planner import _kernels

#: Why the compiled backend does not load here, or None where it does.
_WHY_NOT_COMPILED = _kernels._compiled()
NO_COMPILED = _WHY_NOT_COMPILED if isinstance(_WHY_NOT_COMPILED, str) else None

needs_compiled = pytest.mark.skipif(
    NO_COMPILED is not None, reason=f"the compiled kernels do not load here: {NO_COMPILED}")

#: Both backends, for pytest.mark.parametrize (the compiled one skipped where numba does not load).
BACKENDS = [pytest.param("python", id="python"),
            pytest.param("compiled", id="compiled", marks=needs_compiled)]


# -- visibility ---------------------------------------------------------------------------------

def enters(lines: np.ndarray, polygons) -> np.ndarray:
    """Bool (m, k): whether line m meets the (open) interior of polygon k: the DE-9IM
    interior/interior entry, exact in shapely. Polygons are taken by their exteriors."""
    polys = np.array([shapely.Polygon(p.exterior) for p in polygons], dtype=object)
    if len(polys) == 0:
        return np.zeros((len(lines), 0), dtype=bool)
    return shapely.relate_pattern(np.asarray(lines, dtype=object)[:, None], polys[None, :],
                                  "T********")


def enters_deeply(lines: np.ndarray, polygons, depth: float) -> np.ndarray:
    """Bool (m, k): whether line m meets polygon k shrunk by ``depth`` (it enters by more)."""
    cores = np.array([shapely.Polygon(p.exterior).buffer(-depth) for p in polygons], dtype=object)
    if len(cores) == 0:
        return np.zeros((len(lines), 0), dtype=bool)
    return shapely.intersects(np.asarray(lines, dtype=object)[:, None], cores[None, :])


def lines(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return shapely.linestrings(np.stack([a, b], axis=1))


# -- groups ---------------------------------------------------------------------------------------

def touch_partition(polygons, tol: float) -> set[frozenset]:
    """The groups of polygons that overlap or come within ``tol`` of each other, transitively
    (union-find over shapely distances)."""
    n = len(polygons)
    parent = list(range(n))

    def find(i: int) -> int:
        while parent[i] != i:
            i = parent[i]
        return i

    for i, j in itertools.combinations(range(n), 2):
        if shapely.distance(polygons[i], polygons[j]) <= tol:
            parent[find(i)] = find(j)
    out: dict[int, set] = {}
    for i in range(n):
        out.setdefault(find(i), set()).add(i)
    return {frozenset(g) for g in out.values()}


def partition(labels: np.ndarray) -> set[frozenset]:
    return {frozenset(np.nonzero(labels == g)[0].tolist()) for g in np.unique(labels)}


def is_union_corner(union, point: np.ndarray, radius: float = 1e-3) -> bool:
    """Whether ``point`` is a convex corner of ``union`` (a polygon or multipolygon): the part of
    a small disc round it that the union covers is one piece, and less than half the disc."""
    disc = shapely.Point(point).buffer(radius, quad_segs=256)
    part = shapely.intersection(union, disc)
    if part.is_empty or part.geom_type != "Polygon":
        return False
    return part.area < 0.5 * disc.area * (1.0 - 1e-6)


# -- shortest paths -------------------------------------------------------------------------------

def brute_force_length(polygons, s, t, *, node_ok=None) -> float:
    """The shortest path length from s to t that enters no polygon's interior, bending only at
    polygon vertices: the visibility graph over every vertex (and s, t), each pair tested with
    shapely, and Dijkstra (scipy). inf when there is none. ``node_ok`` (K, 2) -> bool (K,)
    restricts the vertices that may be bends."""
    verts = [np.asarray(p.exterior.coords)[:-1] for p in polygons]
    pts = np.concatenate([np.array([s, t], dtype=float)] + verts) if verts else \
        np.array([s, t], dtype=float)
    if node_ok is not None:
        keep = np.concatenate([[True, True], node_ok(pts[2:])])
        pts = pts[keep]
    n = len(pts)
    i, j = np.triu_indices(n, 1)
    d = np.hypot(*(pts[i] - pts[j]).T)
    zero = d == 0.0  # the same point twice: the same node
    free = np.ones(len(i), dtype=bool)
    if len(polygons):
        segs = lines(pts[i[~zero]], pts[j[~zero]])
        tree = shapely.STRtree([shapely.Polygon(p.exterior) for p in polygons])
        seg_idx, poly_idx = tree.query(segs, predicate="intersects")
        hit = shapely.relate_pattern(segs[seg_idx], tree.geometries[poly_idx], "T********")
        blocked = np.zeros(len(segs), dtype=bool)
        blocked[seg_idx[hit]] = True
        free[np.nonzero(~zero)[0][blocked]] = False
    w = np.where(zero, 1e-300, d)[free]  # scipy drops explicit zeros
    graph = coo_matrix((w, (i[free], j[free])), shape=(n, n)).tocsr()
    return float(dijkstra(graph, directed=False, indices=0)[1])


def path_length(p: np.ndarray) -> float:
    return float(np.hypot(*np.diff(np.asarray(p), axis=0).T).sum())


def path_is_free(path, polygons, tol: float = 1e-6) -> bool:
    """No leg of ``path`` meets a polygon shrunk by ``tol`` (the planner's visibility test
    counts points within 1e-7 m of a boundary as on it)."""
    if len(path) < 2 or not len(polygons):
        return True
    legs = lines(np.asarray(path)[:-1], np.asarray(path)[1:])
    return not enters_deeply(legs, polygons, tol).any()
