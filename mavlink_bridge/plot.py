"""Pictures of a scenario and its plan: a top view and a 3D view, like the paper's figures 7 and 8.

The figure is drawn with matplotlib's object interface on an Agg canvas of its own, so it never
touches pyplot's global state or backend (a user's interactive session keeps its backend), and it
is rendered to bytes and written atomically.
"""

from __future__ import annotations

import io
import os
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from planner.io import write_bytes_atomic
from planner.result import Plan
from planner.scenario import Scenario

__all__ = ["draw_3d_view", "draw_top_view", "plot_scenario", "render_png"]

_START_COLOUR = "blue"
_TARGET_COLOUR = "magenta"
_PATH_COLOUR = "red"
_GREYS = "Greys"
_GREY_RANGE = (0.25, 0.85)  # the part of the grey map used: light for low obstacles, dark for tall


def plot_scenario(scenario: Scenario, plan: Plan | None = None,
                  path: str | os.PathLike = "scenario.png", *, show_planes: bool = False,
                  title: str | None = None, dpi: int = 110) -> None:
    """Write a PNG of ``scenario`` (and ``plan``): the top view on the left, a 3D view on the right.

    Parameters
    ----------
    scenario : the obstacles, start and target.
    plan : a path to draw in red with its waypoints, or None.
    path : the PNG file to write (atomically: a failed run leaves no half-written file).
    show_planes : also draw the rotated planes the planner tried, from ``plan.stats["planes"]``
        (dicts with ``origin``, ``axis_u``, ``axis_v``, ``extent_m``, ``angle_deg``).
    title : the figure's title; None: the scenario's name, and the plan's planner and length.
    dpi : resolution of the picture, dots per inch.
    """
    write_bytes_atomic(path, render_png(scenario, plan, show_planes=show_planes, title=title,
                                        dpi=dpi))


def render_png(scenario: Scenario, plan: Plan | None = None, *, show_planes: bool = False,
               title: str | None = None, dpi: int = 110) -> bytes:
    """The PNG of :func:`plot_scenario` as bytes."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(16.0, 7.6), dpi=dpi, layout="constrained")
    FigureCanvasAgg(fig)
    try:
        top = fig.add_subplot(1, 2, 1)
        ax3 = fig.add_subplot(1, 2, 2, projection="3d")
        scene, planes = _prepare(scenario, plan, show_planes)
        _draw_top(top, scene, scenario, plan, planes)
        _draw_3d(ax3, scene, scenario, plan, planes)
        fig.suptitle(_title(scenario, plan, title, len(planes)), fontsize=13)
        buf = io.BytesIO()
        fig.savefig(buf, format="png")
        return buf.getvalue()
    finally:
        fig.clear()


def draw_top_view(ax: Any, scenario: Scenario, plan: Plan | None = None, *,
                  show_planes: bool = False) -> None:
    """Draw the top view of :func:`plot_scenario` into a matplotlib ``Axes``."""
    scene, planes = _prepare(scenario, plan, show_planes)
    _draw_top(ax, scene, scenario, plan, planes)


def draw_3d_view(ax: Any, scenario: Scenario, plan: Plan | None = None, *,
                 show_planes: bool = False) -> None:
    """Draw the 3D view of :func:`plot_scenario` into a matplotlib ``Axes3D``."""
    scene, planes = _prepare(scenario, plan, show_planes)
    _draw_3d(ax, scene, scenario, plan, planes)


def _prepare(scenario: Scenario, plan: Plan | None,
             show_planes: bool) -> tuple[_Scene, list[np.ndarray]]:
    scene = _Scene.of(scenario, plan)
    # Planes are drawn only inside the scene's box: they may reach far beyond it, and below the
    # ground.
    planes = [q for q in (_clip_to_box(q, scene.lo, scene.hi)
                          for q in (_planes(plan) if show_planes else [])) if len(q) >= 3]
    return scene, planes


# -- shared geometry ------------------------------------------------------------------------------

class _Scene:
    """The arrays both views draw from, built once, and the box they show (ENU metres)."""

    def __init__(self, footprints: list[np.ndarray], base: np.ndarray, top: np.ndarray,
                 lo: np.ndarray, hi: np.ndarray) -> None:
        self.footprints = footprints
        self.base = base
        self.top = top
        self.lo = lo
        self.hi = hi

    @classmethod
    def of(cls, scenario: Scenario, plan: Plan | None) -> _Scene:
        """The box around the obstacles, the endpoints and the path, from the ground up."""
        footprints = [o.footprint for o in scenario.obstacles]
        base = np.array([o.base for o in scenario.obstacles], dtype=float)
        top = np.array([o.top for o in scenario.obstacles], dtype=float)
        pts = [scenario.start[None, :], scenario.target[None, :]]
        if footprints:
            xy = np.concatenate(footprints)
            pts.append(np.column_stack([xy, np.full(len(xy), base.min())]))
            pts.append(np.array([[xy[0, 0], xy[0, 1], top.max()]]))
        if plan is not None:
            pts.append(plan.waypoints)
        allp = np.concatenate(pts)
        lo, hi = allp.min(axis=0), allp.max(axis=0)
        lo[2] = min(lo[2], 0.0)
        pad = 0.03 * max(float(np.max(hi[:2] - lo[:2])), 1.0)
        lo[:2] -= pad
        hi[:2] += pad
        hi[2] = max(hi[2] + 0.05 * (hi[2] - lo[2]), lo[2] + 1.0)
        return cls(footprints, base, top, lo, hi)

    def shades(self, values: np.ndarray) -> np.ndarray:
        """RGBA greys for heights: light low, dark tall."""
        from matplotlib import colormaps

        return colormaps[_GREYS](self.norm(values))

    def norm(self, values: np.ndarray) -> np.ndarray:
        t0, t1 = (float(self.top.min()), float(self.top.max())) if len(self.top) else (0.0, 1.0)
        span = t1 - t0 if t1 > t0 else 1.0
        return _GREY_RANGE[0] + (_GREY_RANGE[1] - _GREY_RANGE[0]) * (values - t0) / span


def _planes(plan: Plan | None) -> list[np.ndarray]:
    """The planes of ``plan.stats["planes"]`` as (4, 3) corner arrays, ENU metres."""
    if plan is None:
        return []
    raw = plan.stats.get("planes", [])
    if not isinstance(raw, Sequence):
        return []
    out = []
    for p in raw:
        if not isinstance(p, Mapping):
            continue
        try:
            o = np.asarray(p["origin"], dtype=float)
            u = np.asarray(p["axis_u"], dtype=float)
            v = np.asarray(p["axis_v"], dtype=float)
            umin, umax, vmin, vmax = (float(x) for x in p["extent_m"])
        except (KeyError, TypeError, ValueError):
            continue
        if o.shape != (3,) or u.shape != (3,) or v.shape != (3,):
            continue
        quad = np.array([o + a * u + b * v for a, b in
                         ((umin, vmin), (umax, vmin), (umax, vmax), (umin, vmax))])
        if np.all(np.isfinite(quad)):
            out.append(quad)
    return out


def _clip_to_box(poly: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The part of a convex planar polygon (K, 3) inside the box [lo, hi] (Sutherland-Hodgman)."""
    for axis in range(3):
        for bound, sign in ((lo[axis], 1.0), (hi[axis], -1.0)):
            if len(poly) == 0:
                return poly
            d = sign * (poly[:, axis] - bound)  # >= 0 inside
            nxt = np.roll(poly, -1, axis=0)
            dn = np.roll(d, -1)
            out = []
            for p, q, dp, dq in zip(poly, nxt, d, dn):
                if dp >= 0:
                    out.append(p)
                if (dp >= 0) != (dq >= 0):
                    out.append(p + (q - p) * (dp / (dp - dq)))
            poly = np.array(out).reshape(-1, 3)
    return poly


def _plane_colours(k: int) -> np.ndarray:
    from matplotlib import colormaps

    return colormaps["viridis"](np.linspace(0.1, 0.9, max(k, 1)))[:k]


def _title(scenario: Scenario, plan: Plan | None, title: str | None, n_planes: int) -> str:
    if title is not None:
        return title
    text = f"{scenario.name}: {len(scenario.obstacles)} obstacles"
    if plan is not None:
        text += f"; {plan.planner}: {len(plan.waypoints)} waypoints, {plan.length_m:.1f} m"
    if n_planes:
        text += f", {n_planes} plane{'' if n_planes == 1 else 's'}"
    return text


# -- top view -------------------------------------------------------------------------------------

def _draw_top(ax: Any, scene: _Scene, scenario: Scenario, plan: Plan | None,
              planes: list[np.ndarray]) -> None:
    from matplotlib import colormaps
    from matplotlib.cm import ScalarMappable
    from matplotlib.collections import PolyCollection
    from matplotlib.colors import LinearSegmentedColormap, Normalize

    if scene.footprints:
        # Tall obstacles last, so that where footprints overlap the taller one shows on top.
        order = np.argsort(scene.top, kind="stable")
        ax.add_collection(PolyCollection(
            [scene.footprints[i] for i in order], facecolors=scene.shades(scene.top[order]),
            edgecolors="0.15", linewidths=0.4, zorder=1))
        t0, t1 = float(scene.top.min()), float(scene.top.max())
        greys = colormaps[_GREYS]
        cmap = LinearSegmentedColormap.from_list(
            "obstacle-greys", greys(np.linspace(*_GREY_RANGE, 64)))
        mappable = ScalarMappable(norm=Normalize(t0, t1 if t1 > t0 else t0 + 1.0), cmap=cmap)
        ax.figure.colorbar(mappable, ax=ax, location="bottom", shrink=0.6, pad=0.01, aspect=40,
                     label="obstacle top (m)")
    colours = _plane_colours(len(planes))
    if planes:
        fill = colours.copy()
        fill[:, 3] = 0.06
        ax.add_collection(PolyCollection([q[:, :2] for q in planes], facecolors=fill,
                                         edgecolors=colours, linewidths=0.9, zorder=2,
                                         label="rotated planes"))
    if plan is not None:
        w = plan.waypoints
        ax.plot(w[:, 0], w[:, 1], color=_PATH_COLOUR, lw=2.0, marker="o", ms=4.5, zorder=4,
                label=f"path ({plan.length_m:.0f} m)")
    s, t = scenario.start, scenario.target
    ax.plot(s[0], s[1], "s", color=_START_COLOUR, ms=10, mec="black", zorder=5,
            label=f"start ({s[0]:.0f}, {s[1]:.0f}, {s[2]:.0f})")
    ax.plot(t[0], t[1], "s", color=_TARGET_COLOUR, ms=10, mec="black", zorder=5,
            label=f"target ({t[0]:.0f}, {t[1]:.0f}, {t[2]:.0f})")
    ax.set_xlim(scene.lo[0], scene.hi[0])
    ax.set_ylim(scene.lo[1], scene.hi[1])
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.grid(True, lw=0.3, alpha=0.5)
    # Above the axes: inside, the legend would hide obstacles wherever it is put.
    ax.legend(loc="lower center", bbox_to_anchor=(0.5, 1.0), ncol=4, fontsize=8.5,
              frameon=False, borderaxespad=0.2, title="top view", title_fontsize=11)


# -- 3D view --------------------------------------------------------------------------------------

def _prism_faces(scene: _Scene) -> tuple[list[np.ndarray], np.ndarray]:
    """Walls (one quad per footprint edge) and roofs of all prisms, and each face's height.

    The walls of all obstacles are built at once from the concatenated footprints; the floors
    are left out (they face the ground and the view is from above).
    """
    if not scene.footprints:
        return [], np.zeros(0)
    sizes = np.array([len(f) for f in scene.footprints])
    xy = np.concatenate(scene.footprints)
    owner = np.repeat(np.arange(len(sizes)), sizes)
    first = np.repeat(np.cumsum(sizes) - sizes, sizes)
    nxt = np.arange(len(xy)) + 1
    nxt[np.cumsum(sizes) - 1] = first[np.cumsum(sizes) - 1]
    b, t = scene.base[owner], scene.top[owner]
    walls = np.stack([np.column_stack([xy, b]), np.column_stack([xy[nxt], b]),
                      np.column_stack([xy[nxt], t]), np.column_stack([xy, t])], axis=1)
    roofs = [np.column_stack([f, np.full(len(f), z)]) for f, z in zip(scene.footprints, scene.top)]
    return list(walls) + roofs, np.concatenate([t, scene.top])


def _draw_3d(ax: Any, scene: _Scene, scenario: Scenario, plan: Plan | None,
             planes: list[np.ndarray]) -> None:
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    # The path and the markers must stay visible through the obstacles: draw in a fixed order
    # instead of mplot3d's per-artist depth sort, which hides lines behind a big collection.
    ax.computed_zorder = False
    faces, heights = _prism_faces(scene)
    if faces:
        colours = scene.shades(heights)
        colours[:, 3] = 0.45
        ax.add_collection3d(Poly3DCollection(faces, facecolors=colours, edgecolors=(0, 0, 0, 0.35),
                                             linewidths=0.25, zorder=1), autolim=False)
    if planes:
        colours = _plane_colours(len(planes))
        fill = colours.copy()
        fill[:, 3] = 0.12
        ax.add_collection3d(Poly3DCollection(planes, facecolors=fill, edgecolors=colours,
                                             linewidths=0.7, zorder=2), autolim=False)
    if plan is not None:
        w = plan.waypoints
        ax.plot(w[:, 0], w[:, 1], w[:, 2], color=_PATH_COLOUR, lw=2.2, marker="o", ms=3.5,
                zorder=4)
    s, t = scenario.start, scenario.target
    ax.scatter(*s, marker="s", s=60, color=_START_COLOUR, edgecolors="black", zorder=5,
               depthshade=False)
    ax.scatter(*t, marker="s", s=60, color=_TARGET_COLOUR, edgecolors="black", zorder=5,
               depthshade=False)
    lo, hi = scene.lo, scene.hi
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    # Heights are much smaller than the area: stretch the vertical so the prisms read, and say so.
    horiz = float(max(hi[0] - lo[0], hi[1] - lo[1]))
    vert = float(hi[2] - lo[2])
    zscale = max(vert, 0.35 * horiz)
    ax.set_box_aspect((hi[0] - lo[0], hi[1] - lo[1], zscale), zoom=1.1)
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    exaggeration = zscale / vert if vert > 0 else 1.0
    ax.set_zlabel("up (m)" + (f", x{exaggeration:.1f}" if exaggeration > 1.05 else ""))
    ax.view_init(elev=28, azim=-125)
    ax.set_title("3D view")
