"""blovl's application: the ``blovl`` command line, MAVLink mission upload and download, and the
companion daemon that follows the vehicle and replans in flight.

It plans with :mod:`planner` (pure computation; its geodesy and GeoJSON are the project's one
convention) and is tested against :mod:`sitl_mock`, which only the parts that start a mock import
(``blovl sim``, ``blovl demo`` and the benchmarks). Only :mod:`mavlink_bridge.link` imports pymavlink. Every protocol and every
decision is a state machine with no socket and no clock (messages in, messages out, the time
passed in), driven by a thin loop over a :class:`~mavlink_bridge.link.Transport`.

Modules, bottom up:

- :mod:`~mavlink_bridge.errors`: the bridge's error tree, mapped to exit codes in
  :mod:`mavlink_bridge.cli`
- :mod:`~mavlink_bridge.protocol`: MAVLink's vocabulary as plain Python (enums, ``Flavour``, the
  mission item, the messages); :mod:`~mavlink_bridge.units`: degE7 and AMSL encodings
- :mod:`~mavlink_bridge.mission`: a plan as mission items, per flavour;
  :mod:`~mavlink_bridge.compare`: a mission read back against the one sent;
  :mod:`~mavlink_bridge.files`: ``.plan``, ``.waypoints``, GeoJSON and raw-item files
- :mod:`~mavlink_bridge.transfer` (mission upload, download, clear, set-current) and
  :mod:`~mavlink_bridge.command` (COMMAND_LONG): the protocol state machines, no socket
- :mod:`~mavlink_bridge.link`: the codec between pymavlink and :mod:`~mavlink_bridge.protocol`,
  the ``Transport`` protocol and the UDP/serial ``Link``; :mod:`~mavlink_bridge.session`: the
  driver of the state machines on a transport, and the verified upload
- :mod:`~mavlink_bridge.service`: what goes to the vehicle (mission, fence, rally) and its
  verified upload, shared by ``upload`` and ``fly``
- in flight: :mod:`~mavlink_bridge.telemetry` (the vehicle's state), :mod:`~mavlink_bridge.modes`
  (flight modes per flavour), :mod:`~mavlink_bridge.obstacle_file` (obstacles that change),
  :mod:`~mavlink_bridge.replan` (paths from where the vehicle is, and their checks),
  :mod:`~mavlink_bridge.flight_mission` (a path as the mission each autopilot needs in the air),
  :mod:`~mavlink_bridge.director` (the daemon's decisions), :mod:`~mavlink_bridge.fly` (its loop,
  console, log and state file)
- :mod:`~mavlink_bridge.plot`: pictures of a scenario, a plan and a flight
- :mod:`mavlink_bridge.bench`: every benchmark of ``blovl bench`` (the paper's Table 2, the
  Manhattan city, upload, replanning in flight)
- :mod:`mavlink_bridge.cli`: the ``blovl`` commands, one module each (``plan``, ``scenario``,
  ``mission`` for upload/download/export, ``fly``, ``sim``, ``demo``), their shared flags, and the
  console script's entry point
"""
