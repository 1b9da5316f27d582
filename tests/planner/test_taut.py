"""taut3d, the default planner: analytic shortest paths, never longer than blovl3d on a seeded
set (it no longer contains BLOVL3D's path, so this is measured, not built in), and the 3D
free-space test and the taut solver of its shortening pass against independent oracles."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import shapely

from planner import NoPathError, Obstacle, PlannerConfig, Scenario, plan
from planner.generate import random_scenario
from planner.result import path_length
from planner.sections import inflate
from planner.taut import pull_taut, segments_free
from planner.verify import verify_path

#: The planner's inflation beyond the clearance (PlannerConfig.margin_m).
D = PlannerConfig().margin_m


def box(oid, x0, y0, x1, y1, top, base=0.0):
    return Obstacle(id=oid, footprint=[[x0, y0], [x1, y0], [x1, y1], [x0, y1]], base=base,
                    top=top)


def polyline(*pts):
    return sum(math.dist(p, q) for p, q in itertools.pairwise(pts))


def taut(s: Scenario):
    return plan(s, PlannerConfig(planner="taut3d"))


# -- analytic cases: the shortest path is known; taut3d within 0.1 % of it --------------------

def test_single_box_passed_over_the_top():
    # wide enough that going round is far longer: the shortest path crosses the inflated top
    s = Scenario(start=[0, 0, 20], target=[100, 0, 20],
                 obstacles=[box(1, 40, -300, 60, 300, 30)])
    expect = 2 * math.hypot(40 - D, 30 + D - 20) + (20 + 2 * D)
    p = taut(s)
    assert p.length_m == pytest.approx(expect, abs=1e-6)  # well within 0.1 %
    assert p.length_m >= expect - 1e-6  # never shorter than the shortest path
    assert p.waypoints[:, 2].max() == pytest.approx(30 + D, abs=1e-6)


def test_single_box_around_a_corner_under_a_ceiling():
    # too tall to cross under the ceiling; the short side (y = -10) is the way round, and the
    # altitude changes by 10 m, so the taut path's profile is linear in the distance flown
    s = Scenario(start=[0, 0, 20], target=[100, 0, 30], max_alt=60,
                 obstacles=[box(1, 40, -10, 60, 80, 100)])
    flat = polyline((0, 0), (40 - D, -10 - D), (60 + D, -10 - D), (100, 0))
    expect = math.hypot(flat, 10.0)
    p = taut(s)
    assert p.length_m == pytest.approx(expect, abs=1e-6)  # well within 0.1 %
    assert p.length_m >= expect - 1e-6


def test_two_boxes_in_a_zigzag():
    s = Scenario(start=[0, 0, 20], target=[100, 0, 20], max_alt=60,
                 obstacles=[box(1, 20, -100, 40, 5, 100), box(2, 60, -5, 80, 100, 100)])
    expect = polyline((0, 0), (20 - D, 5 + D), (40 + D, 5 + D), (60 - D, -5 - D),
                      (80 + D, -5 - D), (100, 0))
    p = taut(s)
    assert p.length_m == pytest.approx(expect, abs=1e-6)  # well within 0.1 %
    assert p.length_m >= expect - 1e-6


def test_wall_with_a_gap():
    s = Scenario(start=[0, 60, 20], target=[100, 50, 20], max_alt=60,
                 obstacles=[box(1, 49, 5, 51, 500, 100), box(2, 49, -500, 51, -5, 100)])
    expect = polyline((0, 60), (49 - D, 5 - D), (51 + D, 5 - D), (100, 50))
    p = taut(s)
    assert p.length_m == pytest.approx(expect, abs=1e-6)  # well within 0.1 %
    assert p.length_m >= expect - 1e-6


def test_slot_under_a_floating_volume_below_a_ceiling():
    # a no-fly volume from 40 m to 200 m, wide, and a ceiling at 150 m: the way is beneath it,
    # round its bottom edges
    s = Scenario(start=[0, 0, 60], target=[100, 0, 60], max_alt=150,
                 obstacles=[box(1, 40, -400, 60, 400, 200, base=40)])
    expect = 2 * math.hypot(40 - D, 60 - (40 - D)) + (20 + 2 * D)
    p = taut(s)
    assert p.length_m == pytest.approx(expect, abs=1e-6)  # well within 0.1 %
    assert p.length_m >= expect - 1e-6
    assert p.waypoints[:, 2].min() == pytest.approx(40 - D, abs=1e-6)


def test_no_path_says_why():
    # the target boxed in on every side up to above the ceiling
    ring = [box(i, *b, 100) for i, b in enumerate(
        [(40, 40, 60, 42), (40, 58, 60, 60), (40, 40, 42, 60), (58, 40, 60, 60)])]
    s = Scenario(start=[0, 0, 20], target=[50, 50, 20], max_alt=60, obstacles=ring)
    with pytest.raises(NoPathError, match="taut3d"):
        taut(s)


# -- never longer than blovl3d ----------------------------------------------------------------

@pytest.mark.parametrize("kind", ["paper", "rotated", "convex", "city", "walls2d"])
@pytest.mark.parametrize("clearance", [0.0, 5.0])
def test_never_longer_than_blovl3d(kind, clearance):
    for seed in (1, 2):
        s = random_scenario(60, seed=seed, kind=kind, clearance=clearance)
        b = plan(s, PlannerConfig(planner="blovl3d"))
        t = plan(s, PlannerConfig(planner="taut3d"))
        assert t.length_m <= b.length_m + 1e-6, (kind, clearance, seed)
        verify_path(s, t.waypoints)


def test_exact_where_the_problem_is_2d():
    # walls2d: every obstacle rises above the ceiling, so vg2d's path is the shortest one
    for seed in (1, 2, 3):
        s = random_scenario(80, seed=seed, kind="walls2d", clearance=5.0)
        exact = plan(s, PlannerConfig(planner="vg2d")).length_m
        assert plan(s, PlannerConfig(planner="taut3d")).length_m == pytest.approx(exact,
                                                                                  rel=1e-4)


# -- the shortening pass on its own -----------------------------------------------------------

def test_pull_taut_slides_a_bend_to_the_unfolded_straight_line(kernels):
    # one tall box; a path round its corner at the wrong height: the bend slides down the
    # vertical edge to where the unfolded path is straight
    s = Scenario(start=[0, 0, 10], target=[100, 0, 50], max_alt=200,
                 obstacles=[box(1, 40, -10, 60, 80, 100)])
    pr = inflate(s.obstacles, D)
    c1, c2 = (40 - D, -10 - D), (60 + D, -10 - D)
    bent = np.array([[0, 0, 10], [*c1, 90.0], [*c2, 12.0], [100, 0, 50]])
    out = pull_taut(pr, bent, scenario=s, kernels=kernels)
    flat = polyline((0, 0), c1, c2, (100, 0))
    assert path_length(out) == pytest.approx(math.hypot(flat, 40.0), abs=1e-6)
    verify_path(s, out)


def test_pull_taut_drops_bends_it_does_not_need(kernels):
    s = Scenario(start=[0, 0, 20], target=[100, 0, 20], obstacles=[box(1, 40, 50, 60, 60, 30)])
    pr = inflate(s.obstacles, D)
    detour = np.array([[0, 0, 20], [30, -20, 20], [70, 20, 40], [100, 0, 20]])
    out = pull_taut(pr, detour, scenario=s, kernels=kernels)
    assert out.tolist() == [[0, 0, 20], [100, 0, 20]]


def test_pull_taut_never_enters_an_obstacle_it_did_not(kernels):
    # the straight shortcut of the bend runs through a second box: the bend may not take it
    s = Scenario(start=[0, 0, 20], target=[100, 0, 20], max_alt=60,
                 obstacles=[box(1, 40, -10, 60, 80, 100), box(2, 45, -40, 55, -12, 100)])
    pr = inflate(s.obstacles, D)
    path = plan(s, PlannerConfig(planner="blovl3d")).waypoints
    out = pull_taut(pr, path, scenario=s, kernels=kernels)
    verify_path(s, out)
    assert path_length(out) <= path_length(path) + 1e-9


# -- the 3D free-space test against shapely ---------------------------------------------------

def _shapely_enters(a, b, prisms, eps):
    """Oracle: does segment a -> b meet a prism shrunk by eps (its slab and its footprint)?"""
    for k in range(len(prisms)):
        lo, hi = prisms.base[k] + eps, prisms.top[k] - eps
        dz = b[2] - a[2]
        if dz == 0:
            if not lo < a[2] < hi:
                continue
            t0, t1 = 0.0, 1.0
        else:
            ta, tb = (lo - a[2]) / dz, (hi - a[2]) / dz
            t0, t1 = max(0.0, min(ta, tb)), min(1.0, max(ta, tb))
            if t1 <= t0:
                continue
        p0, p1 = a + t0 * (b - a), a + t1 * (b - a)
        core = prisms.polygons[k].buffer(-eps, join_style="mitre")
        g = shapely.LineString([p0[:2], p1[:2]]) if np.any(p0[:2] != p1[:2]) else \
            shapely.Point(p0[:2])
        if g.intersects(core):
            return True
    return False


def test_segments_free_agrees_with_shapely(kernels):
    s = random_scenario(30, seed=4, kind="city", clearance=2.0)
    pr = inflate(s.obstacles, 2.01)
    rng = np.random.default_rng(7)
    a = rng.uniform([0, 0, 0], [1000, 1000, 220], (300, 3))
    b = a + rng.normal(0, 120, (300, 3))
    b[:40, :2] = a[:40, :2]  # vertical segments
    b[40:80, 2] = a[40:80, 2]  # level ones
    got = segments_free(pr, a, b, kernels=kernels)
    want = np.array([not _shapely_enters(a[i], b[i], pr, 1e-6) for i in range(len(a))])
    assert got.tolist() == want.tolist()
    assert 30 < int((~want).sum()) < 270  # the sample has both kinds


def test_segments_free_along_faces_and_over_tops(kernels):
    pr = inflate([box(1, 0, 0, 10, 10, 30)], 0.0)
    a = np.array([[0, -5, 10], [-5, 0, 30], [0, 0, 5], [5, 5, 5], [0, 0, 10]], dtype=float)
    b = np.array([[0, 15, 10], [15, 10, 30], [10, 10, 25], [5, 5, 40], [10, 10, 10]],
                 dtype=float)
    # along a face and over the top are free; through the inside, straight up through it and
    # along the footprint's diagonal at 10 m are not
    assert segments_free(pr, a, b, kernels=kernels).tolist() == [True, True, False, False,
                                                                  False]


# -- the climb limit --------------------------------------------------------------------------

def test_climb_limit_makes_it_go_round_instead_of_over():
    # over the top climbs at atan(10 / 40) = 14 degrees; with a 10 degree limit the way is
    # round the box (level), which is longer
    obstacles = [box(1, 40, -30, 60, 30, 30)]
    free = Scenario(start=[0, 0, 20], target=[100, 0, 20], obstacles=obstacles)
    over = taut(free)
    assert over.waypoints[:, 2].max() > 30
    limited = free.replace(max_climb_deg=10.0, max_descent_deg=10.0)
    p = taut(limited)
    verify_path(limited, p.waypoints)
    assert p.length_m > over.length_m
    dz = np.diff(p.waypoints[:, 2])
    h = np.hypot(*np.diff(p.waypoints[:, :2], axis=0).T)
    assert np.degrees(np.arctan2(np.abs(dz), h)).max() <= 10.0
    expect = polyline((0, 0), (40 - D, -30 - D), (60 + D, -30 - D), (100, 0))
    assert p.length_m == pytest.approx(expect, abs=1e-6)


def test_a_target_steeper_than_the_limit_says_so():
    s = Scenario(start=[0, 0, 20], target=[50, 0, 80], max_climb_deg=30.0)
    with pytest.raises(NoPathError, match="climb limits"):
        taut(s)


def test_planners_that_ignore_the_limit_say_which_one_honours_it():
    s = Scenario(start=[0, 0, 20], target=[100, 0, 20], max_climb_deg=10.0,
                 obstacles=[box(1, 40, -300, 60, 300, 30)])
    with pytest.raises(NoPathError, match="blovl3d does not plan for the climb limits.*taut3d"):
        plan(s, PlannerConfig(planner="blovl3d"))


def test_flight_levels_over_the_tops_above_the_endpoints_the_ceiling_and_the_higher_end():
    from planner.planners import TAUT_LEVELS, _levels
    from planner.sections import inflate

    tops = [30.0, 50.0, 70.0, 90.0, 110.0, 130.0, 150.0, 170.0, 190.0, 210.0, 230.0]
    obstacles = [Obstacle(id=i, footprint=[[100 * i, 10], [100 * i + 20, 10],
                                           [100 * i + 20, 30], [100 * i, 30]], base=0, top=t)
                 for i, t in enumerate(tops)]
    s = Scenario(start=[-50, 0, 20], target=[1200, 0, 60], obstacles=obstacles, clearance=0,
                 max_alt=200)
    levels = _levels(s, inflate(s.obstacles, 0.01))
    # above both endpoints (60 m) and below the ceiling: 70..190 m, inflated by 1 cm
    eligible = [t + 0.01 for t in tops if 60 < t + 0.01 < 200]
    assert levels[0] == 60.0  # the higher endpoint's height: climb first, then level
    assert levels[-1] == 200.0  # the ceiling: over everything lower
    assert len(levels) <= TAUT_LEVELS + 2
    assert max(eligible) + 1e-3 == pytest.approx(levels[-2])  # the highest top always
    for z in levels[1:-1]:
        assert any(z == pytest.approx(t + 1e-3) for t in eligible), z


def test_raises_lift_the_line_just_over_the_tops_within_the_ceiling():
    from planner.planners import _RAISE_MIN_M, TAUT_RAISES, _raises
    from planner.sections import inflate

    # the line climbs from 20 m at x = 0 to 120 m at x = 1000: at the centre of box i (x =
    # 100 i + 10) it is at 21 + 10 i m; a box of top 70 at i = 2 is 29 m over it
    tops = [40.0, 250.0, 70.0, 60.0, 75.0, 100.0, 130.0, 150.0, 200.0]
    obstacles = [Obstacle(id=i, footprint=[[100 * i, 10], [100 * i + 20, 10],
                                           [100 * i + 20, 30], [100 * i, 30]], base=0, top=t)
                 for i, t in enumerate(tops)]
    s = Scenario(start=[0, 0, 20], target=[1000, 0, 120], obstacles=obstacles, clearance=0,
                 max_alt=180)
    ups = _raises(s, inflate(s.obstacles, 0.0))
    over = [t + 1e-3 - (21 + 10 * i) for i, t in enumerate(tops)]
    # raised by at least the least raise, and the lower endpoint (20 m) raised stays under the
    # ceiling (180 m): the box of top 250 is left out
    eligible = sorted(u for u in over if _RAISE_MIN_M <= u < 160)
    assert any(0 < u < _RAISE_MIN_M for u in over) and any(u >= 160 for u in over)
    assert 0 < len(ups) <= TAUT_RAISES
    assert ups[-1] == pytest.approx(eligible[-1])
    for u in ups:
        assert any(u == pytest.approx(e) for e in eligible), u
    assert _raises(s.replace(target=[1000, 0, 20.5]), inflate(s.obstacles, 0.0)) == []


def test_a_subset_of_prisms_is_the_same_as_making_it_anew():
    from planner.sections import Prisms, inflate

    s = random_scenario(30, seed=5)
    prisms = inflate(s.obstacles, 1.0)
    idx = [7, 2, 19, 3]
    sub = prisms.subset(idx)
    anew = Prisms.from_rings([prisms.ids[i] for i in idx], [prisms.rings[i] for i in idx],
                             prisms.base[idx], prisms.top[idx])
    assert sub.ids == anew.ids and len(sub) == 4
    for name in ("base", "top", "convex", "verts", "offsets", "bounds"):
        np.testing.assert_array_equal(getattr(sub, name), getattr(anew, name), err_msg=name)
    assert all(a.equals(b) for a, b in zip(sub.polygons, anew.polygons))
    assert len(prisms.subset([])) == 0


@pytest.mark.parametrize("climbs", [True, False])
def test_splices_go_on_to_the_higher_end_over_what_the_path_went_round(kernels, climbs):
    from planner.planners import _splices
    from planner.progress import Budget

    # a tall box passed round its corner, then a low wide one passed round its far end: from
    # the bend after the tall box the vertical plane to the (higher) target goes over the low
    # one, far shorter; the same path flown the other way splices from the (higher) start
    s = Scenario(start=[0, 0, 20], target=[200, 0, 25], max_alt=150,
                 obstacles=[box(1, 40, -30, 60, 10, 120), box(2, 120, -60, 140, 60, 30)])
    w = np.array([[0, 0, 20], [40 - D, -30 - D, 20], [60 + D, -30 - D, 20],
                  [120 - D, -60 - D, 20], [140 + D, -60 - D, 20], [200, 0, 25]])
    if not climbs:
        s = s.replace(start=s.target, target=s.start)
        w = w[::-1].copy()
    pr = inflate(s.obstacles, D)
    cfg = PlannerConfig()
    assert np.all(segments_free(pr, w[:-1], w[1:], kernels=kernels))
    found = _splices(s, pr, cfg, kernels, Budget(cfg.planner), w)
    assert found
    for name, c in found:
        assert path_length(c) < path_length(w), name
        verify_path(s, c)
    name, c = found[0]
    if not climbs:  # compare as flown from the lower end
        c, w = c[::-1], w[::-1]
    assert name == ("on from bend 2" if climbs else "up to bend 3")
    np.testing.assert_array_equal(c[:3], w[:3])
    # the rest lies in the vertical plane through that bend and the higher end, over the low box
    d = w[-1, :2] - w[2, :2]
    rel = c[2:, :2] - w[2, :2]
    assert np.allclose(rel[:, 0] * d[1] - rel[:, 1] * d[0], 0.0, atol=1e-6)
    assert c[3:-1, 2].max() == pytest.approx(30 + D)


def test_falls_back_on_blovl3d_where_no_plane_through_the_endpoints_has_a_path(monkeypatch):
    from planner import planners

    s = random_scenario(40, seed=3)
    monkeypatch.setattr(planners, "_plane_exact", lambda *a, **k: None)
    p = taut(s)
    assert p.stats.extra["candidate"].startswith("blovl3d")
    verify_path(s, p.waypoints)
    assert p.length_m <= plan(s, PlannerConfig(planner="blovl3d")).length_m + 1e-6
