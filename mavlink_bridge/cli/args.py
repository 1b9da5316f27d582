"""Argument types shared by the ``blovl`` subcommands (argparse names the flag in its message)."""

from __future__ import annotations

import argparse
import math
import os
from collections.abc import Callable, Sequence
from pathlib import Path


def number(kind: type, *, above: float | None = None, at_least: float | None = None,
           at_most: float | None = None) -> Callable[[str], float]:
    """A parser of one finite int or float, optionally bounded below (strictly or not) and
    above."""
    name = "an integer" if kind is int else "a number"

    def parse(text: str):
        try:
            v = kind(text)
        except (ValueError, OverflowError):
            raise argparse.ArgumentTypeError(f"expected {name}, got {text!r}") from None
        if not math.isfinite(v):
            raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
        if above is not None and not v > above:
            raise argparse.ArgumentTypeError(f"must be > {above:g}, got {text!r}")
        if at_least is not None and v < at_least:
            raise argparse.ArgumentTypeError(f"must be >= {at_least:g}, got {text!r}")
        if at_most is not None and v > at_most:
            raise argparse.ArgumentTypeError(f"must be <= {at_most:g}, got {text!r}")
        return v

    return parse


def number_list(kind: type, *, at_least: float | None = None
                ) -> Callable[[str], tuple]:
    """A parser of comma-separated numbers (at least one)."""
    one = number(kind, at_least=at_least)

    def parse(text: str) -> tuple:
        vals = tuple(one(x.strip()) for x in text.split(",") if x.strip())
        if not vals:
            raise argparse.ArgumentTypeError(f"expected comma-separated values, got {text!r}")
        return vals

    return parse


def _same_file(a: Path, b: Path) -> bool:
    try:
        if a.exists() and b.exists():
            return a.samefile(b)
    except OSError:
        pass
    return os.path.realpath(a) == os.path.realpath(b)


def check_outputs(outputs: Sequence[tuple[str, str | None]],
                  inputs: Sequence[str | None] = ()) -> None:
    """Refuse, before any work starts, outputs that cannot be written safely: what
    ``planner.io.check_output_path`` refuses (a symlink, a device, a FIFO, a folder; a missing
    or unwritable folder), an output that is one of the ``inputs``, and two outputs that are
    the same file. A flight log, appended to as it goes rather than replaced, is held to the
    same rules.

    Raises OutputFileError (exit 2) naming the flag and the path.
    """
    from planner.errors import OutputFileError
    from planner.io import check_output_path

    seen: list[tuple[str, Path]] = []
    for flag, path in outputs:
        if path is None:
            continue
        p = Path(path)
        check_output_path(p, flag)
        for source in inputs:
            if source is not None and _same_file(p, Path(source)):
                raise OutputFileError(f"{flag} {path}: that is the input {source}; refusing to "
                                      f"overwrite it")
        for other_flag, other in seen:
            if _same_file(p, other):
                raise OutputFileError(f"{flag} and {other_flag} are the same file {path}")
        seen.append((flag, p))


def kernels() -> str:
    """The planner's kernels backend this environment asks for (``BLOVL_NO_JIT=1``: the
    uncompiled ones), read here, at the command line, and passed to the planner."""
    import os

    from planner.config import kernel_backend_from_env

    return kernel_backend_from_env(os.environ)
