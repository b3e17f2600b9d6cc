"""The REST API's own bodies: requests, stored records and public responses (pydantic v2).

The scenario and plan formats themselves are gcs.schemas' (ScenarioModel, PlanModel); these models
wrap them with ids, times and MAVLink results. Units in names, headings in compass degrees.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, Field

from gcs.schemas import (
    AirspeedMS,
    OriginModel,
    PlanModel,
    RecoveryModel,
    RouteModel,
    ScenarioModel,
    SolverModel,
    StrictModel,
    SystemId,
    UavId,
    UavParametersModel,
)
from gcs.services.monitor import MonitorState
from links.mission_encoding import MissionProfile
from links.mission_upload import UploadStep

PlanSource = Literal["live", "scenario"]

# Mission-building options, shared by uploads and GET /plans/{id}/missions/{uav_id}. Below 0.1 m a chord
# tolerance only multiplies the waypoints (1e-12 once made millions and froze the service); a relative
# altitude outside -500..20000 m is a mistake, not a mission.
ChordToleranceM = Annotated[
    float,
    Field(
        ge=0.1,
        le=10_000,
        description="waypoints and loiter profiles: how far "
        "the chords of a densified arc may stray from it, 0.1 to 10000 m",
    ),
]
LoiterRadiusStepM = Annotated[
    float,
    Field(
        ge=0.1,
        le=1000,
        description="loiter profile: the step the autopilot "
        "stores loiter radii in (ArduPlane: 10 above 255 m); radii are rounded "
        "to it and the read-back accepts the vehicle's rounding",
    ),
]
MissionAltitudeM = Annotated[
    float, Field(ge=-500, le=20_000, description="mission altitude relative to home, -500 to 20000 m")
]
# DO_CHANGE_SPEED's param1: 0 airspeed, 1 ground speed (gcs.services.missions.MissionSettings.speed_type).
SpeedType = Literal["airspeed", "ground_speed"]


# ---------------------------------------------------------------- requests


class LivePlanRequest(StrictModel):
    """Plan from the ingested telemetry, for an epoch lead_time_s (vehicle seconds) after the newest report."""

    source: Literal["live"]
    name: Annotated[str, Field(max_length=200)] = ""
    lead_time_s: Annotated[float, Field(gt=0, le=3600)] | None = Field(
        default=None, description="vehicle seconds from the newest telemetry to the epoch; default RECOVERY_LEAD_TIME_S"
    )
    uav_ids: list[SystemId] | None = Field(
        default=None, min_length=1, max_length=255, description="UAV system ids to plan for; default every UAV heard"
    )
    origin: OriginModel | None = Field(default=None, description="local plane origin; default RECOVERY_ORIGIN_*")
    uav: UavParametersModel = Field(default_factory=UavParametersModel)
    refresh_route: bool = Field(default=False, description="read the mother's route again (it is cached)")
    mother_route_source: Literal["mission", "predicted", "auto"] | None = Field(
        default=None,
        description="where her route comes from for this plan: her mission, predicted from her track, or her "
        "mission else predicted; default RECOVERY_MOTHER_ROUTE_SOURCE",
    )
    mother_speed_m_s: AirspeedMS | None = Field(
        default=None, description="default: the speed in the mother's route mission, else her ground speed"
    )
    recovery: RecoveryModel = Field(default_factory=RecoveryModel)
    solver: SolverModel = Field(default_factory=SolverModel)
    replaces: Annotated[str, Field(min_length=1, max_length=64)] | None = Field(
        default=None, description="the id of the plan this one replaces (404 if there is none); kept in the record"
    )
    reason: Annotated[str, Field(max_length=500)] | None = Field(
        default=None, description="why this plan was made (a replan's trigger, say); kept in the record"
    )
    keep_uav_ids: list[SystemId] | None = Field(
        default=None,
        max_length=255,
        description="with replaces: UAVs of the replaced plan that keep their planned recoveries and missions "
        "(committed, as those within RECOVERY_COMMIT_WINDOW_S of their slot are); the rest is planned around them",
    )
    auto_replan: bool | None = Field(
        default=None,
        description="replan and re-upload by itself on a miss, a deviation, a new UAV or a mother route change, "
        "once uploaded with start; default RECOVERY_AUTO_REPLAN; a replan inherits it",
    )


class UploadRequest(StrictModel):
    start: bool = Field(
        default=False,
        description="make the first item current (item 1 with leading_home_item, else 0) and switch each UAV to AUTO",
    )
    profile: MissionProfile = Field(
        default=MissionProfile.ARC,
        description="arc: exact arcs (NAV_ARC_WAYPOINT); loiter: ArduPlane; waypoints: PX4 and others",
    )
    leading_home_item: bool = Field(default=False, description="put a placeholder item 0 (ArduPilot keeps home there)")
    chord_tolerance_m: ChordToleranceM = 1.0
    loiter_radius_step_m: LoiterRadiusStepM | None = None
    speed_type: SpeedType = Field(
        default="airspeed",
        description="DO_CHANGE_SPEED's type: airspeed (ArduPlane, PX4) or ground_speed, for an autopilot that holds "
        "one: the plan is timed over the ground, so in wind only a held ground speed keeps its schedule",
    )
    altitude_m: MissionAltitudeM | None = Field(default=None, description="default RECOVERY_MISSION_ALTITUDE_M")
    uav_ids: list[UavId] | None = Field(
        default=None,
        min_length=1,
        max_length=10_000,
        description="UAV ids to upload; default: every UAV the plan recovers",
    )
    wait: bool = Field(default=True, description="answer when done (true) or at once with progress (false, 202)")
    allow_late: bool = Field(
        default=False,
        description="upload a live plan even once its epoch has passed (409 otherwise): its paths start from where "
        "the UAVs were predicted to be at the epoch, which they have already flown past",
    )


# ---------------------------------------------------------------- plans


class WindOut(StrictModel):
    """The wind the fresh airborne vehicles fly in: the median of their own wind triangles."""

    east_m_s: float
    north_m_s: float
    speed_m_s: float
    from_deg: float = Field(description="compass direction it blows FROM, as METAR gives it")
    system_ids: list[int] = Field(description="the vehicles it is estimated from")
    spread_m_s: float = Field(description="the largest distance of one vehicle's wind from the median")


class PlanRecord(StrictModel):
    """A stored plan: the plan itself, the scenario it was made from, and when it is for."""

    id: str
    source: PlanSource
    created_utc_s: float
    epoch_utc_s: float | None = Field(description="vehicle UTC of the plan's time 0 (live plans); null otherwise")
    lead_time_s: float | None = None
    replaces: str | None = Field(default=None, description="the plan this one replaces")
    reason: str | None = Field(default=None, description="why it was made")
    auto_replan: bool | None = Field(default=None, description="whether it replans by itself (null: the setting)")
    wind: WindOut | None = Field(
        default=None,
        description="live plans: the wind the vehicles told when it was made (GET /wind; the planner ignores it); "
        "null when none told one, and for scenario plans",
    )
    scenario: ScenarioModel
    plan: PlanModel


class PlanSummary(StrictModel):
    id: str
    source: str
    created_utc_s: float
    epoch_utc_s: float | None
    name: str
    recovered: int
    uav_count: int
    objective: float
    solver_status: str


# ---------------------------------------------------------------- uploads


class VehicleUploadStatus(StrictModel):
    uav_id: int
    system_id: int
    step: UploadStep
    ok: bool | None = Field(default=None, description="null while running")
    reason: str = ""
    items_done: int = 0
    items_total: int = 0
    attempts: int = 0
    verified: bool = False
    started: bool = False
    duration_s: float | None = None
    late: bool | None = Field(default=None, description="finished after the plan's epoch (live plans)")


class UploadRecord(StrictModel):
    """`interrupted`: the service stopped (a crash, a kill) while this upload ran; each vehicle keeps the step
    it had reached, and what it holds is unknown until it is uploaded again."""

    plan_id: str
    state: Literal["running", "done", "partial", "failed", "interrupted"]
    profile: MissionProfile
    start: bool
    started_utc_s: float
    finished_utc_s: float | None = None
    vehicles: list[VehicleUploadStatus]


# ---------------------------------------------------------------- vehicles and route


class VehicleOut(StrictModel):
    system_id: int
    role: str
    mode: str
    armed: bool
    lat_deg: float | None
    lon_deg: float | None
    alt_m: float | None
    east_m: float | None = Field(description="in the default local plane (RECOVERY_ORIGIN_*)")
    north_m: float | None
    heading_deg: float | None
    course_deg: float | None = Field(
        default=None, description="course over ground (compass deg), from the velocity above 1 m/s, else the heading"
    )
    ground_speed_m_s: float | None
    airspeed_m_s: float | None = Field(default=None, description="VFR_HUD's airspeed")
    wind_east_m_s: float | None = Field(
        default=None,
        description="the wind it flies in, by its wind triangle (ground velocity less airspeed along the "
        "heading); null without a reported heading, an airspeed or a ground speed over 1 m/s",
    )
    wind_north_m_s: float | None = None
    vehicle_utc_s: float | None = Field(description="vehicle time of the position (SYSTEM_TIME + time_boot_ms)")
    age_s: float = Field(description="ground seconds since the vehicle was last heard")
    stale: bool
    packets_received: int
    packets_lost: int
    loss_fraction: float
    mission_current_seq: int | None
    mission_total_items: int | None
    note: str | None = Field(
        default=None,
        description="why east_m/north_m are null for a vehicle with a "
        "position (e.g. too far from RECOVERY_ORIGIN_* for the local plane)",
    )


class MotherRouteOut(StrictModel):
    system_id: int
    origin: OriginModel
    speed_m_s: float | None
    item_count: int
    length_m: float
    route: RouteModel


class MotherOut(StrictModel):
    system_id: int
    heard: bool = Field(description="heard within the vehicle expiry")
    stale: bool = Field(
        description="unheard within RECOVERY_STALE_AFTER_S, or without a position: no live plan uses her"
    )


class MothersOut(StrictModel):
    mothers: list[MotherOut] = Field(
        description="every configured mother (RECOVERY_MOTHER_SYSTEM_IDS), the first first"
    )


# ---------------------------------------------------------------- execution


ExecutionStatus = Literal["captured", "pending", "missed", "not planned", "no telemetry"]


class UavExecution(StrictModel):
    id: int
    system_id: int
    mother_system_id: int | None = Field(
        default=None,
        description="several mothers: the system id of the mother the plan gives it, the one it is judged "
        "against; null for a plan for one mother",
    )
    planned_recovered: bool
    planned_time_s: float | None = Field(description="planned recovery time, s from the epoch")
    captured: bool
    capture_time_s: float | None = Field(
        default=None, description="vehicle time of the capture report, s from the epoch"
    )
    time_error_s: float | None = Field(default=None, description="capture_time_s - planned_time_s")
    miss_distance_m: float | None = Field(
        default=None,
        description="closest approach to the mother before the capture, from telemetry (null: not captured)",
    )
    lateral_offset_m: float | None = Field(
        default=None, description="offset across the mother's heading at the capture"
    )
    closest_approach_m: float | None = Field(
        default=None, description="closest approach to the mother seen in telemetry so far"
    )
    recovery_point_error_m: float | None = Field(
        default=None, description="distance from the planned recovery point to the mother at the capture time"
    )
    along_track_error_m: float | None = Field(
        default=None,
        description="at the planned instant, the UAV's position against its planned meeting point along the "
        "mother's heading (positive: ahead of it)",
    )
    cross_track_error_m: float | None = Field(
        default=None, description="the same, across the mother's heading (positive: to her right)"
    )
    error_at_planned_instant_m: float | None = Field(
        default=None, description="the distance between the UAV and its planned meeting point at the planned instant"
    )
    status: ExecutionStatus
    state: MonitorState | None = Field(
        default=None,
        description="the execution monitor's state of a planned UAV: on_track, deviating (beyond "
        "RECOVERY_MONITOR_DEVIATING_*), off_plan (not in AUTO, or beyond RECOVERY_MONITOR_OFF_PLAN_*), lost "
        "(telemetry stale), captured, missed, or awaiting_epoch (its latest fix is before the plan's epoch: not "
        "on its path yet, so its mode and path are judged from the epoch on)",
    )
    mode: str | None = Field(default=None, description="the flight mode the vehicle reports now")
    along_track_time_error_s: float | None = Field(
        default=None,
        description="now: the UAV's position projected on its planned path against where the plan puts it, as a "
        "time (positive: ahead of schedule)",
    )
    cross_track_now_m: float | None = Field(
        default=None, description="now: the distance from the planned path (positive: to its right)"
    )


class MotherExecution(StrictModel):
    """The mother against the route the plan was made on, from her latest telemetry."""

    system_id: int
    on_route: bool = Field(
        description="within RECOVERY_MONITOR_MOTHER_OFF_ROUTE_M across and RECOVERY_MONITOR_MOTHER_OFF_SCHEDULE_S "
        "along her planned route; false: the meeting points no longer hold"
    )
    along_track_time_error_s: float = Field(description="positive: ahead of where the plan puts her now")
    cross_track_now_m: float = Field(description="positive: right of her planned route")


class ExecutionOut(StrictModel):
    plan_id: str
    epoch_utc_s: float | None
    vehicle_time_s: float | None = Field(description="the mother's clock now, s from the epoch")
    captured: int
    planned_recovered: int
    uavs: list[UavExecution]
    mother: MotherExecution | None = Field(
        default=None, description="null before the epoch or without her recent telemetry"
    )
    mothers: list[MotherExecution] | None = Field(
        default=None,
        description="several mothers: each judged against her own planned route, the first (`mother`) first, "
        "those not judged yet (before the epoch, no recent telemetry) left out; null for a plan for one mother",
    )


class LinkHealthOut(StrictModel):
    url: str = Field(description="the link, as in RECOVERY_MAVLINK_URLS")
    messages: int = Field(description="whole MAVLink frames parsed on this link")
    bad_crc: int = Field(description="frames whose checksum was wrong")
    dropped: int = Field(description="frames dropped: bad data (CRC included), signature, foreign or conflicting ids")
    last_message_age_s: float | None = Field(description="ground seconds since the last message; null: none yet")


class HealthOut(StrictModel):
    status: Literal["ok", "degraded"] = Field(
        description="degraded: the service answers, but cannot plan live or a link is quiet (reason says why)"
    )
    mavlink: bool = Field(description="a MAVLink link is open")
    vehicles: int = Field(description="vehicles heard")
    stale_vehicles: int = Field(description="vehicles unheard for longer than RECOVERY_STALE_AFTER_S")
    reason: str | None = Field(default=None, description="why the status is degraded; null when ok")
    fresh_vehicles: int = Field(default=0, description="vehicles heard, with a position, within RECOVERY_STALE_AFTER_S")
    stale_system_ids: list[int] = Field(default_factory=list, description="the stale vehicles' system ids")
    links: list[LinkHealthOut] = Field(default_factory=list, description="each MAVLink link's traffic")
    tlog_error: str | None = Field(
        default=None,
        description="why the telemetry logs (RECOVERY_TLOG_DIR) stopped recording, e.g. a full disk; null while "
        "they record or when none are kept. The links fly on without them",
    )
    mothers: list[MotherOut] = Field(
        default_factory=list, description="every configured mother (RECOVERY_MOTHER_SYSTEM_IDS), as GET /mothers"
    )


class FieldIssueOut(BaseModel):
    field: str = Field(description="the field as in a scenario file, e.g. 'uavs[2].id'; '' for the whole body")
    message: str


class ErrorOut(BaseModel):
    """Every error's body."""

    error: str = Field(description="what went wrong and what to do about it")
    detail: list[FieldIssueOut] | dict[str, Any] = Field(
        description="422: one entry per problem, naming its field; 409 for live plans: {missing, stale} system "
        "ids; otherwise {kind, ...} with the error's kind and its particulars"
    )
