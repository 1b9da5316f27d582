"""Plan and its typed stats: what the planner measured survives a plan file, and a plan file's
stats of the wrong type are named."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import planner
from planner import Scenario
from planner.errors import PlanFileError
from planner.result import Plan, PlaneRecord, PlanStats

BOX = [[40.0, -10.0], [60.0, -10.0], [60.0, 10.0], [40.0, 10.0]]


def _plan() -> Plan:
    s = Scenario(start=[0, 0, 20], target=[100, 0, 20], clearance=2.0,
                 obstacles=[planner.Obstacle(id=1, footprint=BOX, base=0.0, top=50.0)])
    return planner.plan(s, planner.PlannerConfig(planner="blovl3d"))


def test_the_planner_fills_the_typed_fields():
    st = _plan().stats
    assert isinstance(st, PlanStats)
    assert st.iterations == len(st.planes) >= 1
    assert st.planes_tried >= st.iterations and st.obstacles == 1
    assert st.extension == "touching" and st.angles_deg == planner.PAPER_ANGLES_DEG
    # the verification's closest approach: the clearance (plus the planner's margin, 1 cm)
    assert 2.0 <= st.min_obstacle_distance_m <= 2.02
    assert st.time_s > 0 and st.verify_time_s > 0
    assert all(isinstance(p, PlaneRecord) for p in st.planes)


def test_stats_read_back_from_a_plan_file_equal_the_planners():
    p = _plan()
    back = Plan.from_dict(json.loads(json.dumps(p.to_dict())))
    assert back.stats == p.stats


def test_an_infinite_closest_approach_is_null_in_json_and_infinite_again():
    st = PlanStats(min_obstacle_distance_m=math.inf)
    d = json.loads(json.dumps(st.to_dict()))
    assert d["min_obstacle_distance_m"] is None
    assert PlanStats.from_dict(d).min_obstacle_distance_m == math.inf


def test_what_a_plan_file_adds_is_kept_and_malformed_planes_are_left_out():
    good = {"origin": [0, 0, 0], "axis_u": [1, 0, 0], "axis_v": [0, 0, 1],
            "extent_m": [0, 10, -1, 1], "angle_deg": 90}
    st = PlanStats.from_dict({"planes": [good, {"origin": [0, 0]}, "plane"], "note": "x"})
    assert len(st.planes) == 1 and st.extra == {"note": "x"}
    np.testing.assert_allclose(st.planes[0].corners(),
                               [[0, 0, -1], [10, 0, -1], [10, 0, 1], [0, 0, 1]])
    assert st.to_dict()["note"] == "x"


@pytest.mark.parametrize("field, value, says", [
    ("iterations", "3", "a whole number"),
    ("iterations", True, "a whole number"),
    ("time_s", "fast", "a number"),
    ("planes", {"a": 1}, "a list"),
    ("angles_deg", [0, "x"], "a list of numbers"),
    ("extension", 3, "a string"),
])
def test_a_known_field_of_the_wrong_type_is_named(field, value, says):
    with pytest.raises(PlanFileError, match=rf"stats\.{field} must be {says}"):
        Plan(waypoints=[[0, 0, 0], [1, 0, 0]], planner="x", stats={field: value})
