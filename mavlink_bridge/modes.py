"""Flight modes of the two autopilot families, as a companion sees and sets them.

HEARTBEAT.custom_mode names the mode: ArduCopter numbers its modes; PX4 packs main_mode into
bits 16-23 and sub_mode into bits 24-31 (MAVLINK.md). MAV_CMD_DO_SET_MODE sets one: param1
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, param2 the ArduCopter mode (PX4: main mode), param3 PX4's
sub mode.

>>> mode_name("ardupilot", 3), mode_name("px4", (4 << 16) | (4 << 24))
('AUTO', 'AUTO_MISSION')
>>> set_mode_params("px4", "AUTO_LOITER")[:3]
(1.0, 4.0, 3.0)
"""

from __future__ import annotations

from .errors import BridgeInputError

__all__ = ["GUIDED_MODE", "HOLD_MODES", "LAND_MODE", "MISSION_MODE", "mode_name", "set_mode_params"]

_ARDUCOPTER = {0: "STABILIZE", 1: "ACRO", 2: "ALT_HOLD", 3: "AUTO", 4: "GUIDED", 5: "LOITER",
               6: "RTL", 7: "CIRCLE", 9: "LAND", 11: "DRIFT", 13: "SPORT", 14: "FLIP",
               15: "AUTOTUNE", 16: "POSHOLD", 17: "BRAKE", 18: "THROW", 19: "AVOID_ADSB",
               20: "GUIDED_NOGPS", 21: "SMART_RTL", 22: "FLOWHOLD", 23: "FOLLOW", 24: "ZIGZAG",
               25: "SYSTEMID", 26: "AUTOROTATE", 27: "AUTO_RTL"}
_PX4_MAIN = {1: "MANUAL", 2: "ALTCTL", 3: "POSCTL", 5: "ACRO", 6: "OFFBOARD", 7: "STABILIZED",
             8: "RATTITUDE"}
_PX4_AUTO = {1: "AUTO_READY", 2: "AUTO_TAKEOFF", 3: "AUTO_LOITER", 4: "AUTO_MISSION",
             5: "AUTO_RTL", 6: "AUTO_LAND", 8: "AUTO_FOLLOW_TARGET", 9: "AUTO_PRECLAND"}
_MODE_FLAG_CUSTOM = 1  # MAV_MODE_FLAG_CUSTOM_MODE_ENABLED

#: The mode that flies the stored mission.
MISSION_MODE = {"ardupilot": "AUTO", "px4": "AUTO_MISSION"}
#: Modes that hold position, in the order tried (ArduPilot's BRAKE stops at once).
HOLD_MODES = {"ardupilot": ("BRAKE", "LOITER"), "px4": ("AUTO_LOITER",)}
#: The mode that lands where the vehicle is.
LAND_MODE = {"ardupilot": "LAND", "px4": "AUTO_LAND"}
#: The mode ArduPilot arms in before a mission (MAVLINK.md: GUIDED, arm, AUTO, MISSION_START).
GUIDED_MODE = {"ardupilot": "GUIDED", "px4": "OFFBOARD"}


def mode_name(flavour: str, custom_mode: int) -> str:
    """The name of the mode ``custom_mode`` of a HEARTBEAT (``MODE n`` when unknown)."""
    c = int(custom_mode)
    if flavour == "ardupilot":
        return _ARDUCOPTER.get(c, f"MODE {c}")
    main, sub = (c >> 16) & 0xFF, (c >> 24) & 0xFF
    if main == 4:
        return _PX4_AUTO.get(sub, f"AUTO {sub}")
    return _PX4_MAIN.get(main, f"MODE {main}")


def set_mode_params(flavour: str, name: str) -> tuple[float, ...]:
    """The seven params of MAV_CMD_DO_SET_MODE for mode ``name``."""
    if flavour == "ardupilot":
        for number, n in _ARDUCOPTER.items():
            if n == name:
                return (float(_MODE_FLAG_CUSTOM), float(number), 0.0, 0.0, 0.0, 0.0, 0.0)
    else:
        for sub, n in _PX4_AUTO.items():
            if n == name:
                return (float(_MODE_FLAG_CUSTOM), 4.0, float(sub), 0.0, 0.0, 0.0, 0.0)
        for main, n in _PX4_MAIN.items():
            if n == name:
                return (float(_MODE_FLAG_CUSTOM), float(main), 0.0, 0.0, 0.0, 0.0, 0.0)
    raise BridgeInputError(f"mode: {flavour} has no mode {name!r}")
