"""Errors raised by the planner.

::

    PlanningError                 anything the planner refuses or cannot do
     +-- ScenarioError            the scenario (file or object) is invalid; names the field and value
     +-- NoPathError              no collision-free path exists, or the planner could not find one
     +-- VerificationError        a computed path failed the independent check (a planner bug)
"""

from __future__ import annotations


class PlanningError(Exception):
    """Base class of every error the planner raises."""


class ScenarioError(PlanningError, ValueError):
    """The scenario is invalid. The message names the obstacle or field and the offending value."""


class NoPathError(PlanningError):
    """No path was found. The message says why (target enclosed, start boxed in, ...)."""


class VerificationError(PlanningError):
    """A path failed verification against the obstacles or the altitude bounds."""
