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
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from planner.errors import VerificationError
from planner.geodesy import wgs84_to_enu
from planner.verify import check_segments

from .errors import BridgeInputError, UploadError
from .files import MissionFile
from .mission import FenceOptions, MissionOptions, fence_items, to_mission_items
from .protocol import GLOBAL_FRAMES, RELATIVE_FRAMES, Cmd, MissionItem
from .session import Session, UploadReport

__all__ = ["Bundle", "PathRejected", "UploadSummary", "build_bundle", "mission_path_enu",
           "upload_parts", "verify_against"]

log = logging.getLogger(__name__)

_NAV_LAST = 95  # MAV_CMD_NAV_LAST: commands below it are NAV commands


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


class PathRejected(BridgeInputError):
    """A path that the independent verification rejects: never sent, never written."""


def verify_against(waypoints: Any, scenario: Any, *, what: str, against: str) -> float:
    """Check ``waypoints`` (ENU metres) against ``scenario``'s obstacles with its clearance and
    its altitude bounds (not its start and target: a plan may be checked against another
    scenario's obstacles). The closest approach measured (inf beyond clearance + 1 m).

    Raises PathRejected naming the segment, the obstacle and ``against``.
    """
    w = np.asarray(waypoints, dtype=float)
    lo = scenario.min_alt
    hi = math.inf if scenario.max_alt is None else scenario.max_alt
    z = w[:, 2]
    for k in range(len(w)):
        if not lo - 1e-6 <= z[k] <= hi + 1e-6:
            raise PathRejected(f"{what}: waypoint {k} at {z[k]:.2f} m is outside the altitude "
                               f"bounds [{lo:g}, {hi:g}] m of {against}; nothing was sent")
    if len(w) < 2:
        return math.inf
    try:
        report = check_segments(w, scenario.obstacles, scenario.clearance)
    except VerificationError as exc:
        raise PathRejected(f"{what}: {exc} (obstacles of {against}); nothing was sent"
                           ) from None
    return report.min_distance_m


def mission_path_enu(mf: MissionFile, origin: Any) -> np.ndarray:
    """The polyline a mission file flies, in the ENU frame of ``origin``: its NAV items with a
    position, in order (relative altitudes above the file's home, or above the origin's ground
    when it has none)."""
    home_up = 0.0 if mf.home is None else float(mf.home[2]) - float(origin.alt_m)
    rows = []
    for it in mf.mission:
        if it.frame not in GLOBAL_FRAMES or it.command >= _NAV_LAST or (it.x == 0 and it.y == 0):
            continue  # DO items, and NAV items without a place (RTL, "here")
        if it.command == Cmd.NAV_RETURN_TO_LAUNCH:
            continue
        up = it.z + home_up if it.frame in RELATIVE_FRAMES else it.z - float(origin.alt_m)
        rows.append([it.lat_deg, it.lon_deg, up])
    if not rows:
        return np.zeros((0, 3))
    return wgs84_to_enu(np.array(rows, dtype=float), origin)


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
