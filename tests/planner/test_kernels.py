"""The operations of planner/_kernels.py, each on both backends ("python": the functions as they
are; "compiled": the same functions compiled by numba), against answers that do not come from
the kernels: shapely's exact predicates, brute-force visibility graphs searched by scipy
(tests/planner/oracles.py). The obstacles have the degenerate cases a plane produces: shared
walls, segments along edges and through vertices, vertices on and in other obstacles,
duplicates. The Python backend runs 50 to 100 times slower, so it gets fewer cases."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import shapely
import shapely.affinity
from hypothesis import given, settings
from hypothesis import strategies as st

from planner import NoPathError, PlannerConfig, _kernels, plan
from planner import visibility as vis
from planner.config import kernel_backend_from_env
from planner.errors import InputError
from planner.frames import base_plane, rotate3d
from planner.generate import random_scenario
from planner.scenario import Obstacle
from planner.sections import cross_sections, inflate
from planner.visibility import (
    PlaneWorld,
    ring_areas,
    ring_polygons,
    rings_from_coords,
    rings_from_polygons,
    segments_blocked,
    touch_groups,
)
from tests.planner import oracles
from tests.planner.oracles import needs_compiled


def _few(kernels, compiled: int, python: int) -> int:
    """How many cases to run on this backend."""
    return compiled if kernels.name == "compiled" else python


# -- obstacles and segments ----------------------------------------------------------------------

def _grid_obstacles(seed: int, *, rotated: bool = True) -> list[shapely.Polygon]:
    """Boxes on a 10 m grid (so that many share walls and corners or lie in one another), some
    non-convex or with collinear vertices (a vertex in the middle of each edge, which often lies
    on another box's edge), and with ``rotated`` some turned about a corner."""
    rng = np.random.default_rng(seed)
    polys = []
    for _ in range(int(rng.integers(2, 9))):
        x0, y0 = rng.integers(0, 8, size=2) * 10.0
        w, h = rng.integers(1, 4, size=2) * 10.0
        kind = int(rng.integers(0, 4 if rotated else 3))
        if kind == 0:
            polys.append(shapely.box(x0, y0, x0 + w, y0 + h))
        elif kind == 1:  # an L
            polys.append(shapely.Polygon([(x0, y0), (x0 + w, y0), (x0 + w, y0 + 10),
                                          (x0 + 10, y0 + 10), (x0 + 10, y0 + h + 10),
                                          (x0, y0 + h + 10)]))
        elif kind == 2:  # a box with a vertex in the middle of each edge (collinear vertices)
            polys.append(shapely.Polygon([(x0, y0), (x0 + w / 2, y0), (x0 + w, y0),
                                          (x0 + w, y0 + h / 2), (x0 + w, y0 + h),
                                          (x0 + w / 2, y0 + h), (x0, y0 + h), (x0, y0 + h / 2)]))
        else:
            polys.append(shapely.affinity.rotate(shapely.box(x0, y0, x0 + w, y0 + h),
                                                 float(rng.integers(1, 90)), origin=(x0, y0)))
    if rng.random() < 0.3:
        polys.append(polys[0])  # a duplicate (OSM has them)
    return polys


def _generic_obstacles(seed: int, n: int = 7) -> list[shapely.Polygon]:
    """Rotated rectangles, triangles and Ls at random places: nothing touches exactly."""
    rng = np.random.default_rng(seed)
    polys = []
    for _ in range(n):
        c = rng.uniform(10, 90, 2)
        kind = int(rng.integers(0, 3))
        if kind == 0:
            w, h = rng.uniform(3, 25, 2)
            p = shapely.box(-w / 2, -h / 2, w / 2, h / 2)
        elif kind == 1:
            p = shapely.Polygon(rng.uniform(-12, 12, (3, 2))).convex_hull
        else:
            a, b = rng.uniform(8, 20, 2)
            p = shapely.Polygon([(0, 0), (a, 0), (a, 4), (4, 4), (4, b), (0, b)])
        p = shapely.affinity.rotate(p, float(rng.uniform(0, 360)), origin=(0, 0))
        polys.append(shapely.affinity.translate(p, *c))
    return [p for p in polys if p.area > 1.0]


def _vertex_index(rings, points: np.ndarray) -> np.ndarray:
    """For each point, the index of a vertex of ``rings`` exactly there, else -1."""
    out = np.full(len(points), -1, dtype=np.int64)
    for k, p in enumerate(points):
        hit = np.nonzero(np.all(rings.verts == p, axis=1))[0]
        if len(hit):
            out[k] = hit[-1]
    return out


def _segments(rings, rng: np.random.Generator, m: int):
    """Segments between vertices (with their index), grid points (no index, though some are
    vertices: the kernels must find those themselves) and random points."""
    grid = np.stack(np.meshgrid(np.arange(0, 120, 5.0), np.arange(0, 120, 5.0)), -1).reshape(-1, 2)
    pool = np.concatenate([rings.verts, grid, rng.uniform(-5, 115, size=(40, 2))])
    idx = np.concatenate([np.arange(len(rings.verts)), np.full(len(grid) + 40, -1)])
    i = rng.integers(0, len(pool), size=m)
    j = rng.integers(0, len(pool), size=m)
    keep = np.any(pool[i] != pool[j], axis=1)
    i, j = i[keep], j[keep]
    return pool[i], pool[j], idx[i], idx[j]


def _report(a, b, ia, ib, got, want, bad):
    return [(a[k].tolist(), b[k].tolist(), int(ia[k]), int(ib[k]), bool(got[k]), bool(want[k]))
            for k in bad[:5]]


# -- visibility ----------------------------------------------------------------------------------

def test_blocked_is_shapelys_interior_test_on_grid_obstacles(kernels):
    """On the grid every degenerate case is exact, in shapely too: the answers must be the same
    for every segment (along walls, through shared corners, from vertices on and in other
    boxes, into a box from a point on its edge)."""
    for seed in range(_few(kernels, 40, 4)):
        polys = _grid_obstacles(seed, rotated=False)
        rings = rings_from_polygons(polys, kernels=kernels)
        a, b, ia, ib = _segments(rings, np.random.default_rng(seed), _few(kernels, 500, 150))
        got = segments_blocked(rings, a, b, ia, ib, kernels=kernels)
        want = oracles.enters(oracles.lines(a, b), polys).any(axis=1)
        bad = np.nonzero(got != want)[0]
        assert len(bad) == 0, (seed, _report(a, b, ia, ib, got, want, bad))


def test_blocked_agrees_with_shapely_up_to_the_tolerance(kernels):
    """With rotated boxes and random points the kernels' 1e-7 m tolerance matters: a segment
    that enters by more than 1e-5 m is blocked, one that does not enter at all is not; between
    (rare) either answer is right."""
    unsure = total = 0
    for seed in range(_few(kernels, 30, 3)):
        polys = _grid_obstacles(1000 + seed)
        rings = rings_from_polygons(polys, kernels=kernels)
        a, b, ia, ib = _segments(rings, np.random.default_rng(seed), _few(kernels, 500, 150))
        got = segments_blocked(rings, a, b, ia, ib, kernels=kernels)
        segs = oracles.lines(a, b)
        touches = oracles.enters(segs, polys).any(axis=1)
        deep = oracles.enters_deeply(segs, polys, 1e-5).any(axis=1)
        bad = np.nonzero((got & ~touches) | (~got & deep))[0]
        assert len(bad) == 0, (seed, _report(a, b, ia, ib, got, deep, bad))
        unsure += int(np.sum(touches & ~deep))
        total += len(a)
        assert np.any(got) and not np.all(got)
    assert unsure <= 0.01 * total


def test_entered_lists_the_rings_whose_interior_the_segment_meets(kernels):
    for seed in range(_few(kernels, 40, 4)):
        polys = _grid_obstacles(2000 + seed, rotated=False) + [shapely.Polygon()]
        rings = rings_from_polygons(polys, kernels=kernels)  # the last ring is empty
        rng = np.random.default_rng(seed)
        grid = rng.integers(0, 24, size=(60, 2, 2)) * 5.0
        rand = rng.uniform(-5, 115, size=(20, 2, 2))
        for a, b in np.concatenate([grid, rand]):
            if np.array_equal(a, b):
                continue
            got = kernels.entered(rings, *map(float, (*a, *b)))
            want = oracles.enters(oracles.lines(a[None], b[None]), polys[:-1])[0]
            assert got.tolist() == [*want.tolist(), False], (seed, a.tolist(), b.tolist())


def test_entered_among_no_rings_is_empty(kernels):
    rings = rings_from_polygons([], kernels=kernels)
    assert kernels.entered(rings, 0.0, 0.0, 1.0, 1.0).tolist() == []


# -- ring arrays ---------------------------------------------------------------------------------

def _random_rings(seed: int):
    """30 star-shaped rings, some clockwise, closed or with repeated vertices, and one more ring
    (30) with no vertex; the polygons they are meant to be."""
    rng = np.random.default_rng(seed)
    coords, idx, polys = [], [], []
    for r in range(30):
        k = int(rng.integers(3, 9))
        ang = np.sort(rng.uniform(0, 2 * np.pi, k))
        while np.diff(np.r_[ang, ang[0] + 2 * np.pi]).max() >= 0.9 * np.pi:  # else not simple
            ang = np.sort(rng.uniform(0, 2 * np.pi, k))
        rad = rng.uniform(1, 20) * rng.uniform(0.4, 1.0, k)  # star-shaped, often non-convex
        ring = np.column_stack([np.cos(ang), np.sin(ang)]) * rad[:, None] + rng.uniform(-50, 50, 2)
        polys.append(shapely.Polygon(ring))
        if r % 3 == 0:
            ring = ring[::-1]  # clockwise
        if r % 4 == 0:
            ring = np.concatenate([ring, ring[:1]])  # closed
        if r % 5 == 0:
            ring = np.concatenate([ring[:2], ring[1:2], ring[1:]])  # a vertex three times
        coords.append(ring)
        idx.append(np.full(len(ring), r))
    return np.concatenate(coords), np.concatenate(idx), polys


def _check_rings(rings, polys) -> None:
    """The arrays of ``rings`` describe ``polys`` (shapely; an empty one for an empty ring)."""
    n = len(polys)
    assert len(rings.rstart) == len(rings.rend) == len(rings.pbox) == n
    for q, poly in enumerate(polys):
        lo, hi = rings.rstart[q], rings.rend[q]
        if poly.is_empty:
            assert lo == hi and rings.pbox[q].tolist() == [0.0, 0.0, 0.0, 0.0]
            continue
        assert np.all(rings.owner[lo:hi] == q)
        want = np.asarray(shapely.orient_polygons(poly).exterior.coords)[:-1]
        assert hi - lo == len(want)  # repeated and closing vertices dropped
        # the same counter-clockwise cycle, from some vertex on
        got = rings.verts[lo:hi]
        shift = int(np.nonzero(np.all(want == got[0], axis=1))[0][0])
        assert np.array_equal(np.roll(want, -shift, axis=0), got), q
        assert rings.pbox[q].tolist() == list(poly.bounds)
        for k in range(lo, hi):
            nxt = lo + (k - lo + 1) % (hi - lo)
            prv = lo + (k - lo - 1) % (hi - lo)
            assert rings.nxt[k] == nxt and rings.prv[k] == prv
            d = rings.verts[nxt] - rings.verts[k]
            assert rings.elen[k] == pytest.approx(np.hypot(*d), rel=1e-12)
            np.testing.assert_allclose(rings.eo[k] * rings.elen[k], d, atol=1e-9)
            e = rings.verts[prv] - rings.verts[k]
            np.testing.assert_allclose(rings.ei[k] * np.hypot(*e), e, atol=1e-9)
            box = rings.ebox[k]
            ends = rings.verts[[k, nxt]]
            assert np.all(box[:2] < ends.min(axis=0)) and np.all(box[:2] > ends.min(axis=0) - 1e-6)
            assert np.all(box[2:] > ends.max(axis=0)) and np.all(box[2:] < ends.max(axis=0) + 1e-6)
            # convex where less than half of a small disc round the vertex is inside
            assert rings.convex[k] == oracles.is_union_corner(poly, rings.verts[k], 1e-4), (q, k)
    areas = ring_areas(rings)
    np.testing.assert_allclose(areas, [p.area for p in polys], rtol=1e-12, atol=0)
    for got, poly in zip(ring_polygons(rings), polys, strict=True):
        assert got.is_empty == poly.is_empty
        if not poly.is_empty:
            assert got.symmetric_difference(poly).area < 1e-9 * poly.area


def test_ring_arrays_describe_the_polygons(kernels):
    """Repeated and closing vertices dropped, clockwise rings reversed, an empty ring kept as
    one with no vertex; the topology, edges, boxes and convex vertices checked one by one."""
    coords, idx, polys = _random_rings(3)
    rings = rings_from_coords(coords, idx, n_rings=31, kernels=kernels)
    _check_rings(rings, [*polys, shapely.Polygon()])
    assert rings.convex.any() and not rings.convex.all()


def test_collinear_vertices_are_not_convex(kernels):
    # an L whose long sides have a vertex in the middle, given clockwise and closed
    ell = np.array([(0, 0), (0, 30), (10, 30), (10, 10), (20, 10), (30, 10), (30, 0), (15, 0),
                    (0, 0)], dtype=float)
    rings = rings_from_coords(ell, np.zeros(len(ell), dtype=np.int64), kernels=kernels)
    convex = {tuple(v): bool(c) for v, c in zip(rings.verts.tolist(), rings.convex, strict=True)}
    assert convex == {(0, 0): True, (30, 0): True, (30, 10): True, (10, 10): False,
                      (10, 30): True, (0, 30): True, (20, 10): False, (15, 0): False}


def test_rings_with_empty_ones_between(kernels):
    """Rings 0, 3 and 5 have no vertex; ring 2 is a triangle given with repeats, closed."""
    sq = np.array([(0, 0), (4, 0), (4, 4), (0, 4)], dtype=float)
    tri = np.array([(9, 9), (9, 9), (12, 9), (12, 9), (9, 12), (9, 9)], dtype=float)
    coords = np.concatenate([sq, tri, sq + 20])
    idx = np.array([1] * 4 + [2] * 6 + [4] * 4)
    rings = rings_from_coords(coords, idx, n_rings=6, kernels=kernels)
    assert rings.rstart.tolist() == [0, 0, 4, 7, 7, 11]
    assert rings.rend.tolist() == [0, 4, 7, 7, 11, 11]
    assert rings.owner.tolist() == [1, 1, 1, 1, 2, 2, 2, 4, 4, 4, 4]
    assert rings.verts[4:7].tolist() == [[9, 9], [12, 9], [9, 12]]
    assert rings.pbox[4].tolist() == [20.0, 20.0, 24.0, 24.0]
    assert rings.pbox[0].tolist() == rings.pbox[5].tolist() == [0.0, 0.0, 0.0, 0.0]
    # the empty rings block nothing and are groups of their own
    a = np.array([[-1.0, 2.0], [-1.0, -1.0], [0.0, 30.0]])
    b = np.array([[30.0, 2.0], [30.0, -1.0], [30.0, 29.0]])
    assert segments_blocked(rings, a, b, kernels=kernels).tolist() == [True, False, False]
    assert touch_groups(rings, kernels=kernels).labels.tolist() == [0, 1, 2, 3, 4, 5]


def test_rings_from_coords_refuses_unordered_ring_numbers(kernels):
    with pytest.raises(ValueError, match="grouped by ring"):
        rings_from_coords(np.zeros((3, 2)), np.array([1, 0, 1]), kernels=kernels)
    with pytest.raises(ValueError, match="ring numbers must be in 0..1"):
        rings_from_coords(np.zeros((3, 2)), np.array([0, 1, 2]), n_rings=2, kernels=kernels)


def test_subset_rings_is_the_rings_listed(kernels):
    coords, idx, polys = _random_rings(8)
    rings = rings_from_coords(coords, idx, n_rings=31, kernels=kernels)
    keep = np.array([0, 2, 3, 17, 29, 30], dtype=np.int64)
    sub = kernels.subset_rings(rings, keep)
    all_polys = [*polys, shapely.Polygon()]
    _check_rings(sub, [all_polys[q] for q in keep])
    # and the segment tests see only those rings
    a = np.random.default_rng(8).uniform(-60, 60, (300, 2))
    b = a[::-1].copy()
    want = oracles.enters(oracles.lines(a, b), [polys[q] for q in keep[:-1]]).any(axis=1)
    assert np.array_equal(segments_blocked(sub, a, b, kernels=kernels), want)


# -- groups and nodes ----------------------------------------------------------------------------

def test_touch_groups_are_shapelys_touching_components(kernels):
    for seed in range(_few(kernels, 60, 8)):
        polys = _grid_obstacles(3000 + seed) + _generic_obstacles(seed, 3)
        groups = touch_groups(rings_from_polygons(polys, kernels=kernels), kernels=kernels)
        assert oracles.partition(groups.labels) == oracles.touch_partition(polys, vis.TOL_M), seed
        # numbered in the order of each group's lowest ring, members listed in order
        firsts = [int(np.nonzero(groups.labels == g)[0][0]) for g in range(groups.labels.max() + 1)]
        assert firsts == sorted(firsts)
        for g in range(len(groups.first) - 1):
            assert groups.members[groups.first[g]:groups.first[g + 1]].tolist() == \
                np.nonzero(groups.labels == g)[0].tolist()


def test_rings_closer_than_the_tolerance_touch(kernels):
    a = shapely.box(0, 0, 10, 10)
    near = shapely.box(10 + 0.5 * vis.TOL_M, 3, 20, 6)
    apart = shapely.box(0, 10 + 10 * vis.TOL_M, 5, 20)
    inside = shapely.box(2, 2, 3, 3)
    labels = touch_groups(rings_from_polygons([a, near, apart, inside], kernels=kernels),
                          kernels=kernels).labels
    assert labels.tolist() == [0, 0, 1, 0]


@settings(deadline=None, max_examples=60)
@given(st.lists(st.integers(0, 5), max_size=30))
def test_group_index_lists_each_groups_rings_in_order(kernels, labels):
    labels = np.array(labels, dtype=np.int64)
    groups = kernels.group_index(labels)
    n_groups = int(labels.max()) + 1 if len(labels) else 0
    assert len(groups.first) == n_groups + 1
    for g in range(n_groups):
        np.testing.assert_array_equal(groups.members[groups.first[g]:groups.first[g + 1]],
                                      np.nonzero(labels == g)[0])


@settings(deadline=None)
@given(st.lists(st.integers(0, 6), max_size=40))
def test_counting_order_is_numpys_stable_argsort(keys):
    keys = np.array(keys, dtype=np.int64)
    np.testing.assert_array_equal(_kernels._counting_order(keys), np.argsort(keys, kind="stable"))


def _corner_oracle(polys, groups_of) -> dict[tuple, int]:
    """Per point that is a convex corner of the union of its group: the lowest ring with a vertex
    there (only that copy is a node)."""
    out: dict[tuple, int] = {}
    for group in groups_of:
        union = shapely.union_all([polys[q] for q in group])
        for q in sorted(group):
            for v in np.asarray(polys[q].exterior.coords)[:-1]:
                # points closer than the tolerance are one point (the kernels' TOL_M)
                if all(np.hypot(*(v - np.array(w))) > vis.TOL_M for w in out) and \
                        oracles.is_union_corner(union, v):
                    out[tuple(v)] = q
    return out


def test_group_corners_are_the_convex_corners_of_each_groups_union(kernels):
    for seed in range(_few(kernels, 60, 8)):
        polys = _grid_obstacles(4000 + seed)
        rings = rings_from_polygons(polys, kernels=kernels)
        groups = touch_groups(rings, kernels=kernels)
        corners = kernels.group_corners(rings, groups, vis.TOL_M)
        got = {tuple(rings.verts[v]): int(rings.owner[v]) for v in np.nonzero(corners)[0]}
        assert len(got) == int(corners.sum())  # one copy per point
        want = _corner_oracle(polys, oracles.touch_partition(polys, vis.TOL_M))
        assert got == want, seed


def test_corners_at_pinches_duplicates_and_nested_rings(kernels):
    a = shapely.box(0, 0, 10, 10)
    cases = {
        "pinch": ([a, shapely.box(10, 10, 20, 20)], {(0, 0), (10, 0), (0, 10), (20, 10),
                                                      (20, 20), (10, 20)}),
        "duplicate": ([a, a], {(0, 0), (10, 0), (10, 10), (0, 10)}),
        "nested in a corner": ([a, shapely.box(0, 0, 4, 4)], {(0, 0), (10, 0), (10, 10),
                                                             (0, 10)}),
        "shared wall": ([a, shapely.box(10, 0, 20, 10)], {(0, 0), (20, 0), (20, 10), (0, 10)}),
        # a wedge in the square's corner, its cone wider on one side: the union's corner is
        # the wedge's 0..100 degrees, less than 180
        "wider cone": ([a, shapely.Polygon([(0, 0), (3, 0), (-0.5, 3)])],
                       {(0, 0), (10, 0), (10, 10), (0, 10), (-0.5, 3)}),
    }
    for name, (polys, want) in cases.items():
        rings = rings_from_polygons(polys, kernels=kernels)
        corners = kernels.group_corners(rings, touch_groups(rings, kernels=kernels), vis.TOL_M)
        got = {tuple(v) for v in rings.verts[corners].tolist()}
        assert got == want, name
        assert len(got) == int(corners.sum()), name
        union = shapely.union_all(polys)
        assert want == {tuple(v) for p in polys for v in np.asarray(p.exterior.coords)[:-1]
                        if oracles.is_union_corner(union, v)}, name


# -- shortest paths ------------------------------------------------------------------------------

def _endpoints(polys, rng) -> tuple[np.ndarray, np.ndarray]:
    union = shapely.union_all(polys)
    while True:
        s, t = rng.uniform(-5, 105, (2, 2))
        if union.distance(shapely.Point(s)) > 1e-3 and union.distance(shapely.Point(t)) > 1e-3:
            return s, t


def test_shortest_path_is_the_brute_force_visibility_graphs(kernels):
    """Generic obstacles (none touching exactly, some overlapping): the kernels' A* among the
    corners of the unions, with tangent edges only, finds the length of Dijkstra over every
    vertex pair that shapely sees as free."""
    found = 0
    for seed in range(_few(kernels, 40, 5)):
        polys = _generic_obstacles(5000 + seed, 9)
        s, t = _endpoints(polys, np.random.default_rng(seed))
        want = oracles.brute_force_length(polys, s, t)
        try:
            path = vis.shortest_path(polys, s, t, kernels=kernels)
        except NoPathError:
            assert want == np.inf, seed
            continue
        assert oracles.path_length(path) == pytest.approx(want, abs=1e-6), seed
        assert oracles.path_is_free(path, polys)
        assert np.array_equal(path[0], s) and np.array_equal(path[-1], t)
        found += len(path) > 2
    assert found >= _few(kernels, 20, 2)


@pytest.mark.parametrize("extension", ["touching", "none"])
def test_core_is_the_shortest_path_among_o_bl(kernels, extension):
    """Core's O_BL: the groups the base line enters (extension "touching"), or the obstacles it
    enters ("none"), found here with shapely; its path is the shortest among those alone."""
    for seed in range(_few(kernels, 40, 5)):
        polys = _generic_obstacles(6000 + seed, 9)
        s, t = _endpoints(polys, np.random.default_rng(seed))
        hit = np.nonzero(oracles.enters(oracles.lines(s[None], t[None]), polys)[0])[0]
        if extension == "touching":
            o_bl = sorted(q for g in oracles.touch_partition(polys, vis.TOL_M) if g & set(hit)
                          for q in g)
        else:
            o_bl = sorted(hit.tolist())
        world = PlaneWorld(polys, kernels=kernels, extension=extension)
        assert world.o_bl(s, t).tolist() == o_bl, seed
        want = oracles.brute_force_length([polys[q] for q in o_bl], s, t)
        try:
            core = world.core(s, t)
        except NoPathError:
            assert want == np.inf, seed
            continue
        assert oracles.path_length(core) == pytest.approx(want, abs=1e-6), seed
        assert oracles.path_is_free(core, [polys[q] for q in o_bl])


def test_core_bends_only_at_nodes_in_the_altitude_band(kernels):
    """``node_ok`` (the altitude band) removes nodes: Core's path bends only at the corners the
    band allows, and is the shortest such (brute force over those corners)."""
    def band(uv):
        return uv[:, 1] < 60.0

    for seed in range(_few(kernels, 40, 5)):
        polys = _generic_obstacles(7000 + seed, 9)
        s, t = _endpoints(polys, np.random.default_rng(seed))
        world = PlaneWorld(polys, kernels=kernels, node_ok=band)
        o_bl = [polys[q] for q in world.o_bl(s, t)]
        unions = [shapely.union_all([polys[q] for q in g])
                  for g in oracles.touch_partition(polys, vis.TOL_M)]

        def allowed(pts, unions=unions):
            return band(pts) & np.array([any(oracles.is_union_corner(u, p) for u in unions)
                                         for p in pts], dtype=bool)

        want = oracles.brute_force_length(o_bl, s, t, node_ok=allowed)
        try:
            core = world.core(s, t)
        except NoPathError:
            assert want == np.inf, seed
            continue
        assert np.all(band(core[1:-1]))
        assert oracles.path_length(core) == pytest.approx(want, abs=1e-6), seed


@pytest.mark.parametrize("tests_per_tick", [1, 2, 7, 256])
def test_the_search_in_pieces_is_the_search_in_one_call(kernels, tests_per_tick):
    """vg2d's A* looks at the clock every few visibility tests (astar_start, astar_steps):
    stopping and going on changes nothing."""
    for seed in range(_few(kernels, 30, 3)):
        world = PlaneWorld(_grid_obstacles(seed), kernels=kernels)
        s, t = np.random.default_rng(seed).uniform(-5, 105, size=(2, 2))
        nodes = world._all_nodes
        whole = vis._search(kernels, world.atoms, nodes, s, t)
        ticks: list[int] = []

        def tick(ticks=ticks):
            ticks.append(1)

        pieces = vis._search(kernels, world.atoms, nodes, s, t, tick,
                             tests_per_tick=tests_per_tick)
        assert (whole is None) == (pieces is None)
        if whole is not None:
            assert np.array_equal(whole, pieces)
            if tests_per_tick == 1 and len(whole) > 2:
                assert len(ticks) > len(whole)  # it stopped and went on, at least once per leg


def test_a_tick_that_raises_stops_the_search(kernels):
    world = PlaneWorld(_grid_obstacles(3), kernels=kernels)

    class Stop(Exception):
        pass

    calls = []

    def stop():
        calls.append(1)
        if len(calls) == 2:
            raise Stop

    with pytest.raises(Stop):
        world.exact(np.array([-5.0, -5.0]), np.array([105.0, 105.0]), tick=stop)
    assert calls == [1, 1]  # before the search, then between its first and second piece


# -- cross-sections ------------------------------------------------------------------------------

def _section_oracle(prisms, frame, i: int):
    """The section of prism i with a non-vertical plane, in plane coordinates, from shapely:
    the footprint mapped into the plane (each ground point to the plane point above or below
    it, by solving origin + u axis_u + v axis_v = (x, y, .)), cut to the band of the plane
    where its height is in [base, top]."""
    m = np.stack([frame.axis_u[:2], frame.axis_v[:2]], axis=1)  # (u, v) -> ground offset
    inv = np.linalg.inv(m)
    o = frame.origin
    # ground -> plane: uv = inv @ (xy - o_xy)
    foot = shapely.affinity.affine_transform(
        prisms.polygons[i], [inv[0, 0], inv[0, 1], inv[1, 0], inv[1, 1],
                             -(inv[0] @ o[:2]), -(inv[1] @ o[:2])])
    # height at (u, v): o_z + u axis_u_z + v axis_v_z; the band between base and top
    gz = np.array([frame.axis_u[2], frame.axis_v[2]])
    n = gz / np.linalg.norm(gz)
    lo = (prisms.base[i] - o[2]) / np.linalg.norm(gz)
    hi = (prisms.top[i] - o[2]) / np.linalg.norm(gz)
    big = 1e5
    along = np.array([-n[1], n[0]])
    band = shapely.Polygon([lo * n - big * along, lo * n + big * along, hi * n + big * along,
                            hi * n - big * along])
    return foot.intersection(band)


@pytest.mark.parametrize("kind", ["paper", "rotated", "convex", "city"])
def test_oblique_sections_are_shapelys_clipped_footprints(kernels, kind):
    """Whole footprints and convex ones cut by the plane (the kernel), non-convex ones cut
    (shapely, in planner.sections): each prism's section is the oracle's, area for area and
    shape for shape."""
    scenario = random_scenario(_few(kernels, 80, 25), seed=5, kind=kind)
    prisms = inflate(scenario.obstacles, scenario.clearance)
    base = base_plane(scenario.start, scenario.target)
    cut = partial = 0
    for angle in (0, 10, 45, 60, 135, 170):
        frame = rotate3d(base, angle)
        secs = cross_sections(prisms, frame, kernels=kernels)
        got = ring_polygons(secs.rings)
        for i in range(len(prisms)):
            want = _section_oracle(prisms, frame, i)
            mine = shapely.union_all(got[secs.source == i]) if np.any(secs.source == i) else \
                shapely.Polygon()
            if want.area <= 1e-6:
                assert mine.area <= 1e-6, (angle, i)
                continue
            cut += 1
            partial += abs(want.area - foot_area(prisms, frame, i)) > 1e-6
            assert mine.symmetric_difference(want).area <= 1e-6 * want.area, (angle, i)
    assert cut > 0 and partial > 0  # whole and clipped sections were both checked


def foot_area(prisms, frame, i: int) -> float:
    """The area of prism i's whole footprint mapped into the plane (stretched by 1/|n_z|)."""
    return prisms.polygons[i].area / abs(frame.normal[2])


def test_oblique_sections_of_prisms_by_hand(kernels):
    """The plane z = 20 - y (the base plane along the x-axis at 20 m, turned 45 degrees):
    a box 0..25 m high is cut to its part y >= -5 (by the kernel: convex), an L 0..15 m high to
    its part y >= 5 (by shapely: not convex), both stretched by sqrt(2); a box where the plane
    stays within its heights is whole, one where the plane is above it has no section."""
    box = Obstacle(id=1, footprint=[[40, -10], [60, -10], [60, 10], [40, 10]], base=0, top=25)
    ell = Obstacle(id=2, footprint=[[0, -10], [20, -10], [20, 0], [10, 0], [10, 20], [0, 20]],
                   base=0, top=15)
    low = Obstacle(id=3, footprint=[[-40, -40], [-30, -40], [-30, -30], [-40, -30]], base=0,
                   top=5)
    whole = Obstacle(id=4, footprint=[[80, -5], [90, -5], [90, 0], [80, 0]], base=0, top=100)
    prisms = inflate([box, ell, low, whole], 0.0)
    frame = rotate3d(base_plane([0, 0, 20], [100, 0, 20]), 45)
    assert frame.altitude(frame.to_local([[50.0, 7.0, 13.0]]))[0] == pytest.approx(13.0)
    secs = cross_sections(prisms, frame, kernels=kernels)
    area = {int(i): p.area for i, p in zip(secs.source, ring_polygons(secs.rings), strict=True)}
    assert area.keys() == {0, 1, 3}
    assert area[0] == pytest.approx(20.0 * 15.0 * np.sqrt(2))
    assert area[1] == pytest.approx(10.0 * 15.0 * np.sqrt(2))
    assert area[3] == pytest.approx(50.0 * np.sqrt(2))


# -- the backends --------------------------------------------------------------------------------

@needs_compiled
@pytest.mark.parametrize("kind, n, planner_name", [
    ("paper", 100, "blovl3d"), ("rotated", 60, "blovl3d"), ("city", 60, "blovl3d"),
    ("city", 100, "blovl2d"), ("convex", 60, "vg2d"),
])
def test_the_backends_give_the_same_plan(kind, n, planner_name):
    """A check of the compile step: the same functions, compiled or not, the same paths."""
    scenario = random_scenario(n, seed=11, kind=kind)
    compiled = plan(scenario, PlannerConfig(planner=planner_name, kernels="compiled"))
    python = plan(scenario, PlannerConfig(planner=planner_name, kernels="python"))
    assert compiled.length_m == pytest.approx(python.length_m, rel=1e-12)
    np.testing.assert_allclose(compiled.waypoints, python.waypoints, atol=1e-9, rtol=0)
    assert len(compiled.waypoints) > 2


def test_the_compiled_entry_points_spread_every_field():
    """The compiled backend's entry points (planner._kernels: _in_*) slice the structs' fields
    by count; a struct that gains or loses a field must change them too."""
    counts = {_kernels.RingArrays: 12, _kernels.Groups: 3, _kernels.PrismArrays: 5,
              _kernels.PlaneCut: 4}
    for struct, n in counts.items():
        assert len(struct._fields) == n, struct.__name__
    assert _kernels._ENTRIES == ["_in_ring_arrays", "_in_touch_components", "_in_group_index",
                                 "_in_core_chain", "_in_oblique_sections"]


def test_an_unknown_backend_is_refused():
    """An input error (ScenarioError or ConfigError, both InputError) that names the value."""
    with pytest.raises(InputError, match="kernels: .*'bogus'"):
        PlannerConfig(kernels="bogus")
    with pytest.raises(InputError, match="kernels: unknown backend 'bogus'"):
        _kernels.load("bogus")


def test_the_backends_by_name():
    python = _kernels.load("python")
    assert python.name == "python" and not python.cached
    assert python.blocked is _kernels.blocked  # the module's functions, as they are
    auto = _kernels.load("auto")
    assert auto.name == ("python" if oracles.NO_COMPILED else "compiled")
    if not oracles.NO_COMPILED:
        assert _kernels.load("compiled") is auto
        assert auto.blocked is not _kernels.blocked


@pytest.mark.parametrize("environ, backend", [
    ({}, "auto"), ({"BLOVL_NO_JIT": ""}, "auto"), ({"BLOVL_NO_JIT": "0"}, "auto"),
    ({"BLOVL_NO_JIT": "1"}, "python"), ({"BLOVL_NO_JIT": "yes"}, "python"),
    ({"OTHER": "1"}, "auto"),
])
def test_kernel_backend_from_env(environ, backend):
    assert kernel_backend_from_env(environ) == backend
    PlannerConfig(kernels=backend)  # a value the config takes


def _child(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=300, check=False)


def test_without_numba_auto_runs_python_and_compiled_is_refused():
    r = _child("import sys\n"
               "sys.modules['numba'] = None  # as if numba were not installed\n"
               "import planner\n"
               "from planner import _kernels, PlannerConfig, Scenario\n"
               "from planner.errors import InputError\n"
               "print(_kernels.load('auto').name)\n"
               "s = Scenario(start=[0, 0, 20], target=[100, 0, 20])\n"
               "print(planner.plan(s, PlannerConfig(kernels='auto')).length_m)\n"
               "try:\n"
               "    _kernels.load('compiled')\n"
               "except InputError as exc:\n"
               "    print('refused:', exc)\n")
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert lines[:2] == ["python", "100.0"]
    assert lines[2].startswith("refused: kernels: 'compiled' needs numba, and numba is not "
                               "installed")
    assert "WARNING" not in r.stderr and "uncompiled" not in r.stderr  # not installed: no alarm


@needs_compiled
def test_without_a_writable_cache_the_kernels_compile_per_process():
    """A read-only install run by a user without a writable home: numba finds no cache
    directory. The planner must still import and run (compiling in each process: one small
    kernel here, to keep the test short) and say why."""
    r = _child("import numba.core.caching as c\n"
               "c.CacheImpl._locator_classes = []  # as if no cache directory were writable\n"
               "import numpy as np\n"
               "from planner import _kernels\n"
               "k = _kernels.load('compiled')\n"
               "g = k.group_index(np.array([1, 0, 1, 2], dtype=np.int64))\n"
               "print(k.cached, g.members.tolist(), g.first.tolist())\n")
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["False", "[1,", "0,", "2,", "3]", "[0,", "1,", "3,", "4]"]
    assert "NUMBA_CACHE_DIR" in r.stderr
