"""2D visibility, exact shortest paths, Core's O_BL (the paper's figure 2) and BLOVL, on both
kernels backends (the ``kernels`` fixture), checked against shapely and brute force
(tests/planner/oracles.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import assume, example, given, settings
from hypothesis import strategies as st

from planner import NoPathError
from planner.result import path_length
from planner.visibility import PlaneWorld, rings_from_polygons, segments_blocked, shortest_path
from tests.planner import oracles


def sq(x0, y0, x1, y1):
    return shapely.box(x0, y0, x1, y1)


path_is_free = oracles.path_is_free


@pytest.mark.parametrize("a, b, blocked", [
    ((-5, 5), (15, 5), True),     # straight through
    ((-5, -5), (15, -5), False),  # beside
    ((0, 0), (10, 10), True),     # the diagonal, vertex to vertex
    ((0, 0), (10, 0), False),     # along an edge
    ((-5, 0), (15, 0), False),    # along an edge, beyond both ends
    ((-5, -5), (15, 15), True),   # through two vertices and the interior
    ((-5, 5), (5, -5), False),    # touches a vertex only
    ((0, 0), (-5, -5), False),    # leaves a vertex outwards
    ((2, 2), (8, 8), True),       # inside
])
def test_segments_blocked_by_a_square(a, b, blocked, kernels):
    rs = rings_from_polygons([sq(0, 0, 10, 10)], kernels=kernels)
    ia = np.array([_vertex(rs, a)])
    ib = np.array([_vertex(rs, b)])
    got = segments_blocked(rs, np.array([a], float), np.array([b], float), ia, ib,
                           kernels=kernels)[0]
    assert got == blocked
    assert oracles.enters(oracles.lines(np.array([a], float), np.array([b], float)),
                          [sq(0, 0, 10, 10)])[0, 0] == blocked


def _vertex(rs, p, ring=None):
    hit = np.nonzero(np.all(np.isclose(rs.verts, p), axis=1) &
                     (True if ring is None else rs.owner == ring))[0]
    return int(hit[0]) if len(hit) else -1


A, B = sq(0, 0, 10, 10), sq(10, 0, 20, 10)   # row houses: a shared wall at x = 10
C = sq(10, 10, 20, 20)                       # touches A at the point (10, 10) only
D = sq(10, 3, 12, 6)                         # beside A, its corners (10, 3), (10, 6) on A's wall
E = sq(2, 2, 4, 4)                           # inside A
F = shapely.Polygon([(0, 0), (3, 0), (3, 0.3)])  # a wedge in A's corner (0, 0)


@pytest.mark.parametrize("polys, a, b, ends, blocked", [
    ([A, B], (10, -5), (10, 15), None, False),         # along the shared wall
    ([A, B], (10, 5), (15, 5), None, True),            # from the wall into B
    ([A, B], (5, 10), (15, 10), None, False),          # along the top of both
    ([A, C], (0, 20), (20, 0), None, False),           # through the point where they touch
    ([A, C], (-5, -5), (25, 25), None, True),          # through both
    ([A, C], (10, 10), (15, 15), (0, None), True),     # from A's corner into C
    ([A, C], (10, 10), (15, 15), (None, None), True),  # the same, the corner not named
    ([A, C], (10, 10), (20, 20), (0, 1), True),        # A's corner to C's: C's diagonal
    ([A, D], (10, 3), (5, 5), (1, None), True),        # from D's corner on A's wall into A
    ([A, D], (10, 3), (20, 3), (1, None), False),      # along D's edge, out of it
    ([A, D], (10, 3), (10, 6), (1, 1), False),         # along A's wall
    ([A, D], (10, 3), (0, 10), (1, 0), True),          # D's corner to A's, through A
    ([A, E], (2, 2), (1, 1), (1, None), True),         # from E's corner, wholly inside A
    ([A, E], (2, 2), (4, 4), (1, 1), True),            # E's diagonal, inside A too
    ([F, A], (0, 0), (10, 10), (0, 1), True),          # A's diagonal from F's copy of (0, 0)
    ([F, A], (0, 0), (-5, 5), (0, None), False),       # out of both
    ([F, A], (0, 0), (5, 0), (0, None), False),        # along both bottoms
    ([A, A], (0, 0), (10, 10), (1, 0), True),          # a duplicate's diagonal
])
def test_seams_and_ends_on_other_obstacles(polys, a, b, ends, blocked, kernels):
    """Each obstacle on its own: a segment may run along a wall two of them share or pass
    where they touch, but entering one is blocked, also from a point on it, from another
    obstacle's vertex there (named by its index or not) or from within it. ``ends``: which
    obstacle's vertex each end is given as (None: no vertex)."""
    rs = rings_from_polygons(polys, kernels=kernels)
    ia, ib = (-1, -1) if ends is None else \
        (-1 if ends[0] is None else _vertex(rs, a, ends[0]),
         -1 if ends[1] is None else _vertex(rs, b, ends[1]))
    if ends is not None:
        assert (ia >= 0) == (ends[0] is not None) and (ib >= 0) == (ends[1] is not None)
    a_, b_ = np.array([a], float), np.array([b], float)
    assert oracles.enters(oracles.lines(a_, b_), polys)[0].any() == blocked
    assert segments_blocked(rs, a_, b_, np.array([ia]), np.array([ib]),
                            kernels=kernels)[0] == blocked
    assert segments_blocked(rs, b_, a_, np.array([ib]), np.array([ia]),
                            kernels=kernels)[0] == blocked


def test_through_a_reflex_vertex_is_blocked(kernels):
    ell = shapely.Polygon([(0, 0), (30, 0), (30, 10), (10, 10), (10, 30), (0, 30)])
    rs = rings_from_polygons([ell], kernels=kernels)
    # (10, 10) is the reflex corner; a line through it along the diagonal enters the L
    assert segments_blocked(rs, np.array([[20.0, 20.0]]), np.array([[5.0, 5.0]]),
                            kernels=kernels)[0]
    # along the inner edge it does not
    assert not segments_blocked(rs, np.array([[10.0, 20.0]]), np.array([[10.0, 10.0]]),
                                kernels=kernels)[0]


def test_shortest_path_around_one_square_is_analytic(kernels):
    p = shortest_path([sq(40, -10, 60, 10)], (0, 0), (100, 0), kernels=kernels)
    expected = 2 * math.hypot(40, 10) + 20
    assert path_length(p) == pytest.approx(expected)
    assert p[0].tolist() == [0, 0] and p[-1].tolist() == [100, 0]


def test_no_path_out_of_an_enclosure(kernels):
    ring = shapely.Polygon([(-50, -50), (50, -50), (50, 50), (-50, 50)],
                           holes=[[(-40, -40), (40, -40), (40, 40), (-40, 40)]])
    parts = [sq(-50, -50, 50, -40), sq(-50, 40, 50, 50), sq(-50, -50, -40, 50), sq(40, -50, 50, 50)]
    assert ring.area > 0
    with pytest.raises(NoPathError, match="enclosed"):
        shortest_path(parts, (0, 0), (100, 0), kernels=kernels)


polys = st.lists(st.tuples(st.floats(5, 190), st.floats(-60, 60), st.floats(2, 30), st.floats(2, 30)),
                 min_size=1, max_size=12)


def test_exact_path_is_free_and_no_longer_than_blovl(kernels):
    @settings(max_examples=200 if kernels.name == "compiled" else 15, deadline=None)
    @given(polys)
    # found by this test: the second box's base 1.2e-7 m under the first's, so that the
    # straight way passes within the tolerance of the first box's corners (through them) and
    # the bend at its corner runs 1.2e-7 m off its edge; the tangent test pruned that bend
    @example([(5.0, 0.0, 2.0, 4.0), (9.0, -1.192092896e-07, 2.0, 2.0)])
    def check(boxes):
        shapes = [sq(x, y, x + w, y + h) for x, y, w, h in boxes]
        s, t = np.array([0.0, 0.0]), np.array([200.0, 3.0])
        union = shapely.union_all(shapes)
        assume(union.distance(shapely.Point(s)) >= 1e-3 and
               union.distance(shapely.Point(t)) >= 1e-3)
        free = shapely.get_parts(shapely.box(-1e4, -1e4, 1e4, 1e4).difference(union))
        apart = not any(p.contains(shapely.Point(s)) and p.contains(shapely.Point(t))
                        for p in free)
        world = PlaneWorld(shapes, kernels=kernels)
        try:
            exact = world.exact(s, t)
        except NoPathError:
            assert apart  # no path only where the obstacles wall s off from t
            return
        assert path_is_free(exact, shapes)
        b = world.blovl(s, t)  # a path exists, and BLOVL finds one
        assert b[0].tolist() == s.tolist() and b[-1].tolist() == t.tolist()
        assert path_is_free(b, shapes)
        assert path_length(b) >= path_length(exact) - 1e-6
        # Round the union the path may not run along the seam where two boxes touch (a corridor
        # of width zero, as the visibility test allows), so it is never shorter.
        if not apart:
            assert path_length(shortest_path([union], s, t, kernels=kernels)) >= \
                path_length(exact) - 1e-6

    check()


def figure2_world(extension, kernels):
    # base line from (0, 0) to (100, 0); 1 and 2 lie on it, 3 touches 1, 4 overlaps 2,
    # 5 is neither on it nor touching anything on it.
    sections = [
        sq(20, -10, 30, 10),    # 1
        sq(60, -5, 70, 15),     # 2
        sq(25, 10, 45, 30),     # 3: touches 1 along y = 10
        sq(65, -30, 80, -3),    # 4: overlaps 2
        sq(40, -60, 55, -40),   # 5
    ]
    return PlaneWorld(sections, extension=extension, kernels=kernels)


def test_core_obstacles_of_figure_2(kernels):
    s, t = (0.0, 0.0), (100.0, 0.0)
    assert figure2_world("touching", kernels).o_bl(s, t).tolist() == [0, 1, 2, 3]
    assert figure2_world("none", kernels).o_bl(s, t).tolist() == [0, 1]


@pytest.mark.parametrize("extension", ["touching", "none"])
def test_blovl_on_figure_2_is_free(extension, kernels):
    w = figure2_world(extension, kernels)
    p = w.blovl(np.array([0.0, 0.0]), np.array([100.0, 0.0]))
    assert path_is_free(p, list(w.sections))
    assert p[0].tolist() == [0, 0] and p[-1].tolist() == [100, 0]


def test_core_ignores_obstacles_off_the_base_line_and_blovl_repairs_that(kernels):
    # Core around the wall on the base line would go through the box beside it; BLOVL recurses
    wall = sq(40, -25, 50, 20)  # going over the top (y = 20) is shorter than below
    side = sq(5, 12, 35, 40)    # and the leg to the top corner passes through this box
    w = PlaneWorld([wall, side], kernels=kernels)
    core = w.core(np.array([0.0, 0.0]), np.array([100.0, 0.0]))
    assert core[1].tolist() == [40.0, 20.0]
    assert not path_is_free(core, [wall, side])
    assert w.o_bl((0, 0), (100, 0)).tolist() == [0]
    p = w.blovl(np.array([0.0, 0.0]), np.array([100.0, 0.0]))
    assert path_is_free(p, [wall, side])


@pytest.mark.parametrize("corner, t", [((0.0, 0.0), (23.0, 23.0)), ((10.0, 0.0), (-10.0, 20.0)),
                                       ((0.0, 10.0), (20.0, -10.0)), ((10.0, 10.0), (-13.0, -13.0))])
def test_start_at_an_obstacle_vertex_within_rounding(corner, t, kernels):
    """BLOVL3D's waypoints are obstacle vertices, so the next plane's start lies on one up to
    rounding, inside or outside. The base line runs through the square; Core and BLOVL must go
    round it from there, without a zero-length first leg (which BLOVL would take for a loop)."""
    polys = [sq(0, 0, 10, 10), sq(14, 14, 16, 16)]
    rng = np.random.default_rng(int(sum(corner)))
    t = np.array(t)
    for _ in range(25):
        s = np.array(corner) + rng.normal(0.0, 1e-9, 2)
        w = PlaneWorld(polys, kernels=kernels)
        core = w.core(s, t)
        assert len(core) >= 3 and np.all(np.hypot(*np.diff(core, axis=0).T) > 1e-6), (s, core)
        path = w.blovl(s, t)
        assert np.all(np.hypot(*np.diff(path, axis=0).T) > 1e-6), (s, path)
        assert path_is_free(path, polys)


@pytest.mark.parametrize("shapes", [
    [sq(0, 0, 10, 10)] * 3,                      # duplicated obstacles (OSM has them)
    [sq(0, 0, 10, 10), sq(0, 0, 5, 5)],          # nested, sharing a corner
    [sq(0, 0, 10, 10), sq(10, 0, 20, 10)],       # row houses sharing a wall
    [sq(0, 0, 10, 10), sq(4, -3, 14, 6)],        # overlapping
    [shapely.Polygon([(0, 0), (3, 0), (3, 0.3)]), shapely.Polygon([(10, 10), (7, 10), (7, 9.7)]),
     sq(0, 0, 10, 10)],                          # wedges in two corners of a square
], ids=["duplicates", "nested", "shared-wall", "overlapping", "wedges"])
@pytest.mark.parametrize("s, t", [((-10.0, 4.0), (30.0, 5.0)), ((-5.0, -5.001), (15.0, 15.001)),
                                  ((5.0, -3.0), (5.0, 20.0))])
def test_touching_groups_bend_at_the_corners_of_their_union(shapes, s, t, kernels):
    """A group of touching sections is planned round as its union would be: the length of the
    brute-force shortest path round the union (shapely's), and never through a section."""
    s, t = np.array(s), np.array(t)
    want = oracles.brute_force_length([shapely.union_all(shapes)], s, t)
    w = PlaneWorld(shapes, kernels=kernels)
    for path in (w.exact(s, t), w.core(s, t), w.blovl(s, t)):
        assert path_length(path) == pytest.approx(want, abs=1e-9)
        assert path_is_free(path, shapes)


def test_a_path_passes_a_pinch_straight_but_never_bends_there(kernels):
    """Two squares that touch at one corner: the corner is no node (see planner._kernels,
    seams). A straight leg may pass through it, but the path does not bend there, though each
    leg of such a bend would enter neither square: it goes round instead."""
    a, c = sq(0, 0, 10, 10), sq(10, 10, 20, 20)
    w = PlaneWorld([a, c], kernels=kernels)
    s, t = np.array([0.0, 20.0]), np.array([20.0, 0.0])
    assert w.exact(s, t).tolist() == [s.tolist(), t.tolist()]
    s, t = np.array([0.0, 12.0]), np.array([12.0, 0.0])
    bend = oracles.brute_force_length([a, c], s, t)
    assert bend == pytest.approx(2 * np.hypot(10, 2))  # through the pinch
    def not_at_the_pinch(p):
        return np.any(p != 10.0, axis=1)
    want = oracles.brute_force_length([a, c], s, t, node_ok=not_at_the_pinch)
    assert want == pytest.approx(24.0)
    for path in (w.exact(s, t), w.core(s, t), w.blovl(s, t)):
        assert path_length(path) == pytest.approx(want)
        assert path_is_free(path, [a, c])


def test_rings_from_polygons_refuses_other_geometries(kernels):
    multi = shapely.union_all([sq(0, 0, 1, 1), sq(2, 0, 3, 1)])
    with pytest.raises(ValueError, match="item 1 is a MultiPolygon, not a Polygon"):
        rings_from_polygons([sq(0, 0, 1, 1), multi], kernels=kernels)
    # shortest_path takes the parts of multipolygons
    p = shortest_path([multi], (-1.0, 0.5), (4.0, 0.5), kernels=kernels)
    assert path_length(p) > 5.0
    assert path_is_free(p, list(multi.geoms))
