"""Shared fixtures: paths to the repository and to the shared data beside it; the planner's
compiled kernels are compiled (on a clean checkout) or loaded before the first test, so that no
test pays for it in the middle of a timed exchange with a running mock."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
MANHATTAN = REPO.parent / "shared" / "data" / "osm-manhattan-ues" / "scenario.json"

needs_manhattan = pytest.mark.skipif(
    not MANHATTAN.exists(),
    reason=f"the shared Manhattan data set is not at {MANHATTAN} (CI puts ../shared beside the "
           f"checkout)")


@pytest.fixture(scope="session")
def manhattan():
    import planner

    return planner.load_scenario(MANHATTAN)


@pytest.fixture(scope="session", autouse=True)
def compiled_kernels():
    import planner

    planner.warm_up()
