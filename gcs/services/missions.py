"""A plan's UAV paths as MAVLink missions and mission files: the adapter to links' encoding and files.

The first position item is the path's start, the UAV's predicted pose at the epoch, so a UAV holding its
course flies into its planned path on time; a DO_CHANGE_SPEED item before it sets the plan's speed.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

from gcs.convert import path_from_model
from gcs.schemas import PlanModel, UavPlanModel
from gcs.services.live_problem import frame_of
from links.geodesy import GeodesyError
from links.mission_encoding import EncodingError, EncodingOptions, encode_path
from links.mission_files import write_qgc_plan_text, write_wpl_text
from links.mission_items import MissionItem

FORMATS = {"json": "application/json", "plan": "application/json", "wpl": "text/plain"}


class MissionBuildError(LookupError):
    """The UAV is not in the plan, or has no path (not recovered): 404."""


class MissionEncodingError(ValueError):
    """The UAV's path cannot be made a mission with these settings (an encoding option, or a path that
    leaves the origin's local plane): 422."""


@dataclass(frozen=True)
class MissionSettings:
    profile: str = "arc"
    altitude_m: float = 100.0
    leading_home_item: bool = False
    chord_tolerance_m: float = 1.0
    # `loiter` profile: the step in which the autopilot stores loiter radii (ArduPlane: 10 m above 255 m).
    loiter_radius_step_m: float | None = None


@dataclass(frozen=True)
class BuiltMission:
    uav_id: int
    system_id: int
    items: tuple[MissionItem, ...]
    path_length_m: float
    mission_length_m: float


def uav_plan(plan: PlanModel, uav_id: int) -> UavPlanModel:
    for entry in plan.uavs:
        if entry.id == uav_id:
            return entry
    raise MissionBuildError(f"UAV {uav_id} is not in this plan (its UAVs: {', '.join(str(u.id) for u in plan.uavs)})")


def system_id_of(entry: UavPlanModel) -> int:
    return entry.system_id if entry.system_id is not None else entry.id


def build_mission(plan: PlanModel, uav_id: int, settings: MissionSettings) -> BuiltMission:
    entry = uav_plan(plan, uav_id)
    if entry.path is None:
        raise MissionBuildError(f"UAV {uav_id} is not recovered in this plan, so it has no path: {entry.reason}")
    try:
        options = EncodingOptions(profile=settings.profile, speed_m_s=plan.uav.speed_m_s,
                                  altitude_m=settings.altitude_m, chord_tolerance_m=settings.chord_tolerance_m,
                                  leading_home_item=settings.leading_home_item,
                                  loiter_radius_step_m=settings.loiter_radius_step_m)
        encoded = encode_path(path_from_model(entry.path), frame_of(plan.origin), options)
    except (EncodingError, GeodesyError) as error:
        raise MissionEncodingError(f"UAV {uav_id}: cannot encode its mission: {error}") from error
    return BuiltMission(uav_id, system_id_of(entry), encoded.items, encoded.path_length_m, encoded.mission_length_m)


def mission_text(mission: BuiltMission, file_format: str) -> str:
    """The mission as `json` (our item list), `plan` (QGroundControl) or `wpl` (QGC WPL 110) text."""
    if file_format == "plan":
        return write_qgc_plan_text(mission.items)
    if file_format == "wpl":
        return write_wpl_text(mission.items)
    document = {
        "uav_id": mission.uav_id, "system_id": mission.system_id, "path_length_m": mission.path_length_m,
        "mission_length_m": mission.mission_length_m,
        "items": [{"seq": seq, "command": item.command, "frame": item.frame,
                   "params": list(item.params()), "x": item.x, "y": item.y, "z": item.z,
                   "autocontinue": item.autocontinue} for seq, item in enumerate(mission.items)],
    }
    return json.dumps(document, indent=2) + "\n"
