"""The obstacle file of ``blovl fly``: obstacles and a target that change during a flight.

Its format is a JSON object ``{"obstacles": [...], "target": [e, n, u]}``: obstacles in the
scenario format (ARCHITECTURE.md), extra to the scenario's, with ids of their own (they may
repeat the scenario's: they are kept apart as ``file:ID``); ``target`` optional, a new target in
the scenario's ENU metres. The file's content is the whole of what it adds: a missing file or
an empty list means no extra obstacles, an obstacle taken out of the file is taken out of
planning, and without ``target`` the scenario's target holds.

:class:`ObstacleFile` looks at the file (``poll(now_s)``, as often as the caller likes; it
reads only when the file's size, time or inode changed, at most every ``period_s``) and
returns new content when it changed and is valid. A file that is half-written, empty or
invalid is reported once (``errors``) and the last valid content stays in force.

>>> from planner import Scenario
>>> s = Scenario(start=[0, 0, 20], target=[100, 0, 20])
>>> e = parse_extras({"obstacles": [{"id": 1, "footprint": [[40, -5], [60, -5], [60, 5], [40, 5]],
...                   "top": 50}], "target": [90, 10, 30]}, s)
>>> [o.id for o in e.obstacles], e.target.tolist()
(['file:1'], [90.0, 10.0, 30.0])
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from planner import Obstacle, Scenario, ScenarioError
from planner.checks import finite_float
from planner.limits import MAX_FILE_BYTES

from .errors import BridgeInputError
from .replan import Extras

__all__ = ["MAX_BYTES", "ObstacleFile", "ObstacleFileError", "parse_extras"]

log = logging.getLogger(__name__)

#: Larger files are refused (the scenario format needs about 100 bytes per obstacle): the
#: planner's limit of any input file.
MAX_BYTES = MAX_FILE_BYTES


class ObstacleFileError(BridgeInputError):
    """The obstacle file's content is invalid; the message names the field."""


def parse_extras(data: Any, scenario: Scenario) -> Extras:
    """The :class:`Extras` of the file's parsed JSON ``data``; ObstacleFileError if invalid."""
    if not isinstance(data, dict):
        raise ObstacleFileError(f"expected a JSON object with \"obstacles\" and \"target\", "
                                f"got {type(data).__name__}")
    unknown = sorted(set(data) - {"obstacles", "target"})
    if unknown:
        raise ObstacleFileError(f"unknown field {unknown[0]!r}; the file holds \"obstacles\" "
                                f"and \"target\"")
    raw = data.get("obstacles", [])
    if not isinstance(raw, list):
        raise ObstacleFileError(f"obstacles: expected a list, got {type(raw).__name__}")
    taken = {o.id for o in scenario.obstacles}
    seen: set = set()
    obstacles = []
    for i, d in enumerate(raw):
        try:
            o = Obstacle.from_dict(d, i)
        except ScenarioError as exc:
            raise ObstacleFileError(f"obstacles[{i}]: {exc}") from None
        if o.id in seen:
            raise ObstacleFileError(f"obstacles[{i}]: duplicate id {o.id!r}")
        seen.add(o.id)
        new_id = f"file:{o.id}"
        while new_id in taken:
            new_id += "'"
        taken.add(new_id)
        obstacles.append(Obstacle(id=new_id, footprint=o.footprint, base=o.base, top=o.top))
    target = data.get("target")
    if target is not None:
        if not isinstance(target, list) or len(target) != 3:
            raise ObstacleFileError(f"target: expected [e, n, u] in metres, got {target!r}")
        try:
            t = np.array([finite_float(v, f"target[{k}]") for k, v in enumerate(target)])
        except ScenarioError as exc:
            raise ObstacleFileError(str(exc)) from None
        hi = math.inf if scenario.max_alt is None else scenario.max_alt
        if not scenario.min_alt <= t[2] <= hi:
            raise ObstacleFileError(f"target: altitude {t[2]:g} m is outside [min_alt, max_alt]"
                                    f" = [{scenario.min_alt:g}, {hi:g}]")
        target = t
    return Extras(obstacles=tuple(obstacles), target=target)


class ObstacleFile:
    """Watches one obstacle file (see the module docstring).

    ``on_error(text)`` is called once for each distinct invalid content.
    """

    def __init__(self, path: str | os.PathLike, scenario: Scenario, *, period_s: float = 0.01,
                 on_error: Callable[[str], None] | None = None) -> None:
        self.path = Path(path)
        self.scenario = scenario
        self.period_s = float(period_s)
        self.on_error = on_error
        self.extras = Extras()
        #: when the content in force was read (clock of ``poll``), and the file's mtime then
        self.changed_s: float | None = None
        self.mtime_s: float | None = None
        self._stat: tuple | None = None
        self._digest: str | None = None
        self._reported: set[str] = set()
        self._next_s = -math.inf

    def read_now(self) -> Extras:
        """Read the file at once; ObstacleFileError when it is invalid (for a start, where
        there is no earlier content to keep)."""
        content = self._read()
        if content is None:
            return self.extras
        digest, raw = content
        self.extras = parse_extras(_json(raw), self.scenario)
        self._digest = digest
        return self.extras

    def poll(self, now_s: float) -> Extras | None:
        """New valid content, or None (no change, or an invalid file: reported once)."""
        if now_s < self._next_s:
            return None
        self._next_s = now_s + self.period_s
        try:
            st = os.stat(self.path)
            key: tuple | None = (st.st_size, st.st_mtime_ns, st.st_ino)
        except FileNotFoundError:
            key = None
        except OSError as exc:
            self._report(f"cannot read it ({exc.strerror})")
            return None
        if key == self._stat:
            return None
        self._stat = key
        try:
            content = self._read()
        except ObstacleFileError as exc:
            self._report(str(exc))
            return None
        if content is None:  # being written (empty): wait for the rest
            return None
        digest, raw = content
        if digest == self._digest:
            return None
        try:
            extras = parse_extras(_json(raw), self.scenario)
        except ObstacleFileError as exc:
            self._report(str(exc), digest)
            return None
        self._digest = digest
        self.mtime_s = None if key is None else key[1] / 1e9
        self.changed_s = now_s
        if extras.same_as(self.extras):
            return None
        self.extras = extras
        return extras

    def _read(self) -> tuple[str, bytes] | None:
        """(digest, bytes) of the file, ("missing", b"{}") when there is none, None when it is
        empty (being written)."""
        try:
            with open(self.path, "rb") as f:
                raw = f.read(MAX_BYTES + 1)
        except FileNotFoundError:
            return "missing", b"{}"
        except OSError as exc:
            raise ObstacleFileError(f"cannot read it ({exc.strerror})") from None
        if len(raw) > MAX_BYTES:
            raise ObstacleFileError(f"larger than {MAX_BYTES // (1024 * 1024)} MB")
        if not raw.strip():
            return None
        return hashlib.sha256(raw).hexdigest(), raw

    def _report(self, text: str, key: str | None = None) -> None:
        key = key or text
        if key in self._reported:
            return
        self._reported.add(key)
        line = f"{self.path}: {text}; keeping the last valid content"
        log.warning("%s", line)
        if self.on_error is not None:
            self.on_error(line)


def _json(raw: bytes) -> Any:
    try:
        return json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise ObstacleFileError(f"not valid JSON ({exc}); half-written?") from None
