"""Errors raised by the planner.

::

    PlanningError                 anything the planner refuses or cannot do
     +-- InputError               bad input: names the file or field, the value and the limit
     |    +-- ScenarioError       a scenario (file or model) is invalid or beyond planner.limits,
     |    |                       or a file cannot be read as JSON
     |    +-- ConfigError         a PlannerConfig option is invalid (planner, angles, caps, kernels)
     |    +-- PlanFileError       a plan (file or model) is invalid, or cannot be exported as asked
     |    +-- OutputFileError     an output path that cannot be written safely (a symlink, a
     |                            device, a FIFO, a socket, a folder, a missing or unwritable
     |                            folder); names the path and what it is. Nothing was written.
     +-- NoPathError              no collision-free path exists, or the planner could not find one
     |    +-- PlanningLimitError  a planner stopped at one of its caps (max_iterations,
     |                            max_core_calls, max_time_s); names the cap and its value
     +-- VerificationError        a path failed the independent check (a planner bug when it is
                                  the planner's own path); non-finite arithmetic is a failure too

Every InputError is also a ValueError. OutputFileError is also an OSError, so that code which
guards a write with ``except OSError`` keeps working (as ``io.UnsupportedOperation`` is both a
ValueError and an OSError); its ``str()`` is the one-line message.
"""

from __future__ import annotations

__all__ = ["ConfigError", "InputError", "NoPathError", "OutputFileError", "PlanFileError",
           "PlanningError", "PlanningLimitError", "ScenarioError", "VerificationError"]


class PlanningError(Exception):
    """Base class of every error the planner raises."""


class InputError(PlanningError, ValueError):
    """Bad input, of one of the kinds below. The message names where, the value and the limit."""


class ScenarioError(InputError):
    """The scenario is invalid. The message names the obstacle or field and the offending value."""


class ConfigError(InputError):
    """A planner option (:class:`planner.PlannerConfig`) is invalid; the message names it."""


class PlanFileError(InputError):
    """A plan (a plan file, its stats, or a path file) is invalid, or cannot be turned into what
    was asked (GeoJSON of a plan without an origin)."""


class OutputFileError(InputError, OSError):
    """An output file cannot be written safely; ``path`` is the file (or folder) at fault.

    The message names the path and what it is ("is a symbolic link", "folder ... does not
    exist"); ``errno`` is the operating system's error number where one caused it, else None.
    """

    def __init__(self, message: str, *, path: object = None, errno: int | None = None) -> None:
        super().__init__(message)
        self.path = path
        self.errno = errno
        self.strerror = message

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ""


class NoPathError(PlanningError):
    """No path was found. The message says why (target enclosed, start boxed in, ...)."""


class PlanningLimitError(NoPathError):
    """A planner stopped at a cap before it reached the target (no path was found in the time
    or the iterations allowed; one may exist).

    ``limit`` is the name of the :class:`planner.PlannerConfig` field (``"max_iterations"``,
    ``"max_core_calls"`` or ``"max_time_s"``), ``value`` its value, and ``remaining_m`` the
    straight distance left to the target where the planner stopped (None if unknown).
    """

    def __init__(self, message: str, *, limit: str = "", value: float | None = None,
                 remaining_m: float | None = None) -> None:
        super().__init__(message)
        self.limit = limit
        self.value = value
        self.remaining_m = remaining_m


class VerificationError(PlanningError):
    """A path failed verification against the obstacles or the altitude bounds."""
