"""Planner configuration."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np

from ._kernels import BACKENDS
from .checks import describe, finite_float, one_of
from .errors import ConfigError
from .limits import MAX_CLEARANCE_M

__all__ = ["DEFAULT_PLANNER", "EXTENSION_RULES", "KERNEL_BACKENDS", "PAPER_ANGLES_DEG", "PLANNERS", "PlannerConfig",
           "kernel_backend_from_env"]

#: The rotation angles of the paper's example (section 4).
PAPER_ANGLES_DEG: tuple[float, ...] = (0.0, 10.0, 30.0, 45.0, 60.0, 120.0, 135.0, 150.0, 170.0)

PLANNERS = ("taut3d", "blovl2d", "blovl3d", "vg2d")

#: The planner of plan, upload, fly and demo unless asked for another: the exact paths of a few
#: planes and flight levels, pulled taut in 3D (planner.planners.plan_taut3d).
DEFAULT_PLANNER = "taut3d"

#: How Core reads the paper's "obstacles on the base line and their extensions":
#: "touching": obstacles that touch or overlap an obstacle of O_BL, transitively, belong to O_BL;
#: "none": only the obstacles the base line crosses.
EXTENSION_RULES = ("touching", "none")

#: What runs the 2D geometry (planner._kernels): "compiled" (numba), "python" (the same functions
#: uncompiled: no numba needed, much slower), "auto" (compiled where numba loads, else Python).
KERNEL_BACKENDS = BACKENDS

#: The environment variable that asks for the uncompiled kernels (read by the CLI only, through
#: kernel_backend_from_env).
NO_JIT_ENV = "BLOVL_NO_JIT"


def kernel_backend_from_env(environ: Mapping[str, str]) -> str:
    """The ``PlannerConfig.kernels`` an environment asks for: "python" where ``BLOVL_NO_JIT`` is
    set to anything but "" or "0", else "auto". The planner reads no environment itself: the
    command line calls this once, with ``os.environ``.

    >>> kernel_backend_from_env({"BLOVL_NO_JIT": "1"}), kernel_backend_from_env({})
    ('python', 'auto')
    """
    return "python" if environ.get(NO_JIT_ENV, "") not in ("", "0") else "auto"


@dataclass(frozen=True, kw_only=True)
class PlannerConfig:
    """Options of :func:`planner.plan`.

    Parameters
    ----------
    planner : one of ``PLANNERS`` (default ``DEFAULT_PLANNER``, taut3d).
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
    kernels : what runs the 2D geometry, one of ``KERNEL_BACKENDS``: "auto" (default: compiled
        by numba where it loads, else plain Python), "compiled" (a ConfigError at planning
        time where numba does not load) or "python". The backends run the same functions and
        give the same paths; only the time differs.
    """

    planner: str = DEFAULT_PLANNER
    angles_deg: tuple[float, ...] = PAPER_ANGLES_DEG
    extension: str = "touching"
    margin_m: float = 0.01
    max_iterations: int = 200
    max_core_calls: int = 200
    max_time_s: float | None = None
    kernels: str = "auto"

    def __post_init__(self) -> None:
        one_of(self.planner, PLANNERS, "planner", "planner", ConfigError)
        one_of(self.extension, EXTENSION_RULES, "extension", "rule", ConfigError)
        one_of(self.kernels, KERNEL_BACKENDS, "kernels", "backend", ConfigError)
        if isinstance(self.angles_deg, (str, bytes)) or not isinstance(self.angles_deg, Iterable):
            raise ConfigError(f"angles: expected a sequence of degrees, got "
                              f"{describe(self.angles_deg)}")
        angles = tuple(finite_float(a, "angles", ConfigError) for a in self.angles_deg)
        if not angles:
            raise ConfigError("angles: at least one angle is needed")
        object.__setattr__(self, "angles_deg", angles)
        margin = finite_float(self.margin_m, "margin_m", ConfigError)
        if not 0.0 <= margin <= MAX_CLEARANCE_M:
            raise ConfigError(f"margin_m: must be within 0 to {MAX_CLEARANCE_M:g} m, got "
                              f"{margin:g}")
        object.__setattr__(self, "margin_m", margin)
        for name in ("max_iterations", "max_core_calls"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise ConfigError(f"{name}: must be an integer >= 1, got {describe(v)}")
            object.__setattr__(self, name, int(v))
        if self.max_time_s is not None:
            t = finite_float(self.max_time_s, "max_time_s", ConfigError)
            if t < 0:
                raise ConfigError(f"max_time_s: must be >= 0 s (or None), got {t:g}")
            object.__setattr__(self, "max_time_s", t)
