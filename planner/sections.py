"""Obstacle inflation and the cross-sections of prisms with a plane.

"Project the obstacles on the plane" (Algorithms 4 and 5) is read here as the *cross-section*: for
a path that lies in the plane, the only part of a prism that can be hit is the prism's intersection
with that plane. A path that avoids every cross-section in the plane therefore avoids every prism
in 3D (a projection along the normal would instead forbid flying above or below an obstacle).

The cross-section of the prism ``F x [base, top]`` with a non-vertical plane is the part of the
footprint F where the plane's height lies in [base, top], mapped into the plane's coordinates: the
footprint clipped to a strip of the ground, then an affine map. Whole footprints and convex ones
are cut by the kernel ``oblique_sections`` (:mod:`planner._kernels`: a two-line
Sutherland-Hodgman pass), non-convex ones that the strip cuts by shapely. A vertical plane cuts
each prism in rectangles over the chords of F along the plane's ground trace (shapely).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import shapely

from ._kernels import Kernels, PlaneCut, PrismArrays, RingArrays, kernel_array
from .frames import PlaneFrame
from .scenario import Obstacle, counter_clockwise
from .visibility import ring_areas, ring_polygons, rings_from_coords

__all__ = ["Prisms", "Sections", "cross_sections", "inflate"]

#: |normal_z| below this: the plane is treated as vertical.
_VERTICAL_EPS = 1e-9


@dataclass(frozen=True, kw_only=True, eq=False)
class Prisms:
    """Obstacles (already inflated) in array form.

    ``rings[i]`` is the (K_i, 2) counter-clockwise footprint of prism i; ``polygons`` the same as
    shapely polygons; ``verts``/``offsets`` all rings concatenated (ring i is
    ``verts[offsets[i]:offsets[i + 1]]``).
    """

    ids: tuple
    rings: tuple[np.ndarray, ...]
    polygons: np.ndarray
    base: np.ndarray
    top: np.ndarray
    convex: np.ndarray
    verts: np.ndarray
    offsets: np.ndarray
    bounds: np.ndarray

    def __len__(self) -> int:
        return len(self.rings)

    @cached_property
    def arrays(self) -> PrismArrays:
        """The prisms as the kernels take them (made once: a plan cuts them in many planes)."""
        c = kernel_array
        return PrismArrays(verts=c(self.verts, float), offsets=c(self.offsets, np.int64),
                           base=c(self.base, float), top=c(self.top, float),
                           convex=c(self.convex, bool))

    def subset(self, index: Sequence[int] | np.ndarray) -> Prisms:
        """The prisms ``index`` (in that order), sharing this set's rings and polygons."""
        idx = np.asarray(index, dtype=np.int64).reshape(-1)
        rings = tuple(self.rings[i] for i in idx)
        counts = self.offsets[idx + 1] - self.offsets[idx]
        offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        verts = np.concatenate(rings) if rings else np.zeros((0, 2))
        return type(self)(ids=tuple(self.ids[i] for i in idx), rings=rings,
                          polygons=self.polygons[idx], base=self.base[idx], top=self.top[idx],
                          convex=self.convex[idx], verts=verts, offsets=offsets,
                          bounds=self.bounds[idx])

    @classmethod
    def from_rings(cls, ids: Sequence, rings: Sequence[np.ndarray], base: Sequence[float],
                   top: Sequence[float]) -> Prisms:
        """Prisms from counter-clockwise, unclosed footprint rings (all arrays built at once)."""
        rings = tuple(np.ascontiguousarray(r, dtype=float) for r in rings)
        counts = np.array([len(r) for r in rings], dtype=np.int64)
        offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        if not rings:
            z = np.zeros(0)
            return cls(ids=(), rings=(), polygons=np.zeros(0, dtype=object), base=z, top=z,
                       convex=np.zeros(0, dtype=bool), verts=np.zeros((0, 2)), offsets=offsets,
                       bounds=np.zeros((0, 4)))
        verts = np.concatenate(rings)
        owner = np.repeat(np.arange(len(rings)), counts)
        polys = shapely.polygons(shapely.linearrings(verts, indices=owner))
        # convex where every turn is to the left (within rounding)
        idx = np.arange(len(verts))
        start = offsets[:-1][owner]
        nxt = start + (idx - start + 1) % counts[owner]
        nn = start + (idx - start + 2) % counts[owner]
        e1 = verts[nxt] - verts
        e2 = verts[nn] - verts[nxt]
        turn = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
        scale = 1e-12 * (1.0 + np.abs(verts).max() ** 2)
        convex = np.bincount(owner, weights=(turn < -scale).astype(float),
                             minlength=len(rings)) == 0
        return cls(ids=tuple(ids), rings=rings, polygons=polys,
                   base=np.asarray(base, dtype=float), top=np.asarray(top, dtype=float),
                   convex=convex, verts=verts, offsets=offsets, bounds=shapely.bounds(polys))


#: Obstacles inflated at once between two calls of inflate's ``tick``.
_INFLATE_CHUNK = 4096


def inflate(obstacles: Sequence[Obstacle], distance: float, *,
            tick: Callable[[], None] | None = None) -> Prisms:
    """Inflate obstacles by ``distance`` metres: the footprint offset outward, the top raised and
    the base lowered by it.

    The footprint offset uses mitred corners (mitre limit 2: sharper corners are bevelled at twice
    the distance), which contains the true offset region (the Minkowski sum with a disc) with few
    vertices, so the inflated prism contains every point closer than ``distance`` to the obstacle.
    Holes the offset may close off (a narrow courtyard) are filled: they cannot be flown into.

    ``tick`` is called between chunks of obstacles (the planner's clock: it may raise to stop).
    """
    d = float(distance)
    if d > 0.0 and obstacles:
        polys = np.array([o.polygon for o in obstacles], dtype=object)
        step = len(polys) if tick is None else _INFLATE_CHUNK
        rings = []
        for lo in range(0, len(polys), step):
            if tick is not None:
                tick()
            grown = shapely.buffer(polys[lo:lo + step], d, join_style="mitre", mitre_limit=2.0)
            filled = shapely.polygons(shapely.get_exterior_ring(grown))
            rings.extend(np.asarray(counter_clockwise(g).exterior.coords, dtype=float)[:-1]
                         for g in filled)
    else:
        rings = [np.asarray(o.footprint, dtype=float) for o in obstacles]
    return Prisms.from_rings([o.id for o in obstacles], rings,
                             [o.base - d for o in obstacles], [o.top + d for o in obstacles])


@dataclass(frozen=True, kw_only=True, eq=False)
class Sections:
    """Cross-sections in one plane: ring j of ``rings`` (plane coordinates (u, v), counter-
    clockwise) is a section of prism ``source[j]``; ``polygons`` gives them as shapely polygons."""

    rings: RingArrays
    source: np.ndarray

    @property
    def polygons(self) -> np.ndarray:
        return ring_polygons(self.rings)

    def __len__(self) -> int:
        return len(self.rings.rstart)


def _polygon_coords(polys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Exterior vertices of shapely polygons (not closed) and their ring numbers."""
    if len(polys) == 0:
        return np.zeros((0, 2)), np.zeros(0, dtype=np.int64)
    coords, idx = shapely.get_coordinates(shapely.get_exterior_ring(polys), return_index=True)
    last = np.r_[idx[1:] != idx[:-1], True]
    return coords[~last], idx[~last]


class _Collect:
    """Gathers section rings from the several code paths into one set of rings."""

    def __init__(self) -> None:
        self.coords: list[np.ndarray] = []
        self.rings: list[np.ndarray] = []
        self.src: list[np.ndarray] = []
        self.n = 0

    def add(self, coords: np.ndarray, ring_idx: np.ndarray, src: np.ndarray) -> None:
        if len(src) == 0:
            return
        self.coords.append(coords)
        self.rings.append(ring_idx + self.n)
        self.src.append(np.asarray(src, dtype=np.int64))
        self.n += len(src)

    def result(self, min_area: float, kernels: Kernels) -> Sections:
        if not self.src:
            return Sections(rings=rings_from_coords(np.zeros((0, 2)), np.zeros(0, dtype=np.int64),
                                                    n_rings=0, kernels=kernels),
                            source=np.zeros(0, dtype=np.int64))
        coords = np.concatenate(self.coords)
        ring_idx = np.concatenate(self.rings)
        src = np.concatenate(self.src)
        rs = rings_from_coords(coords, ring_idx, n_rings=self.n, kernels=kernels)
        ok = ring_areas(rs) > min_area
        if not np.all(ok):
            rs = kernels.subset_rings(rs, np.nonzero(ok)[0].astype(np.int64))
            src = src[ok]
        return Sections(rings=rs, source=src)


def cross_sections(prisms: Prisms, frame: PlaneFrame, *, kernels: Kernels,
                   min_area: float = 1e-9) -> Sections:
    """The cross-sections of all prisms with the plane of ``frame``, in plane coordinates;
    ``kernels`` the backend that cuts them (:func:`planner._kernels.load`). Sections of no more
    than ``min_area`` square metres are left out."""
    out = _Collect()
    if len(prisms):
        if abs(frame.normal[2]) < _VERTICAL_EPS:
            _vertical_sections(prisms, frame, out)
        else:
            _oblique_sections(prisms, frame, out, kernels)
    return out.result(min_area, kernels)


def _ground_to_plane_matrix(frame: PlaneFrame, g: np.ndarray) -> np.ndarray:
    au, av = frame.axis_u, frame.axis_v
    m = np.empty((2, 2))
    m[:, 0] = au[:2] + au[2] * g
    m[:, 1] = av[:2] + av[2] * g
    return m


def _oblique_sections(prisms: Prisms, frame: PlaneFrame, out: _Collect, kernels: Kernels) -> None:
    nrm = frame.normal
    o = kernel_array(np.asarray(frame.origin), float)
    oxy = o[:2]
    g = -nrm[:2] / nrm[2]  # the plane's height over the ground: z = o_z + g . (xy - o_xy)
    m = _ground_to_plane_matrix(frame, g)
    gn = float(np.hypot(g[0], g[1]))
    gh = g / gn if gn > 0.0 else np.array([1.0, 0.0])
    rot = np.array([[-gh[1], gh[0]], [gh[0], gh[1]]])  # columns: q (level line), r (slope)

    def to_plane(c: np.ndarray) -> np.ndarray:
        return (c - oxy) @ m

    cut = kernels.oblique_sections(prisms.arrays, PlaneCut(origin=o, slope=g, to_plane=m,
                                                           rot=rot))
    out.add(cut.coords, cut.ring, cut.source)
    idx_nonconvex = cut.rest
    if len(idx_nonconvex):
        ii = idx_nonconvex
        lo = (prisms.base[ii] - o[2]) / gn
        hi = (prisms.top[ii] - o[2]) / gn
        qr_polys = shapely.transform(prisms.polygons[ii], lambda c: (c - oxy) @ rot)
        # the footprint between the plane's heights of the base and the top: whole where it
        # lies within them (a building taller than the plane over all of it), none where it
        # lies beyond them, and only the ones across a bound are clipped
        r_lo, r_hi = shapely.bounds(qr_polys)[:, [1, 3]].T
        whole = (r_lo >= lo) & (r_hi <= hi)
        cross = ~whole & (r_hi > lo) & (r_lo < hi)
        big = 1e7
        clipped = qr_polys.copy()
        clipped[cross] = shapely.intersection(qr_polys[cross],
                                              shapely.box(-big, lo[cross], big, hi[cross]))
        keep = whole | cross
        parts, pidx = shapely.get_parts(clipped[keep], return_index=True)
        pidx = np.nonzero(keep)[0][pidx]
        is_poly = shapely.get_type_id(parts) == 3
        parts, pidx = parts[is_poly], pidx[is_poly]
        coords, ring_idx = _polygon_coords(parts)
        out.add(to_plane(coords @ rot.T + oxy), ring_idx, ii[pidx])


def _vertical_sections(prisms: Prisms, frame: PlaneFrame, out: _Collect) -> None:
    o = frame.origin
    oxy = o[:2]
    h = np.cross(frame.normal, [0.0, 0.0, 1.0])[:2]
    h = h / np.linalg.norm(h)
    corners = prisms.bounds.reshape(-1, 2)
    reach = float(np.max(np.abs(corners - oxy).sum(axis=1))) + 1.0
    trace = shapely.LineString([oxy - reach * h, oxy + reach * h])
    cand = np.nonzero(shapely.intersects(trace, prisms.polygons))[0]
    if len(cand) == 0:
        return
    chords = shapely.intersection(trace, prisms.polygons[cand])
    parts, pidx = shapely.get_parts(chords, return_index=True)
    is_line = shapely.get_type_id(parts) == 1
    parts, pidx = parts[is_line], pidx[is_line]
    if len(parts) == 0:
        return
    ends, eidx = shapely.get_coordinates(parts, return_index=True)
    w = (ends - oxy) @ h
    w0 = np.full(len(parts), np.inf)
    w1 = np.full(len(parts), -np.inf)
    np.minimum.at(w0, eidx, w)
    np.maximum.at(w1, eidx, w)
    ok = w1 > w0
    i = cand[pidx[ok]]
    w0, w1 = w0[ok], w1[ok]
    b, t = prisms.base[i], prisms.top[i]
    # the rectangle [w0, w1] x [base, top] of the vertical plane, corners in ENU
    ww = np.stack([w0, w1, w1, w0], axis=1)
    zz = np.stack([b, b, t, t], axis=1)
    pts3 = np.concatenate([oxy + ww[..., None] * h, zz[..., None]], axis=2).reshape(-1, 3)
    uv = (pts3 - o) @ frame.basis.T
    out.add(uv, np.repeat(np.arange(len(i)), 4), i)
