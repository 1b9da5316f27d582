"""Telemetry stream rates: which message is due when, set by SET_MESSAGE_INTERVAL or
REQUEST_DATA_STREAM. Times are seconds of the link clock; no clock is read here.

>>> streams = Streams({})
>>> streams.set_interval(33, 0.5)
>>> streams.due(0.0), streams.due(0.2), streams.due(0.5)
([33], [], [33])
"""

from __future__ import annotations

from .mavlink import dialect as mav

__all__ = ["DATA_STREAM_GROUPS", "STREAMABLE", "Streams", "default_intervals"]

# Messages the vehicle can stream (and send once on MAV_CMD_REQUEST_MESSAGE).
STREAMABLE = (
    mav.MAVLINK_MSG_ID_SYS_STATUS,
    mav.MAVLINK_MSG_ID_GPS_RAW_INT,
    mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
    mav.MAVLINK_MSG_ID_ATTITUDE,
    mav.MAVLINK_MSG_ID_VFR_HUD,
    mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
    mav.MAVLINK_MSG_ID_MISSION_CURRENT,
    mav.MAVLINK_MSG_ID_HOME_POSITION,
)

# ArduPilot's grouping of REQUEST_DATA_STREAM ids (the streamable part of it).
DATA_STREAM_GROUPS = {
    mav.MAV_DATA_STREAM_EXTENDED_STATUS: (
        mav.MAVLINK_MSG_ID_SYS_STATUS, mav.MAVLINK_MSG_ID_GPS_RAW_INT,
        mav.MAVLINK_MSG_ID_MISSION_CURRENT),
    mav.MAV_DATA_STREAM_POSITION: (mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,),
    mav.MAV_DATA_STREAM_EXTRA1: (mav.MAVLINK_MSG_ID_ATTITUDE,),
    mav.MAV_DATA_STREAM_EXTRA2: (mav.MAVLINK_MSG_ID_VFR_HUD,),
    mav.MAV_DATA_STREAM_EXTRA3: (mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
                                 mav.MAVLINK_MSG_ID_HOME_POSITION),
}
DATA_STREAM_GROUPS[mav.MAV_DATA_STREAM_ALL] = tuple(
    msg_id for group in DATA_STREAM_GROUPS.values() for msg_id in group)

_PX4_DEFAULT_HZ = {
    mav.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
    mav.MAVLINK_MSG_ID_GPS_RAW_INT: 1.0,
    mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 5.0,
    mav.MAVLINK_MSG_ID_ATTITUDE: 5.0,
    mav.MAVLINK_MSG_ID_VFR_HUD: 4.0,
    mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 1.0,
    mav.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0,
    mav.MAVLINK_MSG_ID_HOME_POSITION: 0.5,
}


def default_intervals(streams_by_default: bool) -> dict[int, float]:
    """PX4 streams telemetry to a GCS at once; ArduPilot only once asked."""
    if not streams_by_default:
        return {}
    return {msg_id: 1.0 / hz for msg_id, hz in _PX4_DEFAULT_HZ.items()}


class Streams:
    """Per-message intervals and when each message is next due."""

    def __init__(self, defaults: dict[int, float]) -> None:
        self._defaults = dict(defaults)
        self._interval: dict[int, float] = dict(defaults)
        self._next: dict[int, float | None] = {msg_id: None for msg_id in defaults}

    def interval(self, msg_id: int) -> float | None:
        """Seconds between messages, or None when the stream is off."""
        return self._interval.get(msg_id)

    def set_interval(self, msg_id: int, interval_s: float | None) -> None:
        """Stream ``msg_id`` every ``interval_s`` seconds; None stops it."""
        if interval_s is None or interval_s <= 0:
            self._interval.pop(msg_id, None)
            self._next.pop(msg_id, None)
            return
        self._interval[msg_id] = float(interval_s)
        self._next[msg_id] = None  # due at once

    def reset(self, msg_id: int) -> None:
        """Back to the flavour's default rate (MAV_CMD_SET_MESSAGE_INTERVAL with 0)."""
        self.set_interval(msg_id, self._defaults.get(msg_id))

    def set_rate_hz(self, msg_id: int, rate_hz: float) -> None:
        self.set_interval(msg_id, 1.0 / rate_hz if rate_hz > 0 else None)

    def due(self, now_s: float) -> list[int]:
        """The messages to send now; each is then scheduled one interval later."""
        due = []
        for msg_id, interval in self._interval.items():
            nxt = self._next.get(msg_id)
            if nxt is None or now_s >= nxt:
                due.append(msg_id)
                # Keep the phase, but never fall behind by more than one interval.
                base = now_s if nxt is None or now_s - nxt > interval else nxt
                self._next[msg_id] = base + interval
        return due
