"""Local plane frames of BLOVL3D: BasePlane (the paper's Algorithm 4) and Rotate3D (Algorithm 5).

A :class:`PlaneFrame` is a plane through ``origin`` spanned by two orthonormal ENU vectors. As in the
paper, the plane's y-axis (``axis_v``) is the 3D base line BL3D from u_start towards u_target and
its x-axis (``axis_u``) is BL3D-perpendicular, horizontal in the base plane; Rotate3D turns the
plane about BL3D, so that ``axis_u`` tilts out of the horizontal while ``axis_v`` stays on BL3D.
Plane coordinates (u, v) are metres; the transforms are isometries, so lengths measured in a
plane are lengths in 3D.

>>> f = base_plane([0, 0, 0], [0, 100, 0])
>>> f.to_local([[0, 100, 0]]).round(9).tolist()
[[0.0, 100.0]]
>>> rotate3d(f, 90).axis_u.round(9).tolist()
[0.0, 0.0, 1.0]
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["PlaneFrame", "base_plane", "ground_frame", "rotate3d"]

_Z = np.array([0.0, 0.0, 1.0])


def _unit(v: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    if n == 0.0:
        raise ValueError("zero-length vector")
    return v / n


@dataclass(frozen=True, kw_only=True, eq=False)
class PlaneFrame:
    """A plane with an orthonormal 2D frame: ``origin + u * axis_u + v * axis_v``.

    ``base_u`` is the unrotated BL3D-perpendicular (horizontal) axis and ``angle_deg`` the rotation
    of this frame about ``axis_v`` from it (0 for the base plane).
    """

    origin: np.ndarray
    axis_u: np.ndarray
    axis_v: np.ndarray
    base_u: np.ndarray
    angle_deg: float = 0.0

    @property
    def normal(self) -> np.ndarray:
        """Unit normal ``axis_u x axis_v``."""
        return _cross3(self.axis_u, self.axis_v)

    @property
    def basis(self) -> np.ndarray:
        """(2, 3) rows axis_u, axis_v."""
        return np.stack([self.axis_u, self.axis_v])

    def to_local(self, points: np.ndarray) -> np.ndarray:
        """(N, 3) ENU metres -> (N, 2) plane coordinates (orthogonal projection onto the plane)."""
        p = np.atleast_2d(np.asarray(points, dtype=float)) - self.origin
        return p @ self.basis.T

    def to_global(self, uv: np.ndarray) -> np.ndarray:
        """(N, 2) plane coordinates -> (N, 3) ENU metres."""
        q = np.atleast_2d(np.asarray(uv, dtype=float))
        return self.origin + q @ self.basis

    def altitude(self, uv: np.ndarray) -> np.ndarray:
        """ENU up (metres) of plane points (N, 2)."""
        q = np.atleast_2d(np.asarray(uv, dtype=float))
        return self.origin[2] + q[:, 0] * self.axis_u[2] + q[:, 1] * self.axis_v[2]


def _cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b for two 3-vectors (np.cross costs more than the product itself at this size)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


def base_plane(u_start: np.ndarray, u_target: np.ndarray) -> PlaneFrame:
    """Algorithm 4: the local plane through BL3D (u_start -> u_target) and the horizontal line
    through u_start orthogonal to it. Origin u_start, x-axis BL3D-perpendicular, y-axis BL3D.

    The angle beta between BL3D and the horizontal plane is ``asin(axis_v[2])``. When BL3D is
    vertical every horizontal direction is orthogonal to it; east is taken.
    """
    s = np.asarray(u_start, dtype=float)
    t = np.asarray(u_target, dtype=float)
    d = _unit(t - s)
    h = _cross3(d, _Z)  # horizontal, orthogonal to d, to the right of travel
    if np.linalg.norm(h) < 1e-12:
        h = np.array([1.0, 0.0, 0.0])
    h = _unit(h)
    return PlaneFrame(origin=s.copy(), axis_u=h, axis_v=d, base_u=h, angle_deg=0.0)


def rotate3d(frame: PlaneFrame, angle_deg: float) -> PlaneFrame:
    """Algorithm 5: the base plane rotated by ``angle_deg`` about BL3D (its y-axis).

    Positive angles lift the x-axis upwards: at 90 degrees the plane is the vertical plane through
    BL3D (for a non-vertical base line). Angles a and a + 180 give the same plane.
    """
    a = math.radians(float(angle_deg))
    d = frame.axis_v
    h = frame.base_u
    w = _cross3(h, d)  # orthonormal to both; its up component is >= 0
    u = math.cos(a) * h + math.sin(a) * w
    u = u / np.linalg.norm(u)
    return PlaneFrame(origin=frame.origin, axis_u=u, axis_v=d, base_u=h, angle_deg=float(angle_deg))


def ground_frame(origin_z: float = 0.0) -> PlaneFrame:
    """The horizontal plane z = origin_z with u = east, v = north (the 2D planner's plane)."""
    e = np.array([1.0, 0.0, 0.0])
    return PlaneFrame(origin=np.array([0.0, 0.0, float(origin_z)]), axis_u=e,
                      axis_v=np.array([0.0, 1.0, 0.0]), base_u=e, angle_deg=0.0)
