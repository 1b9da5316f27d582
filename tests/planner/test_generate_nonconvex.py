"""planner.generate's "nonconvex" kind: L-, U- and T-shaped footprints, told apart by their
geometry alone (vertex count, reflex vertices and where those lie on the ring)."""

from __future__ import annotations

import collections
import math

import numpy as np
import pytest
import shapely

from mavlink_bridge.cli import main
from planner import PlannerConfig, plan
from planner.generate import KINDS, PAPER_START, PAPER_TARGET, random_scenario
from planner.io import load_scenario
from planner.scenario import point_prism_distance

CM = 0.01


def run(argv: list[str]) -> int:
    """The exit code of ``blovl argv``, whether main returns it or argparse exits with it."""
    try:
        return main(argv)
    except SystemExit as exc:
        return int(exc.code or 0)


def _turns(fp: np.ndarray) -> np.ndarray:
    """The cross product of the edges into and out of each vertex (< 0: reflex, for the
    counter-clockwise rings the scenario stores)."""
    into = fp - np.roll(fp, 1, axis=0)
    out = np.roll(fp, -1, axis=0) - fp
    return into[:, 0] * out[:, 1] - into[:, 1] * out[:, 0]


def shape_of(fp: np.ndarray) -> str:
    """"L", "U" or "T" from the footprint's geometry, or "other".

    L: 6 vertices, 1 reflex. U and T: 8 vertices, 2 reflex; a U's two reflex vertices are the
    ends of the notch's bottom edge (neighbours on the ring), a T's have the stem's two bottom
    corners between them (three steps apart on the ring).
    """
    reflex = np.flatnonzero(_turns(fp) < 0)
    n = len(fp)
    if n == 6 and len(reflex) == 1:
        return "L"
    if n == 8 and len(reflex) == 2:
        gap = int(reflex[1] - reflex[0])
        gap = min(gap, n - gap)
        return {1: "U", 3: "T"}.get(gap, "other")
    return "other"


def _frame_extent(fp: np.ndarray) -> tuple[float, float]:
    """The sides of the footprint's box, measured along its first edge and across it."""
    u = fp[1] - fp[0]
    u /= np.linalg.norm(u)
    v = np.array([-u[1], u[0]])
    return float(np.ptp(fp @ u)), float(np.ptp(fp @ v))


def test_the_kind_is_listed():
    assert "nonconvex" in KINDS


def test_same_seed_same_scenario_other_seed_other_scenario():
    a = random_scenario(60, seed=11, kind="nonconvex")
    assert a == random_scenario(60, seed=11, kind="nonconvex")
    assert a.to_dict() == random_scenario(60, seed=11, kind="nonconvex").to_dict()
    assert a != random_scenario(60, seed=12, kind="nonconvex")
    assert a.name == "nonconvex-60-seed11"


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_every_footprint_is_a_valid_clearly_non_convex_l_u_or_t(seed):
    s = random_scenario(200, seed=seed, kind="nonconvex")
    assert len(s.obstacles) == 200
    for o in s.obstacles:
        poly = o.polygon
        assert poly.is_valid and poly.area > 0
        assert poly.area < 0.95 * poly.convex_hull.area, o.id
        assert shape_of(o.footprint) in ("L", "U", "T"), (o.id, o.footprint.tolist())


def test_corners_are_right_angles_and_the_box_is_20_to_100_m():
    s = random_scenario(300, seed=4, kind="nonconvex")
    for o in s.obstacles:
        fp = o.footprint
        into = fp - np.roll(fp, 1, axis=0)
        out = np.roll(fp, -1, axis=0) - fp
        cos = np.einsum("ij,ij->i", into, out) / (np.linalg.norm(into, axis=1)
                                                  * np.linalg.norm(out, axis=1))
        # every corner 90 degrees, within the 1 cm rounding of arms at least 3 m wide
        assert np.abs(cos).max() < 0.01, o.id
        w, h = _frame_extent(fp)
        assert 20.0 - 0.05 <= min(w, h) and max(w, h) <= 100.0 + 0.05, (o.id, w, h)
        assert np.linalg.norm(out, axis=1).min() >= 2.9  # arms, not slivers


def test_all_three_shapes_occur_in_60_obstacles():
    s = random_scenario(60, seed=1, kind="nonconvex")
    counts = collections.Counter(shape_of(o.footprint) for o in s.obstacles)
    assert set(counts) == {"L", "U", "T"}
    assert all(c >= 5 for c in counts.values()), counts


def test_about_a_third_of_each_shape_in_many_random_orientations():
    s = random_scenario(900, seed=7, kind="nonconvex", area_m=5000.0)
    counts = collections.Counter(shape_of(o.footprint) for o in s.obstacles)
    assert set(counts) == {"L", "U", "T"}
    assert all(240 <= c <= 360 for c in counts.values()), counts
    # turned all the way round: the first edge's direction is spread over the circle
    edge = np.array([o.footprint[1] - o.footprint[0] for o in s.obstacles])
    heading = np.degrees(np.arctan2(edge[:, 1], edge[:, 0])) % 360.0
    hist, _ = np.histogram(heading, bins=12, range=(0.0, 360.0))
    assert hist.min() > 0, hist


def test_vertices_on_the_centimetre_grid_inside_the_area_on_the_ground():
    s = random_scenario(150, seed=5, kind="nonconvex")
    fp = np.concatenate([o.footprint for o in s.obstacles])
    np.testing.assert_allclose(fp / CM, np.round(fp / CM), atol=1e-6)
    assert fp.min() >= 0.0 and fp.max() <= 1000.0
    tops = np.array([o.top for o in s.obstacles])
    assert tops.min() >= 10.0 and tops.max() <= 200.0
    assert all(o.base == 0.0 for o in s.obstacles)
    assert (s.min_alt, s.max_alt, s.clearance) == (5.0, 300.0, 5.0)
    assert s.start.tolist() == list(PAPER_START) and s.target.tolist() == list(PAPER_TARGET)


@pytest.mark.parametrize("clearance", [0.0, 5.0, 30.0])
def test_endpoints_are_kept_clear(clearance):
    s = random_scenario(200, seed=2, kind="nonconvex", clearance=clearance)
    d = point_prism_distance(np.stack([s.start, s.target]), s.obstacles)
    assert d.min() >= clearance + 1.0
    # horizontally too: no obstacle stands under or over an endpoint
    for o in s.obstacles:
        for p in (s.start, s.target):
            assert o.polygon.distance(shapely.Point(p[:2])) >= clearance + 1.0


def test_size_and_heights_can_be_changed():
    s = random_scenario(100, seed=3, kind="nonconvex", size_m=(40.0, 50.0),
                        height_m=(60.0, 70.0))
    for o in s.obstacles:
        w, h = _frame_extent(o.footprint)
        assert 40.0 - 0.05 <= min(w, h) and max(w, h) <= 50.0 + 0.05
        assert 60.0 <= o.top <= 70.0
        assert shape_of(o.footprint) in ("L", "U", "T")


def test_every_planner_plans_a_nonconvex_scenario():
    s = random_scenario(30, seed=1, kind="nonconvex")
    for name in ("blovl3d", "blovl2d", "vg2d"):
        p = plan(s, PlannerConfig(planner=name))  # verified against every obstacle
        assert np.array_equal(p.waypoints[0], s.start)
        assert np.array_equal(p.waypoints[-1], s.target)
        assert p.length_m >= math.dist(s.start, s.target) - 1e-9


def test_cli_writes_a_loadable_nonconvex_scenario(tmp_path, capsys):
    out = tmp_path / "nc.json"
    assert run(["scenario", "random", "--kind", "nonconvex", "--n", "20", "--seed", "1",
                "--out", str(out)]) == 0
    assert str(out) in capsys.readouterr().out
    s = load_scenario(out)
    assert s == random_scenario(20, seed=1, kind="nonconvex")
    assert s.name == "nonconvex-20-seed1" and len(s.obstacles) == 20
    assert all(shape_of(o.footprint) in ("L", "U", "T") for o in s.obstacles)
    assert run(["scenario", "show", str(out)]) == 0
    assert "(0 convex, 20 non-convex)" in capsys.readouterr().out


def test_cli_lists_the_kind_in_its_help(capsys):
    assert run(["scenario", "random", "--help"]) == 0
    assert "nonconvex" in capsys.readouterr().out
