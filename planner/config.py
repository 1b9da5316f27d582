"""Planner configuration."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from .checks import describe, finite_float, one_of
from .errors import ScenarioError
from .limits import MAX_CLEARANCE_M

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
    max_iterations : cap on the receding-horizon loops (outer steps of BLOVL and BLOVL3D).
        BLOVL (blovl2d, and in each plane of blovl3d) that reaches it without reaching the
        target raises :class:`planner.PlanningLimitError`; blovl3d at its own cap follows its
        best plane's path (free of obstacles) to the target and says so in ``stats["guard"]``.
    max_core_calls : cap on Core's recursion on u_1 within one step of BLOVL
        (:class:`planner.PlanningLimitError` when reached).
    max_time_s : cap on the planning time, seconds (None: none). The planners look at the clock
        in their loops and raise :class:`planner.PlanningLimitError` naming it once it has
        passed (0 stops at the first look).
    """

    planner: str = "blovl3d"
    angles_deg: tuple[float, ...] = PAPER_ANGLES_DEG
    extension: str = "touching"
    margin_m: float = 0.01
    max_iterations: int = 200
    max_core_calls: int = 200
    max_time_s: float | None = None

    def __post_init__(self) -> None:
        one_of(self.planner, PLANNERS, "planner", "planner")
        one_of(self.extension, EXTENSION_RULES, "extension", "rule")
        if isinstance(self.angles_deg, (str, bytes)) or not isinstance(self.angles_deg, Iterable):
            raise ScenarioError(f"angles: expected a sequence of degrees, got "
                                f"{describe(self.angles_deg)}")
        angles = tuple(finite_float(a, "angles") for a in self.angles_deg)
        if not angles:
            raise ScenarioError("angles: at least one angle is needed")
        object.__setattr__(self, "angles_deg", angles)
        margin = finite_float(self.margin_m, "margin_m")
        if not 0.0 <= margin <= MAX_CLEARANCE_M:
            raise ScenarioError(f"margin_m: must be within 0 to {MAX_CLEARANCE_M:g} m, got "
                                f"{margin:g}")
        object.__setattr__(self, "margin_m", margin)
        for name in ("max_iterations", "max_core_calls"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise ScenarioError(f"{name}: must be an integer >= 1, got {describe(v)}")
            object.__setattr__(self, name, int(v))
        if self.max_time_s is not None:
            t = finite_float(self.max_time_s, "max_time_s")
            if t < 0:
                raise ScenarioError(f"max_time_s: must be >= 0 s (or None), got {t:g}")
            object.__setattr__(self, "max_time_s", t)
