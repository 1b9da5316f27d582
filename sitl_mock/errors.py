"""Errors raised by the mock autopilot.

::

    SitlMockError             anything the mock could not do; the CLI exits 2 with its message
     +-- ConfigError          a flag or constructor argument is invalid (home, wind, key, flavour)
     |    +-- LinkURLError    a --link URL is malformed or cannot be opened

Protocol faults of the remote side are never raised: the vehicle answers them on the link
(MISSION_ACK, COMMAND_ACK, STATUSTEXT) as an autopilot would.
"""

from __future__ import annotations

__all__ = ["ConfigError", "LinkURLError", "SitlMockError"]


class SitlMockError(Exception):
    """Base class of every error the mock raises."""


class ConfigError(SitlMockError, ValueError):
    """A flag or argument is invalid."""


class LinkURLError(ConfigError):
    """A link URL is malformed or its socket cannot be opened."""
