"""Vehicles' missions as a tlog recorded them, and mission downloads answered from them (for links.tlog_replay).

What a log holds of a vehicle's mission: the frames the vehicle sent when a ground station downloaded it, a
MISSION_COUNT and then MISSION_ITEM_INT 0 .. count-1, addressed to that ground station. `MissionCollector`
rebuilds every complete download from them, in record order; a download broken off before its last item is
dropped (a download resumed after a fresh MISSION_COUNT of the same count, as links' MissionClient resumes, is
one download). Items sent as the legacy MISSION_ITEM (float coordinates) are not used: float32 degrees lose up
to a metre.

A mission changes in flight: a MISSION_ACK with MAV_MISSION_ACCEPTED *from the vehicle* ends an upload or a
MISSION_CLEAR_ALL it took. What it then holds is known again at its next download only (an upload is not taken
as the new mission: ArduPilot writes its own home over item 0; the service reads every upload back anyway).

So a vehicle's mission at some point of the log (`RecordedMissions.at`) is its latest download completed by then,
unless a change came after it. Not the log's last download: a replay asked for her mission half-way through
answers with the one she held half-way through, as the vehicle would have. And none recorded before that point
answers nothing (a later download may be of a mission uploaded in between).

`RecordedMissionServer` is the vehicle's side of a download, answered from those missions: MISSION_REQUEST_LIST
-> MISSION_COUNT, MISSION_REQUEST_INT -> MISSION_ITEM_INT, the legacy MISSION_REQUEST -> MISSION_ITEM, a request
out of range -> MISSION_ACK MAV_MISSION_INVALID_SEQUENCE, the ground station's final MISSION_ACK ends it. It keeps
no timer: the ground station times out and asks again (links.mission_protocol: 1.5 s for the count, 250 ms an
item, 5 retries), and every request, repeated or not, is answered at once. One mission per transfer: the count
and the items a ground station gets come from the mission found at its MISSION_REQUEST_LIST, even if a later
download of the log is reached before it asks for the last item.
"""

from __future__ import annotations

from collections.abc import Callable, Collection, Sequence
from dataclasses import dataclass, field
from typing import Protocol, cast

from links.mavlink_dialect import get_dialect
from links.mavlink_messages import MavlinkMessage, MissionAckMessage, MissionCountMessage, MissionItemMessage
from links.mission_items import MAV_MISSION_TYPE_MISSION, MissionItem
from links.tlog import TlogRecord

_MAV_MISSION_ACCEPTED = 0
_MAV_MISSION_INVALID_SEQUENCE = 13
_MAV_MISSION_TYPE_ALL = 255
_MISSION_TYPE_NAMES = {0: "mission", 1: "geofence", 2: "rally points"}
# The legacy MISSION_ITEM carries x and y as floats: degrees in global frames, metres in local ones (where
# MISSION_ITEM_INT carries degE7 and 1e4 x metres), anything else as it is (MAVLink's MISSION_ITEM_INT docs).
_GLOBAL_FRAMES = frozenset({0, 3, 5, 6, 10, 11})
_LOCAL_FRAMES = frozenset({1, 4, 7, 8, 9, 20, 21})
_SCALE_GLOBAL, _SCALE_LOCAL = 1e7, 1e4


class _Addressed(MavlinkMessage, Protocol):
    target_system: int
    target_component: int


class _ItemRequest(_Addressed, Protocol):
    seq: int


@dataclass(frozen=True, slots=True)
class RecordedMission:
    """A vehicle's mission as one complete download of it in a log."""

    system_id: int
    component_id: int  # the vehicle's component that answered the download (its autopilot)
    mission_type: int
    items: tuple[MissionItem, ...]
    current_seq: int | None  # the item the vehicle flagged current in that download, if any
    record_index: int  # the record (0-based, across the log's files) that completed the download
    recorded_us: int  # its timestamp, UTC microseconds


@dataclass(frozen=True, slots=True)
class MissionChange:
    """A vehicle accepted an upload or a clear: from this record on, its mission is not the one downloaded before."""

    system_id: int
    mission_type: int  # MAV_MISSION_TYPE_ALL (255): a clear of every type
    record_index: int
    recorded_us: int


MissionEvent = RecordedMission | MissionChange


@dataclass(frozen=True, slots=True)
class RecordedMissions:
    """The missions a log holds, and their changes, in record order."""

    events: tuple[MissionEvent, ...] = ()

    @property
    def system_ids(self) -> tuple[int, ...]:
        """The vehicles with at least one complete download, sorted."""
        return tuple(sorted({e.system_id for e in self.events if isinstance(e, RecordedMission)}))

    def at(self, system_id: int, mission_type: int, record_index: int) -> MissionEvent | None:
        """The latest event of the vehicle's mission of this type at or before `record_index`: its mission then
        (a RecordedMission), a MissionChange (unknown since), or None (nothing recorded yet)."""
        latest: MissionEvent | None = None
        for event in self.events:
            if event.record_index > record_index:
                break
            if event.system_id == system_id and _concerns(event, mission_type):
                latest = event
        return latest

    def first(self, system_id: int, mission_type: int) -> RecordedMission | None:
        """The vehicle's first complete download in the log, if any."""
        for event in self.events:
            if isinstance(event, RecordedMission) and event.system_id == system_id and _concerns(event, mission_type):
                return event
        return None

    def without_systems(self, system_ids: Collection[int]) -> RecordedMissions:
        """Without the events of these systems (ground stations: their "downloads" are their uploads)."""
        return RecordedMissions(tuple(e for e in self.events if e.system_id not in system_ids))


def _concerns(event: MissionEvent, mission_type: int) -> bool:
    if isinstance(event, MissionChange) and event.mission_type == _MAV_MISSION_TYPE_ALL:
        return True
    return event.mission_type == mission_type


@dataclass(slots=True)
class _Download:
    count: int
    items: dict[int, tuple[MissionItem, int]] = field(default_factory=dict)  # seq -> (item, its `current` flag)


# (vehicle system, vehicle component, ground station system, ground station component, mission type)
_DownloadKey = tuple[int, int, int, int, int]


class MissionCollector:
    """Rebuilds the downloads of a stream of tlog records, fed one at a time in order (see the module's doc).

    Examples
    --------
    >>> from links.mavlink_dialect import get_dialect
    >>> from links.tlog import TlogRecord
    >>> d = get_dialect()
    >>> vehicle = d.MAVLink(None, srcSystem=7, srcComponent=1)
    >>> waypoint = d.MAVLink_mission_item_int_message(255, 190, 0, 3, 16, 1, 1, 0, 0, 0, 0, 515_000_000, 0, 80, 0)
    >>> frames = [d.MAVLink_mission_count_message(255, 190, 1, 0), waypoint]  # to the ground station 255/190
    >>> collector = MissionCollector()
    >>> for i, message in enumerate(frames):
    ...     collector.add(TlogRecord(1_700_000_000_000_000 + i, bytes(message.pack(vehicle)), 0))
    >>> (mission,) = collector.missions().events
    >>> mission.system_id, len(mission.items), mission.items[0].lat_deg, mission.record_index
    (7, 1, 51.5, 1)
    """

    def __init__(self) -> None:
        dialect = get_dialect()
        self._parser = dialect.MAVLink(None)
        self._wanted_ids = frozenset(
            {
                dialect.MAVLINK_MSG_ID_MISSION_COUNT,
                dialect.MAVLINK_MSG_ID_MISSION_ITEM_INT,
                dialect.MAVLINK_MSG_ID_MISSION_ACK,
            }
        )
        self._index = -1
        self._downloads: dict[_DownloadKey, _Download] = {}
        self._events: list[MissionEvent] = []

    def add(self, record: TlogRecord) -> None:
        """Take the next record of the log (every record: the index of each counts)."""
        self._index += 1
        if record.message_id not in self._wanted_ids:
            return
        try:
            message = self._parser.decode(bytearray(record.frame))
        except Exception:  # noqa: BLE001 - pymavlink raises its own MAVError or struct.error; such a frame says nothing
            return
        kind = message.get_type()
        addressed = cast(_Addressed, message)
        mission_type = int(getattr(message, "mission_type", MAV_MISSION_TYPE_MISSION))
        key = (
            record.source_system,
            record.source_component,
            int(addressed.target_system),
            int(addressed.target_component),
            mission_type,
        )
        if kind == "MISSION_COUNT":
            count = int(cast(MissionCountMessage, message).count)
            download = self._downloads.get(key)
            if download is None or download.count != count:
                download = self._downloads[key] = _Download(count)  # a fresh download; same count: resumed
            self._complete_if_whole(key, download, record)
        elif kind == "MISSION_ITEM_INT":
            download = self._downloads.get(key)
            item = cast(MissionItemMessage, message)
            if download is None or not 0 <= item.seq < download.count:
                return  # no MISSION_COUNT before it (the log starts mid-download), or out of range
            download.items[int(item.seq)] = (_item_from_item_int(item), int(getattr(message, "current", 0)))
            self._complete_if_whole(key, download, record)
        elif kind == "MISSION_ACK" and cast(MissionAckMessage, message).type == _MAV_MISSION_ACCEPTED:
            self._events.append(MissionChange(record.source_system, mission_type, self._index, record.timestamp_us))
            for pending in [k for k in self._downloads if k[0] == record.source_system]:
                if mission_type in (_MAV_MISSION_TYPE_ALL, pending[4]):
                    del self._downloads[pending]  # begun before the change: neither mission, whole

    def missions(self, ground_station_ids: Collection[int] = ()) -> RecordedMissions:
        """The downloads completed so far, and the changes, without those of the ground stations' system ids."""
        return RecordedMissions(tuple(self._events)).without_systems(ground_station_ids)

    def _complete_if_whole(self, key: _DownloadKey, download: _Download, record: TlogRecord) -> None:
        if len(download.items) < download.count:
            return
        del self._downloads[key]
        ordered = [download.items[seq] for seq in range(download.count)]
        current = [seq for seq, (_item, flag) in enumerate(ordered) if flag]
        self._events.append(
            RecordedMission(
                system_id=key[0],
                component_id=key[1],
                mission_type=key[4],
                items=tuple(item for item, _flag in ordered),
                current_seq=current[0] if current else None,
                record_index=self._index,
                recorded_us=record.timestamp_us,
            )
        )


def collect_missions(records: Sequence[TlogRecord], ground_station_ids: Collection[int] = ()) -> RecordedMissions:
    """The missions downloaded in `records` (a whole log, in order): see MissionCollector."""
    collector = MissionCollector()
    for record in records:
        collector.add(record)
    return collector.missions(ground_station_ids)


def _item_from_item_int(message: MissionItemMessage) -> MissionItem:
    return MissionItem(
        command=int(message.command),
        frame=int(message.frame),
        param1=float(message.param1),
        param2=float(message.param2),
        param3=float(message.param3),
        param4=float(message.param4),
        x=int(message.x),
        y=int(message.y),
        z=float(message.z),
        autocontinue=int(message.autocontinue),
    )


def mission_name(mission_type: int) -> str:
    return _MISSION_TYPE_NAMES.get(mission_type, f"mission of type {mission_type}")


class RecordedMissionServer:
    """The replayed vehicles' side of mission downloads, answered from the log's missions (see the module's doc).

    `played(record)` for each record the replay has played (sent or skipped), in order: it moves the replay's
    position in the log and keeps each vehicle's sequence number, which the answers continue (a ground station
    counting lost frames by sequence number sees none in a download). `handle(message)` for each message the other
    end sends. Answers go out through `send` as MAVLink 2 frames from the vehicle's system and component (unsigned),
    addressed to whoever asked. What it cannot answer it says once through `on_notice`.
    """

    def __init__(
        self,
        missions: RecordedMissions,
        send: Callable[[bytes], None],
        on_notice: Callable[[str], None],
        first_timestamp_us: int,
    ):
        self._missions = missions
        self._send = send
        self._on_notice = on_notice
        self._first_us = first_timestamp_us
        self._dialect = get_dialect()
        self._position = -1  # index of the last record played
        self._position_us = first_timestamp_us
        self._last_seq: dict[tuple[int, int], int] = {}
        # What each ground station is being given: (requester system, component, vehicle, type) -> mission.
        self._transfers: dict[tuple[int, int, int, int], RecordedMission] = {}
        self._told: set[tuple[object, ...]] = set()
        self.unanswered: list[str] = []  # message types asked for that got no answer, first-seen order
        self.frames_sent = 0

    def played(self, record: TlogRecord) -> None:
        self._position += 1
        self._position_us = record.timestamp_us
        self._last_seq[(record.source_system, record.source_component)] = record.sequence

    def handle(self, message: MavlinkMessage) -> bool:
        """Answer a download request; False when the message is no part of a download (left to the caller)."""
        kind = message.get_type()
        if kind not in ("MISSION_REQUEST_LIST", "MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"):
            return False
        addressed = cast(_Addressed, message)
        mission_type = int(getattr(message, "mission_type", MAV_MISSION_TYPE_MISSION))
        transfer = (message.get_srcSystem(), message.get_srcComponent(), int(addressed.target_system), mission_type)
        if kind == "MISSION_ACK":
            self._transfers.pop(transfer, None)  # the end of a download (or of nothing the replay began)
            return True
        if kind == "MISSION_REQUEST_LIST":
            self._transfers.pop(transfer, None)
        mission = self._transfers.get(transfer) or self._mission_for(int(addressed.target_system), mission_type, kind)
        if mission is None:
            return True
        self._transfers[transfer] = mission
        if kind == "MISSION_REQUEST_LIST":
            self._tell_once(
                ("answering", transfer, mission.record_index),
                f"answering system {transfer[0]}'s download of system {mission.system_id}'s "
                f"{mission_name(mission_type)} with the {len(mission.items)} items it sent "
                f"{self._into_log_s(mission.recorded_us):.1f} s into the log",
            )
            answer = self._dialect.MAVLink_mission_count_message(
                transfer[0], transfer[1], len(mission.items), mission_type
            )
        else:
            seq = int(cast(_ItemRequest, message).seq)
            if not 0 <= seq < len(mission.items):
                answer = self._dialect.MAVLink_mission_ack_message(
                    transfer[0], transfer[1], _MAV_MISSION_INVALID_SEQUENCE, mission_type
                )
            else:
                answer = self._item_message(mission, seq, transfer, legacy=kind == "MISSION_REQUEST")
        self._send_from(mission, answer)
        return True

    def _mission_for(self, system_id: int, mission_type: int, kind: str) -> RecordedMission | None:
        """The vehicle's mission at the replay's position, or None after saying (once) why there is none."""
        found = self._missions.at(system_id, mission_type, self._position)
        if isinstance(found, RecordedMission):
            return found
        if kind not in self.unanswered:
            self.unanswered.append(kind)
        name = mission_name(mission_type)
        if isinstance(found, MissionChange):
            self._tell_once(
                ("changed", system_id, mission_type, found.record_index),
                f"no recorded {name} for system {system_id} at this point of the log: it accepted a new one "
                f"{self._into_log_s(found.recorded_us):.1f} s in, and no download of it was recorded after; its "
                f"{name} downloads go unanswered",
            )
            return None
        first = self._missions.first(system_id, mission_type)
        if first is None:
            self._tell_once(
                ("none", system_id, mission_type),
                f"no recorded {name} for system {system_id}: the log holds no download of it, so its {name} "
                "downloads go unanswered",
            )
        else:
            self._tell_once(
                ("not yet", system_id, mission_type),
                f"no recorded {name} for system {system_id} yet: the first download of it in the log ends "
                f"{self._into_log_s(first.recorded_us):.1f} s in, the replay is at "
                f"{self._into_log_s(self._position_us):.1f} s",
            )
        return None

    def _item_message(
        self, mission: RecordedMission, seq: int, transfer: tuple[int, int, int, int], legacy: bool
    ) -> MavlinkMessage:
        item = mission.items[seq]
        current = int(seq == mission.current_seq)
        x: float = item.x
        y: float = item.y
        build = self._dialect.MAVLink_mission_item_int_message
        if legacy:
            build = self._dialect.MAVLink_mission_item_message
            scale = (
                _SCALE_GLOBAL if item.frame in _GLOBAL_FRAMES else _SCALE_LOCAL if item.frame in _LOCAL_FRAMES else 1
            )
            x, y = item.x / scale, item.y / scale
        message: MavlinkMessage = build(
            transfer[0],
            transfer[1],
            seq,
            item.frame,
            item.command,
            current,
            item.autocontinue,
            item.param1,
            item.param2,
            item.param3,
            item.param4,
            x,
            y,
            item.z,
            mission.mission_type,
        )
        return message

    def _send_from(self, mission: RecordedMission, message: MavlinkMessage) -> None:
        vehicle = (mission.system_id, mission.component_id)
        encoder = self._dialect.MAVLink(None, srcSystem=vehicle[0], srcComponent=vehicle[1])
        encoder.seq = (self._last_seq.get(vehicle, 255) + 1) % 256
        self._last_seq[vehicle] = encoder.seq
        self._send(bytes(message.pack(encoder)))
        self.frames_sent += 1

    def _tell_once(self, key: tuple[object, ...], text: str) -> None:
        if key not in self._told:
            self._told.add(key)
            self._on_notice(text)

    def _into_log_s(self, timestamp_us: int) -> float:
        return (timestamp_us - self._first_us) / 1e6
