"""A plan's UAV paths as MAVLink missions and mission files: the adapter to links' encoding and files.

The first position item is the path's start, the UAV's predicted pose at the epoch, so a UAV holding its
course flies into its planned path on time; a DO_CHANGE_SPEED item before it sets the plan's speed. In a plan
for several mothers (`mothers`) a MAV_CMD_DO_FOLLOW item after it names the UAV's mother (links'
EncodingOptions.mother_system_id), so that she, and no other, captures it; a plan for one `mother` names none,
and its missions are as they always were.

Building is bounded before it starts: each mission's item count is computed from its path and the options
(links.mission_encoding.count_items, a few operations per segment), and a mission over
RECOVERY_MAX_MISSION_ITEMS, or over MAVLink's 65535 (MISSION_COUNT is a uint16), is refused with a 422 naming
the UAV and the count. The encoding itself runs on MissionBuilder's worker thread, never on the event loop,
one UAV at a time and under RECOVERY_MISSION_BUILD_TIMEOUT_S (504 beyond), so /health and telemetry are
answered meanwhile.
"""

from __future__ import annotations

import asyncio
import json
import threading
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

from gcs.convert import path_from_model, system_id_of
from gcs.errors import ServiceError
from gcs.schemas import PlanModel, UavPlanModel
from gcs.services.live_problem import frame_of
from links.geodesy import GeodesyError
from links.mission_encoding import EncodingError, EncodingOptions, MissionProfile, count_items, encode_path
from links.mission_files import write_qgc_plan_text, write_wpl_text
from links.mission_items import SPEED_TYPE_AIRSPEED, SPEED_TYPE_GROUNDSPEED, MissionItem
from planner.path import Path

FORMATS = {"json": "application/json", "plan": "application/json", "wpl": "text/plain"}

# MISSION_COUNT.count is a uint16.
MAVLINK_MAX_MISSION_ITEMS = 65_535


class MissionBuildError(ServiceError, LookupError):
    """The UAV is not in the plan, or has no path (not recovered): 404."""

    http_status = 404


class MissionEncodingError(ServiceError, ValueError):
    """The UAV's path cannot be made a mission with these settings (an encoding option, or a path that
    leaves the origin's local plane): 422."""

    http_status = 422


class MissionTooLargeError(ServiceError, ValueError):
    """A mission would hold more items than the configured cap or MAVLink allows: 422."""

    http_status = 422


class MissionBuildTimeoutError(ServiceError, RuntimeError):
    """Encoding the missions took longer than RECOVERY_MISSION_BUILD_TIMEOUT_S: 504."""

    http_status = 504


@dataclass(frozen=True)
class MissionSettings:
    profile: MissionProfile = MissionProfile.ARC
    altitude_m: float = 100.0
    leading_home_item: bool = False
    chord_tolerance_m: float = 1.0
    # `loiter` profile: the step in which the autopilot stores loiter radii (ArduPlane: 10 m above 255 m).
    loiter_radius_step_m: float | None = None
    # DO_CHANGE_SPEED's speed type: "airspeed" (ArduPlane and PX4 cruise at it) or "ground_speed", for an autopilot
    # that holds a ground speed (the simulator's default storage mode): the plan's timing is over the ground, so
    # in wind only a held ground speed keeps it.
    speed_type: str = "airspeed"


@dataclass(frozen=True)
class BuiltMission:
    uav_id: int
    system_id: int
    items: tuple[MissionItem, ...]
    path_length_m: float
    mission_length_m: float
    profile: MissionProfile = MissionProfile.ARC
    chord_tolerance_m: float = 1.0
    cruise_speed_m_s: float | None = None  # the plan's UAV speed, for QGroundControl's .plan header


def uav_plan(plan: PlanModel, uav_id: int) -> UavPlanModel:
    for entry in plan.uavs:
        if entry.id == uav_id:
            return entry
    raise MissionBuildError(f"UAV {uav_id} is not in this plan (its UAVs: {', '.join(str(u.id) for u in plan.uavs)})")


def _encoding_options(plan: PlanModel, entry: UavPlanModel, settings: MissionSettings) -> EncodingOptions:
    uav_id = entry.id
    try:
        return EncodingOptions(
            profile=settings.profile,
            speed_m_s=plan.uav.speed_m_s,
            speed_type=SPEED_TYPE_GROUNDSPEED if settings.speed_type == "ground_speed" else SPEED_TYPE_AIRSPEED,
            altitude_m=settings.altitude_m,
            chord_tolerance_m=settings.chord_tolerance_m,
            leading_home_item=settings.leading_home_item,
            loiter_radius_step_m=settings.loiter_radius_step_m,
            mother_system_id=entry.mother_system_id,
        )
    except EncodingError as error:
        raise MissionEncodingError(f"UAV {uav_id}: cannot encode its mission: {error}") from error


def _path_of(plan: PlanModel, uav_id: int) -> tuple[UavPlanModel, Path]:
    entry = uav_plan(plan, uav_id)
    if entry.path is None:
        raise MissionBuildError(f"UAV {uav_id} is not recovered in this plan, so it has no path: {entry.reason}")
    return entry, path_from_model(entry.path)


def check_mission_size(plan: PlanModel, uav_id: int, settings: MissionSettings, max_items: int) -> int:
    """The UAV's item count, or MissionTooLargeError (422) above max_items or MAVLink's limit."""
    entry, path = _path_of(plan, uav_id)
    options = _encoding_options(plan, entry, settings)
    count = count_items(path, options)
    cap = min(max_items, MAVLINK_MAX_MISSION_ITEMS)
    if count > cap:
        why = (
            "RECOVERY_MAX_MISSION_ITEMS"
            if max_items < MAVLINK_MAX_MISSION_ITEMS
            else "MAVLink counts mission items in 16 bits"
        )
        raise MissionTooLargeError(
            f"UAV {uav_id}: its mission would hold {count} items with profile '{settings.profile}' and "
            f"chord_tolerance_m {settings.chord_tolerance_m:g}, more than the {cap} allowed ({why}): raise "
            "chord_tolerance_m, or use profile 'arc' (or 'loiter' for full circles)"
        )
    return count


def build_mission(plan: PlanModel, uav_id: int, settings: MissionSettings) -> BuiltMission:
    """Blocking: call check_mission_size first, and from a worker thread (MissionBuilder)."""
    entry, path = _path_of(plan, uav_id)
    options = _encoding_options(plan, entry, settings)
    try:
        encoded = encode_path(path, frame_of(plan.origin), options)
    except (EncodingError, GeodesyError) as error:
        raise MissionEncodingError(f"UAV {uav_id}: cannot encode its mission: {error}") from error
    return BuiltMission(
        uav_id=uav_id,
        system_id=system_id_of(entry),
        items=encoded.items,
        path_length_m=encoded.path_length_m,
        mission_length_m=encoded.mission_length_m,
        profile=encoded.profile,
        chord_tolerance_m=encoded.chord_tolerance_m,
        cruise_speed_m_s=plan.uav.speed_m_s,
    )


def mission_text(mission: BuiltMission, file_format: str) -> str:
    """The mission as `json` (our item list), `plan` (QGroundControl) or `wpl` (QGC WPL 110) text. The JSON
    has the shape `recovery mission` prints (gcs/commands/mission.py; a test keeps the two equal)."""
    if file_format == "plan":
        return write_qgc_plan_text(mission.items, cruise_speed_m_s=mission.cruise_speed_m_s)
    if file_format == "wpl":
        return write_wpl_text(mission.items)
    document = {
        "uav": mission.uav_id,
        "system_id": mission.system_id,
        "profile": mission.profile,
        "path_length_m": mission.path_length_m,
        "mission_length_m": mission.mission_length_m,
        "length_change_m": mission.mission_length_m - mission.path_length_m,
        "chord_tolerance_m": mission.chord_tolerance_m,
        "items": [
            {
                "seq": seq,
                "command": item.command,
                "frame": item.frame,
                "params": list(item.params()),
                "x": item.x,
                "y": item.y,
                "z": item.z,
                **({"lat_deg": item.lat_deg, "lon_deg": item.lon_deg} if item.is_position else {}),
            }
            for seq, item in enumerate(mission.items)
        ],
    }
    return json.dumps(document, indent=2) + "\n"


class MissionBuilder:
    """Builds missions on its own worker thread, with a deadline: the event loop only awaits."""

    def __init__(self, max_items: int = 10_000, timeout_s: float = 30.0):
        self.max_items = max_items
        self.timeout_s = timeout_s
        # One thread: builds are short once their size is checked, and one at a time keeps a burst of
        # requests from taking every core away from the event loop.
        self._executor = ThreadPoolExecutor(1, thread_name_prefix="mission-build")

    def _build_all(
        self,
        plan: PlanModel,
        uav_ids: Sequence[int],
        settings: MissionSettings,
        cancelled: threading.Event,
        file_format: str | None,
    ) -> list[tuple[BuiltMission, str | None]]:
        # Every size first: a request with one oversized mission builds none.
        for uav_id in uav_ids:
            check_mission_size(plan, uav_id, settings, self.max_items)
        built = []
        for uav_id in uav_ids:
            if cancelled.is_set():
                return []  # the request has timed out; nobody will read the result
            mission = build_mission(plan, uav_id, settings)
            built.append((mission, mission_text(mission, file_format) if file_format else None))
        return built

    async def _run(
        self, plan: PlanModel, uav_ids: Sequence[int], settings: MissionSettings, file_format: str | None
    ) -> list[tuple[BuiltMission, str | None]]:
        cancelled = threading.Event()
        future = asyncio.get_running_loop().run_in_executor(
            self._executor, self._build_all, plan, list(uav_ids), settings, cancelled, file_format
        )
        try:
            return await asyncio.wait_for(future, self.timeout_s)
        except TimeoutError:
            cancelled.set()  # the thread stops at the next UAV
            raise MissionBuildTimeoutError(
                f"building {len(uav_ids)} missions took longer than {self.timeout_s:g} s "
                "(RECOVERY_MISSION_BUILD_TIMEOUT_S): raise chord_tolerance_m, or upload fewer UAVs at once"
            ) from None

    async def build(self, plan: PlanModel, uav_ids: Sequence[int], settings: MissionSettings) -> list[BuiltMission]:
        """The UAVs' missions, in order. MissionBuildError (404), MissionTooLargeError or MissionEncodingError
        (422), MissionBuildTimeoutError (504)."""
        return [mission for mission, _ in await self._run(plan, uav_ids, settings, None)]

    async def text(
        self, plan: PlanModel, uav_id: int, settings: MissionSettings, file_format: str
    ) -> tuple[BuiltMission, str]:
        """One UAV's mission and its file text, both made off the event loop."""
        ((mission, text),) = await self._run(plan, [uav_id], settings, file_format)
        assert text is not None  # _build_all writes the text of every mission when given a format
        return mission, text

    def close(self) -> None:
        self._executor.shutdown(wait=False, cancel_futures=True)
