"""A COMMAND_LONG and its COMMAND_ACK, as a state machine with no socket.

Driven like :class:`~mavlink_bridge.transfer.MissionTransfer` (``start``, ``receive``,
``poll``, ``done``, ``deadline_s``), so one :class:`~mavlink_bridge.session.Session` loop runs
both. The command is sent again (with the next ``confirmation`` number, as the MAVLink command
protocol asks) when no ACK arrives within the timeout, at most ``retries`` times.
MAV_RESULT_IN_PROGRESS keeps it waiting. Any other result ends it: the outcome is
``result`` (the MAV_RESULT), or None when the vehicle never answered; a refusal is not an
error here: what to do about it is the caller's decision (arming is refused for seconds after
boot, and asked again).

>>> from .protocol import CommandAck
>>> c = CommandTransfer(Cmd.COMPONENT_ARM_DISARM, (1, 0, 0, 0, 0, 0, 0), target_system=1,
...                     target_component=1)
>>> [type(m).__name__ for m in c.start(0.0)]
['CommandLong']
>>> c.receive(CommandAck(command=400, result=4), now_s=0.01), c.done, c.result
([], True, 4)
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from .protocol import Cmd, CommandAck, CommandLong, MavResult, Message

__all__ = ["CommandTransfer"]


class CommandTransfer:
    """One command to one component (see the module docstring)."""

    def __init__(self, command: int, params: Sequence[float] = (0.0,) * 7, *,
                 target_system: int, target_component: int, timeout_s: float = 0.5,
                 retries: int = 3, in_progress_timeout_s: float = 5.0,
                 own_system: int | None = None, own_component: int | None = None) -> None:
        p = tuple(float(v) for v in params)
        self.params = p + (0.0,) * (7 - len(p))
        self.command = int(command)
        self.target_system = int(target_system)
        self.target_component = int(target_component)
        self.timeout_s = float(timeout_s)
        self.retries = int(retries)
        self.in_progress_timeout_s = float(in_progress_timeout_s)
        self.own = (None if own_system is None or own_component is None
                    else (int(own_system), int(own_component)))
        self.result: int | None = None
        self.done = False
        self.error = None  # never set: a refusal or silence is an outcome, not an error
        self.deadline_s = math.inf
        self.retries_total = 0
        self._sent = 0

    @property
    def what(self) -> str:
        try:
            return f"MAV_CMD_{Cmd(self.command).name}"
        except ValueError:
            return f"command {self.command}"

    def _message(self) -> CommandLong:
        return CommandLong(target_system=self.target_system,
                           target_component=self.target_component, command=self.command,
                           confirmation=min(self._sent, 255), params=self.params)

    def start(self, now_s: float) -> list[Message]:
        self.deadline_s = now_s + self.timeout_s
        msg = self._message()
        self._sent += 1
        return [msg]

    def receive(self, msg: Message, *, now_s: float) -> list[Message]:
        if self.done or not isinstance(msg, CommandAck) or msg.command != self.command:
            return []
        if self.own is not None and (msg.target_system, msg.target_component) != (0, 0) \
                and (msg.target_system, msg.target_component) != self.own:
            return []  # the answer to someone else's command
        if msg.result == MavResult.IN_PROGRESS:
            self.deadline_s = now_s + self.in_progress_timeout_s
            return []
        self.result = int(msg.result)
        self.done = True
        self.deadline_s = math.inf
        return []

    def poll(self, now_s: float) -> list[Message]:
        if self.done or now_s < self.deadline_s:
            return []
        if self._sent > self.retries:
            self.done = True
            self.deadline_s = math.inf
            return []
        self.retries_total += 1
        return self.start(now_s)

    def cancel(self, now_s: float) -> list[Message]:
        self.done = True
        self.deadline_s = math.inf
        return []
