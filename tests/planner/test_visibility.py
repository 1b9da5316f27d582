"""2D visibility, exact shortest paths, Core's O_BL (the paper's figure 2) and BLOVL."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import shapely
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from planner import NoPathError
from planner import visibility as vis
from planner.result import path_length
from planner.visibility import PlaneWorld, RingSet, segments_blocked, shortest_path


def sq(x0, y0, x1, y1):
    return shapely.box(x0, y0, x1, y1)


def path_is_free(path, polygons, tol=1e-6):
    """Reference check with shapely: no segment meets a polygon shrunk by ``tol`` (the
    planner's visibility test counts points within 1e-7 m of a boundary as on it)."""
    for a, b in itertools.pairwise(path):
        line = shapely.LineString([a, b])
        for p in polygons:
            core = p.buffer(-tol)
            if not core.is_empty and shapely.intersects(line, core):
                return False
    return True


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
def test_segments_blocked_by_a_square(a, b, blocked):
    rs = RingSet.from_polygons([sq(0, 0, 10, 10)])
    ia = np.array([_vertex(rs, a)])
    ib = np.array([_vertex(rs, b)])
    assert segments_blocked(rs, np.array([a], float), np.array([b], float), ia, ib)[0] == blocked


def _vertex(rs, p):
    hit = np.nonzero(np.all(np.isclose(rs.verts, p), axis=1))[0]
    return int(hit[0]) if len(hit) else -1


def test_through_a_reflex_vertex_is_blocked():
    ell = shapely.Polygon([(0, 0), (30, 0), (30, 10), (10, 10), (10, 30), (0, 30)])
    rs = RingSet.from_polygons([ell])
    # (10, 10) is the reflex corner; a line through it along the diagonal enters the L
    assert segments_blocked(rs, np.array([[20.0, 20.0]]), np.array([[5.0, 5.0]]))[0]
    # along the inner edge it does not
    assert not segments_blocked(rs, np.array([[10.0, 20.0]]), np.array([[10.0, 10.0]]))[0]


def test_shortest_path_around_one_square_is_analytic():
    p = shortest_path([sq(40, -10, 60, 10)], (0, 0), (100, 0))
    expected = 2 * math.hypot(40, 10) + 20
    assert path_length(p) == pytest.approx(expected)
    assert p[0].tolist() == [0, 0] and p[-1].tolist() == [100, 0]


def test_no_path_out_of_an_enclosure():
    ring = shapely.Polygon([(-50, -50), (50, -50), (50, 50), (-50, 50)],
                           holes=[[(-40, -40), (40, -40), (40, 40), (-40, 40)]])
    parts = [sq(-50, -50, 50, -40), sq(-50, 40, 50, 50), sq(-50, -50, -40, 50), sq(40, -50, 50, 50)]
    assert ring.area > 0
    with pytest.raises(NoPathError, match="enclosed"):
        shortest_path(parts, (0, 0), (100, 0))


polys = st.lists(st.tuples(st.floats(5, 190), st.floats(-60, 60), st.floats(2, 30), st.floats(2, 30)),
                 min_size=1, max_size=12)


@settings(max_examples=200, deadline=None)
@given(polys)
def test_exact_path_is_free_and_no_longer_than_blovl(boxes):
    shapes = [sq(x, y, x + w, y + h) for x, y, w, h in boxes]
    s, t = np.array([0.0, 0.0]), np.array([200.0, 3.0])
    union = shapely.union_all(shapes)
    assume(union.distance(shapely.Point(s)) >= 1e-3 and union.distance(shapely.Point(t)) >= 1e-3)
    free = shapely.get_parts(shapely.box(-1e4, -1e4, 1e4, 1e4).difference(union))
    apart = not any(p.contains(shapely.Point(s)) and p.contains(shapely.Point(t)) for p in free)
    world = PlaneWorld(shapes)
    try:
        exact = world.exact(s, t)
    except NoPathError:
        assert apart  # no path only where the obstacles wall s off from t
        return
    assert path_is_free(exact, shapes)
    assert path_length(exact) == pytest.approx(float(np.linalg.norm(np.diff(exact, axis=0),
                                                                    axis=1).sum()))
    b = world.blovl(s, t)  # a path exists, and BLOVL finds one
    assert b[0].tolist() == s.tolist() and b[-1].tolist() == t.tolist()
    assert path_is_free(b, shapes)
    assert path_length(b) >= path_length(exact) - 1e-6
    # Round the union the path may not run along the seam where two boxes touch (a corridor of
    # width zero, as the visibility test allows), so it is never shorter.
    if not apart:
        assert path_length(shortest_path(shapes, s, t)) >= path_length(exact) - 1e-6


def figure2_world(extension):
    # base line from (0, 0) to (100, 0); 1 and 2 lie on it, 3 touches 1, 4 overlaps 2,
    # 5 is neither on it nor touching anything on it.
    sections = [
        sq(20, -10, 30, 10),    # 1
        sq(60, -5, 70, 15),     # 2
        sq(25, 10, 45, 30),     # 3: touches 1 along y = 10
        sq(65, -30, 80, -3),    # 4: overlaps 2
        sq(40, -60, 55, -40),   # 5
    ]
    return PlaneWorld(sections, extension=extension)


def test_core_obstacles_of_figure_2():
    s, t = (0.0, 0.0), (100.0, 0.0)
    assert figure2_world("touching").o_bl(s, t).tolist() == [0, 1, 2, 3]
    assert figure2_world("none").o_bl(s, t).tolist() == [0, 1]


@pytest.mark.parametrize("extension", ["touching", "none"])
def test_blovl_on_figure_2_is_free(extension):
    w = figure2_world(extension)
    p = w.blovl(np.array([0.0, 0.0]), np.array([100.0, 0.0]))
    assert path_is_free(p, list(w.sections))
    assert p[0].tolist() == [0, 0] and p[-1].tolist() == [100, 0]


def test_core_ignores_obstacles_off_the_base_line_and_blovl_repairs_that():
    # Core around the wall on the base line would go through the box beside it; BLOVL recurses
    wall = sq(40, -25, 50, 20)  # going over the top (y = 20) is shorter than below
    side = sq(5, 12, 35, 40)    # and the leg to the top corner passes through this box
    w = PlaneWorld([wall, side])
    core = w.core(np.array([0.0, 0.0]), np.array([100.0, 0.0]))
    assert core[1].tolist() == [40.0, 20.0]
    assert not path_is_free(core, [wall, side])
    assert w.o_bl((0, 0), (100, 0)).tolist() == [0]
    p = w.blovl(np.array([0.0, 0.0]), np.array([100.0, 0.0]))
    assert path_is_free(p, [wall, side])


@pytest.mark.parametrize("corner, t", [((0.0, 0.0), (23.0, 23.0)), ((10.0, 0.0), (-10.0, 20.0)),
                                       ((0.0, 10.0), (20.0, -10.0)), ((10.0, 10.0), (-13.0, -13.0))])
@pytest.mark.parametrize("jit", [True, False], ids=["kernels", "numpy"])
def test_start_at_an_obstacle_vertex_within_rounding(corner, t, jit, monkeypatch):
    """BLOVL3D's waypoints are obstacle vertices, so the next plane's start lies on one up to
    rounding, inside or outside. The base line runs through the square; Core and BLOVL must go
    round it from there, without a zero-length first leg (which BLOVL would take for a loop)."""
    monkeypatch.setattr(vis, "USE_JIT", jit)
    polys = [sq(0, 0, 10, 10), sq(14, 14, 16, 16)]
    rng = np.random.default_rng(int(sum(corner)))
    t = np.array(t)
    for _ in range(25):
        s = np.array(corner) + rng.normal(0.0, 1e-9, 2)
        w = PlaneWorld(polys)
        core = w.core(s, t)
        assert len(core) >= 3 and np.all(np.hypot(*np.diff(core, axis=0).T) > 1e-6), (s, core)
        path = w.blovl(s, t)
        assert np.all(np.hypot(*np.diff(path, axis=0).T) > 1e-6), (s, path)
        assert path_is_free(path, polys)


def test_numpy_graph_built_in_blocks_is_the_same_graph(monkeypatch):
    """The numpy code tests node pairs in blocks of rows (memory): any block size, same edges."""
    monkeypatch.setattr(vis, "USE_JIT", False)
    rng = np.random.default_rng(5)
    polys = [sq(x, y, x + w, y + h) for (x, y), (w, h) in
             zip(rng.uniform(0, 100, (12, 2)), rng.uniform(2, 9, (12, 2)))]
    rs = RingSet.from_polygons(vis._merge(np.array(polys, dtype=object)))
    whole = vis._build_graph(rs, rs.convex)
    monkeypatch.setattr(vis, "_GRAPH_PAIRS_PER_BLOCK", 7)
    blocks = vis._build_graph(rs, rs.convex)
    assert np.array_equal(whole.nodes, blocks.nodes)
    assert np.allclose(whole.dist, blocks.dist)
    assert np.isfinite(whole.dist).sum() > len(whole.nodes)  # there are edges


@pytest.mark.parametrize("jit", [True, False], ids=["kernels", "numpy"])
@pytest.mark.parametrize("shapes", [
    [sq(0, 0, 10, 10)] * 3,                      # duplicated obstacles (OSM has them)
    [sq(0, 0, 10, 10), sq(0, 0, 5, 5)],          # nested, sharing a corner
    [sq(0, 0, 10, 10), sq(10, 0, 20, 10)],       # row houses sharing a wall
    [sq(0, 0, 10, 10), sq(4, -3, 14, 6)],        # overlapping
], ids=["duplicates", "nested", "shared-wall", "overlapping"])
def test_touching_groups_bend_at_the_corners_of_their_union(shapes, jit, monkeypatch):
    """A group of touching sections is planned round as its union would be: the same length."""
    monkeypatch.setattr(vis, "USE_JIT", jit)
    s, t = np.array([-10.0, 4.0]), np.array([30.0, 5.0])
    union = shapely.union_all(shapes)
    want = path_length(shortest_path([union], s, t))
    w = PlaneWorld(shapes)
    for path in (w.exact(s, t), w.blovl(s, t)):
        assert path_length(path) == pytest.approx(want, abs=1e-9)
        assert path_is_free(path, shapes)
