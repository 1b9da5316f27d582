"""Checks of input values, with messages that name the field and the value (one style for the
whole project: ``field: what is wrong, got VALUE``)."""

from __future__ import annotations

import math
from collections.abc import Collection
from typing import Any

import numpy as np

from .errors import ScenarioError

__all__ = ["finite_float", "is_number", "one_of"]


def is_number(x: Any) -> bool:
    """A real number (bools are not)."""
    return isinstance(x, (int, float, np.integer, np.floating)) and not isinstance(x, bool)


def finite_float(value: Any, what: str, error: type[Exception] = ScenarioError) -> float:
    """``value`` as a float, which must be a finite number."""
    if not is_number(value):
        raise error(f"{what}: expected a number, got {value!r}")
    f = float(value)
    if not math.isfinite(f):
        raise error(f"{what}: must be finite, got {f!r}")
    return f


def one_of(value: Any, choices: Collection[str], what: str, noun: str,
           error: type[Exception] = ScenarioError) -> Any:
    """``value``, which must be one of ``choices``."""
    if value not in choices:
        raise error(f"{what}: unknown {noun} {value!r}; choose from {', '.join(choices)}")
    return value
