"""Pictures of a scenario and its plan: a top view and a 3D view, like the paper's figures 7 and 8.

The figure is drawn with matplotlib's object interface on an Agg canvas of its own, so it never
touches pyplot's global state or backend (a user's interactive session keeps its backend), and it
is rendered to bytes and written atomically.

:func:`plot_flight` draws a flight in the same two views: the plans it flew by (the earlier ones
thin and light, the last one as :func:`plot_scenario` draws a plan), the track flown, the
obstacles that popped up in flight and where each replan started.
"""

from __future__ import annotations

import io
import os
from collections.abc import Sequence
from typing import Any

import numpy as np

from planner.io import write_bytes_atomic
from planner.result import Plan, path_length
from planner.scenario import Obstacle, Scenario

from .errors import BridgeInputError

__all__ = [
    "PICTURE_FORMATS",
    "draw_3d_view",
    "draw_flight_views",
    "draw_top_view",
    "picture_format",
    "plot_flight",
    "plot_scenario",
    "render_flight_png",
    "render_png",
]

_START_COLOUR = "blue"
_TARGET_COLOUR = "magenta"
_PATH_COLOUR = "red"
_FLOWN_COLOUR = "green"
_POPUP_FACE = (1.0, 0.55, 0.0)  # dark orange
_POPUP_EDGE = (0.25, 0.12, 0.0)  # dark brown
_GREYS = "Greys"
_GREY_RANGE = (0.25, 0.85)  # the part of the grey map used: light for low obstacles, dark for tall


#: Picture formats by file extension (matplotlib's names).
PICTURE_FORMATS = {".png": "png", ".svg": "svg", ".pdf": "pdf"}


def picture_format(path: str | os.PathLike, what: str = "picture") -> str:
    """The picture format of ``path`` from its extension; BridgeInputError for another one
    (so that a picture never holds bytes of another format than its name says)."""
    suffix = os.path.splitext(os.fspath(path))[1].lower()
    if suffix not in PICTURE_FORMATS:
        raise BridgeInputError(f"{what} {os.fspath(path)}: unknown picture format "
                               f"{suffix or '(none)'!r}; use .png, .svg or .pdf")
    return PICTURE_FORMATS[suffix]


def plot_scenario(scenario: Scenario, plan: Plan | None = None,
                  path: str | os.PathLike = "scenario.png", *, show_planes: bool = False,
                  title: str | None = None, dpi: int = 110) -> None:
    """Write a PNG of ``scenario`` (and ``plan``): the top view on the left, a 3D view on the right.

    Parameters
    ----------
    scenario : the obstacles, start and target.
    plan : a path to draw in red with its waypoints, or None.
    path : the PNG file to write (atomically: a failed run leaves no half-written file).
    show_planes : also draw the rotated planes the planner tried, from ``plan.stats.planes``
        (dicts with ``origin``, ``axis_u``, ``axis_v``, ``extent_m``, ``angle_deg``).
    title : the figure's title; None: the scenario's name, and the plan's planner and length.
    dpi : resolution of the picture, dots per inch.
    """
    write_bytes_atomic(path, render_png(scenario, plan, show_planes=show_planes, title=title,
                                        dpi=dpi, fmt=picture_format(path)))


def render_png(scenario: Scenario, plan: Plan | None = None, *, show_planes: bool = False,
               title: str | None = None, dpi: int = 110, fmt: str = "png") -> bytes:
    """The picture of :func:`plot_scenario` as bytes (``fmt``: png, svg or pdf)."""
    scene, lines, planes = _prepare(scenario, plan, show_planes)
    return _render(scenario, scene, lines, planes, _title(scenario, plan, title, len(planes)),
                   dpi, fmt)


def draw_top_view(ax: Any, scenario: Scenario, plan: Plan | None = None, *,
                  show_planes: bool = False) -> None:
    """Draw the top view of :func:`plot_scenario` into a matplotlib ``Axes``."""
    _draw_top(ax, scenario, *_prepare(scenario, plan, show_planes))


def draw_3d_view(ax: Any, scenario: Scenario, plan: Plan | None = None, *,
                 show_planes: bool = False) -> None:
    """Draw the 3D view of :func:`plot_scenario` into a matplotlib ``Axes3D``."""
    _draw_3d(ax, scenario, *_prepare(scenario, plan, show_planes))


def plot_flight(path: str | os.PathLike, scenario: Scenario, *, planned: Sequence[np.ndarray],
                flown: np.ndarray | None = None, extra_obstacles: Sequence[Obstacle] = (),
                replans: Sequence[np.ndarray] = (), title: str | None = None,
                dpi: int = 110) -> None:
    """Write the picture of :func:`render_flight_png` to ``path`` (atomically, like
    :func:`plot_scenario`; the format from the extension)."""
    write_bytes_atomic(path, render_flight_png(
        scenario, planned=planned, flown=flown, extra_obstacles=extra_obstacles,
        replans=replans, title=title, dpi=dpi, fmt=picture_format(path)))


def render_flight_png(scenario: Scenario, *, planned: Sequence[np.ndarray],
                      flown: np.ndarray | None = None, extra_obstacles: Sequence[Obstacle] = (),
                      replans: Sequence[np.ndarray] = (), title: str | None = None,
                      dpi: int = 110, fmt: str = "png") -> bytes:
    """A picture (``fmt``: png, svg or pdf) of a flight: the top view on the left, a 3D view on the right, as :func:`render_png`.

    Parameters
    ----------
    scenario : the obstacles, start and target, drawn as :func:`render_png` draws them.
    planned : the plans in force during the flight, in order, each an (N >= 2, 3) ENU array in
        metres: the first the initial plan, the last the one in force at the end. The last is
        drawn as :func:`render_png` draws a plan (red, with its waypoints); the initial one red,
        dashed and light; those in between red, dash-dotted and lighter. May be empty.
    flown : the track flown, (M, 3) ENU metres, drawn as a solid green line; None or fewer than
        2 points: not drawn.
    extra_obstacles : obstacles that popped up in flight, drawn orange with a dark edge.
    replans : the (3,) ENU points where a replan started, drawn as small white diamonds.
    title : the figure's title; None: the scenario's name, the number of replans
        (``len(planned) - 1``), the final plan's length and the flown length.
    dpi : resolution of the picture, dots per inch.

    Both views show every plan and the whole track, also where they leave the scenario's box.

    Raises
    ------
    ValueError : an argument of the wrong shape or with a non-finite number, named with its
        shape (``planned[2]: expected shape (N >= 2, 3), got (5, 2)``).
    TypeError : an argument that is not a sequence, or a pop-up that is not an Obstacle.
    """
    flight = _Flight(planned, flown, extra_obstacles, replans)
    scene, lines = flight.prepare(scenario)
    return _render(scenario, scene, lines, [], flight.title(scenario) if title is None else title,
                   dpi, fmt)


def draw_flight_views(top: Any, ax3: Any, scenario: Scenario, *, planned: Sequence[np.ndarray],
                      flown: np.ndarray | None = None, extra_obstacles: Sequence[Obstacle] = (),
                      replans: Sequence[np.ndarray] = ()) -> None:
    """Draw the views of :func:`render_flight_png` into a matplotlib ``Axes`` (``top``) and an
    ``Axes3D`` (``ax3``); either may be None, to leave that view out."""
    flight = _Flight(planned, flown, extra_obstacles, replans)
    scene, lines = flight.prepare(scenario)
    if top is not None:
        _draw_top(top, scenario, scene, lines, [])
    if ax3 is not None:
        _draw_3d(ax3, scenario, scene, lines, [])


def _render(scenario: Scenario, scene: _Scene, lines: list[_Line], planes: list[np.ndarray],
            title: str, dpi: int, fmt: str = "png") -> bytes:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(16.0, 7.6), dpi=dpi, layout="constrained")
    FigureCanvasAgg(fig)
    try:
        top = fig.add_subplot(1, 2, 1)
        ax3 = fig.add_subplot(1, 2, 2, projection="3d")
        _draw_top(top, scenario, scene, lines, planes)
        _draw_3d(ax3, scenario, scene, lines, planes)
        fig.suptitle(title, fontsize=13)
        buf = io.BytesIO()
        if fmt not in PICTURE_FORMATS.values():
            raise BridgeInputError(f"picture format {fmt!r}: use png, svg or pdf")
        fig.savefig(buf, format=fmt)
        return buf.getvalue()
    finally:
        fig.clear()


def _prepare(scenario: Scenario, plan: Plan | None,
             show_planes: bool) -> tuple[_Scene, list[_Line], list[np.ndarray]]:
    lines = [] if plan is None else [_Line(plan.waypoints, f"path ({plan.length_m:.0f} m)")]
    scene = _Scene.of(scenario, [line.xyz for line in lines])
    # Planes are drawn only inside the scene's box: they may reach far beyond it, and below the
    # ground.
    planes = [q for q in (_clip_to_box(q, scene.lo, scene.hi)
                          for q in (_planes(plan) if show_planes else [])) if len(q) >= 3]
    return scene, lines, planes


# -- shared geometry ------------------------------------------------------------------------------

class _Line:
    """A polyline (or, with ``ls="none"``, markers) drawn in both views.

    ``lw`` and ``ms`` are the line width and marker size in the top view and in the 3D view; the
    defaults are the style of a plan.
    """

    def __init__(self, xyz: np.ndarray, label: str = "_nolegend_", *, color: Any = _PATH_COLOUR,
                 lw: tuple[float, float] = (2.0, 2.2), marker: str = "o",
                 ms: tuple[float, float] = (4.5, 3.5), zorder: float = 4, **style: Any) -> None:
        self.xyz = xyz
        self.label = label
        self.color = color
        self.lw = lw
        self.marker = marker
        self.ms = ms
        self.zorder = zorder
        self.style = style

    def draw_top(self, ax: Any) -> None:
        ax.plot(self.xyz[:, 0], self.xyz[:, 1], color=self.color, lw=self.lw[0],
                marker=self.marker, ms=self.ms[0], zorder=self.zorder, label=self.label,
                **self.style)

    def draw_3d(self, ax: Any) -> None:
        ax.plot(self.xyz[:, 0], self.xyz[:, 1], self.xyz[:, 2], color=self.color, lw=self.lw[1],
                marker=self.marker, ms=self.ms[1], zorder=self.zorder, **self.style)


class _Prisms:
    """Vertical prisms as arrays: their footprints, bases and tops (ENU metres)."""

    def __init__(self, obstacles: Sequence[Obstacle]) -> None:
        self.footprints = [o.footprint for o in obstacles]
        self.base = np.array([o.base for o in obstacles], dtype=float)
        self.top = np.array([o.top for o in obstacles], dtype=float)

    def __len__(self) -> int:
        return len(self.footprints)

    def corners(self) -> list[np.ndarray]:
        """Points that span the prisms' box: every footprint vertex at the lowest base, and one
        at the highest top."""
        if not self.footprints:
            return []
        xy = np.concatenate(self.footprints)
        return [np.column_stack([xy, np.full(len(xy), self.base.min())]),
                np.array([[xy[0, 0], xy[0, 1], self.top.max()]])]

    def faces(self) -> tuple[list[np.ndarray], np.ndarray]:
        """Walls (one quad per footprint edge) and roofs of all prisms, and each face's height.

        The walls of all obstacles are built at once from the concatenated footprints; the floors
        are left out (they face the ground and the view is from above).
        """
        if not self.footprints:
            return [], np.zeros(0)
        sizes = np.array([len(f) for f in self.footprints])
        xy = np.concatenate(self.footprints)
        owner = np.repeat(np.arange(len(sizes)), sizes)
        first = np.repeat(np.cumsum(sizes) - sizes, sizes)
        nxt = np.arange(len(xy)) + 1
        nxt[np.cumsum(sizes) - 1] = first[np.cumsum(sizes) - 1]
        b, t = self.base[owner], self.top[owner]
        walls = np.stack([np.column_stack([xy, b]), np.column_stack([xy[nxt], b]),
                          np.column_stack([xy[nxt], t]), np.column_stack([xy, t])], axis=1)
        roofs = [np.column_stack([f, np.full(len(f), z)])
                 for f, z in zip(self.footprints, self.top)]
        return list(walls) + roofs, np.concatenate([t, self.top])


class _Scene:
    """The arrays both views draw from, built once, and the box they show (ENU metres).

    ``obstacles`` are the scenario's (greys, by height), ``popups`` those that appeared in flight.
    """

    def __init__(self, obstacles: _Prisms, popups: _Prisms, lo: np.ndarray,
                 hi: np.ndarray) -> None:
        self.obstacles = obstacles
        self.popups = popups
        self.lo = lo
        self.hi = hi

    @classmethod
    def of(cls, scenario: Scenario, paths: Sequence[np.ndarray],
           popups: Sequence[Obstacle] = ()) -> _Scene:
        """The box around the obstacles, the endpoints and the paths, from the ground up."""
        obstacles, extra = _Prisms(scenario.obstacles), _Prisms(popups)
        allp = np.concatenate([scenario.start[None, :], scenario.target[None, :],
                               *obstacles.corners(), *extra.corners(),
                               *(np.reshape(p, (-1, 3)) for p in paths)])
        lo, hi = allp.min(axis=0), allp.max(axis=0)
        lo[2] = min(lo[2], 0.0)
        pad = 0.03 * max(float(np.max(hi[:2] - lo[:2])), 1.0)
        lo[:2] -= pad
        hi[:2] += pad
        hi[2] = max(hi[2] + 0.05 * (hi[2] - lo[2]), lo[2] + 1.0)
        return cls(obstacles, extra, lo, hi)

    def shades(self, values: np.ndarray) -> np.ndarray:
        """RGBA greys for heights: light low, dark tall."""
        from matplotlib import colormaps

        return colormaps[_GREYS](self.norm(values))

    def norm(self, values: np.ndarray) -> np.ndarray:
        top = self.obstacles.top
        t0, t1 = (float(top.min()), float(top.max())) if len(top) else (0.0, 1.0)
        span = t1 - t0 if t1 > t0 else 1.0
        return _GREY_RANGE[0] + (_GREY_RANGE[1] - _GREY_RANGE[0]) * (values - t0) / span


# -- a flight -------------------------------------------------------------------------------------

class _Flight:
    """The arguments of :func:`render_flight_png`, checked, and the lines they are drawn as."""

    def __init__(self, planned: Sequence[np.ndarray], flown: np.ndarray | None,
                 extra_obstacles: Sequence[Obstacle], replans: Sequence[np.ndarray]) -> None:
        self.paths = [_points(p, f"planned[{i}]", 2)
                      for i, p in enumerate(_items(planned, "planned"))]
        self.track = None if flown is None else _points(flown, "flown", 0)
        self.popups = list(_items(extra_obstacles, "extra_obstacles"))
        for i, o in enumerate(self.popups):
            if not isinstance(o, Obstacle):
                raise TypeError(f"extra_obstacles[{i}]: expected an Obstacle, got "
                                 f"{type(o).__name__}")
        marks = [_points(p, f"replans[{i}]", 1, point=True)
                 for i, p in enumerate(_items(replans, "replans"))]
        self.marks = np.concatenate(marks) if marks else np.zeros((0, 3))

    def prepare(self, scenario: Scenario) -> tuple[_Scene, list[_Line]]:
        lines = self.lines()
        return _Scene.of(scenario, [line.xyz for line in lines], self.popups), lines

    def lines(self) -> list[_Line]:
        """In drawing (and legend) order: initial plan, earlier replans, final plan, track,
        replan points."""
        out = []
        if len(self.paths) >= 2:
            first = self.paths[0]
            out.append(_Line(first, f"initial plan ({path_length(first):.0f} m)", lw=(1.3, 1.3),
                             marker="None", ls="--", alpha=0.6, zorder=3))
        between = self.paths[1:-1]
        for i, p in enumerate(between):
            out.append(_Line(p, f"earlier replans ({len(between)})" if i == 0 else "_nolegend_",
                             lw=(1.0, 1.0), marker="None", ls="-.", alpha=0.45, zorder=3))
        if self.paths:
            final = self.paths[-1]
            out.append(_Line(final, f"final plan ({path_length(final):.0f} m)"))
        if self.track is not None and len(self.track) >= 2:
            out.append(_Line(self.track, f"flown track ({path_length(self.track):.0f} m)",
                             color=_FLOWN_COLOUR, lw=(1.6, 1.6), marker="None", zorder=4.5))
        if len(self.marks):
            out.append(_Line(self.marks, f"replan started ({len(self.marks)})", color="black",
                             lw=(0.0, 0.0), marker="D", ms=(5.5, 4.5), mfc="white", ls="none",
                             zorder=4.8))
        return out

    def title(self, scenario: Scenario) -> str:
        n = max(len(self.paths) - 1, 0)
        text = f"{scenario.name}: {n} replan{'' if n == 1 else 's'}"
        text += f", final plan {path_length(self.paths[-1]):.1f} m" if self.paths else ", no plan"
        if self.track is not None:
            text += f", flown {path_length(self.track):.1f} m"
        return text


def _items(value: Any, what: str) -> list:
    if isinstance(value, (str, bytes)) or not isinstance(value, (Sequence, np.ndarray)):
        raise TypeError(f"{what}: expected a sequence, got {type(value).__name__}")
    return list(value)


def _points(value: Any, what: str, min_rows: int, *, point: bool = False) -> np.ndarray:
    """``value`` as a finite (N >= min_rows, 3) float array, or a (1, 3) one from a (3,) point."""
    want = "(3,)" if point else f"(N >= {min_rows}, 3)" if min_rows else "(M, 3)"
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{what}: expected shape {want}, got {type(value).__name__} that is "
                         f"not an array of numbers") from None
    if point:
        ok = a.shape == (3,)
    else:
        ok = a.ndim == 2 and a.shape[1] == 3 and len(a) >= min_rows
    if not ok:
        raise ValueError(f"{what}: expected shape {want}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{what}: every coordinate must be finite, shape {a.shape}")
    return a.reshape(-1, 3)


# -- the rotated planes ---------------------------------------------------------------------------

def _planes(plan: Plan | None) -> list[np.ndarray]:
    """The planes of ``plan.stats.planes`` as (4, 3) corner arrays, ENU metres."""
    if plan is None:
        return []
    quads = (p.corners() for p in plan.stats.planes)
    return [q for q in quads if np.all(np.isfinite(q))]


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

def _draw_top(ax: Any, scenario: Scenario, scene: _Scene, lines: list[_Line],
              planes: list[np.ndarray]) -> None:
    from matplotlib import colormaps
    from matplotlib.cm import ScalarMappable
    from matplotlib.collections import PolyCollection
    from matplotlib.colors import LinearSegmentedColormap, Normalize

    obstacles, popups = scene.obstacles, scene.popups
    if len(obstacles):
        # Tall obstacles last, so that where footprints overlap the taller one shows on top.
        order = np.argsort(obstacles.top, kind="stable")
        ax.add_collection(PolyCollection(
            [obstacles.footprints[i] for i in order],
            facecolors=scene.shades(obstacles.top[order]), edgecolors="0.15", linewidths=0.4,
            zorder=1))
        t0, t1 = float(obstacles.top.min()), float(obstacles.top.max())
        greys = colormaps[_GREYS]
        cmap = LinearSegmentedColormap.from_list(
            "obstacle-greys", greys(np.linspace(*_GREY_RANGE, 64)))
        mappable = ScalarMappable(norm=Normalize(t0, t1 if t1 > t0 else t0 + 1.0), cmap=cmap)
        ax.figure.colorbar(mappable, ax=ax, location="bottom", shrink=0.6, pad=0.01, aspect=40,
                     label="obstacle top (m)")
    if len(popups):
        ax.add_collection(PolyCollection(
            popups.footprints, facecolors=(*_POPUP_FACE, 0.85), edgecolors=_POPUP_EDGE,
            linewidths=1.0, zorder=1.5, label=f"pop-up obstacles ({len(popups)})"))
    colours = _plane_colours(len(planes))
    if planes:
        fill = colours.copy()
        fill[:, 3] = 0.06
        ax.add_collection(PolyCollection([q[:, :2] for q in planes], facecolors=fill,
                                         edgecolors=colours, linewidths=0.9, zorder=2,
                                         label="rotated planes"))
    for line in lines:
        line.draw_top(ax)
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

def _draw_3d(ax: Any, scenario: Scenario, scene: _Scene, lines: list[_Line],
             planes: list[np.ndarray]) -> None:
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    # The path and the markers must stay visible through the obstacles: draw in a fixed order
    # instead of mplot3d's per-artist depth sort, which hides lines behind a big collection.
    ax.computed_zorder = False
    faces, heights = scene.obstacles.faces()
    if faces:
        colours = scene.shades(heights)
        colours[:, 3] = 0.45
        ax.add_collection3d(Poly3DCollection(faces, facecolors=colours, edgecolors=(0, 0, 0, 0.35),
                                             linewidths=0.25, zorder=1), autolim=False)
    faces, _ = scene.popups.faces()
    if faces:
        ax.add_collection3d(Poly3DCollection(faces, facecolors=(*_POPUP_FACE, 0.6),
                                             edgecolors=(*_POPUP_EDGE, 0.8), linewidths=0.5,
                                             zorder=1.5), autolim=False)
    if planes:
        colours = _plane_colours(len(planes))
        fill = colours.copy()
        fill[:, 3] = 0.12
        ax.add_collection3d(Poly3DCollection(planes, facecolors=fill, edgecolors=colours,
                                             linewidths=0.7, zorder=2), autolim=False)
    for line in lines:
        line.draw_3d(ax)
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
