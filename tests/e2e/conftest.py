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
