"""links.tlog_missions: a vehicle's missions rebuilt from the frames it sent when a ground station downloaded them,
packed by pymavlink as a vehicle sends them. A complete download is its mission from its last item on; a download
broken off is none; the later of two answers for a later point of the log; an accepted upload or clear makes the
mission unknown until the next download; a ground station's own uploads are no vehicle's mission."""

from __future__ import annotations

import pytest

from links.mavlink_dialect import get_dialect
from links.mission_items import MAV_CMD_DO_CHANGE_SPEED, MAV_CMD_NAV_LOITER_TURNS, MAV_CMD_NAV_WAYPOINT, MissionItem
from links.tlog import TlogRecord, TlogWriter
from links.tlog_missions import MissionChange, RecordedMission, collect_missions
from links.tlog_replay import summarise_tlogs

D = get_dialect()
START_US = 1_700_000_000_000_000
GCS = (255, 190)
VEHICLE = 7


def mission(first_lat_e7: int, points: int = 3) -> tuple[MissionItem, ...]:
    """A route: waypoints, a speed change (no position: x, y are plain parameters) and a loiter; every value exact
    in float32, so what comes back from the wire equals it."""
    items = [MissionItem(MAV_CMD_DO_CHANGE_SPEED, frame=2, param1=1.0, param2=22.5, param3=-1.0)]
    for i in range(points):
        items.append(MissionItem(MAV_CMD_NAV_WAYPOINT, x=first_lat_e7 + 1_000 * i, y=-1_234_567 - i, z=120.5))
    items.append(
        MissionItem(MAV_CMD_NAV_LOITER_TURNS, param1=2.0, param3=-250.0, x=first_lat_e7, y=-1_000_000, z=150.0)
    )
    return tuple(items)


def pack(message, system_id: int, component_id: int = 1) -> bytes:
    return bytes(message.pack(D.MAVLink(None, srcSystem=system_id, srcComponent=component_id)))


def count_frame(count: int, vehicle: int = VEHICLE, to: tuple[int, int] = GCS, mission_type: int = 0) -> bytes:
    return pack(D.MAVLink_mission_count_message(*to, count, mission_type), vehicle)


def item_frame(
    item: MissionItem, seq: int, vehicle: int = VEHICLE, to: tuple[int, int] = GCS, current: int = 0, sender=None
) -> bytes:
    message = D.MAVLink_mission_item_int_message(
        *to, seq, item.frame, item.command, current, item.autocontinue, *item.params(), item.x, item.y, item.z, 0
    )
    return pack(message, *(sender or (vehicle, 1)))


def download(items, vehicle: int = VEHICLE, current_seq: int | None = None, seqs=None) -> list[bytes]:
    """What a vehicle sends when downloaded: the count, then the items asked for (all, or `seqs`)."""
    seqs = range(len(items)) if seqs is None else seqs
    return [count_frame(len(items), vehicle)] + [
        item_frame(items[seq], seq, vehicle, current=int(seq == current_seq)) for seq in seqs
    ]


def telemetry(system_id: int = VEHICLE) -> bytes:
    return pack(D.MAVLink_heartbeat_message(1, 3, 0, 0, 4, 3), system_id)


def records(frames: list[bytes]) -> list[TlogRecord]:
    return [TlogRecord(START_US + i * 10_000, frame, 0) for i, frame in enumerate(frames)]


def test_a_complete_download_is_the_vehicles_mission_from_its_last_item_on():
    route = mission(515_000_000)
    frames = [telemetry(), telemetry(8), *download(route, current_seq=2), telemetry()]
    missions = collect_missions(records(frames))
    last_item = len(frames) - 2
    (recorded,) = missions.events
    assert recorded == RecordedMission(
        system_id=VEHICLE,
        component_id=1,
        mission_type=0,
        items=route,
        current_seq=2,
        record_index=last_item,
        recorded_us=START_US + last_item * 10_000,
    )
    assert missions.system_ids == (VEHICLE,)
    assert missions.at(VEHICLE, 0, last_item - 1) is None  # one item short: not yet her mission
    assert missions.at(VEHICLE, 0, last_item) == recorded
    assert missions.at(VEHICLE, 0, 10**6) == recorded
    assert missions.at(8, 0, 10**6) is None  # another vehicle's: none recorded
    assert missions.at(VEHICLE, 1, 10**6) is None  # her geofence: never downloaded


def test_a_download_broken_off_is_no_mission_and_one_resumed_after_a_fresh_count_is_whole():
    route = mission(515_000_000)
    broken = download(route, seqs=[0, 1])  # the ground station gave up after two items
    other_vehicle_broken = download(mission(400_000_000), vehicle=8, seqs=[0, 1, 2])
    # links' MissionClient resumes a broken-off download: a new MISSION_REQUEST_LIST, the same count, the rest.
    resumed = download(route, seqs=range(2, len(route)))
    missions = collect_missions(records([*broken, *other_vehicle_broken, telemetry(), *resumed]))
    (recorded,) = missions.events
    assert recorded.system_id == VEHICLE and recorded.items == route
    assert missions.first(8, 0) is None and missions.at(8, 0, 10**6) is None

    # A count that changed starts over: the items before it belong to another mission.
    shorter = route[:3]
    missions = collect_missions(records([*broken, *download(shorter, seqs=[2])]))
    assert missions.events == ()


def test_the_later_of_two_downloads_answers_for_a_later_point_of_the_log():
    first, second = mission(515_000_000), mission(516_000_000, points=5)
    frames = [telemetry(), *download(first), telemetry(), telemetry(), *download(second), telemetry()]
    missions = collect_missions(records(frames))
    earlier, later = missions.events
    assert (earlier.items, later.items) == (first, second)
    assert later.record_index == len(frames) - 2
    for index in range(earlier.record_index, later.record_index):
        assert missions.at(VEHICLE, 0, index) == earlier
    assert missions.at(VEHICLE, 0, later.record_index) == later
    assert missions.first(VEHICLE, 0) == earlier


def test_an_accepted_upload_or_clear_makes_her_mission_unknown_until_the_next_download():
    first, second = mission(515_000_000), mission(516_000_000)
    refused = pack(D.MAVLink_mission_ack_message(*GCS, D.MAV_MISSION_DENIED, 0), VEHICLE)
    accepted = pack(D.MAVLink_mission_ack_message(*GCS, D.MAV_MISSION_ACCEPTED, 0), VEHICLE)
    cleared_all = pack(D.MAVLink_mission_ack_message(*GCS, D.MAV_MISSION_ACCEPTED, D.MAV_MISSION_TYPE_ALL), VEHICLE)
    fence_accepted = pack(D.MAVLink_mission_ack_message(*GCS, D.MAV_MISSION_ACCEPTED, 1), VEHICLE)
    frames = [*download(first), refused, fence_accepted, accepted, *download(second), cleared_all]
    missions = collect_missions(records(frames))
    downloaded_first = len(first)
    # A refused upload leaves her mission as it was, and a new geofence leaves her mission alone.
    assert missions.at(VEHICLE, 0, downloaded_first + 2).items == first
    assert missions.at(VEHICLE, 1, downloaded_first + 2) == MissionChange(
        VEHICLE, 1, downloaded_first + 2, START_US + (downloaded_first + 2) * 10_000
    )
    changed = missions.at(VEHICLE, 0, downloaded_first + 3)
    assert isinstance(changed, MissionChange) and changed.record_index == downloaded_first + 3
    assert missions.at(VEHICLE, 0, len(frames) - 2).items == second
    assert isinstance(missions.at(VEHICLE, 0, len(frames) - 1), MissionChange)  # the clear of every type

    # A download under way when she accepts an upload is neither mission: dropped.
    missions = collect_missions(records([*download(first, seqs=[0, 1]), accepted, *download(first)[2:]]))
    assert [type(e) for e in missions.events] == [MissionChange]


def test_a_ground_stations_upload_is_not_taken_for_a_mission(tmp_path):
    route = mission(515_000_000)
    # The ground station uploads to the vehicle: its MISSION_COUNT and items, addressed to the vehicle.
    upload = [pack(D.MAVLink_mission_count_message(VEHICLE, 1, len(route), 0), *GCS)] + [
        item_frame(item, seq, to=(VEHICLE, 1), sender=GCS) for seq, item in enumerate(route)
    ]
    gcs_heartbeat = pack(D.MAVLink_heartbeat_message(D.MAV_TYPE_GCS, 8, 0, 0, 4, 3), *GCS)
    frames = [gcs_heartbeat, telemetry(), *upload, *download(route)]
    assert collect_missions(records(frames)).system_ids == (VEHICLE, GCS[0])  # what the exclusion is for
    writer = TlogWriter(tmp_path, "flight", rotate_bytes=10**6, rotate_s=3600.0)
    writer.write((START_US + i * 10_000, frame) for i, frame in enumerate(frames))
    writer.close()
    summary = summarise_tlogs(writer.files)
    assert summary.ground_stations == {GCS}
    assert summary.missions.system_ids == (VEHICLE,)
    (recorded,) = [e for e in summary.missions.events if isinstance(e, RecordedMission)]
    assert recorded.items == route and recorded.record_index == len(frames) - 1


@pytest.mark.parametrize("mission_type", [1, 2])
def test_a_geofence_or_rally_download_is_no_flight_plan(mission_type):
    route = mission(515_000_000)[1:2]
    frames = [
        count_frame(1, mission_type=mission_type),
        pack(
            D.MAVLink_mission_item_int_message(
                *GCS, 0, route[0].frame, route[0].command, 0, 1, 0, 0, 0, 0, route[0].x, route[0].y, 0, mission_type
            ),
            VEHICLE,
        ),
    ]
    missions = collect_missions(records(frames))
    assert missions.at(VEHICLE, 0, 10) is None
    assert missions.at(VEHICLE, mission_type, 10).items == (MissionItem(route[0].command, x=route[0].x, y=route[0].y),)
