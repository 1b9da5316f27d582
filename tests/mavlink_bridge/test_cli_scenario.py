"""``blovl scenario random`` and ``blovl scenario show``."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest

from mavlink_bridge.cli import main
from planner.generate import random_scenario
from planner.io import load_scenario
from planner.scenario import Origin

REPO = Path(__file__).resolve().parents[2]
MISSIONS = REPO / "missions"


def run(argv: list[str]) -> int:
    """The exit code of ``blovl argv``, whether main returns it or argparse exits with it."""
    try:
        return main(argv)
    except SystemExit as exc:
        return int(exc.code or 0)


def test_random_writes_the_generators_scenario(tmp_path, capsys):
    out = tmp_path / "s.json"
    assert run(["scenario", "random", "--n", "40", "--seed", "3", "--kind", "rotated",
                "--clearance", "7.5", "--out", str(out)]) == 0
    s = load_scenario(out)
    assert s == random_scenario(40, seed=3, kind="rotated", clearance=7.5)
    assert s.name == "rotated-40-seed3" and s.origin is None and s.clearance == 7.5
    assert str(out) in capsys.readouterr().out


def test_random_defaults_to_the_paper_kind_and_takes_an_origin_and_a_name(tmp_path):
    out = tmp_path / "z.json"
    assert run(["scenario", "random", "--n", "10", "--seed", "1", "--origin",
                "47.397742,8.545594,488", "--name", "zurich", "--out", str(out)]) == 0
    s = load_scenario(out)
    assert s.origin == Origin(lat_deg=47.397742, lon_deg=8.545594, alt_m=488.0)
    assert s.name == "zurich"
    assert s == random_scenario(10, seed=1, origin=s.origin, name="zurich")


BAD = [
    ["--n", "-1", "--seed", "0"],
    ["--n", "ten", "--seed", "0"],
    ["--n", "1.5", "--seed", "0"],
    ["--n", "5", "--seed", "-2"],
    ["--n", "5", "--seed", "0", "--kind", "maze"],
    ["--n", "5", "--seed", "0", "--clearance", "-1"],
    ["--n", "5", "--seed", "0", "--clearance", "nan"],
    ["--n", "5", "--seed", "0", "--clearance", "five"],
    ["--n", "5", "--seed", "0", "--origin", "91,8"],
    ["--n", "5", "--seed", "0", "--origin", "47.4"],
    ["--n", "5", "--seed", "0", "--origin", "a,b,c"],
    ["--seed", "0"],
    ["--n", "5"],
]


@pytest.mark.parametrize("flags", BAD, ids=[" ".join(f) for f in BAD])
def test_bad_flag_values_exit_2_with_one_error_line_and_write_nothing(flags, tmp_path, capsys):
    out = tmp_path / "s.json"
    assert run(["scenario", "random", *flags, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert len([line for line in err.splitlines() if "error:" in line]) == 1
    assert list(tmp_path.iterdir()) == []


def test_missing_out_exits_2():
    assert run(["scenario", "random", "--n", "5", "--seed", "0"]) == 2


def test_impossible_clearance_exits_2_and_keeps_the_old_file(tmp_path, capsys):
    out = tmp_path / "s.json"
    out.write_text("old")
    # Every point of the 1000 m area is within 2000 m of the start: no obstacle can be placed.
    assert run(["scenario", "random", "--n", "5", "--seed", "0", "--clearance", "2000",
                "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("blovl: error: ")
    assert out.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.json"]


def test_unwritable_out_exits_2(tmp_path, capsys):
    out = tmp_path / "missing-folder" / "s.json"
    assert run(["scenario", "random", "--n", "5", "--seed", "0", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "--out" in err and "missing-folder does not exist" in err  # said before any work
    assert not out.parent.exists()


def test_show_prints_name_obstacles_and_bounds(tmp_path, capsys):
    out = tmp_path / "c.json"
    assert run(["scenario", "random", "--n", "30", "--seed", "2", "--kind", "city",
                "--out", str(out)]) == 0
    capsys.readouterr()
    assert run(["scenario", "show", str(out)]) == 0
    text = capsys.readouterr().out
    assert "city-30-seed2" in text
    assert re.search(r"obstacles:\s+30 \(\d+ convex, \d+ non-convex\)", text)
    assert re.search(r"bounds:\s+x [\d.]+\.\.[\d.]+ m, y [\d.]+\.\.[\d.]+ m", text)


def test_show_of_a_missing_file_exits_2(tmp_path, capsys):
    assert run(["scenario", "show", str(tmp_path / "nope.json")]) == 2
    assert "no such file" in capsys.readouterr().err


def _readme_commands() -> list[list[str]]:
    text = (MISSIONS / "README.md").read_text(encoding="utf-8")
    return [shlex.split(c)[1:] for c in re.findall(r"`(blovl scenario random [^`]+)`", text)]


def test_every_bundled_mission_has_its_command_in_the_readme():
    outs = {Path(a[a.index("--out") + 1]).name for a in _readme_commands()}
    bundled = {p.name for p in MISSIONS.glob("*.json")}
    assert {"paper-150-seed3.json", "city-grid.json", "rotated-100.json",
            "zurich-paper-75-origin.json"} <= bundled
    assert outs == bundled


@pytest.mark.parametrize("argv", _readme_commands(), ids=lambda a: a[a.index("--out") + 1])
def test_readme_command_reproduces_the_bundled_file_byte_for_byte(argv, tmp_path):
    i = argv.index("--out")
    bundled = REPO / argv[i + 1]
    out = tmp_path / bundled.name
    assert run([*argv[:i + 1], str(out), *argv[i + 2:]]) == 0
    assert out.read_bytes() == bundled.read_bytes()


def test_bundled_missions_are_small():
    assert sum(p.stat().st_size for p in MISSIONS.iterdir()) < 400_000
