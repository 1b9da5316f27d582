"""The quality benchmark's reference path: analytic cases within 0.1 %, its refinement, and the
pieces it is made of (edges, Steiner points, the segment test)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mavlink_bridge.bench import reference as ref_mod
from mavlink_bridge.bench.reference import (
    Reference,
    prism_edges,
    reference_path,
    refinement,
    segment_test,
    steiner_points,
)
from planner import Obstacle, PlannerConfig, Scenario, plan
from planner.generate import random_scenario
from planner.result import path_length
from planner.sections import inflate
from planner.verify import verify_path

MARGIN = PlannerConfig().margin_m


def box(i, x0, y0, x1, y1, top, base=0.0):
    return Obstacle(id=i, footprint=[[x0, y0], [x1, y0], [x1, y1], [x0, y1]], base=base,
                    top=top)


def assert_near(length, analytic, rel=1e-3):
    assert abs(length - analytic) <= rel * analytic, (length, analytic)


def check(r: Reference, s: Scenario):
    assert isinstance(r, Reference)
    assert np.array_equal(r.waypoints[0], s.start) and np.array_equal(r.waypoints[-1], s.target)
    assert math.isclose(r.length_m, path_length(r.waypoints), rel_tol=1e-12)
    verify_path(s, r.waypoints)  # raises if it is not free
    assert r.length_m <= r.graph_length_m + 1e-9


@pytest.mark.parametrize("clearance", [0.0, 5.0])
def test_box_under_a_ceiling_is_flown_around(clearance):
    # the box's top is above the ceiling: the shortest path is the 2D tangent path at 20 m,
    # round two corners of the inflated square (mitred corners of a square stay square)
    s = Scenario(start=[-100, 0, 20], target=[100, 0, 20], obstacles=[box(1, -20, -20, 20, 20,
                                                                          50)],
                 clearance=clearance, max_alt=40)
    h = 20 + clearance + MARGIN
    analytic = 2 * math.hypot(100 - h, h) + 2 * h
    r = reference_path(s, spacing_m=5.0)
    check(r, s)
    assert_near(r.length_m, analytic)
    assert np.allclose(r.waypoints[:, 2], 20.0, atol=1e-6)


@pytest.mark.parametrize("clearance", [0.0, 5.0])
def test_low_box_is_flown_over_its_top_edges(clearance):
    # no ceiling and a low box: over the top is shorter than around; in the vertical plane
    # y = 0 the path runs straight to the inflated near top edge, along the top, straight down
    s = Scenario(start=[-100, 0, 20], target=[100, 0, 20], obstacles=[box(1, -20, -20, 20, 20,
                                                                          30)],
                 clearance=clearance)
    d = clearance + MARGIN
    h, top = 20 + d, 30 + d
    over = 2 * math.hypot(100 - h, top - 20) + 2 * h
    around = 2 * math.hypot(100 - h, h) + 2 * h
    assert over < around
    r = reference_path(s, spacing_m=5.0)
    check(r, s)
    assert_near(r.length_m, over)
    assert r.waypoints[:, 2].max() == pytest.approx(top, abs=1e-6)


def test_two_boxes_under_a_ceiling():
    # two tall boxes side by side on the line: round the corners of both, along their faces
    c = 5.0
    s = Scenario(start=[-150, 0, 20], target=[150, 0, 20],
                 obstacles=[box(1, -60, -20, -20, 20, 100), box(2, 20, -20, 60, 20, 100)],
                 clearance=c, max_alt=60)
    d = c + MARGIN
    analytic = 2 * math.hypot(150 - 60 - d, 20 + d) + (120 + 2 * d)
    r = reference_path(s, spacing_m=5.0)
    check(r, s)
    assert_near(r.length_m, analytic)


def test_wall_with_a_gap():
    # a wall along x = 0 with a gap at |y| < 10; the endpoints are north of it: the path goes
    # through the gap, round the north part's two southern corners
    c = 2.0
    s = Scenario(start=[-100, 80, 20], target=[100, 80, 20],
                 obstacles=[box(1, -5, 10, 5, 300, 100), box(2, -5, -300, 5, -10, 100)],
                 clearance=c, max_alt=60)
    d = c + MARGIN
    analytic = 2 * math.hypot(100 - 5 - d, 80 - (10 - d)) + 2 * (5 + d)
    r = reference_path(s, spacing_m=5.0)
    check(r, s)
    assert_near(r.length_m, analytic)


def test_free_line_is_the_reference():
    s = Scenario(start=[0, 0, 20], target=[100, 50, 60], obstacles=[box(1, 200, 200, 220, 220,
                                                                        50)])
    r = reference_path(s, upper_bound_m=200.0)
    assert r.waypoints.shape == (2, 3) and r.length_m == pytest.approx(
        float(np.linalg.norm(s.target - s.start)))


def _bent_scenario():
    s = random_scenario(20, seed=4, kind="paper", area_m=300.0, start=(10, 10, 20),
                        target=(290, 290, 60), size_m=(20, 60), height_m=(40, 150))
    assert len(s.obstacles) == 20
    return s


def test_refinement_changes_the_length_by_less_than_a_thousandth():
    s = _bent_scenario()
    bound = plan(s, PlannerConfig(planner="blovl3d")).length_m
    rf = refinement(s, upper_bound_m=bound, spacing_m=10.0, levels=3)
    assert rf["spacings_m"] == [10.0, 5.0, 2.5]
    assert len(rf["lengths_m"]) == 3 and len(rf["steps"]) == 2
    # the reference bends here (the case is not a straight line)
    assert reference_path(s, upper_bound_m=bound, spacing_m=10.0).waypoints.shape[0] > 2
    for step in rf["steps"]:
        assert abs(step) < 1e-3, rf
    assert abs(rf["change"]) < 1e-3, rf
    # never longer than the verified path that bounds it
    assert max(rf["lengths_m"]) <= bound + 1e-6


def test_reference_needs_a_bound_that_is_a_path():
    s = Scenario(start=[-100, 0, 20], target=[100, 0, 20],
                 obstacles=[box(1, -20, -20, 20, 20, 50)], clearance=0.0, max_alt=40)
    from planner import PlanningError

    with pytest.raises(PlanningError, match="no path within"):
        reference_path(s, upper_bound_m=150.0, spacing_m=5.0)


def test_edges_follow_the_altitude_band():
    obs = [box(1, 0, 0, 10, 10, 50), box(2, 20, 0, 30, 10, 150),
           box(3, 40, 0, 50, 10, 90, base=30)]
    prisms = inflate(obs, 0.0)
    e = prism_edges(prisms, min_alt=5.0, max_alt=100.0)
    vertical = np.all(e.e0[:, :2] == e.e1[:, :2], axis=1)
    assert np.all(np.isnan(e.prev[~vertical])) and not np.any(np.isnan(e.prev[vertical]))
    # vertical edges: 4 corners each, from max(base, min_alt) to min(top, max_alt)
    spans = sorted({(float(a[2]), float(b[2])) for a, b in zip(e.e0[vertical], e.e1[vertical])})
    assert spans == [(5.0, 50.0), (5.0, 100.0), (30.0, 90.0)]
    assert np.sum(vertical) == 12
    # ring edges: the tops at 50 and 90 (150 is above the ceiling), the floating box's bottom
    zs = sorted({float(z) for z in e.e0[~vertical, 2]})
    assert zs == [30.0, 50.0, 90.0]
    assert np.sum(~vertical) == 12


def test_reflex_corners_have_no_vertical_edge():
    ell = Obstacle(id=1, footprint=[[0, 0], [20, 0], [20, 10], [10, 10], [10, 20], [0, 20]],
                   base=0, top=40)
    e = prism_edges(inflate([ell], 0.0), min_alt=5.0, max_alt=None)
    vertical = np.all(e.e0[:, :2] == e.e1[:, :2], axis=1)
    assert np.sum(vertical) == 5
    assert not np.any(np.all(e.e0[vertical, :2] == [10, 10], axis=1))


@pytest.mark.parametrize("spacing", [3.0, 7.5, 25.0])
def test_steiner_points_are_at_most_the_spacing_apart(spacing):
    prisms = inflate([box(1, 0, 0, 13, 29, 47), box(2, 50, 50, 61, 57, 12)], 0.5)
    e = prism_edges(prisms, min_alt=5.0, max_alt=None)
    pts = steiner_points(e, spacing)
    assert pts.xyz.shape[1] == 3 and pts.prev.shape == (len(pts.xyz), 2)
    assert len(np.unique(np.round(pts.xyz, 9), axis=0)) == len(pts.xyz)
    for a, b in zip(e.e0, e.e1):
        d = b - a
        length = float(np.linalg.norm(d))
        t = (pts.xyz - a) @ d / length ** 2
        on = np.linalg.norm(a + t[:, None] * d - pts.xyz, axis=1) < 1e-9
        ts = np.sort(t[on & (t > -1e-9) & (t < 1 + 1e-9)])
        assert ts[0] == pytest.approx(0.0, abs=1e-9) and ts[-1] == pytest.approx(1.0)
        assert np.max(np.diff(ts)) * length <= spacing + 1e-9


def test_stand_in_segment_test_agrees_with_planner_taut():
    taut = pytest.importorskip("planner.taut")
    if not hasattr(taut, "segments_free"):
        pytest.skip("planner.taut has no segments_free yet")
    from planner._kernels import load

    s = random_scenario(40, seed=3, kind="city")
    prisms = inflate(s.obstacles, s.clearance + MARGIN)
    e = prism_edges(prisms, min_alt=s.min_alt, max_alt=s.max_alt)
    pts = steiner_points(e, 15.0).xyz
    rng = np.random.default_rng(1)
    i, j = rng.integers(0, len(pts), (2, 3000))
    a, b = pts[i], pts[j]
    stand_in = ref_mod._StandInSegments(prisms)(a, b)
    real = taut.segments_free(prisms, a, b, kernels=load("auto"))
    assert stand_in.dtype == bool and stand_in.shape == (3000,)
    assert 0.02 < real.mean() < 0.98  # both answers occur
    assert np.array_equal(stand_in, real)


def test_segment_test_shapes():
    prisms = inflate([box(1, 0, 0, 10, 10, 30)], 1.0)
    free = segment_test(prisms)
    a = np.array([[-5, 5, 10], [-5, 5, 10], [-5, 5, 40]], dtype=float)
    b = np.array([[15, 5, 10], [-5, 20, 10], [15, 5, 40]], dtype=float)
    out = free(a, b)
    assert out.dtype == bool and out.tolist() == [False, True, True]
    assert free(np.zeros((0, 3)), np.zeros((0, 3))).shape == (0,)


def test_docstring_examples():
    import doctest

    result = doctest.testmod(ref_mod, optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0


@pytest.mark.slow
@pytest.mark.parametrize("case, most", [
    # the shortest path climbs over the low obstacles near the start and threads round the tall
    # ones under the ceiling, a path no plane through start and target holds (the plane
    # candidates alone came to 7.4 % over the reference): the level candidates find it
    (("nonconvex", 200, 5.0, 120.0, 1), 1.002),
    # it goes round the first obstacles and then climbs above the target's height over tall
    # ones (1.13 % over before): the splices from the bends find it
    (("nonconvex", 200, 5.0, None, 3), 1.002),
    # it flies just under the ceiling over everything lower (1.32 % over before): the ceiling's
    # level candidate, taken by its length with the climb spread evenly
    (("nonconvex", 200, 5.0, 120.0, 4), 1.005),
    # a level path whose bends slide down only part of the way at first (0.97 % over before:
    # the taut pass stopped where the first part-way step's detours cost more than it saved)
    (("paper", 100, 5.0, 120.0, 1), 1.002),
], ids=lambda v: "-".join(map(str, v)) if isinstance(v, tuple) else str(v))
def test_taut3d_within_a_fraction_of_a_percent_where_it_once_was_not(case, most):
    """taut3d against a reference at 20 m spacing on the held-out scenarios that were over or
    near the 1 % aim in earlier versions (each fixed by the part named beside it)."""
    from mavlink_bridge.bench.quality import _scenario

    s = _scenario(*case)
    p = plan(s, PlannerConfig(planner="taut3d"))
    r = reference_path(s, upper_bound_m=p.length_m, spacing_m=20.0)
    assert p.length_m <= most * r.length_m, (p.length_m, r.length_m)
