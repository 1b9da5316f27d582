"""Shared fixtures: paths to the repository and to the shared data beside it; the planner's
compiled kernels are compiled (on a clean checkout) or loaded before the first test that may
plan, so that no test pays for it in the middle of a timed exchange with a running mock.

The mock's own tests (tests/sitl_mock: ``sitl_mock`` imports neither ``planner`` nor
``mavlink_bridge``, and they never plan) run first, and on a clean checkout the kernels compile
in a child process meanwhile (about 35 s, on the other core), which leaves the numba cache for
this process and the ones the tests start to load."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
MANHATTAN = REPO.parent / "shared" / "data" / "osm-manhattan-ues" / "scenario.json"
NEVER_PLAN = REPO / "tests" / "sitl_mock"

needs_manhattan = pytest.mark.skipif(
    not MANHATTAN.exists(),
    reason=f"the shared Manhattan data set is not at {MANHATTAN} (CI puts ../shared beside the "
           f"checkout)")

_COMPILING = pytest.StashKey[subprocess.Popen]()


def _never_plans(item: pytest.Item) -> bool:
    return NEVER_PLAN in Path(item.path).parents


@pytest.hookimpl(tryfirst=True)  # before --failed-first and the like reorder
def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    items.sort(key=lambda item: not _never_plans(item))  # stable: the rest keep their order


def pytest_collection_finish(session: pytest.Session) -> None:
    items = session.items
    if session.config.option.collectonly or not any(map(_never_plans, items)) \
            or all(map(_never_plans, items)):
        return  # nothing to overlap: the first test that may plan compiles, as it would
    from planner import _kernels

    backend = _kernels.load("auto")
    if backend.name == "compiled" and backend.cached:  # else nothing to keep for this process
        session.config.stash[_COMPILING] = subprocess.Popen(
            [sys.executable, "-c", "import planner; planner.warm_up()"], cwd=REPO,
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def pytest_sessionfinish(session: pytest.Session) -> None:
    child = session.config.stash.get(_COMPILING, None)
    if child is not None and child.poll() is None:  # the run ended before any test planned
        child.terminate()
        child.wait()


@pytest.fixture(scope="session")
def manhattan():
    import planner

    return planner.load_scenario(MANHATTAN)


@pytest.fixture(scope="session")
def _warm_kernels(request: pytest.FixtureRequest) -> None:
    import planner

    child = request.config.stash.get(_COMPILING, None)
    if child is not None:
        child.wait()  # whatever its outcome, warm_up compiles here what it did not leave
    planner.warm_up()


@pytest.fixture(autouse=True)
def compiled_kernels(request: pytest.FixtureRequest) -> None:
    if not _never_plans(request.node):
        request.getfixturevalue("_warm_kernels")
