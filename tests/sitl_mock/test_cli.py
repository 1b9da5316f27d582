"""The command line: the flags as the issue names them, in both entry points."""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys

import pytest

from mavlink_bridge.cli import build_parser as blovl_parser
from sitl_mock.cli import DEFAULT_LINK, build_parser, main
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


def test_a_bad_signing_key_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as exc:
        build_parser().parse_args(["--signing-key", "abc", "--duration", "1"])
    assert exc.value.code == 2
    assert "--signing-key" in capsys.readouterr().err


def test_run_checks_a_namespace_made_by_hand_too(capsys):
    from sitl_mock.cli import run
    good = build_parser().parse_args(["--duration", "1"])
    for name, value, says in [("signing_key", "abc", "signing key"),
                              ("speedup", math.inf, "speedup"),
                              ("delay_ms", math.nan, "delay"),
                              ("duration", math.inf, "--duration"),
                              ("link", [LinkUrl.parse("udpout:127.0.0.1:9")] * 2, "twice")]:
        assert run(argparse.Namespace(**{**vars(good), name: value})) == 2
        assert says in capsys.readouterr().err


# --------------------------------------------------------------------------- bad values

# (argv, the flag, the value as written): each is refused while parsing, with exit code 2 and
# one error line that names both.
BAD = [
    (["--speedup", "inf"], "--speedup", "inf"),
    (["--speedup", "1e12"], "--speedup", "1e12"),
    (["--speedup", "nan"], "--speedup", "nan"),
    (["--speedup", "0"], "--speedup", "0"),
    (["--speedup=-2"], "--speedup", "-2"),
    (["--speedup", "1000.5"], "--speedup", "1000.5"),
    (["--speed", "0"], "--speed", "0"),
    (["--speed", "101"], "--speed", "101"),
    (["--speed=-inf"], "--speed", "-inf"),
    (["--wind=nan,1"], "--wind", "nan,1"),
    (["--wind=1,inf"], "--wind", "1,inf"),
    (["--wind=40,40"], "--wind", "40,40"),
    (["--wind=1e308,0"], "--wind", "1e308,0"),
    (["--home", "47,8,inf"], "--home", "47,8,inf"),
    (["--home", "nan,8,400"], "--home", "nan,8,400"),
    (["--home=-91,8,400"], "--home", "-91,8,400"),
    (["--home", "47,180.5,400"], "--home", "47,180.5,400"),
    (["--home", "47,8,-1001"], "--home", "47,8,-1001"),
    (["--home", "47,8,20001"], "--home", "47,8,20001"),
    (["--home", "47,8"], "--home", "47,8"),
    (["--delay-ms", "nan"], "--delay-ms", "nan"),
    (["--delay-ms", "inf"], "--delay-ms", "inf"),
    (["--delay-ms=-1"], "--delay-ms", "-1"),
    (["--delay-ms", "60001"], "--delay-ms", "60001"),
    (["--loss", "nan"], "--loss", "nan"),
    (["--loss", "1.01"], "--loss", "1.01"),
    (["--duplicate", "inf"], "--duplicate", "inf"),
    (["--reorder=-0.1"], "--reorder", "-0.1"),
    (["--duration", "0"], "--duration", "0"),
    (["--duration", "nan"], "--duration", "nan"),
    (["--duration", "inf"], "--duration", "inf"),
    (["--duration", "1e300"], "--duration", "1e300"),
    (["--ready-after", "inf"], "--ready-after", "inf"),
    (["--ready-after", "3601"], "--ready-after", "3601"),
    (["--seed", "1.5"], "--seed", "1.5"),
    (["--seed=-1"], "--seed", "-1"),
    (["--seed", "4294967296"], "--seed", "4294967296"),
    (["--seed", "9" * 400], "--seed", "9" * 400),
    (["--link", "udpin:127.0.0.1:65536"], "--link", "udpin:127.0.0.1:65536"),
    (["--link", "udpout:127.0.0.1:0"], "--link", "udpout:127.0.0.1:0"),
    (["--link", "udpout:no.such.host.invalid:14550"], "--link",
     "udpout:no.such.host.invalid:14550"),
    (["--link", "udpout:a..b:14550"], "--link", "udpout:a..b:14550"),
    (["--link", "udpin:127.0.0.1:14550", "--link", "udpin:127.0.0.1:14550"], "--link",
     "udpin:127.0.0.1:14550 given twice"),
    (["--link", "udpin:0.0.0.0:14550", "--link", "udpin:127.0.0.1:14550"], "--link",
     "udpin:127.0.0.1:14550"),
    (["--link", "udpout:localhost:14550", "--link", "udpout:127.0.0.1:14550"], "--link",
     "udpout:127.0.0.1:14550"),
    (["--link", "udpin:127.0.0.1:14550", "--link", "udpout:127.0.0.1:14550"], "--link",
     "udpout:127.0.0.1:14550"),
    (["--signing-key", "zz"], "--signing-key", "zz"),
    (["--track", "/no/such/folder/t.jsonl"], "--track", "/no/such/folder/t.jsonl"),
]


@pytest.mark.parametrize("argv, flag, value", BAD, ids=[" ".join(row[0]) for row in BAD])
def test_a_bad_value_is_one_error_line_naming_flag_and_value_and_exit_code_2(argv, flag,
                                                                               value, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    errors = [line for line in err.splitlines() if "error" in line]
    assert len(errors) == 1, err
    assert flag in errors[0] and value in errors[0], errors[0]


def test_the_same_bad_values_end_a_real_process_without_a_traceback():
    # A few rows as real processes, all started at once and waited on with a timeout.
    nastiest = [["--speedup", "inf"], ["--wind=nan,1"], ["--home", "47,8,inf"],
                ["--delay-ms", "nan"], ["--link", "udpout:a..b:14550"],
                ["--link", "udpin:127.0.0.1:14550", "--link", "udpin:127.0.0.1:14550"]]
    rows = [row for row in BAD if row[0] in nastiest]
    assert len(rows) == len(nastiest)
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    procs = [subprocess.Popen([sys.executable, "-m", "sitl_mock", *argv], env=env, text=True,
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
             for argv, _flag, _value in rows]
    try:
        for proc, (_argv, flag, value) in zip(procs, rows):
            _out, err = proc.communicate(timeout=30)
            assert proc.returncode == 2
            assert "Traceback" not in err
            assert flag in err.splitlines()[-1] and value in err.splitlines()[-1]
    finally:
        for proc in procs:
            if proc.poll() is None:
                proc.kill()
                proc.wait(5)


@pytest.mark.parametrize("argv", [
    ["--speedup", "1000"], ["--speed", "100"], ["--wind=-30,40"], ["--home=-90,180,20000"],
    ["--home", "90,-180,-1000"], ["--delay-ms", "60000"], ["--duration", "2592000"],
    ["--ready-after", "3600"], ["--seed", "4294967295"], ["--link", "udpin:127.0.0.1:0",
                                                           "--link", "udpin:127.0.0.1:0"],
    ["--link", "udpin:127.0.0.1:14550", "--link", "udpout:127.0.0.1:14551"],
    ["--link", "udpin:0.0.0.0:14550", "--link", "udpout:10.1.2.3:14550"],
])
def test_the_limits_themselves_are_allowed(argv):
    build_parser().parse_args(argv)


def test_the_limits_are_named_in_the_help():
    text = build_parser().format_help()
    for limit in ("at most 1000", "0.1 s of vehicle", "at most 100", "50 m/s", "0..60000",
                  "-1000..20000", "0..3600", "0..4294967295", "2592000"):
        assert limit in " ".join(text.split()), limit
