"""What goes to the vehicle, and the verified upload of it: the one service ``blovl upload`` and
``blovl fly`` share.

- :func:`build_bundle`: a plan (with the scenario it was planned in) or a mission file becomes
  a :class:`~mavlink_bridge.files.MissionFile`: the mission items in the flavour's layout, the
  obstacles as fence exclusion polygons (leaving out those the path flies over or under: a
  fence polygon forbids the whole column), the rally points.
- :func:`upload_parts`: upload several mission types in order (a fence before the mission, or
  after it), each verified by downloading it back; it ends verified or raises
  :class:`~mavlink_bridge.errors.UploadError` saying which part failed, which parts are on the
  vehicle verified, and whether the vehicle's mission may be damaged.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from .errors import BridgeInputError, UploadError
from .files import MissionFile
from .mission import FenceOptions, MissionOptions, fence_items, to_mission_items
from .protocol import MissionItem
from .session import Session, UploadReport

__all__ = ["Bundle", "UploadSummary", "build_bundle", "upload_parts"]

log = logging.getLogger(__name__)


@dataclass(frozen=True, kw_only=True)
class Bundle:
    """A mission file to upload and the obstacles left out of its fence (with why)."""

    mission_file: MissionFile
    fence_skipped: tuple = ()


@dataclass(frozen=True, kw_only=True)
class UploadSummary:
    """What a verified upload of several parts took."""

    reports: tuple[tuple[str, UploadReport], ...]

    @property
    def elapsed_s(self) -> float:
        return sum(r.elapsed_s for _, r in self.reports)

    @property
    def retries(self) -> int:
        return sum(r.retries for _, r in self.reports)

    def describe(self) -> str:
        return ", ".join(f"{r.count} {name} items" for name, r in self.reports)


def build_bundle(*, plan: Any = None, scenario: Any = None, mission_file: MissionFile | None = None,
                 options: MissionOptions, fence: bool = False,
                 inclusion_margin_m: float | None = None, source: str = "input") -> Bundle:
    """The mission file for ``plan`` (planned in ``scenario``) or for ``mission_file``.

    ``fence``: add the obstacles as exclusion polygons (from ``scenario``, or the file's own
    fence). Raises BridgeInputError (MissionBuildError) for what cannot become a mission.
    """
    flavour = options.flavour
    if mission_file is not None:
        fence_part: tuple = ()
        if fence:
            if not mission_file.fence:
                raise BridgeInputError(f"{source}: --fence, but the file has no fence")
            fence_part = mission_file.fence
        return Bundle(mission_file=MissionFile(
            mission=mission_file.mission, fence=fence_part, rally=mission_file.rally,
            home=mission_file.home, flavour=flavour))
    origin = plan.origin or (scenario.origin if scenario is not None else None)
    skipped: tuple = ()
    fence_part = ()
    if fence:
        if scenario is None:
            raise BridgeInputError(f"{source}: --fence needs the obstacles: give a scenario or "
                                   "--obstacles SCENARIO")
        f = fence_items(scenario.obstacles, origin, path_enu=plan.waypoints,
                        options=FenceOptions(inclusion_margin_m=inclusion_margin_m))
        fence_part, skipped = f.items, f.skipped_ids
    items = to_mission_items(plan, origin=origin, options=options)
    home = (origin.lat_deg, origin.lon_deg, origin.alt_m)
    mf = MissionFile.from_items(items, flavour=flavour, fence=fence_part, home=home,
                                cruise_speed_m_s=options.speed_m_s or 5.0,
                                notes={"plan": plan, "scenario": scenario})
    return Bundle(mission_file=mf, fence_skipped=tuple(skipped))


def upload_parts(session: Session, parts: Sequence[tuple[str, Sequence[MissionItem]]], *,
                 flavour: str, attempts: int = 3) -> UploadSummary:
    """Upload ``parts`` ((name, items), in order), each verified; see the module docstring."""
    done: list[tuple[str, UploadReport]] = []
    for name, items in parts:
        try:
            report = session.upload_verified(list(items), flavour=flavour, attempts=attempts)
        except UploadError as exc:
            err = exc
            if done:
                ok = ", ".join(f"the {n} ({r.count} items)" for n, r in done)
                err = UploadError(f"{ok} uploaded and verified, but the {name} was not: {exc}",
                                  mission_may_be_damaged=exc.mission_may_be_damaged)
                err.__cause__ = exc
            #: the names of the parts that are on the vehicle verified
            err.verified_parts = tuple(n for n, _ in done)
            raise err from exc.__cause__
        done.append((name, report))
    return UploadSummary(reports=tuple(done))
