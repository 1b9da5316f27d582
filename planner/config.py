"""Planner configuration."""

from __future__ import annotations

import math
from dataclasses import dataclass

from .checks import one_of
from .errors import ScenarioError

__all__ = ["EXTENSION_RULES", "PAPER_ANGLES_DEG", "PLANNERS", "PlannerConfig"]

#: The rotation angles of the paper's example (section 4).
PAPER_ANGLES_DEG: tuple[float, ...] = (0.0, 10.0, 30.0, 45.0, 60.0, 120.0, 135.0, 150.0, 170.0)

PLANNERS = ("blovl2d", "blovl3d", "vg2d")

#: How Core reads the paper's "obstacles on the base line and their extensions":
#: "touching": obstacles that touch or overlap an obstacle of O_BL, transitively, belong to O_BL;
#: "none": only the obstacles the base line crosses.
EXTENSION_RULES = ("touching", "none")


@dataclass(frozen=True, kw_only=True)
class PlannerConfig:
    """Options of :func:`planner.plan`.

    Parameters
    ----------
    planner : one of ``PLANNERS``.
    angles_deg : rotation angles of the base plane about the base line (blovl3d).
    extension : rule for Core's "extension" obstacles, one of ``EXTENSION_RULES``.
    margin_m : extra inflation beyond the scenario's clearance, so that a path that runs along an
        inflated obstacle keeps a measurable slack over the clearance in verification.
    max_iterations : guard on the receding-horizon loops (outer steps of BLOVL and BLOVL3D).
    max_core_calls : guard on Core's recursion on u_1 within one step of BLOVL.
    """

    planner: str = "blovl3d"
    angles_deg: tuple[float, ...] = PAPER_ANGLES_DEG
    extension: str = "touching"
    margin_m: float = 0.01
    max_iterations: int = 200
    max_core_calls: int = 200

    def __post_init__(self) -> None:
        one_of(self.planner, PLANNERS, "planner", "planner")
        one_of(self.extension, EXTENSION_RULES, "extension", "rule")
        angles = tuple(float(a) for a in self.angles_deg)
        if not angles:
            raise ScenarioError("angles: at least one angle is needed")
        for a in angles:
            if not math.isfinite(a):
                raise ScenarioError(f"angles: must be finite, got {a!r}")
        object.__setattr__(self, "angles_deg", angles)
        if not (math.isfinite(self.margin_m) and self.margin_m >= 0):
            raise ScenarioError(f"margin_m: must be >= 0, got {self.margin_m!r}")
        if self.max_iterations < 1 or self.max_core_calls < 1:
            raise ScenarioError("max_iterations and max_core_calls must be >= 1")
