"""planner.generate: random scenarios like the paper's, and their kinds' properties."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.errors import ScenarioError
from planner.generate import KINDS, PAPER_START, PAPER_TARGET, random_scenario
from planner.io import load_scenario, save_scenario
from planner.scenario import Origin, Scenario, point_prism_distance


def _edges(fp: np.ndarray) -> np.ndarray:
    return np.roll(fp, -1, axis=0) - fp


def _is_convex(poly: shapely.Polygon) -> bool:
    return poly.convex_hull.area - poly.area <= 1e-9 * poly.area


@pytest.mark.parametrize("kind", KINDS)
def test_same_seed_same_scenario_other_seed_other_scenario(kind):
    a = random_scenario(60, seed=11, kind=kind)
    b = random_scenario(60, seed=11, kind=kind)
    c = random_scenario(60, seed=12, kind=kind)
    assert a == b
    assert a.to_dict() == b.to_dict()
    assert a != c


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("n", [0, 1, 7, 150])
def test_n_obstacles_with_ids_1_to_n_inside_the_area(kind, n):
    s = random_scenario(n, seed=5, kind=kind)
    assert isinstance(s, Scenario)
    assert len(s.obstacles) == n
    assert [o.id for o in s.obstacles] == list(range(1, n + 1))
    for o in s.obstacles:
        assert o.base == 0.0
        assert o.footprint.dtype == np.float64 and o.footprint.shape[1] == 2
        assert o.footprint.min() >= 0.0 and o.footprint.max() <= 1000.0


@pytest.mark.parametrize("kind", KINDS)
def test_paper_endpoints_altitude_bounds_and_name(kind):
    s = random_scenario(20, seed=3, kind=kind)
    assert s.start.tolist() == list(PAPER_START)
    assert s.target.tolist() == list(PAPER_TARGET)
    assert s.min_alt == 5.0
    assert s.max_alt == (200.0 if kind == "walls2d" else 300.0)
    assert s.name == f"{kind}-20-seed3"
    assert s.clearance == 5.0


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("clearance", [0.0, 5.0, 30.0])
def test_endpoints_keep_clearance_plus_slack(kind, clearance):
    s = random_scenario(200, seed=2, kind=kind, clearance=clearance)
    d = point_prism_distance(np.stack([s.start, s.target]), s.obstacles)
    assert d.min() >= clearance + 1.0
    assert s.clearance == clearance


@settings(max_examples=40, deadline=None)
@given(kind=st.sampled_from(KINDS), n=st.integers(0, 80), seed=st.integers(0, 2**32 - 1),
       clearance=st.floats(0.0, 25.0))
def test_any_seed_gives_a_valid_scenario_with_clear_endpoints(kind, n, seed, clearance):
    s = random_scenario(n, seed=seed, kind=kind, clearance=clearance)
    assert len(s.obstacles) == n
    if n:
        d = point_prism_distance(np.stack([s.start, s.target]), s.obstacles)
        assert d.min() >= clearance + 1.0
    assert all(o.polygon.is_valid and o.polygon.area > 0 for o in s.obstacles)


@pytest.mark.parametrize("kind", ["paper", "walls2d"])
def test_paper_and_walls2d_are_axis_aligned_rectangles(kind):
    s = random_scenario(150, seed=4, kind=kind)
    for o in s.obstacles:
        e = _edges(o.footprint)
        assert len(o.footprint) == 4
        assert np.all((e[:, 0] == 0) ^ (e[:, 1] == 0)), o.footprint
        lo, hi = o.footprint.min(axis=0), o.footprint.max(axis=0)
        assert np.all(hi - lo >= 10.0 - 0.02) and np.all(hi - lo <= 80.0 + 0.02)


def test_rotated_rectangles_are_turned_away_from_the_axes():
    s = random_scenario(150, seed=4, kind="rotated")
    for o in s.obstacles:
        e = _edges(o.footprint)
        assert len(o.footprint) == 4
        lengths = np.linalg.norm(e, axis=1)
        # Right angles (to the 1 cm rounding) and opposite sides of equal length.
        cos = np.einsum("ij,ij->i", e, np.roll(e, -1, axis=0)) / (lengths * np.roll(lengths, -1))
        assert np.all(np.abs(cos) < 2e-3), o.footprint
        assert np.allclose(lengths[:2], lengths[2:], atol=0.03)
        # Every edge at least ~5 degrees off the east and north axes.
        turn = np.degrees(np.arctan2(e[:, 1], e[:, 0])) % 90.0
        assert np.all((turn > 4.5) & (turn < 85.5)), turn


def test_convex_kind_is_convex_and_not_just_rectangles():
    s = random_scenario(150, seed=4, kind="convex")
    counts = [len(o.footprint) for o in s.obstacles]
    assert all(_is_convex(o.polygon) for o in s.obstacles)
    assert min(counts) >= 3 and max(counts) >= 6
    assert len(set(counts)) > 2


def test_city_is_a_grid_of_separate_buildings_some_l_shaped_some_towers():
    s = random_scenario(150, seed=4, kind="city")
    polys = [o.polygon for o in s.obstacles]
    # Streets: no two buildings touch.
    tree = shapely.STRtree(polys)
    pairs = tree.query(polys, predicate="dwithin", distance=5.0)
    assert np.all(pairs[0] == pairs[1]), "buildings closer than 5 m: no street between them"
    # Lots on a grid: building corners line up in few distinct columns.
    x_min = np.round([o.footprint[:, 0].min() for o in s.obstacles], -1)
    assert len(set(x_min)) < 40
    non_convex = [o for o in s.obstacles if not _is_convex(o.polygon)]
    assert 10 <= len(non_convex) <= 70
    assert all(len(o.footprint) == 6 for o in non_convex)
    tops = np.array([o.top for o in s.obstacles])
    assert np.any(tops > max(s.start[2], s.target[2]))  # taller than the flight
    assert np.any(tops > s.max_alt + s.clearance)  # cannot be flown over at all
    assert np.any(tops < 60.0)


@pytest.mark.parametrize("max_alt", [None, 160.0, 400.0])
def test_walls2d_cannot_be_flown_over_or_under(max_alt):
    s = random_scenario(100, seed=6, kind="walls2d", max_alt=max_alt)
    assert s.max_alt == (200.0 if max_alt is None else max_alt)
    for o in s.obstacles:
        assert o.top > s.max_alt + s.clearance
        assert o.base <= s.min_alt


@pytest.mark.parametrize("kind", ["paper", "rotated", "convex"])
def test_tops_in_the_height_range(kind):
    default = random_scenario(150, seed=8, kind=kind)
    tops = np.array([o.top for o in default.obstacles])
    assert tops.min() >= 10.0 and tops.max() <= 200.0
    custom = random_scenario(150, seed=8, kind=kind, height_m=(40.0, 50.0))
    tops = np.array([o.top for o in custom.obstacles])
    assert tops.min() >= 40.0 and tops.max() <= 50.0


def test_options_origin_name_area_endpoints():
    origin = Origin(lat_deg=47.397742, lon_deg=8.545594, alt_m=488.0)
    s = random_scenario(30, seed=1, origin=origin, name="zurich", area_m=300.0,
                        start=(5.0, 5.0, 30.0), target=(290.0, 280.0, 60.0), size_m=(5.0, 20.0))
    assert s.origin == origin and s.name == "zurich"
    assert s.start.tolist() == [5.0, 5.0, 30.0]
    fp = np.concatenate([o.footprint for o in s.obstacles])
    assert fp.min() >= 0.0 and fp.max() <= 300.0


@pytest.mark.parametrize("kind", KINDS)
def test_json_round_trip_gives_an_equal_scenario(kind, tmp_path):
    origin = Origin(lat_deg=47.397742, lon_deg=8.545594, alt_m=488.0)
    for s in (random_scenario(80, seed=9, kind=kind),
              random_scenario(80, seed=9, kind=kind, origin=origin)):
        path = tmp_path / f"{kind}.json"
        save_scenario(s, path)
        back = load_scenario(path)
        assert back == s
        assert back.origin == s.origin
        assert all(np.array_equal(a.footprint, b.footprint)
                   for a, b in zip(back.obstacles, s.obstacles))


@pytest.mark.parametrize("kwargs, message", [
    ({"n": -1, "seed": 0}, "n:"),
    ({"n": 2.5, "seed": 0}, "n:"),
    ({"n": True, "seed": 0}, "n:"),
    ({"n": 5, "seed": -1}, "seed:"),
    ({"n": 5, "seed": 1.5}, "seed:"),
    ({"n": 5, "seed": 0, "kind": "maze"}, "kind:"),
    ({"n": 5, "seed": 0, "clearance": -1.0}, "clearance:"),
    ({"n": 5, "seed": 0, "clearance": float("nan")}, "clearance:"),
    ({"n": 5, "seed": 0, "area_m": 0.0}, "area_m:"),
    ({"n": 5, "seed": 0, "size_m": (20.0, 10.0)}, "size_m:"),
    ({"n": 5, "seed": 0, "size_m": (0.0, 10.0)}, "size_m:"),
    ({"n": 5, "seed": 0, "size_m": (10.0, 2000.0)}, "size_m:"),
    ({"n": 5, "seed": 0, "kind": "city", "size_m": (10.0, 20.0)}, "size_m:"),
    ({"n": 5, "seed": 0, "kind": "walls2d", "height_m": (10.0, 20.0)}, "height_m:"),
    ({"n": 5, "seed": 0, "height_m": "tall"}, "height_m:"),
    ({"n": 5, "seed": 0, "max_alt": 10.0}, "max_alt"),
    ({"n": 5, "seed": 0, "start": (1.0, 2.0)}, "start:"),
])
def test_bad_arguments_raise_scenario_error_naming_the_argument(kwargs, message):
    n = kwargs.pop("n")
    with pytest.raises(ScenarioError, match=message):
        random_scenario(n, **kwargs)


def test_impossible_placement_raises_instead_of_looping():
    # Rectangles of 990+ m in a 1000 m area always cover the start.
    with pytest.raises(ScenarioError, match="cannot keep"):
        random_scenario(3, seed=0, size_m=(990.0, 1000.0), height_m=(100.0, 200.0))


def test_obstacles_may_overlap_in_dense_scenarios():
    s = random_scenario(200, seed=1)
    polys = [o.polygon for o in s.obstacles]
    assert any(a.intersects(b) for a, b in itertools.combinations(polys, 2))
