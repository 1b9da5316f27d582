"""The examples in the docstrings of sitl_mock run and say what they show."""

from __future__ import annotations

import doctest
import importlib

import pytest

WITH_EXAMPLES = ["autopilot", "faults", "flavour", "flight", "geo", "limits", "link", "mavlink",
                 "mission_server", "streams"]


@pytest.mark.parametrize("name", WITH_EXAMPLES)
def test_docstring_examples(name):
    module = importlib.import_module(f"sitl_mock.{name}")
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0
