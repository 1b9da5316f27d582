"""The command line: the flags as the issue names them, in both entry points."""

from __future__ import annotations

import argparse

import pytest

from mavlink_bridge.cli import build_parser as blovl_parser
from sitl_mock.cli import DEFAULT_LINK, build_parser
from sitl_mock.link import LinkUrl

FLAGS = ["--link", "--home", "--flavour", "--speed", "--speedup", "--loss", "--duplicate",
         "--reorder", "--delay-ms", "--seed", "--wind", "--signing-key", "--track",
         "--duration", "--ready-after"]


def options(parser: argparse.ArgumentParser) -> set[str]:
    return {s for a in parser._actions for s in a.option_strings}


def test_python_m_sitl_mock_has_every_flag():
    assert set(FLAGS) <= options(build_parser())


def test_blovl_sim_has_the_same_flags():
    parser = blovl_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    assert set(FLAGS) <= options(sub.choices["sim"])
    args = parser.parse_args(["sim", "--flavour", "px4", "--speedup", "3"])
    assert (args.flavour, args.speedup) == ("px4", 3.0)
    assert callable(args.func)


def test_defaults():
    args = build_parser().parse_args([])
    assert args.link is None  # the runner then uses DEFAULT_LINK
    assert DEFAULT_LINK == "udpout:127.0.0.1:14550"
    assert args.home == (47.397742, 8.545594, 488.0)
    assert args.flavour == "ardupilot"
    assert (args.speedup, args.loss, args.wind, args.duration) == (1.0, 0.0, (0.0, 0.0), None)
    assert args.ready_after is None  # the flavour's delay


def test_values_are_parsed():
    args = build_parser().parse_args([
        "--link", "udpout:127.0.0.1:14550", "--link", "udpin:0.0.0.0:14551",
        "--home", "46.5,7.25,1200", "--wind=-3,1.5", "--loss", "0.2", "--duplicate", "0.1",
        "--reorder", "0.05", "--delay-ms", "30", "--seed", "7", "--speed", "8",
        "--signing-key", "00" * 32, "--track", "t.jsonl", "--duration", "2.5",
        "--ready-after", "0"])
    assert args.link == [LinkUrl("udpout", "127.0.0.1", 14550), LinkUrl("udpin", "0.0.0.0", 14551)]
    assert args.home == (46.5, 7.25, 1200.0)
    assert args.wind == (-3.0, 1.5)
    assert (args.loss, args.duplicate, args.reorder, args.delay_ms) == (0.2, 0.1, 0.05, 30.0)
    assert (args.seed, args.speed, args.duration, args.track) == (7, 8.0, 2.5, "t.jsonl")
    assert args.ready_after == 0.0
    assert build_parser().parse_args(["--ready-after", "3.5"]).ready_after == 3.5


@pytest.mark.parametrize("argv", [
    ["--link", "tcp:127.0.0.1:5760"], ["--link", "udpout:127.0.0.1"], ["--link", "udpin:x:99999"],
    ["--home", "91,0,0"], ["--home", "1,2"], ["--loss", "1.5"], ["--speedup", "0"],
    ["--wind", "3"], ["--flavour", "inav"], ["--ready-after", "-1"],
])
def test_bad_values_are_usage_errors(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        build_parser().parse_args(argv)
    assert exc.value.code == 2
    assert "error" in capsys.readouterr().err


@pytest.mark.parametrize("value", ["-0.5", "nan", "inf", "-inf", "soon", ""])
def test_a_bad_ready_after_is_one_clear_error_line_and_exit_code_2(value, capsys):
    with pytest.raises(SystemExit) as exc:
        build_parser().parse_args([f"--ready-after={value}"])
    assert exc.value.code == 2
    errors = [line for line in capsys.readouterr().err.splitlines() if "error" in line]
    assert len(errors) == 1
    assert "--ready-after" in errors[0] and "seconds" in errors[0]


def test_a_bad_signing_key_is_reported_with_exit_code_2(capsys):
    from sitl_mock.cli import run
    args = build_parser().parse_args(["--signing-key", "abc", "--duration", "1"])
    assert run(args) == 2
    assert "signing key" in capsys.readouterr().err
