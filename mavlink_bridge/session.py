"""The thin driver between a link (any :class:`~mavlink_bridge.link.Transport`: the real
:class:`~mavlink_bridge.link.Link`, or the tests' in-memory one) and the transfer state
machines, and the verified upload built on it.

``Session.upload_verified`` is the operation users rely on: upload, then download the mission back
and compare it item by item (:mod:`mavlink_bridge.compare`). It ends verified or raises
:class:`~mavlink_bridge.errors.UploadError`, whose message says whether the vehicle's previous
mission may be damaged. A transfer that times out (a lossy link) is tried again, up to
``attempts`` times; a vehicle that rejects the mission is not asked twice.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TypeVar

from .command import CommandTransfer
from .compare import mission_differences
from .errors import TransferCancelled, TransferError, TransferTimeout, UploadError, VerifyMismatch
from .link import Received, Transport, Vehicle
from .protocol import (
    Flavour,
    MissionItem,
    MissionResult,
    MissionType,
    StatusText,
    Timesync,
    mission_type_name,
)
from .transfer import MissionTransfer, RttEstimator, Transfer, TransferConfig

__all__ = ["InterruptedUpload", "Session", "UploadReport", "damage_note"]

log = logging.getLogger(__name__)

_T = TypeVar("_T", bound=Transfer)


@dataclass(frozen=True, kw_only=True)
class UploadReport:
    """What a verified upload took."""

    mission_type: int
    count: int
    attempts: int
    retries: int
    elapsed_s: float
    final_ack_lost: bool = False


def damage_note(flavour: Flavour | str, *, stage: str) -> tuple[str, bool]:
    """The sentence on the vehicle's previous mission after a failure at ``stage``, and whether
    that mission may be damaged.

    ``stage``: "upload" (the upload failed), "uncertain" (every item went out, the ending is
    unclear and could not be checked), "verify-download" (the upload was accepted, the check
    failed), "verify" (the mission read back differs).
    """
    flavour = Flavour(flavour)
    if stage == "verify-download":
        return ("the vehicle accepted the new mission, but it could not be read back to check "
                "it: do not fly it unchecked"), True
    if stage == "verify":
        return ("the vehicle now holds a mission that differs from the one sent: do not fly it; "
                "upload again or clear it"), True
    if flavour.atomic_upload and stage == "upload":
        return ("the vehicle keeps its previous mission (PX4 replaces it only when an upload "
                "completes)"), False
    if flavour.atomic_upload:
        return ("the vehicle holds either its previous mission or the new one, unverified"), True
    return ("the vehicle's previous mission may be damaged (ArduPilot replaces it item by item "
            "during an upload): upload again or clear it"), True


class InterruptedUpload(KeyboardInterrupt):
    """Ctrl-C during a verified upload; the message says what the vehicle now holds."""


def _retriable(exc: TransferError) -> bool:
    if isinstance(exc, TransferTimeout):
        return True
    # ArduPilot cancels an upload itself after 8 s without items: a link problem, not a verdict.
    return isinstance(exc, TransferCancelled) and exc.result == MissionResult.OPERATION_CANCELLED


class Session:
    """Runs transfers against ``vehicle`` over ``link``; shares one RTT estimate among them.

    Parameters
    ----------
    link : an open :class:`~mavlink_bridge.link.Transport` (a companion's sysid already set to
        the vehicle's).
    vehicle : the autopilot, from :func:`~mavlink_bridge.link.wait_for_autopilot`.
    config : the transfers' timing (:class:`~mavlink_bridge.transfer.TransferConfig`).
    on_progress : called with (operation, mission_type, done, total).
    on_message : called with every message from the vehicle that arrives while a transfer or
        a command runs (a daemon keeps following the telemetry during an upload).
    """

    def __init__(self, link: Transport, vehicle: Vehicle, *, config: TransferConfig | None = None,
                 on_progress: Callable[[str, int, int, int], None] | None = None,
                 on_message: Callable[[Received], None] | None = None) -> None:
        self.link = link
        self.vehicle = vehicle
        self.config = config or TransferConfig()
        self.rtt = RttEstimator(self.config)
        self.clock = link.clock
        self.on_progress = on_progress
        self.on_message = on_message
        #: Retransmissions made by all transfers run so far.
        self.retries_total = 0
        self._probe_rounds = 0

    def _kw(self, operation: str, mission_type: int) -> dict:
        cb = None
        if self.on_progress is not None:
            op, cbf = operation, self.on_progress

            def cb(done: int, total: int) -> None:
                cbf(op, mission_type, done, total)
        return {"target_system": self.vehicle.system,
                "target_component": self.vehicle.component, "rtt": self.rtt,
                "config": self.config, "own_system": self.link.codec.system,
                "own_component": self.link.codec.component, "on_progress": cb}

    def _upload_kw(self, mission_type: int) -> dict:
        # Sending ahead only where the vehicle is known to drop items it did not ask for (see
        # UploadTransfer).
        return {**self._kw("upload", mission_type),
                "send_ahead": self.vehicle.drops_unrequested_items}

    def probe_rtt(self, *, probes: int = 5) -> int:
        """Measure the round trip with TIMESYNC before the first transfer.

        ArduPilot and PX4 answer a TIMESYNC with ``tc1`` 0 at once, echoing ``ts1``, so each
        answer times one probe exactly, even when others were lost: the measurement Karn's
        rule cannot make from transfers on a lossy link. Without one, the first timeouts are
        ``TransferConfig.timeout_s``. Returns the number of answers (0 if the vehicle does not
        do TIMESYNC).
        """
        link, clock = self.link, self.clock
        sent: dict[int, float] = {}
        base_ns = int(clock() * 1e9)
        for k in range(probes):
            ts1 = base_ns + k + 1
            sent[ts1] = clock()
            link.send(Timesync(tc1=0, ts1=ts1))
        answers = 0
        deadline = clock() + self.config.timeout_s
        while sent and clock() < deadline:
            for r in link.recv(max(0.0, deadline - clock())):
                m = r.msg
                if (r.src_system, r.src_component) != (self.vehicle.system,
                                                       self.vehicle.component):
                    continue
                if isinstance(m, Timesync) and m.tc1 != 0 and m.ts1 in sent:
                    self.rtt.sample(clock() - sent.pop(m.ts1), clean=True)
                    answers += 1
                    # the other answers follow within a few round trips, or are lost
                    deadline = min(deadline, clock() + 4 * self.rtt.min_s + 0.002)
        log.debug("TIMESYNC: %d of %d probes answered; shortest round trip %s s", answers,
                  probes, self.rtt.min_s)
        return answers

    def run(self, transfer: _T) -> _T:
        """Drive ``transfer`` (or a command) to its end; raise its error if it failed."""
        link, clock = self.link, self.clock
        if self.rtt.samples == 0 and self.config.adaptive and self._probe_rounds < 2:
            self._probe_rounds += 1
            self.probe_rtt()
        try:
            link.send_all(transfer.start(clock()))
            while not transfer.done:
                wait = min(transfer.deadline_s - clock(), 1.0)
                for r in link.recv(max(0.0, wait)):
                    if (r.src_system, r.src_component) != (self.vehicle.system,
                                                           self.vehicle.component):
                        continue
                    if isinstance(r.msg, StatusText):
                        log.info("vehicle: %s", r.msg.text)
                    if self.on_message is not None:
                        self.on_message(r)
                    link.send_all(transfer.receive(r.msg, now_s=clock()))
                    if transfer.done:
                        break
                link.send_all(transfer.poll(clock()))
                link.heartbeat_if_due()
        except KeyboardInterrupt:
            link.send_all(transfer.cancel(clock()))
            raise
        finally:
            self.retries_total += transfer.retries_total
        if transfer.error is not None:
            raise transfer.error
        return transfer

    # -- the four operations --------------------------------------------------------------

    def upload(self, items: Sequence[MissionItem], *, mission_type: int | None = None
               ) -> MissionTransfer:
        mt = items[0].mission_type if items and mission_type is None else (
            mission_type or MissionType.MISSION)
        return self.run(MissionTransfer.upload(items, mission_type=mt, **self._upload_kw(mt)))

    def download(self, *, mission_type: int = MissionType.MISSION,
                 attempts: int = 1) -> list[MissionItem]:
        """Download a mission type; a download that timed out starts again, up to
        ``attempts`` times (on ArduPilot, which answers any request at any time, from the
        item where it stopped)."""
        resume = None
        for attempt in range(1, attempts + 1):
            t = MissionTransfer.download(mission_type=mission_type, resume=resume,
                                         **self._kw("download", mission_type))
            try:
                return self.run(t).items
            except TransferError as exc:
                if attempt < attempts and _retriable(exc):
                    log.warning("%s; trying again (%d of %d)", exc, attempt + 1, attempts)
                    if self.vehicle.flavour.answers_any_request:
                        resume = t.partial or resume
                    continue
                raise
        raise AssertionError("unreachable")

    def clear(self, *, mission_type: int = MissionType.MISSION) -> None:
        self.run(MissionTransfer.clear(mission_type=mission_type,
                                       **self._kw("clear", mission_type)))

    def set_current(self, seq: int, *, count: int | None = None) -> None:
        """Make mission item ``seq`` current (ArduPilot takes 0, home, as the first real item)."""
        expect = 1 if (seq == 0 and self.vehicle.flavour.home_at_seq0) else seq
        self.run(MissionTransfer.set_current(seq, count=count, expect_seq=expect,
                                             **self._kw("set_current", 0)))

    def command(self, command: int, params: Sequence[float] = (), *, retries: int = 3,
                timeout_s: float | None = None) -> int | None:
        """Send a COMMAND_LONG to the vehicle; its MAV_RESULT, or None if it never answered."""
        t = CommandTransfer(command, params, target_system=self.vehicle.system,
                            target_component=self.vehicle.component,
                            timeout_s=timeout_s or max(self.rtt.timeout_s(), 0.2),
                            retries=retries, own_system=self.link.codec.system,
                            own_component=self.link.codec.component)
        self.run(t)
        return t.result

    # -- verified upload ------------------------------------------------------------------

    def upload_verified(self, items: Sequence[MissionItem], *, mission_type: int | None = None,
                        flavour: Flavour | str | None = None, attempts: int = 3
                        ) -> UploadReport:
        """Upload ``items``, download them back and compare; see the module docstring.

        Raises UploadError (its ``__cause__`` the transfer error or VerifyMismatch).
        """
        items = list(items)
        mt = items[0].mission_type if items and mission_type is None else int(
            mission_type or MissionType.MISSION)
        flavour = Flavour(flavour or self.vehicle.flavour)
        stage = ["upload"]
        try:
            return self._upload_verified(items, mt, flavour, attempts, stage)
        except InterruptedUpload:
            raise
        except KeyboardInterrupt as exc:
            note, _ = damage_note(flavour, stage=stage[0])
            raise InterruptedUpload(note) from exc

    def _upload_verified(self, items: list[MissionItem], mt: int, flavour: Flavour,
                         attempts: int, stage: list[str]) -> UploadReport:
        attempts = max(1, int(attempts))
        what = f"{mission_type_name(mt)} upload of {len(items)} items"
        start = self.clock()
        retries_before = self.retries_total
        earlier: list[str] = []
        # an attempt that sent every item may have completed on the vehicle unseen (PX4 then
        # holds the new mission although a later attempt failed)
        completed_maybe = False

        def failed(text: str, stage: str, cause: BaseException) -> UploadError:
            if stage == "upload" and completed_maybe:
                stage = "uncertain"
            note, damaged = damage_note(flavour, stage=stage)
            tried = f" (attempt {attempt} of {attempts}; {'; '.join(earlier)})" if earlier else ""
            err = UploadError(f"{text}{tried}; {note}", mission_may_be_damaged=damaged)
            err.__cause__ = cause
            return err

        for attempt in range(1, attempts + 1):
            stage[0] = "upload"
            last = attempt == attempts
            up = MissionTransfer.upload(items, mission_type=mt, **self._upload_kw(mt))
            end_error: TransferError | None = None
            try:
                self.run(up)
            except TransferError as exc:
                completed_maybe |= up.sent_every_item and isinstance(exc, TransferTimeout)
                if not up.final_ack_uncertain:
                    if not last and _retriable(exc):
                        log.warning("%s; uploading again (attempt %d of %d)", exc, attempt + 1,
                                    attempts)
                        earlier.append(f"attempt {attempt} failed at {exc.step}")
                        continue
                    raise failed(str(exc), "upload", exc) from exc
                # Every item went out but the ending is unclear: let the download decide.
                end_error = exc
                log.warning("%s; reading the mission back to see whether it arrived", exc)
            stage[0] = "verify-download"
            try:
                got = self.download(mission_type=mt, attempts=attempts)
            except TransferError as exc:
                raise failed(f"{what}: the verification download failed: {exc}",
                             "uncertain" if end_error else "verify-download", exc) from exc
            diffs = mission_differences(items, got, flavour=flavour)
            if not diffs:
                elapsed = self.clock() - start
                retries = self.retries_total - retries_before
                log.info("%s verified in %.3f s (%d attempt(s), %d retries)", what, elapsed,
                         attempt, retries)
                return UploadReport(mission_type=mt, count=len(items), attempts=attempt,
                                    retries=retries, elapsed_s=elapsed,
                                    final_ack_lost=end_error is not None)
            mismatch = VerifyMismatch(
                f"{what}: the mission read back differs in {len(diffs)} place(s): "
                + "; ".join(diffs[:3]), differences=tuple(diffs))
            if end_error is not None:
                # The vehicle ended the upload with an error and does not hold the mission, or
                # it accepted a mission too early and what it holds is not ours.
                accepted = end_error.result == MissionResult.ACCEPTED
                if not last:
                    log.warning("%s, and %s; uploading again", end_error, diffs[0])
                    earlier.append(f"attempt {attempt} failed at {end_error.step}")
                    continue
                raise failed(f"{end_error}, and the mission read back differs ({diffs[0]})",
                             "verify" if accepted else "upload", mismatch) from mismatch
            raise failed(str(mismatch), "verify", mismatch) from mismatch
        raise AssertionError("unreachable")
