"""Argument types shared by the ``blovl`` subcommands (argparse names the flag in its message)."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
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


def writable_file(path: str, what: str, error: type[Exception], *,
                  suffix: str | None = None) -> Path:
    """``path`` as an output file: its folder exists, it is not a folder, it ends with
    ``suffix`` if given; ``error`` names the flag and the path otherwise."""
    p = Path(path)
    if suffix is not None and p.suffix.lower() != suffix:
        raise error(f"{what} {path}: must end with {suffix}")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise error(f"{what} {path}: folder {parent} does not exist")
    if p.is_dir():
        raise error(f"{what} {path}: is a folder")
    return p
