"""Frames (BasePlane, Rotate3D), inflation and prism/plane cross-sections (on both kernels
backends: the ``kernels`` fixture)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from planner import Obstacle
from planner.frames import base_plane, ground_frame, rotate3d
from planner.sections import Prisms, cross_sections, inflate

coord = st.floats(-500, 500, allow_nan=False)
point = st.tuples(coord, coord, st.floats(0, 300, allow_nan=False))


@settings(max_examples=60, deadline=None)
@given(point, point, st.floats(-180, 180, allow_nan=False))
def test_frames_are_orthonormal_and_round_trip(a, b, angle):
    a, b = np.array(a), np.array(b)
    if np.linalg.norm(b - a) < 1e-3:
        return
    f = rotate3d(base_plane(a, b), angle)
    basis = f.basis
    np.testing.assert_allclose(basis @ basis.T, np.eye(2), atol=1e-12)
    # BL3D is the y-axis in every rotated plane; the target is at (0, |b - a|)
    np.testing.assert_allclose(f.to_local(b[None])[0], [0.0, np.linalg.norm(b - a)], atol=1e-8)
    uv = np.array([[3.0, -4.0], [120.5, 7.25]])
    np.testing.assert_allclose(f.to_local(f.to_global(uv)), uv, atol=1e-9)
    np.testing.assert_allclose(f.altitude(uv), f.to_global(uv)[:, 2], atol=1e-9)


def test_base_plane_x_axis_is_horizontal_and_rotation_tilts_it():
    f = base_plane([0, 0, 20], [100, 0, 60])
    assert f.axis_u[2] == 0.0
    beta = math.degrees(math.asin(f.axis_v[2]))
    assert beta == pytest.approx(math.degrees(math.atan2(40, 100)))
    for angle in (10, 45, 90, 135):
        r = rotate3d(f, angle)
        np.testing.assert_allclose(r.axis_v, f.axis_v)
        assert math.degrees(math.acos(np.clip(r.axis_u @ f.axis_u, -1, 1))) == pytest.approx(angle)
    # at 90 degrees the plane is vertical: its normal is horizontal
    assert abs(rotate3d(f, 90).normal[2]) < 1e-12


def test_vertical_base_line_takes_east():
    f = base_plane([5, 5, 10], [5, 5, 90])
    np.testing.assert_allclose(f.axis_u, [1, 0, 0])


def test_inflation_contains_the_offset_region():
    ell = [[0, 0], [30, 0], [30, 10], [10, 10], [10, 30], [0, 30]]
    o = Obstacle(id=1, footprint=ell, base=5.0, top=40.0)
    p = inflate([o], 3.0)
    assert p.base[0] == 2.0 and p.top[0] == 43.0
    exact = o.polygon.buffer(3.0, quad_segs=64)
    assert p.polygons[0].covers(exact.buffer(-1e-6))
    # mitred corners only add little area and few vertices
    assert p.polygons[0].area < exact.area * 1.05
    assert len(p.rings[0]) <= 8


def _box_prisms():
    o = Obstacle(id=1, footprint=[[40, -10], [60, -10], [60, 10], [40, 10]], base=0, top=50)
    return inflate([o], 0.0)


def test_horizontal_plane_cuts_the_whole_footprint(kernels):
    secs = cross_sections(_box_prisms(), ground_frame(20.0), kernels=kernels)
    assert len(secs) == 1
    assert secs.polygons[0].area == pytest.approx(400.0)
    assert len(cross_sections(_box_prisms(), ground_frame(60.0), kernels=kernels)) == 0


def test_vertical_plane_cuts_a_rectangle_of_chord_by_height(kernels):
    f = rotate3d(base_plane([0, 0, 20], [100, 0, 20]), 90)
    secs = cross_sections(_box_prisms(), f, kernels=kernels)
    assert len(secs) == 1
    # chord 20 m (x from 40 to 60) by height 50 m
    assert secs.polygons[0].area == pytest.approx(20.0 * 50.0)
    minx, miny, maxx, maxy = secs.polygons[0].bounds
    assert (maxy - miny) == pytest.approx(20.0)
    assert (maxx - minx) == pytest.approx(50.0)


def test_tilted_plane_section_area(kernels):
    # plane through the x-axis at z = 20, tilted 45 degrees about it: z = 20 - y.
    f = rotate3d(base_plane([0, 0, 20], [100, 0, 20]), 45)
    assert f.axis_u[2] > 0
    secs = cross_sections(_box_prisms(), f, kernels=kernels)
    # the plane is inside the box where -30 <= y <= 20, and the footprint spans y in [-10, 10]:
    # the section is the whole footprint, stretched by 1/cos(45) along the tilt
    assert secs.polygons[0].area == pytest.approx(400.0 * math.sqrt(2))
    o = Obstacle(id=2, footprint=[[40, -10], [60, -10], [60, 10], [40, 10]], base=0, top=25)
    secs = cross_sections(inflate([o], 0.0), f, kernels=kernels)
    # only y >= -5 is below the top: 20 x 15 m of footprint
    assert secs.polygons[0].area == pytest.approx(300.0 * math.sqrt(2))


def _membership_agrees(prisms: Prisms, frame, rng, kernels, n=4000):
    secs = cross_sections(prisms, frame, kernels=kernels)
    union = shapely.union_all(secs.polygons) if len(secs) else shapely.Polygon()
    uv = rng.uniform(-400, 400, (n, 2))
    p3 = frame.to_global(uv)
    inside3d = np.zeros(n, dtype=bool)
    for i in range(len(prisms)):
        z_ok = (p3[:, 2] > prisms.base[i]) & (p3[:, 2] < prisms.top[i])
        inside3d |= z_ok & shapely.contains_xy(prisms.polygons[i], p3[:, 0], p3[:, 1])
    inside2d = shapely.contains_xy(union, uv[:, 0], uv[:, 1])
    # points within a hair of a boundary may fall either way
    d = shapely.distance(shapely.points(uv), union.boundary) if not union.is_empty else \
        np.full(n, np.inf)
    clear = d > 1e-6
    assert np.array_equal(inside3d[clear], inside2d[clear])


@pytest.mark.parametrize("angle", [0, 10, 30, 60, 90, 120, 170])
def test_sections_match_3d_membership_for_convex_and_non_convex(angle, kernels):
    rng = np.random.default_rng(angle)
    obstacles = [
        Obstacle(id=1, footprint=[[0, 0], [120, 0], [120, 40], [40, 40], [40, 150], [0, 150]],
                 base=0, top=80),  # an L
        Obstacle(id=2, footprint=[[-200, -50], [-100, -80], [-60, 30], [-150, 60]], base=10,
                 top=120),
        Obstacle(id=3, footprint=[[150, -150], [250, -150], [250, -50], [150, -50]], base=0,
                 top=30),
        Obstacle(id=4, footprint=[[-100, 100], [0, 200], [-100, 300], [-120, 220], [-60, 200]],
                 base=0, top=200),
    ]
    frame = rotate3d(base_plane([-300, -250, 20], [300, 280, 150]), angle)
    _membership_agrees(inflate(obstacles, 0.0), frame, rng, kernels)
