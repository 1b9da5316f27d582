"""Compare a mission read back from a vehicle with the one sent, item by item.

What a faithful vehicle may change, and what is therefore not a difference:

- the home slot (ArduPilot, mission seq 0): the vehicle writes its own home there;
- ``current``: vehicle state, not mission content;
- the ``_INT`` frames come back as their plain numbers (6 as 3, 5 as 0, 11 as 10);
- commands without a position (RTL, DO_CHANGE_SPEED) keep no frame;
- ``z`` within ``z_tolerance_m`` (ArduPilot stores altitudes in whole centimetres);
- with ``flavour="ardupilot"`` (a :class:`~mavlink_bridge.protocol.Flavour`), the params
  ArduPilot does not store for a command (it keeps only NAV_WAYPOINT's hold time on Copter,
  for instance) come back as 0.

Everything else must be equal: count, order, command, autocontinue, mission_type, x and y to the
degE7 unit, and the params (float32; NaN equals NaN).

>>> from .protocol import MissionItem
>>> a = MissionItem(seq=0, frame=6, command=16, x=1, y=2, z=10.0)
>>> mission_differences([a], [a.replace(frame=3, z=10.004)], flavour="px4")
[]
>>> mission_differences([a], [a.replace(y=3)], flavour="px4")
['seq 0: y 2 != 3']
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from .protocol import LOCATION_COMMANDS, Cmd, Flavour, MissionItem, MissionType, int_frame

__all__ = ["ARDUPILOT_STORED_PARAMS", "mission_differences"]

#: Params (1-based) ArduPilot keeps per command (AP_Mission's storage); others come back 0.
ARDUPILOT_STORED_PARAMS: dict[int, frozenset[int]] = {
    Cmd.NAV_WAYPOINT: frozenset({1}),
    Cmd.NAV_TAKEOFF: frozenset({1}),
    Cmd.NAV_LAND: frozenset({1}),
    Cmd.NAV_RETURN_TO_LAUNCH: frozenset(),
    Cmd.DO_CHANGE_SPEED: frozenset({1, 2, 3}),
    Cmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION: frozenset({1}),
    Cmd.NAV_FENCE_POLYGON_VERTEX_EXCLUSION: frozenset({1}),
    Cmd.NAV_FENCE_CIRCLE_INCLUSION: frozenset({1}),
    Cmd.NAV_FENCE_CIRCLE_EXCLUSION: frozenset({1}),
    Cmd.NAV_FENCE_RETURN_POINT: frozenset(),
    Cmd.NAV_RALLY_POINT: frozenset(),
}


def _same_float(a: float, b: float, tol: float) -> bool:
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return abs(a - b) <= tol


def mission_differences(sent: Sequence[MissionItem], received: Sequence[MissionItem], *,
                        flavour: Flavour | str, z_tolerance_m: float = 0.0101,
                        limit: int = 20) -> list[str]:
    """Lines describing how ``received`` differs from ``sent``; empty when they agree.

    Parameters
    ----------
    sent, received : the items in seq order.
    flavour : ``Flavour.ARDUPILOT`` or ``PX4``, or its name (which vehicle rules apply, see the
        module docstring).
    z_tolerance_m : allowed altitude difference in metres.
    limit : stop after this many differences.
    """
    flavour = Flavour(flavour)
    trims_params = flavour is Flavour.ARDUPILOT  # it keeps ARDUPILOT_STORED_PARAMS only
    out: list[str] = []
    if len(sent) != len(received):
        out.append(f"count: sent {len(sent)} items, the vehicle has {len(received)}")
    for k, (a, b) in enumerate(zip(sent, received)):
        if len(out) >= limit:
            break
        if b.seq != k:
            out.append(f"item {k}: the vehicle numbered it seq {b.seq}")
            continue
        if a.mission_type != b.mission_type:
            out.append(f"seq {k}: mission_type {a.mission_type} != {b.mission_type}")
            continue
        if flavour.home_at_seq0 and k == 0 and a.mission_type == MissionType.MISSION:
            continue  # home slot
        if a.command != b.command:
            out.append(f"seq {k}: command {a.command} != {b.command}")
            continue
        diffs = []
        located = a.command in LOCATION_COMMANDS
        if located and int_frame(a.frame) != int_frame(b.frame):
            diffs.append(f"frame {a.frame} != {b.frame}")
        if a.autocontinue != b.autocontinue:
            diffs.append(f"autocontinue {a.autocontinue} != {b.autocontinue}")
        if a.x != b.x:
            diffs.append(f"x {a.x} != {b.x}")
        if a.y != b.y:
            diffs.append(f"y {a.y} != {b.y}")
        if not _same_float(a.z, b.z, z_tolerance_m if located else 0.0):
            diffs.append(f"z {a.z!r} != {b.z!r}")
        stored = (ARDUPILOT_STORED_PARAMS.get(a.command, frozenset({1, 2, 3, 4}))
                  if trims_params else frozenset({1, 2, 3, 4}))
        for n, (pa, pb) in enumerate(zip(a.params, b.params), start=1):
            if n in stored and not _same_float(pa, pb, 1e-6 * max(1.0, abs(pa))):
                diffs.append(f"param{n} {pa!r} != {pb!r}")
        if diffs:
            out.append(f"seq {k}: " + ", ".join(diffs))
    return out[:limit]
