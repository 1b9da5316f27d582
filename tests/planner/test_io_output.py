"""Safe output: a regular file (or a new one) is replaced atomically; anything else is refused
with OutputFileError naming the path and what it is, and nothing is written."""

from __future__ import annotations

import os
import socket
import stat
from pathlib import Path

import pytest

from planner import (
    OutputFileError,
    PlanningError,
    Scenario,
    ScenarioError,
    check_output_path,
    plan,
    save_plan,
    save_scenario,
)
from planner.io import load_scenario, read_json, write_bytes_atomic, write_json_atomic

SCENARIO = Scenario(start=[0, 0, 20], target=[100, 0, 20], name="out")


def _plan_writer(path):
    save_plan(plan(SCENARIO), path)


WRITERS = {
    "write_bytes_atomic": lambda p: write_bytes_atomic(p, b"new\n"),
    "write_json_atomic": lambda p: write_json_atomic(p, {"new": 1}),
    "save_scenario": lambda p: save_scenario(SCENARIO, p),
    "save_plan": _plan_writer,
    "check_output_path": lambda p: check_output_path(p, "--out"),
}


def snapshot(folder: Path) -> dict:
    """Every name in the folder with its type, size and content (regular files)."""
    out = {}
    for p in sorted(folder.iterdir()):
        st = os.lstat(p)
        content = p.read_bytes() if stat.S_ISREG(st.st_mode) else None
        out[p.name] = (stat.S_IFMT(st.st_mode), content,
                       os.readlink(p) if p.is_symlink() else None)
    return out


def make_symlink(folder: Path) -> Path:
    (folder / "real.json").write_text("old\n")
    (folder / "link.json").symlink_to(folder / "real.json")
    return folder / "link.json"


def make_dangling_symlink(folder: Path) -> Path:
    (folder / "link.json").symlink_to(folder / "nowhere.json")
    return folder / "link.json"


def make_fifo(folder: Path) -> Path:
    os.mkfifo(folder / "fifo")
    return folder / "fifo"


def make_folder(folder: Path) -> Path:
    (folder / "sub").mkdir()
    (folder / "sub" / "keep.txt").write_text("keep")
    return folder / "sub"


def make_socket(folder: Path) -> Path:
    path = folder / "sock"
    s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        s.bind(str(path))
    except OSError as exc:  # a path too long for AF_UNIX
        pytest.skip(f"cannot make a UNIX socket here: {exc}")
    finally:
        s.close()
    return path


REFUSED = {
    "symlink": (make_symlink, "is a symbolic link"),
    "dangling symlink": (make_dangling_symlink, "is a symbolic link"),
    "fifo": (make_fifo, "is a FIFO"),
    "folder": (make_folder, "is a folder"),
    "socket": (make_socket, "is a socket"),
}


@pytest.mark.parametrize("writer", WRITERS)
@pytest.mark.parametrize("kind", REFUSED)
def test_anything_but_a_regular_file_is_refused_and_left_alone(tmp_path, writer, kind):
    make, words = REFUSED[kind]
    target = make(tmp_path)
    before = snapshot(tmp_path)
    with pytest.raises(OutputFileError) as err:
        WRITERS[writer](target)
    msg = str(err.value)
    assert str(target) in msg and words in msg and "\n" not in msg
    assert err.value.path == target
    assert snapshot(tmp_path) == before  # no temporary file left, the target unchanged


@pytest.mark.skipif(not Path("/dev/null").exists(), reason="no /dev/null on this system")
@pytest.mark.parametrize("writer", WRITERS)
def test_a_device_is_refused(writer):
    with pytest.raises(OutputFileError, match="/dev/null: is a character device"):
        WRITERS[writer]("/dev/null")
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)  # still the device


@pytest.mark.parametrize("writer", WRITERS)
def test_a_missing_folder_is_named(tmp_path, writer):
    target = tmp_path / "no" / "such" / "out.json"
    with pytest.raises(OutputFileError) as err:
        WRITERS[writer](target)
    assert f"folder {tmp_path / 'no' / 'such'} does not exist" in str(err.value)
    assert not (tmp_path / "no").exists()


@pytest.mark.parametrize("writer", WRITERS)
def test_a_file_as_folder_is_named(tmp_path, writer):
    (tmp_path / "file").write_text("x")
    with pytest.raises(OutputFileError, match="is not a folder"):
        WRITERS[writer](tmp_path / "file" / "out.json")
    assert (tmp_path / "file").read_text() == "x"


@pytest.mark.skipif(os.geteuid() == 0, reason="running as root, which can write to any folder, "
                                              "so an unwritable folder cannot be made")
@pytest.mark.parametrize("writer", WRITERS)
def test_an_unwritable_folder_is_named(tmp_path, writer):
    folder = tmp_path / "ro"
    folder.mkdir()
    (folder / "out.json").write_text("old\n")
    folder.chmod(0o555)
    try:
        with pytest.raises(OutputFileError) as err:
            WRITERS[writer](folder / "out.json")
        assert f"folder {folder} is not writable" in str(err.value)
        assert (folder / "out.json").read_text() == "old\n"
        assert [p.name for p in folder.iterdir()] == ["out.json"]
    finally:
        folder.chmod(0o755)


@pytest.mark.parametrize("writer", [w for w in WRITERS if w != "check_output_path"])
@pytest.mark.parametrize("exists", [False, True])
def test_a_regular_file_or_a_new_one_is_written(tmp_path, writer, exists):
    target = tmp_path / "out.json"
    if exists:
        target.write_text("old\n")
    WRITERS[writer](target)
    assert target.read_bytes() != b"old\n" and target.stat().st_size > 0
    assert [p.name for p in tmp_path.iterdir()] == ["out.json"]  # no temporary file left
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(target.stat().st_mode) == 0o666 & ~umask


def test_check_output_path_accepts_and_writes_nothing(tmp_path):
    assert check_output_path(tmp_path / "new.json", "--out") == tmp_path / "new.json"
    (tmp_path / "old.json").write_text("old")
    assert check_output_path(str(tmp_path / "old.json")) == tmp_path / "old.json"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old.json"]
    assert (tmp_path / "old.json").read_text() == "old"


def test_the_flag_starts_the_message(tmp_path):
    with pytest.raises(OutputFileError, match=rf"^--plot {tmp_path}: is a folder"):
        check_output_path(tmp_path, "--plot")


def test_a_failed_write_leaves_the_target_and_no_temporary_file(tmp_path, monkeypatch):
    target = tmp_path / "out.json"
    target.write_text("old\n")

    def fail(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", fail)
    with pytest.raises(OutputFileError, match=r"out.json: cannot write \(No space left"):
        write_json_atomic(target, {"new": 1})
    assert target.read_text() == "old\n"
    assert [p.name for p in tmp_path.iterdir()] == ["out.json"]


def test_the_error_is_a_planning_error_a_value_error_and_an_os_error_not_a_scenario_error(
        tmp_path):
    with pytest.raises(OutputFileError) as err:
        check_output_path(tmp_path)
    e = err.value
    assert isinstance(e, PlanningError) and isinstance(e, ValueError)
    # callers that guard a write with `except OSError` keep working; the message is the str
    assert isinstance(e, OSError) and e.strerror == str(e)
    assert not isinstance(e, ScenarioError)


def test_a_written_scenario_reads_back(tmp_path):
    save_scenario(SCENARIO, tmp_path / "s.json")
    assert load_scenario(tmp_path / "s.json") == SCENARIO
    assert read_json(tmp_path / "s.json")["name"] == "out"


@pytest.mark.parametrize("bad", [None, 3, 4.5])
def test_a_path_that_is_not_a_name_is_refused(bad):
    with pytest.raises(OutputFileError, match="expected a file name"):
        check_output_path(bad, "--out")
