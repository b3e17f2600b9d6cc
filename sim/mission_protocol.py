"""The vehicle side of the MAVLink mission protocol, for one aircraft.

Upload: MISSION_COUNT -> (MISSION_REQUEST_INT -> MISSION_ITEM_INT | MISSION_ITEM)* -> MISSION_ACK.
Items are collected in a staging area; the active mission is replaced only after the last item has
arrived and every item was accepted, so a lost, cancelled or rejected upload leaves the flying
mission untouched. Out-of-sequence items are re-requested, not fatal. A request that gets no answer
is repeated after `retry_s` (250 ms, QGroundControl's value), and after `max_retries` (5) the
upload is abandoned with MAV_MISSION_OPERATION_CANCELLED.
Download: MISSION_REQUEST_LIST -> MISSION_COUNT -> (MISSION_REQUEST_INT -> MISSION_ITEM_INT, or the
legacy MISSION_REQUEST -> MISSION_ITEM)* -> the ground station's MISSION_ACK (optional: MAVProxy
sends none). Also MISSION_CLEAR_ALL and MISSION_SET_CURRENT.
Only the flight-plan mission type is stored; fences and rally points are reported empty and their
uploads refused with MAV_MISSION_UNSUPPORTED.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

from sim import mission_items as mi
from sim.mavlink_message import MavlinkMessage

# MISSION_ITEM carries floats: global frames in degrees (stored as degE7), local frames in metres
# (stored as 1e4 * metres, MISSION_ITEM_INT's own local scaling); anything else (MAV_FRAME_MISSION) raw.
_LEGACY_SCALE_GLOBAL = 1e7
_LEGACY_SCALE_LOCAL = 1e4
_LOCAL_FRAMES = frozenset({1, 4, 7, 8, 9, 20, 21})
_INT32_MIN, _INT32_MAX = -(2**31), 2**31 - 1


@dataclass(frozen=True, slots=True)
class MissionTiming:
    retry_s: float = 0.25
    max_retries: int = 5
    max_items: int = 1000


@dataclass(frozen=True, slots=True)
class Partner:
    system_id: int
    component_id: int


class MissionEncoder(Protocol):
    """The messages a MissionServer builds; pymavlink's MAVLink encoder has them, with these positional fields."""

    def mission_count_encode(
        self, target_system: int, target_component: int, count: int, mission_type: int, /
    ) -> MavlinkMessage: ...

    def mission_request_int_encode(
        self, target_system: int, target_component: int, seq: int, mission_type: int, /
    ) -> MavlinkMessage: ...

    def mission_ack_encode(
        self, target_system: int, target_component: int, result: int, mission_type: int, /
    ) -> MavlinkMessage: ...

    def mission_item_encode(
        self,
        target_system: int,
        target_component: int,
        seq: int,
        frame: int,
        command: int,
        current: int,
        autocontinue: int,
        param1: float,
        param2: float,
        param3: float,
        param4: float,
        x: float,
        y: float,
        z: float,
        mission_type: int,
        /,
    ) -> MavlinkMessage: ...

    def mission_item_int_encode(
        self,
        target_system: int,
        target_component: int,
        seq: int,
        frame: int,
        command: int,
        current: int,
        autocontinue: int,
        param1: float,
        param2: float,
        param3: float,
        param4: float,
        x: int,
        y: int,
        z: float,
        mission_type: int,
        /,
    ) -> MavlinkMessage: ...


def _legacy_scale(frame: int) -> float:
    if frame in mi.GLOBAL_FRAMES:
        return _LEGACY_SCALE_GLOBAL
    return _LEGACY_SCALE_LOCAL if frame in _LOCAL_FRAMES else 1.0


class ItemRefused(ValueError):
    """A mission item that cannot be stored; `result` is the MAV_MISSION_RESULT to answer with."""

    def __init__(self, result: int, message: str):
        super().__init__(message)
        self.result = result


def _legacy_coordinate(value: float, scale: float, result: int) -> int:
    """A legacy MISSION_ITEM float x/y as the stored int32 (degE7 or 1e4 m); NaN, inf or overflow refused."""
    scaled = value * scale
    if not (math.isfinite(scaled) and _INT32_MIN <= scaled <= _INT32_MAX):
        raise ItemRefused(result, f"coordinate {value!r} does not fit MISSION_ITEM_INT's int32")
    return round(scaled)


def item_from_message(msg: MavlinkMessage) -> mi.MissionItem:
    """A stored item from MISSION_ITEM_INT, or from legacy MISSION_ITEM (float x/y). Raises ItemRefused."""
    if msg.get_type() == "MISSION_ITEM_INT":
        x, y = int(msg.x), int(msg.y)
    else:
        scale = _legacy_scale(msg.frame)
        x = _legacy_coordinate(msg.x, scale, mi.MISSION_INVALID_PARAM5_X)
        y = _legacy_coordinate(msg.y, scale, mi.MISSION_INVALID_PARAM6_Y)
    return mi.MissionItem(
        int(msg.seq),
        int(msg.frame),
        int(msg.command),
        int(msg.current),
        int(msg.autocontinue),
        float(msg.param1),
        float(msg.param2),
        float(msg.param3),
        float(msg.param4),
        x,
        y,
        float(msg.z),
        int(getattr(msg, "mission_type", 0)),
    )


class MissionServer:
    """Mission protocol state for one vehicle. `send(msg)` transmits a message built with `encoder`."""

    def __init__(
        self,
        encoder: MissionEncoder,
        send: Callable[[MavlinkMessage], None],
        install_mission: Callable[[tuple[mi.MissionItem, ...]], None],
        active_mission: Callable[[], tuple[mi.MissionItem, ...]],
        set_current: Callable[[int], bool],
        timing: MissionTiming | None = None,
        check_item: Callable[[mi.MissionItem], int] = lambda item: mi.MISSION_ACCEPTED,
    ):
        self._encoder = encoder
        self._send = send
        self._install_mission = install_mission
        self._active_mission = active_mission
        self._set_current = set_current
        self.timing = timing or MissionTiming()
        self._check_item = check_item
        self._partner: Partner | None = None
        self._staged: list[mi.MissionItem] = []
        self._expected_count = 0
        self._last_request_s = 0.0
        self._retries = 0
        # The last completed upload, so a lost final ACK can be repeated when the last item comes again.
        self._completed: tuple[Partner, int] | None = None
        self.uploads_completed = 0
        self.uploads_failed = 0

    @property
    def upload_in_progress(self) -> bool:
        return self._partner is not None

    def handle(self, msg: MavlinkMessage, now_s: float) -> bool:
        """Process one message addressed to this vehicle; False if it is not a mission message."""
        kind = msg.get_type()
        partner = Partner(msg.get_srcSystem(), msg.get_srcComponent())
        if kind == "MISSION_COUNT":
            self._on_count(msg, partner, now_s)
        elif kind in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            self._on_item(msg, partner, now_s)
        elif kind == "MISSION_REQUEST_LIST":
            count = len(self._active_mission()) if msg.mission_type == mi.MISSION_TYPE_MISSION else 0
            self._send(
                self._encoder.mission_count_encode(partner.system_id, partner.component_id, count, msg.mission_type)
            )
        elif kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            self._on_request(msg, partner, legacy=kind == "MISSION_REQUEST")
        elif kind == "MISSION_CLEAR_ALL":
            self._on_clear(msg, partner)
        elif kind == "MISSION_SET_CURRENT":
            self._set_current(int(msg.seq))
        elif kind == "MISSION_ACK":
            pass  # end of a download; nothing is pending on this side
        else:
            return False
        return True

    def poll(self, now_s: float) -> None:
        """Re-request a missing item, or abandon the upload after the retries."""
        partner = self._partner
        if partner is None or now_s - self._last_request_s < self.timing.retry_s:
            return
        if self._retries >= self.timing.max_retries:
            self._abort(partner, mi.MISSION_OPERATION_CANCELLED)
            return
        self._retries += 1
        self._request(partner, len(self._staged), now_s)

    # -- upload ----------------------------------------------------------------------------------------------

    def _on_count(self, msg: MavlinkMessage, partner: Partner, now_s: float) -> None:
        if self._partner is not None and partner != self._partner:
            self._ack(partner, mi.MISSION_DENIED, msg.mission_type)  # busy with another ground station
            return
        if msg.mission_type != mi.MISSION_TYPE_MISSION:
            self._ack(partner, mi.MISSION_UNSUPPORTED, msg.mission_type)
            return
        if msg.count > self.timing.max_items:
            self._ack(partner, mi.MISSION_NO_SPACE, msg.mission_type)
            return
        self._completed = None
        if msg.count == 0:
            self._finish(partner, ())
            return
        # A repeated MISSION_COUNT (its first request was lost) simply restarts the transfer.
        self._partner = partner
        self._expected_count = int(msg.count)
        self._staged = []
        self._request(partner, 0, now_s)
        self._retries = 0

    def _on_item(self, msg: MavlinkMessage, partner: Partner, now_s: float) -> None:
        if self._partner is None:
            completed = self._completed
            if completed is not None and completed[0] == partner and msg.seq == completed[1] - 1:
                self._ack(partner, mi.MISSION_ACCEPTED, mi.MISSION_TYPE_MISSION)  # our ACK was lost
            return
        if partner != self._partner:
            return
        expected_seq = len(self._staged)
        if msg.seq != expected_seq:
            self._request(partner, expected_seq, now_s)  # duplicate or out of order: ask again for the one we need
            return
        try:
            item = item_from_message(msg)
        except ItemRefused as refusal:
            self._abort(partner, refusal.result)
            return
        result = mi.validate_item(item)
        if result == mi.MISSION_ACCEPTED:
            result = self._check_item(item)
        if result != mi.MISSION_ACCEPTED:
            self._abort(partner, result)
            return
        self._staged.append(item)
        self._retries = 0
        if len(self._staged) == self._expected_count:
            self._finish(partner, tuple(self._staged))
        else:
            self._request(partner, len(self._staged), now_s)

    def _request(self, partner: Partner, seq: int, now_s: float) -> None:
        self._send(
            self._encoder.mission_request_int_encode(
                partner.system_id, partner.component_id, seq, mi.MISSION_TYPE_MISSION
            )
        )
        self._last_request_s = now_s

    def _finish(self, partner: Partner, items: tuple[mi.MissionItem, ...]) -> None:
        self._install_mission(items)
        self._completed = (partner, len(items))
        self._reset()
        self.uploads_completed += 1
        self._ack(partner, mi.MISSION_ACCEPTED, mi.MISSION_TYPE_MISSION)

    def _abort(self, partner: Partner, result: int) -> None:
        self._reset()
        self.uploads_failed += 1
        self._ack(partner, result, mi.MISSION_TYPE_MISSION)

    def _reset(self) -> None:
        self._partner = None
        self._staged = []
        self._expected_count = 0
        self._retries = 0

    def _ack(self, partner: Partner, result: int, mission_type: int) -> None:
        self._send(self._encoder.mission_ack_encode(partner.system_id, partner.component_id, result, mission_type))

    # -- download, clear --------------------------------------------------------------------------------------

    def _on_request(self, msg: MavlinkMessage, partner: Partner, legacy: bool) -> None:
        mission = self._active_mission() if msg.mission_type == mi.MISSION_TYPE_MISSION else ()
        if not 0 <= msg.seq < len(mission):
            self._ack(partner, mi.MISSION_INVALID_SEQUENCE, msg.mission_type)
            return
        item = mission[msg.seq]
        if legacy:
            scale = _legacy_scale(item.frame)
            self._send(
                self._encoder.mission_item_encode(
                    partner.system_id,
                    partner.component_id,
                    item.seq,
                    item.frame,
                    item.command,
                    item.current,
                    item.autocontinue,
                    item.param1,
                    item.param2,
                    item.param3,
                    item.param4,
                    item.x / scale,
                    item.y / scale,
                    item.z,
                    item.mission_type,
                )
            )
        else:
            self._send(
                self._encoder.mission_item_int_encode(
                    partner.system_id,
                    partner.component_id,
                    item.seq,
                    item.frame,
                    item.command,
                    item.current,
                    item.autocontinue,
                    item.param1,
                    item.param2,
                    item.param3,
                    item.param4,
                    item.x,
                    item.y,
                    item.z,
                    item.mission_type,
                )
            )

    def _on_clear(self, msg: MavlinkMessage, partner: Partner) -> None:
        if msg.mission_type in (mi.MISSION_TYPE_MISSION, mi.MISSION_TYPE_ALL):
            self._install_mission(())
        self._ack(partner, mi.MISSION_ACCEPTED, msg.mission_type)
