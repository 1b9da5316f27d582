"""The mock vehicle (``sitl_mock.autopilot.Autopilot``, the same one ``python -m sitl_mock``
runs) and any number of clients, joined in memory on a fake clock: :mod:`tests.memlink` with the
timing of the mock's main loop. See there for the faults, the blackouts and the fake clock.
"""

from __future__ import annotations

from sitl_mock.autopilot import Autopilot
from tests.memlink import Faults, SimLink, SimNet, vehicle_of

__all__ = ["Faults", "SimLink", "VehicleNet", "vehicle_of"]


class VehicleNet(SimNet):
    """One mock vehicle and its clients on a fake clock."""

    POLL_S = 0.02  # the mock's main loop turns this often (sitl_mock.runner)

    def __init__(self, autopilot: Autopilot, *, faults: Faults | None = None,
                 seed: int = 0) -> None:
        super().__init__(autopilot, faults=faults or Faults(delay_s=0.002, jitter_s=0.001),
                         seed=seed)
