"""Checks of input values, with messages that name the field and the value (one style for the
whole project: ``field: what is wrong, got VALUE``).

Values are shown with :func:`describe`, which never raises and never gives more than one short
line, whatever the value (a deeply nested list, a 5000-digit integer, a string with newlines).
"""

from __future__ import annotations

import math
import reprlib
from collections.abc import Collection, Mapping
from typing import Any

import numpy as np

from .errors import ScenarioError

__all__ = ["describe", "expect_list", "expect_object", "finite_float", "is_number", "one_of"]

_REPR = reprlib.Repr()
_REPR.maxlevel = 3
_REPR.maxlist = _REPR.maxtuple = _REPR.maxset = _REPR.maxfrozenset = _REPR.maxdeque = 6
_REPR.maxdict = 4
_REPR.maxarray = 6
_REPR.maxstring = 60
_REPR.maxlong = 40
_REPR.maxother = 60

# Integers beyond this many bits are described by their size: str() of a very large int is slow
# (and refused past sys.get_int_max_str_digits()).
_BIG_INT_BITS = 256


def _digits(n: int) -> int:
    return int(abs(n).bit_length() * math.log10(2)) + 1


def describe(value: Any) -> str:
    """A short one-line representation of ``value`` for an error message."""
    if isinstance(value, int) and not isinstance(value, bool) and \
            value.bit_length() > _BIG_INT_BITS:
        return f"an integer of about {_digits(value)} digits"
    try:
        text = _REPR.repr(value)
    except Exception:  # noqa: BLE001 (a __repr__ that fails, a huge int in a list: name the type)
        text = f"a {type(value).__name__}"
    if len(text) > 120:
        text = text[:117] + "..."
    return text.replace("\n", "\\n").replace("\r", "\\r")


def is_number(x: Any) -> bool:
    """A real number (bools are not)."""
    return isinstance(x, (int, float, np.integer, np.floating)) and not isinstance(x, (bool, np.bool_))


def finite_float(value: Any, what: str, error: type[Exception] = ScenarioError) -> float:
    """``value`` as a float, which must be a finite number (an integer too large for a float,
    such as a 400-digit one, is refused like inf)."""
    if not is_number(value):
        raise error(f"{what}: expected a number, got {describe(value)}")
    try:
        f = float(value)
    except OverflowError:
        raise error(f"{what}: must be finite, got {describe(value)}, too large for a float"
                    ) from None
    if not math.isfinite(f):
        raise error(f"{what}: must be finite, got {f!r}")
    return f


def one_of(value: Any, choices: Collection[str], what: str, noun: str,
           error: type[Exception] = ScenarioError) -> Any:
    """``value``, which must be one of ``choices``."""
    try:
        ok = value in choices
    except TypeError:  # an unhashable value against a set
        ok = False
    if not ok:
        raise error(f"{what}: unknown {noun} {describe(value)}; choose from {', '.join(choices)}")
    return value


def expect_object(value: Any, where: str, error: type[Exception] = ScenarioError) -> Mapping:
    """``value``, which must be a JSON object (a mapping)."""
    if not isinstance(value, Mapping):
        raise error(f"{where}: expected a JSON object, got {type(value).__name__}")
    return value


def expect_list(value: Any, where: str, error: type[Exception] = ScenarioError) -> list:
    """``value``, which must be a JSON array (a list)."""
    if not isinstance(value, list):
        raise error(f"{where}: expected a list, got {type(value).__name__}")
    return value
