"""The examples in the planner's docstrings run."""

from __future__ import annotations

import doctest
import importlib

import pytest

MODULES = ["planner", "planner.api", "planner.frames", "planner.free", "planner.generate",
           "planner.geodesy", "planner.geojson", "planner.io", "planner.limits",
           "planner.progress", "planner.scenario", "planner.verify"]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0
