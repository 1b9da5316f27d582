"""The ``kernels`` fixture: each test that takes it runs on both backends of the planner's
geometry (:func:`planner._kernels.load`), the compiled one skipped where numba does not load."""

from __future__ import annotations

import pytest

from planner import _kernels
from tests.planner.oracles import BACKENDS


@pytest.fixture(scope="session", params=BACKENDS)
def kernels(request) -> _kernels.Kernels:
    return _kernels.load(request.param)
