"""The ``blovl`` console script and ``python -m mavlink_bridge``.

A Ctrl-C at any moment ends blovl with one line and exit code 130, even in the second or so
while the heavy modules (numpy, shapely, matplotlib, the compiled kernels) load, before the
command line's own handling is in place.
"""

from __future__ import annotations

import os
import signal
import sys

__all__ = ["main"]

INTERRUPTED = 130


def main(argv: list[str] | None = None, *, exit_now: bool = True) -> int:
    """Run ``blovl``; its exit code. ``exit_now``: after an interrupt, end the process at once
    (the interpreter's own shutdown may see the interrupt again and die by SIGINT instead of
    exiting 130); tests that call this in-process pass False."""
    try:
        from .app import main as cli_main

        code = cli_main(argv)
    except KeyboardInterrupt as exc:
        text = str(exc)
        print(f"blovl: interrupted{': ' + text if text else ''}", file=sys.stderr)
        code = INTERRUPTED
    if code == INTERRUPTED and exit_now:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(INTERRUPTED)
    return code
