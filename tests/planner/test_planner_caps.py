"""The planners' honest limits: a start equal to the target, the iteration caps, the time cap,
progress reports, and a path that would leave the planning area."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from planner import (
    ConfigError,
    NoPathError,
    Obstacle,
    PlannerConfig,
    PlanningLimitError,
    Progress,
    Scenario,
    plan,
)
from planner.progress import Budget
from planner.verify import verify_path

PLANNERS = ("blovl3d", "blovl2d", "vg2d")


def wall_scenario(**kw):
    """A tall wall across the straight line, with a way round it."""
    o = Obstacle(id="w", footprint=[[40, -30], [60, -30], [60, 30], [40, 30]], base=0, top=400)
    d = {"start": [0.0, 0.0, 20.0], "target": [100.0, 0.0, 20.0], "obstacles": (o,),
         "clearance": 2.0, "min_alt": 5.0, "max_alt": 300.0}
    d.update(kw)
    return Scenario(**d)


@pytest.mark.parametrize("name", PLANNERS)
@pytest.mark.parametrize("point", [[0.0, 0.0, 20.0], [50.0, 0.0, 420.0], [-7.5, 3.25, 5.0]])
def test_start_equal_to_target_is_a_verified_path_of_no_length(name, point):
    s = wall_scenario(start=point, target=point, max_alt=None)
    p = plan(s, PlannerConfig(planner=name))
    assert p.waypoints.tolist() == [point, point]
    assert p.length_m == 0.0
    assert p.stats.iterations == 0
    verify_path(s, p.waypoints)


@pytest.mark.parametrize("name", PLANNERS)
def test_straight_up_is_one_leg(name):
    s = wall_scenario(start=[0.0, 0.0, 20.0], target=[0.0, 0.0, 120.0])
    p = plan(s, PlannerConfig(planner=name))
    assert p.waypoints.tolist() == [[0.0, 0.0, 20.0], [0.0, 0.0, 120.0]]
    assert p.length_m == pytest.approx(100.0)


@pytest.mark.parametrize("name, cap, value", [
    ("blovl2d", "max_iterations", 1),
    ("blovl2d", "max_core_calls", 1),
    ("blovl3d", "max_iterations", 1),
    ("blovl3d", "max_core_calls", 1),
])
def test_an_iteration_cap_is_reported_as_a_cap(name, cap, value):
    with pytest.raises(PlanningLimitError) as err:
        plan(wall_scenario(), PlannerConfig(planner=name, **{cap: value}))
    e = err.value
    assert isinstance(e, NoPathError)  # callers that handle "no path" still do
    assert (e.limit, e.value) == (cap, value)
    msg = str(e)
    assert msg.startswith(f"{name} stopped at its iteration cap {cap}={value} without reaching "
                          f"the target")
    assert msg.endswith(f"raise {cap}") and "\n" not in msg
    assert e.remaining_m is not None and 0 < e.remaining_m <= 100.0


@pytest.mark.parametrize("name", ("blovl2d", "blovl3d"))
def test_raising_the_cap_finds_the_path(name):
    p = plan(wall_scenario(), PlannerConfig(planner=name, max_iterations=10, max_core_calls=10))
    verify_path(wall_scenario(), p.waypoints)


def test_a_single_leg_fits_in_one_iteration():
    s = Scenario(start=[0, 0, 20], target=[100, 0, 20])
    for name in PLANNERS:
        assert plan(s, PlannerConfig(planner=name, max_iterations=1)).length_m == 100.0


@pytest.mark.parametrize("name", PLANNERS)
def test_the_time_cap_stops_a_planner_and_names_itself(name):
    with pytest.raises(PlanningLimitError) as err:
        plan(wall_scenario(), PlannerConfig(planner=name, max_time_s=0.0))
    e = err.value
    assert (e.limit, e.value) == ("max_time_s", 0.0)
    msg = str(e)
    assert msg.startswith(f"{name} stopped at its time cap max_time_s=0 after ")
    assert "without reaching the target" in msg and "m from it" in msg
    assert msg.endswith("raise max_time_s")


@pytest.mark.parametrize("name", PLANNERS)
def test_a_generous_time_cap_changes_nothing(name):
    a = plan(wall_scenario(), PlannerConfig(planner=name))
    b = plan(wall_scenario(), PlannerConfig(planner=name, max_time_s=1e6))
    assert a.waypoints.tolist() == b.waypoints.tolist()


@pytest.mark.parametrize("name", PLANNERS)
def test_progress_is_reported_from_first_to_last(name):
    seen: list[Progress] = []
    p = plan(wall_scenario(), PlannerConfig(planner=name), progress=seen.append)
    assert len(seen) >= 2
    assert all(isinstance(r, Progress) and r.planner == name for r in seen)
    assert seen[0].remaining_m == pytest.approx(100.0) and seen[0].iterations == 0
    last = seen[-1]
    assert (last.remaining_m, last.fraction) == (0.0, 1.0)
    assert last.iterations == p.stats.iterations
    assert [r.elapsed_s for r in seen] == sorted(r.elapsed_s for r in seen)
    assert [r.iterations for r in seen] == sorted(r.iterations for r in seen)
    with pytest.raises(dataclasses.FrozenInstanceError):
        last.iterations = 5


def test_a_progress_callback_can_cancel_the_plan():
    class Cancel(Exception):
        pass

    def cancel(report):
        raise Cancel

    with pytest.raises(Cancel):
        plan(wall_scenario(), progress=cancel)


class FakeClock:
    def __init__(self, step_s: float) -> None:
        self.ticks = 0
        self.step_s = step_s

    def __call__(self) -> float:
        self.ticks += 1
        return self.ticks * self.step_s


@pytest.mark.parametrize("step_s", [0.001, 0.01, 0.1, 0.3])
def test_reports_come_at_most_once_per_interval(step_s):
    times = []
    clock = FakeClock(step_s)
    b = Budget("blovl3d", progress=lambda r: times.append(r.elapsed_s), clock=clock,
               interval_s=0.25)
    for k in range(500):
        b.tick(k, remaining_m=500.0 - k)
    gaps = np.diff(times)
    assert len(times) >= 2 and np.all(gaps >= 0.25 - 1e-9)
    # and none is held back longer than one step past the interval
    assert np.all(gaps <= 0.25 + step_s + 1e-9)


def test_the_time_cap_on_a_fake_clock():
    b = Budget("blovl2d", max_time_s=0.75, clock=FakeClock(0.25))  # starts at 0.25 s
    b.tick(1, remaining_m=80.0)  # 0.25 s after the start
    b.tick(2, remaining_m=60.0)  # 0.5 s
    with pytest.raises(PlanningLimitError) as err:
        b.tick(3, remaining_m=40.0)  # 0.75 s: the cap
    assert str(err.value) == ("blovl2d stopped at its time cap max_time_s=0.75 after 0.75 s "
                              "without reaching the target (3 iterations, 40.0 m from it); "
                              "raise max_time_s")
    assert err.value.remaining_m == 40.0


def test_no_cap_and_no_callback_never_looks_at_the_clock():
    clock = FakeClock(1.0)
    b = Budget("vg2d", clock=clock)
    for k in range(100):
        b.tick(k)
    assert clock.ticks == 1  # the start only


@pytest.mark.parametrize("kw, words", [
    ({"max_time_s": -1.0}, "max_time_s: must be >= 0 s"),
    ({"max_time_s": float("nan")}, "max_time_s: must be finite"),
    ({"max_time_s": "5"}, "max_time_s: expected a number"),
    ({"max_iterations": 0}, "max_iterations: must be an integer >= 1, got 0"),
    ({"max_iterations": "5"}, "max_iterations: must be an integer >= 1, got '5'"),
    ({"max_core_calls": True}, "max_core_calls: must be an integer >= 1, got True"),
    ({"max_core_calls": 2.5}, "max_core_calls: must be an integer >= 1, got 2.5"),
    ({"margin_m": float("inf")}, "margin_m: must be finite"),
    ({"angles_deg": (0, "x")}, "angles: expected a number, got 'x'"),
    ({"angles_deg": 5}, "angles: expected a sequence"),
])
def test_config_values_are_checked(kw, words):
    with pytest.raises(ConfigError) as err:
        PlannerConfig(**kw)
    assert words in str(err.value)


def test_max_time_s_defaults_to_none():
    assert PlannerConfig().max_time_s is None
    assert PlannerConfig(max_time_s=2).max_time_s == 2.0


@pytest.mark.parametrize("name", ("blovl2d", "vg2d"))
def test_a_path_that_would_leave_the_planning_area_is_no_path(name):
    # a wall across the whole area: the only way round passes beyond 100 km
    wall = Obstacle(id="w", footprint=[[-5, -100_000], [5, -100_000], [5, 100_000],
                                       [-5, 100_000]], base=0, top=1000)
    s = Scenario(start=[-50, 99_990, 20], target=[50, 99_990, 20], obstacles=(wall,),
                 clearance=2.0, max_alt=300.0)
    with pytest.raises(NoPathError) as err:
        plan(s, PlannerConfig(planner=name))
    assert "found no path within the planner's limits" in str(err.value)
    assert "(planner.limits.MAX_OFFSET_M)" in str(err.value)
