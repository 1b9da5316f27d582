"""The compiled kernels (planner/_kernels.py) give the same answers as the numpy code they
replace, on random obstacles with the degenerate cases a plane produces: shared walls, segments
along edges and through vertices, vertices on other obstacles; and they run where their compiled
code cannot be cached."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from planner import PlannerConfig, _kernels, plan
from planner import visibility as vis
from planner.generate import random_scenario
from planner.visibility import PlaneWorld, RingSet, segments_blocked

pytestmark = pytest.mark.skipif(not _kernels.AVAILABLE,
                                reason="numba is not installed or BLOVL_NO_JIT is set: only the "
                                       "numpy code runs, there is nothing to compare")


def test_tolerances_are_the_same():
    assert _kernels.TOL_M == vis.TOL_M
    assert _kernels.TOL_SIN == vis.TOL_SIN


@settings(deadline=None)
@given(st.lists(st.integers(0, 6), max_size=40))
def test_counting_order_is_numpys_stable_argsort(keys):
    keys = np.array(keys, dtype=np.int64)
    np.testing.assert_array_equal(_kernels._counting_order(keys), np.argsort(keys, kind="stable"))


@settings(deadline=None)
@given(st.lists(st.integers(0, 5), max_size=30))
def test_group_index_lists_each_groups_rings_in_order(labels):
    labels = np.array(labels, dtype=np.int64)
    first, members = _kernels._group_index(labels)
    groups = int(labels.max()) + 1 if len(labels) else 0
    assert len(first) == groups + 1
    for g in range(groups):
        np.testing.assert_array_equal(members[first[g]:first[g + 1]], np.nonzero(labels == g)[0])


def _obstacles(draw_seed: int) -> list[shapely.Polygon]:
    """Boxes on a 10 m grid (so that many share walls and corners), some rotated, non-convex or
    with collinear vertices."""
    rng = np.random.default_rng(draw_seed)
    polys = []
    for _ in range(int(rng.integers(2, 9))):
        x0, y0 = rng.integers(0, 8, size=2) * 10.0
        w, h = rng.integers(1, 4, size=2) * 10.0
        kind = rng.integers(0, 4)
        if kind == 0:
            polys.append(shapely.box(x0, y0, x0 + w, y0 + h))
        elif kind == 3:  # a box with a vertex in the middle of each edge (collinear vertices)
            polys.append(shapely.Polygon([(x0, y0), (x0 + w / 2, y0), (x0 + w, y0),
                                          (x0 + w, y0 + h / 2), (x0 + w, y0 + h),
                                          (x0 + w / 2, y0 + h), (x0, y0 + h), (x0, y0 + h / 2)]))
        elif kind == 1:  # an L
            polys.append(shapely.Polygon([(x0, y0), (x0 + w, y0), (x0 + w, y0 + 10),
                                          (x0 + 10, y0 + 10), (x0 + 10, y0 + h + 10),
                                          (x0, y0 + h + 10)]))
        else:
            polys.append(shapely.affinity.rotate(shapely.box(x0, y0, x0 + w, y0 + h),
                                                 float(rng.integers(0, 90)), origin=(x0, y0)))
    return polys


def _segments(rs: RingSet, rng: np.random.Generator, m: int):
    """Segments between vertices, grid points and random points, with their vertex indices."""
    grid = np.stack(np.meshgrid(np.arange(0, 110, 10.0), np.arange(0, 110, 10.0)), -1).reshape(-1, 2)
    pool = np.concatenate([rs.verts, grid, rng.uniform(-5, 105, size=(20, 2))])
    idx = np.concatenate([np.arange(len(rs.verts)), np.full(len(grid) + 20, -1)])
    i = rng.integers(0, len(pool), size=m)
    j = rng.integers(0, len(pool), size=m)
    return pool[i], pool[j], idx[i], idx[j]


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_segments_blocked_agrees(seed):
    rs = RingSet.from_polygons(_obstacles(seed))
    a, b, ia, ib = _segments(rs, np.random.default_rng(seed), 400)
    compiled = segments_blocked(rs, a, b, ia, ib)
    vis.USE_JIT = False
    try:
        reference = segments_blocked(rs, a, b, ia, ib)
    finally:
        vis.USE_JIT = True
    bad = np.nonzero(compiled != reference)[0]
    assert len(bad) == 0, [(a[k].tolist(), b[k].tolist(), int(ia[k]), int(ib[k])) for k in bad[:5]]


def test_segments_blocked_agrees_with_the_numpy_strtree_path(monkeypatch):
    """Above its dense limit the numpy code takes candidate edges from an STRtree, in chunks;
    the kernel tests every edge. Same answers."""
    rs = RingSet.from_polygons(_obstacles(7))
    a, b, ia, ib = _segments(rs, np.random.default_rng(7), 3000)
    compiled = segments_blocked(rs, a, b, ia, ib)
    monkeypatch.setattr(vis, "USE_JIT", False)
    monkeypatch.setattr(vis, "_DENSE_LIMIT", 10)
    monkeypatch.setattr(vis, "_CHUNK_PAIRS", 5000)
    assert np.array_equal(compiled, segments_blocked(rs, a, b, ia, ib))


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**31 - 1), st.sampled_from([1, 2, 7, 256]))
def test_the_search_in_pieces_is_the_search_in_one_call(seed, tests_per_tick):
    """vg2d's A* looks at the clock every few visibility tests (astar_start, astar_steps):
    stopping and going on changes nothing."""
    world = PlaneWorld(_obstacles(seed))
    rng = np.random.default_rng(seed)
    s, t = rng.uniform(-5, 105, size=(2, 2))
    g = world._graph(frozenset(np.unique(world.labels).tolist()))
    whole = vis._lazy_search(g, s, t, None)
    ticks = []
    old = vis._TESTS_PER_TICK
    vis._TESTS_PER_TICK = np.int64(tests_per_tick)
    try:
        pieces = vis._lazy_search(g, s, t, lambda: ticks.append(1))
    finally:
        vis._TESTS_PER_TICK = old
    assert np.array_equal(whole, pieces)
    if whole[0] >= 0 and tests_per_tick == 1:
        assert len(ticks) > len(whole)  # it stopped and went on, at least once per leg


def test_a_tick_that_raises_stops_the_search():
    world = PlaneWorld(_obstacles(3))
    g = world._graph(frozenset(np.unique(world.labels).tolist()))

    class Stop(Exception):
        pass

    def stop():
        raise Stop

    with pytest.raises(Stop):
        world.exact(np.array([-5.0, -5.0]), np.array([105.0, 105.0]), tick=stop)
    assert g.lazy


def _partition(labels: np.ndarray) -> set[frozenset]:
    return {frozenset(np.nonzero(labels == g)[0].tolist()) for g in np.unique(labels)}


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_groups_nodes_and_core_agree(seed):
    polys = _obstacles(seed)
    rng = np.random.default_rng(seed)
    s, t = rng.uniform(-5, 105, size=(2, 2))
    worlds = []
    for jit in (True, False):
        vis.USE_JIT = jit
        try:
            w = PlaneWorld(polys)
            labels = w.labels
            nodes = w._small_group_nodes
            crossed = w.o_bl(s, t)
            try:
                length = float(np.sum(np.hypot(*np.diff(w.exact(s, t), axis=0).T)))
            except vis.NoPathError:
                length = None
            # Core (one compiled call with the kernels), with a band that removes some nodes
            band = PlaneWorld(polys, node_ok=lambda uv: uv[:, 1] < 75.0)
            try:
                core = band.core(s, t)
            except vis.NoPathError:
                core = None
            worlds.append((_partition(labels), nodes, crossed, length, core))
        finally:
            vis.USE_JIT = True
    (p1, n1, c1, l1, k1), (p2, n2, c2, l2, k2) = worlds
    assert p1 == p2
    assert np.array_equal(n1, n2)
    assert np.array_equal(c1, c2)
    assert (k1 is None) == (k2 is None)
    if k1 is not None:
        np.testing.assert_allclose(k1, k2, atol=1e-9)
    assert (l1 is None) == (l2 is None)
    if l1 is not None:
        assert l1 == pytest.approx(l2, abs=1e-6)


@pytest.mark.parametrize("kind", ["paper", "rotated", "convex", "city"])
def test_whole_plans_agree(kind, monkeypatch):
    """blovl3d through the kernels and through numpy: the same path length."""
    scenario = random_scenario(60, seed=11, kind=kind)
    config = PlannerConfig(planner="blovl3d")
    compiled = plan(scenario, config)
    monkeypatch.setattr(vis, "USE_JIT", False)
    reference = plan(scenario, config)
    assert compiled.length_m == pytest.approx(reference.length_m, rel=1e-9)
    assert np.allclose(compiled.waypoints, reference.waypoints, atol=1e-6)


def test_ring_arrays_agree(monkeypatch):
    """RingSet.from_coords: repeated and closing vertices dropped, clockwise rings reversed,
    the derived arrays bit for bit the same."""
    rng = np.random.default_rng(3)
    coords, idx = [], []
    for r in range(30):
        k = int(rng.integers(3, 9))
        ang = np.sort(rng.uniform(0, 2 * np.pi, k))
        ring = np.column_stack([np.cos(ang), np.sin(ang)]) * rng.uniform(1, 20) + rng.uniform(
            -50, 50, 2)
        if r % 3 == 0:
            ring = ring[::-1]  # clockwise
        if r % 4 == 0:
            ring = np.concatenate([ring, ring[:1]])  # closed
        if r % 5 == 0:
            ring = np.concatenate([ring[:2], ring[1:]])  # a repeated vertex
        coords.append(ring)
        idx.append(np.full(len(ring), r))
    coords, idx = np.concatenate(coords), np.concatenate(idx)
    compiled = RingSet.from_coords(coords, idx, n_rings=31)  # ring 30 has no vertices
    monkeypatch.setattr(vis, "USE_JIT", False)
    reference = RingSet.from_coords(coords, idx, n_rings=31)
    for name in ("verts", "nxt", "prv", "owner", "convex", "eo", "ei", "elen", "ebox", "pbox"):
        assert np.array_equal(getattr(compiled, name), getattr(reference, name)), name
    assert compiled.n_rings == reference.n_rings

    # RingSet.subset, including a ring with no vertices and the kernel arguments it carries
    rings = np.array([0, 2, 3, 17, 29, 30])
    monkeypatch.setattr(vis, "USE_JIT", True)
    sub = compiled.subset(rings)
    monkeypatch.setattr(vis, "USE_JIT", False)
    ref = reference.subset(rings)
    for name in ("verts", "nxt", "prv", "owner", "convex", "eo", "ei", "elen", "ebox", "pbox"):
        assert np.array_equal(getattr(sub, name), getattr(ref, name)), name
    assert sub.n_rings == ref.n_rings == len(rings)
    ref._cache.pop("kernel", None)
    for a, b in zip(sub.kernel_args(), ref.kernel_args(), strict=True):
        assert np.array_equal(a, b)


@pytest.mark.parametrize("kind", ["paper", "rotated", "convex", "city"])
def test_cross_sections_agree(kind, monkeypatch):
    """The compiled strip clip gives the numpy code's sections, ring for ring."""
    from planner.frames import base_plane, rotate3d
    from planner.sections import cross_sections, inflate

    scenario = random_scenario(80, seed=5, kind=kind)
    prisms = inflate(scenario.obstacles, scenario.clearance)
    frames = [rotate3d(base_plane(scenario.start, scenario.target), a)
              for a in (0, 10, 30, 45, 60, 120, 135, 150, 170)]
    compiled = [cross_sections(prisms, f) for f in frames]
    monkeypatch.setattr(vis, "USE_JIT", False)
    for f, got in zip(frames, compiled):
        want = cross_sections(prisms, f)
        assert np.array_equal(got.source, want.source)
        assert np.array_equal(got.rings.owner, want.rings.owner)
        assert np.allclose(got.rings.verts, want.rings.verts, atol=1e-9, rtol=0)
        assert len(got) > 0


def test_without_a_writable_cache_the_kernels_compile_per_process():
    """A read-only install run by a user without a writable home: numba finds no cache
    directory. The planner must still import and run (compiling in each process) and say why."""
    code = ("import numba.core.caching as c\n"
            "c.CacheImpl._locator_classes = []  # as if no cache directory were writable\n"
            "import numpy as np\n"
            "from planner import _kernels\n"
            "from planner.visibility import RingSet, segments_blocked\n"
            "rs = RingSet.from_coords(np.array([[0, 0], [10, 0], [10, 10], [0, 10]], float),\n"
            "                         np.zeros(4, dtype=np.int64))\n"
            "print(_kernels.CACHED, segments_blocked(rs, np.array([[-5.0, 5.0]]),\n"
            "                                        np.array([[15.0, 5.0]]))[0])\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=300, check=False)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["False", "True"]
    assert "NUMBA_CACHE_DIR" in r.stderr
