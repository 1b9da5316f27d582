"""Errors raised by the MAVLink bridge.

::

    BridgeError                   anything the bridge could not do; the CLI exits 1 with its message
     +-- BridgeInputError         bad input to the bridge; the CLI exits 2
     |    +-- MissionFileError    a mission file is malformed or of an unknown kind
     |    +-- MissionBuildError   a plan cannot become a mission (no origin, bad option, too long)
     |    +-- LinkURLError        a connection URL or signing key is malformed
     +-- LinkError                the link cannot be opened, or no autopilot answers on it
     +-- LocalProtocolError       our code drove a protocol state machine wrongly (a bug, not
     |                            the vehicle's fault), e.g. a transfer started twice
     +-- TransferError            a mission transfer failed; names operation, step and result code
     |    +-- TransferTimeout     the vehicle stopped answering, after the retries
     |    +-- TransferRejected    the vehicle answered with an error MISSION_ACK or COMMAND_ACK
     |    +-- TransferCancelled   the vehicle or we cancelled the transfer
     |    +-- RemoteProtocolError the vehicle broke the protocol (request beyond count, early ACK)
     +-- VerifyMismatch           the mission read back differs from the one sent
     +-- UploadError              an upload did not end verified; says whether the vehicle's
                                  previous mission may be damaged; its __cause__ is one of the above

Low-level errors (sockets, pymavlink) are turned into these at the boundary, ``raise ... from exc``.
"""

from __future__ import annotations

__all__ = [
    "REPORT_TO",
    "BridgeError",
    "BridgeInputError",
    "FlyConfigError",
    "LinkError",
    "LinkURLError",
    "LocalProtocolError",
    "MissionBuildError",
    "MissionFileError",
    "RemoteProtocolError",
    "TransferCancelled",
    "TransferError",
    "TransferRejected",
    "TransferTimeout",
    "UploadError",
    "VerifyMismatch",
]


#: Where a planner bug (a path that fails its own verification) is reported.
REPORT_TO = "the blovl maintainers (the project's issue tracker)"


class BridgeError(Exception):
    """Base class of every error the bridge raises."""


class BridgeInputError(BridgeError, ValueError):
    """The input (a file, a plan, an option, a URL) is invalid. The message names the value."""


class MissionFileError(BridgeInputError):
    """A mission file (.plan, .waypoints, GeoJSON) is malformed; names the file and the place."""


class MissionBuildError(BridgeInputError):
    """A plan cannot be turned into mission items (no origin, an option out of range, ...)."""


class FlyConfigError(BridgeInputError):
    """A setting of the companion daemon (``FlyConfig``) is not one it knows."""


class LinkURLError(BridgeInputError):
    """A connection URL, baud rate or signing key is malformed."""


class LinkError(BridgeError):
    """The connection cannot be opened, breaks, or no autopilot heartbeat arrives on it."""


class LocalProtocolError(BridgeError):
    """We, not the vehicle, broke the protocol: a state machine was driven out of order (a
    transfer started twice). The counterpart of :class:`RemoteProtocolError`."""


class TransferError(BridgeError):
    """A mission transfer failed.

    Attributes
    ----------
    operation : "upload", "download", "clear" or "set_current".
    mission_type : 0 mission, 1 fence, 2 rally, 255 all.
    step : where it stopped, e.g. ``"count"``, ``"item 6"``, ``"final ack"``, ``"list"``.
    result : the MAV_MISSION_RESULT / MAV_RESULT code the vehicle answered, or None.
    """

    def __init__(self, message: str, *, operation: str = "", mission_type: int = 0,
                 step: str = "", result: int | None = None) -> None:
        super().__init__(message)
        self.operation = operation
        self.mission_type = mission_type
        self.step = step
        self.result = result


class TransferTimeout(TransferError):
    """No answer within the timeout, after the allowed retries."""


class TransferRejected(TransferError):
    """The vehicle answered with an error code (``result``)."""


class TransferCancelled(TransferError):
    """The transfer was cancelled, by the vehicle (OPERATION_CANCELLED) or by us."""


class RemoteProtocolError(TransferError):
    """The vehicle broke the mission protocol."""


class VerifyMismatch(BridgeError):
    """The mission downloaded after an upload differs from the one sent.

    ``differences`` lists them, one line each ("seq 3: x 473977420 != 473977421").
    """

    def __init__(self, message: str, *, differences: tuple[str, ...] = ()) -> None:
        super().__init__(message)
        self.differences = tuple(differences)


class UploadError(BridgeError):
    """An upload did not end verified.

    ``mission_may_be_damaged`` is True when the vehicle may now hold something other than its
    previous mission: part of the new one (ArduPilot replaces its mission while the upload runs)
    or a mission that differs from the one sent (verification failed); False when it is known to
    keep its previous mission (nothing was sent, or PX4's atomic upload failed).
    """

    def __init__(self, message: str, *, mission_may_be_damaged: bool) -> None:
        super().__init__(message)
        self.mission_may_be_damaged = mission_may_be_damaged
