"""Malformed input, table-driven, across every command and file type: each case exits with
its code (2: bad input; argparse's refusals too), prints one message that names the field or
the value, raises no traceback, and writes or changes no file.

The link of the commands that talk to a vehicle leads nowhere: a check that did not come before
connecting would end in "no autopilot heartbeat" (exit 1) instead.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import pytest

from mavlink_bridge import cli

ORIGIN = {"lat": 47.397742, "lon": 8.545594, "alt": 488.0}
BOX = {"id": 1, "footprint": [[100, -10], [120, -10], [120, 10], [100, 10]], "base": 0,
       "top": 50}
GOOD = {"name": "good", "origin": ORIGIN, "start": [0, 0, 20], "target": [300, 0, 30],
        "clearance": 5, "min_alt": 5, "max_alt": 200, "obstacles": [BOX]}
PLAN = {"planner": "hand", "waypoints": [[0, 0, 20], [300, 60, 30]], "origin": ORIGIN}
NOWHERE = ["--connect", "udpin:127.0.0.1:9", "--wait", "0.2"]


def scenario(**changes):
    return {**GOOD, **changes}


def geojson(props=None, point=None, ring=None):
    ring = ring or [[8.5456, 47.3977], [8.5460, 47.3977], [8.5460, 47.3980], [8.5456, 47.3977]]
    return {"type": "FeatureCollection", "properties": {"origin": ORIGIN},
            "features": [
                {"type": "Feature", "properties": props if props is not None else {"height": 30},
                 "geometry": {"type": "Polygon", "coordinates": [ring]}},
                {"type": "Feature", "properties": {"role": "start"},
                 "geometry": {"type": "Point", "coordinates": point or [8.5450, 47.3970, 20]}},
                {"type": "Feature", "properties": {"role": "target"},
                 "geometry": {"type": "Point", "coordinates": [8.5470, 47.3990, 30]}}]}


def nested(depth: int) -> str:
    return "[" * depth + "]" * depth


WAYPOINTS_OK = ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t47.3977420\t8.5455940\t488\t1\n"
                "1\t0\t3\t22\t0\t0\t0\t0\t47.3977420\t8.5455940\t20\t1\n")

# (id, files {name: content (dict -> JSON, str -> text, None -> a folder)}, argv, exit code,
#  words in the message)
CASES = [
    # -- blovl plan: the scenario --
    ("plan-missing", {}, ["plan", "{d}/nope.json"], 2, "no such file"),
    ("plan-not-json", {"s.json": "{nope"}, ["plan", "{d}/s.json"], 2, "not valid JSON"),
    ("plan-a-list", {"s.json": [1, 2]}, ["plan", "{d}/s.json"], 2, "JSON object"),
    ("plan-no-start", {"s.json": {k: v for k, v in GOOD.items() if k != "start"}},
     ["plan", "{d}/s.json"], 2, "start"),
    ("plan-far-target", {"s.json": scenario(target=[1e9, 0, 30])}, ["plan", "{d}/s.json"], 2,
     "target"),
    ("plan-huge-altitude", {"s.json": scenario(max_alt=1e30)}, ["plan", "{d}/s.json"], 2,
     "max_alt"),
    ("plan-deep-basement", {"s.json": scenario(obstacles=[{**BOX, "base": -1e308,
                                                           "top": 1e308}])},
     ["plan", "{d}/s.json"], 2, "obstacle 1"),
    ("plan-400-digit-vertex", {"s.json": '{"start": [0, 0, 20], "target": [300, 0, 30], '
                                         '"obstacles": [{"id": 1, "top": 9, "footprint": [[1'
                                         + "0" * 400 + ', 0], [1, 0], [1, 1]]}]}'},
     ["plan", "{d}/s.json"], 2, "obstacle 1"),
    ("plan-nan-start", {"s.json": '{"start": [NaN, 0, 20], "target": [300, 0, 30], '
                                  '"obstacles": []}'}, ["plan", "{d}/s.json"], 2, "start"),
    ("plan-infinite-clearance", {"s.json": '{"start": [0, 0, 20], "target": [300, 0, 30], '
                                           '"obstacles": [], "clearance": Infinity}'},
     ["plan", "{d}/s.json"], 2, "clearance"),
    ("plan-deep-nesting", {"s.json": '{"start": ' + nested(5000) + "}"},
     ["plan", "{d}/s.json"], 2, "s.json"),
    ("plan-footprint-string", {"s.json": scenario(obstacles=[{**BOX, "footprint": "square"}])},
     ["plan", "{d}/s.json"], 2, "footprint"),
    ("plan-duplicate-ids", {"s.json": scenario(obstacles=[BOX, BOX])}, ["plan", "{d}/s.json"],
     2, "duplicate"),
    ("plan-start-in-obstacle", {"s.json": scenario(start=[110, 0, 20])},
     ["plan", "{d}/s.json"], 2, "start"),
    ("plan-origin-lat-95", {"s.json": scenario(origin={**ORIGIN, "lat": 95})},
     ["plan", "{d}/s.json"], 2, "origin.lat"),
    ("geojson-lon-200", {"g.geojson": geojson(point=[200.0, 47.3970, 20])},
     ["plan", "{d}/g.geojson"], 2, "200"),
    ("geojson-properties-string", {"g.geojson": geojson(props="tall")},
     ["plan", "{d}/g.geojson"], 2, "properties"),
    ("geojson-properties-list", {"g.geojson": geojson(props=[1, 2])},
     ["plan", "{d}/g.geojson"], 2, "properties"),
    ("geojson-point-strings", {"g.geojson": geojson(point=["8.545", "47.397", "20"])},
     ["plan", "{d}/g.geojson"], 2, "start"),
    ("geojson-ring-garbage", {"g.geojson": geojson(ring=[[1, 2], "x", [3]])},
     ["plan", "{d}/g.geojson"], 2, "obstacle"),
    # -- blovl plan: the flags and outputs --
    ("plan-unknown-planner", {"s.json": GOOD}, ["plan", "{d}/s.json", "--planner", "astar"], 2,
     "invalid choice"),
    ("plan-nan-angle", {"s.json": GOOD}, ["plan", "{d}/s.json", "--angles", "0,nan"], 2,
     "finite"),
    ("plan-out-folder", {"s.json": GOOD}, ["plan", "{d}/s.json", "--out", "{d}"], 2,
     "folder"),
    ("plan-out-missing-folder", {"s.json": GOOD},
     ["plan", "{d}/s.json", "--out", "{d}/no/such/p.json"], 2, "does not exist"),
    ("plan-out-is-the-input", {"s.json": GOOD}, ["plan", "{d}/s.json", "--out", "{d}/s.json"],
     2, "s.json"),
    ("plan-out-and-plot-same", {"s.json": GOOD},
     ["plan", "{d}/s.json", "--out", "{d}/x.png", "--plot", "{d}/x.png"], 2, "x.png"),
    ("plan-plot-jpg", {"s.json": GOOD}, ["plan", "{d}/s.json", "--plot", "{d}/p.jpg"], 2,
     ".jpg"),
    ("plan-plot-missing-folder", {"s.json": GOOD},
     ["plan", "{d}/s.json", "--out", "{d}/o.json", "--plot", "{d}/bad/p.png"], 2, "bad"),
    # -- blovl scenario --
    ("scenario-n-negative", {}, ["scenario", "random", "--n", "-1", "--out", "{d}/r.json"], 2,
     "--n"),
    ("scenario-seed-word", {}, ["scenario", "random", "--n", "5", "--seed", "x", "--out",
                                "{d}/r.json"], 2, "--seed"),
    ("scenario-origin-lat-95", {}, ["scenario", "random", "--n", "5", "--origin", "95,0",
                                    "--out", "{d}/r.json"], 2, "95"),
    ("scenario-clearance-nan", {}, ["scenario", "random", "--n", "5", "--clearance", "nan",
                                    "--out", "{d}/r.json"], 2, "--clearance"),
    ("scenario-kind", {}, ["scenario", "random", "--n", "5", "--kind", "moon", "--out",
                           "{d}/r.json"], 2, "moon"),
    ("scenario-show-missing", {}, ["scenario", "show", "{d}/none.json"], 2, "no such file"),
    # -- blovl upload: the input --
    ("upload-waypoints-strings", {"p.json": {**PLAN, "waypoints": ["a", "b"]}},
     ["upload", "{d}/p.json", *NOWHERE], 2, "waypoint 0"),
    ("upload-waypoints-ragged", {"p.json": {**PLAN, "waypoints": [[0, 0, 20], [1, 2]]}},
     ["upload", "{d}/p.json", *NOWHERE], 2, "waypoint 1"),
    ("upload-waypoints-dict", {"p.json": {**PLAN, "waypoints": {"a": 1}}},
     ["upload", "{d}/p.json", *NOWHERE], 2, "waypoints"),
    ("upload-waypoint-far", {"p.json": {**PLAN, "waypoints": [[0, 0, 20], [1e9, 0, 20]]}},
     ["upload", "{d}/p.json", *NOWHERE, "--unverified"], 2, "waypoint 1 x 1e+09"),
    ("upload-waypoint-1e30-up", {"p.json": {**PLAN, "waypoints": [[0, 0, 20], [10, 0, 1e30]]}},
     ["upload", "{d}/p.json", *NOWHERE, "--unverified"], 2, "waypoint 1 z 1e+30"),
    ("upload-unchecked-plan", {"p.json": PLAN}, ["upload", "{d}/p.json", *NOWHERE], 2,
     "--unverified"),
    ("upload-through-an-obstacle", {"p.json": {**PLAN, "waypoints": [[0, 0, 20], [300, 0, 30]]},
                                    "s.json": GOOD},
     ["upload", "{d}/p.json", *NOWHERE, "--obstacles", "{d}/s.json"], 2, "obstacle 1"),
    ("upload-plan-file-garbage", {"m.plan": {"fileType": "Plan", "mission": {"items": "x"}}},
     ["upload", "{d}/m.plan", *NOWHERE], 2, "m.plan"),
    ("upload-waypoints-header", {"m.waypoints": "QGC WPL 999\n"},
     ["upload", "{d}/m.waypoints", *NOWHERE], 2, "QGC WPL 110"),
    ("upload-waypoints-inf", {"m.waypoints": WAYPOINTS_OK.replace("47.3977420\t8.5455940\t20",
                                                                  "inf\t8.5455940\t20")},
     ["upload", "{d}/m.waypoints", *NOWHERE], 2, "line 3"),
    ("upload-waypoints-raw-inf", {"m.waypoints": WAYPOINTS_OK.replace(
        "1\t0\t3\t22\t0\t0\t0\t0\t47.3977420", "1\t0\t1\t22\t0\t0\t0\t0\tinf")},
     ["upload", "{d}/m.waypoints", *NOWHERE], 2, "int32"),
    # -- blovl upload: the flags --
    ("upload-sysid-300", {"s.json": GOOD}, ["upload", "{d}/s.json", *NOWHERE, "--sysid", "300"],
     2, "--sysid"),
    ("upload-target-system-0", {"s.json": GOOD},
     ["upload", "{d}/s.json", *NOWHERE, "--target-system", "0"], 2, "--target-system"),
    ("upload-bad-host", {"s.json": GOOD},
     ["upload", "{d}/s.json", "--connect", "udpout:999.1.1.1:14550"], 2, "999.1.1.1"),
    ("upload-bad-url", {"s.json": GOOD}, ["upload", "{d}/s.json", "--connect", "bogus"], 2,
     "bogus"),
    ("upload-port-0", {"s.json": GOOD}, ["upload", "{d}/s.json", "--connect", "udpin:x:0"], 2,
     "port"),
    ("upload-empty-signing-key", {"s.json": GOOD},
     ["upload", "{d}/s.json", *NOWHERE, "--signing-key", ""], 2, "signing key"),
    ("upload-acceptance-negative", {"s.json": GOOD},
     ["upload", "{d}/s.json", *NOWHERE, "--acceptance-radius", "-1"], 2, "--acceptance-radius"),
    ("upload-speed-zero", {"s.json": GOOD}, ["upload", "{d}/s.json", *NOWHERE, "--speed", "0"],
     2, "--speed"),
    ("upload-final-word", {"s.json": GOOD}, ["upload", "{d}/s.json", *NOWHERE, "--final", "x"],
     2, "--final"),
    ("upload-fence-no-obstacles", {"p.json": PLAN},
     ["upload", "{d}/p.json", *NOWHERE, "--fence", "--unverified"], 2, "--fence"),
    ("upload-wait-nan", {"s.json": GOOD}, ["upload", "{d}/s.json", "--connect",
                                           "udpin:127.0.0.1:9", "--wait", "nan"], 2, "--wait"),
    # -- blovl export --
    ("export-kml", {"s.json": GOOD}, ["export", "{d}/s.json", "--to", "{d}/m.kml"], 2, ".kml"),
    ("export-to-the-input", {"s.json": GOOD}, ["export", "{d}/s.json", "--to", "{d}/s.json"], 2,
     "s.json"),
    ("export-missing-folder", {"s.json": GOOD}, ["export", "{d}/s.json", "--to",
                                                 "{d}/no/m.plan"], 2, "does not exist"),
    ("export-no-origin", {"p.json": {k: v for k, v in PLAN.items() if k != "origin"}},
     ["export", "{d}/p.json", "--to", "{d}/m.plan", "--unverified"], 2, "origin"),
    ("export-flavour", {"s.json": GOOD}, ["export", "{d}/s.json", "--to", "{d}/m.plan",
                                          "--flavour", "inav"], 2, "--flavour"),
    # -- blovl download / clear --
    ("download-types", {}, ["download", *NOWHERE, "--types", "waypoints"], 2, "waypoints"),
    ("download-out-kml", {}, ["download", *NOWHERE, "--out", "{d}/x.kml"], 2, ".kml"),
    ("download-out-folder", {"x.plan": None}, ["download", *NOWHERE, "--out", "{d}/x.plan"], 2,
     "folder"),
    ("clear-type", {}, ["clear", *NOWHERE, "--type", "everything"], 2, "--type"),
    # -- blovl bench --
    ("bench-json-missing-folder", {}, ["bench", "--json", "{d}/no/b.json"], 2, "does not exist"),
    ("bench-sizes-negative", {}, ["bench", "--sizes", "-5"], 2, "--sizes"),
    ("bench-runs-zero", {}, ["bench", "--runs", "0"], 2, "--runs"),
    # -- blovl fly --
    ("fly-no-origin", {"s.json": {k: v for k, v in GOOD.items() if k != "origin"}},
     ["fly", "{d}/s.json", *NOWHERE, "--state-dir", "{d}/st"], 2, "origin"),
    ("fly-plot-jpg", {"s.json": GOOD},
     ["fly", "{d}/s.json", *NOWHERE, "--state-dir", "{d}/st", "--plot", "{d}/f.jpg"], 2,
     ".jpg"),
    ("fly-obstacle-file-invalid", {"s.json": GOOD, "o.json": {"obstacles": [{"id": 1}]}},
     ["fly", "{d}/s.json", *NOWHERE, "--state-dir", "{d}/st", "--obstacles-file",
      "{d}/o.json"], 2, "obstacles[0]"),
    ("fly-max-deviation-nan", {"s.json": GOOD},
     ["fly", "{d}/s.json", *NOWHERE, "--max-deviation", "nan"], 2, "--max-deviation"),
    ("fly-log-is-the-scenario", {"s.json": GOOD},
     ["fly", "{d}/s.json", *NOWHERE, "--state-dir", "{d}/st", "--log", "{d}/s.json"], 2,
     "s.json"),
    ("fly-home-distance-negative", {"s.json": GOOD},
     ["fly", "{d}/s.json", *NOWHERE, "--home-distance", "-1"], 2, "--home-distance"),
    ("fly-position-rate-zero", {"s.json": GOOD},
     ["fly", "{d}/s.json", *NOWHERE, "--position-rate", "0"], 2, "--position-rate"),
    ("fly-on-no-path-word", {"s.json": GOOD}, ["fly", "{d}/s.json", *NOWHERE, "--on-no-path",
                                               "pray"], 2, "--on-no-path"),
    # -- blovl sim (the mock) and blovl demo --
    ("sim-speedup-inf", {}, ["sim", "--speedup", "inf"], 2, "--speedup"),
    ("sim-delay-nan", {}, ["sim", "--delay-ms", "nan"], 2, "--delay-ms"),
    ("sim-home-inf", {}, ["sim", "--home", "47,8,inf"], 2, "--home"),
    ("demo-plot-jpg", {}, ["demo", "--plot", "{d}/d.jpg"], 2, ".jpg"),
]


def _snapshot(d: Path) -> dict:
    out = {}
    for p in sorted(d.rglob("*")):
        if p.is_file():
            out[str(p.relative_to(d))] = hashlib.sha256(p.read_bytes()).hexdigest()
        else:
            out[str(p.relative_to(d))] = "dir"
    return out


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_malformed_input(case, tmp_path, capsys, monkeypatch):
    _, files, argv, code, words = case
    for name, content in files.items():
        if content is None:  # a folder
            (tmp_path / name).mkdir()
            continue
        text = content if isinstance(content, str) else json.dumps(content)
        (tmp_path / name).write_text(text)
    monkeypatch.chdir(tmp_path)
    before = _snapshot(tmp_path)
    argv = [a.replace("{d}", str(tmp_path)) for a in argv]
    try:
        got = cli.main(argv)
    except SystemExit as exc:  # argparse's refusals
        got = exc.code
    err = capsys.readouterr().err
    assert got == code, err
    assert words in err, err
    assert "Traceback" not in err
    lines = [line for line in err.splitlines()
             if line.startswith(("blovl", "usage")) or "error:" in line]
    assert lines and len([x for x in lines if "error" in x]) == 1, err
    assert _snapshot(tmp_path) == before, "a file was written or changed"


def test_there_are_enough_cases():
    assert len(CASES) >= 60
    commands = {c[2][0] for c in CASES}
    assert commands >= {"plan", "scenario", "upload", "export", "download", "clear", "bench",
                        "fly", "sim", "demo"}





@pytest.mark.parametrize("kind", ["symlink", "fifo", "device"])
@pytest.mark.parametrize("command", ["plan", "export", "scenario"])
def test_an_output_that_is_not_a_regular_file_is_refused_and_left_alone(kind, command, tmp_path,
                                                                         capsys):

    target = tmp_path / "real.json"
    target.write_text("keep me")
    out = tmp_path / ("out.json" if command != "export" else "out.plan")
    if kind == "symlink":
        out.symlink_to(target)
    elif kind == "fifo":
        os.mkfifo(out)
    else:
        out = Path("/dev/null")
    sc = tmp_path / "s.json"
    sc.write_text(json.dumps(GOOD))
    argv = {"plan": ["plan", str(sc), "--out", str(out)],
            "export": ["export", str(sc), "--to", str(out)],
            "scenario": ["scenario", "random", "--n", "3", "--seed", "1", "--out",
                         str(out)]}[command]
    try:
        code = cli.main(argv)
    except SystemExit as exc:
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2 and str(out) in err, err
    assert target.read_text() == "keep me"
    if kind == "symlink":
        assert out.is_symlink()
    elif kind == "fifo":
        import stat

        assert stat.S_ISFIFO(os.stat(out).st_mode)
    else:
        assert Path("/dev/null").is_char_device()
