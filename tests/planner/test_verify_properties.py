"""The verifier against an independent brute force, and its refusal of what it cannot measure.

The brute force knows nothing of the verifier: the exact distance of a point to a convex prism
(the footprint's half-planes and edges, and the vertical interval), minimised along the segment
by scipy's bounded Brent search (the distance to a convex set is convex along a line, so the
minimum found is the global one) and by dense sampling; every value it finds is the distance of
a real point of the segment, so it is an upper bound of the true distance, and for convex prisms
it is the distance itself to far below the tolerances used here.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize_scalar

import planner.verify
from planner import Obstacle, Scenario, ScenarioError, VerificationError
from planner.verify import TOL_M, check_segments, verify_path

# -- the brute force -------------------------------------------------------------------------


def point_prism_distance(p: np.ndarray, fp: np.ndarray, base: float, top: float) -> np.ndarray:
    """Distances (M,) of points p (M, 3) to the convex prism fp (N, 2, counter-clockwise) x
    [base, top]."""
    p = np.atleast_2d(p)
    a = fp[None, :, :]
    e = np.roll(fp, -1, axis=0)[None] - a
    d = p[:, None, :2] - a
    inside = np.all(e[..., 0] * d[..., 1] - e[..., 1] * d[..., 0] >= 0.0, axis=1)
    t = np.clip(np.einsum("mnk,mnk->mn", d, e) / np.einsum("mnk,mnk->mn", e, e), 0.0, 1.0)
    dh = np.min(np.linalg.norm(d - t[..., None] * e, axis=2), axis=1)
    dh = np.where(inside, 0.0, dh)
    dz = np.maximum(0.0, np.maximum(base - p[:, 2], p[:, 2] - top))
    return np.hypot(dh, dz)


def brute_distance(a: np.ndarray, b: np.ndarray, o: Obstacle) -> float:
    fp, base, top = np.asarray(o.footprint), o.base, o.top

    def f(s: float) -> float:
        return float(point_prism_distance(a + s * (b - a), fp, base, top)[0])

    s = np.linspace(0.0, 1.0, 201)
    sampled = point_prism_distance(a + s[:, None] * (b - a), fp, base, top)
    best = float(sampled.min())
    k = int(np.argmin(sampled))
    for lo, hi in ((0.0, 1.0), (s[max(k - 1, 0)], s[min(k + 1, 200)])):
        r = minimize_scalar(f, bounds=(lo, hi), method="bounded",
                            options={"xatol": 1e-13, "maxiter": 500})
        best = min(best, float(r.fun))
    return best


def test_the_brute_force_on_known_distances():
    o = Obstacle(id=1, footprint=[[0, 0], [10, 0], [10, 10], [0, 10]], base=0, top=10)
    cases = [((-5, 5, 5), (-5, 5, 20), 5.0),            # beside the wall
             ((-3, -4, 5), (-3, -4, 5), 5.0),           # a point off a corner
             ((5, 5, 13), (50, 5, 13), 3.0),            # over the roof
             ((-1, 5, 5), (11, 5, 5), 0.0),             # through
             ((-3, 14, 14), (-3, 14, 14), math.sqrt(9 + 16 + 16))]
    for a, b, d in cases:
        assert brute_distance(np.array(a, float), np.array(b, float), o) == \
            pytest.approx(d, abs=1e-9)


# -- random segments and convex prisms --------------------------------------------------------

@st.composite
def convex_prism(draw, idx: int, scale: float):
    cx = draw(st.floats(-scale, scale))
    cy = draw(st.floats(-scale, scale))
    r = draw(st.floats(1.0, 60.0))
    n = draw(st.integers(3, 8))
    ang = draw(st.lists(st.floats(0, 2 * math.pi), min_size=n, max_size=n))
    rad = draw(st.lists(st.floats(0.3, 1.0), min_size=n, max_size=n))
    pts = [(cx + r * q * math.cos(t), cy + r * q * math.sin(t)) for t, q in zip(ang, rad)]
    hull = shapely.MultiPoint(pts).convex_hull
    assume(hull.geom_type == "Polygon" and hull.area > 0.5)
    base = draw(st.floats(-50, 100))
    top = base + draw(st.floats(0.5, 200))
    try:
        return Obstacle(id=idx, footprint=np.asarray(hull.exterior.coords)[:-1], base=base,
                        top=top)
    except ScenarioError:  # a sliver the model refuses (collinear after rounding)
        assume(False)


@st.composite
def near_path(draw, obstacles, scale: float):
    """1 to 3 segments through points near the obstacles, some very long (up to 2 x scale)."""
    n = draw(st.integers(2, 4))
    pts = []
    for _ in range(n):
        o = obstacles[draw(st.integers(0, len(obstacles) - 1))]
        c = o.footprint.mean(axis=0)
        span = float(np.ptp(o.footprint, axis=0).max())
        kind = draw(st.sampled_from(["near", "near", "far", "same"]))
        if kind == "same" and pts:
            pts.append(pts[-1].copy())  # a segment of no length
            continue
        reach = span + 15.0 if kind == "near" else scale
        pts.append(np.array([c[0] + draw(st.floats(-reach, reach)),
                             c[1] + draw(st.floats(-reach, reach)),
                             draw(st.floats(o.base - 20, o.top + 20))]))
    if draw(st.booleans()):  # a vertical segment
        pts.insert(1, np.array([pts[0][0], pts[0][1], pts[0][2] + draw(st.floats(-80, 80))]))
    return np.array(pts)


@st.composite
def case(draw):
    scale = draw(st.sampled_from([100.0, 2_000.0, 90_000.0]))
    k = draw(st.integers(1, 3))
    obstacles = [draw(convex_prism(i, scale)) for i in range(k)]
    w = draw(near_path(obstacles, scale))
    # the clearance is the true distance plus delta: both sides, and close to it
    delta = draw(st.floats(-3.0, 3.0) | st.floats(-2e-5, 2e-5))
    return obstacles, w, delta, scale


@settings(max_examples=120, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(case())
def test_the_verifier_agrees_with_the_brute_force(c):
    obstacles, w, delta, scale = c
    brute = min(brute_distance(w[i], w[i + 1], o)
                for i in range(len(w) - 1) for o in obstacles)
    clearance = max(0.0, brute + delta)
    # on the boundary with no clearance, touching is allowed and entering is not: the brute
    # force cannot tell them apart
    assume(not (clearance == 0.0 and brute < 1e-3))
    # the brute force's own rounding at this scale (a point 1e5 m out carries ~1e-11 m)
    eps = 1e-9 + 1e-13 * scale
    try:
        report = check_segments(w, obstacles, clearance)
    except VerificationError as exc:
        assert brute < clearance + 1e-3, (
            f"rejected a path {brute} m away with the clearance {clearance}: {exc}")
        rejected = True
    else:
        assert brute >= clearance - TOL_M - eps, (
            f"accepted a path {brute} m away with the clearance {clearance}")
        rejected = False
        if brute <= clearance + 1.0 - 1e-6:
            # measured up to the clearance + 1 m: exactly
            assert report.min_distance_m == pytest.approx(brute, abs=1e-6 + eps)
        else:
            assert report.min_distance_m >= brute - 1e-6 - eps
        assert math.isfinite(report.min_distance_m) or brute > clearance + 1.0 - 1e-6
    if brute < clearance - TOL_M - eps:
        assert rejected
    if brute > clearance + 1e-3:
        assert not rejected
    # the scenario-level check agrees where the endpoints make a valid scenario
    try:
        s = Scenario(start=w[0], target=w[-1], obstacles=tuple(obstacles), clearance=clearance,
                     min_alt=-1000.0)
    except ScenarioError:
        return
    try:
        verify_path(s, w)
    except VerificationError:
        assert rejected
    else:
        assert not rejected


# -- what the verifier cannot measure is a failure ---------------------------------------------

BOX = [[40.0, -10.0], [60.0, -10.0], [60.0, 10.0], [40.0, 10.0]]
NEAR = [[0.0, -20.0, 20.0], [0.0, -11.0, 20.0], [100.0, -11.0, 20.0], [100.0, -20.0, 20.0]]


def corrupted(base: float, top: float) -> Obstacle:
    """An obstacle whose heights were changed after validation (the model refuses them)."""
    o = Obstacle(id=9, footprint=BOX, base=0.0, top=50.0)
    object.__setattr__(o, "base", base)
    object.__setattr__(o, "top", top)
    return o


def test_the_model_refuses_the_heights_that_made_distances_nan():
    with pytest.raises(ScenarioError, match="base -1e\\+308 m is outside the altitude limits"):
        Obstacle(id=9, footprint=BOX, base=-1e308, top=1e308)


@pytest.mark.parametrize("base, top", [(-1e308, 1e308), (float("nan"), 50.0),
                                       (0.0, float("inf")), (0.0, 1e9)])
def test_an_obstacle_it_cannot_measure_fails_the_check(base, top):
    with pytest.raises(VerificationError, match="obstacle 9 has non-finite or out-of-range"):
        check_segments(NEAR, [corrupted(base, top)], 5.0)


@pytest.mark.parametrize("path, words", [
    ([[0, 0, 20], [1e200, 0, 20]], "beyond 1e+07 m"),
    ([[-1e50, -11, 20], [1e50, -11, 20]], "beyond 1e+07 m"),
    ([[0, 0, 20], [float("nan"), 0, 20]], "non-finite coordinates: waypoint 1"),
    ([[0, 0, 20], [float("inf"), 0, 20]], "non-finite coordinates"),
    ([[0, 0, 20], [1, 2]], "not an (N, 3) array"),
    ([[0, 0, 20], ["a", 0, 0]], "not an (N, 3) array"),
    ([[0, 0, 20]], "must be (N >= 2, 3)"),
])
def test_a_path_it_cannot_measure_fails_the_check(path, words):
    o = Obstacle(id=9, footprint=BOX, base=0.0, top=50.0)
    with pytest.raises(VerificationError) as err:
        check_segments(path, [o], 5.0)
    assert words in str(err.value)


@pytest.mark.parametrize("clearance", [float("nan"), float("inf"), -1.0, "5"])
def test_a_clearance_it_cannot_use_fails_the_check(clearance):
    o = Obstacle(id=9, footprint=BOX, base=0.0, top=50.0)
    with pytest.raises(VerificationError, match="clearance must be"):
        check_segments(NEAR, [o], clearance)


def test_a_nan_distance_fails_instead_of_passing(monkeypatch):
    o = Obstacle(id=9, footprint=BOX, base=0.0, top=50.0)
    monkeypatch.setattr(planner.verify, "segment_segment_distance",
                        lambda p1, q1, p2, q2: np.full(len(p1), np.nan))
    with pytest.raises(VerificationError, match="(not finite|undefined).*cannot be verified"):
        check_segments(NEAR, [o], 0.5)  # the path is 1 m away: it would pass


def test_an_overflow_fails_instead_of_passing(monkeypatch):
    o = Obstacle(id=9, footprint=BOX, base=0.0, top=50.0)

    def overflowing(p1, q1, p2, q2):
        return np.full(len(p1), 1e308) * 10.0

    monkeypatch.setattr(planner.verify, "segment_segment_distance", overflowing)
    with pytest.raises(VerificationError, match="overflowed"):
        check_segments(NEAR, [o], 0.5)


def test_a_path_just_beyond_the_clearance_is_measured():
    # the case: 5.01 m away was reported as "no obstacle within 6 m"
    o = Obstacle(id=9, footprint=BOX, base=0.0, top=50.0)
    path = [[0.0, -20.0, 20.0], [0.0, -15.01, 20.0], [100.0, -15.01, 20.0], [100.0, -20.0, 20.0]]
    report = check_segments(path, [o], 5.0)
    assert report.min_distance_m == pytest.approx(5.01, abs=1e-9)
    assert report.closest_obstacle == 9
    with pytest.raises(VerificationError, match="4.0000 m from obstacle 9"):
        check_segments([[0, -14, 20], [100, -14, 20]], [o], 5.0)
