"""The planners on cases with known answers, on random scenarios, on the missions and the city."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import planner
from planner import NoPathError, Obstacle, PlannerConfig, Scenario, ScenarioError, _kernels, plan
from planner.errors import InputError
from planner.scenario import point_prism_distance
from planner.sections import inflate
from tests.conftest import needs_manhattan

PLANNERS = ("blovl2d", "blovl3d", "vg2d")
MARGIN = PlannerConfig().margin_m
MISSIONS = sorted((Path(__file__).resolve().parents[2] / "missions").glob("*.json"))


def sampled_clearance(s: Scenario, w: np.ndarray, step_m: float = 0.5) -> float:
    """Smallest distance from points every ``step_m`` along the path to any obstacle: a second,
    cruder check than verify_path's exact one."""
    pts = [w[:1]]
    for a, b in itertools.pairwise(w):
        n = max(2, int(np.linalg.norm(b - a) / step_m) + 1)
        pts.append(a + np.linspace(0, 1, n)[1:, None] * (b - a))
    pts = np.concatenate(pts)
    if not s.obstacles:
        return math.inf
    return float(point_prism_distance(pts, s.obstacles).min())


def check_plan(s: Scenario, p: planner.Plan) -> None:
    w = p.waypoints
    assert np.array_equal(w[0], s.start) and np.array_equal(w[-1], s.target)
    assert p.length_m == pytest.approx(float(np.linalg.norm(np.diff(w, axis=0), axis=1).sum()))
    assert sampled_clearance(s, w) >= s.clearance - 1e-6
    assert w[:, 2].min() >= s.min_alt - 1e-6
    if s.max_alt is not None:
        assert w[:, 2].max() <= s.max_alt + 1e-6


def one_box(x0, x1, y0, y1, top, clearance=2.0, **kw):
    o = Obstacle(id=1, footprint=[[x0, y0], [x1, y0], [x1, y1], [x0, y1]], base=0.0, top=top)
    return Scenario(start=[0.0, 0.0, 20.0], target=[100.0, 0.0, 20.0], obstacles=(o,),
                    clearance=clearance, min_alt=5.0, max_alt=kw.pop("max_alt", 300.0), **kw)


@pytest.mark.parametrize("name", PLANNERS)
def test_no_obstacle_gives_two_waypoints(name):
    s = Scenario(start=[0, 0, 20], target=[300, 400, 150])
    p = plan(s, PlannerConfig(planner=name))
    assert p.waypoints.tolist() == [[0, 0, 20], [300, 400, 150]]
    assert p.length_m == pytest.approx(math.sqrt(300**2 + 400**2 + 130**2))


def test_one_low_wide_box_is_crossed_over_the_top():
    s = one_box(40, 60, -200, 200, top=30)
    c = s.clearance + MARGIN
    over = 2 * math.hypot(40 - c, 30 + c - 20) + (20 + 2 * c)
    around = 2 * math.hypot(40 - c, 200 + c) + (20 + 2 * c)
    assert over < around
    p = plan(s, PlannerConfig(planner="blovl3d", angles_deg=(0, 90)))
    check_plan(s, p)
    assert p.length_m == pytest.approx(over, abs=1e-6)


def test_one_tall_narrow_box_is_passed_around_the_side():
    s = one_box(40, 60, -10, 10, top=200)
    c = s.clearance + MARGIN
    around = 2 * math.hypot(40 - c, 10 + c) + (20 + 2 * c)
    over = 2 * math.hypot(40 - c, 200 + c - 20) + (20 + 2 * c)
    assert around < over
    for name in PLANNERS:
        cfg = PlannerConfig(planner=name, angles_deg=(0, 90))
        p = plan(s, cfg)
        check_plan(s, p)
        assert p.length_m == pytest.approx(around, abs=1e-6), name


def test_paper_angles_find_a_path_no_longer_than_going_around():
    s = one_box(40, 60, -10, 10, top=40)
    c = s.clearance + MARGIN
    around = 2 * math.hypot(40 - c, 10 + c) + (20 + 2 * c)
    p = plan(s, PlannerConfig(planner="blovl3d"))
    check_plan(s, p)
    assert p.length_m <= around + 1e-6
    assert p.stats.planes_tried >= len(planner.PAPER_ANGLES_DEG)


def test_a_wall_above_max_alt_must_be_passed_around():
    s = one_box(45, 55, -80, 30, top=250, max_alt=200.0)
    c = s.clearance + MARGIN
    around = math.hypot(45 - c, 30 + c) + (10 + 2 * c) + math.hypot(45 - c, 30 + c)
    p = plan(s, PlannerConfig(planner="blovl3d"))
    check_plan(s, p)
    assert p.length_m == pytest.approx(around, abs=1e-6)
    assert p.waypoints[:, 1].max() > 30  # went round the north end, the shorter one


def test_a_corridor_between_walls_is_flown_straight():
    walls = (Obstacle(id="n", footprint=[[20, 6], [80, 6], [80, 30], [20, 30]], base=0, top=250),
             Obstacle(id="s", footprint=[[20, -30], [80, -30], [80, -6], [20, -6]], base=0,
                      top=250))
    s = Scenario(start=[0, 0, 20], target=[100, 0, 20], obstacles=walls, clearance=2.0,
                 min_alt=5, max_alt=200)
    for name in PLANNERS:
        p = plan(s, PlannerConfig(planner=name))
        assert len(p.waypoints) == 2, name
        assert sampled_clearance(s, p.waypoints) == pytest.approx(6.0)


def test_a_corridor_with_a_dogleg():
    # walls leave a gap at y in [20, 40]: the path must turn into it and out again
    walls = (Obstacle(id="a", footprint=[[40, -100], [50, -100], [50, 20], [40, 20]], base=0,
                      top=250),
             Obstacle(id="b", footprint=[[40, 40], [50, 40], [50, 150], [40, 150]], base=0,
                      top=250))
    s = Scenario(start=[0, 0, 20], target=[100, 0, 20], obstacles=walls, clearance=2.0,
                 min_alt=5, max_alt=200)
    for name in PLANNERS:
        p = plan(s, PlannerConfig(planner=name))
        check_plan(s, p)
        through = p.waypoints[(p.waypoints[:, 0] > 35) & (p.waypoints[:, 0] < 55)]
        assert len(through) == 2 and np.all((through[:, 1] > 20) & (through[:, 1] < 40)), name


def test_target_behind_a_taller_obstacle():
    o = Obstacle(id="tower", footprint=[[80, -15], [92, -15], [92, 15], [80, 15]], base=0,
                 top=120)
    s = Scenario(start=[0, 0, 20], target=[100, 0, 40], obstacles=(o,), clearance=3.0,
                 min_alt=5, max_alt=300)
    p = plan(s, PlannerConfig(planner="blovl3d"))
    check_plan(s, p)
    assert len(p.waypoints) >= 3
    assert p.length_m > np.linalg.norm(s.target - s.start)


def test_enclosed_target_raises_no_path_with_a_reason():
    ring = [Obstacle(id=i, footprint=fp, base=0, top=250) for i, fp in enumerate([
        [[70, -30], [130, -30], [130, -20], [70, -20]], [[70, 20], [130, 20], [130, 30], [70, 30]],
        [[70, -30], [80, -30], [80, 30], [70, 30]], [[120, -30], [130, -30], [130, 30], [120, 30]],
    ])]
    s = Scenario(start=[0, 0, 20], target=[100, 0, 20], obstacles=tuple(ring), clearance=1.0,
                 min_alt=5, max_alt=200)
    for name in PLANNERS:
        with pytest.raises(NoPathError) as err:
            plan(s, PlannerConfig(planner=name))
        assert "enclosed" in str(err.value) or "no plane" in str(err.value), name


def test_start_over_a_building_is_refused_by_the_2d_planner_only():
    o = Obstacle(id="shed", footprint=[[-10, -10], [10, -10], [10, 10], [-10, 10]], base=0,
                 top=30)
    s = Scenario(start=[0, 0, 40], target=[100, 0, 20], obstacles=(o,), clearance=2.0,
                 min_alt=5, max_alt=200)
    with pytest.raises(NoPathError, match="lies over obstacle shed"):
        plan(s, PlannerConfig(planner="blovl2d"))
    check_plan(s, plan(s, PlannerConfig(planner="blovl3d")))


def test_the_2d_planner_ignores_obstacles_below_its_altitudes():
    low = Obstacle(id="low", footprint=[[-10, -10], [10, -10], [10, 10], [-10, 10]], base=0,
                   top=15)
    wall = Obstacle(id="wall", footprint=[[45, -20], [55, -20], [55, 20], [45, 20]], base=0,
                    top=100)
    s = Scenario(start=[0, 0, 20], target=[100, 0, 40], obstacles=(low, wall), clearance=2.0,
                 min_alt=5, max_alt=200)
    for name in ("blovl2d", "vg2d"):
        p = plan(s, PlannerConfig(planner=name))
        check_plan(s, p)
        assert len(p.waypoints) == 4, name  # round the wall; the low shed is flown over


def test_extension_rule_is_switchable():
    s = planner.load_scenario(MISSIONS[0])
    for rule in ("touching", "none"):
        p = plan(s, PlannerConfig(planner="blovl3d", extension=rule))
        check_plan(s, p)
        assert p.stats.extension == rule
    with pytest.raises(InputError, match="extension"):  # a ConfigError (formerly ScenarioError)
        PlannerConfig(extension="maybe")


box = st.tuples(st.floats(30, 370), st.floats(-120, 120), st.floats(5, 60), st.floats(5, 60),
                st.floats(5, 120))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(box, min_size=1, max_size=14), st.floats(0, 5), st.sampled_from(PLANNERS))
def test_random_scenarios_are_planned_collision_free(boxes, clearance, name):
    obs = tuple(Obstacle(id=i, footprint=[[x, y], [x + w, y], [x + w, y + h], [x, y + h]],
                         base=0, top=top) for i, (x, y, w, h, top) in enumerate(boxes))
    try:
        s = Scenario(start=[0, 0, 20], target=[400, 10, 60], obstacles=obs, clearance=clearance,
                     min_alt=5, max_alt=200)
    except ScenarioError:
        assume(False)  # an endpoint inside an obstacle: not a valid scenario
    try:
        p = plan(s, PlannerConfig(planner=name))
    except NoPathError as exc:
        if name == "blovl3d":
            # every box can be overflown (tops <= 125 m, max_alt 200 m): only an endpoint in
            # the planner's mitred margin round a corner stops it, and it must say so
            assert "outline the planner keeps clear of" in str(exc), exc
        else:
            # walls: the 2D problem has no path exactly when the endpoints are apart
            assert not _walls_connect(s), exc
        return
    check_plan(s, p)
    if name != "blovl3d":
        assert _walls_connect(s)


def _walls_connect(s: Scenario) -> bool:
    """Independent of the planners: whether start and target lie in one piece of the plane
    outside the inflated footprints of the obstacles the 2D path's altitudes reach."""
    z_lo, z_hi = sorted((s.start[2], s.target[2]))
    prisms = inflate(s.obstacles, s.clearance + PlannerConfig().margin_m)
    walls = [g for g, b, t in zip(prisms.polygons, prisms.base, prisms.top)
             if t > z_lo and b < z_hi]
    free = shapely.box(-1e4, -1e4, 1e4, 1e4).difference(shapely.union_all(walls))
    a, b = shapely.Point(s.start[:2]), shapely.Point(s.target[:2])
    return any(part.contains(a) and part.contains(b) for part in shapely.get_parts(free))


@pytest.mark.parametrize("path", MISSIONS, ids=[p.stem for p in MISSIONS])
@pytest.mark.parametrize("name", ["blovl2d", "blovl3d"])
def test_bundled_missions(path, name):
    s = planner.load_scenario(path)
    p = plan(s, PlannerConfig(planner=name))
    check_plan(s, p)


@pytest.fixture(scope="module")
def manhattan_plan(manhattan):
    """``manhattan_plan(name)``: the city planned by planner ``name`` with the defaults, once
    for the tests of this module that look at it (plans are immutable)."""
    plans: dict[str, planner.Plan] = {}

    def get(name: str) -> planner.Plan:
        if name not in plans:
            plans[name] = plan(manhattan, PlannerConfig(planner=name))
        return plans[name]

    return get


@needs_manhattan
@pytest.mark.slow
@pytest.mark.parametrize("name", ["blovl2d", "blovl3d"])
def test_manhattan_city(manhattan, manhattan_plan, name):
    check_plan(manhattan, manhattan_plan(name))


@needs_manhattan
@pytest.mark.slow
@pytest.mark.skipif(isinstance(_kernels._compiled(), str),
                    reason="without the compiled kernels the exact city graph takes minutes")
def test_manhattan_exact_2d_is_no_longer_than_blovl2d(manhattan, manhattan_plan):
    """vg2d searches the visibility graph among all 1239 footprints (2349 nodes): its path is the
    shortest of the 2D problem, so blovl2d, with the same altitude profile, is never shorter."""
    exact = manhattan_plan("vg2d")
    check_plan(manhattan, exact)
    blovl = manhattan_plan("blovl2d")
    assert exact.length_m <= blovl.length_m + 1e-6
