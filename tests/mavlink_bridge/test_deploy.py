"""The systemd unit of blovl fly agrees with the daemon: the exit codes it restarts on, its
command line, its state and cache directories; and the README documents every exit code."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

from mavlink_bridge.cli import build_parser
from mavlink_bridge.director import Exit

REPO = Path(__file__).resolve().parents[2]
UNIT = REPO / "deploy" / "blovl-fly.service"


def service_section() -> dict[str, list[str]]:
    """[Service] keys of the unit (backslash continuations joined; repeated keys kept)."""
    text = re.sub(r"\\\n\s*", " ", UNIT.read_text(encoding="utf-8"))
    out: dict[str, list[str]] = {}
    section = None
    for line in text.splitlines():
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        if line.startswith("["):
            section = line.strip("[]")
            continue
        if section == "Service":
            key, _, value = line.partition("=")
            out.setdefault(key.strip(), []).append(value.strip())
    return out


def test_it_restarts_on_failure_but_never_after_arrived_bad_input_no_path_or_stood_back():
    s = service_section()
    assert s["Restart"] == ["on-failure"]
    prevent = {int(v) for v in s["RestartPreventExitStatus"][0].split()}
    assert prevent == {Exit.ARRIVED, Exit.BAD_INPUT, Exit.NO_PATH, Exit.STOOD_BACK}
    assert Exit.FAILED not in prevent and Exit.LINK_LOST not in prevent
    assert str(int(Exit.TERMINATED)) in s["SuccessExitStatus"][0].split()  # systemctl stop


def test_its_command_line_is_a_valid_blovl_fly_and_keeps_its_state_and_kernels():
    s = service_section()
    argv = shlex.split(s["ExecStart"][0])
    assert argv[0].endswith("/blovl") and argv[1] == "fly"
    args = build_parser().parse_args(argv[1:])
    assert args.command == "fly" and args.connect and not args.arm
    env = dict(e.split("=", 1) for v in s["Environment"] for e in shlex.split(v))
    assert s["CacheDirectory"] == ["blovl"]
    assert env["NUMBA_CACHE_DIR"].startswith("/var/cache/blovl/")  # kept across restarts
    assert s["StateDirectory"] == ["blovl"]                       # $STATE_DIRECTORY: the state


def test_the_readme_documents_every_exit_code():
    readme = (REPO / "README.md").read_text(encoding="utf-8")
    table = readme[readme.index("**Exit codes**"):]
    for code in Exit:
        assert re.search(rf"\| {int(code)}(,|\s*\|)|, {int(code)} \|", table), code
