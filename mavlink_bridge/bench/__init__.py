"""Every benchmark of ``blovl bench`` (the suites of ``--suite``), in the application layer: they
start processes, read the machine and run the mock autopilot, which the pure planner never does.

- :mod:`~mavlink_bridge.bench.machine`: what the figures were measured on, and the reference loop
  (how fast this machine runs Python now)
- :mod:`~mavlink_bridge.bench.table2`: the paper's Table 2 protocol on random scenarios
- :mod:`~mavlink_bridge.bench.city`: a real city (the shared Manhattan data set), each planner
  in a child process so that its peak memory is its own; :mod:`~mavlink_bridge.bench.data`
  finds the data set
- :mod:`~mavlink_bridge.bench.upload`: a verified upload to the mock over loopback UDP, with loss
- :mod:`~mavlink_bridge.bench.replan`: replanning in flight, from the trigger to the verified
  re-upload, with the daemon flying the mock
"""
