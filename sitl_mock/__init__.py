"""A mock MAVLink autopilot (a multicopter) that real ground stations and SDKs accept.

It speaks MAVLink 2 over UDP like ArduPilot or PX4 (``--flavour``): HEARTBEAT and telemetry,
commands, a mission server for mission, fence and rally, and a kinematic vehicle that flies
the mission in AUTO, with wind and link faults. It imports neither ``planner`` nor
``mavlink_bridge``.

Modules, bottom up:

- :mod:`sitl_mock.limits`: the bounds of every setting (flags and configs), in one place
- :mod:`sitl_mock.mavlink`: the only module that imports pymavlink (dialect, :class:`Codec`)
- :mod:`sitl_mock.flavour`: ArduPilot and PX4 conventions as data
- :mod:`sitl_mock.mission_server`: the mission protocol state machine (no socket, no clock)
- :mod:`sitl_mock.flight`, :mod:`sitl_mock.geo`, :mod:`sitl_mock.navigator`: the flight
- :mod:`sitl_mock.autopilot`: the vehicle (commands, modes, telemetry), no socket
- :mod:`sitl_mock.faults`, :mod:`sitl_mock.link`, :mod:`sitl_mock.runner`: UDP and its faults
- :mod:`sitl_mock.cli`: ``python -m sitl_mock`` and ``blovl sim``
"""

from .autopilot import Autopilot, TrackSample, VehicleConfig
from .errors import ConfigError, LinkURLError, SitlMockError
from .mission_server import MissionItem, MissionServer, ServerState

__all__ = ["Autopilot", "ConfigError", "LinkURLError", "MissionItem", "MissionServer",
           "ServerState", "SitlMockError", "TrackSample", "VehicleConfig"]
