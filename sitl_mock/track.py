"""The --track file: one JSON object per line for every physics step flown.

Each line holds ``t_s`` (vehicle seconds), ``lat``, ``lon`` (degrees), ``alt_m`` (AMSL),
``rel_alt_m`` (above home), ``east_m``, ``north_m`` (metres from the simulation origin, the
``--home`` given at start, on its tangent plane; ``up`` is ``alt_m`` minus the origin's
altitude), ``mode``, ``armed``, ``landed`` and ``seq`` (the current mission item). Between two
consecutive lines the vehicle moved on a straight segment, so checking those segments checks
everything it flew.
"""

from __future__ import annotations

import json
from typing import TextIO

from .autopilot import TrackSample

__all__ = ["TrackWriter", "read_track"]


class TrackWriter:
    """Writes samples to an open text file (the CLI opens and closes it)."""

    def __init__(self, stream: TextIO, origin_alt_m: float) -> None:
        self._stream = stream
        self._origin_alt_m = origin_alt_m
        self.lines = 0

    def __call__(self, s: TrackSample) -> None:
        record = {
            "t_s": s.t_s, "lat": round(s.latitude_deg, 9), "lon": round(s.longitude_deg, 9),
            "alt_m": round(s.altitude_m, 4), "rel_alt_m": round(s.relative_altitude_m, 4),
            "east_m": round(s.east_m, 4), "north_m": round(s.north_m, 4),
            "up_m": round(s.altitude_m - self._origin_alt_m, 4), "mode": s.mode,
            "armed": s.armed, "landed": s.landed, "seq": s.seq,
        }
        self._stream.write(json.dumps(record, separators=(",", ":")) + "\n")
        self.lines += 1
        if self.lines % 50 == 0:
            self._stream.flush()

    def flush(self) -> None:
        self._stream.flush()


def read_track(path: str) -> list[dict]:
    """The records of a track file (a partly written last line is left out)."""
    records = []
    with open(path, encoding="utf-8") as f:
        for line in f:
            try:
                records.append(json.loads(line))
            except json.JSONDecodeError:
                break
    return records
