"""mavlink_bridge.plot: PNG pictures of scenarios and plans (top view and 3D view)."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest

from mavlink_bridge.plot import draw_3d_view, draw_top_view, plot_scenario, render_png
from planner.generate import random_scenario
from planner.io import load_scenario
from planner.result import Plan
from planner.scenario import Obstacle, Scenario

REPO = Path(__file__).resolve().parents[2]
MANHATTAN = REPO.parent / "shared" / "data" / "osm-manhattan-ues" / "scenario.json"
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"

WAYPOINTS = [[26.48, 18.29, 20.0], [143.76, 171.24, 41.05], [394.24, 378.76, 69.72],
             [576.76, 581.24, 98.77], [817.76, 834.25, 133.93], [959.76, 960.92, 150.0]]


def _planes(start, target, angles_deg=(0, 10, 30, 45, 60, 120, 135, 150, 170)) -> list[dict]:
    """Planes through the base line start -> target, turned about it, as the planner logs them."""
    o = np.asarray(start, dtype=float)
    d = np.asarray(target, dtype=float) - o
    length = float(np.linalg.norm(d))
    u = d / length
    h = np.cross([0.0, 0.0, 1.0], u)
    h /= np.linalg.norm(h)
    n = np.cross(u, h)
    out = []
    for a in angles_deg:
        r = np.radians(a)
        v = np.cos(r) * h + np.sin(r) * n
        out.append({"origin": o.tolist(), "axis_u": u.tolist(), "axis_v": v.tolist(),
                    "angle_deg": float(a), "extent_m": [0.0, length, -150.0, 150.0]})
    return out


@pytest.fixture(scope="module")
def paper():
    return random_scenario(150, seed=3)


@pytest.fixture(scope="module")
def plan_with_planes():
    return Plan(waypoints=WAYPOINTS, planner="test",
                stats={"planes": _planes(WAYPOINTS[0], WAYPOINTS[-1])})


def _png_size(data: bytes) -> tuple[int, int]:
    assert data[:8] == PNG_SIGNATURE
    assert data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


@pytest.mark.parametrize("with_plan, show_planes", [(False, False), (True, False), (True, True)])
def test_writes_a_valid_png(paper, plan_with_planes, tmp_path, with_plan, show_planes):
    out = tmp_path / "p.png"
    plot_scenario(paper, plan_with_planes if with_plan else None, out, show_planes=show_planes)
    data = out.read_bytes()
    assert len(data) > 20_000
    width, height = _png_size(data)
    assert (width, height) == (16 * 110, round(7.6 * 110))
    assert data.endswith(b"IEND\xaeB`\x82")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.png"]  # no temporary left behind


def test_the_plan_and_the_planes_change_the_picture(paper, plan_with_planes):
    bare = render_png(paper, dpi=40)
    with_plan = render_png(paper, plan_with_planes, dpi=40)
    with_planes = render_png(paper, plan_with_planes, show_planes=True, dpi=40)
    assert len({bare, with_plan, with_planes}) == 3
    # Rendering is deterministic, so the comparisons above compare drawings, not noise.
    assert render_png(paper, plan_with_planes, dpi=40) == with_plan


def test_show_planes_without_planes_in_the_stats_draws_the_plain_plan(paper):
    plan = Plan(waypoints=WAYPOINTS, planner="test")
    assert render_png(paper, plan, show_planes=True, dpi=40) == render_png(paper, plan, dpi=40)


def test_malformed_plane_entries_are_skipped(paper):
    good = _planes(WAYPOINTS[0], WAYPOINTS[-1], angles_deg=(30,))
    bad = [{"origin": [0, 0]}, "plane", {"origin": [0, 0, 0], "axis_u": [1, 0, 0],
                                          "axis_v": [0, 1, 0], "extent_m": [0, 1]}]
    mixed = Plan(waypoints=WAYPOINTS, planner="test", stats={"planes": bad + good})
    clean = Plan(waypoints=WAYPOINTS, planner="test", stats={"planes": good})
    assert render_png(paper, mixed, show_planes=True, dpi=40) == \
        render_png(paper, clean, show_planes=True, dpi=40)


def test_title_can_be_set_and_empty_scenarios_plot(tmp_path):
    s = Scenario(start=[0, 0, 10], target=[100, 50, 30])
    out = tmp_path / "empty.png"
    plot_scenario(s, Plan(waypoints=[s.start, s.target], planner="test"), out, title="nothing")
    _png_size(out.read_bytes())


@pytest.mark.parametrize("kind", ["rotated", "convex", "city", "walls2d"])
def test_every_kind_plots(kind, tmp_path):
    out = tmp_path / f"{kind}.png"
    plot_scenario(random_scenario(60, seed=1, kind=kind), None, out, dpi=50)
    _png_size(out.read_bytes())


def test_non_convex_footprint_is_filled_only_inside():
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    # An L: the square 0..100 without its corner 50..100 x 50..100.
    ell = Obstacle(id=1, footprint=[[0, 0], [100, 0], [100, 50], [50, 50], [50, 100], [0, 100]],
                   base=0, top=80)
    s = Scenario(start=[-20, -20, 20], target=[120, 120, 20], obstacles=(ell,))
    fig = Figure(figsize=(5, 5), dpi=80)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    draw_top_view(ax, s)
    canvas.draw()
    rgba = np.asarray(canvas.buffer_rgba())

    def colour(x: float, y: float) -> np.ndarray:
        px, py = ax.transData.transform((x, y))
        return rgba[round(rgba.shape[0] - py), round(px), :3].astype(int)

    # Off the grid lines (multiples of 10 m), which are drawn light grey over the background.
    notch, arm, leg = colour(73, 83), colour(23, 73), colour(73, 23)
    assert np.all(notch >= 250), notch  # the background shows through the cut-away corner
    assert np.all(arm < 235) and np.all(leg < 235), (arm, leg)  # both arms are filled grey
    assert np.ptp(arm) <= 2  # grey: no colour cast


def test_leaves_pyplot_and_the_backend_alone(paper, tmp_path):
    import matplotlib
    import matplotlib.pyplot as plt

    backend = matplotlib.get_backend()
    figures = plt.get_fignums()
    plot_scenario(paper, None, tmp_path / "p.png", dpi=40)
    assert matplotlib.get_backend() == backend
    assert plt.get_fignums() == figures


def test_unwritable_path_raises_and_leaves_nothing(paper, tmp_path):
    with pytest.raises(OSError):
        plot_scenario(paper, None, tmp_path / "no-such-folder" / "p.png", dpi=40)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.skipif(not MANHATTAN.exists(),
                    reason=f"shared data set absent: {MANHATTAN} (CI has ../shared beside the "
                           "checkout)")
def test_manhattan_city_plots(tmp_path):
    s = load_scenario(MANHATTAN)
    assert len(s.obstacles) == 1239
    out = tmp_path / "manhattan.png"
    plot_scenario(s, Plan(waypoints=[s.start, [0.0, 0.0, 80.0], s.target], planner="test"), out)
    data = out.read_bytes()
    assert _png_size(data) == (16 * 110, round(7.6 * 110))
    assert len(data) > 100_000


def test_planes_are_clipped_to_the_scene_and_do_not_stretch_the_views(paper):
    from matplotlib.figure import Figure

    far = _planes(WAYPOINTS[0], WAYPOINTS[-1], angles_deg=(0, 90))
    for p in far:
        p["extent_m"] = [-5000.0, 5000.0, -3000.0, 3000.0]
    plan = Plan(waypoints=WAYPOINTS, planner="test", stats={"planes": far})
    limits = {}
    for show in (False, True):
        fig = Figure()
        top, ax3 = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2, projection="3d")
        draw_top_view(top, paper, plan, show_planes=show)
        draw_3d_view(ax3, paper, plan, show_planes=show)
        limits[show] = (top.get_xlim(), top.get_ylim(), ax3.get_xlim3d(), ax3.get_zlim3d())
        if show:
            polys = [c for c in top.collections if c.get_label() == "rotated planes"]
            assert len(polys) == 1 and len(polys[0].get_paths()) == 2
            xy = np.concatenate([p.vertices for p in polys[0].get_paths()])
            assert xy[:, 0].min() >= top.get_xlim()[0] - 1e-6
            assert xy[:, 0].max() <= top.get_xlim()[1] + 1e-6
    assert limits[True] == limits[False]
    assert limits[True][3][0] == 0.0  # the ground, though the planes reach 3 km below it
