"""Shared fixtures of the end-to-end tests."""

from __future__ import annotations

import pytest

from tests.sitl_mock.procs import Gcs


@pytest.fixture
def gcs(monkeypatch):
    """A pymavlink ground station on a free UDP port of 127.0.0.1 (MAVLink 2)."""
    monkeypatch.setenv("MAVLINK20", "1")
    from pymavlink import mavutil

    g = Gcs(mavutil)
    yield g
    g.close()


@pytest.fixture
def gcs_each(monkeypatch):
    """One such ground station per flavour (for :func:`tests.e2e.flying.fly_each_flavour`),
    made here, in one thread: pymavlink sets its dialect globally when it opens a link."""
    monkeypatch.setenv("MAVLINK20", "1")
    from pymavlink import mavutil

    from tests.e2e.flying import FLAVOURS

    each = {f: Gcs(mavutil) for f in FLAVOURS}
    yield each
    for g in each.values():
        g.close()
