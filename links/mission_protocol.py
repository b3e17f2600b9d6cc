"""The ground side of the MAVLink mission protocol, for one vehicle: upload, download, clear, set current,
and the mode switch to AUTO.

Timing follows the spec (and QGroundControl): 1500 ms for the answer to MISSION_COUNT,
MISSION_REQUEST_LIST, MISSION_CLEAR_ALL and commands, 250 ms per item, 5 retries per step (all in
ProtocolTiming). A retry resends our last message; any progress resets the retry count. The 250 ms
item timeout is the receiver's: ours when downloading. When uploading, the vehicle is the receiver
and re-requests on its own timer, so between items we wait the 1500 ms sender timeout before
resending the last item.

Every wait has a deadline on the monotonic clock, and only the awaited reply moves it: each exchange
listens for its own reply types only, and a message that is not the reply (MISSION_CURRENT, which vehicles
send every second, a late ACK, a request out of range) leaves the deadline where it was. So a vehicle that
talks but ignores us (e.g. it requires signing and we do not sign) fails after the retries, like a
silent one: 6 x 1.5 s = 9 s by default. The error then says when signing may be the cause
(MavlinkConnection.signing_hint). A closed connection ends every wait at once.

Upload: the vehicle may ask for items in any order and ask again (its own retries); every request in
range is answered, and the legacy MISSION_REQUEST is answered with a legacy MISSION_ITEM (float
lat/lon: the vehicle asked for it; read-back then allows the float32 rounding). An error MISSION_ACK
ends the transfer (upload or download) at once with its MAV_MISSION_RESULT name. If every item was
sent but the final ACK never came (lost on a bad link), the transfer is not declared failed: read-back
verification decides.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import cast

from links.connection import Inbox, MavlinkConnection
from links.errors import LinksError
from links.mavlink_dialect import get_dialect, get_mavutil
from links.mavlink_messages import (
    CommandAckMessage,
    MavlinkMessage,
    MissionAckMessage,
    MissionCountMessage,
    MissionItemMessage,
    SequenceMessage,
)
from links.mission_items import (
    MAV_CMD_NAV_LOITER_TURNS,
    MAV_MISSION_TYPE_MISSION,
    MissionItem,
    float32,
    same_on_the_wire,
)

AUTOPILOT_COMPONENT_ID = 1
# What each exchange awaits, and nothing else: a message of another type in the inbox would wake the wait
# for nothing (MISSION_CURRENT arrives every second from every vehicle).
_UPLOAD_REPLIES = ("MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK")
_DOWNLOAD_REPLIES = ("MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_ACK")
_CLEAR_REPLIES = ("MISSION_ACK",)
_SET_CURRENT_REPLIES = ("MISSION_CURRENT",)
_COMMAND_REPLIES = ("COMMAND_ACK",)


@dataclass(frozen=True, slots=True)
class ProtocolTiming:
    response_timeout_s: float = 1.5
    item_timeout_s: float = 0.25
    retries: int = 5

    def __post_init__(self) -> None:
        if not (self.response_timeout_s > 0 and self.item_timeout_s > 0 and self.retries >= 0):
            raise ValueError("timeouts must be positive and retries non-negative")

    @property
    def silent_vehicle_budget_s(self) -> float:
        """How long a step waits for a vehicle that never answers before giving up."""
        return (1 + self.retries) * self.response_timeout_s


class MissionProtocolError(LinksError, RuntimeError):
    """A mission transfer or command failed. `result_name` is the vehicle's MAV_MISSION_RESULT or MAV_RESULT
    name when it refused; None when it did not answer (`timed_out`)."""

    def __init__(
        self,
        system_id: int,
        step: str,
        message: str,
        result_name: str | None = None,
        timed_out: bool = False,
        items_sent: int = 0,
        resends: int = 0,
    ):
        super().__init__(f"vehicle {system_id}: {step}: {message}")
        self.system_id = system_id
        self.step = step
        self.result_name = result_name
        self.timed_out = timed_out
        # For uploads: how many distinct items the vehicle had asked for before it failed.
        self.items_sent = items_sent
        # Our own resends after a deadline passed, in the failed transfer.
        self.resends = resends


@dataclass(frozen=True, slots=True)
class TransferStats:
    items: int
    requests: int  # item requests answered, including repeats
    re_requests: int  # requests for an item already sent
    resends: int  # our own retries after a timeout
    legacy_requests: int
    acknowledged: bool  # False: final ACK lost, left to verification
    duration_s: float


def mission_result_name(result: int) -> str:
    entry = get_dialect().enums["MAV_MISSION_RESULT"].get(result)
    return entry.name if entry is not None else f"MAV_MISSION_RESULT({result})"


def command_result_name(result: int) -> str:
    entry = get_dialect().enums["MAV_RESULT"].get(result)
    return entry.name if entry is not None else f"MAV_RESULT({result})"


class MissionClient:
    """Mission protocol with one vehicle over a MavlinkConnection. One operation at a time per vehicle."""

    def __init__(
        self,
        connection: MavlinkConnection,
        system_id: int,
        component_id: int = AUTOPILOT_COMPONENT_ID,
        timing: ProtocolTiming = ProtocolTiming(),
        on_item: Callable[[int, int], None] | None = None,
    ):
        self.connection = connection
        self.system_id = system_id
        self.component_id = component_id
        self.timing = timing
        # Called with (distinct items sent or received so far, total) as a transfer progresses.
        self.on_item = on_item or (lambda done, total: None)
        self._dialect = get_dialect()

    # -- upload ----------------------------------------------------------------------------------------------

    def upload(self, items: Sequence[MissionItem], mission_type: int = MAV_MISSION_TYPE_MISSION) -> TransferStats:
        """Send the mission. Each wait has a deadline on the monotonic clock that only the awaited reply (an
        item request in range, or a MISSION_ACK, of this mission type) moves: a vehicle that keeps talking
        (MISSION_CURRENT at 1 Hz, a stale ACK) but ignores MISSION_COUNT fails after the retries like a
        silent one.

        Two deadlines bound every wait. reply: response_timeout_s after our last message or the vehicle's
        last request; when it passes we resend, up to `retries` times. progress: silent_vehicle_budget_s
        after the last request for an item not yet asked for; a vehicle that only asks again for items it
        already has (or never asks) fails when it passes.
        """
        d = self._dialect
        count = len(items)
        started = time.monotonic()
        requested: set[int] = set()
        requests = re_requests = resends = legacy = 0

        def unacknowledged() -> TransferStats:
            return TransferStats(
                items=count,
                requests=requests,
                re_requests=re_requests,
                resends=resends,
                legacy_requests=legacy,
                acknowledged=False,
                duration_s=time.monotonic() - started,
            )

        def no_answer() -> MissionProtocolError:
            waiting_for = (
                "MISSION_COUNT" if not requested else f"the next request ({len(requested)} of {count} items sent)"
            )
            return self._timed_out(
                "upload",
                f"no answer to {waiting_for} after {self.timing.retries} retries ({time.monotonic() - started:.1f} s)",
                len(requested),
                resends,
            )

        with self.connection.inbox(self.system_id, _UPLOAD_REPLIES) as inbox:
            last_sent = d.MAVLink_mission_count_message(self.system_id, self.component_id, count, mission_type)
            self._send(last_sent)
            now_s = time.monotonic()
            reply_deadline_s = now_s + self.timing.response_timeout_s
            progress_deadline_s = now_s + self.timing.silent_vehicle_budget_s
            retries_left = self.timing.retries
            while True:
                now_s = time.monotonic()
                if now_s >= progress_deadline_s:
                    if len(requested) == count and count > 0:
                        return unacknowledged()  # every item went out: read-back verification decides
                    raise no_answer()
                if now_s >= reply_deadline_s:
                    if retries_left == 0:
                        if len(requested) == count and count > 0:
                            return unacknowledged()
                        raise no_answer()
                    retries_left -= 1
                    resends += 1
                    self._send(last_sent)
                    reply_deadline_s = now_s + self.timing.response_timeout_s
                    continue
                message = inbox.get(min(reply_deadline_s, progress_deadline_s) - now_s)
                if message is None or getattr(message, "mission_type", mission_type) != mission_type:
                    continue  # the deadlines stand: only the awaited reply moves them
                kind = message.get_type()
                if kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
                    seq = cast(SequenceMessage, message).seq
                    if not 0 <= seq < count:
                        continue
                    requests += 1
                    is_new = seq not in requested
                    re_requests += not is_new
                    requested.add(seq)
                    if kind == "MISSION_REQUEST":
                        legacy += 1
                        last_sent = self._legacy_item_message(items[seq], seq, mission_type)
                    else:
                        last_sent = self._item_message(items[seq], seq, mission_type)
                    self._send(last_sent)
                    self.on_item(len(requested), count)
                    # The vehicle, as receiver, re-requests on its own 250 ms timer; resending faster than
                    # that would keep resetting its timer (MAVSDK's does) and starve its retries.
                    reply_deadline_s = time.monotonic() + self.timing.response_timeout_s
                    if is_new:
                        retries_left = self.timing.retries
                        progress_deadline_s = time.monotonic() + self.timing.silent_vehicle_budget_s
                elif kind == "MISSION_ACK":
                    result = cast(MissionAckMessage, message).type
                    if result == d.MAV_MISSION_ACCEPTED:
                        if len(requested) < count:
                            # A vehicle accepts only once it holds every item, and it holds only items it asked for
                            # (we send none unasked): this is a late ACK of an earlier transfer (a broken-off
                            # attempt, delayed on a loaded link), and this transfer goes on.
                            continue
                        return TransferStats(
                            items=count,
                            requests=requests,
                            re_requests=re_requests,
                            resends=resends,
                            legacy_requests=legacy,
                            acknowledged=True,
                            duration_s=time.monotonic() - started,
                        )
                    raise MissionProtocolError(
                        self.system_id,
                        "upload",
                        f"vehicle refused the mission: {mission_result_name(result)}",
                        result_name=mission_result_name(result),
                        items_sent=len(requested),
                    )

    def _item_message(self, item: MissionItem, seq: int, mission_type: int) -> MavlinkMessage:
        message: MavlinkMessage = self._dialect.MAVLink_mission_item_int_message(
            self.system_id,
            self.component_id,
            seq,
            item.frame,
            item.command,
            0,
            item.autocontinue,
            item.param1,
            item.param2,
            item.param3,
            item.param4,
            item.x,
            item.y,
            item.z,
            mission_type,
        )
        return message

    def _legacy_item_message(self, item: MissionItem, seq: int, mission_type: int) -> MavlinkMessage:
        x, y = (item.lat_deg, item.lon_deg) if item.is_position else (float(item.x), float(item.y))
        message: MavlinkMessage = self._dialect.MAVLink_mission_item_message(
            self.system_id,
            self.component_id,
            seq,
            item.frame,
            item.command,
            0,
            item.autocontinue,
            item.param1,
            item.param2,
            item.param3,
            item.param4,
            x,
            y,
            item.z,
            mission_type,
        )
        return message

    # -- download --------------------------------------------------------------------------------------------

    def download(
        self, mission_type: int = MAV_MISSION_TYPE_MISSION, partial: list[MissionItem] | None = None
    ) -> tuple[MissionItem, ...]:
        """The vehicle's mission. Pass the same `partial` list to a retry after a broken-off download to
        resume where it stopped instead of starting over (items received are appended to it)."""
        d = self._dialect
        items = partial if partial is not None else []

        def refused(message: MavlinkMessage) -> bool:
            # The vehicle ends the transfer with an error MISSION_ACK (e.g. ArduPilot's DENIED when busy):
            # stop at once rather than wait out the retries.
            return (
                message.get_type() == "MISSION_ACK"
                and cast(MissionAckMessage, message).type != d.MAV_MISSION_ACCEPTED
                and getattr(message, "mission_type", mission_type) == mission_type
            )

        def answer_or_refusal(message: MavlinkMessage, waiting_for: str) -> MavlinkMessage:
            if message.get_type() == "MISSION_ACK":
                name = mission_result_name(cast(MissionAckMessage, message).type)
                raise MissionProtocolError(
                    self.system_id,
                    "download",
                    f"vehicle refused the download at {waiting_for}: {name}",
                    result_name=name,
                    items_sent=len(items),
                )
            return message

        def is_count(message: MavlinkMessage) -> bool:
            return (
                message.get_type() == "MISSION_COUNT" and getattr(message, "mission_type", mission_type) == mission_type
            )

        def item_or_refusal(seq: int) -> Callable[[MavlinkMessage], bool]:
            return lambda m: (
                (m.get_type() in ("MISSION_ITEM_INT", "MISSION_ITEM") and cast(SequenceMessage, m).seq == seq)
                or refused(m)
            )

        with self.connection.inbox(self.system_id, _DOWNLOAD_REPLIES) as inbox:
            request = d.MAVLink_mission_request_list_message(self.system_id, self.component_id, mission_type)
            count_message = answer_or_refusal(
                self._exchange(
                    inbox,
                    request,
                    self.timing.response_timeout_s,
                    "download",
                    lambda m: is_count(m) or refused(m),
                    "MISSION_COUNT",
                ),
                "MISSION_COUNT",
            )
            count = cast(MissionCountMessage, count_message).count
            if len(items) > count:
                items.clear()  # the mission changed since the broken-off attempt
            for seq in range(len(items), count):
                request = d.MAVLink_mission_request_int_message(self.system_id, self.component_id, seq, mission_type)
                message = answer_or_refusal(
                    self._exchange(
                        inbox,
                        request,
                        self.timing.item_timeout_s,
                        "download",
                        item_or_refusal(seq),
                        f"item {seq} of {count}",
                        items_done=seq,
                    ),
                    f"item {seq} of {count}",
                )
                items.append(_item_from_message(message))
                self.on_item(seq + 1, count)
            self._send(
                d.MAVLink_mission_ack_message(self.system_id, self.component_id, d.MAV_MISSION_ACCEPTED, mission_type)
            )
        return tuple(items)

    # -- clear, set current, mode ----------------------------------------------------------------------------

    def clear(self, mission_type: int = MAV_MISSION_TYPE_MISSION) -> None:
        d = self._dialect
        with self.connection.inbox(self.system_id, _CLEAR_REPLIES) as inbox:
            message = self._exchange(
                inbox,
                d.MAVLink_mission_clear_all_message(self.system_id, self.component_id, mission_type),
                self.timing.response_timeout_s,
                "clear",
                lambda m: m.get_type() == "MISSION_ACK",
                "MISSION_ACK",
            )
        result = cast(MissionAckMessage, message).type
        if result != d.MAV_MISSION_ACCEPTED:
            name = mission_result_name(result)
            raise MissionProtocolError(self.system_id, "clear", f"vehicle refused: {name}", result_name=name)

    def set_current(self, seq: int) -> None:
        """MISSION_SET_CURRENT, acknowledged by a MISSION_CURRENT that reports `seq`."""
        d = self._dialect
        with self.connection.inbox(self.system_id, _SET_CURRENT_REPLIES) as inbox:
            self._exchange(
                inbox,
                d.MAVLink_mission_set_current_message(self.system_id, self.component_id, seq),
                self.timing.response_timeout_s,
                "set current",
                lambda m: m.get_type() == "MISSION_CURRENT" and cast(SequenceMessage, m).seq == seq,
                f"MISSION_CURRENT {seq}",
            )

    def command(self, command: int, params: Sequence[float], step: str) -> None:
        """COMMAND_LONG acknowledged by COMMAND_ACK; a result other than ACCEPTED raises with its name."""
        d = self._dialect
        padded = [float(p) for p in params] + [0.0] * (7 - len(params))
        with self.connection.inbox(self.system_id, _COMMAND_REPLIES) as inbox:
            confirmation = 0
            retries_left = self.timing.retries
            while True:
                self._send(
                    d.MAVLink_command_long_message(self.system_id, self.component_id, command, confirmation, *padded)
                )
                message = _wait_for(
                    inbox,
                    self.timing.response_timeout_s,
                    lambda m: m.get_type() == "COMMAND_ACK" and cast(CommandAckMessage, m).command == command,
                )
                if message is not None:
                    break
                if retries_left == 0:
                    raise self._timed_out(
                        step,
                        f"no COMMAND_ACK for command {command} after {self.timing.retries} retries",
                        resends=self.timing.retries,
                    )
                retries_left -= 1
                confirmation = min(confirmation + 1, 255)
        result = cast(CommandAckMessage, message).result
        if result != d.MAV_RESULT_ACCEPTED:
            name = command_result_name(result)
            raise MissionProtocolError(self.system_id, step, f"vehicle answered {name}", result_name=name)

    def set_mode_auto(self, vehicle_type: int, autopilot: int) -> None:
        """MAV_CMD_DO_SET_MODE to the autopilot's AUTO (mission) mode."""
        self.command(get_dialect().MAV_CMD_DO_SET_MODE, auto_mode_parameters(vehicle_type, autopilot), "set AUTO")

    # -- plumbing --------------------------------------------------------------------------------------------

    def _send(self, message: MavlinkMessage) -> None:
        self.connection.send(message, self.system_id)

    def _timed_out(self, step: str, message: str, items_done: int = 0, resends: int = 0) -> MissionProtocolError:
        """The error for a vehicle that did not answer, saying when its traffic suggests signing is why."""
        hint = self.connection.signing_hint(self.system_id)
        return MissionProtocolError(
            self.system_id,
            step,
            f"{message}; {hint}" if hint else message,
            timed_out=True,
            items_sent=items_done,
            resends=resends,
        )

    def _exchange(
        self,
        inbox: Inbox,
        request: MavlinkMessage,
        timeout_s: float,
        step: str,
        accept: Callable[[MavlinkMessage], bool],
        waiting_for: str,
        items_done: int = 0,
    ) -> MavlinkMessage:
        """Send `request` and wait for a message `accept` takes, resending up to `retries` times."""
        for _ in range(self.timing.retries + 1):
            self._send(request)
            message = _wait_for(inbox, timeout_s, accept)
            if message is not None:
                return message
        raise self._timed_out(
            step,
            f"no {waiting_for} after {self.timing.retries} retries ({timeout_s * (self.timing.retries + 1):.2f} s)",
            items_done,
            self.timing.retries,
        )


def _wait_for(inbox: Inbox, timeout_s: float, accept: Callable[[MavlinkMessage], bool]) -> MavlinkMessage | None:
    deadline = time.monotonic() + timeout_s
    while True:
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            return None
        message = inbox.get(remaining)
        if message is not None and accept(message):
            return message


def _item_from_message(received: MavlinkMessage) -> MissionItem:
    message = cast(MissionItemMessage, received)  # a MISSION_ITEM_INT or MISSION_ITEM (the download's check)
    if message.get_type() == "MISSION_ITEM_INT":
        x, y = int(message.x), int(message.y)
    else:
        probe = MissionItem(int(message.command))
        x, y = (
            (round(message.x * 1e7), round(message.y * 1e7)) if probe.is_position else (int(message.x), int(message.y))
        )
    return MissionItem(
        int(message.command),
        int(message.frame),
        float(message.param1),
        float(message.param2),
        float(message.param3),
        float(message.param4),
        x,
        y,
        float(message.z),
        int(message.autocontinue),
    )


def auto_mode_parameters(vehicle_type: int, autopilot: int) -> tuple[float, ...]:
    """DO_SET_MODE params for AUTO: ArduPilot's number for its vehicle type, PX4's AUTO/MISSION, else the
    standard AUTO flag."""
    d = get_dialect()
    if autopilot == d.MAV_AUTOPILOT_ARDUPILOTMEGA:
        mapping = get_mavutil().mode_mapping_byname(vehicle_type) or {}
        if "AUTO" in mapping:
            return (float(d.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(mapping["AUTO"]))
    if autopilot == d.MAV_AUTOPILOT_PX4:
        px4_main_auto, px4_sub_mission = 4, 4
        return (float(d.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(px4_main_auto), float(px4_sub_mission))
    return (float(d.MAV_MODE_FLAG_AUTO_ENABLED),)


def verify_read_back(
    system_id: int,
    sent: Sequence[MissionItem],
    received: Sequence[MissionItem],
    legacy_used: bool,
    *,
    home_item: bool = False,
    loiter_radius_step_m: float | None = None,
) -> None:
    """Raise MissionProtocolError unless the vehicle holds exactly what was sent (as float32 on the wire).

    home_item: item 0 was a placeholder for the home position, which ArduPilot replaces with its own
    home; it must exist but is not compared. loiter_radius_step_m: the step in which the vehicle stores
    loiter radii (ArduPlane: 10 m above 255 m); a LOITER_TURNS radius may come back rounded by less than
    a step, but one that is already a multiple of the step (the encoder rounded it) must come back exactly.
    """
    if len(sent) != len(received):
        raise MissionProtocolError(system_id, "verify", f"vehicle holds {len(received)} items, {len(sent)} were sent")
    for seq, (a, b) in enumerate(zip(sent, received, strict=True)):
        if seq == 0 and home_item:
            continue
        # A legacy MISSION_ITEM carries lat/lon as float32 degrees: allow that rounding (~1e-7 relative).
        tolerance = 0
        if legacy_used and a.is_position:
            tolerance = int(math.ceil(max(abs(a.x), abs(a.y)) * 2.0**-23)) + 1
        if loiter_radius_step_m is not None and _radius_stored_in_steps(a, b, loiter_radius_step_m):
            b = replace(b, param3=a.param3)
        if not same_on_the_wire(a, b, tolerance):
            raise MissionProtocolError(
                system_id,
                "verify",
                f"item {seq} read back differs: sent command {a.command} "
                f"({a.x}, {a.y}, {float32(a.param1)}, {float32(a.param3)}), vehicle holds "
                f"command {b.command} ({b.x}, {b.y}, {b.param1}, {b.param3})",
            )


def _radius_stored_in_steps(sent: MissionItem, received: MissionItem, step_m: float) -> bool:
    """True when `received` is a LOITER_TURNS whose radius is the sent one as a vehicle storing radii in
    `step_m` steps keeps it: same direction, less than a step off, and unchanged if it was on a step."""
    if not sent.command == received.command == MAV_CMD_NAV_LOITER_TURNS:
        return False
    sent_m, received_m = float32(sent.param3), float32(received.param3)
    if sent_m == received_m:
        return True
    steps = abs(sent_m) / step_m
    already_on_a_step = abs(steps - round(steps)) <= 1e-6 * max(1.0, steps)
    same_direction = (sent_m < 0) == (received_m < 0)
    return not already_on_a_step and same_direction and abs(abs(sent_m) - abs(received_m)) < step_m
