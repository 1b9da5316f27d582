"""Tests of the MAVLink bridge and the ``blovl`` application."""
