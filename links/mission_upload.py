"""Deliver missions to many vehicles at once: upload, read back and compare, set the first item current,
switch to AUTO. Every vehicle has its own thread and its own result; one that fails (silent, refusing,
corrupting) fails alone and says why, while the others carry on.

Progress is observable while the upload runs: UploadMonitor.snapshot() returns each vehicle's step and
item counts, updated from the worker threads.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, replace
from enum import StrEnum
from typing import TypeVar

from links.connection import MavlinkConnection, MavlinkConnectionError
from links.mission_items import MissionItem
from links.mission_protocol import (
    AUTOPILOT_COMPONENT_ID,
    MissionClient,
    MissionProtocolError,
    ProtocolTiming,
    TransferStats,
    verify_read_back,
)

Result = TypeVar("Result")

log = logging.getLogger(__name__)


class UploadStep(StrEnum):
    """Where a vehicle's upload is, or the step it failed in. The values are what progress, results, the CLI's
    JSON and the REST API show."""

    WAITING = "waiting"
    UPLOAD = "upload"
    VERIFY = "verify"
    SET_CURRENT = "set current"
    AUTO = "set AUTO"
    DONE = "done"
    FAILED = "failed"


def first_mission_item(leading_home_item: bool) -> int:
    """The item a mission starts at. ArduPilot keeps its home in item 0: with a leading home item the mission
    proper begins at 1 (ArduPilot turns a request for 0 into 1 and confirms 1, so asking for 0 would never be
    confirmed, and starting at 0 would fly to the placeholder first)."""
    return 1 if leading_home_item else 0


@dataclass(frozen=True, slots=True)
class UploadOptions:
    timing: ProtocolTiming = ProtocolTiming()
    verify: bool = True
    # Make this item current and switch to AUTO after a verified upload (None: leave the vehicle alone).
    start_item: int | None = 0
    switch_to_auto: bool = True
    # Whole-transfer attempts for a vehicle that answered but whose transfer broke off (a bad link), and
    # attempts at the read-back, set-current and AUTO steps after a timeout (the vehicle has answered by then).
    # A vehicle that never answers fails after one attempt, within silent_vehicle_budget_s.
    attempts: int = 3
    component_id: int = AUTOPILOT_COMPONENT_ID
    # How long to wait for a HEARTBEAT to learn the vehicle's address and autopilot before starting.
    discovery_timeout_s: float = 1.5
    # Read-back verification. leading_home_item: item 0 is the home placeholder (EncodingOptions'
    # leading_home_item), which ArduPilot overwrites with its own home, so it is only checked to exist.
    leading_home_item: bool = False
    # The step in which the vehicle stores loiter radii (EncodingOptions' loiter_radius_step_m; ArduPlane:
    # 10 m above 255 m): a LOITER_TURNS radius read back rounded by less than a step is accepted, one the
    # encoder already rounded to the step must match exactly. None: every radius must match exactly.
    loiter_radius_step_m: float | None = None

    def __post_init__(self) -> None:
        if self.loiter_radius_step_m is not None and not self.loiter_radius_step_m > 0:
            raise ValueError(f"loiter_radius_step_m must be positive, got {self.loiter_radius_step_m}")
        if self.attempts < 1:
            raise ValueError(f"attempts must be at least 1 (one try, no retry), got {self.attempts}")

    @classmethod
    def starting(
        cls,
        start: bool,
        leading_home_item: bool = False,
        loiter_radius_step_m: float | None = None,
        timing: ProtocolTiming | None = None,
    ) -> UploadOptions:
        """Options that either start the mission (its first item current, then AUTO) or leave the vehicle
        alone after the verified upload (start False). timing None: the spec's (ProtocolTiming())."""
        return cls(
            timing=timing or ProtocolTiming(),
            start_item=first_mission_item(leading_home_item) if start else None,
            switch_to_auto=start,
            leading_home_item=leading_home_item,
            loiter_radius_step_m=loiter_radius_step_m,
        )

    @property
    def silent_vehicle_budget_s(self) -> float:
        """The longest a vehicle that never answers can take to fail."""
        return self.discovery_timeout_s + self.timing.silent_vehicle_budget_s


@dataclass(frozen=True, slots=True)
class VehicleProgress:
    system_id: int
    step: UploadStep
    items_done: int
    items_total: int
    attempt: int


@dataclass(frozen=True, slots=True)
class VehicleUploadResult:
    system_id: int
    ok: bool
    step: UploadStep  # DONE, or the step that failed
    reason: str  # "" when ok
    result_name: str | None  # the vehicle's MAV_MISSION_RESULT / MAV_RESULT name when it refused
    items: int
    attempts: int
    verified: bool
    acknowledged: bool
    started: bool  # first item current and AUTO, both acknowledged
    requests: int
    re_requests: int
    resends: int
    legacy_requests: int
    duration_s: float

    @classmethod
    def failed(cls, system_id: int, step: UploadStep, reason: str, items: int) -> VehicleUploadResult:
        """The result of a vehicle whose transfer failed before it exchanged anything (or whose worker
        itself failed): no transfer counts to report."""
        return cls(
            system_id=system_id,
            ok=False,
            step=step,
            reason=reason,
            result_name=None,
            items=items,
            attempts=0,
            verified=False,
            acknowledged=False,
            started=False,
            requests=0,
            re_requests=0,
            resends=0,
            legacy_requests=0,
            duration_s=0.0,
        )


class UploadMonitor:
    """Thread-safe progress board for a running upload."""

    def __init__(self, system_ids: Sequence[int], item_counts: Mapping[int, int]):
        self._lock = threading.Lock()
        self._progress = {
            sid: VehicleProgress(
                system_id=sid, step=UploadStep.WAITING, items_done=0, items_total=item_counts[sid], attempt=0
            )
            for sid in system_ids
        }

    def update(
        self,
        system_id: int,
        *,
        step: UploadStep | None = None,
        items_done: int | None = None,
        items_total: int | None = None,
        attempt: int | None = None,
    ) -> None:
        """Change what is given of the vehicle's progress (None: unchanged)."""
        with self._lock:
            current = self._progress[system_id]
            self._progress[system_id] = replace(
                current,
                step=current.step if step is None else step,
                items_done=current.items_done if items_done is None else items_done,
                items_total=current.items_total if items_total is None else items_total,
                attempt=current.attempt if attempt is None else attempt,
            )

    def snapshot(self) -> dict[int, VehicleProgress]:
        with self._lock:
            return dict(self._progress)


def upload_missions(
    connection: MavlinkConnection,
    missions: Mapping[int, Sequence[MissionItem]],
    options: UploadOptions = UploadOptions(),
    monitor: UploadMonitor | None = None,
) -> dict[int, VehicleUploadResult]:
    """Upload each vehicle's mission concurrently, each on its own thread, and return one result per vehicle.

    For every vehicle: wait for its HEARTBEAT (its address and autopilot component), upload the mission with
    the protocol's timeouts and retries, read it back and compare (`options.verify`), make the start item
    current and switch to AUTO (`options.start_item`, `options.switch_to_auto`). A vehicle that is silent,
    refuses or corrupts its mission fails alone, with the step and the reason; the others carry on.

    Parameters
    ----------
    connection : MavlinkConnection
        An open connection on which the vehicles are (or will be) heard.
    missions : Mapping[int, Sequence[MissionItem]]
        Each vehicle's mission items, by MAVLink system id.
    options : UploadOptions, optional
        Timing, retries, verification and starting; `UploadOptions.starting` builds the usual ones.
    monitor : UploadMonitor or None, optional
        Where progress is posted while the upload runs (`UploadMonitor.snapshot()` from any thread);
        None: an internal one.

    Returns
    -------
    dict[int, VehicleUploadResult]
        One result per system id of `missions`: `ok`, the step reached or failed (`UploadStep`), the reason,
        the vehicle's refusal if it refused (`result_name`), and the transfer's counts and duration.

    Raises
    ------
    RuntimeError
        Only if the worker threads cannot be started (e.g. at interpreter shutdown). Nothing is raised on a
        vehicle's account: whatever goes wrong with one (a refusal, silence, the connection closing, an
        unexpected exception in its worker) is that vehicle's failed result.

    Examples
    --------
    A vehicle that never answers fails alone, after the (here very short) silent-vehicle budget:

    >>> from links.connection import ConnectionSettings, MavlinkConnection
    >>> from links.mission_items import MissionItem
    >>> from links.mission_protocol import ProtocolTiming
    >>> options = UploadOptions(timing=ProtocolTiming(response_timeout_s=0.05, retries=0), discovery_timeout_s=0.0)
    >>> with MavlinkConnection(ConnectionSettings(("udpin:127.0.0.1:0",))) as connection:
    ...     results = upload_missions(connection, {7: [MissionItem(16)]}, options)
    >>> result = results[7]
    >>> result.ok, result.step, result.verified
    (False, <UploadStep.UPLOAD: 'upload'>, False)
    >>> result.reason
    'vehicle 7: upload: no answer to MISSION_COUNT after 0 retries (...)'
    """
    system_ids = sorted(missions)
    monitor = monitor or UploadMonitor(system_ids, {sid: len(missions[sid]) for sid in system_ids})
    if not system_ids:
        return {}
    with ThreadPoolExecutor(max_workers=len(system_ids), thread_name_prefix="mission-upload") as pool:
        futures = {
            sid: pool.submit(_deliver, connection, sid, tuple(missions[sid]), options, monitor) for sid in system_ids
        }
        return {sid: _settled(futures[sid], sid, len(missions[sid])) for sid in system_ids}


def _settled(future: Future[VehicleUploadResult], system_id: int, item_count: int) -> VehicleUploadResult:
    """The vehicle's result; should its worker itself have failed, a failed result saying why, so that one
    vehicle's fault never raises out of upload_missions."""
    try:
        return future.result()
    except Exception as error:
        log.exception("vehicle %d: upload worker failed", system_id)
        return VehicleUploadResult.failed(
            system_id, UploadStep.FAILED, f"vehicle {system_id}: {type(error).__name__}: {error}", item_count
        )


def _deliver(
    connection: MavlinkConnection,
    system_id: int,
    items: tuple[MissionItem, ...],
    options: UploadOptions,
    monitor: UploadMonitor,
) -> VehicleUploadResult:
    started_s = time.monotonic()
    stats: TransferStats | None = None
    verified = False
    attempt = 0
    step = UploadStep.UPLOAD
    try:
        endpoint = connection.wait_for_vehicles([system_id], options.discovery_timeout_s).get(system_id)
        component_id = endpoint.component_id if endpoint is not None else options.component_id
        client = MissionClient(
            connection,
            system_id,
            component_id,
            options.timing,
            on_item=lambda done, total: monitor.update(system_id, items_done=done, items_total=total),
        )

        def upload_attempt(number: int) -> None:
            nonlocal attempt
            attempt = number
            monitor.update(system_id, step=step, attempt=number, items_done=0, items_total=len(items))

        stats = _with_attempts(lambda: client.upload(items), options.attempts, _worth_another_attempt, upload_attempt)
        if options.verify:
            step = UploadStep.VERIFY
            partial: list[MissionItem] = []
            held = _with_attempts(
                lambda: client.download(partial=partial),
                options.attempts,
                # The vehicle has just answered the upload: any silence now is the link, so retry.
                lambda error: error.result_name is None,
                lambda _: monitor.update(system_id, step=step, items_done=0),
            )
            verify_read_back(
                system_id,
                items,
                held,
                stats.legacy_requests > 0,
                home_item=options.leading_home_item,
                loiter_radius_step_m=options.loiter_radius_step_m,
            )
            verified = True
        if options.start_item is not None:
            step = UploadStep.SET_CURRENT
            monitor.update(system_id, step=step)
            # Asked to start at 0 with a leading home item: that is the home slot, so the mission's first item.
            start_item = (
                first_mission_item(options.leading_home_item) if options.start_item == 0 else options.start_item
            )
            _with_attempts(lambda: client.set_current(start_item), options.attempts, _timed_out)
            if options.switch_to_auto:
                step = UploadStep.AUTO
                monitor.update(system_id, step=step)
                vehicle = connection.vehicles().get(system_id)
                if vehicle is None:
                    raise MissionProtocolError(system_id, UploadStep.AUTO, "no HEARTBEAT heard: autopilot type unknown")
                _with_attempts(
                    lambda: client.set_mode_auto(vehicle.vehicle_type, vehicle.autopilot), options.attempts, _timed_out
                )
    except MissionProtocolError as error:
        monitor.update(system_id, step=UploadStep.FAILED)
        if stats is None:  # the upload itself failed: report its resends, so a silent vehicle shows its retries
            stats = TransferStats(
                items=len(items),
                requests=0,
                re_requests=0,
                resends=error.resends,
                legacy_requests=0,
                acknowledged=False,
                duration_s=0.0,
            )
        return _result(
            system_id, False, step, str(error), error.result_name, items, attempt, verified, stats, False, started_s
        )
    except Exception as error:  # e.g. MavlinkConnectionError when the link closes: this vehicle fails alone
        if not isinstance(error, MavlinkConnectionError):
            log.exception("vehicle %d: %s failed unexpectedly", system_id, step)
        monitor.update(system_id, step=UploadStep.FAILED)
        return _result(
            system_id,
            False,
            step,
            f"vehicle {system_id}: {step}: {type(error).__name__}: {error}",
            None,
            items,
            attempt,
            verified,
            stats,
            False,
            started_s,
        )
    monitor.update(system_id, step=UploadStep.DONE)
    return _result(
        system_id,
        True,
        UploadStep.DONE,
        "",
        None,
        items,
        attempt,
        verified,
        stats,
        options.start_item is not None,
        started_s,
    )


def _with_attempts(
    exchange: Callable[[], Result],
    attempts: int,
    worth_another_attempt: Callable[[MissionProtocolError], bool],
    on_attempt: Callable[[int], None] = lambda _: None,
) -> Result:
    """Run one exchange with the vehicle, again while `worth_another_attempt` says a failure is the link's, up
    to `attempts` times (UploadOptions keeps it at 1 at least); the last failure, or a final one, is raised."""
    for attempt in range(1, attempts):
        on_attempt(attempt)
        try:
            return exchange()
        except MissionProtocolError as error:
            if not worth_another_attempt(error):
                raise
    on_attempt(attempts)
    return exchange()


def _timed_out(error: MissionProtocolError) -> bool:
    """A set-current or mode step is tried again after a timeout: the vehicle has just answered the whole
    transfer, so silence now is the link (at 25 % loss each way one exchange of six tries fails 0.7 % of the
    time), and both steps are idempotent. A refusal is final."""
    return error.timed_out


def _worth_another_attempt(error: MissionProtocolError) -> bool:
    """Retry a transfer that broke off on a vehicle that did answer (a bad link). A refusal is final, and a
    vehicle silent from the first message fails now, within the retry budget."""
    if error.result_name == "MAV_MISSION_OPERATION_CANCELLED":
        return True  # the vehicle gave up waiting for us: its own timeout on a lossy link
    return error.result_name is None and error.items_sent > 0


def _result(
    system_id: int,
    ok: bool,
    step: UploadStep,
    reason: str,
    result_name: str | None,
    items: Sequence[MissionItem],
    attempts: int,
    verified: bool,
    stats: TransferStats | None,
    started: bool,
    started_s: float,
) -> VehicleUploadResult:
    return VehicleUploadResult(
        system_id=system_id,
        ok=ok,
        step=step,
        reason=reason,
        result_name=result_name,
        items=len(items),
        attempts=attempts,
        verified=verified,
        acknowledged=stats.acknowledged if stats else False,
        started=started,
        requests=stats.requests if stats else 0,
        re_requests=stats.re_requests if stats else 0,
        resends=stats.resends if stats else 0,
        legacy_requests=stats.legacy_requests if stats else 0,
        duration_s=time.monotonic() - started_s,
    )
