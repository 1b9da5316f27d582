"""``blovl fly`` on bad input: one line naming the value, exit 2, before anything is sent (no
vehicle is needed to see it: each case is refused before the link is opened)."""

from __future__ import annotations

import json

import pytest

import planner
from mavlink_bridge import cli
from planner import Origin, Scenario

ORIGIN = Origin(lat_deg=47.397742, lon_deg=8.545594, alt_m=488.0)


@pytest.fixture
def scenario_file(tmp_path):
    p = tmp_path / "s.json"
    planner.save_scenario(Scenario(start=[5, 5, 20], target=[100, 0, 30], origin=ORIGIN), p)
    return p


def run(argv, capsys):
    """(exit code, stderr): argparse's refusals exit through SystemExit, ours return."""
    try:
        code = cli.main(argv)
    except SystemExit as exc:
        code = exc.code
    return code, capsys.readouterr().err


@pytest.mark.parametrize("extra, words", [
    (["--plot", "flight.jpg"], "--plot flight.jpg: unknown picture format '.jpg'"),
    (["--log", "/no/such/folder/log.jsonl"], "folder /no/such/folder does not exist"),
    (["--signing-key", ""], "signing key"),
    (["--max-deviation", "0"], "--max-deviation: must be > 0"),
    (["--on-no-path", "pray"], "invalid choice: 'pray'"),
])
def test_bad_flags_exit_2_naming_the_value(extra, words, scenario_file, tmp_path, capsys):
    code, err = run(["fly", str(scenario_file), "--connect", "udpin:127.0.0.1:1",
                     "--state-dir", str(tmp_path / "st"), *extra], capsys)
    assert code == 2 and words in err, err


def test_a_bad_connection_url_exits_2(scenario_file, tmp_path, capsys):
    code, err = run(["fly", str(scenario_file), "--connect", "bogus:1:2", "--state-dir",
                     str(tmp_path / "st")], capsys)
    assert code == 2 and "unknown kind 'bogus'" in err
    assert err.count("\n") == 1  # one line


def test_a_scenario_without_an_origin_is_refused(tmp_path, capsys):
    p = tmp_path / "local.json"
    planner.save_scenario(Scenario(start=[5, 5, 20], target=[100, 0, 30]), p)
    code, err = run(["fly", str(p), "--connect", "udpin:127.0.0.1:1", "--state-dir",
                     str(tmp_path / "st")], capsys)
    assert code == 2 and "no geographic origin" in err


def test_an_invalid_obstacle_file_at_start_is_refused(scenario_file, tmp_path, capsys):
    obs = tmp_path / "obs.json"
    obs.write_text(json.dumps({"obstacles": [{"id": 1, "footprint": [[0, 0]], "top": 9}]}))
    code, err = run(["fly", str(scenario_file), "--connect", "udpin:127.0.0.1:1",
                     "--obstacles-file", str(obs), "--state-dir", str(tmp_path / "st")], capsys)
    assert code == 2 and "obstacles[0]" in err and str(obs) in err


def test_a_missing_scenario_is_refused(tmp_path, capsys):
    code, err = run(["fly", str(tmp_path / "nope.json"), "--connect", "udpin:127.0.0.1:1",
                     "--state-dir", str(tmp_path / "st")], capsys)
    assert code == 2 and "no such file" in err


def test_no_autopilot_on_the_link_is_a_mavlink_failure(scenario_file, tmp_path, capsys):
    from tests.sitl_mock.procs import free_udp_port

    code, err = run(["fly", str(scenario_file), "--connect",
                     f"udpin:127.0.0.1:{free_udp_port()}", "--wait", "0.5",
                     "--state-dir", str(tmp_path / "st")], capsys)
    assert code == 1 and "no autopilot heartbeat" in err


def test_the_demo_finds_its_bundled_mission():
    from mavlink_bridge.cli.demo import DEMO_MISSION

    assert DEMO_MISSION.is_file(), DEMO_MISSION
