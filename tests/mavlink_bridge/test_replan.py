"""Paths in flight (mavlink_bridge.replan) and the way out of an obstacle's clearance
(planner.free_point): every path keeps the clearance where it says it does, starts where the
vehicle is and ends at the target."""

from __future__ import annotations

import numpy as np
import pytest

import planner
import planner.generate
from mavlink_bridge.replan import (
    Extras,
    World,
    deviation_m,
    first_blocked,
    initial_path,
    land_is_clear,
    path_from,
    path_home,
)
from planner import NoPathError, Obstacle, Origin, Scenario
from planner.errors import VerificationError
from planner.scenario import point_prism_distance
from planner.verify import check_segments

ORIGIN = Origin(lat_deg=47.397742, lon_deg=8.545594, alt_m=488.0)


def box(oid, x0, y0, x1, y1, top=60.0, base=0.0):
    return Obstacle(id=oid, footprint=[[x0, y0], [x1, y0], [x1, y1], [x0, y1]], base=base,
                    top=top)


def scenario(obstacles=(), **kw):
    kw.setdefault("start", [0.0, 0.0, 20.0])
    kw.setdefault("target", [300.0, 0.0, 30.0])
    return Scenario(obstacles=tuple(obstacles), clearance=5.0, min_alt=10.0, max_alt=120.0,
                    origin=ORIGIN, **kw)


WALL = box("wall", 140, -60, 160, 60, top=200.0)


def assert_keeps_clearance(world, fp):
    """Every segment flagged as checked keeps the clearance (independent of the flags'
    bookkeeping: each one measured on its own)."""
    for k, ok in enumerate(fp.checked):
        if ok:
            check_segments(fp.waypoints[k:k + 2], world.obstacles, world.clearance)


def test_initial_path_climbs_at_home_then_goes_round_the_wall():
    w = World(scenario([WALL]))
    fp = initial_path(w, home_enu=[-10.0, 5.0, 0.0])
    assert fp.takeoff and fp.first_item == 2
    np.testing.assert_allclose(fp.waypoints[0], [-10, 5, 0])
    np.testing.assert_allclose(fp.waypoints[1], [-10, 5, 20])  # straight up to the start's altitude
    assert any(np.allclose(p, w.scenario.start) for p in fp.waypoints)  # then the start
    np.testing.assert_allclose(fp.waypoints[-1], w.target)
    assert fp.checked.all()
    assert_keeps_clearance(w, fp)
    # the margin: flight paths keep more than the clearance
    d = point_prism_distance(fp.waypoints[2:], w.obstacles).min()
    assert d >= w.clearance + 1.0


def test_the_climb_next_to_a_building_is_refused_naming_it():
    w = World(scenario([box("tower", 2, -5, 12, 5, top=90.0)], start=[30.0, 30.0, 20.0]))
    with pytest.raises(VerificationError, match="tower"):
        initial_path(w, home_enu=[0.0, 0.0, 0.0])


def test_path_from_a_point_in_the_air_starts_there():
    w = World(scenario([WALL]))
    p = np.array([100.0, 20.0, 40.0])
    fp = path_from(w, p)
    np.testing.assert_allclose(fp.waypoints[0], p)
    np.testing.assert_allclose(fp.waypoints[-1], w.target)
    assert fp.first_item == 1 and not fp.note and fp.checked.all()
    assert_keeps_clearance(w, fp)


@pytest.mark.parametrize("where", ["inside the clearance", "inside the obstacle"])
def test_a_vehicle_within_the_clearance_gets_out_by_the_shortest_way_first(where):
    w = World(scenario([WALL]))
    p = np.array([137.0, 10.0, 40.0]) if where == "inside the clearance" else \
        np.array([142.0, 10.0, 40.0])
    fp = path_from(w, p)
    assert "out of it by the shortest way" in fp.note and "wall" in fp.note
    assert not fp.checked[0] and fp.checked[1:].all()
    q = fp.waypoints[1]
    # straight out west (the nearest face), beyond clearance + margin
    assert q[0] < 140 - w.clearance and abs(q[1] - p[1]) < 1e-6 and abs(q[2] - p[2]) < 1e-6
    assert_keeps_clearance(w, fp)


def test_free_point_goes_up_when_that_is_shorter():
    low = box("slab", -50, -50, 50, 50, top=30.0, base=0.0)
    q = planner.free_point([0.0, 0.0, 28.0], [low], clearance=5.0, max_alt=200.0)
    assert q[:2].tolist() == [0.0, 0.0] and q[2] > 35.0


def test_free_point_of_a_point_that_is_free_is_the_point_itself():
    p = [0.0, 0.0, 50.0]
    assert planner.free_point(p, [WALL], clearance=5.0).tolist() == p


@pytest.mark.parametrize("seed", range(5))
def test_free_point_is_outside_every_inflated_obstacle_and_no_further_than_needed(seed):
    rng = np.random.default_rng(seed)
    obstacles = [box(k, *(c := rng.uniform(0, 200, 2)), *(c + rng.uniform(10, 40, 2)),
                     top=float(rng.uniform(20, 100))) for k in range(12)]
    for _ in range(20):
        p = np.array([*rng.uniform(0, 220, 2), rng.uniform(10, 90)])
        q = planner.free_point(p, obstacles, clearance=5.0, min_alt=10.0, max_alt=150.0,
                               margin_m=1.0)
        assert point_prism_distance(q[None], obstacles).min() >= 6.0 - 1e-6
        assert 10.0 <= q[2] <= 150.0
        if point_prism_distance(p[None], obstacles).min() >= 6.0:
            assert q.tolist() == p.tolist()  # free already: the point itself
        else:
            # never further than the way straight up over everything
            assert np.linalg.norm(q - p) <= max(0.0, 100 + 6.1 - p[2]) + 1e-6


def test_an_extra_obstacle_around_the_target_means_no_path():
    w = World(scenario([WALL]), Extras(obstacles=(box("file:cap", 280, -20, 320, 20, top=300),)))
    with pytest.raises(NoPathError):
        path_from(w, [100.0, 20.0, 40.0])


def test_the_file_target_replaces_the_scenario_target():
    w = World(scenario([WALL]), Extras(target=[250.0, 80.0, 50.0]))
    fp = path_from(w, [100.0, 20.0, 40.0])
    np.testing.assert_allclose(fp.waypoints[-1], [250, 80, 50])


def test_a_target_near_an_obstacle_plans_with_a_smaller_margin():
    near = box("near", 303, -10, 320, 10, top=100.0)  # 3 m + clearance 5 from the target? no: 3
    s = scenario([near], target=[295.0, 0.0, 30.0])   # 8 m from it: inside clearance + margin 2
    fp = path_from(World(s), [100.0, 0.0, 30.0])
    np.testing.assert_allclose(fp.waypoints[-1], [295, 0, 30])


def test_path_home_ends_with_the_descent_to_the_ground_at_home():
    w = World(scenario([WALL]))
    home = np.array([-10.0, 5.0, 0.0])
    fp = path_home(w, [250.0, 10.0, 40.0], home_enu=home, altitude_m=20.0)
    assert fp.land
    np.testing.assert_allclose(fp.waypoints[-1], home)
    np.testing.assert_allclose(fp.waypoints[-2], [-10, 5, 20])
    assert fp.item_points().shape[0] == len(fp.waypoints) - 2  # no item for the ground point
    assert_keeps_clearance(w, fp)


def test_land_is_clear_only_where_the_column_below_is():
    w = World(scenario([WALL]))
    assert land_is_clear(w, [100.0, 0.0, 40.0]) == (True, "")
    ok, why = land_is_clear(w, [150.0, 0.0, 220.0])  # over the wall
    assert not ok and "wall" in why


def test_deviation_is_the_distance_to_the_rest_of_the_path():
    w = np.array([[0.0, 0, 20], [100, 0, 20], [100, 100, 20]])
    assert deviation_m(w, 1, [50.0, 7.0, 20.0]) == pytest.approx(7.0)
    assert deviation_m(w, 2, [50.0, 7.0, 20.0]) == pytest.approx(50.0)  # the first leg is done
    assert deviation_m(w, 2, [100.0, 50.0, 26.0]) == pytest.approx(6.0)


def test_first_blocked_names_the_segment_and_the_obstacle():
    w = World(scenario([WALL]))
    assert first_blocked(w, np.array([[0.0, 0, 30], [100, 0, 30]])) is None
    why = first_blocked(w, np.array([[0.0, 0, 30], [100, 0, 30], [200, 0, 30]]))
    assert "segment 1" in why and "wall" in why
    # an unchecked segment (a way out of the clearance) is not held to it
    assert first_blocked(w, np.array([[0.0, 0, 30], [100, 0, 30], [200, 0, 30]]),
                         checked=[True, False]) is None


@pytest.mark.parametrize("seed", range(6))
def test_random_positions_in_a_city_give_verified_paths_or_a_reason(seed):
    s = planner.generate.random_scenario(n=40, seed=seed, kind="city", area_m=400.0,
                                         start=(10, 10, 20), target=(380, 370, 40),
                                         origin=ORIGIN)
    w = World(s)
    rng = np.random.default_rng(seed)
    for _ in range(4):
        p = np.array([*rng.uniform(0, 400, 2), rng.uniform(s.min_alt, 80)])
        try:
            fp = path_from(w, p)
        except NoPathError as exc:
            assert str(exc)
            continue
        np.testing.assert_allclose(fp.waypoints[0], p)
        np.testing.assert_allclose(fp.waypoints[-1], s.target)
        assert_keeps_clearance(w, fp)
        if fp.note:
            assert not fp.checked[0]
        assert fp.waypoints[fp.first_item:, 2].min() >= s.min_alt - 1e-6
