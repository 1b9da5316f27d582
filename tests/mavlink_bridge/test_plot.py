"""mavlink_bridge.plot: PNG pictures of scenarios, plans and flights (top view and 3D view)."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest

from mavlink_bridge.plot import (
    draw_3d_view,
    draw_flight_views,
    draw_top_view,
    plot_flight,
    plot_scenario,
    render_flight_png,
    render_png,
)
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


def _top_view_colours(draw):
    """Draw a top view with ``draw(ax)``, and return a function giving the RGB at an (x, y)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(5, 5), dpi=80)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    draw(ax)
    canvas.draw()
    rgba = np.asarray(canvas.buffer_rgba())

    def colour(x: float, y: float) -> np.ndarray:
        px, py = ax.transData.transform((x, y))
        return rgba[round(rgba.shape[0] - py), round(px), :3].astype(int)

    return colour


def test_non_convex_footprint_is_filled_only_inside():
    # An L: the square 0..100 without its corner 50..100 x 50..100.
    ell = Obstacle(id=1, footprint=[[0, 0], [100, 0], [100, 50], [50, 50], [50, 100], [0, 100]],
                   base=0, top=80)
    s = Scenario(start=[-20, -20, 20], target=[120, 120, 20], obstacles=(ell,))
    colour = _top_view_colours(lambda ax: draw_top_view(ax, s))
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


# -- flights --------------------------------------------------------------------------------------

FINAL = np.array(WAYPOINTS)
INITIAL = FINAL + np.array([[0.0, 0.0, 0.0]] * 2 + [[80.0, -40.0, 0.0]] * 3 + [[0.0, 0.0, 0.0]])
# Their lengths, the legs summed by hand (math.dist): FINAL 1336.718 m, INITIAL 1369.389 m.
# A flown track whose length needs no sum: legs of 500 m and 1000 m (3-4-5 triangles).
SQUARE_TRACK = np.array([[30.0, 20.0, 20.0], [330.0, 420.0, 20.0], [930.0, 1220.0, 20.0]])
POP_UP = Obstacle(id="pop-up-1", footprint=[[600, 640], [680, 640], [680, 720], [600, 720]],
                  base=0, top=120)


def _track(path: np.ndarray, n: int = 60) -> np.ndarray:
    """A track flown along ``path``, sampled at ``n`` points, with a small weave."""
    s = np.linspace(0.0, len(path) - 1.0, n)
    xyz = np.column_stack([np.interp(s, np.arange(len(path)), path[:, k]) for k in range(3)])
    return xyz + np.column_stack([4.0 * np.sin(s * 7.0), 4.0 * np.cos(s * 5.0), np.zeros(n)])


def _views(scenario: Scenario, **keywords):
    from matplotlib.figure import Figure

    fig = Figure()
    top, ax3 = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2, projection="3d")
    draw_flight_views(top, ax3, scenario, **keywords)
    return top, ax3


def test_plot_flight_writes_a_valid_png(paper, tmp_path):
    out = tmp_path / "flight.png"
    plot_flight(out, paper, planned=[INITIAL, FINAL], flown=_track(FINAL),
                extra_obstacles=[POP_UP], replans=[FINAL[2]])
    data = out.read_bytes()
    assert len(data) > 20_000
    assert _png_size(data) == (16 * 110, round(7.6 * 110))
    assert data.endswith(b"IEND\xaeB`\x82")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["flight.png"]  # no temporary left


def test_the_track_the_pop_ups_the_earlier_plans_and_the_replans_change_the_picture(paper):
    track = _track(FINAL)
    pictures = {
        "final plan": render_flight_png(paper, planned=[FINAL], title="t", dpi=40),
        "flown": render_flight_png(paper, planned=[FINAL], flown=track, title="t", dpi=40),
        "pop-up": render_flight_png(paper, planned=[FINAL], extra_obstacles=[POP_UP], title="t",
                                    dpi=40),
        "earlier plan": render_flight_png(paper, planned=[INITIAL, FINAL], title="t", dpi=40),
        "replan point": render_flight_png(paper, planned=[FINAL], replans=[FINAL[3]], title="t",
                                          dpi=40),
    }
    assert len(set(pictures.values())) == len(pictures)
    assert render_flight_png(paper, planned=[FINAL], flown=track, title="t", dpi=40) == \
        pictures["flown"]  # deterministic: the comparisons compare drawings


def test_no_plan_and_a_track_too_short_to_draw(paper):
    bare = render_flight_png(paper, planned=[], title="t", dpi=40)
    assert _png_size(bare) == (640, round(7.6 * 40))
    assert render_flight_png(paper, planned=[], flown=FINAL[:1], title="t", dpi=40) == bare
    assert render_flight_png(paper, planned=[], flown=np.zeros((0, 3)), title="t", dpi=40) == bare
    assert render_flight_png(paper, planned=[], flown=FINAL[:2], title="t", dpi=40) != bare


def test_the_default_title_names_the_replans_and_the_lengths(paper):
    planned = [INITIAL, INITIAL[::-1], FINAL]
    track = SQUARE_TRACK
    expected = f"{paper.name}: 2 replans, final plan 1336.7 m, flown 1500.0 m"
    assert render_flight_png(paper, planned=planned, flown=track, dpi=40) == \
        render_flight_png(paper, planned=planned, flown=track, title=expected, dpi=40)
    assert render_flight_png(paper, planned=[FINAL], dpi=40) == \
        render_flight_png(paper, planned=[FINAL], title=f"{paper.name}: 0 replans, final plan "
                          "1336.7 m", dpi=40)


def test_the_legend_names_every_layer(paper):
    top, _ = _views(paper, planned=[INITIAL, INITIAL + 5.0, INITIAL + 10.0, FINAL],
                    flown=SQUARE_TRACK, extra_obstacles=[POP_UP],
                    replans=[FINAL[1], FINAL[2], FINAL[3]])
    labels = [t.get_text() for t in top.get_legend().get_texts()]
    assert labels[:6] == ["pop-up obstacles (1)", "initial plan (1369 m)",
                          "earlier replans (2)", "final plan (1337 m)",
                          "flown track (1500 m)", "replan started (3)"]
    assert labels[6].startswith("start (") and labels[7].startswith("target (")
    top, _ = _views(paper, planned=[FINAL])
    assert top.get_legend().get_texts()[0].get_text().startswith("final plan (")


def test_a_track_and_a_plan_far_outside_the_scenario_stay_in_view(paper):
    inside = _views(paper, planned=[FINAL], flown=_track(FINAL))
    assert inside[0].get_xlim()[1] < 1100  # the paper's box is about 1 km wide
    far_track = np.array([FINAL[0], [4000.0, -2500.0, 420.0], FINAL[-1]])
    far_plan = np.array([FINAL[0], [-3000.0, 500.0, 30.0], FINAL[-1]])
    top, ax3 = _views(paper, planned=[far_plan, FINAL], flown=far_track,
                      extra_obstacles=[Obstacle(id="p", footprint=[[0, 6000], [50, 6000],
                                                                   [50, 6050]], base=0, top=10)])
    (x0, x1), (y0, y1) = top.get_xlim(), top.get_ylim()
    assert x0 < -3000.0 and x1 > 4000.0 and y0 < -2500.0 and y1 > 6050.0
    assert ax3.get_xlim3d()[0] < -3000.0 and ax3.get_xlim3d()[1] > 4000.0
    assert ax3.get_ylim3d()[0] < -2500.0 and ax3.get_zlim3d()[1] > 420.0
    assert ax3.get_zlim3d()[0] == 0.0


def test_pop_up_obstacles_are_orange_and_the_others_grey():
    old = Obstacle(id=1, footprint=[[0, 0], [100, 0], [100, 100], [0, 100]], base=0, top=80)
    new = Obstacle(id=2, footprint=[[150, 0], [250, 0], [250, 100], [150, 100]], base=0, top=80)
    s = Scenario(start=[-20, -20, 20], target=[270, 120, 20], obstacles=(old,))
    colour = _top_view_colours(lambda ax: draw_flight_views(ax, None, s, planned=[],
                                                            extra_obstacles=[new]))
    grey, orange = colour(53, 47), colour(203, 47)  # off the 10 m grid lines
    assert np.ptp(grey) <= 2 and grey[0] < 235, grey
    assert orange[0] > 200 and orange[0] - orange[2] > 120 and orange[1] > orange[2], orange


@pytest.mark.parametrize("keywords, message", [
    ({"planned": [FINAL[:, :2]]}, r"planned\[0\]: .*\(6, 2\)"),
    ({"planned": [FINAL, FINAL[:1]]}, r"planned\[1\]: .*\(1, 3\)"),
    ({"planned": [FINAL, [[0, 0, 0], [1, 1, float("nan")]]]}, r"planned\[1\]: .*finite.*\(2, 3\)"),
    ({"planned": [[[0, 0, 0], [1, 1]]]}, r"planned\[0\]"),
    ({"planned": [FINAL], "flown": FINAL[:, :2]}, r"flown: .*\(6, 2\)"),
    ({"planned": [FINAL], "flown": FINAL[0]}, r"flown: .*\(3,\)"),
    ({"planned": [FINAL], "flown": FINAL + [0.0, 0.0, float("inf")]}, r"flown: .*finite"),
    ({"planned": [FINAL], "replans": [[1.0, 2.0]]}, r"replans\[0\]: .*\(2,\)"),
    ({"planned": [FINAL], "replans": [FINAL[0], [0, float("nan"), 0]]}, r"replans\[1\]: .*finite"),
])
def test_bad_inputs_raise_naming_the_argument_and_the_shape(paper, tmp_path, keywords, message):
    _raises_everywhere(ValueError, paper, tmp_path, keywords, message)


@pytest.mark.parametrize("keywords, message", [
    ({"planned": None}, r"planned: expected a sequence"),
    ({"planned": [FINAL], "extra_obstacles": ["tower"]}, r"extra_obstacles\[0\]: .*Obstacle"),
])
def test_arguments_of_the_wrong_type_raise_type_error_naming_them(paper, tmp_path, keywords,
                                                                  message):
    _raises_everywhere(TypeError, paper, tmp_path, keywords, message)


def _raises_everywhere(error, paper, tmp_path, keywords, message):
    with pytest.raises(error, match=message):
        render_flight_png(paper, dpi=40, **keywords)
    with pytest.raises(error, match=message):
        draw_flight_views(None, None, paper, **keywords)
    with pytest.raises(error, match=message):
        plot_flight(tmp_path / "f.png", paper, **keywords)
    assert list(tmp_path.iterdir()) == []
