"""The obstacle file of blovl fly: its format, and how it is watched (new valid content taken,
invalid or half-written content reported once while the last valid content stays)."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from mavlink_bridge.obstacle_file import ObstacleFile, ObstacleFileError, parse_extras
from planner import Obstacle, Scenario

SCENARIO = Scenario(start=[0, 0, 20], target=[300, 0, 30], min_alt=10, max_alt=120,
                    obstacles=(Obstacle(id=1, footprint=[[100, -20], [120, -20], [120, 20],
                                                         [100, 20]], base=0, top=50),))
BOX = {"id": 1, "footprint": [[200, -10], [220, -10], [220, 10], [200, 10]], "top": 80}


def test_obstacles_keep_ids_apart_from_the_scenarios():
    e = parse_extras({"obstacles": [BOX, {**BOX, "id": "b", "base": 5}]}, SCENARIO)
    assert [o.id for o in e.obstacles] == ["file:1", "file:b"]
    assert e.obstacles[1].base == 5 and e.target is None


@pytest.mark.parametrize("data, words", [
    ([], "JSON object"),
    ({"obstacles": {}}, "obstacles: expected a list"),
    ({"obstacles": [{"id": 1, "footprint": [[0, 0], [1, 1]], "top": 5}]}, "obstacles[0]"),
    ({"obstacles": [BOX, BOX]}, "duplicate id 1"),
    ({"target": [1, 2]}, "target: expected [e, n, u]"),
    ({"target": [1, 2, "x"]}, "target[2]"),
    ({"target": [1, 2, 500]}, "outside [min_alt, max_alt]"),
    ({"obstacle": []}, "unknown field 'obstacle'"),
])
def test_invalid_content_names_the_field(data, words):
    with pytest.raises(ObstacleFileError) as e:
        parse_extras(data, SCENARIO)
    assert words in str(e.value)


def write(path, obj):
    path.write_text(json.dumps(obj) if not isinstance(obj, str) else obj)
    # a new mtime even within the file system's time resolution
    st = os.stat(path)
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000))


def test_watching_takes_new_content_and_keeps_it_through_bad_writes(tmp_path):
    p = tmp_path / "obs.json"
    errors = []
    f = ObstacleFile(p, SCENARIO, period_s=0.05, on_error=errors.append)
    assert f.poll(0.0) is None                     # no file: no extras, nothing new
    write(p, {"obstacles": [BOX], "target": [250, 30, 40]})
    e = f.poll(1.0)
    assert [o.id for o in e.obstacles] == ["file:1"] and e.target.tolist() == [250, 30, 40]
    assert f.poll(2.0) is None                     # unchanged
    write(p, '{"obstacles": [{"id": 1, "footp')    # half-written
    assert f.poll(3.0) is None and len(errors) == 1 and "half-written" in errors[0]
    write(p, '{"obstacles": [{"id": 1, "footp')    # the same bad content: said once
    assert f.poll(4.0) is None and len(errors) == 1
    assert [o.id for o in f.extras.obstacles] == ["file:1"]  # the last valid content holds
    write(p, "")                                   # truncated before a rewrite: wait
    assert f.poll(5.0) is None and len(errors) == 1
    write(p, {"obstacles": []})
    e = f.poll(6.0)
    assert e.obstacles == () and e.target is None  # removing them removes them
    write(p, {"obstacles": [BOX]})
    assert len(f.poll(7.0).obstacles) == 1
    p.unlink()
    assert f.poll(8.0).obstacles == ()             # a missing file: no extra obstacles


def test_it_looks_no_more_often_than_its_period(tmp_path):
    p = tmp_path / "obs.json"
    f = ObstacleFile(p, SCENARIO, period_s=0.2)
    f.poll(0.0)
    write(p, {"obstacles": [BOX]})
    assert f.poll(0.1) is None       # too soon: not looked at
    assert f.poll(0.25) is not None


def test_read_now_refuses_an_invalid_file_at_start(tmp_path):
    p = tmp_path / "obs.json"
    write(p, {"obstacles": [{"id": 3, "footprint": "x", "top": 3}]})
    with pytest.raises(ObstacleFileError, match="obstacles\\[0\\]"):
        ObstacleFile(p, SCENARIO).read_now()


def test_an_oversized_file_is_refused(tmp_path, monkeypatch):
    import mavlink_bridge.obstacle_file as mod

    monkeypatch.setattr(mod, "MAX_BYTES", 100)
    p = tmp_path / "obs.json"
    write(p, {"obstacles": [BOX, {**BOX, "id": 2}]})
    errors = []
    f = ObstacleFile(p, SCENARIO, on_error=errors.append)
    assert f.poll(0.0) is None and "larger than" in errors[0]
    np.testing.assert_equal(len(f.extras.obstacles), 0)
