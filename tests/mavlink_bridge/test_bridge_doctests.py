"""The examples in the bridge's docstrings run."""

from __future__ import annotations

import doctest
import importlib

import pytest

MODULES = ["protocol", "units", "mission", "compare", "transfer", "link", "command", "modes",
           "telemetry", "replan", "flight_mission", "obstacle_file"]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    module = importlib.import_module(f"mavlink_bridge.{name}")
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0
