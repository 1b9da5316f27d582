"""The ``blovl`` commands, one module each, and what they share.

- :mod:`~mavlink_bridge.cli.entry`: the console script (``blovl``, ``python -m mavlink_bridge``):
  a Ctrl-C at any moment, even while the modules below load, is one line and exit 130
- :mod:`~mavlink_bridge.cli.app`: the parser, and errors turned into one line and an exit code
- :mod:`~mavlink_bridge.cli.args` (numbers, outputs checked before any work) and
  :mod:`~mavlink_bridge.cli.link` (the connection flags): shared by the commands
- the commands: :mod:`~mavlink_bridge.cli.plan` (``plan``, ``bench``),
  :mod:`~mavlink_bridge.cli.scenario` (``scenario``), :mod:`~mavlink_bridge.cli.mission`
  (``upload``, ``download``, ``export``, ``clear``), :mod:`~mavlink_bridge.cli.fly` (``fly``),
  :mod:`~mavlink_bridge.cli.sim` (``sim``), :mod:`~mavlink_bridge.cli.demo` (``demo``)

``main`` and ``build_parser`` are :mod:`~mavlink_bridge.cli.app`'s, loaded when first asked for,
so that importing the entry point stays light.
"""

from __future__ import annotations

from typing import Any

__all__ = ["build_parser", "main"]


def __getattr__(name: str) -> Any:
    if name in __all__:
        from . import app

        return getattr(app, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
