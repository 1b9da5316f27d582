"""Reading and writing scenario and plan files: the only module of the planner that touches files.

Reading is total: :func:`read_json`, :func:`load_scenario` and :func:`load_plan` return a valid
value or raise :class:`planner.ScenarioError` with one line, whatever the file holds. A file is
at most ``planner.limits.MAX_FILE_BYTES`` (checked before it is read whole, so that a device or a
pipe that never ends is refused too) and nested at most ``planner.limits.MAX_JSON_DEPTH`` deep.

Writing is safe: :func:`write_bytes_atomic` writes a temporary file in the target's folder and
renames it over the target, so that a failed run never leaves a half-written file, and only when
the target is a regular file or does not exist yet. A symbolic link, a device (``/dev/null``), a
FIFO, a socket or a folder is refused with :class:`planner.OutputFileError`, as are a missing or
unwritable folder; nothing is written then. :func:`check_output_path` makes the same checks
without writing, for a command line to call before it starts any work.

>>> import tempfile, pathlib
>>> folder = pathlib.Path(tempfile.mkdtemp())
>>> write_json_atomic(folder / "x.json", {"a": 1})
>>> read_json(folder / "x.json")
{'a': 1}
>>> check_output_path(folder, "--out")
Traceback (most recent call last):
...
planner.errors.OutputFileError: --out ...: is a folder; only a regular file (or a new one) is written
>>> import shutil; shutil.rmtree(folder)
"""

from __future__ import annotations

import json
import os
import stat
import tempfile
from pathlib import Path
from typing import Any

from .checks import describe
from .errors import InputError, OutputFileError, PlanFileError, PlanningError, ScenarioError
from .geojson import scenario_from_geojson
from .limits import MAX_FILE_BYTES, MAX_JSON_DEPTH
from .result import Plan
from .scenario import Scenario

__all__ = [
    "check_output_path",
    "load_plan",
    "load_scenario",
    "read_json",
    "save_plan",
    "save_scenario",
    "write_bytes_atomic",
    "write_json_atomic",
]


def _json_depth_exceeds(value: Any, limit: int) -> bool:
    """Whether arrays and objects nest deeper than ``limit`` in ``value`` (no recursion)."""
    stack = [(value, 1)]
    while stack:
        v, depth = stack.pop()
        if isinstance(v, dict):
            children = v.values()
        elif isinstance(v, list):
            children = v
        else:
            continue
        if depth > limit:
            return True
        stack.extend((c, depth + 1) for c in children if isinstance(c, (dict, list)))
    return False


def read_json(path: str | os.PathLike) -> Any:
    """The parsed JSON of the file at ``path``; ScenarioError (one line) for anything else: a
    missing or unreadable file, one over ``MAX_FILE_BYTES``, not UTF-8, not JSON, nested deeper
    than ``MAX_JSON_DEPTH``, an integer too long to parse."""
    if not isinstance(path, (str, os.PathLike)):
        raise ScenarioError(f"expected a file name, got {type(path).__name__}")
    p = Path(path)
    try:
        with open(p, "rb") as fh:
            try:
                size = os.fstat(fh.fileno()).st_size
            except OSError:
                size = 0
            if size > MAX_FILE_BYTES:
                raise ScenarioError(f"{p}: the file is {size} bytes, more than the limit of "
                                    f"{MAX_FILE_BYTES} (planner.limits.MAX_FILE_BYTES)")
            # a device or a pipe has no size: read no more than the limit allows
            raw = fh.read(MAX_FILE_BYTES + 1)
    except FileNotFoundError:
        raise ScenarioError(f"{p}: no such file") from None
    except IsADirectoryError:
        raise ScenarioError(f"{p}: is a folder, not a file") from None
    except OSError as exc:
        raise ScenarioError(f"{p}: cannot read ({exc.strerror or exc})") from None
    except ValueError as exc:  # a NUL in the name
        raise ScenarioError(f"{describe(str(p))}: cannot read ({exc})") from None
    if len(raw) > MAX_FILE_BYTES:
        raise ScenarioError(f"{p}: the file is more than the limit of {MAX_FILE_BYTES} bytes "
                            f"(planner.limits.MAX_FILE_BYTES)")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{p}: not UTF-8 text (byte {exc.start})") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ScenarioError(
            f"{p}: not valid JSON ({exc.msg} at line {exc.lineno} column {exc.colno})") from None
    except RecursionError:
        data = None
        deep = True
    except ValueError as exc:  # an integer of more digits than Python converts
        raise ScenarioError(f"{p}: not valid JSON ({str(exc).splitlines()[0]})") from None
    else:
        deep = _json_depth_exceeds(data, MAX_JSON_DEPTH)
    if deep:
        raise ScenarioError(f"{p}: arrays and objects are nested deeper than the limit of "
                            f"{MAX_JSON_DEPTH} levels (planner.limits.MAX_JSON_DEPTH)")
    return data


def _load(path: str | os.PathLike, build: Any, error: type[InputError]) -> Any:
    """``build`` of the JSON at ``path``; every failure an ``error`` naming the file."""
    try:
        data = read_json(path)
    except ScenarioError as exc:
        raise error(str(exc)) from None
    try:
        return build(data)
    except InputError as exc:
        raise error(f"{Path(path)}: {exc}") from None
    except RecursionError:  # a value nested within the depth limit but not by the model
        raise error(f"{Path(path)}: nested too deeply to read") from None


def load_scenario(path: str | os.PathLike, **geojson_overrides: Any) -> Scenario:
    """Load a scenario JSON file (ARCHITECTURE.md) or a GeoJSON FeatureCollection."""
    def build(data: Any) -> Scenario:
        if isinstance(data, dict) and data.get("type") == "FeatureCollection":
            return scenario_from_geojson(data, **geojson_overrides)
        return Scenario.from_dict(data)

    return _load(path, build, ScenarioError)


def load_plan(path: str | os.PathLike) -> Plan:
    """Load a plan JSON file (as :func:`save_plan` writes it); PlanFileError for anything else."""
    return _load(path, Plan.from_dict, PlanFileError)


# -- output ----------------------------------------------------------------------------------

def _kind(mode: int) -> str | None:
    """What a file that is not a regular file is, in words (None for a regular file)."""
    if stat.S_ISREG(mode):
        return None
    for test, words in ((stat.S_ISLNK, "a symbolic link"), (stat.S_ISDIR, "a folder"),
                        (stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISSOCK, "a socket"),
                        (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device")):
        if test(mode):
            return words
    return "not a regular file"


def _path(path: Any, what: str) -> Path:
    if not isinstance(path, (str, os.PathLike)):
        raise OutputFileError(f"{what or 'output'}: expected a file name, got "
                              f"{type(path).__name__}")
    return Path(path)


def _check(p: Path, what: str) -> Path:
    """The checks of check_output_path; returns the folder the file goes in."""
    label = f"{what} {p}" if what else str(p)
    if not p.name or p.name in (".", ".."):
        raise OutputFileError(f"{label}: is a folder; only a regular file (or a new one) is "
                              f"written", path=p)
    try:
        st = os.lstat(p)
    except FileNotFoundError:
        st = None
    except NotADirectoryError:
        st = None  # a parent is a file: reported as such below
    except ValueError as exc:  # a NUL in the name
        raise OutputFileError(f"{describe(label)}: not a usable file name ({exc})",
                              path=p) from None
    except OSError as exc:
        raise OutputFileError(f"{label}: cannot look at it ({exc.strerror or exc})", path=p,
                              errno=exc.errno) from None
    if st is not None:
        kind = _kind(st.st_mode)
        if kind is not None:
            raise OutputFileError(f"{label}: is {kind}; only a regular file (or a new one) is "
                                  f"written", path=p)
        if not os.access(p, os.W_OK):
            raise OutputFileError(f"{label}: the file is not writable", path=p)
    folder = p.parent
    try:
        fst = os.stat(folder)
    except FileNotFoundError:
        raise OutputFileError(f"{label}: folder {folder} does not exist", path=folder) from None
    except OSError as exc:
        raise OutputFileError(f"{label}: folder {folder} cannot be used ({exc.strerror or exc})",
                              path=folder, errno=exc.errno) from None
    if not stat.S_ISDIR(fst.st_mode):
        raise OutputFileError(f"{label}: {folder} is not a folder", path=folder)
    if not os.access(folder, os.W_OK | os.X_OK):
        raise OutputFileError(f"{label}: folder {folder} is not writable", path=folder)
    return folder


def check_output_path(path: str | os.PathLike, what: str = "") -> Path:
    """Check, without writing, that :func:`write_bytes_atomic` may write ``path``.

    ``path`` must be a regular file or not exist, in an existing writable folder; ``what`` (a
    flag such as ``"--out"``) starts the message. Returns ``path`` as a Path; raises
    :class:`planner.OutputFileError` naming the path and what it is otherwise.
    """
    p = _path(path, what)
    _check(p, what)
    return p


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (a temporary file in its folder, then a rename).

    Refuses, with :class:`planner.OutputFileError` and without writing anything, what
    :func:`check_output_path` refuses; any other failure of the write (a full disk) is an
    OutputFileError too, and leaves the target as it was.
    """
    p = _path(path, "")
    folder = _check(p, "")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=str(folder))
    except OSError as exc:
        raise OutputFileError(f"{p}: cannot create a file in folder {folder} "
                              f"({exc.strerror or exc})", path=folder, errno=exc.errno) from None
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        # mkstemp makes the file private; give it the mode an ordinary open() would
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        # looked at again just before: the rename replaces the name, never writes through a
        # link or into a device, so a change in between cannot redirect the data
        _check(p, "")
        os.replace(tmp, p)
    except BaseException as exc:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        if isinstance(exc, OSError) and not isinstance(exc, PlanningError):
            raise OutputFileError(f"{p}: cannot write ({exc.strerror or exc})", path=p,
                                  errno=exc.errno) from None
        raise


def write_json_atomic(path: str | os.PathLike, obj: Any) -> None:
    """Write ``obj`` as indented JSON, atomically (:func:`write_bytes_atomic`)."""
    write_bytes_atomic(path, (json.dumps(obj, indent=1) + "\n").encode("utf-8"))


def save_scenario(scenario: Scenario, path: str | os.PathLike) -> None:
    """Write ``scenario`` as JSON (ARCHITECTURE.md), atomically."""
    write_json_atomic(path, scenario.to_dict())


def save_plan(plan: Plan, path: str | os.PathLike) -> None:
    """Write ``plan`` as JSON, atomically."""
    write_json_atomic(path, plan.to_dict())
